"""A visual check of the blink detector: the eyes of random detected blinks, 3 frames before the
peak closure and at it, cut from the video (rows: blinks; left: before, right: at the peak).

    .venv/bin/python docs/life/blink_check.py life-features.npz /work/shared/corpus/grid-s1 -o check.png [--speech]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from measure import blinks, closure, load
from PIL import Image

from thinkhead_native.build.capture import track_video
from thinkhead_native.build.corpus import video_path


def frame(path, k):
    import cv2  # the build extra, as the capture itself

    cap = cv2.VideoCapture(str(path))
    cap.set(cv2.CAP_PROP_POS_FRAMES, k)
    ok, img = cap.read()
    cap.release()
    return img[:, :, ::-1] if ok else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("features")
    ap.add_argument("corpus")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("-n", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speech", action="store_true", help="only blinks inside speech")
    a = ap.parse_args(argv)
    sents, _ = load(a.features)
    found = []
    for s in sents:
        for _, pk, _, peak, _ in blinks(closure(s["aperture"])):
            if pk >= 3 and (not a.speech or s["speech"][pk]):
                found.append((s["id"], pk, peak))
    rng = np.random.default_rng(a.seed)
    pick = [found[i] for i in rng.choice(len(found), size=min(a.n, len(found)), replace=False)]
    tiles = []
    for sid, pk, _ in pick:
        path = video_path(a.corpus, sid)
        tr = track_video(path)
        eyes = tr.points[pk, [33, 133, 263, 362, 159, 145, 386, 374], :2]
        x0, y0 = (eyes.min(0) - [12, 10]).astype(int)
        x1, y1 = (eyes.max(0) + [12, 10]).astype(int)
        row = []
        for k in (pk - 3, pk):
            img = frame(path, k)
            row.append(Image.fromarray(np.ascontiguousarray(img[y0:y1, x0:x1])).resize((3 * (x1 - x0), 3 * (y1 - y0))))
        w = sum(r.width for r in row) + 6
        tile = Image.new("RGB", (w, row[0].height), (255, 255, 255))
        tile.paste(row[0], (0, 0))
        tile.paste(row[1], (row[0].width + 6, 0))
        tiles.append(tile)
    width = max(t.width for t in tiles)
    sheet = Image.new("RGB", (2 * width + 12, sum(t.height + 4 for t in tiles[::2])), (255, 255, 255))
    y = 0
    for i in range(0, len(tiles), 2):
        sheet.paste(tiles[i], (0, y))
        if i + 1 < len(tiles):
            sheet.paste(tiles[i + 1], (width + 12, y))
        y += tiles[i].height + 4
    sheet.save(a.output)
    print(f"{a.output}: {len(pick)} of {len(found)} blinks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
