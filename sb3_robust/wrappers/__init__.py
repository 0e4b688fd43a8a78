"""Gymnasium wrappers for robustness evaluation and domain randomisation."""

from sb3_robust.wrappers.action_perturbation import ActionPerturbationWrapper
from sb3_robust.wrappers.mass_shift import MassShiftWrapper, ParameterRandomizationWrapper
from sb3_robust.wrappers.random_barrier import RandomBarrierWrapper

__all__ = ["ActionPerturbationWrapper", "MassShiftWrapper", "ParameterRandomizationWrapper", "RandomBarrierWrapper"]
