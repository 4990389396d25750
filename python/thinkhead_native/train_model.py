"""Train the sliding-window model of a motion database and write it beside the database.

    python -m thinkhead_native.train_model [DB] [-o OUT.swm] [--epochs N] [--hidden N] [--seed N]

DB defaults to the shipped one; OUT to DB with the suffix .swm (grid-s1.thdb -> grid-s1.swm),
where the generator finds it. The model (docs/learned.md) is an MLP from a window of phone
features to a window of PCs, trained on every sentence of DB (about 30 s on one core for the
shipped database); the file is tied to DB by a checksum of its PCA, motion and timing, so a
rebuilt database refuses a stale model until it is retrained.
"""

from __future__ import annotations

import sys
import time

from .cli import ArgumentParser, main_guard


@main_guard
def main(argv=None):
    # Imported inside the guard (numpy and the C++ core take a moment): Ctrl-C is one line.
    from .motion import sliding_window as sw
    from .motion.database import MotionDatabase

    ap = ArgumentParser(prog="python -m thinkhead_native.train_model", description=__doc__)
    ap.add_argument("db", nargs="?", help="database file (default: the shipped one)")
    ap.add_argument("-o", "--output", help="model file to write (default: DB with the suffix .swm)")
    ap.add_argument("--epochs", type=int, default=sw.CHOSEN_TRAINING["epochs"], help="passes over the data")
    ap.add_argument("--hidden", type=int, default=sw.CHOSEN_TRAINING["hidden"], help="hidden units")
    ap.add_argument("--seed", type=int, default=sw.CHOSEN_TRAINING["seed"], help="random seed")
    args = ap.parse_args(argv)
    if args.epochs < 1 or args.hidden < 1:
        ap.error("--epochs and --hidden must be >= 1")
    db = MotionDatabase.load(args.db)
    assert db.path is not None  # load sets it
    out = args.output or sw.model_path(db.path)
    start = time.time()
    training = {**sw.CHOSEN_TRAINING, "epochs": args.epochs, "hidden": args.hidden, "seed": args.seed}
    model = sw.train_model(db, log=lambda line: print(line, file=sys.stderr, flush=True), **training)
    sw.save_model(model, out, db, {**training, "every": sw.CHOSEN_EVERY})
    print(
        f"wrote {out}: {model.n_parameters} parameters ({model.nbytes_float32 / 1e6:.2f} MB float32), "
        f"{len(model.trained_on)} sentences, {time.time() - start:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
