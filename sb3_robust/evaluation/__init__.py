"""
Robustness evaluation (Tessler et al. 2019 protocol), one module per job: grid evaluation (:mod:`.grid`), summary
statistics (:mod:`.statistics`), plots (:mod:`.plots`) and the report files (:mod:`.report`).
"""

from sb3_robust.evaluation.grid import (
    DEFAULT_MASS_SCALES,
    DEFAULT_NOISE_PROBS,
    EPISODE_COLUMNS,
    check_mass_env,
    evaluate_robustness,
)
from sb3_robust.evaluation.plots import plot_mass_sweep, plot_noise_heatmap
from sb3_robust.evaluation.report import write_report
from sb3_robust.evaluation.statistics import CELL_COLUMNS, format_table, robustness_summary, summarize

__all__ = [
    "CELL_COLUMNS",
    "DEFAULT_MASS_SCALES",
    "DEFAULT_NOISE_PROBS",
    "EPISODE_COLUMNS",
    "check_mass_env",
    "evaluate_robustness",
    "format_table",
    "plot_mass_sweep",
    "plot_noise_heatmap",
    "robustness_summary",
    "summarize",
    "write_report",
]
