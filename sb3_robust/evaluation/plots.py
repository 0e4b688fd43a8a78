"""
Figures of a robustness evaluation: the mass sweep (:func:`plot_mass_sweep`) and the mass x action-noise heatmap
(:func:`plot_noise_heatmap`).

Both are matplotlib ``Figure`` objects rendered by the Agg canvas (no pyplot state, no display needed), read the
per-episode table of :func:`~sb3_robust.evaluation.grid.evaluate_robustness`, and name the env in their title
when given ``env_id``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from sb3_robust.common.checks import check_bool, check_output_dir, check_str
from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation.statistics import _GROUP_KEYS, _check_episode_frame, _model_order, _noise_slice, summarize

_MASS_LABEL = "Relative mass ($\\times$ nominal body_mass)"


def _check_env_id(env_id: Any) -> str | None:
    return None if env_id is None else check_str("env_id", env_id)


def _prepare_path(path: Any) -> Path:
    """The output file, its folder created and checked writable (the check names ``path``)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a file path, got {path!r}")
    path = Path(path)
    check_output_dir("path (its folder)", path.parent)
    return path


def plot_mass_sweep(
    df: pd.DataFrame,
    path: str | Path,
    title: str | None = None,
    noise_prob: float = 0.0,
    env_id: str | None = None,
    samples: str = "episodes",
) -> Path:
    """
    Plot the mean episode return against the relative mass, one curve per model, with a shaded band from the
    25th to the 75th percentile of the episode returns at each mass (the interquartile range of
    :func:`~sb3_robust.evaluation.statistics.summarize`, which never leaves the range of the observed returns,
    unlike a mean ± std band) and a dashed vertical line at the nominal mass 1.0; save it as an image.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param path: Output file (PNG, or any format matplotlib infers from the suffix); its folder is created.
    :param title: Figure title; defaults to ``"{env_id}: return vs relative mass (action noise p = {noise_prob})"``
        (without the env id when ``env_id`` is None).
    :param noise_prob: Which noise level's mass sweep to plot (the noise-free sweep by default).
    :param env_id: The evaluated env id, named in the default title.
    :param samples: What the rows of ``df`` are, named in the legend: ``"episodes"``, or e.g. ``"seeds"`` for a
        table of per-seed mean returns (``benchmarks/robustness.py``).
    :return: The path of the written image.
    :raises TypeError: for a ``df`` that is not a DataFrame, or a ``title``/``env_id``/``samples`` that is not a
        string
    :raises ValueError: if ``df`` has no episode at ``noise_prob``, or the folder of ``path`` is not writable
    """
    _check_episode_frame(df)
    env_id = _check_env_id(env_id)
    if title is not None:
        title = check_str("title", title)
    samples = check_str("samples", samples)
    stats = summarize(_noise_slice(df, noise_prob))
    path = _prepare_path(path)
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for name in _model_order(stats):
        curve = stats[stats["model"] == name].sort_values("mass_scale")
        masses = curve["mass_scale"].to_numpy(dtype=float)
        (line,) = ax.plot(masses, curve["mean"].to_numpy(dtype=float), marker="o", markersize=3, label=name)
        q25, q75 = curve["q25"].to_numpy(dtype=float), curve["q75"].to_numpy(dtype=float)
        ax.fill_between(masses, q25, q75, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.axvline(1.0, color="grey", linestyle="--", linewidth=1, label="nominal mass")
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Patch(facecolor="grey", alpha=0.3, linewidth=0))
    labels.append(f"25th–75th percentile of {samples}")
    ax.set_xlabel(_MASS_LABEL)
    ax.set_ylabel("Episode return (line: mean, band: 25th–75th percentile)")
    if title is None:
        title = f"return vs relative mass (action noise p = {float(noise_prob):g})"
        title = f"{env_id}: {title}" if env_id is not None else title[0].upper() + title[1:]
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(handles, labels)
    with atomic_path(path) as tmp:  # a kill mid-write keeps the previous image
        fig.savefig(tmp, dpi=120)
    return path


def _format_cell(value: float) -> str:
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.1f}"


def plot_noise_heatmap(
    df: pd.DataFrame, path: str | Path, model: str | None = None, annotate: bool | None = None, env_id: str | None = None
) -> Path:
    """
    Heatmap of the mean episode return over relative mass (x axis) x action-noise probability (y axis).
    With several models, one panel per model, stacked vertically, sharing the axes and the colour scale.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param path: Output file (PNG by default); its folder is created.
    :param model: Plot only this model; ``None`` plots all models.
    :param annotate: Write the mean return in each cell; ``None`` annotates when the grid has at most
        25 masses and 15 noise levels.
    :param env_id: The evaluated env id, named in the figure title
        (``"{env_id}: mean return over relative mass x action noise p"``).
    :return: The path of the written image.
    :raises TypeError: for a ``df`` that is not a DataFrame, a non-bool ``annotate`` or a non-string ``env_id``
    :raises ValueError: for an unknown ``model``, or if the folder of ``path`` is not writable
    """
    _check_episode_frame(df)
    env_id = _check_env_id(env_id)
    if annotate is not None:
        annotate = check_bool("annotate", annotate)
    if model is not None:
        if model not in set(df["model"]):
            raise ValueError(f"model must be one of {_model_order(df)}, got {model!r}")
        df = df[df["model"] == model]
    path = _prepare_path(path)
    names = _model_order(df)
    means = df.groupby(_GROUP_KEYS)["return"].mean()
    masses = np.sort(df["mass_scale"].unique().astype(float))
    probs = np.sort(df["noise_prob"].unique().astype(float))
    grids = {
        name: means.loc[name].unstack("mass_scale").reindex(index=probs, columns=masses).to_numpy(dtype=float)
        for name in names
    }
    vmin = float(np.nanmin([np.nanmin(grid) for grid in grids.values()]))
    vmax = float(np.nanmax([np.nanmax(grid) for grid in grids.values()]))
    if vmax == vmin:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    if annotate is None:
        annotate = len(masses) <= 25 and len(probs) <= 15

    suptitle = None if env_id is None else f"{env_id}: mean return over relative mass $\\times$ action noise p"
    width = max(4.0, 0.55 * len(masses) + 2.0, 0.0 if suptitle is None else 0.085 * len(suptitle))  # room for the title
    width = min(width, 20.0)
    height = max(1.8, 0.35 * len(probs) + 1.0)
    fig = Figure(figsize=(width, height * len(names) + (0.4 if suptitle is not None else 0.0)), layout="constrained")
    axes = fig.subplots(len(names), 1, squeeze=False, sharex=True)[:, 0]
    image = None
    for ax, name in zip(axes, names, strict=True):
        grid = grids[name]
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=vmin, vmax=vmax)
        ax.set_yticks(range(len(probs)), [f"{p:g}" for p in probs])
        ax.set_xticks(range(len(masses)), [f"{m:g}" for m in masses], rotation=90 if len(masses) > 12 else 0)
        ax.set_ylabel("Action noise p")
        ax.set_title(name)
        if annotate:
            for (row, col), value in np.ndenumerate(grid):
                if np.isnan(value):
                    continue
                red, green, blue, _ = image.cmap(image.norm(value))
                colour = "black" if 0.299 * red + 0.587 * green + 0.114 * blue > 0.5 else "white"
                ax.text(col, row, _format_cell(value), ha="center", va="center", fontsize=7, color=colour)
    axes[-1].set_xlabel(_MASS_LABEL)
    fig.colorbar(image, ax=list(axes), label="Mean episode return")
    if suptitle is not None:
        fig.suptitle(suptitle)
    with atomic_path(path) as tmp:  # a kill mid-write keeps the previous image
        fig.savefig(tmp, dpi=120)
    return path
