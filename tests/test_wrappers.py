"""Tests of the mass-shift / parameter-randomisation and action-perturbation wrappers."""

import doctest
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sb3_robust.wrappers import (
    ActionPerturbationWrapper,
    MassShiftWrapper,
    ParameterRandomizationWrapper,
    action_perturbation,
    fields,
    mass,
    parameters,
    randomized,
)

ENV_ID = "InvertedPendulum-v5"  # bodies: world (mass 0), cart, pole
LAYERS = "_sb3_robust_parameter_layers"  # the shared state our parameter wrappers attach to env.unwrapped


def nominal(field: str = "body_mass") -> np.ndarray:
    env = gym.make(ENV_ID)
    value = getattr(env.unwrapped.model, field).copy()
    env.close()
    return value


MASS = nominal()


def check(env: gym.Env) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "not the unwrapped env" and similar advisory warnings
        check_env(env, skip_render_check=True)


def assert_reports_actual_ratio(factor, env: gym.Env) -> None:
    """A reported factor (float or per-body array) is the masses' ratio to the pristine ones (bodies of mass 0 skipped)."""
    mass = env.unwrapped.model.body_mass
    heavy = MASS != 0
    np.testing.assert_allclose(mass[heavy] / MASS[heavy], np.broadcast_to(factor, mass.shape)[heavy], rtol=1e-13)


@pytest.mark.parametrize(
    "make",
    [
        lambda env: MassShiftWrapper(env, scale=1.5),
        lambda env: MassShiftWrapper(env, scale_range=(0.5, 2.0), body_names=["pole"]),
        lambda env: ParameterRandomizationWrapper(env, scale_ranges={"body_mass": (0.5, 1.5), "geom_friction": (0.8, 1.2)}),
        lambda env: MassShiftWrapper(ParameterRandomizationWrapper(env, scale_ranges={"body_mass": (0.5, 1.5)}), scale=2.0),
        lambda env: ActionPerturbationWrapper(env, p=0.5),
    ],
)
def test_check_env(make) -> None:
    check(make(gym.make(ENV_ID)))


def test_fixed_mass_all_bodies_and_restore() -> None:
    env = MassShiftWrapper(gym.make(ENV_ID), scale=1.7)
    model = env.unwrapped.model
    np.testing.assert_array_equal(model.body_mass, MASS * 1.7)  # applied at construction
    _, info = env.reset(seed=0)
    assert info["mass_scale"] == 1.7 and info["model_scales"] == {"body_mass": 1.7}
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["mass_scale"] == 1.7 and env.mass_scale == 1.7
    env.reset()
    np.testing.assert_array_equal(model.body_mass, MASS * 1.7)  # never compounds
    env.close()
    np.testing.assert_array_equal(model.body_mass, MASS)
    assert not hasattr(env.unwrapped, LAYERS)


def test_named_bodies_only() -> None:
    env = MassShiftWrapper(gym.make(ENV_ID), scale=0.5, body_names="pole")  # one string is one name
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, [MASS[0], MASS[1], MASS[2] * 0.5])
    assert env.mass_scale == 0.5  # a float: the same on every body it scales
    env.close()
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, MASS)


def test_default_scale_is_identity() -> None:
    env = MassShiftWrapper(gym.make(ENV_ID))
    assert env.mass_scale == 1.0
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, MASS)


def test_numpy_scalars_accepted() -> None:
    env = MassShiftWrapper(gym.make(ENV_ID), scale=np.float32(2.0))
    assert env.mass_scale == 2.0 and type(env.mass_scale) is float
    env = ParameterRandomizationWrapper(
        gym.make(ENV_ID), scales={"body_mass": np.float64(3.0)}, indices={"body_mass": np.array([1, 2])}
    )
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, [MASS[0], MASS[1] * 3.0, MASS[2] * 3.0])
    ActionPerturbationWrapper(gym.make(ENV_ID), p=np.float32(0.5))


def episode_scales(seed: int, n: int = 20) -> list[float]:
    env = MassShiftWrapper(gym.make(ENV_ID), scale_range=(0.5, 2.0), body_names=["cart", "pole"])
    scales = []
    for i in range(n):
        _, info = env.reset(seed=seed if i == 0 else None)
        scale = info["mass_scale"]
        np.testing.assert_array_equal(env.unwrapped.model.body_mass, [MASS[0], MASS[1] * scale, MASS[2] * scale])
        _, _, _, _, info = env.step(env.action_space.sample())
        assert info["mass_scale"] == scale
        scales.append(scale)
    env.close()
    return scales


def test_random_mass_per_episode_reproducible() -> None:
    scales = episode_scales(seed=3)
    assert all(0.5 <= s <= 2.0 for s in scales) and len(set(scales)) == len(scales)
    assert episode_scales(seed=3) == scales
    assert episode_scales(seed=4) != scales


def test_wrapper_does_not_change_env_initial_states() -> None:
    obs_plain, _ = gym.make(ENV_ID).reset(seed=5)
    obs_wrapped, _ = MassShiftWrapper(gym.make(ENV_ID), scale_range=(0.5, 2.0)).reset(seed=5)
    np.testing.assert_array_equal(obs_plain, obs_wrapped)


def test_parameter_randomization_several_fields() -> None:
    friction, damping = nominal("geom_friction"), nominal("dof_damping")
    ranges = {"body_mass": (0.5, 1.5), "geom_friction": (0.8, 1.2)}
    env = ParameterRandomizationWrapper(gym.make(ENV_ID), scales={"dof_damping": 3.0}, scale_ranges=ranges)
    model = env.unwrapped.model
    draws = []
    for seed in (0, None, None):
        _, info = env.reset(seed=seed)
        scales = info["model_scales"]
        assert set(scales) == {"body_mass", "geom_friction", "dof_damping"} and scales["dof_damping"] == 3.0
        for field, (low, high) in ranges.items():
            assert low <= scales[field] <= high
        np.testing.assert_array_equal(model.body_mass, MASS * scales["body_mass"])
        np.testing.assert_array_equal(model.geom_friction, friction * scales["geom_friction"])
        np.testing.assert_array_equal(model.dof_damping, damping * 3.0)
        draws.append(scales)
    assert draws[0] != draws[1]
    env.close()
    np.testing.assert_array_equal(model.geom_friction, friction)
    np.testing.assert_array_equal(model.dof_damping, damping)


# ------------------------------------------------------------------------------------------------ composition
def test_mass_shift_of_mass_shift() -> None:
    """The issue's case: 2 then 3 is 6x at construction AND after every reset, and reported as 6."""
    inner = MassShiftWrapper(gym.make(ENV_ID), scale=2.0)
    outer = MassShiftWrapper(inner, scale=3.0)
    model = outer.unwrapped.model
    np.testing.assert_array_equal(model.body_mass, MASS * 6.0)
    assert outer.mass_scale == inner.mass_scale == 6.0
    for seed in (0, None, 1, None):
        _, info = outer.reset(seed=seed)
        np.testing.assert_array_equal(model.body_mass, MASS * 6.0)
        assert info["mass_scale"] == 6.0 and info["model_scales"] == {"body_mass": 6.0}
        _, _, _, _, info = outer.step(outer.action_space.sample())
        assert info["mass_scale"] == 6.0
        assert_reports_actual_ratio(info["mass_scale"], outer)


def test_mass_shift_of_mass_shift_on_different_bodies() -> None:
    """Per-row factors multiply; the report is a per-body array when the scaled bodies' factors differ."""
    env = MassShiftWrapper(MassShiftWrapper(gym.make(ENV_ID), scale=2.0, body_names=["pole"]), scale=1.5)
    expected = np.array([1.5, 1.5, 3.0])  # the outer one scales every body, the inner one the pole
    for seed in (None, 0, None):
        _, info = env.reset(seed=seed)
        np.testing.assert_array_equal(env.unwrapped.model.body_mass, MASS * expected)
        assert isinstance(info["mass_scale"], np.ndarray)
        np.testing.assert_array_equal(info["mass_scale"], expected)
        np.testing.assert_array_equal(info["model_scales"]["body_mass"], expected)
        assert_reports_actual_ratio(info["mass_scale"], env)
    # the same factor on every body the stack scales: a float again (the world body, scaled by nothing, excluded)
    env = MassShiftWrapper(MassShiftWrapper(gym.make(ENV_ID), scale=2.0, body_names=["pole"]), 2.0, body_names=["cart"])
    _, info = env.reset(seed=0)
    assert info["mass_scale"] == 2.0 and type(info["mass_scale"]) is float
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, [MASS[0], MASS[1] * 2.0, MASS[2] * 2.0])


def test_mass_shift_of_parameter_randomization() -> None:
    """The issue's case: a fixed 2.0 over a random 0.5-0.6 reports the product the simulation uses."""
    inner = ParameterRandomizationWrapper(gym.make(ENV_ID), scale_ranges={"body_mass": (0.5, 0.6)})
    env = MassShiftWrapper(inner, scale=2.0)
    model = env.unwrapped.model
    np.testing.assert_array_equal(model.body_mass, MASS * 2.0)  # nothing drawn before the first reset
    seen = []
    for seed in (0, None, None, 1):
        _, info = env.reset(seed=seed)
        scale = info["mass_scale"]
        assert 1.0 <= scale <= 1.2 and info["model_scales"] == {"body_mass": scale}
        assert env.mass_scale == scale and inner.model_scales == {"body_mass": scale}
        np.testing.assert_array_equal(model.body_mass, MASS * scale)
        assert_reports_actual_ratio(scale, env)
        _, _, _, _, info = env.step(env.action_space.sample())
        assert info["mass_scale"] == scale
        seen.append(scale)
    assert len(set(seen)) == len(seen)


def test_parameter_randomization_of_mass_shift() -> None:
    """The reverse order: a random pole factor inside fixed factors on every body and on the friction."""
    friction = nominal("geom_friction")
    inner = MassShiftWrapper(gym.make(ENV_ID), scale_range=(0.5, 2.0), body_names=["pole"])
    env = ParameterRandomizationWrapper(inner, scales={"body_mass": 3.0}, scale_ranges={"geom_friction": (0.8, 1.2)})
    model = env.unwrapped.model
    np.testing.assert_array_equal(model.body_mass, MASS * 3.0)  # the inner factor is 1.0 until its first draw
    for seed in (0, None, None):
        _, info = env.reset(seed=seed)
        mass_scale = info["mass_scale"]  # written by the inner wrapper, model_scales merged by the outer one
        pole = mass_scale[2] / 3.0
        assert 0.5 <= pole <= 2.0
        np.testing.assert_array_equal(mass_scale, [3.0, 3.0, 3.0 * pole])
        np.testing.assert_array_equal(info["model_scales"]["body_mass"], mass_scale)
        np.testing.assert_array_equal(inner.mass_scale, mass_scale)
        np.testing.assert_array_equal(model.body_mass, MASS * mass_scale)
        assert_reports_actual_ratio(mass_scale, env)
        np.testing.assert_array_equal(model.geom_friction, friction * info["model_scales"]["geom_friction"])
    env.close()
    np.testing.assert_array_equal(model.body_mass, MASS)
    np.testing.assert_array_equal(model.geom_friction, friction)


def test_stacked_random_wrappers_draw_independent_streams() -> None:
    def make() -> gym.Env:
        inner = MassShiftWrapper(gym.make(ENV_ID), scale_range=(0.5, 2.0), body_names=["cart"])
        return MassShiftWrapper(inner, scale_range=(0.5, 2.0), body_names=["pole"])

    env, twin = make(), make()
    for seed in (7, None, None):
        _, info = env.reset(seed=seed)
        _, info_twin = twin.reset(seed=seed)
        np.testing.assert_array_equal(info["mass_scale"], info_twin["mass_scale"])  # reproducible
        assert info["mass_scale"][0] == 1.0 and info["mass_scale"][1] != info["mass_scale"][2]  # not the same stream
        np.testing.assert_array_equal(env.unwrapped.model.body_mass, MASS * info["mass_scale"])


def test_close_outer_then_inner_restores_pristine() -> None:
    inner = MassShiftWrapper(gym.make(ENV_ID), scale=2.0, body_names=["pole"])
    outer = ParameterRandomizationWrapper(inner, scale_ranges={"body_mass": (0.5, 1.5)})
    model = outer.unwrapped.model
    outer.reset(seed=0)
    masses_when_inner_closes = []
    close_inner = inner.close

    def spy_close() -> None:  # outer.close() removes its factors first, then closes the inner wrapper
        masses_when_inner_closes.append(model.body_mass.copy())
        close_inner()

    inner.close = spy_close
    outer.close()
    np.testing.assert_array_equal(masses_when_inner_closes[0], [MASS[0], MASS[1], MASS[2] * 2.0])
    np.testing.assert_array_equal(model.body_mass, MASS)
    inner.close()  # closing again is harmless
    np.testing.assert_array_equal(model.body_mass, MASS)
    assert not hasattr(outer.unwrapped, LAYERS)


@pytest.mark.parametrize(
    "wrapper, kwargs",
    [
        (MassShiftWrapper, {"scale": 1.5, "scale_range": None, "body_names": None}),
        (MassShiftWrapper, {"scale": None, "scale_range": (0.5, 2.0), "body_names": ["pole"]}),
        (
            ParameterRandomizationWrapper,
            {"scales": {"dof_damping": 2.0}, "scale_ranges": {"body_mass": (0.5, 1.5)}, "indices": None},
        ),
        (ActionPerturbationWrapper, {"p": 0.3, "mode": "probabilistic"}),
        (ActionPerturbationWrapper, {"p": 0.3, "mode": "noisy"}),
    ],
)
def test_rebuild_from_spec(wrapper, kwargs) -> None:
    env = wrapper(gym.make(ENV_ID), **kwargs)
    spec = env.spec
    assert spec.additional_wrappers[-1].kwargs == kwargs
    rebuilt = gym.make(spec)
    inner = rebuilt
    while not isinstance(inner, wrapper):
        inner = inner.env
    assert inner._saved_kwargs == kwargs
    obs_a, info_a = env.reset(seed=1)
    obs_b, info_b = rebuilt.reset(seed=1)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, rebuilt.unwrapped.model.body_mass)
    assert info_a.get("model_scales") == info_b.get("model_scales")


def test_rebuild_stack_from_spec() -> None:
    inner = ParameterRandomizationWrapper(gym.make(ENV_ID), scale_ranges={"body_mass": (0.5, 0.6)})
    env = MassShiftWrapper(inner, scale_range=(1.0, 2.0), body_names=["pole"])
    rebuilt = gym.make(env.spec)
    _, info_a = env.reset(seed=2)
    _, info_b = rebuilt.reset(seed=2)
    np.testing.assert_array_equal(info_a["mass_scale"], info_b["mass_scale"])
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, rebuilt.unwrapped.model.body_mass)


# ------------------------------------------------------------------------------------------- invalid arguments
NAN, INF = float("nan"), float("inf")
MASS_1, PRW = {"body_mass": 1.0}, ParameterRandomizationWrapper
MUJOCO_INVALID = [
    # MassShiftWrapper
    (MassShiftWrapper, {"scale": True}, TypeError, "scale"),
    (MassShiftWrapper, {"scale": "2"}, TypeError, "scale"),
    (MassShiftWrapper, {"scale": 0.0}, ValueError, "scale"),
    (MassShiftWrapper, {"scale": -1.0}, ValueError, "scale"),
    (MassShiftWrapper, {"scale": NAN}, ValueError, "scale"),
    (MassShiftWrapper, {"scale": INF}, ValueError, "scale"),
    (MassShiftWrapper, {"scale_range": "12"}, TypeError, "scale_range"),
    (MassShiftWrapper, {"scale_range": 1.5}, TypeError, "scale_range"),
    (MassShiftWrapper, {"scale_range": (True, 2.0)}, TypeError, "scale_range"),
    (MassShiftWrapper, {"scale_range": (0.0, 1.0)}, ValueError, "scale_range"),
    (MassShiftWrapper, {"scale_range": (2.0, 1.0)}, ValueError, "scale_range"),
    (MassShiftWrapper, {"scale_range": (1.0,)}, ValueError, "scale_range"),
    (MassShiftWrapper, {"scale_range": (0.5, NAN)}, ValueError, "scale_range"),
    (MassShiftWrapper, {"scale_range": (0.5, INF)}, ValueError, "scale_range"),
    (MassShiftWrapper, {"scale": 1.0, "scale_range": (0.5, 1.5)}, ValueError, "scale_range"),
    (MassShiftWrapper, {"body_names": []}, ValueError, "body_names"),
    (MassShiftWrapper, {"body_names": [1]}, TypeError, "body_names"),
    (MassShiftWrapper, {"body_names": 3}, TypeError, "body_names"),
    (MassShiftWrapper, {"body_names": [""]}, ValueError, "body_names"),
    (MassShiftWrapper, {"body_names": ["torso"]}, ValueError, "body_names"),
    # factors in FACTOR_BOUNDS = [1e-6, 1e6]: 1e300 used to pass and make every mass 1e300 (NaN simulation)
    (MassShiftWrapper, {"scale": 1e300}, ValueError, "scale"),
    (MassShiftWrapper, {"scale": 1e-30}, ValueError, "scale"),
    (MassShiftWrapper, {"scale_range": (0.5, 1e7)}, ValueError, "scale_range"),
    # ParameterRandomizationWrapper
    (PRW, {}, ValueError, "scales"),  # nothing to scale: an error, not an identity
    (PRW, {"scales": {}}, ValueError, "scales"),
    (PRW, {"scales": {}, "scale_ranges": {}}, ValueError, "scale_ranges"),
    (PRW, {"scales": [("body_mass", 2.0)]}, TypeError, "scales"),
    (PRW, {"scales": "body_mass"}, TypeError, "scales"),
    (PRW, {"scales": 2.0}, TypeError, "scales"),
    (PRW, {"scales": {1: 2.0}}, TypeError, "scales"),
    (PRW, {"scales": {"body_mass": True}}, TypeError, "scales"),
    (PRW, {"scales": {"body_mass": "2"}}, TypeError, "scales"),
    (PRW, {"scales": {"body_mass": NAN}}, ValueError, "scales"),
    (PRW, {"scales": {"body_mass": INF}}, ValueError, "scales"),
    (PRW, {"scales": {"body_mass": -2.0}}, ValueError, "scales"),
    (PRW, {"scales": {"no_such_field": 1.0}}, ValueError, "scales"),
    (PRW, {"scales": {"body_parentid": 1.0}}, ValueError, "scales"),  # an int array
    (PRW, {"scale_ranges": [(0.5, 1.5)]}, TypeError, "scale_ranges"),
    (PRW, {"scale_ranges": {"body_mass": "12"}}, TypeError, "scale_ranges"),
    (PRW, {"scale_ranges": {"geom_friction": (1.5, 1.0)}}, ValueError, "scale_ranges"),
    (PRW, {"scale_ranges": {"geom_friction": (NAN, 1.0)}}, ValueError, "scale_ranges"),
    (PRW, {"scale_ranges": {"nope": (0.5, 1.0)}}, ValueError, "scale_ranges"),
    (PRW, {"scales": MASS_1, "scale_ranges": {"body_mass": (0.5, 1.0)}}, ValueError, "scales"),
    (PRW, {"scales": MASS_1, "indices": [0]}, TypeError, "indices"),
    (PRW, {"scales": MASS_1, "indices": {"body_mass": [1.7]}}, TypeError, "indices"),
    (PRW, {"scales": MASS_1, "indices": {"body_mass": [True]}}, TypeError, "indices"),
    (PRW, {"scales": MASS_1, "indices": {"body_mass": "12"}}, TypeError, "indices"),
    (PRW, {"scales": MASS_1, "indices": {"body_mass": 1}}, TypeError, "indices"),
    (PRW, {"scales": MASS_1, "indices": {"body_mass": []}}, ValueError, "indices"),
    (PRW, {"scales": MASS_1, "indices": {"body_mass": [7]}}, ValueError, "indices"),
    (PRW, {"scales": MASS_1, "indices": {"body_mass": [-1]}}, ValueError, "indices"),
    (PRW, {"scales": MASS_1, "indices": {"dof_damping": [0]}}, ValueError, "indices"),
    (PRW, {"scales": {"body_mass": 1e7}}, ValueError, "scales"),
    (PRW, {"scales": {"opt.timestep": 1e-300}}, ValueError, "scales"),
    (PRW, {"scale_ranges": {"geom_friction": (1e-9, 1.0)}}, ValueError, "scale_ranges"),
]


def assert_names(error: pytest.ExceptionInfo, name: str) -> None:
    message = str(error.value)
    assert re.search(rf"(?<!\w){re.escape(name)}(?!\w)", message), f"{name!r} not named in {message!r}"
    assert "got" in message


@pytest.mark.parametrize("wrapper, kwargs, error, name", MUJOCO_INVALID)
def test_parameter_wrappers_invalid_args(wrapper, kwargs, error, name) -> None:
    env = gym.make(ENV_ID)
    with pytest.raises(error) as raised:
        wrapper(env, **kwargs)
    assert type(raised.value) is error
    assert_names(raised, name)
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, MASS)  # a rejected wrapper touches nothing
    assert not hasattr(env.unwrapped, LAYERS)


@pytest.mark.parametrize(
    "p, error",
    [(True, TypeError), ("0.5", TypeError), (None, TypeError), (-0.1, ValueError), (1.5, ValueError), (NAN, ValueError)],
)
def test_action_perturbation_invalid_p(p, error) -> None:
    with pytest.raises(error) as raised:
        ActionPerturbationWrapper(gym.make("Pendulum-v1"), p=p)
    assert type(raised.value) is error
    assert_names(raised, "p")


def test_non_mujoco_env_rejected() -> None:
    """MassShiftWrapper is the body-mass protocol: MuJoCo only."""
    with pytest.raises(TypeError, match=r"requires a MuJoCo environment.*PendulumEnv"):
        MassShiftWrapper(gym.make("Pendulum-v1"), scale=2.0)


def test_parameter_randomization_non_mujoco_field_names_the_env_fields() -> None:
    """ParameterRandomizationWrapper runs on any env (tests/test_parameters.py): a MuJoCo field is an unknown one there."""
    with pytest.raises(ValueError, match=r"scales must name a physical parameter of PendulumEnv, got 'body_mass'.*g, m, l"):
        ParameterRandomizationWrapper(gym.make("Pendulum-v1"), scales={"body_mass": 2.0})


def test_action_perturbation_spaces() -> None:
    """PR replacement works on Discrete actions; NR mixing needs a Box; anything else is rejected."""
    env = ActionPerturbationWrapper(gym.make("CartPole-v1"), p=1.0)
    env.reset(seed=0)
    executed = [env.action(0) for _ in range(200)]
    assert set(executed) == {0, 1}
    with pytest.raises(TypeError, match=r"mode='noisy'\) needs a Box action space, got Discrete\(2\)"):
        ActionPerturbationWrapper(gym.make("CartPole-v1"), p=0.1, mode="noisy")
    with pytest.raises(ValueError, match="mode"):
        ActionPerturbationWrapper(gym.make("Pendulum-v1"), p=0.1, mode="replace")


def test_action_perturbation_noisy_mixes_with_a_uniform_action() -> None:
    """NR-style: the executed action is (1 - p) a + p u with u ~ U[low, high], the same u stream for every p."""
    torques = {}
    for p in (0.0, 0.25, 1.0):
        env = ActionPerturbationWrapper(gym.make("Pendulum-v1"), p=p, mode="noisy")
        env.reset(seed=3)
        torques[p] = np.array([env.action(np.array([1.0], dtype=np.float32))[0] for _ in range(100)])
        env.close()
    np.testing.assert_array_equal(torques[0.0], 1.0)
    uniform = torques[1.0]
    assert uniform.min() >= -2.0 and uniform.max() <= 2.0 and uniform.std() > 0.5
    np.testing.assert_allclose(torques[0.25], 0.75 * 1.0 + 0.25 * uniform, rtol=1e-6)


# ------------------------------------------------------------------------------------------ action perturbation
@pytest.mark.parametrize("p", [0.0, 1.0])
@pytest.mark.parametrize(
    "env_id, action, error, pattern",
    [
        ("Pendulum-v1", np.zeros(5, dtype=np.float32), ValueError, r"shape \(1,\), got shape \(5,\)"),
        ("Pendulum-v1", np.zeros((1, 1), dtype=np.float32), ValueError, r"shape \(1,\), got shape \(1, 1\)"),
        ("Pendulum-v1", np.array([np.nan], dtype=np.float32), ValueError, "nan"),
        ("Pendulum-v1", np.array([True]), TypeError, "bool"),
        ("CartPole-v1", True, TypeError, "bool"),
        ("CartPole-v1", 2, ValueError, r"Discrete\(2\)"),
    ],
)
def test_action_perturbation_checks_the_agent_action_whatever_p(env_id, action, error, pattern, p) -> None:
    """``p=0`` used to pass a (5,) action on to a (1,) space (Pendulum then used its first entry)."""
    env = ActionPerturbationWrapper(gym.make(env_id), p=p)
    env.reset(seed=0)
    with pytest.raises(error, match="action") as raised:
        env.step(action)
    assert type(raised.value) is error and re.search(pattern, str(raised.value)), raised.value


def run_actions(p: float, n_steps: int, seed: int = 0) -> tuple[list[bool], list[np.ndarray]]:
    """Step Pendulum with a fixed agent action, returning the perturbation flags and the executed torques."""
    env = ActionPerturbationWrapper(gym.make("Pendulum-v1"), p=p)
    env.reset(seed=seed)
    agent_action = np.array([0.25], dtype=np.float32)
    flags, executed = [], []
    for _ in range(n_steps):
        _, _, terminated, truncated, info = env.step(agent_action)
        flags.append(info["action_perturbed"])
        executed.append(np.atleast_1d(env.unwrapped.last_u).copy())
        if terminated or truncated:
            env.reset()
    return flags, executed


def test_action_perturbation_p0_p1() -> None:
    flags, executed = run_actions(0.0, 50)
    assert not any(flags) and all(np.array_equal(u, [0.25]) for u in executed)
    flags, executed = run_actions(1.0, 50)
    assert all(flags) and all(-2.0 <= u[0] <= 2.0 and u[0] != 0.25 for u in executed)
    assert len({float(u[0]) for u in executed}) == 50


def test_action_perturbation_rate_and_seed() -> None:
    flags, executed = run_actions(0.3, 2000, seed=1)
    assert abs(np.mean(flags) - 0.3) < 0.05  # std of the mean ~0.01
    for flag, u in zip(flags, executed, strict=True):
        assert flag or np.array_equal(u, [0.25])
    assert run_actions(0.3, 200, seed=1) == (flags[:200], executed[:200])


@pytest.mark.parametrize("module", [fields, parameters, mass, action_perturbation])
def test_docstring_examples(module) -> None:
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_old_mass_shift_module_is_deprecated_and_still_works() -> None:
    """``sb3_robust.wrappers.mass_shift`` (the old home, kept for one release) warns, naming the new modules."""
    import importlib
    import sys

    sys.modules.pop("sb3_robust.wrappers.mass_shift", None)
    with pytest.warns(DeprecationWarning, match=r"sb3_robust\.wrappers\.parameters.*sb3_robust\.wrappers\.mass"):
        old = importlib.import_module("sb3_robust.wrappers.mass_shift")
    assert old.MassShiftWrapper is MassShiftWrapper and old.ParameterRandomizationWrapper is ParameterRandomizationWrapper
    assert (old.parameter_fields, old.read_parameter, old.resolve_rows) == (
        fields.parameter_fields,
        fields.read_parameter,
        fields.resolve_rows,
    )
    assert old.FACTOR_BOUNDS == parameters.FACTOR_BOUNDS
    assert set(old.__all__) >= {"MassShiftWrapper", "ParameterRandomizationWrapper", "parameter_fields"}


def test_package_exports_every_public_name() -> None:
    import sb3_robust.wrappers as package

    for name in package.__all__:
        assert getattr(package, name) is not None, name
    assert package.MassShiftWrapper is mass.MassShiftWrapper
    assert package.ParameterRandomizationWrapper is parameters.ParameterRandomizationWrapper
    assert package.read_parameter is fields.read_parameter


def test_randomized_envs_are_made_from_the_wrappers() -> None:
    """The ``sb3_robust/Randomized*`` ids point at :mod:`sb3_robust.wrappers.randomized` (envs do not import wrappers)."""
    env = gym.make("sb3_robust/RandomizedCartPole-v1")
    assert env.spec is not None and env.spec.entry_point == "sb3_robust.wrappers.randomized:randomized_cartpole"
    assert isinstance(env.unwrapped, gym.Env) and randomized.CARTPOLE_SCALE_RANGES["masspole"] == (0.5, 2.0)
    _, info = env.reset(seed=0)
    assert 0.5 <= info["model_scales"]["masspole"] <= 2.0
    env.close()


@pytest.mark.parametrize(
    "wrapper", [lambda env: MassShiftWrapper(env, scale=2.0), lambda env: MassShiftWrapper(env, scale_range=(0.5, 2))]
)
def test_use_after_close_is_a_clear_error(wrapper) -> None:
    env = wrapper(gym.make(ENV_ID))
    env.reset(seed=0)
    env.close()
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, nominal())
    with pytest.raises(RuntimeError, match=r"reset\(\) after close\(\)"):
        env.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"step\(\) after close\(\)"):
        env.step(env.action_space.sample())
    env.close()  # closing twice is harmless


def test_scale_reward_is_a_fixed_change_of_units() -> None:
    from sb3_robust.wrappers import ScaleReward

    plain, scaled = gym.make("CartPole-v1"), ScaleReward(gym.make("CartPole-v1"), scale=0.01)
    plain.reset(seed=3)
    scaled.reset(seed=3)
    for _ in range(5):
        obs, reward, terminated, truncated, _ = plain.step(0)
        obs_s, reward_s, terminated_s, truncated_s, _ = scaled.step(0)
        assert reward_s == pytest.approx(0.01 * reward) and np.array_equal(obs, obs_s)
        assert (terminated, truncated) == (terminated_s, truncated_s)
    assert scaled.spec is not None and scaled.spec.kwargs == plain.spec.kwargs  # the env itself is unchanged
    for bad, error in ((0.0, ValueError), (-1.0, ValueError), (float("nan"), ValueError), ("0.01", TypeError)):
        with pytest.raises(error, match="scale"):
            ScaleReward(gym.make("CartPole-v1"), scale=bad)
