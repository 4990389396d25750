"""Text to a video of the talking face: `python -m thinkhead_native.run TEXT -o OUT.mp4`."""

from __future__ import annotations

import argparse
import sys

from .cli import main_guard
from .errors import ThinkheadError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m thinkhead_native.run", description=__doc__)
    p.add_argument("text", nargs="?", help="text to say (or on standard input)")
    p.add_argument("-o", "--output", default="thinkhead.mp4", help="output video (MP4)")
    return p


@main_guard
def main(argv=None):
    _parser().parse_args(argv)
    missing = ["phoneme-to-face-motion database (issue 3)", "generator (issue 4)",
               "renderer (issue 7)", "Festival front end (issue 6)"]
    raise ThinkheadError("text to video is not available yet; missing: " + ", ".join(missing))


if __name__ == "__main__":
    sys.exit(main())
