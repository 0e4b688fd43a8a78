"""
The policy of CVaRActorCritic: SB3's actor-critic policy (A2C's) on the augmented state (s, x), whose flat ``Box``
observations are the env's with the remaining cost budget x appended (:mod:`sb3_robust.cvar_ac.budget`).
"""

from stable_baselines3.common.policies import ActorCriticPolicy

#: π_θ(a | s, x) and the critic V(s, x), one MLP each (SB3's ``ActorCriticPolicy``)
MlpPolicy = ActorCriticPolicy

__all__ = ["MlpPolicy"]
