"""
Training throughput of each sb3_robust algorithm relative to its SB3 base (``--algo``, a zoo key):
``ar_ddpg`` — ActionRobustDDPG (PR, N=10; NR, N=1) against SB3's DDPG.

Same env, networks, batch size and one gradient step per env step; the contenders are interleaved round by round
in one process (so drifts of the machine's speed hit all of them alike), and each figure is the median over rounds.
Two measures:

- ``learn``: env steps per second of ``model.learn()`` (acting + one gradient step per env step);
- ``train``: gradient steps per second of ``model.train()`` alone, on a filled buffer (the update's own cost).

Usage::

    python benchmarks/throughput.py --algo ar_ddpg --env Pendulum-v1 --rounds 5 --steps 1000
"""

import argparse
import statistics
import time
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise

from sb3_robust import ActionRobustDDPG


def ar_ddpg_contenders(env_id: str, kwargs: dict[str, Any]) -> dict[str, BaseAlgorithm]:
    """SB3's DDPG (the base, first) and ActionRobustDDPG's two mixtures with their default schedules."""
    return {
        "ddpg": DDPG("MlpPolicy", env_id, **kwargs),
        "ar_ddpg_pr_n10": ActionRobustDDPG("MlpPolicy", env_id, mixture="probabilistic", n_actor_steps=10, **kwargs),
        "ar_ddpg_nr_n1": ActionRobustDDPG("MlpPolicy", env_id, mixture="noisy", n_actor_steps=1, **kwargs),
    }


#: zoo key → builder of {name: model}, the SB3 base first (its rate is the denominator of every ratio)
CONTENDERS = {"ar_ddpg": ar_ddpg_contenders}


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
        n_actions = model.action_space.shape[0]
        model.action_noise = NormalActionNoise(np.zeros(n_actions), 0.1 * np.ones(n_actions))
    return models


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="ar_ddpg", choices=sorted(CONTENDERS))
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--net-arch", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=1000, help="env steps (and gradient steps) per round")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    th.set_num_threads(args.threads)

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


if __name__ == "__main__":
    main()
