"""
The files of a robustness evaluation: :func:`write_report` writes the per-episode table, the statistics and the
figures into one folder, with names that say what each file holds.

An evaluation can run for hours and the report is written at its end: callers (the CLI, the demo) should check the
folder with :func:`sb3_robust.common.checks.check_output_dir` before the evaluation starts, e.g.
``check_output_dir("out", path)``. :func:`write_report` checks it again at its start, before it writes anything.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sb3_robust.common.checks import check_output_dir, check_str
from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation.plots import plot_mass_sweep, plot_noise_heatmap
from sb3_robust.evaluation.statistics import _check_episode_frame, robustness_summary, summarize


def write_report(
    df: pd.DataFrame, out_dir: str | Path, prefix: str = "robustness", env_id: str | None = None
) -> dict[str, Path]:
    """
    Write the evaluation results to ``out_dir`` (created if needed):

    - ``{prefix}_episodes.csv``: the per-episode table, one row per episode (key ``"episodes"``);
    - ``{prefix}_per_cell.csv``: :func:`~sb3_robust.evaluation.statistics.summarize`, the return statistics
      (mean, std, min, quartiles, max, n) per model x mass x noise (key ``"per_cell"``);
    - ``{prefix}_per_model.csv``: :func:`~sb3_robust.evaluation.statistics.robustness_summary` of the noise-free
      sweep, one row per model: nominal return, worst case, normalised area (key ``"per_model"``),
      and ``{prefix}_mass_sweep.png``: :func:`~sb3_robust.evaluation.plots.plot_mass_sweep` (key ``"mass_sweep"``),
      both only if there are noise-free episodes;
    - ``{prefix}_noise_heatmap.png``: :func:`~sb3_robust.evaluation.plots.plot_noise_heatmap` of all models
      (key ``"noise_heatmap"``), only if more than one noise probability was evaluated.

    The folder is checked (created, then probed with a temporary file) before anything is computed or written.
    A caller that runs a long evaluation first should check it before the evaluation too:
    ``sb3_robust.common.checks.check_output_dir("out", path)``.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param out_dir: Output folder; created if missing, and must be writable.
    :param prefix: File-name prefix (no folders in it).
    :param env_id: The evaluated env id, named in the figure titles.
    :return: Mapping from the keys above to the written paths.
    :raises TypeError: for a ``df`` that is not a DataFrame, or an ``out_dir``, ``prefix`` or ``env_id`` of the
        wrong type
    :raises ValueError: if ``out_dir`` is a file, cannot be created or is not writable, or ``prefix`` names a folder
    """
    _check_episode_frame(df)
    prefix = check_str("prefix", prefix)
    if Path(prefix).name != prefix:
        raise ValueError(f"prefix must be a file-name prefix without folders, got {prefix!r}")
    if env_id is not None:
        env_id = check_str("env_id", env_id)
    out_dir = check_output_dir("out_dir", out_dir)

    # every table is computed before the first file is written
    tables = {"episodes": df, "per_cell": summarize(df)}
    has_sweep = bool(np.isclose(df["noise_prob"].to_numpy(dtype=float), 0.0).any())
    if has_sweep:
        tables["per_model"] = robustness_summary(df)
    paths: dict[str, Path] = {}
    for key, table in tables.items():
        paths[key] = out_dir / f"{prefix}_{key}.csv"
        with atomic_path(paths[key]) as tmp:  # a kill mid-write keeps the previous file
            table.to_csv(tmp, index=False)
    if has_sweep:
        paths["mass_sweep"] = plot_mass_sweep(df, out_dir / f"{prefix}_mass_sweep.png", env_id=env_id)
    if df["noise_prob"].nunique() > 1:
        paths["noise_heatmap"] = plot_noise_heatmap(df, out_dir / f"{prefix}_noise_heatmap.png", env_id=env_id)
    return paths
