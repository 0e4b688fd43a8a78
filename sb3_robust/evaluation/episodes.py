"""
The episodes of a robustness evaluation: parameter axes, the env of one cell, and the episode loop.

A *cell* is one evaluation condition: a point of the parameter grid (one factor per axis), an action perturbation
(PR-style replacement or NR-style mixing with probability/weight ``p``) and an observation attack with budget ε.
:func:`run_cell` plays ``n`` episodes of every contender in one cell, episode ``i`` from ``env.reset(seed=base + i)``,
so every model, member and cell sees the same initial states. With ``batch_size > 1`` (:class:`EpisodeSettings`) it
plays up to ``batch_size`` episodes of a model in lockstep, one env each, with one ``predict`` per step for all of them,
where that is sound (:func:`plays_in_batches`). The orchestration (grids, workers, the worst-case search) is in
:mod:`sb3_robust.evaluation.grid` and :mod:`sb3_robust.evaluation.search`.

Three guards keep a broken run from looking like a robust one:

- a non-finite action (NaN, inf) from a model, or a non-finite observation or reward from the env, raises a
  ``ValueError``: MuJoCo resets an unstable simulation, so a policy that outputs NaN would otherwise score a
  perfect return;
- after every reset the parameters the simulation uses are read back (:func:`sb3_robust.wrappers.read_parameter`)
  and must be the nominal values times the cell's factors: an env id that already shifts or randomises a parameter
  would make the sweep measure nothing;
- an unknown parameter is an error naming the fields the env has, before any episode runs.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.vec_env import VecNormalize

from sb3_robust.common.checks import check_str
from sb3_robust.wrappers import ActionPerturbationWrapper, ParameterRandomizationWrapper, read_parameter, resolve_rows

#: Columns of the per-episode table before the parameter axes, and after them (the axes lie in between). ``success``
#: is the env's ``info["is_success"]`` at the episode's last step, 1.0 or 0.0 (NaN where the env reports none).
LEADING_COLUMNS: tuple[str, ...] = ("model", "member")
TRAILING_COLUMNS: tuple[str, ...] = (
    "noise_mode",
    "noise_prob",
    "attack",
    "eps",
    "source",
    "trial",
    "episode",
    "seed",
    "return",
    "episode_length",
    "success",
)
#: Action perturbations: ``"pr"`` replaces the action by a uniform random one with probability p (PR-MDP style),
#: ``"nr"`` plays (1 − p)·a + p·u with u uniform (NR-MDP style).
NOISE_MODES: dict[str, str] = {"pr": "probabilistic", "nr": "noisy"}

_AXIS = re.compile(r"^(?P<field>[A-Za-z_][A-Za-z0-9_.]*)(\[(?P<rows>[^\[\]]*)\])?$")


class Predictor(Protocol):
    """Anything with Stable-Baselines3's ``predict`` signature (an algorithm or a policy)."""

    def predict(
        self,
        observation: Any,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[Any, tuple[np.ndarray, ...] | None]: ...


@dataclass(frozen=True)
class Axis:
    """
    One parameter axis: a field of the env (a MuJoCo model array such as ``body_mass`` or ``opt.gravity``, or a
    physical attribute of a classic-control env such as CartPole's ``masspole``) scaled by a factor, on all its rows
    or on the named/numbered ones.

    :param name: the axis as written, the column of the per-episode table (``"body_mass[torso,thigh]"``)
    :param field: the field (``"body_mass"``)
    :param rows: the rows it scales, names or indices (``None``: all rows)
    """

    name: str
    field: str
    rows: tuple[int | str, ...] | None = None


def parse_axis(name: Any) -> Axis:
    """
    Parse an axis name: ``FIELD`` or ``FIELD[ROW,ROW,...]`` where a row is a name (a body, geom, joint or actuator of a
    MuJoCo model) or an index.

    :param name: e.g. ``"body_mass"``, ``"geom_friction[floor]"``, ``"dof_damping[0,1]"``, ``"opt.gravity"``,
        ``"masspole"``
    :return: the axis
    :raises TypeError: if ``name`` is not a string
    :raises ValueError: if it is not of that form, or names a row twice
    """
    name = check_str("a parameter axis", name)
    match = _AXIS.match(name.strip())
    if match is None:
        raise ValueError(f"a parameter axis must be FIELD or FIELD[ROW,...] (e.g. 'body_mass[torso]'), got {name!r}")
    rows_text = match.group("rows")
    rows: tuple[int | str, ...] | None = None
    if rows_text is not None:
        items = [item.strip() for item in rows_text.split(",")]
        if not all(items):
            raise ValueError(f"parameter axis {name!r}: empty row name in [{rows_text}]")
        rows = tuple(int(item) if item.lstrip("-").isdigit() else item for item in items)
        if len(set(rows)) != len(rows):
            raise ValueError(f"parameter axis {name!r} names a row twice")
    return Axis(name.strip(), match.group("field"), rows)


@dataclass
class EnvPlan:
    """
    How to build the env of a cell and check that its parameters reach the simulation.

    :param env_id: Gymnasium id
    :param env_kwargs: keyword arguments of ``gym.make``
    :param axes: the parameter axes, in column order
    :param spec: the env's registered ``EnvSpec`` (worker processes build the env from it: an env registered at
        run time in this process is not registered in theirs)
    :param action_space: the env's action space (the action perturbations depend on it)
    :param row_indices: per axis, the resolved row indices (``None``: all rows)
    :param nominal: per field scaled by some axis, its value in a freshly built env
    """

    env_id: str
    env_kwargs: dict[str, Any]
    axes: tuple[Axis, ...]
    spec: Any = None
    action_space: Any = None
    row_indices: dict[str, list[int] | None] = field(default_factory=dict)
    nominal: dict[str, np.ndarray] = field(default_factory=dict)

    def make(self, point: Sequence[float], noise_mode: str = "pr", noise_prob: float = 0.0) -> gym.Env:
        """
        Build the env of a cell: one :class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` per axis (stacked
        wrappers multiply their factors on the pristine values), then the action perturbation if ``noise_prob > 0``.

        :param point: one factor per axis
        :param noise_mode: ``"pr"`` or ``"nr"``
        :param noise_prob: the perturbation's probability (PR) or weight (NR)
        :return: the wrapped env
        """
        env = gym.make(self.spec if self.spec is not None else self.env_id, **self.env_kwargs)
        try:
            for axis, factor in zip(self.axes, point, strict=True):
                rows = self.row_indices[axis.name]
                indices = None if rows is None else {axis.field: rows}
                env = ParameterRandomizationWrapper(env, scales={axis.field: float(factor)}, indices=indices)
            if noise_prob > 0.0:
                env = ActionPerturbationWrapper(env, p=noise_prob, mode=NOISE_MODES[noise_mode])
        except BaseException:
            env.close()
            raise
        return env

    def expected(self, point: Sequence[float]) -> dict[str, np.ndarray]:
        """
        The value every scaled field must have at ``point``: the nominal value times the product of the factors of
        the axes on each row.

        :param point: one factor per axis
        :return: field → expected value
        """
        factors = {name: np.ones(len(value)) if value.ndim else np.ones(()) for name, value in self.nominal.items()}
        for axis, factor in zip(self.axes, point, strict=True):
            rows = self.row_indices[axis.name]
            if rows is None:
                factors[axis.field] = factors[axis.field] * factor
            else:
                factors[axis.field][rows] *= factor
        return {
            name: value * factors[name].reshape(factors[name].shape + (1,) * (value.ndim - factors[name].ndim))
            for name, value in self.nominal.items()
        }

    def check_parameters(self, env: gym.Env, point: Sequence[float], where: str) -> None:
        """
        Read the scaled fields back from the simulation and compare them with :meth:`expected`.

        :param env: the env of the cell, just reset
        :param point: the cell's factors
        :param where: the cell, for the message
        :raises ValueError: if a field does not have the expected value
        """
        for name, expected in self.expected(point).items():
            actual = read_parameter(env, name)
            if actual.shape != expected.shape or not np.allclose(actual, expected, rtol=1e-9, atol=0.0):
                raise ValueError(
                    f"env_id {self.env_id!r} does not run at the requested parameters {where}: {name} is {actual!r}, "
                    f"expected {expected!r} (the nominal value times the factors); the registered env already shifts "
                    "or randomises it, so a sweep on it would measure nothing (evaluate its unshifted version)"
                )


def make_plan(env_id: str, env_kwargs: Mapping[str, Any], axes: Sequence[Axis]) -> EnvPlan:
    """
    Build the env once and resolve the axes: the fields must exist (the error names those the env has), the rows
    must exist, two axes must not scale the same row of a field, and the env must keep its nominal parameters over
    three resets (an env that randomises them itself is rejected). The env is closed again.

    :param env_id: Gymnasium id
    :param env_kwargs: keyword arguments of ``gym.make``
    :param axes: the parameter axes
    :return: the plan
    :raises ValueError: for an unknown field or row, overlapping axes, or an env that changes its own parameters
    """
    spec = gym.spec(env_id)
    plan = EnvPlan(env_id, dict(env_kwargs), tuple(axes), spec)
    # the nominal values are those of the env its entry point builds: a registered env whose own wrappers already
    # shift a parameter fails the read-back check below
    bare = dataclasses.replace(spec, additional_wrappers=())
    used: dict[str, np.ndarray] = {}
    for axis in plan.axes:
        env = gym.make(bare, **env_kwargs)
        try:
            # the wrapper checks the field (its error lists the fields this env has) and the rows
            indices = None if axis.rows is None else {axis.field: list(axis.rows)}
            env = ParameterRandomizationWrapper(env, scales={axis.field: 1.0}, indices=indices)
            value = read_parameter(env, axis.field)
            rows = None if axis.rows is None else resolve_rows(env, axis.field, list(axis.rows))
        except (TypeError, ValueError) as error:
            raise type(error)(f"parameter axis {axis.name!r}: {error}") from None
        finally:
            env.close()
        plan.nominal.setdefault(axis.field, value)
        plan.row_indices[axis.name] = rows
        mask = np.zeros(len(value) if value.ndim else 1, dtype=bool)
        mask[slice(None) if rows is None else rows] = True
        if axis.field in used and (used[axis.field] & mask).any():
            raise ValueError(
                f"parameter axes scale the same rows of {axis.field!r} twice (axis {axis.name!r}); give each row to one axis"
            )
        used[axis.field] = used.get(axis.field, np.zeros_like(mask)) | mask
    # an env that draws its own parameters on reset would make the sweep measure nothing
    nominal_point = [1.0] * len(plan.axes)
    check_env = plan.make(nominal_point)
    plan.action_space = check_env.action_space
    try:
        for seed in range(3):
            check_env.reset(seed=seed)
            plan.check_parameters(check_env, nominal_point, f"(nominal parameters, reset with seed {seed})")
    finally:
        check_env.close()
    return plan


def is_finite(value: Any) -> bool:
    """
    True unless a numeric entry of ``value`` (an array, a number, or a dict/tuple of them) is NaN or infinite.

    :param value: an observation, action or reward
    :return: whether every float entry is finite
    """
    if isinstance(value, Mapping):
        return all(is_finite(item) for item in value.values())
    if isinstance(value, tuple):
        return all(is_finite(item) for item in value)
    array = np.asarray(value)
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.complexfloating)):
        return True  # integers, booleans: always finite
    return bool(np.isfinite(array).all())


@dataclass
class Contender:
    """
    One trained run of a contender: the model, its VecNormalize statistics (or None) and its attacks.

    :param name: the contender's name (shared by the members of a group)
    :param member: which run of the group
    :param model: anything with SB3's ``predict``
    :param normalizer: the VecNormalize whose ``normalize_obs`` is applied before ``predict`` (or None)
    """

    name: str
    member: int
    model: Predictor
    normalizer: VecNormalize | None = None
    _attacks: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def attack(self, kind: str, n_steps: int) -> Any:
        """
        The (cached) :class:`~sb3_robust.evaluation.attacks.ObservationAttack` of this model.

        :param kind: the attack kind
        :param n_steps: gradient steps of PGD and MAD
        :return: the attack
        """
        if kind not in self._attacks:
            from sb3_robust.evaluation.attacks import ObservationAttack

            self._attacks[kind] = ObservationAttack(self.model, kind, n_steps=n_steps)
        return self._attacks[kind]

    def env_for(self, env: gym.Env) -> gym.Env:
        """
        The env as the model sees it: a model whose policy acts on an augmented state wraps the env with its own
        ``wrap_env`` (:class:`~sb3_robust.cvar_ac.CVaRActorCritic` appends its remaining cost budget x); the rewards
        stay the env's.

        :param env: the cell's env
        :return: the env the model plays
        """
        wrap_env = getattr(self.model, "wrap_env", None)
        return env if wrap_env is None else wrap_env(env)

    def attack_bound(self, eps: float, scale: str) -> float | np.ndarray:
        """
        The per-dimension bound, in the model's input space, of a budget ε.

        ``scale="raw"``: ε in the env's observation units, so with VecNormalize statistics the bound on the
        normalised observation is ε / σ per dimension; ``scale="normalized"``: ε in units of the VecNormalize
        standard deviation (the bound on the normalised observation is ε; without statistics this is the raw scale).

        :param eps: the budget
        :param scale: ``"raw"`` or ``"normalized"``
        :return: the bound
        """
        normalizer = self.normalizer
        if scale == "normalized" or normalizer is None or not normalizer.norm_obs:
            return eps
        rms = normalizer.obs_rms
        if isinstance(rms, dict):  # the attacks take a float Box observation only (check_attack)
            raise ValueError(f"observation attacks need a float Box observation space, got Dict statistics for {self.name!r}")
        return eps / np.sqrt(rms.var + normalizer.epsilon)


@dataclass(frozen=True)
class Cell:
    """
    One evaluation condition.

    :param point: one factor per parameter axis
    :param noise_mode: ``"pr"`` or ``"nr"``
    :param noise_prob: the action perturbation's probability (PR) or weight (NR)
    :param attack: the observation attack kind, ``"none"`` for none
    :param eps: the attack's budget
    :param source: ``"grid"``, ``"attack"``, ``"search_trial"`` or ``"search"``
    :param trial: the optuna trial of a ``"search_trial"`` cell, else -1
    :param n_episodes: episodes per contender
    """

    point: tuple[float, ...]
    noise_mode: str = "pr"
    noise_prob: float = 0.0
    attack: str = "none"
    eps: float = 0.0
    source: str = "grid"
    trial: int = -1
    n_episodes: int = 1

    def describe(self, axes: Sequence[Axis]) -> str:
        """
        The cell in words, for error messages.

        :param axes: the parameter axes
        :return: e.g. ``"at body_mass=0.5, noise pr 0.1, attack fgsm eps 0.05"``
        """
        parts = [f"{axis.name}={factor:g}" for axis, factor in zip(axes, self.point, strict=True)]
        if self.noise_prob > 0:
            parts.append(f"noise {self.noise_mode} {self.noise_prob:g}")
        if self.attack != "none":
            parts.append(f"attack {self.attack} eps {self.eps:g}")
        return "at " + (", ".join(parts) if parts else "nominal parameters")


@dataclass(frozen=True)
class EpisodeSettings:
    """
    Settings shared by every episode of an evaluation.

    :param seed: seed of episode 0 (episode i is reset with ``seed + i``)
    :param deterministic: the models' ``predict(deterministic=...)``
    :param attack_scale: ``"raw"`` or ``"normalized"`` (see :meth:`Contender.attack_bound`)
    :param attack_steps: gradient steps of PGD and MAD
    :param discount: γ of the episode's return ``sum_t γ^t r_t`` (1: the undiscounted return)
    :param batch_size: episodes of a model played in lockstep, one ``predict`` per step for all of them, where
        :func:`plays_in_batches` allows it (1: one episode at a time)
    """

    seed: int = 0
    deterministic: bool = True
    attack_scale: str = "raw"
    attack_steps: int = 10
    discount: float = 1.0
    batch_size: int = 1


Row = tuple[Any, ...]


def plays_in_batches(contender: Contender, cell: Cell, deterministic: bool) -> bool:
    """
    Whether a model's episodes in a cell can be played in batches: one ``predict`` on the stacked observations of
    several envs, each env stepped with its row of the actions, gives each episode what its own ``predict`` would.

    That holds for an unattacked cell (``cell.attack == "none"``: the attacks perturb one observation at a time)
    and a model that is

    - a Stable-Baselines3 ``BasePolicy`` whose ``predict`` is ``BasePolicy.predict``, or a ``BaseAlgorithm`` whose
      ``predict`` is ``BaseAlgorithm.predict`` (or, with ``deterministic=True``, DQN's and QR-DQN's ε-greedy
      ``predict``, which then only calls the policy's) and whose policy is such a ``BasePolicy``: a policy that
      overrides ``predict`` (sb3_contrib's recurrent policies, which carry ``state`` from step to step, and its
      maskable ones) plays one episode at a time, and so does anything else with a ``predict`` (a fixed predictor
      such as :class:`~sb3_robust.envs.double_integrator.LQRPredictor` counts the steps of its episode in
      ``state``);
    - without a ``wrap_env``, or with :class:`~sb3_robust.cvar_ac.CVaRActorCritic`'s own (each env gets its
      :class:`~sb3_robust.cvar_ac.budget.BudgetWrapper`, whose only state, the budget, restarts at ν on each
      reset): another ``wrap_env`` may share state between envs;
    - with ``deterministic=False``, a policy with no behaviour actors left from training (AEAP's ``acting_actors``,
      which answer a batch of the training's ``n_envs`` observations differently from one observation).

    With ``deterministic=False`` DQN's ε-greedy ``predict`` draws one coin per call, for every row of a batch: its
    episodes would no longer be independent, so it plays one episode at a time.

    :param contender: the run
    :param cell: the condition
    :param deterministic: the ``predict(deterministic=...)`` of the evaluation
    :return: whether :func:`run_cell` may batch its episodes
    """
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.policies import BasePolicy

    if cell.attack != "none":
        return False
    model = contender.model
    if isinstance(model, BaseAlgorithm):
        if type(model).predict not in _batch_predicts(deterministic):
            return False
        policy = model.policy
    elif isinstance(model, BasePolicy):
        policy = model
    else:
        return False
    if not isinstance(policy, BasePolicy) or type(policy).predict is not BasePolicy.predict:
        return False
    if not deterministic and getattr(policy, "acting_actors", None) is not None:
        return False
    if getattr(model, "wrap_env", None) is not None:
        from sb3_robust.cvar_ac import CVaRActorCritic

        return "wrap_env" not in vars(model) and getattr(type(model), "wrap_env", None) is CVaRActorCritic.wrap_env
    return True


def _batch_predicts(deterministic: bool) -> set[Any]:
    """The algorithms' ``predict`` functions that answer a batch row by row, as one call per row would."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.base_class import BaseAlgorithm

    predicts: set[Any] = {BaseAlgorithm.predict}
    if deterministic:  # ε-greedy acting is off: the policy's predict
        predicts.add(DQN.predict)
        try:
            from sb3_contrib import QRDQN
        except ImportError:  # pragma: no cover - sb3_contrib is a dependency
            pass
        else:
            predicts.add(QRDQN.predict)
    return predicts


def run_cell(
    plan: EnvPlan,
    contenders: Sequence[Contender],
    cell: Cell,
    settings: EpisodeSettings,
    episodes: Sequence[int] | None = None,
) -> list[Row]:
    """
    Play ``cell.n_episodes`` episodes of every contender in one cell (or the episodes ``episodes`` of it: worker
    processes share a cell's episodes).

    Episode ``i`` is reset with ``settings.seed + i``; its attack noise comes from a generator seeded with the same
    number and, when ``predict`` is stochastic, torch's generator is seeded with it too (inside a forked RNG state,
    so the caller's is untouched): the table is the same whatever process plays the episode.

    With ``settings.batch_size`` B > 1, a contender that :func:`plays_in_batches` plays the episodes in batches, the
    consecutive chunks ``episodes[0:B]``, ``episodes[B:2B]``, ... of the episodes this call plays: each episode in
    its own env (built by :meth:`EnvPlan.make`, reset with its own seed), one ``predict`` per step on the stacked
    observations of the batch's live episodes (an episode that has ended leaves the batch). With a stochastic
    ``predict``, torch's generator is seeded once per batch, with its first episode's seed: the sampled actions,
    hence the returns, are other draws of the same distribution than with B = 1, a deterministic function of the
    seed and B. A deterministic ``predict`` gives the same actions as B = 1 up to the rounding of batched matrix
    products (the returns agree to high precision in smooth envs, and may drift apart in chaotic ones). The other
    contenders play one episode at a time, as with B = 1.

    :param plan: the env plan
    :param contenders: the runs to evaluate
    :param cell: the condition
    :param settings: the shared settings
    :param episodes: which episodes of the cell to play (default: all, ``0 .. cell.n_episodes - 1``)
    :return: one row per episode, the columns of the per-episode table
    """
    env = plan.make(cell.point, cell.noise_mode, cell.noise_prob)
    spare: list[gym.Env] = []  # the batches' other envs, built when a batch first needs them
    rows: list[Row] = []
    try:
        for contender in contenders:
            if settings.batch_size > 1 and plays_in_batches(contender, cell, settings.deterministic):
                played = list(range(cell.n_episodes)) if episodes is None else [int(e) for e in episodes]
                n_envs = min(settings.batch_size, len(played))
                while len(spare) < n_envs - 1:
                    spare.append(plan.make(cell.point, cell.noise_mode, cell.noise_prob))
                model_envs = [contender.env_for(e) for e in [env, *spare[: n_envs - 1]]]
                for start in range(0, len(played), settings.batch_size):
                    batch = played[start : start + settings.batch_size]
                    seeds = [settings.seed + episode for episode in batch]
                    if settings.deterministic:
                        results = _run_batch(plan, contender, model_envs, cell, batch, seeds, True, settings.discount)
                    else:
                        with th.random.fork_rng(devices=[]):
                            th.manual_seed(seeds[0])
                            results = _run_batch(plan, contender, model_envs, cell, batch, seeds, False, settings.discount)
                    for episode, seed, result in zip(batch, seeds, results, strict=True):
                        rows.append(_row(contender, cell, episode, seed, *result))
                continue
            model_env = contender.env_for(env)
            attack = None if cell.attack == "none" else contender.attack(cell.attack, settings.attack_steps)
            bound = contender.attack_bound(cell.eps, settings.attack_scale) if attack is not None else 0.0
            for episode in range(cell.n_episodes) if episodes is None else episodes:
                seed = settings.seed + episode
                if settings.deterministic:
                    result = _run_episode(
                        plan, contender, model_env, cell, episode, seed, attack, bound, True, settings.discount
                    )
                else:
                    with th.random.fork_rng(devices=[]):
                        th.manual_seed(seed)
                        result = _run_episode(
                            plan, contender, model_env, cell, episode, seed, attack, bound, False, settings.discount
                        )
                rows.append(_row(contender, cell, episode, seed, *result))
    finally:
        env.close()
        for other in spare:
            other.close()
    return rows


def _row(contender: Contender, cell: Cell, episode: int, seed: int, episode_return: float, length: int, success: float) -> Row:
    """One row of the per-episode table."""
    return (
        contender.name,
        contender.member,
        *cell.point,
        cell.noise_mode,
        cell.noise_prob,
        cell.attack,
        cell.eps,
        cell.source,
        cell.trial,
        episode,
        seed,
        episode_return,
        length,
        success,
    )


def _success(info: Mapping[str, Any]) -> float:
    """The env's ``info["is_success"]`` at an episode's last step as 1.0 or 0.0, NaN where it reports none."""
    return float(bool(info["is_success"])) if "is_success" in info else math.nan


def _run_episode(
    plan: EnvPlan,
    contender: Contender,
    env: gym.Env,
    cell: Cell,
    episode: int,
    seed: int,
    attack: Any,
    bound: float | np.ndarray,
    deterministic: bool,
    discount: float = 1.0,
) -> tuple[float, int, float]:
    """
    Play one episode from ``env.reset(seed=seed)``; return its return (discounted by ``discount``), its length and
    its success (:func:`_success` of the last step's info).
    """
    where = f"{cell.describe(plan.axes)}, episode {episode} (seed {seed})"
    name, model, normalizer = contender.name, contender.model, contender.normalizer
    obs, _ = env.reset(seed=seed)
    plan.check_parameters(env, cell.point, where)
    rng = np.random.default_rng([seed, 0xA77])  # the attack's noise: the same stream for every model and ε
    state = None
    episode_return, length = 0.0, 0
    done = False
    while not done:
        if not is_finite(obs):
            raise ValueError(f"env {plan.env_id!r} returned a non-finite observation {obs!r} {where}, step {length}")
        model_obs = normalizer.normalize_obs(obs) if normalizer is not None else obs
        if attack is not None:
            model_obs = attack.perturb(model_obs, bound, rng)
        # ``state``/``episode_start`` only matter for recurrent policies (sb3_contrib RecurrentPPO)
        action, state = model.predict(
            model_obs, state=state, episode_start=np.array([length == 0]), deterministic=deterministic
        )
        if not is_finite(action):
            # MuJoCo resets an unstable simulation: without this check a NaN policy can score a full return
            raise ValueError(f"model {name!r} returned a non-finite action {action!r} {where}, step {length}")
        obs, reward, terminated, truncated, info = env.step(action)
        reward = float(reward)
        if not math.isfinite(reward):
            raise ValueError(
                f"env {plan.env_id!r} returned a non-finite reward {reward!r} {where}, step {length} (model {name!r})"
            )
        episode_return += reward if discount == 1.0 else discount**length * reward
        length += 1
        done = bool(terminated or truncated)
    return episode_return, length, _success(info)


def _stack(observations: Sequence[Any]) -> Any:
    """The observations of a batch as one: an array ``(B, *obs_shape)``, or a dict of them for a Dict space."""
    if isinstance(observations[0], Mapping):
        return {key: np.stack([obs[key] for obs in observations]) for key in observations[0]}
    return np.stack([np.asarray(obs) for obs in observations])


def _run_batch(
    plan: EnvPlan,
    contender: Contender,
    envs: Sequence[gym.Env],
    cell: Cell,
    episodes: Sequence[int],
    seeds: Sequence[int],
    deterministic: bool,
    discount: float = 1.0,
) -> list[tuple[float, int, float]]:
    """
    Play the episodes ``episodes`` in lockstep, episode ``episodes[j]`` in ``envs[j]`` from
    ``reset(seed=seeds[j])``, with one ``predict`` per step on the stacked observations of the episodes still
    running; return each episode's return (discounted by ``discount``), length and success. The checks are
    :func:`_run_episode`'s, with its messages.
    """
    cell_text = cell.describe(plan.axes)
    wheres = [f"{cell_text}, episode {episode} (seed {seed})" for episode, seed in zip(episodes, seeds, strict=True)]
    name, model, normalizer = contender.name, contender.model, contender.normalizer
    observations: list[Any] = []
    for env, seed, where in zip(envs, seeds, wheres, strict=False):  # the last batch may need fewer envs
        obs, _ = env.reset(seed=seed)
        plan.check_parameters(env, cell.point, where)
        observations.append(obs)
    returns = [0.0] * len(episodes)
    lengths = [0] * len(episodes)
    successes = [math.nan] * len(episodes)
    live = list(range(len(episodes)))  # the episodes still running, in batch order
    while live:
        batch = _stack([observations[j] for j in live])  # (n_live, *obs_shape)
        if not is_finite(batch):  # one check for the batch; the message names the first episode at fault
            j = next(j for j in live if not is_finite(observations[j]))
            raise ValueError(
                f"env {plan.env_id!r} returned a non-finite observation {observations[j]!r} {wheres[j]}, step {lengths[j]}"
            )
        model_obs = normalizer.normalize_obs(batch) if normalizer is not None else batch
        actions, _ = model.predict(model_obs, deterministic=deterministic)  # (n_live, *action_shape)
        if not is_finite(actions):
            # MuJoCo resets an unstable simulation: without this check a NaN policy can score a full return
            row, j = next((row, j) for row, j in enumerate(live) if not is_finite(actions[row]))
            raise ValueError(f"model {name!r} returned a non-finite action {actions[row]!r} {wheres[j]}, step {lengths[j]}")
        running = []
        for row, j in enumerate(live):
            obs, reward, terminated, truncated, info = envs[j].step(actions[row])
            reward = float(reward)
            if not math.isfinite(reward):
                raise ValueError(
                    f"env {plan.env_id!r} returned a non-finite reward {reward!r} {wheres[j]}, step {lengths[j]} "
                    f"(model {name!r})"
                )
            returns[j] += reward if discount == 1.0 else discount ** lengths[j] * reward
            lengths[j] += 1
            observations[j] = obs
            if terminated or truncated:
                successes[j] = _success(info)
            else:
                running.append(j)
        live = running
    return list(zip(returns, lengths, successes, strict=True))
