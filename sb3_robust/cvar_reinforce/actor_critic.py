"""
Deprecated: CVaRActorCritic and its budget wrapper have moved to :mod:`sb3_robust.cvar_ac` (``cvar_ac.py``,
``budget.py``). This module re-exports them for one release.
"""

import warnings

from sb3_robust.cvar_ac.budget import INITIAL_STATES, BudgetVecEnv
from sb3_robust.cvar_ac.cvar_ac import SPSA_DELTA_BOUNDS, SPSA_DELTA_EXPONENT, CVaRActorCritic

warnings.warn(
    "sb3_robust.cvar_reinforce.actor_critic has moved: import CVaRActorCritic and BudgetVecEnv from sb3_robust.cvar_ac; "
    "the old module will be removed in the next release",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = ["INITIAL_STATES", "SPSA_DELTA_BOUNDS", "SPSA_DELTA_EXPONENT", "BudgetVecEnv", "CVaRActorCritic"]
