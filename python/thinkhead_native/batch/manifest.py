"""The batch's manifest: OUTDIR/manifest.jsonl, one JSON record a finished job (done or failed).

Only the client writes it, one whole line per record, appended with O_APPEND, flushed and
fsynced before the next job is counted as done; so a record is the job's commit point (its
outputs were renamed into place before it). A client killed in the middle of a write leaves
at most a torn last line, which reading skips and the next append starts after.
The last record of an id wins; `done` are those whose status is "ok", whose hash is the
job's current one and whose outputs are all there: a rerun skips them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

NAME = "manifest.jsonl"


def read_records(path) -> dict[str, dict]:
    """{id: its last record} of a manifest (none if it does not exist; unreadable lines skipped)."""
    path = Path(path)
    records: dict[str, dict] = {}
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return records
    for raw in data.splitlines():
        try:
            rec = json.loads(raw)
        except ValueError:  # a torn line of an interrupted write
            continue
        if isinstance(rec, dict) and isinstance(rec.get("id"), str):
            records[rec["id"]] = rec
    return records


def is_done(record: dict | None, job_hash: str, outdir: Path) -> bool:
    """True if `record` says the job of `job_hash` was done and its outputs are still there."""
    if not record or record.get("status") != "ok" or record.get("hash") != job_hash:
        return False
    return all((outdir / name).is_file() for name in record.get("outputs", {}).values())


class Manifest:
    """Appends records to OUTDIR/manifest.jsonl (see the module docstring)."""

    def __init__(self, outdir):
        self.path = Path(outdir) / NAME
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        # After a torn last line, start on a line of our own.
        size = os.fstat(self._fd).st_size
        if size:
            with open(self.path, "rb") as f:
                f.seek(size - 1)
                if f.read(1) != b"\n":
                    os.write(self._fd, b"\n")

    def append(self, record: dict) -> None:
        line = (json.dumps(record, sort_keys=True, allow_nan=False) + "\n").encode()
        written = os.write(self._fd, line)
        if written != len(line):  # a short write (disk full): say so rather than leave half a line
            raise OSError(28, "short write to the manifest", str(self.path))
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
