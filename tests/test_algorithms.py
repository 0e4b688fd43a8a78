"""Shared tests of every sb3_robust algorithm, driven by one ALGO_CASES table (add a row per new algorithm)."""

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv
from stable_baselines3.common.noise import NormalActionNoise

from sb3_robust import ActionRobustDDPG


def _ar_ddpg_extra_state(model: ActionRobustDDPG) -> dict[str, Any]:
    return {
        "adversary": {k: v.clone() for k, v in model.policy.adversary.state_dict().items()},
        "adversary_target": {k: v.clone() for k, v in model.policy.adversary_target.state_dict().items()},
        "adversary_optimizer_steps": [
            s["step"].item() for s in model.policy.adversary.optimizer.state_dict()["state"].values()
        ],
        "n_adversary_actions": model._n_adversary_actions,
        "n_policy_actions": model._n_policy_actions,
        "mixture_rng": model._mixture_rng.bit_generator.state,
        "hyperparams": (model.mixture, model.alpha, model.n_actor_steps, model.flip_schedule, model.other_player),
    }


@dataclass
class AlgoCase:
    """One algorithm configuration for the shared tests."""

    id: str
    algo: type[BaseAlgorithm]
    env_id: str
    kwargs: dict[str, Any]
    # extra (non-network-parameter) state that save/load must keep
    extra_state: Any = None
    unsupported_env_id: str = "CartPole-v1"
    learn_steps: int = 200
    policy: str = "MlpPolicy"
    tags: tuple[str, ...] = field(default_factory=tuple)


TINY_OFF_POLICY = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[16]))

ALGO_CASES = [
    AlgoCase(
        "ar_ddpg_pr",
        ActionRobustDDPG,
        "Pendulum-v1",
        dict(mixture="probabilistic", alpha=0.3, n_actor_steps=2, **TINY_OFF_POLICY),
        extra_state=_ar_ddpg_extra_state,
    ),
    AlgoCase(
        "ar_ddpg_nr",
        ActionRobustDDPG,
        "Pendulum-v1",
        dict(mixture="noisy", alpha=0.2, n_actor_steps=1, other_player="online", **TINY_OFF_POLICY),
        extra_state=_ar_ddpg_extra_state,
    ),
]


def _make(case: AlgoCase, env: Any = None, **overrides: Any) -> BaseAlgorithm:
    kwargs = {**case.kwargs, **overrides}
    return case.algo(case.policy, env if env is not None else case.env_id, **kwargs)


def _params(model: BaseAlgorithm) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def _assert_same_state(a: Any, b: Any) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same_state(a[key], b[key])
    elif isinstance(a, th.Tensor):
        th.testing.assert_close(a, b, rtol=0, atol=0)
    else:
        assert a == b


pytestmark = pytest.mark.parametrize("case", ALGO_CASES, ids=[c.id for c in ALGO_CASES])


def test_run_smoke(case: AlgoCase) -> None:
    model = _make(case, seed=0)
    model.learn(case.learn_steps)
    assert model.num_timesteps == case.learn_steps
    assert model._n_updates > 0


def test_save_load(case: AlgoCase, tmp_path) -> None:
    model = _make(case, seed=1)
    model.learn(case.learn_steps)
    obs = np.stack([model.observation_space.sample() for _ in range(5)])
    before_action, _ = model.predict(obs, deterministic=True)
    before_params = _params(model)
    before_extra = case.extra_state(model) if case.extra_state else None
    model.save(tmp_path / "model.zip")
    del model

    loaded = case.algo.load(tmp_path / "model.zip", env=make_vec_env(case.env_id, n_envs=1))
    _assert_same_state(before_params, _params(loaded))
    after_action, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(before_action, after_action)
    if case.extra_state:
        _assert_same_state(before_extra, case.extra_state(loaded))
    # learning continues from where it stopped
    n_updates = loaded._n_updates
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == case.learn_steps + 100
    assert loaded._n_updates > n_updates
    changed = [k for k, v in _params(loaded).items() if not th.equal(v, before_params[k])]
    assert changed, "no parameter changed after learning continued"


def test_seeded_determinism(case: AlgoCase) -> None:
    runs = []
    for _ in range(2):
        model = _make(case, seed=3, action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)))
        model.learn(case.learn_steps)
        runs.append(_params(model))
    _assert_same_state(runs[0], runs[1])


def test_predict_shapes(case: AlgoCase) -> None:
    model = _make(case, seed=0)
    single = model.observation_space.sample()
    action, state = model.predict(single, deterministic=True)
    assert action.shape == model.action_space.shape
    assert state is None
    batch = np.stack([model.observation_space.sample() for _ in range(7)])
    actions, _ = model.predict(batch, deterministic=True)
    assert actions.shape == (7, *model.action_space.shape)
    assert np.all(actions >= model.action_space.low) and np.all(actions <= model.action_space.high)


def test_unsupported_action_space(case: AlgoCase) -> None:
    with pytest.raises(TypeError, match="action_space"):
        _make(case, env=case.unsupported_env_id)


def test_multi_env(case: AlgoCase) -> None:
    env = make_vec_env(case.env_id, n_envs=2, seed=0)
    model = _make(case, env=env, seed=0)
    model.learn(case.learn_steps)
    assert model.num_timesteps >= case.learn_steps
    assert model.replay_buffer.pos * 2 >= case.learn_steps or model.replay_buffer.full


def test_callbacks_and_progress_bar(case: AlgoCase, tmp_path) -> None:
    model = _make(case, seed=0)
    eval_callback = EvalCallback(
        make_vec_env(case.env_id, n_envs=1), n_eval_episodes=1, eval_freq=100, log_path=str(tmp_path), warn=False
    )
    checkpoint = CheckpointCallback(save_freq=100, save_path=str(tmp_path / "ckpt"))
    model.learn(case.learn_steps, callback=[eval_callback, checkpoint], progress_bar=True)
    assert (tmp_path / "evaluations.npz").is_file()
    assert len(list((tmp_path / "ckpt").glob("*.zip"))) >= 1
    # the checkpoint loads back
    case.algo.load(next((tmp_path / "ckpt").glob("*.zip")))


@pytest.mark.skipif(not th.cuda.is_available(), reason="no CUDA device")
def test_cuda(case: AlgoCase, tmp_path) -> None:
    model = _make(case, seed=0, device="cuda")
    assert model.device.type == "cuda"
    model.learn(case.learn_steps)
    model.save(tmp_path / "model.zip")
    loaded = case.algo.load(tmp_path / "model.zip", device="cuda")
    obs = model.observation_space.sample()
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_her_multi_input(case: AlgoCase) -> None:
    """Goal-conditioned Dict observations with SB3's HerReplayBuffer and the MultiInputPolicy."""
    env = BitFlippingEnv(n_bits=4, continuous=True, max_steps=4)
    model = case.algo(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=2, goal_selection_strategy="future"),
        **{**case.kwargs, "learning_starts": 50},
        seed=0,
    )
    model.learn(150)
    assert model._n_updates > 0
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == env.action_space.shape
