"""A fixed change of the reward's units for training: the agent learns from ``scale · r``; the env is unchanged."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym

from sb3_robust.common.checks import check_float


class ScaleReward(gym.RewardWrapper, gym.utils.RecordConstructorArgs):
    """
    Multiply every reward by a fixed ``scale`` (a training recipe's choice of units, e.g. the Random Barrier
    world's returns of hundreds brought to a few units for DQN, whose TD errors and learning rate are then of the
    usual size). Unlike ``VecNormalize(norm_reward=True)`` the factor does not change during training, so the
    optimal policy is exactly the env's (for ``scale > 0``). Evaluations play the env itself, in its own units.

    As an rl-zoo ``env_wrapper``: ``[{sb3_robust.wrappers.ScaleReward: {scale: 0.01}}]``.

    :param env: the env
    :param scale: the factor, a finite number > 0
    """

    def __init__(self, env: gym.Env, scale: float) -> None:
        scale = check_float("scale", scale, 0.0, low_open=True)
        gym.utils.RecordConstructorArgs.__init__(self, scale=scale)
        super().__init__(env)
        self.scale = scale

    def reward(self, reward: SupportsFloat) -> Any:
        """
        The scaled reward.

        :param reward: the env's reward
        :return: ``scale * reward``
        """
        return self.scale * float(reward)
