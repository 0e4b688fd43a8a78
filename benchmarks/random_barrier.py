"""
Risk-constrained against risk-neutral policy gradient on the Random Barrier world: the shape of Table 1 of the
report behind it (risk-sensitive mean 79.98 / std 1.00 against risk-neutral 131.15 / 59.55), and the throughput of
CVaRReinforce against its own λ ≡ 0 run and SB3's A2C.

Methods (``--methods``), every one with the settings of the ``sb3_robust/RandomBarrier-v0`` block of
``zoo_configs/cvar_reinforce.yml`` (N = 100 episodes per update, γ = 1, rewards scaled by 0.01, θ's step 3e-3
decaying after κ = 50 updates, the leave-one-out baseline, an entropy bonus of 0.01), changing only the constraint:

- ``reinforce``: ``constraint=None`` (risk-neutral REINFORCE);
- ``cvar``: CVaR_0.95 of the cost (the negated return) at most −300;
- ``var``: the chance constraint P(return < 300) <= 1 % (``constraint="var"``, α = 0.99, β = −300), with λ's
  step size 30 (λ moves by a probability per update: with the config's 0.1 it would need thousands of updates to
  outweigh the return).

Tasks (``--task``): ``world``, the Random Barrier world itself (200 000 steps), and ``route_choice``, the world
reduced to its route decision (:class:`RouteChoiceEnv`, one step per episode: the straight route's returns 470, or
-65 with probability 0.03, against the detour's 415; 30 000 steps), which separates what the constraint prefers
from how hard the detour is to find by exploring the world.

Each trained policy is run on 10 000 episodes (``--eval-episodes``) twice, sampling its actions as it was trained
and greedily (``deterministic=True``): mean, std and crash rate of the return; ``report`` adds the histogram of the
sampled policies' returns.

Usage (each ``run`` call can go to its own core; ``report`` merges what is there)::

    python benchmarks/random_barrier.py run --methods reinforce cvar --seeds 0 1 2
    python benchmarks/random_barrier.py run --methods var --seeds 0 1 2
    python benchmarks/random_barrier.py report
    python benchmarks/random_barrier.py run --task route_choice --seeds 0 1 2
    python benchmarks/random_barrier.py report --task route_choice
    python benchmarks/random_barrier.py throughput --rounds 5 --steps 5000
"""

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch as th
import yaml
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

import sb3_robust  # noqa: F401  (registers the Random Barrier ids)
from sb3_robust import CVaRActorCritic, CVaRReinforce
from sb3_robust.common.files import atomic_path
from sb3_robust.envs.route_choice import RouteChoiceEnv
from sb3_robust.zoo import config_path

ENV_ID = "sb3_robust/RandomBarrier-v0"
#: task → (env factory, training steps)
TASKS: dict[str, tuple[Any, int]] = {
    "world": (ENV_ID, 200_000),
    "route_choice": (RouteChoiceEnv, 30_000),
}
METHODS: dict[str, dict[str, Any]] = {
    "reinforce": dict(constraint=None),
    "cvar": dict(constraint="cvar", confidence=0.95, threshold=-300.0),
    # λ's step is a probability's: a larger step size than the CVaR's
    "var": dict(constraint="var", confidence=0.99, threshold=-300.0, lagrange_lr=30.0),
}
DEFAULT_OUT = Path(__file__).parent / "results" / "random_barrier"
#: the keys of the config block that are the constraint (each method sets its own)
CONSTRAINT_KEYS = ("constraint", "confidence", "threshold", "lagrange_lr")


def config_block() -> dict[str, Any]:
    """The zoo config's Random Barrier block, as constructor arguments (n_timesteps and policy removed)."""
    with open(config_path("cvar_reinforce")) as file:
        block = dict(yaml.safe_load(file)[ENV_ID])
    for key in ("n_timesteps", "policy", *CONSTRAINT_KEYS):
        block.pop(key, None)
    return block


def make_model(method: str, seed: int, task: str = "world") -> CVaRReinforce:
    """A method's model with the config's settings."""
    env = make_vec_env(TASKS[task][0], n_envs=1, seed=seed)
    return CVaRReinforce("MlpPolicy", env, seed=seed, **{**config_block(), **METHODS[method]})


def evaluate(
    model: CVaRReinforce, episodes: int, seed: int, deterministic: bool, task: str = "world", n_envs: int = 50
) -> tuple[np.ndarray, np.ndarray]:
    """Returns and crash flags of ``episodes`` episodes of the policy (sampled or greedy), ``n_envs`` at a time."""
    env = make_vec_env(TASKS[task][0], n_envs=n_envs, seed=10_000 + seed)
    obs = env.reset()
    returns, crashes, running = [], [], np.zeros(n_envs)
    while len(returns) < episodes:
        actions, _ = model.predict(obs, deterministic=deterministic)
        obs, rewards, dones, infos = env.step(actions)
        running += rewards
        for i in np.flatnonzero(dones):
            returns.append(running[i])
            crashes.append(bool(infos[i].get("crash")))
            running[i] = 0.0
    env.close()
    return np.array(returns[:episodes]), np.array(crashes[:episodes])


def run(args: argparse.Namespace) -> None:
    th.set_num_threads(1)
    out = Path(args.out) / args.task
    out.mkdir(parents=True, exist_ok=True)
    timesteps = args.timesteps or TASKS[args.task][1]
    for method in args.methods:
        for seed in args.seeds:
            name = f"{method}_seed{seed}"
            if (out / f"{name}.json").is_file():
                print(f"{name}: done already")
                continue
            start = time.time()
            model = make_model(method, seed, args.task)
            model.learn(timesteps)
            train_time = time.time() - start
            returns, crashes = evaluate(model, args.eval_episodes, seed, deterministic=False, task=args.task)
            greedy_returns, greedy_crashes = evaluate(model, args.eval_episodes, seed, deterministic=True, task=args.task)
            summary = dict(
                task=args.task,
                method=method,
                seed=seed,
                timesteps=model.num_timesteps,
                updates=model._n_updates,
                train_seconds=round(train_time, 1),
                mean=float(returns.mean()),
                std=float(returns.std()),
                crash_rate=float(crashes.mean()),
                greedy_mean=float(greedy_returns.mean()),
                greedy_std=float(greedy_returns.std()),
                greedy_crash_rate=float(greedy_crashes.mean()),
                lagrange_multiplier=float(model.lagrange_multiplier),
                nu=float(model.nu),
            )
            model.save(out / f"{name}.zip")
            with atomic_path(out / f"{name}.npz") as path:
                np.savez_compressed(
                    path, returns=returns, crashes=crashes, greedy_returns=greedy_returns, greedy_crashes=greedy_crashes
                )
            # the summary last: a run without it is redone
            with atomic_path(out / f"{name}.json") as path:
                path.write_text(json.dumps(summary, indent=1))
            print(json.dumps(summary))


def report(args: argparse.Namespace) -> None:
    import matplotlib.pyplot as plt

    out = Path(args.out) / args.task
    runs = pd.DataFrame([json.loads(path.read_text()) for path in sorted(out.glob("*_seed*.json"))])
    if runs.empty:
        raise SystemExit(f"no runs in {out}")
    # the methods in METHODS' order: the risk-neutral baseline first
    runs["method"] = pd.Categorical(runs["method"], categories=list(METHODS), ordered=True)
    runs = runs.sort_values(["method", "seed"])
    table = runs.groupby("method", observed=True).agg(
        seeds=("seed", "count"),
        mean=("mean", "mean"),
        mean_sd=("mean", "std"),
        std=("std", "mean"),
        std_sd=("std", "std"),
        crash_rate=("crash_rate", "mean"),
        crash_rate_sd=("crash_rate", "std"),
        greedy_mean=("greedy_mean", "mean"),
        greedy_std=("greedy_std", "mean"),
        greedy_crash_rate=("greedy_crash_rate", "mean"),
    )
    with atomic_path(out / "runs.csv") as path:
        runs.to_csv(path, index=False)
    with atomic_path(out / "summary.csv") as path:
        table.to_csv(path)
    print(runs.to_string(index=False))
    print()
    print(table.to_string(float_format=lambda value: f"{value:.3f}"))

    figure, axes = plt.subplots(1, len(table), figsize=(4 * len(table), 3), sharey=True, squeeze=False)
    for axis, method in zip(axes[0], table.index, strict=True):
        returns = np.concatenate([np.load(path)["returns"] for path in sorted(out.glob(f"{method}_seed*.npz"))])
        axis.hist(returns, bins=np.arange(-120, 521, 10), color="tab:blue")
        axis.set_yscale("log")
        axis.set_title(f"{method}: mean {returns.mean():.1f}, std {returns.std():.1f}")
        axis.set_xlabel("episode return")
    axes[0][0].set_ylabel("episodes (all seeds)")
    figure.tight_layout()
    with atomic_path(out / "returns.png") as path:
        figure.savefig(path, format="png", dpi=100)
    print(f"\nwritten: {out / 'runs.csv'}, {out / 'summary.csv'}, {out / 'returns.png'}")


def throughput(args: argparse.Namespace) -> None:
    """
    Env steps per second of learn(): CVaRReinforce (CVaR) against its λ ≡ 0 run and SB3's A2C, and CVaRActorCritic
    against A2C, interleaved round by round.
    """
    th.set_num_threads(1)
    block = config_block()
    contenders = {
        "a2c": lambda: A2C("MlpPolicy", make_vec_env(ENV_ID, n_envs=1, seed=0), seed=0),
        "cvar_reinforce_lambda0": lambda: CVaRReinforce(
            "MlpPolicy", make_vec_env(ENV_ID, n_envs=1, seed=0), seed=0, **{**block, **METHODS["cvar"], "lagrange_max": 0.0}
        ),
        "cvar_reinforce": lambda: CVaRReinforce(
            "MlpPolicy", make_vec_env(ENV_ID, n_envs=1, seed=0), seed=0, **{**block, **METHODS["cvar"], "lagrange_init": 1.0}
        ),
        # A2C with its defaults on the augmented state, plus the ν and λ steps of every update
        "cvar_actor_critic": lambda: CVaRActorCritic(
            "MlpPolicy", make_vec_env(ENV_ID, n_envs=1, seed=0), seed=0, threshold=-300.0, reward_scale=0.01, lagrange_init=1.0
        ),
    }
    models: dict[str, Any] = {name: make() for name, make in contenders.items()}
    for model in models.values():
        model.set_logger(configure(None, [""]))
    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            start, steps = time.perf_counter(), model.num_timesteps
            model.learn(args.steps, reset_num_timesteps=False)
            rates[name].append((model.num_timesteps - steps) / (time.perf_counter() - start))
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    run_parser = commands.add_parser("run", help="train and evaluate")
    run_parser.add_argument("--methods", nargs="+", choices=sorted(METHODS), default=sorted(METHODS))
    run_parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    run_parser.add_argument("--timesteps", type=int, default=None, help="default: 200 000 (world), 30 000 (route_choice)")
    run_parser.add_argument("--eval-episodes", type=int, default=10_000)
    report_parser = commands.add_parser("report", help="tables and the histogram from the runs there are")
    speed_parser = commands.add_parser("throughput", help="env steps per second against A2C and λ ≡ 0")
    speed_parser.add_argument("--rounds", type=int, default=5)
    speed_parser.add_argument("--steps", type=int, default=5_000)
    for sub in (run_parser, report_parser):
        sub.add_argument("--out", default=str(DEFAULT_OUT))
        sub.add_argument("--task", choices=sorted(TASKS), default="world")
    args = parser.parse_args()
    {"run": run, "report": report, "throughput": throughput}[args.command](args)


if __name__ == "__main__":
    main()
