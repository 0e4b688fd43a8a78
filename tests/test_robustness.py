"""Tests of the robustness evaluator's episodes, grids, search and report (sb3_robust.evaluation)."""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.envs.mujoco.inverted_pendulum_v5 import InvertedPendulumEnv
from gymnasium.envs.registration import WrapperSpec
from stable_baselines3 import PPO, TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_robust.evaluation import (
    DEFAULT_MASS_SCALES,
    DEFAULT_NOISE_PROBS,
    episode_columns,
    evaluate_robustness,
    make_plan,
    member_summary,
    parameter_columns,
    parse_axis,
    parse_grid,
    write_report,
)
from sb3_robust.evaluation.attacks import ObservationAttack
from sb3_robust.evaluation.statistics import attack_summary
from sb3_robust.wrappers import read_parameter

ENV_ID = "InvertedPendulum-v5"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class ConstantPolicy:
    """Plays the same action whatever the observation; records the observations it is shown."""

    def __init__(self, action: float | int) -> None:
        self.action = np.array([action], dtype=np.float32) if isinstance(action, float) else np.int64(action)
        self.observations: list[np.ndarray] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        self.observations.append(np.array(observation, copy=True))
        return self.action.copy(), None


class ExplodingPolicy:
    """Fails the test if it is ever asked for an action (argument and env checks must come first)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        raise AssertionError("predict was called: the checks should have failed before any episode ran")


class BalancingCartPole:
    """A scripted CartPole controller (push toward where the pole falls): its return depends on the physics."""

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        _, _, theta, theta_dot = observation
        return int(theta + 0.5 * theta_dot > 0), None


class ParabolaEnv(gym.Env):
    """
    One-step env whose reward is a known function of two physical attributes (``mass`` and ``drag``):
    ``100 * ((mass - 1.37)**2 + (drag - 0.83)**2)``, lowest at (1.37, 0.83), a point no coarse grid contains.
    """

    observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self) -> None:
        self.mass = 1.0
        self.drag = 1.0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        reward = 100.0 * ((self.mass - 1.37) ** 2 + (self.drag - 0.83) ** 2)
        return np.zeros(1, np.float32), reward, True, False, {}


class NaNRewardPendulum(InvertedPendulumEnv):
    """InvertedPendulum whose rewards are NaN."""

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        return obs, float("nan"), terminated, truncated, info


class SelfRandomisingPendulum(InvertedPendulumEnv):
    """InvertedPendulum that draws its own masses on every reset (not through our wrappers)."""

    def reset_model(self):
        nominal = getattr(self, "_nominal_mass", None)
        if nominal is None:
            nominal = self._nominal_mass = self.model.body_mass.copy()
        self.model.body_mass[:] = nominal * self.np_random.uniform(0.5, 1.5)
        return super().reset_model()


TEST_ENVS = {
    # an env id that already shifts the masses, or randomises them: a sweep on it would measure nothing
    "sb3_robust_test/ShiftedPendulum-v0": dict(
        entry_point=InvertedPendulumEnv,
        max_episode_steps=1000,
        additional_wrappers=(WrapperSpec("MassShiftWrapper", "sb3_robust.wrappers:MassShiftWrapper", {"scale": 1.5}),),
    ),
    "sb3_robust_test/RandomMassPendulum-v0": dict(
        entry_point=InvertedPendulumEnv,
        max_episode_steps=1000,
        additional_wrappers=(
            WrapperSpec("MassShiftWrapper", "sb3_robust.wrappers:MassShiftWrapper", {"scale_range": (0.5, 1.5)}),
        ),
    ),
    "sb3_robust_test/NaNRewardPendulum-v0": dict(entry_point=NaNRewardPendulum, max_episode_steps=1000),
    "sb3_robust_test/SelfRandomisingPendulum-v0": dict(entry_point=SelfRandomisingPendulum, max_episode_steps=1000),
    "sb3_robust_test/Parabola-v0": dict(entry_point=ParabolaEnv),
}


@pytest.fixture(scope="module", autouse=True)
def test_envs():
    for env_id, spec in TEST_ENVS.items():
        gym.register(env_id, **spec)
    yield
    for env_id in TEST_ENVS:
        gym.registry.pop(env_id, None)


@pytest.fixture(scope="module")
def model() -> TD3:
    return TD3("MlpPolicy", ENV_ID, policy_kwargs=dict(net_arch=[16]), seed=0)


GRID: dict[str, Any] = dict(params={"body_mass": [0.5, 1.0, 2.0]}, noise_probs=[0.0, 0.5], n_episodes=3, noise_n_episodes=2)


@pytest.fixture(scope="module")
def grid_df(model: TD3) -> pd.DataFrame:
    return evaluate_robustness({"td3": model}, ENV_ID, **GRID)


# ---------------------------------------------------------------------------------------------------------- grids
def test_default_grids() -> None:
    assert len(DEFAULT_MASS_SCALES) == 21
    assert DEFAULT_MASS_SCALES[:3] == (0.5, 0.55, 0.6)
    assert DEFAULT_MASS_SCALES[-1] == 2.0
    assert DEFAULT_NOISE_PROBS[0] == 0.0


def test_parse_grid_contains_its_endpoints() -> None:
    # an arange mesh of [0.1, 3.0] with 10 points stops at 2.71; ours ends at 3.0
    grid = parse_grid("0.1:3.0:10")
    assert len(grid) == 10 and grid[0] == 0.1 and grid[-1] == 3.0
    assert parse_grid("0.5:2:4") == (0.5, 1.0, 1.5, 2.0)
    assert parse_grid("0.5, 1, 2") == (0.5, 1.0, 2.0)
    assert parse_grid("1.5") == (1.5,)
    assert parse_grid("2:2:1") == (2.0,)


@pytest.mark.parametrize(
    "text, match",
    [
        ("1:2", "LOW:HIGH:N"),
        ("a:b:3", "LOW:HIGH:N"),
        ("1:2:0", "N >= 1"),
        ("1:2:1", "LOW == HIGH"),
        ("0:1:3", r"must be in \[0.001, 1000\]"),
        ("0.5,1e300", r"must be in \[0.001, 1000\], got 1e\+300"),  # a mass x 1e300 overflows the simulation
        ("1,1", "duplicates"),
        ("1,x", "LOW:HIGH:N"),
        ("inf", "finite"),
    ],
)
def test_parse_grid_errors(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_grid(text)


def test_parse_axis() -> None:
    assert parse_axis("body_mass").rows is None
    axis = parse_axis("body_mass[torso, thigh]")
    assert (axis.field, axis.rows, axis.name) == ("body_mass", ("torso", "thigh"), "body_mass[torso, thigh]")
    assert parse_axis("dof_damping[0,2]").rows == (0, 2)
    assert parse_axis("opt.gravity").field == "opt.gravity"
    for bad in ("body mass", "x[]", "x[a,a]", "x[a]]"):
        with pytest.raises(ValueError, match="axis"):
            parse_axis(bad)
    with pytest.raises(TypeError):
        parse_axis(3)


def test_table_shape_and_columns(grid_df: pd.DataFrame) -> None:
    assert list(grid_df.columns) == episode_columns(["body_mass"])
    assert parameter_columns(grid_df) == ["body_mass"]
    # noise-free cells: n_episodes=3 per mass; noisy cells: noise_n_episodes=2
    assert len(grid_df) == 3 * 3 + 3 * 2
    counts = grid_df.groupby(["body_mass", "noise_prob"]).size()
    assert (counts.xs(0.0, level="noise_prob") == 3).all()
    assert (counts.xs(0.5, level="noise_prob") == 2).all()
    assert set(grid_df["source"]) == {"grid"} and set(grid_df["attack"]) == {"none"}
    assert (grid_df["trial"] == -1).all() and (grid_df["member"] == 0).all()
    assert list(grid_df["seed"][:3]) == [0, 1, 2]
    for column, kind in (("episode", "i"), ("episode_length", "i"), ("seed", "i"), ("return", "f"), ("body_mass", "f")):
        assert grid_df[column].dtype.kind == kind, column
    # InvertedPendulum-v5 pays +1 per step but 0 on the step where the (untrained) agent drops the pole
    np.testing.assert_allclose(grid_df["return"], grid_df["episode_length"] - 1)


def test_rerun_reproduces_the_table(model: TD3, grid_df: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(grid_df, evaluate_robustness({"td3": model}, ENV_ID, **GRID))


def test_worker_processes_give_the_same_table(model: TD3) -> None:
    kwargs: dict[str, Any] = dict(params={"body_mass": [0.5, 2.0]}, noise_probs=[0.0, 0.5], n_episodes=2, noise_n_episodes=1)
    models: dict[str, Any] = {"td3": model, "constant": ConstantPolicy(0.2)}
    here = evaluate_robustness(models, ENV_ID, **kwargs)
    pd.testing.assert_frame_equal(here, evaluate_robustness(models, ENV_ID, n_jobs=2, **kwargs))


def test_grid_of_two_axes_has_every_cell_and_vertex() -> None:
    params = {"body_mass[pole]": [0.5, 1.0, 2.0], "dof_damping": [1.0, 4.0]}
    df = evaluate_robustness(ConstantPolicy(0.3), ENV_ID, params=params, n_episodes=1)
    assert parameter_columns(df) == list(params)
    cells = set(map(tuple, df[list(params)].to_numpy()))
    assert cells == {(m, d) for m in params["body_mass[pole]"] for d in params["dof_damping"]}
    assert {(0.5, 1.0), (0.5, 4.0), (2.0, 1.0), (2.0, 4.0)} <= cells  # the box's 2^d vertices
    assert df.groupby(list(params))["episode_length"].first().nunique() > 1  # the parameters change the dynamics


def test_parameters_reach_the_simulation() -> None:
    """Two axes on the same field (different rows) and one on another: read back from the MuJoCo model."""
    axes = [parse_axis("body_mass[pole]"), parse_axis("body_mass[cart]"), parse_axis("opt.gravity")]
    plan = make_plan(ENV_ID, {}, axes)
    env = plan.make((2.0, 0.5, 1.5))
    env.reset(seed=0)
    nominal = plan.nominal["body_mass"]
    model = env.unwrapped.model
    expected = nominal.copy()
    expected[model.body("pole").id] *= 2.0
    expected[model.body("cart").id] *= 0.5
    np.testing.assert_allclose(read_parameter(env, "body_mass"), expected, rtol=1e-12)
    np.testing.assert_allclose(model.opt.gravity, plan.nominal["opt.gravity"] * 1.5, rtol=1e-12)
    env.close()
    fresh = gym.make(ENV_ID)
    np.testing.assert_array_equal(fresh.unwrapped.model.body_mass, nominal)
    fresh.close()
    with pytest.raises(ValueError, match="same rows"):
        make_plan(ENV_ID, {}, [parse_axis("body_mass"), parse_axis("body_mass[pole]")])


def test_classic_control_axes() -> None:
    # always pushing right: when the pole falls depends on its mass and length
    df = evaluate_robustness(
        ConstantPolicy(1), "CartPole-v1", params={"masspole": [0.5, 3.0], "length": [0.5, 2.0]}, n_episodes=2
    )
    assert parameter_columns(df) == ["masspole", "length"]
    assert df.groupby(["masspole", "length"])["return"].mean().nunique() > 1
    plan = make_plan("CartPole-v1", {}, [parse_axis("masspole"), parse_axis("length")])
    env = plan.make((3.0, 2.0))
    env.reset(seed=0)
    pole = env.unwrapped
    assert pole.masspole == pytest.approx(0.3) and pole.length == pytest.approx(1.0)
    assert pole.polemass_length == pytest.approx(0.3) and pole.total_mass == pytest.approx(1.3)
    env.close()


@pytest.mark.parametrize(
    "env_id, field, listed",
    [(ENV_ID, "no_such_field", "body_mass"), ("CartPole-v1", "mass", "masspole"), ("Pendulum-v1", "mass", "g, m, l")],
)
def test_unknown_field_names_the_fields(env_id: str, field: str, listed: str) -> None:
    with pytest.raises(ValueError, match=rf"parameter axis '{field}'.*{listed}"):
        evaluate_robustness(ExplodingPolicy(), env_id, params={field: [1.0, 2.0]})


def test_unknown_row_names_the_rows() -> None:
    with pytest.raises(ValueError, match=r"'no_such_body'.*pole"):
        evaluate_robustness(ExplodingPolicy(), ENV_ID, params={"body_mass[no_such_body]": [1.0]})


@pytest.mark.parametrize("env_id", ["sb3_robust_test/ShiftedPendulum-v0", "sb3_robust_test/RandomMassPendulum-v0"])
def test_env_that_already_shifts_mass_rejected(env_id: str) -> None:
    with pytest.raises(ValueError, match=r"does not run at the requested parameters.*measure nothing"):
        evaluate_robustness(ExplodingPolicy(), env_id, params={"body_mass": [1.0, 2.0]}, n_episodes=1)


def test_env_that_randomises_its_own_masses_rejected() -> None:
    """An env that changes model.body_mass in its own reset (no wrapper of ours knows) is caught by the read-back."""
    with pytest.raises(ValueError, match="measure nothing"):
        evaluate_robustness(
            ExplodingPolicy(), "sb3_robust_test/SelfRandomisingPendulum-v0", params={"body_mass": [1.0]}, n_episodes=1
        )


def test_models_face_same_initial_states(model: TD3) -> None:
    df = evaluate_robustness({"a": model, "b": model}, ENV_ID, params={"body_mass": [1.0, 2.0]}, n_episodes=2)
    a = df[df["model"] == "a"].drop(columns="model").reset_index(drop=True)
    b = df[df["model"] == "b"].drop(columns="model").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)


def test_groups_of_members(model: TD3) -> None:
    other = TD3("MlpPolicy", ENV_ID, policy_kwargs=dict(net_arch=[16]), seed=1)
    df = evaluate_robustness({"td3": [model, other], "c": ConstantPolicy(0.0)}, ENV_ID, n_episodes=2)
    assert df.groupby("model", sort=False)["member"].unique().map(list).to_dict() == {"td3": [0, 1], "c": [0]}
    with pytest.raises(ValueError, match="empty group"):
        evaluate_robustness({"td3": []}, ENV_ID)
    with pytest.raises(TypeError, match=r"models\['td3'\]\[1\]"):
        evaluate_robustness({"td3": [model, object()]}, ENV_ID)
    with pytest.raises(ValueError, match="one entry per member"):
        evaluate_robustness({"td3": [model, other]}, ENV_ID, vec_normalize={"td3": [None]})


def test_action_noise_modes() -> None:
    kwargs: dict[str, Any] = dict(noise_probs=[0.0, 0.5], n_episodes=1, noise_n_episodes=3)
    pr = evaluate_robustness(ConstantPolicy(0.3), ENV_ID, noise_mode="pr", **kwargs)
    nr = evaluate_robustness(ConstantPolicy(0.3), ENV_ID, noise_mode="nr", **kwargs)
    assert set(pr["noise_mode"]) == {"pr"} and set(nr["noise_mode"]) == {"nr"}
    clean = pr[pr["noise_prob"] == 0.0]["episode_length"].iloc[0]
    assert not (pr[pr["noise_prob"] > 0]["episode_length"] == clean).all()
    assert not np.array_equal(pr[pr["noise_prob"] > 0]["episode_length"], nr[nr["noise_prob"] > 0]["episode_length"])
    # Discrete actions take the PR replacement too
    cartpole = evaluate_robustness(
        BalancingCartPole(), "CartPole-v1", noise_probs=[0.0, 1.0], noise_n_episodes=2, n_episodes=2
    )
    assert cartpole.groupby("noise_prob")["return"].mean().loc[1.0] < cartpole.groupby("noise_prob")["return"].mean().loc[0.0]


def test_vec_normalize_applied_to_observations() -> None:
    venv = VecNormalize(make_vec_env(ENV_ID, n_envs=1), norm_obs=True, norm_reward=False, clip_obs=100.0)
    venv.obs_rms.mean = np.array([0.1, -0.2, 0.3, -0.4])
    venv.obs_rms.var = np.array([4.0, 0.25, 1.0, 9.0])
    raw_policy, normalised_policy = ConstantPolicy(0.1), ConstantPolicy(0.1)
    raw = evaluate_robustness({"p": raw_policy}, ENV_ID, n_episodes=1)
    normalised = evaluate_robustness({"p": normalised_policy}, ENV_ID, n_episodes=1, vec_normalize={"p": venv})
    pd.testing.assert_frame_equal(raw, normalised)  # returns are the raw env rewards
    expected = (np.stack(raw_policy.observations) - venv.obs_rms.mean) / np.sqrt(venv.obs_rms.var + venv.epsilon)
    np.testing.assert_allclose(np.stack(normalised_policy.observations), expected, rtol=1e-5, atol=1e-6)
    venv.close()


# ---------------------------------------------------------------------------------------------------------- attacks
def test_random_attack_stays_in_its_ball() -> None:
    clean, attacked = ConstantPolicy(0.2), ConstantPolicy(0.2)
    evaluate_robustness(clean, ENV_ID, n_episodes=1)
    df = evaluate_robustness(attacked, ENV_ID, obs_attacks="random", eps=0.05, n_episodes=1, attack_n_episodes=1)
    clean_obs = np.stack(clean.observations)
    # the first episode is the nominal grid cell, the second the attack's, the third its unattacked reference
    attacked_obs = np.stack(attacked.observations[len(clean_obs) : 2 * len(clean_obs)])
    assert attacked_obs.shape == clean_obs.shape  # a constant action: the same trajectory, other observations
    delta = np.abs(attacked_obs - clean_obs)
    assert delta.max() <= 0.05 and delta.max() > 0.01
    assert set(df["attack"]) == {"none", "uniform"} and set(df[df["attack"] == "uniform"]["source"]) == {"attack"}


def test_raw_budget_is_divided_by_the_normalisation_scale() -> None:
    venv = VecNormalize(make_vec_env(ENV_ID, n_envs=1), norm_obs=True, norm_reward=False, clip_obs=100.0)
    venv.obs_rms.var = np.array([4.0, 0.25, 1.0, 9.0])
    clean, attacked = ConstantPolicy(0.2), ConstantPolicy(0.2)
    evaluate_robustness(clean, ENV_ID, n_episodes=1, vec_normalize=venv)
    evaluate_robustness(
        attacked, ENV_ID, obs_attacks="uniform", eps=0.1, n_episodes=1, attack_n_episodes=1, vec_normalize=venv
    )
    n = len(clean.observations)
    delta = np.abs(np.stack(attacked.observations[n : 2 * n]) - np.stack(clean.observations)).max(axis=0)
    bound = 0.1 / np.sqrt(venv.obs_rms.var + venv.epsilon)
    assert np.all(delta <= bound * (1 + 1e-6)) and np.all(delta > 0.5 * bound)
    with pytest.raises(ValueError, match="attack_scale='normalized' needs VecNormalize"):
        evaluate_robustness(ConstantPolicy(0.2), ENV_ID, obs_attacks="uniform", eps=0.1, attack_scale="normalized")
    venv.close()


def test_gradient_attacks_lower_the_return_table(model: TD3) -> None:
    df = evaluate_robustness(
        {"td3": model}, ENV_ID, obs_attacks=["fgsm", "pgd", "mad"], eps=[0.05, 0.2], n_episodes=1, attack_n_episodes=2
    )
    attacks = df[df["source"] == "attack"]
    assert set(zip(attacks["attack"], attacks["eps"], strict=True)) == {
        (k, e) for k in ("fgsm", "pgd", "mad") for e in (0.05, 0.2)
    } | {("none", 0.0)}  # the unattacked reference on the attacks' episodes
    assert (attacks.groupby(["attack", "eps"]).size() == 2).all()


def test_attack_is_compared_with_its_own_episodes_unattacked(model: TD3, monkeypatch) -> None:
    """The ε = 0 reference is the unattacked return on exactly the attack's seeds: an attack that does nothing
    gives the reference's returns episode by episode, however many episodes the grid plays."""
    monkeypatch.setattr(ObservationAttack, "perturb", lambda self, obs, bound, rng: obs.copy())  # a no-op attack
    df = evaluate_robustness({"td3": model}, ENV_ID, obs_attacks=["fgsm"], eps=[0.05], n_episodes=4, attack_n_episodes=2)
    attacks = df[df["source"] == "attack"]
    attacked, reference = attacks[attacks["attack"] == "fgsm"], attacks[attacks["attack"] == "none"]
    assert reference["seed"].tolist() == attacked["seed"].tolist() == [0, 1]
    assert reference["eps"].tolist() == [0.0, 0.0]
    np.testing.assert_array_equal(reference["return"].to_numpy(), attacked["return"].to_numpy())
    table = attack_summary(df)
    none = table[(table["attack"] == "none") & (table["eps"] == 0.0)].iloc[0]
    fgsm = table[table["attack"] == "fgsm"].iloc[0]
    assert none["n_episodes"] == fgsm["n_episodes"] == 2 and none["mean_return"] == fgsm["mean_return"]


def test_gradient_attack_needs_a_critic() -> None:
    ppo = PPO("MlpPolicy", ENV_ID, n_steps=64, policy_kwargs=dict(net_arch=[8]))
    with pytest.raises(ValueError, match=r"obs_attacks: 'fgsm' cannot attack model 'ppo'"):
        evaluate_robustness({"ppo": ppo}, ENV_ID, obs_attacks=["fgsm"], eps=[0.1])
    df = evaluate_robustness({"ppo": ppo}, ENV_ID, obs_attacks=["mad"], eps=[0.1], n_episodes=1, attack_n_episodes=1)
    assert set(df["attack"]) == {"none", "mad"}


def test_stochastic_predict_is_reproducible_and_keeps_the_global_rng() -> None:
    ppo = PPO("MlpPolicy", ENV_ID, n_steps=64, policy_kwargs=dict(net_arch=[8]), seed=0)
    state = th.random.get_rng_state()
    first = evaluate_robustness(ppo, ENV_ID, n_episodes=3, deterministic=False)
    assert th.equal(th.random.get_rng_state(), state)
    pd.testing.assert_frame_equal(first, evaluate_robustness(ppo, ENV_ID, n_episodes=3, deterministic=False))


# ---------------------------------------------------------------------------------------------------------- search
def test_search_finds_the_off_grid_worst_point() -> None:
    """The worst point (1.37, 0.83) is off the grid: the grid's worst misses it, the search gets close."""
    df = evaluate_robustness(
        ConstantPolicy(0.0),
        "sb3_robust_test/Parabola-v0",
        params={"mass": parse_grid("0.5:2:4"), "drag": parse_grid("0.5:1.5:3")},
        n_episodes=1,
        worst_case_search=True,
        search_trials=40,
        search_episodes=1,
    )
    summary = member_summary(df).iloc[0]
    # grid: (1.5, 1.0) → 100 * (0.13² + 0.17²) = 4.58
    assert summary["worst_case_return"] == pytest.approx(4.58)
    assert summary["search_worst_return"] < 1.0
    assert summary["search_worst_mass"] == pytest.approx(1.37, abs=0.1)
    assert summary["search_worst_drag"] == pytest.approx(0.83, abs=0.1)
    trials = df[df["source"] == "search_trial"]
    assert trials["trial"].nunique() == 40 and len(df[df["source"] == "search"]) == 1
    # the search starts at the grid's worst point
    first = trials[trials["trial"] == 0].iloc[0]
    assert (first["mass"], first["drag"]) == (1.5, 1.0)


def test_search_on_a_monotone_return_ends_at_the_vertex() -> None:
    """One axis (TPE) on which the return falls with the factor: the worst case is the upper vertex, and the search
    cannot beat it."""
    df = evaluate_robustness(
        ConstantPolicy(0.0),
        "sb3_robust_test/Parabola-v0",
        params={"mass": [0.2, 0.6, 1.0]},
        n_episodes=1,
        worst_case_search=True,
        search_trials=15,
        search_episodes=1,
    )
    summary = member_summary(df).iloc[0]
    vertex = 100.0 * ((1.0 - 1.37) ** 2 + (1.0 - 0.83) ** 2)
    assert summary["worst_case_return"] == pytest.approx(vertex) and summary["worst_case_mass"] == 1.0
    assert summary["vertex_worst_return"] == pytest.approx(vertex)
    assert vertex - 1e-9 <= summary["search_worst_return"] <= vertex + 2.0
    assert summary["search_worst_mass"] > 0.9


def test_mistakes_found_before_the_grid_runs() -> None:
    """NR mixing on Discrete actions, CMA-ES on one searched axis: errors before any episode."""
    with pytest.raises(ValueError, match=r"noise_mode='nr' mixes actions, which needs a Box action space"):
        evaluate_robustness(ExplodingPolicy(), "CartPole-v1", noise_probs=[0.0, 0.2], noise_mode="nr")
    with pytest.raises(ValueError, match=r"search_sampler='cmaes' needs two or more searched axes"):
        evaluate_robustness(
            ExplodingPolicy(), ENV_ID, params={"body_mass": [0.5, 2.0]}, worst_case_search=True, search_sampler="cmaes"
        )


def test_report_without_noise_free_cells(tmp_path) -> None:
    """Only noisy cells: the per-run metrics (of the noise-free grid) are left out, the rest is written."""
    df = evaluate_robustness(
        ConstantPolicy(0.2), ENV_ID, params={"body_mass": [1.0, 2.0]}, noise_probs=[0.3], noise_n_episodes=1
    )
    paths = write_report(df, tmp_path)
    assert {"episodes", "per_cell", "summary_md", "summary_json"} <= set(paths)
    assert "per_member" not in paths and "contenders" not in paths


def test_search_needs_a_box() -> None:
    with pytest.raises(ValueError, match="worst_case_search needs a parameter box"):
        evaluate_robustness(ExplodingPolicy(), ENV_ID, params={"body_mass": [1.0]}, worst_case_search=True)


# ---------------------------------------------------------------------------------------------------------- checks
@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(params=[("body_mass", 1.0)]), TypeError, "params"),
        (dict(params={"body_mass": []}), ValueError, "params"),
        (dict(params={"body_mass": [1.0, 0.0]}), ValueError, "params"),
        (dict(params={"body_mass": [1.0, 1.0]}), ValueError, "duplicates"),
        (dict(params={"body_mass": [1.0, float("nan")]}), ValueError, "params"),
        # factors, budgets and steps that passed "> 0" and overflow (or vanish) in float32
        (dict(params={"body_mass": [1.0, 1e300]}), ValueError, r"params\['body_mass'\]\[1\] must be in \[0.001, 1000\]"),
        (dict(params={"body_mass": [1e-300]}), ValueError, r"must be in \[0.001, 1000\], got 1e-300"),
        (dict(obs_attacks=["uniform"], eps=[1e30]), ValueError, r"eps\[0\] must be in \[1e-06, 1000\], got 1e\+30"),
        (dict(obs_attacks=["uniform"], eps=[1e-30]), ValueError, r"eps\[0\] must be in \[1e-06, 1000\]"),
        (dict(attack_steps=10**9), ValueError, r"attack_steps must be in \[1, 10000\]"),
        (dict(params={"body_mass": "12"}), TypeError, "params"),
        (dict(params={"body_mass": [True, 2.0]}), TypeError, "params"),
        (dict(params={"body mass": [1.0]}), ValueError, "axis"),
        (dict(noise_probs=[]), ValueError, "noise_probs"),
        (dict(noise_probs=[0.0, 1.5]), ValueError, "noise_probs"),
        (dict(noise_probs="01"), TypeError, "noise_probs"),
        (dict(noise_mode="xr"), ValueError, "noise_mode"),
        (dict(obs_attacks=["fgsm"]), ValueError, "eps"),
        (dict(eps=[0.1]), ValueError, "obs_attacks"),
        (dict(obs_attacks=["nope"], eps=[0.1]), ValueError, "obs_attacks"),
        (dict(obs_attacks=["uniform"], eps=[0.0]), ValueError, "eps"),
        (dict(obs_attacks=["uniform"], eps=[-0.1]), ValueError, "eps"),
        (dict(obs_attacks=[3], eps=[0.1]), TypeError, "obs_attacks"),
        (dict(attack_scale="pixels"), ValueError, "attack_scale"),
        (dict(attack_steps=0), ValueError, "attack_steps"),
        (dict(n_episodes=0), ValueError, "n_episodes"),
        (dict(n_episodes=2.5), TypeError, "n_episodes"),
        (dict(noise_n_episodes=0), ValueError, "noise_n_episodes"),
        (dict(attack_n_episodes=0), ValueError, "attack_n_episodes"),
        (dict(search_trials=0), ValueError, "search_trials"),
        (dict(search_episodes=0), ValueError, "search_episodes"),
        (dict(search_sampler="grid"), ValueError, "search_sampler"),
        (dict(worst_case_search="yes"), TypeError, "worst_case_search"),
        (dict(n_jobs=0), ValueError, "n_jobs"),
        (dict(seed=-1), ValueError, "seed"),
        (dict(seed=None), TypeError, "seed"),
        (dict(env_kwargs=[("max_episode_steps", 5)]), TypeError, "env_kwargs"),
        (dict(deterministic="yes"), TypeError, "deterministic"),
        (dict(progress_bar=1), TypeError, "progress_bar"),
        (dict(vec_normalize=3), TypeError, "vec_normalize"),
    ],
)
def test_invalid_arguments(kwargs, error, match) -> None:
    # the checks run before any episode: ExplodingPolicy is never asked for an action
    with pytest.raises(error, match=match) as raised:
        evaluate_robustness({"x": ExplodingPolicy()}, ENV_ID, **kwargs)
    assert "got" in str(raised.value) or "give" in str(raised.value)


def test_evaluation_at_the_bounds_is_finite(model: TD3) -> None:
    """The extreme factors and budgets that pass the checks still give finite returns, without an error."""
    from sb3_robust.evaluation import EPS_RANGE, FACTOR_RANGE

    df = evaluate_robustness(
        {"td3": model},
        ENV_ID,
        params={"body_mass": list(FACTOR_RANGE)},
        obs_attacks=["uniform", "pgd"],
        eps=list(EPS_RANGE),
        n_episodes=1,
        attack_n_episodes=1,
        attack_steps=2,
    )
    assert len(df) == 2 + 2 * 2 + 1 and np.isfinite(df["return"]).all()


def test_numpy_values_accepted() -> None:
    df = evaluate_robustness(
        ConstantPolicy(0.0),
        ENV_ID,
        params={"body_mass[pole]": np.array([0.5, 1.0], dtype=np.float32)},
        noise_probs=np.float64(0.0),
        n_episodes=np.int64(1),
        seed=np.int32(3),
    )
    assert list(df["body_mass[pole]"]) == [0.5, 1.0] and list(df["seed"]) == [3, 3]


def test_invalid_models(model: TD3) -> None:
    with pytest.raises(ValueError, match="model names must be unique"):
        evaluate_robustness([model, model], ENV_ID, n_episodes=1)
    with pytest.raises(ValueError, match="models"):
        evaluate_robustness({}, ENV_ID, n_episodes=1)
    with pytest.raises(TypeError, match="predict"):
        evaluate_robustness({"x": object()}, ENV_ID, n_episodes=1)
    with pytest.raises(ValueError, match="vec_normalize"):
        evaluate_robustness({"a": model}, ENV_ID, n_episodes=1, vec_normalize={"b": None})


class ConstantActionPolicy(ConstantPolicy):
    """Returns a fixed array, NaN and inf included."""

    def __init__(self, action) -> None:
        super().__init__(0.0)
        self.action = np.asarray(action, dtype=np.float32)


@pytest.mark.parametrize("action", [[np.nan], [np.inf], [-np.inf]])
def test_non_finite_action_rejected(action) -> None:
    with pytest.raises(ValueError, match=r"model \'broken\' returned a non-finite action .* at body_mass=0\.5, episode 0"):
        evaluate_robustness({"broken": ConstantActionPolicy(action)}, ENV_ID, params={"body_mass": [0.5]}, n_episodes=1)


def test_non_finite_action_names_the_broken_model() -> None:
    models: dict[str, Any] = {"good": ConstantPolicy(0.0), "ar_ddpg": ConstantActionPolicy([np.nan])}
    with pytest.raises(ValueError, match="model 'ar_ddpg' returned a non-finite action"):
        evaluate_robustness(models, ENV_ID, n_episodes=1)


@pytest.mark.filterwarnings("ignore:.*reward is a NaN")
def test_non_finite_reward_rejected() -> None:
    with pytest.raises(ValueError, match="non-finite reward"):
        evaluate_robustness(ConstantPolicy(0.0), "sb3_robust_test/NaNRewardPendulum-v0", n_episodes=1)


def test_progress_bar(model: TD3) -> None:
    df = evaluate_robustness(model, ENV_ID, params={"body_mass": [1.0, 2.0]}, n_episodes=2, progress_bar=True)
    assert len(df) == 4


# ---------------------------------------------------------------------------------------------------------- report
def test_write_report(tmp_path, model: TD3) -> None:
    setting: dict[str, Any] = dict(
        params={"body_mass": [0.5, 1.0, 2.0], "dof_damping": [1.0, 3.0]},
        noise_probs=[0.0, 0.3],
        obs_attacks=["uniform"],
        eps=[0.05],
        n_episodes=2,
        noise_n_episodes=1,
        attack_n_episodes=1,
        seed=7,
    )
    df = evaluate_robustness({"td3": model, "c": ConstantPolicy(0.1)}, ENV_ID, **setting)
    paths = write_report(df, tmp_path / "report")
    for key in ("episodes", "per_cell", "per_member", "contenders", "comparison", "attacks", "summary_md", "summary_json"):
        assert paths[key].is_file(), key
    for key in ("parameter_curves", "heatmap", "noise_heatmap", "attacks_plot"):
        assert paths[key].read_bytes().startswith(PNG_MAGIC), key
    # the per-episode CSV is the table
    pd.testing.assert_frame_equal(pd.read_csv(paths["episodes"]), df.reset_index(drop=True), check_dtype=False)
    summary = json.loads(paths["summary_json"].read_text())
    assert summary["env_id"] == ENV_ID
    assert summary["settings"]["seed"] == 7 and summary["settings"]["params"]["dof_damping"] == [1.0, 3.0]
    for package in ("sb3_robust", "stable-baselines3", "torch", "gymnasium", "mujoco", "numpy", "python"):
        assert summary["versions"][package], package
    assert summary["source"] is None or len(summary["source"]["commit"]) == 40
    text = paths["summary_md"].read_text()
    assert "seed: 7" in text and "stable-baselines3" in text and "td3" in text
    # a rerun with the same seeds reproduces the per-episode table exactly
    again = evaluate_robustness({"td3": model, "c": ConstantPolicy(0.1)}, ENV_ID, **setting)
    pd.testing.assert_frame_equal(pd.read_csv(paths["episodes"]), again, check_dtype=False)


def test_write_report_never_replaces_an_earlier_report(tmp_path, grid_df: pd.DataFrame) -> None:
    from sb3_robust.evaluation.report import ReportExistsError, existing_report, free_report_dir

    two = pd.concat([grid_df, grid_df.assign(model="other")], ignore_index=True)  # a two-model report: comparison.csv
    first = write_report(two, tmp_path / "r", n_resamples=100)
    before = {path.name: path.read_bytes() for path in (tmp_path / "r").iterdir()}
    assert "robustness_comparison.csv" in before and existing_report(tmp_path / "r") != []
    # one run per contender: the report says there is no interval, and gives no verdict
    assert "n=1: no interval" in first["summary_md"].read_text()
    assert set(pd.read_csv(first["comparison"])["verdict"]) == {"n=1: no interval"}
    with pytest.raises(ReportExistsError, match=r"already holds a report \(robustness_episodes.csv.*overwrite=True") as error:
        write_report(grid_df, tmp_path / "r", n_resamples=100)
    assert isinstance(error.value, ValueError) and "r_2" in str(error.value)
    assert {path.name: path.read_bytes() for path in (tmp_path / "r").iterdir()} == before  # untouched
    # a new folder beside it, for a report that replaces nothing; another prefix is another report
    assert free_report_dir(tmp_path / "r") == tmp_path / "r_2"
    assert free_report_dir(tmp_path / "r", prefix="other") == tmp_path / "r"
    write_report(grid_df, free_report_dir(tmp_path / "r"), n_resamples=100)
    assert free_report_dir(tmp_path / "r") == tmp_path / "r_3"
    # overwrite=True replaces the report whole: the earlier comparison.csv (two models) does not survive
    paths = write_report(grid_df, tmp_path / "r", n_resamples=100, overwrite=True)
    assert "comparison" not in paths and not first["comparison"].exists()
    assert pd.read_csv(paths["episodes"])["model"].unique().tolist() == ["td3"]
    with pytest.raises(TypeError, match="overwrite"):
        write_report(grid_df, tmp_path / "r", overwrite="yes")  # type: ignore[arg-type]  # a wrong type on purpose


def test_write_report_checks_its_arguments(tmp_path, grid_df: pd.DataFrame) -> None:
    with pytest.raises(ValueError, match="prefix"):
        write_report(grid_df, tmp_path, prefix="a/b")
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="out_dir"):
        write_report(grid_df, tmp_path / "file")
    with pytest.raises(TypeError, match="metadata"):
        write_report(grid_df, tmp_path / "r", metadata=[1])  # type: ignore[arg-type]  # a wrong type on purpose
    with pytest.raises(ValueError, match="confidence"):
        write_report(grid_df, tmp_path / "r", confidence=1.5)
    assert not (tmp_path / "r").exists()
