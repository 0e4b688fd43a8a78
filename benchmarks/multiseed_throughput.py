"""
Training throughput and memory of :class:`sb3_robust.multiseed.MultiSeed` (S agents on stacked networks in one
process) against SB3's own algorithm (one model, the same arguments): DDPG and TD3 on InvertedDoublePendulum-v5, DQN
on CartPole-v1; net_arch [64, 64] and [256, 256]; batch 128, train_freq 1, one gradient step per env step, buffer
100 000 transitions per agent, Gaussian action noise 0.1 (DDPG, TD3); one torch thread.

Every model first learns a warm-up (``learning_starts`` + 100 steps, so the first updates are done too), then each
round times ``learn(steps, reset_num_timesteps=False)`` of SB3's model and of MultiSeed with S = 1, 2, 4, 8, 16 seeds,
in that order, so that a drift of the machine's speed hits all of them alike. Measures:

- agent-steps/s: S × steps / seconds (SB3: steps / seconds), each agent doing one env step and one gradient step;
- ratio: agent-steps/s over SB3's steps/s of the same round (above 1: more agent-steps per second than one SB3 run);
- params+optim/agent: bytes of the stacked parameters and buffers (online and target networks) and of the optimizer
  states, over S (SB3: the policy's and its optimizers'); replay/agent: the replay buffer's arrays over S. The S
  single-agent models MultiSeed keeps for ``models()``/``save()`` are not counted.

Figures are the median over rounds, with [min, max]. Writes ``throughput.csv`` (one row per algo, net, contender,
round) and ``table.txt`` (the medians, the command line and the versions) in ``--out``.

Usage::

    python benchmarks/multiseed_throughput.py
    python benchmarks/multiseed_throughput.py --algos td3 --nets 256,256 --seeds-list 1 4 16 --steps 2000 --rounds 5
"""

from __future__ import annotations

import argparse
import csv
import platform
import shlex
import statistics
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3 import DDPG, DQN, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise

import sb3_robust
from sb3_robust import ActionRobustDDPG, RobustDQN
from sb3_robust.common.files import atomic_path
from sb3_robust.multiseed import MultiSeed

#: name → (algorithm, env id)
ALGOS: dict[str, tuple[type[BaseAlgorithm], str]] = {
    "ddpg": (DDPG, "InvertedDoublePendulum-v5"),
    "td3": (TD3, "InvertedDoublePendulum-v5"),
    "ar_ddpg": (ActionRobustDDPG, "InvertedDoublePendulum-v5"),
    "dqn": (DQN, "CartPole-v1"),
    "robust_dqn": (RobustDQN, "CartPole-v1"),
}
FIELDS = ["algo", "env", "net_arch", "contender", "seeds", "round", "steps", "seconds", "agent_steps_per_s"]
FIELDS += ["ratio_to_sb3", "params_optim_bytes_per_agent", "replay_bytes_per_agent"]


def tensor_bytes(values: Any) -> int:
    """The bytes of every tensor among ``values`` (optimizer states: dicts of tensors)."""
    total = 0
    for value in values:
        if isinstance(value, dict):
            total += tensor_bytes(value.values())
        elif isinstance(value, th.Tensor):
            total += value.nbytes
    return total


def array_bytes(buffer: Any) -> int:
    """The bytes of a replay buffer's numpy arrays."""
    return sum(value.nbytes for value in vars(buffer).values() if isinstance(value, np.ndarray))


def memory(model: BaseAlgorithm | MultiSeed) -> tuple[float, float]:
    """(parameters + buffers + optimizer states, replay buffer) bytes per agent."""
    if isinstance(model, MultiSeed):
        modules = model.update.modules.values()
        tensors = [tensor for module in modules for tensor in (*module.params.values(), *module.buffers.values())]
        optimizers = list(model.update.optimizers.values())
    else:  # SB3: every network of the policy, and each optimizer of the policy or of one of its networks
        policy: Any = model.policy
        tensors = [*policy.parameters(), *policy.buffers()]
        found = [getattr(module, "optimizer", None) for module in policy.modules()]
        optimizers = list({id(opt): opt for opt in found if isinstance(opt, th.optim.Optimizer)}.values())
    states = [state for optimizer in optimizers for state in optimizer.state.values()]
    n_agents = getattr(model, "n_agents", 1)
    return (tensor_bytes(tensors) + tensor_bytes(states)) / n_agents, array_bytes(model.replay_buffer) / n_agents


def contenders(algo: str, net_arch: list[int], args: argparse.Namespace) -> list[tuple[str, int, Any]]:
    """(name, S, model): SB3's model first (the denominator of the ratios), then MultiSeed per S, same arguments."""
    algorithm, env_id = ALGOS[algo]
    kwargs: dict[str, Any] = dict(
        learning_starts=args.learning_starts,
        batch_size=args.batch_size,
        buffer_size=args.buffer_size,
        train_freq=1,
        gradient_steps=1,
        policy_kwargs=dict(net_arch=net_arch),
        device="cpu",
    )
    if algorithm not in (DQN, RobustDQN):
        kwargs["action_noise"] = NormalActionNoise(np.zeros(1), 0.1 * np.ones(1))  # the env's one action
    models = [("sb3", 1, algorithm("MlpPolicy", env_id, seed=0, **kwargs))]
    for n in args.seeds_list:
        models.append(("multiseed", n, MultiSeed(algorithm, "MlpPolicy", env_id, seeds=list(range(n)), **kwargs)))
    return models


def measure(algo: str, net_arch: list[int], args: argparse.Namespace) -> list[dict[str, Any]]:
    """The interleaved rounds of one algorithm and net: one CSV row per contender and round."""
    models = contenders(algo, net_arch, args)
    for _, _, model in models:  # warm-up, untimed: past learning_starts and the first updates
        model.learn(args.learning_starts + 100)
        if isinstance(model, BaseAlgorithm):
            model.set_logger(configure(None, [""]))
    sizes = [memory(model) for _, _, model in models]
    rows: list[dict[str, Any]] = []
    net = ",".join(map(str, net_arch))
    for round_index in range(args.rounds):
        base_rate = 1.0
        for (name, seeds, model), (params, replay) in zip(models, sizes, strict=True):
            start = time.perf_counter()
            model.learn(args.steps, reset_num_timesteps=False)
            seconds = time.perf_counter() - start
            rate = seeds * args.steps / seconds
            base_rate = rate if name == "sb3" else base_rate
            values = [algo, ALGOS[algo][1], net, name, seeds, round_index, args.steps, round(seconds, 4)]
            values += [round(rate, 1), round(rate / base_rate, 4), params, replay]
            rows.append(dict(zip(FIELDS, values, strict=True)))
        print(f"{algo} net {net_arch}: round {round_index + 1}/{args.rounds} done", file=sys.stderr, flush=True)
    return rows


def spread(values: list[float], digits: int) -> str:
    return f"{statistics.median(values):.{digits}f} [{min(values):.{digits}f}, {max(values):.{digits}f}]"


def table(rows: list[dict[str, Any]]) -> str:
    """The medians over rounds, one line per algo, net and contender."""
    lines = [
        "| algo | env | net | contender | S | agent-steps/s median [min, max] | ratio to SB3 median [min, max] "
        "| params+optim KiB/agent | replay MiB/agent |",
        "|---|---|---|---|---:|---:|---:|---:|---:|",
    ]
    groups: dict[tuple[str, str, str, int], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["algo"], row["net_arch"], row["contender"], row["seeds"]), []).append(row)
    for (algo, net, contender, seeds), group in groups.items():
        rates = [row["agent_steps_per_s"] for row in group]
        ratios = [row["ratio_to_sb3"] for row in group]
        params, replay = group[0]["params_optim_bytes_per_agent"] / 2**10, group[0]["replay_bytes_per_agent"] / 2**20
        lines.append(
            f"| {algo} | {group[0]['env']} | [{net}] | {contender} | {seeds} | {spread(rates, 0)} "
            f"| {spread(ratios, 2)} | {params:.1f} | {replay:.2f} |"
        )
    return "\n".join(lines)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS))
    parser.add_argument("--nets", nargs="+", default=["64,64", "256,256"], help='net_arch per net, e.g. "256,256"')
    parser.add_argument("--seeds-list", type=int, nargs="+", default=[1, 2, 4, 8, 16], help="the values of S")
    parser.add_argument("--steps", type=int, default=1000, help="timed env steps per agent per round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--buffer-size", type=int, default=100_000, help="transitions kept per agent")
    parser.add_argument("--learning-starts", type=int, default=200)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/multiseed"))
    args = parser.parse_args()
    th.set_num_threads(1)

    rows: list[dict[str, Any]] = []
    for algo in args.algos:
        for net in args.nets:
            rows += measure(algo, [int(width) for width in net.split(",")], args)
    header = [
        f"# {shlex.join(['python', *sys.argv])}",
        f"# {datetime.now().isoformat(timespec='seconds')}; {cpu_model()}, {th.get_num_threads()} torch thread; "
        f"torch {th.__version__}, stable_baselines3 {stable_baselines3.__version__}, "
        f"sb3_robust {sb3_robust.__version__}, python {platform.python_version()}",
        f"# batch {args.batch_size}, buffer {args.buffer_size} per agent, learning_starts {args.learning_starts}, "
        f"{args.steps} timed steps per agent per round, rounds {args.rounds}; train_freq 1, gradient_steps 1",
    ]
    text = "\n".join([*header, table(rows)]) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out / "throughput.csv") as tmp, tmp.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    with atomic_path(args.out / "table.txt") as tmp:
        tmp.write_text(text)
    print(f"wrote {args.out / 'throughput.csv'} and {args.out / 'table.txt'}")


if __name__ == "__main__":
    main()
