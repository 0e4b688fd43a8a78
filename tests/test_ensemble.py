"""The batched actor ensemble: equal to a per-member loop (forward and gradients), masks, critic values, policy."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.utils import ConstantSchedule

from sb3_robust.common.ensemble import (
    EnsembleMultiInputPolicy,
    EnsembleTD3Policy,
    ensemble_q_values,
    mean_pairwise_distance,
    select_members,
)

OBS = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
ACT = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)


def _policy(n_actors: int = 4, net_arch: list[int] | None = None, **kwargs) -> EnsembleTD3Policy:
    th.manual_seed(0)
    return EnsembleTD3Policy(OBS, ACT, ConstantSchedule(1e-3), net_arch=net_arch or [8, 8], n_actors=n_actors, **kwargs)


@pytest.mark.parametrize("n_actors", [1, 2, 5])
@pytest.mark.parametrize("activation_fn", ["relu", "tanh"])
def test_batched_forward_equals_a_loop(n_actors: int, activation_fn: str) -> None:
    policy = _policy(n_actors, activation_fn=activation_fn)
    obs = th.randn(7, 5)
    batched = policy.actor(obs)
    assert batched.shape == (7, n_actors, 3)
    looped = th.stack([policy.actor.forward_member(obs, k) for k in range(n_actors)], dim=1)
    th.testing.assert_close(batched, looped, rtol=0, atol=1e-6)


def test_batched_gradients_equal_a_loop() -> None:
    policy = _policy(3)
    obs = th.randn(6, 5)
    weights = th.randn(6, 3, 3)  # a loss that weighs every member's every output differently

    def grads(loss: th.Tensor) -> list[th.Tensor]:
        policy.actor.zero_grad()
        loss.backward()
        return [p.grad.clone() for p in policy.actor.parameters()]

    batched = grads((policy.actor(obs) * weights).sum())
    looped = grads(sum((policy.actor.forward_member(obs, k) * weights[:, k]).sum() for k in range(3)))
    for a, b in zip(batched, looped, strict=True):
        th.testing.assert_close(a, b, rtol=0, atol=1e-5)
    assert all(g.abs().sum() > 0 for g in batched)


def test_forward_member_only_touches_that_member() -> None:
    policy = _policy(3)
    policy.actor.forward_member(th.randn(4, 5), 1).sum().backward()
    for k, member in enumerate(policy.actor.members):
        has_grad = [p.grad is not None for p in member.parameters()]
        assert all(has_grad) if k == 1 else not any(has_grad)


def test_single_member_starts_from_td3_weights() -> None:
    from stable_baselines3 import TD3

    from sb3_robust import GamidTD3

    td3 = TD3("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8]), seed=3)
    ours = GamidTD3("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8], n_actors=1), seed=3)
    actor = {k.replace("members.0.", "mu."): v for k, v in ours.policy.actor.state_dict().items() if k != "active"}
    for key, value in td3.policy.actor.state_dict().items():
        th.testing.assert_close(actor[key], value, rtol=0, atol=0)
    for key, value in td3.policy.critic.state_dict().items():
        th.testing.assert_close(ours.policy.critic.state_dict()[key], value, rtol=0, atol=0)


def test_ensemble_q_values_match_the_critic() -> None:
    policy = _policy(4)
    obs = th.randn(6, 5)
    actions = policy.actor(obs).detach()  # (6, 4, 3)
    values = ensemble_q_values(policy.critic, obs, actions)
    assert values.shape == (6, 4, 2)
    for k in range(4):
        expected = th.cat(policy.critic(obs, actions[:, k]), dim=1)  # (6, 2)
        th.testing.assert_close(values[:, k], expected, rtol=0, atol=1e-6)
        th.testing.assert_close(
            ensemble_q_values(policy.critic, obs, actions, first_only=True)[:, k],
            policy.critic.q1_forward(obs, actions[:, k]),
            rtol=0,
            atol=1e-6,
        )


def test_greedy_member_is_the_twin_min_argmax_among_active() -> None:
    policy = _policy(4)
    obs = th.randn(10, 5)
    with th.no_grad():
        actions = policy.actor(obs)
        values = ensemble_q_values(policy.critic, obs, actions).min(dim=2).values  # (10, 4)
        th.testing.assert_close(policy.greedy_members(obs, actions), values.argmax(dim=1))
        th.testing.assert_close(policy._predict(obs, deterministic=True), select_members(actions, values.argmax(dim=1)))
        # switch off the best member of state 0: never chosen again
        best = int(values[0].argmax())
        policy.actor.active[best] = False
        assert (policy.greedy_members(obs, actions) != best).all()
        assert set(policy.random_members(200).tolist()) == set(range(4)) - {best}


def test_random_member_prob_one_draws_uniformly_from_active() -> None:
    policy = _policy(3)
    policy.actor.active[0] = False
    policy.random_member_prob = 1.0
    obs = th.zeros(3000, 5)
    with th.no_grad():
        chosen = policy._predict(obs, deterministic=False)
        members = policy.actor(obs)[0]  # the same state everywhere: (3, action_dim)
    hits = [(chosen == members[k]).all(dim=1).float().mean().item() for k in range(3)]
    assert hits[0] == 0.0 and abs(hits[1] - 0.5) < 0.05 and abs(hits[2] - 0.5) < 0.05
    # deterministic: greedy, no random member
    with th.no_grad():
        th.testing.assert_close(policy._predict(obs[:5], deterministic=True), policy._predict(obs[:5], deterministic=True))


def test_acting_members_pick_each_rows_member() -> None:
    policy = _policy(3)
    obs = th.randn(2, 5)
    with th.no_grad():
        actions = policy.actor(obs)
        policy.acting_members = th.tensor([2, 0])
        th.testing.assert_close(policy._predict(obs), th.stack([actions[0, 2], actions[1, 0]]))
        policy.acting_members = th.tensor([1, 1])
        th.testing.assert_close(policy._predict(obs), actions[:, 1], rtol=0, atol=1e-6)


def test_mask_is_saved_in_the_state_dict() -> None:
    policy = _policy(3)
    policy.actor.active[1] = False
    other = _policy(3)
    assert other.actor.active.all()
    other.load_state_dict(policy.state_dict())
    assert other.actor.active.tolist() == [True, False, True]
    # keys do not depend on the mask: pruning never deletes modules
    assert policy.state_dict().keys() == _policy(3).state_dict().keys()


def test_mean_pairwise_distance() -> None:
    actions = th.tensor([[[0.0, 0.0], [3.0, 4.0], [0.0, 0.0]]])  # distances 5, 0, 5
    assert mean_pairwise_distance(actions).item() == pytest.approx(10 / 3)
    assert mean_pairwise_distance(actions[:, :1]).item() == 0.0


def test_multi_input_ensemble() -> None:
    env = gym.make("Pendulum-v1")
    obs_space = spaces.Dict({"a": env.observation_space, "b": spaces.Box(-1, 1, (2,), np.float32)})
    policy = EnsembleMultiInputPolicy(obs_space, env.action_space, ConstantSchedule(1e-3), net_arch=[8], n_actors=3)
    obs = {"a": th.randn(4, 3), "b": th.randn(4, 2)}
    assert policy.actor(obs).shape == (4, 3, 1)
    policy.acting_members = th.tensor([0, 1, 2, 0])
    assert policy._predict(obs).shape == (4, 1)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "3"])
def test_bad_n_actors(bad: object) -> None:
    with pytest.raises((TypeError, ValueError), match="n_actors"):
        _policy(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("algo_name", ["GamidTD3", "AEAP"])
def test_signature_keeps_td3s_order(algo_name: str) -> None:
    """TD3's arguments first in TD3's order (a positional TD3 call means the same), ours before TD3's last ones."""
    import inspect

    from stable_baselines3 import TD3

    import sb3_robust

    td3 = list(inspect.signature(TD3.__init__).parameters)
    ours = list(inspect.signature(getattr(sb3_robust, algo_name).__init__).parameters)
    head, tail = td3[: td3.index("target_noise_clip") + 1], td3[td3.index("stats_window_size") :]
    assert ours[: len(head)] == head
    assert ours[-len(tail) :] == tail
    assert ours[len(head)] == "n_actors"
