"""Evaluation against recorded motion: held-out sentences synthesised and compared (docs/evaluation.md).

- `metrics`: the recorded side of a sentence and what is measured against it;
- `baseline`: the phone-mean baseline measured beside the generator;
- `protocol`: generator options, folds or a held-out database, the evaluation runs;
- `report`: summaries and tables; `plots`: figures;
- ``python -m thinkhead_native.evaluate`` (`__main__`): the command.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .baseline import baseline_trajectory, phone_mean_poses
    from .metrics import (
        EXACT_TRIPHONE_TOL_S,
        Recording,
        compare,
        distances,
        jerk_rms,
        pearson,
        recording,
        served_shares,
        speech_span,
        triphone_coverage,
    )
    from .plots import write_plots
    from .protocol import (
        OPTION_GRID,
        Evaluation,
        Options,
        evaluate_fold,
        evaluate_options,
        evaluate_with_db,
        fold_database,
        folds_of,
        generator_for,
        resolved_options,
        run_evaluation,
        synthesise,
    )
    from .report import ORIGINAL_PC1_R, format_options_table, format_table, summarise

# Loaded on first use (PEP 562): `python -m thinkhead_native.evaluate` then reaches its `main_guard`
# before numpy, scipy and the C++ core are imported (Ctrl-C while they load is one line).
_LAZY = {
    "baseline_trajectory": ".baseline",
    "phone_mean_poses": ".baseline",
    "EXACT_TRIPHONE_TOL_S": ".metrics",
    "Recording": ".metrics",
    "compare": ".metrics",
    "distances": ".metrics",
    "jerk_rms": ".metrics",
    "pearson": ".metrics",
    "recording": ".metrics",
    "served_shares": ".metrics",
    "speech_span": ".metrics",
    "triphone_coverage": ".metrics",
    "write_plots": ".plots",
    "OPTION_GRID": ".protocol",
    "Evaluation": ".protocol",
    "Options": ".protocol",
    "evaluate_fold": ".protocol",
    "evaluate_options": ".protocol",
    "evaluate_with_db": ".protocol",
    "fold_database": ".protocol",
    "folds_of": ".protocol",
    "generator_for": ".protocol",
    "resolved_options": ".protocol",
    "run_evaluation": ".protocol",
    "synthesise": ".protocol",
    "ORIGINAL_PC1_R": ".report",
    "format_options_table": ".report",
    "format_table": ".report",
    "summarise": ".report",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


__all__ = [
    "EXACT_TRIPHONE_TOL_S",
    "OPTION_GRID",
    "ORIGINAL_PC1_R",
    "Evaluation",
    "Options",
    "Recording",
    "baseline_trajectory",
    "compare",
    "distances",
    "evaluate_fold",
    "evaluate_options",
    "evaluate_with_db",
    "fold_database",
    "folds_of",
    "format_options_table",
    "format_table",
    "generator_for",
    "jerk_rms",
    "pearson",
    "phone_mean_poses",
    "recording",
    "resolved_options",
    "run_evaluation",
    "served_shares",
    "speech_span",
    "summarise",
    "synthesise",
    "triphone_coverage",
    "write_plots",
]
