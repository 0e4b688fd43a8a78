"""
Tests of the exact optimum of the action-robust games (PR-MDP, NR-MDP) on the double integrator
(:mod:`sb3_robust.envs.action_robust_game`) and of the env's own saddle-point adversary.

The solves are cached: the tests share a few coarse grids (fast) and the default grid only where the env's adversary
needs it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sb3_robust.envs import register_envs
from sb3_robust.envs.action_robust_game import (
    ActionRobustGame,
    StateGrid,
    default_grid,
    policy_game_cost,
    solve_action_robust_game,
)
from sb3_robust.envs.double_integrator import (
    ActionRobustGamePredictor,
    DoubleIntegratorEnv,
    LQRPredictor,
    game_predictor,
)

register_envs()
LIMIT = 6.0  # the benchmark's action_limit
COARSE = (61, 61)  # grid points of the tests' own solves
STATES = np.array([[1.0, 1.0], [0.5, -0.3], [-1.0, 0.2], [0.2, 0.9], [-0.7, -0.6]])


def make_env(**kwargs) -> DoubleIntegratorEnv:
    return DoubleIntegratorEnv(action_limit=LIMIT, **kwargs)


def solve(alpha: float, mixture: str = "probabilistic", sizes: tuple[int, int] = COARSE) -> ActionRobustGame:
    env = make_env()
    return solve_action_robust_game(env, alpha, mixture, default_grid(env, sizes))


def lqr_actor(env: DoubleIntegratorEnv):
    gains = env.lqr_gain()  # (H, 1, 2)
    return lambda x, t: -x @ gains[t].T


@pytest.mark.parametrize("mixture", ["probabilistic", "noisy"])
def test_alpha_zero_is_the_lqr(mixture) -> None:
    """With alpha = 0 both games are the LQR problem: V_0 = x^T P_0 x, u* = -K_t x."""
    env = make_env()
    game = solve(0.0, mixture)
    _, P0 = env._riccati(None, None)
    np.testing.assert_allclose(game.P[0], P0, rtol=1e-12)
    exact = np.einsum("nk,kl,nl->n", STATES, P0, STATES)
    np.testing.assert_allclose(game.value(STATES), exact, rtol=1e-4)  # the corner (1, 1) is near the torque limit
    assert game.expected_value() == pytest.approx(-env.optimal_expected_return(), rel=1e-6)
    gains = env.lqr_gain()
    for t in (0, 100, 199):
        # the actions are interpolated from the grid's table: at the corner (1, 1), -5.68, the table's next node is
        # saturated at -6
        np.testing.assert_allclose(game.actor_action(STATES[1:], t), -STATES[1:] @ gains[t, 0], atol=1e-3)
        assert game.actor_action(STATES[0], t) == pytest.approx(-STATES[0] @ gains[t, 0], abs=0.05)


def test_probabilistic_value_grows_with_alpha() -> None:
    env = make_env()
    values = [solve(alpha).expected_value() for alpha in (0.0, 0.05, 0.1)]
    assert values[0] == pytest.approx(-env.optimal_expected_return(), rel=1e-6)
    assert values[0] < values[1] < values[2]
    # each value is at least the adversary's own action cost alpha R L^2 summed over the discounted horizon
    discounted_steps = (1 - env.gamma**env.horizon) / (1 - env.gamma)
    assert values[2] > 0.1 * env.R[0, 0] * LIMIT**2 * discounted_steps


def test_noisy_value_grows_with_alpha_and_stays_below_the_probabilistic_one() -> None:
    lqr, noisy = solve(0.0, "noisy").expected_value(), solve(0.1, "noisy").expected_value()
    assert lqr < noisy < solve(0.1).expected_value()


def test_game_costs_of_actors_bracket_the_value() -> None:
    """The LQR actor's worst case >= the game's value >= the LQR value; the game's own actor attains the value."""
    env = make_env()
    game = solve(0.1)
    lqr_cost = policy_game_cost(game, lqr_actor(env), time_varying=True)
    own_cost = policy_game_cost(game, game.actor_action, time_varying=True)
    value = game.expected_value()
    assert own_cost.expected_value() == pytest.approx(value, rel=1e-4)
    np.testing.assert_allclose(own_cost.value(STATES), game.value(STATES), rtol=1e-4)
    assert lqr_cost.expected_value() > value * 1.001 > -env.optimal_expected_return()
    # pointwise on the grid (the recursion is monotone), up to the actor's minimisation tolerance
    assert np.all(lqr_cost.values()[0] >= game.values()[0] - 1e-6 * np.abs(game.values()[0]))


def test_noisy_game_cost_of_the_own_actor_is_the_value() -> None:
    game = solve(0.1, "noisy")
    own_cost = policy_game_cost(game, game.actor_action, time_varying=True)
    assert own_cost.expected_value() == pytest.approx(game.expected_value(), rel=1e-4)
    # a stationary actor from the env: the stationary LQR gain
    gain = make_env().stationary_lqr_gain()
    assert policy_game_cost(game, lambda x: -x @ gain.T).expected_value() > game.expected_value()


def test_policy_game_cost_from_an_env_matches_the_one_from_a_game() -> None:
    env = make_env()
    game = solve(0.05)
    actor = lqr_actor(env)
    from_game = policy_game_cost(game, actor, time_varying=True)
    from_env = policy_game_cost(
        env, actor, alpha=0.05, mixture="probabilistic", grid=default_grid(env, COARSE), time_varying=True
    )
    np.testing.assert_array_equal(from_game.W, from_env.W)


def test_the_game_is_symmetric_and_cached() -> None:
    game = solve(0.1)
    assert solve(0.1) is game
    np.testing.assert_allclose(game.value(-STATES), game.value(STATES), rtol=1e-12)
    np.testing.assert_allclose(game.actor_action(-STATES, 3), -game.actor_action(STATES, 3), atol=1e-12)
    assert not game.W.flags.writeable


def test_trajectories_stay_in_the_default_grid() -> None:
    """Under the saddle strategies (PR, alpha = 0.1) the state stays well inside the default box."""
    env = make_env()
    game = solve(0.1)
    (_, q_high), (_, dq_high) = default_grid(env).bounds
    rng = np.random.default_rng(0)
    x = rng.uniform(env.init_low, env.init_high, size=(1000, 2))
    largest = np.abs(x).max(axis=0)
    for t in range(env.horizon):
        u = game.actor_action(x, t)
        ubar = game.adversary_action(x, t)
        a = np.where(rng.random(len(x)) < game.alpha, ubar, u)
        x = x @ env.A.T + a[:, None] * env.B[:, 0]
        largest = np.maximum(largest, np.abs(x).max(axis=0))
    assert largest[0] < 0.75 * q_high and largest[1] < 0.75 * dq_high


def discounted_costs(env: gym.Env, predictor, n_episodes: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The discounted costs of ``n_episodes`` episodes and their initial states."""
    costs, starts = np.zeros(n_episodes), np.zeros((n_episodes, 2))
    gamma = env.unwrapped.gamma
    obs, _ = env.reset(seed=seed)
    for episode in range(n_episodes):
        if episode:
            obs, _ = env.reset()
        starts[episode] = env.unwrapped.state
        state, start, discount, done = None, np.array([True]), 1.0, False
        while not done:
            action, state = predictor.predict(obs, state=state, episode_start=start)
            obs, reward, terminated, truncated, _ = env.step(action)
            costs[episode] -= discount * reward
            discount *= gamma
            start, done = np.array([False]), terminated or truncated
    return costs, starts


def test_monte_carlo_against_the_env_adversary() -> None:
    """The game's actor against the env's saddle adversary costs the game's value; the LQR actor costs more."""
    env = gym.make("DoubleIntegrator-v0", action_limit=LIMIT, adversary="probabilistic", adversary_alpha=0.1)
    predictor = game_predictor("DoubleIntegrator-v0", {"action_limit": LIMIT}, alpha=0.1)
    game = predictor.game
    assert env.unwrapped.adversary_game() is game  # one cached solve
    costs, starts = discounted_costs(env, predictor, 200, seed=0)
    per_start = game.value(starts)
    # the coin's noise only: the costs against the values of the episodes' own initial states
    error = (costs - per_start).mean()
    assert abs(error) < 4 * (costs - per_start).std() / np.sqrt(len(costs))
    assert costs.mean() == pytest.approx(game.expected_value(), rel=0.05)
    lqr_costs, lqr_starts = discounted_costs(env, LQRPredictor(env.unwrapped), 200, seed=0)
    np.testing.assert_array_equal(lqr_starts, starts)  # the same episodes, the same coins
    assert lqr_costs.mean() > costs.mean()


def test_noisy_env_adversary_is_deterministic_and_costs_the_value() -> None:
    env = make_env(adversary="noisy", adversary_alpha=0.1, horizon=40)  # a short game: a fast solve
    game = env.adversary_game()
    predictor = ActionRobustGamePredictor(env, alpha=0.1, mixture="noisy")
    assert predictor.game is game
    for x0 in STATES[:2]:
        obs, _ = env.reset(options={"state": x0})
        cost, state = 0.0, None
        for t in range(env.horizon):
            action, state = predictor.predict(obs, state=state, episode_start=np.array([t == 0]))
            obs, reward, _, _, info = env.step(action)
            cost -= env.gamma**t * reward
            assert abs(info["adversary_action"][0]) == LIMIT
            np.testing.assert_allclose(info["applied_action"], 0.9 * action + 0.1 * info["adversary_action"], atol=1e-6)
        assert cost == pytest.approx(game.value(x0), rel=2e-3)


def _rollout(env: DoubleIntegratorEnv, actions: np.ndarray, seed: int) -> tuple[np.ndarray, list]:
    states, rewards = [env.reset(seed=seed)[0]], []
    for episode in range(2):
        if episode:
            states.append(env.reset()[0])
        for action in actions:
            obs, reward, _, _, info = env.step(action)
            states.append(obs)
            rewards.append((reward, info))
    return np.array(states), rewards


def test_no_adversary_keeps_the_env_unchanged() -> None:
    """adversary=None (and adversary_alpha=0) replays the dynamics x' = A x + B clip(u) from the seeded start."""
    actions = np.random.default_rng(1).uniform(-8, 8, size=(30, 1)).astype(np.float32)
    env = make_env()
    states, rewards = _rollout(env, actions, seed=3)
    rng = np.random.default_rng(3)  # gymnasium's np_random(seed)
    expected = []
    for _ in range(2):
        x = rng.uniform(env.init_low, env.init_high)
        expected.append(x)
        for action in actions:
            u = np.clip(action.astype(np.float64), -LIMIT, LIMIT)
            x = env.A @ x + env.B @ u
            expected.append(x)
    np.testing.assert_array_equal(states, np.array(expected).astype(np.float32))
    assert all(info == {} for _, info in rewards)
    same_states, same_rewards = _rollout(make_env(adversary="probabilistic", adversary_alpha=0.0), actions, seed=3)
    np.testing.assert_array_equal(same_states, states)
    assert [reward for reward, _ in same_rewards] == [reward for reward, _ in rewards]


def test_the_probabilistic_env_adversary_replaces_the_action_at_rate_alpha() -> None:
    env = make_env(adversary="probabilistic", adversary_alpha=0.1)
    env.reset(seed=0)
    acted = 0
    for _ in range(env.horizon):
        _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
        acted += info["adversary_acted"]
        expected = info["adversary_action"] if info["adversary_acted"] else np.zeros(1)
        np.testing.assert_array_equal(info["applied_action"], expected)
    assert 5 <= acted <= 40  # Binomial(200, 0.1): mean 20
    assert env.elapsed_steps == env.horizon


def _game() -> ActionRobustGame:
    return solve(0.1)


@pytest.mark.parametrize(
    ("call", "error", "name"),
    [
        (lambda: solve_action_robust_game(make_env(), 1.5), ValueError, "alpha"),
        (lambda: solve_action_robust_game(make_env(), -0.1), ValueError, "alpha"),
        (lambda: solve_action_robust_game(make_env(), "0.1"), TypeError, "alpha"),
        (lambda: solve_action_robust_game(make_env(), 0.1, "adversarial"), ValueError, "mixture"),
        (lambda: solve_action_robust_game(make_env(), 0.1, grid=(61, 61)), TypeError, "grid"),
        (lambda: solve_action_robust_game(make_env(), 0.1, horizon=0), ValueError, "horizon"),
        (lambda: solve_action_robust_game(make_env(), 0.1, gamma=1.5), ValueError, "gamma"),
        (lambda: solve_action_robust_game(DoubleIntegratorEnv(n_dof=2), 0.1), ValueError, "n_dof"),
        (lambda: solve_action_robust_game(gym.make("CartPole-v1"), 0.1), TypeError, "env"),
        (
            lambda: solve_action_robust_game(make_env(), 0.1, grid=StateGrid(((-0.5, 0.5), (-4, 4)), (21, 21), (1, 1))),
            ValueError,
            "grid",
        ),
        (lambda: StateGrid(((-3, 3), (-4, 4)), (5, 61), (1, 1)), ValueError, "sizes"),
        (lambda: StateGrid(((-3, 3), (-4, 4)), (61, 61, 61), (1, 1)), ValueError, "sizes"),
        (lambda: StateGrid(((-3, 3), (-4, 4)), (61, 61), (0.0, 1)), ValueError, "scales"),
        (lambda: StateGrid(((3, -3), (-4, 4)), (61, 61), (1, 1)), ValueError, "bounds[0]"),
        (lambda: StateGrid(((-3, 3), (4, 4)), (61, 61), (1, 1)), ValueError, "bounds[1]"),
        (lambda: StateGrid("box", (61, 61), (1, 1)), TypeError, "bounds"),
        (lambda: policy_game_cost(_game(), lambda x: x[:, 0], alpha=0.2), ValueError, "alpha"),
        (lambda: policy_game_cost(make_env(), lambda x: x[:, 0]), ValueError, "alpha"),
        (lambda: policy_game_cost(make_env(), lambda x: x[:, 0], alpha=2.0, mixture="noisy"), ValueError, "alpha"),
        (lambda: policy_game_cost(_game(), "lqr"), TypeError, "actor"),
        (lambda: policy_game_cost(_game(), lambda x: x), ValueError, "actor"),
        (lambda: policy_game_cost(_game(), lambda x: x[:, 0] * np.nan), ValueError, "actor"),
        (lambda: policy_game_cost(_game(), lambda x: x[:, 0], adversary_candidates=1), ValueError, "adversary_candidates"),
        (lambda: policy_game_cost(_game(), lambda x: x[:, 0], time_varying=1), TypeError, "time_varying"),
        (lambda: _game().value(np.zeros(3)), ValueError, "x"),
        (lambda: _game().value(np.zeros(2), t=201), ValueError, "t"),
        (lambda: _game().actor_action(np.zeros(2), t=200), ValueError, "t"),
        (lambda: _game().adversary_action(np.zeros(2), t=1.5), TypeError, "t"),
        (lambda: make_env(adversary="adversarial"), ValueError, "adversary"),
        (lambda: make_env(adversary=1), ValueError, "adversary"),
        (lambda: make_env(adversary="noisy", adversary_alpha=1.5), ValueError, "adversary_alpha"),
        (lambda: make_env(adversary_alpha="0.1"), TypeError, "adversary_alpha"),
        (lambda: DoubleIntegratorEnv(n_dof=2, adversary="noisy"), ValueError, "adversary"),
        (lambda: make_env().adversary_game(), ValueError, "adversary"),
        (lambda: game_predictor("CartPole-v1"), TypeError, "DoubleIntegratorEnv"),
        (lambda: game_predictor("DoubleIntegrator-v0", alpha=-1.0), ValueError, "alpha"),
        (lambda: ActionRobustGamePredictor(make_env(), mixture="both"), ValueError, "mixture"),
    ],
)
def test_bad_inputs(call, error, name) -> None:
    with pytest.raises(error, match=name.replace("[", r"\[").replace("]", r"\]")):
        call()


@pytest.mark.parametrize("mixture", ["probabilistic", "noisy"])
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized")  # our actions are torques in [-u_max, u_max]
@pytest.mark.filterwarnings("ignore:.*Box observation space m..imum value is")  # unbounded: x is not clipped
def test_check_env_with_an_adversary(mixture) -> None:
    kwargs = {"adversary": mixture, "adversary_alpha": 0.1, "horizon": 40, "render_mode": "rgb_array"}
    check_env(gym.make("DoubleIntegrator-v0", action_limit=LIMIT, **kwargs).unwrapped)


def test_adversary_with_alpha_zero_is_allowed_and_solves_nothing() -> None:
    env = make_env(adversary="noisy", adversary_alpha=0.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert set(info) == {"applied_action"} and env._adversary_game is None
