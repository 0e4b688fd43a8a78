"""
Robustness evaluation of trained agents, one module per job: the episodes of one cell (:mod:`.episodes`), the grid
and its workers (:mod:`.grid`), the worst-case search (:mod:`.search`), observation attacks (:mod:`.attacks`),
statistics with bootstrap intervals (:mod:`.statistics`), plots (:mod:`.plots`) and the report files (:mod:`.report`).
"""

from sb3_robust.evaluation.attacks import ATTACK_KINDS, GRADIENT_ATTACKS, ObservationAttack, attacked_value, check_attack
from sb3_robust.evaluation.episodes import LEADING_COLUMNS, NOISE_MODES, TRAILING_COLUMNS, Axis, make_plan, parse_axis
from sb3_robust.evaluation.grid import (
    ATTACK_SCALES,
    DEFAULT_MASS_SCALES,
    DEFAULT_NOISE_PROBS,
    OBS_ATTACKS,
    SEARCH_SAMPLERS,
    episode_columns,
    evaluate_robustness,
    parse_grid,
)
from sb3_robust.evaluation.plots import plot_attack_curves, plot_heatmap, plot_parameter_curves
from sb3_robust.evaluation.report import package_versions, source_commit, write_report
from sb3_robust.evaluation.statistics import (
    attack_summary,
    bootstrap_ci,
    compare,
    contender_summary,
    cvar,
    format_table,
    iqm,
    member_summary,
    parameter_columns,
    summarize,
)

__all__ = [
    "ATTACK_KINDS",
    "ATTACK_SCALES",
    "DEFAULT_MASS_SCALES",
    "DEFAULT_NOISE_PROBS",
    "GRADIENT_ATTACKS",
    "LEADING_COLUMNS",
    "NOISE_MODES",
    "OBS_ATTACKS",
    "SEARCH_SAMPLERS",
    "TRAILING_COLUMNS",
    "Axis",
    "ObservationAttack",
    "attack_summary",
    "attacked_value",
    "bootstrap_ci",
    "check_attack",
    "compare",
    "contender_summary",
    "cvar",
    "episode_columns",
    "evaluate_robustness",
    "format_table",
    "iqm",
    "make_plan",
    "member_summary",
    "package_versions",
    "parameter_columns",
    "parse_axis",
    "parse_grid",
    "plot_attack_curves",
    "plot_heatmap",
    "plot_parameter_curves",
    "source_commit",
    "summarize",
    "write_report",
]
