"""Make bench/free_text.json: about 10 s (at least) of free English text's phone timing, for the
generator's free-text bench rows (bench_generator, generator_pair), so that no Festival runs
at bench time.

    .venv/bin/python bench/free_text_timing.py [--start 219] [--seconds 10] [--out bench/free_text.json]

The sentences of the project's free-text sample (python/thinkhead_native/data/free_text.txt),
in its order from sentence --start (0-based, comment lines not counted; 219 is "She was
pleasantly surprised by the beautiful view ...": the sample's last lines are its long,
paragraph-like sentences, as an assistant's answers are), each spoken by Festival's kal voice
(as `coverage` and `run` do), joined end to end (`Speech.concatenate`: each sentence's edge
silences merge into one pause) until the speech lasts at least --seconds: 115 phones, 11.21 s.
Against the shipped database most of these phones are served by monophones or viseme stand-ins
(86 monophones, 8 stand-ins, 12 diphones, 9 triphones: what users send, docs/free_text.md),
unlike the GRID-like utterance of bench_generator.utterance. The file is a `write_json` timing
(`read_timing` reads it back).
"""

from __future__ import annotations

import argparse
from pathlib import Path

HERE = Path(__file__).resolve().parent
FIXTURE = HERE / "free_text.json"


START = 219


def make(seconds: float = 10.0, start: int = START):
    """The timing: Festival kal on the sample's sentences, in order from `start`, until `seconds`."""
    from importlib.resources import files

    from thinkhead_native.coverage import read_lines
    from thinkhead_native.speech.tts import Festival, Speech

    sample = files("thinkhead_native") / "data" / "free_text.txt"
    lines, _ = read_lines(str(sample))
    parts = []
    with Festival("kal") as tts:
        for _where, text in lines[start:]:
            parts.extend(tts.synthesize_sentences(text))
            if sum(p.duration for p in parts) >= seconds:
                break
    return Speech.concatenate(parts).timing


def load(path: Path = FIXTURE) -> list[tuple[str, float, float]]:
    """The fixture as (phone, start, end) triples (what Generator.generate and parse_timing take)."""
    from thinkhead_native.speech.timing import read_timing

    return read_timing(path).to_list()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--start", type=int, default=START)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--out", default=str(FIXTURE))
    args = ap.parse_args()
    from thinkhead_native.speech.timing import write_json

    timing = make(args.seconds, args.start)
    write_json(timing, args.out)
    print(f"{args.out}: {len(timing)} phones, {timing.end:.2f} s")


if __name__ == "__main__":
    main()
