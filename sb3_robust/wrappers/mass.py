"""
The mass shift of Tessler et al. (2019), "Action Robust Reinforcement Learning and Applications in Continuous
Control": :class:`MassShiftWrapper` scales the body masses of a MuJoCo env, a
:class:`~sb3_robust.wrappers.parameters.ParameterRandomizationWrapper` on ``body_mass``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym

from sb3_robust.common.checks import check_float, check_interval, check_str_sequence
from sb3_robust.wrappers.parameters import FACTOR_BOUNDS, EffectiveFactor, ParameterRandomizationWrapper


def _mujoco_model(env: gym.Env, wrapper: str) -> Any:
    """Return ``env.unwrapped.model`` or raise a TypeError for non-MuJoCo envs."""
    model = getattr(env.unwrapped, "model", None)
    if model is None or not hasattr(model, "body_mass"):
        raise TypeError(
            f"{wrapper} requires a MuJoCo environment exposing `env.unwrapped.model` (a mujoco.MjModel), "
            f"got {env.unwrapped!r} ({type(env.unwrapped).__name__})"
        )
    return model


class MassShiftWrapper(ParameterRandomizationWrapper):
    """
    Mass shift: scale ``model.body_mass`` of a MuJoCo env (all bodies or a named subset) by a fixed or random factor.

    The robustness protocol of Tessler et al. (2019): evaluate (or train) with the masses set to ``pristine * scale``;
    with ``scale_range`` a factor is drawn uniformly per episode (domain randomisation). A specialisation of
    :class:`ParameterRandomizationWrapper` on the ``body_mass`` field, and it composes the same way: stacked
    wrappers multiply their factors on the pristine masses (the outer one draws first on ``reset()``).
    ``info["mass_scale"]`` (and ``info["model_scales"]["body_mass"]``) after ``reset()`` and ``step()``, like
    :attr:`mass_scale`, is the EFFECTIVE mass factor the simulation uses, the product over all stacked
    wrappers: a float when it is the same on every body the stacked wrappers scale, otherwise a numpy array
    with one factor per body (1.0 for bodies nothing scales). ``close()`` restores the masses. Only
    ``body_mass`` is changed (not ``body_inertia``), as in that protocol.

    Example:
        >>> import gymnasium as gym
        >>> from sb3_robust.wrappers import MassShiftWrapper
        >>> env = gym.make("InvertedPendulum-v5")
        >>> [round(float(m), 3) for m in env.unwrapped.model.body_mass]
        [0.0, 10.472, 5.019]
        >>> env = MassShiftWrapper(env, scale=2.0, body_names=["pole"])
        >>> _, info = env.reset(seed=0)
        >>> info["mass_scale"]
        2.0
        >>> [round(float(m), 3) for m in env.unwrapped.model.body_mass]
        [0.0, 10.472, 10.037]
        >>> stacked = MassShiftWrapper(env, scale=1.5)  # factors multiply: the pole is 3x, the cart 1.5x
        >>> _, info = stacked.reset(seed=0)
        >>> info["mass_scale"]
        array([1.5, 1.5, 3. ])
        >>> [round(float(m), 3) for m in env.unwrapped.model.body_mass]
        [0.0, 15.708, 15.056]
        >>> stacked.close()
        >>> [round(float(m), 3) for m in env.unwrapped.model.body_mass]
        [0.0, 10.472, 5.019]

    Change logs:
        v0.1.0 - Initially added

    :param env: A MuJoCo environment (``env.unwrapped.model`` is a ``mujoco.MjModel``)
    :param scale: Fixed mass factor, a number in ``FACTOR_BOUNDS`` = ``[1e-6, 1e6]`` (default 1.0 when
        ``scale_range`` is None too)
    :param scale_range: ``(low, high)`` with ``low <= high``, both in ``[1e-6, 1e6]``: draw the factor uniformly per
        episode instead
    :param body_names: Names of the bodies to scale, a non-empty sequence of strings or one string
        (default: all bodies)
    :raises TypeError: If the environment is not a MuJoCo environment, ``scale`` is not a number (booleans and
        strings included), ``scale_range`` is not a pair of numbers, or ``body_names`` is not a sequence of strings
    :raises ValueError: If both ``scale`` and ``scale_range`` are given, ``scale`` is not in ``[1e-6, 1e6]`` (NaN
        and infinite included),
        the range is invalid, ``body_names`` is empty, or a body name is unknown
    """

    def __init__(
        self,
        env: gym.Env,
        scale: float | None = None,
        scale_range: tuple[float, float] | None = None,
        body_names: Sequence[str] | None = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scale=scale, scale_range=scale_range, body_names=body_names)
        model = _mujoco_model(env, type(self).__name__)
        if scale is not None and scale_range is not None:
            raise ValueError(f"give either scale or scale_range, not both, got scale={scale!r}, scale_range={scale_range!r}")
        scales = ranges = indices = None
        if scale_range is not None:
            ranges = {"body_mass": check_interval("scale_range", scale_range, *FACTOR_BOUNDS)}
        else:
            scales = {"body_mass": check_float("scale", 1.0 if scale is None else scale, *FACTOR_BOUNDS)}
        if body_names is not None:
            names = check_str_sequence("body_names", body_names, allow_single=True)
            indices = {"body_mass": [self._body_id(model, name) for name in names]}
        super().__init__(env, scales=scales, scale_ranges=ranges, indices=indices)

    @staticmethod
    def _body_id(model: Any, name: str) -> int:
        try:
            return int(model.body(name).id)
        except KeyError:
            available = [model.body(i).name for i in range(model.nbody)]
            raise ValueError(f"body_names: unknown body, got {name!r}; available bodies: {available}") from None

    @property
    def mass_scale(self) -> EffectiveFactor:
        """Effective mass factor (product over all stacked wrappers): a float, or one factor per body."""
        return self._state.effective("body_mass")

    def _record(self, info: dict[str, Any]) -> dict[str, Any]:
        info["mass_scale"] = self.mass_scale
        return super()._record(info)


__all__ = ["MassShiftWrapper"]
