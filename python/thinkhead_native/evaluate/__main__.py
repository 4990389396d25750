"""Evaluation against recorded motion: held-out sentences, metrics, a baseline, pictures.

    python -m thinkhead_native.evaluate --corpus DIR [--ids FILE] [--db DB | --folds K]
        [--folds-by sentence|command|colour|preposition|letter|digit|adverb]
        [--json OUT] [--plots DIR] [--plot-ids ID ...]
        [--selection dp|original|kbest] [--warp c0|c1] [--smooth HZ] [--k K] [--cap N]
        [--tau S] [--exact-tol S] [--w-cont W] [--w-join W] [--max-level 1|2|3] [--w-context W]
        [--compare-options] [--cluster ADDRESS]
    python -m thinkhead_native.evaluate --corpus DIR --coverage-matched TEXT_OR_FILE [--db DB]
        [--seed N] [--voice kal|slt] [--fold-limit K] [--json OUT] [generator options]

Every sentence is synthesised from its own forced-aligned phone timing with a database that
does not contain it, and compared with its own tracked motion projected onto that database's
PCA basis (section 3 of the original, which held out sentences and reported R = 0.84 on PC1).

- ``--folds K``: K-fold cross-validation over the sentences of DIR (or of FILE): K databases,
  each built, with its own PCA, from the other folds. K = the number of sentences is
  leave-one-out (one database build per sentence: slow).
- ``--db DB``: every sentence is synthesised with DB. Sentences that DB contains (by id) are
  skipped and listed as such (they would be found exactly); if none is left, it is an error.
  The natural held-out check is a DB built with ``build_db --exclude TEST`` and evaluated on
  the full corpus (only TEST is evaluated) or with ``--ids TEST``.
- ``--folds-by BY``: held out inside the database (DB or the shipped one; the shortcut of
  ``--folds``, no tracking needed): "sentence", 10 folds; a GRID slot, one fold per word
  holding out every sentence with it (the word unseen). Each fold's sentences leave the
  segment index and the learned model is retrained without them; unit selection alone and
  the blend with the model are both measured, over the speech and the held-out word. The
  PCA basis saw every sentence (docs/evaluation.md, "Unseen words", for the limits).
- ``--coverage-matched TEXT_OR_FILE``: the expected quality of a text that has no recording.
  The text's coverage report (what `python -m thinkhead_native.coverage` prints: per phone the
  level that served it and its context match) is replayed, seeded, onto the held-out sentences
  of the 10 sentence folds of ``--folds-by sentence`` (or of the folds of another
  ``--folds-by`` protocol, where the learned model has not seen the held-out word either;
  ``--fold-limit K``: the first K folds): each
  is synthesised from its recorded timing under the restrictions the text's coverage implies
  (no triphone, no piece across a boundary, only candidates of another context, a stand-in
  phone) and measured against its recording, unit selection alone and with the model. The text's,
  the drawn and the realised (level, context) distributions are printed beside the R table.
  Fold models are kept in the user cache (<cache>/folds/) and reused (evaluate/covmatch.py,
  docs/evaluation.md "Coverage-matched").
- neither: the shipped default database, with the same rule. It contains all GRID s1
  sentences, so this mode is for corpora of new recordings of the same speaker; for GRID s1
  itself use ``--folds``.

The recorded faces are put into the database's coordinates with its speaker reference
(``--db``); in ``--folds`` one reference is made from all sentences of DIR (it fixes only the
stable upper-face points and the mm scale, not the mouth).

With ``--cluster`` (a Dask scheduler's address or file, or "local") the tracking, the alignment
and the folds run on that cluster (docs/batch.md); the results are the same.

The metrics, the baseline, the JSON and the pictures are described in docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from ..cli import ArgumentParser, main_guard, positive
from ..errors import UsageError
from ..files import atomic_output, check_distinct, check_output_path


@main_guard
def main(argv=None):
    # Imported inside the guard (numpy, scipy and the C++ core take a moment): Ctrl-C is one line.
    from ..build.corpus import read_ids_file
    from ..motion.generator import add_option_flags, options_from_flags
    from .plots import write_plots
    from .protocol import EVALUATE_OPTIONS, OPTION_GRID, Options, run_evaluation
    from .report import finite, format_options_table, format_table

    ap = ArgumentParser(
        prog="python -m thinkhead_native.evaluate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--corpus", required=True, help="corpus directory (GRID layout: video/, align/, ids.txt)")
    ap.add_argument("--ids", help="file of sentence ids to evaluate (default: the corpus's ids.txt)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument(
        "--db", help="database to synthesise with (sentences it contains are skipped); default: the shipped database"
    )
    g.add_argument("--folds", type=int, help="K-fold cross-validation over the corpus (K databases)")
    ap.add_argument(
        "--folds-by",
        choices=("sentence", "command", "colour", "preposition", "letter", "digit", "adverb"),
        help="held-out folds inside the database (DB or the shipped one): 10 sentence folds, or "
        "one per word of a GRID slot (every sentence with it held out)",
    )
    ap.add_argument(
        "--coverage-matched",
        metavar="TEXT_OR_FILE",
        help="held-out sentences synthesised under the coverage of this text (the text, or a file of it)",
    )
    ap.add_argument("--seed", type=int, default=0, help="--coverage-matched: seed of the draws (default 0)")
    ap.add_argument("--voice", default="kal", help="--coverage-matched: Festival voice of the text, kal or slt")
    ap.add_argument("--fold-limit", type=positive(int), help="--coverage-matched: run only the first K folds")
    ap.add_argument("--json", help="write the summary and the per-sentence rows here")
    ap.add_argument("--plots", help="directory for the PNG figures")
    ap.add_argument(
        "--plot-ids", nargs="+", metavar="ID", help="sentences to draw (default: those of median, best and worst PC1 R)"
    )
    add_option_flags(ap.add_argument_group("generator options"), EVALUATE_OPTIONS)
    ap.add_argument(
        "--compare-options",
        action="store_true",
        help="also run the option comparison of docs/evaluation.md (OPTION_GRID) on the same "
        'databases and print its table (and put it in the JSON under "comparison")',
    )
    ap.add_argument("--jobs", type=positive(int), default=2, help="processes for tracking and alignment")
    ap.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help='run tracking, alignment and folds on a Dask cluster (address, scheduler file or "local")',
    )
    args = ap.parse_args(argv)
    ids = read_ids_file(args.ids) if args.ids else None
    if args.plot_ids and not args.plots:
        raise UsageError("--plot-ids needs --plots DIR")
    opts = Options(options_from_flags(args))
    if args.coverage_matched is not None:
        return coverage_matched(args, opts.generator)
    if args.fold_limit:
        raise UsageError("--fold-limit goes with --coverage-matched")
    if args.folds_by:
        return folds_by(args, opts.generator)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    check_distinct({"--ids": args.ids, "--db": args.db}, {"--json": args.json})
    if args.json:
        check_output_path(args.json)
    grid = [opts, *OPTION_GRID[1:]] if args.compare_options else [opts]
    with contextlib.ExitStack() as stack:
        engine = None
        if args.cluster:
            from .. import cluster

            engine = stack.enter_context(cluster.executor(args.cluster, args.jobs if args.cluster == "local" else None))
        evs = run_evaluation(
            args.corpus, ids, args.db, args.folds, grid, progress=True, jobs=args.jobs, log=log, executor=engine
        )
    ev = evs[0]
    where = f"{args.folds}-fold cross-validation" if args.folds else f"database {ev.database}"
    print(f"{len(ev.rows)} sentences, {where}; options: " + ", ".join(f"{k}={v}" for k, v in ev.generator.items()))
    print(format_table(ev.summary()))
    if ev.left_out:
        print(
            f"left out {len(ev.left_out)} sentences (tracking/alignment): {', '.join(sorted(ev.left_out)[:8])}"
            + (" ..." if len(ev.left_out) > 8 else "")
        )
    if ev.skipped:
        print(f"skipped {len(ev.skipped)} sentences that the database contains")
    if args.compare_options:
        print("\noption comparison (means over sentences; the first line is the options above):")
        print(format_options_table(evs))
    if args.plots:
        files = write_plots(ev, args.plots, args.plot_ids)
        print(f"pictures: {', '.join(str(f) for f in files)}")
    if args.json:
        doc = ev.to_json()
        if args.compare_options:
            doc["comparison"] = finite(
                [{"label": e.options.label, "options": e.generator, "summary": e.summary()["method"]} for e in evs]
            )
        with atomic_output(args.json) as tmp:
            Path(tmp).write_text(json.dumps(doc, indent=1, allow_nan=False))
        print(f"JSON written to {args.json}")
    return 0


def folds_by(args, options) -> int:
    """--folds-by: the held-out protocols inside one database (evaluate.heldout)."""
    from ..motion.database import MotionDatabase
    from .heldout import format_heldout, grid_words, run_heldout, summarise_heldout
    from .report import finite

    if args.folds or args.compare_options or args.plots:
        raise UsageError("--folds-by runs alone (not with --folds, --compare-options or --plots)")
    db = MotionDatabase.load(args.db)
    words = grid_words(args.corpus, db.sentence_ids) if args.folds_by != "sentence" else None

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    rows = run_heldout(db, args.folds_by, options, words, progress=True, log=log, cache=True)
    print(format_heldout(args.folds_by, rows, options.w_model, options.model_gate))
    if args.json:
        doc = {
            "folds_by": args.folds_by,
            "database": str(db.path),
            "options": options.to_dict(),
            "summary": summarise_heldout(rows),
            "sentences": rows,
        }
        with atomic_output(args.json) as tmp:
            Path(tmp).write_text(json.dumps(finite(doc), indent=1, allow_nan=False))
        print(f"JSON written to {args.json}")
    return 0


def coverage_matched(args, options) -> int:
    """--coverage-matched: held-out sentences served as the text is (evaluate.covmatch)."""
    from ..motion.database import MotionDatabase
    from ..speech.tts import FESTIVAL_VOICES
    from .covmatch import CELLS, distribution, format_covmatch, run_covmatch, summarise_covmatch, text_records
    from .heldout import grid_words, heldout_folds
    from .report import finite

    if args.folds or args.compare_options or args.plots:
        raise UsageError("--coverage-matched runs alone (not with --folds, --compare-options or --plots)")
    if args.voice not in FESTIVAL_VOICES:
        raise UsageError(f"unknown voice {args.voice!r}; choose one of {', '.join(FESTIVAL_VOICES)}")
    if args.json:
        check_output_path(args.json)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    db = MotionDatabase.load(args.db)
    text = text_records(args.coverage_matched, db, args.voice, progress=True)
    by = args.folds_by or "sentence"
    words = grid_words(args.corpus, db.sentence_ids) if by != "sentence" else None
    folds = heldout_folds(db, by, words)[: args.fold_limit or None]
    result = run_covmatch(db, text, options, args.seed, folds, progress=True, log=log, cache=True)
    print(f"seed {args.seed}; folds by {by}: {', '.join(label for label, _ in folds)}")
    print(format_covmatch(text, result, options.w_model, options.model_gate))
    if args.json:
        cells = lambda d: {f"{lv}/{m}": d[lv, m] for lv, m in CELLS}  # noqa: E731
        doc = {
            "coverage_matched": text["source"],
            "database": str(db.path),
            "options": options.to_dict(),
            "seed": args.seed,
            "folds_by": by,
            "folds": [label for label, _ in folds],
            "target": cells(distribution((r.level, r.match) for r in text["records"])),
            "drawn": cells(distribution(result["drawn"])),
            "realised": cells(distribution(result["realised"])),
            "summary": summarise_covmatch(result),
            "sentences": [{**r, "realised": cells(r["realised"])} for r in result["rows"]],
        }
        with atomic_output(args.json) as tmp:
            Path(tmp).write_text(json.dumps(finite(doc), indent=1, allow_nan=False))
        print(f"JSON written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
