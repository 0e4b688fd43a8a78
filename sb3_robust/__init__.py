"""sb3_robust: robust, risk-sensitive and ensemble RL algorithms for Stable-Baselines3."""

import os

from sb3_robust.action_robust import ActionRobustDDPG
from sb3_robust.envs import register_envs

# Read version from file
version_file = os.path.join(os.path.dirname(__file__), "version.txt")
with open(version_file) as file_handler:
    __version__ = file_handler.read().strip()

register_envs()

__all__ = ["ActionRobustDDPG", "__version__", "register_envs"]
