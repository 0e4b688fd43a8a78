"""Tests of the evaluator's batched episodes (``evaluate_robustness(..., batch_size=B)``, sb3_robust.evaluation)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch as th
import yaml
from gymnasium.envs.registration import register, registry
from sb3_contrib import RecurrentPPO
from stable_baselines3 import DQN, PPO, TD3
from stable_baselines3.common.policies import BasePolicy

from sb3_robust.benchmark.spec import load_spec
from sb3_robust.cvar_ac import CVaRActorCritic
from sb3_robust.envs.double_integrator import optimal_predictor
from sb3_robust.evaluation import evaluate_robustness
from sb3_robust.evaluation.episodes import Cell, Contender, plays_in_batches
from sb3_robust.evaluation.grid import _episode_chunks

BIT_FLIPPING = "sb3_robust_test/BitFlipping-v0"
NET = dict(net_arch=[16])


@pytest.fixture(scope="module", autouse=True)
def bit_flipping() -> None:
    """A cheap env with Dict observations (SB3's HER test env), registered for the evaluator."""
    if BIT_FLIPPING not in registry:
        register(BIT_FLIPPING, entry_point="stable_baselines3.common.envs:BitFlippingEnv", kwargs={"n_bits": 8})


@pytest.fixture(scope="module")
def td3() -> TD3:
    return TD3("MlpPolicy", "Pendulum-v1", policy_kwargs=NET, seed=0)


@pytest.fixture(scope="module")
def dqn() -> DQN:
    return DQN("MlpPolicy", "CartPole-v1", policy_kwargs=NET, seed=1)


@pytest.fixture(scope="module")
def ppo() -> PPO:
    return PPO("MlpPolicy", "Pendulum-v1", policy_kwargs=NET, n_steps=64, batch_size=64, seed=0)


def _assert_same_table(one: pd.DataFrame, batched: pd.DataFrame) -> None:
    """The same rows, seeds and lengths; returns equal to floating-point precision (batched matrix products)."""
    pd.testing.assert_frame_equal(one.drop(columns="return"), batched.drop(columns="return"))
    np.testing.assert_allclose(batched["return"], one["return"], rtol=1e-6, atol=1e-9)


def test_episode_chunks_are_whole_batches() -> None:
    for n_episodes in range(1, 12):
        for n_jobs in (1, 2, 3, 5):
            # batch_size 1: the split of the episodes into n_jobs chunks, as without batches
            expected = [[int(e) for e in chunk] for chunk in np.array_split(np.arange(n_episodes), min(n_jobs, n_episodes))]
            assert _episode_chunks(n_episodes, n_jobs, 1) == expected
            chunks = _episode_chunks(n_episodes, n_jobs, 4)
            assert [e for chunk in chunks for e in chunk] == list(range(n_episodes))
            assert all(chunk[0] % 4 == 0 for chunk in chunks)  # every chunk starts a batch
    assert _episode_chunks(10, 2, 4) == [list(range(8)), [8, 9]]


@pytest.mark.parametrize(
    ("model_name", "env_id", "grid"),
    [
        ("td3", "Pendulum-v1", {"params": {"m": [0.5, 1.0]}}),
        # with action noise: each env's perturbation draws from its own reset seed
        ("dqn", "CartPole-v1", {"params": {"masspole": [0.5, 2.0]}, "noise_probs": [0.0, 0.3], "noise_n_episodes": 5}),
    ],
    ids=["td3-box", "dqn-discrete-noise"],
)
def test_deterministic_batches_give_the_same_table(request, model_name: str, env_id: str, grid: dict) -> None:
    model = request.getfixturevalue(model_name)
    models = {model_name: model, "policy": model.policy}
    kwargs: dict[str, Any] = dict(n_episodes=6, seed=3, **grid)  # batches of 4 and 2 episodes
    one = evaluate_robustness(models, env_id, **kwargs)
    batched = evaluate_robustness(models, env_id, batch_size=4, **kwargs)
    _assert_same_table(one, batched)
    assert batched.attrs["sb3_robust"]["batch_size"] == 4
    if env_id == "CartPole-v1":  # episodes of one batch end at different steps
        assert one["episode_length"].nunique() > 1


def test_dict_observations_in_batches() -> None:
    model = DQN("MultiInputPolicy", gym.make(BIT_FLIPPING), policy_kwargs=NET, seed=0)
    one = evaluate_robustness(model, BIT_FLIPPING, n_episodes=5)
    batched = evaluate_robustness(model, BIT_FLIPPING, n_episodes=5, batch_size=4)
    _assert_same_table(one, batched)


def test_the_envs_own_success_is_recorded_one_at_a_time_and_in_batches() -> None:
    """``success`` is the last step's ``info["is_success"]`` (BitFlipping: the bits match the goal), NaN for an env
    that reports none (CartPole)."""
    model = PPO("MultiInputPolicy", gym.make(BIT_FLIPPING, n_bits=3), policy_kwargs=NET, n_steps=64, batch_size=64, seed=0)
    kwargs: dict[str, Any] = dict(n_episodes=12, deterministic=False, seed=5, env_kwargs={"n_bits": 3})
    one = evaluate_robustness(model, BIT_FLIPPING, **kwargs)
    batched = evaluate_robustness(model.policy, BIT_FLIPPING, batch_size=4, **kwargs)
    for table in (one, batched):
        assert set(table["success"]) == {0.0, 1.0}  # random flips of 3 bits: some episodes find the goal
        # BitFlipping ends an episode at its goal, else after n_bits = 3 steps
        assert ((table["episode_length"] < 3) <= (table["success"] == 1.0)).all()
    plain = evaluate_robustness(DQN("MlpPolicy", "CartPole-v1", policy_kwargs=NET), "CartPole-v1", n_episodes=2)
    assert plain["success"].isna().all()


def test_cvar_actor_critic_plays_each_env_with_its_own_budget() -> None:
    model = CVaRActorCritic("MlpPolicy", "Pendulum-v1", threshold=100.0, policy_kwargs=NET, seed=0)
    kwargs: dict[str, Any] = dict(n_episodes=3, discount=0.9)
    _assert_same_table(
        evaluate_robustness(model, "Pendulum-v1", **kwargs), evaluate_robustness(model, "Pendulum-v1", batch_size=2, **kwargs)
    )


def test_sampled_actions_in_batches_are_reproducible(ppo: PPO) -> None:
    kwargs: dict[str, Any] = dict(params={"m": [1.0, 2.0]}, n_episodes=5, deterministic=False, seed=7)
    one = evaluate_robustness(ppo, "Pendulum-v1", **kwargs)
    rng_state = th.random.get_rng_state()
    first = evaluate_robustness(ppo, "Pendulum-v1", batch_size=4, **kwargs)
    assert th.equal(th.random.get_rng_state(), rng_state)  # the batches' torch seeds are forked off
    pd.testing.assert_frame_equal(first, evaluate_robustness(ppo, "Pendulum-v1", batch_size=4, **kwargs))
    pd.testing.assert_frame_equal(one.drop(columns="return"), first.drop(columns="return"))
    # other draws of the same actions' distribution, except in a batch of one episode (episode 4: its own seed)
    assert not np.allclose(one["return"], first["return"])
    last = first["episode"] == 4
    np.testing.assert_allclose(first.loc[last, "return"], one.loc[last, "return"], rtol=1e-6)


def test_sampled_batches_do_not_depend_on_the_workers(ppo: PPO) -> None:
    # the workers share out whole batches ([0, 1, 2, 3] and [4, 5], not [0, 1, 2] and [3, 4, 5]): the same draws
    kwargs: dict[str, Any] = dict(n_episodes=6, deterministic=False, batch_size=2)
    pd.testing.assert_frame_equal(
        evaluate_robustness(ppo, "Pendulum-v1", **kwargs), evaluate_robustness(ppo, "Pendulum-v1", n_jobs=2, **kwargs)
    )


def test_fixed_predictor_falls_back_to_one_episode_at_a_time() -> None:
    lqr = optimal_predictor("DoubleIntegrator-v0")  # counts its steps in predict's state: no batches
    kwargs: dict[str, Any] = dict(params={"dt": [0.5, 1.0]}, n_episodes=5, discount=0.99)
    pd.testing.assert_frame_equal(
        evaluate_robustness({"lqr": lqr}, "DoubleIntegrator-v0", **kwargs),
        evaluate_robustness({"lqr": lqr}, "DoubleIntegrator-v0", batch_size=4, **kwargs),
    )


def test_attacked_cells_fall_back_to_one_episode_at_a_time(td3: TD3) -> None:
    kwargs: dict[str, Any] = dict(n_episodes=1, obs_attacks=["uniform", "fgsm"], eps=[0.1], attack_n_episodes=3)
    one = evaluate_robustness(td3, "Pendulum-v1", **kwargs)
    batched = evaluate_robustness(td3, "Pendulum-v1", batch_size=4, **kwargs)
    attacked = one["attack"] != "none"
    assert attacked.sum() == 6
    pd.testing.assert_frame_equal(one[attacked], batched[attacked])
    _assert_same_table(one, batched)


def test_when_episodes_are_batched(td3: TD3, dqn: DQN) -> None:
    cell = Cell((1.0,))

    def batched(model: Any, deterministic: bool = True, where: Cell = cell) -> bool:
        return plays_in_batches(Contender("m", 0, model), where, deterministic)

    assert batched(td3) and batched(td3.policy) and batched(td3, deterministic=False)
    assert not batched(td3, where=Cell((1.0,), attack="fgsm", eps=0.1))
    assert batched(dqn) and not batched(dqn, deterministic=False)  # ε-greedy: one coin per predict call
    assert batched(dqn.policy, deterministic=False)
    recurrent = RecurrentPPO("MlpLstmPolicy", "Pendulum-v1", n_steps=8, batch_size=8, policy_kwargs=NET)
    assert not batched(recurrent) and not batched(recurrent.policy)
    assert not batched(optimal_predictor("DoubleIntegrator-v0"))
    assert batched(CVaRActorCritic("MlpPolicy", "Pendulum-v1", threshold=100.0, policy_kwargs=NET))
    wrapped = TD3("MlpPolicy", "Pendulum-v1", policy_kwargs=NET)
    wrapped.wrap_env = lambda env: env  # type: ignore[attr-defined]  # an unknown wrap_env: no batches
    assert not batched(wrapped)


class NaNOnOneState(BasePolicy):
    """Zero torque, but a NaN action in one given state (the first of an episode the test picks)."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space, state: np.ndarray) -> None:
        super().__init__(observation_space, action_space)
        self.state = th.as_tensor(state, dtype=th.float32)

    def forward(self, *args: Any, **kwargs: Any) -> th.Tensor:
        raise NotImplementedError

    def _predict(self, observation: Any, deterministic: bool = False) -> th.Tensor:
        actions = th.zeros(len(observation), 1)  # (B, 1)
        hit = th.isclose(observation, self.state).all(dim=1)  # (B,)
        actions[hit] = float("nan")
        return actions


def test_non_finite_action_in_a_batch_names_the_episode() -> None:
    env = gym.make("Pendulum-v1")
    state, _ = env.reset(seed=12)  # episode 2 of seed 10
    policy = NaNOnOneState(env.observation_space, env.action_space, state)
    env.close()
    kwargs: dict[str, Any] = dict(params={"m": [2.0]}, n_episodes=4, seed=10)
    with pytest.raises(ValueError, match=r"non-finite action") as one:
        evaluate_robustness({"broken": policy}, "Pendulum-v1", **kwargs)
    with pytest.raises(ValueError, match=r"non-finite action") as batched:
        evaluate_robustness({"broken": policy}, "Pendulum-v1", batch_size=4, **kwargs)
    assert str(batched.value) == str(one.value)
    assert (
        "model 'broken' returned a non-finite action array([nan], dtype=float32) at m=2, episode 2 (seed 12), step 0"
        in str(batched.value)
    )


class BreaksAtStepTwo(gym.Env):
    """A one-dimensional env whose episode with seed 12 returns a NaN observation or reward at its step 2."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, broken: str = "observation") -> None:
        self.broken = broken
        self.seed_, self.t = 0, 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.seed_, self.t = seed or 0, 0
        return np.zeros(1, np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        nan = self.seed_ == 12 and self.t == 2
        obs = np.full(1, np.nan if nan and self.broken == "observation" else 0.0, np.float32)
        return obs, float("nan") if nan and self.broken == "reward" else 1.0, False, self.t == 5, {}


@pytest.mark.parametrize("broken", ["observation", "reward"])
@pytest.mark.filterwarnings("ignore::UserWarning")  # gymnasium's passive checker warns of the NaN first
def test_non_finite_env_output_in_a_batch_names_the_episode(broken: str) -> None:
    env_id = f"sb3_robust_test/Breaks{broken.title()}-v0"
    if env_id not in registry:
        register(env_id, entry_point=BreaksAtStepTwo, kwargs={"broken": broken})
    model = TD3("MlpPolicy", gym.make(env_id), policy_kwargs=NET, seed=0)
    messages = []
    for batch_size in (1, 4):
        with pytest.raises(ValueError, match=f"non-finite {broken}") as error:
            evaluate_robustness(model, env_id, n_episodes=4, seed=10, batch_size=batch_size)
        messages.append(str(error.value))
    assert messages[0] == messages[1]
    assert "at nominal parameters, episode 2 (seed 12), step" in messages[1]


@pytest.mark.parametrize(
    ("batch_size", "error", "match"),
    [
        (0, ValueError, "batch_size must be .*got 0"),
        (2.5, TypeError, "batch_size must be an int, got 2.5"),
        (True, TypeError, "batch_size"),
    ],
)
def test_invalid_batch_size(td3: TD3, batch_size: Any, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        evaluate_robustness(td3, "Pendulum-v1", n_episodes=1, batch_size=batch_size)


def test_spec_batch_size(tmp_path: Path) -> None:
    spec: dict[str, Any] = {
        "name": "batches",
        "envs": ["Pendulum-v1"],
        "seeds": [0],
        "budget": 300,
        "contenders": [{"name": "td3", "algo": "td3"}],
        "evaluation": {"episodes": 2},
    }
    path = tmp_path / "spec.yml"
    path.write_text(yaml.safe_dump(spec))
    default = load_spec(path)
    assert "batch_size" not in default.evaluations["main"].arguments  # the default keeps a spec's hash
    spec["evaluation"]["batch_size"] = 1
    path.write_text(yaml.safe_dump(spec))
    assert load_spec(path).hash == default.hash
    spec["evaluation"]["batch_size"] = 8
    path.write_text(yaml.safe_dump(spec))
    assert load_spec(path).evaluations["main"].arguments["batch_size"] == 8


def test_cli_batch_size(capsys: pytest.CaptureFixture[str]) -> None:
    from sb3_robust.zoo.robustness import _check_numbers, build_parser

    parser = build_parser()
    arguments = _check_numbers(
        parser, parser.parse_args(["--env", "Pendulum-v1", "--model", "td3=m.zip", "--batch-size", "16"])
    )
    assert arguments["batch_size"] == 16
    with pytest.raises(SystemExit):
        _check_numbers(parser, parser.parse_args(["--env", "Pendulum-v1", "--model", "td3=m.zip", "--batch-size", "0"]))
    assert "--batch-size must be in [1, " in capsys.readouterr().err
