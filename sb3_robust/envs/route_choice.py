"""
The Random Barrier world reduced to its route decision: one step, two routes, a rare crash.

:class:`RouteChoiceEnv` separates what a risk constraint prefers from how hard the safe route is to find by
exploring the world (:class:`~sb3_robust.envs.random_barrier.RandomBarrierEnv`): the straight route has the better
mean return and a rare crash, the detour a lower, certain return. Registered as ``sb3_robust/RouteChoice-v0``
(:func:`register_route_choice`, on ``import sb3_robust``).

The problem is the Random Barrier example of Chow, Ghavamzadeh, Janson & Pavone, "Risk-Constrained Reinforcement
Learning with Percentile Risk Criteria" (JMLR 2018).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry

from sb3_robust.common.checks import check_probability

ENV_ID = "sb3_robust/RouteChoice-v0"
#: The world's two routes as returns (default layout and rewards of RandomBarrierEnv): straight up, the goal at step 7
#: (6 x -5 + 500); a crash into the hidden wall at step 4 (3 x -5 - 50); the detour through the left gap, the goal at
#: step 18 (17 x -5 + 500). tests/test_random_barrier.py drives both routes in RandomBarrierEnv and gets these returns.
DIRECT, CRASH, DETOUR = 470.0, -65.0, 415.0
#: The action that takes the straight route (1 takes the detour)
STRAIGHT = 0
#: The world's probability of the hidden wall
WALL_PROB = 0.03


class RouteChoiceEnv(gym.Env[np.ndarray, np.int64]):
    """
    The Random Barrier world's route decision as a one-step episode.

    Action 0 takes the straight route: return 470, or -65 when the hidden wall lies on the floor (probability
    ``wall_prob``, one draw of ``np_random``). Action 1 takes the detour: return 415, always. The observation is a
    constant 1. ``info``: ``"crash"`` and ``"is_success"`` (the goal reached).

    The straight route's mean, ``470 - 535 * wall_prob``, is the better one up to ``wall_prob = 55 / 535 ≈ 0.103``;
    its crash rate is ``wall_prob``. A :class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` (or the evaluator's
    parameter axis) can scale ``wall_prob``; a value outside ``[0, 1]`` is refused at the next ``reset()``.

    Example:
        >>> import gymnasium as gym
        >>> from sb3_robust.envs.route_choice import ENV_ID
        >>> env = gym.make(ENV_ID)  # "sb3_robust/RouteChoice-v0"
        >>> obs, info = env.reset(seed=0)
        >>> env.step(1)[1:4]
        (415.0, True, False)

    Change logs:
        * v0: initial version.

    :param wall_prob: probability, in ``[0, 1]``, that the hidden wall lies across the straight route
    :raises ValueError: if ``wall_prob`` is not in ``[0, 1]`` (at construction or at ``reset()``)
    :raises TypeError: if ``wall_prob`` is not a number
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, wall_prob: float = WALL_PROB) -> None:
        self.wall_prob = check_probability("wall_prob", wall_prob)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """
        Start an episode.

        :param seed: the seed of ``np_random`` (the hidden wall's draws)
        :param options: unused
        :return: the observation (a constant 1) and an empty info
        :raises ValueError: if ``wall_prob`` was set outside ``[0, 1]``
        """
        super().reset(seed=seed)
        # again here: a parameter wrapper writes wall_prob between episodes
        self.wall_prob = check_probability("wall_prob", self.wall_prob)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """
        Take a route; the episode ends.

        :param action: 0 (straight) or 1 (detour)
        :return: observation, return of the route, ``terminated=True``, ``truncated=False``, info
        :raises ValueError: for an action outside the action space
        """
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 (straight) or 1 (detour), got {action!r}")
        straight = int(action) == STRAIGHT
        # the wall is drawn on the straight route only: the detour consumes no random number
        crash = straight and bool(self.np_random.random() < self.wall_prob)
        reward = CRASH if crash else (DIRECT if straight else DETOUR)
        return np.ones(1, dtype=np.float32), reward, True, False, {"crash": crash, "is_success": not crash}


def register_route_choice() -> None:
    """Register ``sb3_robust/RouteChoice-v0`` with Gymnasium (idempotent)."""
    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="sb3_robust.envs.route_choice:RouteChoiceEnv")


__all__ = ["CRASH", "DETOUR", "DIRECT", "ENV_ID", "WALL_PROB", "RouteChoiceEnv", "register_route_choice"]
