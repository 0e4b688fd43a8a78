"""MultiSeed: S agents on stacked networks make each agent's single-agent update, never talk, and export as models."""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from helpers import use_fixed_batch
from stable_baselines3 import DDPG, DQN, SAC, TD3
from stable_baselines3.common.buffers import ReplayBufferSamples
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise, VectorizedActionNoise
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.dqn.policies import QNetwork
from stable_baselines3.td3.policies import Actor

from sb3_robust import ActionRobustDDPG, GamidTD3, RobustDQN
from sb3_robust.common.callbacks import DivergenceError
from sb3_robust.multiseed import MultiSeed
from sb3_robust.multiseed.buffer import StackedSamples
from sb3_robust.multiseed.stacked import StackedModule
from sb3_robust.robust_dqn.policies import DuelingQNetwork, ObservationAdversary


def tiny() -> dict[str, Any]:
    """Small networks and a short warm-up (a new dict each time: DDPG adds n_critics to its policy_kwargs)."""
    return dict(policy_kwargs=dict(net_arch=[16]), learning_starts=50, batch_size=16)


def arguments(extra: dict[str, Any]) -> dict[str, Any]:
    """:func:`tiny` with a case's own arguments (its policy_kwargs merged into the tiny ones)."""
    merged = {**tiny(), **extra}
    merged["policy_kwargs"] = {**tiny()["policy_kwargs"], **extra.get("policy_kwargs", {})}
    return merged


#: algorithm, env, extra arguments
CASES = {
    "ddpg": (DDPG, "Pendulum-v1", {}),
    "td3": (TD3, "Pendulum-v1", dict(policy_delay=2)),
    "dqn": (DQN, "CartPole-v1", dict(max_grad_norm=0.5)),
    # N = 1: the adversary's steps alternate with the actor's, so three steps exercise both players
    "ar_ddpg_pr": (ActionRobustDDPG, "Pendulum-v1", dict(alpha=0.3, n_actor_steps=1)),
    "ar_ddpg_nr": (ActionRobustDDPG, "Pendulum-v1", dict(mixture="noisy", alpha=0.3, n_actor_steps=1)),
    "ar_ddpg_nr_online": (
        ActionRobustDDPG,
        "Pendulum-v1",
        dict(mixture="noisy", alpha=0.2, n_actor_steps=1, other_player="online", actor_learning_rate=3e-4),
    ),
    # the original ActionRobustRL code's networks: the critic's LayerNorm takes the vmap path, its own weight decay
    "ar_ddpg_tessler_nets": (
        ActionRobustDDPG,
        "Pendulum-v1",
        dict(
            alpha=0.1,
            n_actor_steps=1,
            policy_kwargs=dict(activation_fn="tanh", critic_layer_norm=True, critic_weight_decay=1e-2, weight_init="tessler"),
        ),
    ),
    # one protagonist step, then one adversary step, ...; the dueling network takes the vmap path
    "robust_dqn": (
        RobustDQN,
        "CartPole-v1",
        dict(adversary_budget=0.1, protagonist_steps=1, adversary_steps=1, loss_alpha=1.0, max_grad_norm=0.5),
    ),
    "robust_dqn_no_adversary": (
        RobustDQN,
        "CartPole-v1",
        dict(loss_alpha=0.5, policy_kwargs=dict(net_arch=[16], dueling=False)),
    ),
}


def _batches(model: Any, n_agents: int, batch_size: int = 16, seed: int = 0) -> list[ReplayBufferSamples]:
    """One batch per agent, different for each, in the model's spaces (DQN: integer actions)."""
    gen = th.Generator().manual_seed(seed)
    obs_dim = model.observation_space.shape[0]
    batches = []
    for _ in range(n_agents):
        if isinstance(model, DQN | RobustDQN):
            actions = th.randint(0, model.action_space.n, (batch_size, 1), generator=gen).float()
        else:
            actions = th.rand(batch_size, model.action_space.shape[0], generator=gen) * 2 - 1
        batches.append(
            ReplayBufferSamples(
                observations=th.randn(batch_size, obs_dim, generator=gen),
                actions=actions,
                next_observations=th.randn(batch_size, obs_dim, generator=gen),
                dones=(th.rand(batch_size, 1, generator=gen) < 0.2).float(),
                rewards=th.randn(batch_size, 1, generator=gen),
            )
        )
    return batches


def _stacked(batches: list[ReplayBufferSamples]) -> StackedSamples:
    return StackedSamples(*(th.stack([getattr(b, field) for b in batches]) for field in StackedSamples._fields))


def _optimizers(model: Any) -> list[th.optim.Optimizer]:
    policy = model.policy
    if isinstance(model, DQN | RobustDQN):
        return [policy.optimizer]
    return [policy.actor.optimizer, policy.critic.optimizer]


def _max_difference(a: th.nn.Module, b: th.nn.Module) -> float:
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys()
    return max(float((sa[k] - sb[k]).abs().max()) for k in sa)


@pytest.mark.parametrize("n_agents", [1, 4])
@pytest.mark.parametrize("name", list(CASES))
def test_each_agent_makes_the_single_agent_update(name, n_agents):
    """From the same weights and its own batch, agent i's three gradient steps are the algorithm's own train()."""
    algorithm, env, extra = CASES[name]
    multi = MultiSeed(algorithm, "MlpPolicy", env, seeds=list(range(10, 10 + n_agents)), **arguments(extra))
    references = [copy.deepcopy(model) for model in multi._models]
    batches = _batches(references[0], n_agents)
    for index, generator in enumerate(multi._th_generators):
        generator.manual_seed(100 + index)
    for _ in range(3):
        multi.update.gradient_step(_stacked(batches), multi._th_generators)
    exported = multi.models()
    for index, (reference, batch) in enumerate(zip(references, batches, strict=True)):
        use_fixed_batch(reference, batch)
        reference.replay_buffer.size = lambda: 1  # RobustDQN's train() skips an empty buffer
        th.manual_seed(100 + index)  # TD3's target noise: the same draws as agent i's generator
        reference.train(gradient_steps=3, batch_size=16)
        assert _max_difference(reference.policy, exported[index].policy) < 1e-6
        assert exported[index]._n_updates == reference._n_updates == 3


@pytest.mark.parametrize("name", list(CASES))
def test_agents_never_exchange_information(name):
    """Perturbing agent 1's weights and batch leaves every other agent's update bitwise unchanged."""
    algorithm, env, extra = CASES[name]
    kwargs = dict(seeds=[0, 1, 2], **arguments(extra))
    runs = [MultiSeed(algorithm, "MlpPolicy", env, **kwargs) for _ in range(2)]
    batches = _batches(runs[0]._models[0], 3)
    for generator_set in (runs[0]._th_generators, runs[1]._th_generators):
        for index, generator in enumerate(generator_set):
            generator.manual_seed(index)
    perturbed = _stacked(batches)
    perturbed = perturbed._replace(rewards=perturbed.rewards.clone(), observations=perturbed.observations.clone())
    perturbed.rewards[1] += 1e3
    perturbed.observations[1] *= -5
    with th.no_grad():
        for module in runs[1].update.modules.values():
            for tensor in module.params.values():
                tensor[1].add_(0.5)
    for _ in range(2):
        runs[0].update.gradient_step(_stacked(batches), runs[0]._th_generators)
        runs[1].update.gradient_step(perturbed, runs[1]._th_generators)
    for module_name, module in runs[0].update.modules.items():
        other = runs[1].update.modules[module_name]
        for key, tensor in module.params.items():
            for agent in (0, 2):
                assert th.equal(tensor[agent], other.params[key][agent]), (module_name, key, agent)
            assert not th.equal(tensor[1], other.params[key][1])  # the perturbation did reach agent 1


def test_stacked_adam_is_independent_adams():
    """One Adam over stacked parameters = S Adams, one per agent (Adam is element-wise): checked over 5 steps with
    gradients of very different scales per agent (a coupled optimizer would mix them)."""
    layers = [th.nn.Linear(3, 4) for _ in range(3)]
    stacked = StackedModule(layers)
    from sb3_robust.multiseed.updates import stacked_optimizer

    singles = [th.optim.Adam(layer.parameters(), lr=1e-2) for layer in layers]
    optimizer = stacked_optimizer(singles, stacked)
    gen = th.Generator().manual_seed(0)
    for _ in range(5):
        grads = {
            name: th.randn(tensor.shape, generator=gen) * th.tensor([1e-4, 1.0, 1e3]).reshape(-1, *[1] * (tensor.dim() - 1))
            for name, tensor in stacked.params.items()
        }
        for name, tensor in stacked.params.items():
            tensor.grad = grads[name].clone()
        optimizer.step()
        for index, (layer, single) in enumerate(zip(layers, singles, strict=True)):
            for name, param in layer.named_parameters():
                param.grad = grads[name][index].clone()
            single.step()
    for index, layer in enumerate(layers):
        for name, param in layer.named_parameters():
            assert th.allclose(stacked.params[name][index], param, atol=1e-7, rtol=1e-6)


@pytest.mark.parametrize("name", list(CASES))
def test_fast_path_is_the_modules_own_computation(name):
    """SB3's MLP networks take the batched-product path, which gives what vmap over the module's own forward gives;
    every network's stacked output is each agent's own module's."""
    algorithm, env, extra = CASES[name]
    multi = MultiSeed(algorithm, "MlpPolicy", env, seeds=[0, 1], **arguments(extra))
    batch = _stacked(_batches(multi._models[0], 2))
    for module_name, module in multi.update.modules.items():
        # SB3's own MLP classes and RobustDQN's take the batched-product path (a subclass would take vmap's)
        own_module = getattr(multi._models[0].policy, module_name)
        fast_classes = (Actor, ContinuousCritic, QNetwork, DuelingQNetwork, ObservationAdversary)
        # a LayerNorm (the original ActionRobustRL critic) is not element-wise: that network takes vmap's path
        normed = any(isinstance(layer, th.nn.LayerNorm) for layer in own_module.modules())
        assert (module.fast is not None) == (type(own_module) in fast_classes and not normed), module_name
        args = (batch.observations, batch.actions) if "critic" in module_name else (batch.observations,)
        fast, general = module(*args), module.vmap_call(*args)
        for a, b in zip(
            fast if isinstance(fast, tuple) else (fast,), general if isinstance(general, tuple) else (general,), strict=True
        ):
            assert th.allclose(a, b, atol=1e-6)
        # agent i's slice of the fast path is agent i's own module (to rounding: a batched product may sum in
        # another order than F.linear)
        own = getattr(multi._models[1].policy, module_name)
        single = own(*(arg[1] for arg in args))
        first = fast[0] if isinstance(fast, tuple) else fast
        assert th.allclose(first[1], single[0] if isinstance(single, tuple) else single, atol=1e-6)


@pytest.mark.parametrize("name", list(CASES))
def test_learn_save_load_and_export(name, tmp_path):
    """learn() runs every agent; the saved file loads with the same weights; exported models predict as the agents."""
    algorithm, env, extra = CASES[name]
    multi = MultiSeed(algorithm, "MlpPolicy", env, seeds=[3, 7], **arguments(extra))
    before = [copy.deepcopy(model.policy) for model in multi._models]
    multi.learn(120)
    assert multi.num_timesteps == 120 and multi.update.n_updates > 0
    assert multi.replay_buffer.size() == 120
    observations = np.stack([multi._models[0].observation_space.sample() for _ in range(2)])
    actions = multi.predict(observations)
    path = multi.save(tmp_path / "agents")
    assert path.name == "agents.zip"
    for index, model in enumerate(multi.models()):
        assert _max_difference(before[index], model.policy) > 0  # it trained
        own, _ = model.predict(observations[index], deterministic=True)
        assert np.array_equal(own, actions[index])
        model.save(tmp_path / f"agent_{index}.zip")
        reloaded = algorithm.load(tmp_path / f"agent_{index}.zip")
        assert np.array_equal(reloaded.predict(observations[index], deterministic=True)[0], actions[index])
    again = MultiSeed.load(path)
    assert again.seeds == [3, 7] and again.num_timesteps == 120
    assert np.array_equal(again.predict(observations), actions)
    for model, other in zip(multi.models(), again.models(), strict=True):
        assert _max_difference(model.policy, other.policy) == 0
        for optimizer, other_optimizer in zip(_optimizers(model), _optimizers(other), strict=True):
            moments = [state["exp_avg"] for state in optimizer.state_dict()["state"].values()]
            assert moments and all(
                th.equal(a["exp_avg"], b["exp_avg"])
                for a, b in zip(
                    optimizer.state_dict()["state"].values(), other_optimizer.state_dict()["state"].values(), strict=True
                )
            )
    again.learn(60, reset_num_timesteps=False)
    assert again.num_timesteps == 180


def test_agents_follow_their_own_streams():
    """Two agents with the same architecture but different seeds start from different weights and see different
    episodes; the same seeds give the same run."""
    runs = [
        MultiSeed(
            DDPG,
            "MlpPolicy",
            "Pendulum-v1",
            seeds=[0, 1],
            action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)),
            **tiny(),
        )
        for _ in range(2)
    ]
    for run in runs:
        run.learn(80)
    first, second = runs
    assert not np.array_equal(first.replay_buffer.observations[:, 0], first.replay_buffer.observations[:, 1])
    assert np.array_equal(first.replay_buffer.observations, second.replay_buffer.observations)
    assert np.array_equal(first.replay_buffer.actions, second.replay_buffer.actions)


def _ou_noise() -> OrnsteinUhlenbeckActionNoise:
    """An OU process that moves fast enough to see in a few steps, starting away from 0."""
    return OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.3 * np.ones(1), theta=0.5, dt=0.1, initial_noise=np.array([0.25]))


def _episodes_of(lengths: list[int]) -> Callable[[], gym.Env]:
    """A factory of Pendulum envs whose k-th env (agent k's) has episodes of ``lengths[k]`` steps, cycling on reload."""
    counter = itertools.count()
    return lambda: gym.make("Pendulum-v1", max_episode_steps=lengths[next(counter) % len(lengths)])


def _record_noise(multi: MultiSeed) -> list[np.ndarray]:
    """The agents' exploration noise of every step from now on, ``(S, action_dim)`` each."""
    draws: list[np.ndarray] = []
    draw = multi._exploration_noise

    def recording() -> np.ndarray:
        draws.append(draw())
        return draws[-1]

    multi._exploration_noise = recording  # type: ignore[method-assign]
    return draws


class RecordSteps(BaseCallback):
    """Each step's locals: the agents' ``dones`` and ``new_obs``."""

    def __init__(self) -> None:
        super().__init__()
        self.dones: list[np.ndarray] = []
        self.new_obs: list[np.ndarray] = []

    def _on_step(self) -> bool:
        self.dones.append(self.locals["dones"].copy())
        self.new_obs.append(self.locals["new_obs"].copy())
        return True


def _reference_ou(noise: OrnsteinUhlenbeckActionNoise, rng: np.random.Generator, ends: np.ndarray, monkeypatch) -> np.ndarray:
    """SB3's own OrnsteinUhlenbeckActionNoise driven by ``rng``, reset after each step that ended an episode."""
    process = copy.deepcopy(noise)
    process.reset()
    draws = []
    with monkeypatch.context() as patch:
        patch.setattr(np.random, "normal", rng.normal)  # SB3's process draws from np.random
        for end in ends:
            draws.append(process())
            if end:
                process.reset()
    return np.stack(draws)


def test_ou_noise_is_each_agents_own_process(monkeypatch):
    """With OrnsteinUhlenbeckActionNoise, agent i's noise is SB3's OU process with the model's parameters, drawn from
    agent i's own noise stream and reset when agent i's episode ends (the agents' episodes end at other steps)."""
    multi = MultiSeed(DDPG, "MlpPolicy", _episodes_of([7, 11]), seeds=[0, 1], action_noise=_ou_noise(), **tiny())
    streams = [copy.deepcopy(rng) for rng in multi._noise_rngs]
    draws, steps = _record_noise(multi), RecordSteps()
    multi.learn(60, callback=steps)
    draws, ends = np.stack(draws), np.stack(steps.dones)  # (60, S, 1), (60, S)
    assert draws.dtype == np.float32 and [int(n) for n in ends.sum(axis=0)] == [60 // 7, 60 // 11]
    for agent in range(2):
        expected = _reference_ou(_ou_noise(), streams[agent], ends[:, agent], monkeypatch)
        assert np.array_equal(draws[:, agent], expected), agent
    assert not np.array_equal(draws[:, 0], draws[:, 1])


def test_save_and_load_continue_the_ou_processes(tmp_path):
    """save() keeps each agent's OU state with its streams: a loaded MultiSeed draws what the original draws next,
    and each exported model (and its zip) holds its own agent's state."""
    make = _episodes_of([7, 11])
    multi = MultiSeed(DDPG, "MlpPolicy", make, seeds=[0, 1], action_noise=_ou_noise(), **tiny())
    multi.learn(30)  # both agents mid-episode
    states = [state.copy() for state in multi._ou_states]
    assert not np.array_equal(states[0], states[1]) and not np.array_equal(states[0], _ou_noise().initial_noise)
    path = multi.save(tmp_path / "agents")
    loaded = MultiSeed.load(path, env=make)
    for state, restored in zip(states, loaded._ou_states, strict=True):
        assert np.array_equal(state, restored) and state.dtype == restored.dtype
    for index, model in enumerate(loaded.models()):
        assert np.array_equal(model.action_noise.noise_prev, states[index])
        model.save(tmp_path / f"agent_{index}.zip")
        assert np.array_equal(DDPG.load(tmp_path / f"agent_{index}.zip").action_noise.noise_prev, states[index])
    continued, resumed = _record_noise(multi), _record_noise(loaded)
    multi.learn(3, reset_num_timesteps=False)  # no episode ends before the third draw
    loaded.learn(3, reset_num_timesteps=False)
    assert np.array_equal(np.stack(continued), np.stack(resumed))


NORMALIZE = dict(norm_obs=True, norm_reward=False)


class Scaled(gym.ObservationWrapper):
    """Observations times 10 (the space kept): an agent whose env differs from the others'."""

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return (observation * 10).astype(observation.dtype)


def _raw_history(multi: MultiSeed, agent: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Agent ``agent``'s raw observations as VecNormalize saw them (the first reset, then each step's new
    observation, the next episode's first where one ended), its raw rewards and its episode ends, from the buffer."""
    size = multi.replay_buffer.size()
    observations = np.concatenate(
        [multi.replay_buffer.observations[:size, agent], multi._last_obs[agent : agent + 1]]  # the last new observation
    )
    return observations, multi.replay_buffer.rewards[:size, agent], multi.replay_buffer.dones[:size, agent] > 0


def _reference_statistics(
    observations: np.ndarray, rewards: np.ndarray, ends: np.ndarray, gamma: float
) -> tuple[RunningMeanStd, RunningMeanStd]:
    """SB3's RunningMeanStd of the observations (one update per observation, as a one-env VecNormalize does) and of
    the discounted returns (reset at each episode end)."""
    obs_rms, ret_rms = RunningMeanStd(shape=observations.shape[1:]), RunningMeanStd(shape=())
    for observation in observations:
        obs_rms.update(observation[None])
    returns = np.zeros(1)
    for reward, end in zip(rewards, ends, strict=True):
        returns = returns * gamma + np.array([reward], dtype=np.float32)
        ret_rms.update(returns)
        if end:
            returns[:] = 0
    return obs_rms, ret_rms


def _same_statistics(a: RunningMeanStd, b: RunningMeanStd) -> bool:
    return np.array_equal(a.mean, b.mean) and np.array_equal(a.var, b.var) and a.count == b.count


def test_each_agent_keeps_its_own_observation_statistics():
    """normalize: agent i's running mean and variance are SB3's RunningMeanStd updated with agent i's raw observations
    at every step (its return statistics with its discounted returns); the agents' statistics differ, and an agent
    whose env changes leaves the others' statistics, experience and actions bitwise unchanged."""
    runs = []
    for scaled in (False, True):
        counter = itertools.count()

        def make(scaled: bool = scaled, counter: itertools.count = counter) -> gym.Env:
            index = next(counter)
            env = gym.make("Pendulum-v1", max_episode_steps=(7, 11, 9)[index])
            return Scaled(env) if scaled and index == 1 else env

        multi = MultiSeed(DDPG, "MlpPolicy", make, seeds=[0, 1, 2], normalize=NORMALIZE, **tiny())
        multi.learn(80)
        runs.append(multi)
    multi = runs[0]
    assert multi.get_vec_normalize_env() is None  # one VecNormalize per agent, none for all
    for agent, statistics in enumerate(multi._normalizers):
        obs_rms, ret_rms = _reference_statistics(*_raw_history(multi, agent), gamma=0.99)
        assert statistics.obs_rms.count == 81 + 1e-4  # the first reset, then 80 steps
        assert _same_statistics(statistics.obs_rms, obs_rms) and _same_statistics(statistics.ret_rms, ret_rms)
        assert statistics is multi.models()[agent].get_vec_normalize_env()
    means = [statistics.obs_rms.mean for statistics in multi._normalizers]
    assert not np.array_equal(means[0], means[1]) and not np.array_equal(means[1], means[2])
    changed = runs[1]
    assert not np.array_equal(changed._normalizers[1].obs_rms.mean, multi._normalizers[1].obs_rms.mean)
    for agent in (0, 2):
        assert _same_statistics(changed._normalizers[agent].obs_rms, multi._normalizers[agent].obs_rms)
        for array in ("observations", "actions", "rewards"):
            mine, theirs = getattr(multi.replay_buffer, array), getattr(changed.replay_buffer, array)
            assert np.array_equal(mine[:, agent], theirs[:, agent]), (array, agent)


def test_each_agent_acts_and_trains_on_its_own_normalised_observations():
    """normalize: agent i acts on its observation normalised with its own statistics, and its batches, sampled from
    raw transitions, are what SB3's ReplayBuffer.sample(env=VecNormalize) gives with agent i's statistics (observations
    and rewards); on them the stacked update is the algorithm's own train()."""
    from stable_baselines3.common.buffers import ReplayBuffer

    multi = MultiSeed(
        TD3, "MlpPolicy", _episodes_of([7, 11]), seeds=[0, 1], normalize=dict(norm_reward=True, clip_obs=2.0), **tiny()
    )
    multi.learn(70)
    models = multi.models()
    for agent, statistics in enumerate(multi._normalizers):
        # the observation agent i acts on next: its raw observation in its own statistics' units, clipped at 2
        raw, rms = multi._last_obs[agent], statistics.obs_rms
        expected = np.clip((raw - rms.mean) / np.sqrt(rms.var + 1e-8), -2.0, 2.0).astype(np.float32)
        assert np.array_equal(multi._last_policy_obs[agent], expected)
        assert not np.allclose(expected, raw)
        acted = multi._policy_actions(multi._last_policy_obs, exploring=False)[agent]
        assert np.allclose(acted, models[agent].predict(expected, deterministic=True)[0], atol=1e-5)
    # the batches: SB3's own buffer of agent i's transitions, sampled at the same rows with agent i's VecNormalize
    rows = multi.replay_buffer.rows(16, multi._np_rngs)
    batch = multi.replay_buffer.get(rows, multi._normalizers)
    references = [copy.deepcopy(model) for model in models]
    single_batches = []
    size = multi.replay_buffer.size()
    for agent, model in enumerate(models):
        own = ReplayBuffer(size, model.observation_space, model.action_space, n_envs=1)
        for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
            getattr(own, name)[:] = getattr(multi.replay_buffer, name)[:size, agent : agent + 1]
        own.full = True
        single = own._get_samples(rows[agent], env=multi._normalizers[agent])
        single_batches.append(single)
        for field in StackedSamples._fields:
            assert th.equal(getattr(batch, field)[agent], getattr(single, field)), (agent, field)
        raw_rewards = th.as_tensor(multi.replay_buffer.rewards[rows[agent], agent][:, None])
        assert not th.allclose(single.rewards, raw_rewards)  # rewards normalised too
    for index, generator in enumerate(multi._th_generators):
        generator.manual_seed(100 + index)
    multi.update.gradient_step(batch, multi._th_generators)
    for index, (reference, single) in enumerate(zip(references, single_batches, strict=True)):
        use_fixed_batch(reference, single)
        th.manual_seed(100 + index)
        reference.train(gradient_steps=1, batch_size=16)
        assert _max_difference(reference.policy, multi.models()[index].policy) < 1e-6


def test_save_load_and_export_keep_each_agents_statistics(tmp_path):
    """save() keeps every agent's VecNormalize; a loaded MultiSeed continues them; an exported model's statistics,
    saved as VecNormalize.save writes them, load into a VecNormalize with the agent's obs_rms."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    multi = MultiSeed(DDPG, "MlpPolicy", "Pendulum-v1", seeds=[3, 7], normalize=NORMALIZE, **tiny())
    multi.learn(60)
    path = multi.save(tmp_path / "agents")
    loaded = MultiSeed.load(path)
    assert loaded.normalize == NORMALIZE
    for index, (mine, theirs) in enumerate(zip(multi._normalizers, loaded._normalizers, strict=True)):
        assert _same_statistics(mine.obs_rms, theirs.obs_rms) and _same_statistics(mine.ret_rms, theirs.ret_rms)
        assert (theirs.norm_obs, theirs.norm_reward, theirs.clip_obs) == (True, False, 10.0)
        loaded.models()[index].get_vec_normalize_env().save(str(tmp_path / f"vecnormalize_{index}.pkl"))
        again = VecNormalize.load(str(tmp_path / f"vecnormalize_{index}.pkl"), make_vec_env("Pendulum-v1"))
        assert _same_statistics(again.obs_rms, mine.obs_rms)
    assert np.array_equal(loaded._normalized(multi._last_obs), multi._last_policy_obs)  # the same units after loading
    loaded.learn(20, reset_num_timesteps=False)
    assert [statistics.obs_rms.count for statistics in loaded._normalizers] == [61 + 1e-4 + 21] * 2  # one reset more


BAD = [
    (dict(seeds=[]), ValueError, r"seeds: need at least one seed"),
    (dict(seeds=[1, 2, 1]), ValueError, r"seeds: .*\[1\] repeated"),
    (dict(seeds=[-1]), ValueError, r"seeds"),
    (dict(seeds="012"), TypeError, r"seeds: need a list of ints"),
    (dict(seeds=[0], seed=3), ValueError, r"seed: MultiSeed sets it"),
    (
        dict(seeds=[0], algorithm=SAC),
        TypeError,
        r"algorithm: MultiSeed trains DDPG, TD3, DQN, ActionRobustDDPG, RobustDQN; got SAC",
    ),
    (dict(seeds=[0], algorithm=GamidTD3), TypeError, r"algorithm: .*got GamidTD3"),
    (dict(seeds=[0], train_freq=(1, "episode")), ValueError, r"train_freq: MultiSeed trains every n steps"),
    (
        dict(seeds=[0], optimize_memory_usage=True, replay_buffer_kwargs=dict(handle_timeout_termination=False)),
        ValueError,
        r"optimize_memory_usage",
    ),
    (
        dict(seeds=[0], action_noise=VectorizedActionNoise(NormalActionNoise(np.zeros(1), np.ones(1)), 1)),
        TypeError,
        r"action_noise: .*NormalActionNoise and OrnsteinUhlenbeckActionNoise; got VectorizedActionNoise",
    ),
    (dict(seeds=[0], optimizer_class=th.optim.LBFGS), TypeError, r"optimizer_class: LBFGS is not element-wise"),
    (dict(seeds=[0], normalize="dict(norm_obs=True)"), TypeError, r"normalize: need True, False, None or a dict"),
    (
        dict(seeds=[0], normalize=dict(training=False)),
        ValueError,
        r"normalize: MultiSeed takes VecNormalize's .*\['training'\]",
    ),
    (dict(seeds=[0], normalize=dict(clip_obs=-1.0)), ValueError, r"normalize\['clip_obs'\] must be in \(0, inf\), got -1.0"),
    (dict(seeds=[0], normalize=dict(norm_reward=1)), TypeError, r"normalize\['norm_reward'\] must be a bool, got 1"),
]


@pytest.mark.parametrize(("kwargs", "error", "message"), BAD, ids=[m for _, _, m in BAD])
def test_bad_input_is_one_clear_error(kwargs, error, message):
    kwargs = dict(kwargs)
    algorithm = kwargs.pop("algorithm", DDPG)
    optimizer_class = kwargs.pop("optimizer_class", None)
    if optimizer_class is not None:
        kwargs["policy_kwargs"] = dict(net_arch=[16], optimizer_class=optimizer_class)
    with pytest.raises(error, match=message):
        MultiSeed(algorithm, "MlpPolicy", "Pendulum-v1", learning_starts=50, **kwargs)


def test_env_must_be_an_id_or_a_factory():
    import gymnasium as gym

    with pytest.raises(TypeError, match=r"env: need an env id or a function"):
        MultiSeed(DDPG, "MlpPolicy", gym.make("Pendulum-v1"), seeds=[0])


def test_a_non_finite_reward_names_the_seed_and_stops_every_agent():
    import gymnasium as gym

    class NaNAt(gym.Wrapper):
        def __init__(self, env):
            super().__init__(env)
            self.steps = 0

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            self.steps += 1
            # only the agent whose env was seeded 5 breaks: its first observation differs from the others'
            return (
                obs,
                (float("nan") if self.steps == 30 and self.env.unwrapped.seed_marker else reward),
                terminated,
                truncated,
                info,
            )

    def make() -> gym.Env:
        env = gym.make("Pendulum-v1")
        env.unwrapped.seed_marker = make.count == 1
        make.count += 1
        return NaNAt(env)

    make.count = 0
    multi = MultiSeed(DDPG, "MlpPolicy", make, seeds=[4, 5, 6], **tiny())
    with pytest.raises(DivergenceError, match=r"reward of the agent with seed 5 is nan at step 30"):
        multi.learn(100)
    assert multi.replay_buffer.size() == 29  # the NaN transition was not stored


def test_pr_behaviour_plays_the_adversary_with_probability_alpha():
    """ActionRobustDDPG's PR mixture per agent: after the warm-up, agent i's stored action is its adversary's
    clip(μ̄(s)) on about α of the steps (one coin per agent and step, from the agent's own stream)."""
    multi = MultiSeed(ActionRobustDDPG, "MlpPolicy", "Pendulum-v1", seeds=[0, 1], alpha=0.4, **tiny())
    observations = np.stack([multi._models[0].observation_space.sample() for _ in range(2)]).astype(np.float32)
    actor = np.zeros((2, 1), dtype=np.float32)  # the adversary never plays exactly 0.0 here
    played = np.stack([multi.update.behaviour(observations, actor) for _ in range(400)])  # (400, S, 1)
    adversary = multi.update.modules["adversary"](th.as_tensor(observations).unsqueeze(1), detach=True)[:, 0]
    for agent in range(2):
        plays = played[:, agent, 0] != 0.0
        assert 0.3 < plays.mean() < 0.5
        assert np.allclose(played[plays, agent, 0], np.clip(adversary[agent].numpy(), -1, 1))
    assert not np.array_equal(played[:, 0] != 0, played[:, 1] != 0)  # independent coins


@pytest.mark.skipif(not th.cuda.is_available(), reason="no CUDA device")
@pytest.mark.parametrize("name", ["td3", "dqn"])
def test_cuda(name):
    algorithm, env, extra = CASES[name]
    multi = MultiSeed(algorithm, "MlpPolicy", env, seeds=[0, 1], device="cuda", **arguments(extra))
    multi.learn(100)
    assert multi.update.modules[multi.update.acting_network].parameters()[0].is_cuda
    assert multi.models()[1].policy.device.type == "cuda"


def test_cli_train_with_seeds(tmp_path):
    """``sb3-robust train --seeds 0 1``: one process trains both agents; each is saved as its own run's model (which
    the evaluator's run-folder globs read), and all of them in one MultiSeed file."""
    from helpers import run_cli_here

    args = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "-n", "200", "--seeds", "4", "9", "-f", "logs"]
    args += ["-params", "learning_starts:100", "policy_kwargs:dict(net_arch=[16])", "--eval-freq", "-1"]
    result = run_cli_here(args, tmp_path)
    assert result.returncode == 0, result.stderr
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    stacked = MultiSeed.load(run / "Pendulum-v1_seeds.zip")
    assert stacked.seeds == [4, 9] and stacked.num_timesteps == 200
    observation = np.zeros((2, 3), dtype=np.float32)
    for index, seed in enumerate((4, 9)):
        model = DDPG.load(run / f"seed_{seed}" / "Pendulum-v1.zip")
        assert model.num_timesteps == 200
        assert np.array_equal(model.predict(observation[index], deterministic=True)[0], stacked.predict(observation)[index])


CLI_BAD = [
    (
        ["--seeds", "0", "-params", "normalize:dict(norm_obs=True, clip_obs=-1.0)"],
        "argument -params: normalize['clip_obs'] must be in (0, inf), got -1.0",
    ),
    (["--seeds", "0", "0"], "argument --seeds: each seed trains one agent, so no seed twice; [0] repeated in [0, 0]"),
    (["--seeds", "0", "1", "--seed", "3"], "argument --seeds: not with --seed (each agent's seed is one of --seeds)"),
    (
        ["--seeds", "0", "--algo", "gamid_td3"],
        "argument --seeds: gamid_td3 is not stacked (MultiSeed trains ar_ddpg, ddpg, dqn, robust_dqn, td3)",
    ),
]


@pytest.mark.parametrize(("extra", "message"), CLI_BAD, ids=[m for _, m in CLI_BAD])
def test_cli_seeds_errors_are_one_line(extra, message, tmp_path):
    from helpers import run_cli_here

    algo = extra[extra.index("--algo") + 1] if "--algo" in extra else "ddpg"
    extra = [a for i, a in enumerate(extra) if a != "--algo" and (i == 0 or extra[i - 1] != "--algo")]
    result = run_cli_here(["train", "--algo", algo, "--env", "Pendulum-v1", "-n", "200", "-f", "logs", *extra], tmp_path)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines[-1] == f"sb3-robust train: error: {message}"
    assert not (tmp_path / "logs" / algo).exists() or not any((tmp_path / "logs" / algo).iterdir())


def test_cli_seeds_checkpoints_and_resume(tmp_path):
    """``--seeds`` with ``--save-freq``: checkpoints hold every agent, the stacked replay buffer and the streams;
    ``--resume`` continues the newest one (step counter, updates, buffer) and refuses other seeds."""
    from helpers import run_cli_here

    from sb3_robust.common.checkpoints import latest_checkpoint, read_checkpoint_state

    base = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "--seeds", "0", "1", "-f", "logs", "--eval-freq", "-1"]
    base += ["-params", "learning_starts:100", "policy_kwargs:dict(net_arch=[16])", "--save-freq", "200"]
    assert run_cli_here([*base, "-n", "500"], tmp_path).returncode == 0
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    checkpoint = latest_checkpoint(run / "checkpoints")
    state = read_checkpoint_state(checkpoint)
    assert state["seeds"] == [0, 1] and state["num_timesteps"] == 400 and state["buffer_pos"] == 400
    assert state["algorithm"] == "stable_baselines3.ddpg.ddpg.DDPG" and state["n_updates"] == 300
    # the run "was killed" after its checkpoint at step 400: no final models
    (run / "Pendulum-v1_seeds.zip").unlink()
    refused = run_cli_here([*base[:6], "0", "2", *base[8:], "-n", "700", "--resume", str(run)], tmp_path)
    assert refused.returncode == 2 and "trained seeds [0, 1], not [0, 2]" in refused.stderr
    result = run_cli_here([*base, "-n", "700", "--resume", str(run)], tmp_path)
    assert result.returncode == 0, result.stderr
    assert not (tmp_path / "logs" / "ddpg" / "Pendulum-v1_2").exists()  # continued in its own folder
    final = MultiSeed.load(run / "Pendulum-v1_seeds.zip")
    assert final.num_timesteps == 700 and final.update.n_updates == 600  # 300 before the checkpoint, 300 after
    assert read_checkpoint_state(latest_checkpoint(run / "checkpoints"))["buffer_pos"] == 600  # the buffer went on
    again = run_cli_here([*base, "-n", "700", "--resume", str(run)], tmp_path)
    assert again.returncode == 0 and "nothing to resume" in again.stdout


def test_cli_seeds_with_ou_noise_and_normalisation(tmp_path):
    """``--seeds`` with the original ActionRobustRL recipe's OU noise and observation normalisation: each agent's
    statistics are written where a separate run writes them (``seed_<s>/<env>/vecnormalize.pkl``, which
    ``sb3-robust robustness`` and the benchmark's cells find), and ``--resume`` continues them."""
    from types import SimpleNamespace

    from helpers import run_cli_here
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_robust.benchmark.cells import _final_models
    from sb3_robust.common.checkpoints import latest_checkpoint, read_checkpoint_state
    from sb3_robust.zoo.robustness import find_model

    base = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "--seeds", "0", "1", "-f", "logs", "--eval-freq", "-1"]
    base += ["--save-freq", "200", "-params", "learning_starts:100", "policy_kwargs:dict(net_arch=[16])"]
    base += ["normalize:dict(norm_obs=True, norm_reward=False)", "noise_type:'ornstein-uhlenbeck'", "noise_std:0.2"]
    result = run_cli_here([*base, "-n", "600"], tmp_path)
    assert result.returncode == 0, result.stderr
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    stacked = MultiSeed.load(run / "Pendulum-v1_seeds.zip")
    assert stacked.normalize == dict(norm_obs=True, norm_reward=False, gamma=0.98)  # rl_zoo3 adds the config's gamma
    assert len(stacked._ou_states) == 2 and type(stacked._models[0].action_noise) is OrnsteinUhlenbeckActionNoise
    cell = SimpleNamespace(env=SimpleNamespace(folder="Pendulum-v1"), seeds=[0, 1])
    for index, (seed, trained) in enumerate(zip((0, 1), _final_models(run, cell), strict=True)):
        statistics = run / f"seed_{seed}" / "Pendulum-v1" / "vecnormalize.pkl"
        assert find_model(run / f"seed_{seed}", "Pendulum-v1") == (run / f"seed_{seed}" / "Pendulum-v1.zip", statistics)
        assert trained.vec_normalize == statistics
        loaded = VecNormalize.load(str(statistics), make_vec_env("Pendulum-v1"))
        assert _same_statistics(loaded.obs_rms, stacked._normalizers[index].obs_rms)
        assert loaded.obs_rms.count == 601 + 1e-4 and not loaded.norm_reward
    assert not _same_statistics(stacked._normalizers[0].obs_rms, stacked._normalizers[1].obs_rms)
    checkpoint = latest_checkpoint(run / "checkpoints")
    assert read_checkpoint_state(checkpoint)["num_timesteps"] == 400
    (run / "Pendulum-v1_seeds.zip").unlink()  # "killed" after the checkpoint at step 400
    result = run_cli_here([*base, "-n", "800", "--resume", str(run)], tmp_path)
    assert result.returncode == 0, result.stderr
    final = MultiSeed.load(run / "Pendulum-v1_seeds.zip")
    assert final.num_timesteps == 800
    # the checkpoint's statistics went on: 1 reset + 400 steps before it, 1 reset + 400 steps after
    assert [statistics.obs_rms.count for statistics in final._normalizers] == [802 + 1e-4] * 2
    (run / "Pendulum-v1_seeds.zip").unlink()
    changed = [arg.replace("norm_reward=False", "norm_reward=True") for arg in base]
    refused = run_cli_here([*changed, "-n", "900", "--resume", str(run)], tmp_path)
    assert refused.returncode == 2 and "normalises with {'norm_obs': True, 'norm_reward': False" in refused.stderr


def test_save_keeps_the_streams_and_the_buffer(tmp_path):
    multi = MultiSeed(TD3, "MlpPolicy", "Pendulum-v1", seeds=[2, 3], **tiny())
    multi.learn(120)
    multi.save(tmp_path / "agents.zip")
    multi.save_replay_buffer(tmp_path / "buffer.pkl")
    loaded = MultiSeed.load(tmp_path / "agents.zip")
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert loaded._episode_num == multi._episode_num and loaded.update.n_updates == multi.update.n_updates
    assert [r.random() for r in loaded._np_rngs] == [r.random() for r in multi._np_rngs]
    assert [r.random() for r in loaded._noise_rngs] == [r.random() for r in multi._noise_rngs]
    assert all(
        th.equal(a.get_state(), b.get_state()) for a, b in zip(loaded._th_generators, multi._th_generators, strict=True)
    )
    assert np.array_equal(loaded.replay_buffer.observations, multi.replay_buffer.observations)
    assert loaded.replay_buffer.pos == multi.replay_buffer.pos
    other = MultiSeed(TD3, "MlpPolicy", "Pendulum-v1", seeds=[2, 3, 4], **tiny())
    with pytest.raises(ValueError, match="holds no replay buffer of these 3 agents"):
        other.load_replay_buffer(tmp_path / "buffer.pkl")


def test_agents_that_differ_are_refused_naming_the_setting(tmp_path):
    """A saved MultiSeed whose agents do not share a setting (edited by hand, or mixed files) is refused on load."""
    import io
    import zipfile

    multi = MultiSeed(DDPG, "MlpPolicy", "Pendulum-v1", seeds=[0, 1], **tiny())
    path = multi.save(tmp_path / "agents.zip")
    other = DDPG("MlpPolicy", "Pendulum-v1", seed=1, gamma=0.9, **tiny())
    buffer = io.BytesIO()
    other.save(buffer)
    mixed = tmp_path / "mixed.zip"
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(mixed, "w") as target:
        for name in source.namelist():
            target.writestr(name, buffer.getvalue() if name == "seed_1.zip" else source.read(name))
    with pytest.raises(ValueError, match=r"gamma: every agent must share it .* seed 0 has 0.99, the agent of seed 1 0.9"):
        MultiSeed.load(mixed)


def test_callbacks_progress_bar_and_logs(tmp_path):
    """SB3 callbacks see the MultiSeed, one call per step of the S envs; the logger writes a column per seed."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Count(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.steps: list[int] = []
            self.rollouts = 0

        def _on_step(self) -> bool:
            self.steps.append(self.num_timesteps)
            assert self.locals["rewards"].shape == (2,)  # the agents' rewards of this step
            return True

        def _on_rollout_end(self) -> None:
            self.rollouts += 1

    count = Count()
    multi = MultiSeed(DQN, "MlpPolicy", "CartPole-v1", seeds=[0, 1], tensorboard_log=None, verbose=0, **tiny())
    from stable_baselines3.common.logger import configure

    multi.learn(80, callback=count, progress_bar=True, log_interval=1)
    assert (
        count.model is multi
        and count.steps == list(range(1, 81))
        and count.rollouts == 80 // multi._models[0].train_freq.frequency
    )
    multi.set_logger(configure(str(tmp_path), ["csv"]))
    multi.learn(200, reset_num_timesteps=False, log_interval=1)
    text = (tmp_path / "progress.csv").read_text()
    assert "seed_0/ep_rew_mean" in text and "seed_1/ep_rew_mean" in text and "rollout/ep_rew_mean" in text


def test_stacked_linear_backward_is_autograds():
    """StackedLinear (large layers) gives the gradients autograd gives for the same batched product."""
    from sb3_robust.multiseed.stacked import StackedLinear

    gen = th.Generator().manual_seed(0)
    x = th.randn(3, 5, 4, generator=gen, requires_grad=True)
    weight = th.randn(3, 6, 4, generator=gen, requires_grad=True)
    bias = th.randn(3, 6, generator=gen, requires_grad=True)
    upstream = th.randn(3, 5, 6, generator=gen)
    (StackedLinear.apply(x, weight, bias) * upstream).sum().backward()
    ours = [tensor.grad.clone() for tensor in (x, weight, bias)]
    for tensor in (x, weight, bias):
        tensor.grad = None
    (th.baddbmm(bias.unsqueeze(1), x, weight.mT) * upstream).sum().backward()
    for mine, theirs in zip(ours, (x.grad, weight.grad, bias.grad), strict=True):
        assert th.allclose(mine, theirs, atol=1e-6)
    assert ours[1].is_contiguous()  # the weight's own layout


def test_large_layers_make_the_single_agent_update():
    """With [128, 128] networks the 128 x 128 layers take StackedLinear: still TD3's own update."""
    extra = dict(policy_kwargs=dict(net_arch=[128, 128]), learning_starts=50, batch_size=16)
    multi = MultiSeed(TD3, "MlpPolicy", "Pendulum-v1", seeds=[0, 1], **extra)
    references = [copy.deepcopy(model) for model in multi._models]
    batches = _batches(references[0], 2)
    for index, generator in enumerate(multi._th_generators):
        generator.manual_seed(100 + index)
    for _ in range(2):
        multi.update.gradient_step(_stacked(batches), multi._th_generators)
    for index, (reference, batch, exported) in enumerate(zip(references, batches, multi.models(), strict=True)):
        use_fixed_batch(reference, batch)
        th.manual_seed(100 + index)
        reference.train(gradient_steps=2, batch_size=16)
        assert _max_difference(reference.policy, exported.policy) < 1e-6


def test_load_of_the_wrong_file_is_one_clear_error(tmp_path):
    DDPG("MlpPolicy", "Pendulum-v1", **tiny()).save(tmp_path / "single.zip")
    with pytest.raises(ValueError, match=r"holds no multiseed.json: it is not a MultiSeed file"):
        MultiSeed.load(tmp_path / "single.zip")
    (tmp_path / "notes.txt").write_text("not a zip")
    with pytest.raises(ValueError, match=r"is not a zip file that MultiSeed.save wrote"):
        MultiSeed.load(tmp_path / "notes.txt")
    with pytest.raises(ValueError, match=r"total_timesteps"):
        MultiSeed(DDPG, "MlpPolicy", "Pendulum-v1", seeds=[np.int64(0)], **tiny()).learn(0)


def test_hostile_arguments_at_construction_load_and_predict(tmp_path):
    with pytest.raises(ValueError, match=r"gamma: must be a number in \[0, 1\], got nan"):
        MultiSeed(DDPG, "MlpPolicy", "Pendulum-v1", seeds=[0], gamma=float("nan"), **tiny())
    with pytest.raises(ValueError, match=r"device: 'tpu' is not a torch device"):
        MultiSeed(DDPG, "MlpPolicy", "Pendulum-v1", seeds=[0], device="tpu", **tiny())
    multi = MultiSeed(DDPG, "MlpPolicy", "Pendulum-v1", seeds=[0, 1], **tiny())
    with pytest.raises(ValueError, match=r"observations: need one observation per agent, shape \(2, 3\), got \(3, 3\)"):
        multi.predict(np.zeros((3, 3), dtype=np.float32))
    path = multi.save(tmp_path / "agents")
    with pytest.raises(TypeError, match=r"env: need an env id or a function"):
        MultiSeed.load(path, env=123)
    with pytest.raises(ValueError, match=r"device: 'tpu'"):
        MultiSeed.load(path, device="tpu")
    with pytest.raises(ValueError, match=r"path: no file"):
        MultiSeed.load(tmp_path / "missing.zip")
