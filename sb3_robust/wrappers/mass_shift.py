"""Physical-parameter shifts of any env: fixed factors (robustness tests) or per-episode draws (domain randomisation, EPOpt).

A *field* is a physical parameter the simulation reads at every step; which fields an env has depends on its family:

- MuJoCo envs (``env.unwrapped.model`` is a ``mujoco.MjModel``): every non-empty float array of the model
  (``body_mass``, ``geom_friction``, ``dof_damping``, ``actuator_gear``, ...) and every float field of ``model.opt``,
  written with a dot: the arrays ``opt.gravity``, ``opt.wind``, ``opt.magnetic``, ... (written in place, they are
  views on the simulation's C struct) and the scalars ``opt.timestep``, ``opt.density``, ``opt.viscosity``, ...
  (written back with ``setattr``). Rows (the first axis) may be selected by index or by the name of the MuJoCo
  object the field's prefix denotes (``body_`` a body, ``geom_`` a geom, ``jnt_`` a joint, ``dof_`` a joint: all
  its degrees of freedom, ``actuator_`` an actuator, ``site_``, ``tendon_``, ``cam_``, ``light_``, ``eq_``,
  ``pair_``, ...). MuJoCo's compile-time constants derived from them (``body_subtreemass``, ``dof_invweight0``,
  ...) are not recomputed.
- Gymnasium's classic-control envs: the attributes their dynamics read (CartPole: ``gravity``, ``masscart``,
  ``masspole``, ``length``, ``force_mag``, ``tau``; Pendulum: ``g``, ``m``, ``l``, ``max_speed``, ``max_torque``,
  ``dt``; Acrobot: ``LINK_LENGTH_1``, ``LINK_MASS_1``, ``LINK_MASS_2``, ``LINK_COM_POS_1``, ``LINK_COM_POS_2``,
  ``LINK_MOI``, ``MAX_VEL_1``, ``MAX_VEL_2``, ``dt``; MountainCar: ``force``, ``gravity``; MountainCarContinuous:
  ``power``), with the quantities derived from them recomputed after every change (CartPole's ``total_mass`` and
  ``polemass_length``). A limit that also bounds a space (Pendulum's ``max_speed``, ``max_torque``, Acrobot's
  ``MAX_VEL_1/2``) changes the dynamics only: the observation and action spaces keep their bounds.
- Our envs: :class:`~sb3_robust.envs.double_integrator.DoubleIntegratorEnv`'s ``dt`` (``A`` and ``B`` recomputed),
  ``Q``, ``R`` and ``action_limit`` (the clipping only: the action space keeps its bounds);
  :class:`~sb3_robust.envs.random_barrier.RandomBarrierEnv`'s ``room_size`` (the start, goal and red wall moved with
  it), ``wall_prob``, ``goal_reward``, ``step_reward`` and ``crash_reward``. Their values must stay within the env's
  own bounds (``wall_prob`` in ``[0, 1]``, ``dt`` in ``(0, 1]``, ``room_size`` in ``[2, 1e6]``, ...): a factor
  that would leave them is refused, at construction or (stacked random factors) at ``reset()``.
- Any other env: a fallback on the public attributes of ``env.unwrapped`` that are Python floats (not bools or
  ints) or non-empty float arrays; nothing derived from them is recomputed there (an env that caches a product
  of its parameters at construction will not see the change in it).

Stacked wrappers compose honestly: the pristine values of every scaled field (the values before any of these
wrappers touched it) and one per-row factor array per wrapper ("layer") live in one shared state object on
``env.unwrapped`` (attribute ``_sb3_robust_parameter_layers``); every wrapper writes
``pristine * product(all layers' factors)`` into the simulation, and reports that product, the factor the
simulation uses. :func:`parameter_fields`, :func:`read_parameter` and :func:`resolve_rows` list the fields of an
env, read back what the simulation uses, and turn row names into indices.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control import (
    AcrobotEnv,
    CartPoleEnv,
    Continuous_MountainCarEnv,
    MountainCarEnv,
    PendulumEnv,
)

from sb3_robust.common.checks import (
    check_float,
    check_int,
    check_interval,
    check_mapping,
    check_str,
    check_str_sequence,
)
from sb3_robust.envs.double_integrator import MAX_DT, MAX_MAGNITUDE, DoubleIntegratorEnv
from sb3_robust.envs.random_barrier import MAX_REWARD, MAX_ROOM_SIZE, MIN_ROOM_SIZE, RandomBarrierEnv

EffectiveFactor = float | np.ndarray  # one float if every scaled row shares it, else one factor per row

#: Bounds of every factor (of ``scales``, of both ends of a ``scale_ranges`` pair, of ``MassShiftWrapper``'s
#: ``scale``): a factor that passes cannot overflow float32 by itself (``1e6`` times a float32-sized value)
FACTOR_BOUNDS: tuple[float, float] = (1e-6, 1e6)

Bounds = tuple[float, float, bool]  # (low, high, low_open): the closed (or left-open) interval a field must stay in


def _mujoco_model(env: gym.Env, wrapper: str) -> Any:
    """Return ``env.unwrapped.model`` or raise a TypeError for non-MuJoCo envs."""
    model = getattr(env.unwrapped, "model", None)
    if model is None or not hasattr(model, "body_mass"):
        raise TypeError(
            f"{wrapper} requires a MuJoCo environment exposing `env.unwrapped.model` (a mujoco.MjModel), "
            f"got {env.unwrapped!r} ({type(env.unwrapped).__name__})"
        )
    return model


def _is_float_array(value: Any) -> bool:
    return isinstance(value, np.ndarray) and np.issubdtype(value.dtype, np.floating) and value.ndim >= 1 and value.size > 0


# ------------------------------------------------------------------------------------------------- the fields
class _Field:
    """
    One scalable field: where it lives (an attribute of ``root``, or a dotted chain such as ``opt.gravity``), how it
    is written, and, once captured, its pristine value.

    ``plain``: a Python attribute, written with ``setattr`` (an array too: the env's original array object is never
    mutated) and restored by ``setattr`` or, for a class attribute, by deleting the instance's copy. Otherwise a
    field of a MuJoCo struct: arrays are views written in place, scalars pybind properties written with ``setattr``.
    """

    def __init__(self, root: Any, path: str, plain: bool) -> None:
        self.path, self._root, self._plain = path, root, plain
        *self._parents, self._attr = path.split(".")
        value = self.current()
        self.scalar = not isinstance(value, np.ndarray)
        self.n_rows = 1 if self.scalar else len(value)
        self._pristine: Any = None
        self._class_level = False

    def _holder(self) -> Any:
        holder = self._root
        for part in self._parents:
            holder = getattr(holder, part)
        return holder

    def current(self) -> Any:
        """The value the simulation uses now (for a MuJoCo array, a view)."""
        return getattr(self._holder(), self._attr)

    @property
    def pristine(self) -> Any:
        """The value before any layer scaled the field (None until :meth:`capture`)."""
        return self._pristine

    def capture(self) -> None:
        """Remember the pristine value (before any layer scales the field)."""
        holder, value = self._holder(), self.current()
        self._pristine = value if self.scalar else value.copy()
        # a class attribute (Acrobot's LINK_MASS_1): setattr shadows it on the instance, restoring deletes the shadow
        namespace = getattr(holder, "__dict__", None)
        self._class_level = self._plain and namespace is not None and self._attr not in namespace

    def write(self, factor: np.ndarray) -> None:
        """Write ``pristine * factor`` (``factor``: one per row, broadcast over the other axes)."""
        holder = self._holder()
        if self.scalar:
            setattr(holder, self._attr, float(self._pristine) * float(factor[0]))
            return
        value = self._pristine * factor.reshape(-1, *([1] * (self._pristine.ndim - 1)))  # (rows, 1, ...)
        if self._plain:
            setattr(holder, self._attr, value.astype(self._pristine.dtype))
        else:
            getattr(holder, self._attr)[:] = value  # in place: the array is a view on the C struct

    def restore(self) -> None:
        """Put the pristine value back exactly."""
        holder = self._holder()
        if self._class_level:
            if self._attr in vars(holder):
                delattr(holder, self._attr)
        elif self.scalar:
            setattr(holder, self._attr, self._pristine)
        elif self._plain:
            setattr(holder, self._attr, self._pristine.copy())
        else:
            getattr(holder, self._attr)[:] = self._pristine


@dataclass(frozen=True)
class _Physics:
    """The physical fields of an env class, and how to recompute the quantities its dynamics derive from them."""

    fields: tuple[str, ...]
    derived: tuple[str, ...] = ()
    derive: Callable[[Any], None] | None = None
    bounds: Mapping[str, Bounds] = dataclass_field(default_factory=dict)  # field -> the interval its values must stay in


def _derive_cartpole(env: Any) -> None:
    # CartPoleEnv.__init__ computes these once and step() reads them, not the masses and the length
    env.total_mass = env.masspole + env.masscart
    env.polemass_length = env.masspole * env.length


def _derive_double_integrator(env: Any) -> None:
    # A = [[I, dt I], [0, I]] and B = [[dt^2 I], [dt I]] are built from dt; step() and the oracle read A and B
    env.update_dynamics()


def _derive_random_barrier(env: Any) -> None:
    # the start (0.5 L, 0.1 L), the goal and the red wall are placed from L = room_size; step() reads those
    env.update_geometry()


# The physical parameters of Gymnasium's classic-control envs (matched by isinstance on env.unwrapped): the
# attributes their step() reads, as in gymnasium 1.4's source. Acrobot's LINK_LENGTH_2 is left out (only render()
# reads it; its dynamics use LINK_COM_POS_2), and so are Acrobot's and MountainCarContinuous's gravity, constants
# inside step(). A limit that also bounds a space (Pendulum's max_speed and max_torque, Acrobot's MAX_VEL_1/2)
# changes the dynamics only: the spaces, the agent's interface, keep the bounds they were built with.
_CLASSIC_CONTROL: dict[type, _Physics] = {
    CartPoleEnv: _Physics(
        ("gravity", "masscart", "masspole", "length", "force_mag", "tau"),
        derived=("total_mass", "polemass_length"),
        derive=_derive_cartpole,
    ),
    PendulumEnv: _Physics(("g", "m", "l", "max_speed", "max_torque", "dt")),
    AcrobotEnv: _Physics(
        (
            "LINK_LENGTH_1",
            "LINK_MASS_1",
            "LINK_MASS_2",
            "LINK_COM_POS_1",
            "LINK_COM_POS_2",
            "LINK_MOI",
            "MAX_VEL_1",
            "MAX_VEL_2",
            "dt",
        )
    ),
    MountainCarEnv: _Physics(("force", "gravity")),
    Continuous_MountainCarEnv: _Physics(("power",)),
    # Our envs. DoubleIntegrator: gamma and horizon are the oracle's only, the initial box and the state are not
    # physics; action_limit bounds the action space too (changes the clipping only, like Pendulum's max_torque).
    DoubleIntegratorEnv: _Physics(
        ("dt", "Q", "R", "action_limit"),
        derived=("A", "B"),
        derive=_derive_double_integrator,
        bounds={
            "dt": (0.0, MAX_DT, True),
            "Q": (0.0, MAX_MAGNITUDE, False),
            "R": (0.0, MAX_MAGNITUDE, False),
            "action_limit": (0.0, MAX_MAGNITUDE, True),
        },
    ),
    # Random Barrier: the layout follows room_size (recomputed); wall_prob is a probability
    RandomBarrierEnv: _Physics(
        ("room_size", "wall_prob", "goal_reward", "step_reward", "crash_reward"),
        derive=_derive_random_barrier,
        bounds={
            "room_size": (MIN_ROOM_SIZE, MAX_ROOM_SIZE, False),
            "wall_prob": (0.0, 1.0, False),
            **{name: (-MAX_REWARD, MAX_REWARD, False) for name in ("goal_reward", "step_reward", "crash_reward")},
        },
    ),
}

# The MuJoCo fields listed first in error messages (those the model has); parameter_fields(env) lists all
_MUJOCO_PHYSICAL = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "body_gravcomp",
    "geom_friction",
    "geom_size",
    "geom_solref",
    "geom_solimp",
    "geom_margin",
    "jnt_stiffness",
    "jnt_range",
    "dof_damping",
    "dof_armature",
    "dof_frictionloss",
    "actuator_gear",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_forcerange",
    "actuator_ctrlrange",
    "tendon_stiffness",
    "tendon_damping",
    "tendon_frictionloss",
    "opt.gravity",
    "opt.wind",
    "opt.magnetic",
    "opt.density",
    "opt.viscosity",
    "opt.timestep",
)

# Field prefix -> (object kind, mujoco.mjtObj member, the model's count of that kind): how a row name is looked up.
# dof_ fields have one row per degree of freedom: a joint name selects all the dofs of that joint.
_MUJOCO_KINDS: dict[str, tuple[str, str, str]] = {
    "body": ("body", "mjOBJ_BODY", "nbody"),
    "geom": ("geom", "mjOBJ_GEOM", "ngeom"),
    "jnt": ("joint", "mjOBJ_JOINT", "njnt"),
    "dof": ("joint", "mjOBJ_JOINT", "nv"),
    "actuator": ("actuator", "mjOBJ_ACTUATOR", "nu"),
    "site": ("site", "mjOBJ_SITE", "nsite"),
    "tendon": ("tendon", "mjOBJ_TENDON", "ntendon"),
    "cam": ("camera", "mjOBJ_CAMERA", "ncam"),
    "light": ("light", "mjOBJ_LIGHT", "nlight"),
    "eq": ("equality", "mjOBJ_EQUALITY", "neq"),
    "pair": ("pair", "mjOBJ_PAIR", "npair"),
    "exclude": ("exclude", "mjOBJ_EXCLUDE", "nexclude"),
    "sensor": ("sensor", "mjOBJ_SENSOR", "nsensor"),
    "mat": ("material", "mjOBJ_MATERIAL", "nmat"),
    "mesh": ("mesh", "mjOBJ_MESH", "nmesh"),
    "hfield": ("hfield", "mjOBJ_HFIELD", "nhfield"),
    "tex": ("texture", "mjOBJ_TEXTURE", "ntex"),
    "skin": ("skin", "mjOBJ_SKIN", "nskin"),
    "flex": ("flex", "mjOBJ_FLEX", "nflex"),
    "key": ("key", "mjOBJ_KEY", "nkey"),
    "numeric": ("numeric", "mjOBJ_NUMERIC", "nnumeric"),
    "tuple": ("tuple", "mjOBJ_TUPLE", "ntuple"),
}


def _as_rows(name: str, rows: Any) -> list[Any]:
    """The elements of a non-empty, ordered, one-dimensional sequence of row indices or names."""
    if isinstance(rows, np.ndarray):
        if rows.ndim != 1:
            raise ValueError(f"{name} must be one-dimensional, got an array of shape {rows.shape}")
        rows = list(rows)
    if isinstance(rows, (str, bytes)) or not isinstance(rows, Sequence):
        raise TypeError(f"{name} must be a sequence (list or tuple) of row indices (ints) or names (strings), got {rows!r}")
    if not rows:
        raise ValueError(f"{name} must contain at least 1 value(s), got {rows!r}")
    return list(rows)


class _Parameters:
    """The fields of one env (``target``: the object the shared state belongs to) and how to read and write them."""

    plain = True  # fields are Python attributes (see _Field)
    derived: tuple[str, ...] = ()  # quantities recomputed from the fields by derive()

    def __init__(self, env: gym.Env, target: Any) -> None:
        self.env, self.target = env.unwrapped, target
        self.env_name = type(self.env).__name__

    def fields(self) -> list[str]:
        """The scalable fields."""
        raise NotImplementedError

    def field(self, name: str, path: Any) -> _Field:
        """The field ``path`` (``name``: the parameter giving it, for the message), or a ValueError naming the fields."""
        path = check_str(name, path)
        if path not in self.fields():
            raise ValueError(self._unknown(name, path))
        return _Field(self.target, path, plain=self.plain)

    def _unknown(self, name: str, path: str) -> str:
        raise NotImplementedError

    def rows(self, name: str, field: _Field, rows: Any) -> list[int]:
        """Row indices of ``rows`` (ints, or names where the family has them), in order, each once."""
        if field.scalar:
            raise ValueError(f"{name}: {field.path!r} is a scalar, it has no rows to select, got {rows!r}")
        resolved: list[int] = []
        for i, row in enumerate(_as_rows(name, rows)):
            if isinstance(row, str):
                found = self._named_rows(f"{name}[{i}]", field, str(check_str(f"{name}[{i}]", row)))
            else:
                found = [check_int(f"{name}[{i}]", row, 0, field.n_rows - 1)]
            resolved += [index for index in found if index not in resolved]
        return resolved

    def _named_rows(self, name: str, field: _Field, row: str) -> list[int]:
        raise ValueError(
            f"{name}: rows of {self.env_name}'s fields are selected by index (names need a MuJoCo model), got {row!r}"
        )

    def derive(self) -> None:
        """Recompute the quantities the dynamics derive from the fields (after every write)."""

    def bounds(self, path: str) -> Bounds | None:
        """The interval ``(low, high, low_open)`` the values of field ``path`` must stay in, or None (any value)."""
        return None

    def snapshot(self) -> dict[str, Any]:
        """The derived quantities as they are before any layer (restored exactly once no layer is left)."""
        return {}

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        """Put back the derived quantities of :meth:`snapshot`."""


class _MujocoParameters(_Parameters):
    """A MuJoCo model: its non-empty float arrays, and the float fields of ``model.opt`` (``opt.gravity``, ...)."""

    plain = False

    def fields(self) -> list[str]:
        model = self.target
        arrays = [name for name in dir(model) if not name.startswith("_") and _is_float_array(getattr(model, name, None))]
        options = [
            f"opt.{name}"
            for name in dir(model.opt)
            if not name.startswith("_") and (_is_float_array(value := getattr(model.opt, name, None)) or type(value) is float)
        ]
        return sorted(arrays) + sorted(options)

    def _unknown(self, name: str, path: str) -> str:
        fields = self.fields()
        physical = [field for field in _MUJOCO_PHYSICAL if field in fields]
        holder, *rest = path.split(".", 1)
        value = getattr(self.target.opt, rest[0], None) if holder == "opt" and rest else getattr(self.target, path, None)
        why = ""
        if value is not None:  # it exists, but is not a float field
            why = (
                f" (an array of {value.dtype})" if isinstance(value, np.ndarray) else f" (not a float: {type(value).__name__})"
            )
        return (
            f"{name} must name a field of the MuJoCo model of {self.env_name} (a non-empty float array of the model or a "
            f"float field of model.opt), got {path!r}{why}. Physical fields: {', '.join(physical)}; "
            f"sb3_robust.wrappers.parameter_fields(env) lists all {len(fields)}"
        )

    def _named_rows(self, name: str, field: _Field, row: str) -> list[int]:
        import mujoco

        model = self.target
        prefix = field.path.split("_", 1)[0] if "_" in field.path and "." not in field.path else None
        if prefix not in _MUJOCO_KINDS:
            kinds = ", ".join(f"{key}_" for key in _MUJOCO_KINDS)
            raise ValueError(
                f"{name}: rows of {field.path!r} have no names (row names need a field named after a kind of MuJoCo "
                f"object: {kinds}); give indices, got {row!r}"
            )
        kind, obj, count = _MUJOCO_KINDS[prefix]
        if field.n_rows != getattr(model, count):
            raise ValueError(
                f"{name}: {field.path!r} does not have one row per {kind} ({field.n_rows} rows, {getattr(model, count)} "
                f"{kind}s), so its rows have no names; give indices, got {row!r}"
            )
        objtype = getattr(mujoco.mjtObj, obj)
        index = mujoco.mj_name2id(model, objtype, row)
        n_objects = model.njnt if prefix == "dof" else field.n_rows
        if index < 0:
            names = [mujoco.mj_id2name(model, objtype, i) for i in range(n_objects)]
            named = [n for n in names if n]
            unnamed = (
                f" and {len(names) - len(named)} unnamed one(s) (select those by index)" if len(named) < len(names) else ""
            )
            raise ValueError(
                f"{name}: unknown {kind} in {field.path!r}, got {row!r}; {kind} names in the model: {named}{unnamed}"
            )
        if prefix == "dof":
            return [int(dof) for dof in np.flatnonzero(model.dof_jntid == index)]
        return [int(index)]


class _AttributeParameters(_Parameters):
    """Attributes of ``env.unwrapped``: the registered physics of its class, or its public float attributes."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env, env.unwrapped)
        self.physics = next((p for cls, p in _CLASSIC_CONTROL.items() if isinstance(self.env, cls)), None)
        if self.physics is not None:
            self.derived = self.physics.derived

    def fields(self) -> list[str]:
        if self.physics is not None:
            return [
                name
                for name in self.physics.fields
                if _is_float_array(value := getattr(self.env, name, None))
                or (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)))
            ]
        return sorted(
            name for name, value in _public_attributes(self.env).items() if _is_float_array(value) or isinstance(value, float)
        )

    def _unknown(self, name: str, path: str) -> str:
        fields = self.fields()
        listing = f"its fields: {', '.join(fields)}" if fields else "it has none"
        if self.physics is None:
            registered = ", ".join(cls.__name__ for cls in _CLASSIC_CONTROL)
            return (
                f"{name} must name a public float attribute of {self.env_name} (not one of the envs with registered "
                f"physics: {registered}), got {path!r}; {listing}"
            )
        hint = f" ({path} is derived from them, recomputed after every change: scale those)" if path in self.derived else ""
        return f"{name} must name a physical parameter of {self.env_name}, got {path!r}{hint}; {listing}"

    def derive(self) -> None:
        if self.physics is not None and self.physics.derive is not None:
            self.physics.derive(self.env)

    def bounds(self, path: str) -> Bounds | None:
        return None if self.physics is None else self.physics.bounds.get(path)

    def snapshot(self) -> dict[str, Any]:
        return {name: getattr(self.env, name) for name in self.derived}

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        # recompute from the pristine fields (what derive() computes without a name: the Random Barrier's layout),
        # then put the named derived quantities back exactly as they were
        self.derive()
        for name, value in snapshot.items():
            setattr(self.env, name, value)


def _public_attributes(obj: Any) -> dict[str, Any]:
    """Public attributes of ``obj``: its class attributes (base classes first) overridden by its instance's."""
    found: dict[str, Any] = {}
    for cls in reversed(type(obj).__mro__):
        found.update(vars(cls))
    for name, value in vars(obj).items():
        if not hasattr(type(found.get(name)), "__set__"):  # a property (data descriptor) hides the instance's value
            found[name] = value
    return {name: value for name, value in found.items() if not name.startswith("_")}


def _parameters(env: Any, name: str = "env") -> _Parameters:
    """The parameter family of ``env``: a MuJoCo model, or the attributes of ``env.unwrapped``."""
    if not isinstance(env, gym.Env):
        raise TypeError(f"{name} must be a Gymnasium env, got {env!r}")
    model = getattr(env.unwrapped, "model", None)
    if model is not None and hasattr(model, "body_mass") and hasattr(model, "opt"):
        return _MujocoParameters(env, model)
    return _AttributeParameters(env)


# ---------------------------------------------------------------------------------------------- public helpers
def parameter_fields(env: gym.Env) -> list[str]:
    """
    The fields a :class:`ParameterRandomizationWrapper` can scale on ``env``.

    For a MuJoCo env, every non-empty float array of ``env.unwrapped.model`` (sorted), then the float fields of
    ``model.opt`` as ``"opt.<name>"`` (``opt.gravity``, ``opt.timestep``, ...); for Gymnasium's classic-control
    envs, their physical parameters (listed in :mod:`sb3_robust.wrappers.mass_shift`); for any other env, the public
    attributes of ``env.unwrapped`` that are Python floats or non-empty float arrays (sorted).

    Example:
        >>> import gymnasium as gym
        >>> from sb3_robust.wrappers import parameter_fields
        >>> parameter_fields(gym.make("CartPole-v1"))
        ['gravity', 'masscart', 'masspole', 'length', 'force_mag', 'tau']
        >>> "opt.gravity" in parameter_fields(gym.make("InvertedPendulum-v5"))
        True

    :param env: A Gymnasium env (wrapped or not)
    :return: The field names
    :raises TypeError: If ``env`` is not a Gymnasium env
    """
    return _parameters(env).fields()


def read_parameter(env: gym.Env, field: str) -> np.ndarray:
    """
    The value of ``field`` the simulation uses now (to check that a factor reached it).

    Example:
        >>> import gymnasium as gym
        >>> from sb3_robust.wrappers import ParameterRandomizationWrapper, read_parameter
        >>> env = ParameterRandomizationWrapper(gym.make("CartPole-v1"), scales={"masspole": 2.0})
        >>> read_parameter(env, "masspole"), read_parameter(env, "total_mass")
        (array(0.2), array(1.2))

    :param env: A Gymnasium env (wrapped or not)
    :param field: A field of :func:`parameter_fields`, or a quantity the registered physics derives from them
        (CartPole's ``total_mass`` and ``polemass_length``)
    :return: A float64 copy of the value (shape ``()`` for a scalar attribute)
    :raises TypeError: If ``env`` is not a Gymnasium env or ``field`` is not a string
    :raises ValueError: If ``field`` is not a field of the env (the message names those it has)
    """
    parameters = _parameters(env)
    if check_str("field", field) in parameters.derived:
        return np.array(getattr(parameters.env, field), dtype=np.float64)
    return np.array(parameters.field("field", field).current(), dtype=np.float64)


def resolve_rows(env: gym.Env, field: str, rows: Sequence[int | str]) -> list[int]:
    """
    The row indices (first axis of ``field``) of ``rows``, given as indices or, on a MuJoCo env, names: what
    ``indices`` of :class:`ParameterRandomizationWrapper` uses.

    A name is looked up by the field's prefix (``body_mass``: a body, ``geom_friction``: a geom, ``jnt_``: a joint,
    ``dof_damping``: a joint, giving all its degrees of freedom, ``actuator_gear``: an actuator, and ``site_``,
    ``tendon_``, ``cam_``, ``light_``, ``eq_``, ``pair_``, ...).

    Example:
        >>> import gymnasium as gym
        >>> from sb3_robust.wrappers import resolve_rows
        >>> env = gym.make("Hopper-v5")
        >>> resolve_rows(env, "body_mass", ["thigh", "foot"]), resolve_rows(env, "dof_damping", ["rootx", 5])
        ([2, 4], [0, 5])

    :param env: A Gymnasium env (wrapped or not)
    :param field: A field of :func:`parameter_fields`
    :param rows: A non-empty sequence of row indices (ints) and names (strings, MuJoCo only)
    :return: The row indices, in the order given, each once
    :raises TypeError: If ``env`` is not a Gymnasium env, ``field`` not a string, ``rows`` not a sequence, or a
        row neither an int nor a string
    :raises ValueError: If ``field`` is unknown or a scalar, ``rows`` is empty, an index is out of range, or a name
        is unknown (the message lists the names of that kind), or names are given where the rows have none
    """
    parameters = _parameters(env)
    return parameters.rows("rows", parameters.field("field", field), rows)


def _outside(value: Any, bounds: Bounds) -> bool:
    """Whether some entry of ``value`` (a number or an array) leaves the interval ``bounds``."""
    low, high, low_open = bounds
    values = np.asarray(value, dtype=np.float64)
    return bool(np.any((values <= low) if low_open else (values < low)) or np.any(values > high))


def _show(value: Any) -> Any:
    """A value for a message: a Python float, or a nested list."""
    values = np.asarray(value, dtype=np.float64)
    return float(values) if values.ndim == 0 else values.tolist()


def _interval_text(bounds: Bounds) -> str:
    low, high, low_open = bounds
    return f"{'(' if low_open else '['}{low:g}, {high:g}]"


# ----------------------------------------------------------------------------------------------- shared state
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

    def __init__(self, owner: Any, parameters: _Parameters) -> None:
        self.owner, self.parameters = owner, parameters
        self.fields: dict[str, _Field] = {}
        self.layers: list[_Layer] = []
        self._serial = 0
        self._derived = parameters.snapshot()

    @classmethod
    def of(cls, env: gym.Env, parameters: _Parameters) -> _ParameterLayers:
        """The shared state of ``env.unwrapped`` (created on first use, or when its MuJoCo model was replaced)."""
        owner = env.unwrapped
        state = getattr(owner, cls.ATTRIBUTE, None)
        if not isinstance(state, cls) or state.parameters.target is not parameters.target:
            state = cls(owner, parameters)
            setattr(owner, cls.ATTRIBUTE, state)
        return state

    def add(self, fields: Mapping[str, _Field], masks: Mapping[str, np.ndarray]) -> _Layer:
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
            if _outside(value, bounds):
                raise ValueError(
                    f"the stacked factors on {field} (product {self.effective(field)!r}) would set {field} of "
                    f"{self.parameters.env_name} outside {_interval_text(bounds)}, got {field} = {_show(value)!r}"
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


# ---------------------------------------------------------------------------------------------------- wrappers
class ParameterRandomizationWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """
    Scale physical parameters of any env (MuJoCo model arrays, classic-control attributes, ...) by fixed or
    per-episode random factors.

    The mechanism behind mass-shift robustness tests and EPOpt / domain randomisation (Rajeswaran et al.,
    2017): every field in ``scales`` is scaled by a fixed factor, every field in ``scale_ranges`` by a factor
    drawn uniformly from its range at each ``reset()`` (1.0 until the first ``reset()``). One scalar factor per
    field (all rows and columns of e.g. ``geom_friction`` are scaled together); ``indices`` restricts a field
    to some rows (e.g. bodies for ``body_mass``). A wrapper that would scale nothing (no field in ``scales``
    nor in ``scale_ranges``) is an error rather than a silent identity.

    The fields (:func:`parameter_fields` lists them for an env):

    - MuJoCo envs: every non-empty float array of ``env.unwrapped.model`` (``body_mass``, ``body_inertia``,
      ``geom_friction``, ``dof_damping``, ``actuator_gear``, ...) and every float field of ``model.opt``, dotted:
      the arrays ``opt.gravity``, ``opt.wind``, ``opt.magnetic`` (written in place into the simulation) and the
      scalars ``opt.timestep``, ``opt.density``, ``opt.viscosity``, ... (written back with ``setattr``; a scalar
      has no rows for ``indices``). Rows may be given by name, looked up by the field's prefix: ``body_`` a
      body, ``geom_`` a geom, ``jnt_`` a joint, ``dof_`` a joint (all its degrees of freedom), ``actuator_`` an
      actuator, and ``site_``, ``tendon_``, ``cam_``, ``light_``, ``eq_``, ``pair_``, ... (:func:`resolve_rows`).
    - Gymnasium's classic-control envs: the attributes their dynamics read (see :mod:`sb3_robust.wrappers.mass_shift`:
      CartPole's ``masspole``, ``length``, ``force_mag``, ..., Pendulum's ``m``, ``l``, ``g``, ...); the quantities
      derived from them (CartPole's ``total_mass`` and ``polemass_length``) are recomputed after every change.
    - Our envs: DoubleIntegrator's ``dt`` (``A``, ``B`` recomputed), ``Q``, ``R``, ``action_limit``; Random
      Barrier's ``room_size`` (layout recomputed), ``wall_prob``, rewards; a factor that would take one out of
      the env's bounds (``wall_prob`` > 1, ``dt`` > 1, ...) is a ValueError naming the field and the value.
    - Any other env: the public attributes of ``env.unwrapped`` that are Python floats or non-empty float arrays
      (a fallback: nothing derived from them is recomputed). Scalars and arrays are written back with ``setattr``.

    Composition: factors always multiply the PRISTINE values (those before any of these wrappers touched the
    env), so they never compound across episodes; stacked wrappers (this one and
    :class:`MassShiftWrapper`, in any order and number) multiply: on every row, the simulation uses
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
        parameters = _parameters(env)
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
        self, parameters: _Parameters, scales: Any, scale_ranges: Any, indices: Any
    ) -> tuple[dict[str, float], dict[str, tuple[float, float]], dict[str, _Field], dict[str, np.ndarray]]:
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
        parameters: _Parameters,
        field: _Field,
        mask: np.ndarray,
        factor: float | None,
        factor_range: tuple[float, float] | None,
    ) -> None:
        """Refuse a factor (or either end of a range) that would take the field out of its bounds (a probability > 1)."""
        bounds = parameters.bounds(field.path)
        if bounds is None:
            return
        current = np.array(field.current(), dtype=np.float64)  # with the factors of the wrappers already there
        for extreme in (factor,) if factor is not None else factor_range:
            value = (
                current * extreme
                if field.scalar
                else np.where(mask.reshape(-1, *[1] * (current.ndim - 1)), current * extreme, current)
            )
            if _outside(value, bounds):
                given = f"scales[{field.path!r}]" if factor is not None else f"scale_ranges[{field.path!r}]"
                raise ValueError(
                    f"{given} must keep {field.path} of {parameters.env_name} in {_interval_text(bounds)}, got "
                    f"{factor if factor is not None else factor_range!r}, which gives {field.path} = {_show(value)!r}"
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
