"""PC1 and lip aperture over time for one free-text sentence: unit selection, the sliding-window
model and the blend (no recording exists: the picture shows what each makes of phones GRID lacks).

    .venv/bin/python docs/learned/plot_free_text.py [OUT.png]     # docs/learned/free_text_sentence.png

The sentence is the shortest of python/thinkhead_native/data/free_text.txt with the most
distinct phones GRID never has (ER HH NG OY SH UH ZH), in Festival's (kal) timing. The model is
trained on the whole shipped database (the MLP of
evaluate_learned.MLP, and the ridge model dashed); the blend is evaluate_learned.RECOMMENDED.
"""

import sys
from importlib import resources
from pathlib import Path

from thinkhead_native.evaluate import distances
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator
from thinkhead_native.speech.tts import Festival

sys.path.insert(0, str(Path(__file__).resolve().parent))
from evaluate_learned import CONFIG, LAMBDA, MLP, MLP_EVERY, RECOMMENDED, recommended_blend

MISSING = ("ER", "HH", "NG", "OY", "SH", "UH", "ZH")


def pick_sentence(tts):
    text = resources.files("thinkhead_native").joinpath("data", "free_text.txt").read_text()
    best = None
    for line in text.splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        speech = tts.synthesize_sentence(line)
        have = {p for p, _, _ in speech.timing} & set(MISSING)
        key = (-len(have), speech.duration)
        if best is None or key < best[0]:
            best = (key, line, speech)
    return best[1], best[2]


def main(out=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out or Path(__file__).parent / "free_text_sentence.png")
    db = MotionDatabase.load()
    with Festival("kal") as tts:
        text, speech = pick_sentence(tts)
    timing = speech.timing
    gen = Generator(db)
    motion = gen.generate(timing)
    ridge = sw.accumulate(db, None, CONFIG).fit(lam=LAMBDA).predict(timing)
    X, Y, _ = sw.all_samples(db, CONFIG, every=MLP_EVERY)
    ml = sw.train_mlp(X, Y, CONFIG, db.n_pcs, **MLP).predict(timing)
    mixed = recommended_blend(motion, motion.pcs300, ml, db)
    fps = 100.0
    t = motion.frame_times(fps)
    curves = {}
    for name, pcs in (
        ("unit selection (today)", motion.pcs300),
        ("sliding-window MLP", ml),
        (f"blend of the two ({RECOMMENDED})", mixed),
        ("sliding-window ridge", ridge),
    ):
        m = type(motion)(**{**motion.__dict__, "pcs300": pcs})
        y = m.at_fps(fps)
        curves[name] = (y[:, 0], distances(db.points(y), db.point_ids)["lip_aperture"])
    fig, axes = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
    for name, (pc1, lip) in curves.items():
        style = dict(lw=0.8, ls="--", color="0.5") if "ridge" in name else {}
        axes[0].plot(t, pc1, label=name, **style)
        axes[1].plot(t, lip, label=name, **style)
    for ax in axes:
        for c in motion.coverage:
            if c.phone in MISSING:
                ax.axvspan(c.start, c.end, color="orange", alpha=0.2, lw=0)
        for c in motion.coverage:
            ax.axvline(c.start, color="0.85", lw=0.5, zorder=0)
    top = axes[0].get_ylim()[1]
    for c in motion.coverage:
        if c.phone != "SIL":
            label = c.phone + (f"\n({c.substitute})" if c.substitute else "")
            axes[0].text((c.start + c.end) / 2, top, label, ha="center", va="bottom", fontsize=7)
    axes[0].set_ylabel("PC1")
    axes[1].set_ylabel("lip aperture (mm)")
    axes[1].set_xlabel("time (s); orange: phones GRID lacks (stand-in in brackets)")
    axes[1].legend(loc="upper right", fontsize=8)
    fig.suptitle(f'"{text}" (Festival kal timing)', y=0.995, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(out, text, [(c.phone, c.level) for c in motion.coverage])


if __name__ == "__main__":
    main(*sys.argv[1:])
