"""Gymnasium wrappers for robustness evaluation and domain randomisation."""

from sb3_robust.wrappers.action_perturbation import ActionPerturbationWrapper
from sb3_robust.wrappers.mass_shift import MassShiftWrapper, ParameterRandomizationWrapper

__all__ = ["ActionPerturbationWrapper", "MassShiftWrapper", "ParameterRandomizationWrapper"]
