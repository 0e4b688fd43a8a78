"""Robustness evaluation: mass x action-noise grids, summary statistics, plots and reports."""

from sb3_robust.evaluation.robustness import (
    DEFAULT_MASS_SCALES,
    DEFAULT_NOISE_PROBS,
    EPISODE_COLUMNS,
    evaluate_robustness,
    format_table,
    plot_mass_sweep,
    plot_noise_heatmap,
    robustness_summary,
    summarize,
    write_report,
)

__all__ = [
    "DEFAULT_MASS_SCALES",
    "DEFAULT_NOISE_PROBS",
    "EPISODE_COLUMNS",
    "evaluate_robustness",
    "format_table",
    "plot_mass_sweep",
    "plot_noise_heatmap",
    "robustness_summary",
    "summarize",
    "write_report",
]
