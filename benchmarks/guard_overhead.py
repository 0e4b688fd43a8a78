"""
Overhead of :class:`sb3_robust.common.callbacks.DivergenceGuard` (default settings: env inputs every step, the
``train/`` values after every ``train()``, the parameters every 1000 steps) on training throughput:
``model.learn(N)`` with and without the guard, for SB3's TD3 and ActionRobustDDPG on Pendulum-v1 (net_arch [64, 64],
batch 64, one gradient step per env step, Gaussian action noise 0.1), RobustDQN on CartPole-v1 (the same settings,
no noise) and SB3's PPO on CartPole-v1 (net_arch [64, 64], n_steps 256, batch 64, 10 epochs). sb3_robust's
algorithms run the guard by default: "with" is that default, "without" is ``model.divergence_guard = False``; SB3's
get a ``DivergenceGuard()`` callback.

The two models of an algorithm are built with the same seed, so they do the same work (the guard changes nothing);
they are interleaved in one process, round by round (A, B, then B, A in the next round, so that a drift of the
machine's speed or an order effect hits both alike), each round continuing the same models
(``reset_num_timesteps=False``). Steps/s are the env steps ``learn`` advanced (PPO finishes its rollout) over its wall
time; the ratio is with guard / without, per round, and every figure is the median over rounds.

The guard's own costs are also timed directly, on the same model and a real step's locals: its per-step input check,
its after-``train()`` check of the logged values (once per rollout: every step for TD3, every 256 steps for PPO) and
one scan of the policy's parameters (every 1000 steps by default); their sum per env step, times the steps/s without
the guard, is the estimated overhead: a figure that holds on a busy machine, where the learn() ratio's noise (a few
percent per round) is larger than the guard's cost.

Usage::

    python benchmarks/guard_overhead.py --rounds 5 --steps 2000
    python benchmarks/guard_overhead.py --rounds 3 --steps 1000 --algos td3 ppo --out guard_overhead.json
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3 import PPO, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise

from sb3_robust import ActionRobustDDPG, DivergenceGuard, RobustDQN
from sb3_robust.common.callbacks import DivergenceGuardMixin
from sb3_robust.common.files import atomic_path


def _off_policy(cls: type[BaseAlgorithm]) -> Callable[[str, int, list[int], str], BaseAlgorithm]:
    def build(env_id: str, batch_size: int, net_arch: list[int], device: str) -> BaseAlgorithm:
        model = cls(
            "MlpPolicy",
            env_id,
            learning_starts=batch_size,
            batch_size=batch_size,
            train_freq=1,
            gradient_steps=1,
            policy_kwargs=dict(net_arch=net_arch),
            seed=0,
            device=device,
        )
        if model.action_space.shape:  # Box actions: Gaussian exploration noise
            n_actions = model.action_space.shape[0]
            model.action_noise = NormalActionNoise(np.zeros(n_actions), 0.1 * np.ones(n_actions))
        return model

    return build


def _ppo(env_id: str, batch_size: int, net_arch: list[int], device: str) -> BaseAlgorithm:
    return PPO(
        "MlpPolicy", env_id, n_steps=256, batch_size=batch_size, policy_kwargs=dict(net_arch=net_arch), seed=0, device=device
    )


#: name → (env id, builder(env_id, batch_size, net_arch, device))
ALGOS: dict[str, tuple[str, Callable[[str, int, list[int], str], BaseAlgorithm]]] = {
    "td3": ("Pendulum-v1", _off_policy(TD3)),
    "ar_ddpg": ("Pendulum-v1", _off_policy(ActionRobustDDPG)),
    "robust_dqn": ("CartPole-v1", _off_policy(RobustDQN)),
    "ppo": ("CartPole-v1", _ppo),
}


def _learn_rate(model: BaseAlgorithm, steps: int, guard: bool) -> float:
    """Env steps per second of one ``learn(steps)``, continuing the model: sb3_robust's algorithms with their
    default guard on or off (``model.divergence_guard``), SB3's with a ``DivergenceGuard()`` callback or none."""
    callback = None
    if isinstance(model, DivergenceGuardMixin):
        model.divergence_guard = guard
    elif guard:
        callback = DivergenceGuard()
    start_steps, start = model.num_timesteps, time.perf_counter()
    model.learn(steps, callback=callback, reset_num_timesteps=False)
    return (model.num_timesteps - start_steps) / (time.perf_counter() - start)


def _per_call_us(function: Callable[[], Any], repeats: int) -> float:
    function()
    start = time.perf_counter()
    for _ in range(repeats):
        function()
    return (time.perf_counter() - start) / repeats * 1e6


def guard_costs(model: BaseAlgorithm, repeats: int = 20_000) -> dict[str, float]:
    """The guard's own costs in µs, on the model (trained: its logger holds a train()'s values) and one real step
    (which breaks the model's episode: call it after the model's last ``learn``)."""
    guard = DivergenceGuard()
    guard.init_callback(model)
    guard.on_training_start({}, {})
    env = model.get_env()
    obs = env.reset()
    actions = np.stack([model.action_space.sample() for _ in range(env.num_envs)])
    new_obs, rewards, dones, infos = env.step(actions)
    # the names SB3's collect_rollouts gives its callbacks
    guard.update_locals(dict(new_obs=new_obs, rewards=rewards, dones=dones, infos=infos, actions=actions, obs=obs))
    return {
        "input_check_us": _per_call_us(guard.on_step, repeats),
        "logged_values_check_us": _per_call_us(guard.on_rollout_start, repeats),
        "n_logged_values": len(model.logger.name_to_value),
        "parameter_scan_us": _per_call_us(guard._check_parameters, max(1, repeats // 100)),
        "n_parameter_tensors": sum(1 for _ in model.policy.parameters()),
    }


def run(algo: str, rounds: int, steps: int, batch_size: int, net_arch: list[int], device: str) -> dict[str, Any]:
    env_id, build = ALGOS[algo]
    models = {"without": build(env_id, batch_size, net_arch, device), "with": build(env_id, batch_size, net_arch, device)}
    for name, model in models.items():
        model.set_logger(configure(None, [""]))  # no output: the loggers' printing is not what is measured
        _learn_rate(model, batch_size + 200, guard=name == "with")  # warm-up: past learning_starts, first updates
    rates: dict[str, list[float]] = {"without": [], "with": []}
    for index in range(rounds):
        order = ("without", "with") if index % 2 == 0 else ("with", "without")
        for name in order:
            rates[name].append(_learn_rate(models[name], steps, guard=name == "with"))
    ratios = [with_ / without for with_, without in zip(rates["with"], rates["without"], strict=True)]
    costs = guard_costs(models["with"])
    # the guard's cost per env step from its timed parts: the input check every step, the logged values once per
    # rollout (train_freq steps off-policy, n_steps on-policy), a parameter scan every 1000 steps
    model = models["with"]
    rollout = getattr(model, "n_steps", None) or model.train_freq.frequency
    per_step_us = costs["input_check_us"] + costs["logged_values_check_us"] / rollout + costs["parameter_scan_us"] / 1000
    return {
        "algo": algo,
        "env": env_id,
        "steps_per_s_without": rates["without"],
        "steps_per_s_with": rates["with"],
        "ratios": ratios,
        "median_steps_per_s_without": statistics.median(rates["without"]),
        "median_steps_per_s_with": statistics.median(rates["with"]),
        "median_ratio": statistics.median(ratios),
        **costs,
        "steps_per_rollout": rollout,
        "guard_us_per_step": per_step_us,
        "estimated_overhead": per_step_us * 1e-6 * statistics.median(rates["without"]),
    }


def markdown_table(results: list[dict[str, Any]]) -> str:
    lines = [
        "| algo | env | steps/s without | steps/s with guard | ratio (median) | ratio min–max | input check µs/step "
        "| logged-values check µs | parameter scan µs | guard µs/step | estimated overhead |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(
            f"| {r['algo']} | {r['env']} | {r['median_steps_per_s_without']:.0f} | {r['median_steps_per_s_with']:.0f} "
            f"| {r['median_ratio']:.3f} | {min(r['ratios']):.3f}–{max(r['ratios']):.3f} | {r['input_check_us']:.1f} "
            f"| {r['logged_values_check_us']:.1f} ({r['n_logged_values']} values) "
            f"| {r['parameter_scan_us']:.0f} ({r['n_parameter_tensors']} tensors) | {r['guard_us_per_step']:.1f} "
            f"| {100 * r['estimated_overhead']:.2f}% |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS))
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=2000, help="env steps per learn() call (one call per model per round)")
    parser.add_argument("--net-arch", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", default=None, help="write the results as JSON to this file")
    args = parser.parse_args()
    th.set_num_threads(args.threads)

    settings = {
        "rounds": args.rounds,
        "steps": args.steps,
        "net_arch": args.net_arch,
        "batch_size": args.batch_size,
        "threads": args.threads,
        "device": args.device,
        "torch": th.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "python": platform.python_version(),
        "machine": platform.processor() or platform.machine(),
    }
    print(" ".join(f"{key}={value}" for key, value in settings.items()))
    results = [run(algo, args.rounds, args.steps, args.batch_size, args.net_arch, args.device) for algo in args.algos]
    print(markdown_table(results))
    if args.out:
        with atomic_path(args.out) as tmp:
            tmp.write_text(json.dumps({"settings": settings, "results": results}, indent=2) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
