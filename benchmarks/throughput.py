"""
Training throughput of each sb3_robust algorithm relative to its SB3 base (``--algo``, a zoo key):
``ar_ddpg`` — ActionRobustDDPG (PR, N=10; NR, N=1) against SB3's DDPG;
``gamid_td3`` — GamidTD3 with K = 1, 3, 5, 7 against SB3's TD3;
``aeap`` — AEAP with N = 7 (and N = 3) against SB3's TD3;
``robust_dqn`` — RobustDQN (dueling double DQN with Barron's loss) with the adversary off, on, and with the
worst-fraction buffer against SB3's DQN (``--env CartPole-v1``: train_freq 1, one gradient step per env step);
``cvar_reinforce`` — CVaRReinforce (CVaR) against its own λ ≡ 0 run and SB3's A2C, and CVaRActorCritic against A2C,
on the Random Barrier world (the default ``--env`` for it) with the zoo config's settings (below).

Same env, networks, batch size and one gradient step per env step; the contenders are interleaved round by round
in one process (so drifts of the machine's speed hit all of them alike), and each figure is the median over rounds.
Two measures:

- ``learn``: env steps per second of ``model.learn()`` (acting + one gradient step per env step);
- ``train``: gradient steps per second of ``model.train()`` alone, on a filled buffer (the update's own cost).

For the ensembles, ``--acting`` also times one acting step (a single observation, as in ``learn()`` with one env)
with the K actors batched in one forward against a Python loop over them: the actors alone, and GamidTD3's greedy
choice (K actor passes and K twin-critic passes).

Expected ratios, from a count of network passes per env step (one gradient step per env step, policy_delay 2):
AEAP acts, builds the target and updates with one actor, so it does TD3's passes (bound ≈ 1, goal ≥ 0.90);
GamidTD3 runs all K actors (and the critic on K actions) to act, in the target and in the actor loss, so on a CPU,
where cost grows with the batch, its bound is about 0.5 for K = 3 (goal ≥ 0.45). RobustDQN without the adversary adds
the double-DQN pass Q(s′) and the dueling heads (goal ≥ 0.85); with it, a protagonist step also runs the adversary on s
and s′, an adversary step runs it once with its backward and the Q-network twice, and acting runs it once (goal ≥ 0.70).

``cvar_reinforce`` is on-policy and has its own measures: env steps per second of ``learn()`` with the settings of
the ``sb3_robust/RandomBarrier-v0`` block of ``zoo_configs/cvar_reinforce.yml`` (N = 100 episodes per update,
[64, 64]; the constraint CVaR_0.95 of the cost at most −300), A2C and CVaRActorCritic with A2C's defaults
(n_steps 5), against A2C and against the λ ≡ 0 run; and the time of one update on one and the same batch of N
episodes, which isolates what the constraint adds (the policies act differently, so their episodes, and their
updates per env step, differ). ``--net-arch``, ``--batch-size`` and ``--acting`` do not apply to it.

Usage::

    python benchmarks/throughput.py --algo ar_ddpg --env Pendulum-v1 --rounds 5 --steps 1000
    python benchmarks/throughput.py --algo gamid_td3 --env Pendulum-v1 --rounds 5 --steps 1000 --acting
    python benchmarks/throughput.py --algo robust_dqn --env CartPole-v1 --rounds 5 --steps 1000
    python benchmarks/throughput.py --algo cvar_reinforce --rounds 5 --steps 5000
"""

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
import yaml
from gymnasium import spaces
from stable_baselines3 import A2C, DDPG, DQN, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise

from sb3_robust import AEAP, ActionRobustDDPG, CVaRActorCritic, CVaRReinforce, GamidTD3, RobustDQN
from sb3_robust.common.ensemble import ensemble_q_values
from sb3_robust.recipes import CONSTRAINT_KEYS
from sb3_robust.zoo import config_path


def ar_ddpg_contenders(env_id: str, kwargs: dict[str, Any]) -> dict[str, BaseAlgorithm]:
    """SB3's DDPG (the base, first) and ActionRobustDDPG's two mixtures with their default schedules."""
    return {
        "ddpg": DDPG("MlpPolicy", env_id, **kwargs),
        "ar_ddpg_pr_n10": ActionRobustDDPG("MlpPolicy", env_id, mixture="probabilistic", n_actor_steps=10, **kwargs),
        "ar_ddpg_nr_n1": ActionRobustDDPG("MlpPolicy", env_id, mixture="noisy", n_actor_steps=1, **kwargs),
    }


def _with_actors(kwargs: dict[str, Any], n_actors: int) -> dict[str, Any]:
    return {**kwargs, "policy_kwargs": {**kwargs["policy_kwargs"], "n_actors": n_actors}}


def gamid_td3_contenders(env_id: str, kwargs: dict[str, Any]) -> dict[str, BaseAlgorithm]:
    """SB3's TD3 (the base, first) and GamidTD3 with K = 1, 3, 5, 7."""
    models: dict[str, BaseAlgorithm] = {"td3": TD3("MlpPolicy", env_id, **kwargs)}
    for k in (1, 3, 5, 7):
        models[f"gamid_td3_k{k}"] = GamidTD3("MlpPolicy", env_id, **_with_actors(kwargs, k))
    return models


def aeap_contenders(env_id: str, kwargs: dict[str, Any]) -> dict[str, BaseAlgorithm]:
    """SB3's TD3 (the base, first) and AEAP with N = 7 and N = 3, all actors active (no pruning in the run)."""
    models: dict[str, BaseAlgorithm] = {"td3": TD3("MlpPolicy", env_id, **kwargs)}
    for n in (7, 3):
        models[f"aeap_n{n}"] = AEAP("MlpPolicy", env_id, pruning="none", **_with_actors(kwargs, n))
    return models


def robust_dqn_contenders(env_id: str, kwargs: dict[str, Any]) -> dict[str, BaseAlgorithm]:
    """SB3's DQN (the base, first) and RobustDQN: adversary off, on (4 protagonist : 1 adversary step), and the
    worst-fraction buffer (ε = 0.2, N = 10) without the adversary. One gradient step per env step for all."""
    kwargs = {**kwargs, "train_freq": 1, "gradient_steps": 1}
    return {
        "dqn": DQN("MlpPolicy", env_id, **kwargs),
        "robust_dqn_off": RobustDQN("MlpPolicy", env_id, loss_alpha=1.0, **kwargs),
        "robust_dqn_on": RobustDQN("MlpPolicy", env_id, loss_alpha=1.0, adversary_budget=0.05, **kwargs),
        "robust_dqn_epopt": RobustDQN("MlpPolicy", env_id, loss_alpha=1.0, worst_fraction=0.2, **kwargs),
    }


#: zoo key → builder of {name: model}, the SB3 base first (its rate is the denominator of every ratio)
CONTENDERS = {
    "ar_ddpg": ar_ddpg_contenders,
    "gamid_td3": gamid_td3_contenders,
    "aeap": aeap_contenders,
    "robust_dqn": robust_dqn_contenders,
}

#: The Random Barrier world, the env of ``--algo cvar_reinforce`` (its zoo config block gives the settings)
BARRIER_ENV_ID = "sb3_robust/RandomBarrier-v0"
#: The constraint of the CVaRReinforce contenders: CVaR_0.95 of the cost (the negated return) at most −300
CVAR_CONSTRAINT: dict[str, Any] = dict(constraint="cvar", confidence=0.95, threshold=-300.0)


def barrier_config() -> dict[str, Any]:
    """The ``sb3_robust/RandomBarrier-v0`` block of ``zoo_configs/cvar_reinforce.yml`` as constructor arguments
    (n_timesteps, policy and the constraint removed)."""
    with open(config_path("cvar_reinforce")) as file:
        block = dict(yaml.safe_load(file)[BARRIER_ENV_ID])
    for key in ("n_timesteps", "policy", *CONSTRAINT_KEYS):
        block.pop(key, None)
    return block


def cvar_reinforce_contenders(env_id: str, device: str) -> dict[str, BaseAlgorithm]:
    """SB3's A2C (the base, first), CVaRReinforce with λ ≡ 0 (its own base) and with λ from 1, and CVaRActorCritic
    (A2C's defaults on the augmented state, plus the ν and λ steps of every update); one env each, seed 0."""
    block = {**barrier_config(), **CVAR_CONSTRAINT}

    def env() -> Any:
        return make_vec_env(env_id, n_envs=1, seed=0)

    return {
        "a2c": A2C("MlpPolicy", env(), seed=0, device=device),
        "cvar_reinforce_lambda0": CVaRReinforce("MlpPolicy", env(), seed=0, device=device, **{**block, "lagrange_max": 0.0}),
        "cvar_reinforce": CVaRReinforce("MlpPolicy", env(), seed=0, device=device, **{**block, "lagrange_init": 1.0}),
        "cvar_actor_critic": CVaRActorCritic(
            "MlpPolicy", env(), seed=0, device=device, threshold=-300.0, reward_scale=0.01, lagrange_init=1.0
        ),
    }


def cvar_reinforce_throughput(args: argparse.Namespace) -> None:
    """
    Print the env steps per second of learn() of :func:`cvar_reinforce_contenders`, interleaved round by round,
    against A2C and against λ ≡ 0; then the time of one update of the two CVaRReinforce runs on one and the same
    batch of N episodes.
    """
    models: dict[str, Any] = dict(cvar_reinforce_contenders(args.env, args.device))
    for model in models.values():
        model.set_logger(configure(None, [""]))
    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            start, steps = time.perf_counter(), model.num_timesteps
            model.learn(args.steps, reset_num_timesteps=False)
            rates[name].append((model.num_timesteps - steps) / (time.perf_counter() - start))

    print(
        f"algo={args.algo} env={args.env} rounds={args.rounds} steps/round={args.steps} threads={args.threads} "
        f"device={args.device} torch={th.__version__}"
    )
    base = statistics.median(rates["a2c"])
    own = statistics.median(rates["cvar_reinforce_lambda0"])
    print(f"{'contender':<24} {'steps/s (median)':>17} {'vs A2C':>8} {'vs λ≡0':>8}")
    for name, values in rates.items():
        rate = statistics.median(values)
        print(f"{name:<24} {rate:17.0f} {rate / base:8.2f} {rate / own:8.2f}")
    # The policies above act differently (their episodes differ in length, so their updates per env step too): the
    # cost of the update itself, on one and the same batch of N episodes, isolates what the constraint adds
    print(f"\n{'update on one batch':<24} {'ms (median)':>17} {'vs λ≡0':>8}")
    batch_model = models["cvar_reinforce_lambda0"]
    _, callback = batch_model._setup_learn(10**9, None)
    batch_model.collect_rollouts(batch_model.env, callback, batch_model.rollout_buffer, 0)
    times: dict[str, float] = {}
    for name in ("cvar_reinforce_lambda0", "cvar_reinforce"):
        model = models[name]
        model.rollout_buffer = batch_model.rollout_buffer
        durations = []
        for _ in range(args.rounds * 10):
            start = time.perf_counter()
            model.train()
            durations.append(time.perf_counter() - start)
        times[name] = statistics.median(durations)
    for name, duration in times.items():
        print(f"{name:<24} {1000 * duration:17.2f} {times['cvar_reinforce_lambda0'] / duration:8.2f}")


def _acting_steps(policy: Any, obs: th.Tensor) -> tuple[Callable[[], Any], ...]:
    """One acting step on ``obs``: the K actors batched, in a loop; GamidTD3's greedy choice batched, in a loop."""
    actors = range(policy.n_actors)

    def batched_actors() -> Any:
        return policy.actor(obs)  # (1, K, action_dim)

    def looped_actors() -> Any:
        return th.stack([policy.actor.forward_actor(obs, k) for k in actors], dim=1)

    def batched_greedy() -> Any:
        actions = policy.actor(obs)
        return actions[0, ensemble_q_values(policy.critic, obs, actions).min(dim=2).values.argmax(dim=1)]

    def looped_greedy() -> Any:
        actions = [policy.actor.forward_actor(obs, k) for k in actors]
        values = [th.cat(policy.critic(obs, action), dim=1).min(dim=1).values for action in actions]
        return actions[int(th.stack(values).argmax())]

    return batched_actors, looped_actors, batched_greedy, looped_greedy


def acting_times(models: dict[str, BaseAlgorithm], repeats: int) -> None:
    """Print the time of one acting step (one observation) with the actors batched and in a Python loop."""
    print(f"{'acting, 1 obs':<16} {'actors batched':>15} {'actors loop':>12} {'greedy batched':>15} {'greedy loop':>12}  (µs)")
    for name, model in models.items():
        policy = model.policy
        if getattr(policy, "n_actors", 1) == 1:
            continue
        obs, _ = policy.obs_to_tensor(model.observation_space.sample())
        times = []
        for step in _acting_steps(policy, obs):
            with th.no_grad():
                step()
                start = time.perf_counter()
                for _ in range(repeats):
                    step()
            times.append((time.perf_counter() - start) / repeats * 1e6)
        print(f"{name:<16} {times[0]:>15.0f} {times[1]:>12.0f} {times[2]:>15.0f} {times[3]:>12.0f}")


def contenders(algo: str, env_id: str, net_arch: list[int], batch_size: int, device: str) -> dict[str, BaseAlgorithm]:
    kwargs: dict[str, Any] = dict(
        learning_starts=batch_size,
        batch_size=batch_size,
        policy_kwargs=dict(net_arch=net_arch),
        seed=0,
        device=device,
    )
    models = CONTENDERS[algo](env_id, kwargs)
    for model in models.values():
        if not isinstance(model.action_space, spaces.Box):  # DQN and RobustDQN: Discrete actions, no noise
            continue
        n_actions = model.action_space.shape[0]
        model.action_noise = NormalActionNoise(np.zeros(n_actions), 0.1 * np.ones(n_actions))
    return models


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="ar_ddpg", choices=sorted([*CONTENDERS, "cvar_reinforce"]))
    parser.add_argument("--env", default=None, help=f"default: {BARRIER_ENV_ID} (cvar_reinforce), Pendulum-v1 (others)")
    parser.add_argument("--net-arch", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=1000, help="env steps (and gradient steps) per round")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--acting", action="store_true", help="also time one acting step, batched vs a loop")
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    if args.algo == "cvar_reinforce":
        args.env = args.env or BARRIER_ENV_ID
        cvar_reinforce_throughput(args)
        return
    args.env = args.env or "Pendulum-v1"

    models = contenders(args.algo, args.env, args.net_arch, args.batch_size, args.device)
    base = next(iter(models))
    learn_rates: dict[str, list[float]] = {name: [] for name in models}
    train_rates: dict[str, list[float]] = {name: [] for name in models}
    for model in models.values():  # warm-up: fill past learning_starts, first updates
        model.learn(args.batch_size + 200)
        model.set_logger(configure(None, [""]))
    for _ in range(args.rounds):
        for name, model in models.items():
            start = time.perf_counter()
            model.learn(args.steps, reset_num_timesteps=False)
            learn_rates[name].append(args.steps / (time.perf_counter() - start))
        for name, model in models.items():
            start = time.perf_counter()
            model.train(gradient_steps=args.steps, batch_size=args.batch_size)
            train_rates[name].append(args.steps / (time.perf_counter() - start))

    print(
        f"algo={args.algo} env={args.env} net_arch={args.net_arch} batch={args.batch_size} rounds={args.rounds} "
        f"steps/round={args.steps} threads={args.threads} device={args.device} torch={th.__version__}"
    )
    base_learn = statistics.median(learn_rates[base])
    base_train = statistics.median(train_rates[base])
    print(f"{'contender':<16} {'learn steps/s':>14} {'ratio':>6} {'train grad steps/s':>19} {'ratio':>6}")
    for name in models:
        learn, train = statistics.median(learn_rates[name]), statistics.median(train_rates[name])
        print(f"{name:<16} {learn:>14.0f} {learn / base_learn:>6.2f} {train:>19.0f} {train / base_train:>6.2f}")
    if args.acting:
        acting_times(models, repeats=2000)


if __name__ == "__main__":
    main()
