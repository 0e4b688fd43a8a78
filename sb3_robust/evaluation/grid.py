"""
Grid evaluation of trained agents under model misspecification (Tessler et al. 2019 protocol).

Paper: https://arxiv.org/abs/1901.09184 (Tessler, Efroni, Mannor, "Action Robust Reinforcement Learning
and Applications in Continuous Control", ICML 2019), evaluation protocol of its ``test.py``:

- a 1-D *mass sweep*: every ``model.body_mass`` entry of a MuJoCo env is multiplied by a relative mass
  ``m`` (0.5, 0.55, ..., 1.0, 1.1, ..., 2.0), 100 episodes per ``m`` with the noise-free actor;
- a 2-D *mass x action-noise grid*: additionally, with probability ``p`` the played action is replaced
  by a uniform sample from the action space (10 episodes per cell).

This module builds the envs of the grid, checks the inputs (through :mod:`sb3_robust.common.checks`) and plays
the episodes; :func:`evaluate_robustness` works with any object that has Stable-Baselines3's ``predict`` method
(our algorithms, stock TD3/SAC/DDPG/PPO, a bare policy, RecurrentPPO) and returns a long-format table of
per-episode returns. The statistics are in :mod:`sb3_robust.evaluation.statistics`, the figures in
:mod:`sb3_robust.evaluation.plots`, the files in :mod:`sb3_robust.evaluation.report`.

Two guards keep a broken run from looking like a robust one:

- a non-finite action (NaN, inf) from a model, or a non-finite observation or reward from the env, raises a
  ``ValueError``: MuJoCo resets an unstable simulation, so a policy that outputs NaN would otherwise score a
  perfect return;
- after every reset the env must run at the requested mass factor (``info["mass_scale"]``, the factor the
  simulation uses): an env id that already shifts or randomises masses would make the sweep measure nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import pandas as pd
from stable_baselines3.common.vec_env import VecNormalize

from sb3_robust.common.checks import (
    check_bool,
    check_float_sequence,
    check_int,
    check_mapping,
    check_str,
    check_str_sequence,
)
from sb3_robust.wrappers import ActionPerturbationWrapper, MassShiftWrapper

#: Relative masses of the protocol: 0.05 steps from 0.5 to 1.0, then 0.1 steps up to 2.0 (21 values).
DEFAULT_MASS_SCALES: tuple[float, ...] = tuple(round(0.5 + 0.05 * i, 2) for i in range(11)) + tuple(
    round(1.1 + 0.1 * i, 1) for i in range(10)
)
#: Probabilities of replacing the action by a uniform random action, for the mass x noise grid.
DEFAULT_NOISE_PROBS: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)

#: Columns of the per-episode table returned by :func:`evaluate_robustness`.
EPISODE_COLUMNS: tuple[str, ...] = ("model", "mass_scale", "noise_prob", "episode", "return", "length")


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


def _check_body_names(body_names: Any) -> tuple[str, ...] | None:
    """``None`` (all bodies), or at least one body name (a single string is a list of one)."""
    if body_names is None:
        return None
    return check_str_sequence("body_names", body_names, allow_single=True)


def check_mass_env(env_id: str, env_kwargs: Mapping[str, Any] | None = None, body_names: Sequence[str] | None = None) -> None:
    """
    Check, before any episode runs, that a mass sweep can run on ``env_id``: the env is built once with
    ``gym.make(env_id, **env_kwargs)``, wrapped with :class:`~sb3_robust.wrappers.MassShiftWrapper` (nominal
    masses), reset three times (checking that the masses stay those of the freshly built env), and closed.

    :func:`evaluate_robustness` calls it first; call it yourself to fail fast before loading models.

    :param env_id: Gymnasium id of a MuJoCo env (e.g. ``"Hopper-v5"``).
    :param env_kwargs: Keyword arguments of ``gym.make``.
    :param body_names: Names of the bodies whose mass is scaled; ``None`` scales all bodies.
    :return: None; the check raises on failure.
    :raises TypeError: if ``env_id`` is not a string or not a MuJoCo env (e.g. ``"Pendulum-v1"``), or
        ``env_kwargs``/``body_names`` have the wrong type
    :raises ValueError: if a body name is unknown, ``body_names`` is empty, or the env does not run at the nominal
        mass under the wrapper (the registered env already shifts or randomises masses)
    """
    env_id = check_str("env_id", env_id)
    env_kwargs = check_mapping("env_kwargs", env_kwargs)
    body_names = _check_body_names(body_names)
    env = gym.make(env_id, **env_kwargs)
    try:
        try:
            env = MassShiftWrapper(env, scale=1.0, body_names=body_names)
        except TypeError as error:
            raise TypeError(f"env_id {env_id!r} is not a MuJoCo environment, a mass sweep needs one: {error}") from None
        except ValueError as error:
            raise ValueError(f"{error} (env_id={env_id!r})") from None
        built = np.array(env.unwrapped.model.body_mass, copy=True)  # the masses of the freshly built env
        for seed in range(3):
            _, info = env.reset(seed=seed)
            _check_mass_factor(info, 1.0, env_id)
            # an env (or a wrapper not of ours) that draws its own masses on reset
            if not np.array_equal(env.unwrapped.model.body_mass, built):
                raise ValueError(
                    f"env_id {env_id!r} changes model.body_mass on reset (it randomises masses itself), so a mass "
                    "sweep on it would measure nothing (evaluate its unrandomised version)"
                )
    finally:
        env.close()  # the wrapper's close restores the nominal masses, then closes the env


def _check_mass_factor(info: Mapping[str, Any], mass_scale: float, env_id: str) -> None:
    """The simulation must run at the requested factor, or the sweep measures nothing."""
    effective = info.get("mass_scale")
    if effective is None or not np.allclose(effective, mass_scale):
        raise ValueError(
            f"env_id {env_id!r} does not run at the requested mass factor: asked for mass_scale={mass_scale:g}, "
            f"the simulation uses {effective!r}; the registered env already shifts or randomises masses, "
            "so a mass sweep on it would measure nothing (evaluate its unshifted version)"
        )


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


def _is_finite(value: Any) -> bool:
    """True unless a numeric entry of ``value`` (an array, a number, or a dict/tuple of them) is NaN or infinite."""
    if isinstance(value, Mapping):
        return all(_is_finite(item) for item in value.values())
    if isinstance(value, tuple):
        return all(_is_finite(item) for item in value)
    array = np.asarray(value)
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.complexfloating)):
        return True  # integers, booleans: always finite
    return bool(np.isfinite(array).all())


def _run_episode(
    name: str,
    model: Predictor,
    env: gym.Env,
    env_id: str,
    mass_scale: float,
    noise_prob: float,
    episode: int,
    seed: int,
    deterministic: bool,
    obs_normalizer: VecNormalize | None,
) -> tuple[float, int]:
    """Play one episode from ``env.reset(seed=seed)``; return its undiscounted return and its length."""
    where = f"at mass_scale={mass_scale:g}, noise_prob={noise_prob:g}, episode {episode} (seed {seed})"
    obs, info = env.reset(seed=seed)
    _check_mass_factor(info, mass_scale, env_id)
    state = None
    episode_return, length = 0.0, 0
    done = False
    while not done:
        if not _is_finite(obs):
            raise ValueError(f"env {env_id!r} returned a non-finite observation {obs!r} {where}, step {length}")
        model_obs = obs_normalizer.normalize_obs(obs) if obs_normalizer is not None else obs
        # ``state``/``episode_start`` only matter for recurrent policies (sb3_contrib RecurrentPPO)
        action, state = model.predict(
            model_obs, state=state, episode_start=np.array([length == 0]), deterministic=deterministic
        )
        if not _is_finite(action):
            # MuJoCo resets an unstable simulation: without this check a NaN policy can score a full return
            raise ValueError(f"model {name!r} returned a non-finite action {action!r} {where}, step {length}")
        obs, reward, terminated, truncated, _ = env.step(action)
        reward = float(reward)
        if not math.isfinite(reward):
            raise ValueError(f"env {env_id!r} returned a non-finite reward {reward!r} {where}, step {length} (model {name!r})")
        episode_return += reward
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

    Before any episode runs, the arguments are checked and :func:`check_mass_env` builds the env once (so a
    non-MuJoCo env or an unknown body fails at once). During the episodes, a non-finite action, observation or
    reward raises, and so does an env that, after a reset, does not run at the requested mass factor.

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
    :param env_id: Gymnasium id of a MuJoCo env (e.g. ``"Hopper-v5"``); a non-MuJoCo env (``"Pendulum-v1"``)
        is rejected with a ``TypeError`` before any episode runs.
    :param mass_scales: Relative masses (factor on the nominal ``body_mass``), all finite and > 0, no duplicates:
        a sequence or numpy array of numbers, or a single number. Strings and booleans are rejected.
    :param noise_probs: Probabilities in [0, 1] of replacing the action by a uniform random action (same rules
        as ``mass_scales``). The default ``(0.0,)`` runs the mass sweep only; use :data:`DEFAULT_NOISE_PROBS`
        for the full grid.
    :param n_episodes: Episodes per mass for the noise-free cells (the mass sweep), >= 1.
    :param noise_n_episodes: Episodes per cell for the cells with ``noise_prob > 0``, >= 1.
    :param body_names: Names of the bodies whose mass is scaled (at least one; a single string is a list of one);
        ``None`` scales all bodies (the protocol).
    :param env_kwargs: Keyword arguments of ``gym.make`` (e.g. ``{"max_episode_steps": 500}``).
    :param seed: Seed of episode 0, in ``[0, 2**32)``; episode ``i`` is reset with ``seed + i``.
    :param deterministic: Use the noise-free (deterministic) actor. Keep ``True`` for the protocol.
    :param vec_normalize: For models trained with ``VecNormalize`` observation normalisation: the
        ``VecNormalize`` (its ``normalize_obs`` is applied before ``predict``; statistics are not updated),
        used for all models, or a mapping ``{model name: VecNormalize}`` (models not in it get raw
        observations). Returns are always the raw env rewards.
    :param progress_bar: Display a tqdm progress bar over episodes.
    :return: Long-format table, one row per episode, with the columns
        ``model`` (str), ``mass_scale`` (float), ``noise_prob`` (float), ``episode`` (int),
        ``return`` (float, undiscounted) and ``length`` (int).
    :raises TypeError: for an argument of the wrong kind (a string or booleans as a grid, a float
        ``n_episodes``, ...), a model without ``predict``, or an env that is not MuJoCo.
    :raises ValueError: for an empty grid or one with duplicates, a mass scale <= 0, a probability outside [0, 1],
        ``n_episodes``/``noise_n_episodes`` < 1, duplicate model names, an unknown or empty ``body_names``, an env
        that does not run at the requested mass, or a non-finite action (the message names the model),
        observation or reward.
    """
    named_models = _resolve_models(models)
    env_id = check_str("env_id", env_id)
    masses = check_float_sequence("mass_scales", mass_scales, low=0.0, low_open=True, allow_scalar=True, unique=True)
    probs = check_float_sequence("noise_probs", noise_probs, low=0.0, high=1.0, allow_scalar=True, unique=True)
    n_episodes = check_int("n_episodes", n_episodes, low=1)
    noise_n_episodes = check_int("noise_n_episodes", noise_n_episodes, low=1)
    body_names = _check_body_names(body_names)
    env_kwargs = check_mapping("env_kwargs", env_kwargs)
    seed = check_int("seed", seed, low=0, high=2**32 - 1)
    deterministic = check_bool("deterministic", deterministic)
    progress_bar = check_bool("progress_bar", progress_bar)
    normalizers = _resolve_vec_normalize(vec_normalize, list(named_models))
    check_mass_env(env_id, env_kwargs, body_names)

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
                            name,
                            model,
                            env,
                            env_id,
                            mass_scale,
                            noise_prob,
                            episode,
                            seed + episode,
                            deterministic,
                            normalizers[name],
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
