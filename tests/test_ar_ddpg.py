"""ActionRobustDDPG fidelity: exact reduction to DDPG, the PR/NR targets, Q(s, π(s)), the N:1 schedule, behaviour."""

import inspect
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from helpers import assert_states_close as _assert_close
from helpers import fixed_batch as _batch
from helpers import state as _state
from helpers import use_fixed_batch as _fixed_batch
from stable_baselines3 import DDPG
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

from sb3_robust import ActionRobustDDPG

ENV_ID = "Pendulum-v1"
TINY = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[16]))


def _ddpg_and_ar(mixture: str, **ar_kwargs: Any) -> tuple[DDPG, ActionRobustDDPG]:
    ddpg = DDPG("MlpPolicy", ENV_ID, seed=0, **TINY)
    ar = ActionRobustDDPG("MlpPolicy", ENV_ID, mixture=mixture, alpha=0.0, seed=0, **TINY, **ar_kwargs)
    # the same initial weights for the shared players
    for name in ("actor", "actor_target", "critic", "critic_target"):
        getattr(ar.policy, name).load_state_dict(getattr(ddpg.policy, name).state_dict())
    batch = _batch()
    _fixed_batch(ddpg, batch)
    _fixed_batch(ar, batch)
    return ddpg, ar


@pytest.mark.parametrize("flip_schedule", [False, True])
@pytest.mark.parametrize("mixture", ["probabilistic", "noisy"])
def test_alpha_zero_reduces_to_ddpg_update_by_update(mixture: str, flip_schedule: bool) -> None:
    """α = 0: every gradient step, the adversary's turns of the N:1 schedule included, is SB3 DDPG's."""
    ddpg, ar = _ddpg_and_ar(mixture, flip_schedule=flip_schedule)
    adversary_before = _state(ar.policy.adversary)
    n_steps = 2 * (ar.n_actor_steps + 1) + 1  # two full rounds of the default schedule (N = 10 PR, 1 NR) and one
    for _ in range(n_steps):
        ddpg.train(gradient_steps=1, batch_size=32)
        ar.train(gradient_steps=1, batch_size=32)
        for name in ("critic", "critic_target", "actor", "actor_target"):
            _assert_close(_state(getattr(ddpg.policy, name)), _state(getattr(ar.policy, name)))
    assert not any(ar.is_adversary_step(k) for k in range(1, n_steps + 1))
    # the adversary (zero gradient at α = 0) never took a step
    _assert_close(adversary_before, _state(ar.policy.adversary), atol=0)
    assert ar.adversary.optimizer.state_dict()["state"] == {}


@pytest.mark.parametrize("mixture", ["probabilistic", "noisy"])
def test_alpha_zero_learns_as_ddpg(mixture: str) -> None:
    """Same seed, same noise, learn(): α = 0 ends with SB3 DDPG's weights (collection and 150 gradient steps)."""
    models = []
    for algo, extra in ((DDPG, {}), (ActionRobustDDPG, dict(mixture=mixture, alpha=0.0))):
        noise = NormalActionNoise(np.zeros(1), 0.3 * np.ones(1))
        model = algo("MlpPolicy", ENV_ID, seed=3, action_noise=noise, **{**TINY, "learning_starts": 50}, **extra)
        models.append(model.learn(200))
    assert models[1]._n_updates == models[0]._n_updates == 150
    for name in ("critic", "actor", "actor_target"):
        _assert_close(_state(getattr(models[0].policy, name)), _state(getattr(models[1].policy, name)))


@pytest.mark.parametrize("mixture", ["probabilistic", "noisy"])
def test_alpha_zero_behaviour_is_ddpg(mixture: str) -> None:
    """Same seed, same noise: α = 0 builds DDPG's actor and critic and collects exactly DDPG's transitions."""
    runs = []
    for algo, extra in ((DDPG, {}), (ActionRobustDDPG, dict(mixture=mixture, alpha=0.0))):
        noise = NormalActionNoise(np.zeros(1), 0.3 * np.ones(1))
        model = algo("MlpPolicy", ENV_ID, seed=5, action_noise=noise, **{**TINY, "learning_starts": 50}, **extra)
        model.train = lambda *args, **kwargs: None  # acting only: no updates
        model.learn(120)
        runs.append((model.replay_buffer.actions[:120].copy(), _state(model.policy.actor), _state(model.policy.critic)))
    _assert_close(runs[0][1], runs[1][1], atol=0)
    _assert_close(runs[0][2], runs[1][2], atol=0)
    np.testing.assert_array_equal(runs[0][0], runs[1][0])


@pytest.mark.filterwarnings("ignore:alpha=1.0:UserWarning")
@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
def test_pr_target_is_exact_expectation(alpha: float) -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, mixture="probabilistic", alpha=alpha, gamma=0.9, seed=0, **TINY)
    batch = _batch(seed=1)
    with th.no_grad():
        s2 = batch.next_observations
        q_actor = model.critic_target.q1_forward(s2, model.actor_target(s2))
        q_adversary = model.critic_target.q1_forward(s2, model.adversary_target(s2))
        expected = batch.rewards + 0.9 * (1 - batch.dones) * ((1 - alpha) * q_actor + alpha * q_adversary)
    th.testing.assert_close(model._critic_target(batch), expected, rtol=0, atol=1e-6)


@pytest.mark.filterwarnings("ignore:alpha=1.0:UserWarning")
@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
def test_nr_target_mixes_actions(alpha: float) -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, mixture="noisy", alpha=alpha, gamma=0.9, seed=0, **TINY)
    batch = _batch(seed=2)
    with th.no_grad():
        s2 = batch.next_observations
        mixed = (1 - alpha) * model.actor_target(s2) + alpha * model.adversary_target(s2)
        expected = batch.rewards + 0.9 * (1 - batch.dones) * model.critic_target.q1_forward(s2, mixed)
    th.testing.assert_close(model._critic_target(batch), expected, rtol=0, atol=1e-6)


def test_plain_updates_use_ddpg_target() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, alpha=0.5, robust_updates=False, gamma=0.9, seed=0, **TINY)
    batch = _batch(seed=3)
    with th.no_grad():
        s2 = batch.next_observations
        expected = batch.rewards + 0.9 * (1 - batch.dones) * model.critic_target.q1_forward(s2, model.actor_target(s2))
    th.testing.assert_close(model._critic_target(batch), expected, rtol=0, atol=1e-6)
    obs = batch.observations
    th.testing.assert_close(model._actor_loss(obs), -model.critic.q1_forward(obs, model.actor(obs)).mean())


@pytest.mark.parametrize("other_player", ["target", "online"])
@pytest.mark.parametrize("mixture", ["probabilistic", "noisy"])
def test_policy_losses_use_q_of_s_and_pi_of_s(mixture: str, other_player: str) -> None:
    """Pin Q(s, π(s)) — the original code evaluated Q(s, π(s′))."""
    alpha = 0.3
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, mixture=mixture, alpha=alpha, other_player=other_player, seed=0, **TINY)
    # make the online and target nets differ so the choice of other player is visible
    with th.no_grad():
        for param in model.policy.adversary.parameters():
            param.add_(0.5)
        for param in model.policy.actor.parameters():
            param.add_(-0.5)
    batch = _batch(seed=4)
    s, s2 = batch.observations, batch.next_observations
    q = model.critic.q1_forward
    actor, adversary = model.actor, model.adversary
    other_adversary = model.adversary_target if other_player == "target" else model.adversary
    other_actor = model.actor_target if other_player == "target" else model.actor
    with th.no_grad():
        if mixture == "probabilistic":
            actor_loss = -(1 - alpha) * q(s, actor(s)).mean()
            adversary_loss = alpha * q(s, adversary(s)).mean()
            wrong_actor_loss = -(1 - alpha) * q(s, actor(s2)).mean()
        else:
            actor_loss = -q(s, (1 - alpha) * actor(s) + alpha * other_adversary(s)).mean()
            adversary_loss = q(s, (1 - alpha) * other_actor(s) + alpha * adversary(s)).mean()
            wrong_actor_loss = -q(s, (1 - alpha) * actor(s2) + alpha * other_adversary(s2)).mean()
    th.testing.assert_close(model._actor_loss(s), actor_loss)
    th.testing.assert_close(model._adversary_loss(s), adversary_loss)
    assert not th.isclose(model._actor_loss(s), wrong_actor_loss)


def test_policy_losses_send_no_gradient_to_the_other_player() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, mixture="noisy", alpha=0.5, other_player="online", seed=0, **TINY)
    s = _batch().observations
    model._actor_loss(s).backward()
    assert all(p.grad is None for p in model.adversary.parameters())
    assert any(p.grad is not None and th.count_nonzero(p.grad) > 0 for p in model.actor.parameters())
    model.actor.zero_grad(set_to_none=True)
    model._adversary_loss(s).backward()
    assert all(p.grad is None for p in model.actor.parameters())
    assert any(p.grad is not None and th.count_nonzero(p.grad) > 0 for p in model.adversary.parameters())


@pytest.mark.parametrize("flip_schedule", [False, True])
def test_schedule_n_to_one(flip_schedule: bool) -> None:
    n = 3
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, alpha=0.3, n_actor_steps=n, flip_schedule=flip_schedule, seed=0, **TINY)
    _fixed_batch(model, _batch())
    moved = []
    for _ in range(2 * (n + 1)):
        actor, adversary = _state(model.actor), _state(model.adversary)
        critic, targets = _state(model.critic), [_state(m) for m in (model.actor_target, model.adversary_target)]
        model.train(gradient_steps=1, batch_size=32)
        actor_moved = any(not th.equal(v, model.actor.state_dict()[k]) for k, v in actor.items())
        adversary_moved = any(not th.equal(v, model.adversary.state_dict()[k]) for k, v in adversary.items())
        assert actor_moved != adversary_moved, "exactly one player moves per gradient step"
        assert any(not th.equal(v, model.critic.state_dict()[k]) for k, v in critic.items()), "critic moves every step"
        for before, net in zip(targets, (model.actor_target, model.adversary_target), strict=True):
            assert any(not th.equal(v, net.state_dict()[k]) for k, v in before.items()), "targets Polyak-updated"
        moved.append("adversary" if adversary_moved else "actor")
    majority, minority = ("adversary", "actor") if flip_schedule else ("actor", "adversary")
    assert moved == ([majority] * n + [minority]) * 2


def test_default_n_actor_steps() -> None:
    assert ActionRobustDDPG("MlpPolicy", ENV_ID, mixture="probabilistic").n_actor_steps == 10
    assert ActionRobustDDPG("MlpPolicy", ENV_ID, mixture="noisy").n_actor_steps == 1


def _sample(model: ActionRobustDDPG, n: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    model._last_obs = model.env.reset()
    model.num_timesteps = model.learning_starts
    obs_tensor, _ = model.policy.obs_to_tensor(model._last_obs)
    with th.no_grad():
        mu, nu = model.actor(obs_tensor).numpy(), model.adversary(obs_tensor).numpy()
    rows = [model._sample_action(model.learning_starts, model.action_noise, n_envs=1)[1] for _ in range(n)]
    return np.concatenate(rows), mu, nu


def test_pr_behaviour_plays_adversary_with_probability_alpha() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, mixture="probabilistic", alpha=0.25, seed=0, **TINY)
    played, mu, nu = _sample(model, n=2000)
    is_adversary = np.isclose(played, nu).all(axis=1)
    is_actor = np.isclose(played, mu).all(axis=1)
    assert np.all(is_adversary | is_actor)
    assert abs(is_adversary.mean() - 0.25) < 0.04
    assert model._n_adversary_actions == is_adversary.sum()
    assert model._n_policy_actions == 2000


def test_pr_behaviour_noise_goes_to_the_actor_only() -> None:
    noise = NormalActionNoise(np.zeros(1), 0.5 * np.ones(1))
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, alpha=0.5, action_noise=noise, seed=0, **TINY)
    played, mu, nu = _sample(model, n=400)
    from_adversary = np.isclose(played, nu).all(axis=1)
    assert 0.35 < from_adversary.mean() < 0.65  # the adversary's actions come noise-free
    assert not np.isclose(played[~from_adversary], mu).all(axis=1).any()  # the actor's come noisy


def test_nr_behaviour_is_convex_combination() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, mixture="noisy", alpha=0.3, seed=0, **TINY)
    played, mu, nu = _sample(model, n=3)
    np.testing.assert_allclose(played, np.repeat(0.7 * mu + 0.3 * nu, 3, axis=0), rtol=0, atol=1e-6)


@pytest.mark.filterwarnings("ignore:alpha=1.0:UserWarning")
def test_actor_only_behaviour_ablation() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, alpha=1.0, behaviour="actor", n_actor_steps=1, seed=0, **TINY)
    played, mu, _ = _sample(model, n=5)
    np.testing.assert_allclose(played, np.repeat(mu, 5, axis=0), rtol=0, atol=1e-6)
    adversary_before = _state(model.adversary)
    model.learn(200)
    assert model._n_adversary_actions == 0
    # the robust updates are kept: the adversary is still trained
    assert any(not th.equal(v, model.adversary.state_dict()[k]) for k, v in adversary_before.items())


def test_logged_metrics() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, alpha=0.5, n_actor_steps=1, seed=0, **TINY)
    model.learn(200)
    keys = set(model.logger.name_to_value)
    for key in ("train/actor_loss", "train/adversary_loss", "train/critic_loss", "rollout/adversary_fraction"):
        assert key in keys, key
    assert 0.3 < model.logger.name_to_value["rollout/adversary_fraction"] < 0.7


def test_actor_learning_rate() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, learning_rate=1e-3, actor_learning_rate=1e-4, seed=0, **TINY)
    model.learn(150)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    for optimizer in (model.actor.optimizer, model.adversary.optimizer):
        assert optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)


def test_activation_fn_by_name() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, policy_kwargs=dict(net_arch=[8], activation_fn="tanh"))
    assert any(isinstance(m, th.nn.Tanh) for m in model.adversary.modules())
    with pytest.raises(ValueError, match="activation_fn"):
        ActionRobustDDPG("MlpPolicy", ENV_ID, policy_kwargs=dict(activation_fn="nope"))


@pytest.mark.parametrize("mixture", ["probabilistic", "noisy"])
def test_ornstein_uhlenbeck_noise(mixture: str) -> None:
    """The paper's OU exploration noise (θ=0.15, σ=0.2) drives the actor's part of the behaviour."""
    noise = OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.2 * np.ones(1), theta=0.15)
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, mixture=mixture, alpha=0.1, action_noise=noise, seed=0, **TINY)
    model.learn(250)
    assert model._n_updates > 0
    assert not np.allclose(noise.noise_prev, 0.0)


# ---------------------------------------------------------------------------------------------
# The input contract: DDPG's signature first, checks at construction and again after load()
# ---------------------------------------------------------------------------------------------


def test_signature_starts_with_ddpgs() -> None:
    """A positional DDPG call keeps its meaning: DDPG's parameters first, in DDPG's order, ours after n_steps."""
    ddpg = list(inspect.signature(DDPG.__init__).parameters)
    ours = list(inspect.signature(ActionRobustDDPG.__init__).parameters)
    n_base = ddpg.index("n_steps") + 1
    assert ours[:n_base] == ddpg[:n_base]
    own = ["mixture", "alpha", "n_actor_steps", "flip_schedule", "other_player", "behaviour", "robust_updates"]
    own.append("actor_learning_rate")
    assert ours[n_base : n_base + len(own)] == own
    # then the rest of DDPG's (tensorboard_log, policy_kwargs, verbose, seed, device, _init_setup_model), in its order
    assert ours[n_base + len(own) :] == ddpg[n_base:]
    # the positional meaning is DDPG's
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, 3e-4, 5_000, 7, 16, policy_kwargs=dict(net_arch=[8]))
    assert (model.learning_rate, model.buffer_size, model.learning_starts, model.batch_size) == (3e-4, 5_000, 7, 16)


def test_numpy_scalars_are_numbers() -> None:
    model = ActionRobustDDPG(
        "MlpPolicy", ENV_ID, alpha=np.float32(0.25), n_actor_steps=np.int64(3), gamma=np.float64(0.9), **TINY
    )
    assert type(model.alpha) is float and model.alpha == pytest.approx(0.25)
    assert type(model.n_actor_steps) is int and model.n_actor_steps == 3


def test_alpha_one_warns() -> None:
    with pytest.warns(UserWarning, match="alpha=1.0"):
        ActionRobustDDPG("MlpPolicy", ENV_ID, alpha=1.0, **TINY)
    # the reverse ablation trains the actor on plain DDPG updates: nothing to warn about
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ActionRobustDDPG("MlpPolicy", ENV_ID, alpha=1.0, robust_updates=False, **TINY)


@pytest.fixture(scope="module")
def saved_model(tmp_path_factory) -> Any:
    path = tmp_path_factory.mktemp("ar_ddpg") / "model.zip"
    ActionRobustDDPG("MlpPolicy", ENV_ID, seed=0, **TINY).save(path)
    return path


def test_load_checks_saved_values(saved_model: Any, tmp_path) -> None:
    """A zip whose saved values are broken (edited by hand, or saved by an older version) is rejected on load."""
    model = ActionRobustDDPG.load(saved_model)
    model.alpha = float("nan")
    model.save(tmp_path / "broken.zip")
    with pytest.raises(ValueError, match="alpha"):
        ActionRobustDDPG.load(tmp_path / "broken.zip")


def test_load_accepts_good_overrides(saved_model: Any) -> None:
    model = ActionRobustDDPG.load(saved_model, env=gym.make(ENV_ID), alpha=np.float32(0.5), n_actor_steps=2)
    assert (model.alpha, model.n_actor_steps) == (0.5, 2)
    model.learn(150)
    assert model._n_updates > 0


def test_coin_flip_stream_survives_load(tmp_path) -> None:
    """The PR coin flips: seeded like the model, saved with it, not restarted by load() (see _setup_model)."""
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, alpha=0.5, seed=7, **TINY)
    assert model._mixture_rng.bit_generator.state == np.random.default_rng(7).bit_generator.state
    model.learn(150)
    state = model._mixture_rng.bit_generator.state
    assert state != np.random.default_rng(7).bit_generator.state
    model.save(tmp_path / "model.zip")
    loaded = ActionRobustDDPG.load(tmp_path / "model.zip")
    assert loaded.seed == 7
    assert loaded._mixture_rng.bit_generator.state == state
    loaded.set_random_seed(11)
    assert loaded._mixture_rng.bit_generator.state == np.random.default_rng(11).bit_generator.state
    # a seed given to load() reseeds them too, like SB3's generators
    reseeded = ActionRobustDDPG.load(tmp_path / "model.zip", seed=11)
    assert reseeded._mixture_rng.bit_generator.state == np.random.default_rng(11).bit_generator.state


@pytest.mark.parametrize(
    ("saved_n_steps", "overrides", "buffer_class", "n_steps", "gamma"),
    [
        (1, dict(n_steps=3), NStepReplayBuffer, 3, 0.99),
        (3, dict(n_steps=1), ReplayBuffer, None, None),
        (3, dict(gamma=0.5), NStepReplayBuffer, 3, 0.5),
    ],
)
def test_load_n_steps_and_gamma_reach_the_buffer(tmp_path, saved_n_steps, overrides, buffer_class, n_steps, gamma) -> None:
    """SB3 saves the buffer class it picked (and the n-step buffer's n and γ): load() overrides pick it again."""
    ActionRobustDDPG("MlpPolicy", ENV_ID, n_steps=saved_n_steps, buffer_size=500, **TINY).save(tmp_path / "model.zip")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's "n_steps is ignored because a custom replay_buffer_class"
        model = ActionRobustDDPG.load(tmp_path / "model.zip", env=gym.make(ENV_ID), **overrides)
    assert type(model.replay_buffer) is buffer_class
    assert (getattr(model.replay_buffer, "n_steps", None), getattr(model.replay_buffer, "gamma", None)) == (n_steps, gamma)


def test_budget_below_warm_up_warns() -> None:
    model = ActionRobustDDPG("MlpPolicy", ENV_ID, **{**TINY, "learning_starts": 500})
    with pytest.warns(UserWarning, match="learning_starts=500"):
        model.learn(100)
    assert model._n_updates == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model.learn(450, reset_num_timesteps=False)  # ends at 550: past the warm-up
    assert model._n_updates > 0


def test_zero_width_layer_is_refused() -> None:
    with pytest.raises(ValueError, match=r"net_arch.*got 0"):
        ActionRobustDDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[0]))


def test_policy_kwargs_of_the_caller_are_not_changed() -> None:
    """DDPG's single critic is set on a copy: a policy_kwargs dict shared with other models stays as given."""
    policy_kwargs = dict(net_arch=[16])
    model = ActionRobustDDPG("MlpPolicy", "Pendulum-v1", buffer_size=100, policy_kwargs=policy_kwargs)
    assert policy_kwargs == dict(net_arch=[16])
    assert model.policy_kwargs["n_critics"] == 1 and model.critic.n_critics == 1


def test_original_code_networks(tmp_path: Any) -> None:
    """critic_layer_norm, critic_weight_decay and weight_init="tessler": the ActionRobustRL code's network.py/ddpg.py."""
    kwargs = dict(
        net_arch=[32, 32], activation_fn="tanh", critic_layer_norm=True, critic_weight_decay=1e-2, weight_init="tessler"
    )
    model = ActionRobustDDPG("MlpPolicy", "Pendulum-v1", alpha=0.1, seed=0, policy_kwargs=kwargs)
    policy = model.policy
    layers = [type(layer) for layer in policy.critic.qf0]
    assert layers == [th.nn.Linear, th.nn.LayerNorm, th.nn.Tanh, th.nn.Linear, th.nn.LayerNorm, th.nn.Tanh, th.nn.Linear]
    assert not any(isinstance(layer, th.nn.LayerNorm) for layer in policy.actor.mu)  # the actor has none
    assert policy.critic.optimizer.defaults["weight_decay"] == 1e-2
    assert policy.actor.optimizer.defaults["weight_decay"] == policy.adversary.optimizer.defaults["weight_decay"] == 0
    for network in (policy.actor.mu, policy.adversary.mu, policy.critic.qf0):
        linears = [layer for layer in network if isinstance(layer, th.nn.Linear)]
        hidden = th.cat([layer.weight.detach().flatten() for layer in linears[:-1]])
        assert float(hidden.std()) == pytest.approx(0.02, rel=0.15)  # N(0, 0.02)
        assert float(linears[-1].weight.detach().abs().max()) <= 3e-3  # U(±3e-3)
    assert th.equal(policy.critic_target.qf0[1].weight, policy.critic.qf0[1].weight)  # the target copies the critic
    model.learn(200)
    model.save(tmp_path / "tessler")
    loaded = ActionRobustDDPG.load(tmp_path / "tessler")
    assert (loaded.policy.critic_layer_norm, loaded.policy.critic_weight_decay, loaded.policy.weight_init) == (
        True,
        1e-2,
        "tessler",
    )
    assert loaded.policy.critic.optimizer.defaults["weight_decay"] == 1e-2
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key
    # the defaults are SB3's networks: DDPG's initial weights for the same seed
    plain = ActionRobustDDPG("MlpPolicy", "Pendulum-v1", alpha=0.0, seed=3, policy_kwargs=dict(net_arch=[32]))
    ddpg = DDPG("MlpPolicy", "Pendulum-v1", seed=3, policy_kwargs=dict(net_arch=[32]))
    for key, value in ddpg.policy.state_dict().items():
        assert th.equal(value, plain.policy.state_dict()[key]), key


@pytest.mark.parametrize(
    ("policy_kwargs", "error", "message"),
    [
        (dict(critic_layer_norm="yes"), TypeError, "critic_layer_norm"),
        (dict(critic_weight_decay=-0.1), ValueError, "critic_weight_decay"),
        (dict(critic_weight_decay="1e-2"), TypeError, "critic_weight_decay"),
        (dict(weight_init="xavier"), ValueError, "weight_init"),
    ],
)
def test_original_code_networks_bad_input(policy_kwargs: dict[str, Any], error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        ActionRobustDDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=policy_kwargs)
