"""
CVaRActorCritic: the augmented MDP (budget x, terminal cost), the reduction to A2C, the ν and λ steps, save/load.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure

from sb3_robust import CVaRActorCritic
from sb3_robust.cvar_ac import BudgetVecEnv, BudgetWrapper

TINY = dict(policy_kwargs=dict(net_arch=[8]))


class ThreeSteps(gym.Env):
    """Episodes of 3 steps; step t (0-based) has reward −(t + 1) (a cost of t + 1), ``info["risk"] = 10 (t + 1)``."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        return np.full(2, 0.1 * self.t, dtype=np.float32), -float(self.t), self.t >= 3, False, {"risk": 10.0 * self.t}


class NoisyCost(gym.Env):
    """One step, cost uniform on [0, 100) whatever the action."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        return np.ones(1, dtype=np.float32), -100.0 * float(self.np_random.random()), True, False, {}


@pytest.mark.parametrize("cost_info_key", [None, "risk"])
def test_budget_env_is_the_augmented_mdp(cost_info_key: str | None) -> None:
    """
    x_0 = ν, x' = (x − c)/γ with c the constraint cost; the reward is the env's (scaled), the objective, plus the
    terminal cost: the discounted return is −(J + λ(D − ν)⁺/(1 − α)); the next episode restarts x.
    """
    gamma, alpha, lam, nu, scale = 0.9, 0.8, 2.0, 2.5, 0.5
    unit = 10.0 if cost_info_key else 1.0  # info["risk"] is 10 times the negated reward
    env = BudgetVecEnv(make_vec_env(ThreeSteps, n_envs=1), gamma, alpha, scale, cost_info_key)
    env.nu, env.lagrange_multiplier = nu, lam
    observations = [env.reset()]
    rewards, infos = [], []
    for _ in range(3):
        obs, reward, _, info = env.step(np.array([0]))
        observations.append(obs)
        rewards.append(float(reward[0]))
        infos.append(info[0])
    costs = [scale * unit * (t + 1) for t in range(3)]  # the constraint's c_t
    objective = [scale * (t + 1) for t in range(3)]  # the objective's cost, −c·r_t: kept with cost_info_key
    budgets = [nu]
    for cost in costs:
        budgets.append((budgets[-1] - cost) / gamma)
    cost = sum(gamma**t * c for t, c in enumerate(costs))  # D
    objective_cost = sum(gamma**t * c for t, c in enumerate(objective))  # J
    np.testing.assert_allclose([o[0, -1] for o in observations[:3]], budgets[:3], rtol=1e-6)
    assert observations[3][0, -1] == pytest.approx(nu)  # the VecEnv reset: the next episode's budget
    np.testing.assert_allclose(infos[2]["terminal_observation"], [0.3, 0.3, budgets[3]], rtol=1e-6)
    assert infos[2]["TimeLimit.truncated"] is False
    terminal = gamma * lam * max(-budgets[3], 0.0) / (1 - alpha)
    np.testing.assert_allclose(rewards, [-objective[0], -objective[1], -objective[2] - terminal], rtol=1e-6)
    discounted = sum(gamma**t * r for t, r in enumerate(rewards))
    assert discounted == pytest.approx(-(objective_cost + lam * max(cost - nu, 0.0) / (1 - alpha)), rel=1e-6)
    assert env.finished == [pytest.approx((cost, max(cost - nu, 0.0)))]
    assert len(env.initial_observations) == 2  # the two episode starts

    # evaluation: the same budgets, the env's own rewards
    plain = BudgetVecEnv(make_vec_env(ThreeSteps, n_envs=1), gamma, alpha, scale, cost_info_key, shape_rewards=False)
    plain.nu, plain.lagrange_multiplier = nu, lam
    plain.reset()
    assert [float(plain.step(np.array([0]))[1][0]) for _ in range(3)] == [-1.0, -2.0, -3.0]


def test_budget_env_needs_flat_observations() -> None:
    with pytest.raises(TypeError, match="observation_space"):
        BudgetVecEnv(make_vec_env(lambda: BitFlippingEnv(n_bits=3), n_envs=1), 0.99, 0.9)
    with pytest.raises(TypeError, match="observation_space"):
        CVaRActorCritic("MlpPolicy", BitFlippingEnv(n_bits=3), threshold=1.0)


class RewardAndCost(gym.Env):
    """One step: action 1 has reward +10 and cost 1 (``info["cost"]``), action 0 reward 0 and cost 0."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        return np.ones(1, dtype=np.float32), 10.0 * int(action), True, False, {"cost": float(int(action))}


def test_reward_is_the_objective_with_a_cost_key() -> None:
    """With cost_info_key the env's reward stays the objective: reward +10 with cost 1 is trained as +10, not −1."""
    model = CVaRActorCritic(
        "MlpPolicy", RewardAndCost(), threshold=5.0, cost_info_key="cost", lagrange_init=0.0, n_steps=4, seed=0, **TINY
    )
    model.learn(8)
    buffer = model.rollout_buffer
    actions, rewards = buffer.actions.reshape(-1), buffer.rewards.reshape(-1)
    np.testing.assert_allclose(rewards, 10.0 * actions)  # λ = 0: no terminal cost
    assert 0 < actions.sum() < len(actions)  # both actions were tried


def test_zero_multiplier_is_a2c() -> None:
    """λ ≡ 0 with the default rates: the same updates as SB3's A2C on (s, ν_0) from the same init and data."""
    kwargs = dict(n_steps=8, gamma=0.95, gae_lambda=0.0, seed=3, **TINY)
    ours = CVaRActorCritic("MlpPolicy", "CartPole-v1", threshold=0.0, lagrange_max=0.0, var_init=1.5, **kwargs)
    ours.learn(160)
    env = BudgetVecEnv(make_vec_env("CartPole-v1", n_envs=1), 0.95, 0.95)
    env.nu = 1.5
    reference = A2C("MlpPolicy", env, **kwargs)
    reference.learn(160)
    assert ours._n_updates == reference._n_updates == 20
    for got, expected in zip(ours.policy.state_dict().values(), reference.policy.state_dict().values(), strict=True):
        th.testing.assert_close(got, expected)
    assert float(ours.nu) == 1.5 and float(ours.lagrange_multiplier) == 0.0  # ν is not moved with λ ≡ 0


def test_step_sizes_keep_the_timescale_order() -> None:
    """The paper's decaying steps as the option: the critic keeps A2C's rate, ν's ζ_3 >= θ's ζ_2 >= λ's ζ_1."""
    model = CVaRActorCritic(
        "MlpPolicy", "CartPole-v1", threshold=0.0, learning_rate=1e-3, var_lr=1e-3, lagrange_lr=1e-3, n_steps=4,
        step_size_exponents=(0.65, 0.55, 0.51), seed=0, **TINY,
    )  # fmt: skip
    model.learn(40)
    k = model._n_updates - 1  # the last update's k
    theta, critic = (group["lr"] for group in model.policy.optimizer.param_groups)
    assert critic == pytest.approx(1e-3)  # the critic's step does not decay: the fastest
    assert theta == pytest.approx(1e-3 / (1 + k) ** 0.55)
    assert critic > model._step_size(2, 1e-3, k) > theta > model._step_size(0, 1e-3, k)  # critic > ν > θ > λ
    with pytest.raises(ValueError, match=r"step_size_exponents.*critic >= ν >= θ >= λ"):
        CVaRActorCritic("MlpPolicy", "CartPole-v1", threshold=0.0, step_size_exponents=(0.5, 0.6, 0.55))


def test_nu_step_is_the_critic_finite_difference() -> None:
    """ν ← ν − ζ_3(λ + ∂_ν V_D(s_0, ν)): with a critic V_D(s, x) = (x − 3)², exactly ν − ζ_3(λ + 2(ν − 3))."""
    model = CVaRActorCritic(
        "MlpPolicy", "CartPole-v1", threshold=0.0, lagrange_init=0.5, lagrange_lr=0.0, var_init=1.0, var_lr=0.1,
        var_bounds=(-100.0, 100.0), n_steps=4, step_size_exponents=(0.65, 0.55, 0.51), seed=0, **TINY,
    )  # fmt: skip
    model.set_logger(configure(None, [""]))

    def critic(obs: th.Tensor) -> th.Tensor:
        return -((obs[:, -1:] - 3.0) ** 2)  # V = −V_D

    model.policy.predict_values = critic  # type: ignore[method-assign]
    expected = []
    for k in range(3):
        nu = float(model.nu)
        step = 0.1 / (1 + k) ** 0.51
        expected.append(nu - step * (0.5 + 2 * (nu - 3.0)))
        model.learn(4, reset_num_timesteps=False)
        assert float(model.nu) == pytest.approx(expected[-1], rel=1e-6)  # the critic sees float32 budgets
    assert float(model.lagrange_multiplier) == 0.5


@pytest.mark.parametrize("threshold, rises", [(20.0, True), (500.0, False)])
def test_multiplier_follows_the_violation(threshold: float, rises: bool) -> None:
    """CVaR_0.9 of U[0, 100) is 95: β = 20 is violated (λ rises, λ_max doubles), β = 500 is not (λ falls to 0)."""
    model = CVaRActorCritic(
        "MlpPolicy", NoisyCost(), threshold=threshold, confidence=0.9, gamma=1.0, n_steps=50, var_init=50.0, var_lr=0.0,
        lagrange_init=3.0, lagrange_max=4.0, lagrange_lr=1.0, seed=0, **TINY,
    )  # fmt: skip
    values = []
    for _ in range(5):
        model.learn(50, reset_num_timesteps=False)
        values.append((float(model.lagrange_multiplier), float(model.lagrange_multiplier_max)))
    lambdas = [lam for lam, _ in values]
    if rises:
        assert lambdas == sorted(lambdas) and lambdas[0] > 3.0 and values[-1][1] > 4.0
    else:
        assert lambdas[-1] == 0.0 and min(lambdas) >= 0.0
    assert all(0.0 <= lam <= cap for lam, cap in values)


def test_save_load_and_evaluate(tmp_path) -> None:
    model = CVaRActorCritic("MlpPolicy", "CartPole-v1", threshold=-50.0, lagrange_init=1.0, n_steps=8, seed=0, **TINY)
    model.learn(400)
    obs = np.stack([model.observation_space.sample() for _ in range(4)])
    actions, _ = model.predict(obs, deterministic=True)
    state = (float(model.lagrange_multiplier), float(model.lagrange_multiplier_max), float(model.nu), model._cost_range)
    model.save(tmp_path / "ac.zip")

    loaded = CVaRActorCritic.load(tmp_path / "ac.zip", env="CartPole-v1")  # a raw env: wrapped with the saved settings
    assert isinstance(loaded.env, BudgetVecEnv) and loaded.env.gamma == model.gamma
    assert (float(loaded.lagrange_multiplier), float(loaded.lagrange_multiplier_max), float(loaded.nu)) == state[:3]
    assert loaded._cost_range == state[3]
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    n_updates = loaded._n_updates
    loaded.learn(80, reset_num_timesteps=False)
    assert loaded._n_updates > n_updates
    mean, _ = evaluate_policy(loaded, loaded.wrap_env("CartPole-v1"), n_eval_episodes=2)
    assert mean > 0  # CartPole's own rewards (+1 per step), not the augmented costs
    with pytest.raises(ValueError, match="spsa_delta"):
        CVaRActorCritic.load(tmp_path / "ac.zip", spsa_delta=0.0)
    with pytest.raises(TypeError, match="baseline"):
        CVaRActorCritic.load(tmp_path / "ac.zip", baseline=True)  # CVaRReinforce's argument


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(threshold=None), ValueError, "threshold"),
        (dict(gamma=0.0), ValueError, "gamma"),
        (dict(gae_lambda=1.5), ValueError, "gae_lambda"),
        (dict(spsa_delta=0.0), ValueError, "spsa_delta"),
        (dict(n_steps=0), ValueError, "n_steps"),
        (dict(vf_coef=-1.0), ValueError, "vf_coef"),
        (dict(confidence=1.0), ValueError, "confidence"),
        (dict(step_size_exponents=(0.5, 0.6, 0.55)), ValueError, "step_size_exponents"),
        (dict(step_size_exponents=(1.5, 0.6, 0.55)), ValueError, "step_size_exponents"),
        (dict(rms_prop_eps=-5.0), ValueError, "rms_prop_eps"),
        (dict(policy_kwargs=dict(net_arch=[0])), ValueError, "net_arch"),
        (dict(reward_scale=1e300), ValueError, "reward_scale"),
        (dict(lagrange_max=1e308, lagrange_init=0.0), ValueError, "lagrange_max"),
        (dict(spsa_delta=1e-30), ValueError, "spsa_delta"),
        (dict(vf_coef=1e30), ValueError, "vf_coef"),
        (dict(use_rms_prop="yes"), TypeError, "use_rms_prop"),
        (dict(normalize_advantage=1), TypeError, "normalize_advantage"),
    ],
)
def test_bad_arguments(kwargs: dict[str, Any], error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        CVaRActorCritic("MlpPolicy", "CartPole-v1", **{"threshold": 1.0, **kwargs})


def test_load_optimizer_overrides(tmp_path) -> None:
    """rms_prop_eps takes effect in the loaded optimizer; use_rms_prop cannot swap the saved optimizer: refused."""
    model = CVaRActorCritic("MlpPolicy", "CartPole-v1", threshold=0.0, n_steps=4, seed=0, **TINY)
    model.learn(8)
    model.save(tmp_path / "ac.zip")
    loaded = CVaRActorCritic.load(tmp_path / "ac.zip", rms_prop_eps=1e-3)
    assert [group["eps"] for group in loaded.policy.optimizer.param_groups] == [1e-3, 1e-3]
    assert CVaRActorCritic.load(tmp_path / "ac.zip", use_rms_prop=True).policy.optimizer.defaults["eps"] == 1e-5
    with pytest.raises(ValueError, match="use_rms_prop"):
        CVaRActorCritic.load(tmp_path / "ac.zip", use_rms_prop=False)
    with pytest.raises(ValueError, match="rms_prop_eps"):
        CVaRActorCritic.load(tmp_path / "ac.zip", rms_prop_eps=-5)
    lagrange = CVaRActorCritic.load(tmp_path / "ac.zip", lagrange_max=0.5, lagrange_init=0.25, var_init=3.0)
    assert (float(lagrange.lagrange_multiplier_max), float(lagrange.lagrange_multiplier), float(lagrange.nu)) == (
        0.5,
        0.25,
        3.0,
    )


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(reward_scale=1e6),
        dict(reward_scale=1e-6),
        dict(lagrange_max=1e6, lagrange_init=1e6, lagrange_lr=1e6),
        dict(var_lr=1e6, lagrange_init=1.0),
        dict(spsa_delta=1e6, lagrange_init=1.0),
        dict(spsa_delta=1e-6, lagrange_init=1.0),
        dict(ent_coef=1e6, vf_coef=1e6),
        dict(var_init=1e12, var_bounds=(-1e12, 1e12), threshold=1e12),
    ],
    ids=lambda kwargs: ",".join(kwargs),
)
def test_bounds_are_float32_safe(kwargs: dict[str, Any]) -> None:
    """At each bound, a few updates keep every weight, ν and λ finite."""
    model = CVaRActorCritic("MlpPolicy", "CartPole-v1", **{"threshold": 0.0, "n_steps": 8, "seed": 0, **TINY, **kwargs})
    model.learn(48)
    assert all(th.isfinite(parameter).all() for parameter in model.policy.parameters())
    assert np.isfinite([float(model.nu), float(model.lagrange_multiplier), float(model.lagrange_multiplier_max)]).all()


class NaNReward(gym.Env):
    """Reward NaN at the third step."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        return np.zeros(2, dtype=np.float32), float("nan") if self.t == 3 else 1.0, False, self.t >= 10, {}


def test_nan_reward_stops_with_the_default_guard() -> None:
    """The divergence guard is on by default: a NaN reward is a DivergenceError naming the reward, at once."""
    from sb3_robust.common.callbacks import DivergenceError

    model = CVaRActorCritic("MlpPolicy", NaNReward(), threshold=0.0, n_steps=8, seed=0, **TINY)
    with pytest.raises(DivergenceError, match="reward"):
        model.learn(64)
    assert model.num_timesteps == 3


@pytest.mark.parametrize("cost_info_key", [None, "risk"])
def test_budget_wrapper_is_the_evaluation_vec_env(cost_info_key: str | None) -> None:
    """One Gymnasium env: the same budgets x as BudgetVecEnv(shape_rewards=False), the env's own rewards."""
    gamma, scale, nu = 0.9, 0.5, 2.5
    vec = BudgetVecEnv(make_vec_env(ThreeSteps, n_envs=1), gamma, 0.8, scale, cost_info_key, shape_rewards=False)
    vec.nu = nu
    single = BudgetWrapper(ThreeSteps(), nu, gamma, scale, cost_info_key)
    obs, _ = single.reset(seed=0)
    assert single.observation_space.contains(obs)
    np.testing.assert_array_equal(obs, vec.reset()[0])
    for _ in range(3):
        obs, reward, terminated, _, _ = single.step(0)
        vec_obs, vec_reward, _, vec_info = vec.step(np.array([0]))
        expected = vec_info[0]["terminal_observation"] if terminated else vec_obs[0]
        np.testing.assert_allclose(obs, expected, rtol=1e-6)
        assert reward == float(vec_reward[0])
    budget = nu
    for t in range(3):  # x_{t+1} = (x_t − c_t)/γ, c_t the scaled constraint cost
        budget = (budget - scale * (10.0 if cost_info_key else 1.0) * (t + 1)) / gamma
    assert terminated and obs[-1] == pytest.approx(budget, rel=1e-6)


def test_wrap_env_keeps_the_api() -> None:
    """A Gymnasium env stays one (what the evaluator plays), a VecEnv or an id becomes a BudgetVecEnv; x_0 = ν."""
    model = CVaRActorCritic("MlpPolicy", "CartPole-v1", threshold=0.0, var_init=3.0, reward_scale=0.5, **TINY)
    single = model.wrap_env(gym.make("CartPole-v1"))
    assert isinstance(single, BudgetWrapper) and single.reset(seed=0)[0][-1] == 1.5  # x_0 = c·ν
    for env in ("CartPole-v1", make_vec_env("CartPole-v1", n_envs=2)):
        vec = model.wrap_env(env)
        assert isinstance(vec, BudgetVecEnv) and not vec.shape_rewards and (vec.reset()[:, -1] == 1.5).all()


def test_evaluator_wraps_the_env_itself() -> None:
    """evaluate_robustness takes the model as it is: each episode is played on (s, x), with the env's own returns."""
    from sb3_robust.evaluation import evaluate_robustness

    model = CVaRActorCritic("MlpPolicy", "CartPole-v1", threshold=-30.0, lagrange_init=1.0, n_steps=8, seed=0, **TINY)
    model.learn(200)
    df = evaluate_robustness({"ac": model}, "CartPole-v1", params={"masspole": [1.0, 2.0]}, n_episodes=2, seed=7)
    assert len(df) == 4 and (df["return"] == df["episode_length"]).all()  # CartPole's +1 per step, not the costs
    # the nominal cell's episodes played by hand on the model's wrapper, from the same seeds
    env = model.wrap_env(gym.make("CartPole-v1"))
    for episode in range(2):
        obs, _ = env.reset(seed=7 + episode)
        done, episode_return = False, 0.0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
            episode_return, done = episode_return + float(reward), terminated or truncated
        row = df[(df["masspole"] == 1.0) & (df["episode"] == episode)]
        assert float(row["return"].iloc[0]) == episode_return


def test_eval_callback_plays_the_augmented_env(tmp_path) -> None:
    """An EvalCallback on the raw task (rl_zoo3's) evaluates on (s, x); its x_0 follows the model's ν."""
    from stable_baselines3.common.callbacks import EvalCallback

    callback = EvalCallback(make_vec_env("CartPole-v1", n_envs=1), n_eval_episodes=2, eval_freq=40, log_path=str(tmp_path))
    model = CVaRActorCritic(
        "MlpPolicy", "CartPole-v1", threshold=-50.0, lagrange_init=1.0, n_steps=8, var_bounds=(-100.0, 100.0), seed=0, **TINY
    )
    model.learn(160, callback=callback)
    assert isinstance(callback.eval_env, BudgetVecEnv) and not callback.eval_env.shape_rewards
    assert callback.eval_env.nu == model.reward_scale * float(model.nu) != 0.0  # ν moved, the evaluation follows it
    assert (np.load(tmp_path / "evaluations.npz")["results"] > 0).all()  # CartPole's own rewards


def test_old_import_paths_warn() -> None:
    """sb3_robust.cvar_reinforce's CVaRActorCritic and BudgetVecEnv, and its actor_critic module, for one release."""
    import importlib
    import sys

    import sb3_robust.cvar_ac as new
    import sb3_robust.cvar_reinforce as old

    for name in ("CVaRActorCritic", "BudgetVecEnv"):
        with pytest.warns(DeprecationWarning, match=f"from sb3_robust.cvar_ac import {name}"):
            assert getattr(old, name) is getattr(new, name)
    sys.modules.pop("sb3_robust.cvar_reinforce.actor_critic", None)
    with pytest.warns(DeprecationWarning, match="sb3_robust.cvar_ac"):
        module = importlib.import_module("sb3_robust.cvar_reinforce.actor_critic")
    assert module.CVaRActorCritic is CVaRActorCritic and module.BudgetVecEnv is BudgetVecEnv
