"""PC1 and lip aperture over time for one free-text sentence, before and after the continuous
joins of spliced monophones (GeneratorOptions.join_mode): unit selection and the default blend
with join_mode 0 (the steps) and with the default (join_mode 1, offset over 60 ms); the joins
marked (no recording exists: the picture shows behaviour).

    .venv/bin/python docs/learned/plot_joins.py [OUT.png]     # docs/learned/joins_free_text.png

The sentence and the phone labels are plot_gate.py's ("She enjoys reading in her leisure time.",
Festival kal timing; 3 triphone, 2 diphone, 1 monophone, v a stand-in).
"""

import sys
from pathlib import Path

from plot_gate import TEXT, free_text_timing, label_phones, unit_motion

from thinkhead_native.evaluate import distances
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator


def main(out=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out or Path(__file__).parent / "joins_free_text.png")
    db = MotionDatabase.load()
    timing = free_text_timing()
    new = Generator(db).generate(timing)
    old = Generator(db, join_mode=0).generate(timing)
    fps = 300.0

    t = new.frame_times(fps)
    fig, axes = plt.subplots(2, 1, figsize=(12, 6.5), sharex=True)
    for name, m, style in (
        ("unit selection, join_mode 0 (before)", unit_motion(old), dict(color="0.6", lw=0.8)),
        ("unit selection, joins offset 60 ms (default)", unit_motion(new), dict(color="k", lw=0.9)),
        ("blend, join_mode 0 (before)", old, dict(color="tab:blue", lw=1.0, ls="--")),
        ("blend, joins offset 60 ms (default)", new, dict(color="tab:red", lw=1.2)),
    ):
        y = m.at_fps(fps)
        axes[0].plot(t, y[:, 0], label=name, **style)
        axes[1].plot(t, distances(db.points(y), db.point_ids)["lip_aperture"], label=name, **style)
    r = new.raw
    f, n, u = r["piece_first"], r["piece_len"], r["piece_unit"]
    joins = [
        int(f[p]) + 1 for p in range(len(f) - 1) if n[p] == n[p + 1] == 1 and u[p] == u[p + 1] and f[p + 1] == f[p] + 1
    ]  # per unit: two units split at one boundary make two joins there
    for ax in axes:
        for c in new.coverage:
            ax.axvline(c.start, color="0.88", lw=0.5, zorder=0)
        for i in sorted(set(joins)):
            ax.axvline(new.bounds[i], color="tab:orange", lw=0.8, alpha=0.5, zorder=0)
    label_phones(axes[0], new)
    axes[0].set_ylabel("PC1")
    axes[1].set_ylabel("lip aperture (mm)")
    axes[1].set_xlabel(
        f"time (s); orange: the {len(set(joins))} boundaries with joins of spliced monophones ({len(joins)} joins);"
        " phone labels: the level that served it"
    )
    axes[1].legend(loc="upper right", fontsize=8)
    fig.suptitle(f'"{TEXT}" (Festival kal timing), 300 Hz', y=0.995, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(out, len(joins), "joins at", len(set(joins)), "boundaries")


if __name__ == "__main__":
    main(*sys.argv[1:2])
