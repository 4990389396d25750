"""Pictures of the rendered face, mouth closed and open (e.g. for docs/pictures).

python -m thinkhead_native.render --pictures DIR [--db DB] [--size WxH] [--backend osmesa|glfw]
"""

from __future__ import annotations

import sys

from .cli import ArgumentParser, image_size, main_guard


@main_guard
def main(argv=None) -> int:
    # Imported inside the guard (numpy and the C++ core take a moment): Ctrl-C is one line.
    from .face.render import BACKENDS, ENV_VAR, render_pictures
    from .files import all_or_nothing

    ap = ArgumentParser(
        prog="python -m thinkhead_native.render", description="Render pictures of the face (mouth closed and open)."
    )
    ap.add_argument("--pictures", metavar="DIR", required=True, help="write the PNGs here")
    ap.add_argument("--db", help="motion database (default: the shipped one)")
    ap.add_argument("--size", type=image_size, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)")
    ap.add_argument("--closed", help="(P, 3) .npy of closed-mouth points (default: the database's rest pose)")
    ap.add_argument("--open", dest="opened", help="(P, 3) .npy of open-mouth points (default: from the database)")
    ap.add_argument("--backend", choices=BACKENDS, help=f"GL backend (default: ${ENV_VAR} or osmesa)")
    args = ap.parse_args(argv)
    width, height = args.size
    # All or nothing: a picture that cannot be written leaves none of the others (nor replaces them).
    with all_or_nothing():
        written = render_pictures(
            args.pictures, width, height, db=args.db, closed=args.closed, opened=args.opened, backend=args.backend
        )
    for p in written:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
