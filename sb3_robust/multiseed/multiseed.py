"""
:class:`MultiSeed`: S independent agents of one algorithm, trained in one process on stacked networks.

Each agent is an ordinary single-agent model (built with its own seed and its own env, so its initial weights are
the ones a separate run with that seed starts from); training stacks their networks along a leading axis of size S
(:mod:`sb3_robust.multiseed.stacked`), so that one vectorised forward and backward pass serves every agent, and
transcribes the algorithm's ``collect_rollouts``/``train`` loop (SB3's off_policy_algorithm.py) for S agents at once:
one VecEnv of S envs (env i is agent i's, seeded from seed i), one replay buffer whose column i only agent i samples,
per-agent exploration noise and random streams, per-agent ``VecNormalize`` statistics when observations (and rewards)
are normalised, one element-wise optimizer over the stacked parameters (S independent optimizers). The agents never
exchange information. :meth:`MultiSeed.models` hands back S ordinary models.
"""

from __future__ import annotations

import copy
import io
import json
import numbers
import os
import pickle
import time
import zipfile
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DDPG, DQN, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback, ProgressBarCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.utils import configure_logger, safe_mean
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from sb3_robust.ar_ddpg import ActionRobustDDPG
from sb3_robust.common.callbacks import DivergenceError
from sb3_robust.common.checks import check_bool, check_float, check_int
from sb3_robust.common.files import atomic_path
from sb3_robust.multiseed.buffer import StackedReplayBuffer
from sb3_robust.multiseed.updates import ActionRobustUpdate, DQNUpdate, RobustDQNUpdate, StackedUpdate, TD3Update
from sb3_robust.robust_dqn import RobustDQN

#: The algorithms MultiSeed stacks, and the update that transcribes each one's ``train()``
UPDATES: dict[type[BaseAlgorithm], type[StackedUpdate]] = {
    DDPG: TD3Update,
    TD3: TD3Update,
    DQN: DQNUpdate,
    ActionRobustDDPG: ActionRobustUpdate,
    RobustDQN: RobustDQNUpdate,
}
#: Why the other algorithms of the package are refused (until their stacked update exists)
NOT_YET = "RobustDQN, GamidTD3, AEAP, CVaRReinforce and CVaRActorCritic are not stacked yet: train them one seed per process"
#: Constructor arguments that MultiSeed sets itself
OWN_ARGUMENTS = ("seed", "env", "_init_setup_model")
#: Settings every agent must share: one stacked update runs them all (checked again after load)
SHARED_SETTINGS = (
    "gamma",
    "tau",
    "batch_size",
    "buffer_size",
    "learning_starts",
    "gradient_steps",
    "policy_kwargs",
    "observation_space",
    "action_space",
    "target_update_interval",
    "max_grad_norm",
    "policy_delay",
    "target_policy_noise",
    "target_noise_clip",
    "alpha",
    "mixture",
    "n_actor_steps",
    "adversary_budget",
    "loss_alpha",
    "loss_scale",
)
ARCHIVE_META = "multiseed.json"
#: The exploration noises MultiSeed draws per agent (exactly these classes: a subclass may draw otherwise)
NOISES = (NormalActionNoise, OrnsteinUhlenbeckActionNoise)
#: VecNormalize's arguments that ``normalize`` takes (its ``training`` is MultiSeed's: the statistics train with the
#: agents; its ``norm_obs_keys`` is for Dict observations, which MultiSeed does not take)
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
#: Agent ``seed``'s VecNormalize statistics in a saved MultiSeed (VecNormalize.save's pickle)
STATISTICS_ENTRY = "seed_{seed}_vecnormalize.pkl"


def check_seeds(seeds: Any) -> list[int]:
    """
    The seeds as a list of distinct non-negative ints.

    :param seeds: what the user gave as ``seeds``
    :return: the seeds, as ints

    :raises TypeError: for something that is not a sequence of ints
    :raises ValueError: for an empty list, a negative seed or a duplicate
    """
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Sequence | np.ndarray):
        raise TypeError(f"seeds: need a list of ints, got {seeds!r}")
    values = [check_int("seeds", seed, 0) for seed in seeds]
    if not values:
        raise ValueError("seeds: need at least one seed, got []")
    duplicates = sorted({seed for seed in values if values.count(seed) > 1})
    if duplicates:
        raise ValueError(f"seeds: each seed trains one agent, so no seed twice; {duplicates} repeated in {values}")
    return values


def check_algorithm(algorithm: Any) -> type[BaseAlgorithm]:
    """
    One of the algorithm classes MultiSeed stacks (exactly: a subclass may change ``train()``).

    :param algorithm: what the user gave as ``algorithm``
    :return: the class

    :raises TypeError: for anything else
    """
    if algorithm not in UPDATES:
        supported = ", ".join(cls.__name__ for cls in UPDATES)
        name = getattr(algorithm, "__name__", repr(algorithm))
        raise TypeError(f"algorithm: MultiSeed trains {supported}; got {name} ({NOT_YET})")
    return algorithm


def check_normalize(normalize: Any) -> dict[str, Any] | None:
    """
    The ``VecNormalize`` arguments of every agent's statistics, as rl_zoo3 reads its ``normalize`` key: ``True``
    is VecNormalize's defaults (observations and rewards), a dict its keyword arguments (``norm_obs``,
    ``norm_reward``, ``clip_obs``, ``clip_reward``, ``gamma``, ``epsilon``).

    :param normalize: what the user gave as ``normalize``
    :return: the keyword arguments (``{}`` for ``True``), or None for ``None``/``False`` (no normalisation)

    :raises TypeError: for something other than a bool, None or a dict, or a value of the wrong type
    :raises ValueError: for another key, or a value out of range
    """
    if normalize is None or (_is_bool(normalize) and not normalize):
        return None
    if _is_bool(normalize):
        return {}
    if not isinstance(normalize, dict):
        raise TypeError(f"normalize: need True, False, None or a dict of VecNormalize's arguments, got {normalize!r}")
    unknown = sorted(str(key) for key in normalize if key not in NORMALIZE_KEYS)
    if unknown:
        raise ValueError(
            f"normalize: MultiSeed takes VecNormalize's {', '.join(NORMALIZE_KEYS)} (its statistics train with the "
            f"agents, on Box observations); got {unknown}"
        )
    settings: dict[str, Any] = {}
    for key, value in normalize.items():
        name = f"normalize[{key!r}]"
        if key in ("norm_obs", "norm_reward"):
            settings[key] = check_bool(name, value)
        elif key == "gamma":
            settings[key] = check_float(name, value, 0.0, 1.0)
        else:  # clip_obs, clip_reward, epsilon
            settings[key] = check_float(name, value, 0.0, low_open=True)
    return settings


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool | np.bool_)


def check_env(env: Any) -> str | Callable[[], gym.Env]:
    """
    An env id or a function returning a new env (each agent builds its own).

    :param env: what the user gave as ``env``
    :return: it
    :raises TypeError: for an env instance, a VecEnv or anything else
    """
    if isinstance(env, gym.Env | VecEnv) or not (isinstance(env, str) or callable(env)):
        raise TypeError(f"env: need an env id or a function returning a new env (each agent gets its own), got {env!r}")
    return env


def check_device(device: Any) -> th.device | str:
    """
    A torch device, or ``"auto"``.

    :param device: what the user gave as ``device``
    :return: it
    :raises ValueError: for a string torch does not read as a device
    """
    if device == "auto":
        return device
    try:
        return th.device(device)
    except (RuntimeError, TypeError) as error:
        raise ValueError(f"device: {device!r} is not a torch device ({error})") from None


def _returning(env: gym.Env) -> Callable[[], gym.Env]:
    """A DummyVecEnv factory that hands over an env that exists already."""
    return lambda: env


class _ProgressBar(ProgressBarCallback):
    """SB3's progress bar counting the agents' steps (one per step of the S envs), not the envs' transitions."""

    def _on_step(self) -> bool:
        self.pbar.update(1)
        return True


class MultiSeed:
    """
    S independent agents of ``algorithm``, one per seed, trained in one process on stacked networks.

    :param algorithm: ``DDPG``, ``TD3``, ``DQN`` (stable_baselines3), :class:`~sb3_robust.ActionRobustDDPG` or
        :class:`~sb3_robust.RobustDQN` (with ``worst_fraction=1``)
    :param policy: the policy, as for the algorithm (``"MlpPolicy"``)
    :param env: an env id, or a function returning a new env (called once per agent); every agent gets its own
    :param seeds: one agent per seed (distinct, non-negative): agent i's model, env, exploration and sampling streams
        all derive from ``seeds[i]``
    :param env_kwargs: keyword arguments of the env (``make_vec_env``'s)
    :param wrapper_class: a wrapper applied to each agent's env (``make_vec_env``'s), e.g. a parameter randomisation
    :param wrapper_kwargs: its keyword arguments
    :param tensorboard_log: the log folder for tensorboard (one run for all agents: a ``seed_<s>/`` key per agent)
    :param verbose: 0 silent, 1 the logger's table
    :param device: where the stacked networks live (``"cpu"``, ``"cuda"``, ``"auto"``)
    :param normalize: SB3's ``VecNormalize`` for each agent, with its own statistics (rl_zoo3's ``normalize`` key):
        ``True`` for VecNormalize's defaults, or a dict of its arguments, e.g. ``dict(norm_obs=True,
        norm_reward=False)``. Agent i's running mean and variance follow agent i's raw observations (and discounted
        returns) at every step of training; agent i acts on its normalised observation; the replay buffer keeps raw
        observations and rewards, and agent i's batches are normalised with agent i's statistics when sampled, as
        SB3's off-policy algorithms do. ``None`` (or ``False``): no normalisation
    :param algorithm_kwargs: the algorithm's other constructor arguments, shared by every agent
    """

    def __init__(
        self,
        algorithm: type[BaseAlgorithm],
        policy: str | type,
        env: str | Callable[[], gym.Env],
        seeds: Sequence[int],
        env_kwargs: dict[str, Any] | None = None,
        wrapper_class: Callable[[gym.Env], gym.Env] | None = None,
        wrapper_kwargs: dict[str, Any] | None = None,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        device: th.device | str = "cpu",
        normalize: bool | dict[str, Any] | None = None,
        **algorithm_kwargs: Any,
    ):
        self.algorithm = check_algorithm(algorithm)
        self.seeds = check_seeds(seeds)
        env = check_env(env)
        device = check_device(device)
        self.normalize = check_normalize(normalize)
        for name in OWN_ARGUMENTS:
            if name in algorithm_kwargs:
                raise ValueError(f"{name}: MultiSeed sets it for each agent; give the seeds as seeds=[...]")
        self.env_id = env if isinstance(env, str) else None
        self._env_settings = dict(env_kwargs=env_kwargs, wrapper_class=wrapper_class, wrapper_kwargs=wrapper_kwargs)
        self._env_factory = env
        self.tensorboard_log = tensorboard_log
        self.verbose = check_int("verbose", verbose, 0)
        self._models = [
            algorithm(policy, self._agent_env(seed), seed=seed, device=device, **algorithm_kwargs) for seed in self.seeds
        ]
        self.num_timesteps = 0
        self._setup()

    # ----------------------------------------------------------------------------------------------------------------
    # Set-up (again after load)

    def _agent_env(self, seed: int, statistics: VecNormalize | None = None) -> VecEnv:
        """
        Agent ``seed``'s own env: a one-env DummyVecEnv with SB3's Monitor, seeded as a separate run is, in the
        agent's VecNormalize when observations are normalised (new statistics, or ``statistics``, loaded).
        """
        env = make_vec_env(self._env_factory, n_envs=1, seed=seed, **self._env_settings)  # type: ignore[arg-type]
        if statistics is not None:
            statistics.set_venv(env)  # VecNormalize.load's second step
            return statistics
        if self.normalize is not None:
            return VecNormalize(env, **self.normalize)
        return env

    def _setup(self) -> None:
        """Check what stacking needs, then stack the networks and build the buffer, the VecEnv and the streams."""
        model: Any = self._models[0]
        self._check_stackable(model)
        self._check_shared()
        self.n_agents = len(self._models)
        self.device = model.device
        self.update = UPDATES[self.algorithm](self._models)
        self.replay_buffer = StackedReplayBuffer(
            model.buffer_size,
            model.observation_space,
            model.action_space,
            self.n_agents,
            device=self.device,
            handle_timeout_termination=model.replay_buffer_kwargs.get("handle_timeout_termination", True),
        )
        # One VecEnv over the agents' own envs (env i is agent i's; its Monitor records agent i's episodes)
        self.env: VecEnv = DummyVecEnv([_returning(self._own_env(agent).envs[0]) for agent in self._models])
        # Per-agent streams: replay rows and ε-greedy draws (numpy), exploration noise (numpy), target noise (torch)
        self._np_rngs = [np.random.default_rng([seed, 0x5A3]) for seed in self.seeds]
        self._noise_rngs = [np.random.default_rng([seed, 0xA015E]) for seed in self.seeds]
        self._th_generators = [th.Generator(device=self.device).manual_seed(seed) for seed in self.seeds]
        # Each agent's VecNormalize (its statistics; MultiSeed steps the envs beneath them), or None
        self._normalizers: list[VecNormalize] | None = None
        if self.normalize is not None:
            self._normalizers = [self._statistics(agent) for agent in self._models]
        # Each agent's Ornstein-Uhlenbeck state (SB3's noise_prev), from its initial value
        self._ou_states: list[np.ndarray] = []
        if isinstance(model.action_noise, OrnsteinUhlenbeckActionNoise):
            self._ou_states = [self._ou_start(model.action_noise) for _ in self._models]
        self._last_obs: np.ndarray | None = None  # raw, as stored
        self._last_policy_obs: np.ndarray | None = None  # as the agents see it (normalised with their statistics)
        self._episode_num = 0
        self._n_calls = getattr(model, "_n_calls", 0)
        self.ep_info_buffers: list[deque] = [deque(maxlen=model._stats_window_size) for _ in self._models]
        self._logger: Logger | None = None
        self._custom_logger = False

    @staticmethod
    def _own_env(agent: BaseAlgorithm) -> DummyVecEnv:
        """Agent ``agent``'s one-env DummyVecEnv (beneath its VecNormalize, if any)."""
        env = agent.get_env()
        if isinstance(env, VecNormalize):
            env = env.venv
        assert isinstance(env, DummyVecEnv)  # built by _agent_env
        return env

    @staticmethod
    def _statistics(agent: BaseAlgorithm) -> VecNormalize:
        """Agent ``agent``'s VecNormalize (its env, built by :meth:`_agent_env`)."""
        statistics = agent.get_vec_normalize_env()
        assert statistics is not None  # built by _agent_env
        return statistics

    def _check_shared(self) -> None:
        """The settings every agent must share (a file whose agents differ is refused, naming the setting)."""
        first: Any = self._models[0]
        for agent, seed in zip(self._models[1:], self.seeds[1:], strict=True):
            if type(agent) is not type(first):
                raise TypeError(
                    f"algorithm: the agent of seed {seed} is a {type(agent).__name__}, not a {type(first).__name__}"
                )
            for name in SHARED_SETTINGS:
                mine, theirs = getattr(first, name, None), getattr(agent, name, None)
                if mine != theirs:
                    raise ValueError(
                        f"{name}: every agent must share it (one stacked update trains them all); the agent of seed "
                        f"{self.seeds[0]} has {mine!r}, the agent of seed {seed} {theirs!r}"
                    )
            for schedule in ("lr_schedule", "exploration_schedule", "actor_lr_schedule", "adversary_lr_schedule"):
                if hasattr(first, schedule) and getattr(first, schedule)(1.0) != getattr(agent, schedule)(1.0):
                    raise ValueError(f"learning_rate: every agent must share {schedule}; the agent of seed {seed} differs")

    def _check_stackable(self, model: Any) -> None:
        for name in ("gamma", "tau"):  # SB3's DDPG, TD3 and DQN take any float here; a NaN would train silently
            value = getattr(model, name)
            if isinstance(value, bool) or not (isinstance(value, numbers.Real) and 0.0 <= float(value) <= 1.0):
                raise ValueError(f"{name}: must be a number in [0, 1], got {value!r}")
        if getattr(model, "worst_fraction", 1.0) < 1.0:
            raise ValueError(
                f"worst_fraction: EPOpt's worst-fraction replay is not stacked yet; got {model.worst_fraction} "
                "(worst_fraction=1 stacks, or train one seed per process)"
            )
        if model.train_freq.unit.value != "step":
            raise ValueError(f"train_freq: MultiSeed trains every n steps; got {model.train_freq} (unit episode)")
        if model.replay_buffer_class is not ReplayBuffer:
            raise ValueError(
                f"replay_buffer_class: MultiSeed keeps one stacked ReplayBuffer; got {model.replay_buffer_class.__name__}"
            )
        if model.optimize_memory_usage:
            raise ValueError("optimize_memory_usage: not supported by MultiSeed's stacked replay buffer; got True")
        if model.action_noise is not None and type(model.action_noise) not in NOISES:
            raise TypeError(
                "action_noise: MultiSeed draws each agent's noise from its own stream and supports NormalActionNoise "
                f"and OrnsteinUhlenbeckActionNoise; got {type(model.action_noise).__name__}"
            )
        if not isinstance(model.observation_space, spaces.Box):
            raise TypeError(f"observation_space: MultiSeed needs a Box observation space; got {model.observation_space}")

    # ----------------------------------------------------------------------------------------------------------------
    # Acting

    @property
    def logger(self) -> Logger:
        """The logger of the current (or last) ``learn()``."""
        if self._logger is None:
            self._logger = configure_logger(self.verbose, None, "", True)
        return self._logger

    def set_logger(self, logger: Logger) -> None:
        """
        Log to ``logger`` from now on (SB3's ``set_logger``: ``learn()`` then keeps it).

        :param logger: the logger
        """
        self._logger = logger
        self._custom_logger = True

    def get_env(self) -> VecEnv:
        """The VecEnv of the S agents' envs (env i is agent i's)."""
        return self.env

    def predict(self, observations: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """
        Every agent's action for its own observation: ``observations[i]`` (shape ``(S, *obs_shape)``) is agent i's.
        Each agent's action is computed by its own network alone, so that agent i's exported model predicts the same,
        bit for bit (training acts through the batched networks, equal to rounding).

        :param observations: one observation per agent, as its policy takes it: with ``normalize``, normalised with
            agent i's statistics (what an SB3 model's ``predict`` takes from its VecNormalize)
        :param deterministic: the greedy action (exploration noise and ε are training-time only)
        :return: the actions in the env's units, ``(S, *action_shape)``
        """
        del deterministic  # the stacked algorithms' policies are deterministic
        observations = np.asarray(observations)
        expected = (self.n_agents, *self._models[0].observation_space.shape)  # type: ignore[misc]
        if observations.shape != expected:
            raise ValueError(f"observations: need one observation per agent, shape {expected}, got {observations.shape}")
        obs = th.as_tensor(observations, device=self.device)
        actions = [self.update.act(obs[index : index + 1], agent=index) for index in range(self.n_agents)]
        return self._env_actions(actions, stacked=False)

    def _policy_actions(self, observations: np.ndarray, exploring: bool) -> np.ndarray:
        """Every agent's action from the batched networks (training)."""
        obs = th.as_tensor(observations, device=self.device).unsqueeze(1)  # (S, 1, *obs_shape)
        return self._env_actions(self.update.act(obs, exploring=exploring), stacked=True)

    def _env_actions(self, actions: Any, stacked: bool) -> np.ndarray:
        """The agents' actions in the env's units, ``(S, *action_shape)``."""
        if stacked:
            actions = actions[:, 0]
        elif isinstance(actions[0], th.Tensor):
            actions = th.cat(actions)
        else:
            actions = np.concatenate(actions)
        if isinstance(actions, np.ndarray):  # discrete
            return actions
        policy: Any = self._models[0].policy
        return policy.unscale_action(actions.cpu().numpy())  # as predict() of a squashing policy

    def _sample_actions(self) -> tuple[np.ndarray, np.ndarray]:
        """SB3's ``_sample_action`` for every agent: the env actions and the actions stored in the buffer."""
        model: Any = self._models[0]
        warm_up = self.num_timesteps < model.learning_starts
        assert self._last_policy_obs is not None
        if warm_up:
            actions = np.stack([agent.action_space.sample() for agent in self._models])
        else:
            actions = self._policy_actions(self._last_policy_obs, exploring=True)
        if isinstance(model.action_space, spaces.Box):
            scaled = model.policy.scale_action(actions)
            if model.action_noise is not None:
                scaled = np.clip(scaled + self._exploration_noise(), -1, 1)
            if not warm_up:
                scaled = self.update.behaviour(self._last_policy_obs, scaled)
            return model.policy.unscale_action(scaled), scaled
        if not warm_up:  # DQN's ε-greedy, ε from its schedule, one draw per agent
            explore = np.array([rng.random() < self._exploration_rate for rng in self._np_rngs])
            for index in np.flatnonzero(explore):
                actions[index] = self._models[index].action_space.sample()
        return actions, actions

    def _exploration_noise(self) -> np.ndarray:
        """
        Every agent's exploration noise of this step, each drawn from the agent's own stream: SB3's
        ``NormalActionNoise``, or a step of the agent's own Ornstein-Uhlenbeck process (SB3's
        ``OrnsteinUhlenbeckActionNoise.__call__``, with the model's μ, σ, θ, dt).

        :return: the noise, ``(S, action_dim)``
        """
        noise: Any = self._models[0].action_noise
        if not isinstance(noise, OrnsteinUhlenbeckActionNoise):
            return np.stack([rng.normal(noise._mu, noise._sigma) for rng in self._noise_rngs])
        for index, rng in enumerate(self._noise_rngs):
            previous = self._ou_states[index]
            # x_{t+1} = x_t + θ (μ - x_t) dt + σ √dt ε, ε ~ N(0, 1) per action dimension (the operations in SB3's order)
            self._ou_states[index] = (
                previous
                + noise._theta * (noise._mu - previous) * noise._dt
                + noise._sigma * np.sqrt(noise._dt) * rng.normal(size=noise._mu.shape)
            )
        return np.stack([state.astype(noise._dtype) for state in self._ou_states])

    @staticmethod
    def _ou_start(noise: OrnsteinUhlenbeckActionNoise) -> np.ndarray:
        """The state an Ornstein-Uhlenbeck process restarts from (SB3's ``reset``): ``initial_noise``, else 0."""
        return np.array(noise.initial_noise) if noise.initial_noise is not None else np.zeros_like(noise._mu)

    def _reset_noise(self, index: int) -> None:
        """SB3's ``action_noise.reset(indices=[i])`` at the end of agent i's episode: its OU process restarts."""
        if self._ou_states:
            noise: Any = self._models[0].action_noise
            self._ou_states[index] = self._ou_start(noise)

    # ----------------------------------------------------------------------------------------------------------------
    # Training

    @property
    def _exploration_rate(self) -> float:
        model: Any = self._models[0]
        return float(model.exploration_schedule(self._progress_remaining))

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool) -> BaseCallback:
        if isinstance(callback, list):
            callback = CallbackList(callback)
        if not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        if progress_bar:
            callback = CallbackList([callback, _ProgressBar()])
        callback.init_callback(self)  # type: ignore[arg-type]
        return callback

    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "MultiSeed",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> MultiSeed:
        """
        Train every agent for ``total_timesteps`` steps of its own env (so S × total_timesteps transitions in all).

        :param total_timesteps: steps per agent
        :param callback: SB3 callbacks, called once per step of the S envs (``self.num_timesteps`` counts steps per
            agent; ``self.locals["rewards"]`` etc. hold the S agents' values)
        :param log_interval: dump the logs every ``log_interval`` episodes per agent
        :param tb_log_name: the tensorboard run's name
        :param reset_num_timesteps: start the step count (and the envs) afresh
        :param progress_bar: show a progress bar (tqdm and rich)
        :return: this object
        """
        total_timesteps = check_int("total_timesteps", total_timesteps, 1)
        log_interval = check_int("log_interval", log_interval, 1)
        model: Any = self._models[0]
        if reset_num_timesteps or self._last_obs is None:
            if reset_num_timesteps:
                self.num_timesteps = 0
                self._episode_num = 0
            self._last_obs = np.concatenate([self._reset_env(agent) for agent in self._models])
            self._last_policy_obs = self._normalized(self._last_obs)
        self._total_timesteps = total_timesteps + (0 if reset_num_timesteps else self.num_timesteps)
        total_timesteps = self._total_timesteps  # the callbacks' locals, as SB3's _setup_learn leaves them
        self._progress_remaining = 1.0
        if not self._custom_logger:
            self._logger = configure_logger(self.verbose, self.tensorboard_log, tb_log_name, reset_num_timesteps)
        self._start_time = time.time_ns()
        self._start_steps = self.num_timesteps
        callback = self._init_callback(callback, progress_bar)
        # what SB3's learn() hands its callbacks (ProgressBarCallback reads total_timesteps)
        callback.on_training_start({"self": self, "total_timesteps": total_timesteps, "callback": callback}, globals())
        train_freq = model.train_freq.frequency
        while self.num_timesteps < self._total_timesteps:
            callback.on_rollout_start()
            for _ in range(train_freq):
                if not self._step(callback, log_interval):
                    callback.on_training_end()
                    return self
            callback.on_rollout_end()
            if self.num_timesteps > model.learning_starts:
                gradient_steps = model.gradient_steps if model.gradient_steps >= 0 else train_freq
                if gradient_steps > 0:
                    self._train(gradient_steps)
        callback.on_training_end()
        return self

    def _step(self, callback: BaseCallback, log_interval: int) -> bool:
        """One step of the S envs, the transitions stored; False when a callback stops training."""
        model: Any = self._models[0]
        assert self._last_obs is not None  # set by learn()
        actions, buffer_actions = self._sample_actions()
        step_obs, rewards, dones, infos = self.env.step(actions)
        new_obs = np.asarray(step_obs)  # a Box observation space: one array
        self.num_timesteps += 1
        policy_obs, policy_rewards = new_obs, rewards
        if self._normalizers is not None:
            self._update_statistics(new_obs, rewards, dones)
            policy_obs, policy_rewards = self._normalized(new_obs), self._normalized_rewards(rewards)
        # the names SB3's collect_rollouts hands its callbacks after env.step, for the S agents (with VecNormalize,
        # the observations and rewards its step returned: normalised)
        callback.update_locals(
            {
                "self": self,
                "actions": actions,
                "buffer_actions": buffer_actions,
                "new_obs": policy_obs,
                "rewards": policy_rewards,
                "dones": dones,
                "infos": infos,
            }
        )
        if not callback.on_step():
            return False
        self._check_finite("reward", rewards)
        self._check_finite("observation", new_obs)
        next_obs = new_obs.copy()
        for index, done in enumerate(dones):
            if done and infos[index].get("terminal_observation") is not None:
                next_obs[index] = infos[index]["terminal_observation"]
                self._check_finite("terminal observation", next_obs[index : index + 1], index)
        # raw observations and rewards, as SB3's _store_transition stores get_original_obs() and get_original_reward()
        self.replay_buffer.add(self._last_obs, next_obs, buffer_actions, rewards, dones, infos)
        self._last_obs, self._last_policy_obs = new_obs, policy_obs
        self._progress_remaining = 1.0 - self.num_timesteps / self._total_timesteps
        if isinstance(self.update, DQNUpdate):  # DQN's _on_step: the target network's schedule
            self._n_calls += 1
            if self._n_calls % max(model.target_update_interval, 1) == 0:
                self.update.update_target()
        for index, done in enumerate(dones):
            if done:
                self._reset_noise(index)
                episode = infos[index].get("episode")
                if episode is not None:
                    self.ep_info_buffers[index].append(episode)
                self._episode_num += 1
                if self._episode_num % (log_interval * self.n_agents) == 0:
                    self._dump_logs()
        return True

    def _reset_env(self, agent: BaseAlgorithm) -> np.ndarray:
        """Reset agent ``agent``'s env (through its VecNormalize, whose ``reset`` updates its statistics): the raw
        first observation, ``(1, *obs_shape)``."""
        env = agent.get_env()
        assert env is not None
        observation = env.reset()
        if isinstance(env, VecNormalize):
            return np.asarray(env.get_original_obs())
        return np.asarray(observation)

    def _normalized(self, observations: np.ndarray) -> np.ndarray:
        """Every agent's observation normalised with its own statistics (``VecNormalize.normalize_obs``)."""
        if self._normalizers is None:
            return observations
        return np.concatenate(
            [own.normalize_obs(observations[index : index + 1]) for index, own in enumerate(self._normalizers)]
        )

    def _normalized_rewards(self, rewards: np.ndarray) -> np.ndarray:
        """Every agent's reward normalised with its own statistics (``VecNormalize.normalize_reward``)."""
        if self._normalizers is None:
            return rewards
        return np.concatenate(
            [own.normalize_reward(rewards[index : index + 1]) for index, own in enumerate(self._normalizers)]
        )

    def _update_statistics(self, observations: np.ndarray, rewards: np.ndarray, dones: np.ndarray) -> None:
        """
        ``VecNormalize.step_wait`` of each agent's own one-env VecNormalize: agent i's running mean and variance of
        observations take agent i's new raw observation (the first of the next episode where one ended, as
        VecNormalize sees it), its return statistics agent i's discounted return, reset where its episode ended.
        """
        assert self._normalizers is not None
        for index, statistics in enumerate(self._normalizers):
            own = slice(index, index + 1)
            statistics.old_obs, statistics.old_reward = observations[own], rewards[own]
            if statistics.training and statistics.norm_obs:
                statistics.obs_rms.update(observations[own])
            if statistics.training:
                statistics._update_reward(rewards[own])
            statistics.returns[dones[own]] = 0

    def _check_finite(self, quantity: str, values: np.ndarray, index: int | None = None) -> None:
        """The divergence guard: a non-finite value of agent i stops every agent, naming agent i's seed."""
        values = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
        bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
        if bad.size:
            agent = int(bad[0]) if index is None else index
            value = float(values[bad[0]][~np.isfinite(values[bad[0]])][0])
            raise DivergenceError(
                f"{quantity} of the agent with seed {self.seeds[agent]} is {value} at step {self.num_timesteps}: "
                "its env (or a wrapper) returned it; every agent stopped before training on it",
                quantity,
                value,
                self.num_timesteps,
                env_index=agent,
            )

    def _train(self, gradient_steps: int) -> None:
        model: Any = self._models[0]
        learning_rate = self.update.set_learning_rates(self._progress_remaining)
        totals: dict[str, list[th.Tensor]] = {}
        for _ in range(gradient_steps):
            batch = self.replay_buffer.sample(model.batch_size, self._np_rngs, self._normalizers)
            for key, losses in self.update.gradient_step(batch, self._th_generators).items():
                totals.setdefault(key, []).append(losses)
        self.logger.record("train/learning_rate", learning_rate)
        self.logger.record("train/n_updates", self.update.n_updates, exclude="tensorboard")
        for key, values in totals.items():
            per_agent = th.stack(values).mean(dim=0).cpu().numpy()
            bad = np.flatnonzero(~np.isfinite(per_agent))
            if bad.size:
                raise DivergenceError(
                    f"train/{key} of the agent with seed {self.seeds[bad[0]]} is {per_agent[bad[0]]} at step "
                    f"{self.num_timesteps}: every agent stopped",
                    f"train/{key}",
                    float(per_agent[bad[0]]),
                    self.num_timesteps,
                    env_index=int(bad[0]),
                )
            self.logger.record(f"train/{key}", float(per_agent.mean()))

    def _dump_logs(self) -> None:
        elapsed = max((time.time_ns() - self._start_time) / 1e9, 1e-9)
        steps = self.num_timesteps - self._start_steps
        self.logger.record("time/episodes", self._episode_num, exclude="tensorboard")
        self.logger.record("time/fps", int(steps / elapsed), exclude="tensorboard")
        self.logger.record("time/agent_steps_per_second", int(steps * self.n_agents / elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        means = []
        for seed, buffer in zip(self.seeds, self.ep_info_buffers, strict=True):
            if buffer:
                mean = safe_mean([info["r"] for info in buffer])
                means.append(mean)
                self.logger.record(f"seed_{seed}/ep_rew_mean", mean)
                self.logger.record(f"seed_{seed}/ep_len_mean", safe_mean([info["l"] for info in buffer]))
        if means:
            self.logger.record("rollout/ep_rew_mean", float(np.mean(means)))
        self.logger.dump(step=self.num_timesteps)

    # ----------------------------------------------------------------------------------------------------------------
    # The agents as ordinary models; save and load

    @property
    def _n_updates(self) -> int:
        """Gradient steps made by each agent (SB3's counter, read by checkpoints)."""
        return self.update.n_updates

    def get_vec_normalize_env(self) -> None:
        """
        No single ``VecNormalize`` (SB3's API, read by checkpoints): each agent's statistics are its own, saved in
        the MultiSeed's file by :meth:`save` (and so in a checkpoint's ``model.zip``); an exported model's
        ``get_vec_normalize_env()`` is its agent's.
        """
        return None

    def save_replay_buffer(self, path: str | os.PathLike) -> None:
        """
        Save the stacked replay buffer (every agent's column), atomically.

        :param path: the file
        """
        with atomic_path(Path(path)) as temporary, open(temporary, "wb") as file:
            pickle.dump(self.replay_buffer, file)

    def load_replay_buffer(self, path: str | os.PathLike) -> None:
        """
        Load a replay buffer that :meth:`save_replay_buffer` wrote (the same number of agents and spaces).

        :param path: the file
        :raises ValueError: for a buffer of another shape
        """
        with open(path, "rb") as file:
            buffer = pickle.load(file)
        if (
            not isinstance(buffer, StackedReplayBuffer)
            or buffer.observations.shape[1:] != self.replay_buffer.observations.shape[1:]
        ):
            raise ValueError(f"path: {path} holds no replay buffer of these {self.n_agents} agents")
        self.replay_buffer = buffer

    def _streams(self) -> dict[str, Any]:
        """The agents' random streams (numpy generators' states; torch generators' states as lists of bytes)."""
        streams: dict[str, Any] = {
            "replay": [rng.bit_generator.state for rng in self._np_rngs],
            "noise": [rng.bit_generator.state for rng in self._noise_rngs],
            "torch": [generator.get_state().tolist() for generator in self._th_generators],
            "episode_num": self._episode_num,
            "n_calls": self._n_calls,
        }
        mixture = getattr(self.update, "mixture_rngs", None)
        if mixture is not None:
            streams["mixture"] = [rng.bit_generator.state for rng in mixture]
        if self._ou_states:  # each agent's Ornstein-Uhlenbeck state (JSON floats: exact)
            streams["ou"] = [{"state": state.tolist(), "dtype": state.dtype.str} for state in self._ou_states]
        return streams

    def _restore_streams(self, streams: dict[str, Any]) -> None:
        for rng, state in zip(self._np_rngs, streams["replay"], strict=True):
            rng.bit_generator.state = state
        for rng, state in zip(self._noise_rngs, streams["noise"], strict=True):
            rng.bit_generator.state = state
        for generator, state in zip(self._th_generators, streams["torch"], strict=True):
            generator.set_state(th.tensor(state, dtype=th.uint8))
        for rng, state in zip(getattr(self.update, "mixture_rngs", []), streams.get("mixture", []), strict=True):
            rng.bit_generator.state = state
        if self._ou_states and "ou" in streams:
            self._ou_states = [
                np.array(saved["state"], dtype=saved["dtype"]) for _, saved in zip(self._ou_states, streams["ou"], strict=True)
            ]
        self._episode_num = int(streams["episode_num"])
        self._n_calls = int(streams["n_calls"])

    def models(self) -> list[BaseAlgorithm]:
        """
        The S agents as ordinary models of ``algorithm`` (agent i's weights, optimizer states, step and update
        counts), each with its own env; they save, load and predict as agent i does.
        """
        for index, agent in enumerate(self._models):
            self.update.export(index, agent)
            if self._ou_states:  # the agent's own process, where it stands (SB3 saves noise_prev with the model)
                agent.action_noise = copy.copy(agent.action_noise)
                agent.action_noise.noise_prev = self._ou_states[index].copy()  # type: ignore[union-attr]
            agent.num_timesteps = self.num_timesteps
            if hasattr(agent, "_n_calls"):
                agent._n_calls = self._n_calls
        return list(self._models)

    def save(self, path: str | os.PathLike) -> Path:
        """
        Save every agent (one SB3 zip each, inside one zip, written atomically) with the seeds and the algorithm.

        :param path: the file (``.zip`` is appended when missing)
        :return: the path written
        """
        target = Path(path)
        if target.suffix != ".zip":
            target = target.with_name(target.name + ".zip")
        meta = {
            "algorithm": self.algorithm.__name__,
            "seeds": self.seeds,
            "env_id": self.env_id,
            "num_timesteps": self.num_timesteps,
            "normalize": self.normalize,
            "streams": self._streams(),
        }
        with atomic_path(target) as temporary, zipfile.ZipFile(temporary, "w") as archive:
            archive.writestr(ARCHIVE_META, json.dumps(meta, indent=2))
            for seed, agent in zip(self.seeds, self.models(), strict=True):
                buffer = io.BytesIO()
                agent.save(buffer)
                archive.writestr(f"seed_{seed}.zip", buffer.getvalue())
                if self.normalize is not None:  # what VecNormalize.save writes
                    archive.writestr(STATISTICS_ENTRY.format(seed=seed), pickle.dumps(self._statistics(agent)))
        return target

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        env: str | Callable[[], gym.Env] | None = None,
        device: th.device | str = "cpu",
        **env_settings: Any,
    ) -> MultiSeed:
        """
        Load what :meth:`save` wrote; every agent gets a fresh env of its own.

        :param path: the saved zip
        :param env: the env id or factory (default: the saved env id; required when a factory was used)
        :param device: where the stacked networks go
        :param env_settings: ``env_kwargs``, ``wrapper_class``, ``wrapper_kwargs`` as for the constructor
        :return: the MultiSeed, ready to ``learn`` on (its replay buffer empty) or to export its models
        """
        device = check_device(device)
        if env is not None:
            env = check_env(env)
        if not os.path.isfile(path):
            raise ValueError(f"path: no file {str(path)!r}")
        if not zipfile.is_zipfile(path):
            raise ValueError(f"path: {str(path)!r} is not a zip file that MultiSeed.save wrote")
        with zipfile.ZipFile(path) as archive:
            if ARCHIVE_META not in archive.namelist():
                raise ValueError(
                    f"path: {str(path)!r} holds no {ARCHIVE_META}: it is not a MultiSeed file (a single model loads "
                    "with its algorithm's load())"
                )
            meta = json.loads(archive.read(ARCHIVE_META))
            algorithm = {algo.__name__: algo for algo in UPDATES}.get(meta["algorithm"])
            if algorithm is None:
                raise ValueError(f"path: {path} holds {meta['algorithm']}, which MultiSeed does not stack")
            env = env if env is not None else meta["env_id"]
            if env is None:
                raise ValueError(f"env: {path} was trained on an env factory; pass it as env=")
            self = cls.__new__(cls)
            self.algorithm = algorithm
            self.seeds = check_seeds(meta["seeds"])
            self.env_id = env if isinstance(env, str) else None
            self._env_factory = env
            self._env_settings = {key: env_settings.get(key) for key in ("env_kwargs", "wrapper_class", "wrapper_kwargs")}
            self.tensorboard_log = None
            self.verbose = 0
            self.normalize = check_normalize(meta.get("normalize"))
            self._models = [
                algorithm.load(
                    io.BytesIO(archive.read(f"seed_{seed}.zip")),
                    env=self._agent_env(seed, self._saved_statistics(archive, seed, path)),
                    device=device,
                )
                for seed in self.seeds
            ]
        self.num_timesteps = int(meta["num_timesteps"])
        self._setup()
        if "streams" in meta:
            self._restore_streams(meta["streams"])
        return self

    def _saved_statistics(self, archive: zipfile.ZipFile, seed: int, path: str | os.PathLike) -> VecNormalize | None:
        """Agent ``seed``'s VecNormalize in a saved MultiSeed (None when it does not normalise)."""
        if self.normalize is None:
            return None
        entry = STATISTICS_ENTRY.format(seed=seed)
        if entry not in archive.namelist():
            raise ValueError(f"path: {str(path)!r} normalises observations but lacks the statistics of seed {seed} ({entry})")
        statistics = pickle.loads(archive.read(entry))
        if not isinstance(statistics, VecNormalize):
            raise ValueError(f"path: {str(path)!r}: {entry} holds a {type(statistics).__name__}, not VecNormalize statistics")
        return statistics
