"""Text to a video of the talking face, and the same motion as numbers.

    .venv/bin/python examples/say.py [OUT_DIR]

Festival speaks the text (kept warm by the TalkingHead), the shipped GRID database gives the
face motion, the face is rendered offscreen and muxed with the speech into OUT_DIR/say.mp4.
"""

from __future__ import annotations

import sys
from pathlib import Path

from thinkhead_native import TalkingHead


def main(out_dir: str = ".") -> None:
    out = Path(out_dir)
    with TalkingHead() as head:  # the database, Festival and the GL context stay warm in `head`
        utt = head.say("Hello. I am a thinking head, and I can say what you type.")
        video = head.write_video(utt, out / "say.mp4")
        points = utt.motion.points(25.0)  # (frames, 468, 3) face points in mm
        levels = utt.motion.level_counts()  # which database level served each phone
    print(f"wrote {video}: {utt.duration:.2f} s, {len(points)} frames of {points.shape[1]} points")
    print("phones served by:", {k: v for k, v in levels.items() if v})


if __name__ == "__main__":
    main(*sys.argv[1:])
