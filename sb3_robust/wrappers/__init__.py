"""
Gymnasium wrappers for robustness evaluation and domain randomisation.

:func:`parameter_fields`, :func:`read_parameter` and :func:`resolve_rows` go with
:class:`ParameterRandomizationWrapper`: the fields it can scale on an env, the value the simulation uses now, and
the row indices of row names (or indices).
"""

from sb3_robust.wrappers.action_perturbation import ActionPerturbationWrapper
from sb3_robust.wrappers.mass_shift import (
    MassShiftWrapper,
    ParameterRandomizationWrapper,
    parameter_fields,
    read_parameter,
    resolve_rows,
)
from sb3_robust.wrappers.random_barrier import RandomBarrierWrapper

__all__ = [
    "ActionPerturbationWrapper",
    "MassShiftWrapper",
    "ParameterRandomizationWrapper",
    "RandomBarrierWrapper",
    "parameter_fields",
    "read_parameter",
    "resolve_rows",
]
