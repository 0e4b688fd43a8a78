"""Test-time action noise of Tessler et al. (2019): replace the agent's action by a random one with probability p."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_robust.common.checks import check_probability


class ActionPerturbationWrapper(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """
    Action perturbation: with probability ``p`` the agent's action is replaced by a uniform random action.

    The probabilistic-robustness test protocol of Tessler, Efroni and Mannor (ICML 2019, "Action Robust
    Reinforcement Learning and Applications in Continuous Control"), evaluated on a grid of ``p`` values:
    at each step, independently, the executed action is ``U[low, high]`` of the ``Box`` action space with
    probability ``p`` and the agent's action otherwise. ``info["action_perturbed"]`` says which happened.

    The coin and the random action come from the wrapper's own generator, seeded by ``reset(seed=...)``
    (independently of the environment's generator); one coin is drawn per step whatever ``p``, so runs with
    different ``p`` and the same seed share their coin sequence.

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> from sb3_robust.wrappers import ActionPerturbationWrapper
        >>> env = ActionPerturbationWrapper(gym.make("InvertedPendulum-v5"), p=1.0)
        >>> _ = env.reset(seed=0)
        >>> _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
        >>> info["action_perturbed"]
        True
        >>> env.close()

    Change logs:
        v0.1.0 - Initially added

    :param env: Environment with a bounded ``Box`` action space
    :param p: Probability of replacing the action, a real number in ``[0, 1]``
    :raises TypeError: If ``p`` is not a real number (booleans and strings included) or the action space is not a ``Box``
    :raises ValueError: If ``p`` is not in ``[0, 1]`` (NaN included) or the action space is unbounded
    """

    def __init__(self, env: gym.Env, p: float) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, p=p)
        gym.ActionWrapper.__init__(self, env)
        p = check_probability("p", p)
        if not isinstance(env.action_space, spaces.Box):
            raise TypeError(f"ActionPerturbationWrapper needs a Box action space, got {env.action_space}")
        if not env.action_space.is_bounded():
            raise ValueError(f"ActionPerturbationWrapper needs a bounded action space, got {env.action_space}")
        self.p = p
        self._rng = np.random.default_rng()
        self._perturbed = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """
        Reset the environment; a seed also seeds the wrapper's generator (through a derived seed).

        :param seed: Seed for the environment and the wrapper
        :param options: Passed to the environment
        :return: The environment's first observation and info
        """
        if seed is not None:
            self._rng = np.random.default_rng([seed, 0x7E55])  # derived stream, independent of the env's
        return self.env.reset(seed=seed, options=options)

    def action(self, action: Any) -> np.ndarray:
        """
        With probability ``p`` return a uniform random action, else the agent's action.

        :param action: The agent's action
        :return: The action to execute
        """
        space = self.action_space
        self._perturbed = bool(self._rng.random() < self.p)
        if self._perturbed:
            return self._rng.uniform(space.low, space.high).astype(space.dtype)
        return action

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """
        Step with the (possibly replaced) action and record ``info["action_perturbed"]``.

        :param action: The agent's action
        :return: The environment's transition with ``info["action_perturbed"]``
        """
        obs, reward, terminated, truncated, info = super().step(action)
        info["action_perturbed"] = self._perturbed
        return obs, reward, terminated, truncated, info
