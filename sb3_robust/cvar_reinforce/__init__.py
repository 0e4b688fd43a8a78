import warnings
from typing import Any

from sb3_robust.cvar_reinforce.buffers import EpisodeBatch, EpisodeBuffer
from sb3_robust.cvar_reinforce.cvar_reinforce import CVaRReinforce
from sb3_robust.cvar_reinforce.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, ReinforcePolicy

#: CVaRActorCritic's names, which moved to :mod:`sb3_robust.cvar_ac` (importable from here for one release)
_MOVED = ("BudgetVecEnv", "CVaRActorCritic")


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        warnings.warn(
            f"sb3_robust.cvar_reinforce.{name} has moved: import it from sb3_robust.cvar_ac "
            f"(from sb3_robust.cvar_ac import {name}); the old path will be removed in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        import sb3_robust.cvar_ac

        return getattr(sb3_robust.cvar_ac, name)
    raise AttributeError(f"module 'sb3_robust.cvar_reinforce' has no attribute {name!r}")


__all__ = [
    "CVaRReinforce",
    "CnnPolicy",
    "EpisodeBatch",
    "EpisodeBuffer",
    "MlpPolicy",
    "MultiInputPolicy",
    "ReinforcePolicy",
]
