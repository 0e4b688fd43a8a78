"""
sb3_robust: robust, risk-sensitive and ensemble RL algorithms for Stable-Baselines3.

``import sb3_robust`` registers the package's Gymnasium environments; the algorithms (and torch behind them) are
imported on first use (``from sb3_robust import ActionRobustDDPG``), so the command line starts quickly.
"""

import importlib
import os
from typing import TYPE_CHECKING, Any

from sb3_robust.envs import register_envs

if TYPE_CHECKING:
    from sb3_robust.aeap import AEAP
    from sb3_robust.ar_ddpg import ActionRobustDDPG
    from sb3_robust.cvar_ac import CVaRActorCritic
    from sb3_robust.cvar_reinforce import CVaRReinforce
    from sb3_robust.gamid_td3 import GamidTD3
    from sb3_robust.multiseed import MultiSeed
    from sb3_robust.robust_dqn import RobustDQN

# Read version from file
version_file = os.path.join(os.path.dirname(__file__), "version.txt")
with open(version_file) as file_handler:
    __version__ = file_handler.read().strip()

register_envs()

#: public name → module that defines it (imported lazily, PEP 562)
_LAZY = {
    "ActionRobustDDPG": "sb3_robust.ar_ddpg",
    "AEAP": "sb3_robust.aeap",
    "CVaRActorCritic": "sb3_robust.cvar_ac",
    "CVaRReinforce": "sb3_robust.cvar_reinforce",
    "DivergenceError": "sb3_robust.common.callbacks",
    "DivergenceGuard": "sb3_robust.common.callbacks",
    "GamidTD3": "sb3_robust.gamid_td3",
    "MultiSeed": "sb3_robust.multiseed",
    "RobustDQN": "sb3_robust.robust_dqn",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sb3_robust' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = [
    "AEAP",
    "ActionRobustDDPG",
    "CVaRActorCritic",
    "CVaRReinforce",
    "DivergenceError",
    "DivergenceGuard",
    "GamidTD3",
    "MultiSeed",
    "RobustDQN",
    "__version__",
    "register_envs",
]
