"""
CVaRReinforce: the reduction to REINFORCE, the ν, θ and λ updates against the paper's equations, the risk measures.

The toy problems are one-step bandits whose cost distribution is known exactly, so the Lagrangian
L(ν, θ, λ) = E[J] + λ(ν + E[(D − ν)⁺]/(1 − α) − β) can be written down and differentiated by brute force.
"""

from __future__ import annotations

import copy
import itertools
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

from sb3_robust import CVaRReinforce
from sb3_robust.common.risk import (
    check_step_size_exponents,
    empirical_cvar,
    empirical_var,
    rockafellar_uryasev,
    step_size,
)
from sb3_robust.cvar_reinforce import ReinforcePolicy
from sb3_robust.cvar_reinforce.cvar_reinforce import cvar_lagrangian_terms, leave_one_out_baseline, var_lagrangian_terms

TINY = dict(policy_kwargs=dict(net_arch=[8]))


class CostBandit(gym.Env):
    """
    One step, a constant observation; action a costs ``costs[a]`` (reward −cost), plus, with ``noise``, a cost drawn
    uniformly from [0, noise) whatever the action. ``info["cost"]`` holds the cost, ``info["crash"]`` is
    ``cost >= crash_at``.
    """

    def __init__(self, costs: tuple[float, ...] = (0.0, 0.0), noise: float = 0.0, crash_at: float = np.inf) -> None:
        self.costs = np.asarray(costs, dtype=np.float64)
        self.noise = noise
        self.crash_at = crash_at
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Discrete(len(costs))

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        cost = float(self.costs[int(action)] + self.noise * self.np_random.random())
        return np.ones(1, dtype=np.float32), -cost, True, False, {"cost": cost, "crash": cost >= self.crash_at}


class CountingEnv(gym.Env):
    """Observation = the step index within the episode; episodes of length 3 + (episode number mod 3)."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 10.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.episode = -1

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        return np.full(1, self.t, dtype=np.float32), 1.0, self.t >= 3 + self.episode % 3, False, {}


def _one_update(model: CVaRReinforce) -> tuple[dict[str, th.Tensor], Any]:
    """Collect one rollout, snapshot θ_k, run train(): returns θ_k's state dict and the episodes trained on."""
    _, callback = model._setup_learn(10**6, None)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, 0)
    before = copy.deepcopy(model.policy.state_dict())
    episodes = list(model.rollout_buffer.complete)
    model.train()
    return before, episodes


def _gradients(model: CVaRReinforce) -> list[th.Tensor]:
    return [p.grad.clone() for p in model.policy.parameters()]


def _reference_policy(model: CVaRReinforce, state: dict[str, th.Tensor]) -> ReinforcePolicy:
    policy = model.policy_class(model.observation_space, model.action_space, model.lr_schedule, **model.policy_kwargs)
    policy.load_state_dict(state)
    policy.zero_grad()
    return policy


# ------------------------------------------------------------------------------------------------- exact reduction


@pytest.mark.parametrize("setting", [dict(constraint=None), dict(constraint="cvar", threshold=-10.0, lagrange_max=0.0)])
@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_zero_multiplier_is_reinforce(setting: dict[str, Any], env_id: str) -> None:
    """
    λ ≡ 0: θ's gradient is REINFORCE's −(1/N) Σ_j R_j Σ_t ∇ log π(a_t|s_t) on the same episodes; ν is not moved
    (not even by Γ_N's clip to the costs seen, which ν = 5 lies outside of).
    """
    model = CVaRReinforce(
        "MlpPolicy",
        env_id,
        n_episodes_per_update=3,
        gamma=0.97,
        var_init=5.0,
        seed=0,
        **setting,
        **TINY,
    )
    model.set_logger(configure(None, [""]))
    before, episodes = _one_update(model)
    assert len(episodes) == 3

    policy = _reference_policy(model, before)
    loss = th.zeros(())
    for episode in episodes:
        discounted_return = sum(0.97**t * r for t, r in enumerate(episode.rewards))
        obs = th.as_tensor(np.stack(episode.observations))
        actions = th.as_tensor(np.stack(episode.actions))
        log_prob = policy.get_distribution(obs).log_prob(actions).sum()  # log P_θ(ξ_j) up to the dynamics' terms
        loss = loss - discounted_return * log_prob / len(episodes)
    loss.backward()
    for got, expected in zip(_gradients(model), [p.grad for p in policy.parameters()], strict=True):
        th.testing.assert_close(got, expected, rtol=1e-4, atol=1e-5)  # float32 sums in another order
    assert float(model.lagrange_multiplier) == 0.0
    assert float(model.nu) == 5.0  # ∂_ν L = λ(·) = 0
    assert not 5.0 >= model._cost_range[0] >= -5.0 or model._cost_range[1] < 5.0  # outside the costs' range


def test_policy_has_no_value_network() -> None:
    model = CVaRReinforce("MlpPolicy", "CartPole-v1", constraint=None, **TINY)
    assert model.policy.value_net is None
    optimized = {id(p) for group in model.policy.optimizer.param_groups for p in group["params"]}
    assert optimized == {id(p) for p in model.policy.parameters()}
    assert not any("value_net" in name for name in model.policy.state_dict())
    with pytest.raises(NotImplementedError, match="value network"):
        model.policy.predict_values(th.zeros(1, 4))
    with pytest.raises(TypeError, match="net_arch"):
        CVaRReinforce("MlpPolicy", "CartPole-v1", constraint=None, policy_kwargs=dict(net_arch=dict(pi=[8], vf=[8])))


# ---------------------------------------------------------------------------------------------- the three updates


def _exact_lagrangian(logits: th.Tensor, costs: th.Tensor, nu: float, lam: float, alpha: float, beta: float) -> th.Tensor:
    """L(ν, θ, λ) of a bandit with deterministic costs, computed exactly from π = softmax(logits)."""
    probs = th.softmax(logits, dim=-1)
    return (probs * costs).sum() + lam * (nu + (probs * (costs - nu).clamp(min=0.0)).sum() / (1 - alpha) - beta)


def test_cvar_weights_give_the_exact_lagrangian_gradient() -> None:
    """Σ_a π(a) ∇ log π(a) w(a), the estimator's expectation, is the brute-force ∇_θ L (the λ/(1−α) tail term included)."""
    costs = th.tensor([10.0, 50.0, 90.0], dtype=th.float64)
    nu, lam, alpha, beta = 40.0, 2.5, 0.8, 30.0
    logits = th.tensor([0.3, -0.2, 0.5], dtype=th.float64, requires_grad=True)
    (exact,) = th.autograd.grad(_exact_lagrangian(logits, costs, nu, lam, alpha, beta), logits)

    terms = cvar_lagrangian_terms(costs, costs, nu, lam, alpha, beta)
    logits_again = logits.detach().clone().requires_grad_(True)
    log_probs = th.log_softmax(logits_again, dim=-1)
    surrogate = (log_probs.exp().detach() * log_probs * terms.weights).sum()  # Σ_a π(a) log π(a) w(a), π held fixed
    (estimate,) = th.autograd.grad(surrogate, logits_again)
    th.testing.assert_close(estimate, exact, rtol=1e-10, atol=1e-10)

    # ∂_ν L and ∇_λ L of the exact Lagrangian, on a sample holding each cost once (π uniform)
    nu_var = th.tensor(nu, dtype=th.float64, requires_grad=True)
    uniform = th.zeros(3, dtype=th.float64)
    (nu_exact,) = th.autograd.grad(_exact_lagrangian(uniform, costs, nu_var, lam, alpha, beta), nu_var)
    assert terms.nu_gradient == pytest.approx(nu_exact.item())
    assert terms.lagrange_gradient == pytest.approx(nu - beta + ((costs - nu).clamp(min=0)).mean().item() / (1 - alpha))


def test_var_weights_give_the_exact_lagrangian_gradient() -> None:
    """Chance constraint: Σ_a π(a) ∇ log π(a) (J(a) + λ 1{D(a) >= β}) is ∇_θ (E[J] + λ P(D >= β))."""
    costs = th.tensor([10.0, 50.0, 90.0], dtype=th.float64)
    lam, alpha, beta = 4.0, 0.9, 50.0
    logits = th.tensor([0.1, 0.4, -0.3], dtype=th.float64, requires_grad=True)
    probs = th.softmax(logits, dim=-1)
    exact_l = (probs * costs).sum() + lam * ((probs * (costs >= beta)).sum() - (1 - alpha))
    (exact,) = th.autograd.grad(exact_l, logits)
    terms = var_lagrangian_terms(costs, costs, lam, alpha, beta)
    logits_again = logits.detach().clone().requires_grad_(True)
    log_probs = th.log_softmax(logits_again, dim=-1)
    (estimate,) = th.autograd.grad((log_probs.exp().detach() * log_probs * terms.weights).sum(), logits_again)
    th.testing.assert_close(estimate, exact, rtol=1e-10, atol=1e-10)
    assert terms.nu_gradient == 0.0
    assert terms.lagrange_gradient == pytest.approx(2 / 3 - 0.1)


def test_train_gradient_matches_the_exact_lagrangian() -> None:
    """The full pipeline: train()'s θ-gradient on many sampled episodes is close to the brute-force ∇_θ L."""
    costs = (10.0, 50.0, 90.0)
    nu, lam, alpha, beta = 40.0, 0.5, 0.8, 30.0
    model = CVaRReinforce(
        "MlpPolicy",
        make_vec_env(CostBandit, n_envs=20, env_kwargs=dict(costs=costs)),  # one-step episodes: 20 per step
        n_episodes_per_update=6000,
        gamma=1.0,
        threshold=beta,
        confidence=alpha,
        lagrange_init=lam,
        var_init=nu,
        seed=0,
        policy_kwargs=dict(net_arch=[]),
    )
    model.set_logger(configure(None, [""]))
    before, _ = _one_update(model)
    policy = _reference_policy(model, before)
    logits = policy.get_distribution(th.ones(1, 1)).distribution.logits[0]
    _exact_lagrangian(logits, th.tensor(costs), nu, lam, alpha, beta).backward()
    got = th.cat([g.flatten() for g in _gradients(model)])
    expected = th.cat([p.grad.flatten() for p in policy.parameters()])
    # Monte-Carlo error of 6000 episodes: a few per cent of the gradient's norm
    assert th.linalg.norm(got - expected) <= 0.1 * th.linalg.norm(expected)


def test_nu_converges_to_the_quantile_with_theta_frozen() -> None:
    """θ frozen (learning_rate 0), λ fixed: ν's Robbins–Monro iteration finds the α-quantile of the cost."""
    model = CVaRReinforce(
        "MlpPolicy",
        make_vec_env(CostBandit, n_envs=10, env_kwargs=dict(noise=100.0)),
        learning_rate=0.0,
        n_episodes_per_update=50,
        gamma=1.0,
        threshold=1e6,
        confidence=0.9,
        lagrange_init=1.0,
        lagrange_lr=0.0,
        var_init=0.0,
        var_lr=5.0,
        seed=0,
        **TINY,
    )
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.learn(400 * 50)
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(value, before[key], rtol=0, atol=0)
    assert float(model.lagrange_multiplier) == 1.0
    # the cost is uniform on [0, 100): its 0.9-quantile is 90
    assert float(model.nu) == pytest.approx(90.0, abs=2.0)


def _bandit_model(threshold: float, **kwargs: Any) -> CVaRReinforce:
    arguments = dict(
        n_episodes_per_update=20,
        gamma=1.0,
        threshold=threshold,
        confidence=0.9,
        var_init=50.0,
        var_lr=0.0,
        learning_rate=0.0,
        seed=0,
        **TINY,
    )
    return CVaRReinforce("MlpPolicy", CostBandit((0.0, 0.0), noise=100.0), **{**arguments, **kwargs})


def _multipliers(model: CVaRReinforce, n_updates: int) -> list[tuple[float, float]]:
    values = []
    for _ in range(n_updates):
        model.learn(model.n_episodes_per_update, reset_num_timesteps=False)
        values.append((float(model.lagrange_multiplier), float(model.lagrange_multiplier_max)))
    return values


@pytest.mark.parametrize("constraint", ["cvar", "var"])
def test_multiplier_rises_under_violation_and_doubles_its_bound(constraint: str) -> None:
    """CVaR_0.9 of U[0, 100) is 95, P(D >= 20) = 0.8 > 0.1: a threshold of 20 is violated; λ rises and λ_max doubles."""
    model = _bandit_model(20.0, constraint=constraint, lagrange_init=0.0, lagrange_max=0.05, lagrange_lr=1.0)
    values = _multipliers(model, 6)
    lambdas = [lam for lam, _ in values]
    assert all(b > a for a, b in itertools.pairwise([0.0, *lambdas])), lambdas
    assert all(0.0 <= lam <= cap for lam, cap in values)
    assert values[-1][1] > 0.05  # λ reached λ_max, which doubled
    assert all(cap in (0.05 * 2**i for i in range(20)) for _, cap in values)


@pytest.mark.parametrize("constraint, lagrange_lr", [("cvar", 0.5), ("var", 20.0)])
def test_multiplier_falls_when_satisfied_and_stays_nonnegative(constraint: str, lagrange_lr: float) -> None:
    """A threshold of 500 is met with room to spare: λ falls to 0 and stays there, never below."""
    model = _bandit_model(500.0, constraint=constraint, lagrange_init=3.0, lagrange_max=10.0, lagrange_lr=lagrange_lr)
    lambdas = [lam for lam, _ in _multipliers(model, 8)]
    assert lambdas[0] < 3.0
    assert all(b <= a for a, b in itertools.pairwise(lambdas)), lambdas
    assert lambdas[-1] == 0.0 and min(lambdas) >= 0.0


def test_step_sizes_follow_the_exponents() -> None:
    """θ's step is learning_rate/(k + 1)^p_2, logged as train/learning_rate; ν and λ moves scale with ζ_3 and ζ_1."""
    model = _bandit_model(20.0, constraint="cvar", learning_rate=0.1, step_size_exponents=(0.9, 0.7, 0.6))
    model.set_logger(configure(None, [""]))
    for k in range(3):
        _one_update(model)
        assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(step_size(0.1, 0.7, k))
    assert step_size(2.0, 0.5, 3) == pytest.approx(1.0)


# ------------------------------------------------------------------------------------------------ costs and crashes


def test_cost_from_an_info_key_and_crash_rate() -> None:
    """D from info['cost'] (here = J); info['crash'] becomes rollout/crash_rate; a missing key is a clear error."""
    model = CVaRReinforce(
        "MlpPolicy",
        CostBandit((1.0, 9.0), crash_at=5.0),
        n_episodes_per_update=40,
        gamma=1.0,
        threshold=5.0,
        cost_info_key="cost",
        seed=0,
        **TINY,
    )
    logged: dict[str, float] = {}
    model.set_logger(configure(None, [""]))
    model.logger.record = lambda key, value, exclude=None: logged.__setitem__(key, value)  # type: ignore[method-assign]
    _, episodes = _one_update(model)
    crashes = np.mean([episode.rewards[0] <= -5.0 for episode in episodes])
    assert logged["rollout/crash_rate"] == pytest.approx(crashes)
    assert 0.0 < crashes < 1.0
    assert logged["train/cost_mean"] == pytest.approx(-np.mean([e.rewards[0] for e in episodes]))

    broken = CVaRReinforce("MlpPolicy", CostBandit(), n_episodes_per_update=2, threshold=1.0, cost_info_key="risk", **TINY)
    with pytest.raises(ValueError, match=r"cost_info_key='risk'.*'cost', 'crash'"):
        broken.learn(10)


def test_reward_scale_is_a_change_of_units() -> None:
    """reward_scale c: the same updates as training on rewards c·r with β and ν_0 scaled (SGD, so lr scales too)."""
    sgd = dict(policy_kwargs=dict(net_arch=[8], optimizer_class=th.optim.SGD))
    common = dict(n_episodes_per_update=10, gamma=1.0, confidence=0.9, lagrange_init=1.0, seed=4, **sgd)
    # each model built and trained before the next: the seed is applied at construction, the RNGs are global
    scaled = CVaRReinforce(
        "MlpPolicy", CostBandit((10.0, 80.0), noise=20.0), threshold=50.0, var_init=40.0, reward_scale=0.01, **common
    )
    scaled.learn(100)
    by_hand = CVaRReinforce(
        "MlpPolicy",
        gym.wrappers.TransformReward(CostBandit((10.0, 80.0), noise=20.0), lambda r: 0.01 * r),
        threshold=0.5,
        var_init=0.4,
        **common,
    )
    by_hand.learn(100)
    assert by_hand._n_updates == scaled._n_updates == 10
    th.testing.assert_close(scaled.lagrange_multiplier, by_hand.lagrange_multiplier)
    assert float(scaled.nu) * 0.01 == pytest.approx(float(by_hand.nu))
    for a, b in zip(scaled.policy.parameters(), by_hand.policy.parameters(), strict=True):
        th.testing.assert_close(a, b)


# -------------------------------------------------------------------------------------------------- episodes


def test_each_episode_is_played_from_its_start() -> None:
    """Several envs: the episodes still open when the N-th ends are dropped, the next rollout starts afresh."""
    env = make_vec_env(CountingEnv, n_envs=3, seed=0)
    model = CVaRReinforce("MlpPolicy", env, constraint=None, n_episodes_per_update=4, seed=0, **TINY)
    model.set_logger(configure(None, [""]))
    for _ in range(3):
        _, episodes = _one_update(model)
        assert len(episodes) == 4
        for episode in episodes:
            steps = np.stack(episode.observations)[:, 0]
            np.testing.assert_array_equal(steps, np.arange(episode.length))
            assert episode.length in (3, 4, 5)


def test_baseline_is_leave_one_out() -> None:
    weights = th.tensor([1.0, 2.0, 6.0])
    np.testing.assert_allclose(leave_one_out_baseline(weights).numpy(), [1 - 4, 2 - 3.5, 6 - 1.5])


# -------------------------------------------------------------------------------------------------- risk measures


@pytest.mark.parametrize("alpha", [0.5, 0.9, 0.95, 0.99])
def test_empirical_var_and_cvar(alpha: float) -> None:
    costs = np.random.default_rng(0).normal(size=1001)
    assert empirical_var(costs, alpha) == np.quantile(costs, alpha, method="inverted_cdf")
    # CVaR = min over ν of the Rockafellar–Uryasev function (piecewise linear: the minimum is at a sample point)
    brute = min(rockafellar_uryasev(costs, nu, alpha) for nu in costs)
    assert empirical_cvar(costs, alpha) == pytest.approx(brute)
    assert empirical_cvar(costs, alpha) >= empirical_var(costs, alpha)


def test_cvar_of_a_known_distribution() -> None:
    costs = np.arange(100.0)  # 0..99: VaR_0.95 = 94 (95th smallest), CVaR_0.95 = mean of 95..99 = 97
    assert empirical_var(costs, 0.95) == 94.0
    assert empirical_cvar(costs, 0.95) == pytest.approx(97.0)


@pytest.mark.parametrize(
    "exponents, match",
    [((0.55, 0.6, 0.51), "decrease"), ((0.65, 0.55, 0.5), r"\(0.5, 1\]"), ((0.9, 0.7), "3 exponents"), ("0.6", "numbers")],
)
def test_step_size_exponents_are_validated(exponents: Any, match: str) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        check_step_size_exponents("step_size_exponents", exponents)
    with pytest.raises((ValueError, TypeError), match="step_size_exponents"):
        CVaRReinforce("MlpPolicy", "CartPole-v1", threshold=1.0, step_size_exponents=exponents)


def test_cost_info_key_must_hold_numbers() -> None:
    class Worded(CostBandit):
        def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
            obs, reward, terminated, truncated, info = super().step(action)
            return obs, reward, terminated, truncated, {**info, "cost": "high"}

    model = CVaRReinforce("MlpPolicy", Worded(), n_episodes_per_update=2, threshold=1.0, cost_info_key="cost", **TINY)
    with pytest.raises(ValueError, match=r"cost_info_key='cost' must hold a number.*'high'"):
        model.learn(10)


def test_risk_neutral_model_loaded_with_a_constraint(tmp_path) -> None:
    """REINFORCE saved, loaded with a CVaR constraint: λ starts at 0 under λ_max = lagrange_max and can rise."""
    neutral = CVaRReinforce(
        "MlpPolicy", CostBandit((0.0, 0.0), noise=100.0), constraint=None, n_episodes_per_update=20, **TINY
    )
    neutral.learn(40)
    neutral.save(tmp_path / "neutral.zip")
    constrained = CVaRReinforce.load(
        tmp_path / "neutral.zip", env=CostBandit((0.0, 0.0), noise=100.0), constraint="cvar", threshold=20.0, lagrange_lr=1.0
    )
    assert float(constrained.lagrange_multiplier) == 0.0 and float(constrained.lagrange_multiplier_max) == 100.0
    constrained.learn(40, reset_num_timesteps=False)
    assert float(constrained.lagrange_multiplier) > 0.0
    with pytest.raises(ValueError, match="threshold"):
        CVaRReinforce.load(tmp_path / "neutral.zip", constraint="var")


class RouteChoice(gym.Env):
    """Random Barrier's route decision in one step: 0 straight (470, or -65 with probability 0.03), 1 detour (415)."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        crash = int(action) == 0 and bool(self.np_random.random() < 0.03)
        reward = -65.0 if crash else (470.0 if int(action) == 0 else 415.0)
        return np.ones(1, dtype=np.float32), reward, True, False, {"crash": crash}


@pytest.mark.parametrize(
    "setting, route",
    [
        (dict(constraint=None), 0),  # the straight route: the higher mean (453.95 against 415)
        (dict(constraint="cvar", confidence=0.95, threshold=-300.0), 1),  # CVaR_0.95 of the straight route: -149
        # P(crash) 3 % > 1 %; λ's step is a probability (P̂(D >= β) − (1 − α), at most 1), so a larger step size for it
        (dict(constraint="var", confidence=0.99, threshold=-300.0, lagrange_lr=30.0), 1),
    ],
    ids=["reinforce", "cvar", "var"],
)
def test_constraint_changes_the_route(setting: dict[str, Any], route: int) -> None:
    """A learning check (seeded, 300 updates): the constrained policies take the detour, REINFORCE the risky route."""
    model = CVaRReinforce(
        "MlpPolicy",
        make_vec_env(RouteChoice, n_envs=50, seed=0),
        learning_rate=3e-3,
        n_episodes_per_update=100,
        gamma=1.0,
        reward_scale=0.01,
        step_size_offset=50,
        baseline=True,
        ent_coef=0.01,
        lagrange_max=10.0,
        var_lr=0.002,
        seed=0,
        **{"lagrange_lr": 0.1, **setting},
        **TINY,
    )
    model.learn(30_000)
    action, _ = model.predict(np.ones((1, 1), dtype=np.float32), deterministic=True)
    assert int(action[0]) == route


@pytest.mark.parametrize("continuous", [False, True])
def test_dict_observations(continuous: bool) -> None:
    """MultiInputPolicy: the episode buffer stacks Dict observations key by key."""
    from stable_baselines3.common.envs import BitFlippingEnv

    env = BitFlippingEnv(n_bits=4, max_steps=4, continuous=continuous)
    model = CVaRReinforce("MultiInputPolicy", env, threshold=1.0, n_episodes_per_update=3, seed=0, **TINY)
    model.learn(60)
    assert model._n_updates >= 4
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(action)


# -------------------------------------------------------------------------------------- fixes of the review


class CrashOrWalk(gym.Env):
    """Whatever the action: a crash at the first step with probability 0.5 (``info["crash"]``), else 3 steps."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)
    crash_probability = 0.5

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t, self.crashing = 0, bool(self.np_random.random() < self.crash_probability)
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        done = self.crashing or self.t >= 3
        return np.zeros(1, dtype=np.float32), -1.0, done, False, {"crash": self.crashing}


@pytest.mark.parametrize("n_envs", [1, 8, 64])
def test_episodes_are_an_unbiased_sample(n_envs: int) -> None:
    """The short (crash) episodes are not over-sampled: the batch's crash fraction is the env's within 4σ."""
    model = CVaRReinforce(
        "MlpPolicy", make_vec_env(CrashOrWalk, n_envs=n_envs, seed=0), constraint=None, n_episodes_per_update=100,
        seed=0, **TINY,
    )  # fmt: skip
    _, callback = model._setup_learn(10**9, None)
    crashed = []
    for _ in range(6):  # 600 episodes with a fixed (random) policy
        assert model.collect_rollouts(model.env, callback, model.rollout_buffer, 0)
        crashed += model.rollout_buffer.crashed
    p, n = CrashOrWalk.crash_probability, len(crashed)
    assert n == 600
    assert abs(np.mean(crashed) - p) <= 4 * np.sqrt(p * (1 - p) / n)


class StraightRoute(gym.Env):
    """One step with the costs of Random Barrier's straight route: −470 + U[0, 20), or a crash (+65) with prob. 3 %."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        crash = bool(self.np_random.random() < 0.03)
        reward = -65.0 if crash else 470.0 - 20.0 * float(self.np_random.random())
        return np.ones(1, dtype=np.float32), reward, True, False, {"crash": crash}


def test_random_barrier_block_nu_reaches_the_quantile() -> None:
    """
    The shipped Random Barrier block, θ fixed: ν starts where an untrained policy's first batch puts it (+60) and
    within 100 updates (the block makes ~280 in the world) reaches the VaR_0.95 of the trained policy's episode
    costs (≈ −451; with the block shipped before, ν was still near 0 there).
    """
    import yaml

    from sb3_robust.zoo import config_path

    with open(config_path("cvar_reinforce")) as file:
        block = dict(yaml.safe_load(file)["sb3_robust/RandomBarrier-v0"])
    for key in ("n_timesteps", "policy", "learning_rate"):
        block.pop(key)
    model = CVaRReinforce(
        "MlpPolicy", make_vec_env(StraightRoute, n_envs=100, seed=0), learning_rate=0.0, var_init=60.0, seed=0,
        **block, **TINY,
    )  # fmt: skip
    model.set_logger(configure(None, [""]))
    _, callback = model._setup_learn(10**9, None)
    nus, costs = [], []
    for _ in range(100):
        assert model.collect_rollouts(model.env, callback, model.rollout_buffer, 0)
        costs.append(-np.array([episode.ret for episode in model.rollout_buffer.complete]))
        model.train()
        nus.append(float(model.nu))
    quantile = empirical_var(np.concatenate(costs), 0.95)
    assert quantile == pytest.approx(-451.0, abs=3.0)
    assert abs(np.mean(nus[-25:]) - quantile) < 60.0  # shipped before: ν ≈ −6 (var_lr 0.002, a step ∝ λ)


def test_load_overrides_take_effect(tmp_path) -> None:
    """load(p, lagrange_max=..., lagrange_init=..., var_init=...) sets the saved λ_max, λ and ν, which then train."""
    model = CVaRReinforce(
        "MlpPolicy", CostBandit((0.0, 0.0), noise=100.0), threshold=20.0, lagrange_init=2.0, lagrange_lr=1.0,
        n_episodes_per_update=20, **TINY,
    )  # fmt: skip
    model.learn(40)
    model.save(tmp_path / "model.zip")
    loaded = CVaRReinforce.load(tmp_path / "model.zip", lagrange_max=0.5)
    assert float(loaded.lagrange_multiplier_max) == 0.5 and float(loaded.lagrange_multiplier) == 0.5  # λ clipped
    loaded = CVaRReinforce.load(tmp_path / "model.zip", var_init=42.0, lagrange_init=0.25)
    assert float(loaded.nu) == 42.0 and float(loaded.lagrange_multiplier) == 0.25
    loaded.set_env(CostBandit((0.0, 0.0), noise=100.0))
    loaded.learn(20, reset_num_timesteps=False)
    assert float(loaded.nu) != 42.0  # ν_0 = 42 was used, not replaced by the next batch's VaR
    with pytest.raises(ValueError, match="lagrange_init"):
        CVaRReinforce.load(tmp_path / "model.zip", lagrange_max=1.0, lagrange_init=3.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(reward_scale=1e6),
        dict(reward_scale=1e-6),
        dict(lagrange_max=1e6, lagrange_init=1e6, lagrange_lr=1e6),
        dict(var_lr=1e6, lagrange_init=1.0),
        dict(var_lr=1e6, lagrange_init=1.0, var_step="quantile"),
        dict(ent_coef=1e6),
        dict(var_init=1e12, var_bounds=(-1e12, 1e12), threshold=1e12, reward_scale=1e6),
    ],
    ids=lambda kwargs: ",".join(kwargs),
)
def test_bounds_are_float32_safe(kwargs: dict[str, Any]) -> None:
    """At each bound, a few updates keep every weight, ν and λ finite."""
    model = CVaRReinforce(
        "MlpPolicy", "CartPole-v1", **{"threshold": 0.0, "n_episodes_per_update": 2, "seed": 0, **TINY, **kwargs}
    )
    model.learn(200)
    assert model._n_updates >= 2
    assert all(th.isfinite(parameter).all() for parameter in model.policy.parameters())
    assert np.isfinite([float(model.nu), float(model.lagrange_multiplier), float(model.lagrange_multiplier_max)]).all()


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(reward_scale=1e300), ValueError, "reward_scale"),
        (dict(reward_scale=1e-300), ValueError, "reward_scale"),
        (dict(lagrange_max=1e308), ValueError, "lagrange_max"),
        (dict(lagrange_lr=1e300), ValueError, "lagrange_lr"),
        (dict(var_lr=1e300), ValueError, "var_lr"),
        (dict(ent_coef=1e300), ValueError, "ent_coef"),
        (dict(threshold=1e300), ValueError, "threshold"),
        (dict(var_init=-1e300), ValueError, "var_init"),
        (dict(var_step="fast"), ValueError, "var_step"),
        (dict(policy_kwargs=dict(net_arch=[0])), ValueError, "net_arch"),
    ],
)
def test_bad_arguments(kwargs: dict[str, Any], error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        CVaRReinforce("MlpPolicy", "CartPole-v1", **{"threshold": 1.0, **kwargs})


class NeverEnds(gym.Env):
    """Episodes that never end (no termination, no time limit); more than 10 000 steps is an error, not a hang."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.steps = getattr(self, "steps", 0)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.steps += 1
        if self.steps > 10_000:
            raise RuntimeError("learn() did not stop at total_timesteps")
        return np.ones(1, dtype=np.float32), 1.0, False, False, {}


def test_learn_respects_total_timesteps_when_episodes_never_end() -> None:
    model = CVaRReinforce("MlpPolicy", NeverEnds(), constraint=None, n_episodes_per_update=2, seed=0, **TINY)
    with pytest.warns(UserWarning, match=r"made no update: only 0 of n_episodes_per_update=2 episodes ended"):
        model.learn(100)
    assert model.num_timesteps == 100 and model._n_updates == 0


class NaNReward(gym.Env):
    """Reward NaN at the third step."""

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t = 0
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        return np.ones(1, dtype=np.float32), float("nan") if self.t == 3 else 1.0, False, self.t >= 10, {}


def test_nan_reward_stops_with_the_default_guard() -> None:
    """The divergence guard is on by default: a NaN reward is a DivergenceError naming the reward, at once."""
    from sb3_robust.common.callbacks import DivergenceError

    model = CVaRReinforce("MlpPolicy", NaNReward(), threshold=0.0, n_episodes_per_update=2, seed=0, **TINY)
    with pytest.raises(DivergenceError, match="reward"):
        model.learn(100)
    assert model.num_timesteps == 3


def test_action_bias_init_sets_the_first_policy(tmp_path: Any) -> None:
    """A goal bias: the action head's bias is set after the orthogonal init, kept by save/load, checked."""
    env = gym.make("CartPole-v1")
    model = CVaRReinforce("MlpPolicy", env, constraint=None, policy_kwargs=dict(net_arch=[], action_bias_init=[3.0, 0.0]))
    head = model.policy.action_net
    assert head.bias.tolist() == [3.0, 0.0] and float(head.weight.detach().abs().max()) < 0.1  # ortho init, gain 0.01
    probs = model.policy.get_distribution(th.zeros(1, 4)).distribution.probs[0]
    assert float(probs[0]) == pytest.approx(np.exp(3.0) / (np.exp(3.0) + 1.0), rel=1e-5)
    model.save(tmp_path / "biased")
    loaded = CVaRReinforce.load(tmp_path / "biased")
    assert loaded.policy.action_bias_init == [3.0, 0.0] and loaded.policy.action_net.bias.tolist() == [3.0, 0.0]
    with pytest.raises(ValueError, match=r"action_bias_init must have 2 entries"):
        CVaRReinforce("MlpPolicy", env, policy_kwargs=dict(action_bias_init=[1.0, 0.0, 0.0]), constraint=None)
    with pytest.raises(TypeError, match="action_bias_init"):
        CVaRReinforce("MlpPolicy", env, policy_kwargs=dict(action_bias_init="up"), constraint=None)


def test_stop_training_on_updates_ends_the_run_after_its_updates() -> None:
    """A protocol counted in updates: the step budget is a cap, the run ends after exactly max_updates updates."""
    from sb3_robust.common.callbacks import StopTrainingOnUpdates

    model = CVaRReinforce("MlpPolicy", "CartPole-v1", constraint=None, n_episodes_per_update=2, seed=0)
    model.learn(1_000_000, callback=StopTrainingOnUpdates(3))
    assert model._n_updates == 3 and model.num_timesteps < 10_000
    with pytest.raises(ValueError, match="max_updates"):
        StopTrainingOnUpdates(0)
