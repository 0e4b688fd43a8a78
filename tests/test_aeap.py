"""AEAP fidelity: N = 1 is TD3, dual-randomised selection, only μ_j learns, the pruning rule, save/load."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from helpers import assert_same_update_as_td3, fixed_batch, state, use_fixed_batch
from scipy import stats
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback

from sb3_robust import AEAP
from sb3_robust.aeap.aeap import DISTANCE_COEF_MAX
from sb3_robust.aeap.pruning import prune_actors
from sb3_robust.common.callbacks import DivergenceError
from sb3_robust.common.ensemble_td3 import TARGET_NOISE_MAX

ENV_ID = "Pendulum-v1"
TINY = dict(learning_starts=50, batch_size=16)
NET = dict(net_arch=[16])


def test_single_actor_without_pruning_is_td3() -> None:
    td3 = TD3("MlpPolicy", ENV_ID, seed=0, policy_kwargs=NET, **TINY)
    aeap = AEAP("MlpPolicy", ENV_ID, seed=1, policy_kwargs=dict(n_actors=1, **NET), pruning="none", **TINY)
    assert_same_update_as_td3(td3, aeap, batch_size=16)


class _Pairs(BaseCallback):
    """Records (acting actor in env 0, updated actor) at every actor update."""

    def __init__(self) -> None:
        super().__init__()
        self.pairs: list[tuple[int, int]] = []

    def _on_step(self) -> bool:
        return True

    def _on_training_start(self) -> None:
        model = self.model
        original = model._actor_loss

        def loss(obs: Any) -> th.Tensor:
            value = original(obs)
            self.pairs.append((int(model._acting_actors[0]), model._updated_actor))
            return value

        model._actor_loss = loss


def test_acting_and_updated_actors_are_independent_and_uniform() -> None:
    model = AEAP(
        "MlpPolicy",
        ENV_ID,
        seed=0,
        policy_kwargs=dict(n_actors=3, **NET),
        pruning="none",
        resample_actor="step",
        policy_delay=1,
        **TINY,
    )
    callback = _Pairs()
    model.learn(700, callback=callback)
    pairs = np.array(callback.pairs)
    assert len(pairs) > 500
    counts = np.zeros((3, 3))
    np.add.at(counts, (pairs[:, 0], pairs[:, 1]), 1)
    # the 9 joint cells are uniform (independent and uniform marginals): χ² with 8 degrees of freedom
    assert stats.chisquare(counts.ravel()).pvalue > 0.01
    # and the test can fail: the same pairs with the updated actor forced equal to the acting one
    forced = np.zeros((3, 3))
    np.add.at(forced, (pairs[:, 0], pairs[:, 0]), 1)
    assert stats.chisquare(forced.ravel()).pvalue < 1e-6


def test_only_the_updated_actor_changes() -> None:
    model = AEAP("MlpPolicy", ENV_ID, seed=0, policy_kwargs=dict(n_actors=4, **NET), policy_delay=1, **TINY)
    use_fixed_batch(model, fixed_batch(batch_size=16))
    updated = set()
    for _ in range(6):
        before = [state(mu_k) for mu_k in model.actor.mu]
        model.train(gradient_steps=1, batch_size=16)
        j = model._updated_actor
        updated.add(j)
        for k, mu_k in enumerate(model.actor.mu):
            after = state(mu_k)
            changed = any(not th.equal(before[k][key], after[key]) for key in after)
            assert changed == (k == j), f"actor {k} (updated: {j})"
    assert len(updated) > 1  # several actors were drawn over the six steps


def _far_apart_actions(n_actors: int, n_states: int = 8) -> th.Tensor:
    # actors at distinct corners of the action box, the same at every state: no redundancy
    corners = th.tensor([[-1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [1.0, -1.0]])[:n_actors]
    return corners.unsqueeze(0).expand(n_states, -1, -1)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_performance_pruning_at_0_8_not_0_9(sign: float) -> None:
    # mean Q of the best 1.0 (or −1.0): 0.8 of the best is pruned, 0.9 is not (for negative values, 20% and 10%
    # worse than the best)
    best, low, high = 1.0, (0.8 if sign > 0 else 1.2), (0.9 if sign > 0 else 1.1)
    q_values = sign * th.tensor([[best, low, high]]).expand(8, -1)
    decision = prune_actors(q_values, _far_apart_actions(3), th.ones(3, dtype=th.bool), 0.85, 0.1)
    assert decision.performance == [1]
    assert decision.active.tolist() == [True, False, True]
    assert decision.redundancy == []


def test_performance_reference_is_the_per_state_best() -> None:
    # the paper's reference E_s[max_j Q]: each actor is best on half of the states
    q_values = th.tensor([[1.0, 0.0]] * 4 + [[0.0, 1.0]] * 4)  # Q̄ = 0.5 each, R = 1.0
    decision = prune_actors(q_values, _far_apart_actions(2), th.ones(2, dtype=th.bool), 0.85, 0.1)
    assert decision.reference == pytest.approx(1.0)
    assert decision.active.sum() == 1  # one falls below, but the best is never pruned


def test_identical_actors_become_one_and_the_higher_q_survives() -> None:
    actions = th.zeros(8, 3, 2)
    actions[:, 2] = 1.0  # actor 2 far away
    q_values = th.tensor([[0.95, 1.0, 0.97]]).expand(8, -1)
    decision = prune_actors(q_values, actions, th.ones(3, dtype=th.bool), 0.85, distance_threshold=0.5)
    assert decision.performance == []
    assert decision.redundancy == [(0, 1)]  # 0 lay within ζ of 1, which has the higher Q̄
    assert decision.active.tolist() == [False, True, True]


def test_redundancy_needs_closeness_at_every_state() -> None:
    actions = th.zeros(8, 2, 2)
    actions[0, 1] = 1.0  # one state where they differ: D = max_s distance = √2
    decision = prune_actors(th.ones(8, 2), actions, th.ones(2, dtype=th.bool), 0.85, distance_threshold=1.0)
    assert decision.active.all()


def test_never_fewer_than_one_and_only_active_actors() -> None:
    generator = th.Generator().manual_seed(0)
    active = th.ones(5, dtype=th.bool)
    for _ in range(20):
        q_values = -th.rand(16, 5, generator=generator) * 10
        actions = th.rand(16, 5, 2, generator=generator) * 0.01
        decision = prune_actors(q_values, actions, active, 1.0, distance_threshold=10.0)
        assert 1 <= decision.active.sum() <= active.sum()
        assert not (decision.active & ~active).any()
        active = decision.active


class _ActiveCounts(BaseCallback):
    def __init__(self) -> None:
        super().__init__()
        self.counts: list[int] = []

    def _on_step(self) -> bool:
        self.counts.append(self.model.n_active)
        return True


def test_pruning_at_multiples_of_kappa_only_and_the_count_never_rises() -> None:
    model = AEAP("MlpPolicy", ENV_ID, seed=0, preset="aggressive", policy_kwargs=NET, prune_interval=60, verbose=0, **TINY)
    assert model.n_active == 7
    counts = _ActiveCounts()
    model.learn(300, callback=counts)
    assert [record["timestep"] for record in model.pruning_history] == [60, 120, 180, 240, 300]
    assert all(a >= b for a, b in zip(counts.counts, counts.counts[1:], strict=False))
    assert min(counts.counts) >= 1
    assert model.n_active < 7  # pruning happened (untrained actors lie within ζ = 1.5 of each other)
    assert model.logger.name_to_value["train/n_actors"] == model.n_active


def test_a_pruned_model_keeps_its_active_set_through_save_and_load(tmp_path: Any) -> None:
    model = AEAP("MlpPolicy", ENV_ID, seed=0, preset="aggressive", policy_kwargs=NET, prune_interval=100, **TINY)
    model.learn(200)
    active = model.actor.active.tolist()
    assert 1 <= sum(active) < 7
    model.save(tmp_path / "aeap.zip")
    loaded = AEAP.load(tmp_path / "aeap.zip", env=ENV_ID)
    assert loaded.actor.active.tolist() == active and loaded.actor_target.active.tolist() == active
    assert loaded.pruning_history[-1]["active"] == model.pruning_history[-1]["active"]
    assert loaded._next_prune == model._next_prune == 300
    assert loaded._actor_rng.bit_generator.state == model._actor_rng.bit_generator.state
    obs = np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    loaded.learn(150, reset_num_timesteps=False)
    assert loaded.num_timesteps == 350 and [r["timestep"] for r in loaded.pruning_history][-1] == 300
    assert not (loaded.actor.active & ~th.tensor(active)).any()  # the count never rises
    # a prune_interval override takes effect from the next multiple of the new κ
    resumed = AEAP.load(tmp_path / "aeap.zip", env=ENV_ID, prune_interval=70)
    assert resumed._next_prune == 210


def test_acting_actor_is_kept_for_the_episode_and_redrawn_after() -> None:
    env = gym.make(ENV_ID, max_episode_steps=10)
    model = AEAP("MlpPolicy", env, seed=0, policy_kwargs=dict(n_actors=5, **NET), pruning="none", **TINY)
    seen = []
    original = model._sample_action

    def sample(*args: Any, **kwargs: Any) -> Any:
        result = original(*args, **kwargs)
        seen.append(int(model._acting_actors[0]))
        return result

    model._sample_action = sample
    model.learn(200)
    episodes = np.array(seen).reshape(20, 10)
    assert (episodes == episodes[:, :1]).all()  # one actor per episode
    assert len(set(episodes[:, 0])) > 2  # drawn again at each episode


def test_target_actor_modes() -> None:
    model = AEAP("MlpPolicy", ENV_ID, seed=0, policy_kwargs=dict(n_actors=3, **NET), **TINY)
    next_obs = th.randn(12, 3)
    with th.no_grad():
        model.actor_target.active.copy_(th.tensor([False, True, False]))
        model.actor.active.copy_(th.tensor([False, True, False]))
        only = model.actor_target.forward_actor(next_obs, 1)
        for mode in ("random", "max"):
            model.target_actor = mode
            th.testing.assert_close(model._target_actions(next_obs), only)
        model.actor.active.fill_(True)
        model.target_actor, model._acting_actors = "acting", np.array([2])
        th.testing.assert_close(model._target_actions(next_obs), model.actor_target.forward_actor(next_obs, 2))


def test_presets_and_overrides() -> None:
    conservative = AEAP("MlpPolicy", ENV_ID, policy_kwargs=NET)
    assert (conservative.policy.n_actors, conservative.distance_coef) == (3, 1.0)
    aggressive = AEAP("MlpPolicy", ENV_ID, preset="aggressive", policy_kwargs=NET)
    assert (aggressive.policy.n_actors, aggressive.distance_coef) == (7, 1.5)
    assert aggressive.distance_threshold == pytest.approx(1.5)  # ζ = c·√dim(A)·a_max, dim = 1, a_max = 1
    explicit = AEAP("MlpPolicy", ENV_ID, preset="aggressive", distance_coef=0.5, policy_kwargs=dict(n_actors=2, **NET))
    assert (explicit.policy.n_actors, explicit.distance_coef) == (2, 0.5)
    assert AEAP("MlpPolicy", ENV_ID, preset="aggressive", n_actors=4, policy_kwargs=NET).policy.n_actors == 4


def test_preset_override_on_load_takes_effect_or_is_refused(tmp_path: Any) -> None:
    # N = 7 with the conservative preset's c = 1.0: the aggressive preset's N, so its c can take effect
    seven = AEAP("MlpPolicy", ENV_ID, n_actors=7, policy_kwargs=NET, buffer_size=1000, **TINY)
    seven.save(tmp_path / "seven.zip")
    loaded = AEAP.load(tmp_path / "seven.zip", preset="aggressive")
    assert (loaded.preset, loaded.distance_coef, loaded.distance_threshold) == ("aggressive", 1.5, pytest.approx(1.5))
    loaded.save(tmp_path / "again.zip")
    assert AEAP.load(tmp_path / "again.zip").distance_coef == 1.5  # the new preset is the saved one now
    # c given beside the preset wins, as at construction; the saved preset again changes nothing
    assert AEAP.load(tmp_path / "seven.zip", preset="aggressive", distance_coef=0.7).distance_coef == 0.7
    assert AEAP.load(tmp_path / "seven.zip", preset="conservative").distance_coef == 1.0
    # N = 3: the aggressive preset stands for N = 7, which the networks cannot become
    AEAP("MlpPolicy", ENV_ID, policy_kwargs=NET, buffer_size=1000, **TINY).save(tmp_path / "three.zip")
    with pytest.raises(ValueError, match=r"preset='aggressive'.*n_actors=7.*3 actors"):
        AEAP.load(tmp_path / "three.zip", preset="aggressive")


def test_prune_refuses_non_finite_states_and_values() -> None:
    model = AEAP("MlpPolicy", ENV_ID, seed=0, preset="aggressive", policy_kwargs=NET, **TINY)
    obs = th.randn(8, 3)
    obs[2, 1] = float("nan")
    with pytest.raises(ValueError, match="observations must be finite"):
        model.prune(obs)
    assert model.pruning_history == [] and model.n_active == 7  # nothing pruned, nothing recorded
    q_values, actions = th.ones(8, 3), _far_apart_actions(3).clone()
    q_values[0, 2] = float("nan")
    with pytest.raises(ValueError, match=r"q_values must be finite .*actors \[2\]"):
        prune_actors(q_values, actions, th.ones(3, dtype=th.bool), 0.85, 0.1)
    # an inactive actor's values do not matter
    assert prune_actors(q_values, actions, th.tensor([True, True, False]), 0.85, 0.1).active.tolist() == [True] * 2 + [False]
    actions[3, 0, 1] = float("inf")
    with pytest.raises(ValueError, match=r"actions must be finite .*actors \[0\]"):
        prune_actors(th.ones(8, 3), actions, th.ones(3, dtype=th.bool), 0.85, 0.1)


#: arguments at a bound of their check: each trains (and prunes) a few steps with finite weights
BOUNDS = [
    dict(distance_coef=0.0, performance_threshold=0.0, prune_batch_size=1),
    dict(distance_coef=DISTANCE_COEF_MAX, performance_threshold=1.0, prune_batch_size=300),
    dict(target_policy_noise=TARGET_NOISE_MAX, target_noise_clip=TARGET_NOISE_MAX, distance_coef=1.0),
]


@pytest.mark.parametrize("kwargs", BOUNDS)
def test_training_at_the_bounds_stays_finite(kwargs: dict[str, Any]) -> None:
    model = AEAP(
        "MlpPolicy", ENV_ID, seed=0, n_actors=3, policy_kwargs=NET, buffer_size=300, prune_interval=40, **kwargs, **TINY
    )
    model.learn(120)
    assert [record["timestep"] for record in model.pruning_history] == [80, 120]
    assert all(np.isfinite(record["reference"]) for record in model.pruning_history)
    assert all(th.isfinite(param).all() for param in model.policy.parameters())


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(distance_coef=1e308), "distance_coef"),
        (dict(distance_coef=DISTANCE_COEF_MAX + 0.1), "distance_coef"),
        (dict(prune_batch_size=10**12, buffer_size=1000), "prune_batch_size"),
        (dict(target_policy_noise=1e300), "target_policy_noise"),
    ],
)
def test_beyond_the_bounds_is_refused(kwargs: dict[str, Any], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        AEAP("MlpPolicy", ENV_ID, policy_kwargs=NET, **kwargs)


class _NanReward(gym.Wrapper):
    def __init__(self) -> None:
        super().__init__(gym.make(ENV_ID))
        self.steps = 0

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        return obs, float("nan") if self.steps >= 60 else reward, terminated, truncated, info


def test_nan_reward_stops_learn_by_default() -> None:
    model = AEAP("MlpPolicy", _NanReward(), seed=0, n_actors=2, policy_kwargs=NET, **TINY)
    with pytest.raises(DivergenceError, match="reward") as error:
        model.learn(120)
    assert error.value.quantity == "reward"


@pytest.mark.parametrize("algo_name", ["AEAP", "GamidTD3"])
def test_load_n_steps_and_gamma_reach_the_buffer(algo_name: str, tmp_path) -> None:
    """SB3 saves the buffer class it picked (and the n-step buffer's n and γ): load() overrides pick it again, for
    both ensembles (their shared base, EnsembleTD3)."""
    import warnings

    from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer

    import sb3_robust

    algo = getattr(sb3_robust, algo_name)
    algo("MlpPolicy", ENV_ID, buffer_size=500, policy_kwargs=dict(net_arch=[8]), **TINY).save(tmp_path / "model.zip")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's "n_steps is ignored because a custom replay_buffer_class"
        model = algo.load(tmp_path / "model.zip", env=gym.make(ENV_ID), n_steps=3, gamma=0.9)
    assert type(model.replay_buffer) is NStepReplayBuffer
    assert (model.replay_buffer.n_steps, model.replay_buffer.gamma) == (3, 0.9)
    model.save(tmp_path / "model.zip")
    assert type(algo.load(tmp_path / "model.zip", env=gym.make(ENV_ID), n_steps=1).replay_buffer) is ReplayBuffer
