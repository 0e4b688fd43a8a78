"""
Robustness evaluation of trained agents, one module per job: the episodes of one cell (:mod:`.episodes`), the grid
and its workers (:mod:`.grid`), the worst-case search (:mod:`.search`), observation attacks (:mod:`.attacks`),
statistics with bootstrap intervals (:mod:`.statistics`), plots (:mod:`.plots`) and the report files (:mod:`.report`).

The names below are imported on first use (PEP 562), so that a process that needs one job (an evaluation worker
runs :mod:`.grid` and :mod:`.episodes` only) does not import the others (matplotlib, scipy).
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sb3_robust.evaluation.attacks import (
        ATTACK_KINDS,
        GRADIENT_ATTACKS,
        MAX_ATTACK_STEPS,
        STEP_SIZE_RANGE,
        ObservationAttack,
        attacked_value,
        check_attack,
    )
    from sb3_robust.evaluation.episodes import LEADING_COLUMNS, NOISE_MODES, TRAILING_COLUMNS, Axis, make_plan, parse_axis
    from sb3_robust.evaluation.grid import (
        ATTACK_SCALES,
        DEFAULT_MASS_SCALES,
        DEFAULT_NOISE_PROBS,
        EPS_RANGE,
        FACTOR_RANGE,
        OBS_ATTACKS,
        SEARCH_SAMPLERS,
        episode_columns,
        evaluate_robustness,
        parse_grid,
    )
    from sb3_robust.evaluation.plots import plot_attack_curves, plot_heatmap, plot_parameter_curves
    from sb3_robust.evaluation.report import (
        ReportExistsError,
        existing_report,
        free_report_dir,
        package_versions,
        source_commit,
        write_report,
    )
    from sb3_robust.evaluation.statistics import (
        NO_INTERVAL,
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


#: public name → module that defines it
_LAZY: dict[str, str] = {
    "ATTACK_KINDS": "sb3_robust.evaluation.attacks",
    "GRADIENT_ATTACKS": "sb3_robust.evaluation.attacks",
    "MAX_ATTACK_STEPS": "sb3_robust.evaluation.attacks",
    "ObservationAttack": "sb3_robust.evaluation.attacks",
    "STEP_SIZE_RANGE": "sb3_robust.evaluation.attacks",
    "attacked_value": "sb3_robust.evaluation.attacks",
    "check_attack": "sb3_robust.evaluation.attacks",
    "Axis": "sb3_robust.evaluation.episodes",
    "LEADING_COLUMNS": "sb3_robust.evaluation.episodes",
    "NOISE_MODES": "sb3_robust.evaluation.episodes",
    "TRAILING_COLUMNS": "sb3_robust.evaluation.episodes",
    "make_plan": "sb3_robust.evaluation.episodes",
    "parse_axis": "sb3_robust.evaluation.episodes",
    "ATTACK_SCALES": "sb3_robust.evaluation.grid",
    "DEFAULT_MASS_SCALES": "sb3_robust.evaluation.grid",
    "DEFAULT_NOISE_PROBS": "sb3_robust.evaluation.grid",
    "EPS_RANGE": "sb3_robust.evaluation.grid",
    "FACTOR_RANGE": "sb3_robust.evaluation.grid",
    "OBS_ATTACKS": "sb3_robust.evaluation.grid",
    "SEARCH_SAMPLERS": "sb3_robust.evaluation.grid",
    "episode_columns": "sb3_robust.evaluation.grid",
    "evaluate_robustness": "sb3_robust.evaluation.grid",
    "parse_grid": "sb3_robust.evaluation.grid",
    "plot_attack_curves": "sb3_robust.evaluation.plots",
    "plot_heatmap": "sb3_robust.evaluation.plots",
    "plot_parameter_curves": "sb3_robust.evaluation.plots",
    "ReportExistsError": "sb3_robust.evaluation.report",
    "existing_report": "sb3_robust.evaluation.report",
    "free_report_dir": "sb3_robust.evaluation.report",
    "package_versions": "sb3_robust.evaluation.report",
    "source_commit": "sb3_robust.evaluation.report",
    "write_report": "sb3_robust.evaluation.report",
    "NO_INTERVAL": "sb3_robust.evaluation.statistics",
    "attack_summary": "sb3_robust.evaluation.statistics",
    "bootstrap_ci": "sb3_robust.evaluation.statistics",
    "compare": "sb3_robust.evaluation.statistics",
    "contender_summary": "sb3_robust.evaluation.statistics",
    "cvar": "sb3_robust.evaluation.statistics",
    "format_table": "sb3_robust.evaluation.statistics",
    "iqm": "sb3_robust.evaluation.statistics",
    "member_summary": "sb3_robust.evaluation.statistics",
    "parameter_columns": "sb3_robust.evaluation.statistics",
    "summarize": "sb3_robust.evaluation.statistics",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sb3_robust.evaluation' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = [
    "ATTACK_KINDS",
    "ATTACK_SCALES",
    "DEFAULT_MASS_SCALES",
    "DEFAULT_NOISE_PROBS",
    "EPS_RANGE",
    "FACTOR_RANGE",
    "GRADIENT_ATTACKS",
    "LEADING_COLUMNS",
    "MAX_ATTACK_STEPS",
    "NOISE_MODES",
    "NO_INTERVAL",
    "OBS_ATTACKS",
    "SEARCH_SAMPLERS",
    "STEP_SIZE_RANGE",
    "TRAILING_COLUMNS",
    "Axis",
    "ObservationAttack",
    "ReportExistsError",
    "attack_summary",
    "attacked_value",
    "bootstrap_ci",
    "check_attack",
    "compare",
    "contender_summary",
    "cvar",
    "episode_columns",
    "evaluate_robustness",
    "existing_report",
    "format_table",
    "free_report_dir",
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
