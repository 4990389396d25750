"""The two video encoders on one head sentence: file size, streams (frames, durations), PSNR of
the decoded video against the rendered frames (RGB, all frames), SNR of the decoded sound against
Festival's WAV, and whether the two files decode to the same pictures.

    .venv/bin/python bench/encoder_quality.py [--text "Bin blue at f two now."] [--face head]

Needs festival, ffmpeg and ffprobe (the decoding is ffmpeg's, the system's). Not part of
bench/run.py; tests/test_video.py checks the same on synthetic frames.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from thinkhead_native.audio import read_wav
from thinkhead_native.face import video
from thinkhead_native.head import TalkingHead


def decoded_frames(path, w: int, h: int) -> np.ndarray:
    r = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(path), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
        capture_output=True,
        check=True,
    )
    return np.frombuffer(r.stdout, np.uint8).reshape(-1, h, w, 3)


def decoded_sound(path, rate: int) -> np.ndarray:
    r = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(path), "-f", "s16le", "-ac", "1", "-ar", str(rate), "-"],
        capture_output=True,
        check=True,
    )
    return np.frombuffer(r.stdout, "<i2").astype(float)


def streams(path) -> list:
    r = subprocess.run(
        ["ffprobe", "-v", "error", "-show_entries", "stream=codec_name,nb_frames,duration", "-of", "json", str(path)],
        capture_output=True,
        text=True,
        check=True,
    )
    return [(s["codec_name"], s.get("nb_frames"), s["duration"]) for s in json.loads(r.stdout)["streams"]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--text", default="Bin blue at f two now.")
    ap.add_argument("--face", default="head", choices=("head", "mask"))
    args = ap.parse_args()
    w, h = 640, 480
    with TalkingHead() as head, tempfile.TemporaryDirectory() as tmp:
        utt = head.say(args.text)
        source = [f.copy() for f in head.frames(utt, size=(w, h), face=args.face)]
        pcm, rate = read_wav(utt.wav_path)
        pcm = pcm.astype(float)
        for encoding in video.ENCODINGS:
            got = {}
            for backend in video.BACKENDS:
                out = Path(tmp) / f"{backend}-{encoding}.mp4"
                with video.VideoWriter(out, w, h, 25, audio_wav=utt.wav_path, encoding=encoding, backend=backend) as vw:
                    for f in source:
                        vw.write(f)
                frames = decoded_frames(out, w, h)
                sound = decoded_sound(out, rate)[: len(pcm)]
                want = source + [source[-1]] * (len(frames) - len(source))
                mse = np.mean([(a.astype(float) - b) ** 2 for a, b in zip(frames, want)])
                snr = 10 * np.log10(np.sum(pcm**2) / np.sum((sound - pcm) ** 2))
                got[backend] = frames
                print(
                    f"{encoding:5s} {backend:6s} {out.stat().st_size} bytes, streams {streams(out)}, "
                    f"PSNR {10 * np.log10(255**2 / mse):.2f} dB, sound SNR {snr:.2f} dB"
                )
            print(f"{encoding}: the two decode to the same pictures: {np.array_equal(got['av'], got['ffmpeg'])}")


if __name__ == "__main__":
    main()
