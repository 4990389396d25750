"""Live speech input: audio in, timed phones and face frames out as it arrives, no transcript.

    python -m thinkhead_native.live speech.wav -o face.mp4 [--realtime] [--window]
    python -m thinkhead_native.live --evaluate /work/shared/corpus/grid-s1 -n 20

The first form feeds a recording in chunks as if it were live and renders each frame as soon as
it comes out; the second measures the live phones against forced alignment. See docs/live.md
for how the phones are found, the latency budget and the measured accuracy.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from ..cli import ArgumentParser, main_guard, video_size
from ..errors import UsageError
from ..files import check_distinct, check_output_path


def parser() -> argparse.ArgumentParser:
    from ..speech.recognise import LAG_FRAMES

    p = ArgumentParser(
        prog="python -m thinkhead_native.live",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("wav", nargs="?", help="speech to feed as if live (a wav, or any file ffmpeg reads)")
    p.add_argument("-o", "--output", help="output video (.mp4) of the face with the sound")
    p.add_argument("--realtime", action="store_true", help="pace the chunks at real time (as a microphone)")
    p.add_argument("--window", action="store_true", help="show the face live in a GLFW window (needs a display)")
    p.add_argument("--chunk-ms", type=float, default=160.0, help="chunk length in ms (default 160)")
    p.add_argument(
        "--lag-frames", type=int, default=LAG_FRAMES, help=f"finality lag in 10 ms frames (default {LAG_FRAMES})"
    )
    p.add_argument("--fps", type=float, default=25.0, help="frames per second (default 25)")
    p.add_argument("--size", default="640x480", help="video size WxH (default 640x480)")
    p.add_argument("--db", help="motion database (default: the shipped one)")
    p.add_argument(
        "--face",
        choices=("head", "mask"),
        default="head",
        help="head: the whole CC0 head with its life (default); mask: the database's own face mesh",
    )
    p.add_argument(
        "--life",
        default="on",
        metavar="PARTS",
        help="on (default), off, or a comma list of blink,gaze,head (docs/life.md; live: docs/live.md)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the blinks, gaze and head motion (default 0)")
    p.add_argument("--evaluate", metavar="CORPUS", help="measure against forced alignment on a GRID corpus")
    p.add_argument("-n", "--sentences", type=int, default=20, help="sentences for --evaluate (default 20)")
    p.add_argument("--warm", action="store_true", help="--evaluate as one continuous session")
    p.add_argument("--json", action="store_true", help="--evaluate: print the result as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    return p


@main_guard
def main(argv=None):
    # Imported inside the guard (numpy, scipy and the C++ core take a moment): Ctrl-C is one line.
    import numpy as np

    from .. import audio
    from .. import phones as ph
    from ..face.head.renderer import HeadWindow
    from ..face.render import Window, start_audio
    from ..face.render.life import MaskLife
    from ..face.video import VideoWriter
    from ..head import TalkingHead
    from ..motion.life_generator import LifeOptions, parse_life
    from ..speech.recognise import RATE
    from .evaluation import evaluate
    from .head import LiveHead, feed_live

    args = parser().parse_args(argv)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    if args.evaluate:
        with TalkingHead(args.db) as head:
            r = evaluate(
                args.evaluate,
                args.sentences,
                args.chunk_ms / 1000,
                warm=args.warm,
                head=head,
                progress=not args.quiet,
                lag_frames=args.lag_frames,
            )
        if args.json:
            print(json.dumps(r, indent=1))
            return 0
        for row in r["rows"]:
            print(" ".join(f"{k}={v}" for k, v in row.items()))
        m, lat = r["mean"], r["latency"]
        print(
            f"{r['sentences']} sentences ({'one session' if r['warm'] else 'fresh session each'}): "
            f"viseme agreement {100 * m['viseme_all']:.1f}% of frames, {100 * m['viseme_speech']:.1f}% "
            f"of speech frames (chance {100 * m['chance_speech']:.1f}%), phone {100 * m['phone_speech']:.1f}%, "
            f"phone error rate {100 * m['per']:.1f}%; "
            f"PC1 R {m['pc1_r']:.3f} ({m.get('pc1_r_speech', float('nan')):.3f} inside speech); "
            f"phones {m['phones_live']} live / {m['phones_ref']} aligned; "
            f"latency mean {1e3 * lat['mean_s']:.0f} ms, p95 {1e3 * lat['p95_s']:.0f} ms, "
            f"max {1e3 * lat['max_s']:.0f} ms"
        )
        return 0
    if not args.wav:
        raise UsageError("no input: give a WAV to feed (or --evaluate CORPUS)")
    if not (args.output or args.window):
        raise UsageError("nothing to do: give -o OUT.mp4 and/or --window")
    if args.output and Path(args.output).suffix.lower() != ".mp4":
        raise UsageError(f"{args.output}: the video output must be an .mp4 file")
    check_distinct({"WAV": args.wav, "--db": args.db}, {"video": args.output})
    if args.output:
        check_output_path(args.output)
    try:
        w, h = video_size(args.size)
    except argparse.ArgumentTypeError as exc:
        raise UsageError(f"--{exc}") from None
    if not 1 <= args.fps <= 240:
        raise UsageError(f"--fps must be between 1 and 240, got {args.fps:g}")
    life = LifeOptions(seed=args.seed, **parse_life(args.life))
    samples = audio.read_audio(args.wav, RATE)
    with TalkingHead(args.db, life=life) as head, tempfile.TemporaryDirectory(prefix="thinkhead-live-") as tmp:
        wav = Path(tmp) / "audio.wav"
        audio.write_wav(wav, samples, RATE)
        whole = args.face == "head"
        renderer = None
        if args.output:
            renderer = head.head_renderer((w, h)) if whole else head.renderer((w, h))
        win = None
        if args.window and whole:
            win = HeadWindow(head.head_model()[0], w, h)
        elif args.window:
            db = head.db
            tex = db.texture is not None
            win = Window(
                db.triangles,
                w,
                h,
                texture=db.texture if tex else None,
                uv=db.uv if tex else None,
                mean_points=db.mean.reshape(-1, 3),
            )
        buf = np.empty((h, w, 3), np.uint8)
        vw = None
        if args.output:
            vw = VideoWriter(args.output, w, h, args.fps, audio_wav=wav)

        lh = LiveHead(head, args.fps, points=True, lag_frames=args.lag_frames)
        mask = MaskLife()

        def show(chunk):
            if whole:
                for verts, phone, pose in lh.head_frames(chunk):
                    if vw is not None:
                        vw.write(renderer.render(verts, phone=phone, out=buf, pose=pose))
                    if win is not None and not win.should_close:
                        win.show((verts, phone, pose))
                return
            pts_frames = chunk.frames
            if chunk.life is not None and mask.applies(pts_frames[0]):
                pts_frames = mask.frames(chunk.life.track, pts_frames)
            for pts in pts_frames:
                if vw is not None:
                    vw.write(renderer.render(pts, out=buf))
                if win is not None and not win.should_close:
                    win.show(pts)

        try:
            if win is not None and args.realtime:
                start_audio(wav)
            frames = feed_live(lh, samples, args.chunk_ms / 1000, realtime=args.realtime, on_frames=show)
            if vw is not None:
                vw.close()
        except BaseException as exc:
            if vw is not None:
                vw.abort(exc)
            raise
        finally:
            if win is not None:
                win.close()
    lat = lh.stats.summary()
    lp = lh.phones
    n_sp = sum(p != ph.SIL for p, _, _ in lp.phones)
    if args.output:
        say(f"wrote {args.output}")
    dur = samples.size / RATE
    say(
        f"{dur:.2f} s of audio in {args.chunk_ms:g} ms chunks: {len(lp.phones)} phones ({n_sp} speech), "
        f"{len(frames)} frames at {args.fps:g} fps; decoding {100 * lp.decode_seconds / dur:.0f}% of real time"
    )
    if lat["frames"]:
        say(
            f"latency (audio pushed minus frame time when the frame came out): mean {1e3 * lat['mean_s']:.0f} ms, "
            f"p95 {1e3 * lat['p95_s']:.0f} ms, max {1e3 * lat['max_s']:.0f} ms over {lat['frames']} frames"
        )
        if args.realtime:
            wall = np.asarray(lh.stats.wall) - lh.start_wall - np.asarray(lh.stats.frame) / args.fps
            say(
                f"wall-clock latency (frame out minus its time on the speaker's clock): mean "
                f"{1e3 * wall.mean():.0f} ms, max {1e3 * wall.max():.0f} ms"
            )
    else:
        say("latency: no frame came out before the end of the audio (too short)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
