"""Text to a video of the talking face.

    python -m thinkhead_native.run "Bin blue at f two now." -o hello.mp4
    echo "Hello there." | python -m thinkhead_native.run -o hello.mp4
    python -m thinkhead_native.run --timing utt.seg --audio utt.wav -o utt.mp4
    python -m thinkhead_native.run --audio me.wav --text "what I said" -o me.mp4
    python -m thinkhead_native.run "Hello." --export-glb hello.glb --export-fap hello.fap

Festival speaks the text (voices kal and slt) and gives each phone's timing; espeak-ng
(--tts espeak) gives none, so its sound is force-aligned. A timing file (Festival .seg,
HTK/MOCHA .lab, Praat TextGrid, MBROLA .pho, JSON) with its sound can replace the TTS,
and so can a recording of a person with its transcript. The phones drive the motion
database (the shipped one unless --db): unit selection blended with the learned
sliding-window model in the database's .swm file at --w-model (default 0.6; 0: unit
selection alone, as for a database without a model file), raised to 0.8 for the phones the
database serves without context, by a monophone or a stand-in (--model-gate, default 0.5 of
the way to 1; 0: the constant weight); where two monophones the database spliced meet,
unit selection's step is spread as a smooth offset into both sides (--join-mode, default 1;
0: the step). The face is rendered offscreen
(OSMesa): the whole CC0 head retargeted from the motion (--face head, the default) or the
database's own face mesh with the speaker's texture (--face mask); it is muxed with the
speech into an H.264/AAC MP4, or played live in a window (--window).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import logging
import os
import sys
import time
from pathlib import Path

from .cli import ArgumentParser, frame_rate, main_guard, video_size
from .errors import InputError, UsageError
from .files import all_or_nothing, check_distinct, check_output_path

_IMPORTED = time.perf_counter()
#: True when this module runs as the command (`python -m`), which leaves right after `main`.
_EXITS_AFTER_MAIN = False

#: The generator options run takes as flags (GeneratorOptions fields; evaluate takes them all).
RUN_OPTIONS = (
    "selection",
    "warp",
    "k",
    "smooth_hz",
    "max_level",
    "context_cost",
    "w_context",
    "w_model",
    "model_gate",
    "join_mode",
)
EXPORTS = {
    "glb": "glTF 2.0 binary of the whole head: textured meshes, 52 ARKit morph targets, animated",
    "glb-pcs": "glTF 2.0 binary of the database's face mesh, one morph target per PC (exact)",
    "fap": "MPEG-4 facial animation parameters (.fap), with FAP 1 visemes",
    "blendshapes": "per-frame ARKit blendshape weights (.csv or .json; your --description's shapes if given)",
    "csv": "face points and PC trajectories as CSV (FILE and FILE's stem + .pcs.csv)",
    "wav": "the speech as a 16-bit PCM WAV",
    "timing": "phones, words and Oculus visemes with times, TalkingHead's speakAudio fields (.json)",
    "textgrid": "phones and words as a Praat TextGrid",
}
#: run's flag name -> export_all's kind.
EXPORT_KIND = {"glb-pcs": "glb_pcs", "timing": "timing_json"}


def parser() -> argparse.ArgumentParser:
    from .head import DEFAULT_FACE, FACES
    from .motion import generator

    p = ArgumentParser(
        prog="python -m thinkhead_native.run", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("text", nargs="?", help="text to say (default: standard input)")
    p.add_argument(
        "-o", "--output", help="output video (.mp4); default thinkhead.mp4 unless only exporting or playing in a window"
    )
    src = p.add_argument_group("speech source")
    src.add_argument("--tts", choices=["festival", "espeak"], default="festival", help="TTS engine")
    src.add_argument("--voice", default=None, help="Festival voice kal (default) or slt; espeak voice name")
    src.add_argument("--timing", help="phone timing file to use instead of TTS (needs --audio)")
    src.add_argument("--audio", help="speech wav: with --timing, its sound; with --text, a recording to align")
    src.add_argument("--text", dest="transcript", help="transcript of the --audio recording")
    mot = p.add_argument_group("motion")
    mot.add_argument("--db", help="motion database (default: the shipped GRID s1 database)")
    generator.add_option_flags(mot, RUN_OPTIONS)
    life = p.add_argument_group("life (blinks, gaze, head motion; docs/life.md)")
    life.add_argument(
        "--life",
        default="on",
        metavar="PARTS",
        help="on (default), off, or a comma list of blink,gaze,head: the parts to generate",
    )
    life.add_argument("--no-blink", action="store_true", help="no blinks (same as leaving blink out of --life)")
    life.add_argument("--no-head-motion", action="store_true", help="the head stays still")
    life.add_argument("--seed", type=int, default=0, help="seed of the blinks, gaze and head motion (default 0)")
    out = p.add_argument_group("output")
    out.add_argument("--fps", type=frame_rate, default=25.0, help="frames per second (default 25)")
    out.add_argument("--size", type=video_size, default=(640, 480), help="video size WxH (default 640x480)")
    out.add_argument(
        "--face",
        choices=FACES,
        default=DEFAULT_FACE,
        help="head: the whole CC0 head driven by the motion (default); mask: the database's "
        "own face mesh with the speaker's texture",
    )
    out.add_argument(
        "--no-texture", action="store_true", help="with --face mask: plain skin instead of the speaker's face"
    )
    out.add_argument(
        "--encoding",
        choices=("fast", "small"),
        default="fast",
        help="x264 settings: fast (default: ultrafast, crf 21) or small (veryfast, crf 18: a file about "
        "a third the size, for more CPU)",
    )
    out.add_argument(
        "--encoder",
        choices=("av", "ffmpeg"),
        help="who encodes the video: av (the default when PyAV is installed: libavcodec in this process) "
        "or ffmpeg (an ffmpeg process fed through pipes); the same H.264/AAC MP4",
    )
    out.add_argument("--window", action="store_true", help="play it live in a GLFW window (needs a display)")
    for kind, what in EXPORTS.items():
        out.add_argument(f"--export-{kind}", metavar="FILE", help=what)
    out.add_argument("--description", help="face description file for the FAP and blendshape exports")
    out.add_argument(
        "--fap-expression",
        type=fap_expression,
        metavar="EXPR",
        help="with --export-fap: FAP 2, the MPEG-4 expression (joy, sadness, anger, fear, disgust, surprise; "
        "NAME:0..63 for an intensity, two joined by + to blend them; default neutral)",
    )
    out.add_argument(
        "--glb-correctives",
        type=int,
        default=0,
        metavar="N",
        help="with --export-glb: add N pairs of corrective morph targets after the 52 ARKit ones, "
        "what the 52 leave of the motion (default 0: none)",
    )
    out.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    return p


def fap_expression(text: str):
    """--fap-expression's value: NAME, NAME:INTENSITY, or two of those joined by +."""

    def one(part: str):
        name, _, level = part.strip().partition(":")
        if not level:
            return name
        try:
            return name, int(level)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part!r}: the intensity must be an integer 0..63") from None

    parts = text.split("+")
    if len(parts) > 2:
        raise argparse.ArgumentTypeError(f"{text!r}: at most two expressions (A+B)")
    value = one(parts[0]) if len(parts) == 1 else (one(parts[0]), one(parts[1]))
    from .face.export.fap import expression_fap

    try:
        expression_fap(value)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return value


def _read_text(args) -> str:
    if args.text is not None:
        return args.text
    if sys.stdin is None or sys.stdin.isatty():
        raise UsageError("no text given: pass TEXT or pipe it on standard input")
    data = sys.stdin.buffer.read()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"standard input is not UTF-8 text (byte {exc.start})") from None


def _check_args(args) -> None:
    if args.timing and not args.audio:
        raise UsageError("--timing needs --audio (the sound that goes with the timing)")
    if args.transcript is not None and not args.audio:
        raise UsageError("--text needs --audio (the recording it transcribes)")
    if args.audio and not (args.timing or args.transcript is not None):
        raise UsageError("--audio needs --timing (its phone timing) or --text (its transcript)")
    if (args.timing or args.audio) and args.text is not None:
        raise UsageError("give either TEXT to synthesise or --timing/--audio, not both")
    if args.fap_expression is not None and not args.export_fap:
        raise UsageError("--fap-expression needs --export-fap (it sets that file's FAP 2)")
    if args.glb_correctives < 0:
        raise UsageError(f"--glb-correctives must be 0 or more, got {args.glb_correctives}")
    if args.glb_correctives and not args.export_glb:
        raise UsageError("--glb-correctives needs --export-glb (they are morph targets of that file)")
    if args.output and Path(args.output).suffix.lower() != ".mp4":
        raise UsageError(f"{args.output}: the video output must be an .mp4 file")


def life_options(args):
    from .motion.life_generator import LifeOptions, parse_life

    parts = parse_life(args.life)
    if args.no_blink:
        parts["blink"] = False
    if args.no_head_motion:
        parts["head_motion"] = False
    return LifeOptions(seed=args.seed, **parts)


def _check_files(args, output, exports: dict) -> None:
    """Every output a regular file or a new path, none of them an input or another output."""
    outputs = {"video": output, **{f"--export-{k}": v for k, v in exports.items()}}
    if exports.get("csv"):  # the csv export writes FILE and FILE's stem + .pcs.csv
        csv = Path(exports["csv"])
        outputs["--export-csv (PCs)"] = csv.with_name(csv.stem + ".pcs.csv")
    inputs = {"--timing": args.timing, "--audio": args.audio, "--db": args.db, "--description": args.description}
    check_distinct(inputs, outputs)
    for path in outputs.values():
        if path is not None:
            check_output_path(path)


def _early_args(argv):
    """The few arguments read before the full parser (which imports most of the package)."""
    pre = argparse.ArgumentParser(add_help=False)
    for flag in ("--tts", "--voice", "--timing", "--audio", "-o", "--output"):
        pre.add_argument(flag)
    pre.add_argument("-h", "--help", "--version", action="store_true")
    args = sys.argv[1:] if argv is None else argv
    known, _ = pre.parse_known_args(args)
    known.exports_only = known.output is None and any(str(a).startswith("--export-") for a in args)
    return known


def _festival_voice(known) -> str | None:
    """The Festival voice this run will synthesise with; None if it will not use Festival."""
    if known.help or (known.tts or "festival") != "festival" or known.timing or known.audio:
        return None
    return known.voice or "kal"


def _warm_up_gl(known):
    """Open the software GL (libOSMesa and the LLVM it loads, llvmpipe's one-time set-up) on a
    thread, beside the imports, when this run will render offscreen; the thread, or None."""
    # face.render.context's ENV_VAR and default, without importing the renderer's package here
    backend = os.environ.get("THINKHEAD_GL", "").strip().lower() or "osmesa"
    if known.help or known.exports_only or backend != "osmesa":
        return None
    import threading

    # numpy's import sets and then unsets OPENBLAS_MAIN_FREE in the environment
    # (numpy/core/__init__.py), and Mesa calls getenv while it sets up: the two on different
    # threads made getenv read a freed environment array (a SIGSEGV in about 1 run in 600).
    # So numpy is imported before the thread starts; nothing sets the environment after it.
    import numpy  # noqa: F401

    from . import _render

    thread = threading.Thread(target=_render.osmesa_warm_up, name="gl-warm-up", daemon=True)
    thread.start()
    return thread


@main_guard
def main(argv=None):
    # Festival's start (its own process loading the voice) runs beside the imports, the parsing
    # and the set-up below; the head adopts it in `prepare`, or it is closed on the way out.
    known = _early_args(argv)
    voice = _festival_voice(known)
    starting = None
    if voice is not None:
        from concurrent.futures import ThreadPoolExecutor

        from .speech.tts import Festival

        pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="festival-start")
        starting = pool.submit(Festival, voice)
        pool.shutdown(wait=False)  # the start goes on; nothing else is submitted
    warm = _warm_up_gl(known)  # beside the imports of _main, on the other core
    try:
        return _main(argv, starting, warm)
    finally:
        if starting is not None and not getattr(starting, "adopted", False):
            with contextlib.suppress(Exception):
                starting.result().close()


def _main(argv, starting, warm=None):
    # Imported here, inside the guard: numpy and the C++ core take a moment to load.
    from .head import TalkingHead
    from .motion import generator

    args = parser().parse_args(argv)
    _check_args(args)
    chosen = {k: getattr(args, "export_" + k.replace("-", "_")) for k in EXPORTS}
    exports = {EXPORT_KIND.get(k, k): v for k, v in chosen.items() if v}
    output = args.output or (None if (exports or args.window) else "thinkhead.mp4")
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    if args.quiet:  # the notices of a first run's one-time work (cache.cached_arrays) too
        logging.getLogger("thinkhead_native").setLevel(logging.ERROR)

    _check_files(args, output, exports)
    # The description is read before anything is written (a bad one must not leave a video).
    description = None
    if args.description is not None:
        from .face.export.description import load_description

        description = load_description(args.description)

    voice = args.voice or ("kal" if args.tts == "festival" else "en")
    options = generator.options_from_flags(args)
    with TalkingHead(args.db, voice=voice, tts=args.tts, options=options, life=life_options(args)) as head:
        head.encoder_ahead = False  # one video: no encoder set up for a next one
        video = dict(fps=args.fps, encoding=args.encoding, encoder=args.encoder)
        if warm is not None:
            warm.join()  # the software GL is set up: the renderer's context comes next
        # Festival starts in the background while the head and the renderer are set up.
        if starting is not None and (args.voice or "kal") == head.voice:
            starting.adopted = True  # closed by the head from now on
            head.prepare(args.face if output else None, args.size, tts=starting, **video)
        else:
            head.prepare(args.face if output else None, args.size, tts=not (args.timing or args.audio), **video)
        if _EXITS_AFTER_MAIN:
            # The start-up's objects (modules, the database, the head) live until the exit:
            # kept out of the collections from now on, which are back on for the sentence.
            gc.freeze()
            gc.enable()
        startup = process_seconds()
        if args.timing:
            utt = head.from_timing(args.timing, args.audio)
        elif args.audio:
            utt = head.from_recording(args.audio, args.transcript)
        else:
            utt = head.say(_read_text(args))
        # All or nothing: the video and the exports are renamed into place together, once the
        # last of them is written (a failing export must not leave the video).
        with all_or_nothing():
            if output:
                head.write_video(utt, output, size=args.size, texture=not args.no_texture, face=args.face, **video)
            if exports:
                t1 = time.perf_counter()
                written = head.export(
                    utt,
                    exports,
                    fps=args.fps,
                    description=description,
                    fap_expression=args.fap_expression,
                    glb_correctives=args.glb_correctives,
                )
                utt.seconds["export"] = time.perf_counter() - t1
        if args.window:
            head.play(utt, fps=args.fps, size=args.size, face=args.face)
        s = utt.summary(args.fps)
        if _EXITS_AFTER_MAIN:  # the process exits next: no waiting for Festival to be gone
            head.close(wait=False)
    total = process_seconds()
    if output:
        say(f"wrote {output}")
    for kind, path in written.items() if exports else []:
        say(f"wrote {path} ({kind})")
    say(
        f"{s['duration_s']:.2f} s of speech, {s['frames']} frames at {args.fps:g} fps, {s['phones']} phones, "
        f"{100 * s['triphone_share']:.0f}% served by triphones"
    )
    say(f"time: {time_line(startup, utt.seconds, total, festival=args.tts == 'festival')}")
    return 0


#: How the stages of `Utterance.seconds` are named in the summary line.
STAGE_NAMES = {"tts start": "TTS start", "tts": "synthesis", "alignment": "alignment"}


def time_line(startup: float, seconds: dict, total: float, festival: bool = True) -> str:
    """The summary's stages: start-up (interpreter, imports, database, head, renderer: all
    before the first sentence), the wait for the TTS to start (what set-up did not hide),
    synthesis, motion, life (blinks, gaze, head motion), render, encode, ..., and "other"
    (closing, printing), so that they add up to the total: the wall time since the process
    started."""
    names = {**STAGE_NAMES, "tts start": "Festival start" if festival else "TTS start"}
    stages = {"start-up": startup, **{names.get(k, k): v for k, v in seconds.items()}}
    stages["other"] = max(total - sum(stages.values()), 0.0)
    return ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in stages.items()) + f"; total {total:.2f} s"


def process_seconds() -> float:
    """Wall seconds since this process started (from /proc, to 10 ms), so that the interpreter's
    start and the imports count; elsewhere since this module was imported."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return max(uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK"), time.perf_counter() - _IMPORTED)
    except (OSError, ValueError, IndexError):
        return time.perf_counter() - _IMPORTED


if __name__ == "__main__":
    # One BLAS thread unless the caller says otherwise: the per-frame matrix products are small,
    # and the second core is busy with ffmpeg and llvmpipe (set before main imports numpy).
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    _EXITS_AFTER_MAIN = True
    # No cyclic garbage collection during the start-up (the imports and the set-up allocate
    # hundreds of thousands of objects, none of them garbage: 60-odd collections, 10-25 ms
    # of the start-up); `_main` turns it back on before the sentence.
    gc.disable()
    code = main()
    # Everything is written, renamed into place and closed by now: leave without the
    # interpreter's teardown of numpy, the GL libraries and the rest (0.1-0.2 s, after the
    # summary line's total).
    with contextlib.suppress(OSError, ValueError):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(code if isinstance(code, int) else 1)
