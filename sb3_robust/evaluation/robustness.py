"""
Robustness evaluation of trained agents under model misspecification (Tessler et al. 2019 protocol).

Paper: https://arxiv.org/abs/1901.09184 (Tessler, Efroni, Mannor, "Action Robust Reinforcement Learning
and Applications in Continuous Control", ICML 2019), evaluation protocol of its ``test.py``:

- a 1-D *mass sweep*: every ``model.body_mass`` entry of a MuJoCo env is multiplied by a relative mass
  ``m`` (0.5, 0.55, ..., 1.0, 1.1, ..., 2.0), 100 episodes per ``m`` with the noise-free actor;
- a 2-D *mass x action-noise grid*: additionally, with probability ``p`` the played action is replaced
  by a uniform sample from the action space (10 episodes per cell).

The evaluation works with any object that has Stable-Baselines3's ``predict`` method (our algorithms,
stock TD3/SAC/DDPG/PPO, a bare policy, RecurrentPPO) and returns a long-format table of per-episode
returns, from which :func:`summarize` and :func:`robustness_summary` compute the statistics and
:func:`plot_mass_sweep`, :func:`plot_noise_heatmap` and :func:`write_report` the figures and files.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from stable_baselines3.common.vec_env import VecNormalize

from sb3_robust.wrappers import ActionPerturbationWrapper, MassShiftWrapper

#: Relative masses of the protocol: 0.05 steps from 0.5 to 1.0, then 0.1 steps up to 2.0 (21 values).
DEFAULT_MASS_SCALES: tuple[float, ...] = tuple(round(0.5 + 0.05 * i, 2) for i in range(11)) + tuple(
    round(1.1 + 0.1 * i, 1) for i in range(10)
)
#: Probabilities of replacing the action by a uniform random action, for the mass x noise grid.
DEFAULT_NOISE_PROBS: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)

#: Columns of the per-episode table returned by :func:`evaluate_robustness`.
EPISODE_COLUMNS: tuple[str, ...] = ("model", "mass_scale", "noise_prob", "episode", "return", "length")

_GROUP_KEYS = ["model", "mass_scale", "noise_prob"]


class Predictor(Protocol):
    """Anything with Stable-Baselines3's ``predict`` signature (an algorithm or a policy)."""

    def predict(
        self,
        observation: Any,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[Any, tuple[np.ndarray, ...] | None]: ...


# ---------------------------------------------------------------------------------------------
# Input validation
# ---------------------------------------------------------------------------------------------


def _as_float_tuple(values: float | Iterable[float], name: str) -> tuple[float, ...]:
    """Convert a scalar or an iterable of reals to a tuple of floats, rejecting empty and duplicate grids."""
    if isinstance(values, numbers.Real):
        values = (values,)
    try:
        result = tuple(float(v) for v in values)  # type: ignore[union-attr]
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a real number or a sequence of real numbers, got {values!r}") from error
    if len(result) == 0:
        raise ValueError(f"{name} must contain at least one value, got {values!r}")
    if len(set(result)) != len(result):
        raise ValueError(f"{name} must not contain duplicates, got {list(result)}")
    return result


def _check_positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _resolve_models(models: Any) -> dict[str, Predictor]:
    """Turn a model, a sequence of models or a mapping name -> model into an ordered ``{name: model}``."""
    if isinstance(models, Mapping):
        items = [(str(name), model) for name, model in models.items()]
    elif isinstance(models, (list, tuple)):
        items = [(type(model).__name__, model) for model in models]
    else:
        items = [(type(models).__name__, models)]
    if len(items) == 0:
        raise ValueError(f"models must contain at least one model, got {models!r}")
    names = [name for name, _ in items]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise ValueError(
            f"model names must be unique, got duplicates {duplicates} in {names}; "
            "pass a mapping {name: model} to name the models"
        )
    for name, model in items:
        if not callable(getattr(model, "predict", None)):
            raise TypeError(f"models[{name!r}] must have a Stable-Baselines3 `predict` method, got {type(model).__name__}")
    return dict(items)


def _resolve_vec_normalize(vec_normalize: Any, model_names: Sequence[str]) -> dict[str, VecNormalize | None]:
    """Map every model name to the VecNormalize whose observation statistics it was trained with (or None)."""
    if vec_normalize is None:
        return {name: None for name in model_names}
    if isinstance(vec_normalize, VecNormalize):
        return {name: vec_normalize for name in model_names}
    if not isinstance(vec_normalize, Mapping):
        raise TypeError(
            "vec_normalize must be None, a VecNormalize or a mapping model name -> VecNormalize, "
            f"got {type(vec_normalize).__name__}"
        )
    unknown = sorted(str(key) for key in vec_normalize if str(key) not in model_names)
    if unknown:
        raise ValueError(f"vec_normalize has keys that are not model names {list(model_names)}, got {unknown}")
    resolved: dict[str, VecNormalize | None] = {name: None for name in model_names}
    for key, value in vec_normalize.items():
        if value is not None and not isinstance(value, VecNormalize):
            raise TypeError(f"vec_normalize[{key!r}] must be a VecNormalize or None, got {type(value).__name__}")
        resolved[str(key)] = value
    return resolved


# ---------------------------------------------------------------------------------------------
# Evaluation
# ---------------------------------------------------------------------------------------------


def _make_env(
    env_id: str, env_kwargs: Mapping[str, Any], mass_scale: float, noise_prob: float, body_names: Sequence[str] | None
) -> gym.Env:
    env = gym.make(env_id, **env_kwargs)
    try:
        env = MassShiftWrapper(env, scale=mass_scale, body_names=body_names)
        if noise_prob > 0.0:
            env = ActionPerturbationWrapper(env, p=noise_prob)
    except BaseException:
        env.close()
        raise
    return env


def _run_episode(
    model: Predictor, env: gym.Env, seed: int, deterministic: bool, obs_normalizer: VecNormalize | None
) -> tuple[float, int]:
    """Play one episode from ``env.reset(seed=seed)``; return its undiscounted return and its length."""
    obs, _ = env.reset(seed=seed)
    state = None
    episode_return, length = 0.0, 0
    done = False
    while not done:
        model_obs = obs_normalizer.normalize_obs(obs) if obs_normalizer is not None else obs
        # ``state``/``episode_start`` only matter for recurrent policies (sb3_contrib RecurrentPPO)
        action, state = model.predict(
            model_obs, state=state, episode_start=np.array([length == 0]), deterministic=deterministic
        )
        obs, reward, terminated, truncated, _ = env.step(action)
        episode_return += float(reward)
        length += 1
        done = bool(terminated or truncated)
    return episode_return, length


def evaluate_robustness(
    models: Predictor | Mapping[str, Predictor] | Sequence[Predictor],
    env_id: str,
    mass_scales: float | Sequence[float] = DEFAULT_MASS_SCALES,
    noise_probs: float | Sequence[float] = (0.0,),
    n_episodes: int = 100,
    noise_n_episodes: int = 10,
    body_names: Sequence[str] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    seed: int = 0,
    deterministic: bool = True,
    vec_normalize: VecNormalize | Mapping[str, VecNormalize | None] | None = None,
    progress_bar: bool = False,
) -> pd.DataFrame:
    """
    Evaluate one or several trained agents over a grid of relative masses x action-noise probabilities.

    For every cell ``(mass_scale, noise_prob)`` the env is built as
    ``ActionPerturbationWrapper(MassShiftWrapper(gym.make(env_id, **env_kwargs), scale=mass_scale), p=noise_prob)``
    (the action wrapper only when ``noise_prob > 0``) and each model plays episodes ``0, 1, ...`` from
    ``env.reset(seed=seed + episode)``: every model, mass and noise level sees the same initial states,
    and the action perturbations are reproducible.

    The cells with ``noise_prob == 0`` form the 1-D mass sweep and get ``n_episodes`` episodes each
    (100 in the protocol); the cells with ``noise_prob > 0`` get ``noise_n_episodes`` (10 in the protocol).
    Because episode ``i`` always uses seed ``seed + i``, the first ``noise_n_episodes`` episodes of the
    sweep are exactly the noise-free cells of the grid.

    Example:

    .. code-block:: python

        from stable_baselines3 import TD3
        from sb3_robust.evaluation import evaluate_robustness, summarize, robustness_summary

        model = TD3.load("td3_hopper.zip")
        df = evaluate_robustness(model, "Hopper-v5", mass_scales=[0.5, 1.0, 2.0], n_episodes=5)
        print(robustness_summary(df))

    :param models: A trained model (any object with Stable-Baselines3's ``predict``: an algorithm such as
        ``TD3``/``SAC``/``PPO`` or one of ours, or a policy), a sequence of models (named by class name,
        which must then be unique) or a mapping ``{name: model}``.
    :param env_id: Gymnasium id of a MuJoCo env (e.g. ``"Hopper-v5"``); a non-MuJoCo env is rejected by
        :class:`~sb3_robust.wrappers.MassShiftWrapper` with a ``TypeError``.
    :param mass_scales: Relative masses (factor on the nominal ``body_mass``), all > 0. A scalar is accepted.
    :param noise_probs: Probabilities in [0, 1] of replacing the action by a uniform random action.
        The default ``(0.0,)`` runs the mass sweep only; use :data:`DEFAULT_NOISE_PROBS` for the full grid.
    :param n_episodes: Episodes per mass for the noise-free cells (the mass sweep).
    :param noise_n_episodes: Episodes per cell for the cells with ``noise_prob > 0``.
    :param body_names: Names of the bodies whose mass is scaled; ``None`` scales all bodies (the protocol).
    :param env_kwargs: Keyword arguments of ``gym.make`` (e.g. ``{"max_episode_steps": 500}``).
    :param seed: Seed of episode 0; episode ``i`` is reset with ``seed + i``.
    :param deterministic: Use the noise-free (deterministic) actor. Keep ``True`` for the protocol.
    :param vec_normalize: For models trained with ``VecNormalize`` observation normalisation: the
        ``VecNormalize`` (its ``normalize_obs`` is applied before ``predict``; statistics are not updated),
        used for all models, or a mapping ``{model name: VecNormalize}`` (models not in it get raw
        observations). Returns are always the raw env rewards.
    :param progress_bar: Display a tqdm progress bar over episodes.
    :return: Long-format table, one row per episode, with the columns
        ``model`` (str), ``mass_scale`` (float), ``noise_prob`` (float), ``episode`` (int),
        ``return`` (float, undiscounted) and ``length`` (int).
    :raises ValueError: on an empty grid, a mass scale <= 0, a probability outside [0, 1],
        ``n_episodes``/``noise_n_episodes`` < 1, or duplicate model names.
    :raises TypeError: if a model has no ``predict`` method, or (from the wrapper) the env is not MuJoCo.
    """
    named_models = _resolve_models(models)
    if not isinstance(env_id, str) or not env_id:
        raise TypeError(f"env_id must be a non-empty Gymnasium env id string, got {env_id!r}")
    masses = _as_float_tuple(mass_scales, "mass_scales")
    bad_masses = [m for m in masses if not (math.isfinite(m) and m > 0.0)]
    if bad_masses:
        raise ValueError(f"mass_scales must be finite and > 0, got {bad_masses}")
    probs = _as_float_tuple(noise_probs, "noise_probs")
    bad_probs = [p for p in probs if not 0.0 <= p <= 1.0]
    if bad_probs:
        raise ValueError(f"noise_probs must lie in [0, 1], got {bad_probs}")
    n_episodes = _check_positive_int(n_episodes, "n_episodes")
    noise_n_episodes = _check_positive_int(noise_n_episodes, "noise_n_episodes")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if env_kwargs is not None and not isinstance(env_kwargs, Mapping):
        raise TypeError(f"env_kwargs must be a mapping or None, got {type(env_kwargs).__name__}")
    if isinstance(body_names, str):
        body_names = [body_names]
    normalizers = _resolve_vec_normalize(vec_normalize, list(named_models))
    env_kwargs = dict(env_kwargs or {})

    cells = [(m, p, n_episodes if p == 0.0 else noise_n_episodes) for m in masses for p in probs]
    pbar = None
    if progress_bar:
        from tqdm.auto import tqdm

        pbar = tqdm(total=len(named_models) * sum(n for _, _, n in cells), desc="robustness", unit="episode")

    rows: list[tuple[str, float, float, int, float, int]] = []
    try:
        for mass_scale, noise_prob, cell_episodes in cells:
            env = _make_env(env_id, env_kwargs, mass_scale, noise_prob, body_names)
            try:
                for name, model in named_models.items():
                    for episode in range(cell_episodes):
                        episode_return, length = _run_episode(
                            model, env, int(seed) + episode, deterministic, normalizers[name]
                        )
                        rows.append((name, mass_scale, noise_prob, episode, episode_return, length))
                        if pbar is not None:
                            pbar.update(1)
            finally:
                env.close()
    finally:
        if pbar is not None:
            pbar.close()

    df = pd.DataFrame(rows, columns=list(EPISODE_COLUMNS))
    return df.astype({"mass_scale": float, "noise_prob": float, "episode": int, "return": float, "length": int})


# ---------------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------------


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
    sweep = df[np.isclose(df["noise_prob"].to_numpy(dtype=float), noise_prob)]
    if len(sweep) == 0:
        raise ValueError(
            f"df has no episodes with noise_prob == {noise_prob}, got noise_prob values {sorted(df['noise_prob'].unique())}"
        )
    return sweep


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """
    Per-cell statistics of the episode returns.

    :param df: Per-episode table from :func:`evaluate_robustness`.
    :return: One row per ``(model, mass_scale, noise_prob)``, sorted by model (in the order given),
        mass and noise, with the columns ``model``, ``mass_scale``, ``noise_prob``, ``mean`` (mean return),
        ``std`` (population standard deviation of the return, ``ddof=0`` like SB3's ``evaluate_policy``),
        ``min`` (worst episode return) and ``n`` (number of episodes).
    """
    _check_episode_frame(df)
    order = _model_order(df)
    stats = (
        df.groupby(_GROUP_KEYS, sort=False)["return"]
        .agg(mean="mean", std=lambda x: float(np.std(x.to_numpy(dtype=float))), min="min", n="size")
        .reset_index()
    )
    stats["rank"] = stats["model"].map({name: i for i, name in enumerate(order)})
    stats = stats.sort_values(["rank", "mass_scale", "noise_prob"], kind="stable").drop(columns="rank")
    return stats.reset_index(drop=True).astype({"mean": float, "std": float, "min": float, "n": int})


def robustness_summary(df: pd.DataFrame, noise_prob: float = 0.0) -> pd.DataFrame:
    """
    One-line-per-model summary of the mass sweep (the episodes with ``noise_prob == 0`` by default).

    With ``R(m)`` the mean return at relative mass ``m`` over the swept masses ``m_min .. m_max``:

    - ``nominal_return`` = ``R(1.0)`` (NaN if 1.0 was not evaluated);
    - ``worst_case_return`` = ``min_m R(m)`` and ``worst_case_mass_scale`` its argmin;
    - ``normalized_auc`` = ``trapz(R, m) / (m_max - m_min)``, the average return over the mass range
      (the trapezoid rule on the evaluated masses; equal to ``R`` if a single mass was evaluated).

    :param df: Per-episode table from :func:`evaluate_robustness`.
    :param noise_prob: Which noise level's mass sweep to summarise.
    :return: Columns ``model``, ``nominal_return``, ``worst_case_return``, ``worst_case_mass_scale``,
        ``normalized_auc``, ``mass_min``, ``mass_max``, ``n_masses``.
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
    Render a table (from :func:`summarize`, :func:`robustness_summary` or :func:`evaluate_robustness`)
    as aligned text for the terminal.

    :param summary_df: The table to render.
    :param precision: Digits after the decimal point for float columns.
    :return: The table as a string, without the index.
    """
    if not isinstance(summary_df, pd.DataFrame):
        raise TypeError(f"summary_df must be a pandas DataFrame, got {type(summary_df).__name__}")
    if isinstance(precision, bool) or not isinstance(precision, numbers.Integral) or precision < 0:
        raise ValueError(f"precision must be a non-negative integer, got {precision!r}")
    return summary_df.to_string(index=False, float_format=lambda value: f"{value:.{precision}f}")


# ---------------------------------------------------------------------------------------------
# Plots (matplotlib Figure objects rendered by the Agg canvas: no pyplot state, no display needed)
# ---------------------------------------------------------------------------------------------


def _prepare_path(path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def plot_mass_sweep(df: pd.DataFrame, path: str | Path, title: str | None = None, noise_prob: float = 0.0) -> Path:
    """
    Plot the mean episode return against the relative mass, one curve per model, with a shaded
    mean +/- std band and a dashed vertical line at the nominal mass 1.0; save it as an image.

    :param df: Per-episode table from :func:`evaluate_robustness`.
    :param path: Output file (PNG, or any format matplotlib infers from the suffix); parents are created.
    :param title: Figure title; defaults to one naming the noise level.
    :param noise_prob: Which noise level's mass sweep to plot (the noise-free sweep by default).
    :return: The path of the written image.
    """
    _check_episode_frame(df)
    stats = summarize(_noise_slice(df, noise_prob))
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for name in _model_order(stats):
        curve = stats[stats["model"] == name].sort_values("mass_scale")
        masses = curve["mass_scale"].to_numpy(dtype=float)
        mean = curve["mean"].to_numpy(dtype=float)
        std = curve["std"].to_numpy(dtype=float)
        (line,) = ax.plot(masses, mean, marker="o", markersize=3, label=name)
        ax.fill_between(masses, mean - std, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.axvline(1.0, color="grey", linestyle="--", linewidth=1, label="nominal mass")
    ax.set_xlabel("Relative mass ($\\times$ nominal body_mass)")
    ax.set_ylabel("Episode return (mean ± std)")
    ax.set_title(title if title is not None else f"Return vs relative mass (action noise p = {noise_prob:g})")
    ax.grid(True, alpha=0.3)
    ax.legend()
    path = _prepare_path(path)
    fig.savefig(path, dpi=120)
    return path


def _format_cell(value: float) -> str:
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.1f}"


def plot_noise_heatmap(df: pd.DataFrame, path: str | Path, model: str | None = None, annotate: bool | None = None) -> Path:
    """
    Heatmap of the mean episode return over relative mass (x axis) x action-noise probability (y axis).
    With several models, one panel per model, stacked vertically, sharing the axes and the colour scale.

    :param df: Per-episode table from :func:`evaluate_robustness`.
    :param path: Output file (PNG by default); parents are created.
    :param model: Plot only this model; ``None`` plots all models.
    :param annotate: Write the mean return in each cell; ``None`` annotates when the grid has at most
        25 masses and 15 noise levels.
    :return: The path of the written image.
    """
    _check_episode_frame(df)
    if model is not None:
        if model not in set(df["model"]):
            raise ValueError(f"model must be one of {_model_order(df)}, got {model!r}")
        df = df[df["model"] == model]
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

    width = min(max(4.0, 0.55 * len(masses) + 2.0), 20.0)
    height = max(1.8, 0.35 * len(probs) + 1.0)
    fig = Figure(figsize=(width, height * len(names)), layout="constrained")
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
    axes[-1].set_xlabel("Relative mass ($\\times$ nominal body_mass)")
    fig.colorbar(image, ax=list(axes), label="Mean episode return")
    path = _prepare_path(path)
    fig.savefig(path, dpi=120)
    return path


# ---------------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------------


def write_report(df: pd.DataFrame, out_dir: str | Path, prefix: str = "robustness") -> dict[str, Path]:
    """
    Write the evaluation results to ``out_dir`` (created if needed):

    - ``{prefix}_episodes.csv``: the per-episode table (key ``"episodes"``);
    - ``{prefix}_summary.csv``: :func:`summarize` (key ``"summary"``);
    - ``{prefix}_robustness.csv``: :func:`robustness_summary` of the noise-free sweep (key ``"robustness"``)
      and ``{prefix}_mass_sweep.png``: :func:`plot_mass_sweep` (key ``"mass_sweep"``),
      both only if there are noise-free episodes;
    - ``{prefix}_noise_heatmap.png``: :func:`plot_noise_heatmap` of all models (key ``"noise_heatmap"``),
      only if more than one noise probability was evaluated.

    :param df: Per-episode table from :func:`evaluate_robustness`.
    :param out_dir: Output folder.
    :param prefix: File-name prefix.
    :return: Mapping from the keys above to the written paths.
    """
    _check_episode_frame(df)
    if not isinstance(prefix, str) or not prefix or Path(prefix).name != prefix:
        raise ValueError(f"prefix must be a non-empty file-name prefix without directories, got {prefix!r}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}

    paths["episodes"] = out_dir / f"{prefix}_episodes.csv"
    df.to_csv(paths["episodes"], index=False)
    paths["summary"] = out_dir / f"{prefix}_summary.csv"
    summarize(df).to_csv(paths["summary"], index=False)
    if np.isclose(df["noise_prob"].to_numpy(dtype=float), 0.0).any():
        paths["robustness"] = out_dir / f"{prefix}_robustness.csv"
        robustness_summary(df).to_csv(paths["robustness"], index=False)
        paths["mass_sweep"] = plot_mass_sweep(df, out_dir / f"{prefix}_mass_sweep.png")
    if df["noise_prob"].nunique() > 1:
        paths["noise_heatmap"] = plot_noise_heatmap(df, out_dir / f"{prefix}_noise_heatmap.png")
    return paths
