"""Text to finished video, stage by stage, on the shipped database with Festival kept warm.

- the generator on the shipped database (10 s of speech, dp) against its numpy reference;
- one sentence: TTS (Festival warm), motion (generator + 25 fps + face points), rendering
  (640x480, OSMesa), encoding (H.264 + AAC, the default encoder), and the whole of it end to end; espeak-ng
  + forced alignment (pocketsphinx) as the other TTS path;
- text to first frame with Festival warm (`TalkingHead.stream`: the first sentence's sound,
  motion and first rendered frame), and the motion's share of it; motion to the first frame
  when phones arrive one by one (`MotionStream`);
- the warm object's cost per sentence beyond Festival's own synthesis (`say` - `synthesize`);
- peak memory (ru_maxrss) of a warm process, measured in a fresh subprocess so that this
  benchmark's own arrays do not count, and Festival's own peak (VmHWM);
- long input: a paragraph of several minutes through `TalkingHead.stream` in a subprocess,
  ru_maxrss after the first sentence and after the last (bounded memory: the two stay close).

    python bench/run.py --only pipeline      # or: python bench/bench_pipeline.py
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import _util  # noqa: E402
from _util import best_of, best_time  # noqa: E402

SENTENCE = "Please put the red ball on the table by the window."
SHORT = "Bin blue at f two now."
PARAGRAPH = [
    "The history of the talking head begins with simple cartoons.",
    "Early systems moved the jaw with the loudness of the voice.",
    "Later work used recordings of real faces to learn how the lips move.",
    "Each sound of speech shapes the mouth in its own way.",
    "A database of short pieces of motion can be joined to make new sentences.",
    "The pieces are chosen so that they fit the timing of the new speech.",
    "Then they are stretched in time and blended where they overlap.",
    "The result is a smooth path through the space of face shapes.",
    "Place the green box at the end of the shelf please.",
    "Set white with p seven soon.",
    "Lay red by j nine again.",
    "Nobody knows how long the meeting will last this afternoon.",
]
MB = 1024.0  # ru_maxrss is in KiB on Linux


def _rss_mb() -> float:
    """Peak resident memory of this process so far (ru_maxrss). The probes run as a
    grandchild (see _probe): Linux carries ru_maxrss over an exec, so a child exec'd straight
    from this benchmark would report the benchmark's own peak."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / MB


def _hwm_mb(pid) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / MB
    except OSError:
        return None
    return None


def _row(name, value, unit="s", id=None, **extra):
    r = {"name": name, "value": value, "unit": unit, **extra}
    if id:
        r["id"] = id
    return r


def _paragraph(sentences: int) -> str:
    return " ".join(PARAGRAPH[i % len(PARAGRAPH)] for i in range(sentences))


# -- subprocess probes (fresh processes: nothing of the benchmark counts) ---------------------------


def probe_warm() -> dict:
    """A warm process: database, generator, Festival, renderer; one sentence to video."""
    base = _rss_mb()
    from thinkhead_native.head import TalkingHead

    with TalkingHead() as head:
        loaded = _rss_mb()
        utt = head.say(SENTENCE)
        spoken = _rss_mb()
        with tempfile.TemporaryDirectory() as tmp:
            head.write_video(utt, Path(tmp) / "a.mp4")
        return {
            "python_numpy_mb": base,
            "loaded_mb": loaded,
            "after_say_mb": spoken,
            "after_video_mb": _rss_mb(),
            "festival_hwm_mb": _hwm_mb(head.tts.pid),
        }


def probe_long(sentences: int) -> dict:
    """A paragraph through TalkingHead.stream, frames (face points at 25 fps) made and dropped."""
    from thinkhead_native.head import TalkingHead

    text = _paragraph(sentences)
    with TalkingHead() as head:
        head.tts.synthesize_sentence("Warm up.")
        t0 = time.perf_counter()
        rss, audio, frames, first = [], 0.0, 0, None
        for part in head.stream(text, fps=25.0, points=True):
            audio += part.utterance.duration
            frames += len(part.frames)
            if first is None:
                first = time.perf_counter() - t0
            rss.append(_rss_mb())
        total = time.perf_counter() - t0
    return {
        "sentences": len(rss),
        "audio_s": audio,
        "frames": frames,
        "rss_first_mb": rss[0],
        "rss_last_mb": rss[-1],
        "rss_max_growth_mb": rss[-1] - rss[0],
        "seconds": total,
        "first_sentence_s": first,
        "chars": len(text),
    }


def _vmrss_mb(pid) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / MB
    except OSError:
        return None
    return None


def probe_videos(sentences: int, face: str = "head") -> dict:
    """`sentences` sentences, each said and written as an MP4 by `write_video` in one warm
    process: this process's resident memory (VmRSS) and peak (ru_maxrss) after the first and
    after the last, and Festival's resident memory (its process is restarted past a limit)."""
    from thinkhead_native.head import TalkingHead

    with TalkingHead() as head, tempfile.TemporaryDirectory() as tmp:
        rss, peak, fest, t0 = [], [], [], time.perf_counter()
        for i in range(sentences):
            utt = head.say(PARAGRAPH[i % len(PARAGRAPH)])
            head.write_video(utt, Path(tmp) / "v.mp4", face=face)
            del utt
            rss.append(_vmrss_mb(os.getpid()))
            peak.append(_rss_mb())
            fest.append(_vmrss_mb(head.tts.pid))
        return {
            "sentences": sentences,
            "face": face,
            "seconds": time.perf_counter() - t0,
            "rss_first_mb": rss[0],
            "rss_last_mb": rss[-1],
            "rss_max_mb": max(rss),
            "peak_first_mb": peak[0],
            "peak_last_mb": peak[-1],
            "festival_first_mb": fest[0],
            "festival_max_mb": max(f for f in fest if f is not None),
            "festival_last_mb": fest[-1],
        }


def _probe(kind: str, *args) -> dict | None:
    # sh forks the probe (the command is not its last), so the probe starts with a fresh
    # ru_maxrss instead of inheriting this process's peak across the exec.
    cmd = ["sh", "-c", '"$@"; exit $?', "sh", sys.executable, __file__, f"--probe-{kind}", *map(str, args)]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=HERE, timeout=900)
    if res.returncode != 0:
        print(f"bench_pipeline: the {kind} probe failed: {res.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        return None
    return json.loads(res.stdout.strip().splitlines()[-1])


# -- in-process measurements -----------------------------------------------------------------------


def _generator_rows(db) -> list[dict]:
    sys.path.insert(0, str(HERE.parent / "tests"))
    from bench_generator import utterance
    from free_text_timing import load as free_text

    from thinkhead_native.motion import generator as G
    from thinkhead_native.reference import baselines as V
    from thinkhead_native.reference import generator as R

    rows = []
    ref_ix = R.Index(db)
    # free text: bench/free_text.json (bench/free_text_timing.py: the free-text sample through
    # Festival, 11.2 s, most phones served by monophones or stand-ins), beside the GRID-like one.
    free = free_text()
    for label, timing, options, rid in [
        ("10 s (default options)", utterance(10.0, 3), {}, "motion_10s_shipped"),
        (f"free text {free[-1][2]:.1f} s (default options)", free, {}, "motion_free_text_shipped"),
        ("one minute (default options)", utterance(60.0, 1), {}, None),
        ("10 s", utterance(10.0, 3), {"selection": "dp"}, None),
        ("10 s, c0", utterance(10.0, 3), {"selection": "original", "warp": "c0"}, None),
    ]:
        g = G.Generator(db, **options)
        ids, b = G.parse_timing(timing)
        cpp = best_time(lambda: g.generate_arrays(ids, b))
        w = g.model_weight

        def numpy_side(gen=V.generate):
            gen(ref_ix, ids, b, g.substitute, g.options, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE)
            if w > 0:  # the learned model's numpy twin, blended in as the C++ side does
                g.model.predict_arrays(ids, b)

        num = best_time(numpy_side, repeat=3)
        loop = best_time(lambda: numpy_side(R.generate), repeat=1, min_time=0.0)
        sel = g.options.selection.name + (f" k={g.options.k}" if g.options.selection.name == "kbest" else "")
        sel += f" + model {w:g}" if w > 0 else ""
        r = {"name": f"generator {sel}, {label}, shipped db, {len(ids)} phones", "cpp_s": cpp, "numpy_s": num}
        r["loop_s"] = loop
        if rid:
            r["id"] = rid
        rows.append(r)
    return rows


def _summary_stages(stderr: str) -> str:
    for line in stderr.splitlines():
        if line.startswith("time: "):
            return line[len("time: ") :]
    return "no summary line"


def cold_run(face: str, out: Path, repeat: int = 3) -> tuple[float, str]:
    """Best wall time of `python -m thinkhead_native.run SHORT -o OUT --face FACE` in a fresh
    process on every CPU (as a user runs it: Festival's start overlaps the set-up only with a
    second core), and its summary line."""
    cpus = set(range(os.cpu_count() or 1))
    best, line = float("inf"), ""
    for _ in range(1 if _util.QUICK else repeat):
        t0 = time.perf_counter()
        res = subprocess.run(
            [sys.executable, "-m", "thinkhead_native.run", SHORT, "-o", str(out), "--face", face],
            capture_output=True,
            text=True,
            preexec_fn=(lambda: os.sched_setaffinity(0, cpus)) if hasattr(os, "sched_setaffinity") else None,
        )
        wall = time.perf_counter() - t0
        if res.returncode != 0:
            return float("nan"), res.stderr.strip()[-200:]
        if wall < best:
            best, line = wall, _summary_stages(res.stderr)
    return best, line


#: The warm path as a user's own process has it (every CPU: llvmpipe's threads and x264's beside
#: the drawing), set up once, then one sentence to an MP4 `rounds` times; prints the best
#: wall time and that round's stages as JSON.
WARM_SCRIPT = """
import json, sys, time
from thinkhead_native.head import TalkingHead
face, out, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
with TalkingHead() as head:
    head.prepare(face)
    head.write_video(head.say("Set up."), out, face=face)  # the first video's one-time costs
    best = (float("inf"), {})
    for _ in range(rounds):
        t0 = time.perf_counter()
        u = head.say(sys.argv[4])
        head.write_video(u, out, face=face)
        best = min(best, (time.perf_counter() - t0, dict(u.seconds)), key=lambda b: b[0])
print(json.dumps({"wall": best[0], "seconds": best[1]}))
"""


def warm_run(face: str, out: Path, rounds: int = 5) -> tuple[float, str]:
    """Best wall time of say + write_video of SHORT in a warm process on every CPU, and its stages."""
    cpus = set(range(os.cpu_count() or 1))
    res = subprocess.run(
        [sys.executable, "-c", WARM_SCRIPT, face, str(out), str(1 if _util.QUICK else rounds), SHORT],
        capture_output=True,
        text=True,
        preexec_fn=(lambda: os.sched_setaffinity(0, cpus)) if hasattr(os, "sched_setaffinity") else None,
    )
    if res.returncode != 0:
        return float("nan"), res.stderr.strip()[-200:]
    got = json.loads(res.stdout.strip().splitlines()[-1])
    return got["wall"], ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in got["seconds"].items())


def _head_rows(head, tmp: Path, fps: float, size) -> list[dict]:
    """The whole head: retargeting (fast path against the frame-by-frame oracle), drawing
    against the mask, the one-time set-up, and the warm and cold paths of one sentence."""
    from thinkhead_native.face.head.asset import load_head_asset
    from thinkhead_native.face.head.retarget import Retargeter

    rows = []
    t_setup, _ = best_of(lambda: Retargeter(load_head_asset())._linear_maps(), 3)
    _, rt, rest = head.head_model()
    utt = head.say(SHORT)
    deltas = rt.displacements(utt.motion.points(fps), rest)
    n = len(deltas)
    fast = best_time(lambda: rt.combined_frames(deltas)) / n
    oracle = best_time(lambda: [rt.frame(d, "combined") for d in deltas[:8]], repeat=3) / 8
    rows.append(
        {
            "name": f"head retargeting per frame: C++ weights + linear maps, vs frame-by-frame scipy ({n} frames)",
            "cpp_s": fast,
            "numpy_s": oracle,
            "id": "retarget_frame",
        }
    )
    hr, mask = head.head_renderer(size), head.renderer(size)
    verts = [v for v, _ in head.head_frames_vertices(utt, fps)]
    pts = utt.motion.points(fps)
    buf = np.empty((size[1], size[0], 3), np.uint8)
    t_head = t_mask = float("inf")
    for _ in range(1 if _util.QUICK else 4):  # in turns, so that a busy moment does not pick one side
        t_head = min(t_head, best_time(lambda: [hr.render(v, out=buf) for v in verts], repeat=2) / n)
        t_mask = min(t_mask, best_time(lambda: [mask.render(p, out=buf) for p in pts], repeat=2) / n)
    rows += [
        _row(f"head renderer, render+readback {size[0]}x{size[1]} (fps)", 1.0 / t_head, "fps", id="head_fps"),
        _row("  mask renderer, the same frames (fps)", 1.0 / t_mask, "fps", id="mask_fps"),
        _row("head asset + retargeter + cached maps, set-up in a warm process", t_setup, id="head_setup"),
    ]
    for face in ("head", "mask"):

        def warm():
            u = head.say(SHORT)
            head.write_video(u, tmp / f"w-{face}.mp4", fps=fps, size=size, face=face)
            return u.seconds

        t, secs = best_of(warm, 3)
        stages = ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in secs.items())
        rows.append(_row(f"warm path, {face}, this process (1 CPU): say + write_video of {SHORT!r} ({stages})", t))
        # The same after a pause, as between a user's sentences: the ffmpeg that the last video
        # started for the next one (TalkingHead.encoder_ahead) has loaded by then.
        best = float("inf")
        for _ in range(1 if _util.QUICK else 3):
            time.sleep(0.3)
            t0 = time.perf_counter()
            warm()
            best = min(best, time.perf_counter() - t0)
        rows.append(_row(f"  the same after a 0.3 s pause (ffmpeg started ahead, loaded), {face}", best))
    for face in ("head", "mask"):
        t, line = warm_run(face, tmp / f"wp-{face}.mp4")
        rows.append(_row(f"warm path, {face}: a warm process, wall, 2 CPUs ({line})", t, id=f"warm_{face}"))
    for face in ("head", "mask"):
        t, line = cold_run(face, tmp / f"c-{face}.mp4")
        rows.append(
            _row(f"cold path, {face}: python -m thinkhead_native.run, wall, 2 CPUs ({line})", t, id=f"cold_{face}")
        )
    return rows


def run() -> list[dict]:
    from thinkhead_native.face.video import VideoWriter, default_backend
    from thinkhead_native.head import TalkingHead
    from thinkhead_native.motion.database import default_database_path
    from thinkhead_native.motion.stream import MotionStream
    from thinkhead_native.speech import tts as tts_mod

    if not default_database_path().exists():
        return [_row("pipeline: skipped (no shipped database)", None, "")]
    rows: list[dict] = []
    fps, size = 25.0, (640, 480)
    head = TalkingHead()
    try:
        rows += _generator_rows(head.db)
        if shutil.which("festival") is None:
            return rows + [_row("pipeline: Festival not installed, TTS stages skipped", None, "")]
        tts = head.tts
        tts.synthesize_sentence("Warm up.")  # the process is started and its voice loaded once
        r = head.renderer(size)
        buf = np.empty((size[1], size[0], 3), np.uint8)
        r.render(head.db.mean.reshape(-1, 3), out=buf)

        # One sentence, stage by stage.
        t_tts, speech = best_of(lambda: tts.synthesize_sentence(SENTENCE))
        gen = head.generator
        t_gen = best_time(lambda: gen.generate(speech.timing))
        motion = gen.generate(speech.timing)
        t_fps = best_time(lambda: motion.points(fps))
        pts = motion.points(fps)

        def render_all():
            return [r.render(p, out=np.empty_like(buf)) for p in pts]

        t_render, frames = best_of(render_all, 3)
        tmp = tempfile.TemporaryDirectory()
        wav = Path(tmp.name) / "s.wav"
        speech.write_wav(wav)

        def encode():
            with VideoWriter(Path(tmp.name) / "s.mp4", size[0], size[1], fps, audio_wav=wav) as vw:
                for f in frames:
                    vw.write(f)

        t_enc, _ = best_of(encode, 3)

        def end_to_end():
            utt = head.say(SENTENCE)
            head.write_video(utt, Path(tmp.name) / "e.mp4", fps=fps, size=size)

        t_e2e, _ = best_of(end_to_end, 3)
        n, dur = len(frames), speech.duration
        what = f"one sentence ({dur:.2f} s of speech, {n} frames at {fps:g} fps, {size[0]}x{size[1]})"
        rows += [
            _row(f"text to video, {what}: TTS (Festival warm)", t_tts, id="stage_tts"),
            _row("  motion: generator (300 Hz PCs)", t_gen, id="stage_motion"),
            _row("  motion: 25 fps + face points", t_fps, id="stage_points"),
            _row(f"  rendering ({n / t_render:.0f} fps)", t_render, id="stage_render"),
            _row(f"  encoding (H.264 + AAC, mux; encoder {default_backend()})", t_enc, id="stage_encode"),
            _row("  sum of the stages", t_tts + t_gen + t_fps + t_render + t_enc),
            _row("  end to end (say + write_video)", t_e2e, id="text_to_video"),
            _row("  real-time factor (speech seconds / end-to-end seconds)", dur / t_e2e, "x"),
        ]

        rows += _head_rows(head, Path(tmp.name), fps, size)

        # espeak-ng + forced alignment.
        if shutil.which("espeak-ng"):
            try:
                es = tts_mod.Espeak("en")
                t_es, (samples, rate) = best_of(lambda: es.synthesize_audio(SENTENCE), 3)
                t_al, _ = best_of(lambda: tts_mod._aligned(samples, rate, SENTENCE, "bench"), 2)
                rows += [
                    _row("  espeak-ng synthesis (instead of Festival)", t_es, id="stage_espeak"),
                    _row("  forced alignment of its audio (pocketsphinx)", t_al, id="stage_alignment"),
                ]
            except Exception as exc:  # pocketsphinx missing, say
                rows.append(_row(f"  espeak-ng + alignment: skipped ({type(exc).__name__}: {exc})", None, ""))

        # Text to first frame, Festival warm: the first sentence's sound and motion, its first frame.
        text = f"{SHORT} {SENTENCE} {PARAGRAPH[0]}"

        def first_frame():
            t0 = time.perf_counter()
            parts = head.stream(text, fps=fps, points=True)
            part = next(parts)
            t1 = time.perf_counter()
            r.render(part.frames[0], out=buf)
            t2 = time.perf_counter()
            parts.close()
            return t1 - t0, t2 - t1, part.utterance.seconds

        best = None
        for _ in range(1 if _util.QUICK else 7):
            a, b, secs = first_frame()
            if best is None or a + b < best[0] + best[1]:
                best = (a, b, secs)
        a, b, secs = best
        short_speech = tts.synthesize_sentence(SHORT)
        t_motion = best_time(lambda: gen.generate(short_speech.timing).points(fps))
        rows += [
            _row(f"text to first frame ({SHORT!r} first of 3 sentences, Festival warm)", a + b, id="first_frame"),
            _row("  TTS of the first sentence", secs.get("tts"), id="first_frame_tts"),
            _row("  face motion of the first sentence (generator + 25 fps points)", t_motion, id="first_frame_motion"),
            _row("  first frame rendered", b, id="first_frame_render"),
        ]
        # Phones one by one (an aligner or a recogniser): motion until the first frame is out.
        timing = list(short_speech.timing)

        def live():
            s = MotionStream(head, fps=fps, points=True)
            for i, (ph, st, en) in enumerate(timing):
                if len(s.push(ph, st, en)):
                    return i + 1
            return len(timing)

        t_live = best_time(live)
        rows.append(
            _row(
                f"  phone by phone: motion to the first frame (after {live()} of {len(timing)} phones)",
                t_live,
                id="stream_first_frame_motion",
            )
        )

        def stream_all():
            s = MotionStream(head, fps=fps)
            for ph, st, en in timing:
                s.push(ph, st, en)
            s.finish()

        rows.append(
            _row(
                f"  phone by phone: the whole sentence streamed ({len(timing)} pushes)",
                best_time(stream_all),
                id="stream_sentence",
            )
        )

        # The warm object's cost per sentence beyond Festival's own synthesis.
        t_syn, _ = best_of(lambda: tts.synthesize(SENTENCE), 7)
        t_say, utt = best_of(lambda: head.say(SENTENCE), 7)
        # What say() adds to the synthesis, measured directly (the difference of two Festival
        # timings is mostly Festival's own jitter): motion, the wav for the video, the Utterance.
        t_extra = best_time(lambda: head._from_speech(speech, {}))
        rows += [
            _row("warm object: say(sentence)", t_say, id="say"),
            _row("  Festival's own synthesize(sentence)", t_syn),
            _row("  cost per sentence beyond Festival (motion + wav + Utterance)", t_extra, id="say_overhead"),
        ]
        tmp.cleanup()
    finally:
        head.close()

    warm = _probe("warm")
    if warm:
        rows += [
            _row(
                "peak memory (ru_maxrss) of a warm process after one video", warm["after_video_mb"], "MB", id="rss_warm"
            ),
            _row("  python + numpy alone", warm["python_numpy_mb"], "MB"),
            _row("  database + generator loaded", warm["loaded_mb"], "MB"),
            _row("  after one say()", warm["after_say_mb"], "MB"),
            _row("  Festival's own process (VmHWM)", warm["festival_hwm_mb"], "MB"),
        ]
    n = 6 if _util.QUICK else 72
    long = _probe("long", n)
    if long:
        rows += [
            _row(
                f"long input: {long['sentences']} sentences, {long['audio_s'] / 60:.1f} min of speech, "
                f"{long['frames']} frames",
                long["seconds"],
                id="long_seconds",
            ),
            _row("  ru_maxrss after the first sentence", long["rss_first_mb"], "MB", id="rss_long_first"),
            _row(f"  ru_maxrss after all {long['sentences']}", long["rss_last_mb"], "MB", id="rss_long_last"),
            _row(
                "  real-time factor (speech s / wall s, TTS + motion + points)", long["audio_s"] / long["seconds"], "x"
            ),
        ]
    return rows


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--probe-warm":
        print(json.dumps(probe_warm()))
    elif len(sys.argv) > 1 and sys.argv[1] == "--probe-videos":
        print(json.dumps(probe_videos(int(sys.argv[2]), *sys.argv[3:4])))
    elif len(sys.argv) > 1 and sys.argv[1] == "--probe-long":
        print(json.dumps(probe_long(int(sys.argv[2]))))
    else:
        _util.report(run())
