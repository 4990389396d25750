"""Figures of an evaluation: PC1 synthesised against recorded for a few sentences, and the
distribution of R over sentences."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .. import phones
from ..files import atomic_output
from .report import ORIGINAL_PC1_R


def pyplot():
    """matplotlib's pyplot on the Agg backend (matplotlib, the ``eval`` extra, is imported here)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_sentence(ev, sid: str, path) -> None:
    """PC1 synthesised, recorded and baseline of one sentence, with the phone boundaries and labels."""
    plt = pyplot()
    c = ev.curves[sid]
    row = next(r for r in ev.rows if r["id"] == sid)
    t = np.arange(len(c["rec"])) / c["fps"]
    fig, ax = plt.subplots(figsize=(12, 4.2), dpi=100)
    lo = float(min(c["rec"].min(), c["synth"].min(), c["base"].min()))
    hi = float(max(c["rec"].max(), c["synth"].max(), c["base"].max()))
    pad = 0.08 * (hi - lo)
    top = hi + 3.2 * pad
    for j, (p, a, b) in enumerate(c["timing"]):
        if p == phones.SIL:
            ax.axvspan(a, b, color="0.93", zorder=0)
        else:
            ax.axvline(a, color="0.75", lw=0.7, zorder=0)
            ax.axvline(b, color="0.75", lw=0.7, zorder=0)
        y = top - (pad * 1.1 if j % 2 else 0)
        ax.text(
            (a + b) / 2,
            y,
            p.lower() if p != phones.SIL else "sil",
            ha="center",
            va="top",
            fontsize=9,
            color="0.45" if p == phones.SIL else "black",
        )
    m, b = row["method"], row["baseline"]
    ax.plot(t, c["rec"], color="black", lw=2.0, label="recorded (tracked, projected)")
    ax.plot(
        t,
        c["synth"],
        color="tab:red",
        lw=1.8,
        label=f"synthesised: R = {m['pc1_r']:.2f} (speech {m['pc1_r_speech']:.2f})",
    )
    ax.plot(
        t,
        c["base"],
        color="tab:blue",
        lw=1.1,
        ls="--",
        label=f"baseline: R = {b['pc1_r']:.2f} (speech {b['pc1_r_speech']:.2f})",
    )
    ax.set_ylim(lo - pad, top + 0.2 * pad)
    ax.set_xlim(0, t[-1])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("PC1 (mm)")
    ax.set_title(f"sentence {sid}, held out: PC1 synthesised from its own phone timing", fontsize=11)
    ax.legend(loc="lower left", fontsize=9, framealpha=0.9)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def plot_distribution(ev, path) -> None:
    """Histograms over sentences of PC1 R (whole, speech) and lip-aperture R (speech)."""
    plt = pyplot()
    panels = (
        ("pc1_r", "PC1 R, whole sentence"),
        ("pc1_r_speech", "PC1 R, speech only"),
        ("lip_aperture_r_speech", "lip aperture R, speech only"),
    )
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), dpi=100, sharey=True)
    bins = np.linspace(-0.2, 1, 49)
    for ax, (key, title) in zip(axes, panels):
        for which, color in (("method", "tab:red"), ("baseline", "tab:blue")):
            v = np.array([r[which].get(key, np.nan) for r in ev.rows], np.float64)
            v = v[np.isfinite(v)]
            if len(v):
                ax.hist(
                    np.clip(v, bins[0], bins[-1]),
                    bins=bins,
                    alpha=0.5,
                    color=color,
                    label=f"{which}: mean {v.mean():.3f}, median {np.median(v):.3f}",
                )
        if key == "pc1_r":
            ax.axvline(ORIGINAL_PC1_R, color="black", ls=":", lw=1.2, label=f"original system {ORIGINAL_PC1_R}")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("Pearson R per sentence")
        ax.legend(fontsize=8, loc="upper left")
    axes[0].set_ylabel("sentences")
    fig.suptitle(f"{len(ev.rows)} held-out sentences", fontsize=10)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def typical_ids(ev) -> list[str]:
    """The sentences of median, best and worst PC1 R (in that order)."""
    ranked = sorted((r for r in ev.rows if np.isfinite(r["method"]["pc1_r"])), key=lambda r: r["method"]["pc1_r"])
    if not ranked:
        return []
    return list(dict.fromkeys([ranked[len(ranked) // 2]["id"], ranked[-1]["id"], ranked[0]["id"]]))


def write_plots(ev, out, ids=None) -> list[Path]:
    out = Path(out)
    written = []
    for sid in ids or typical_ids(ev):
        if sid not in ev.curves:
            print(f"warning: sentence {sid} was not evaluated; no picture", file=sys.stderr)
            continue
        written.append(out / f"pc1_{sid}.png")
        plot_sentence(ev, sid, written[-1])
    written.append(out / "r_distribution.png")
    plot_distribution(ev, written[-1])
    return written
