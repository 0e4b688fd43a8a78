from sb3_robust.cvar_reinforce.actor_critic import BudgetVecEnv, CVaRActorCritic
from sb3_robust.cvar_reinforce.buffers import EpisodeBatch, EpisodeBuffer
from sb3_robust.cvar_reinforce.cvar_reinforce import CVaRReinforce
from sb3_robust.cvar_reinforce.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, ReinforcePolicy

__all__ = [
    "BudgetVecEnv",
    "CVaRActorCritic",
    "CVaRReinforce",
    "CnnPolicy",
    "EpisodeBatch",
    "EpisodeBuffer",
    "MlpPolicy",
    "MultiInputPolicy",
    "ReinforcePolicy",
]
