"""Build a phoneme-to-face-motion database from recordings of one speaker.

    python -m thinkhead_native.build_db CORPUS_DIR -o OUT.thdb [--exclude IDS_FILE]
        [--ids IDS_FILE] [--markers mesh|18] [--jobs N] [--share 0.99] [--cluster ADDRESS]

CORPUS_DIR has the layout of the GRID corpus: ``video/<id>.mp4`` (video with sound),
``align/<id>.align`` (word alignment; its words are the transcript) and ``ids.txt``; or, in
place of the alignments, plain transcripts ``text/<id>.txt`` (any English words, pronounced by
the CMU lexicon of festlex-cmu; ``ids.txt`` optional), as ``thinkhead_native.record`` writes.
Motion-capture users put ``markers/<id>.csv`` (see `build.capture.load_marker_csv`) beside or
instead of the videos: those markers are used in place of face tracking, with the sound
from ``audio/<id>.wav`` or the video.

The stages (section 2.1 of the original system): face tracking (cached), head-motion
removal and mm scaling, forced alignment of the audio with its transcript (cached),
PCA keeping the PCs that reach the variance share, 300 Hz spline upsampling, and the
segment table of tri-, di- and monophones with their onset-duration vectors. The
output is written atomically; a build report says what was used and left out, and why.
Tracking and alignment run in --jobs local processes, or with --cluster on a Dask cluster
(a scheduler's address or file; "local": a local cluster of --jobs workers; docs/batch.md).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from .cli import ArgumentParser, main_guard
from .files import check_distinct, check_output_path


@main_guard
def main(argv=None):
    # Imported inside the guard (numpy and the C++ core take a moment): Ctrl-C is one line.
    from . import facemesh
    from .build.alignment import check_transcripts
    from .build.builder import build
    from .build.corpus import corpus_ids, read_ids_file
    from .motion.database import format_summary

    ap = ArgumentParser(
        prog="python -m thinkhead_native.build_db",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("corpus", help="corpus directory: video/<id>.mp4, align/<id>.align or text/<id>.txt, ids.txt")
    ap.add_argument("-o", "--output", required=True, help="database file to write (.thdb)")
    ap.add_argument("--ids", help="use only the sentences listed in this file")
    ap.add_argument("--exclude", help="leave out the sentences listed in this file (held-out sets)")
    ap.add_argument(
        "--markers",
        choices=sorted(facemesh.MARKER_SETS),
        default="mesh",
        help="full face mesh (468 points, default) or the 18-point marker set",
    )
    ap.add_argument("--share", type=float, default=0.99, help="variance the kept PCs cover (default 0.99)")
    ap.add_argument("--jobs", type=int, default=2, help="processes for tracking and alignment")
    ap.add_argument(
        "--cluster", metavar="ADDRESS", help='track and align on a Dask cluster (address, scheduler file or "local")'
    )
    args = ap.parse_args(argv)
    check_distinct({"--ids": args.ids, "--exclude": args.exclude}, {"-o": args.output})
    check_output_path(args.output)
    ids = read_ids_file(args.ids) if args.ids else None
    exclude = read_ids_file(args.exclude) if args.exclude else None
    # every word of the plain transcripts pronounceable before any tracking
    check_transcripts(args.corpus, corpus_ids(args.corpus, ids, exclude))
    with contextlib.ExitStack() as stack:
        engine = None
        if args.cluster:
            from . import cluster

            engine = stack.enter_context(cluster.executor(args.cluster, args.jobs if args.cluster == "local" else None))
        db, report = build(args.corpus, args.output, ids, exclude, args.markers, args.share, args.jobs, executor=engine)
    r = report.as_dict()
    print(
        f"built {args.output}: {r['sentences_used']} sentences used, {r['sentences_left_out']} left out"
        f" ({r['seconds']['total']} s)"
    )
    for reason, n in sorted(r["left_out_by_reason"].items(), key=lambda x: -x[1]):
        print(f"  left out {n:4d}: {reason}")
    db.path = Path(args.output)
    print(format_summary(db.summary()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
