"""
Learning benchmark of the actor ensembles at small budgets: GamidTD3 and AEAP side by side with SB3's TD3.

Tasks (``--task``):

- ``half_cheetah``: HalfCheetah-v5, 30 000 steps, networks [64, 64] (a budget that runs on a laptop CPU, far from
  the paper's 1M steps; HalfCheetah has no early termination, so progress shows early), evaluated every 2 500
  steps on 5 episodes; AEAP with the conservative preset (N = 3, c = 1.0);
- ``fetch_reach``: FetchReach-v4 (sparse reward) with HER (4 future goals) and normalised observations (SB3's
  ``VecNormalize``, as rl-zoo's Fetch configs), 10 000 steps, evaluated every 1 000 steps on 20 episodes (success
  rate); AEAP with the aggressive preset (N = 7, c = 1.5), and with the conservative one (``aeap_conservative``).

Every contender shares the settings of :func:`model_kwargs` (Gaussian exploration noise σ = 0.1, batch 256, a
1 000-step warm-up); GamidTD3 and AEAP add their defaults only (K = 3; pruning every κ = 10 000 steps, ξ = 0.85).
The number of active AEAP actors is recorded at every evaluation.

Usage (each ``run`` call can go to its own core; ``report`` merges what is there)::

    python benchmarks/ensembles.py run --task fetch_reach --seeds 0 1 2
    python benchmarks/ensembles.py run --task half_cheetah --seeds 0 1 2
    python benchmarks/ensembles.py run --task half_cheetah --algos aeap_aggressive --seeds 0 1 2
    python benchmarks/ensembles.py report
"""

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
import torch as th
from stable_baselines3 import TD3, HerReplayBuffer
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import VecNormalize

import sb3_robust  # noqa: F401  (registers the Fetch ids through our entry points)
from sb3_robust import AEAP, GamidTD3
from sb3_robust.common.files import atomic_path

ALGOS = ("td3", "gamid_td3", "aeap", "aeap_conservative", "aeap_aggressive")
TASKS: dict[str, dict[str, Any]] = {
    "half_cheetah": dict(
        env_id="HalfCheetah-v5",
        timesteps=30_000,
        eval_every=2_500,
        eval_episodes=5,
        her=False,
        normalize=False,
        preset="conservative",
    ),
    "fetch_reach": dict(
        env_id="FetchReach-v4",
        timesteps=10_000,
        eval_every=1_000,
        eval_episodes=20,
        her=True,
        normalize=True,
        preset="aggressive",
    ),
}
DEFAULT_OUT = Path(__file__).parent / "results" / "ensembles"


def model_kwargs(task: dict[str, Any], seed: int) -> dict[str, Any]:
    """The settings every contender of a task shares."""
    kwargs: dict[str, Any] = dict(learning_starts=1_000, batch_size=256, policy_kwargs=dict(net_arch=[64, 64]), seed=seed)
    if task["her"]:
        kwargs.update(
            gamma=0.95,
            replay_buffer_class=HerReplayBuffer,
            replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
        )
    return kwargs


def make_model(algo: str, task: dict[str, Any], seed: int) -> BaseAlgorithm:
    """One contender, with Gaussian exploration noise σ = 0.1 (SB3's [-1, 1] action units)."""
    env = make_vec_env(task["env_id"], n_envs=1, seed=seed)
    if task["normalize"]:
        env = VecNormalize(env, norm_obs=True, norm_reward=False, gamma=0.95)
    policy = "MultiInputPolicy" if task["her"] else "MlpPolicy"
    n_actions = int(np.prod(env.action_space.shape))
    kwargs = dict(model_kwargs(task, seed), action_noise=NormalActionNoise(np.zeros(n_actions), 0.1 * np.ones(n_actions)))
    if algo == "td3":
        return TD3(policy, env, **kwargs)
    if algo == "gamid_td3":
        return GamidTD3(policy, env, **kwargs)
    # "aeap": the task's preset; "aeap_conservative", "aeap_aggressive": that one
    preset = task["preset"] if algo == "aeap" else algo.removeprefix("aeap_")
    return AEAP(policy, env, preset=preset, **kwargs)


class LearningCurve(BaseCallback):
    """Evaluate the deterministic policy every ``every`` steps: mean return, success rate, active actors."""

    def __init__(self, env_id: str, every: int, episodes: int, seed: int) -> None:
        super().__init__()
        self.env = gym.make(env_id)
        self.every, self.episodes, self.seed = every, episodes, seed
        self.rows: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            self.rows.append(self.evaluate())
        return True

    def evaluate(self) -> dict[str, Any]:
        returns, successes = [], []
        for episode in range(self.episodes):
            obs, _ = self.env.reset(seed=10_000 * (self.seed + 1) + episode)
            total, done, info = 0.0, False, {}
            normalizer = self.model.get_vec_normalize_env()  # the training statistics (not updated here)
            while not done:
                action, _ = self.model.predict(
                    obs if normalizer is None else normalizer.normalize_obs(obs), deterministic=True
                )
                obs, reward, terminated, truncated, info = self.env.step(action)
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
            successes.append(float(info.get("is_success", np.nan)))
        n_actors = self.model.n_active if isinstance(self.model, AEAP) else getattr(self.model.policy, "n_actors", 1)
        return dict(
            timestep=self.num_timesteps,
            mean_return=float(np.mean(returns)),
            success_rate=float(np.mean(successes)),
            n_actors=n_actors,
        )


def run(args: argparse.Namespace) -> None:
    task = TASKS[args.task]
    out = Path(args.out) / args.task
    out.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        for algo in args.algos:
            csv = out / f"{algo}_seed{seed}.csv"
            if csv.exists():
                continue
            model = make_model(algo, task, seed)
            curve = LearningCurve(task["env_id"], task["eval_every"], task["eval_episodes"], seed)
            start = time.time()
            model.learn(task["timesteps"], callback=curve)
            seconds = time.time() - start
            df = pd.DataFrame(curve.rows).assign(algo=algo, seed=seed, train_seconds=seconds)
            if isinstance(model, AEAP):  # every pruning round: step, active members, who was pruned and why, Q̄
                history = pd.DataFrame(model.pruning_history).assign(algo=algo, seed=seed)
                with atomic_path(out / f"{algo}_seed{seed}_pruning.csv") as tmp:
                    history.to_csv(tmp, index=False)
            # Written last and atomically: a run whose CSV exists is complete (a rerun skips it, a killed one redoes it)
            with atomic_path(csv) as tmp:
                df.to_csv(tmp, index=False)
            last = df.iloc[-1]
            print(
                f"{args.task} {algo} seed {seed}: return {last.mean_return:.1f}, success {last.success_rate:.2f}, "
                f"actors {last.n_actors} ({seconds:.0f} s)",
                flush=True,
            )


def _active_counts(folder: Path, algo: str, seed: int, run: pd.DataFrame) -> tuple[list[int], list[int]]:
    """The number of active actors over training: from the pruning history where the run saved one (exact, at
    each pruning round), else from the evaluations (which run just before a pruning round at the same step)."""
    history = folder / f"{algo}_seed{seed}_pruning.csv"
    if not history.exists():
        return run.timestep.tolist(), run.n_actors.tolist()
    rounds = pd.read_csv(history)
    counts = [len(json.loads(active)) for active in rounds.active]  # the CSV holds each list as "[0, 2]"
    first = int(run.n_actors.iloc[0])
    return [0, *rounds.timestep, int(run.timestep.max())], [first, *counts, counts[-1] if counts else first]


def report(args: argparse.Namespace) -> None:
    import matplotlib.pyplot as plt

    out = Path(args.out)
    lines = []
    for name, task in TASKS.items():
        files = sorted(path for path in (out / name).glob("*_seed*.csv") if not path.stem.endswith("_pruning"))
        if not files:
            continue
        df = pd.concat([pd.read_csv(f) for f in files], ignore_index=True)
        metric = "success_rate" if task["her"] else "mean_return"
        final = df[df.timestep == df.timestep.max()].groupby("algo")[metric].agg(["mean", "std", "min", "max", "count"])
        lines += [f"## {name}: {task['env_id']}, {task['timesteps']} steps, {metric} at the end (over seeds)", ""]
        lines += ["| algo | mean | std | min | max | seeds |", "|---|---|---|---|---|---|"]
        for algo, row in final.iterrows():
            lines.append(
                f"| {algo} | {row['mean']:.3f} | {row['std']:.3f} | {row['min']:.3f} | {row['max']:.3f} | {row['count']:.0f} |"
            )
        if task["her"]:
            reached = df[df.success_rate >= 0.95].groupby(["algo", "seed"]).timestep.min().groupby("algo")
            lines += ["", "First evaluation with success rate ≥ 0.95 (steps), per seed:", ""]
            for algo, steps in reached:
                lines.append(f"- {algo}: {', '.join(f'seed {s}: {int(t)}' for (_, s), t in steps.items())}")
        seconds = df.groupby("algo").train_seconds.mean()
        lines += ["", "Training wall time per run (s): " + ", ".join(f"{a} {s:.0f}" for a, s in seconds.items()), ""]
        figure, (curves, actors) = plt.subplots(1, 2, figsize=(11, 4))
        for algo, group in df.groupby("algo"):
            stats = group.groupby("timestep")[metric].agg(["mean", "std"]).fillna(0.0)
            curves.plot(stats.index, stats["mean"], label=algo)
            curves.fill_between(stats.index, stats["mean"] - stats["std"], stats["mean"] + stats["std"], alpha=0.2)
            if algo.startswith("aeap"):
                for seed, run in group.groupby("seed"):
                    steps, counts = _active_counts(out / name, algo, seed, run)
                    actors.step(steps, counts, where="post", label=f"{algo} seed {seed}")
        curves.set(xlabel="env steps", ylabel=metric, title=f"{task['env_id']} (mean ± std over seeds)")
        curves.legend()
        actors.set(xlabel="env steps", ylabel="active actors", title="AEAP: active actors")
        actors.legend()
        figure.tight_layout()
        figure.savefig(out / f"{name}.png", dpi=100)
        plt.close(figure)
    text = "\n".join(lines)
    (out / "table.md").write_text(text + "\n")
    print(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run_parser = sub.add_parser("run")
    run_parser.add_argument("--task", choices=sorted(TASKS), required=True)
    run_parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS[:3]))
    run_parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    run_parser.add_argument("--out", default=str(DEFAULT_OUT))
    report_parser = sub.add_parser("report")
    report_parser.add_argument("--out", default=str(DEFAULT_OUT))
    args = parser.parse_args()
    th.set_num_threads(1)
    run(args) if args.command == "run" else report(args)


if __name__ == "__main__":
    main()
