"""
RobustDQN: the exact reduction to double DQN, the dueling head, the observation adversary (bound, zero-sum
bookkeeping, alternating phases with the frozen player bitwise unchanged), the worst-fraction replay buffer, logging,
save/load of the extra state, and the argument checks at construction and after ``load()``.
"""

import copy
import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN, HerReplayBuffer
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv, FakeImageEnv
from stable_baselines3.common.logger import configure
from test_divergence_guard import BadReward
from torch.nn import functional as F

from sb3_robust import RobustDQN
from sb3_robust.common.callbacks import DivergenceError
from sb3_robust.robust_dqn import WorstFractionReplayBuffer, adversary_reward
from sb3_robust.robust_dqn import robust_dqn as robust_dqn_module
from sb3_robust.robust_dqn.buffers import n_admitted, worst_episodes
from sb3_robust.robust_dqn.policies import DuelingQNetwork, RobustDQNPolicy
from sb3_robust.wrappers import ParameterRandomizationWrapper

TINY = dict(learning_starts=50, batch_size=32, buffer_size=2_000, policy_kwargs=dict(net_arch=[16]))
ADVERSARY = dict(adversary_budget=0.05, attenuation=2.0, protagonist_steps=2, adversary_steps=1)


def _state(module: th.nn.Module) -> dict[str, th.Tensor]:
    return {key: value.detach().clone() for key, value in module.state_dict().items()}


def _optimizer_state(optimizer: th.optim.Optimizer) -> list[th.Tensor]:
    return [tensor.clone() for state in optimizer.state_dict()["state"].values() for tensor in state.values()]


def _assert_equal_states(a: dict[str, th.Tensor], b: dict[str, th.Tensor]) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert th.equal(a[key], b[key]), key


def _filled(model: RobustDQN, steps: int = 300) -> RobustDQN:
    """A model whose buffer holds ``steps`` transitions of its warm-up (no gradient step yet)."""
    model.learning_starts = steps
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "no gradient step will be taken": the point here
        model.learn(steps)
    assert model._n_updates == 0
    return model


# ------------------------------------------------------------------------------------------------- exact reduction


def _double_dqn_half_mse_step(model: DQN, batch_size: int) -> None:
    """One update of double DQN with ½·MSE, written out on SB3's DQN (whose own train() uses Huber, no double Q)."""
    model.policy.set_training_mode(True)
    data = model.replay_buffer.sample(batch_size)
    with th.no_grad():
        next_actions = model.q_net(data.next_observations).argmax(dim=1, keepdim=True)
        next_q = th.gather(model.q_net_target(data.next_observations), 1, next_actions)
        target = data.rewards + (1 - data.dones) * model.gamma * next_q
    current = th.gather(model.q_net(data.observations), 1, data.actions.long())
    loss = 0.5 * F.mse_loss(current, target)
    model.policy.optimizer.zero_grad()
    loss.backward()
    th.nn.utils.clip_grad_norm_(model.policy.parameters(), model.max_grad_norm)
    model.policy.optimizer.step()


def test_reduces_to_double_dqn_with_half_mse() -> None:
    """α = 2, c = 1, adversary off, ε = 1: the same updates as double DQN with ½·MSE from the same weights and batch."""
    kwargs = dict(learning_rate=1e-3, gamma=0.98, seed=0, **TINY)
    plain_q_net = {**kwargs, "policy_kwargs": dict(net_arch=[16], dueling=False)}
    robust = _filled(RobustDQN("MlpPolicy", "CartPole-v1", loss_alpha=2.0, loss_scale=1.0, **plain_q_net))
    reference = DQN("MlpPolicy", "CartPole-v1", **kwargs)
    assert type(robust.replay_buffer) is ReplayBuffer and robust.policy.adversary is None
    reference.policy.load_state_dict(robust.policy.state_dict())
    reference.policy.optimizer.load_state_dict(robust.policy.optimizer.state_dict())
    reference.replay_buffer = copy.deepcopy(robust.replay_buffer)
    robust._current_progress_remaining = reference._current_progress_remaining = 1.0
    for step in range(4):
        np.random.seed(step)
        robust.train(gradient_steps=1, batch_size=32)
        np.random.seed(step)
        _double_dqn_half_mse_step(reference, 32)
        _assert_equal_states(_state(reference.q_net), _state(robust.q_net))
    assert robust._n_updates == 4


def test_dueling_reduction_against_an_explicit_reference() -> None:
    """The dueling network too: RobustDQN's update equals double DQN with ½·MSE written out on a copy of it."""
    robust = _filled(RobustDQN("MlpPolicy", "CartPole-v1", loss_alpha=2.0, loss_scale=1.0, seed=1, **TINY))
    assert isinstance(robust.q_net, DuelingQNetwork)
    reference = copy.deepcopy(robust)
    for step in range(3):
        np.random.seed(10 + step)
        robust.train(gradient_steps=1, batch_size=32)
        np.random.seed(10 + step)
        _double_dqn_half_mse_step(reference, 32)  # type: ignore[arg-type]
        _assert_equal_states(_state(reference.q_net), _state(robust.q_net))


def test_barron_loss_is_the_td_loss() -> None:
    """Another α changes the update (the loss is not always ½·MSE): α = 0 (Cauchy) with c = 0.1 differs from α = 2."""
    models = [
        _filled(RobustDQN("MlpPolicy", "CartPole-v1", loss_alpha=a, loss_scale=c, seed=2, **TINY))
        for a, c in ((2.0, 1.0), (0.0, 0.1))
    ]
    models[1].policy.load_state_dict(models[0].policy.state_dict())
    models[1].replay_buffer = copy.deepcopy(models[0].replay_buffer)
    for model in models:
        np.random.seed(0)
        model.train(gradient_steps=1, batch_size=32)
    assert any(
        not th.equal(a, b) for a, b in zip(_state(models[0].q_net).values(), _state(models[1].q_net).values(), strict=True)
    )


def test_dueling_head() -> None:
    """Q = V + A − mean A, the aggregation written out from the two streams."""
    model = RobustDQN("MlpPolicy", "Acrobot-v1", seed=0, **TINY)
    obs = th.as_tensor(np.stack([model.observation_space.sample() for _ in range(6)]))
    q_net = model.q_net
    streams = q_net.value_and_advantage(obs)
    value, advantage = streams[:, :1], streams[:, 1:]
    q_values = q_net(obs)
    assert q_values.shape == (6, 3)
    th.testing.assert_close(q_values, value + advantage - advantage.mean(dim=1, keepdim=True))
    th.testing.assert_close(q_values.mean(dim=1, keepdim=True), value)  # the mean of Q over the actions is V
    assert "aggregation" not in q_net.state_dict()  # a constant, not a saved parameter


# ------------------------------------------------------------------------------------------------- the adversary


def test_perturbation_respects_its_bound() -> None:
    model = RobustDQN("MlpPolicy", "CartPole-v1", seed=0, **TINY, **ADVERSARY)
    with th.no_grad():
        for parameter in model.adversary.parameters():
            parameter.mul_(1000.0)  # saturate the tanh
    obs = th.as_tensor(np.random.default_rng(0).normal(0, 100, size=(64, 4)), dtype=th.float32)
    w = model.perturbation(obs)
    assert w.shape == obs.shape
    assert w.abs().max().item() <= 0.05
    assert w.abs().max().item() > 0.049  # saturated: the bound is reached, not an arbitrary smaller one
    perturbed = model.perturb(obs.numpy())
    # s + w is rounded to float32: up to one ulp of the largest |s| beyond the bound
    assert np.abs(perturbed - obs.numpy()).max() <= 0.05 + np.spacing(np.abs(obs.numpy()).max())
    # a single observation keeps its shape
    assert model.perturb(obs.numpy()[0]).shape == (4,)
    # adversary off: the identity
    plain = RobustDQN("MlpPolicy", "CartPole-v1", seed=0, **TINY)
    np.testing.assert_array_equal(plain.perturb(obs.numpy()), obs.numpy())
    assert th.count_nonzero(plain.perturbation(obs)) == 0


def test_rewards_sum_as_the_seed_states() -> None:
    """Zero-sum bookkeeping: r₂ = −(r₁ + γ_H²·wᵀw), so r₁ + r₂ = −γ_H²·wᵀw."""
    generator = th.Generator().manual_seed(0)
    rewards = th.randn(8, generator=generator)
    w = 0.1 * th.randn(8, 4, generator=generator)
    r2 = adversary_reward(rewards, w, attenuation=3.0)
    th.testing.assert_close(rewards + r2, -9.0 * (w**2).sum(dim=1))
    # (B, 1) rewards keep their shape; no perturbation, no cost: plain zero sum
    assert adversary_reward(rewards[:, None], w, 3.0).shape == (8, 1)
    th.testing.assert_close(adversary_reward(rewards, th.zeros_like(w), 3.0), -rewards)


def test_adversary_loss_pays_for_its_perturbation() -> None:
    """The adversary's loss is the protagonist's value plus γ_H²·wᵀw (mean over the batch)."""
    model = RobustDQN("MlpPolicy", "CartPole-v1", seed=0, adversary_temperature=0.5, **TINY, **ADVERSARY)
    obs = th.as_tensor(np.stack([model.observation_space.sample() for _ in range(16)]))
    loss, w = model._adversary_loss(obs)
    with th.no_grad():
        choice = F.softmax(model.q_net(obs + w) / 0.5, dim=1)
        value = (choice * model.q_net(obs)).sum(dim=1)
        expected = (value + 4.0 * (w**2).sum(dim=1)).mean()
    th.testing.assert_close(loss.detach(), expected)
    loss.backward()
    assert all(p.grad is None for p in model.q_net.parameters()), "the protagonist got a gradient"
    assert all(p.grad is not None for p in model.adversary.parameters())


def test_phase_schedule() -> None:
    model = RobustDQN("MlpPolicy", "CartPole-v1", **TINY, **{**ADVERSARY, "protagonist_steps": 3, "adversary_steps": 2})
    assert [model.is_adversary_step(i) for i in range(1, 11)] == [False] * 3 + [True] * 2 + [False] * 3 + [True] * 2
    plain = RobustDQN("MlpPolicy", "CartPole-v1", **TINY)
    assert not any(plain.is_adversary_step(i) for i in range(1, 11))


def _bn_model(**kwargs: Any) -> RobustDQN:
    from tests.test_algorithms import BatchNormDropoutExtractor

    policy_kwargs = dict(net_arch=[16], features_extractor_class=BatchNormDropoutExtractor)
    return RobustDQN("MlpPolicy", "CartPole-v1", seed=0, **{**TINY, "policy_kwargs": policy_kwargs}, **ADVERSARY, **kwargs)


@pytest.mark.parametrize("batch_norm", [False, True], ids=["mlp", "batch-norm"])
def test_frozen_player_is_bitwise_unchanged(batch_norm: bool) -> None:
    """In a protagonist phase the adversary (weights, batch-norm statistics, optimizer) is bitwise unchanged, and the
    protagonist in an adversary phase; the player that trains changes."""
    model = _filled(_bn_model() if batch_norm else RobustDQN("MlpPolicy", "CartPole-v1", seed=0, **TINY, **ADVERSARY))
    model._current_progress_remaining = 1.0
    phases = []
    for _ in range(6):
        before = (_state(model.q_net), _optimizer_state(model.policy.optimizer))
        before_adversary = (_state(model.adversary), _optimizer_state(model.adversary.optimizer))
        adversary_step = model.is_adversary_step(model._n_updates + 1)
        phases.append(adversary_step)
        model.train(gradient_steps=1, batch_size=32)
        frozen, trained = (before, before_adversary) if adversary_step else (before_adversary, before)
        frozen_net, trained_net = (model.q_net, model.adversary) if adversary_step else (model.adversary, model.q_net)
        frozen_opt = model.policy.optimizer if adversary_step else model.adversary.optimizer
        _assert_equal_states(frozen[0], _state(frozen_net))
        after_opt = _optimizer_state(frozen_opt)
        assert len(after_opt) == len(frozen[1]) and all(th.equal(a, b) for a, b in zip(after_opt, frozen[1], strict=True))
        assert any(not th.equal(v, trained[0][k]) for k, v in _state(trained_net).items()), "the training player did not move"
    assert phases == [False, False, True, False, False, True]


def test_protagonist_trains_on_the_perturbed_observations() -> None:
    """With the adversary on, the protagonist's TD loss is computed on s + w(s) and s′ + w(s′)."""
    model = _filled(RobustDQN("MlpPolicy", "CartPole-v1", seed=0, loss_alpha=2.0, **TINY, **ADVERSARY))
    data = model.replay_buffer.sample(32)
    clean = model._td_loss(data, perturbed=False)
    seen = model._td_loss(data, perturbed=True)
    manual = copy.copy(data)
    with th.no_grad():
        manual = data._replace(
            observations=data.observations + model.perturbation(data.observations),
            next_observations=data.next_observations + model.perturbation(data.next_observations),
        )
    th.testing.assert_close(seen, model._td_loss(manual, perturbed=False))
    assert not th.equal(clean, seen)


def test_rollouts_act_on_the_perturbed_observation() -> None:
    """After the warm-up the protagonist acts greedily on s + w(s) (exploration off); predict() (evaluation) on s."""
    model = RobustDQN(
        "MlpPolicy", "CartPole-v1", seed=0, exploration_final_eps=0.0, exploration_initial_eps=0.0, **TINY, **ADVERSARY
    )
    model.learn(60)  # past learning_starts=50
    with th.no_grad():
        for parameter in model.adversary.parameters():
            parameter.mul_(1000.0)  # a saturated adversary: the perturbation is as large as the budget allows
    rng = np.random.default_rng(0)
    observations = rng.normal(0.0, 0.05, size=(200, 4)).astype(np.float32)  # near the decision boundary
    disagree = 0
    for obs in observations:
        model._last_obs = obs[None]
        action, buffer_action = model._sample_action(model.learning_starts)
        np.testing.assert_array_equal(action, buffer_action)
        expected, _ = model.predict(model.perturb(obs[None]), deterministic=True)
        np.testing.assert_array_equal(action, expected)
        clean, _ = model.predict(obs[None], deterministic=True)
        disagree += int(clean[0] != action[0])
    assert disagree > 0, "the perturbation never changed an action: the test cannot tell s + w from s"


def test_warm_up_and_exploration_ignore_the_adversary() -> None:
    """Random actions (warm-up, ε-greedy) draw what DQN draws: the same stream with the adversary on or off."""
    runs = []
    for budget in (0.0, 0.05):
        model = RobustDQN(
            "MlpPolicy",
            "CartPole-v1",
            seed=0,
            exploration_initial_eps=1.0,
            exploration_fraction=1.0,
            exploration_final_eps=1.0,
            **{**TINY, "learning_starts": 10},
            adversary_budget=budget,
        )
        model.learn(40)
        runs.append(model.replay_buffer.actions[:40].copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_logs_the_adversary_and_the_buffer() -> None:
    model = RobustDQN("MlpPolicy", "CartPole-v1", seed=0, worst_fraction=0.5, worst_fraction_episodes=2, **TINY, **ADVERSARY)
    values: dict[str, list[float]] = {}
    logger = configure(None, [])
    original = logger.record

    def record(key: str, value: Any, exclude: Any = None) -> None:
        values.setdefault(key, []).append(value)
        original(key, value, exclude)

    logger.record = record  # type: ignore[method-assign]
    model.set_logger(logger)
    model.learn(300)
    for key in ("train/loss", "train/adversary_loss", "train/perturbation_norm", "rollout/admitted_fraction"):
        assert key in values, f"{key} not logged: {sorted(values)}"
    assert all(0 < norm <= 0.05 for norm in values["train/perturbation_norm"])
    assert all(0 < fraction <= 1 for fraction in values["rollout/admitted_fraction"])
    assert values["rollout/admitted_fraction"][-1] == model.replay_buffer.admitted_fraction


# --------------------------------------------------------------------------------------- the worst-fraction buffer


def _episode(buffer: WorstFractionReplayBuffer, rewards: list[float], marker: float, truncate: bool = False) -> None:
    """Add one episode (one env): its observations carry ``marker`` so the admitted ones can be told apart."""
    for step, reward in enumerate(rewards):
        last = step == len(rewards) - 1
        obs = np.full((1, 4), marker, dtype=np.float32)
        info = {"TimeLimit.truncated": last and truncate}
        buffer.add(obs, obs + 1, np.array([[step % 2]]), np.array([reward]), np.array([last]), [info])


def _buffer(**kwargs: Any) -> WorstFractionReplayBuffer:
    space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float32)
    return WorstFractionReplayBuffer(100, space, spaces.Discrete(2), device="cpu", **kwargs)


def test_admitted_count() -> None:
    assert [n_admitted(f, 10) for f in (0.01, 0.1, 0.25, 0.3, 0.7, 1.0)] == [1, 1, 3, 3, 7, 10]
    assert n_admitted(0.5, 3) == 2 and n_admitted(1.0, 1) == 1


def test_worst_episodes_ties_are_broken_by_order() -> None:
    assert worst_episodes([5.0, 3.0, 9.0, 3.0, 7.0, 3.0], 2) == [1, 3]
    assert worst_episodes([1.0, 1.0, 1.0], 2) == [0, 1]
    assert worst_episodes([2.0, -1.0, 0.0], 3) == [0, 1, 2]


def test_buffer_admits_exactly_the_lowest_return_episodes() -> None:
    """Ten episodes of known returns (ties included), ε = 0.3: the three lowest, ties by order, in the order they came."""
    buffer = _buffer(worst_fraction=0.3, n_episodes=10)
    episodes = [[1.0] * 5, [2.0, -3.0], [0.5] * 4, [-1.0], [4.0] * 2, [-0.5, -0.5], [3.0], [-1.0], [0.0] * 3, [10.0]]
    returns = [sum(e) for e in episodes]  # 5, -1, 2, -1, 8, -1, 3, -1, 0, 10: the ties at -1 are 1, 3, 5, 7
    for index, rewards in enumerate(episodes[:-1]):
        _episode(buffer, rewards, marker=index)
    assert buffer.size() == 0  # a round is ranked only when its N-th episode ends
    _episode(buffer, episodes[-1], marker=9)
    admitted = [1, 3, 5]
    assert sorted(np.argsort(returns, kind="stable")[:3]) == admitted
    n = sum(len(episodes[i]) for i in admitted)
    assert buffer.size() == n
    markers = buffer.observations[:n, 0, 0]
    np.testing.assert_array_equal(markers, np.concatenate([[i] * len(episodes[i]) for i in admitted]))
    np.testing.assert_array_equal(buffer.rewards[:n, 0], np.concatenate([episodes[i] for i in admitted]))
    np.testing.assert_array_equal(buffer.next_observations[:n, 0, 0], markers + 1)
    assert (buffer.n_episodes_ranked, buffer.n_episodes_admitted) == (10, 3)
    assert buffer.n_transitions_admitted == n and buffer.n_transitions_ranked == sum(map(len, episodes))
    assert buffer.admitted_fraction == n / sum(map(len, episodes))
    assert buffer.finished == [] and buffer.staged == [[]]


def test_buffer_keeps_time_outs_and_dones() -> None:
    buffer = _buffer(worst_fraction=1.0, n_episodes=2)
    _episode(buffer, [1.0, 1.0], marker=0, truncate=True)
    _episode(buffer, [1.0], marker=1)
    np.testing.assert_array_equal(buffer.dones[:3, 0], [0, 1, 1])
    np.testing.assert_array_equal(buffer.timeouts[:3, 0], [0, 1, 0])
    # a sample masks the time-out's done (not terminal) and keeps the termination
    data = buffer._get_samples(np.array([1, 2]))
    np.testing.assert_array_equal(data.dones.numpy().ravel(), [0, 1])


def test_buffer_with_several_envs() -> None:
    """Each env stages its own episode; episodes are ranked in the order they finish."""
    space = spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float32)
    buffer = WorstFractionReplayBuffer(50, space, spaces.Discrete(2), device="cpu", n_envs=2, worst_fraction=0.5, n_episodes=2)
    # env 0: rewards 5, 5 (ends at step 2); env 1: rewards 1, 1, 1 (ends at step 3)
    steps = [
        ([0.0, 10.0], [5.0, 1.0], [False, False]),
        ([1.0, 11.0], [5.0, 1.0], [True, False]),
        ([2.0, 12.0], [0.0, 1.0], [False, True]),
    ]
    for obs, rewards, dones in steps:
        obs = np.array(obs, dtype=np.float32)[:, None]
        buffer.add(obs, obs, np.zeros((2, 1)), np.array(rewards), np.array(dones), [{}, {}])
    # env 0's episode (return 10) finished first, env 1's (return 3) second: env 1's is the worst half
    np.testing.assert_array_equal(buffer.observations[: buffer.size(), 0, 0], [10.0, 11.0, 12.0])
    assert buffer.staged[0] and buffer.n_transitions_added == 6
    buffer.discard_partial_episodes()
    assert buffer.staged == [[], []]


def test_buffer_warm_start_admits_every_episode() -> None:
    buffer = _buffer(worst_fraction=0.5, n_episodes=2)
    buffer.admit_all = True
    _episode(buffer, [1.0], marker=0)
    _episode(buffer, [2.0], marker=1)
    assert buffer.n_episodes_admitted == 2
    buffer.admit_all = False
    _episode(buffer, [1.0], marker=2)
    _episode(buffer, [2.0], marker=3)
    assert buffer.n_episodes_admitted == 3
    np.testing.assert_array_equal(buffer.observations[:3, 0, 0], [0, 1, 2])


def test_worst_fraction_start() -> None:
    """Before worst_fraction_start every episode is admitted, after it the worst fraction only."""
    model = RobustDQN(
        "MlpPolicy", "CartPole-v1", worst_fraction=0.5, worst_fraction_episodes=2, worst_fraction_start=200, seed=0, **TINY
    )
    model.learn(200)
    buffer = model.replay_buffer
    ranked, admitted = buffer.n_episodes_ranked, buffer.n_episodes_admitted
    assert ranked >= 4 and admitted >= ranked - 2  # all, but perhaps the round ranked at the boundary
    model.learn(300, reset_num_timesteps=False)
    assert buffer.n_episodes_admitted - admitted < buffer.n_episodes_ranked - ranked
    assert buffer.n_episodes_admitted - admitted >= (buffer.n_episodes_ranked - ranked) // 2


def test_worst_fraction_selects_the_buffer() -> None:
    assert type(RobustDQN("MlpPolicy", "CartPole-v1", **TINY).replay_buffer) is ReplayBuffer
    model = RobustDQN("MlpPolicy", "CartPole-v1", worst_fraction=0.2, worst_fraction_episodes=5, **TINY)
    assert isinstance(model.replay_buffer, WorstFractionReplayBuffer)
    assert (model.replay_buffer.worst_fraction, model.replay_buffer.n_episodes) == (0.2, 5)


def test_worst_fraction_on_a_randomised_cartpole() -> None:
    """EPOpt on CartPole with random pole mass and length: training runs and admits about ε of the episodes."""
    env = ParameterRandomizationWrapper(gym.make("CartPole-v1"), scale_ranges={"masspole": (0.5, 2.0), "length": (0.5, 2.0)})
    model = RobustDQN("MlpPolicy", env, worst_fraction=0.25, worst_fraction_episodes=4, seed=0, **TINY)
    model.learn(400)
    buffer = model.replay_buffer
    assert buffer.n_episodes_ranked >= 8 and buffer.n_episodes_admitted == buffer.n_episodes_ranked // 4
    assert model._n_updates > 0


def test_learn_restart_drops_the_partial_episodes() -> None:
    model = RobustDQN("MlpPolicy", "CartPole-v1", worst_fraction=0.5, worst_fraction_episodes=100, seed=0, **TINY)
    buffer = model.replay_buffer

    def held() -> int:
        return sum(map(len, buffer.staged)) + sum(map(len, buffer.finished))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # no gradient step: not needed here
        model.learn(32)  # train_freq=4: learn() stops on a multiple of 4 steps
        assert held() == 32  # nothing ranked yet (100 episodes per round)
        model.learn(8, reset_num_timesteps=False)  # the env is not reset: the episode goes on
        assert held() == 40
        partial = sum(map(len, buffer.staged))
        assert partial > 0
        model.learn(8)  # reset_num_timesteps=True resets the env: the unfinished episode is dropped
    assert held() == 40 - partial + 8


def test_buffer_state_survives_save_and_load(tmp_path) -> None:
    model = RobustDQN("MlpPolicy", "CartPole-v1", worst_fraction=0.5, worst_fraction_episodes=3, seed=0, **TINY, **ADVERSARY)
    model.learn(200)
    buffer = model.replay_buffer
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    loaded = RobustDQN.load(tmp_path / "model.zip", env=make_vec_env("CartPole-v1"), worst_fraction=0.25)
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    new = loaded.replay_buffer
    assert isinstance(new, WorstFractionReplayBuffer) and new.worst_fraction == 0.25 and new.n_episodes == 3
    for name in ("n_transitions_added", "n_episodes_ranked", "n_transitions_admitted", "pos"):
        assert getattr(new, name) == getattr(buffer, name), name
    assert [len(e) for e in new.staged] == [len(e) for e in buffer.staged]
    assert [len(e) for e in new.finished] == [len(e) for e in buffer.finished]
    np.testing.assert_array_equal(new.observations[: new.size()], buffer.observations[: buffer.size()])
    _assert_equal_states(_state(model.adversary), _state(loaded.adversary))
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.replay_buffer.n_transitions_added == buffer.n_transitions_added + 100


# ------------------------------------------------------------------------------------------------- other spaces


def test_her_and_images_with_the_adversary_off() -> None:
    """Dict (HER) and image observations train with the adversary off; the adversary refuses them."""
    env = BitFlippingEnv(n_bits=4, continuous=False, max_steps=4)
    model = RobustDQN(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        learning_starts=50,
        seed=0,
        policy_kwargs=dict(net_arch=[16]),
    )
    model.learn(120)
    assert model._n_updates > 0
    with pytest.raises(TypeError, match="observation_space"):
        RobustDQN("MultiInputPolicy", env, adversary_budget=0.1, **TINY)
    with pytest.raises(TypeError, match="observation_space"):
        RobustDQN("MultiInputPolicy", env, worst_fraction=0.5, **TINY)
    with pytest.raises(ValueError, match="replay_buffer_class"):
        RobustDQN("MultiInputPolicy", env, worst_fraction=0.5, replay_buffer_class=HerReplayBuffer, **TINY)
    image = FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=True)
    with pytest.raises(TypeError, match="observation_space"):
        RobustDQN("CnnPolicy", image, adversary_budget=0.1, buffer_size=100)


# ---------------------------------------------------------------------------------------------------- bad input

NAN = float("nan")
CONSTRUCTOR_CASES = [
    (dict(loss_alpha=NAN), ValueError, "loss_alpha"),
    (dict(loss_alpha="2"), TypeError, "loss_alpha"),
    (dict(loss_alpha=True), TypeError, "loss_alpha"),
    (dict(loss_alpha=float("inf")), ValueError, r"loss_alpha must be in \[-inf, 2\].*got inf"),
    (dict(loss_alpha=2.5), ValueError, r"loss_alpha must be in \[-inf, 2\]"),
    (dict(loss_scale=0.0), ValueError, "loss_scale"),
    (dict(loss_scale=-1.0), ValueError, "loss_scale"),
    (dict(loss_scale=float("inf")), ValueError, "loss_scale"),
    # float32 bounds: each of these used to pass and train to NaN (or overflow)
    (dict(loss_scale=1e-30), ValueError, r"loss_scale must be in \[0.0001, 10000\], got 1e-30"),
    (dict(loss_scale=1e30), ValueError, "loss_scale"),
    (dict(adversary_budget=1e30), ValueError, r"adversary_budget must be in \[0, 1000\], got 1e\+30"),
    (dict(attenuation=1e300), ValueError, r"attenuation must be in \[0, 1000\], got 1e\+300"),
    (dict(adversary_temperature=1e-30), ValueError, r"adversary_temperature must be in \[0.001, 1000\]"),
    (dict(adversary_temperature=1e30), ValueError, "adversary_temperature"),
    (dict(adversary_budget=-0.1), ValueError, "adversary_budget"),
    (dict(adversary_budget=NAN), ValueError, "adversary_budget"),
    (dict(adversary_budget="0.1"), TypeError, "adversary_budget"),
    (dict(attenuation=-1.0), ValueError, "attenuation"),
    (dict(attenuation=float("inf")), ValueError, "attenuation"),
    (dict(adversary_temperature=0.0), ValueError, "adversary_temperature"),
    (dict(protagonist_steps=0), ValueError, "protagonist_steps"),
    (dict(protagonist_steps=1.5), TypeError, "protagonist_steps"),
    (dict(adversary_steps=0), ValueError, "adversary_steps"),
    (dict(adversary_learning_rate=-1e-3), ValueError, "adversary_learning_rate"),
    (dict(adversary_learning_rate="fast"), TypeError, "adversary_learning_rate"),
    (dict(worst_fraction=0.0), ValueError, "worst_fraction"),
    (dict(worst_fraction=1.5), ValueError, "worst_fraction"),
    (dict(worst_fraction=NAN), ValueError, "worst_fraction"),
    (dict(worst_fraction_episodes=0), ValueError, "worst_fraction_episodes"),
    (dict(worst_fraction_episodes=2.0), TypeError, "worst_fraction_episodes"),
    (dict(worst_fraction_start=-1), ValueError, "worst_fraction_start"),
    (dict(worst_fraction_start=1e4), TypeError, "worst_fraction_start"),
    (dict(worst_fraction=0.5, n_steps=3), ValueError, "n_steps"),
    (dict(target_update_interval=0), ValueError, "target_update_interval"),
    (dict(exploration_fraction=1.5), ValueError, "exploration_fraction"),
    (dict(exploration_initial_eps=-0.1), ValueError, "exploration_initial_eps"),
    (dict(exploration_final_eps=NAN), ValueError, "exploration_final_eps"),
    (dict(max_grad_norm=0.0), ValueError, "max_grad_norm"),
    (dict(stats_window_size=0), ValueError, "stats_window_size"),
    (dict(policy_kwargs=dict(adversary=True)), ValueError, "adversary"),
    (dict(policy_kwargs=dict(dueling="yes")), TypeError, "dueling"),
    (dict(policy_kwargs=dict(adversary_net_arch="64")), TypeError, "adversary_net_arch"),
    (dict(policy_kwargs=dict(adversary_net_arch=[0])), ValueError, "adversary_net_arch"),
    (dict(policy_kwargs=dict(net_arch=[16, 0])), ValueError, r"net_arch.*got 0"),
    (dict(tau=0.0), ValueError, "tau"),
    (dict(batch_size=0), ValueError, "batch_size"),
]


@pytest.mark.parametrize("kwargs, error, match", CONSTRUCTOR_CASES, ids=[str(c[0]) for c in CONSTRUCTOR_CASES])
def test_constructor_rejects(kwargs: dict[str, Any], error: type[Exception], match: str, monkeypatch) -> None:
    # The check comes before any network is built (the policy is never constructed)
    monkeypatch.setattr(RobustDQNPolicy, "__init__", lambda *args, **kwargs: pytest.fail("policy built"))
    with pytest.raises(error, match=match):
        RobustDQN("MlpPolicy", "CartPole-v1", **kwargs)


def test_good_values_pass() -> None:
    model = RobustDQN(
        "MlpPolicy",
        "CartPole-v1",
        loss_alpha=-np.inf,
        loss_scale=np.float32(0.5),
        adversary_budget=np.float64(0.01),
        protagonist_steps=np.int64(3),
        worst_fraction=np.float32(0.5),
        worst_fraction_episodes=np.int32(2),
        adversary_learning_rate=lambda progress: 1e-4 * progress,
        **TINY,
    )
    model.learn(120)
    assert model._n_updates > 0 and type(model.protagonist_steps) is int and model.loss_alpha == -math.inf


_BOUNDS = dict(protagonist_steps=1, adversary_steps=1)
BOUND_CASES = [
    # the largest gradients: ½·(x/c)² at the smallest c, the largest budget and cost, the sharpest softmax
    dict(
        loss_alpha=2.0,
        loss_scale=robust_dqn_module.LOSS_SCALE_RANGE[0],
        adversary_budget=robust_dqn_module.ADVERSARY_BUDGET_MAX,
        attenuation=robust_dqn_module.ATTENUATION_MAX,
        adversary_temperature=robust_dqn_module.TEMPERATURE_RANGE[0],
    ),
    # the other ends: the largest c and T, Welsch's α = −inf
    dict(
        loss_alpha=-math.inf,
        loss_scale=robust_dqn_module.LOSS_SCALE_RANGE[1],
        adversary_budget=robust_dqn_module.ADVERSARY_BUDGET_MAX,
        attenuation=0.0,
        adversary_temperature=robust_dqn_module.TEMPERATURE_RANGE[1],
    ),
]


@pytest.mark.parametrize("kwargs", BOUND_CASES, ids=["small-scales", "large-scales"])
def test_trains_finite_at_the_bounds(kwargs: dict[str, Any]) -> None:
    """Every positive scale at its bound: both players train (the guard is on) and every weight stays finite."""
    model = RobustDQN("MlpPolicy", "CartPole-v1", seed=0, train_freq=1, **TINY, **_BOUNDS, **kwargs)
    model.learn(110)
    assert model._n_updates == 60
    assert all(th.isfinite(param).all() for param in model.policy.parameters())


def test_nan_reward_stops_learn_with_the_adversary_playing() -> None:
    """The default guard with the observation adversary on (tests/test_divergence_guard.py runs RobustDQN without it):
    the NaN reward at step 120 stops learn() after both players have trained, before either trains on it."""
    model = RobustDQN("MlpPolicy", BadReward(gym.make("CartPole-v1"), at=120), seed=0, train_freq=1, **TINY, **ADVERSARY)
    initial = _state(model.adversary)
    with pytest.raises(DivergenceError, match=r"^reward from env 0 at step 120 is nan") as info:
        model.learn(300)
    assert info.value.quantity == "reward" and model._n_updates == 69  # steps 51–119: none after the NaN step
    assert any(not th.equal(value, initial[key]) for key, value in _state(model.adversary).items())  # it trained
    assert all(th.isfinite(param).all() for param in model.policy.parameters())


LOAD_CASES = [
    (dict(loss_scale=0.0), ValueError, "loss_scale"),
    (dict(adversary_budget=-1.0), ValueError, "adversary_budget"),
    (dict(worst_fraction=2.0), ValueError, "worst_fraction"),
    (dict(protagonist_steps=0), ValueError, "protagonist_steps"),
    (dict(attenuation=NAN), ValueError, "attenuation"),
    (dict(stats_window_size=0), ValueError, "stats_window_size"),
    (dict(target_update_interval=-5), ValueError, "target_update_interval"),
    (dict(loss_alpha="huber"), TypeError, "loss_alpha"),
    (dict(loss_alpha=NAN), ValueError, "loss_alpha"),
    (dict(adversary_temperature=np.float64(0.0)), ValueError, "adversary_temperature"),
    (dict(adversary_steps=[]), TypeError, "adversary_steps"),
    (dict(adversary_learning_rate=NAN), ValueError, "adversary_learning_rate"),
    (dict(worst_fraction_episodes=np.int64(0)), ValueError, "worst_fraction_episodes"),
    (dict(worst_fraction_start=-1), ValueError, "worst_fraction_start"),
    (dict(worst_fraction=0.5, n_steps=2), ValueError, "n_steps"),
    (dict(exploration_final_eps=2.0), ValueError, "exploration_final_eps"),
    (dict(max_grad_norm="10"), TypeError, "max_grad_norm"),
    (dict(alpah=0.3), TypeError, "alpah"),
    (dict(loss_scale=1e-30), ValueError, "loss_scale"),
    (dict(attenuation=1e300), ValueError, "attenuation"),
]


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("robust_dqn")
    paths = {}
    for name, kwargs in (("plain", {}), ("adversary", ADVERSARY)):
        paths[name] = folder / f"{name}.zip"
        RobustDQN("MlpPolicy", "CartPole-v1", seed=0, **TINY, **kwargs).save(paths[name])
    return paths


@pytest.mark.parametrize("overrides, error, match", LOAD_CASES, ids=[str(c[0]) for c in LOAD_CASES])
def test_load_rejects(
    saved: dict[str, Any], overrides: dict[str, Any], error: type[Exception], match: str, monkeypatch
) -> None:
    monkeypatch.setattr(RobustDQN, "train", lambda *args, **kwargs: pytest.fail("training started"))
    with pytest.raises(error, match=match):
        RobustDQN.load(saved["adversary"], env=gym.make("CartPole-v1"), **overrides)


def test_load_overrides_apply(saved: dict[str, Any]) -> None:
    """An adversary switched on after load needs its network; switched off it stays (unused); ε builds its buffer."""
    with pytest.raises(ValueError, match="adversary_budget"):
        RobustDQN.load(saved["plain"], env=gym.make("CartPole-v1"), adversary_budget=0.1)
    off = RobustDQN.load(saved["adversary"], env=gym.make("CartPole-v1"), adversary_budget=0.0)
    assert off.adversary is not None and not off.adversary_active
    model = RobustDQN.load(saved["plain"], env=gym.make("CartPole-v1"), worst_fraction=0.5, loss_alpha=0.0)
    assert isinstance(model.replay_buffer, WorstFractionReplayBuffer) and model.loss_alpha == 0.0
    back = RobustDQN.load(saved["plain"], env=gym.make("CartPole-v1"), worst_fraction=1.0)
    assert type(back.replay_buffer) is ReplayBuffer


def test_load_n_steps_and_gamma_reach_the_buffer(saved: dict[str, Any], tmp_path) -> None:
    """SB3 saves the buffer class it picked (and the n-step buffer's n and γ): load() overrides pick it again."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's "n_steps is ignored because a custom replay_buffer_class"
        model = RobustDQN.load(saved["plain"], env=gym.make("CartPole-v1"), n_steps=3)
    assert type(model.replay_buffer) is NStepReplayBuffer and model.replay_buffer.n_steps == 3
    model.save(tmp_path / "n_step.zip")
    model = RobustDQN.load(tmp_path / "n_step.zip", env=gym.make("CartPole-v1"), gamma=0.5)
    assert (model.replay_buffer.n_steps, model.replay_buffer.gamma) == (3, 0.5)
    model = RobustDQN.load(tmp_path / "n_step.zip", env=gym.make("CartPole-v1"), n_steps=1)
    assert type(model.replay_buffer) is ReplayBuffer


# ------------------------------------------------------------------------------------------------- the evaluator


def test_the_evaluator_attacks_robust_dqn() -> None:
    """The evaluator's gradient attacks reach RobustDQN's dueling Q-network, and its CartPole parameter axes apply."""
    from sb3_robust.evaluation import evaluate_robustness

    model = RobustDQN("MlpPolicy", "CartPole-v1", seed=0, **TINY, **ADVERSARY)
    model.learn(100)
    df = evaluate_robustness(
        {"robust_dqn": model},
        "CartPole-v1",
        params={"length": (0.5, 2.0)},
        obs_attacks=("fgsm", "pgd"),
        eps=(0.05,),
        n_episodes=1,
        attack_n_episodes=1,
        attack_steps=2,
        seed=0,
    )
    assert set(df["source"]) == {"grid", "attack"}
    # each attack beside its unattacked reference on the same episodes ("none")
    assert set(df.loc[df["source"] == "attack", "attack"]) == {"none", "fgsm", "pgd"}
    assert np.isfinite(df["return"]).all() and (df["episode_length"] > 0).all()


@pytest.mark.parametrize(
    ("env_id", "ranges", "nominal"),
    [
        ("sb3_robust/RandomizedCartPole-v1", {"masspole": (0.5, 2.0), "length": (0.5, 2.0)}, {"masspole": 0.1, "length": 0.5}),
        ("sb3_robust/RandomizedRandomBarrier-v0", {"wall_prob": (0.5, 4.0)}, {"wall_prob": 0.03}),
    ],
    ids=["cartpole", "random-barrier"],
)
def test_randomized_envs(env_id: str, ranges: dict[str, tuple[float, float]], nominal: dict[str, float]) -> None:
    """The registered randomised envs pass Gymnasium's checker and draw their parameters anew, in range, per episode."""
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    wrapper = env.env.env.env  # under gym.make's TimeLimit, OrderEnforcing and PassiveEnvChecker
    assert isinstance(wrapper, ParameterRandomizationWrapper)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "different from the unwrapped version": a wrapper, on purpose
        check_env(wrapper, skip_render_check=True)
    draws = []
    for seed in range(20):
        _, info = env.reset(seed=seed)
        draws.append(info["model_scales"])
        for field, (low, high) in ranges.items():
            assert low <= info["model_scales"][field] <= high
            assert getattr(env.unwrapped, field) == pytest.approx(nominal[field] * info["model_scales"][field])
    for field in ranges:
        assert len({draw[field] for draw in draws}) == 20  # a new factor every episode
    assert gym.spec(env_id).max_episode_steps == (500 if "CartPole" in env_id else 100)
    env.close()


def test_load_a_model_saved_without_a_newer_argument(tmp_path) -> None:
    """A saved model that lacks an argument added later loads with that argument's default."""
    model = RobustDQN("MlpPolicy", "CartPole-v1", seed=0, worst_fraction_start=500, **TINY)
    del model.worst_fraction_start
    model.save(tmp_path / "old.zip")
    assert RobustDQN.load(tmp_path / "old.zip").worst_fraction_start == 0
