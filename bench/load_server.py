"""Load on the streaming server, on loopback: N clients at once, each speaking the same paragraph.

    nice -n 10 .venv/bin/python bench/load_server.py [--clients 1 8 32] [--sweep] [--json OUT]

Starts `python -m thinkhead_native.serve` (one process, one warm head) and, for each N, opens N
WebSocket sessions at the same moment (the worst case: a burst), each asking for a three-sentence
paragraph (about 7 s of speech) with ARKit weights. Per stream it measures the time from the
request to the first audio and to the first frame message, and whether it kept real time: every
audio chunk arrived before it was due for a playback that starts when the first chunk arrives
(no extra buffer). CPU per session is the server's and Festival's CPU time (from /proc) over the
run, divided by N and by the seconds of speech each session got: the share of a core one session
costs while it streams. --sweep also tries the counts between, to find where real time breaks.
The clients run in this process, on the same two cores: their decoding is part of the load.

Not part of bench/run.py: that one pins everything to one core and compares C++ with numpy;
this one uses the whole machine, as a server would.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TEXT = "Bin blue at f two now. Place red by g nine soon. Set white with p four please."
TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process and of its live children (Festival), from /proc."""
    total = 0.0
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / TICKS
            for task in Path(f"/proc/{p}/task").iterdir():
                kids = (task / "children").read_text().split()
                todo.extend(int(k) for k in kids)
        except (FileNotFoundError, ProcessLookupError):
            continue
    return total


async def one_stream(url: str):
    from thinkhead_native.serve.client import Client

    async with await Client.connect(url, motion=["arkit"], open_timeout=60) as c:
        res = await c.speak(TEXT)
    return res


async def load(url: str, n: int) -> list:
    return await asyncio.gather(*(one_stream(url) for _ in range(n)))


def pct(values, q) -> float:
    return float(np.percentile(np.asarray(values, np.float64), q))


def server_stats(url: str) -> dict:
    http = url.replace("ws://", "http://").rsplit("/", 1)[0]
    with urllib.request.urlopen(http + "/stats", timeout=30) as r:
        return json.loads(r.read())


def measure(url: str, pid: int, n: int) -> dict:
    c0, t0, s0 = cpu_seconds(pid), time.monotonic(), server_stats(url)
    results = asyncio.run(load(url, n))
    wall, cpu = time.monotonic() - t0, cpu_seconds(pid) - c0
    busy = server_stats(url)["worker_busy_s"] - s0["worker_busy_s"]
    assert all(r.end and r.end["reason"] == "done" for r in results), "a stream did not finish"
    speech = float(np.mean([r.end["duration_s"] for r in results]))
    audio = [r.first_arrival("audio") for r in results]
    frames = [r.first_arrival("frames") for r in results]
    late = [r.lateness() for r in results]
    kept = sum(x <= 0.0 for x in late)
    return {
        "clients": n,
        "first_audio_p50_ms": round(pct(audio, 50) * 1000, 1),
        "first_audio_p99_ms": round(pct(audio, 99) * 1000, 1),
        "first_frame_p50_ms": round(pct(frames, 50) * 1000, 1),
        "first_frame_p99_ms": round(pct(frames, 99) * 1000, 1),
        "real_time_kept": f"{kept}/{n}",
        "worst_lateness_ms": round(max(late) * 1000, 1),
        "cpu_per_session_pct": round(100 * cpu / n / speech, 2),
        # The head's one worker thread is the serial part: sessions it can serve in real time.
        "worker_s_per_speech_s": round(busy / n / speech, 4),
        "speech_s": round(speech, 2),
        "wall_s": round(wall, 2),
    }


def start_server():
    proc = subprocess.Popen(
        [sys.executable, "-m", "thinkhead_native.serve", "--port", "0", "-q", "--max-sessions", "256"],
        stdout=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline()
    m = re.search(r":(\d+)/", line)
    if not m:
        proc.kill()
        raise SystemExit(f"the server did not start: {line!r}")
    return proc, f"ws://127.0.0.1:{m.group(1)}/ws"


def table(rows: list) -> str:
    cols = [
        ("clients", "clients"),
        ("first audio p50 / p99 (ms)", lambda r: f"{r['first_audio_p50_ms']:.0f} / {r['first_audio_p99_ms']:.0f}"),
        ("first frame p50 / p99 (ms)", lambda r: f"{r['first_frame_p50_ms']:.0f} / {r['first_frame_p99_ms']:.0f}"),
        ("real time kept", "real_time_kept"),
        ("worst lateness (ms)", "worst_lateness_ms"),
        ("CPU per session (% of a core)", "cpu_per_session_pct"),
        ("worker s per speech s", "worker_s_per_speech_s"),
        ("wall (s) for speech (s)", lambda r: f"{r['wall_s']:.1f} for {r['speech_s']:.1f}"),
    ]
    out = ["| " + " | ".join(c for c, _ in cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append("| " + " | ".join(str(f(r) if callable(f) else r[f]) for _, f in cols) + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clients", type=int, nargs="+", default=[1, 8, 32])
    ap.add_argument("--sweep", action="store_true", help="also 2, 4, 12, 16, 24, 48 clients")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    counts = sorted(set(args.clients + ([2, 4, 12, 16, 24, 48] if args.sweep else [])))
    proc, url = start_server()
    try:
        asyncio.run(load(url, 1))  # warm: the first sentence of a fresh Festival is slower
        rows = []
        for n in counts:
            rows.append(measure(url, proc.pid, n))
            print(json.dumps(rows[-1]), flush=True)
    finally:
        proc.terminate()
        proc.wait(20)
    broken = [r["clients"] for r in rows if not r["real_time_kept"].startswith(f"{r['clients']}/")]
    print()
    print(table(rows))
    print(f"\nreal time first broken at {broken[0]} clients" if broken else "\nreal time kept at every count")
    worker = max(r["worker_s_per_speech_s"] for r in rows)
    print(
        f"the worker thread serves at most about {1 / worker:.0f} sessions in real time "
        f"({worker:.4f} s a speech second)"
    )
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}, {sys.version.split()[0]}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "first_broken": broken[:1]}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
