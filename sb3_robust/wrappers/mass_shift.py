"""
Deprecated: the old home of the parameter and mass wrappers, kept importable for one release.

:class:`~sb3_robust.wrappers.parameters.ParameterRandomizationWrapper` now lives in
:mod:`sb3_robust.wrappers.parameters`, the fields it scales (:func:`~sb3_robust.wrappers.fields.parameter_fields`,
:func:`~sb3_robust.wrappers.fields.read_parameter`, :func:`~sb3_robust.wrappers.fields.resolve_rows`) in
:mod:`sb3_robust.wrappers.fields`, and :class:`~sb3_robust.wrappers.mass.MassShiftWrapper` in
:mod:`sb3_robust.wrappers.mass`. Import them from there, or from :mod:`sb3_robust.wrappers`.
"""

import warnings

from sb3_robust.wrappers.fields import parameter_fields, read_parameter, resolve_rows
from sb3_robust.wrappers.mass import MassShiftWrapper
from sb3_robust.wrappers.parameters import FACTOR_BOUNDS, EffectiveFactor, ParameterRandomizationWrapper

warnings.warn(
    "sb3_robust.wrappers.mass_shift is deprecated and will be removed in the next release: import from "
    "sb3_robust.wrappers (or sb3_robust.wrappers.parameters, sb3_robust.wrappers.fields, sb3_robust.wrappers.mass)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "FACTOR_BOUNDS",
    "EffectiveFactor",
    "MassShiftWrapper",
    "ParameterRandomizationWrapper",
    "parameter_fields",
    "read_parameter",
    "resolve_rows",
]
