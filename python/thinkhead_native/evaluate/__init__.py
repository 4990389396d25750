"""Evaluation against recorded motion: held-out sentences synthesised and compared (docs/evaluation.md).

- `metrics`: the recorded side of a sentence and what is measured against it;
- `baseline`: the phone-mean baseline measured beside the generator;
- `protocol`: generator options, folds or a held-out database, the evaluation runs;
- `report`: summaries and tables; `plots`: figures;
- ``python -m thinkhead_native.evaluate`` (`__main__`): the command.
"""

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

__all__ = ["EXACT_TRIPHONE_TOL_S", "OPTION_GRID", "ORIGINAL_PC1_R", "Evaluation", "Options", "Recording",
           "baseline_trajectory", "compare", "distances", "evaluate_fold", "evaluate_options", "evaluate_with_db",
           "fold_database", "folds_of", "format_options_table", "format_table", "generator_for", "jerk_rms",
           "pearson", "phone_mean_poses", "recording", "resolved_options", "run_evaluation", "served_shares",
           "speech_span", "summarise", "synthesise", "triphone_coverage", "write_plots"]
