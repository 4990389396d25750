"""Live speech without a transcript: audio chunks in, face frames out.

    .venv/bin/python examples/live_from_wav.py [SPEECH.wav]

The audio is fed in 160 ms chunks, as a microphone would deliver it; pocketsphinx recognises
phones on the fly and the motion stream turns them into frames about half a second behind the
voice. Without a WAV argument, Festival first says a sentence into a temporary file.
"""

from __future__ import annotations

import sys
import tempfile

import numpy as np

from thinkhead_native import TalkingHead
from thinkhead_native.live import LiveHead

RATE = 16000  # the recogniser's rate


def speech(head, wav: str | None) -> np.ndarray:
    if wav is None:
        utt = head.say("Place white at b nine again.")
        samples, rate = utt.samples, utt.rate
    else:
        import wave

        with wave.open(wav) as w:
            rate = w.getframerate()
            samples = np.frombuffer(w.readframes(w.getnframes()), np.int16)
    if rate != RATE:  # a simple linear resampler is enough for an example
        t = np.arange(int(len(samples) * RATE / rate)) / RATE
        samples = np.interp(t, np.arange(len(samples)) / rate, samples).astype(np.int16)
    return samples


def main(wav: str | None = None) -> None:
    with TalkingHead() as head, tempfile.TemporaryDirectory():
        samples = speech(head, wav)
        live = LiveHead(head, fps=25.0)
        step, frames = int(0.16 * RATE), 0
        for k in range(0, len(samples), step):
            frames += len(live.push(samples[k : k + step]))
        frames += len(live.finish())
        phones = " ".join(p for p, _, _ in live.phones.phones)
    print(f"{len(samples) / RATE:.2f} s of audio -> {frames} frames; phones heard: {phones}")


if __name__ == "__main__":
    main(*sys.argv[1:])
