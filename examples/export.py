"""Animation data for other engines: the whole head as glTF, ARKit weights, MPEG-4 FAP, CSV, the speech.

    .venv/bin/python examples/export.py [OUT_DIR]

The same exports as `python -m thinkhead_native.run TEXT --export-glb F.glb ...`, from Python.
"""

from __future__ import annotations

import sys
from pathlib import Path

from thinkhead_native import TalkingHead


def main(out_dir: str = ".") -> None:
    out = Path(out_dir)
    with TalkingHead() as head:
        utt = head.say("Lay red with g four please.")
        written = head.export(
            utt,
            {
                "glb": out / "export.glb",
                "fap": out / "export.fap",
                "blendshapes": out / "export_blendshapes.csv",
                "csv": out / "export_points.csv",
                "wav": out / "export.wav",
                "timing_json": out / "export_timing.json",
            },
            fps=30.0,
        )
    for kind, path in written.items():
        print(f"{kind:>12}: {path} ({Path(path).stat().st_size} bytes)")


if __name__ == "__main__":
    main(*sys.argv[1:])
