"""MuJoCo model-parameter shifts: fixed factors (robustness tests) or per-episode draws (domain randomisation, EPOpt)."""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


def _check_factor(name: str, value: float) -> float:
    """Validate a scale factor (finite, > 0)."""
    if not (isinstance(value, numbers.Real) and np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def _check_range(name: str, value: Sequence[float]) -> tuple[float, float]:
    """Validate a factor range ``(low, high)`` with ``0 < low <= high < inf``."""
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    if not (0 < low <= high < np.inf):
        raise ValueError(f"{name} must satisfy 0 < low <= high < inf, got {value!r}")
    return low, high


def _mujoco_model(env: gym.Env, wrapper: str) -> Any:
    """Return ``env.unwrapped.model`` or raise a TypeError for non-MuJoCo envs."""
    model = getattr(env.unwrapped, "model", None)
    if model is None or not hasattr(model, "body_mass"):
        raise TypeError(
            f"{wrapper} requires a MuJoCo environment exposing `env.unwrapped.model` (a mujoco.MjModel), "
            f"got {env.unwrapped!r} ({type(env.unwrapped).__name__})"
        )
    return model


class ParameterRandomizationWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """
    Scale arrays of a MuJoCo model (``model.<field>``) by fixed or per-episode random factors.

    The mechanism behind mass-shift robustness tests and EPOpt / domain randomisation (Rajeswaran et al.,
    2017): every field in ``scales`` is set to ``nominal * factor`` with a fixed factor, every field in
    ``scale_ranges`` gets a factor drawn uniformly from its range at each ``reset()``. Factors always multiply
    the NOMINAL values saved at construction, so they never compound across episodes; ``close()`` restores the
    nominal values. One scalar factor per field (all rows and columns of e.g. ``geom_friction`` are scaled
    together); ``indices`` restricts a field to some rows (e.g. body ids for ``body_mass``).

    The draws use the wrapper's own generator, seeded by ``reset(seed=...)`` (independently of the
    environment's generator, so the initial-state stream is the same with or without the wrapper). They
    happen before the inner ``reset()``, so the new parameters are in place when the episode starts.
    The factors of the current episode are in ``info["model_scales"]`` after ``reset()`` and ``step()``.

    Example:
        >>> import gymnasium as gym
        >>> from sb3_robust.wrappers import ParameterRandomizationWrapper
        >>> env = gym.make("InvertedPendulum-v5")
        >>> env = ParameterRandomizationWrapper(env, scales={"dof_damping": 2.0}, scale_ranges={"body_mass": (0.5, 1.5)})
        >>> _, info = env.reset(seed=42)
        >>> sorted(info["model_scales"])
        ['body_mass', 'dof_damping']
        >>> 0.5 <= info["model_scales"]["body_mass"] <= 1.5
        True
        >>> env.close()

    Change logs:
        v0.1.0 - Initially added

    :param env: A MuJoCo environment (``env.unwrapped.model`` is a ``mujoco.MjModel``)
    :param scales: Fixed factors, ``{field: factor}`` (e.g. ``{"body_mass": 1.5}``)
    :param scale_ranges: Per-episode uniform factor ranges, ``{field: (low, high)}``
        (e.g. ``{"body_mass": (0.5, 1.5), "geom_friction": (0.8, 1.2)}``)
    :param indices: Optional ``{field: row indices}`` restricting a field's scaling to these rows (first axis)
    :raises TypeError: If the environment is not a MuJoCo environment
    :raises ValueError: If a field is unknown or given twice, a factor is <= 0, a range is invalid,
        or an index is out of bounds
    """

    def __init__(
        self,
        env: gym.Env,
        scales: Mapping[str, float] | None = None,
        scale_ranges: Mapping[str, tuple[float, float]] | None = None,
        indices: Mapping[str, Sequence[int]] | None = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scales=scales, scale_ranges=scale_ranges, indices=indices)
        gym.Wrapper.__init__(self, env)
        self._model = _mujoco_model(env, type(self).__name__)
        scales, scale_ranges, indices = dict(scales or {}), dict(scale_ranges or {}), dict(indices or {})
        both = sorted(set(scales) & set(scale_ranges))
        if both:
            raise ValueError(f"fields must be in either scales or scale_ranges, not both, got {both}")
        self._fixed = {field: _check_factor(f"scales[{field!r}]", value) for field, value in scales.items()}
        self._ranges = {field: _check_range(f"scale_ranges[{field!r}]", value) for field, value in scale_ranges.items()}
        fields = [*self._fixed, *self._ranges]
        unused = sorted(set(indices) - set(fields))
        if unused:
            raise ValueError(f"indices names fields that are not scaled: {unused}, scaled fields are {fields}")
        self._nominal = {field: self._nominal_array(field) for field in fields}
        self._rows: dict[str, np.ndarray | slice] = {}
        for field in fields:
            self._rows[field] = slice(None) if field not in indices else self._check_rows(field, indices[field])
        self._rng = np.random.default_rng()
        self._scales = dict.fromkeys(fields, 1.0)
        self._scales.update(self._fixed)
        self._apply()

    def _nominal_array(self, field: str) -> np.ndarray:
        value = getattr(self._model, field, None)
        if not isinstance(value, np.ndarray) or not np.issubdtype(value.dtype, np.floating) or value.size == 0:
            raise ValueError(f"field must name a non-empty float array of the MuJoCo model (e.g. 'body_mass'), got {field!r}")
        return value.copy()

    def _check_rows(self, field: str, rows: Sequence[int]) -> np.ndarray:
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        n_rows = len(self._nominal[field])
        if np.any((rows < 0) | (rows >= n_rows)):
            raise ValueError(f"indices[{field!r}] must be in [0, {n_rows}), got {rows.tolist()}")
        return rows

    def _apply(self) -> None:
        """Write ``nominal * factor`` into the model (in place: the arrays are views on the C struct)."""
        for field, nominal in self._nominal.items():
            rows = self._rows[field]
            getattr(self._model, field)[rows] = nominal[rows] * self._scales[field]

    @property
    def model_scales(self) -> dict[str, float]:
        """Current factor of each scaled field."""
        return dict(self._scales)

    def _record(self, info: dict[str, Any]) -> dict[str, Any]:
        info["model_scales"] = self.model_scales
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """
        Draw this episode's factors (for ``scale_ranges``), apply them, then reset the environment.

        :param seed: Seeds the environment and, through a derived seed, the wrapper's own generator
        :param options: Passed to the environment
        :return: The first observation and the info dict with the factors
        """
        if seed is not None:
            self._rng = np.random.default_rng([seed, 0x5B3])  # derived stream, independent of the env's
        for field, (low, high) in self._ranges.items():
            self._scales[field] = float(self._rng.uniform(low, high))
        self._apply()
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._record(info)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """
        Step the environment and record the factors in ``info``.

        :param action: Passed to the environment
        :return: The environment's transition with the factors added to ``info``
        """
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._record(info)

    def close(self) -> None:
        """Restore the nominal model parameters, then close the environment."""
        for field, nominal in self._nominal.items():
            getattr(self._model, field)[:] = nominal
        super().close()


class MassShiftWrapper(ParameterRandomizationWrapper):
    """
    Mass shift: scale ``model.body_mass`` of a MuJoCo env (all bodies or a named subset) by a fixed or random factor.

    The robustness protocol of Tessler et al. (2019): evaluate (or train) with the masses set to ``nominal * scale``; with
    ``scale_range`` a factor is drawn uniformly per episode (domain randomisation). A specialisation of
    :class:`ParameterRandomizationWrapper` on the ``body_mass`` field; the factor is in ``info["mass_scale"]``
    (and in ``info["model_scales"]``) after ``reset()`` and ``step()``, and the nominal masses are restored by
    ``close()``. Only ``body_mass`` is changed (not ``body_inertia``), as in that protocol.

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
        >>> env.close()
        >>> [round(float(m), 3) for m in env.unwrapped.model.body_mass]
        [0.0, 10.472, 5.019]

    Change logs:
        v0.1.0 - Initially added

    :param env: A MuJoCo environment (``env.unwrapped.model`` is a ``mujoco.MjModel``)
    :param scale: Fixed mass factor (default 1.0 when ``scale_range`` is None too)
    :param scale_range: ``(low, high)``: draw the factor uniformly per episode instead
    :param body_names: Bodies to scale (default: all bodies)
    :raises TypeError: If the environment is not a MuJoCo environment
    :raises ValueError: If both ``scale`` and ``scale_range`` are given, ``scale <= 0``, the range is invalid,
        or a body name is unknown
    """

    def __init__(
        self,
        env: gym.Env,
        scale: float | None = None,
        scale_range: tuple[float, float] | None = None,
        body_names: Sequence[str] | None = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scale=scale, scale_range=scale_range, body_names=body_names)
        if scale is not None and scale_range is not None:
            raise ValueError(f"give either scale or scale_range, not both, got scale={scale} and scale_range={scale_range}")
        model = _mujoco_model(env, type(self).__name__)
        scales = ranges = indices = None
        if scale_range is not None:
            ranges = {"body_mass": _check_range("scale_range", scale_range)}
        else:
            scales = {"body_mass": _check_factor("scale", 1.0 if scale is None else scale)}
        if body_names is not None:
            if isinstance(body_names, str):
                body_names = [body_names]
            indices = {"body_mass": [self._body_id(model, name) for name in body_names]}
        super().__init__(env, scales=scales, scale_ranges=ranges, indices=indices)

    @staticmethod
    def _body_id(model: Any, name: str) -> int:
        try:
            return int(model.body(name).id)
        except KeyError:
            available = [model.body(i).name for i in range(model.nbody)]
            raise ValueError(f"body_names: unknown body, got {name!r}; available bodies: {available}") from None

    @property
    def mass_scale(self) -> float:
        """Current mass factor."""
        return self._scales["body_mass"]

    def _record(self, info: dict[str, Any]) -> dict[str, Any]:
        info["mass_scale"] = self.mass_scale
        return super()._record(info)
