"""PC1 and lip aperture over time for one free-text sentence: unit selection alone, the blend at
the constant weight (--model-gate 0) and the coverage-gated blend (the default), with the
model's weight per frame below (no recording exists: the picture shows behaviour).

    .venv/bin/python docs/learned/plot_gate.py [OUT.png]     # docs/learned/gate_free_text.png

The sentence is plot_free_text.py's ("She enjoys reading in her leisure time.", Festival kal
timing); the shipped database and model. Phone labels: the level that served each phone
(3 triphone, 2 diphone, 1 monophone, v a stand-in).
"""

import sys
from pathlib import Path

import numpy as np

from thinkhead_native.evaluate import distances
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator
from thinkhead_native.speech.tts import Festival

TEXT = "She enjoys reading in her leisure time."
MARK = {"triphone": "3", "diphone": "2", "monophone": "1", "viseme": "v"}


def free_text_timing():
    """TEXT's phone timing from Festival kal, as `run` speaks it."""
    with Festival("kal") as tts:
        return tts.synthesize_sentence(TEXT).timing


def unit_motion(m):
    """The Motion `m` with unit selection's PCs alone (before the model's blend)."""
    return type(m)(**{**m.__dict__, "pcs300": m.raw["unit_pcs"]})


def label_phones(ax, m):
    """Each speech phone of `m` over the plot `ax`, with the level that served it."""
    top = ax.get_ylim()[1]
    for c in m.coverage:
        if c.phone != "SIL":
            label = f"{c.phone}\n{MARK[c.level.split('-')[0]]}"
            ax.text((c.start + c.end) / 2, top, label, ha="center", va="bottom", fontsize=7)


def main(out=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out or Path(__file__).parent / "gate_free_text.png")
    db = MotionDatabase.load()
    timing = free_text_timing()
    gated = Generator(db).generate(timing)
    const = Generator(db, model_gate=0.0).generate(timing)
    unit = unit_motion(gated)
    fps = 100.0
    t = gated.frame_times(fps)
    fig, axes = plt.subplots(3, 1, figsize=(12, 7), sharex=True, gridspec_kw={"height_ratios": [3, 3, 1.3]})
    for name, m, style in (
        ("unit selection", unit, dict(color="0.55", lw=0.8)),
        ("blend, constant weight 0.6 (--model-gate 0)", const, dict(color="tab:blue", lw=1.0)),
        ("blend, coverage gate (default)", gated, dict(color="tab:red", lw=1.2)),
    ):
        y = m.at_fps(fps)
        axes[0].plot(t, y[:, 0], label=name, **style)
        axes[1].plot(t, distances(db.points(y), db.point_ids)["lip_aperture"], label=name, **style)
    ids = np.array([sw.phones.PHONE_ID[p] for p in gated.phones])
    grid = sw.output_grid(gated.bounds)
    stand_in = [q != p for q, p in zip(gated.query_phones, gated.phones)]
    pw = sw.gate_phone_weights(gated.raw["phone_level"], stand_in, 0.6, 0.5)
    silence = sw.silence_weight_curve(ids, gated.bounds, grid)
    axes[2].plot(grid, 0.6 * silence, color="tab:blue", lw=1.0)
    axes[2].plot(grid, sw.phone_gate_curve(gated.bounds, pw, grid) * silence, color="tab:red", lw=1.2)
    axes[2].set_ylim(0, 1)
    for ax in axes:
        for c in gated.coverage:
            ax.axvline(c.start, color="0.85", lw=0.5, zorder=0)
    label_phones(axes[0], gated)
    axes[0].set_ylabel("PC1")
    axes[1].set_ylabel("lip aperture (mm)")
    axes[2].set_ylabel("model weight")
    axes[2].set_xlabel(
        "time (s); phone labels: the level that served it (3 triphone, 2 diphone, 1 monophone, v stand-in)"
    )
    axes[1].legend(loc="upper right", fontsize=8)
    fig.suptitle(f'"{TEXT}" (Festival kal timing)', y=0.995, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(out, [(c.phone, c.level) for c in gated.coverage])


if __name__ == "__main__":
    main(*sys.argv[1:])
