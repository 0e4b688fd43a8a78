"""Tests of the double-integrator robot MDP and its LQR oracle."""

import itertools
import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from sb3_robust.envs import register_envs
from sb3_robust.envs.double_integrator import DoubleIntegratorEnv


def discounted_return(env: DoubleIntegratorEnv, x0: np.ndarray, policy, horizon: int, gamma: float) -> tuple[float, float]:
    """Roll ``policy(x, t)`` on the env from ``x0``; return the discounted return and the largest |u|."""
    env.reset(options={"state": x0})
    total, max_u = 0.0, 0.0
    for t in range(horizon):
        u = policy(env.state, t)
        max_u = max(max_u, float(np.max(np.abs(u))))
        _, reward, terminated, truncated, _ = env.step(u)
        assert not terminated and not truncated
        total += gamma**t * reward
    return total, max_u


@pytest.mark.parametrize("n_dof", [1, 3])
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized")  # our actions are torques in [-u_max, u_max]
@pytest.mark.filterwarnings("ignore:.*Box observation space m..imum value is")  # unbounded: x is not clipped
def test_check_env(n_dof) -> None:
    check_env(gym.make("DoubleIntegrator-v0", n_dof=n_dof, render_mode="rgb_array").unwrapped)
    sb3_check_env(DoubleIntegratorEnv(n_dof=n_dof))


def test_gym_make_registered() -> None:
    register_envs()
    env = gym.make("DoubleIntegrator-v0")
    assert env.spec.max_episode_steps == 200 == env.unwrapped.horizon
    env.reset(seed=0)
    for t in range(200):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated and truncated == (t == 199)


def test_one_step_dynamics_and_reward_exact() -> None:
    env = DoubleIntegratorEnv(n_dof=2, dt=0.05, q_weight=[1.0, 2.0], dq_weight=0.5, r_weight=0.3, action_limit=4.0)
    q, dq, u = np.array([0.3, -0.2]), np.array([0.7, 0.1]), np.array([2.0, -9.0])  # second torque clipped to -4
    obs, _ = env.reset(options={"state": np.concatenate([q, dq])})
    np.testing.assert_array_equal(obs, np.float32([0.3, -0.2, 0.7, 0.1]))
    obs, reward, terminated, truncated, _ = env.step(u)
    u_clip = np.array([2.0, -4.0])
    dq_next = dq + 0.05 * u_clip
    q_next = q + 0.05 * dq_next
    np.testing.assert_allclose(env.state, np.concatenate([q_next, dq_next]), rtol=0, atol=1e-15)
    assert obs.dtype == np.float32
    cost = 1.0 * 0.3**2 + 2.0 * 0.2**2 + 0.5 * (0.7**2 + 0.1**2) + 0.3 * (2.0**2 + 4.0**2)
    assert reward == pytest.approx(-cost, rel=1e-14)
    assert not terminated and not truncated


def test_initial_state_distribution_and_seeding() -> None:
    env = DoubleIntegratorEnv(init_low=[-1.0, -0.5], init_high=[1.0, 0.5])
    starts = np.array([env.reset(seed=s)[0] for s in range(500)])
    assert np.all(starts >= [-1.0, -0.5]) and np.all(starts <= [1.0, 0.5])
    np.testing.assert_array_equal(env.reset(seed=7)[0], env.reset(seed=7)[0])


def test_optional_termination() -> None:
    env = DoubleIntegratorEnv(max_state_norm=5.0)
    env.reset(options={"state": [4.0, 0.0]})
    assert env.step(np.array([0.0]))[2] is False
    env.reset(options={"state": [4.9, 10.0]})
    assert env.step(np.array([10.0]))[2] is True


def test_truncation_on_state_norm_exact() -> None:
    env = DoubleIntegratorEnv(truncate_state_norm=5.0)
    env.reset(options={"state": [4.0, 0.0]})
    _, reward, terminated, truncated, _ = env.step(np.array([0.0]))
    assert (terminated, truncated) == (False, False) and reward == -16.0
    env.reset(options={"state": [4.9, 10.0]})  # dq' = 10 + 0.1 * 10 = 11, q' = 4.9 + 0.1 * 11 = 6
    obs, reward, terminated, truncated, _ = env.step(np.array([10.0]))
    assert (terminated, truncated) == (False, True)
    np.testing.assert_allclose(env.state, [6.0, 11.0], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(obs, np.float32(env.state))
    assert reward == pytest.approx(-(4.9**2 + 10.0**2 + 0.1 * 10.0**2), rel=1e-14)  # the cost is unchanged
    # the norm is compared strictly, and a termination takes precedence over the truncation
    edge = DoubleIntegratorEnv(truncate_state_norm=4.0)
    edge.reset(options={"state": [4.0, 0.0]})
    assert edge.step(np.array([0.0]))[3] is False
    both = DoubleIntegratorEnv(max_state_norm=5.0, truncate_state_norm=5.0)
    both.reset(options={"state": [4.9, 10.0]})
    assert both.step(np.array([10.0]))[2:4] == (True, False)
    assert DoubleIntegratorEnv().truncate_state_norm is None


def test_truncation_keeps_the_oracle_exact() -> None:
    """The recipe's env (torque limit 6, truncated at ||x|| > 3): the optimal policy is never clipped nor truncated."""
    env = gym.make("DoubleIntegrator-v0", action_limit=6.0, truncate_state_norm=3.0)
    base = env.unwrapped
    _, P0 = base._riccati(None, None)
    policy = base.optimal_policy()
    corners = [np.array(corner) for corner in itertools.product(*zip(base.init_low, base.init_high, strict=True))]
    # the norm of x_t = Phi_t x_0 and |u_t| are convex in x_0: their maxima over the box are attained at a corner
    for x0 in [*corners, *np.random.default_rng(0).uniform(-1, 1, size=(5, 2))]:
        env.reset(options={"state": x0})
        total, max_u, max_norm = 0.0, 0.0, 0.0
        for t in range(200):
            u = policy(base.state, t)
            max_u = max(max_u, float(np.max(np.abs(u))))
            _, reward, terminated, truncated, _ = env.step(u)
            max_norm = max(max_norm, float(np.linalg.norm(base.state)))
            total += base.gamma**t * reward
            assert not terminated and truncated == (t == 199)  # only the 200-step time limit
        assert total == pytest.approx(-x0 @ P0 @ x0, rel=1e-9)
        assert max_u < 6.0 and max_norm <= np.sqrt(2) + 1e-12
    max_u = max(discounted_return(base, x0, policy, 200, base.gamma)[1] for x0 in corners)
    assert max_u == pytest.approx(5.6826, abs=1e-4)  # the peak torque, at the corners (1, 1) and (-1, -1)
    assert base.optimal_expected_return() == DoubleIntegratorEnv(action_limit=6.0).optimal_expected_return()
    assert base.optimal_expected_return() == pytest.approx(-5.440088, rel=1e-6)


def test_truncation_is_a_time_out_for_sb3() -> None:
    """SB3 stores the truncated transition as a time-out, so off-policy learners bootstrap through it."""
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec_env = DummyVecEnv([lambda: gym.make("DoubleIntegrator-v0", truncate_state_norm=1.5)])
    vec_env.reset()
    vec_env.envs[0].unwrapped.state = np.array([1.45, 0.5])  # ||x'|| > 1.5 after one step
    buffer = ReplayBuffer(10, vec_env.observation_space, vec_env.action_space, handle_timeout_termination=True)
    obs = vec_env.envs[0].unwrapped.state.astype(np.float32)[None]
    action = np.array([[1.0]], dtype=np.float32)
    _, reward, done, infos = vec_env.step(action)
    assert done[0] and infos[0]["TimeLimit.truncated"] is True
    assert reward[0] == pytest.approx(-(1.45**2 + 0.5**2 + 0.1 * 1.0**2), rel=1e-6)
    buffer.add(obs, infos[0]["terminal_observation"][None], action, reward, done, infos)
    assert buffer.dones[0, 0] == 1.0 and buffer.timeouts[0, 0] == 1.0  # the TD target masks dones * (1 - timeouts)
    vec_env.close()


@pytest.mark.parametrize("n_dof, gamma, horizon", [(1, 0.99, 200), (2, 0.95, 50), (1, 1.0, 30)])
def test_lqr_return_exact_from_fixed_states(n_dof, gamma, horizon) -> None:
    env = DoubleIntegratorEnv(n_dof=n_dof, q_weight=np.linspace(1, 2, n_dof), gamma=gamma, horizon=horizon)
    _, P0 = env._riccati(None, None)
    policy = env.optimal_policy()
    rng = np.random.default_rng(0)
    for x0 in rng.uniform(-1, 1, size=(3, 2 * n_dof)):
        total, _ = discounted_return(env, x0, policy, horizon, gamma)
        assert total == pytest.approx(-x0 @ P0 @ x0, rel=1e-9)


def test_lqr_monte_carlo_matches_expected_return() -> None:
    env = DoubleIntegratorEnv()
    gains = env.lqr_gain()
    n_starts, horizon, gamma = 2000, env.horizon, env.gamma
    returns = np.zeros(n_starts)
    x = np.array([env.reset(seed=0 if i == 0 else None)[0] for i in range(n_starts)], dtype=np.float64)
    # batched rollout of the same dynamics as step(): x' = A x + B u (no clipping binds, checked below)
    for t in range(horizon):
        u = -x @ gains[t].T
        returns += -(gamma**t) * (np.einsum("bi,ij,bj->b", x, env.Q, x) + np.einsum("bi,ij,bj->b", u, env.R, u))
        x = x @ env.A.T + u @ env.B.T
    mean, sem = returns.mean(), returns.std(ddof=1) / np.sqrt(n_starts)
    assert abs(mean - env.optimal_expected_return()) < 3 * sem
    assert sem < 0.05 * abs(mean)


def test_clipping_does_not_bind_on_optimal_paths() -> None:
    # u_t = -K_t Phi_t x0 is linear in x0, so max |u_t| over the initial box is attained at a corner
    env = DoubleIntegratorEnv()
    policy = env.optimal_policy()
    max_u = max(
        discounted_return(env, np.array(corner), policy, env.horizon, env.gamma)[1]
        for corner in itertools.product(*zip(env.init_low, env.init_high, strict=True))
    )
    assert max_u < 0.6 * env.action_limit  # 5.68 < 10 with the defaults


def test_stationary_gain() -> None:
    env = DoubleIntegratorEnv()
    K = env.stationary_lqr_gain()
    assert K.shape == (1, 2)
    np.testing.assert_allclose(env.lqr_gain()[0], K, rtol=1e-6)  # long horizon: K_0 -> stationary gain
    optimum = env.optimal_expected_return()
    stationary = env.expected_return(K)
    assert stationary <= optimum * (1 - 1e-12)  # optimum < 0; the gap is ~1e-15 at H = 200 (states ~0 by the end)
    assert stationary == pytest.approx(optimum, rel=1e-3)
    short = env.expected_return(K, horizon=10), env.optimal_expected_return(horizon=10)
    assert short[0] < short[1] and short[0] == pytest.approx(short[1], rel=0.2)  # a visible gap on a short horizon
    assert env.expected_return(env.lqr_gain()) == pytest.approx(optimum, rel=1e-12)
    assert env.expected_return(2 * K) < optimum and env.expected_return(0.5 * K) < optimum
    # the exact evaluation matches an env rollout of the stationary policy from a fixed state
    x0 = np.array([0.4, -0.8])
    total, _ = discounted_return(env, x0, lambda x, t: -K @ x, env.horizon, env.gamma)
    single = DoubleIntegratorEnv(init_low=x0, init_high=x0)
    assert total == pytest.approx(single.expected_return(K), rel=1e-9)


def test_render_mode() -> None:
    with pytest.raises(TypeError, match=r"render_mode .*got 'human'"):
        DoubleIntegratorEnv(render_mode="human")
    env = DoubleIntegratorEnv(n_dof=2, render_mode="rgb_array")
    env.reset(seed=0, options={"state": [0.0, 1.0, 0.0, 0.0]})
    image = env.render()
    assert image.shape == (48, 200, 3) and image.dtype == np.uint8
    red = np.argwhere((image == (220, 30, 30)).all(axis=2))
    # joint 0 at q=0 is drawn in the middle of the first row, joint 1 at q=1 (half of the half-span) further right
    assert abs(np.median(red[red[:, 0] < 24][:, 1]) - 100) <= 1
    assert abs(np.median(red[red[:, 0] >= 24][:, 1]) - 149) <= 1
    assert DoubleIntegratorEnv().render() is None


NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize(
    "kwargs, error, name",
    [
        ({"n_dof": 0}, ValueError, "n_dof"),
        ({"n_dof": True}, TypeError, "n_dof"),
        ({"n_dof": 2.5}, TypeError, "n_dof"),
        ({"n_dof": 2.0}, TypeError, "n_dof"),
        ({"n_dof": "2"}, TypeError, "n_dof"),
        ({"dt": 0.0}, ValueError, "dt"),
        ({"dt": NAN}, ValueError, "dt"),
        ({"dt": INF}, ValueError, "dt"),
        ({"dt": "0.1"}, TypeError, "dt"),
        ({"dt": True}, TypeError, "dt"),
        ({"r_weight": -1.0}, ValueError, "r_weight"),
        ({"r_weight": NAN}, ValueError, "r_weight"),
        ({"action_limit": 0}, ValueError, "action_limit"),
        ({"action_limit": INF}, ValueError, "action_limit"),
        ({"action_limit": None}, TypeError, "action_limit"),
        ({"gamma": 1.5}, ValueError, "gamma"),
        ({"gamma": 0.0}, ValueError, "gamma"),
        ({"gamma": NAN}, ValueError, "gamma"),
        ({"gamma": True}, TypeError, "gamma"),
        ({"horizon": 0}, ValueError, "horizon"),
        ({"horizon": 2.5}, TypeError, "horizon"),
        ({"horizon": True}, TypeError, "horizon"),
        ({"max_state_norm": 0.0}, ValueError, "max_state_norm"),
        ({"max_state_norm": NAN}, ValueError, "max_state_norm"),
        ({"max_state_norm": "1e3"}, TypeError, "max_state_norm"),
        ({"truncate_state_norm": 0.0}, ValueError, "truncate_state_norm"),
        ({"truncate_state_norm": -3.0}, ValueError, "truncate_state_norm"),
        ({"truncate_state_norm": NAN}, ValueError, "truncate_state_norm"),
        ({"truncate_state_norm": INF}, ValueError, "truncate_state_norm"),
        ({"truncate_state_norm": "3"}, TypeError, "truncate_state_norm"),
        ({"truncate_state_norm": True}, TypeError, "truncate_state_norm"),
        ({"q_weight": [1.0, 2.0]}, ValueError, "q_weight"),
        ({"q_weight": -1.0}, ValueError, "q_weight"),
        ({"q_weight": NAN}, ValueError, "q_weight"),
        ({"q_weight": "1"}, TypeError, "q_weight"),
        ({"q_weight": True}, TypeError, "q_weight"),
        ({"q_weight": np.ones((1, 1))}, ValueError, "q_weight"),
        ({"dq_weight": [-0.5]}, ValueError, "dq_weight"),
        ({"dq_weight": [True]}, TypeError, "dq_weight"),
        ({"init_low": [NAN, 0.0]}, ValueError, "init_low"),
        ({"init_low": "a"}, TypeError, "init_low"),
        ({"init_high": INF}, ValueError, "init_high"),
        ({"init_high": [1.0, 1.0, 1.0]}, ValueError, "init_high"),
        ({"init_low": 1.0, "init_high": -1.0}, ValueError, "init_low"),
        ({"render_mode": "human"}, TypeError, "render_mode"),
        # float32-safe bounds (MAX_DT, MAX_MAGNITUDE): values that pass cannot overflow the observation or reward
        ({"dt": 1.5}, ValueError, "dt"),
        ({"dt": 1e300}, ValueError, "dt"),
        ({"action_limit": 1e7}, ValueError, "action_limit"),
        ({"r_weight": 1e7}, ValueError, "r_weight"),
        ({"q_weight": 1e7}, ValueError, "q_weight"),
        ({"dq_weight": [1e300]}, ValueError, "dq_weight"),
        ({"init_high": 1e7}, ValueError, "init_high"),
        ({"init_low": -1e30, "init_high": 1.0}, ValueError, "init_low"),
    ],
)
def test_invalid_args(kwargs, error, name) -> None:
    with pytest.raises(error) as raised:
        DoubleIntegratorEnv(**kwargs)
    message = str(raised.value)
    assert type(raised.value) is error
    assert re.search(rf"(?<!\w){re.escape(name)}(?!\w)", message) and "got" in message, message


def test_invalid_init_box_message() -> None:
    with pytest.raises(ValueError, match=r"init_low must be <= init_high, got 1\.0 and -1\.0"):
        DoubleIntegratorEnv(init_low=1.0, init_high=-1.0)


@pytest.mark.parametrize(
    "call, error, name",
    [
        (lambda env: env.lqr_gain(horizon=2.5), TypeError, "horizon"),
        (lambda env: env.lqr_gain(horizon=0), ValueError, "horizon"),
        (lambda env: env.optimal_expected_return(gamma=0.0), ValueError, "gamma"),
        (lambda env: env.stationary_lqr_gain(gamma="0.9"), TypeError, "gamma"),
        (lambda env: env.optimal_policy(gamma=NAN), ValueError, "gamma"),
        (lambda env: env.reset(options={"state": [0.0, NAN]}), ValueError, "state"),
        (lambda env: env.reset(options={"state": [0.0, 1.0, 2.0]}), ValueError, "state"),
        (lambda env: env.reset(options={"state": "ab"}), TypeError, "state"),
    ],
)
def test_invalid_method_args(call, error, name) -> None:
    with pytest.raises(error, match=name) as raised:
        call(DoubleIntegratorEnv())
    assert type(raised.value) is error


@pytest.mark.parametrize(
    "action, error, shown",
    [
        (np.array([np.nan], dtype=np.float32), ValueError, "nan"),
        (np.array([np.inf]), ValueError, "inf"),
        (np.array([-np.inf], dtype=np.float32), ValueError, "inf"),
        (np.zeros(5, dtype=np.float32), ValueError, r"shape \(1,\), got shape \(5,\)"),
        (np.zeros((1, 1)), ValueError, r"shape \(1,\), got shape \(1, 1\)"),
        (0.5, ValueError, r"shape \(1,\), got shape \(\)"),
        (np.array([True]), TypeError, "True"),
        (True, TypeError, "True"),
        ("0.5", TypeError, "'0.5'"),
    ],
)
def test_invalid_actions_are_errors_naming_the_action(action, error, shown) -> None:
    """A NaN action used to make the state NaN for ever; a (5,) or (1, 1) action was reshaped, a bool taken as 1."""
    env = DoubleIntegratorEnv()
    env.reset(options={"state": [0.5, -0.25]})
    with pytest.raises(error, match="action") as raised:
        env.step(action)
    assert type(raised.value) is error and re.search(shown, str(raised.value)), raised.value
    np.testing.assert_array_equal(env.state, [0.5, -0.25])  # refused before the state changed
    _, reward, *_ = env.step(np.array([1.0], dtype=np.float32))
    assert np.all(np.isfinite(env.state)) and np.isfinite(reward)


def test_dt_through_the_parameter_wrapper_changes_the_next_state() -> None:
    """``dt`` x 10 under ParameterRandomizationWrapper: A and B are recomputed, the transition is that of dt = 1."""
    from sb3_robust.wrappers import ParameterRandomizationWrapper, parameter_fields, read_parameter

    x0, u = [0.5, -0.25], np.array([2.0], dtype=np.float32)
    env = DoubleIntegratorEnv()
    a, b = env.A.copy(), env.B.copy()
    wrapped = ParameterRandomizationWrapper(env, scales={"dt": 10.0})
    reference = DoubleIntegratorEnv(dt=1.0)
    for e in (wrapped, reference):
        e.reset(options={"state": x0})
    obs, reward, *_ = wrapped.step(u)
    expected_obs, expected_reward, *_ = reference.step(u)
    np.testing.assert_array_equal(obs, expected_obs)  # dq' = dq + dt u, q' = q + dt dq' with dt = 1
    np.testing.assert_array_equal(env.A, reference.A)
    np.testing.assert_array_equal(env.B, reference.B)
    assert reward == expected_reward and read_parameter(wrapped, "dt") == 1.0
    np.testing.assert_array_equal(read_parameter(wrapped, "B"), reference.B)  # a derived quantity, readable
    nominal = DoubleIntegratorEnv()
    nominal.reset(options={"state": x0})
    assert not np.array_equal(nominal.step(u)[0], obs)  # a different next state from the same state and action
    assert parameter_fields(env) == ["dt", "Q", "R", "action_limit"]
    wrapped.close()
    assert env.dt == 0.1 and np.array_equal(env.A, a) and np.array_equal(env.B, b)  # restored exactly


@pytest.mark.parametrize(
    "scales, names",
    [
        ({"gamma": 0.5}, ["scales", "'gamma'", "dt"]),  # the oracle's discount: not the dynamics
        ({"A": 2.0}, ["scales", "derived", "dt"]),  # derived from dt: recomputed, so scaling it would do nothing
        ({"state": 2.0}, ["scales", "'state'"]),  # the state: reset() overwrites it
        ({"init_high": 2.0}, ["scales", "'init_high'"]),
        ({"dt": 20.0}, ["scales['dt']", "dt", "(0, 1]"]),  # dt = 2 > MAX_DT
        ({"action_limit": 1e6}, ["scales['action_limit']", "action_limit"]),  # 1e7 > MAX_MAGNITUDE
    ],
)
def test_parameter_wrapper_refuses_fields_that_do_nothing_or_overflow(scales, names) -> None:
    from sb3_robust.wrappers import ParameterRandomizationWrapper

    env = DoubleIntegratorEnv()
    with pytest.raises(ValueError) as raised:
        ParameterRandomizationWrapper(env, scales=scales)
    message = str(raised.value)
    assert all(name in message for name in names) and "got" in message, message
    assert env.dt == 0.1 and not hasattr(env, "_sb3_robust_parameter_layers")


def test_float32_bounds_keep_observations_and_rewards_finite() -> None:
    """At the largest dt, torque, weights and initial box, 10^4 steps of full torque stay finite in float32."""
    from sb3_robust.envs.double_integrator import MAX_DT, MAX_MAGNITUDE

    env = DoubleIntegratorEnv(
        dt=MAX_DT,
        action_limit=MAX_MAGNITUDE,
        q_weight=MAX_MAGNITUDE,
        dq_weight=MAX_MAGNITUDE,
        r_weight=MAX_MAGNITUDE,
        init_low=MAX_MAGNITUDE,
        init_high=MAX_MAGNITUDE,
    )
    env.reset(seed=0)
    u = np.array([MAX_MAGNITUDE], dtype=np.float32)
    for _ in range(10_000):
        obs, reward, *_ = env.step(u)
    assert np.all(np.isfinite(obs)) and np.isfinite(np.float32(reward)), (obs, reward)
    assert abs(reward) > 1e30  # the bound is not loose by orders of magnitude


def test_numpy_scalars_accepted() -> None:
    env = DoubleIntegratorEnv(
        n_dof=np.int64(2),
        dt=np.float32(0.5),
        q_weight=np.float32(2.0),
        dq_weight=np.array([1.0, 3.0]),
        r_weight=np.float64(0.2),
        action_limit=np.int32(5),
        init_low=np.float64(-0.5),
        gamma=np.float64(0.9),
        horizon=np.int32(10),
        max_state_norm=np.float32(100.0),
        truncate_state_norm=np.int64(3),
    )
    assert type(env.truncate_state_norm) is float and env.truncate_state_norm == 3.0
    assert type(env.n_dof) is int and type(env.horizon) is int and type(env.dt) is float and type(env.gamma) is float
    assert env.n_dof == 2 and env.horizon == 10 and env.dt == 0.5 and env.action_limit == 5.0
    np.testing.assert_array_equal(np.diag(env.Q), [2.0, 2.0, 1.0, 3.0])
    np.testing.assert_array_equal(env.init_low, [-0.5] * 4)
    assert env.lqr_gain(horizon=np.int64(3)).shape == (3, 2, 4)
    obs, _ = env.reset(options={"state": np.float32([0.1, 0.2, 0.3, 0.4])})
    np.testing.assert_array_equal(obs, np.float32([0.1, 0.2, 0.3, 0.4]))


def test_expected_return_bad_gain_shape() -> None:
    with pytest.raises(ValueError, match=r"gain must have shape"):
        DoubleIntegratorEnv().expected_return(np.zeros((2, 2)))


def test_subprocess_workers_register_the_env() -> None:
    """``sb3_robust:DoubleIntegrator-v0`` imports the package (and registers the env) in worker processes."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    env = make_vec_env("sb3_robust:DoubleIntegrator-v0", n_envs=2, vec_env_cls=SubprocVecEnv, seed=0)
    try:
        assert env.reset().shape == (2, 2)
    finally:
        env.close()


@pytest.mark.parametrize("state", [0.3, [0.5], [0.1, 0.2, 0.3], [[0.1, 0.2]], "0.1", [float("nan"), 0.0]])
def test_reset_state_must_have_the_state_shape(state) -> None:
    """A start state is 2n numbers: a scalar or a shorter list is not broadcast."""
    env = DoubleIntegratorEnv()
    with pytest.raises((TypeError, ValueError), match=r'options\["state"\]'):
        env.reset(options={"state": state})
