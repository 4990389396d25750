"""Throughput of the batch command on this machine: the same jobs on a local Dask cluster of 1
and of 2 worker processes, and the per-job costs an estimate for N machines is made from.

    python bench/bench_batch.py [--jobs 12] [--face head|mask] [--size 640x480] [--json OUT.json]

Each job is a GRID-like sentence, text -> Festival -> motion -> rendered MP4 (the default
output of the batch command). For each cluster size: the wall time of the batch from the
first submission to the last manifest record (cluster start and database load excluded,
each worker's first job included), jobs/s, and from the manifest the mean worker time of a
job whose head was already warm and of the first job of a worker (head asset, Festival and
GL context loaded). Then the client's time a job (writing its outputs and its record) and
the Dask overhead a task (a batch of empty tasks): the limits of one client and scheduler.

The numbers are measured in one run; on a machine shared with others only their ratios mean
much (docs/batch.md). Not run by bench/run.py (that one pins one core; this needs two).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from thinkhead_native import cluster
from thinkhead_native.batch.jobs import Defaults, read_jobs
from thinkhead_native.batch.manifest import read_records
from thinkhead_native.batch.runner import register_heads, run_batch
from thinkhead_native.cli import video_size

WORDS = (
    ("bin", "lay", "place", "set"),
    ("blue", "green", "red", "white"),
    ("at", "by", "in", "with"),
    "abcdefghijklmnopqrstuvxyz",
    ("one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "zero"),
    ("again", "now", "please", "soon"),
)


def sentences(n: int) -> list[str]:
    out = []
    for i in range(n):
        w = [seq[(i * (k + 3) + k) % len(seq)] for k, seq in enumerate(WORDS)]
        out.append(f"{w[0].capitalize()} {w[1]} {w[2]} {w[3]} {w[4]} {w[5]}.")
    return out


def empty_task(x):
    return x


def dask_overhead(client, n: int = 2000) -> float:
    """Seconds a task of the scheduler and client round trip (empty tasks)."""
    t0 = time.perf_counter()
    futures = client.map(empty_task, range(n), pure=False)
    client.gather(futures)
    return (time.perf_counter() - t0) / n


def run_one(workers: int, jobs_file: Path, defaults: Defaults, folder: Path) -> dict:
    jobs, bad = read_jobs(jobs_file, defaults)
    assert not bad, bad
    with cluster.connect(None, workers) as client:
        plugin = register_heads(client, log_jobs=False)
        out = folder / f"out-{workers}"
        t0 = time.perf_counter()
        res = run_batch(client, jobs, [], out, plugin, progress=False)
        wall = time.perf_counter() - t0
        overhead = dask_overhead(client)
    assert not res.failed, res.failed
    recs = list(read_records(out / "manifest.jsonl").values())
    warm = [r["seconds_total"] for r in recs if r["warm"]]
    warm_cpu = [r["cpu_seconds"] for r in recs if r["warm"]]
    cold = [r["seconds_total"] for r in recs if not r["warm"]]
    stages: dict = {}
    for r in recs:
        if r["warm"]:
            for k, v in r["summary"]["seconds"].items():
                stages[k] = stages.get(k, 0.0) + v / len(warm)
    speech = sum(r["summary"]["duration_s"] for r in recs)
    size = sum((out / n).stat().st_size for r in recs for n in r["outputs"].values())
    return {
        "workers": workers,
        "jobs": len(recs),
        "wall_s": round(wall, 2),
        "jobs_per_s": round(len(recs) / wall, 3),
        "speech_s_per_s": round(speech / wall, 3),
        "warm_job_s": round(sum(warm) / len(warm), 3) if warm else None,
        "first_job_s": round(sum(cold) / len(cold), 3) if cold else None,
        "warm_job_cpu_s": round(sum(warm_cpu) / len(warm_cpu), 3) if warm_cpu else None,
        "warm_stages_s": {k: round(v, 3) for k, v in stages.items()},
        "client_s_per_job": round(res.client_seconds / len(recs), 4),
        "dask_s_per_task": round(overhead, 5),
        "output_bytes_per_job": size // len(recs),
        "speech_s_per_job": round(speech / len(recs), 2),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=12)
    ap.add_argument("--face", choices=["head", "mask"], default="head")
    ap.add_argument("--size", type=video_size, default=(640, 480))
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        folder = Path(tmp)
        jobs_file = folder / "jobs.jsonl"
        jobs_file.write_text(
            "".join(json.dumps({"id": f"s{i}", "text": t}) + "\n" for i, t in enumerate(sentences(args.jobs)))
        )
        defaults = Defaults(face=args.face, size=args.size)
        rows = [run_one(w, jobs_file, defaults, folder) for w in args.workers]
    base = rows[0]["jobs_per_s"]
    print(f"{args.jobs} jobs, text -> mp4, face {args.face}, {args.size[0]}x{args.size[1]}")
    cols = [
        ("workers", "workers", "d"),
        ("wall s", "wall_s", ".1f"),
        ("jobs/s", "jobs_per_s", ".3f"),
        ("speech s per s", "speech_s_per_s", ".2f"),
        ("warm job s", "warm_job_s", ".2f"),
        ("warm job CPU s", "warm_job_cpu_s", ".2f"),
        ("first job s", "first_job_s", ".2f"),
        ("client s/job", "client_s_per_job", ".4f"),
        ("Dask s/task", "dask_s_per_task", ".5f"),
    ]
    print("| " + " | ".join(c[0] for c in cols) + " | speedup |")
    print("|" + "---|" * (len(cols) + 1))
    for r in rows:
        cells = [format(r[key], fmt) for _, key, fmt in cols]
        print("| " + " | ".join(cells) + f" | {r['jobs_per_s'] / base:.2f} |")
    print("warm job stages (s):", json.dumps(rows[-1]["warm_stages_s"]))
    if args.json:
        Path(args.json).write_text(json.dumps({"face": args.face, "size": list(args.size), "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
