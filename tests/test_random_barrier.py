"""Tests of the Random Barrier world (RandomBarrierEnv), its Barrier mechanism and the RandomBarrierWrapper."""

import doctest
import math
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import check_env

import sb3_robust
from sb3_robust.envs import register_envs
from sb3_robust.envs.random_barrier import (
    BARRIER,
    GOAL,
    MAX_SPEED,
    SPEED_INCREMENT,
    WALL_MODES,
    Barrier,
    RandomBarrierEnv,
)
from sb3_robust.wrappers import RandomBarrierWrapper
from sb3_robust.wrappers import random_barrier as wrapper_module

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
#: The safe route: through the left side gap at x = 0.5, past the red wall, into the goal's corner (4, 7.5)
DETOUR = [LEFT] * 5 + [RIGHT] + [UP] * 7 + [DOWN] + [RIGHT] * 4
IDS = {"sb3_robust/RandomBarrier-v0": False, "sb3_robust/RandomBarrierContinuous-v0": True}
MAZE_ID = "PointMaze_UMaze-v3"
# PointMaze's own spaces are unbounded, and check_env warns about checking a wrapped env: the only warnings allowed
KNOWN_WARNINGS = r"(A Box observation space m..imum value is -?infinity|is different from the unwrapped version)"


def rollout(env: RandomBarrierEnv, actions, seed: int = 0):
    """Reset, then step through ``actions``; return the observations, rewards, terminated flags and infos."""
    obs, _ = env.reset(seed=seed)
    observations, rewards, terminated, infos = [obs], [], [], []
    for action in actions:
        obs, reward, term, truncated, info = env.step(action)
        assert truncated is False
        observations.append(obs)
        rewards.append(reward)
        terminated.append(term)
        infos.append(info)
    return np.array(observations), rewards, terminated, infos


# --------------------------------------------------------------------------------------- env: API
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_registered(env_id, render_mode) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, render_mode=render_mode)
        check_env(env.unwrapped)
        assert env.unwrapped.continuous is IDS[env_id]
        assert env.unwrapped.wall_mode == "episode" and "wall_mode" not in env.spec.kwargs  # the default
        assert env.spec.max_episode_steps == 100
        assert env.spec.entry_point == "sb3_robust.envs.random_barrier:RandomBarrierEnv"


@pytest.mark.parametrize("wall_mode", WALL_MODES)
@pytest.mark.parametrize("continuous", [False, True])
def test_check_env_direct(continuous, wall_mode) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for wall_prob in (0.5, 1.0):
            check_env(
                RandomBarrierEnv(continuous=continuous, wall_prob=wall_prob, wall_mode=wall_mode), skip_render_check=True
            )
    assert WALL_MODES == ("episode", "step") and RandomBarrierEnv().wall_mode == "episode"


def test_registration_idempotent_and_time_limit() -> None:
    assert "sb3_robust/RandomBarrier-v0" in gym.registry and sb3_robust.register_envs is register_envs
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # re-registering would warn "Overriding environment"
        register_envs()
        register_envs()
    env = gym.make("sb3_robust/RandomBarrier-v0", wall_prob=0.0)
    env.reset(seed=0)
    cycle = [UP, DOWN, DOWN, UP]  # up, stop, down, stop: back at the start every 4 steps, never terminates
    for t in range(100):
        _, reward, terminated, truncated, _ = env.step(cycle[t % 4])
        assert reward == -5.0 and not terminated and truncated == (t == 99)
    assert gym.spec("sb3_robust/RandomBarrierContinuous-v0").kwargs == {"continuous": True}
    assert isinstance(gym.make("sb3_robust/RandomBarrierContinuous-v0").action_space, spaces.Box)


def test_spaces_and_geometry() -> None:
    env = RandomBarrierEnv(room_size=20.0)
    assert env.action_space == spaces.Discrete(4)
    assert env.observation_space == spaces.Box(np.float32([0, 0, -1, -1, 0]), np.float32([1, 1, 1, 1, 1]), dtype=np.float32)
    np.testing.assert_array_equal(env.start, [10.0, 2.0])
    np.testing.assert_array_equal(env.goal_center, [10.0, 17.0])
    assert env.goal_half_width == 2.0
    np.testing.assert_array_equal(env.goal_low, [8.0, 15.0])
    np.testing.assert_array_equal(env.goal_high, [12.0, 19.0])
    np.testing.assert_allclose(env.barrier_low, [3.0, 9.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(env.barrier_high, [17.0, 11.0], rtol=0, atol=1e-12)
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, np.float32([0.5, 0.1, 0, 0, 0]))
    assert info == {"barrier_present": False} and obs.dtype == np.float32
    env.start[0] = 99.0  # a copy
    assert env.start[0] == 10.0
    assert RandomBarrierEnv(continuous=True).action_space == spaces.Box(-1, 1, (2,), np.float32)


# ------------------------------------------------------------------------------ env: exact trajectories
def test_straight_to_the_goal_exact() -> None:
    env = RandomBarrierEnv(wall_prob=0.0)
    observations, rewards, terminated, infos = rollout(env, [UP] * 7)
    assert rewards == [-5.0] * 6 + [500.0]
    assert terminated == [False] * 6 + [True]
    assert [info["is_success"] for info in infos] == [False] * 6 + [True]
    assert not any(info["crash"] or info["barrier_present"] or info["barrier_appeared"] for info in infos)
    assert all(info["crash_into"] is None for info in infos)
    # y: 1 -> 1.5 -> 2.5 -> ... -> 7.5 (the goal's closed lower edge); vy: 0.5, then clipped at 1
    np.testing.assert_array_equal(observations[:, 1] * 10, np.float32([1, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5]))
    np.testing.assert_array_equal(observations[1:, 3], np.float32([0.5] + [1.0] * 6))
    np.testing.assert_array_equal(env.position, [5.0, 7.5])


def test_side_wall_crash_exact() -> None:
    env = RandomBarrierEnv(wall_prob=0.0)
    observations, rewards, terminated, infos = rollout(env, [LEFT] * 6)  # x: 4.5, 3.5, 2.5, 1.5, 0.5, -0.5
    assert rewards == [-5.0] * 5 + [-50.0]
    assert terminated == [False] * 5 + [True]
    assert infos[-1]["crash"] is True and infos[-1]["crash_into"] == "side" and infos[-1]["is_success"] is False
    assert not any(info["crash"] for info in infos[:-1])
    np.testing.assert_array_equal(env.position, [-0.5, 1.0])
    assert observations[-1][0] == 0.0 and env.observation_space.contains(observations[-1])  # clipped into the room


def test_side_wall_is_reached_at_zero() -> None:
    """The room is the open square: x == 0 exactly is a crash (and the stop rule brings the robot there)."""
    env = RandomBarrierEnv(wall_prob=0.0)
    _, rewards, terminated, infos = rollout(env, [LEFT] * 5 + [RIGHT, LEFT])  # 0.5, stop at 0.5, then -0.5 -> 0.0
    np.testing.assert_array_equal(env.position, [0.0, 1.0])
    assert rewards[-1] == -50.0 and terminated == [False] * 6 + [True] and infos[-1]["crash_into"] == "side"


def test_random_wall_crash_exact_step_mode() -> None:
    env = RandomBarrierEnv(wall_prob=1.0, wall_mode="step")
    observations, rewards, terminated, infos = rollout(env, [UP] * 4)  # y = 4.5 at step 4: the wall's lower edge
    assert rewards == [-5.0, -5.0, -5.0, -50.0]
    assert terminated == [False, False, False, True]
    assert [info["barrier_appeared"] for info in infos] == [True, False, False, False]
    assert all(info["barrier_present"] for info in infos) and env.barrier_present
    assert infos[-1]["crash"] is True and infos[-1]["crash_into"] == "barrier"
    np.testing.assert_array_equal(observations[:, 4], [0, 1, 1, 1, 1])


@pytest.mark.parametrize("wall_mode", WALL_MODES)
def test_barrier_corner_is_part_of_the_barrier(wall_mode) -> None:
    env = RandomBarrierEnv(wall_prob=1.0, wall_mode=wall_mode)
    # x: 4.5, 3.5, 2.5, 1.5 (the wall's left edge), stop; then y: 1.5, 2.5, 3.5, 4.5: the corner (1.5, 4.5)
    _, rewards, terminated, infos = rollout(env, [LEFT] * 4 + [RIGHT] + [UP] * 4)
    np.testing.assert_array_equal(env.position, [1.5, 4.5])
    assert rewards[-1] == -50.0 and terminated[-1] and infos[-1]["crash_into"] == "barrier"


@pytest.mark.parametrize("wall_mode", WALL_MODES)
def test_detour_through_the_gap_reaches_the_goal(wall_mode) -> None:
    """The safe route: through the side gap at x = 0.5, past the present wall, into the goal's corner (4, 7.5)."""
    env = RandomBarrierEnv(wall_prob=1.0, wall_mode=wall_mode)
    observations, rewards, terminated, infos = rollout(env, DETOUR)
    assert rewards == [-5.0] * 17 + [500.0] and sum(rewards) == 415.0
    assert terminated == [False] * 17 + [True] and infos[-1]["is_success"] and infos[-1]["barrier_present"]
    assert not any(info["crash"] for info in infos)
    np.testing.assert_array_equal(env.position, [4.0, 7.5])
    # "episode": on the floor all along, never run into, so never seen; "step": seen from the first step on
    np.testing.assert_array_equal(observations[:, 4], [0] * 19 if wall_mode == "episode" else [0] + [1] * 18)


def test_custom_rewards() -> None:
    env = RandomBarrierEnv(wall_prob=0.0, goal_reward=1.0, step_reward=0.0, crash_reward=-1.0)
    assert rollout(env, [UP] * 7)[1] == [0.0] * 6 + [1.0]
    assert rollout(env, [LEFT] * 6)[1] == [0.0] * 5 + [-1.0]


def test_stop_rule_and_max_speed() -> None:
    env = RandomBarrierEnv(wall_prob=0.0)
    env.reset(seed=0)
    env.step(UP)
    np.testing.assert_array_equal((env.position, env.velocity), ([5.0, 1.5], [0.0, 0.5]))
    env.step(DOWN)  # the opposite direction stops: velocity 0, position unchanged at that step
    np.testing.assert_array_equal((env.position, env.velocity), ([5.0, 1.5], [0.0, 0.0]))
    env.step(DOWN)  # from rest, down accelerates
    np.testing.assert_array_equal((env.position, env.velocity), ([5.0, 1.0], [0.0, -0.5]))
    env.step(UP)
    env.step(RIGHT)
    env.step(UP)  # a vertical action leaves vx unchanged
    np.testing.assert_array_equal((env.position, env.velocity), ([6.0, 1.5], [0.5, 0.5]))
    for expected in (1.0, 1.0, 1.0):  # clipped at MAX_SPEED
        env.step(RIGHT)
        assert env.velocity[0] == expected == MAX_SPEED
    np.testing.assert_array_equal(env.position, [9.0, 3.0])  # x: 7, 8, 9 and y: 2, 2.5, 3
    obs, *_ = env.step(LEFT)  # stops x only
    np.testing.assert_array_equal((env.position, env.velocity), ([9.0, 3.5], [0.0, 0.5]))
    np.testing.assert_array_equal(obs, np.float32([0.9, 0.35, 0.0, 0.5, 0.0]))


def test_continuous_dynamics_exact() -> None:
    env = RandomBarrierEnv(wall_prob=0.0, continuous=True)
    env.reset(seed=0)
    steps = [
        ([0.5, 1.0], [0.25, 0.5], [5.25, 1.5]),
        ([-3.0, 2.0], [-0.25, 1.0], [5.0, 2.5]),  # clipped to [-1, 1], no stop rule
        ([0.0, 1.0], [-0.25, 1.0], [4.75, 3.5]),  # vy clipped at MAX_SPEED
        ([-1.0, -0.5], [-0.75, 0.75], [4.0, 4.25]),
    ]
    for action, velocity, position in steps:
        obs, reward, terminated, _, _ = env.step(np.float32(action))
        np.testing.assert_array_equal(env.velocity, velocity)
        np.testing.assert_array_equal(env.position, position)
        np.testing.assert_array_equal(obs, np.float32([position[0] / 10, position[1] / 10, *velocity, 0.0]))
        assert reward == -5.0 and not terminated
    assert SPEED_INCREMENT == 0.5 and MAX_SPEED == 1.0


@pytest.mark.parametrize(
    "continuous, action",
    [(False, 4), (False, -1), (False, 1.0), (False, "0"), (True, [np.nan, 0.0]), (True, [np.inf, 0.0]), (True, [0.0])],
)
def test_invalid_actions(continuous, action) -> None:
    env = RandomBarrierEnv(continuous=continuous)
    env.reset(seed=0)
    state = env.np_random.bit_generator.state
    with pytest.raises(ValueError, match="action"):
        env.step(np.array(action, dtype=np.float32) if continuous else action)
    assert env.np_random.bit_generator.state == state  # rejected before any draw
    np.testing.assert_array_equal(env.position, env.start)


@pytest.mark.parametrize(
    "continuous, action",
    [(False, True), (False, False), (False, np.True_), (False, np.array(True)), (True, np.array([True, False]))],
)
def test_boolean_actions_are_refused(continuous, action) -> None:
    """``True`` used to be taken as action 1 (down): a boolean is not an action, in either space."""
    env = RandomBarrierEnv(continuous=continuous, wall_mode="step")
    env.reset(seed=0)
    state = env.np_random.bit_generator.state
    with pytest.raises(TypeError, match="action") as raised:
        env.step(action)
    assert "bool" in str(raised.value) and "got" in str(raised.value)
    assert env.np_random.bit_generator.state == state  # rejected before any draw
    np.testing.assert_array_equal(env.position, env.start)


@pytest.mark.parametrize("action", [[0.0], [0.0, 0.0, 0.0], [[0.0, 0.0]]])
def test_wrong_shaped_continuous_action_names_both_shapes(action) -> None:
    env = RandomBarrierEnv(continuous=True)
    env.reset(seed=0)
    given = np.array(action, dtype=np.float32)
    with pytest.raises(ValueError, match=rf"action must have shape \(2,\), got shape {re.escape(str(given.shape))}"):
        env.step(given)


def test_room_size_through_the_parameter_wrapper_moves_the_layout() -> None:
    """``room_size`` x 3 used to leave the start, the goal and the walls where they were: now the room is L = 30."""
    from sb3_robust.wrappers import ParameterRandomizationWrapper, parameter_fields

    env = RandomBarrierEnv(wall_prob=1.0)
    wrapped = ParameterRandomizationWrapper(env, scales={"room_size": 3.0})
    reference = RandomBarrierEnv(room_size=30.0, wall_prob=1.0)
    for name in ("start", "goal_center", "goal_low", "goal_high", "barrier_low", "barrier_high"):
        np.testing.assert_array_equal(getattr(env, name), getattr(reference, name), err_msg=name)
    actions = [UP] * 11  # straight up from y = 3: into the red wall at y = 13.5 (L = 30), not at 4.5 (L = 10)
    obs, rewards, terminated, infos = rollout(wrapped, actions)
    expected_obs, expected_rewards, expected_terminated, _ = rollout(reference, actions)
    np.testing.assert_array_equal(obs, expected_obs)
    assert rewards == expected_rewards and terminated == expected_terminated == [False] * 10 + [True]
    assert infos[-1]["crash_into"] == "barrier" and obs[-1, 1] == np.float32(13.5 / 30)
    nominal_obs, *_ = rollout(RandomBarrierEnv(wall_prob=1.0), actions[:1])
    assert not np.array_equal(obs[:2], nominal_obs)  # a different next state from the same state and action
    assert parameter_fields(env) == ["room_size", "wall_prob", "goal_reward", "step_reward", "crash_reward"]
    wrapped.close()
    np.testing.assert_array_equal(env.start, [5.0, 1.0])
    np.testing.assert_array_equal(env.barrier_low, [1.5, 4.5])  # the layout of L = 10 again


def test_numpy_actions_accepted() -> None:
    env = RandomBarrierEnv(wall_prob=0.0)
    env.reset(seed=0)
    env.step(np.int64(UP))
    env.step(np.array(RIGHT))
    np.testing.assert_array_equal(env.position, [5.5, 2.0])


# ----------------------------------------------------------------------- env: wall randomness, "step" mode
def test_wall_frequency_binomial_step_mode() -> None:
    """Among steps where the wall was absent, a fraction ~ wall_prob see it appear (4-sigma binomial band)."""
    env = RandomBarrierEnv(wall_prob=0.03, wall_mode="step")
    cycle = [UP, DOWN, DOWN, UP]  # stays near the start: episodes never end by themselves
    env.reset(seed=123)
    absent_steps = appearances = t = 0
    while absent_steps < 20_000:
        _, _, terminated, _, info = env.step(cycle[t % 4])
        assert not terminated
        absent_steps, t = absent_steps + 1, t + 1
        if info["barrier_appeared"]:
            appearances += 1
            env.reset()  # the wall stays until the episode ends: start a new one
            t = 0
    p, n = 0.03, absent_steps
    assert abs(appearances / n - p) <= 4 * math.sqrt(p * (1 - p) / n), appearances / n


def test_wall_prob_zero_and_one_step_mode() -> None:
    never = RandomBarrierEnv(wall_prob=0.0, wall_mode="step")
    never.reset(seed=0)
    cycle = [UP, DOWN, DOWN, UP]
    assert not any(never.step(cycle[t % 4])[4]["barrier_present"] for t in range(2000))
    always = RandomBarrierEnv(wall_prob=1.0, wall_mode="step")
    for seed in range(20):
        assert always.reset(seed=seed)[1] == {"barrier_present": False}  # absent at the start in this mode
        assert always.step(LEFT)[4]["barrier_appeared"] is True


def test_no_draw_while_present_step_mode() -> None:
    env = RandomBarrierEnv(wall_prob=1.0, wall_mode="step")
    env.reset(seed=0)
    before = env.np_random.bit_generator.state
    env.step(UP)  # one draw: the wall appears
    after_first = env.np_random.bit_generator.state
    assert after_first != before
    env.step(DOWN)
    assert env.np_random.bit_generator.state == after_first  # no draw while the wall is present


def appearance_steps(seed: int, n_episodes: int = 10) -> list[int | None]:
    env = RandomBarrierEnv(wall_prob=0.5, wall_mode="step")
    cycle, steps = [UP, DOWN, DOWN, UP], []
    for episode in range(n_episodes):
        env.reset(seed=seed if episode == 0 else None)
        steps.append(next((t for t in range(20) if env.step(cycle[t % 4])[4]["barrier_appeared"]), None))
    return steps


def episode_walls(seed: int, n_episodes: int = 40) -> list[bool]:
    env = RandomBarrierEnv(wall_prob=0.5)
    return [env.reset(seed=seed if episode == 0 else None)[1]["barrier_present"] for episode in range(n_episodes)]


@pytest.mark.parametrize("wall_mode", WALL_MODES)
def test_seeded_determinism(wall_mode) -> None:
    actions = [UP, UP, UP, LEFT, LEFT, DOWN, RIGHT, UP]
    env = RandomBarrierEnv(wall_prob=0.5, wall_mode=wall_mode)
    first, second = rollout(env, actions, seed=5), rollout(env, actions, seed=5)
    np.testing.assert_array_equal(first[0], second[0])
    assert first[1:] == second[1:]
    draws = appearance_steps if wall_mode == "step" else episode_walls
    assert draws(3) == draws(3)
    assert draws(3) != draws(4)


# -------------------------------------------------------------------- env: wall randomness, "episode" mode
def test_wall_frequency_binomial_episode_mode() -> None:
    """Over 20 000 resets, the wall lies on the floor in a fraction ~ wall_prob of them (4-sigma binomial band)."""
    p, n = 0.03, 20_000
    env = RandomBarrierEnv(wall_prob=p)
    present = [env.reset(seed=2024 if i == 0 else None)[1]["barrier_present"] for i in range(n)]
    assert all(type(flag) is bool for flag in present)
    fraction = sum(present) / n
    assert abs(fraction - p) <= 4 * math.sqrt(p * (1 - p) / n), fraction
    # one seeded reset per seed: the first draw of each seed's generator
    n_seeds = 5000
    hits = sum(env.reset(seed=seed)[1]["barrier_present"] for seed in range(n_seeds))
    assert abs(hits / n_seeds - p) <= 4 * math.sqrt(p * (1 - p) / n_seeds), hits / n_seeds


def test_wall_prob_zero_and_one_episode_mode() -> None:
    never, always = RandomBarrierEnv(wall_prob=0.0), RandomBarrierEnv(wall_prob=1.0)
    never.reset(seed=0)
    always.reset(seed=0)
    for _ in range(2000):
        assert never.reset()[1] == {"barrier_present": False} and not never.barrier_present
        assert always.reset()[1] == {"barrier_present": True} and always.barrier_present
    cycle = [UP, DOWN, DOWN, UP]
    for t in range(200):  # never appears during the steps either, and the present wall stays
        assert never.step(cycle[t % 4])[4]["barrier_present"] is False
        info = always.step(cycle[t % 4])[4]
        assert info["barrier_present"] is True and info["barrier_appeared"] is False


def test_reset_draws_once_episode_mode() -> None:
    """The wall of an episode is the first uniform draw of the reset's generator: ``random() < wall_prob``."""
    env = RandomBarrierEnv(wall_prob=0.5)
    for seed in range(50):
        _, info = env.reset(seed=seed)
        rng, _ = seeding.np_random(seed)
        assert info["barrier_present"] == (rng.random() < 0.5)
        assert env.np_random.bit_generator.state == rng.bit_generator.state  # exactly one draw


def test_straight_route_crash_exact_episode_mode() -> None:
    """The wall lies on the floor from the start, unseen: the robot drives into it at step 4 (y = 4.5)."""
    env = RandomBarrierEnv(wall_prob=1.0)
    _, reset_info = env.reset(seed=0)
    assert reset_info == {"barrier_present": True} and env.barrier_present
    observations, rewards, terminated, infos = rollout(env, [UP] * 4)
    assert rewards == [-5.0, -5.0, -5.0, -50.0]
    assert terminated == [False, False, False, True]
    assert all(info["barrier_present"] for info in infos)
    assert not any(info["barrier_appeared"] for info in infos)
    assert [info["crash"] for info in infos] == [False, False, False, True]
    assert infos[-1]["crash_into"] == "barrier" and infos[-1]["is_success"] is False
    np.testing.assert_array_equal(observations[:, 4], [0, 0, 0, 0, 1])  # seen in the crash observation only
    np.testing.assert_array_equal(env.position, [5.0, 4.5])
    # until the crash, the observations are exactly those of an empty room: the risk cannot be seen coming
    empty = rollout(RandomBarrierEnv(wall_prob=0.0), [UP] * 3)[0]
    np.testing.assert_array_equal(observations[:4], empty)
    # the next episode: present again (wall_prob 1), and unseen again
    obs, info = env.reset()
    assert obs[4] == 0.0 and info["barrier_present"] is True


def test_side_crash_does_not_reveal_the_wall_episode_mode() -> None:
    env = RandomBarrierEnv(wall_prob=1.0)
    observations, rewards, _, infos = rollout(env, [LEFT] * 6)
    assert rewards[-1] == -50.0 and infos[-1]["crash_into"] == "side" and infos[-1]["barrier_present"]
    assert not observations[:, 4].any()


@pytest.mark.parametrize("wall_prob", [0.0, 0.5, 1.0])
def test_no_draw_during_steps_episode_mode(wall_prob) -> None:
    env = RandomBarrierEnv(wall_prob=wall_prob)
    cycle = [UP, DOWN, DOWN, UP]  # stays near the start: never terminates
    for seed in range(4):  # with wall_prob 0.5, episodes with and without the wall
        env.reset(seed=seed)
        state = env.np_random.bit_generator.state
        for t in range(100):
            assert not env.step(cycle[t % 4])[2]
        assert env.np_random.bit_generator.state == state
    continuous = RandomBarrierEnv(wall_prob=wall_prob, continuous=True)
    continuous.reset(seed=0)
    state = continuous.np_random.bit_generator.state
    continuous.step(np.float32([0.5, 0.5]))
    assert continuous.np_random.bit_generator.state == state


def test_straight_route_risk_episode_mode() -> None:
    """wall_prob 0.03: the straight route returns 470, or -65 in ~3 % of the episodes; the detour always 415."""
    env = RandomBarrierEnv(wall_prob=0.03)

    def episode_return(actions, seed: int) -> float:
        env.reset(seed=seed)
        total = 0.0
        for action in actions:
            _, reward, terminated, _, _ = env.step(action)
            total += reward
            if terminated:
                return total
        raise AssertionError("the route did not end the episode")

    straight = [episode_return([UP] * 7, seed) for seed in range(2000)]
    detour = [episode_return(DETOUR, seed) for seed in range(200)]
    assert set(straight) == {470.0, -65.0} and set(detour) == {415.0}
    n, p = len(straight), 0.03
    assert abs(straight.count(-65.0) / n - p) <= 4 * math.sqrt(p * (1 - p) / n)


# -------------------------------------------------------------------------------------- env: render
def test_render() -> None:
    env = RandomBarrierEnv(wall_prob=1.0, wall_mode="step", render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (200, 200, 3) and image.dtype == np.uint8
    is_colour = lambda img, colour: (img == colour).all(axis=2)  # noqa: E731
    assert not is_colour(image, BARRIER).any()
    assert is_colour(image, GOAL).sum() > 100 and (image == 255).all(axis=2).any()  # the goal and the white robot
    env.step(UP)
    image = env.render()
    barrier = is_colour(image, BARRIER)
    rows, cols = np.nonzero(barrier)
    assert barrier.sum() > 1000 and 80 < rows.mean() < 120 and 90 < cols.mean() < 110  # a wide bar across the middle
    assert cols.min() > 30 and cols.max() < 170  # gaps to the side walls
    with pytest.warns(UserWarning, match="render_mode"):
        assert RandomBarrierEnv().render() is None
    # "episode" mode: the render (an observer's view) shows the wall on the floor that the robot does not see
    hidden = RandomBarrierEnv(wall_prob=1.0, render_mode="rgb_array")
    obs, _ = hidden.reset(seed=0)
    assert obs[4] == 0.0 and is_colour(hidden.render(), BARRIER).sum() == barrier.sum()
    empty = RandomBarrierEnv(wall_prob=0.0, render_mode="rgb_array")
    empty.reset(seed=0)
    assert not is_colour(empty.render(), BARRIER).any()


# ------------------------------------------------------------------------------------- env: arguments
NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize(
    "kwargs, error, name",
    [
        ({"room_size": 0}, ValueError, "room_size"),
        ({"room_size": -1.0}, ValueError, "room_size"),
        ({"room_size": 1.5}, ValueError, "room_size"),
        ({"room_size": NAN}, ValueError, "room_size"),
        ({"room_size": INF}, ValueError, "room_size"),
        ({"room_size": "10"}, TypeError, "room_size"),
        ({"room_size": True}, TypeError, "room_size"),
        ({"wall_prob": -0.1}, ValueError, "wall_prob"),
        ({"wall_prob": 1.5}, ValueError, "wall_prob"),
        ({"wall_prob": NAN}, ValueError, "wall_prob"),
        ({"wall_prob": "0.1"}, TypeError, "wall_prob"),
        ({"continuous": "yes"}, TypeError, "continuous"),
        ({"continuous": 1}, TypeError, "continuous"),
        ({"goal_reward": NAN}, ValueError, "goal_reward"),
        ({"step_reward": NAN}, ValueError, "step_reward"),
        ({"crash_reward": NAN}, ValueError, "crash_reward"),
        ({"crash_reward": -INF}, ValueError, "crash_reward"),
        ({"goal_reward": "500"}, TypeError, "goal_reward"),
        ({"render_mode": "human"}, ValueError, "render_mode"),
        ({"render_mode": "rgb"}, ValueError, "render_mode"),
        ({"wall_mode": "never"}, ValueError, "wall_mode"),
        ({"wall_mode": None}, ValueError, "wall_mode"),
        ({"wall_mode": 1}, ValueError, "wall_mode"),
        ({"wall_mode": "Episode"}, ValueError, "wall_mode"),
        # float32-safe bounds (MAX_ROOM_SIZE, MAX_REWARD): a reward of 1e39 is inf in SB3's float32 buffers
        ({"room_size": 1e7}, ValueError, "room_size"),
        ({"goal_reward": 1e39}, ValueError, "goal_reward"),
        ({"step_reward": -1e7}, ValueError, "step_reward"),
        ({"crash_reward": -1e300}, ValueError, "crash_reward"),
    ],
)
def test_invalid_env_args(kwargs, error, name) -> None:
    with pytest.raises(error) as raised:
        RandomBarrierEnv(**kwargs)
    message = str(raised.value)
    assert type(raised.value) is error
    assert re.search(rf"(?<!\w){re.escape(name)}(?!\w)", message) and "got" in message, message


def test_numpy_scalars_accepted() -> None:
    env = RandomBarrierEnv(room_size=np.int64(10), wall_prob=np.float32(0.5), continuous=np.bool_(True))
    assert type(env.room_size) is float and type(env.wall_prob) is float and env.continuous is True


# ------------------------------------------------------------------------------------------ Barrier
def test_barrier_mechanism() -> None:
    barrier = Barrier(half_size=(1.0, 0.5), center=(2.0, 3.0))
    assert not barrier.contains([2.0, 3.0])  # absent: nothing to touch
    assert barrier.covers([3.0, 3.5]) and not barrier.covers([3.0 + 1e-9, 3.5])  # closed rectangle
    rng = np.random.default_rng(0)
    assert barrier.try_appear(rng, 1.0) and barrier.contains([1.0, 2.5])
    assert not barrier.try_appear(rng, 1.0)  # already there
    barrier.remove()
    assert not barrier.present and barrier.try_appear(rng, 0.0) is False
    moving = Barrier(0.5)
    np.testing.assert_array_equal(moving.half_size, [0.5, 0.5])
    assert moving.try_appear(rng, 1.0, place=lambda rng: None) is False and not moving.present  # placement declined
    assert moving.try_appear(rng, 1.0, place=lambda rng: np.array([4.0, 4.0]))
    np.testing.assert_array_equal(moving.low, [3.5, 3.5])
    moving.remove()
    assert moving.center is None and moving.low is None


# --------------------------------------------------------------------------------------- the wrapper
class PlanarToyEnv(gym.Env):
    """A point in the square [-5, 5]^2: the observation is its position, the action its displacement."""

    metadata = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-5.0, 5.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.position = np.zeros(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position = np.zeros(2)
        return self.position.astype(np.float32), {}

    def step(self, action):
        self.position = np.clip(self.position + np.clip(action, -1.0, 1.0), -5.0, 5.0)
        return self.position.astype(np.float32), 1.0, False, False, {}


def check_wrapped(env: gym.Env) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=f".*{KNOWN_WARNINGS}")
        check_env(env, skip_render_check=True)


def test_wrapper_check_env_point_maze() -> None:
    check_wrapped(RandomBarrierWrapper(gym.make(MAZE_ID), barrier_prob=0.5))


def test_wrapper_sb3_check_env_and_her_reward() -> None:
    """SB3 sees a GoalEnv; its compute_reward (HER's relabelling, through the VecEnv) gives the crash penalty."""
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=f".*{KNOWN_WARNINGS}")
        sb3_check_env(RandomBarrierWrapper(gym.make(MAZE_ID), barrier_prob=1.0))
    env = RandomBarrierWrapper(gym.make(MAZE_ID), barrier_prob=1.0, crash_penalty=-7.0)
    goal = np.zeros(2)
    assert env.compute_reward(goal, goal, {"barrier_crash": False}) == 1.0  # PointMaze: 1 at the goal
    assert env.compute_reward(goal, goal + 3, {"barrier_crash": False}) == 0.0
    assert env.compute_reward(goal, goal, {"barrier_crash": True}) == -7.0
    infos = np.array([{"barrier_crash": False}, {"barrier_crash": True}, {"barrier_crash": False}])
    achieved, desired = np.zeros((3, 2)), np.array([[0.0, 0.0], [0.0, 0.0], [3.0, 3.0]])
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, infos), [1.0, -7.0, 0.0])
    vec_env = DummyVecEnv([lambda: env])
    np.testing.assert_array_equal(
        vec_env.env_method("compute_reward", achieved, desired, infos, indices=[0])[0], [1.0, -7.0, 0.0]
    )
    with pytest.raises(AttributeError, match="compute_reward"):
        RandomBarrierWrapper(PlanarToyEnv(), region=REGION).compute_reward(goal, goal, {})


def test_wrapper_check_env_box() -> None:
    check_wrapped(RandomBarrierWrapper(PlanarToyEnv(), barrier_prob=0.5, region=((-4, -4), (4, 4))))


@pytest.mark.parametrize(
    "env_id, region",
    [
        (MAZE_ID, ((-1.5, -1.5), (1.5, 1.5))),
        ("PointMaze_Open-v3", ((-2.5, -1.5), (2.5, 1.5))),
        ("PointMaze_Medium-v3", ((-3.0, -3.0), (3.0, 3.0))),
    ],
)
def test_wrapper_default_region_point_maze(env_id, region) -> None:
    env = RandomBarrierWrapper(gym.make(env_id))
    assert env.region == region == wrapper_module.maze_region(env)
    barrier = env.observation_space["barrier"]
    np.testing.assert_array_equal(barrier.low, np.float32([0, *region[0]]))
    np.testing.assert_array_equal(barrier.high, np.float32([1, *region[1]]))
    assert barrier.dtype == np.float32 and set(env.observation_space) == {
        "achieved_goal",
        "desired_goal",
        "observation",
        "barrier",
    }


def test_wrapper_point_maze_barrier_visible_and_crash() -> None:
    forced = {}  # position_fn reports a position inside the barrier once this holds one
    env = RandomBarrierWrapper(
        gym.make(MAZE_ID),
        barrier_prob=1.0,
        crash_penalty=-7.0,
        position_fn=lambda obs: forced.get("position", obs["achieved_goal"][:2]),
    )
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs["barrier"], np.zeros(3, np.float32))
    assert info["barrier_present"] is False and env.barrier_center is None
    start = obs["achieved_goal"].copy()
    obs, reward, terminated, _, info = env.step(np.zeros(2, dtype=np.float32))
    center = env.barrier_center
    np.testing.assert_array_equal(obs["barrier"], np.float32([1.0, *center]))
    assert env.observation_space.contains(obs) and info["barrier_appeared"] and info["barrier_present"]
    assert not info["crash"] and not terminated and reward == 0.0
    assert np.any(np.abs(start - center) > 0.5)  # not placed on the agent
    forced["position"] = center + 0.5  # the barrier's corner
    obs, reward, terminated, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert (reward, terminated, info["crash"], info["barrier_appeared"]) == (-7.0, True, True, False)
    assert info["barrier_crash"] is True


def test_wrapper_box_drive_into_barrier() -> None:
    # the centre is drawn in a tiny box around (2, 0): the barrier covers x in ~[1.5, 2.5]
    env = RandomBarrierWrapper(PlanarToyEnv(), barrier_prob=1.0, region=((1.99, -0.01), (2.01, 0.01)))
    space = env.observation_space
    assert space.shape == (5,) and space.dtype == np.float32
    np.testing.assert_array_equal(space.low, np.float32([-5, -5, 0, 0, -0.01]))  # the centre bounds include 0
    np.testing.assert_array_equal(space.high, np.float32([5, 5, 1, 2.01, 0.01]))
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs, np.zeros(5, np.float32))
    right = np.float32([1.0, 0.0])
    obs, reward, terminated, _, info = env.step(right)  # at x = 1: the barrier appeared, not touched
    assert (reward, terminated, info["crash"], info["barrier_appeared"]) == (1.0, False, False, True)
    assert info["barrier_crash"] is False
    assert obs[2] == 1.0 and abs(obs[3] - 2.0) <= 0.01 and abs(obs[4]) <= 0.01 and space.contains(obs)
    obs, reward, terminated, _, info = env.step(right)  # at x = 2: inside
    assert (reward, terminated, info["crash"], info["barrier_present"]) == (-50.0, True, True, True)
    obs, info = env.reset()
    assert info["barrier_present"] is False and obs[2] == 0.0 and not env.barrier_present


def test_wrapper_never_placed_on_the_agent() -> None:
    # every centre within 0.5 of the agent (at the origin) covers it: all tries fail, no barrier at all
    env = RandomBarrierWrapper(PlanarToyEnv(), barrier_prob=1.0, region=((-0.5, -0.5), (0.5, 0.5)))
    env.reset(seed=0)
    assert not any(env.step(np.zeros(2, np.float32))[4]["barrier_present"] for _ in range(50))
    # a quarter of the centres would cover the agent: redrawn, every barrier leaves it free
    env = RandomBarrierWrapper(PlanarToyEnv(), barrier_prob=1.0, region=((-1.0, -1.0), (1.0, 1.0)))
    centers = []
    for seed in range(200):
        env.reset(seed=seed)
        info = env.step(np.zeros(2, np.float32))[4]
        assert info["barrier_present"] and not info["crash"]
        centers.append(env.barrier_center)
    centers = np.array(centers)
    assert np.all(np.max(np.abs(centers), axis=1) > 0.5)
    assert np.all(np.abs(centers) <= 1.0) and centers.min() < -0.9 and centers.max() > 0.9


def wrapper_events(seed: int, n_steps: int = 60) -> list[tuple[int, float, float]]:
    env = RandomBarrierWrapper(PlanarToyEnv(), barrier_prob=0.2, region=((-4, -4), (4, 4)), half_size=0.1)
    env.reset(seed=seed)
    events = []
    for t in range(n_steps):
        if env.step(np.zeros(2, np.float32))[4]["barrier_appeared"]:
            events.append((t, *env.barrier_center))
            env.reset()
    return events


def test_wrapper_seeded() -> None:
    assert len(wrapper_events(1)) >= 3
    assert wrapper_events(1) == wrapper_events(1)
    assert wrapper_events(1) != wrapper_events(2)


def test_wrapper_on_the_random_barrier_env_keeps_its_crashes() -> None:
    inner = RandomBarrierEnv(wall_prob=0.0)
    env = RandomBarrierWrapper(inner, barrier_prob=0.0, region=((0, 0), (1, 1)))  # obs[:2] is x/L, y/L
    env.reset(seed=0)
    for _ in range(6):
        obs, reward, terminated, _, info = env.step(LEFT)
    assert terminated and obs.shape == (8,) and info["crash"] is True and info["crash_into"] == "side" and reward == -50.0
    assert info["barrier_crash"] is False


class DictToyEnv(PlanarToyEnv):
    """The toy point with its position under each of ``keys`` of a Dict observation."""

    def __init__(self, keys=("position",)) -> None:
        super().__init__()
        self.keys = keys
        self.observation_space = spaces.Dict({key: spaces.Box(-5, 5, (2,), np.float32) for key in keys})

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        return {key: obs for key in self.keys}, info

    def step(self, action):
        obs, *rest = super().step(action)
        return {key: obs for key in self.keys}, *rest


REGION = ((-1, -1), (1, 1))


@pytest.mark.parametrize(
    "make, error, name",
    [
        (lambda: RandomBarrierWrapper(PlanarToyEnv()), ValueError, "region"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), region="ab"), TypeError, "region"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), region=((0, 0),)), ValueError, "region"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), region=((0, 0), (1,))), ValueError, "region"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), region=((0, 0), (1, 0))), ValueError, "region"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), region=((1, 0), (0, 1))), ValueError, "region"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), region=((0, NAN), (1, 1))), ValueError, "region"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), region=((0, "a"), (1, 1))), TypeError, "region"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), barrier_prob=1.5, region=REGION), ValueError, "barrier_prob"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), barrier_prob=-0.1, region=REGION), ValueError, "barrier_prob"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), barrier_prob=NAN, region=REGION), ValueError, "barrier_prob"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), barrier_prob="0.1", region=REGION), TypeError, "barrier_prob"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), half_size=0.0, region=REGION), ValueError, "half_size"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), half_size=(0.5, -1), region=REGION), ValueError, "half_size"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), half_size=(1, 2, 3), region=REGION), ValueError, "half_size"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), half_size="a", region=REGION), TypeError, "half_size"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), half_size=INF, region=REGION), ValueError, "half_size"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), crash_penalty=NAN, region=REGION), ValueError, "crash_penalty"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), crash_penalty="x", region=REGION), TypeError, "crash_penalty"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), position_fn=3, region=REGION), TypeError, "position_fn"),
        (lambda: RandomBarrierWrapper(DictToyEnv(), region=REGION), ValueError, "position_fn"),
        (lambda: RandomBarrierWrapper(DictToyEnv(("barrier",)), region=REGION, position_fn=abs), ValueError, "barrier"),
        # float32-safe bounds: the centre is shown in a float32 observation, the penalty is a float32 reward
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), region=((0, 0), (1e39, 1))), ValueError, "region[1][0]"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), half_size=1e300, region=REGION), ValueError, "half_size[0]"),
        (lambda: RandomBarrierWrapper(PlanarToyEnv(), crash_penalty=-1e39, region=REGION), ValueError, "crash_penalty"),
    ],
)
def test_wrapper_invalid_args(make, error, name) -> None:
    with pytest.raises(error) as raised:
        make()
    message = str(raised.value)
    assert type(raised.value) is error
    assert re.search(rf"(?<!\w){re.escape(name)}(?!\w)", message) and "got" in message, message


def test_wrapper_unsupported_observation_space() -> None:
    env = PlanarToyEnv()
    env.observation_space = spaces.Discrete(3)
    with pytest.raises(TypeError, match="observation space"):
        RandomBarrierWrapper(env, region=REGION, position_fn=lambda obs: (0.0, 0.0))


def test_wrapper_dict_with_position_fn_and_bad_position() -> None:
    env = RandomBarrierWrapper(DictToyEnv(), region=REGION, position_fn=lambda obs: obs["position"])
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"position", "barrier"} and env.observation_space.contains(obs)
    obs, *_ = env.step(np.float32([0.5, 0.25]))
    np.testing.assert_array_equal(env.position, [0.5, 0.25])
    bad = RandomBarrierWrapper(PlanarToyEnv(), region=REGION, position_fn=lambda obs: [0.0, NAN])
    with pytest.raises(ValueError, match="position_fn"):
        bad.reset(seed=0)


def test_doctests() -> None:
    result = doctest.testmod(wrapper_module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
