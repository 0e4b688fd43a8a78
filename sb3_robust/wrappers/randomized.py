"""
Parameter-randomised versions of registered environments, for EPOpt-style training (RobustDQN's
``worst_fraction``) and plain domain randomisation: each draws its physical parameters anew at every ``reset()``
through :class:`~sb3_robust.wrappers.parameters.ParameterRandomizationWrapper`.

They are registered by :func:`sb3_robust.envs.register_envs` under an entry-point string
(``sb3_robust.wrappers.randomized:randomized_cartpole``): Gymnasium imports this module when such an env is made, so
the environments' package does not import the wrappers.
"""

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from sb3_robust.envs.random_barrier import RandomBarrierEnv
from sb3_robust.wrappers.parameters import ParameterRandomizationWrapper

#: CartPole: pole mass and pole half-length, each scaled by a factor drawn from U[0.5, 2] per episode
CARTPOLE_SCALE_RANGES: dict[str, tuple[float, float]] = {"masspole": (0.5, 2.0), "length": (0.5, 2.0)}
#: Random Barrier: the probability of the red wall (0.03) scaled by U[0.5, 4] per episode (0.015 .. 0.12)
RANDOM_BARRIER_SCALE_RANGES: dict[str, tuple[float, float]] = {"wall_prob": (0.5, 4.0)}


def randomized_cartpole(
    scale_ranges: Mapping[str, tuple[float, float]] | None = None, render_mode: str | None = None
) -> gym.Env:
    """
    Gymnasium's CartPole with per-episode random physical parameters (``sb3_robust/RandomizedCartPole-v1``).

    :param scale_ranges: ``{attribute: (low, high)}`` factor ranges (default :data:`CARTPOLE_SCALE_RANGES`);
        CartPole's attributes are ``gravity``, ``masscart``, ``masspole``, ``length``, ``force_mag``, ``tau``
    :param render_mode: as CartPole's
    :return: the wrapped env
    """
    ranges = CARTPOLE_SCALE_RANGES if scale_ranges is None else scale_ranges
    return ParameterRandomizationWrapper(CartPoleEnv(render_mode=render_mode), scale_ranges=ranges)


def randomized_random_barrier(scale_ranges: Mapping[str, tuple[float, float]] | None = None, **kwargs: Any) -> gym.Env:
    """
    The Random Barrier world with a per-episode random wall probability (``sb3_robust/RandomizedRandomBarrier-v0``).

    The drawn probability ``wall_prob * factor`` must stay in ``[0, 1]``: a range whose upper end takes it above 1
    is refused (with the default factors U[0.5, 4], a nominal ``wall_prob`` up to 0.25), rather than clipped, which
    would pile the draws up at 1 and change the distribution without a word.

    :param scale_ranges: ``{attribute: (low, high)}`` factor ranges (default :data:`RANDOM_BARRIER_SCALE_RANGES`);
        the Random Barrier's attributes are ``room_size`` (the layout follows it), ``wall_prob``, ``goal_reward``,
        ``step_reward`` and ``crash_reward``
    :param kwargs: :class:`~sb3_robust.envs.random_barrier.RandomBarrierEnv`'s arguments (``wall_prob`` is the
        nominal probability the factors multiply)
    :return: the wrapped env
    :raises ValueError: If a range would take an attribute out of the env's bounds (``wall_prob * high > 1``,
        the message names ``scale_ranges['wall_prob']`` and the probability it would give)
    """
    ranges = RANDOM_BARRIER_SCALE_RANGES if scale_ranges is None else scale_ranges
    return ParameterRandomizationWrapper(RandomBarrierEnv(**kwargs), scale_ranges=ranges)


__all__ = ["CARTPOLE_SCALE_RANGES", "RANDOM_BARRIER_SCALE_RANGES", "randomized_cartpole", "randomized_random_barrier"]
