"""
Robustness evaluation of trained agents: parameter grids, action perturbations, observation attacks and a worst-case
search, for any Stable-Baselines3 model (ours or stock) on any Gymnasium env whose parameters our wrappers reach.

Protocols behind it:

- Tessler, Efroni & Mannor, "Action Robust Reinforcement Learning and Applications in Continuous Control" (ICML
  2019, https://arxiv.org/abs/1901.09184): a sweep of relative body masses and a mass x action-noise grid (a
  uniform random action replaces the agent's with probability p: the PR-MDP; or is mixed in with weight p: NR);
- Rajeswaran et al., "EPOpt" (ICLR 2017) and Pinto et al., "RARL" (ICML 2017): returns over a box of physical
  parameters (mass, friction, ...), whose worst case matters more than the nominal return;
- Zhang et al., "Robust Deep Reinforcement Learning against Adversarial Perturbations on State Observations"
  (SA-MDP, NeurIPS 2020): observation attacks under an L-inf budget ε (random, critic-based FGSM/PGD, MAD), reported
  under the strongest attack, as medians over several trained runs.

:func:`evaluate_robustness` returns the long-format per-episode table (its columns: ``model``, ``member``, one column
per parameter axis, ``noise_mode``, ``noise_prob``, ``attack``, ``eps``, ``source``, ``trial``, ``episode``, ``seed``,
``return``, ``episode_length``, ``success``); the statistics are in :mod:`sb3_robust.evaluation.statistics`, the figures in
:mod:`sb3_robust.evaluation.plots`, the files in :mod:`sb3_robust.evaluation.report`.
"""

from __future__ import annotations

import itertools
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
from stable_baselines3.common.vec_env import VecNormalize

from sb3_robust.common.checks import (
    check_bool,
    check_choice,
    check_float,
    check_float_sequence,
    check_int,
    check_mapping,
    check_str,
    check_str_sequence,
)
from sb3_robust.evaluation.episodes import (
    LEADING_COLUMNS,
    NOISE_MODES,
    TRAILING_COLUMNS,
    Axis,
    Cell,
    Contender,
    EnvPlan,
    EpisodeSettings,
    Predictor,
    Row,
    make_plan,
    parse_axis,
    run_cell,
)

#: Relative masses of the Tessler et al. protocol: 0.05 steps from 0.5 to 1.0, then 0.1 steps up to 2.0 (21 values).
DEFAULT_MASS_SCALES: tuple[float, ...] = tuple(round(0.5 + 0.05 * i, 2) for i in range(11)) + tuple(
    round(1.1 + 0.1 * i, 1) for i in range(10)
)
#: Probabilities of replacing the action by a uniform random action, for the mass x noise grid.
DEFAULT_NOISE_PROBS: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
#: Observation attacks (``"random"`` is a synonym of ``"uniform"``).
OBS_ATTACKS: tuple[str, ...] = ("uniform", "gaussian", "fgsm", "pgd", "mad")
#: Scales of the attack budget: the env's observation units, or VecNormalize's standard deviations.
ATTACK_SCALES: tuple[str, ...] = ("raw", "normalized")
#: Samplers of the worst-case search (``"auto"``: CMA-ES with two or more searched axes, TPE with one).
SEARCH_SAMPLERS: tuple[str, ...] = ("auto", "cmaes", "tpe", "random")
#: The range of a parameter factor: three orders of magnitude either way of the nominal value. Beyond it a physical
#: parameter is no longer a perturbation of the env, and a simulation fed e.g. a mass x 1e300 turns non-finite (or
#: is silently reset by MuJoCo) instead of measuring robustness.
FACTOR_RANGE: tuple[float, float] = (1e-3, 1e3)
#: The range of an attack budget ε (per dimension, in observation units or VecNormalize standard deviations): below
#: 1e-6 a float32 observation of magnitude 10 does not move at all (its spacing is ~1e-6), so the attack would
#: silently be none; above 1e3 the "perturbation" dwarfs every observation and, through the network, drives the
#: float32 activations towards overflow.
EPS_RANGE: tuple[float, float] = (1e-6, 1e3)


def episode_columns(axes: Sequence[str]) -> list[str]:
    """
    The columns of the per-episode table for these parameter axes.

    :param axes: the axis names, in order
    :return: ``["model", "member", *axes, "noise_mode", ..., "return", "episode_length", "success"]``
    """
    return [*LEADING_COLUMNS, *axes, *TRAILING_COLUMNS]


def parse_grid(text: Any) -> tuple[float, ...]:
    """
    Parse the values of a parameter axis as written on the command line.

    - ``"LOW:HIGH:N"``: ``N`` evenly spaced values from ``LOW`` to ``HIGH``, both included (``np.linspace``: the
      upper bound is always evaluated, unlike an ``arange`` mesh);
    - ``"A,B,C"``: these values;
    - ``"A"``: one value.

    :param text: the values
    :return: the factors, in the order given
    :raises TypeError: if ``text`` is not a string
    :raises ValueError: for a malformed text, ``N`` < 1, ``N`` = 1 with ``LOW`` != ``HIGH``, a value outside
        :data:`FACTOR_RANGE` (``[0.001, 1000]``), or duplicates
    """
    text = check_str("a parameter grid", text).strip()
    form = f"a parameter grid must be LOW:HIGH:N, A,B,C or one number, got {text!r}"

    def number(item: str, kind: type = float) -> Any:
        try:
            return kind(item)
        except ValueError:
            raise ValueError(form) from None

    values: Sequence[float]
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(form)
        low, high, count = number(parts[0]), number(parts[1]), number(parts[2], int)
        if not (np.isfinite(low) and np.isfinite(high)):
            raise ValueError(f"a parameter grid LOW:HIGH:N needs finite LOW and HIGH, got {text!r}")
        if count < 1:
            raise ValueError(f"a parameter grid LOW:HIGH:N needs N >= 1, got {text!r}")
        if count == 1 and low != high:
            raise ValueError(f"a parameter grid LOW:HIGH:1 must have LOW == HIGH (one value), got {text!r}")
        values = np.linspace(low, high, count).tolist() if count > 1 else [low]
    else:
        values = [number(item) for item in text.split(",")]
    return check_float_sequence(f"parameter grid {text!r}", values, *FACTOR_RANGE, unique=True)


def _check_params(params: Any) -> dict[Axis, tuple[float, ...]]:
    """Axes and their factors; names parsed, values in :data:`FACTOR_RANGE` without duplicates."""
    params = check_mapping("params", params)
    result: dict[Axis, tuple[float, ...]] = {}
    for name, values in params.items():
        axis = parse_axis(name)
        if axis.name in (*LEADING_COLUMNS, *TRAILING_COLUMNS):
            raise ValueError(f"params: the axis {axis.name!r} is a column of the per-episode table; give it another name")
        if any(other.name == axis.name for other in result):
            raise ValueError(f"params names the axis {axis.name!r} twice")
        result[axis] = check_float_sequence(f"params[{name!r}]", values, *FACTOR_RANGE, allow_scalar=True, unique=True)
    return result


def _resolve_models(models: Any) -> dict[str, list[Predictor]]:
    """``{name: [member, ...]}`` from a model, a sequence of models, or a mapping name -> model or list of models."""
    if isinstance(models, Mapping):
        items = [(str(name), list(value) if isinstance(value, (list, tuple)) else [value]) for name, value in models.items()]
    elif isinstance(models, (list, tuple)):
        items = [(type(model).__name__, [model]) for model in models]
    else:
        items = [(type(models).__name__, [models])]
    if len(items) == 0:
        raise ValueError(f"models must contain at least one model, got {models!r}")
    names = [name for name, _ in items]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise ValueError(
            f"model names must be unique, got duplicates {duplicates} in {names}; "
            "pass a mapping {name: model} (or {name: [run, run, ...]} for a group) to name the models"
        )
    for name, members in items:
        if not members:
            raise ValueError(f"models[{name!r}] is an empty group: give at least one model")
        for member, model in enumerate(members):
            if not callable(getattr(model, "predict", None)):
                where = f"models[{name!r}]" + (f"[{member}]" if len(members) > 1 else "")
                raise TypeError(f"{where} must have a Stable-Baselines3 `predict` method, got {type(model).__name__}")
    return dict(items)


def _resolve_vec_normalize(vec_normalize: Any, groups: Mapping[str, list[Predictor]]) -> dict[str, list[VecNormalize | None]]:
    """Every member's VecNormalize (or None): one for all, or a mapping name -> VecNormalize or list (one per member)."""
    if vec_normalize is None or isinstance(vec_normalize, VecNormalize):
        return {name: [vec_normalize] * len(members) for name, members in groups.items()}
    if not isinstance(vec_normalize, Mapping):
        raise TypeError(
            "vec_normalize must be None, a VecNormalize or a mapping model name -> VecNormalize (or a list of them, "
            f"one per member), got {type(vec_normalize).__name__}"
        )
    unknown = sorted(str(key) for key in vec_normalize if str(key) not in groups)
    if unknown:
        raise ValueError(f"vec_normalize has keys that are not model names {list(groups)}, got {unknown}")
    resolved: dict[str, list[VecNormalize | None]] = {name: [None] * len(members) for name, members in groups.items()}
    for key, value in vec_normalize.items():
        values = list(value) if isinstance(value, (list, tuple)) else [value] * len(groups[str(key)])
        if len(values) != len(groups[str(key)]):
            raise ValueError(
                f"vec_normalize[{key!r}] must have one entry per member ({len(groups[str(key)])}), got {len(values)}"
            )
        for item in values:
            if item is not None and not isinstance(item, VecNormalize):
                raise TypeError(f"vec_normalize[{key!r}] must be a VecNormalize or None, got {type(item).__name__}")
        resolved[str(key)] = values
    return resolved


def _check_attacks(obs_attacks: Any, eps: Any) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """The attack kinds (``"random"`` read as ``"uniform"``) and budgets; each needs the other."""

    def empty(value: Any) -> bool:
        return value is None or (isinstance(value, (list, tuple)) and len(value) == 0)

    kinds = () if empty(obs_attacks) else check_str_sequence("obs_attacks", obs_attacks, allow_single=True)
    kinds = tuple(dict.fromkeys("uniform" if kind == "random" else kind for kind in kinds))
    for kind in kinds:
        check_choice("obs_attacks", kind, (*OBS_ATTACKS, "random"))
    budgets = () if empty(eps) else check_float_sequence("eps", eps, *EPS_RANGE, allow_scalar=True, unique=True)
    if kinds and not budgets:
        raise ValueError(f"obs_attacks {list(kinds)} need at least one budget: give eps (e.g. eps=[0.01, 0.05, 0.1])")
    if budgets and not kinds:
        raise ValueError(f"eps {list(budgets)} is given without obs_attacks (e.g. obs_attacks=['uniform', 'pgd'])")
    return kinds, budgets


def evaluate_robustness(
    models: Predictor | Mapping[str, Predictor | Sequence[Predictor]] | Sequence[Predictor],
    env_id: str,
    params: Mapping[str, float | Sequence[float]] | None = None,
    noise_probs: float | Sequence[float] = (0.0,),
    noise_mode: str = "pr",
    obs_attacks: str | Sequence[str] = (),
    eps: float | Sequence[float] = (),
    n_episodes: int = 100,
    noise_n_episodes: int = 10,
    attack_n_episodes: int = 10,
    attack_scale: str = "raw",
    attack_steps: int = 10,
    worst_case_search: bool = False,
    search_trials: int = 30,
    search_episodes: int = 5,
    search_sampler: str = "auto",
    env_kwargs: Mapping[str, Any] | None = None,
    seed: int = 0,
    deterministic: bool = True,
    discount: float = 1.0,
    vec_normalize: VecNormalize | Mapping[str, VecNormalize | Sequence[VecNormalize | None] | None] | None = None,
    n_jobs: int = 1,
    batch_size: int = 1,
    progress_bar: bool = False,
) -> pd.DataFrame:
    """
    Evaluate trained agents over a grid of physical parameters x action perturbations, under observation attacks,
    and (optionally) search the parameter box for the worst case.

    The cells:

    - **grid** (``source="grid"``): the Cartesian product of the parameter axes (``params``: a factor on the nominal
      value per axis) x ``noise_probs``; ``n_episodes`` episodes per cell without action noise, ``noise_n_episodes``
      with. The env of a cell is ``gym.make(env_id, **env_kwargs)`` with one
      :class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` per axis and, when ``p > 0``, an
      :class:`~sb3_robust.wrappers.ActionPerturbationWrapper` (``noise_mode="pr"``: with probability p a uniform
      random action replaces the agent's; ``"nr"``: the played action is (1 − p)·a + p·u).
    - **attack** (``source="attack"``): at the nominal parameters (every factor 1.0), each observation attack of
      ``obs_attacks`` at each budget of ``eps``, ``attack_n_episodes`` episodes per cell
      (:class:`~sb3_robust.evaluation.attacks.ObservationAttack`: ``"uniform"``/``"random"``, ``"gaussian"``,
      ``"fgsm"``, ``"pgd"``, ``"mad"``), and one unattacked reference cell (``attack="none"``, ``eps=0``) on the same
      ``attack_n_episodes`` episodes, hence the same seeds: every attack is compared with exactly its own episodes
      unattacked (:func:`~sb3_robust.evaluation.statistics.attack_summary`'s ``ε = 0``), never with the grid's
      ``n_episodes``. The budget is per dimension, in the env's observation units (``attack_scale="raw"``) or in
      units of the model's VecNormalize standard deviation (``"normalized"``).
    - **search** (``worst_case_search=True``): for every trained run, an optuna study minimises the mean return over
      the box spanned by the axes' grids (``[min, max]`` of each axis), ``search_trials`` trials of
      ``search_episodes`` episodes (rows ``source="search_trial"``, column ``trial``), starting from the run's worst
      grid point; the best point is then re-evaluated with ``n_episodes`` episodes (``source="search"``), so it
      compares with the grid's cells on the same episodes. Budget: ``search_trials * search_episodes + n_episodes``
      episodes per run.

    Every cell's episode ``i`` is reset with ``seed + i`` (and its attack noise seeded with it): every model, member
    and cell sees the same initial states, and a rerun (with any ``n_jobs``) reproduces the table exactly.

    Batches (``batch_size`` B > 1): a model plays up to B episodes of a cell in lockstep, each in its own env, with
    one ``predict`` per step on their stacked observations, which saves most of the per-step ``predict`` overhead
    (long MuJoCo episodes spend much of their time there; a cell builds its B - 1 extra envs once, a few ms each for
    MuJoCo, so episodes of a few steps gain nothing). It applies to unattacked cells and SB3 algorithms and
    policies with the stock ``predict`` (not to recurrent or maskable policies, fixed predictors such as
    :class:`~sb3_robust.envs.double_integrator.LQRPredictor`, or a ``wrap_env`` other than
    :class:`~sb3_robust.cvar_ac.CVaRActorCritic`'s): :func:`~sb3_robust.evaluation.episodes.plays_in_batches` says
    exactly when; the other cells and models play one episode at a time, with the same results as B = 1. Batch
    ``k`` of a cell holds its episodes ``kB .. kB + B - 1`` (worker processes share a cell's whole batches), and with
    ``deterministic=False`` torch is seeded once per batch, with its first episode's seed: the table is a
    deterministic function of ``seed`` and ``batch_size`` (whatever ``n_jobs``), but the sampled actions, hence the
    returns, are other draws of the same distribution than with ``batch_size=1``. Deterministic policies give the
    same actions up to the rounding of batched matrix products: returns equal to high precision in smooth envs,
    which may drift apart in chaotic ones.

    Before any episode runs, every argument is checked, the env is built once per axis (an unknown field is an error
    naming the fields the env has), and the attacks are checked against every model (a gradient attack needs a
    differentiable model). During the episodes, a non-finite action, observation or reward raises, and so does an env
    whose parameters, read back after a reset, are not the nominal values times the cell's factors.

    Example:

    .. code-block:: python

        from stable_baselines3 import TD3
        from sb3_robust.evaluation import evaluate_robustness, write_report

        runs = [TD3.load(f"td3_seed{seed}.zip") for seed in range(5)]
        df = evaluate_robustness(
            {"td3": runs}, "Hopper-v5",
            params={"body_mass": [0.5, 1.0, 1.5, 2.0], "geom_friction": [0.5, 1.0, 1.5]},
            obs_attacks=["uniform", "pgd"], eps=[0.01, 0.05], worst_case_search=True, n_jobs=2,
        )
        write_report(df, "report/")

    :param models: a model, a sequence of models (named by class), or a mapping ``{name: model}`` where a value may
        be a list of models: a group (e.g. one per training seed) whose statistics are taken across its members.
    :param env_id: the Gymnasium id.
    :param params: the parameter axes, ``{axis: factors}``: an axis is a field (``"body_mass"``, ``"geom_friction"``,
        ``"dof_damping"``, ``"actuator_gear"``, ``"opt.gravity"`` for MuJoCo; ``"masspole"``, ``"length"``, ``"m"``,
        ... for classic control) optionally restricted to rows (``"body_mass[torso,thigh]"``); the factors multiply the
        nominal value (each in :data:`FACTOR_RANGE`, ``[0.001, 1000]``, no duplicates; a single number is a grid of
        one). ``None``: the nominal env.
    :param noise_probs: action-perturbation levels p in [0, 1] (the default ``(0.0,)``: none).
    :param noise_mode: ``"pr"`` (replacement with probability p) or ``"nr"`` (mixing with weight p).
    :param obs_attacks: observation attacks, names from :data:`OBS_ATTACKS` (or ``"random"``).
    :param eps: the attack budgets ε, each in :data:`EPS_RANGE` (``[1e-6, 1000]``; required with ``obs_attacks``).
    :param n_episodes: episodes per grid cell without action noise (and of the search's re-evaluation), >= 1.
    :param noise_n_episodes: episodes per grid cell with action noise, >= 1.
    :param attack_n_episodes: episodes per attack cell (and of the unattacked reference cell), >= 1.
    :param attack_scale: ``"raw"`` or ``"normalized"`` (see above).
    :param attack_steps: gradient steps of PGD and MAD, in ``[1, 10000]``
        (:data:`~sb3_robust.evaluation.attacks.MAX_ATTACK_STEPS`).
    :param worst_case_search: run the adversarial search over the parameter box.
    :param search_trials: trials of the search per run, >= 1.
    :param search_episodes: episodes per trial, >= 1.
    :param search_sampler: ``"auto"`` (CMA-ES with two or more searched axes, TPE with one), ``"cmaes"``, ``"tpe"``
        or ``"random"``.
    :param env_kwargs: keyword arguments of ``gym.make``.
    :param seed: seed of episode 0, in ``[0, 2**32)``; episode ``i`` is reset with ``seed + i``.
    :param deterministic: use the models' deterministic action (keep ``True`` for the protocols).
    :param discount: γ in (0, 1] of the ``return`` column, ``sum_t γ^t r_t`` (default 1: the undiscounted return; a
        task whose optimum is a discounted cost, such as the double integrator's, is scored with its own γ).
    :param vec_normalize: for models trained with VecNormalize observation normalisation: one VecNormalize for all
        models, or a mapping ``{name: VecNormalize or [one per member]}``; ``normalize_obs`` is applied before
        ``predict`` (statistics are not updated). Returns are always the raw env rewards.
    :param n_jobs: worker processes playing the cells (1: in this process). Workers load a copy of each model (saved
        to a temporary folder, or pickled if it is not an SB3 algorithm) and use one torch thread each.
    :param batch_size: episodes of a model played in lockstep with one ``predict`` per step, >= 1 (1: one episode
        at a time; see "Batches" above for where it applies and how it changes the sampled actions).
    :param progress_bar: display a tqdm progress bar over episodes.
    :return: the per-episode table (columns above); ``df.attrs["sb3_robust"]`` holds the settings, for the report.
    :raises TypeError: for an argument of the wrong kind, a model without ``predict``
    :raises ValueError: for a bad value (the message names the parameter), an unknown field or row, an attack a model
        does not support, an env that does not run at the requested parameters, or a non-finite action (the message
        names the model), observation or reward.
    """
    groups = _resolve_models(models)
    env_id = check_str("env_id", env_id)
    axes = _check_params(params)
    probs = check_float_sequence("noise_probs", noise_probs, low=0.0, high=1.0, allow_scalar=True, unique=True)
    noise_mode = check_choice("noise_mode", noise_mode, tuple(NOISE_MODES))
    attacks, budgets = _check_attacks(obs_attacks, eps)
    counts = {
        name: check_int(name, value, low=1)
        for name, value in (
            ("n_episodes", n_episodes),
            ("noise_n_episodes", noise_n_episodes),
            ("attack_n_episodes", attack_n_episodes),
            ("search_trials", search_trials),
            ("search_episodes", search_episodes),
            ("n_jobs", n_jobs),
            ("batch_size", batch_size),
        )
    }
    from sb3_robust.evaluation.attacks import MAX_ATTACK_STEPS

    counts["attack_steps"] = check_int("attack_steps", attack_steps, low=1, high=MAX_ATTACK_STEPS)
    attack_scale = check_choice("attack_scale", attack_scale, ATTACK_SCALES)
    worst_case_search = check_bool("worst_case_search", worst_case_search)
    search_sampler = check_choice("search_sampler", search_sampler, SEARCH_SAMPLERS)
    env_kwargs = check_mapping("env_kwargs", env_kwargs)
    seed = check_int("seed", seed, low=0, high=2**32 - 1)
    deterministic = check_bool("deterministic", deterministic)
    discount = check_float("discount", discount, 0.0, 1.0, low_open=True)
    progress_bar = check_bool("progress_bar", progress_bar)
    normalizers = _resolve_vec_normalize(vec_normalize, groups)
    box = [(min(values), max(values)) for values in axes.values()]
    if worst_case_search and not any(low < high for low, high in box):
        raise ValueError(
            "worst_case_search needs a parameter box: give params with at least one axis of two or more values "
            f"(the box is [min, max] of each axis), got params={params!r}"
        )
    contenders = [
        Contender(name, member, model, normalizers[name][member])
        for name, members in groups.items()
        for member, model in enumerate(members)
    ]
    if attacks:
        from sb3_robust.evaluation.attacks import check_attack

        for contender in contenders:
            for kind in attacks:
                try:
                    check_attack(contender.model, kind)
                except (TypeError, ValueError) as error:
                    raise type(error)(f"obs_attacks: {kind!r} cannot attack model {contender.name!r}: {error}") from None
            if attack_scale == "normalized" and contender.normalizer is None:
                raise ValueError(
                    f"attack_scale='normalized' needs VecNormalize statistics, and model {contender.name!r} has none "
                    "(give vec_normalize, or use attack_scale='raw')"
                )
    n_searched = sum(low < high for low, high in box)
    if worst_case_search and search_sampler == "cmaes" and n_searched < 2:
        raise ValueError(
            f"search_sampler='cmaes' needs two or more searched axes (optuna's CMA-ES), got {n_searched}: use 'tpe' or 'auto'"
        )
    plan = make_plan(env_id, env_kwargs, list(axes))
    if noise_mode == "nr" and any(p > 0 for p in probs) and not isinstance(plan.action_space, gym.spaces.Box):
        raise ValueError(
            f"noise_mode='nr' mixes actions, which needs a Box action space; {env_id!r} has {plan.action_space} "
            "(use noise_mode='pr')"
        )

    nominal = tuple(1.0 for _ in axes)
    cells = [
        Cell(point, noise_mode, p, n_episodes=counts["n_episodes"] if p == 0.0 else counts["noise_n_episodes"])
        for point in itertools.product(*axes.values())
        for p in probs
    ]
    cells += [
        Cell(nominal, noise_mode, attack=kind, eps=budget, source="attack", n_episodes=counts["attack_n_episodes"])
        for kind in attacks
        for budget in budgets
    ]
    if attacks:
        # the attacks' reference: the same episodes (seeds seed .. seed + attack_n_episodes - 1) unattacked
        cells.append(Cell(nominal, noise_mode, source="attack", n_episodes=counts["attack_n_episodes"]))
    settings = EpisodeSettings(
        seed, deterministic, attack_scale, counts["attack_steps"], discount, batch_size=counts["batch_size"]
    )
    # with workers, each run's cell is shared out in chunks of whole batches (each episode's seeds are its own, and a
    # batch's torch seed its first episode's: the table does not depend on the split)
    tasks: list[tuple[Callable[..., list[Row]], tuple[Any, ...], int]] = [
        (_cell_task, (cell, index, chunk), len(chunk))
        for cell in cells
        for index in range(len(contenders))
        for chunk in _episode_chunks(cell.n_episodes, counts["n_jobs"], counts["batch_size"])
    ]
    columns = episode_columns([axis.name for axis in axes])
    search = dict(
        trials=counts["search_trials"],
        episodes=counts["search_episodes"],
        final=counts["n_episodes"],
        sampler=search_sampler,
        noise_mode=noise_mode,
    )
    n_search = (counts["search_trials"] * counts["search_episodes"] + counts["n_episodes"]) if worst_case_search else 0
    total = sum(count for *_, count in tasks) + n_search * len(contenders)
    with _progress(progress_bar, total) as update, _workers(plan, contenders, settings, counts["n_jobs"]) as run:
        rows = run(tasks, update)
        if worst_case_search:
            grid = pd.DataFrame(rows, columns=columns)
            search_tasks = [
                (_search_task, (index, box, _grid_worst(grid, contender, axes), search, seed), n_search)
                for index, contender in enumerate(contenders)
            ]
            rows += run(search_tasks, update)

    df = pd.DataFrame(rows, columns=columns)
    df = df.astype(
        {**{axis.name: float for axis in axes}, "noise_prob": float, "eps": float, "return": float, "success": float}
        | {key: int for key in ("member", "trial", "episode", "seed", "episode_length")}
    )
    df.attrs["sb3_robust"] = {
        "env_id": env_id,
        "env_kwargs": {key: repr(value) for key, value in env_kwargs.items()},
        "models": {name: len(members) for name, members in groups.items()},
        "params": {axis.name: list(values) for axis, values in axes.items()},
        "noise_probs": list(probs),
        "noise_mode": noise_mode,
        "obs_attacks": list(attacks),
        "eps": list(budgets),
        "attack_scale": attack_scale,
        "attack_steps": counts["attack_steps"],
        "n_episodes": counts["n_episodes"],
        "noise_n_episodes": counts["noise_n_episodes"],
        "attack_n_episodes": counts["attack_n_episodes"],
        "worst_case_search": worst_case_search,
        "search": search if worst_case_search else None,
        "seed": seed,
        "deterministic": deterministic,
        "discount": discount,
        "n_jobs": counts["n_jobs"],
        "batch_size": counts["batch_size"],
    }
    return df


def _episode_chunks(n_episodes: int, n_jobs: int, batch_size: int) -> list[list[int]]:
    """
    A cell's episodes shared out among ``n_jobs`` workers in contiguous chunks of whole batches (batch ``k``: episodes
    ``k * batch_size .. (k + 1) * batch_size - 1``), so that :func:`~sb3_robust.evaluation.episodes.run_cell` forms
    the same batches whatever the split; ``batch_size=1`` is the split of the cell's episodes into ``n_jobs`` chunks.
    """
    n_batches = -(-n_episodes // batch_size)
    return [
        list(range(int(part[0]) * batch_size, min((int(part[-1]) + 1) * batch_size, n_episodes)))
        for part in np.array_split(np.arange(n_batches), min(n_jobs, n_batches))
    ]


def _grid_worst(grid: pd.DataFrame, contender: Contender, axes: Mapping[Axis, Sequence[float]]) -> tuple[float, ...]:
    """The run's worst grid point (mean return over its episodes, no action noise), where its search starts."""
    names = [axis.name for axis in axes]
    rows = grid[(grid["model"] == contender.name) & (grid["member"] == contender.member) & (grid["source"] == "grid")]
    rows = rows[rows["noise_prob"] == 0.0]
    means = rows.groupby(names)["return"].mean()
    worst = means.idxmin()
    return tuple(float(value) for value in (worst if isinstance(worst, tuple) else (worst,)))


# ---------------------------------------------------------------------------------------------
# Tasks and workers: a task is a function of the evaluation context, so that it runs the same in this process and
# in a worker
# ---------------------------------------------------------------------------------------------

_CONTEXT: dict[str, Any] = {}


def _cell_task(cell: Cell, index: int, episodes: Sequence[int]) -> list[Row]:
    context = _CONTEXT
    return run_cell(context["plan"], [context["contenders"][index]], cell, context["settings"], episodes)


def _search_task(
    index: int, box: Sequence[tuple[float, float]], start: tuple[float, ...], search: Mapping[str, Any], seed: int
) -> list[Row]:
    from sb3_robust.evaluation.search import search_worst_case

    context = _CONTEXT
    return search_worst_case(
        context["plan"],
        context["contenders"][index],
        context["settings"],
        box,
        n_trials=search["trials"],
        n_episodes=search["episodes"],
        final_episodes=search["final"],
        sampler=search["sampler"],
        noise_mode=search["noise_mode"],
        seed=seed,
        initial_points=[start],
    )


def _init_worker(plan: EnvPlan, payload: bytes, settings: EpisodeSettings) -> None:
    """Load the models in a worker process (one torch thread: the workers share the machine's cores)."""
    import cloudpickle
    import torch as th

    th.set_num_threads(1)
    contenders = []
    for name, member, kind, data, normalizer in cloudpickle.loads(payload):
        if kind == "algorithm":
            cls, path = data
            model = cls.load(path, device="cpu")
        else:
            model = data
        contenders.append(Contender(name, member, model, normalizer))
    _CONTEXT.update(plan=plan, contenders=contenders, settings=settings)


def _payload(contenders: Sequence[Contender], folder: Path) -> bytes:
    """The models for the workers: SB3 algorithms saved to ``folder`` (loaded by class), anything else pickled."""
    import cloudpickle
    from stable_baselines3.common.base_class import BaseAlgorithm

    # (name, member, "algorithm", (class, path)) or (name, member, "object", model), then the normalizer
    items: list[tuple[str, int, str, Any, VecNormalize | None]] = []
    for index, contender in enumerate(contenders):
        model = contender.model
        if isinstance(model, BaseAlgorithm):
            path = folder / f"model_{index}.zip"
            model.save(path)
            items.append((contender.name, contender.member, "algorithm", (type(model), str(path)), contender.normalizer))
        else:
            items.append((contender.name, contender.member, "object", model, contender.normalizer))
    try:
        return cloudpickle.dumps(items)
    except Exception as error:
        raise TypeError(f"n_jobs > 1 needs models the worker processes can receive (picklable): {error}") from None


@contextmanager
def _workers(
    plan: EnvPlan, contenders: Sequence[Contender], settings: EpisodeSettings, n_jobs: int
) -> Iterator[Callable[[Sequence[tuple[Callable[..., list[Row]], tuple[Any, ...], int]], Callable[[int], None]], list[Row]]]:
    """
    A function that runs tasks and returns their rows in task order, in this process (``n_jobs == 1``) or over
    ``n_jobs`` spawned worker processes.
    """
    if n_jobs == 1:
        previous = dict(_CONTEXT)
        _CONTEXT.update(plan=plan, contenders=list(contenders), settings=settings)

        def run_here(
            tasks: Sequence[tuple[Callable[..., list[Row]], tuple[Any, ...], int]], update: Callable[[int], None]
        ) -> list[Row]:
            rows: list[Row] = []
            for function, args, count in tasks:
                rows += function(*args)
                update(count)
            return rows

        try:
            yield run_here
        finally:
            _CONTEXT.clear()
            _CONTEXT.update(previous)
        return

    with tempfile.TemporaryDirectory(prefix="sb3_robust_eval_") as folder:
        payload = _payload(contenders, Path(folder))
        # spawn, not fork: torch's thread pools do not survive a fork
        with ProcessPoolExecutor(
            max_workers=n_jobs, mp_context=get_context("spawn"), initializer=_init_worker, initargs=(plan, payload, settings)
        ) as pool:

            def run_pool(
                tasks: Sequence[tuple[Callable[..., list[Row]], tuple[Any, ...], int]], update: Callable[[int], None]
            ) -> list[Row]:
                futures = {pool.submit(function, *args): (i, count) for i, (function, args, count) in enumerate(tasks)}
                results: dict[int, list[Row]] = {}
                for future in as_completed(futures):
                    i, count = futures[future]
                    results[i] = future.result()
                    update(count)
                return [row for i in range(len(tasks)) for row in results[i]]

            yield run_pool


@contextmanager
def _progress(enabled: bool, total: int) -> Iterator[Callable[[int], None]]:
    if not enabled:
        yield lambda count: None
        return
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc="robustness", unit="episode")
    try:
        yield bar.update
    finally:
        bar.close()


__all__ = [
    "ATTACK_SCALES",
    "DEFAULT_MASS_SCALES",
    "DEFAULT_NOISE_PROBS",
    "OBS_ATTACKS",
    "SEARCH_SAMPLERS",
    "episode_columns",
    "evaluate_robustness",
    "parse_grid",
]
