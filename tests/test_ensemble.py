"""The batched actor ensemble: equal to a per-actor loop (forward and gradients), masks, critic values, policy."""

import io
import json
import re
import zipfile
from pathlib import Path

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
    select_actors,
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
    looped = th.stack([policy.actor.forward_actor(obs, k) for k in range(n_actors)], dim=1)
    th.testing.assert_close(batched, looped, rtol=0, atol=1e-6)


def test_batched_gradients_equal_a_loop() -> None:
    policy = _policy(3)
    obs = th.randn(6, 5)
    weights = th.randn(6, 3, 3)  # a loss that weighs every actor's every output differently

    def grads(loss: th.Tensor) -> list[th.Tensor]:
        policy.actor.zero_grad()
        loss.backward()
        return [p.grad.clone() for p in policy.actor.parameters()]

    batched = grads((policy.actor(obs) * weights).sum())
    looped = grads(sum((policy.actor.forward_actor(obs, k) * weights[:, k]).sum() for k in range(3)))
    for a, b in zip(batched, looped, strict=True):
        th.testing.assert_close(a, b, rtol=0, atol=1e-5)
    assert all(g.abs().sum() > 0 for g in batched)


def test_forward_actor_only_touches_that_actor() -> None:
    policy = _policy(3)
    policy.actor.forward_actor(th.randn(4, 5), 1).sum().backward()
    for k, mu_k in enumerate(policy.actor.mu):
        has_grad = [p.grad is not None for p in mu_k.parameters()]
        assert all(has_grad) if k == 1 else not any(has_grad)


def test_single_actor_starts_from_td3_weights() -> None:
    from stable_baselines3 import TD3

    from sb3_robust import GamidTD3

    td3 = TD3("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8]), seed=3)
    ours = GamidTD3("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8], n_actors=1), seed=3)
    actor = {k.replace("mu.0.", "mu.", 1): v for k, v in ours.policy.actor.state_dict().items() if k != "active"}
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


def test_greedy_actor_is_the_twin_min_argmax_among_active() -> None:
    policy = _policy(4)
    obs = th.randn(10, 5)
    with th.no_grad():
        actions = policy.actor(obs)
        values = ensemble_q_values(policy.critic, obs, actions).min(dim=2).values  # (10, 4)
        th.testing.assert_close(policy.greedy_actors(obs, actions), values.argmax(dim=1))
        th.testing.assert_close(policy._predict(obs, deterministic=True), select_actors(actions, values.argmax(dim=1)))
        # switch off the best actor of state 0: never chosen again
        best = int(values[0].argmax())
        policy.actor.active[best] = False
        assert (policy.greedy_actors(obs, actions) != best).all()
        assert set(policy.random_actors(200).tolist()) == set(range(4)) - {best}


def test_random_actor_prob_one_draws_uniformly_from_active() -> None:
    policy = _policy(3)
    policy.actor.active[0] = False
    policy.random_actor_prob = 1.0
    obs = th.zeros(3000, 5)
    with th.no_grad():
        chosen = policy._predict(obs, deterministic=False)
        actions = policy.actor(obs)[0]  # the same state everywhere: (3, action_dim)
    hits = [(chosen == actions[k]).all(dim=1).float().mean().item() for k in range(3)]
    assert hits[0] == 0.0 and abs(hits[1] - 0.5) < 0.05 and abs(hits[2] - 0.5) < 0.05
    # deterministic: greedy, no random actor
    with th.no_grad():
        th.testing.assert_close(policy._predict(obs[:5], deterministic=True), policy._predict(obs[:5], deterministic=True))


def test_acting_actors_pick_each_rows_actor() -> None:
    policy = _policy(3)
    obs = th.randn(2, 5)
    with th.no_grad():
        actions = policy.actor(obs)
        policy.acting_actors = th.tensor([2, 0])
        th.testing.assert_close(policy._predict(obs), th.stack([actions[0, 2], actions[1, 0]]))
        policy.acting_actors = th.tensor([1, 1])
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
    policy.acting_actors = th.tensor([0, 1, 2, 0])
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


#: what models saved before "member" became "actor" pickled under the former names
FORMER_ATTRIBUTES = {"_actor_rng": "_member_rng", "_acting_actors": "_acting_members", "_updated_actor": "_updated_member"}


def _with_former_names(path: Path, target: Path) -> tuple[dict, dict]:
    """Copy a saved model, its pickled attributes and its actors' state_dict keys under the former names."""
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(target, "w") as copy:
        for item in source.infolist():
            content = source.read(item)
            if item.filename == "data":
                data = {FORMER_ATTRIBUTES.get(key, key): value for key, value in json.loads(content).items()}
                content = json.dumps(data).encode()
            elif item.filename == "policy.pth":
                weights = th.load(io.BytesIO(content), weights_only=True)
                weights = {re.sub(r"^(actor(_target)?)\.mu\.", r"\1.members.", key): v for key, v in weights.items()}
                buffer = io.BytesIO()
                th.save(weights, buffer)
                content = buffer.getvalue()
            copy.writestr(item, content)
    return data, weights


@pytest.mark.parametrize("algo_name", ["GamidTD3", "AEAP"])
def test_a_model_saved_with_the_former_names_loads(algo_name: str, tmp_path: Path) -> None:
    import sb3_robust

    algo = getattr(sb3_robust, algo_name)
    kwargs = dict(n_actors=3, policy_kwargs=dict(net_arch=[8]), learning_starts=20, batch_size=8, buffer_size=200)
    model = algo("MlpPolicy", "Pendulum-v1", seed=0, **kwargs).learn(40)
    model.save(tmp_path / "model.zip")
    data, weights = _with_former_names(tmp_path / "model.zip", tmp_path / "former.zip")
    # the copy has the former names (otherwise the test could not fail)
    assert "_member_rng" in data and "_actor_rng" not in data
    assert "actor.members.0.0.weight" in weights and "actor_target.members.2.0.weight" in weights
    loaded = algo.load(tmp_path / "former.zip", env="Pendulum-v1")
    assert loaded._actor_rng.bit_generator.state == model._actor_rng.bit_generator.state
    assert not {"_member_rng", "_acting_members", "_updated_member"} & set(vars(loaded))
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(loaded.policy.state_dict()[key], value, rtol=0, atol=0)
    obs = np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    if algo_name == "AEAP":
        assert "_acting_members" in data and loaded._acting_actors.tolist() == model._acting_actors.tolist()
        assert loaded._updated_actor == model._updated_actor is not None
    loaded.learn(20, reset_num_timesteps=False)
    assert loaded.num_timesteps == 60
