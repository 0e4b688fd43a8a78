"""
The augmented MDP of the CVaR actor-critic (Chow, Ghavamzadeh, Janson & Pavone, "Risk-Constrained Reinforcement
Learning with Percentile Risk Criteria", JMLR 2018, §5): the state (s, x) carries the remaining cost budget x.
:class:`BudgetVecEnv` for training (and evaluating a VecEnv), :class:`BudgetWrapper` for one Gymnasium env.
"""

from __future__ import annotations

from collections import deque
from typing import Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sb3_robust.cvar_reinforce.lagrangian import step_costs_from_info

#: how many episode starts s_0 the ν step averages the critic over
INITIAL_STATES = 256


def augmented_space(space: spaces.Space) -> spaces.Box:
    """
    The observation space of (s, x): ``space`` with one unbounded dimension appended.

    :param space: the env's observation space
    :return: the augmented space
    :raises TypeError: unless ``space`` is a flat ``Box``
    """
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise TypeError(f"the augmented state (s, x) needs flat Box observations, got env.observation_space={space}")
    low = np.append(space.low, -np.inf).astype(np.float32)
    high = np.append(space.high, np.inf).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


class BudgetVecEnv(VecEnvWrapper):
    """
    The augmented MDP of the CVaR actor-critic: every observation gets the remaining cost budget x appended, and the
    rewards become the augmented MDP's (negated) costs: the objective's plus the constraint's terminal cost.

    With c_t the step's constraint cost in the scaled units (``reward_scale`` times the negated reward, or times
    ``info[cost_info_key]``): x_0 = ν at each episode start and x_{t+1} = (x_t − c_t)/γ, so that γ^T x_T = ν − D with
    D = Σ_t γ^t c_t the episode's discounted constraint cost. The reward of step t is the objective's, ``reward_scale``
    times the env's reward r_t (J = −Σ_t γ^t r_t: the reward is kept when the constraint cost comes from an ``info``
    key), and the last step of an episode also gets −γ λ (−x_T)⁺/(1 − α), the paper's terminal cost
    λ(−x_T)⁺/(1 − α) one step later: the discounted return is then −(J + λ(D − ν)⁺/(1 − α)), the negated Lagrangian
    term of one episode. A time-limit truncation ends the episode like a termination (the cost bound is over the
    episode as played): ``TimeLimit.truncated`` is cleared so that SB3 does not bootstrap it. (x grows as γ^−t while
    the budget is not spent: γ^−T times the scaled costs must stay within float32's range.)

    With ``shape_rewards=False`` the rewards are left as they are (for evaluation: x still follows the costs).

    :param venv: the vectorised env; its observations must be flat ``Box`` spaces
    :param gamma: γ of the cost and of x's update, in (0, 1]
    :param confidence: α, the CVaR's confidence level
    :param reward_scale: c > 0, the scale of the costs
    :param cost_info_key: the ``info`` key of each step's cost (None: the negated reward)
    :param shape_rewards: whether to replace the rewards by the augmented MDP's
    """

    def __init__(
        self,
        venv: VecEnv,
        gamma: float,
        confidence: float,
        reward_scale: float = 1.0,
        cost_info_key: str | None = None,
        shape_rewards: bool = True,
    ):
        super().__init__(venv, observation_space=augmented_space(venv.observation_space))
        self.gamma, self.confidence, self.reward_scale = gamma, confidence, reward_scale
        self.cost_info_key = cost_info_key
        self.shape_rewards = shape_rewards
        #: ν (scaled units) and λ: set by the algorithm before each rollout
        self.nu, self.lagrange_multiplier = 0.0, 0.0
        self.budget = np.zeros(self.num_envs)
        self._cost = np.zeros(self.num_envs)  # D so far, scaled
        self._discount = np.ones(self.num_envs)  # γ^t
        self._start_nu = np.zeros(self.num_envs)  # ν at each episode's start
        #: raw first observations of recent episodes (the s_0 of the ν step)
        self.initial_observations: deque[np.ndarray] = deque(maxlen=INITIAL_STATES)
        #: per finished episode: (D, (D − ν)⁺), scaled; the algorithm empties it after each update (not kept when
        #: ``shape_rewards`` is False: an evaluation env has no algorithm to empty it)
        self.finished: list[tuple[float, float]] = []

    def _augment(self, observations: np.ndarray, budget: np.ndarray) -> np.ndarray:
        return np.concatenate([observations, budget[:, None]], axis=1).astype(np.float32)  # (n_envs, obs_dim + 1)

    def _start(self, env: int, observation: np.ndarray) -> None:
        self.budget[env] = self._start_nu[env] = self.nu
        self._cost[env], self._discount[env] = 0.0, 1.0
        self.initial_observations.append(np.array(observation, dtype=np.float32))

    def reset(self) -> VecEnvObs:
        """
        Reset every env; each episode starts with the budget x_0 = ν.

        :return: the augmented first observations
        """
        observations = cast(np.ndarray, self.venv.reset())  # flat Box observations (checked in __init__)
        for env in range(self.num_envs):
            self._start(env, observations[env])
        return self._augment(observations, self.budget)  # type: ignore[arg-type]

    def step_wait(self) -> VecEnvStepReturn:
        """
        Step every env, update the budgets, add the terminal cost at the episodes' ends.

        :return: augmented observations, rewards, dones, infos
        """
        obs, rewards, dones, infos = self.venv.step_wait()
        observations = cast(np.ndarray, obs)  # flat Box observations (checked in __init__)
        if self.cost_info_key is None:
            costs = -np.asarray(rewards, dtype=np.float64)
        else:
            costs = step_costs_from_info(infos, self.cost_info_key)
        costs = self.reward_scale * costs  # c_t, the constraint's cost, scaled
        self._cost += self._discount * costs
        self._discount *= self.gamma
        budget = (self.budget - costs) / self.gamma  # x_{t+1} = (x_t − c_t)/γ
        shaped = self.reward_scale * np.asarray(rewards, dtype=np.float64)  # −(the objective's cost), scaled
        for env in map(int, np.flatnonzero(dones)):
            # the terminal cost λ(−x_T)⁺/(1 − α) at T, one step after the last action: γ times it on that step
            excess = max(self._cost[env] - self._start_nu[env], 0.0)  # (D − ν)⁺ = γ^T (−x_T)⁺
            shaped[env] -= self.gamma * self.lagrange_multiplier * max(-budget[env], 0.0) / (1.0 - self.confidence)
            if self.shape_rewards:  # training: the algorithm empties it after each update
                self.finished.append((float(self._cost[env]), excess))
            info = infos[env]
            if "terminal_observation" in info:
                info["terminal_observation"] = self._augment(info["terminal_observation"][None], budget[env : env + 1])[0]
            info["TimeLimit.truncated"] = False  # the episode ended: no bootstrap
            self._start(env, observations[env])  # the VecEnv has reset it
            budget[env] = self.budget[env]
        self.budget = budget
        out_rewards = shaped.astype(np.float32) if self.shape_rewards else rewards
        return self._augment(observations, self.budget), out_rewards, dones, infos  # type: ignore[arg-type]


class BudgetWrapper(gym.Wrapper):
    """
    One Gymnasium env as the CVaR actor-critic's policy sees it: every observation gets the remaining cost budget x
    appended, x_0 = ν at each reset and x_{t+1} = (x_t − c_t)/γ, with c_t the step's constraint cost in the scaled
    units (``reward_scale`` times the negated reward, or times ``info[cost_info_key]``). The rewards are the env's:
    this is :class:`BudgetVecEnv` with ``shape_rewards=False``, for evaluators that play one Gymnasium env
    (:func:`~sb3_robust.evaluation.evaluate_robustness`). Build it with
    :meth:`~sb3_robust.cvar_ac.CVaRActorCritic.wrap_env`, which takes ν, γ, the scale and the cost key from the
    model.

    Example:

    >>> import gymnasium as gym
    >>> env = BudgetWrapper(gym.make("CartPole-v1"), nu=2.0, gamma=0.5)
    >>> obs, _ = env.reset(seed=0)
    >>> float(obs[-1])
    2.0
    >>> obs, reward, *_ = env.step(0)
    >>> float(obs[-1]), reward  # x_1 = (2 − (−1)) / 0.5: CartPole's reward +1 is a cost of −1
    (6.0, 1.0)

    :param env: the env; its observations must be a flat ``Box``
    :param nu: ν, the budget at each episode's start, in the scaled units
    :param gamma: γ of x's update, in (0, 1]
    :param reward_scale: c > 0, the scale of the costs
    :param cost_info_key: the ``info`` key of each step's cost (None: the negated reward)
    :raises TypeError: unless the observations are a flat ``Box``
    """

    def __init__(
        self, env: gym.Env, nu: float, gamma: float, reward_scale: float = 1.0, cost_info_key: str | None = None
    ) -> None:
        super().__init__(env)
        self.observation_space = augmented_space(env.observation_space)
        self.nu, self.gamma, self.reward_scale, self.cost_info_key = nu, gamma, reward_scale, cost_info_key
        self.budget = nu

    def _augment(self, observation: Any) -> np.ndarray:
        return np.append(np.asarray(observation, dtype=np.float32), np.float32(self.budget))  # (obs_dim + 1,)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """
        Reset the env; the episode starts with the budget x_0 = ν.

        :param seed: the seed of the env's reset
        :param options: the options of the env's reset
        :return: the augmented first observation and the info
        """
        observation, info = self.env.reset(seed=seed, options=options)
        self.budget = self.nu
        return self._augment(observation), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """
        Step the env and the budget x' = (x − c)/γ.

        :param action: the action
        :return: the augmented observation, the env's reward, terminated, truncated, info
        """
        observation, reward, terminated, truncated, info = self.env.step(action)
        cost = -float(reward) if self.cost_info_key is None else float(step_costs_from_info([info], self.cost_info_key)[0])
        self.budget = (self.budget - self.reward_scale * cost) / self.gamma
        return self._augment(observation), reward, terminated, truncated, info


__all__ = ["INITIAL_STATES", "BudgetVecEnv", "BudgetWrapper", "augmented_space"]
