"""
Evaluation throughput and the cost of the worst-case search (sb3_robust.evaluation).

Usage::

    python benchmarks/evaluation.py throughput --rounds 3       # episodes per second, 1 and 2 worker processes
    python benchmarks/evaluation.py search                      # episodes a grid and a search need for one answer

``throughput``: a TD3 policy ([64, 64], untrained: episode lengths do not depend on it, Pendulum-v1 episodes are
always 200 steps) evaluated over a 3 x 3 grid of pendulum masses and lengths, 10 episodes per cell (90 episodes), with
``n_jobs=1`` and ``n_jobs=2`` interleaved over ``--rounds`` rounds; also with a PGD attack (10 gradient steps per
step). The 2-worker time includes starting the workers (spawned processes that import torch and load the model).

``search``: an env whose return is a known function of two physical attributes with a narrow dip off every regular
grid (the worst case); the gap between the true worst return and what a k x k grid finds, against the gap the search
finds after n trials (one episode each), for the same seeds of the search.
"""

import argparse
import time

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import TD3

from sb3_robust.evaluation import evaluate_robustness, member_summary

#: The dip of the search benchmark: its centre and width (factors), and the return far from it.
DIP_CENTRE = (1.237, 0.681)
DIP_WIDTH = 0.08
FAR = 100.0


class DipEnv(gym.Env):
    """One-step env: return ``FAR * (1 - exp(-r² / (2 w²)))`` with r the distance of (mass, drag) to the dip's centre."""

    observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self) -> None:
        self.mass = 1.0
        self.drag = 1.0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        r2 = (self.mass - DIP_CENTRE[0]) ** 2 + (self.drag - DIP_CENTRE[1]) ** 2
        return np.zeros(1, np.float32), FAR * (1.0 - np.exp(-r2 / (2 * DIP_WIDTH**2))), True, False, {}


class Zero:
    """A constant policy (the env ignores the action)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        return np.zeros(1, np.float32), None


def throughput(args: argparse.Namespace) -> None:
    model = TD3("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[64, 64]), seed=0, device="cpu")
    grid = dict(params={"m": [0.5, 1.0, 2.0], "l": [0.5, 1.0, 2.0]}, n_episodes=10)
    attack = dict(obs_attacks=["pgd"], eps=[0.05], attack_n_episodes=10, n_episodes=1)
    times: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        for label, kwargs in (("grid", grid), ("pgd", attack)):
            for n_jobs in (1, 2):
                start = time.perf_counter()
                df = evaluate_robustness({"td3": model}, "Pendulum-v1", n_jobs=n_jobs, **kwargs)
                elapsed = time.perf_counter() - start
                n = len(df) if label == "grid" else int((df["source"] == "attack").sum())
                times.setdefault(f"{label}, n_jobs={n_jobs}", []).append(n / elapsed)
    print(f"Pendulum-v1, TD3 [64, 64], 200 steps per episode, {args.rounds} rounds (episodes per second):")
    for label, rates in times.items():
        print(f"  {label:<16} {np.median(rates):6.2f}  (rounds: {', '.join(f'{r:.2f}' for r in rates)})")


def search(args: argparse.Namespace) -> None:
    gym.register("sb3_robust_bench/Dip-v0", entry_point=DipEnv)
    box = {"mass": (0.5, 2.0), "drag": (0.5, 1.5)}
    print(f"true worst return 0.0 at {DIP_CENTRE}, dip width {DIP_WIDTH}, box {box}")
    print("grid k x k: episodes, worst return found")
    for k in (3, 5, 9, 17, 33):
        params = {name: np.linspace(low, high, k).tolist() for name, (low, high) in box.items()}
        df = evaluate_robustness(Zero(), "sb3_robust_bench/Dip-v0", params=params, n_episodes=1)
        print(f"  k = {k:>2}: {k * k:>5} episodes, worst {df['return'].min():7.3f}")
    print("search after a 3 x 3 grid (9 episodes), n trials of one episode: median over seeds [min, max]")
    params = {name: np.linspace(low, high, 3).tolist() for name, (low, high) in box.items()}
    for sampler in ("cmaes", "tpe"):
        for trials in (20, 40, 80):
            found = []
            for seed in range(args.seeds):
                df = evaluate_robustness(
                    Zero(),
                    "sb3_robust_bench/Dip-v0",
                    params=params,
                    n_episodes=1,
                    worst_case_search=True,
                    search_trials=trials,
                    search_episodes=1,
                    search_sampler=sampler,
                    seed=seed,
                )
                found.append(float(member_summary(df)["search_worst_return"].iloc[0]))
            print(
                f"  {sampler:<5} {trials:>3} trials: {9 + trials + 1:>4} episodes, worst {np.median(found):7.3f} "
                f"[{min(found):.3f}, {max(found):.3f}] over {args.seeds} seeds"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["throughput", "search"])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    th.set_num_threads(1)
    throughput(args) if args.command == "throughput" else search(args)


if __name__ == "__main__":
    main()
