from sb3_robust.cvar_ac.budget import BudgetVecEnv, BudgetWrapper
from sb3_robust.cvar_ac.cvar_ac import CVaRActorCritic
from sb3_robust.cvar_ac.policies import MlpPolicy

__all__ = ["BudgetVecEnv", "BudgetWrapper", "CVaRActorCritic", "MlpPolicy"]
