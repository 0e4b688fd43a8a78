"""
The worst-fraction replay buffer of RobustDQN: EPOpt's CVaR over model parameters (Rajeswaran, Ghotra, Ravindran &
Levine, "EPOpt: Learning Robust Neural Network Policies Using Model Ensembles", ICLR 2017), adapted to replay.
"""

import math
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from sb3_robust.common.checks import check_float, check_int
from sb3_robust.common.utils import reselect_replay_buffer


def check_worst_fraction(worst_fraction: Any, n_episodes: Any) -> tuple[float, int]:
    """
    The worst-fraction settings: ε ∈ (0, 1] and the number N ≥ 1 of episodes ranked together.

    :param worst_fraction: ε, the fraction of the episodes kept
    :param n_episodes: N
    :return: ``(ε, N)`` as Python numbers
    :raises TypeError: for a value of the wrong kind
    :raises ValueError: for a value out of range
    """
    return check_float("worst_fraction", worst_fraction, 0.0, 1.0, low_open=True), check_int(
        "worst_fraction_episodes", n_episodes, 1
    )


def n_admitted(worst_fraction: float, n_episodes: int) -> int:
    """
    How many of N ranked episodes are admitted: ⌈ε·N⌉ (at least one), as EPOpt keeps the ε-percentile.

    A relative tolerance of 1e-9 keeps ε·N = 3.0000000000000004 (0.3 · 10 in floating point) at 3.

    :param worst_fraction: ε
    :param n_episodes: N
    :return: the number of episodes admitted per round
    """
    return max(1, min(n_episodes, math.ceil(worst_fraction * n_episodes * (1 - 1e-9))))


def worst_episodes(returns: list[float] | np.ndarray, k: int) -> list[int]:
    """
    Indices of the ``k`` lowest returns, ties broken by order (the earlier episode first): a stable sort.

    :param returns: the episodes' returns, in the order they finished
    :param k: how many to keep
    :return: their indices, in the order they finished
    """
    order = np.argsort(np.asarray(returns, dtype=np.float64), kind="stable")
    return sorted(int(index) for index in order[:k])


class WorstFractionReplayBuffer(ReplayBuffer):
    """
    A replay buffer that admits only the worst-return episodes: EPOpt's CVaR over model parameters adapted to
    off-policy learning.

    EPOpt (Rajeswaran et al. 2017, Algorithm 1) samples N model parameters, one per episode, and trains on the
    ε-percentile of the episodes with the lowest return: the CVaR at level ε of the return over the parameter
    distribution. Here each transition is staged with its episode; when N episodes have finished (from any of the
    envs, in the order they finish) they are ranked by their (undiscounted) return, and the ⌈ε·N⌉ lowest ones, ties
    broken by order, are copied into the replay memory; the others are dropped. ε = 1 admits every episode (plain
    domain randomisation, delayed by a round: RobustDQN then uses SB3's ReplayBuffer instead). The parameters are
    drawn by the env (e.g. :class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` with ``scale_ranges``).

    The replay memory holds single transitions (SB3's layout with one env), so ``buffer_size`` is the number of
    transitions kept whatever the number of envs. Staged transitions are plain copies (memory: up to N episodes).

    Counters (kept when the buffer is saved): ``n_transitions_added`` (every transition given to :meth:`add`),
    ``n_episodes_ranked``, ``n_transitions_ranked`` (of the finished, ranked episodes), ``n_episodes_admitted`` and
    ``n_transitions_admitted``; :attr:`admitted_fraction` is admitted / ranked transitions. While :attr:`admit_all`
    is set every finished episode is admitted (EPOpt's warm start, Rajeswaran et al. 2017, Algorithm 1: ε = 1 in the
    first iterations).

    :param buffer_size: Max number of transitions in the replay memory
    :param observation_space: Observation space
    :param action_space: Action space
    :param device: PyTorch device
    :param n_envs: Number of parallel environments (each stages its own episode)
    :param optimize_memory_usage: as SB3's ReplayBuffer
    :param handle_timeout_termination: as SB3's ReplayBuffer (a time-limit truncation is not terminal)
    :param worst_fraction: ε ∈ (0, 1], the fraction of the episodes admitted
    :param n_episodes: N ≥ 1, the episodes ranked together
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        worst_fraction: float = 0.1,
        n_episodes: int = 10,
    ) -> None:
        self.worst_fraction, self.n_episodes = check_worst_fraction(worst_fraction, n_episodes)
        # One transition per row: admitted episodes come from one env each
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=1,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.n_envs_staged = n_envs
        #: admit every episode of a round (EPOpt's warm start: RobustDQN sets it before ``worst_fraction_start``)
        self.admit_all = False
        #: per env, the transitions of its episode so far: (obs, next_obs, action, reward, done, info)
        self.staged: list[list[tuple[Any, ...]]] = [[] for _ in range(n_envs)]
        #: the finished episodes of the current round, in the order they finished
        self.finished: list[list[tuple[Any, ...]]] = []
        self.n_transitions_added = 0
        self.n_episodes_ranked = 0
        self.n_transitions_ranked = 0
        self.n_episodes_admitted = 0
        self.n_transitions_admitted = 0

    @property
    def admitted_fraction(self) -> float:
        """Admitted transitions over the transitions of the ranked episodes (NaN before the first round)."""
        return self.n_transitions_admitted / self.n_transitions_ranked if self.n_transitions_ranked else math.nan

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
        Stage one transition per env; rank a round when its N-th episode finishes.

        :param obs: observations, shape ``(n_envs, *obs_shape)``
        :param next_obs: next observations, shape ``(n_envs, *obs_shape)``
        :param action: actions, shape (n_envs, ...)
        :param reward: rewards, shape (n_envs,)
        :param done: episode ends (terminated or truncated), shape (n_envs,)
        :param infos: the envs' infos (``TimeLimit.truncated`` marks a time-out)
        """
        action = np.asarray(action).reshape((self.n_envs_staged, self.action_dim))
        obs = np.asarray(obs).reshape((self.n_envs_staged, *self.obs_shape))
        next_obs = np.asarray(next_obs).reshape((self.n_envs_staged, *self.obs_shape))
        for env_index in range(self.n_envs_staged):
            transition = (
                obs[env_index].copy(),
                next_obs[env_index].copy(),
                action[env_index].copy(),
                float(reward[env_index]),
                bool(done[env_index]),
                {"TimeLimit.truncated": bool(infos[env_index].get("TimeLimit.truncated", False))},
            )
            self.staged[env_index].append(transition)
            self.n_transitions_added += 1
            if transition[4]:
                self.finished.append(self.staged[env_index])
                self.staged[env_index] = []
                if len(self.finished) == self.n_episodes:
                    self._rank_round()

    def _rank_round(self) -> None:
        """Admit the ⌈ε·N⌉ lowest-return episodes of the round into the replay memory, drop the others."""
        returns = [sum(transition[3] for transition in episode) for episode in self.finished]
        k = len(returns) if self.admit_all else n_admitted(self.worst_fraction, self.n_episodes)
        for index in worst_episodes(returns, k):
            for obs, next_obs, action, reward, done, info in self.finished[index]:
                super().add(obs[None], next_obs[None], action[None], np.array([reward]), np.array([done]), [info])
            self.n_episodes_admitted += 1
            self.n_transitions_admitted += len(self.finished[index])
        self.n_episodes_ranked += len(self.finished)
        self.n_transitions_ranked += sum(len(episode) for episode in self.finished)
        self.finished = []

    def discard_partial_episodes(self) -> None:
        """Drop the episodes that have not finished (the envs were reset): the finished ones stay in the round."""
        self.staged = [[] for _ in range(self.n_envs_staged)]


def select_replay_buffer(model: Any) -> None:
    """
    The replay buffer of a RobustDQN model, chosen in its ``_setup_model`` (after ``load()`` too, so that overrides
    of ``worst_fraction``, ``n_steps`` and ``gamma`` reach the buffer): the :class:`WorstFractionReplayBuffer` with
    the model's ε and N when ``worst_fraction < 1``; otherwise SB3's choice (SB3 saved the class it picked, and the
    n-step buffer's n and γ: :func:`~sb3_robust.common.utils.reselect_replay_buffer` lets it pick again).

    :param model: the RobustDQN model, before ``OffPolicyAlgorithm._setup_model`` builds its buffer
    :raises ValueError: for ``worst_fraction < 1`` with another buffer class
    :raises TypeError: for ``worst_fraction < 1`` with Dict observations
    """
    reselect_replay_buffer(model)
    buffer_class = model.replay_buffer_class
    ours = isinstance(buffer_class, type) and issubclass(buffer_class, WorstFractionReplayBuffer)
    if model.worst_fraction < 1.0:
        if buffer_class not in (None, ReplayBuffer) and not ours:
            raise ValueError(
                f"worst_fraction={model.worst_fraction} needs the WorstFractionReplayBuffer (or a subclass), got "
                f"replay_buffer_class={buffer_class!r}: use worst_fraction=1 with another buffer"
            )
        if isinstance(model.observation_space, spaces.Dict):
            raise TypeError(
                f"worst_fraction={model.worst_fraction} stages episodes in a buffer for Box or Discrete "
                f"observations, got observation_space={model.observation_space}"
            )
        model.replay_buffer_class = buffer_class if ours else WorstFractionReplayBuffer
        model.replay_buffer_kwargs.update(worst_fraction=model.worst_fraction, n_episodes=model.worst_fraction_episodes)
    elif ours and buffer_class is WorstFractionReplayBuffer:
        # worst_fraction = 1 (e.g. a load() override): every episode is admitted, with no staging
        model.replay_buffer_class = None
        for key in ("worst_fraction", "n_episodes"):
            model.replay_buffer_kwargs.pop(key, None)


__all__ = ["WorstFractionReplayBuffer", "check_worst_fraction", "n_admitted", "select_replay_buffer", "worst_episodes"]
