"""One replay buffer for S agents: column i holds agent i's transitions and only agent i samples it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_action_dim, get_obs_shape
from stable_baselines3.common.vec_env import VecNormalize


class StackedSamples(NamedTuple):
    """One batch per agent, stacked: ``(S, B, ...)``; rewards and dones ``(S, B, 1)`` (SB3's ``ReplayBufferSamples``)."""

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    dones: th.Tensor
    rewards: th.Tensor

    def agent(self, index: int) -> StackedSamples:
        """
        Agent ``index``'s batch, with a leading axis of one.

        :param index: the agent
        :return: its samples, ``(1, B, ...)``
        """
        return StackedSamples(*(tensor[index : index + 1] for tensor in self))


def _normalized(statistics: VecNormalize, observations: np.ndarray) -> np.ndarray:
    """``statistics.normalize_obs`` of a Box observation batch (an array, not a dict)."""
    normalized = statistics.normalize_obs(observations)
    assert isinstance(normalized, np.ndarray)  # MultiSeed takes Box observation spaces
    return normalized


class StackedReplayBuffer:
    """
    SB3's ``ReplayBuffer`` with one column per agent (its ``n_envs`` axis): the same layout, dtypes and timeout
    handling (a transition cut by a time limit keeps its bootstrap: ``done * (1 - timeout)``), and a ``sample`` that
    draws agent i's rows from agent i's own generator, so that the agents never read each other's experience. It
    holds raw observations and rewards; with VecNormalize statistics, agent i's batch is normalised with agent i's
    when sampled (SB3's ``ReplayBuffer.sample(batch_size, env=vec_normalize)``).

    :param buffer_size: transitions kept per agent
    :param observation_space: the agents' observation space (a ``Box`` or ``Discrete``)
    :param action_space: the agents' action space
    :param n_agents: S
    :param device: where the samples go
    :param handle_timeout_termination: bootstrap through time-limit ends, as SB3 does by default
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        n_agents: int,
        device: th.device | str = "cpu",
        handle_timeout_termination: bool = True,
    ):
        self.buffer_size = buffer_size
        self.n_agents = n_agents
        self.device = th.device(device)
        self.handle_timeout_termination = handle_timeout_termination
        obs_shape = get_obs_shape(observation_space)
        action_dtype = action_space.dtype
        if action_dtype == np.float64:  # as SB3's ReplayBuffer._maybe_cast_dtype
            action_dtype = np.dtype(np.float32)
        self.observations = np.zeros((buffer_size, n_agents, *obs_shape), dtype=observation_space.dtype)
        self.next_observations = np.zeros_like(self.observations)
        self.actions = np.zeros((buffer_size, n_agents, get_action_dim(action_space)), dtype=action_dtype)
        self.rewards = np.zeros((buffer_size, n_agents), dtype=np.float32)
        self.dones = np.zeros((buffer_size, n_agents), dtype=np.float32)
        self.timeouts = np.zeros((buffer_size, n_agents), dtype=np.float32)
        self.pos = 0
        self.full = False

    def size(self) -> int:
        """Transitions stored per agent."""
        return self.buffer_size if self.full else self.pos

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """
        Store one transition of every agent (row ``pos``, agent i in column i).

        :param obs: the observations, ``(S, *obs_shape)``
        :param next_obs: the next observations (the terminal observation where an episode ended)
        :param action: the actions as stored (scaled to [-1, 1] for a Box space)
        :param reward: the rewards, ``(S,)``
        :param done: whether each agent's episode ended, ``(S,)``
        :param infos: the VecEnv's infos (``TimeLimit.truncated`` marks a time-limit end)
        """
        self.observations[self.pos] = np.array(obs).reshape(self.observations.shape[1:])
        self.next_observations[self.pos] = np.array(next_obs).reshape(self.next_observations.shape[1:])
        self.actions[self.pos] = np.array(action).reshape(self.actions.shape[1:])
        self.rewards[self.pos] = np.array(reward)
        self.dones[self.pos] = np.array(done)
        if self.handle_timeout_termination:
            self.timeouts[self.pos] = np.array([info.get("TimeLimit.truncated", False) for info in infos])
        self.pos += 1
        if self.pos == self.buffer_size:
            self.full = True
            self.pos = 0

    def rows(self, batch_size: int, generators: list[np.random.Generator]) -> np.ndarray:
        """
        The rows each agent samples: agent i's drawn uniformly from its own generator.

        :param batch_size: rows per agent
        :param generators: one numpy generator per agent
        :return: the rows, ``(S, B)``
        """
        upper = self.size()
        return np.stack([generator.integers(0, upper, size=batch_size) for generator in generators])

    def get(self, rows: np.ndarray, normalizers: Sequence[VecNormalize] | None = None) -> StackedSamples:
        """
        The transitions at ``rows`` as stacked tensors.

        :param rows: ``(S, B)``: agent i's rows, read in its own column
        :param normalizers: one VecNormalize per agent: agent i's observations, next observations and rewards are
            normalised with ``normalizers[i]`` (``normalize_obs``, ``normalize_reward``: SB3's ``_get_samples`` with
            ``env``); None: raw
        :return: the samples, ``(S, B, ...)``
        """
        agents = np.arange(self.n_agents)[:, None]
        observations = self.observations[rows, agents]  # (S, B, *obs_shape)
        next_observations = self.next_observations[rows, agents]
        rewards = self.rewards[rows, agents][..., None]  # (S, B, 1)
        if normalizers is not None:
            observations = np.stack([_normalized(own, obs) for own, obs in zip(normalizers, observations, strict=True)])
            next_observations = np.stack(
                [_normalized(own, obs) for own, obs in zip(normalizers, next_observations, strict=True)]
            )
            rewards = np.stack([own.normalize_reward(reward) for own, reward in zip(normalizers, rewards, strict=True)])
        dones = self.dones[rows, agents] * (1 - self.timeouts[rows, agents])
        return StackedSamples(
            observations=th.as_tensor(observations, device=self.device),
            actions=th.as_tensor(self.actions[rows, agents], device=self.device),
            next_observations=th.as_tensor(next_observations, device=self.device),
            dones=th.as_tensor(dones[..., None], device=self.device),
            rewards=th.as_tensor(rewards, device=self.device),
        )

    def sample(
        self, batch_size: int, generators: list[np.random.Generator], normalizers: Sequence[VecNormalize] | None = None
    ) -> StackedSamples:
        """
        ``batch_size`` transitions per agent, agent i's rows drawn from ``generators[i]``.

        :param batch_size: transitions per agent
        :param generators: one numpy generator per agent
        :param normalizers: one VecNormalize per agent, whose statistics normalise its batch (see :meth:`get`)
        :return: the samples, ``(S, B, ...)``
        """
        return self.get(self.rows(batch_size, generators), normalizers)
