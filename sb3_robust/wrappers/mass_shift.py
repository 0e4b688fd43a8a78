"""MuJoCo model-parameter shifts: fixed factors (robustness tests) or per-episode draws (domain randomisation, EPOpt).

Stacked wrappers compose honestly: the pristine values of every scaled field (the values before any of these
wrappers touched the model) and one per-row factor array per wrapper ("layer") live in one shared state object on
``env.unwrapped`` (attribute ``_sb3_robust_parameter_layers``); every wrapper writes
``pristine * product(all layers' factors)`` into the model, and reports that product, the factor the simulation uses.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from sb3_robust.common.checks import (
    check_float,
    check_int_sequence,
    check_interval,
    check_mapping,
    check_str,
    check_str_sequence,
)

EffectiveFactor = float | np.ndarray  # one float if every scaled row shares it, else one factor per row


def _mujoco_model(env: gym.Env, wrapper: str) -> Any:
    """Return ``env.unwrapped.model`` or raise a TypeError for non-MuJoCo envs."""
    model = getattr(env.unwrapped, "model", None)
    if model is None or not hasattr(model, "body_mass"):
        raise TypeError(
            f"{wrapper} requires a MuJoCo environment exposing `env.unwrapped.model` (a mujoco.MjModel), "
            f"got {env.unwrapped!r} ({type(env.unwrapped).__name__})"
        )
    return model


def _field_array(name: str, model: Any, field: str) -> np.ndarray:
    """The model's array ``model.<field>``, which must be a non-empty float array (``name``: the parameter giving it)."""
    value = getattr(model, field, None)
    if not isinstance(value, np.ndarray) or not np.issubdtype(value.dtype, np.floating) or value.size == 0:
        raise ValueError(
            f"{name} must name fields that are non-empty float arrays of the MuJoCo model (e.g. 'body_mass'), got {field!r}"
        )
    return value


class _Layer:
    """The factors of one wrapper: per field, one factor per row (1.0 off ``rows``) and the mask of its rows."""

    def __init__(self, serial: int, masks: Mapping[str, np.ndarray]) -> None:
        self.serial = serial  # registration order on the model, used to derive independent random streams
        self.masks = dict(masks)
        self.factors = {field: np.ones(len(mask)) for field, mask in masks.items()}

    def set(self, field: str, factor: float) -> None:
        self.factors[field][self.masks[field]] = factor


class _ParameterLayers:
    """
    The state our parameter wrappers share on ``env.unwrapped`` (attribute ``_sb3_robust_parameter_layers``).

    ``pristine[field]`` is the field's value before any layer scaled it; the model holds
    ``pristine * product of the factors of all layers`` for every field some layer scales (the product
    is taken over the per-row factor arrays, broadcast over the other axes of the field).
    """

    ATTRIBUTE = "_sb3_robust_parameter_layers"

    def __init__(self, owner: Any, model: Any) -> None:
        self.owner, self.model = owner, model
        self.pristine: dict[str, np.ndarray] = {}
        self.layers: list[_Layer] = []
        self._serial = 0

    @classmethod
    def of(cls, env: gym.Env, model: Any) -> _ParameterLayers:
        """The shared state of ``env.unwrapped`` (created on first use)."""
        owner = env.unwrapped
        state = getattr(owner, cls.ATTRIBUTE, None)
        if not isinstance(state, cls) or state.model is not model:
            state = cls(owner, model)
            setattr(owner, cls.ATTRIBUTE, state)
        return state

    def add(self, masks: Mapping[str, np.ndarray]) -> _Layer:
        """Register a layer scaling the rows ``masks[field]`` of each field (factors 1.0 until set)."""
        for field in masks:
            if field not in self.pristine:
                self.pristine[field] = getattr(self.model, field).copy()
        layer = _Layer(self._serial, masks)
        self._serial += 1
        self.layers.append(layer)
        return layer

    def total(self, field: str) -> tuple[np.ndarray, np.ndarray]:
        """Per-row product of the factors of all layers on ``field``, and the mask of the rows some layer scales."""
        n_rows = len(self.pristine[field])
        factor, mask = np.ones(n_rows), np.zeros(n_rows, dtype=bool)
        for layer in self.layers:
            if field in layer.factors:
                factor, mask = factor * layer.factors[field], mask | layer.masks[field]
        return factor, mask

    def effective(self, field: str) -> EffectiveFactor:
        """The factor the simulation uses on ``field``: a float if all scaled rows share it, else the per-row array."""
        factor, mask = self.total(field)
        scaled = factor[mask]
        if scaled.size and np.all(scaled == scaled[0]):
            return float(scaled[0])
        return factor

    def apply(self, fields: Iterable[str]) -> None:
        """Write ``pristine * product of factors`` into the model (in place: the arrays are views on the C struct)."""
        for field in fields:
            pristine = self.pristine[field]
            factor, _ = self.total(field)
            getattr(self.model, field)[:] = pristine * factor.reshape(-1, *([1] * (pristine.ndim - 1)))  # (rows, 1, ..)

    def remove(self, layer: _Layer) -> None:
        """Drop a layer: re-apply the others; a field no layer scales any more gets its pristine value back exactly."""
        if not any(other is layer for other in self.layers):
            return  # already removed (close() called twice)
        self.layers = [other for other in self.layers if other is not layer]
        still_scaled = {field for other in self.layers for field in other.factors}
        self.apply(field for field in layer.factors if field in still_scaled)
        for field in layer.factors:
            if field not in still_scaled:
                getattr(self.model, field)[:] = self.pristine.pop(field)
        if not self.layers and getattr(self.owner, self.ATTRIBUTE, None) is self:
            delattr(self.owner, self.ATTRIBUTE)


class ParameterRandomizationWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """
    Scale arrays of a MuJoCo model (``model.<field>``) by fixed or per-episode random factors.

    The mechanism behind mass-shift robustness tests and EPOpt / domain randomisation (Rajeswaran et al.,
    2017): every field in ``scales`` is scaled by a fixed factor, every field in ``scale_ranges`` by a factor
    drawn uniformly from its range at each ``reset()`` (1.0 until the first ``reset()``). One scalar factor per
    field (all rows and columns of e.g. ``geom_friction`` are scaled together); ``indices`` restricts a field
    to some rows (e.g. body ids for ``body_mass``). A wrapper that would scale nothing (no field in ``scales``
    nor in ``scale_ranges``) is an error rather than a silent identity.

    Composition: factors always multiply the PRISTINE values (those before any of these wrappers touched the
    model), so they never compound across episodes; stacked wrappers (this one and
    :class:`MassShiftWrapper`, in any order and number) multiply: on every row, the simulation uses
    ``pristine * product of the factors of all stacked wrappers``. On ``reset()`` the outer wrapper draws
    first, then the inner one (each before calling the environment it wraps), so the new parameters are in
    place when the episode starts. ``close()`` removes this wrapper's factors (the pristine values are back
    once no wrapper is left).

    ``info["model_scales"]`` (after ``reset()`` and ``step()``) and :attr:`model_scales` give, for every field
    scaled by this wrapper (and, in ``info``, by the wrappers it wraps), the EFFECTIVE factor, the product over
    all stacked wrappers, whichever wrapper writes it: a Python float when it is the same on every row the
    stacked wrappers scale, otherwise a numpy array of per-row factors (1.0 for rows nothing scales).

    The draws use the wrapper's own generator, seeded by ``reset(seed=...)`` through a derived seed
    (independently of the environment's generator, so the initial-state stream is the same with or without
    the wrapper; stacked wrappers derive different streams).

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
    :param scales: Fixed factors, ``{field: factor}`` with finite factors > 0 (e.g. ``{"body_mass": 1.5}``)
    :param scale_ranges: Per-episode uniform factor ranges, ``{field: (low, high)}`` with ``0 < low <= high``
        (e.g. ``{"body_mass": (0.5, 1.5), "geom_friction": (0.8, 1.2)}``)
    :param indices: Optional ``{field: row indices}`` restricting a field's scaling to these rows (first axis);
        each is a non-empty sequence of integers
    :raises TypeError: If the environment is not a MuJoCo environment, ``scales``, ``scale_ranges`` or
        ``indices`` is not a mapping (or None), a field name is not a string, a factor is not a number
        (booleans and strings included), a range is not a pair of numbers, or an index is not an integer
    :raises ValueError: If nothing would be scaled, a field is unknown or given twice, a factor is <= 0, NaN
        or infinite, a range is invalid, an index list is empty or out of bounds, or ``indices`` names a field
        that is not scaled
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
        self._fixed, self._ranges, masks = self._check_args(scales, scale_ranges, indices)
        # Everything is checked: only now touch the model
        self._state = _ParameterLayers.of(env, self._model)
        self._layer = self._state.add(masks)
        self._closed = False
        self._rng = np.random.default_rng()
        for field, factor in self._fixed.items():
            self._layer.set(field, factor)
        self._state.apply(masks)

    def _check_args(
        self, scales: Any, scale_ranges: Any, indices: Any
    ) -> tuple[dict[str, float], dict[str, tuple[float, float]], dict[str, np.ndarray]]:
        """Validate the arguments; return the fixed factors, the ranges and the row mask of each field."""
        scales, scale_ranges = check_mapping("scales", scales), check_mapping("scale_ranges", scale_ranges)
        indices = check_mapping("indices", indices)
        for name, mapping in (("scales", scales), ("scale_ranges", scale_ranges), ("indices", indices)):
            for field in mapping:
                check_str(f"a key of {name}", field)
        both = sorted(set(scales) & set(scale_ranges))
        if both:
            raise ValueError(f"fields must be in either scales or scale_ranges, not both, got {both}")
        fixed = {field: check_float(f"scales[{field!r}]", factor, 0.0, low_open=True) for field, factor in scales.items()}
        ranges = {f: check_interval(f"scale_ranges[{f!r}]", r, 0.0, low_open=True) for f, r in scale_ranges.items()}
        fields = [*fixed, *ranges]
        if not fields:
            raise ValueError(
                f"{type(self).__name__} must scale at least one field: give scales or scale_ranges, "
                f"got scales={scales!r} and scale_ranges={scale_ranges!r}"
            )
        unused = sorted(set(indices) - set(fields))
        if unused:
            raise ValueError(f"indices must name scaled fields (here {fields}), got fields that are not scaled: {unused}")
        masks = {}
        for field in fields:
            n_rows = len(_field_array("scales" if field in fixed else "scale_ranges", self._model, field))
            mask = np.ones(n_rows, dtype=bool)
            if field in indices:
                mask[:] = False
                mask[list(check_int_sequence(f"indices[{field!r}]", indices[field], 0, n_rows - 1))] = True
            masks[field] = mask
        return fixed, ranges, masks

    @property
    def model_scales(self) -> dict[str, EffectiveFactor]:
        """Effective factor (product over all stacked wrappers) of each field this wrapper scales."""
        return {field: self._state.effective(field) for field in self._layer.factors}

    def _record(self, info: dict[str, Any]) -> dict[str, Any]:
        inner = info.get("model_scales")
        info["model_scales"] = {**(inner if isinstance(inner, Mapping) else {}), **self.model_scales}
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """
        Draw this episode's factors (for ``scale_ranges``), apply them, then reset the environment.

        :param seed: Seeds the environment and, through a derived seed, the wrapper's own generator
        :param options: Passed to the environment
        :return: The first observation and the info dict with the effective factors
        """
        self._check_open("reset")
        if seed is not None:
            # derived stream, independent of the env's; stacked wrappers (serial > 0) get streams of their own
            serial = self._layer.serial
            self._rng = np.random.default_rng([seed, 0x5B3] if serial == 0 else [seed, 0x5B3, serial])
        for field, (low, high) in self._ranges.items():
            self._layer.set(field, float(self._rng.uniform(low, high)))
        self._state.apply(self._layer.factors)
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._record(info)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """
        Step the environment and record the effective factors in ``info``.

        :param action: Passed to the environment
        :return: The environment's transition with the factors added to ``info``
        """
        self._check_open("step")
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._record(info)

    def _check_open(self, method: str) -> None:
        if self._closed:
            raise RuntimeError(
                f"{type(self).__name__}.{method}() after close(): the wrapper has removed its factors from the model; "
                "wrap the env again to shift its parameters"
            )

    def close(self) -> None:
        """Remove this wrapper's factors (the pristine values once no wrapper is left), then close the environment."""
        self._state.remove(self._layer)
        self._closed = True
        super().close()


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
    :param scale: Fixed mass factor, a finite number > 0 (default 1.0 when ``scale_range`` is None too)
    :param scale_range: ``(low, high)`` with ``0 < low <= high``: draw the factor uniformly per episode instead
    :param body_names: Names of the bodies to scale, a non-empty sequence of strings or one string
        (default: all bodies)
    :raises TypeError: If the environment is not a MuJoCo environment, ``scale`` is not a number (booleans and
        strings included), ``scale_range`` is not a pair of numbers, or ``body_names`` is not a sequence of strings
    :raises ValueError: If both ``scale`` and ``scale_range`` are given, ``scale`` is <= 0, NaN or infinite,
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
            ranges = {"body_mass": check_interval("scale_range", scale_range, 0.0, low_open=True)}
        else:
            scales = {"body_mass": check_float("scale", 1.0 if scale is None else scale, 0.0, low_open=True)}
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
