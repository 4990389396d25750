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
selection alone, as for a database without a model file). The face is rendered offscreen
(OSMesa): the whole CC0 head retargeted from the motion (--face head, the default) or the
database's own face mesh with the speaker's texture (--face mask); it is muxed with the
speech into an H.264/AAC MP4, or played live in a window (--window).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .cli import ArgumentParser, frame_rate, main_guard, video_size
from .errors import InputError, UsageError

#: The generator options run takes as flags (GeneratorOptions fields; evaluate takes them all).
RUN_OPTIONS = ("selection", "warp", "k", "smooth_hz", "max_level", "w_context", "w_model")
EXPORTS = {
    "glb": "glTF 2.0 binary: the mesh, one morph target per PC, animated weights",
    "fap": "MPEG-4 facial animation parameters (.fap)",
    "blendshapes": "per-frame blendshape weights of the description's shapes (.csv or .json)",
    "csv": "face points and PC trajectories as CSV (FILE and FILE's stem + .pcs.csv)",
}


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
    out.add_argument("--window", action="store_true", help="play it live in a GLFW window (needs a display)")
    for kind, what in EXPORTS.items():
        out.add_argument(f"--export-{kind}", metavar="FILE", help=what)
    out.add_argument("--description", help="face description file for the FAP and blendshape exports")
    out.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    return p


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
    if args.output and Path(args.output).suffix.lower() != ".mp4":
        raise UsageError(f"{args.output}: the video output must be an .mp4 file")


@main_guard
def main(argv=None):
    # Imported here, inside the guard: numpy, scipy and the C++ core take a moment to load.
    from .head import TalkingHead
    from .motion import generator

    args = parser().parse_args(argv)
    _check_args(args)
    exports = {k: getattr(args, f"export_{k}") for k in EXPORTS if getattr(args, f"export_{k}")}
    output = args.output or (None if (exports or args.window) else "thinkhead.mp4")
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))

    voice = args.voice or ("kal" if args.tts == "festival" else "en")
    t0 = time.perf_counter()
    options = generator.options_from_flags(args)
    with TalkingHead(args.db, voice=voice, tts=args.tts, options=options) as head:
        if args.timing:
            utt = head.from_timing(args.timing, args.audio)
        elif args.audio:
            utt = head.from_recording(args.audio, args.transcript)
        else:
            utt = head.say(_read_text(args))
        utt.seconds = {"load": head.load_seconds, **utt.seconds}
        if output:
            head.write_video(utt, output, fps=args.fps, size=args.size, texture=not args.no_texture, face=args.face)
        if exports:
            t1 = time.perf_counter()
            written = head.export(utt, exports, fps=args.fps, description=args.description)
            utt.seconds["export"] = time.perf_counter() - t1
        if args.window:
            head.play(utt, fps=args.fps, size=args.size, face=args.face)
        s = utt.summary(args.fps)
    total = time.perf_counter() - t0
    if output:
        say(f"wrote {output}")
    for kind, path in written.items() if exports else []:
        say(f"wrote {path} ({kind})")
    stages = ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in s["seconds"].items())
    say(
        f"{s['duration_s']:.2f} s of speech, {s['frames']} frames at {args.fps:g} fps, {s['phones']} phones, "
        f"{100 * s['triphone_share']:.0f}% served by triphones"
    )
    say(f"time: {stages}; total {total:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
