"""Where a warm sentence's time goes, thread by thread: one warm process, `say` + `write_video`
of one sentence a round, and for each round its wall time, the CPU time of each thread of this
process (the main thread: retargeting, life, Python and llvmpipe's vertex stage; llvmpipe's
rasteriser threads; the frames' writer: I420 conversion and the pipe), the CPU of its ffmpeg
before the video (its start, ahead) and during it, and when the drawing started and ended.

    OPENBLAS_NUM_THREADS=1 nice -n 10 .venv/bin/python bench/warm_timeline.py [--face head] [--rounds 3] [--encoder av]

With --encoder av (the default) there is no ffmpeg: libavcodec's work shows up in the frames'
writer thread (x264 on it) and the sound's thread ("video-audio").

Without OPENBLAS_NUM_THREADS the OpenBLAS threads show up as threads of their own (named
"python" like the main one). Linux only (/proc/<pid>/task/*/schedstat). Not part of bench/run.py.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path


def thread_cpu(pid: int | None) -> dict:
    """{(thread name, tid): CPU seconds} of a process's threads, from schedstat (ns)."""
    out: dict = {}
    if pid is None:
        return out
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            name = Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip()
            run_ns = int(Path(f"/proc/{pid}/task/{tid}/schedstat").read_text().split()[0])
        except (OSError, ValueError, IndexError):
            continue
        out[(name, int(tid))] = run_ns / 1e9
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--face", default="head", choices=("head", "mask"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--pause", type=float, default=0.3, help="seconds between sentences (default 0.3)")
    ap.add_argument("--text", default="Bin blue at f two now.")
    ap.add_argument("--encoder", choices=("av", "ffmpeg"), default="av")
    args = ap.parse_args()

    from thinkhead_native.face import video
    from thinkhead_native.head import TalkingHead

    events: list = []  # (what, start, end) in perf_counter seconds
    writer_cpu = [0.0]
    write = video.VideoWriter.write

    def timed_write(self, frame):  # on the writer thread: its own CPU time, per frame
        c = time.thread_time()
        write(self, frame)
        writer_cpu[0] += time.thread_time() - c

    video.VideoWriter.write = timed_write
    me, main_tid = os.getpid(), threading.get_native_id()
    with TalkingHead() as head, tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "v.mp4"
        head.prepare(args.face, encoder=args.encoder)
        head.write_video(head.say("Set up."), out, face=args.face, encoder=args.encoder)  # one-time costs
        r = head.head_renderer() if args.face == "head" else head.renderer()
        render = r.render

        def timed_render(*a, **k):
            t = time.perf_counter()
            try:
                return render(*a, **k)
            finally:
                events.append(("draw", t, time.perf_counter()))

        r.render = timed_render
        for n in range(args.rounds):
            time.sleep(args.pause)
            events.clear()
            writer_cpu[0] = 0.0
            encoder = head._encoder
            ff_pid = encoder.proc.pid if encoder is not None and encoder.proc is not None else None
            ff0, self0 = thread_cpu(ff_pid), thread_cpu(me)
            t0 = time.perf_counter()
            utt = head.say(args.text)
            t1 = time.perf_counter()
            head.write_video(utt, out, face=args.face, encoder=args.encoder)
            t2 = time.perf_counter()
            ff1, self1 = thread_cpu(ff_pid), thread_cpu(me)
            per: dict = {}
            for key, v in self1.items():
                name = "main" if key[1] == main_tid else key[0]
                per[name] = per.get(name, 0.0) + v - self0.get(key, 0.0)
            draws = [e for e in events if e[0] == "draw"]
            print(
                f"round {n}: wall {(t2 - t0) * 1e3:.0f} ms (say {(t1 - t0) * 1e3:.0f} ms), load "
                f"{os.getloadavg()[0]:.1f}; stages "
                + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in utt.seconds.items())
            )
            threads = ", ".join(f"{k} {v * 1e3:.0f}" for k, v in sorted(per.items(), key=lambda x: -x[1]) if v > 5e-4)
            print(f"  CPU ms of this process's threads: {threads} (the frames' writer {writer_cpu[0] * 1e3:.0f})")
            print(
                f"  ffmpeg's CPU: {sum(ff0.values()) * 1e3:.0f} ms before the video (its start, ahead), "
                f"{(sum(ff1.values()) - sum(ff0.values())) * 1e3:.0f} ms during it"
            )
            if draws:
                busy = sum(b - a for _, a, b in draws)
                first, last = draws[0][1] - t0, draws[-1][2] - t0
                print(
                    f"  {len(draws)} frames drawn from {first * 1e3:.0f} to {last * 1e3:.0f} ms, "
                    f"{busy / len(draws) * 1e3:.2f} ms a frame; between draws (retargeting, life, waits) "
                    f"{(last - first - busy) * 1e3:.0f} ms; after the last {(t2 - t0 - last) * 1e3:.0f} ms"
                )


if __name__ == "__main__":
    main()
