"""
Figures of a robustness evaluation, read from the per-episode table of
:func:`~sb3_robust.evaluation.grid.evaluate_robustness`:

- :func:`plot_parameter_curves`: the return against every parameter axis, one line per model with its bootstrap
  interval;
- :func:`plot_heatmap` (and :func:`plot_noise_heatmap`, its action-noise case): the mean return over two axes,
  one panel per model;
- :func:`plot_attack_curves`: the return against the observation-attack budget, one panel per attack.

Every figure is a matplotlib ``Figure`` drawn by the Agg canvas (no pyplot state, no display needed), written
atomically (a kill mid-write keeps the previous image), and names the env in its title when given ``env_id``.
A parameter axis that a figure does not show is held at its nominal factor 1.0 when 1.0 is among its values,
otherwise averaged over; the panel or figure title says which.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sb3_robust.common.checks import check_output_dir, check_str
from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation.statistics import (
    CONDITION_COLUMNS,
    STRONGEST,
    _check_episode_frame,
    _model_order,
    _nominal_grid_rows,
    _units,
    attack_summary,
    bootstrap_ci,
    iqm,
    parameter_columns,
)

_REQUIRED = ("model", "member", *CONDITION_COLUMNS, "return")
_MAX_PANEL_COLUMNS = 3


def _check_env_id(env_id: Any) -> str | None:
    return None if env_id is None else check_str("env_id", env_id)


def _prepare_path(path: Any) -> Path:
    """The output file, its folder created and checked writable (the check names ``path``)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a file path, got {path!r}")
    path = Path(path)
    check_output_dir("path (its folder)", path.parent)
    return path


def _save(fig: Figure, path: Path) -> Path:
    """Write the figure atomically, then release it (the figure is never registered with pyplot)."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120)
    finally:
        fig.clear()
    return path


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _hold_other_axes(rows: pd.DataFrame, axes: Sequence[str], shown: Sequence[str]) -> tuple[pd.DataFrame, list[str]]:
    """Hold every axis not ``shown`` at 1.0 where 1.0 is among its values, else average over it; say which."""
    notes = []
    for axis in axes:
        if axis in shown:
            continue
        nominal = np.isclose(rows[axis].to_numpy(dtype=float), 1.0)
        if nominal.any():
            rows = rows[nominal]
            notes.append(f"{axis} = 1")
        else:
            notes.append(f"{axis} averaged")
    return rows, notes


def _title(env_id: str | None, what: str) -> str:
    return f"{env_id}: {what}" if env_id is not None else what[0].upper() + what[1:]


def _panel_grid(fig: Figure, count: int) -> list[Any]:
    """``count`` panels, at most three a row; the unused ones of the last row hidden."""
    columns = min(count, _MAX_PANEL_COLUMNS)
    rows = math.ceil(count / columns)
    panels = list(fig.subplots(rows, columns, squeeze=False).ravel())
    for panel in panels[count:]:
        panel.set_visible(False)
    return panels[:count]


def plot_parameter_curves(
    df: pd.DataFrame, path: str | Path, env_id: str | None = None, title: str | None = None, y_label: str | None = None
) -> Path:
    """
    The return against each parameter factor: one panel per parameter axis (x = the factor on the nominal value),
    one line per model, from the grid episodes without action noise nor attack.

    The axes a panel does not show are held at 1.0 when 1.0 is among their values, otherwise averaged over (the
    panel title says which). Each point is the IQM of the cell's units and the band its 95% percentile-bootstrap
    interval (:func:`~sb3_robust.evaluation.statistics.bootstrap_ci`, 2000 resamples, seed 0), the units being
    those of :func:`~sb3_robust.evaluation.statistics.summarize`: the per-member mean returns for a model with
    >= 2 members (the legend gives their number), else the episodes. A dotted vertical line marks the nominal
    factor 1.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param path: Output file (PNG, or any format matplotlib infers from the suffix); its folder is created.
    :param env_id: The evaluated env id, named in the default title.
    :param title: Figure title; defaults to ``"{env_id}: return vs parameter factor"``.
    :param y_label: The panels' y label (default ``"Episode return (IQM, 95% CI)"``; e.g. a success rate plotted
        from a table whose returns are 0/1 successes).
    :return: The path of the written image.
    :raises TypeError: for a ``df`` that is not a DataFrame, a ``path`` that is not a path, or an ``env_id`` or
        ``title`` that is not a string
    :raises ValueError: if ``df`` is empty, lacks a column, has no parameter axis or no noise-free grid episode,
        or if the folder of ``path`` is not writable
    """
    _check_episode_frame(df, _REQUIRED)
    env_id = _check_env_id(env_id)
    title = _title(env_id, "return vs parameter factor") if title is None else check_str("title", title)
    y_label = "Episode return (IQM, 95% CI)" if y_label is None else check_str("y_label", y_label)
    axes = parameter_columns(df)
    if not axes:
        raise ValueError(f"df has no parameter axis (no column between 'member' and 'noise_mode'), got {list(df.columns)}")
    rows = _nominal_grid_rows(df)
    if len(rows) == 0:
        raise ValueError("df has no grid episode without action noise nor attack (source 'grid', noise_prob 0, attack 'none')")
    path = _prepare_path(path)
    names = _model_order(df)
    columns = min(len(axes), _MAX_PANEL_COLUMNS)
    fig = _figure(max(4.6 * columns, 6.4), 3.6 * math.ceil(len(axes) / columns) + 0.4)  # room for the title
    panels = _panel_grid(fig, len(axes))
    for panel, axis in zip(panels, axes, strict=True):
        held, notes = _hold_other_axes(rows, axes, [axis])
        for index, name in enumerate(names):
            own = held[held["model"] == name]
            if len(own) == 0:
                continue
            xs = np.sort(own[axis].unique().astype(float))
            units = [_units(own[np.isclose(own[axis].to_numpy(dtype=float), x)]) for x in xs]
            bands = np.array([bootstrap_ci(u, "iqm") for u in units])
            members = own["member"].nunique()
            label = f"{name} ({members} runs)" if members >= 2 else name
            colour = f"C{index % 10}"  # the same colour for a model in every panel
            panel.plot(xs, [iqm(u) for u in units], marker="o", markersize=3, color=colour, label=label)
            panel.fill_between(xs, bands[:, 0], bands[:, 1], color=colour, alpha=0.2, linewidth=0)
        panel.axvline(1.0, color="grey", linestyle=":", linewidth=1)
        panel.set_title(axis if not notes else f"{axis}\n({', '.join(notes)})", fontsize=9)
        panel.set_xlabel(f"{axis} factor (× nominal)")
        panel.grid(True, alpha=0.3)
    for panel in panels[::columns]:
        panel.set_ylabel(y_label)
    panels[0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def _format_cell(value: float) -> str:
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.1f}"


def _heatmap_panels(rows: pd.DataFrame, names: list[str], by_mode: bool) -> list[tuple[str, pd.DataFrame]]:
    """(panel title, rows) per model, and per noise mode when the y axis is the noise probability."""
    panels = []
    for name in names:
        own = rows[rows["model"] == name]
        if not by_mode:
            panels.append((name, own))
            continue
        modes = list(pd.unique(own.loc[own["noise_prob"] > 0, "noise_mode"])) or list(pd.unique(own["noise_mode"]))
        noise_free = np.isclose(own["noise_prob"].to_numpy(dtype=float), 0.0)
        for mode in modes:
            # p = 0 is the same experiment in every mode: it joins every mode's panel
            label = f"{name} (noise mode {mode})" if len(modes) > 1 else name
            panels.append((label, own[(own["noise_mode"] == mode).to_numpy() | noise_free]))
    return panels


def _draw_heatmap(fig: Figure, panels: list[tuple[str, np.ndarray]], xs: np.ndarray, ys: np.ndarray) -> list[Any]:
    values = np.concatenate([grid.ravel() for _, grid in panels])
    vmin, vmax = float(np.nanmin(values)), float(np.nanmax(values))
    if vmax == vmin:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    annotate = len(xs) <= 25 and len(ys) <= 15  # beyond that the numbers overlap
    axes = list(fig.subplots(len(panels), 1, squeeze=False, sharex=True)[:, 0])
    image = None
    for ax, (label, grid) in zip(axes, panels, strict=True):
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=vmin, vmax=vmax)
        ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
        ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs], rotation=90 if len(xs) > 12 else 0)
        ax.set_title(label, fontsize=9)
        if annotate:
            for (row, col), value in np.ndenumerate(grid):
                if np.isnan(value):
                    continue
                red, green, blue, _ = image.cmap(image.norm(value))
                colour = "black" if 0.299 * red + 0.587 * green + 0.114 * blue > 0.5 else "white"
                ax.text(col, row, _format_cell(value), ha="center", va="center", fontsize=7, color=colour)
    if image is None:  # np.concatenate above refuses an empty list already
        raise ValueError("a heatmap needs at least one panel, got none")
    fig.colorbar(image, ax=axes, label="Mean episode return")
    return axes


def _check_heatmap_axes(axes: list[str], x: Any, y: Any) -> tuple[str, str]:
    x = check_str("x", x)
    y = check_str("y", y)
    if x not in axes:
        raise ValueError(f"x must be one of the parameter axes {axes}, got {x!r}")
    if y != "noise_prob" and y not in axes:
        raise ValueError(f"y must be 'noise_prob' or one of the parameter axes {axes}, got {y!r}")
    if y == x:
        raise ValueError(f"y must differ from x, got x = y = {x!r}")
    return x, y


def plot_heatmap(df: pd.DataFrame, path: str | Path, x: str, y: str, env_id: str | None = None) -> Path:
    """
    Heatmap of the mean episode return (all members' episodes pooled) over two parameter axes, or over a
    parameter axis and the action-noise probability (``y="noise_prob"``): one panel per model, stacked, sharing
    the axes and one colour scale, each cell annotated with its value (up to a 25 x 15 grid).

    Reads the grid episodes without attack; over two parameter axes, those without action noise; with
    ``y="noise_prob"``, one panel per model and noise mode when the grid has several modes (the ``p = 0`` row,
    the same experiment in every mode, is in each). The other parameter axes are held at 1.0 when 1.0 is among
    their values, otherwise averaged over (the figure title says which). A cell the grid lacks stays blank.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param path: Output file (PNG by default); its folder is created.
    :param x: The parameter axis of the horizontal axis.
    :param y: The vertical axis: another parameter axis, or ``"noise_prob"``.
    :param env_id: The evaluated env id, named in the figure title.
    :return: The path of the written image.
    :raises TypeError: for a ``df`` that is not a DataFrame, a ``path`` that is not a path, or an ``x``, ``y``
        or ``env_id`` that is not a string
    :raises ValueError: if ``x`` is not a parameter axis, ``y`` neither one nor ``"noise_prob"``, ``y == x``,
        if ``df`` has no grid episode to show, or if the folder of ``path`` is not writable
    """
    _check_episode_frame(df, _REQUIRED)
    env_id = _check_env_id(env_id)
    axes = parameter_columns(df)
    x, y = _check_heatmap_axes(axes, x, y)
    rows = df[(df["source"] == "grid").to_numpy() & (df["attack"] == "none").to_numpy()]
    if y != "noise_prob":
        rows = rows[np.isclose(rows["noise_prob"].to_numpy(dtype=float), 0.0)]
    rows, notes = _hold_other_axes(rows, axes, [x, y])
    if len(rows) == 0:
        raise ValueError("df has no grid episode without attack to draw (source 'grid', attack 'none')")
    path = _prepare_path(path)
    xs = np.sort(rows[x].unique().astype(float))
    ys = np.sort(rows[y].unique().astype(float))
    panels = [
        (label, own.groupby([y, x])["return"].mean().unstack(x).reindex(index=ys, columns=xs).to_numpy(dtype=float))
        for label, own in _heatmap_panels(rows, _model_order(df), by_mode=y == "noise_prob")
    ]
    y_label = "Action noise p" if y == "noise_prob" else f"{y} factor"
    what = f"mean return over {x} $\\times$ {'action noise p' if y == 'noise_prob' else y}"
    title = _title(env_id, what) + (f" ({', '.join(notes)})" if notes else "")
    width = min(20.0, max(4.5, 0.55 * len(xs) + 2.0, 0.085 * len(title)))  # room for the title
    height = max(1.8, 0.35 * len(ys) + 1.0)
    fig = _figure(width, height * len(panels) + 0.4)
    drawn = _draw_heatmap(fig, panels, xs, ys)
    for ax in drawn:
        ax.set_ylabel(y_label)
    drawn[-1].set_xlabel(f"{x} factor (× nominal)")
    fig.suptitle(title)
    return _save(fig, path)


def plot_noise_heatmap(df: pd.DataFrame, path: str | Path, x: str | None = None, env_id: str | None = None) -> Path:
    """
    Heatmap of the mean return over a parameter axis x action-noise probability, one panel per model (and noise
    mode): :func:`plot_heatmap` with ``y="noise_prob"``.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param path: Output file (PNG by default); its folder is created.
    :param x: The parameter axis of the horizontal axis; ``None``: the first axis of the table.
    :param env_id: The evaluated env id, named in the figure title.
    :return: The path of the written image.
    :raises TypeError: as :func:`plot_heatmap`
    :raises ValueError: as :func:`plot_heatmap`, or if ``x`` is None and ``df`` has no parameter axis
    """
    if x is None:
        axes = parameter_columns(df)
        if not axes:
            raise ValueError(f"df has no parameter axis (no column between 'member' and 'noise_mode'), got {list(df.columns)}")
        x = axes[0]
    return plot_heatmap(df, path, x, "noise_prob", env_id=env_id)


def plot_attack_curves(df: pd.DataFrame, path: str | Path, env_id: str | None = None) -> Path:
    """
    The return against the observation-attack budget ``ε``: one panel per attack kind, then one for the strongest
    attack per run and budget (:func:`~sb3_robust.evaluation.statistics.attack_summary`); ``ε = 0`` is the
    unattacked return on the attacks' own episodes (the same seeds).

    A line per model is the median across its members of the member's mean return; the band spans the lowest to
    the highest member. The band is the min-max range rather than a bootstrap interval because a contender has
    a handful of runs, and a bootstrap interval of the median of 3 to 5 values is little more than the range
    itself while claiming a confidence it does not have; with one member the band is empty.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param path: Output file (PNG by default); its folder is created.
    :param env_id: The evaluated env id, named in the figure title.
    :return: The path of the written image.
    :raises TypeError: for a ``df`` that is not a DataFrame, a ``path`` that is not a path, or a non-string
        ``env_id``
    :raises ValueError: if ``df`` is empty, lacks a column or has no attack episode, or if the folder of ``path``
        is not writable
    """
    _check_episode_frame(df, _REQUIRED)
    env_id = _check_env_id(env_id)
    table = attack_summary(df)
    path = _prepare_path(path)
    kinds = [kind for kind in pd.unique(table["attack"]) if kind not in ("none", STRONGEST)] + [STRONGEST]
    nominal = table[table["attack"] == "none"]
    columns = min(len(kinds), _MAX_PANEL_COLUMNS)
    fig = _figure(4.6 * columns, 3.6 * math.ceil(len(kinds) / columns) + 0.4)
    panels = _panel_grid(fig, len(kinds))
    for panel, kind in zip(panels, kinds, strict=True):
        rows = table[table["attack"] == kind]
        if kind != STRONGEST:  # the strongest attack has its own ε = 0 row
            rows = pd.concat([nominal, rows], ignore_index=True)
        for index, name in enumerate(_model_order(table)):
            curve = rows[rows["model"] == name].groupby("eps")["mean_return"].agg(["median", "min", "max"]).sort_index()
            if len(curve) == 0:
                continue
            members = rows.loc[rows["model"] == name, "member"].nunique()
            label = f"{name} ({members} runs)" if members >= 2 else name
            eps = curve.index.to_numpy(dtype=float)
            colour = f"C{index % 10}"
            panel.plot(eps, curve["median"], marker="o", markersize=3, color=colour, label=label)
            panel.fill_between(eps, curve["min"], curve["max"], color=colour, alpha=0.2, linewidth=0)
        panel.set_title("strongest attack (per run and ε)" if kind == STRONGEST else kind, fontsize=9)
        panel.set_xlabel("Attack budget ε")
        panel.grid(True, alpha=0.3)
    for panel in panels[::columns]:
        panel.set_ylabel("Mean return (median of runs, band: min-max)")
    panels[0].legend(fontsize=8)
    fig.suptitle(_title(env_id, "return under observation attacks"))
    return _save(fig, path)


__all__ = ["plot_attack_curves", "plot_heatmap", "plot_noise_heatmap", "plot_parameter_curves"]
