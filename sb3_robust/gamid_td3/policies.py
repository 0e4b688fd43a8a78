"""Policies for GamidTD3: TD3's twin critics with an ensemble of K deterministic actors (the mixture's means)."""

from sb3_robust.common.ensemble import EnsembleCnnPolicy, EnsembleMultiInputPolicy, EnsembleTD3Policy

#: The GamidTD3 policy: :class:`~sb3_robust.common.ensemble.EnsembleTD3Policy` (``n_actors`` = K, default 1;
#: GamidTD3 sets K = 3 when ``policy_kwargs`` does not)
GamidTD3Policy = EnsembleTD3Policy
MlpPolicy = EnsembleTD3Policy
CnnPolicy = EnsembleCnnPolicy
MultiInputPolicy = EnsembleMultiInputPolicy

__all__ = ["CnnPolicy", "GamidTD3Policy", "MlpPolicy", "MultiInputPolicy"]
