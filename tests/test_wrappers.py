"""Tests of the mass-shift / parameter-randomisation and action-perturbation wrappers."""

import doctest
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
    mass_shift,
)

ENV_ID = "InvertedPendulum-v5"  # bodies: world, cart, pole


def nominal(field: str = "body_mass") -> np.ndarray:
    env = gym.make(ENV_ID)
    value = getattr(env.unwrapped.model, field).copy()
    env.close()
    return value


def check(env: gym.Env) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "not the unwrapped env" and similar advisory warnings
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize(
    "make",
    [
        lambda env: MassShiftWrapper(env, scale=1.5),
        lambda env: MassShiftWrapper(env, scale_range=(0.5, 2.0), body_names=["pole"]),
        lambda env: ParameterRandomizationWrapper(env, scale_ranges={"body_mass": (0.5, 1.5), "geom_friction": (0.8, 1.2)}),
        lambda env: ActionPerturbationWrapper(env, p=0.5),
    ],
)
def test_check_env(make) -> None:
    check(make(gym.make(ENV_ID)))


def test_fixed_mass_all_bodies_and_restore() -> None:
    mass = nominal()
    env = MassShiftWrapper(gym.make(ENV_ID), scale=1.7)
    model = env.unwrapped.model
    np.testing.assert_array_equal(model.body_mass, mass * 1.7)  # applied at construction
    _, info = env.reset(seed=0)
    assert info["mass_scale"] == 1.7 and info["model_scales"] == {"body_mass": 1.7}
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["mass_scale"] == 1.7 and env.mass_scale == 1.7
    env.reset()
    np.testing.assert_array_equal(model.body_mass, mass * 1.7)  # never compounds
    env.close()
    np.testing.assert_array_equal(model.body_mass, mass)


def test_named_bodies_only() -> None:
    mass = nominal()
    env = MassShiftWrapper(gym.make(ENV_ID), scale=0.5, body_names=["pole"])
    expected = mass.copy()
    expected[2] *= 0.5
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, expected)
    env.close()
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, mass)


def test_default_scale_is_identity() -> None:
    env = MassShiftWrapper(gym.make(ENV_ID))
    assert env.mass_scale == 1.0
    np.testing.assert_array_equal(env.unwrapped.model.body_mass, nominal())


def episode_scales(seed: int, n: int = 20) -> list[float]:
    env = MassShiftWrapper(gym.make(ENV_ID), scale_range=(0.5, 2.0), body_names=["cart", "pole"])
    mass = env._nominal["body_mass"]
    scales = []
    for i in range(n):
        _, info = env.reset(seed=seed if i == 0 else None)
        scale = info["mass_scale"]
        np.testing.assert_array_equal(env.unwrapped.model.body_mass, [mass[0], mass[1] * scale, mass[2] * scale])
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
    mass, friction, damping = nominal("body_mass"), nominal("geom_friction"), nominal("dof_damping")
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
        np.testing.assert_array_equal(model.body_mass, mass * scales["body_mass"])
        np.testing.assert_array_equal(model.geom_friction, friction * scales["geom_friction"])
        np.testing.assert_array_equal(model.dof_damping, damping * 3.0)
        draws.append(scales)
    assert draws[0] != draws[1]
    env.close()
    np.testing.assert_array_equal(model.geom_friction, friction)
    np.testing.assert_array_equal(model.dof_damping, damping)


@pytest.mark.parametrize(
    "wrapper, kwargs",
    [
        (MassShiftWrapper, {"scale": 1.5, "scale_range": None, "body_names": None}),
        (MassShiftWrapper, {"scale": None, "scale_range": (0.5, 2.0), "body_names": ["pole"]}),
        (
            ParameterRandomizationWrapper,
            {"scales": {"dof_damping": 2.0}, "scale_ranges": {"body_mass": (0.5, 1.5)}, "indices": None},
        ),
        (ActionPerturbationWrapper, {"p": 0.3}),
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


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"scale": 0.0}, r"scale must .*got 0\.0"),
        ({"scale": -1.0}, r"scale must .*got -1\.0"),
        ({"scale": float("nan")}, r"scale must .*got nan"),
        ({"scale_range": (0.0, 1.0)}, r"scale_range .*got \(0\.0, 1\.0\)"),
        ({"scale_range": (2.0, 1.0)}, r"scale_range .*got \(2\.0, 1\.0\)"),
        ({"scale_range": (1.0,)}, r"scale_range .*got \(1\.0,\)"),
        ({"scale": 1.0, "scale_range": (0.5, 1.5)}, r"scale.*scale_range.*got"),
        ({"body_names": ["torso"]}, r"body_names.*got 'torso'.*available bodies: \['world', 'cart', 'pole'\]"),
    ],
)
def test_mass_shift_invalid_args(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        MassShiftWrapper(gym.make(ENV_ID), **kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"scales": {"no_such_field": 1.0}}, r"field.*got 'no_such_field'"),
        ({"scales": {"body_parentid": 1.0}}, r"field.*got 'body_parentid'"),  # an int array
        ({"scales": {"body_mass": -2.0}}, r"scales\['body_mass'\].*got -2\.0"),
        ({"scale_ranges": {"geom_friction": (1.5, 1.0)}}, r"scale_ranges\['geom_friction'\].*got \(1\.5, 1\.0\)"),
        ({"scales": {"body_mass": 1.0}, "scale_ranges": {"body_mass": (0.5, 1.0)}}, r"not both, got \['body_mass'\]"),
        ({"scales": {"body_mass": 1.0}, "indices": {"body_mass": [7]}}, r"indices\['body_mass'\].*got \[7\]"),
        ({"scales": {"body_mass": 1.0}, "indices": {"dof_damping": [0]}}, r"indices.*\['dof_damping'\]"),
    ],
)
def test_parameter_randomization_invalid_args(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        ParameterRandomizationWrapper(gym.make(ENV_ID), **kwargs)


@pytest.mark.parametrize("make", [lambda env: MassShiftWrapper(env, scale=2.0), ParameterRandomizationWrapper])
def test_non_mujoco_env_rejected(make) -> None:
    with pytest.raises(TypeError, match=r"requires a MuJoCo environment.*PendulumEnv"):
        make(gym.make("Pendulum-v1"))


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


@pytest.mark.parametrize("p", [-0.1, 1.5, float("nan"), "0.5"])
def test_action_perturbation_invalid_p(p) -> None:
    with pytest.raises(ValueError, match=r"p must .*got"):
        ActionPerturbationWrapper(gym.make("Pendulum-v1"), p=p)


def test_action_perturbation_discrete_rejected() -> None:
    with pytest.raises(TypeError, match=r"Box action space, got Discrete\(2\)"):
        ActionPerturbationWrapper(gym.make("CartPole-v1"), p=0.1)


@pytest.mark.parametrize("module", [mass_shift, action_perturbation])
def test_docstring_examples(module) -> None:
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
