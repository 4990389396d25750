"""The cold path before and after a change, in turns: `python -m thinkhead_native.run` of the
current checkout against the Python of an older commit (with this checkout's C++ modules).

    git archive OLD python/thinkhead_native | tar -x -C /tmp/old
    cp .venv/lib/python3.11/site-packages/thinkhead_native/*.so /tmp/old/python/thinkhead_native/
    .venv/bin/python bench/cold_pair.py /tmp/old/python [--rounds 4]

Both trees are byte-compiled first (`compileall`): an archived tree has no byte-code, and in a
shell with PYTHONDONTWRITEBYTECODE=1 its modules would be compiled from source on every run,
about 140 ms of the old side's start-up that is not the change's (pairs before 2026-12-24 06:25
UTC were made so and overstate the cold gains by about that much).

Each round runs the old and the new command once per face; the median and best wall time of
each are printed, with the median run's summary line, and the median CPU time of the command
and all its descendants (this script is their subreaper: the ffmpeg and the Festival that the
command leaves to end after its exit are counted too). With --imports N: instead, the CPU time (user + system) of
importing what the command imports (run, head, video), old and new in turns, N times each:
less sensitive to a busy machine than wall time. With --warm N: the warm path (one process per
tree and round, the head set up and warmed, then say + write_video of TEXT, best of 4 per face,
and the median CPU time of a video: the process, its threads and the ffmpeg it used, waited
for after the wall time is taken, so that its start ahead and its exit count), old and new in
turns, N rounds. Not part of bench/run.py (it needs the old tree).

With --encoders instead of the old tree: this checkout against itself, `--encoder ffmpeg` (as
"before") against `--encoder av` ("after"), in turns, cold or (with --warm N) warm; --pause S
waits S seconds before each warm sentence (the time an encoder started ahead has to set up):

    .venv/bin/python bench/cold_pair.py --encoders [--rounds 6] [--warm 3 [--pause 0.3]] [--face head]
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent  # this checkout

TEXT = "Bin blue at f two now."
# Run the old tree's thinkhead_native.run as __main__, the editable install's finder removed.
OLD = (
    "import sys, runpy; "
    "sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]; "
    "sys.path.insert(0, sys.argv.pop(1)); sys.argv[0] = 'run'; "
    "runpy.run_module('thinkhead_native.run', run_name='__main__')"
)


def become_subreaper() -> bool:
    """Make this process the reaper of its orphaned descendants (Linux's PR_SET_CHILD_SUBREAPER):
    the command leaves ffmpeg to finish its exit and Festival to be reaped after it is gone, so
    their CPU would otherwise be counted by no one."""
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0) == 0  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        return False


def reap_orphans() -> None:
    """Wait for every descendant left behind (reparented here as the subreaper)."""
    while True:
        try:
            os.waitpid(-1, 0)
        except ChildProcessError:
            return


def wall(cmd) -> tuple[float, str, float]:
    """(wall seconds, the summary line, CPU seconds of the command and all its descendants,
    those it left behind included: they are reaped here after the wall time is taken)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    reap_orphans()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise SystemExit(res.stderr)
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("time:")]
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return seconds, lines[-1] if lines else "", cpu


IMPORTS = "import thinkhead_native.run, thinkhead_native.head, thinkhead_native.face.video"
OLD_IMPORTS = (
    "import sys; sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]; "
    "sys.path.insert(0, sys.argv[1]); " + IMPORTS
)


WARM = """
import json, resource, sys, time
from thinkhead_native.head import TalkingHead
def cpu():  # this process (llvmpipe's threads too) and its waited-for children (ffmpeg)
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime
out = {}
ENC = dict(encoder=ENCODER) if ENCODER else {}
with TalkingHead() as head:
    for face in FACES:
        head.prepare(face, **ENC)
        head.write_video(head.say("Warm up."), sys.argv[-1], face=face, **ENC)
    for face in FACES:
        best, cpus = None, []
        for _ in range(4):
            time.sleep(PAUSE)
            t, c = time.perf_counter(), cpu()
            ahead = getattr(head, "_encoder", None)  # the encoder this video uses
            u = head.say(TEXT)
            head.write_video(u, sys.argv[-1], face=face, **ENC)
            w = time.perf_counter() - t
            if getattr(ahead, "proc", None) is not None:
                ahead.proc.wait()  # its ffmpeg counted whole (start and exit), whenever they ran
            cpus.append(cpu() - c)
            if best is None or w < best[0]:
                best = (w, ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in u.seconds.items()))
        out[face] = (*best, sorted(cpus)[len(cpus) // 2])
print(json.dumps(out))
""".replace("TEXT", repr(TEXT))


def warm_script(encoder: str | None, faces, pause: float) -> str:
    return WARM.replace("ENCODER", repr(encoder)).replace("FACES", repr(tuple(faces))).replace("PAUSE", repr(pause))


def warm(old: str | None, rounds: int, out: str, faces=("mask", "head"), pause: float = 0.0) -> None:
    """old None: the encoders paired (ffmpeg "before", av "after") in this checkout."""
    got: dict = {}
    for _ in range(rounds):
        for which, prefix in (("before", OLD_IMPORTS.replace(IMPORTS, "")), ("after", "")):
            if old is None:
                code = warm_script("ffmpeg" if which == "before" else "av", faces, pause)
                cmd = [sys.executable, "-c", code, out]
            else:
                cmd = [sys.executable, "-c", prefix + warm_script(None, faces, pause), old, out]
            res = subprocess.run(cmd, capture_output=True, text=True, check=True)
            for face, (seconds, stages, cpu) in json.loads(res.stdout.splitlines()[-1]).items():
                print(f"{face:5s} {which:6s} warm {seconds:.3f} s, CPU {cpu * 1e3:.0f} ms   {stages}")
                got.setdefault((face, which), []).append((seconds, cpu))
    for (face, which), v in sorted(got.items()):
        walls, cpus = sorted(x[0] for x in v), sorted(x[1] for x in v)
        print(
            f"{face:5s} {which:6s} warm: median of the rounds' bests {walls[len(walls) // 2]:.3f} s, best "
            f"{walls[0]:.3f} s; CPU a video (process + ffmpeg, median) {cpus[len(cpus) // 2] * 1e3:.0f} ms"
        )


def cpu_seconds(cmd) -> float:
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def imports(old: str | None, n: int) -> None:
    """old None: the imports without ("before") and with ("after") PyAV's."""
    times: dict = {"before": [], "after": []}
    for _ in range(n):
        if old is None:
            times["before"].append(cpu_seconds([sys.executable, "-c", IMPORTS]))
            times["after"].append(cpu_seconds([sys.executable, "-c", IMPORTS + ", av"]))
            continue
        times["before"].append(cpu_seconds([sys.executable, "-c", OLD_IMPORTS, old]))
        times["after"].append(cpu_seconds([sys.executable, "-c", IMPORTS]))
    for which, v in times.items():
        v.sort()
        print(f"{which:6s} imports CPU: min {v[0] * 1e3:.0f} ms, median {v[len(v) // 2] * 1e3:.0f} ms ({n} runs)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old", nargs="?", help="the old tree's python/ directory")
    ap.add_argument("--encoders", action="store_true", help="pair --encoder ffmpeg and --encoder av instead")
    ap.add_argument("--face", choices=("head", "mask"), help="only this face (default both)")
    ap.add_argument("--pause", type=float, default=0.0, help="with --warm: seconds before each sentence")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("-o", default="/tmp/cold_pair.mp4")
    ap.add_argument("--imports", type=int, metavar="N", help="pair the imports' CPU time instead, N runs each")
    ap.add_argument("--warm", type=int, metavar="N", help="pair the warm path instead, N rounds")
    args = ap.parse_args()
    if (args.old is None) == (not args.encoders):
        ap.error("give the old tree's python/ directory or --encoders (not both)")
    faces = (args.face,) if args.face else ("head", "mask")
    for tree in filter(None, (args.old, REPO / "python")):
        compileall.compile_dir(tree, quiet=1)  # neither side compiles its modules while timed
    if args.warm:
        warm(args.old, args.warm, args.o, faces[::-1], args.pause)
        return
    if args.imports:
        imports(args.old, args.imports)
        return
    become_subreaper()
    runs: dict = {}
    run = [sys.executable, "-m", "thinkhead_native.run"]
    pair = (
        (("before", run + ["--encoder", "ffmpeg"]), ("after", run + ["--encoder", "av"]))
        if args.encoders
        else (("before", [sys.executable, "-c", OLD, args.old]), ("after", run))
    )
    for _ in range(args.rounds):
        for face in faces:
            for which, head in pair:
                runs.setdefault((face, which), []).append(wall(head + [TEXT, "-o", args.o, "--face", face]))
    for (face, which), got in sorted(runs.items()):
        got.sort()
        s, line, _ = got[len(got) // 2]
        cpu = sorted(g[2] for g in got)[len(got) // 2]
        print(
            f"{face:5s} {which:6s} wall median {s:.3f} s, best {got[0][0]:.3f} s ({len(got)} runs), "
            f"CPU median {cpu:.3f} s   median's {line}"
        )


if __name__ == "__main__":
    main()
