"""GamidTD3 fidelity: K = 1 is TD3, the repulsive entropy term, the greedy target, the temperature schedule."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml
from helpers import as_td3_actor, assert_same_update_as_td3, assert_states_close, state
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise, VectorizedActionNoise

from sb3_robust import GamidTD3
from sb3_robust.common.callbacks import DivergenceError
from sb3_robust.common.ensemble import ensemble_q_values, mean_pairwise_distance
from sb3_robust.common.ensemble_td3 import TARGET_NOISE_MAX
from sb3_robust.gamid_td3.gamid_td3 import MIXTURE_STD_BOUNDS, MixtureActionNoise, diversity_loss

ENV_ID = "Pendulum-v1"
TINY = dict(learning_starts=100, batch_size=32)
#: a few gradient steps in learn(120)
SHORT = dict(learning_starts=60, batch_size=16)


class NanRewardEnv(gym.Wrapper):
    """Pendulum whose reward is NaN from step ``at_step`` on."""

    def __init__(self, at_step: int) -> None:
        super().__init__(gym.make(ENV_ID))
        self.at_step, self.steps = at_step, 0

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        return obs, float("nan") if self.steps >= self.at_step else reward, terminated, truncated, info


@pytest.mark.parametrize("temperature", [0.0, 0.1, 0.9])
def test_single_actor_is_td3(temperature: float) -> None:
    net = dict(net_arch=[16])
    td3 = TD3("MlpPolicy", ENV_ID, seed=0, policy_kwargs=net, **TINY)
    # another seed: the copy of TD3's weights is what makes them equal
    gamid = GamidTD3(
        "MlpPolicy",
        ENV_ID,
        seed=1,
        policy_kwargs=dict(n_actors=1, **net),
        temperature_initial=temperature,
        temperature_final=temperature,
        **TINY,
    )
    assert_same_update_as_td3(td3, gamid, batch_size=32)


def test_single_actor_never_nan() -> None:
    actions = th.zeros(4, 1, 2, requires_grad=True)
    loss = diversity_loss(actions, std=0.1).sum()
    loss.backward()
    assert loss.item() == 0.0 and th.isfinite(actions.grad).all() and (actions.grad == 0).all()


def test_identical_actors_have_finite_gradients() -> None:
    # j = i and coincident actors: squared distances, never the NaN gradient of the norm at 0
    actions = th.zeros(4, 3, 2, requires_grad=True)
    diversity_loss(actions, std=0.1).sum().backward()
    assert th.isfinite(actions.grad).all()


def test_diversity_term_matches_the_formula() -> None:
    actions = th.tensor([[[0.0], [0.1], [0.3]]])  # B = 1, K = 3, one action dimension
    sigma = 0.2
    expected = sum(np.log(sum(np.exp(-((a - b) ** 2) / (2 * sigma**2)) for b in (0.0, 0.1, 0.3))) for a in (0.0, 0.1, 0.3))
    assert diversity_loss(actions, sigma).item() == pytest.approx(expected, rel=1e-5)


def test_diversity_step_repels() -> None:
    # One gradient step on the entropy term alone (τ = 1 in the loss) increases the mean pairwise distance:
    # the paper's repulsion, not the original code's attraction.
    model = GamidTD3("MlpPolicy", ENV_ID, seed=0, policy_kwargs=dict(net_arch=[16], n_actors=3), **TINY)
    obs = th.randn(64, 3)
    optimizer = th.optim.SGD(model.actor.parameters(), lr=0.05)
    before = mean_pairwise_distance(model.actor(obs)).item()
    diversity_loss(model.actor(obs), model.mixture_std).mean().backward()
    optimizer.step()
    after = mean_pairwise_distance(model.actor(obs)).item()
    assert after > before


def test_actor_loss_weights_return_and_entropy() -> None:
    model = GamidTD3(
        "MlpPolicy",
        ENV_ID,
        seed=0,
        policy_kwargs=dict(net_arch=[16], n_actors=3),
        temperature_initial=0.3,
        temperature_final=0.3,
        **TINY,
    )
    obs = th.randn(16, 3)
    model.temperature = 0.3
    actions = model.actor(obs)
    q1 = ensemble_q_values(model.critic, obs, actions, first_only=True).squeeze(2)
    expected = (0.7 * (-q1.sum(1)) + 0.3 * diversity_loss(actions, 0.1)).mean()
    th.testing.assert_close(model._actor_loss(obs), expected)


def test_target_goes_through_the_greedy_target_actor() -> None:
    model = GamidTD3("MlpPolicy", ENV_ID, seed=0, policy_kwargs=dict(net_arch=[16], n_actors=4), **TINY)
    next_obs = th.randn(50, 3)
    with th.no_grad():
        # online networks moved away from the targets: the target must use μ′ and Q′ only
        for param in (*model.actor.parameters(), *model.critic.parameters()):
            param.add_(th.randn_like(param))
        candidates = model.actor_target(next_obs)  # (50, 4, 1)
        values = ensemble_q_values(model.critic_target, next_obs, candidates).min(dim=2).values
        expected = candidates[th.arange(50), values.argmax(dim=1)]
        th.testing.assert_close(model._target_actions(next_obs), expected)
        # the online critic would choose differently on some states (otherwise the test could not fail)
        online = ensemble_q_values(model.critic, next_obs, candidates).min(dim=2).values
        assert (online.argmax(dim=1) != values.argmax(dim=1)).any()


def test_temperature_schedule_and_logs() -> None:
    model = GamidTD3(
        "MlpPolicy",
        ENV_ID,
        seed=0,
        policy_kwargs=dict(net_arch=[16], n_actors=2),
        temperature_initial=0.1,
        temperature_final=0.01,
        temperature_fraction=0.5,
        learning_starts=50,
        batch_size=16,
    )
    seen = []
    original = model._record_train_stats

    def record() -> None:
        original()
        seen.append((model.num_timesteps, model.logger.name_to_value["train/temperature"]))

    model._record_train_stats = record
    model.learn(200)
    for step, temperature in seen:
        progress = min((step - 1) / 200 / 0.5, 1.0)  # train() runs before the step count of its rollout is final
        assert temperature == pytest.approx(0.1 + progress * (0.01 - 0.1), abs=0.01)
    assert seen[-1][1] == pytest.approx(0.01)
    assert model.logger.name_to_value["train/diversity"] > 0


def test_behaviour_explores_other_actors_and_evaluation_is_greedy() -> None:
    model = GamidTD3("MlpPolicy", ENV_ID, seed=0, policy_kwargs=dict(net_arch=[16], n_actors=3), random_actor_prob=0.5, **TINY)
    obs = np.tile(np.array([[0.3, -0.2, 0.5]], dtype=np.float32), (400, 1))
    greedy, _ = model.predict(obs, deterministic=True)
    behaviour, _ = model.predict(obs, deterministic=False)
    assert np.all(greedy == greedy[0])
    other = ~np.isclose(behaviour, greedy).all(axis=1)
    # with ε = 0.5 and K = 3 a non-greedy actor acts with probability 1/3
    assert 0.25 < other.mean() < 0.42


def test_default_noise_is_td3s_and_the_mixture_noise_is_on_request() -> None:
    assert GamidTD3("MlpPolicy", ENV_ID, mixture_std=0.2, **TINY).action_noise is None  # TD3's: no noise
    model = GamidTD3("MlpPolicy", ENV_ID, mixture_std=0.2, mixture_noise=True, **TINY)
    assert isinstance(model.action_noise, MixtureActionNoise)
    assert model.action_noise._sigma.tolist() == [0.2]
    given = NormalActionNoise(np.zeros(1), 0.3 * np.ones(1))
    assert GamidTD3("MlpPolicy", ENV_ID, action_noise=given, **TINY).action_noise is given
    with pytest.raises(ValueError, match="mixture_noise"):
        GamidTD3("MlpPolicy", ENV_ID, action_noise=given, mixture_noise=True, **TINY)
    assert GamidTD3("MlpPolicy", ENV_ID, **TINY).policy.n_actors == 3  # the default K
    # K as a constructor argument (the policy argument filled in) or in policy_kwargs
    assert GamidTD3("MlpPolicy", ENV_ID, n_actors=5, **TINY).policy.n_actors == 5
    assert GamidTD3("MlpPolicy", ENV_ID, n_actors=2, policy_kwargs=dict(n_actors=2), **TINY).n_actors == 2


def test_single_actor_learns_and_acts_as_td3() -> None:
    # The whole of learn() with the defaults: the same behaviour actions in the buffer, the same networks
    kwargs = dict(learning_starts=50, batch_size=16, policy_kwargs=dict(net_arch=[8]), seed=3)
    td3 = TD3("MlpPolicy", ENV_ID, **kwargs).learn(150)
    gamid = GamidTD3("MlpPolicy", ENV_ID, n_actors=1, **kwargs).learn(150)
    np.testing.assert_array_equal(gamid.replay_buffer.actions[:150], td3.replay_buffer.actions[:150])
    assert_states_close(state(td3.policy.actor), as_td3_actor(state(gamid.policy.actor)), atol=0.0)


def test_load_overrides_of_the_noise_take_effect(tmp_path: Any) -> None:
    path = tmp_path / "gamid.zip"
    env = make_vec_env(ENV_ID, n_envs=2)  # SB3 wraps the noise in a VectorizedActionNoise for 2 envs
    kwargs = dict(learning_starts=4, batch_size=4, policy_kwargs=dict(net_arch=[8], n_actors=2))
    model = GamidTD3("MlpPolicy", env, mixture_noise=True, **kwargs)
    model.learn(10)
    assert isinstance(model.action_noise, VectorizedActionNoise)
    model.save(path)
    # σ: the noise is built again from the new mixture_std (SB3 vectorises it again in learn())
    loaded = GamidTD3.load(path, env=env, mixture_std=0.5)
    assert isinstance(loaded.action_noise, MixtureActionNoise) and loaded.action_noise._sigma.tolist() == [0.5]
    loaded.learn(10)
    assert all(noise._sigma.tolist() == [0.5] for noise in loaded.action_noise.noises)
    assert GamidTD3.load(path, env=env).action_noise._sigma.tolist() == [0.1]
    assert GamidTD3.load(path, env=env, mixture_noise=False).action_noise is None
    given = NormalActionNoise(np.zeros(1), 0.3 * np.ones(1))
    assert GamidTD3.load(path, env=env, mixture_noise=False, action_noise=given).action_noise is given
    with pytest.raises(ValueError, match="mixture_noise"):
        GamidTD3.load(path, env=env, action_noise=given)
    # a seed override seeds the actor draws too (as it seeds SB3's streams)
    assert GamidTD3.load(path, env=env, seed=7)._actor_rng.random() == np.random.default_rng(7).random()
    assert GamidTD3.load(path, env=env)._actor_rng.random() == model._actor_rng.random()
    # stats_window_size: the episode buffers kept for reset_num_timesteps=False get the new length
    assert GamidTD3.load(path, env=env, stats_window_size=3).ep_info_buffer.maxlen == 3


def test_diversity_term_is_finite_at_any_scale() -> None:
    # σ = 1e-30 made 2σ² a float32 0 (0/0 = NaN); the scale is capped, so the term stays finite (and the checks
    # keep σ in MIXTURE_STD_BOUNDS)
    actions = th.rand(4, 3, 2, requires_grad=True)
    for std in (1e-200, 1e-30, 1e-4, 100.0, 1e200):
        loss = diversity_loss(actions, std).sum()
        (gradient,) = th.autograd.grad(loss, actions)
        assert th.isfinite(loss) and th.isfinite(gradient).all(), std


#: (arguments at a bound of their check, ...): each trains a few steps with finite weights
BOUNDS = [
    dict(mixture_std=MIXTURE_STD_BOUNDS[0], mixture_noise=True),
    dict(mixture_std=MIXTURE_STD_BOUNDS[1], mixture_noise=True),
    dict(temperature_initial=0.0, temperature_final=0.0, random_actor_prob=0.0),
    dict(temperature_initial=1 - 1e-9, temperature_final=1 - 1e-9, temperature_fraction=1.0, random_actor_prob=1.0),
    dict(target_policy_noise=0.0, target_noise_clip=0.0),
    dict(target_policy_noise=TARGET_NOISE_MAX, target_noise_clip=TARGET_NOISE_MAX),
]


@pytest.mark.parametrize("kwargs", BOUNDS)
def test_training_at_the_bounds_stays_finite(kwargs: dict[str, Any]) -> None:
    model = GamidTD3("MlpPolicy", ENV_ID, seed=0, policy_kwargs=dict(net_arch=[8], n_actors=3), **kwargs, **SHORT)
    model.learn(120)
    assert model._n_updates > 0
    assert all(th.isfinite(param).all() for param in model.policy.parameters())


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(mixture_std=1e-30), "mixture_std"),
        (dict(mixture_std=MIXTURE_STD_BOUNDS[1] * 2), "mixture_std"),
        (dict(target_policy_noise=1e300), "target_policy_noise"),
        (dict(target_noise_clip=1e300), "target_noise_clip"),
        (dict(mixture_noise=1), "mixture_noise"),
    ],
)
def test_beyond_the_bounds_is_refused(kwargs: dict[str, Any], name: str) -> None:
    with pytest.raises((ValueError, TypeError), match=name):
        GamidTD3("MlpPolicy", ENV_ID, **kwargs, **TINY)


def test_nan_reward_stops_learn_by_default() -> None:
    model = GamidTD3("MlpPolicy", NanRewardEnv(at_step=60), seed=0, policy_kwargs=dict(net_arch=[8], n_actors=2), **SHORT)
    with pytest.raises(DivergenceError, match="reward") as error:
        model.learn(120)
    assert error.value.quantity == "reward"


def test_shipped_configs_give_the_papers_noise_explicitly() -> None:
    # the default noise is TD3's (none): the shipped recipe must give σ = 0.1 itself
    from sb3_robust.zoo import config_path

    with open(config_path("gamid_td3")) as file:
        blocks = yaml.safe_load(file)
    assert len(blocks) == 12
    for env_id, block in blocks.items():
        assert (block.get("noise_type"), block.get("noise_std")) == ("normal", 0.1), env_id
