"""
Statistics of a robustness evaluation, read from the per-episode table of
:func:`~sb3_robust.evaluation.grid.evaluate_robustness` (columns ``model``, ``member``, the parameter axes,
``noise_mode``, ``noise_prob``, ``attack``, ``eps``, ``source``, ``trial``, ``episode``, ``seed``, ``return``,
``episode_length``):

- sample statistics: :func:`iqm`, :func:`cvar` and the percentile bootstrap :func:`bootstrap_ci`;
- :func:`summarize`: the return statistics of every cell (model x parameter point x action noise x attack);
- :func:`member_summary`: the robustness metrics of every trained run (nominal, worst case, vertex worst case,
  normalised area, CVaR, worst point of the search);
- :func:`attack_summary`: the return under every observation attack and budget, and the strongest attack per run;
- :func:`contender_summary` and :func:`compare`: the metrics across the runs of every contender, with bootstrap
  intervals, and which contender is better where the intervals say so;
- :func:`format_table`: a text rendering for the terminal.

Models keep the order of their first appearance in the table (the order the user gave them).

The unit of the intervals and of the statistics "across seeds" (Agarwal et al. 2021, "Deep Reinforcement Learning
at the Edge of the Statistical Precipice", https://arxiv.org/abs/2108.13264: IQM with percentile-bootstrap
intervals) is the per-member mean return when a contender has two members or more, and the episode when it has
one: the episodes of one run share its weights, so with several runs they are not independent samples of the
training procedure, while with a single run they are the only spread there is.
"""

from __future__ import annotations

import functools
import inspect
import itertools
import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
import scipy.stats

from sb3_robust.common.checks import check_float, check_int

#: Sources whose rows :func:`summarize` reads (``"search_trial"`` episodes are the search's own, noisier probes).
SUMMARIZED_SOURCES: tuple[str, ...] = ("grid", "attack", "search")
#: Columns of the cell key of :func:`summarize` after the parameter axes (the model and the axes come first).
CONDITION_COLUMNS: tuple[str, ...] = ("noise_mode", "noise_prob", "attack", "eps", "source")
#: Statistics columns of :func:`summarize` (after the cell key).
CELL_STAT_COLUMNS: tuple[str, ...] = (
    "mean",
    "std",
    "min",
    "q25",
    "q75",
    "max",
    "median",
    "iqm",
    "iqm_ci_low",
    "iqm_ci_high",
    "n",
    "n_members",
)
#: Columns of :func:`contender_summary`.
CONTENDER_COLUMNS: tuple[str, ...] = (
    "model",
    "metric",
    "n_members",
    "median",
    "median_ci_low",
    "median_ci_high",
    "iqm",
    "iqm_ci_low",
    "iqm_ci_high",
    "min",
    "max",
    "note",
)
#: The ``note`` of a :func:`contender_summary` row (and the ``verdict`` of a :func:`compare` row) where a contender
#: has a single run: one run gives no interval across runs, and no comparison can be read from it.
NO_INTERVAL = "n=1: no interval"
#: Columns of :func:`attack_summary`.
ATTACK_COLUMNS: tuple[str, ...] = ("model", "member", "eps", "attack", "mean_return", "n_episodes")
#: Columns of :func:`compare`.
COMPARE_COLUMNS: tuple[str, ...] = (
    "model_a",
    "model_b",
    "metric",
    "a_iqm",
    "a_ci_low",
    "a_ci_high",
    "b_iqm",
    "b_ci_low",
    "b_ci_high",
    "overlap",
    "verdict",
)
#: The pseudo-attack of :func:`attack_summary`: the attack with the lowest return at each budget.
STRONGEST = "strongest"

_NUMERIC_COLUMNS = ("member", "noise_prob", "eps", "return")
# member_summary's metrics in the order contender_summary reports them
_MEMBER_METRICS = (
    "nominal_return",
    "worst_case_return",
    "vertex_worst_return",
    "search_worst_return",
    "overall_worst_return",
    "normalized_auc",
    "cvar_return",
    "nominal_std",
    "success_rate",
)
# scipy >= 1.15 takes the Generator as ``rng``; older versions (pyproject allows scipy >= 1.11) as ``random_state``
_RNG_KEYWORD = "rng" if "rng" in inspect.signature(scipy.stats.bootstrap).parameters else "random_state"


# ---------------------------------------------------------------------------------------------
# Input checks and small helpers
# ---------------------------------------------------------------------------------------------


def _check_episode_frame(df: Any, required: Sequence[str] = ("model", "return"), name: str = "df") -> pd.DataFrame:
    """A non-empty DataFrame with the ``required`` columns, numeric where the table says so, finite returns."""
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"{name} must be a pandas DataFrame (from evaluate_robustness), got {type(df).__name__}")
    missing = [column for column in required if column not in df.columns]
    if missing:
        raise ValueError(f"{name} is missing the columns {missing}, got columns {list(df.columns)}")
    if len(df) == 0:
        raise ValueError(f"{name} must contain at least one row, got an empty DataFrame")
    for column in _NUMERIC_COLUMNS:
        if column in required and not pd.api.types.is_numeric_dtype(df[column]):
            raise TypeError(f"{name}[{column!r}] must hold numbers, got dtype {df[column].dtype}")
    if "return" in required and not np.all(np.isfinite(df["return"].to_numpy(dtype=float))):
        bad = df.loc[~np.isfinite(df["return"].to_numpy(dtype=float)), "return"].head(3).tolist()
        raise ValueError(f"{name}['return'] must be finite, got {bad} among the returns")
    return df


def _model_order(df: pd.DataFrame) -> list[str]:
    """Model names in order of first appearance (the order the user passed them)."""
    return list(pd.unique(df["model"]))


def _model_rank(df: pd.DataFrame) -> pd.Series:
    return df["model"].map({name: i for i, name in enumerate(_model_order(df))})


def _nominal_grid_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The grid's episodes without action noise nor attack: the parameter sweep proper."""
    noise_free = np.isclose(df["noise_prob"].to_numpy(dtype=float), 0.0)
    return df[(df["source"] == "grid").to_numpy() & noise_free & (df["attack"] == "none").to_numpy()]


def _at_nominal(df: pd.DataFrame, axes: Sequence[str]) -> pd.DataFrame:
    """The rows with every parameter axis at factor 1.0."""
    mask = np.ones(len(df), dtype=bool)
    for axis in axes:
        mask &= np.isclose(df[axis].to_numpy(dtype=float), 1.0)
    return df[mask]


def _units(rows: pd.DataFrame) -> np.ndarray:
    """The bootstrap units of a set of episodes: per-member mean returns with >= 2 members, else the episodes."""
    if rows["member"].nunique() >= 2:
        return rows.groupby("member")["return"].mean().to_numpy(dtype=float)
    return rows["return"].to_numpy(dtype=float)


def _sample(name: str, values: Any) -> np.ndarray:
    """A non-empty sample of finite numbers, flattened."""
    if isinstance(values, (str, bytes)):
        raise TypeError(f"{name} must be a sequence of numbers, got {values!r}")
    try:
        sample = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of numbers, got {values!r}") from None
    if sample.size == 0:
        raise ValueError(f"{name} must hold at least one value, got an empty sample")
    if not np.all(np.isfinite(sample)):
        raise ValueError(f"{name} must be finite, got {sample[~np.isfinite(sample)][:3].tolist()} among them")
    return sample


# ---------------------------------------------------------------------------------------------
# Sample statistics
# ---------------------------------------------------------------------------------------------


def parameter_columns(df: pd.DataFrame) -> list[str]:
    """
    The parameter-axis columns of a per-episode table: the columns strictly between ``member`` and
    ``noise_mode`` (possibly none). Columns a caller appended after ``episode_length`` are not axes.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :return: The axis names, in table order (e.g. ``["body_mass", "geom_friction"]``).
    :raises TypeError: if ``df`` is not a DataFrame, or an axis column does not hold numbers
    :raises ValueError: if ``df`` is empty, lacks ``member`` or ``noise_mode``, or has ``noise_mode`` before
        ``member``
    """
    _check_episode_frame(df, ("member", "noise_mode"))
    columns = list(df.columns)
    start, stop = columns.index("member"), columns.index("noise_mode")
    if stop < start:
        raise ValueError(f"df must have 'member' before 'noise_mode' (the axes lie between them), got columns {columns}")
    axes = [str(column) for column in columns[start + 1 : stop]]
    for axis in axes:
        if not pd.api.types.is_numeric_dtype(df[axis]):
            raise TypeError(f"df[{axis!r}] (a parameter axis) must hold numbers (factors), got dtype {df[axis].dtype}")
    return axes


def iqm(values: Any) -> float:
    """
    The interquartile mean: the mean of the middle half of the sample, ``scipy.stats.trim_mean(values, 0.25)``
    (``int(0.25 * N)`` values cut from each end). Robust to outlier runs like the median, less noisy than it.

    :param values: The sample (any shape, flattened).
    :return: The IQM (the value itself for one value).
    :raises TypeError: if ``values`` is not a sequence of numbers
    :raises ValueError: if it is empty or holds a non-finite value
    """
    return float(scipy.stats.trim_mean(_sample("values", values), 0.25))


def _tail_argument(tail: float, alpha: float | None, function: str) -> float:
    """``tail``, or the deprecated ``alpha=`` keyword of the same meaning (with a ``DeprecationWarning``)."""
    if alpha is None:
        return check_float("tail", tail, 0.0, 1.0, low_open=True)
    warnings.warn(
        f"{function}(alpha=...) is deprecated: the tail fraction is now called tail (alpha is the confidence level "
        "1 - tail in sb3_robust.common.risk); use tail=...",
        DeprecationWarning,
        stacklevel=3,
    )
    return check_float("alpha", alpha, 0.0, 1.0, low_open=True)


def cvar(values: Any, tail: float = 0.1, *, alpha: float | None = None) -> float:
    """
    The conditional value at risk of a sample of RETURNS: the mean of its worst ``ceil(tail * N)`` values, the
    lower tail (a high return is good, the risk lies in the low returns).

    :func:`sb3_robust.common.risk.empirical_cvar` is the cost-side measure (upper tail, confidence level
    α = ``1 - tail``), which splits the atom at the VaR: ``cvar(x, tail) == -empirical_cvar(-x, 1 - tail)`` when
    ``tail * N`` is an integer; otherwise this one takes the ``ceil(tail * N)``-th worst value whole, so it is
    >= the negated cost-side value (it averages in a slightly better return).

    :param values: The returns (any shape, flattened).
    :param tail: The tail fraction 1 − α, in (0, 1]; ``tail = 1`` gives the mean.
    :param alpha: Deprecated name of ``tail`` (same meaning).
    :return: The mean of the ``ceil(tail * N)`` lowest returns (at least one).
    :raises TypeError: if ``values`` is not a sequence of numbers or ``tail`` not a number
    :raises ValueError: if ``values`` is empty or non-finite, or ``tail`` is outside (0, 1]
    """
    tail = _tail_argument(tail, alpha, "cvar")
    sample = np.sort(_sample("values", values))
    # the tolerance keeps tail * N = 2.0000000000000004 from rounding up to 3
    count = max(1, math.ceil(tail * sample.size - 1e-9))
    return float(sample[:count].mean())


def _iqm_axis(values: np.ndarray, axis: int = -1) -> np.ndarray:
    return scipy.stats.trim_mean(values, 0.25, axis=axis)


_STATISTICS: dict[str, Callable[..., Any]] = {"mean": np.mean, "median": np.median, "iqm": _iqm_axis}


def bootstrap_ci(
    values: Any,
    statistic: str | Callable[[np.ndarray], float] = "iqm",
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float]:
    """
    Percentile bootstrap confidence interval of a statistic of a sample (``scipy.stats.bootstrap`` with
    ``method="percentile"``, resamples drawn by a numpy ``Generator`` seeded with ``seed``, so the interval is
    reproducible). The percentile method is used rather than BCa because it never fails on the small,
    tied samples of a few seeds.

    :param values: The sample (any shape, flattened); one value gives ``(v, v)``, constant data ``(v, v)`` too
        (without a resampling, hence without scipy's degenerate-data warning).
    :param statistic: ``"mean"``, ``"median"``, ``"iqm"`` (:func:`iqm`) or a callable mapping a 1-D array to a
        number; a callable that takes an ``axis`` keyword is evaluated on all resamples at once.
    :param confidence: The confidence level, in (0, 1).
    :param n_resamples: Number of bootstrap resamples (>= 1).
    :param seed: Seed of the resampling (an int in [0, 2**32)).
    :return: ``(low, high)``, the interval's bounds.
    :raises TypeError: for a non-numeric sample, a ``statistic`` that is neither a known name nor callable, or
        a non-numeric ``confidence``/``n_resamples``/``seed``
    :raises ValueError: for an empty or non-finite sample, an unknown statistic name, or an out-of-range
        ``confidence``/``n_resamples``/``seed``
    """
    sample = _sample("values", values)
    if isinstance(statistic, str):
        if statistic not in _STATISTICS:
            raise ValueError(f"statistic must be one of {tuple(_STATISTICS)} or a callable, got {statistic!r}")
        function, vectorized = _STATISTICS[statistic], True
    elif callable(statistic):
        function, vectorized = statistic, None  # scipy vectorizes a callable that takes ``axis``
    else:
        raise TypeError(f"statistic must be one of {tuple(_STATISTICS)} or a callable, got {statistic!r}")
    confidence = check_float("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    n_resamples = check_int("n_resamples", n_resamples, low=1)
    if seed is None:
        raise TypeError("seed must be an int (the interval must be reproducible), got None")
    seed = check_int("seed", seed, 0, 2**32 - 1)
    if np.all(sample == sample[0]):
        value = float(function(sample))
        return value, value
    result = scipy.stats.bootstrap(
        (sample,),
        function,
        n_resamples=n_resamples,
        vectorized=vectorized,
        axis=-1,
        confidence_level=confidence,
        method="percentile",
        **{_RNG_KEYWORD: np.random.default_rng(seed)},
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


# ---------------------------------------------------------------------------------------------
# Per-cell statistics
# ---------------------------------------------------------------------------------------------


def _cell_stats(rows: pd.DataFrame, confidence: float, n_resamples: int, seed: int) -> dict[str, float | int]:
    returns = rows["return"].to_numpy(dtype=float)
    units = _units(rows)
    low, high = bootstrap_ci(units, "iqm", confidence, n_resamples, seed)
    return {
        "mean": float(returns.mean()),
        "std": float(returns.std()),
        "min": float(returns.min()),
        "q25": float(np.quantile(returns, 0.25)),
        "q75": float(np.quantile(returns, 0.75)),
        "max": float(returns.max()),
        "median": float(np.median(returns)),
        "iqm": iqm(units),
        "iqm_ci_low": low,
        "iqm_ci_high": high,
        "n": len(returns),
        "n_members": int(rows["member"].nunique()),
    }


def summarize(df: pd.DataFrame, confidence: float = 0.95, n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """
    Return statistics of every cell: one row per ``(model, parameter axes..., noise_mode, noise_prob, attack,
    eps, source)`` over the rows whose ``source`` is ``"grid"``, ``"attack"`` or ``"search"`` (the episodes of the
    search's trials, ``"search_trial"``, are left out: the re-evaluated worst point, ``"search"``, stands for them).

    ``mean``, ``std``, the quantiles and ``median`` pool the episodes of all members of the cell. The quartiles
    interpolate linearly between order statistics (numpy's default), so ``min <= q25 <= q75 <= max``.
    ``iqm`` and its interval ``[iqm_ci_low, iqm_ci_high]`` (:func:`bootstrap_ci`, percentile method) are computed
    on the cell's units: the per-member mean returns when the cell has ``n_members >= 2``, else its episodes.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param confidence: Confidence level of the IQM intervals, in (0, 1).
    :param n_resamples: Bootstrap resamples per cell.
    :param seed: Seed of the bootstrap (the same for every cell).
    :return: The cell key columns, then :data:`CELL_STAT_COLUMNS`: ``mean``, ``std`` (``ddof=0``, like SB3's
        ``evaluate_policy``), ``min``, ``q25``, ``q75``, ``max``, ``median``, ``iqm``, ``iqm_ci_low``,
        ``iqm_ci_high``, ``n`` (episodes) and ``n_members``; sorted by model (in order of first appearance),
        then by the key's values.
    :raises TypeError: if ``df`` is not a DataFrame or a column has the wrong type
    :raises ValueError: if ``df`` is empty, lacks a column, or has no row of the summarised sources
    """
    _check_episode_frame(df, ("model", "member", *CONDITION_COLUMNS, "return"))
    keys = ["model", *parameter_columns(df), *CONDITION_COLUMNS]
    rows = df[df["source"].isin(SUMMARIZED_SOURCES)]
    if len(rows) == 0:
        raise ValueError(f"df has no episode with source in {SUMMARIZED_SOURCES}, got sources {sorted(set(df['source']))}")
    records = []
    for key, cell in rows.groupby(keys, sort=False, dropna=False):
        records.append(dict(zip(keys, key, strict=True)) | _cell_stats(cell, confidence, n_resamples, seed))
    table = pd.DataFrame.from_records(records, columns=[*keys, *CELL_STAT_COLUMNS])
    table["_rank"] = _model_rank(table)
    table = table.sort_values(["_rank", *keys[1:]], kind="stable").drop(columns="_rank").reset_index(drop=True)
    return table.astype({"n": int, "n_members": int})


# ---------------------------------------------------------------------------------------------
# Per-run robustness metrics
# ---------------------------------------------------------------------------------------------


def _dense_grid(rows: pd.DataFrame, axes: Sequence[str], where: str) -> tuple[list[np.ndarray], np.ndarray]:
    """The axis values and the mean return on their Cartesian product (an array of shape (n_1, ..., n_d))."""
    if not axes:
        return [], np.asarray(rows["return"].mean(), dtype=float)
    values = [np.sort(rows[axis].unique().astype(float)) for axis in axes]
    means = rows.groupby(list(axes))["return"].mean()
    # a one-key groupby has a plain Index, not a one-level MultiIndex
    full = pd.Index(values[0], name=axes[0]) if len(axes) == 1 else pd.MultiIndex.from_product(values, names=list(axes))
    grid = means.reindex(full).to_numpy(dtype=float).reshape([len(v) for v in values])
    missing = np.isnan(grid)
    if missing.any():
        example = dict(zip(axes, (float(v[i]) for v, i in zip(values, np.argwhere(missing)[0], strict=True)), strict=True))
        raise ValueError(
            f"df has {int(missing.sum())} missing grid cells out of {grid.size} for {where} (e.g. {example}): "
            "the normalised area and the vertex worst case need every point of the Cartesian grid"
        )
    return values, grid


def _trapezoid_weights(values: np.ndarray) -> np.ndarray:
    """Trapezoid-rule weights on the points ``values``, divided by the interval length (so they sum to 1)."""
    if len(values) == 1:
        return np.ones(1)
    gaps = np.diff(values)
    weights = np.zeros(len(values))
    weights[:-1] += gaps / 2
    weights[1:] += gaps / 2
    return weights / float(values[-1] - values[0])


def _grid_metrics(values: list[np.ndarray], grid: np.ndarray, axes: Sequence[str]) -> dict[str, float]:
    nominal_index = [np.flatnonzero(np.isclose(v, 1.0)) for v in values]
    if all(len(index) for index in nominal_index):
        nominal = float(grid[tuple(int(index[0]) for index in nominal_index)])
    else:
        nominal = float("nan")
    worst = np.unravel_index(int(np.argmin(grid)), grid.shape)
    vertices = grid[np.ix_(*[[0, len(v) - 1] for v in values])] if values else grid
    # the trapezoid rule in d dimensions: the tensor product of the 1-D weights
    weights = functools.reduce(np.multiply.outer, [_trapezoid_weights(v) for v in values], np.ones(()))
    metrics = {"nominal_return": nominal, "worst_case_return": float(grid[worst])}
    metrics |= {f"worst_case_{axis}": float(v[i]) for axis, v, i in zip(axes, values, worst, strict=True)}
    metrics |= {"vertex_worst_return": float(np.min(vertices)), "normalized_auc": float(np.sum(weights * grid))}
    return metrics


def _search_metrics(rows: pd.DataFrame, axes: Sequence[str]) -> dict[str, float]:
    if len(rows) == 0:
        return {"search_worst_return": float("nan")} | {f"search_worst_{axis}": float("nan") for axis in axes}
    if not axes:
        return {"search_worst_return": float(rows["return"].mean())}
    means = rows.groupby(list(axes))["return"].mean()
    position = int(np.argmin(means.to_numpy(dtype=float)))
    point = means.index[position]
    point = point if isinstance(point, tuple) else (point,)
    metrics = {"search_worst_return": float(means.iloc[position])}
    return metrics | {f"search_worst_{axis}": float(value) for axis, value in zip(axes, point, strict=True)}


def _nominal_episodes(rows: pd.DataFrame, axes: Sequence[str], column: str = "return") -> np.ndarray:
    """A column of the episodes at the nominal point (every axis at 1.0; all of them without an axis)."""
    at_nominal = np.ones(len(rows), dtype=bool)
    for axis in axes:
        at_nominal &= np.isclose(rows[axis].to_numpy(dtype=float), 1.0)
    return rows.loc[at_nominal, column].to_numpy(dtype=float)


def _success_rate(rows: pd.DataFrame, axes: Sequence[str], threshold: float | None) -> float | None:
    """
    The fraction of the nominal point's episodes that succeed: by ``threshold`` on the return when it is given,
    else by the env's own ``success`` column (its ``info["is_success"]``) when every one of them reports it; None
    when neither applies.
    """
    if threshold is not None:
        nominal = _nominal_episodes(rows, axes)
        return float(np.mean(nominal >= threshold)) if len(nominal) else float("nan")
    if "success" not in rows.columns:
        return None
    reported = _nominal_episodes(rows, axes, "success")
    return float(np.mean(reported)) if len(reported) and not np.isnan(reported).any() else None


def member_summary(
    df: pd.DataFrame, tail: float = 0.1, *, alpha: float | None = None, success_threshold: float | None = None
) -> pd.DataFrame:
    """
    The robustness metrics of every trained run, one row per ``(model, member)``, from its grid episodes without
    action noise nor attack (``source == "grid"``, ``noise_prob == 0``, ``attack == "none"``; the two noise modes
    coincide at ``p = 0`` and are pooled). With ``R(x)`` the member's mean return at grid point ``x``:

    - ``nominal_return``: ``R`` with every axis at 1.0 (NaN if that point is not on the grid; with no axis, the
      only cell);
    - ``worst_case_return`` = ``min_x R(x)`` and ``worst_case_<axis>``, its argmin, for every axis;
    - ``vertex_worst_return``: the minimum over the ``2^d`` vertices of the box (every axis at its min or its max),
      the cheap worst case a box-robust method is often checked at (the grid worst case when ``d = 0``);
    - ``normalized_auc``: the trapezoid-rule integral of ``R`` over the box divided by the box's volume, the
      average return over the box (the tensor product of 1-D trapezoid weights; an axis with one value gets
      weight 1, so a 1-point grid gives ``R`` there);
    - ``cvar_return``: :func:`cvar` of all the member's grid episode returns at ``tail`` (the worst episodes
      anywhere on the grid, not the worst cells);
    - ``search_worst_return`` and ``search_worst_<axis>``: the lowest mean return among the points the
      worst-case search re-evaluated (``source == "search"``, taken as they are) and that point; NaN without a
      search;
    - ``overall_worst_return``: the lower of ``worst_case_return`` and ``search_worst_return``: the worst case
      actually found;
    - ``nominal_std``: the standard deviation (``ddof=0``) of the episode returns at the nominal point, how much
      one episode varies from the next (NaN if that point is not on the grid);
    - ``success_rate``: the fraction of the nominal point's episodes that succeed: whose return is at least
      ``success_threshold`` when it is given (e.g. ``0`` in the Random Barrier world, where only an episode that
      reaches the goal returns more than 0), else whose ``success`` (the env's ``info["is_success"]`` at the last
      step: Fetch tasks, the Random Barrier world) is 1; absent when there is no threshold and the env reports
      no success;
    - ``n_cells`` and ``n_episodes``: the grid points and the episodes these metrics come from.

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param tail: Tail fraction of ``cvar_return``, in (0, 1].
    :param alpha: Deprecated name of ``tail`` (same meaning).
    :param success_threshold: the return at and above which an episode counts as a success (None: the env's
        ``success`` column where it has one)
    :return: Columns ``model``, ``member``, ``nominal_return``, ``worst_case_return``, ``worst_case_<axis>`` for
        every axis, ``vertex_worst_return``, ``normalized_auc``, ``cvar_return``, ``search_worst_return``,
        ``search_worst_<axis>`` for every axis, ``overall_worst_return``, ``nominal_std``, ``success_rate`` (where
        it applies), ``n_cells``, ``n_episodes``; sorted by model (in order of first appearance), then
        member.
    :raises TypeError: if ``df`` is not a DataFrame, a column has the wrong type or ``tail`` is not a number
    :raises ValueError: if ``df`` is empty or lacks a column, if a member of a model that has noise-free grid
        episodes has none, if a member's grid misses a cell of the Cartesian product of its axis values, or if
        ``tail`` is outside (0, 1]
    """
    _check_episode_frame(df, ("model", "member", *CONDITION_COLUMNS, "return"))
    tail = _tail_argument(tail, alpha, "member_summary")
    if success_threshold is not None:
        success_threshold = check_float("success_threshold", success_threshold)
    axes = parameter_columns(df)
    grid_rows = _nominal_grid_rows(df)
    if len(grid_rows) == 0:
        raise ValueError("df has no grid episode without action noise nor attack (source 'grid', noise_prob 0, attack 'none')")
    search_rows = df[df["source"] == "search"]
    records = []
    for name in _model_order(df):
        members = sorted(set(df.loc[df["model"] == name, "member"]))
        for member in members:
            where = f"model {name!r} member {member}"
            rows = grid_rows[(grid_rows["model"] == name).to_numpy() & (grid_rows["member"] == member).to_numpy()]
            if len(rows) == 0:
                raise ValueError(f"df has no noise-free grid episode for {where}")
            values, grid = _dense_grid(rows, axes, where)
            record: dict[str, Any] = {"model": name, "member": member} | _grid_metrics(values, grid, axes)
            record["cvar_return"] = cvar(rows["return"].to_numpy(dtype=float), tail)
            own_search = search_rows[(search_rows["model"] == name).to_numpy() & (search_rows["member"] == member).to_numpy()]
            record |= _search_metrics(own_search, axes)
            record["overall_worst_return"] = float(np.fmin(record["worst_case_return"], record["search_worst_return"]))
            nominal = _nominal_episodes(rows, axes)
            record["nominal_std"] = float(np.std(nominal)) if len(nominal) else float("nan")
            success_rate = _success_rate(rows, axes, success_threshold)
            if success_rate is not None:
                record["success_rate"] = success_rate
            record |= {"n_cells": int(grid.size), "n_episodes": len(rows)}
            records.append(record)
    return pd.DataFrame.from_records(records)


# ---------------------------------------------------------------------------------------------
# Observation attacks
# ---------------------------------------------------------------------------------------------


def attack_summary(df: pd.DataFrame) -> pd.DataFrame:
    """
    The mean return of every run under every observation attack and budget, and the strongest attack per run and
    budget (the SA-PPO protocol, Zhang et al. 2020, https://arxiv.org/abs/2003.08938: a run's robustness at ``ε``
    is its return under the attack that hurts it most).

    Reads the rows with ``source == "attack"`` (nominal parameters, no action noise), one group per
    ``(model, member, eps, attack)``. The ``ε = 0`` point (attack ``"none"``) is the run's unattacked return on
    exactly the episodes (seeds) its attacks played: an attack is only ever compared with the same initial states
    unattacked. It comes from the unattacked reference episodes :func:`~sb3_robust.evaluation.grid.evaluate_robustness`
    plays beside the attacks (``source == "attack"``, ``attack == "none"``), or, in a table without them, from the
    run's nominal grid cell (every axis at 1.0, no noise) restricted to the attack's seeds. A run whose attack seeds
    are not all among those episodes gets no ``ε = 0`` row (a reference over other episodes would not be one). The
    pseudo-attack ``"strongest"`` is, at every ``eps``, the attack with the lowest mean return (at ``ε = 0``: the
    reference).

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :return: Columns :data:`ATTACK_COLUMNS`: ``model``, ``member``, ``eps``, ``attack`` (the attack kinds,
        ``"none"`` at ``ε = 0``, and ``"strongest"``), ``mean_return`` and ``n_episodes``; sorted by model (in order
        of first appearance), member, ``eps``, then attack (``"none"`` first, the kinds in order of first
        appearance, ``"strongest"`` last).
    :raises TypeError: if ``df`` is not a DataFrame or a column has the wrong type
    :raises ValueError: if ``df`` is empty, lacks a column or has no attack episode
    """
    _check_episode_frame(df, ("model", "member", *CONDITION_COLUMNS, "seed", "return"))
    axes = parameter_columns(df)
    attack_rows = df[df["source"] == "attack"]
    attacked = attack_rows[attack_rows["attack"] != "none"]
    if len(attacked) == 0:
        raise ValueError(f"df has no attack episode (source 'attack'), got sources {sorted(set(df['source']))}")
    keys = ["model", "member", "eps", "attack"]
    table = attacked.groupby(keys, sort=False)["return"].agg(mean_return="mean", n_episodes="size").reset_index()
    references = attack_rows[attack_rows["attack"] == "none"]
    nominal = _at_nominal(_nominal_grid_rows(df), axes)
    records = []
    for (name, member), own in attacked.groupby(["model", "member"], sort=False):
        seeds = set(own["seed"].tolist())
        for candidates in (references, nominal):
            rows = candidates[(candidates["model"] == name).to_numpy() & (candidates["member"] == member).to_numpy()]
            rows = rows[rows["seed"].isin(seeds)]
            if set(rows["seed"].tolist()) == seeds:
                # one value per seed (a hand-made table may pool two noise modes at p = 0), then their mean
                per_seed = rows.groupby("seed")["return"].mean()
                records.append((name, member, 0.0, "none", float(per_seed.mean()), len(per_seed)))
                break
    if records:
        reference = pd.DataFrame.from_records(records, columns=[*keys, "mean_return", "n_episodes"])
        table = pd.concat([table, reference], ignore_index=True)
    strongest = table.loc[table.groupby(["model", "member", "eps"], sort=False)["mean_return"].idxmin()]
    table = pd.concat([table, strongest.assign(attack=STRONGEST)], ignore_index=True)
    kinds = ["none", *(kind for kind in pd.unique(attacked["attack"]) if kind != "none"), STRONGEST]
    table["_rank"] = _model_rank(table)
    table["_attack"] = table["attack"].map({kind: i for i, kind in enumerate(kinds)})
    table = table.sort_values(["_rank", "member", "eps", "_attack"], kind="stable").drop(columns=["_rank", "_attack"])
    return table.reset_index(drop=True)[list(ATTACK_COLUMNS)].astype({"eps": float, "n_episodes": int})


# ---------------------------------------------------------------------------------------------
# Across the runs of a contender
# ---------------------------------------------------------------------------------------------


def _member_metrics_long(df: pd.DataFrame, tail: float, success_threshold: float | None) -> pd.DataFrame:
    """One row per (model, member, metric) with its value (NaN values dropped), metrics in report order."""
    runs = member_summary(df, tail, success_threshold=success_threshold)
    metrics = [m for m in _MEMBER_METRICS if m in runs.columns]
    metrics = [m for m in metrics if m != "search_worst_return" or (df["source"] == "search").any()]
    long = runs.melt(id_vars=["model", "member"], value_vars=metrics, var_name="metric", value_name="value")
    parts = [long]
    if (df["source"] == "attack").any():
        attacks = attack_summary(df)
        strongest = attacks[(attacks["attack"] == STRONGEST) & (attacks["eps"] > 0)].sort_values("eps", kind="stable")
        parts.append(
            pd.DataFrame(
                {
                    "model": strongest["model"],
                    "member": strongest["member"],
                    "metric": [f"strongest_attack_return@eps={eps:g}" for eps in strongest["eps"]],
                    "value": strongest["mean_return"],
                }
            )
        )
    return pd.concat(parts, ignore_index=True).dropna(subset=["value"])


def contender_summary(
    df: pd.DataFrame,
    tail: float = 0.1,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
    *,
    alpha: float | None = None,
    success_threshold: float | None = None,
) -> pd.DataFrame:
    """
    The robustness metrics of every contender across its runs (members), with percentile-bootstrap intervals of
    the median and of the IQM across runs: one row per ``(model, metric)``.

    The metrics are :func:`member_summary`'s ``nominal_return``, ``worst_case_return``, ``vertex_worst_return``,
    ``search_worst_return`` (when ``df`` has a search), ``overall_worst_return``, ``normalized_auc``,
    ``cvar_return``, ``nominal_std`` and ``success_rate`` (where it applies), then, when ``df`` has
    attacks, ``strongest_attack_return@eps=<eps>`` for every budget ``ε > 0`` (:func:`attack_summary`'s
    ``"strongest"``). A member whose value is NaN (e.g. no nominal point on the
    grid) does not count; a metric no member of a model has gets no row for that model.

    With one member, the statistics are that run's value, the interval columns are NaN and ``note`` says
    :data:`NO_INTERVAL` (``"n=1: no interval"``): one run gives no interval across seeds, and a zero-width one would
    claim a certainty it does not have (:func:`summarize` has the interval over the run's episodes).

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param tail: Tail fraction of ``cvar_return``, in (0, 1].
    :param confidence: Confidence level of the intervals, in (0, 1).
    :param n_resamples: Bootstrap resamples per interval.
    :param seed: Seed of the bootstrap.
    :param alpha: Deprecated name of ``tail`` (same meaning).
    :param success_threshold: :func:`member_summary`'s (None: the env's ``success`` column where it has one)
    :return: Columns :data:`CONTENDER_COLUMNS`: ``model``, ``metric``, ``n_members``, ``median``,
        ``median_ci_low``, ``median_ci_high``, ``iqm``, ``iqm_ci_low``, ``iqm_ci_high`` (NaN with one member),
        ``min``, ``max``, ``note`` (:data:`NO_INTERVAL` with one member, else empty); sorted by model (in order of
        first appearance), then metric in the order above.
    :raises TypeError: if ``df`` is not a DataFrame or an argument has the wrong type
    :raises ValueError: as :func:`member_summary`, or for an out-of-range argument
    """
    _check_episode_frame(df, ("model", "member", *CONDITION_COLUMNS, "return"))
    long = _member_metrics_long(df, _tail_argument(tail, alpha, "contender_summary"), success_threshold)
    records = []
    metric_order = list(pd.unique(long["metric"]))
    for name in _model_order(df):
        own = long[long["model"] == name]
        for metric in metric_order:
            values = own.loc[own["metric"] == metric, "value"].to_numpy(dtype=float)
            if values.size == 0:
                continue
            if values.size >= 2:
                median_low, median_high = bootstrap_ci(values, "median", confidence, n_resamples, seed)
                iqm_low, iqm_high = bootstrap_ci(values, "iqm", confidence, n_resamples, seed)
            else:  # one run: no interval across runs (not a zero-width one)
                median_low = median_high = iqm_low = iqm_high = float("nan")
            records.append(
                {
                    "model": name,
                    "metric": metric,
                    "n_members": int(values.size),
                    "median": float(np.median(values)),
                    "median_ci_low": median_low,
                    "median_ci_high": median_high,
                    "iqm": iqm(values),
                    "iqm_ci_low": iqm_low,
                    "iqm_ci_high": iqm_high,
                    "min": float(values.min()),
                    "max": float(values.max()),
                    "note": NO_INTERVAL if values.size < 2 else "",
                }
            )
    return pd.DataFrame.from_records(records, columns=list(CONTENDER_COLUMNS))


def compare(contenders_table: pd.DataFrame) -> pd.DataFrame:
    """
    Pairwise comparison of contenders from :func:`contender_summary`: for every pair of models ``(a, b)``, ``a``
    before ``b`` in the table's order, and every metric both have, their IQMs and IQM intervals, whether the
    intervals intersect, and a verdict. Every metric but ``nominal_std`` is a return or a rate, higher the better; for
    ``nominal_std`` the verdict names the model with the wider spread of returns (higher is less steady).

    The verdict is ``"overlap"`` when the intervals intersect (no claim), else the model whose interval lies
    higher (``"a"`` or ``"b"``). Disjoint percentile intervals are a conservative, not an exact, test. Where either
    model has no interval (one run: ``n_members`` < 2, or NaN bounds) there is no verdict: ``verdict`` is
    :data:`NO_INTERVAL` and ``overlap`` is missing (``pd.NA``), since a single seed cannot support a comparison.

    :param contenders_table: The output of :func:`contender_summary`.
    :return: Columns :data:`COMPARE_COLUMNS`: ``model_a``, ``model_b``, ``metric``, ``a_iqm``, ``a_ci_low``,
        ``a_ci_high``, ``b_iqm``, ``b_ci_low``, ``b_ci_high``, ``overlap`` (a nullable boolean, NA without an
        interval) and ``verdict``; one row per
        pair and metric, pairs in model order, metrics in the table's order (empty with a single model).
    :raises TypeError: if ``contenders_table`` is not a DataFrame or its IQM columns do not hold numbers
    :raises ValueError: if it is empty or lacks a column
    """
    required = ("model", "metric", "iqm", "iqm_ci_low", "iqm_ci_high")
    table = _check_episode_frame(contenders_table, required, name="contenders_table")
    for column in required[2:]:
        if not pd.api.types.is_numeric_dtype(table[column]):
            raise TypeError(f"contenders_table[{column!r}] must hold numbers, got dtype {table[column].dtype}")
    indexed = table.drop_duplicates(["model", "metric"]).set_index(["model", "metric"])
    metrics = list(pd.unique(table["metric"]))
    records = []
    for model_a, model_b in itertools.combinations(_model_order(table), 2):
        for metric in metrics:
            if (model_a, metric) not in indexed.index or (model_b, metric) not in indexed.index:
                continue
            a, b = indexed.loc[(model_a, metric)], indexed.loc[(model_b, metric)]
            overlap: bool | Any
            if _has_interval(a) and _has_interval(b):
                overlap = bool(a["iqm_ci_low"] <= b["iqm_ci_high"] and b["iqm_ci_low"] <= a["iqm_ci_high"])
                verdict = "overlap" if overlap else ("a" if a["iqm_ci_low"] > b["iqm_ci_high"] else "b")
            else:  # a single run on either side: no interval, no verdict
                overlap, verdict = pd.NA, NO_INTERVAL
            records.append(
                {
                    "model_a": model_a,
                    "model_b": model_b,
                    "metric": metric,
                    "a_iqm": float(a["iqm"]),
                    "a_ci_low": float(a["iqm_ci_low"]),
                    "a_ci_high": float(a["iqm_ci_high"]),
                    "b_iqm": float(b["iqm"]),
                    "b_ci_low": float(b["iqm_ci_low"]),
                    "b_ci_high": float(b["iqm_ci_high"]),
                    "overlap": overlap,
                    "verdict": verdict,
                }
            )
    return pd.DataFrame.from_records(records, columns=list(COMPARE_COLUMNS)).astype({"overlap": "boolean"})


def _has_interval(row: pd.Series) -> bool:
    """Whether a contender row has an interval across runs: two runs or more and finite bounds."""
    if "n_members" in row.index and not pd.isna(row["n_members"]) and int(row["n_members"]) < 2:
        return False
    return bool(np.isfinite(float(row["iqm_ci_low"])) and np.isfinite(float(row["iqm_ci_high"])))


def format_table(summary_df: pd.DataFrame, precision: int = 2) -> str:
    """
    Render a table (from :func:`summarize`, :func:`member_summary`, :func:`contender_summary`, :func:`compare`
    or :func:`~sb3_robust.evaluation.grid.evaluate_robustness`) as aligned text for the terminal.

    :param summary_df: The table to render.
    :param precision: Digits after the decimal point for float columns (an int >= 0).
    :return: The table as a string, without the index.
    :raises TypeError: if ``summary_df`` is not a DataFrame or ``precision`` not an int
    :raises ValueError: if ``precision`` < 0
    """
    if not isinstance(summary_df, pd.DataFrame):
        raise TypeError(f"summary_df must be a pandas DataFrame, got {type(summary_df).__name__}")
    precision = check_int("precision", precision, low=0)
    return summary_df.to_string(index=False, float_format=lambda value: f"{value:.{precision}f}")


__all__ = [
    "ATTACK_COLUMNS",
    "CELL_STAT_COLUMNS",
    "COMPARE_COLUMNS",
    "CONDITION_COLUMNS",
    "CONTENDER_COLUMNS",
    "NO_INTERVAL",
    "STRONGEST",
    "SUMMARIZED_SOURCES",
    "attack_summary",
    "bootstrap_ci",
    "compare",
    "contender_summary",
    "cvar",
    "format_table",
    "iqm",
    "member_summary",
    "parameter_columns",
    "summarize",
]
