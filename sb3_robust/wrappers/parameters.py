"""
Physical-parameter shifts of any env: fixed factors (robustness tests) or per-episode draws (domain randomisation,
EPOpt), by :class:`ParameterRandomizationWrapper`; the fields it can scale are described in
:mod:`sb3_robust.wrappers.fields`.

Stacked wrappers compose honestly: the pristine values of every scaled field (the values before any of these
wrappers touched it) and one per-row factor array per wrapper ("layer") live in one shared state object on
``env.unwrapped`` (attribute ``_sb3_robust_parameter_layers``); every wrapper writes
``pristine * product(all layers' factors)`` into the simulation, and reports that product, the factor the
simulation uses (:class:`~sb3_robust.wrappers.mass.MassShiftWrapper` is one of these wrappers, on ``body_mass``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from sb3_robust.common.checks import check_float, check_interval, check_mapping, check_str
from sb3_robust.wrappers.fields import Field, Parameters, interval_text, outside_bounds, parameters_of, show_value

EffectiveFactor = float | np.ndarray  # one float if every scaled row shares it, else one factor per row

#: Bounds of every factor (of ``scales``, of both ends of a ``scale_ranges`` pair, of ``MassShiftWrapper``'s
#: ``scale``): a factor that passes cannot overflow float32 by itself (``1e6`` times a float32-sized value)
FACTOR_BOUNDS: tuple[float, float] = (1e-6, 1e6)


class _Layer:
    """The factors of one wrapper: per field, one factor per row (1.0 off ``rows``) and the mask of its rows."""

    def __init__(self, serial: int, masks: Mapping[str, np.ndarray]) -> None:
        self.serial = serial  # registration order on the env, used to derive independent random streams
        self.masks = dict(masks)
        self.factors = {field: np.ones(len(mask)) for field, mask in masks.items()}

    def set(self, field: str, factor: float) -> None:
        self.factors[field][self.masks[field]] = factor


class _ParameterLayers:
    """
    The state our parameter wrappers share on ``env.unwrapped`` (attribute ``_sb3_robust_parameter_layers``).

    ``fields[name]`` holds the field's pristine value (before any layer scaled it); the simulation holds
    ``pristine * product of the factors of all layers`` for every field some layer scales (the product
    is taken over the per-row factor arrays, broadcast over the other axes of the field), and the quantities
    derived from the fields are recomputed after every write (restored as they were once no layer is left).
    """

    ATTRIBUTE = "_sb3_robust_parameter_layers"

    def __init__(self, owner: Any, parameters: Parameters) -> None:
        self.owner, self.parameters = owner, parameters
        self.fields: dict[str, Field] = {}
        self.layers: list[_Layer] = []
        self._serial = 0
        self._derived = parameters.snapshot()

    @classmethod
    def of(cls, env: gym.Env, parameters: Parameters) -> _ParameterLayers:
        """The shared state of ``env.unwrapped`` (created on first use, or when its MuJoCo model was replaced)."""
        owner = env.unwrapped
        state = getattr(owner, cls.ATTRIBUTE, None)
        if not isinstance(state, cls) or state.parameters.target is not parameters.target:
            state = cls(owner, parameters)
            setattr(owner, cls.ATTRIBUTE, state)
        return state

    def add(self, fields: Mapping[str, Field], masks: Mapping[str, np.ndarray]) -> _Layer:
        """Register a layer scaling the rows ``masks[name]`` of each field (factors 1.0 until set)."""
        for name in masks:
            if name not in self.fields:
                fields[name].capture()
                self.fields[name] = fields[name]
        layer = _Layer(self._serial, masks)
        self._serial += 1
        self.layers.append(layer)
        return layer

    def total(self, field: str) -> tuple[np.ndarray, np.ndarray]:
        """Per-row product of the factors of all layers on ``field``, and the mask of the rows some layer scales."""
        n_rows = self.fields[field].n_rows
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
        """
        Write ``pristine * product of factors`` into the simulation, then recompute the derived quantities.

        :raises ValueError: If a value would leave the bounds of its field (checked before anything is written)
        """
        fields = list(fields)
        for field in fields:
            bounds = self.parameters.bounds(field)
            if bounds is None:
                continue
            factor = self.total(field)[0]
            pristine = self.fields[field].pristine
            if self.fields[field].scalar:
                value = float(pristine) * float(factor[0])
            else:
                value = pristine * factor.reshape(-1, *([1] * (np.ndim(pristine) - 1)))  # (rows, 1, ...)
            if outside_bounds(value, bounds):
                raise ValueError(
                    f"the stacked factors on {field} (product {self.effective(field)!r}) would set {field} of "
                    f"{self.parameters.env_name} outside {interval_text(bounds)}, got {field} = {show_value(value)!r}"
                )
        for field in fields:
            self.fields[field].write(self.total(field)[0])
        self.parameters.derive()

    def remove(self, layer: _Layer) -> None:
        """Drop a layer: re-apply the others; a field no layer scales any more gets its pristine value back exactly."""
        if not any(other is layer for other in self.layers):
            return  # already removed (close() called twice)
        self.layers = [other for other in self.layers if other is not layer]
        still_scaled = {field for other in self.layers for field in other.factors}
        for field in layer.factors:
            if field not in still_scaled:
                self.fields.pop(field).restore()
        if self.layers:
            self.apply(field for field in layer.factors if field in still_scaled)
            return
        self.parameters.restore(self._derived)
        if getattr(self.owner, self.ATTRIBUTE, None) is self:
            delattr(self.owner, self.ATTRIBUTE)


class ParameterRandomizationWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """
    Scale physical parameters of any env (MuJoCo model arrays, classic-control attributes, ...) by fixed or
    per-episode random factors.

    The mechanism behind mass-shift robustness tests and EPOpt / domain randomisation (Rajeswaran et al., 2017,
    "EPOpt: Learning Robust Neural Network Policies Using Model Ensembles"): every field in ``scales`` is scaled by
    a fixed factor, every field in ``scale_ranges`` by a factor drawn uniformly from its range at each ``reset()``
    (1.0 until the first ``reset()``). One scalar factor per field (all rows and columns of e.g. ``geom_friction``
    are scaled together); ``indices`` restricts a field to some rows (e.g. bodies for ``body_mass``). A wrapper that
    would scale nothing (no field in ``scales`` nor in ``scale_ranges``) is an error rather than a silent identity.

    The fields (:func:`parameter_fields` lists them for an env):

    - MuJoCo envs: every non-empty float array of ``env.unwrapped.model`` (``body_mass``, ``body_inertia``,
      ``geom_friction``, ``dof_damping``, ``actuator_gear``, ...) and every float field of ``model.opt``, dotted:
      the arrays ``opt.gravity``, ``opt.wind``, ``opt.magnetic`` (written in place into the simulation) and the
      scalars ``opt.timestep``, ``opt.density``, ``opt.viscosity``, ... (written back with ``setattr``; a scalar
      has no rows for ``indices``). Rows may be given by name, looked up by the field's prefix: ``body_`` a
      body, ``geom_`` a geom, ``jnt_`` a joint, ``dof_`` a joint (all its degrees of freedom), ``actuator_`` an
      actuator, and ``site_``, ``tendon_``, ``cam_``, ``light_``, ``eq_``, ``pair_``, ... (:func:`resolve_rows`).
    - Gymnasium's classic-control envs: the attributes their dynamics read (see :mod:`sb3_robust.wrappers.fields`:
      CartPole's ``masspole``, ``length``, ``force_mag``, ..., Pendulum's ``m``, ``l``, ``g``, ...); the quantities
      derived from them (CartPole's ``total_mass`` and ``polemass_length``) are recomputed after every change.
    - Our envs: DoubleIntegrator's ``dt`` (``A``, ``B`` recomputed), ``Q``, ``R``, ``action_limit``; Random
      Barrier's ``room_size`` (layout recomputed), ``wall_prob``, rewards; a factor that would take one out of
      the env's bounds (``wall_prob`` > 1, ``dt`` > 1, ...) is a ValueError naming the field and the value.
    - Any other env: the public attributes of ``env.unwrapped`` that are Python floats or non-empty float arrays
      (a fallback: nothing derived from them is recomputed). Scalars and arrays are written back with ``setattr``.

    Composition: factors always multiply the PRISTINE values (those before any of these wrappers touched the
    env), so they never compound across episodes; stacked wrappers (this one and
    :class:`~sb3_robust.wrappers.mass.MassShiftWrapper`, in any order and number) multiply: on every row, the simulation uses
    ``pristine * product of the factors of all stacked wrappers``. On ``reset()`` the outer wrapper draws
    first, then the inner one (each before calling the environment it wraps), so the new parameters are in
    place when the episode starts. ``close()`` removes this wrapper's factors (the pristine values, and the
    derived quantities as they were, are back exactly once no wrapper is left).

    ``info["model_scales"]`` (after ``reset()`` and ``step()``) and :attr:`model_scales` give, for every field
    scaled by this wrapper (and, in ``info``, by the wrappers it wraps), the EFFECTIVE factor, the product over
    all stacked wrappers, whichever wrapper writes it: a Python float when it is the same on every row the
    stacked wrappers scale, otherwise a numpy array of per-row factors (1.0 for rows nothing scales).

    The draws use the wrapper's own generator, seeded by ``reset(seed=...)`` through a derived seed
    (independently of the environment's generator, so the initial-state stream is the same with or without
    the wrapper; stacked wrappers derive different streams).

    Example:
        >>> import gymnasium as gym
        >>> from sb3_robust.wrappers import ParameterRandomizationWrapper, read_parameter
        >>> env = gym.make("InvertedPendulum-v5")
        >>> env = ParameterRandomizationWrapper(env, scales={"dof_damping": 2.0}, scale_ranges={"body_mass": (0.5, 1.5)})
        >>> _, info = env.reset(seed=42)
        >>> sorted(info["model_scales"])
        ['body_mass', 'dof_damping']
        >>> 0.5 <= info["model_scales"]["body_mass"] <= 1.5
        True
        >>> env.close()
        >>> env = ParameterRandomizationWrapper(gym.make("Hopper-v5"), scales={"opt.gravity": 0.5, "body_mass": 2.0},
        ...                                     indices={"body_mass": ["thigh", "foot"]})
        >>> read_parameter(env, "opt.gravity")
        array([ 0.   ,  0.   , -4.905])
        >>> env = ParameterRandomizationWrapper(gym.make("CartPole-v1"), scales={"masspole": 2.0, "length": 1.5})
        >>> env.unwrapped.polemass_length  # recomputed: CartPole's step reads it
        0.15000000000000002

    Change logs:
        v0.1.0 - Initially added

    :param env: A Gymnasium environment (MuJoCo, classic control, or any other: see above)
    :param scales: Fixed factors, ``{field: factor}`` with factors in ``FACTOR_BOUNDS`` = ``[1e-6, 1e6]`` (e.g.
        ``{"body_mass": 1.5}``)
    :param scale_ranges: Per-episode uniform factor ranges, ``{field: (low, high)}`` with ``low <= high``, both in
        ``[1e-6, 1e6]`` (e.g. ``{"body_mass": (0.5, 1.5), "geom_friction": (0.8, 1.2)}``)
    :param indices: Optional ``{field: rows}`` restricting a field's scaling to these rows (first axis); each is a
        non-empty sequence of row indices (ints) and, on a MuJoCo env, names (strings), as :func:`resolve_rows`
    :raises TypeError: If ``env`` is not a Gymnasium environment, ``scales``, ``scale_ranges`` or ``indices`` is
        not a mapping (or None), a field name is not a string, a factor is not a number (booleans and strings
        included), a range is not a pair of numbers, or a row is neither an integer nor a string
    :raises ValueError: If nothing would be scaled, a field is unknown (the message names the env's fields) or
        given twice, a factor is not in ``[1e-6, 1e6]`` (NaN and infinite included), a range is invalid, a factor
        (or either end of a range) would take a field of our envs out of its bounds (``wall_prob`` out of
        ``[0, 1]``, ``dt`` out of ``(0, 1]``, ...: the message names the field and the value), an index list is empty or out of
        bounds, a row name is unknown (the message lists the names of its kind) or given where rows have no
        names (a non-MuJoCo env), ``indices`` selects rows of a scalar, or names a field that is not scaled
    """

    def __init__(
        self,
        env: gym.Env,
        scales: Mapping[str, float] | None = None,
        scale_ranges: Mapping[str, tuple[float, float]] | None = None,
        indices: Mapping[str, Sequence[int | str]] | None = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scales=scales, scale_ranges=scale_ranges, indices=indices)
        parameters = parameters_of(env)
        gym.Wrapper.__init__(self, env)
        self._fixed, self._ranges, fields, masks = self._check_args(parameters, scales, scale_ranges, indices)
        # Everything is checked: only now touch the env
        self._state = _ParameterLayers.of(env, parameters)
        self._layer = self._state.add(fields, masks)
        self._closed = False
        self._rng = np.random.default_rng()
        for field, factor in self._fixed.items():
            self._layer.set(field, factor)
        self._state.apply(masks)

    def _check_args(
        self, parameters: Parameters, scales: Any, scale_ranges: Any, indices: Any
    ) -> tuple[dict[str, float], dict[str, tuple[float, float]], dict[str, Field], dict[str, np.ndarray]]:
        """Validate the arguments; return the fixed factors, the ranges, the fields and the row mask of each field."""
        scales, scale_ranges = check_mapping("scales", scales), check_mapping("scale_ranges", scale_ranges)
        indices = check_mapping("indices", indices)
        for name, mapping in (("scales", scales), ("scale_ranges", scale_ranges), ("indices", indices)):
            for field in mapping:
                check_str(f"a key of {name}", field)
        both = sorted(set(scales) & set(scale_ranges))
        if both:
            raise ValueError(f"fields must be in either scales or scale_ranges, not both, got {both}")
        fixed = {field: check_float(f"scales[{field!r}]", factor, *FACTOR_BOUNDS) for field, factor in scales.items()}
        ranges = {f: check_interval(f"scale_ranges[{f!r}]", r, *FACTOR_BOUNDS) for f, r in scale_ranges.items()}
        names = [*fixed, *ranges]
        if not names:
            raise ValueError(
                f"{type(self).__name__} must scale at least one field: give scales or scale_ranges, "
                f"got scales={scales!r} and scale_ranges={scale_ranges!r}"
            )
        unused = sorted(set(indices) - set(names))
        if unused:
            raise ValueError(f"indices must name scaled fields (here {names}), got fields that are not scaled: {unused}")
        fields, masks = {}, {}
        for name in names:
            field = fields[name] = parameters.field("scales" if name in fixed else "scale_ranges", name)
            mask = np.ones(field.n_rows, dtype=bool)
            if name in indices:
                mask[:] = False
                mask[parameters.rows(f"indices[{name!r}]", field, indices[name])] = True
            masks[name] = mask
            self._check_bounds(parameters, field, mask, fixed.get(name), ranges.get(name))
        return fixed, ranges, fields, masks

    @staticmethod
    def _check_bounds(
        parameters: Parameters,
        field: Field,
        mask: np.ndarray,
        factor: float | None,
        factor_range: tuple[float, float] | None,
    ) -> None:
        """Refuse a factor (or either end of a range) that would take the field out of its bounds (a probability > 1)."""
        bounds = parameters.bounds(field.path)
        if bounds is None:
            return
        current = np.array(field.current(), dtype=np.float64)  # with the factors of the wrappers already there
        extremes = (factor,) if factor is not None else tuple(factor_range or ())
        for extreme in extremes:
            value = (
                current * extreme
                if field.scalar
                else np.where(mask.reshape(-1, *[1] * (current.ndim - 1)), current * extreme, current)
            )
            if outside_bounds(value, bounds):
                given = f"scales[{field.path!r}]" if factor is not None else f"scale_ranges[{field.path!r}]"
                raise ValueError(
                    f"{given} must keep {field.path} of {parameters.env_name} in {interval_text(bounds)}, got "
                    f"{factor if factor is not None else factor_range!r}, which gives {field.path} = {show_value(value)!r}"
                )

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
        :raises ValueError: If the factors of the stacked wrappers would take a field out of the env's bounds (a
            probability above 1): nothing is written, the env keeps its parameters
        """
        self._check_open("reset")
        if seed is not None:
            # derived stream, independent of the env's; stacked wrappers (serial > 0) get streams of their own
            serial = self._layer.serial
            self._rng = np.random.default_rng([seed, 0x5B3] if serial == 0 else [seed, 0x5B3, serial])
        previous = {field: factors.copy() for field, factors in self._layer.factors.items()}
        for field, (low, high) in self._ranges.items():
            self._layer.set(field, float(self._rng.uniform(low, high)))
        try:
            self._state.apply(self._layer.factors)
        except ValueError:  # stacked factors out of a field's bounds: nothing was written, keep the last factors
            self._layer.factors = previous
            raise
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
                f"{type(self).__name__}.{method}() after close(): the wrapper has removed its factors from the env; "
                "wrap the env again to shift its parameters"
            )

    def close(self) -> None:
        """Remove this wrapper's factors (the pristine values once no wrapper is left), then close the environment."""
        self._state.remove(self._layer)
        self._closed = True
        super().close()


__all__ = ["FACTOR_BOUNDS", "EffectiveFactor", "ParameterRandomizationWrapper"]
