"""Policies for AEAP: TD3's twin critics with an ensemble of N deterministic actors and an active-actor mask."""

from sb3_robust.common.ensemble import EnsembleCnnPolicy, EnsembleMultiInputPolicy, EnsembleTD3Policy

#: The AEAP policy: :class:`~sb3_robust.common.ensemble.EnsembleTD3Policy` (``n_actors`` = N, default 1;
#: AEAP sets N from its ``preset`` when ``policy_kwargs`` does not)
AEAPPolicy = EnsembleTD3Policy
MlpPolicy = EnsembleTD3Policy
CnnPolicy = EnsembleCnnPolicy
MultiInputPolicy = EnsembleMultiInputPolicy

__all__ = ["AEAPPolicy", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
