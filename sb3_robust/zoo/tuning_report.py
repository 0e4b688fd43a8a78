"""
The report of a tuning study: the best trial, a table of all trials, and PNG plots of the optimisation history
and of the parameter importances. Every file is written atomically.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
import yaml
from optuna.trial import TrialState

from sb3_robust.common.files import atomic_path
from sb3_robust.zoo.tuning import DIVERGED_ATTR, SURPLUS_ATTR, WORKER_ATTR

#: the state a report gives a trial that was not run because the study total was reached (optuna's FAIL)
SURPLUS_STATE = "SURPLUS"


def trial_state(trial: optuna.trial.FrozenTrial) -> str:
    """
    A trial's state as the report names it: optuna's, except ``SURPLUS`` for a trial beyond the study total,
    which optuna records as FAIL though it was never run (:func:`~sb3_robust.zoo.tuning.run_study`).

    :param trial: the trial
    :return: the state's name
    """
    if trial.state == TrialState.FAIL and trial.user_attrs.get(SURPLUS_ATTR):
        return SURPLUS_STATE
    return trial.state.name


def trial_counts(study: optuna.Study) -> dict[str, int]:
    """
    How many trials are in each state (:func:`trial_state`), the states with none left out.

    :param study: the study
    :return: state name → count, in optuna's order of states, ``SURPLUS`` after ``FAIL``
    """
    counts = {name: 0 for name in [state.name for state in TrialState] + [SURPLUS_STATE]}
    for trial in study.get_trials(deepcopy=False):
        counts[trial_state(trial)] += 1
    return {name: count for name, count in counts.items() if count}


def trials_table(study: optuna.Study) -> pd.DataFrame:
    """
    One row per trial: number, state (``SURPLUS`` for a trial not run because the study total was reached),
    value, start, duration, parameters (``params_<name>``), the worker that
    ran it, and which trial it retries (``retry_of``, for a trial queued again after its worker died).

    :param study: the study
    :return: the table
    """
    rows = []
    for trial in study.get_trials(deepcopy=False):
        duration = (
            (trial.datetime_complete - trial.datetime_start).total_seconds()
            if trial.datetime_complete is not None and trial.datetime_start is not None
            else None
        )
        row: dict[str, Any] = {
            "number": trial.number,
            "state": trial_state(trial),
            "value": trial.value,
            "datetime_start": trial.datetime_start,
            "duration_s": duration,
            "worker": trial.user_attrs.get(WORKER_ATTR),
            "retry_of": trial.system_attrs.get("failed_trial"),
            "surplus": bool(trial.user_attrs.get(SURPLUS_ATTR, False)),
            "diverged": trial.user_attrs.get(DIVERGED_ATTR),
        }
        row.update({f"params_{name}": value for name, value in trial.params.items()})
        rows.append(row)
    return pd.DataFrame(rows)


def _best(study: optuna.Study) -> optuna.trial.FrozenTrial | None:
    """The best COMPLETE trial, ``None`` if there is none."""
    if not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        return None
    return study.best_trial


def _save_figure(axes: Any, path: Path) -> None:
    """Save the figure of a matplotlib ``Axes`` (what optuna's matplotlib plots return), atomically."""
    import matplotlib.pyplot as plt

    figure = axes.figure if hasattr(axes, "figure") else axes.flat[0].figure
    figure.set_size_inches(8, 5)
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=100)
    plt.close(figure)


def write_tuning_report(study: optuna.Study, out_dir: str | os.PathLike, train_command: str | None = None) -> dict[str, Path]:
    """
    Write the report of a study into ``out_dir``: ``trials.csv``, ``best_trial.yml``, ``summary.md``,
    ``optimization_history.png`` and ``param_importances.png`` (the plots need one, resp. two, complete trials;
    the summary says why one is missing).

    :param study: the study
    :param out_dir: the folder (created)
    :param train_command: the command that trains with the best trial's parameters, printed in the summary
    :return: the files written, by name
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from optuna.visualization.matplotlib import plot_optimization_history, plot_param_importances

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    table = trials_table(study)
    paths["trials_csv"] = out / "trials.csv"
    with atomic_path(paths["trials_csv"]) as tmp:
        table.to_csv(tmp, index=False)

    counts = trial_counts(study)
    best = _best(study)
    best_entry: dict[str, Any] = {"study": study.study_name, "trials": counts}
    if best is not None:
        value = best.value if best.value is not None else math.nan  # a COMPLETE trial has its value
        best_entry.update({"number": best.number, "value": float(value), "params": dict(best.params)})
    paths["best_trial_yml"] = out / "best_trial.yml"
    with atomic_path(paths["best_trial_yml"]) as tmp:
        tmp.write_text(yaml.safe_dump(best_entry, sort_keys=False))

    notes = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # optuna's matplotlib plots are experimental
        if best is not None:
            paths["history_png"] = out / "optimization_history.png"
            _save_figure(plot_optimization_history(study), paths["history_png"])
        else:
            notes.append("No optimisation history plot: no trial has completed.")
        try:
            importances = plot_param_importances(study)
        except (ValueError, RuntimeError, ZeroDivisionError) as error:
            notes.append(f"No parameter-importance plot: {error}")
        else:
            paths["importances_png"] = out / "param_importances.png"
            _save_figure(importances, paths["importances_png"])

    lines = [f"# Tuning study {study.study_name}", ""]
    lines.append("Trials: " + ", ".join(f"{count} {state}" for state, count in counts.items()) + ".")
    if SURPLUS_STATE in counts:
        lines.append(f"{counts[SURPLUS_STATE]} {SURPLUS_STATE}: not run, the study total was reached by other trials.")
    retried = table["retry_of"].notna().sum() if "retry_of" in table else 0
    if retried:
        lines.append(f"{retried} trial(s) retried after their worker died.")
    if best is None:
        lines += ["", "No trial has completed yet."]
    else:
        lines += ["", f"## Best trial: {best.number}, value {best.value:.6g}", ""]
        lines += [f"- {name}: {value!r}" for name, value in best.params.items()]
        if train_command:
            lines += ["", "Train with it:", "", f"    {train_command} --trial-id {best.number}"]
        complete = table[table["state"] == "COMPLETE"].sort_values("value", ascending=False).head(10)
        columns = ["number", "value", "duration_s", *[c for c in table.columns if c.startswith("params_")]]
        lines += ["", "## Top trials", "", _markdown(complete[columns])]
    if notes:
        lines += ["", *notes]
    paths["summary_md"] = out / "summary.md"
    with atomic_path(paths["summary_md"]) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return paths


def _markdown(frame: pd.DataFrame) -> str:
    """A small markdown table (no extra dependency)."""

    def cell(value: Any) -> str:
        if isinstance(value, float):
            return "" if math.isnan(value) else f"{value:.4g}"
        return str(value)

    header = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "| " + " | ".join("---" for _ in frame.columns) + " |"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *body])


__all__ = ["SURPLUS_STATE", "trial_counts", "trial_state", "trials_table", "write_tuning_report"]
