"""
The physical parameters ("fields") of an env that :class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` can
scale: which fields an env family has, how each is read and written, and the quantities derived from them.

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

:func:`parameter_fields`, :func:`read_parameter` and :func:`resolve_rows` list the fields of an env, read back what
the simulation uses, and turn row names into indices. :class:`Field`, :class:`Parameters` and :func:`parameters_of`
are the building blocks of :mod:`sb3_robust.wrappers.parameters`.

Layers: this module knows our environments (their bounds, :mod:`sb3_robust.envs`); the environments never import
the wrappers.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control import (
    AcrobotEnv,
    CartPoleEnv,
    Continuous_MountainCarEnv,
    MountainCarEnv,
    PendulumEnv,
)

from sb3_robust.common.checks import check_int, check_str
from sb3_robust.envs.double_integrator import MAX_DT, MAX_MAGNITUDE, DoubleIntegratorEnv
from sb3_robust.envs.random_barrier import MAX_REWARD, MAX_ROOM_SIZE, MIN_ROOM_SIZE, RandomBarrierEnv

Bounds = tuple[float, float, bool]  # (low, high, low_open): the closed (or left-open) interval a field must stay in


def _is_float_array(value: Any) -> bool:
    return isinstance(value, np.ndarray) and np.issubdtype(value.dtype, np.floating) and value.ndim >= 1 and value.size > 0


class Field:
    """
    One scalable field: where it lives (an attribute of ``root``, or a dotted chain such as ``opt.gravity``), how it
    is written, and, once captured, its pristine value.

    ``plain``: a Python attribute, written with ``setattr`` (an array too: the env's original array object is never
    mutated) and restored by ``setattr`` or, for a class attribute, by deleting the instance's copy. Otherwise a
    field of a MuJoCo struct: arrays are views written in place, scalars pybind properties written with ``setattr``.

    :param root: The object holding the field (``env.unwrapped``, or its ``mujoco.MjModel``)
    :param path: The field's name, dotted for a nested one (``opt.gravity``)
    :param plain: Whether the field is a Python attribute (rather than a field of a MuJoCo struct)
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
        """
        Write ``pristine * factor`` into the simulation.

        :param factor: One factor per row, broadcast over the other axes
        """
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


class Parameters:
    """
    The fields of one env family and how to read and write them (:func:`parameters_of` picks the family).

    :param env: The env (wrapped or not)
    :param target: The object holding the fields (``env.unwrapped`` or its MuJoCo model)
    """

    plain = True  # fields are Python attributes (see Field)
    derived: tuple[str, ...] = ()  # quantities recomputed from the fields by derive()

    def __init__(self, env: gym.Env, target: Any) -> None:
        self.env, self.target = env.unwrapped, target
        self.env_name = type(self.env).__name__

    def fields(self) -> list[str]:
        """The scalable fields."""
        raise NotImplementedError

    def field(self, name: str, path: Any) -> Field:
        """
        The field ``path``.

        :param name: The parameter giving it, for the message
        :param path: The field's name
        :return: The field
        :raises ValueError: If the env has no such field (the message names those it has)
        """
        path = check_str(name, path)
        if path not in self.fields():
            raise ValueError(self._unknown(name, path))
        return Field(self.target, path, plain=self.plain)

    def _unknown(self, name: str, path: str) -> str:
        raise NotImplementedError

    def rows(self, name: str, field: Field, rows: Any) -> list[int]:
        """
        Row indices of ``rows``, in order, each once.

        :param name: The parameter giving them, for the message
        :param field: The field whose rows they are
        :param rows: Row indices (ints) or, where the family has them, names
        :return: The indices
        """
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

    def _named_rows(self, name: str, field: Field, row: str) -> list[int]:
        raise ValueError(
            f"{name}: rows of {self.env_name}'s fields are selected by index (names need a MuJoCo model), got {row!r}"
        )

    def derive(self) -> None:
        """Recompute the quantities the dynamics derive from the fields (after every write)."""

    def bounds(self, path: str) -> Bounds | None:
        """
        The interval the values of a field must stay in.

        :param path: The field
        :return: ``(low, high, low_open)``, or None (any value)
        """
        return None

    def snapshot(self) -> dict[str, Any]:
        """The derived quantities as they are before any layer (restored exactly once no layer is left)."""
        return {}

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        """
        Put back the derived quantities of :meth:`snapshot`.

        :param snapshot: What :meth:`snapshot` returned
        """


class _MujocoParameters(Parameters):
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

    def _named_rows(self, name: str, field: Field, row: str) -> list[int]:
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


class _AttributeParameters(Parameters):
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


def parameters_of(env: Any, name: str = "env") -> Parameters:
    """
    The parameter family of ``env``: a MuJoCo model, or the attributes of ``env.unwrapped``.

    :param env: A Gymnasium env (wrapped or not)
    :param name: The argument's name, for the message
    :return: Its fields
    :raises TypeError: If ``env`` is not a Gymnasium env
    """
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
    envs, their physical parameters (listed in :mod:`sb3_robust.wrappers.fields`); for any other env, the public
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
    return parameters_of(env).fields()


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
    parameters = parameters_of(env)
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
    parameters = parameters_of(env)
    return parameters.rows("rows", parameters.field("field", field), rows)


def outside_bounds(value: Any, bounds: Bounds) -> bool:
    """
    Whether some entry of ``value`` leaves the interval ``bounds``.

    :param value: A number or an array
    :param bounds: ``(low, high, low_open)``
    :return: True if an entry is outside
    """
    low, high, low_open = bounds
    values = np.asarray(value, dtype=np.float64)
    return bool(np.any((values <= low) if low_open else (values < low)) or np.any(values > high))


def show_value(value: Any) -> Any:
    """
    A value for a message.

    :param value: A number or an array
    :return: A Python float, or a nested list
    """
    values = np.asarray(value, dtype=np.float64)
    return float(values) if values.ndim == 0 else values.tolist()


def interval_text(bounds: Bounds) -> str:
    """
    An interval for a message, ``[low, high]`` or ``(low, high]``.

    :param bounds: ``(low, high, low_open)``
    :return: The text
    """
    low, high, low_open = bounds
    return f"{'(' if low_open else '['}{low:g}, {high:g}]"


__all__ = [
    "Bounds",
    "Field",
    "Parameters",
    "interval_text",
    "outside_bounds",
    "parameter_fields",
    "parameters_of",
    "read_parameter",
    "resolve_rows",
    "show_value",
]
