"""What a motion database holds: `python -m thinkhead_native.db_info [DB] [--json]`.

DB defaults to the shipped one.
"""

from __future__ import annotations

import argparse
import json
import sys

from .cli import main_guard
from .motion.database import timed_load


def format_summary(s: dict, load_ms: float | None = None) -> str:
    lines = [
        f"database     {s['path']}",
        f"source       {s['source'] or '-'}",
        f"sentences    {s['sentences']}  ({s['duration_s'] / 60:.1f} min of speech and pauses)",
        f"points       {s['points']} ({s['marker_set']}), {s['triangles']} triangles"
        + (f", texture {s['texture'][1]}x{s['texture'][0]}" if s["texture"] else ""),
        f"rates        tracked {s['source_rate_hz']:g} Hz, upsampled to {s['rate_hz']:g} Hz",
        f"PCs          {s['pcs']} kept, {100 * s['variance_explained_total']:.2f}% of the variance",
        "             " + " ".join(f"PC{i + 1} {100 * v:.1f}%" for i, v in enumerate(s["variance_explained"][:8]))
        + (" ..." if s["pcs"] > 8 else ""),
        "entries      " + ", ".join(f"{v} {k}" for k, v in s["entries"].items()),
        "distinct     " + ", ".join(f"{v} {k}" for k, v in s["distinct"].items()),
        f"phones       {len(s['phones_covered'])} covered: {' '.join(s['phones_covered'])}",
        f"missing      {' '.join(s['phones_missing']) or 'none'} (served by their viseme class)",
    ]
    if load_ms is not None:
        lines.append(f"load time    {load_ms:.1f} ms")
    if s.get("attribution"):
        lines.append(f"attribution  {s['attribution']}")
    return "\n".join(lines)


@main_guard
def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m thinkhead_native.db_info", description=__doc__)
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
