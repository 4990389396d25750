"""Tables of an evaluation: mean and median over sentences of every metric, method against baseline,
and one line per generator option."""

from __future__ import annotations

import numpy as np

#: The original Thinking Head's PC1 R (one held-out sentence).
ORIGINAL_PC1_R = 0.84
#: Rows of the printed table, in order.
TABLE_KEYS = (
    "pc1_r",
    "pc1_r_speech",
    "pc2_r",
    "pc2_r_speech",
    "pc3_r",
    "pc3_r_speech",
    "pc4_r",
    "pc5_r",
    "lip_aperture_r",
    "lip_aperture_r_speech",
    "mouth_width_r",
    "mouth_width_r_speech",
    "lip_rmse_mm",
    "all_rmse_mm",
    "jerk_ratio",
)
SERVED_KEYS = ("served_triphone", "served_diphone", "served_monophone")


def summarise(rows: list[dict], which: str) -> dict:
    """Mean and median over sentences of every metric of `which` ("method" or "baseline")."""
    out: dict = {"sentences": len(rows)}
    keys = list(dict.fromkeys(k for r in rows for k in r[which]))
    for k in keys:
        v = np.array([r[which].get(k, np.nan) for r in rows], np.float64)
        v = v[np.isfinite(v)]
        if len(v):
            out[f"{k}_mean"] = round(float(v.mean()), 4)
            out[f"{k}_median"] = round(float(np.median(v)), 4)
    out["triphone_exact_share"] = out.get("triphone_exact_share_mean", 0.0)
    if "pc1_r_mean" in out:
        v = np.array([r[which]["pc1_r"] for r in rows], np.float64)
        out["pc1_r_share_above_original"] = round(float(np.mean(v[np.isfinite(v)] >= ORIGINAL_PC1_R)), 4)
    return out


def format_table(summary: dict) -> str:
    """Method against baseline, mean and median over sentences, one metric a line."""
    m, b = summary["method"], summary["baseline"]

    def cell(d, k):
        x = d.get(k)
        return f"{x:>9.3f}" if isinstance(x, (int, float)) else f"{'-':>9}"

    lines = [
        f"{'metric':<24}{'method':>19}{'baseline':>19}",
        f"{'':<24}{'mean':>9} {'median':>9}{'mean':>9} {'median':>9}",
    ]
    for k in (*TABLE_KEYS, "triphone_exact_share", "triphone_share", *SERVED_KEYS):
        if f"{k}_mean" in m:
            bm = (
                (cell(b, f"{k}_mean"), cell(b, f"{k}_median"))
                if not k.startswith(("triphone", "served"))
                else ("-".rjust(9),) * 2
            )
            lines.append(f"{k:<24}{cell(m, f'{k}_mean')} {cell(m, f'{k}_median')}{bm[0]} {bm[1]}")
    lines.append(
        f"share of sentences with PC1 R >= {ORIGINAL_PC1_R}: "
        f"method {m.get('pc1_r_share_above_original', 0):.3f}, "
        f"baseline {b.get('pc1_r_share_above_original', 0):.3f}"
    )
    lines.append(f"sentences: {m['sentences']}")
    return "\n".join(lines)


OPTION_COLUMNS = (
    ("pc1_r", "PC1 R"),
    ("pc1_r_speech", "PC1 R sp"),
    ("lip_aperture_r", "aper R"),
    ("lip_aperture_r_speech", "aper R sp"),
    ("mouth_width_r_speech", "width R sp"),
    ("lip_rmse_mm", "lip mm"),
    ("all_rmse_mm", "all mm"),
    ("jerk_ratio", "jerk"),
)


def format_options_table(evals: list, markdown: bool = False) -> str:
    """One line per option (means over sentences), the baseline last."""
    head = ["options", *[h for _, h in OPTION_COLUMNS], f"R>={ORIGINAL_PC1_R}"]

    def cells(s):
        return [
            *[f"{s.get(k + '_mean', float('nan')):.3f}" for k, _ in OPTION_COLUMNS],
            f"{s.get('pc1_r_share_above_original', float('nan')):.3f}",
        ]

    rows = [[ev.options.label, *cells(ev.summary()["method"])] for ev in evals]
    if evals:
        rows.append(["baseline (phone means)", *cells(evals[0].summary()["baseline"])])
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        out += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(out)
    w0 = max(len(head[0]), *(len(r[0]) for r in rows))
    fmt = lambda r: f"{r[0]:<{w0}}" + "".join(f"{c:>11}" for c in r[1:])  # noqa: E731
    return "\n".join([fmt(head), *map(fmt, rows)])


def finite(x):
    """`x` (nested dicts and lists) for JSON: NaN and inf become None, numpy scalars Python ones."""
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x
