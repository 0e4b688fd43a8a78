"""Tests of ParameterRandomizationWrapper on any env family and of parameter_fields / read_parameter / resolve_rows."""

import re
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from sb3_robust.wrappers import (
    MassShiftWrapper,
    ParameterRandomizationWrapper,
    parameter_fields,
    read_parameter,
    resolve_rows,
)

PRW = ParameterRandomizationWrapper
LAYERS = "_sb3_robust_parameter_layers"  # the shared state our parameter wrappers attach to env.unwrapped

# A free-floating body (6 dofs on one joint) carrying a hinged arm: names of every kind resolve_rows supports here
TINY_XML = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="base" pos="0 0 1">
      <joint name="root" type="free"/>
      <geom name="base_geom" type="box" size="0.1 0.1 0.1" mass="2"/>
      <site name="tip" pos="0 0 0.1"/>
      <body name="arm" pos="0.2 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.5"/>
        <geom name="arm_geom" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor" joint="hinge" gear="3"/>
  </actuator>
</mujoco>
"""


class TinyMujocoEnv(gym.Env):
    """A minimal MuJoCo env (``unwrapped.model`` is an MjModel) built from a string: fast to make."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string(TINY_XML)
        self.data = mujoco.MjData(self.model)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.model.nq,), np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        return self.data.qpos.copy(), {}

    def step(self, action):
        self.data.ctrl[:] = action
        mujoco.mj_step(self.model, self.data)
        return self.data.qpos.copy(), 0.0, False, False, {}


class TinyEnv(gym.Env):
    """A non-MuJoCo env with no registered physics: the fallback scales its public float attributes."""

    DRAG = 0.1  # a class attribute: scaling shadows it on the instance, close() removes the shadow

    def __init__(self) -> None:
        self.friction = 0.5
        self.weights = np.array([1.0, 2.0, 3.0])
        self.n_links = 3  # an int: not a field
        self.enabled = True  # a bool: not a field
        self.label = "tiny"
        self._secret = 4.0  # private: not a field
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (1,), np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = 1.0
        return np.array([self.x]), {}

    def step(self, action):
        self.x = self.x * (1.0 - self.friction - self.DRAG) + float(self.weights @ [1.0, 1.0, 1.0]) * float(action[0])
        return np.array([self.x]), 0.0, False, False, {}


def quiet_check_env(env: gym.Env) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "not the unwrapped env" and similar advisory warnings
        check_env(env, skip_render_check=True)


def assert_names(error: pytest.ExceptionInfo, *names: str) -> None:
    message = str(error.value)
    for name in names:
        assert re.search(rf"(?<!\w){re.escape(name)}(?!\w)", message), f"{name!r} not named in {message!r}"
    assert "got" in message


def rollout(env: gym.Env, actions, seed: int = 0) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    trajectory = [obs]
    for action in actions:
        obs, *_ = env.step(action)
        trajectory.append(obs)
    return np.array(trajectory)


# ------------------------------------------------------------------------------------------------------ MuJoCo
@pytest.mark.parametrize(
    "env_id, field, indices, rows, factor",
    [
        ("InvertedPendulum-v5", "geom_friction", None, [0, 1, 2], 0.7),
        ("Hopper-v5", "dof_damping", ["thigh_joint", "foot_joint"], [3, 5], 2.5),
        ("Hopper-v5", "actuator_gear", [0, 2], [0, 2], 0.5),
        ("Hopper-v5", "opt.gravity", None, [0, 1, 2], 0.5),
        ("Hopper-v5", "body_mass", ["torso", "foot"], [1, 4], 1.7),
        ("Hopper-v5", "jnt_range", ["leg_joint"], [4], 0.8),
    ],
)
def test_mujoco_factor_reaches_the_model(env_id, field, indices, rows, factor) -> None:
    env = gym.make(env_id)
    pristine = read_parameter(env, field)
    wrapped = PRW(env, scales={field: factor}, indices=None if indices is None else {field: indices})
    expected = pristine.copy()
    expected[rows] = pristine[rows] * factor  # the selected rows, every column
    for seed in (None, 0):
        wrapped.reset(seed=seed)
        np.testing.assert_array_equal(read_parameter(wrapped, field), expected)  # the others untouched, exactly
    assert wrapped.model_scales == {field: factor}
    wrapped.close()
    np.testing.assert_array_equal(read_parameter(env, field), pristine)
    assert not hasattr(env.unwrapped, LAYERS)


def test_gravity_reaches_the_simulation() -> None:
    """An in-place write of model.opt.gravity changes the trajectory, and the wrapper's write is that write."""
    actions = [np.array([0.5, -0.5, 0.2], dtype=np.float32)] * 15
    nominal = rollout(gym.make("Hopper-v5"), actions)
    wrapped = rollout(PRW(gym.make("Hopper-v5"), scales={"opt.gravity": 0.5}), actions)
    by_hand = gym.make("Hopper-v5")
    by_hand.unwrapped.model.opt.gravity[:] = by_hand.unwrapped.model.opt.gravity * 0.5
    np.testing.assert_array_equal(wrapped, rollout(by_hand, actions))
    np.testing.assert_array_equal(wrapped[0], nominal[0])  # same initial state
    assert np.abs(wrapped[-1] - nominal[-1]).max() > 1e-3


def test_mujoco_scalar_option() -> None:
    """Scalar fields of model.opt are written back with setattr; they have no rows."""
    env = gym.make("InvertedPendulum-v5")
    timestep, dt = env.unwrapped.model.opt.timestep, env.unwrapped.dt
    wrapped = PRW(env, scale_ranges={"opt.timestep": (0.5, 0.6)})
    _, info = wrapped.reset(seed=0)
    factor = info["model_scales"]["opt.timestep"]
    assert read_parameter(wrapped, "opt.timestep").shape == ()
    assert read_parameter(wrapped, "opt.timestep") == timestep * factor == env.unwrapped.model.opt.timestep
    assert env.unwrapped.dt == pytest.approx(dt * factor)  # the env's dt follows the model's timestep
    wrapped.close()
    assert env.unwrapped.model.opt.timestep == timestep
    with pytest.raises(ValueError) as raised:
        PRW(gym.make("InvertedPendulum-v5"), scales={"opt.timestep": 2.0}, indices={"opt.timestep": [0]})
    assert_names(raised, "indices['opt.timestep']", "scalar")


def test_named_rows_of_each_kind() -> None:
    env = TinyMujocoEnv()
    assert resolve_rows(env, "body_mass", ["arm", "base"]) == [2, 1]
    assert resolve_rows(env, "geom_friction", ["arm_geom"]) == [2]
    assert resolve_rows(env, "jnt_stiffness", ["hinge"]) == [1]
    assert resolve_rows(env, "dof_damping", ["root"]) == [0, 1, 2, 3, 4, 5]  # a free joint: its 6 dofs
    assert resolve_rows(env, "dof_damping", ["hinge", 6, 0]) == [6, 0]  # names and indices, each row once
    assert resolve_rows(env, "actuator_gear", ["motor"]) == [0]
    assert resolve_rows(env, "site_pos", ["tip"]) == [0]
    assert resolve_rows(gym.make("InvertedPendulum-v5"), "actuator_gear", ["slide"]) == [0]
    # the wrapper uses the same names
    damping = read_parameter(env, "dof_damping")
    wrapped = PRW(env, scales={"dof_damping": 3.0}, indices={"dof_damping": ["hinge"]})
    np.testing.assert_array_equal(read_parameter(wrapped, "dof_damping"), [*damping[:6], damping[6] * 3.0])
    quiet_check_env(wrapped)


@pytest.mark.parametrize(
    "env_factory, field, row, names",
    [
        (TinyMujocoEnv, "body_mass", "leg", ["world", "base", "arm"]),
        (TinyMujocoEnv, "geom_friction", "nope", ["floor", "base_geom", "arm_geom"]),
        (TinyMujocoEnv, "dof_damping", "base", ["root", "hinge"]),  # dof_ rows are named by joints
        (TinyMujocoEnv, "jnt_range", "motor", ["root", "hinge"]),
        (lambda: gym.make("Hopper-v5"), "actuator_gear", "thigh", ["3 unnamed"]),
    ],
)
def test_unknown_row_name_lists_the_names(env_factory, field, row, names) -> None:
    with pytest.raises(ValueError) as raised:
        PRW(env_factory(), scales={field: 2.0}, indices={field: [row]})
    assert_names(raised, f"indices[{field!r}][0]", repr(row), *names)


def test_row_names_need_a_named_kind() -> None:
    with pytest.raises(ValueError) as raised:
        resolve_rows(TinyMujocoEnv(), "opt.gravity", ["z"])
    assert_names(raised, "rows[0]", "'z'", "body_", "dof_")


def test_unknown_mujoco_field_names_the_physical_fields() -> None:
    env = gym.make("Hopper-v5")
    fields = parameter_fields(env)
    assert {"body_mass", "geom_friction", "dof_damping", "actuator_gear", "body_inertia"} <= set(fields)
    assert {"opt.gravity", "opt.wind", "opt.magnetic", "opt.timestep", "opt.density"} <= set(fields)
    assert "body_parentid" not in fields and "opt.iterations" not in fields  # ints
    for field in ("bodymass", "body_parentid", "opt.iterations"):
        with pytest.raises(ValueError) as raised:
            PRW(env, scales={field: 2.0})
        message = str(raised.value)
        assert_names(raised, "scales", repr(field), "body_mass", "geom_friction", "opt.gravity", "parameter_fields")
        assert "geom_rgba" not in message and len(message) < 1000  # the physical ones, not all of them
    assert not hasattr(env.unwrapped, LAYERS)


# ----------------------------------------------------------------------------------------------- classic control
CARTPOLE = {"masspole": 2.0, "length": 1.5, "force_mag": 0.6}


def test_cartpole_values_derived_quantities_and_dynamics() -> None:
    fresh = gym.make("CartPole-v1").unwrapped
    wrapped = PRW(gym.make("CartPole-v1"), scales=CARTPOLE)
    env = wrapped.unwrapped
    for field, factor in CARTPOLE.items():
        assert read_parameter(wrapped, field) == getattr(fresh, field) * factor == getattr(env, field)
    assert env.total_mass == fresh.masscart + fresh.masspole * 2.0 == read_parameter(wrapped, "total_mass")
    assert env.polemass_length == (fresh.masspole * 2.0) * (fresh.length * 1.5) == read_parameter(wrapped, "polemass_length")
    # the dynamics use them: one step equals one step of an env set by hand, and differs from the nominal one
    by_hand = gym.make("CartPole-v1")
    raw = by_hand.unwrapped
    raw.masspole, raw.length, raw.force_mag = fresh.masspole * 2.0, fresh.length * 1.5, fresh.force_mag * 0.6
    raw.total_mass, raw.polemass_length = raw.masspole + raw.masscart, raw.masspole * raw.length
    nominal = rollout(gym.make("CartPole-v1"), [1])
    np.testing.assert_array_equal(rollout(wrapped, [1]), rollout(by_hand, [1]))
    assert not np.array_equal(rollout(wrapped, [1])[1], nominal[1])


@pytest.mark.parametrize(
    "env_id, scales, action",
    [
        ("Pendulum-v1", {"m": 2.0, "l": 0.5, "g": 1.2}, np.array([1.0], dtype=np.float32)),
        ("Acrobot-v1", {"LINK_MASS_1": 1.8}, 2),
        ("MountainCar-v0", {"force": 2.0}, 2),
        ("MountainCarContinuous-v0", {"power": 3.0}, np.array([1.0], dtype=np.float32)),
    ],
)
def test_classic_control_values_and_dynamics(env_id, scales, action) -> None:
    fresh = gym.make(env_id).unwrapped
    wrapped = PRW(gym.make(env_id), scales=scales)
    by_hand = gym.make(env_id)
    for field, factor in scales.items():
        assert read_parameter(wrapped, field) == getattr(fresh, field) * factor == getattr(wrapped.unwrapped, field)
        setattr(by_hand.unwrapped, field, getattr(fresh, field) * factor)
    np.testing.assert_array_equal(rollout(wrapped, [action]), rollout(by_hand, [action]))
    assert not np.array_equal(rollout(wrapped, [action])[1], rollout(gym.make(env_id), [action])[1])
    wrapped.close()
    for field in scales:
        assert getattr(wrapped.unwrapped, field) == getattr(fresh, field)


def test_class_attribute_restored_and_never_shared() -> None:
    """Acrobot's parameters are class attributes: scaling one env must not touch another, close() unshadows."""
    mass = type(gym.make("Acrobot-v1").unwrapped).LINK_MASS_1
    wrapped = PRW(gym.make("Acrobot-v1"), scales={"LINK_MASS_1": 3.0})
    assert mass * 3.0 == wrapped.unwrapped.LINK_MASS_1
    assert mass == gym.make("Acrobot-v1").unwrapped.LINK_MASS_1
    wrapped.close()
    assert "LINK_MASS_1" not in vars(wrapped.unwrapped) and mass == wrapped.unwrapped.LINK_MASS_1


def test_stacked_wrappers_multiply_and_close_restores_exactly() -> None:
    env = gym.make("CartPole-v1")
    raw = env.unwrapped
    pristine = {name: getattr(raw, name) for name in ("masspole", "length", "masscart", "total_mass", "polemass_length")}
    inner = PRW(env, scales={"masspole": 2.0})
    outer = PRW(inner, scales={"masspole": 1.5, "length": 0.5})
    for seed in (0, None):
        _, info = outer.reset(seed=seed)
        assert info["model_scales"] == {"masspole": 3.0, "length": 0.5}
        assert raw.masspole == pristine["masspole"] * 3.0 and raw.length == pristine["length"] * 0.5
        assert raw.total_mass == raw.masspole + raw.masscart and raw.polemass_length == raw.masspole * raw.length
    assert inner.model_scales == {"masspole": 3.0}
    outer.reset(seed=0)
    outer.close()  # removes its factors, then closes the inner wrapper
    assert {name: getattr(raw, name) for name in pristine} == pristine
    assert not hasattr(raw, LAYERS)
    # inner closed first: the outer's factor stays, on the pristine value
    inner = PRW(gym.make("CartPole-v1"), scales={"masspole": 2.0})
    outer = PRW(inner, scales={"masspole": 1.5})
    inner.close()
    assert inner.unwrapped.masspole == pristine["masspole"] * 1.5
    assert inner.unwrapped.total_mass == pristine["masscart"] + pristine["masspole"] * 1.5
    outer.close()
    assert {name: getattr(outer.unwrapped, name) for name in pristine} == pristine


# ------------------------------------------------------------------------------------- bounds of a field
def test_randomized_random_barrier_probabilities_stay_in_0_1() -> None:
    """The default factors U[0.5, 4] on a nominal wall_prob of 0.495 used to draw probabilities up to 1.98."""
    with pytest.raises(ValueError) as raised:
        gym.make("sb3_robust/RandomizedRandomBarrier-v0", wall_prob=0.495)
    assert_names(raised, "scale_ranges['wall_prob']", "wall_prob", "1.98")
    assert "[0, 1]" in str(raised.value)
    env = gym.make("sb3_robust/RandomizedRandomBarrier-v0", wall_prob=0.25)  # 0.25 x 4 = 1: the largest allowed
    draws = []
    for seed in range(30):
        env.reset(seed=seed)
        draws.append(float(read_parameter(env, "wall_prob")))
    assert min(draws) >= 0.125 and max(draws) <= 1.0 and max(draws) > 0.8


def test_stacked_factors_out_of_bounds_are_refused() -> None:
    """A fixed stack is refused when built; random factors whose product leaves [0, 1] are refused at reset()."""
    from sb3_robust.envs.random_barrier import RandomBarrierEnv

    inner = PRW(RandomBarrierEnv(wall_prob=0.2), scales={"wall_prob": 3.0})  # 0.6
    with pytest.raises(ValueError) as raised:
        PRW(inner, scale_ranges={"wall_prob": (1.0, 2.0)})  # up to 1.2
    assert_names(raised, "scale_ranges['wall_prob']", "wall_prob")
    env = RandomBarrierEnv(wall_prob=0.2)
    outer = PRW(PRW(env, scale_ranges={"wall_prob": (2.4, 3.0)}), scale_ranges={"wall_prob": (2.4, 3.0)})
    with pytest.raises(ValueError) as raised:
        outer.reset(seed=0)  # the outer draws first (fine), then the inner: the product >= 5.76, wall_prob >= 1.15
    assert_names(raised, "wall_prob")
    assert 0.48 <= env.wall_prob <= 0.6  # only the outer factor was written: never a probability above 1


def episode_draws(seed: int, n: int = 6) -> list[float]:
    env = PRW(gym.make("CartPole-v1"), scale_ranges={"masspole": (0.5, 2.0)}, scales={"gravity": 1.1})
    draws = []
    for i in range(n):
        _, info = env.reset(seed=seed if i == 0 else None)
        factor = info["model_scales"]["masspole"]
        assert read_parameter(env, "masspole") == 0.1 * factor
        assert read_parameter(env, "total_mass") == 0.1 * factor + 1.0
        draws.append(factor)
    env.close()
    return draws


def test_scale_ranges_draw_per_episode_reproducibly() -> None:
    draws = episode_draws(3)
    assert all(0.5 <= d <= 2.0 for d in draws) and len(set(draws)) == len(draws)
    assert episode_draws(3) == draws and episode_draws(4) != draws


def test_generic_fallback() -> None:
    env = TinyEnv()
    assert parameter_fields(env) == ["DRAG", "friction", "weights"]
    wrapped = PRW(env, scales={"friction": 0.5, "DRAG": 2.0, "weights": 3.0}, indices={"weights": [1]})
    assert read_parameter(wrapped, "friction") == 0.25 and read_parameter(wrapped, "friction").shape == ()
    assert env.DRAG == 0.2 and TinyEnv.DRAG == 0.1 and TinyEnv().DRAG == 0.1
    np.testing.assert_array_equal(read_parameter(wrapped, "weights"), [1.0, 6.0, 3.0])
    obs = rollout(wrapped, [np.array([0.5], dtype=np.float32)])
    assert obs[1, 0] == 1.0 * (1.0 - 0.25 - 0.2) + 10.0 * 0.5  # the step reads the new values
    quiet_check_env(wrapped)
    wrapped.close()
    assert env.friction == 0.5 and "DRAG" not in vars(env) and env.DRAG == 0.1
    np.testing.assert_array_equal(env.weights, [1.0, 2.0, 3.0])


def test_check_env_on_wrapped_cartpole() -> None:
    quiet_check_env(PRW(gym.make("CartPole-v1"), scales={"masspole": 2.0}, scale_ranges={"length": (0.5, 1.5)}))


def test_rebuild_from_spec() -> None:
    kwargs = {"scales": {"masspole": 2.0}, "scale_ranges": {"length": (0.5, 1.5)}, "indices": None}
    env = PRW(gym.make("CartPole-v1"), **kwargs)
    rebuilt = gym.make(env.spec)
    _, info_a = env.reset(seed=1)
    _, info_b = rebuilt.reset(seed=1)
    assert info_a["model_scales"] == info_b["model_scales"]
    assert rebuilt.unwrapped.polemass_length == env.unwrapped.polemass_length
    named = PRW(gym.make("Hopper-v5"), scales={"body_mass": 2.0}, indices={"body_mass": ["thigh"]})
    np.testing.assert_array_equal(read_parameter(gym.make(named.spec), "body_mass"), read_parameter(named, "body_mass"))


# -------------------------------------------------------------------------------------------------- bad input
BAD = [
    ("CartPole-v1", {"scales": {"mass_pole": 2.0}}, ValueError, ["scales", "'mass_pole'", "masspole", "length"]),
    ("CartPole-v1", {"scales": {"total_mass": 2.0}}, ValueError, ["scales", "derived", "masscart"]),
    ("CartPole-v1", {"scales": {"masspole": True}}, TypeError, ["scales['masspole']"]),
    ("CartPole-v1", {"scales": {"masspole": 0.0}}, ValueError, ["scales['masspole']"]),
    ("CartPole-v1", {"scales": {"masspole": -1.0}}, ValueError, ["scales['masspole']"]),
    ("CartPole-v1", {"scales": {"masspole": 1e300}}, ValueError, ["scales['masspole']"]),  # FACTOR_BOUNDS
    ("CartPole-v1", {"scale_ranges": {"length": (1.0, 1e7)}}, ValueError, ["scale_ranges['length'][1]"]),
    ("CartPole-v1", {"scale_ranges": {"length": (0.0, 1.0)}}, ValueError, ["scale_ranges['length'][0]"]),
    ("CartPole-v1", {"scales": {"masspole": 2.0}, "indices": {"masspole": [0]}}, ValueError, ["indices['masspole']"]),
    ("Pendulum-v1", {"scales": {"x_threshold": 2.0}}, ValueError, ["scales", "PendulumEnv", "g", "m", "l"]),
    (TinyEnv, {"scales": {"weights": 2.0}, "indices": {"weights": ["first"]}}, ValueError, ["indices['weights'][0]"]),
    (TinyEnv, {"scales": {"weights": 2.0}, "indices": {"weights": [3]}}, ValueError, ["indices['weights'][0]"]),
    (TinyEnv, {"scales": {"weights": 2.0}, "indices": {"weights": [True]}}, TypeError, ["indices['weights'][0]"]),
    (TinyEnv, {"scales": {"n_links": 2.0}}, ValueError, ["scales", "'n_links'", "friction", "DRAG"]),
    (TinyEnv, {"scales": {"enabled": 2.0}}, ValueError, ["scales", "'enabled'"]),
    (
        TinyMujocoEnv,
        {"scales": {"opt.gravity": 2.0}, "indices": {"opt.gravity": [3]}},
        ValueError,
        ["indices['opt.gravity'][0]"],
    ),
    (TinyMujocoEnv, {"scales": {"body_mass": 2.0}, "indices": {"body_mass": [""]}}, ValueError, ["indices['body_mass'][0]"]),
]


@pytest.mark.parametrize("make, kwargs, error, names", BAD)
def test_bad_input(make, kwargs, error, names) -> None:
    env = gym.make(make) if isinstance(make, str) else make()
    before = dict(vars(env.unwrapped))
    with pytest.raises(error) as raised:
        PRW(env, **kwargs)
    assert type(raised.value) is error
    assert_names(raised, *names)
    assert dict(vars(env.unwrapped)) == before  # a rejected wrapper touches nothing (no state attached either)


def test_helpers_bad_input() -> None:
    env = gym.make("CartPole-v1")
    with pytest.raises(TypeError) as raised:
        parameter_fields("CartPole-v1")
    assert_names(raised, "env")
    with pytest.raises(ValueError) as raised:
        read_parameter(env, "mass")
    assert_names(raised, "field", "masspole")
    with pytest.raises(TypeError) as raised:
        resolve_rows(gym.make("Hopper-v5"), "body_mass", "torso")  # one string is not a list of rows
    assert_names(raised, "rows")
    with pytest.raises(ValueError) as raised:
        resolve_rows(gym.make("Hopper-v5"), "body_mass", [])
    assert_names(raised, "rows")


def test_mass_shift_stays_mujoco_only() -> None:
    with pytest.raises(TypeError, match=r"MassShiftWrapper requires a MuJoCo environment.*CartPoleEnv"):
        MassShiftWrapper(gym.make("CartPole-v1"), scale=2.0)
