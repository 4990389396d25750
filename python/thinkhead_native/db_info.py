"""What a motion database holds: `python -m thinkhead_native.db_info [DB] [--json]`.

DB defaults to the shipped one.
"""

from __future__ import annotations

import json
import sys

from .cli import ArgumentParser, main_guard


@main_guard
def main(argv=None):
    # Imported inside the guard (numpy and the C++ core take a moment): Ctrl-C is one line.
    from .motion.database import format_summary, timed_load

    ap = ArgumentParser(prog="python -m thinkhead_native.db_info", description=__doc__)
    ap.add_argument("db", nargs="?", help="database file (default: the shipped one)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = ap.parse_args(argv)
    db, seconds = timed_load(args.db)
    s = db.summary()
    s["load_ms"] = round(seconds * 1e3, 2)
    if args.json:
        s["build_report"] = db.meta.get("build_report")
        print(json.dumps(s, indent=2))
    else:
        print(format_summary(s, seconds * 1e3))
    return 0


if __name__ == "__main__":
    sys.exit(main())
