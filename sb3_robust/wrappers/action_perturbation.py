"""Test-time action noise of Tessler et al. (2019): replace the agent's action by a random one with probability p
(PR-style), or mix it with a random one (NR-style)."""

from __future__ import annotations

from typing import Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_robust.common.checks import check_choice, check_probability
from sb3_robust.envs.actions import check_action

#: ``"probabilistic"``: with probability p a uniform random action replaces the agent's (PR-MDP style);
#: ``"noisy"``: the executed action is (1 − p)·a + p·u with u uniform (NR-MDP style).
PERTURBATION_MODES: tuple[str, ...] = ("probabilistic", "noisy")


class ActionPerturbationWrapper(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """
    Action perturbation: the agent's action is replaced by (PR) or mixed with (NR) a uniform random action.

    The robustness test protocols of Tessler, Efroni and Mannor (ICML 2019, "Action Robust Reinforcement Learning
    and Applications in Continuous Control"), evaluated on a grid of ``p`` values, the two action-robust MDPs:

    - ``mode="probabilistic"`` (PR-MDP): at each step, independently, the executed action is a uniform random
      action (``U[low, high]`` of a ``Box`` space, a uniform choice of a ``Discrete`` one) with probability ``p``
      and the agent's action otherwise. ``info["action_perturbed"]`` says which happened.
    - ``mode="noisy"`` (NR-MDP): the executed action is ``(1 − p)·a + p·u`` with ``u ~ U[low, high]``
      (``Box`` spaces only); ``info["action_perturbed"]`` is ``p > 0``.

    The agent's action is checked whatever ``p`` (``p = 0`` included) and whether or not it is replaced: a ``Box``
    action of another shape than the space's, or with a NaN or infinite entry, is a ValueError naming both shapes
    (or the action), a boolean action a TypeError, a ``Discrete`` action outside the space a ValueError. An
    in-shape ``Box`` action outside the bounds is passed on (the environment clips, as SB3 does before stepping).

    The coin and the random action come from the wrapper's own generator, seeded by ``reset(seed=...)``
    (independently of the environment's generator); one coin and one random action are drawn per step whatever
    ``p`` and the mode, so runs with different ``p`` and the same seed share their random sequence.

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

    :param env: Environment with a bounded ``Box`` action space (or a ``Discrete`` one, ``"probabilistic"`` mode only)
    :param p: Probability of replacing the action (PR) or weight of the random action (NR), a real number in ``[0, 1]``
    :param mode: ``"probabilistic"`` (PR-style replacement, the default) or ``"noisy"`` (NR-style mixing)
    :raises TypeError: If ``p`` is not a real number (booleans and strings included), or the action space is
        neither a ``Box`` nor a ``Discrete`` (or not a ``Box`` in ``"noisy"`` mode)
    :raises ValueError: If ``p`` is not in ``[0, 1]`` (NaN included), ``mode`` is unknown, or the action space is
        unbounded
    """

    def __init__(self, env: gym.Env, p: float, mode: str = "probabilistic") -> None:
        gym.utils.RecordConstructorArgs.__init__(self, p=p, mode=mode)
        gym.ActionWrapper.__init__(self, env)
        p = check_probability("p", p)
        mode = check_choice("mode", mode, PERTURBATION_MODES)
        space = env.action_space
        allowed = (spaces.Box,) if mode == "noisy" else (spaces.Box, spaces.Discrete)
        if not isinstance(space, allowed):
            kinds = " or ".join(kind.__name__ for kind in allowed)
            raise TypeError(f"ActionPerturbationWrapper(mode={mode!r}) needs a {kinds} action space, got {space}")
        if isinstance(space, spaces.Box) and not space.is_bounded():
            raise ValueError(f"ActionPerturbationWrapper needs a bounded action space, got {space}")
        self.p = p
        self.mode = mode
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
        The executed action: a uniform random action with probability ``p`` (PR), or ``(1 − p)·a + p·u`` (NR).

        :param action: The agent's action
        :return: The action to execute
        :raises TypeError: If the action is a boolean or not made of numbers
        :raises ValueError: If the action does not have the space's shape (the message names both shapes), has a NaN
            or infinite entry, or is not an integer of a ``Discrete`` space
        """
        space = self.action_space
        checked = check_action(space, action)  # whatever p: a (5,) action for a (1,) space is an error
        coin = self._rng.random()
        if isinstance(space, spaces.Discrete):
            random_action: Any = space.start + int(self._rng.integers(space.n))
        else:
            box = cast(spaces.Box, space)  # __init__ accepts Box and Discrete spaces only
            random_action = np.asarray(self._rng.uniform(box.low, box.high), dtype=box.dtype)
        if self.mode == "noisy":
            self._perturbed = self.p > 0.0
            mixed = (1.0 - self.p) * checked + self.p * random_action  # (1 - p) a + p u, shape space.shape
            return mixed.astype(space.dtype)
        self._perturbed = bool(coin < self.p)
        if self._perturbed:
            return np.asarray(random_action, dtype=space.dtype) if isinstance(space, spaces.Box) else random_action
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
