"""
Statistics of a robustness evaluation: per-cell statistics (:func:`summarize`), the one-line-per-model summary of
the mass sweep (:func:`robustness_summary`) and a text rendering for the terminal (:func:`format_table`).

All of them read the per-episode table of :func:`~sb3_robust.evaluation.grid.evaluate_robustness`
(columns :data:`~sb3_robust.evaluation.grid.EPISODE_COLUMNS`) and keep the models in the order they were given.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from sb3_robust.common.checks import check_float, check_int

_GROUP_KEYS = ["model", "mass_scale", "noise_prob"]

#: Columns of :func:`summarize`'s table.
CELL_COLUMNS: tuple[str, ...] = ("model", "mass_scale", "noise_prob", "mean", "std", "min", "q25", "q75", "max", "n")


def _check_episode_frame(df: pd.DataFrame, required: Sequence[str] = ("model", "mass_scale", "noise_prob", "return")) -> None:
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"df must be a pandas DataFrame (from evaluate_robustness), got {type(df).__name__}")
    missing = [column for column in required if column not in df.columns]
    if missing:
        raise ValueError(f"df is missing the columns {missing}, got columns {list(df.columns)}")
    if len(df) == 0:
        raise ValueError("df must contain at least one episode, got an empty DataFrame")


def _model_order(df: pd.DataFrame) -> list[str]:
    """Model names in order of first appearance (the order the user passed them)."""
    return list(pd.unique(df["model"]))


def _noise_slice(df: pd.DataFrame, noise_prob: float) -> pd.DataFrame:
    noise_prob = check_float("noise_prob", noise_prob, 0.0, 1.0)
    sweep = df[np.isclose(df["noise_prob"].to_numpy(dtype=float), noise_prob)]
    if len(sweep) == 0:
        raise ValueError(
            f"df has no episodes with noise_prob == {noise_prob}, got noise_prob values {sorted(df['noise_prob'].unique())}"
        )
    return sweep


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """
    Per-cell statistics of the episode returns.

    The quartiles use linear interpolation between the order statistics (numpy's and pandas' default), so
    ``min <= q25 <= q75 <= max``: the interquartile band that :func:`~sb3_robust.evaluation.plots.plot_mass_sweep`
    draws never leaves the range of the observed returns (a mean ± std band can, e.g. above the maximum return).

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :return: One row per ``(model, mass_scale, noise_prob)``, sorted by model (in the order given), mass and noise,
        with the columns :data:`CELL_COLUMNS`: ``model``, ``mass_scale``, ``noise_prob``, ``mean`` (mean return),
        ``std`` (population standard deviation of the return, ``ddof=0`` like SB3's ``evaluate_policy``),
        ``min`` (worst episode return), ``q25`` and ``q75`` (25th and 75th percentiles of the returns),
        ``max`` (best episode return) and ``n`` (number of episodes).
    :raises TypeError: if ``df`` is not a DataFrame
    :raises ValueError: if it is empty or lacks a column
    """
    _check_episode_frame(df)
    order = _model_order(df)
    stats = (
        df.groupby(_GROUP_KEYS, sort=False)["return"]
        .agg(
            mean="mean",
            std=lambda x: float(np.std(x.to_numpy(dtype=float))),
            min="min",
            q25=lambda x: float(np.quantile(x.to_numpy(dtype=float), 0.25)),
            q75=lambda x: float(np.quantile(x.to_numpy(dtype=float), 0.75)),
            max="max",
            n="size",
        )
        .reset_index()
    )
    stats["rank"] = stats["model"].map({name: i for i, name in enumerate(order)})
    stats = stats.sort_values(["rank", "mass_scale", "noise_prob"], kind="stable").drop(columns="rank")
    stats = stats.reset_index(drop=True)[list(CELL_COLUMNS)]
    return stats.astype({column: float for column in ("mean", "std", "min", "q25", "q75", "max")} | {"n": int})


def robustness_summary(df: pd.DataFrame, noise_prob: float = 0.0) -> pd.DataFrame:
    """
    One-line-per-model summary of the mass sweep (the episodes with ``noise_prob == 0`` by default).

    With ``R(m)`` the mean return at relative mass ``m`` over the swept masses ``m_min .. m_max``:

    - ``nominal_return`` = ``R(1.0)`` (NaN if 1.0 was not evaluated);
    - ``worst_case_return`` = ``min_m R(m)`` and ``worst_case_mass_scale`` its argmin;
    - ``normalized_auc`` = ``trapz(R, m) / (m_max - m_min)``, the average return over the mass range
      (the trapezoid rule on the evaluated masses; equal to ``R`` if a single mass was evaluated).

    :param df: Per-episode table from :func:`~sb3_robust.evaluation.grid.evaluate_robustness`.
    :param noise_prob: Which noise level's mass sweep to summarise.
    :return: Columns ``model``, ``nominal_return``, ``worst_case_return``, ``worst_case_mass_scale``,
        ``normalized_auc``, ``mass_min``, ``mass_max``, ``n_masses``.
    :raises ValueError: if ``df`` has no episode at ``noise_prob``
    """
    _check_episode_frame(df)
    sweep = _noise_slice(df, noise_prob)
    records = []
    for name in _model_order(sweep):
        curve = sweep[sweep["model"] == name].groupby("mass_scale")["return"].mean().sort_index()
        masses = curve.index.to_numpy(dtype=float)
        means = curve.to_numpy(dtype=float)
        nominal = np.isclose(masses, 1.0)
        if len(masses) > 1:
            # trapezoid rule, written out (np.trapezoid needs numpy >= 2)
            area = float(np.sum(0.5 * (means[1:] + means[:-1]) * np.diff(masses)))
            auc = area / float(masses[-1] - masses[0])
        else:
            auc = float(means[0])
        worst = int(np.argmin(means))
        records.append(
            {
                "model": name,
                "nominal_return": float(means[nominal][0]) if nominal.any() else float("nan"),
                "worst_case_return": float(means[worst]),
                "worst_case_mass_scale": float(masses[worst]),
                "normalized_auc": auc,
                "mass_min": float(masses[0]),
                "mass_max": float(masses[-1]),
                "n_masses": len(masses),
            }
        )
    return pd.DataFrame.from_records(records)


def format_table(summary_df: pd.DataFrame, precision: int = 2) -> str:
    """
    Render a table (from :func:`summarize`, :func:`robustness_summary` or
    :func:`~sb3_robust.evaluation.grid.evaluate_robustness`) as aligned text for the terminal.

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
