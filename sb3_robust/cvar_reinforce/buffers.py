"""Whole-episode storage for episodic policy gradients (CVaRReinforce)."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.common.utils import obs_as_tensor


class EpisodeBatch(NamedTuple):
    """
    N complete episodes in the order of their starts, their steps concatenated (episode 0's steps first).

    ``observations`` (T, *obs_shape) (a dict of such tensors for Dict spaces), ``actions`` (T, *action_shape)
    (``(T,)`` for Discrete), ``episode_index`` (T,) the episode each step belongs to, ``returns`` (N,) the
    discounted returns Σ_t γ^t r_t, ``costs`` (N,) the discounted constraint costs Σ_t γ^t c_t, ``lengths`` (N,),
    ``crashed`` (N,) 1.0 / 0.0 / NaN (the final ``info["crash"]``, NaN where the env does not report it).
    """

    observations: PyTorchObs
    actions: th.Tensor
    episode_index: th.Tensor
    returns: th.Tensor
    costs: th.Tensor
    lengths: th.Tensor
    crashed: th.Tensor


class _OpenEpisode:
    __slots__ = ("actions", "cost", "crash", "discount", "length", "observations", "rank", "ret", "rewards")

    def __init__(self, rank: int = 0) -> None:
        self.rank = rank  # the episode's place in the order of starts
        self.crash = float("nan")
        self.observations: list[Any] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.ret = 0.0
        self.cost = 0.0
        self.discount = 1.0
        self.length = 0


class EpisodeBuffer:
    """
    Collects the first ``n_episodes`` episodes to *start* from a vectorised env, and holds them once all have ended.

    Episodes are ranked by their first step (ties, such as the first step of every env, by env index); the first
    ``n_episodes`` to start are kept, in that order, and the episodes that start later are played but not stored.
    Whether an episode is kept depends on the steps before its start only, never on its own length, so the batch is
    an unbiased sample of episodes for any number of envs (taking the first ``n_episodes`` to *end* would favour the
    short ones: the envs that play short episodes end more of them before the quota is reached).

    Rewards and costs are accumulated as discounted sums as they arrive; the steps (observation, action) are kept
    for the likelihood ratio ∇_θ log P_θ(ξ) = Σ_t ∇_θ log π_θ(a_t|s_t). A time-limit truncation ends an episode
    like a termination: the episode cost is the sum over the steps played.

    :param n_episodes: N, the episodes per update
    :param observation_space: Observation space
    :param action_space: Action space
    :param n_envs: Number of parallel environments
    :param gamma: the discount factor of the returns and costs
    :param device: the device of the tensors :meth:`get` returns
    """

    def __init__(
        self,
        n_episodes: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        n_envs: int,
        gamma: float,
        device: th.device | str = "cpu",
    ):
        self.n_episodes = n_episodes
        self.observation_space = observation_space
        self.action_space = action_space
        self.n_envs = n_envs
        self.gamma = gamma
        self.device = th.device(device)
        self.reset()

    def reset(self) -> None:
        """Forget every episode, complete or open; every env starts an episode at its next step."""
        self._ended: list[_OpenEpisode] = []
        self._started = 0
        self._open: list[_OpenEpisode | None] = [self._start() for _ in range(self.n_envs)]
        self._mid_episode = np.zeros(self.n_envs, dtype=bool)

    def _start(self) -> _OpenEpisode | None:
        """A new episode, kept if fewer than ``n_episodes`` have started (None: played, not stored)."""
        if self._started >= self.n_episodes:
            return None
        self._started += 1
        return _OpenEpisode(self._started - 1)

    @property
    def complete(self) -> list[_OpenEpisode]:
        """The kept episodes that have ended, in the order of their starts."""
        return sorted(self._ended, key=lambda episode: episode.rank)

    @property
    def crashed(self) -> list[float]:
        """The final ``info["crash"]`` of each complete episode (1.0 / 0.0, NaN where not reported), in start order."""
        return [episode.crash for episode in self.complete]

    @property
    def full(self) -> bool:
        """Whether the first ``n_episodes`` episodes to start have all ended."""
        return self._started >= self.n_episodes and all(episode is None for episode in self._open)

    @property
    def has_open_steps(self) -> bool:
        """Whether some env is in the middle of an episode (kept or not): the next collection must reset it."""
        return bool(self._mid_episode.any())

    def add(
        self,
        observations: np.ndarray | dict[str, np.ndarray],
        actions: np.ndarray,
        rewards: np.ndarray,
        costs: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """
        Add one step of every env; an env whose episode ends closes it and starts the next (kept while fewer than
        ``n_episodes`` have started, in env index order).

        :param observations: the observations the actions were taken in, (n_envs, *obs_shape) (or a dict)
        :param actions: the actions as sampled (before clipping to the bounds), (n_envs, *action_shape)
        :param rewards: (n_envs,)
        :param costs: the constraint costs of the step, (n_envs,)
        :param dones: (n_envs,)
        :param infos: the step infos
        """
        for env in range(self.n_envs):
            self._mid_episode[env] = not dones[env]
            episode = self._open[env]
            if episode is None:  # started after the quota: played, not stored
                if dones[env]:
                    self._open[env] = self._start()
                continue
            if isinstance(observations, dict):
                episode.observations.append({key: np.array(value[env]) for key, value in observations.items()})
            else:
                episode.observations.append(np.array(observations[env]))
            episode.actions.append(np.array(actions[env]))
            episode.rewards.append(float(rewards[env]))
            episode.ret += episode.discount * float(rewards[env])
            episode.cost += episode.discount * float(costs[env])
            episode.discount *= self.gamma
            episode.length += 1
            if dones[env]:
                crash = infos[env].get("crash")
                episode.crash = float("nan") if crash is None else float(bool(crash))
                self._ended.append(episode)
                self._open[env] = self._start()

    def get(self) -> EpisodeBatch:
        """
        The complete episodes as tensors.

        :return: the batch
        :raises ValueError: if no episode has ended
        """
        episodes = self.complete
        if not episodes:
            raise ValueError("the buffer holds no complete episode")
        steps = [obs for episode in episodes for obs in episode.observations]
        if isinstance(self.observation_space, spaces.Dict):
            observations: Any = {key: np.stack([obs[key] for obs in steps]) for key in self.observation_space.spaces}
        else:
            observations = np.stack(steps)
        actions = np.stack([action for episode in episodes for action in episode.actions])
        if isinstance(self.action_space, spaces.Discrete):
            actions = actions.reshape(-1)  # (T,): the Categorical's log_prob takes the action indices
        lengths = np.array([episode.length for episode in episodes])

        def as_tensor(values: Any, dtype: th.dtype) -> th.Tensor:
            return th.as_tensor(np.asarray(values), dtype=dtype, device=self.device)

        return EpisodeBatch(
            observations=obs_as_tensor(observations, self.device),
            actions=th.as_tensor(actions, device=self.device),
            episode_index=as_tensor(np.repeat(np.arange(len(lengths)), lengths), th.long),
            returns=as_tensor([episode.ret for episode in episodes], th.float64),
            costs=as_tensor([episode.cost for episode in episodes], th.float64),
            lengths=as_tensor(lengths, th.long),
            crashed=as_tensor([episode.crash for episode in episodes], th.float64),
        )


__all__ = ["EpisodeBatch", "EpisodeBuffer"]
