"""
The files of a robustness evaluation: :func:`write_report` writes the per-episode table, the statistics, the figures
and a summary (Markdown and JSON, with the package versions, the seeds, the env, the grid and the commit) into one
folder, with names that say what each file holds.

An evaluation can run for hours and the report is written at its end: callers (the CLI, the demo) should check the
folder with :func:`sb3_robust.common.checks.check_output_dir` before the evaluation starts, e.g.
``check_output_dir("out", path)``. :func:`write_report` checks it again at its start, before it writes anything.

An earlier report is never replaced silently: :func:`write_report` refuses a folder that already holds a report with
the same prefix (:class:`ReportExistsError`, naming the folder and the files) unless ``overwrite=True``, which
replaces the earlier report whole (its files this report does not write are removed, so no file of the earlier run
is left to be mistaken for this one's). :func:`free_report_dir` gives the folder itself when it holds no report, else
the first numbered sibling that holds none (``robustness_2``, ``robustness_3``, ...): the CLI writes there and says so.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import subprocess
import sys
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd

from sb3_robust.common.checks import check_bool, check_float, check_int, check_mapping, check_output_dir, check_str
from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation.plots import plot_attack_curves, plot_heatmap, plot_parameter_curves
from sb3_robust.evaluation.statistics import (
    NO_INTERVAL,
    attack_summary,
    compare,
    contender_summary,
    member_summary,
    parameter_columns,
    summarize,
)

#: The distributions whose versions a report records.
VERSIONED_PACKAGES: tuple[str, ...] = (
    "sb3_robust",
    "stable-baselines3",
    "sb3-contrib",
    "gymnasium",
    "gymnasium-robotics",
    "mujoco",
    "torch",
    "numpy",
    "scipy",
    "pandas",
    "optuna",
    "cmaes",
    "rl_zoo3",
)


#: The file of each key of :func:`write_report`'s result, after ``{prefix}_``.
REPORT_FILES: dict[str, str] = {
    "episodes": "episodes.csv",
    "per_cell": "per_cell.csv",
    "per_member": "per_member.csv",
    "contenders": "contenders.csv",
    "comparison": "comparison.csv",
    "attacks": "attacks.csv",
    "parameter_curves": "parameter_curves.png",
    "heatmap": "heatmap.png",
    "noise_heatmap": "noise_heatmap.png",
    "attacks_plot": "attacks.png",
    "success_per_cell": "success_per_cell.csv",
    "success_curves": "success_curves.png",
    "summary_json": "summary.json",
    "summary_md": "summary.md",
}


class ReportExistsError(ValueError):
    """The output folder already holds a report with this prefix (and ``overwrite`` is off)."""


def existing_report(out_dir: str | os.PathLike, prefix: str = "robustness") -> list[Path]:
    """
    The files of a report with this prefix already in ``out_dir`` (the names of :data:`REPORT_FILES`).

    :param out_dir: the folder (missing: no report)
    :param prefix: the report's file-name prefix
    :return: the report files found, in :data:`REPORT_FILES` order (empty: no report there)
    """
    folder = Path(out_dir)
    return [folder / f"{prefix}_{name}" for name in REPORT_FILES.values() if (folder / f"{prefix}_{name}").exists()]


def free_report_dir(out_dir: str | os.PathLike, prefix: str = "robustness") -> Path:
    """
    A folder for a new report that replaces none: ``out_dir`` itself when it holds no report with this prefix, else
    the first of ``<out_dir>_2``, ``<out_dir>_3``, ... that holds none (nothing is created).

    :param out_dir: the folder asked for
    :param prefix: the report's file-name prefix
    :return: the folder to write the report into
    :raises TypeError: if ``out_dir`` is not a path or ``prefix`` not a string
    """
    if not isinstance(out_dir, (str, os.PathLike)):
        raise TypeError(f"out_dir must be a folder path, got {out_dir!r}")
    prefix = check_str("prefix", prefix)
    folder = Path(out_dir)
    if not folder.name:  # ".": number the folder by its real name (the root has none: a folder in it)
        folder = folder.resolve() if folder.resolve().name else folder / prefix
    candidate, number = Path(out_dir), 1
    while existing_report(candidate, prefix) or (candidate.exists() and not candidate.is_dir()):
        number += 1
        candidate = folder.with_name(f"{folder.name}_{number}")
    return candidate


def package_versions() -> dict[str, str | None]:
    """
    The installed versions of :data:`VERSIONED_PACKAGES` and of Python (``None``: not installed).

    :return: distribution name → version
    """
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def source_commit() -> dict[str, Any] | None:
    """
    The git commit of the sb3_robust source in use, when it runs from a git checkout (an editable install).

    :return: ``{"commit": sha, "dirty": bool}`` (dirty: uncommitted changes), or ``None`` outside a checkout
    """
    folder = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(
            ["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha, "dirty": bool(status.strip())} if sha else None


def _markdown(table: pd.DataFrame, precision: int = 1) -> str:
    """A DataFrame as a Markdown table (without pandas' optional ``tabulate`` dependency)."""

    def cell(value: Any) -> str:
        if value is pd.NA or value is None:
            return ""
        if isinstance(value, float):
            return "" if math.isnan(value) else f"{value:.{precision}f}"
        return str(value)

    header = "| " + " | ".join(map(str, table.columns)) + " |"
    rule = "|" + "---|" * len(table.columns)
    body = ["| " + " | ".join(cell(value) for value in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join([header, rule, *body]) + "\n"


def _json_safe(value: Any) -> Any:
    """Plain JSON values (NaN → null, numpy scalars → Python)."""
    if isinstance(value, Mapping):
        return {str(key): _json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    if value is pd.NA:
        return None
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _figures(
    df: pd.DataFrame,
    out_dir: Path,
    prefix: str,
    env_id: str | None,
    ranged: list[str],
    attacked: bool,
    successes: pd.DataFrame | None,
) -> dict[str, Path]:
    """The report's figures: parameter curves and heatmaps, action noise, attacks, success rates."""
    axes = parameter_columns(df)
    paths: dict[str, Path] = {}
    if ranged:
        paths["parameter_curves"] = plot_parameter_curves(df, out_dir / f"{prefix}_parameter_curves.png", env_id=env_id)
    if len(ranged) >= 2:
        paths["heatmap"] = plot_heatmap(df, out_dir / f"{prefix}_heatmap.png", x=ranged[0], y=ranged[1], env_id=env_id)
    noisy = df[(df["source"] == "grid") & (df["attack"] == "none")]
    if axes and noisy["noise_prob"].nunique() > 1:
        axis = ranged[0] if ranged else axes[0]
        paths["noise_heatmap"] = plot_heatmap(
            df, out_dir / f"{prefix}_noise_heatmap.png", x=axis, y="noise_prob", env_id=env_id
        )
    if attacked:
        paths["attacks_plot"] = plot_attack_curves(df, out_dir / f"{prefix}_attacks.png", env_id=env_id)
    if successes is not None:
        title = f"{env_id}: success rate vs parameter factor" if env_id else "success rate vs parameter factor"
        paths["success_curves"] = plot_parameter_curves(
            successes,
            out_dir / f"{prefix}_success_curves.png",
            env_id=env_id,
            title=title,
            y_label="Success rate (IQM, 95% CI)",
        )
    return paths


def _successes(df: pd.DataFrame, threshold: float | None) -> pd.DataFrame | None:
    """
    The episode table with each return replaced by its success, 1.0 or 0.0: the return at least ``threshold``, or
    without one the env's own ``success`` column where every episode reports one (None otherwise).
    """
    table = df.copy()
    if threshold is not None:
        table["return"] = (df["return"].to_numpy(dtype=float) >= threshold).astype(float)
    elif "success" in df.columns and len(df) and not df["success"].isna().any():
        table["return"] = df["success"].to_numpy(dtype=float)
    else:
        return None
    return table


def _optional_float(name: str, value: Any) -> float | None:
    """None, or ``value`` checked to be a real number."""
    return None if value is None else check_float(name, value)


def write_report(
    df: pd.DataFrame,
    out_dir: str | Path,
    prefix: str = "robustness",
    env_id: str | None = None,
    metadata: Mapping[str, Any] | None = None,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
    overwrite: bool = False,
    success_threshold: float | None = None,
) -> dict[str, Path]:
    """
    Write the evaluation's files to ``out_dir`` (created if needed), each ``{prefix}_<key>.<ext>``
    (:data:`REPORT_FILES`):

    - ``episodes.csv``: the per-episode table;
    - ``per_cell.csv``: :func:`~sb3_robust.evaluation.statistics.summarize` (per model and cell: mean, std,
      quartiles, median, IQM with its bootstrap interval, episodes, members);
    - ``per_member.csv``: :func:`~sb3_robust.evaluation.statistics.member_summary` (per trained run: nominal return,
      grid, vertex and search worst case, normalised area, CVaR and spread of the returns, success rate), when
      the grid has noise-free cells;
    - ``contenders.csv``: :func:`~sb3_robust.evaluation.statistics.contender_summary` (per model and metric, the
      median and IQM across runs with bootstrap intervals) and ``comparison.csv``:
      :func:`~sb3_robust.evaluation.statistics.compare` (every pair of models: do the intervals overlap), the latter
      with two models or more; both, like ``per_member.csv``, only when the grid has noise-free cells;
    - ``attacks.csv``: :func:`~sb3_robust.evaluation.statistics.attack_summary` and ``attacks.png``, when attacks ran;
    - ``success_per_cell.csv`` and ``success_curves.png``, with ``success_threshold`` (or an env that reports
      ``info["is_success"]``, the table's ``success`` column) and an axis of two values or more: the per-cell
      statistics and the curves of the success rate (each episode a 0/1 success, so the IQM is across the runs'
      success rates), e.g. success against the frequency of obstacles;
    - ``parameter_curves.png`` (return vs each axis, IQM with its interval) when an axis has two values or more,
      ``heatmap.png`` over the first two such axes, and ``noise_heatmap.png`` (axis x action noise) when several
      noise levels ran;
    - ``summary.md`` and ``summary.json``: what was evaluated (the settings of ``df.attrs["sb3_robust"]`` and
      ``metadata``), the package versions, the source commit, the command line and the date, the contenders' table,
      the comparison and the files, so that a result can be reproduced.

    Everything is computed before the first file is written, and each file is written atomically.

    A folder that already holds a report with this ``prefix`` (any file of :data:`REPORT_FILES`) is refused before
    anything is computed, unless ``overwrite=True``: then the earlier report is replaced whole, and its files this
    one does not write (e.g. ``comparison.csv`` of an earlier two-model report) are removed. Use
    :func:`free_report_dir` for a folder that replaces nothing.

    :param df: the per-episode table of :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param out_dir: output folder; created if missing, and must be writable.
    :param prefix: file-name prefix (no folders in it).
    :param env_id: the evaluated env id, named in the figure titles (default: the one in ``df.attrs``).
    :param metadata: more facts for the summary (e.g. the model files), JSON-serialisable.
    :param confidence: level of the bootstrap intervals, in (0, 1).
    :param n_resamples: bootstrap resamples, >= 100.
    :param seed: seed of the bootstrap.
    :param overwrite: replace an earlier report with this ``prefix`` in ``out_dir`` (default: refuse it).
    :param success_threshold: the return at and above which an episode is a success: the runs' ``success_rate``
        (:func:`~sb3_robust.evaluation.statistics.member_summary`; None: from the env's ``success`` column where it
        has one, else not reported).
    :return: mapping from the keys above (``"episodes"``, ``"per_cell"``, ..., ``"summary_md"``, ``"summary_json"``)
        to the written paths.
    :raises TypeError: for arguments of the wrong type
    :raises ReportExistsError: (a ``ValueError``) if ``out_dir`` holds an earlier report with this ``prefix`` and
        ``overwrite`` is False
    :raises ValueError: if ``out_dir`` is a file, cannot be created or is not writable, ``prefix`` names a folder, or
        the table lacks columns
    """
    prefix = check_str("prefix", prefix)
    if Path(prefix).name != prefix:
        raise ValueError(f"prefix must be a file-name prefix without folders, got {prefix!r}")
    settings = dict(df.attrs.get("sb3_robust", {})) if isinstance(df, pd.DataFrame) else {}
    if env_id is None:
        env_id = settings.get("env_id")
    if env_id is not None:
        env_id = check_str("env_id", env_id)
    extra = check_mapping("metadata", metadata)
    confidence = check_float("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    n_resamples = check_int("n_resamples", n_resamples, low=100)
    seed = check_int("seed", seed, low=0)
    overwrite = check_bool("overwrite", overwrite)
    settings["success_threshold"] = success_threshold = _optional_float("success_threshold", success_threshold)
    if not overwrite:
        _refuse_earlier_report(out_dir, prefix)
    stats: dict[str, Any] = {"confidence": confidence, "n_resamples": n_resamples, "seed": seed}
    settings["bootstrap"] = stats
    tables: dict[str, pd.DataFrame] = {"episodes": df, "per_cell": summarize(df, **stats)}
    out_dir = check_output_dir("out_dir", out_dir)

    axes = parameter_columns(df)
    grid = df[(df["source"] == "grid") & (df["noise_prob"] == 0.0) & (df["attack"] == "none")]
    # the per-run metrics (nominal, worst case, area) are those of the noise-free grid: without it there are none
    contenders = contender_summary(df, **stats, success_threshold=success_threshold) if len(grid) else pd.DataFrame()
    if len(grid):
        tables["per_member"] = member_summary(df, success_threshold=success_threshold)
        tables["contenders"] = contenders
        if df["model"].nunique() > 1:
            tables["comparison"] = compare(contenders)
    attacked = bool((df["source"] == "attack").any())
    if attacked:
        tables["attacks"] = attack_summary(df)
    ranged = [axis for axis in axes if grid[axis].nunique() > 1] if len(grid) else []
    successes = _successes(df, success_threshold) if ranged else None
    if successes is not None:
        tables["success_per_cell"] = summarize(successes, **stats)

    paths: dict[str, Path] = {}
    for key, table in tables.items():
        paths[key] = out_dir / f"{prefix}_{key}.csv"
        with atomic_path(paths[key]) as tmp:  # a kill mid-write keeps the previous file
            table.to_csv(tmp, index=False)
    paths |= _figures(df, out_dir, prefix, env_id, ranged, attacked, successes)

    summary = {
        "env_id": env_id,
        "settings": settings,
        "metadata": extra,
        "versions": package_versions(),
        "source": source_commit(),
        "command": sys.argv,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "models": {name: int(group["member"].nunique()) for name, group in df.groupby("model", sort=False)},
        "episodes": len(df),
        "contenders": contenders.to_dict(orient="records"),
        "files": {key: path.name for key, path in paths.items()},
    }
    if "comparison" in tables:
        summary["comparison"] = tables["comparison"].to_dict(orient="records")
    paths["summary_json"] = out_dir / f"{prefix}_summary.json"
    paths["summary_md"] = out_dir / f"{prefix}_summary.md"
    with atomic_path(paths["summary_json"]) as tmp:
        tmp.write_text(json.dumps(_json_safe(summary), indent=2) + "\n")
    with atomic_path(paths["summary_md"]) as tmp:
        tmp.write_text(_summary_markdown(summary, tables))
    # overwrite: the earlier report's files this one did not write go, so the folder holds one report
    if overwrite:
        _remove_others(out_dir, prefix, paths.values())
    return paths


def _remove_others(out_dir: Path, prefix: str, written: Any) -> None:
    """Remove an earlier report's files this one did not write, so that the folder holds one report."""
    names = {path.name for path in written}
    for path in existing_report(out_dir, prefix):
        if path.name not in names:
            path.unlink(missing_ok=True)


def _refuse_earlier_report(out_dir: Any, prefix: str) -> None:
    """Raise :class:`ReportExistsError` if ``out_dir`` holds a report with this prefix."""
    if not isinstance(out_dir, (str, os.PathLike)):
        return  # check_output_dir names the wrong type
    earlier = existing_report(out_dir, prefix)
    if earlier:
        names = ", ".join(path.name for path in earlier[:3]) + (", ..." if len(earlier) > 3 else "")
        raise ReportExistsError(
            f"out_dir {str(out_dir)!r} already holds a report ({names}): pass overwrite=True to replace it, or another "
            f"folder (free_report_dir gives {str(free_report_dir(out_dir, prefix))!r})"
        )


def _summary_markdown(summary: Mapping[str, Any], tables: Mapping[str, pd.DataFrame]) -> str:
    """The human-readable summary: what ran, with what, and the contenders' table."""
    source = summary["source"]
    commit = "not a git checkout"
    if source:
        commit = source["commit"] + (" (with uncommitted changes)" if source["dirty"] else "")
    lines = [
        f"# Robustness report: {summary['env_id']}",
        "",
        f"- date: {summary['date']}",
        f"- command: `{' '.join(map(str, summary['command']))}`",
        f"- source commit: {commit}",
        "- versions: " + ", ".join(f"{name} {version}" for name, version in summary["versions"].items() if version),
        f"- models (runs per model): {summary['models']}",
        f"- episodes: {summary['episodes']}",
    ]
    for key, value in summary["settings"].items():
        lines.append(f"- {key}: {value}")
    for key, value in summary["metadata"].items():
        lines.append(f"- {key}: {value}")
    if "contenders" in tables:
        lines += ["", "## Contenders (across runs: median and interquartile mean with bootstrap intervals)", ""]
        lines.append(_markdown(tables["contenders"]))
    if "contenders" in tables and (tables["contenders"]["n_members"] < 2).any():
        lines += [
            f"A contender with one run has no interval across runs ({NO_INTERVAL}) and no comparison verdict: train "
            "and evaluate several seeds to compare contenders.",
            "",
        ]
    if "comparison" in tables:
        lines += ["## Comparison (IQM intervals: overlapping or not)", "", _markdown(tables["comparison"])]
    lines += ["## Files", ""] + [f"- `{name}`" for name in summary["files"].values()]
    return "\n".join(lines) + "\n"


__all__ = [
    "REPORT_FILES",
    "VERSIONED_PACKAGES",
    "ReportExistsError",
    "existing_report",
    "free_report_dir",
    "package_versions",
    "source_commit",
    "write_report",
]
