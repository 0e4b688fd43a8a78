"""
Same learning: S seeds trained in one :class:`~sb3_robust.MultiSeed` against the same S seeds trained one by one.

DDPG on Pendulum-v1 (networks [64, 64], γ = 0.98, learning rate 1e-3, Gaussian exploration noise σ = 0.1, 1 000
warm-up steps, one gradient step per env step), 15 000 steps per seed, seeds 0-4 in both arms. Every final policy is
played deterministically for 20 episodes on evaluation seeds 10 000-10 019 (none of them a training seed); a run's
score is its mean return. Per arm: the IQM of the run scores with a 95 % percentile-bootstrap interval, and the
wall time. The two arms draw different random numbers (each agent's exploration noise and replay rows come from its
own stream in MultiSeed, from numpy's global stream in SB3), so the same seed does not give the same run: the claim is
that the intervals overlap.

    python benchmarks/multiseed_learning.py            # about 3 minutes on 2 cores; --force reruns a finished study
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.noise import NormalActionNoise

from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation.statistics import bootstrap_ci, iqm
from sb3_robust.multiseed import MultiSeed

ENV_ID = "Pendulum-v1"
RECIPE: dict[str, Any] = dict(
    learning_rate=1e-3,
    gamma=0.98,
    learning_starts=1_000,
    batch_size=128,
    train_freq=1,
    gradient_steps=1,
)
EVAL_SEEDS = range(10_000, 10_020)
FIELDS = ["arm", "seed", "mean_return", "wall_s"]


def recipe() -> dict[str, Any]:
    """The constructor arguments (new objects each time: DDPG writes into its policy_kwargs)."""
    return dict(RECIPE, policy_kwargs=dict(net_arch=[64, 64]), action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)))


def score(model: Any) -> float:
    """The mean return of 20 deterministic episodes on the evaluation seeds."""
    env = gym.make(ENV_ID)
    returns = []
    for seed in EVAL_SEEDS:
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def run(seeds: list[int], steps: int) -> list[dict[str, Any]]:
    """Both arms: one MultiSeed of every seed, then one DDPG per seed."""
    rows = []
    start = time.perf_counter()
    multi = MultiSeed(DDPG, "MlpPolicy", ENV_ID, seeds=seeds, **recipe()).learn(steps)
    wall = time.perf_counter() - start
    for seed, model in zip(seeds, multi.models(), strict=True):
        rows.append(dict(arm="multiseed", seed=seed, mean_return=score(model), wall_s=round(wall, 1)))
        print(rows[-1], flush=True)
    for seed in seeds:
        start = time.perf_counter()
        model = DDPG("MlpPolicy", ENV_ID, seed=seed, **recipe()).learn(steps)
        rows.append(dict(arm="separate", seed=seed, mean_return=score(model), wall_s=round(time.perf_counter() - start, 1)))
        print(rows[-1], flush=True)
    return rows


def summary(rows: list[dict[str, Any]], command: str) -> str:
    """Per arm: IQM [95 % CI] of the run scores, the wall time, and whether the intervals overlap."""
    lines = [f"command: {command}", f"torch {th.__version__}, 1 torch thread", ""]
    intervals = {}
    for arm in ("multiseed", "separate"):
        scores = np.array([float(row["mean_return"]) for row in rows if row["arm"] == arm])
        walls = [float(row["wall_s"]) for row in rows if row["arm"] == arm]
        wall = walls[0] if arm == "multiseed" else sum(walls)
        low, high = bootstrap_ci(scores, "iqm", seed=0)
        intervals[arm] = (low, high)
        lines.append(
            f"{arm:9s}: IQM {iqm(scores):8.1f} [{low:8.1f}, {high:8.1f}] over {len(scores)} seeds; "
            f"runs {', '.join(f'{s:.1f}' for s in scores)}; wall {wall:.0f} s"
        )
    (a_low, a_high), (b_low, b_high) = intervals["multiseed"], intervals["separate"]
    lines.append(f"intervals overlap: {max(a_low, b_low) <= min(a_high, b_high)}")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--steps", type=int, default=15_000)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/multiseed"))
    parser.add_argument("--force", action="store_true", help="rerun a finished study")
    args = parser.parse_args()
    th.set_num_threads(1)
    table = args.out / "learning.csv"
    command = f"python benchmarks/multiseed_learning.py --seeds {' '.join(map(str, args.seeds))} --steps {args.steps}"
    if table.is_file() and not args.force:
        with open(table) as file:
            rows = list(csv.DictReader(file))
        print(f"{table} exists (--force reruns it)")
    else:
        rows = run(args.seeds, args.steps)
        args.out.mkdir(parents=True, exist_ok=True)
        with atomic_path(table) as temporary, open(temporary, "w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=FIELDS)
            writer.writeheader()
            writer.writerows(rows)
    text = summary(rows, command)
    with atomic_path(args.out / "learning.txt") as temporary:
        Path(temporary).write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
