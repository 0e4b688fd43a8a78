"""
The report of a benchmark study (``sb3-robust benchmark report``), written from the storage alone: every COMPLETE
trial holds its cell's per-episode table, so any machine that reaches the storage can write it.

The report folder (``<out>/report/``; ``report_2/``, ... when one is there already: an earlier report is never
replaced silently, ``--overwrite`` replaces it):

- ``<env>/<evaluation>/benchmark_*``: per env and evaluation, :func:`~sb3_robust.evaluation.write_report`'s files
  over every contender's
  seeds: ``contenders.csv`` (per contender and metric, the median and the interquartile mean across seeds with 95 %
  bootstrap intervals: nominal return, worst case on the grid, at the box's vertices and by search, normalised
  area, CVaR, strongest attack per ε), ``comparison.csv`` (each pair: do the IQM intervals overlap), the
  per-episode, per-cell and per-run tables, the parameter and attack curves with their bands (PNG), and
  ``reference.csv`` (each contender's nominal return over the ``reference`` contender's, run by run);
- ``<env>/learning_curves.csv``/``.png``: the evaluations during training (``training.eval_freq``);
- ``summary.json`` and ``summary.md``: the spec (its name, hash and text), the exact command, the package
  versions, the source commit, the seeds, the budgets, every cell (its trial, worker, seconds, retries, the
  checkpoint it resumed from), and per env the contenders' table and the comparisons.

Every file is written atomically.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import shlex
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
from optuna.trial import TrialState

from sb3_robust.benchmark.spec import EvaluationSpec, Spec
from sb3_robust.benchmark.study import (
    CELL_PARAM,
    DUPLICATE_ATTR,
    ERROR_ATTR,
    INFO_ATTR,
    completed,
    episodes_table,
    missing_cells,
)
from sb3_robust.common.files import atomic_path

#: the metrics of the summary's tables, in order, with their headers
METRICS = {
    "nominal_return": "nominal",
    "cvar_return": "CVaR 10 %",
    "worst_case_return": "worst (grid)",
    "vertex_worst_return": "worst (vertices)",
    "search_worst_return": "worst (search)",
    "normalized_auc": "normalised area",
    "nominal_std": "std (nominal)",
    "success_rate": "success rate",
}
#: the metrics of a parameter grid: an evaluation without one has only the nominal point, where they equal it
GRID_METRICS = ("worst_case_return", "vertex_worst_return", "search_worst_return", "normalized_auc", "overall_worst_return")
#: how the comparisons name the other metrics
LABELS = {**METRICS, "overall_worst_return": "worst (grid and search)", "cvar_return": "CVaR of the returns (10 %)"}
#: the file prefix of the per-env reports
PREFIX = "benchmark"


class IncompleteStudy(ValueError):
    """A report asked for while cells are missing: the message names them."""


def study_tables(spec: Spec, study: optuna.Study) -> dict[tuple[str, str], pd.DataFrame]:
    """
    The per-episode table of each env and evaluation: every cell's episodes, in the spec's order of cells.

    :param spec: the spec
    :param study: its study
    :return: (env id, evaluation name) → table
    :raises IncompleteStudy: naming the cells without a COMPLETE trial (and the error of those that failed)
    """
    missing = missing_cells(spec, study)
    if missing:
        errors = {}
        for trial in study.get_trials(deepcopy=False, states=(TrialState.FAIL,)):
            if ERROR_ATTR in trial.user_attrs:
                errors[trial.params.get(CELL_PARAM)] = trial.user_attrs[ERROR_ATTR]
        shown = [f"{cell}" + (f" (failed: {errors[cell]})" if cell in errors else "") for cell in missing[:5]]
        more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
        raise IncompleteStudy(
            f"{len(missing)} of {len(spec.cells())} cells are not finished: {'; '.join(shown)}{more} "
            "(run the study again with --resume)"
        )
    done = completed(study)
    tables = {}
    for env in spec.envs:
        for name in spec.evaluations:
            frames = [episodes_table(done[cell.id], name) for cell in spec.cells() if cell.env.id == env.id]
            tables[env.id, name] = pd.concat(frames, ignore_index=True)
    return tables


def reference_table(per_member: pd.DataFrame, reference: str, confidence: float = 0.95) -> pd.DataFrame:
    """
    Each contender's nominal return divided by the reference contender's, run by run (the same evaluation
    episodes, so the ratio is paired), with the IQM across runs and its bootstrap interval.

    :param per_member: an env's ``benchmark_per_member.csv``
    :param reference: the reference contender
    :param confidence: the intervals' level
    :return: one row per contender: ``model``, ``n_members``, ``iqm``, ``iqm_ci_low``, ``iqm_ci_high``, ``min``, ``max``
    """
    from sb3_robust.evaluation import bootstrap_ci, iqm

    base = float(per_member.loc[per_member["model"] == reference, "nominal_return"].mean())
    records = []
    for model, rows in per_member.groupby("model", sort=False):
        ratios = rows["nominal_return"].to_numpy(dtype=float) / base
        low, high = bootstrap_ci(ratios, "iqm", confidence) if len(ratios) >= 2 else (math.nan, math.nan)
        records.append(
            {
                "model": model,
                "n_members": len(ratios),
                "iqm": iqm(ratios),
                "iqm_ci_low": low,
                "iqm_ci_high": high,
                "min": float(ratios.min()),
                "max": float(ratios.max()),
            }
        )
    return pd.DataFrame.from_records(records)


def curves_table(spec: Spec, study: optuna.Study, env_id: str) -> pd.DataFrame:
    """
    The learning curves of an env's cells (``training.eval_freq``): one row per contender, seed and evaluation.

    :param spec: the spec
    :param study: its study
    :param env_id: the env
    :return: columns ``model``, ``seed``, ``timesteps``, ``return`` (empty without curves)
    """
    done = completed(study)
    rows = []
    for cell in spec.cells():
        if cell.env.id != env_id:
            continue
        for seed, curve in done[cell.id].user_attrs.get(INFO_ATTR, {}).get("curves", {}).items():
            for step, value in zip(curve["timesteps"], curve["returns"], strict=True):
                rows.append((cell.contender.name, int(seed), int(step), float(value)))
    return pd.DataFrame(rows, columns=["model", "seed", "timesteps", "return"])


def pruning_table(spec: Spec, study: optuna.Study, env_id: str) -> pd.DataFrame:
    """
    The pruning rounds of an env's cells that prune (AEAP): one row per contender, seed and round.

    :param spec: the spec
    :param study: its study
    :param env_id: the env
    :return: columns ``model``, ``seed``, ``timestep``, ``n_active``, ``active``, ``pruned_performance``,
        ``pruned_redundancy`` (JSON lists; a redundancy entry is ``[pruned, kept]``) and ``reference`` (``R``);
        empty without pruning
    """
    done = completed(study)
    rows = []
    for cell in spec.cells():
        if cell.env.id != env_id:
            continue
        for seed, rounds in done[cell.id].user_attrs.get(INFO_ATTR, {}).get("pruning", {}).items():
            for record in rounds:
                rows.append(
                    (
                        cell.contender.name,
                        int(seed),
                        int(record["timestep"]),
                        len(record["active"]),
                        json.dumps(record["active"]),
                        json.dumps(record["performance"]),
                        json.dumps(record["redundancy"]),
                        float(record["reference"]),
                    )
                )
    columns = ["model", "seed", "timestep", "n_active", "active", "pruned_performance", "pruned_redundancy", "reference"]
    return pd.DataFrame(rows, columns=columns)


def _new_plot() -> Any:
    """One empty axis of a report figure."""
    from matplotlib.figure import Figure

    return Figure(figsize=(6.4, 4.0)).add_subplot()


def _save_plot(axis: Any, path: Path, xlabel: str, ylabel: str, title: str) -> Path:
    """Label a report figure's axis, add its legend, and write the figure as a PNG (atomically)."""
    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    axis.set_title(title)
    axis.legend()
    axis.figure.tight_layout()
    with atomic_path(path) as tmp:
        axis.figure.savefig(tmp, format="png", dpi=100)
    return path


def plot_curves(curves: pd.DataFrame, path: Path, env_id: str) -> Path:
    """
    The learning curves: per contender, the IQM across seeds at each evaluation, with its 95 % bootstrap band.

    :param curves: :func:`curves_table`
    :param path: the PNG to write (atomically)
    :param env_id: the env, for the title
    :return: the path
    """
    from sb3_robust.evaluation import bootstrap_ci, iqm

    axis = _new_plot()
    for model, rows in curves.groupby("model", sort=False):
        steps, centre, lows, highs = [], [], [], []
        for step, group in rows.groupby("timesteps"):
            values = group["return"].to_numpy(dtype=float)
            steps.append(step)
            centre.append(iqm(values))
            low, high = bootstrap_ci(values, "iqm") if len(values) >= 2 else (values.min(), values.max())
            lows.append(low)
            highs.append(high)
        axis.plot(steps, centre, label=str(model))
        axis.fill_between(steps, lows, highs, alpha=0.2)
    return _save_plot(axis, path, "environment steps", "evaluation return (IQM across seeds)", f"{env_id}: learning curves")


def compute_table(spec: Spec, study: optuna.Study, env_id: str, per_member: pd.DataFrame) -> pd.DataFrame:
    """
    Each trained run's final nominal return beside the seconds its training took (return against compute: a
    trade-off such as AEAP's pruning shows only on both axes). A packed cell's seconds are shared equally among its
    seeds; the seconds include the learning-curve evaluations during training. A contender with a fixed policy (no
    training) has no row, nor has a cell resumed from a checkpoint (its seconds cover only the part after the resume).

    :param spec: the spec
    :param study: its study
    :param env_id: the env
    :param per_member: an evaluation's per-member table (``model``, ``member``, ``nominal_return``)
    :return: columns ``model``, ``seed``, ``train_seconds``, ``nominal_return`` (empty when nothing trained)
    """
    done = completed(study)
    seconds: dict[tuple[str, int], float] = {}
    for cell in spec.cells():
        info = done[cell.id].user_attrs.get(INFO_ATTR, {})
        if cell.env.id != env_id or not info.get("trained") or info.get("resumed_from") is not None:
            continue  # not trained here, or resumed: its seconds are not its whole training
        seeds = info.get("seeds") or list(cell.seeds)
        for seed in seeds:
            seconds[cell.contender.name, int(seed)] = float(info["train_seconds"]) / len(seeds)
    rows = []
    for row in per_member.itertuples(index=False):
        seed = spec.seeds[int(row.member)]
        if (row.model, seed) in seconds:
            rows.append((row.model, seed, seconds[row.model, seed], float(row.nominal_return)))
    return pd.DataFrame(rows, columns=["model", "seed", "train_seconds", "nominal_return"])


def compute_rows(table: pd.DataFrame) -> list[dict[str, Any]]:
    """
    Per contender of a :func:`compute_table`: the IQM across seeds of the training seconds and of the nominal
    return, each with its 95 % bootstrap interval (none with one seed).

    :param table: :func:`compute_table`
    :return: one record per contender, in the table's order
    """
    from sb3_robust.evaluation import bootstrap_ci, iqm

    records = []
    for model, rows in table.groupby("model", sort=False):
        record: dict[str, Any] = {"model": model, "n_members": len(rows)}
        for key in ("train_seconds", "nominal_return"):
            values = rows[key].to_numpy(dtype=float)
            low, high = bootstrap_ci(values, "iqm") if len(values) >= 2 else (math.nan, math.nan)
            record.update({key: iqm(values), f"{key}_ci_low": low, f"{key}_ci_high": high})
        records.append(record)
    return records


def plot_compute(table: pd.DataFrame, path: Path, env_id: str) -> Path:
    """
    Return against training time: each run a small dot, each contender's IQM a large one with its 95 % bootstrap
    intervals on both axes.

    :param table: :func:`compute_table`
    :param path: the PNG to write (atomically)
    :param env_id: the env, for the title
    :return: the path
    """
    axis = _new_plot()
    for record in compute_rows(table):
        rows = table[table["model"] == record["model"]]
        dots = axis.scatter(rows["train_seconds"] / 60, rows["nominal_return"], s=12, alpha=0.4)
        x, y = record["train_seconds"] / 60, record["nominal_return"]
        bounds = [record[f"{key}_ci_{side}"] for key in ("train_seconds", "nominal_return") for side in ("low", "high")]
        xerr = yerr = None
        if not any(math.isnan(b) for b in bounds):
            xerr = [[x - bounds[0] / 60], [bounds[1] / 60 - x]]
            yerr = [[y - bounds[2]], [bounds[3] - y]]
        axis.errorbar(x, y, xerr=xerr, yerr=yerr, fmt="o", color=dots.get_facecolor()[0][:3], label=str(record["model"]))
    return _save_plot(
        axis, path, "training time per run (minutes)", "final nominal return", f"{env_id}: return against training time"
    )


def _digits(value: float) -> int:
    """Decimals that show a value to about four significant digits (one at least past 1 000)."""
    magnitude = abs(value)
    return 3 if magnitude < 10 else 2 if magnitude < 100 else 1


def _interval(row: pd.Series, digits: int | None = None) -> str:
    """``IQM [low, high]`` of a contenders row (no interval with one seed)."""
    digits = _digits(row["iqm"]) if digits is None else digits
    value = f"{row['iqm']:.{digits}f}"
    if math.isfinite(row["iqm_ci_low"]) and math.isfinite(row["iqm_ci_high"]):
        value += f" [{row['iqm_ci_low']:.{digits}f}, {row['iqm_ci_high']:.{digits}f}]"
    return value


def shown_metrics(contenders: pd.DataFrame, has_grid: bool) -> list[str]:
    """
    The metrics a summary shows: those of :data:`METRICS` the table has (the grid's only with a parameter grid),
    then the strongest attack's return at each ε.

    :param contenders: the ``benchmark_contenders.csv`` of an env and evaluation
    :param has_grid: whether the evaluation has parameter axes
    :return: metric names
    """
    present = set(contenders["metric"]) if len(contenders) else set()
    metrics = [m for m in METRICS if m in present and (has_grid or m not in GRID_METRICS)]
    return metrics + [m for m in pd.unique(contenders["metric"]) if str(m).startswith("strongest_attack_return")]


def contenders_markdown(contenders: pd.DataFrame, reference: dict[str, Any] | None = None, has_grid: bool = True) -> str:
    """
    The summary's table of one env and evaluation: a row per contender, a column per metric (IQM across seeds with
    its 95 % bootstrap interval), the strongest attack's return at each ε, then the ratio to the reference.

    :param contenders: the ``benchmark_contenders.csv`` of the env and evaluation
    :param reference: the reference ratios (``{"contender": name, "ratios": [rows of benchmark_reference.csv]}``)
    :param has_grid: whether the evaluation has parameter axes (without, the grid's metrics equal the nominal one)
    :return: a Markdown table
    """
    metrics = shown_metrics(contenders, has_grid)
    headers = ["contender", "seeds", *(METRICS.get(m, str(m).replace("strongest_attack_return@", "attack ")) for m in metrics)]
    ratios = {row["model"]: row for row in reference["ratios"]} if reference else {}
    if reference:
        headers.append(f"nominal / {reference['contender']}'s")
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    for model, rows in contenders.groupby("model", sort=False):
        by_metric = {row["metric"]: row for _, row in rows.iterrows()}
        cells = [str(model), str(int(rows["n_members"].max()))]
        cells += [_interval(by_metric[m], digits=3 if m == "success_rate" else 1) if m in by_metric else "–" for m in metrics]
        if reference:
            cells.append(_interval(pd.Series(ratios[model]), digits=3) if model in ratios else "–")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def comparison_sentences(comparison: pd.DataFrame, metrics: Sequence[str] | None = None) -> list[str]:
    """
    One line per pair and metric: whose IQM interval lies higher, or that the intervals overlap.

    :param comparison: the env's ``benchmark_comparison.csv``
    :param metrics: the metrics to compare (default: all of the table)
    :return: the lines
    """
    lines = []
    for _, row in comparison.iterrows():
        if metrics is not None and row["metric"] not in metrics:
            continue
        metric = LABELS.get(row["metric"], str(row["metric"]).replace("strongest_attack_return@", "strongest attack at "))
        a, b = row["model_a"], row["model_b"]
        if row["verdict"] == "overlap":
            lines.append(f"- {metric}: {a} and {b} overlap")
        elif row["verdict"] in ("a", "b"):
            high, low = (a, b) if row["verdict"] == "a" else (b, a)
            lines.append(f"- {metric}: {high} above {low} (the intervals do not overlap)")
        # no line where a side has one run (a fixed policy, one seed): no interval, no verdict
    return lines


def free_folder(out: Path) -> Path:
    """
    The folder of a new report that replaces none.

    :param out: the study's output folder
    :return: ``<out>/report``, or the first of ``report_2``, ``report_3``, ... that does not exist
    """
    folder, number = out / "report", 1
    while folder.exists():
        number += 1
        folder = out / f"report_{number}"
    return folder


def _wall_seconds(spec: Spec, study: optuna.Study) -> float:
    """The study's wall time: from the first cell's start to the last cell's end (a resumed study counts its pause)."""
    trials = [completed(study)[cell.id] for cell in spec.cells()]
    starts = [t.datetime_start for t in trials if t.datetime_start is not None]
    ends = [t.datetime_complete for t in trials if t.datetime_complete is not None]
    return round((max(ends) - min(starts)).total_seconds(), 1) if starts and ends else 0.0


def _cells(spec: Spec, study: optuna.Study) -> list[dict[str, Any]]:
    """What each cell did: its trial, worker, seconds, the checkpoint it resumed from, how often it was retried."""
    done = completed(study)
    failed: dict[str, int] = {}
    for trial in study.get_trials(deepcopy=False, states=(TrialState.FAIL,)):
        cell = trial.params.get(CELL_PARAM)
        if cell is not None and not trial.user_attrs.get("surplus") and not trial.user_attrs.get(DUPLICATE_ATTR):
            failed[cell] = failed.get(cell, 0) + 1
    records = []
    for cell in spec.cells():
        trial = done[cell.id]
        info = dict(trial.user_attrs.get(INFO_ATTR, {}))
        info.pop("models", None)
        records.append(
            {
                "cell": cell.id,
                "trial": trial.number,
                "worker": trial.user_attrs.get("worker"),
                "failed_trials": failed.get(cell.id, 0),
                **info,
            }
        )
    return records


def write_benchmark_report(
    spec: Spec,
    study: optuna.Study,
    out: Path,
    command: Sequence[str],
    storage: str,
    overwrite: bool = False,
) -> Path:
    """
    Write the study's report.

    :param spec: the spec
    :param study: its study (every cell COMPLETE)
    :param out: the study's output folder
    :param command: the command line to print in the summary
    :param storage: the storage, as the summary names it (passwords hidden)
    :param overwrite: replace ``<out>/report`` rather than writing a new folder beside it
    :return: the report folder
    :raises IncompleteStudy: while cells are missing
    """
    from sb3_robust.evaluation.report import package_versions, source_commit

    tables = study_tables(spec, study)
    target = out / "report" if overwrite else free_folder(out)
    folder = out / f".report-{os.getpid()}"  # written whole, then renamed: a killed report leaves no half folder
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    results: dict[str, Any] = {}
    sections = []
    for env in spec.envs:
        results[env.id] = {"budget": env.budget, "evaluations": {}}
        section = [f"## {env.id} (budget {env.budget} steps per run)", ""]
        for name, evaluation in spec.evaluations.items():
            where = Path(env.folder) / name
            found = _evaluation_report(spec, tables[env.id, name], folder / where, env.id, evaluation)
            _compute_report(spec, study, env.id, found, folder / where)
            found["files"] = {key: str(where / Path(path).name) for key, path in found["files"].items()}
            results[env.id]["evaluations"][name] = found
            section += [f"### {name}", "", _settings_line(evaluation), ""]
            contenders = pd.DataFrame.from_records(found["contenders"])
            has_grid = bool(evaluation.arguments["params"])
            if len(contenders):
                section += [contenders_markdown(contenders, found.get("reference"), has_grid), ""]
                shown = shown_metrics(contenders, has_grid)
                section += [*comparison_sentences(pd.DataFrame.from_records(found["comparison"]), shown), ""]
            if found.get("compute"):
                section += [_compute_line(found["compute"], found["files"]["compute_plot"]), ""]
        curves = curves_table(spec, study, env.id)
        if len(curves):
            (folder / env.folder).mkdir(parents=True, exist_ok=True)
            with atomic_path(folder / env.folder / "learning_curves.csv") as tmp:
                curves.to_csv(tmp, index=False)
            plot_curves(curves, folder / env.folder / "learning_curves.png", env.id)
            results[env.id]["learning_curves"] = [f"{env.folder}/learning_curves.csv", f"{env.folder}/learning_curves.png"]
            section += [f"Learning curves: `{env.folder}/learning_curves.png`", ""]
        pruning = pruning_table(spec, study, env.id)
        if len(pruning):
            (folder / env.folder).mkdir(parents=True, exist_ok=True)
            with atomic_path(folder / env.folder / "pruning.csv") as tmp:
                pruning.to_csv(tmp, index=False)
            results[env.id]["pruning"] = f"{env.folder}/pruning.csv"
            last = pruning.groupby(["model", "seed"], sort=False)["n_active"].last().groupby(level=0, sort=False)
            actors = "; ".join(f"{model} {', '.join(map(str, values))}" for model, values in last)
            section += [f"Pruning rounds: `{env.folder}/pruning.csv`; active actors at the end, per seed: {actors}", ""]
        sections.append("\n".join(section))
    source = source_commit()
    summary: dict[str, Any] = {
        "spec": spec.name,
        "description": spec.description,
        "spec_hash": spec.hash,
        "spec_file": str(spec.path) if spec.path else None,
        "spec_data": spec.data,
        "study": study.study_name,
        "storage": storage,
        "command": study.user_attrs.get("command", shlex.join(command)),
        "report_command": shlex.join(command),
        "versions": package_versions(),
        "source": source,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "seeds": list(spec.seeds),
        "evaluation_seeds": {name: e.arguments["seed"] for name, e in spec.evaluations.items()},
        "cells": _cells(spec, study),
        "wall_seconds": _wall_seconds(spec, study),
        "results": results,
    }
    commit = (
        "not a git checkout" if source is None else source["commit"] + (" (uncommitted changes)" if source["dirty"] else "")
    )
    markdown = [
        f"# Benchmark: {spec.name}",
        "",
        *([spec.description, ""] if spec.description else []),
        f"- command: `{summary['command']}`"
        + (f" (this report: `{summary['report_command']}`)" if summary["report_command"] != summary["command"] else ""),
        f"- spec: `{summary['spec_file']}` (hash {spec.hash[:12]}), study `{study.study_name}` on {storage}",
        f"- training seeds: {', '.join(map(str, spec.seeds))}; evaluation episodes from seed "
        + ", ".join(f"{seed} ({name})" for name, seed in summary["evaluation_seeds"].items()),
        f"- source commit: {commit}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in summary["versions"].items() if v),
        f"- date: {summary['date']}",
        f"- wall time: {summary['wall_seconds'] / 60:.1f} min from the first cell's start to the last cell's end "
        f"({len({c['worker'] for c in summary['cells']})} worker processes ran them)",
        "",
        "Each value: the interquartile mean across seeds, with its 95 % bootstrap interval.",
        "",
        *sections,
        "",
        "## Cells",
        "",
        "| cell | trial | worker | failed trials | trained steps | resumed from | train s | eval s |",
        "|---|---|---|---|---|---|---|---|",
        *(
            f"| {c['cell']} | {c['trial']} | {c['worker']} | {c['failed_trials']} | {c.get('trained', '')} | "
            f"{c.get('resumed_from') if c.get('resumed_from') is not None else '–'} | {c.get('train_seconds', '')} | "
            f"{c.get('eval_seconds', '')} |"
            for c in summary["cells"]
        ),
    ]
    with atomic_path(folder / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    with atomic_path(folder / "summary.md") as tmp:
        tmp.write_text("\n".join(markdown) + "\n")
    if spec.path is not None:
        with atomic_path(folder / "spec.yml") as tmp:
            tmp.write_text(Path(spec.path).read_text())
    if target.exists():  # --overwrite: the earlier report goes once the new one is complete
        aside = out / f".report-old-{os.getpid()}"
        target.rename(aside)
        folder.rename(target)
        shutil.rmtree(aside)
    else:
        folder.rename(target)
    return target


def _compute_report(spec: Spec, study: optuna.Study, env_id: str, found: dict[str, Any], folder: Path) -> None:
    """Add an evaluation's return-against-training-time table, plot and per-contender IQMs to ``found``."""
    if "per_member" not in found["files"]:
        return
    table = compute_table(spec, study, env_id, pd.read_csv(found["files"]["per_member"]))
    if not len(table):
        return
    found["files"]["compute"] = str(folder / f"{PREFIX}_compute.csv")
    with atomic_path(Path(found["files"]["compute"])) as tmp:
        table.to_csv(tmp, index=False)
    found["files"]["compute_plot"] = str(plot_compute(table, folder / f"{PREFIX}_compute.png", env_id))
    found["compute"] = compute_rows(table)


def _compute_line(rows: Sequence[dict[str, Any]], plot: str) -> str:
    """The training time per run of each contender, in one line of the summary."""
    times = []
    for row in rows:
        text = f"{row['model']} {row['train_seconds'] / 60:.1f}"
        if not math.isnan(row["train_seconds_ci_low"]):
            text += f" [{row['train_seconds_ci_low'] / 60:.1f}, {row['train_seconds_ci_high'] / 60:.1f}]"
        times.append(text)
    return f"Training time per run, minutes: {'; '.join(times)} (return against it: `{plot}`)"


def _settings_line(evaluation: Any) -> str:
    """What an evaluation plays, in one line."""
    arguments = evaluation.arguments
    parts = [f"{arguments['n_episodes']} episodes per cell from seed {arguments['seed']}"]
    if arguments["params"]:
        parts.append("params " + ", ".join(f"{axis} x {values}" for axis, values in arguments["params"].items()))
    if arguments.get("noise_probs"):
        parts.append(f"action noise {arguments['noise_probs']} ({arguments['noise_mode']})")
    if arguments.get("obs_attacks"):
        parts.append(f"attacks {arguments['obs_attacks']} at eps {arguments['eps']}")
    if arguments["worst_case_search"]:
        parts.append(f"worst-case search ({arguments['search_trials']} trials)")
    if not arguments["deterministic"]:
        parts.append("sampled actions")
    if arguments["discount"] != 1.0:
        parts.append(f"returns discounted by {arguments['discount']}")
    if evaluation.env_kwargs:
        parts.append(f"env_kwargs {evaluation.env_kwargs}")
    if evaluation.success_threshold is not None:
        parts.append(f"an episode returning at least {evaluation.success_threshold:g} is a success")
    return "Evaluation: " + "; ".join(parts) + "."


def _evaluation_report(spec: Spec, df: pd.DataFrame, folder: Path, env_id: str, evaluation: EvaluationSpec) -> dict[str, Any]:
    """One env's and one evaluation's files (:func:`~sb3_robust.evaluation.write_report`), and what they hold."""
    from sb3_robust.evaluation import write_report

    seeds = {index: seed for index, seed in enumerate(spec.seeds)}
    paths = write_report(
        df,
        folder,
        prefix=PREFIX,
        env_id=env_id,
        metadata={"spec": spec.name, "spec_hash": spec.hash, "member_seeds": seeds},
        overwrite=True,
        success_threshold=evaluation.success_threshold,
    )
    settings = dict(evaluation.arguments)
    if evaluation.success_threshold is not None:
        settings["success_threshold"] = evaluation.success_threshold
    found: dict[str, Any] = {"settings": settings, "contenders": [], "comparison": []}
    if "contenders" in paths:
        found["contenders"] = pd.read_csv(paths["contenders"]).to_dict(orient="records")
    if "comparison" in paths:
        found["comparison"] = pd.read_csv(paths["comparison"]).to_dict(orient="records")
    reference = evaluation.reference or spec.reference
    if reference is not None and "per_member" in paths:
        table = reference_table(pd.read_csv(paths["per_member"]), reference)
        paths["reference"] = folder / f"{PREFIX}_reference.csv"
        with atomic_path(paths["reference"]) as tmp:
            table.to_csv(tmp, index=False)
        found["reference"] = {"contender": reference, "ratios": table.to_dict(orient="records")}
    found["files"] = {key: str(path) for key, path in paths.items()}
    return found


__all__ = [
    "IncompleteStudy",
    "comparison_sentences",
    "contenders_markdown",
    "free_folder",
    "study_tables",
    "write_benchmark_report",
]
