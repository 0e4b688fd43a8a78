"""
Gymnasium wrappers for robustness evaluation and domain randomisation, one module per job:

- :mod:`.fields`: the physical parameters of an env that the parameter wrappers scale (:func:`parameter_fields`
  lists them, :func:`read_parameter` reads what the simulation uses, :func:`resolve_rows` turns row names into
  indices);
- :mod:`.parameters`: :class:`ParameterRandomizationWrapper`, fixed or per-episode random factors on any field;
- :mod:`.mass`: :class:`MassShiftWrapper`, the mass shift of Tessler et al. (2019) on ``body_mass``;
- :mod:`.randomized`: the parameter-randomised envs registered as ``sb3_robust/Randomized*`` ids;
- :mod:`.action_perturbation`: :class:`ActionPerturbationWrapper`, the PR/NR action perturbations;
- :mod:`.random_barrier`: :class:`RandomBarrierWrapper`, the Random Barrier's red wall in other planar envs;
- :mod:`.reward_scale`: :class:`ScaleReward`, a fixed factor on the reward (a training recipe's units).

Layers: the wrappers import the environments of :mod:`sb3_robust.envs` (their bounds, the Random Barrier's
:class:`~sb3_robust.envs.random_barrier.Barrier`); the environments never import the wrappers.
"""

from sb3_robust.wrappers.action_perturbation import ActionPerturbationWrapper
from sb3_robust.wrappers.fields import parameter_fields, read_parameter, resolve_rows
from sb3_robust.wrappers.mass import MassShiftWrapper
from sb3_robust.wrappers.parameters import ParameterRandomizationWrapper
from sb3_robust.wrappers.random_barrier import RandomBarrierWrapper
from sb3_robust.wrappers.reward_scale import ScaleReward

__all__ = [
    "ActionPerturbationWrapper",
    "MassShiftWrapper",
    "ParameterRandomizationWrapper",
    "RandomBarrierWrapper",
    "ScaleReward",
    "parameter_fields",
    "read_parameter",
    "resolve_rows",
]
