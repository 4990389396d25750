"""A contact sheet of one sentence with its life: a dozen frames showing a blink and head motion.

    .venv/bin/python docs/life/contact_sheet.py -o docs/pictures/life_contact_sheet.png

The sentence is spoken by Festival and animated by the TalkingHead (life on, the seed given);
the frames are evenly spread over the sentence, with the frame of the deepest blink put in
place of its nearest one. Each frame is labelled with its time, the lid closure and the head's
yaw and pitch in degrees.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from PIL import Image, ImageDraw

from thinkhead_native import TalkingHead
from thinkhead_native.motion.life_generator import LifeOptions

TEXT = "Place green by the window, then set it at nine again, please."


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--text", default=TEXT)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--db")
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--size", default="240x240")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.split("x"))
    fps = 25.0
    with TalkingHead(a.db, life=LifeOptions(seed=a.seed, head_gain=1.0)) as head:
        utt = head.say(a.text)
        images = [f.copy() for f in head.frames(utt, fps, (w, h))]  # frames() reuses one buffer
        life = head.life_at(utt, fps, len(images))
    n = len(images)
    pick = np.linspace(0, n - 1, a.frames).round().astype(int)
    deepest = int(np.argmax(life.blink[:, 0]))
    if life.blink[deepest, 0] > 0.5 and deepest not in pick:
        pick[np.argmin(np.abs(pick - deepest))] = deepest
    pick = np.sort(pick)
    cols = 6
    rows = int(np.ceil(len(pick) / cols))
    label_h = 30
    sheet = Image.new("RGB", (cols * w, rows * (h + label_h)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, k in enumerate(pick):
        x, y = (i % cols) * w, (i // cols) * (h + label_h)
        sheet.paste(Image.fromarray(images[k]), (x, y))
        yaw, pitch = np.degrees(life.head_rotation[k, :2])
        draw.text((x + 4, y + h + 2), f"{k / fps:.2f} s  lids {life.blink[k, 0]:.2f}", fill=(0, 0, 0))
        draw.text((x + 4, y + h + 15), f"yaw {yaw:+.1f}  pitch {pitch:+.1f} deg", fill=(0, 0, 0))
    sheet.save(a.output)
    depth = life.blink[deepest, 0]
    print(f"{a.output}: {len(pick)} of {n} frames; deepest blink at {deepest / fps:.2f} s ({depth:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
