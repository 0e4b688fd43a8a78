"""RouteChoiceEnv: the Random Barrier world's route decision as a one-step episode."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sb3_robust.envs.route_choice import CRASH, DETOUR, DIRECT, ENV_ID, RouteChoiceEnv
from sb3_robust.wrappers import ParameterRandomizationWrapper, parameter_fields


def test_check_env() -> None:
    check_env(RouteChoiceEnv(), skip_render_check=True)


@pytest.mark.parametrize(
    "wall_prob, action, reward, crash",
    [(0.0, 0, DIRECT, False), (1.0, 0, CRASH, True), (1.0, 1, DETOUR, False), (0.0, 1, DETOUR, False)],
)
def test_routes(wall_prob: float, action: int, reward: float, crash: bool) -> None:
    env = RouteChoiceEnv(wall_prob)
    env.reset(seed=0)
    obs, step_reward, terminated, truncated, info = env.step(np.int64(action))
    assert (step_reward, terminated, truncated) == (reward, True, False)
    assert info == {"crash": crash, "is_success": not crash}
    assert obs.tolist() == [1.0]


def test_the_wall_comes_with_its_probability() -> None:
    env = RouteChoiceEnv()
    env.reset(seed=0)
    crashes = 0
    for _ in range(20_000):
        crashes += env.step(0)[4]["crash"]
        env.reset()
    # 20 000 Bernoulli(0.03) draws: mean 600, standard deviation 24
    assert 500 < crashes < 700


def test_the_same_seed_gives_the_same_walls() -> None:
    def walls(seed: int) -> list[bool]:
        env = RouteChoiceEnv(0.5)
        env.reset(seed=seed)
        return [env.step(0)[4]["crash"] for _ in range(50)]

    assert walls(3) == walls(3) and walls(3) != walls(4)


def test_registered_and_its_wall_is_a_parameter() -> None:
    env = gym.make(ENV_ID)
    assert parameter_fields(env) == ["wall_prob"]
    env = ParameterRandomizationWrapper(gym.make(ENV_ID), scales={"wall_prob": 10.0})
    env.reset(seed=0)
    assert env.unwrapped.wall_prob == pytest.approx(0.3)


@pytest.mark.parametrize("wall_prob", [-0.1, 1.5, float("nan")])
def test_bad_wall_prob(wall_prob: float) -> None:
    with pytest.raises(ValueError, match="wall_prob"):
        RouteChoiceEnv(wall_prob)


def test_a_wall_prob_set_out_of_range_is_refused_at_reset() -> None:
    env = RouteChoiceEnv()
    env.wall_prob = 2.0
    with pytest.raises(ValueError, match=r"wall_prob.*got 2\.0"):
        env.reset()


@pytest.mark.parametrize("action", [2, -1, 0.5])
def test_bad_action(action: object) -> None:
    env = RouteChoiceEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
