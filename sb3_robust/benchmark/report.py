"""
The report of a benchmark study (``sb3-robust benchmark report``), written from the storage alone: every COMPLETE
trial holds its cell's per-episode table, so any machine that reaches the storage can write it.

The report folder (``<out>/report/``; ``report_2/``, ... when one is there already: an earlier report is never
replaced silently, ``--overwrite`` replaces it):

- ``<env>/benchmark_*``: per env, :func:`~sb3_robust.evaluation.write_report`'s files over every contender's
  seeds: ``contenders.csv`` (per contender and metric, the median and the interquartile mean across seeds with 95 %
  bootstrap intervals: nominal return, worst case on the grid, at the box's vertices and by search, normalised
  area, CVaR, strongest attack per ε), ``comparison.csv`` (each pair: do the IQM intervals overlap), the
  per-episode, per-cell and per-run tables, the parameter and attack curves with their bands (PNG);
- ``summary.json`` and ``summary.md``: the spec (its name, hash and text), the exact command, the package
  versions, the source commit, the seeds, the budgets, every cell (its trial, worker, seconds, retries, the
  checkpoint it resumed from), and per env the contenders' table and the comparisons.

Every file is written atomically.
"""

from __future__ import annotations

import datetime
import json
import math
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
from optuna.trial import TrialState

from sb3_robust.benchmark.spec import Spec
from sb3_robust.benchmark.study import CELL_PARAM, ERROR_ATTR, INFO_ATTR, completed, episodes_table, missing_cells
from sb3_robust.common.files import atomic_path

#: the metrics of the summary's tables, in order, with their headers
METRICS = {
    "nominal_return": "nominal",
    "worst_case_return": "worst (grid)",
    "vertex_worst_return": "worst (vertices)",
    "search_worst_return": "worst (search)",
    "normalized_auc": "normalised area",
}
#: how the comparisons name the other metrics
LABELS = {**METRICS, "overall_worst_return": "worst (grid and search)", "cvar_return": "CVaR of the returns (10 %)"}
#: the file prefix of the per-env reports
PREFIX = "benchmark"


class IncompleteStudy(ValueError):
    """A report asked for while cells are missing: the message names them."""


def study_tables(spec: Spec, study: optuna.Study) -> dict[str, pd.DataFrame]:
    """
    The per-episode table of each env: every cell's episodes, in the spec's order of cells.

    :param spec: the spec
    :param study: its study
    :return: env id → table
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
        frames = [episodes_table(done[cell.id]) for cell in spec.cells() if cell.env.id == env.id]
        tables[env.id] = pd.concat(frames, ignore_index=True)
    return tables


def _interval(row: pd.Series) -> str:
    """``IQM [low, high]`` of a contenders row (no interval with one seed)."""
    value = f"{row['iqm']:.1f}"
    if math.isfinite(row["iqm_ci_low"]) and math.isfinite(row["iqm_ci_high"]):
        value += f" [{row['iqm_ci_low']:.1f}, {row['iqm_ci_high']:.1f}]"
    return value


def contenders_markdown(contenders: pd.DataFrame) -> str:
    """
    The summary's table of one env: a row per contender, a column per metric (IQM across seeds with its 95 %
    bootstrap interval), the strongest attack's return at each ε last.

    :param contenders: the env's ``benchmark_contenders.csv``
    :return: a Markdown table
    """
    metrics = [m for m in METRICS if m in set(contenders["metric"])]
    metrics += [m for m in pd.unique(contenders["metric"]) if str(m).startswith("strongest_attack_return")]
    headers = ["contender", "seeds", *(METRICS.get(m, str(m).replace("strongest_attack_return@", "attack ")) for m in metrics)]
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    for model, rows in contenders.groupby("model", sort=False):
        by_metric = {row["metric"]: row for _, row in rows.iterrows()}
        cells = [str(model), str(int(rows["n_members"].max()))]
        cells += [_interval(by_metric[m]) if m in by_metric else "–" for m in metrics]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def comparison_sentences(comparison: pd.DataFrame) -> list[str]:
    """
    One line per pair and metric: whose IQM interval lies higher, or that the intervals overlap.

    :param comparison: the env's ``benchmark_comparison.csv``
    :return: the lines
    """
    lines = []
    for _, row in comparison.iterrows():
        metric = LABELS.get(row["metric"], str(row["metric"]).replace("strongest_attack_return@", "strongest attack at "))
        a, b = row["model_a"], row["model_b"]
        if row["verdict"] == "overlap":
            lines.append(f"- {metric}: {a} and {b} overlap")
        elif row["verdict"] in ("a", "b"):
            high, low = (a, b) if row["verdict"] == "a" else (b, a)
            lines.append(f"- {metric}: {high} above {low} (the intervals do not overlap)")
        else:
            lines.append(f"- {metric}: {a} against {b}: {row['verdict']}")
    return lines


def free_folder(out: Path) -> Path:
    """``<out>/report``, or the first of ``report_2``, ``report_3``, ... that does not exist."""
    folder, number = out / "report", 1
    while folder.exists():
        number += 1
        folder = out / f"report_{number}"
    return folder


def _cells(spec: Spec, study: optuna.Study) -> list[dict[str, Any]]:
    """What each cell did: its trial, worker, seconds, the checkpoint it resumed from, how often it was retried."""
    done = completed(study)
    failed: dict[str, int] = {}
    for trial in study.get_trials(deepcopy=False, states=(TrialState.FAIL,)):
        cell = trial.params.get(CELL_PARAM)
        if cell is not None and not trial.user_attrs.get("surplus"):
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
    from sb3_robust.evaluation import write_report
    from sb3_robust.evaluation.report import package_versions, source_commit

    tables = study_tables(spec, study)
    folder = out / "report" if overwrite else free_folder(out)
    folder.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {}
    sections = []
    for env in spec.envs:
        seeds = {index: seed for index, seed in enumerate(spec.seeds)}
        paths = write_report(
            tables[env.id],
            folder / env.folder,
            prefix=PREFIX,
            env_id=env.id,
            metadata={"spec": spec.name, "spec_hash": spec.hash, "member_seeds": seeds},
            overwrite=True,
        )
        contenders = pd.read_csv(paths["contenders"]) if "contenders" in paths else pd.DataFrame()
        comparison = pd.read_csv(paths["comparison"]) if "comparison" in paths else pd.DataFrame()
        results[env.id] = {
            "budget": env.budget,
            "contenders": contenders.to_dict(orient="records"),
            "comparison": comparison.to_dict(orient="records"),
            "files": {key: str(path.relative_to(folder)) for key, path in paths.items()},
        }
        section = [f"## {env.id} ({env.budget} steps per run)", ""]
        if len(contenders):
            section += [contenders_markdown(contenders), ""]
        if len(comparison):
            section += [*comparison_sentences(comparison), ""]
        section += [f"- `{env.folder}/{Path(path).name}`" for path in results[env.id]["files"].values()]
        sections.append("\n".join(section))
    source = source_commit()
    summary = {
        "spec": spec.name,
        "description": spec.description,
        "spec_hash": spec.hash,
        "spec_file": str(spec.path) if spec.path else None,
        "spec_data": spec.data,
        "study": study.study_name,
        "storage": storage,
        "command": shlex.join(command),
        "versions": package_versions(),
        "source": source,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "seeds": list(spec.seeds),
        "evaluation_seed": spec.evaluation.arguments["seed"],
        "cells": _cells(spec, study),
        "results": results,
    }
    commit = (
        "not a git checkout" if source is None else source["commit"] + (" (uncommitted changes)" if source["dirty"] else "")
    )
    markdown = [
        f"# Benchmark: {spec.name}",
        "",
        *([spec.description, ""] if spec.description else []),
        f"- command: `{summary['command']}`",
        f"- spec: `{summary['spec_file']}` (hash {spec.hash[:12]}), study `{study.study_name}` on {storage}",
        f"- seeds: {', '.join(map(str, spec.seeds))}; evaluation episodes from seed {summary['evaluation_seed']}",
        f"- source commit: {commit}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in summary["versions"].items() if v),
        f"- date: {summary['date']}",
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
    return folder


__all__ = [
    "IncompleteStudy",
    "comparison_sentences",
    "contenders_markdown",
    "free_folder",
    "study_tables",
    "write_benchmark_report",
]
