"""
Robustness benchmark of RobustDQN against SB3's DQN and DQN with plain domain randomisation, with the ablations
(adversary only, Barron loss only, worst-fraction buffer only), several training seeds per variant, evaluated with
the evaluator (``sb3_robust.evaluation``): medians and interquartile means across seeds with bootstrap intervals.

Tasks (``--task``):

- ``cartpole``: trained on CartPole-v1 (or its randomised version ``sb3_robust/RandomizedCartPole-v1``: pole mass
  and length x U[0.5, 2] per episode), evaluated over a grid of pole lengths x masses (x 0.5 .. 3) with a worst-case
  search over the same box, and under observation attacks (uniform noise, FGSM and PGD with 5 steps against the
  Q-network) at L-inf budgets 0.02, 0.05 (the adversary's training budget) and 0.1;
- ``barrier``: trained on the Random Barrier world (wall probability 0.03, or x U[0.5, 4] per episode), evaluated
  under raised wall probabilities (x 1 .. 10: 0.03 .. 0.3).

Usage (``train`` runs one model at a time: start one process per core with disjoint ``--seeds``)::

    python benchmarks/robust_dqn.py train --task cartpole --seeds 0 1 2 3 4
    python benchmarks/robust_dqn.py evaluate --task cartpole --n-jobs 2
    python benchmarks/robust_dqn.py report --task cartpole

``train`` saves ``<out>/<task>/models/<variant>_seed<seed>.zip`` through a temporary file (a model file that exists is
complete and is skipped: a killed run is redone on rerun) and appends its training speed to ``train_speed.csv``;
``evaluate`` saves each variant's per-episode table per study (``--variants`` evaluates some of them: the others keep
theirs); ``report`` joins them into one report folder per study (:func:`sb3_robust.evaluation.write_report`: CSVs,
PNGs, summary), prints the contenders' tables and writes ``table.md``.
"""

import argparse
import time
from pathlib import Path
from typing import Any

import pandas as pd
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_robust import RobustDQN
from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation import evaluate_robustness, write_report

#: rl_zoo3's tuned DQN settings for CartPole-v1 (hyperparams/dqn.yml), with a [64, 64] network
CARTPOLE_RECIPE: dict[str, Any] = dict(
    learning_rate=2.3e-3,
    batch_size=64,
    buffer_size=100_000,
    learning_starts=1000,
    gamma=0.99,
    target_update_interval=10,
    train_freq=256,
    gradient_steps=128,
    exploration_fraction=0.16,
    exploration_final_eps=0.04,
    policy_kwargs=dict(net_arch=[64, 64]),
)
#: Random Barrier: 100-step episodes, four actions, one gradient step every 4 env steps
BARRIER_RECIPE: dict[str, Any] = dict(
    learning_rate=1e-3,
    batch_size=64,
    buffer_size=100_000,
    learning_starts=1000,
    gamma=0.99,
    target_update_interval=10,
    train_freq=4,
    gradient_steps=1,
    exploration_fraction=0.2,
    exploration_final_eps=0.05,
    policy_kwargs=dict(net_arch=[64, 64]),
)
#: RobustDQN's settings in the full method and the ablations
ADVERSARY = dict(adversary_budget=0.05, attenuation=1.0, protagonist_steps=4, adversary_steps=1)
#: (EPOpt's warm start: every episode is admitted in the first half of the 50 000 steps)
EPOPT = dict(worst_fraction=0.2, worst_fraction_episodes=10, worst_fraction_start=25_000)

#: task → (nominal env, randomised env, recipe, budget, variants: name → (class, randomised?, RobustDQN's own kwargs))
TASKS: dict[str, dict[str, Any]] = {
    "cartpole": dict(
        env="CartPole-v1",
        randomized_env="sb3_robust/RandomizedCartPole-v1",
        recipe=CARTPOLE_RECIPE,
        timesteps=50_000,
        variants={
            "dqn": (DQN, False, None),
            "dqn_dr": (DQN, True, None),
            "robust_dqn": (RobustDQN, True, dict(loss_alpha=1.0, **ADVERSARY, **EPOPT)),
            "adversary_only": (RobustDQN, False, dict(loss_alpha=2.0, **ADVERSARY)),
            "barron_only": (RobustDQN, False, dict(loss_alpha=1.0)),
            "worst_fraction_only": (RobustDQN, True, dict(loss_alpha=2.0, **EPOPT)),
        },
    ),
    "barrier": dict(
        env="sb3_robust/RandomBarrier-v0",
        randomized_env="sb3_robust/RandomizedRandomBarrier-v0",
        recipe=BARRIER_RECIPE,
        timesteps=50_000,
        variants={
            "dqn": (DQN, False, None),
            "dqn_dr": (DQN, True, None),
            "robust_dqn": (RobustDQN, True, dict(loss_alpha=1.0, **{**ADVERSARY, "adversary_budget": 0.02}, **EPOPT)),
        },
    ),
}
#: The studies of ``evaluate`` per task
STUDIES: dict[str, dict[str, dict[str, Any]]] = {
    "cartpole": {
        "pole": dict(
            params={"length": (0.5, 1.0, 1.5, 2.0, 3.0), "masspole": (0.5, 1.0, 2.0, 3.0)},
            n_episodes=5,
            worst_case_search=True,
            search_trials=10,
            search_episodes=3,
        ),
        "attacks": dict(
            obs_attacks=("uniform", "fgsm", "pgd"), eps=(0.02, 0.05, 0.1), attack_n_episodes=5, attack_steps=5, n_episodes=5
        ),
    },
    "barrier": {
        "walls": dict(params={"wall_prob": (1.0, 2.0, 3.5, 5.0, 7.5, 10.0)}, n_episodes=50),
    },
}


def make_model(task: str, variant: str, seed: int) -> BaseAlgorithm:
    """
    A variant's model, untrained.

    :param task: ``"cartpole"`` or ``"barrier"``
    :param variant: a key of the task's variants
    :param seed: the training seed
    :return: the model
    """
    spec = TASKS[task]
    cls, randomized, own = spec["variants"][variant]
    env = spec["randomized_env"] if randomized else spec["env"]
    return cls("MlpPolicy", env, seed=seed, device="cpu", **spec["recipe"], **(own or {}))


def train(args: argparse.Namespace) -> None:
    """Train every (seed, variant) whose model file is missing; save the model and its training speed."""
    models = Path(args.out) / args.task / "models"
    models.mkdir(parents=True, exist_ok=True)
    timesteps = args.timesteps or TASKS[args.task]["timesteps"]
    for seed in args.seeds:
        for variant in args.variants or TASKS[args.task]["variants"]:
            path = models / f"{variant}_seed{seed}.zip"
            if path.exists():
                continue
            start = time.time()
            model = make_model(args.task, variant, seed)
            model.learn(timesteps)
            speed = timesteps / (time.time() - start)
            with atomic_path(path) as tmp:
                model.save(tmp)
            with open(models / "train_speed.csv", "a") as log:
                log.write(f"{variant},{seed},{timesteps},{speed:.1f}\n")
            print(f"{args.task} {variant} seed {seed}: {speed:.0f} steps/s", flush=True)


def evaluate(args: argparse.Namespace) -> None:
    """
    Evaluate each variant's trained seeds as one group, per study; the per-episode table of each variant is saved to
    ``<study>/episodes/<variant>.pkl`` (its episodes do not depend on the other variants: the same seeds), so that
    variants trained later are evaluated on their own and ``report`` puts them together.
    """
    root = Path(args.out) / args.task
    spec = TASKS[args.task]
    for variant in args.variants or spec["variants"]:
        cls = spec["variants"][variant][0]
        paths = sorted((root / "models").glob(f"{variant}_seed*.zip"))
        if not paths:
            continue
        models = {variant: [cls.load(path, device="cpu") for path in paths]}
        for study in args.studies or STUDIES[args.task]:
            start = time.time()
            df = evaluate_robustness(models, spec["env"], seed=args.eval_seed, n_jobs=args.n_jobs, **STUDIES[args.task][study])
            elapsed = time.time() - start
            df.attrs["sb3_robust"]["seconds"] = round(elapsed, 1)
            (root / study / "episodes").mkdir(parents=True, exist_ok=True)
            with atomic_path(root / study / "episodes" / f"{variant}.pkl") as tmp:
                df.to_pickle(tmp)
            print(f"{study} {variant} ({len(paths)} seeds): {len(df)} episodes in {elapsed:.0f} s", flush=True)


def report(args: argparse.Namespace) -> None:
    """
    Per study: the variants' episode tables together, the evaluator's report (CSVs, PNGs, summary), and the
    contenders' tables (and the strongest attacks) printed and written to ``table.md``.
    """
    root = Path(args.out) / args.task
    spec = TASKS[args.task]
    lines = []
    metrics = ["nominal_return", "worst_case_return", "search_worst_return", "overall_worst_return", "normalized_auc"]
    for study in STUDIES[args.task]:
        tables = [
            pd.read_pickle(path)
            for variant in spec["variants"]
            if (path := root / study / "episodes" / f"{variant}.pkl").is_file()
        ]
        if not tables:
            continue
        df = pd.concat(tables, ignore_index=True)
        settings = dict(tables[0].attrs["sb3_robust"])
        settings["models"] = {name: n for table in tables for name, n in table.attrs["sb3_robust"]["models"].items()}
        settings["seconds"] = sum(table.attrs["sb3_robust"]["seconds"] for table in tables)
        df.attrs["sb3_robust"] = settings
        write_report(df, root / study, env_id=spec["env"], metadata={"study": study, "task": args.task})
        path = root / study / "robustness_contenders.csv"
        if path.is_file() and settings["params"]:
            table = pd.read_csv(path)
            table = table[table["metric"].isin(metrics)]
            lines += [f"### {study}", "", "| variant | metric | seeds | median | IQM [95% CI] |", "|---|---|---|---|---|"]
            for row in table.itertuples(index=False):
                lines.append(
                    f"| {row.model} | {row.metric} | {row.n_members} | {row.median:.1f} | "
                    f"{row.iqm:.1f} [{row.iqm_ci_low:.1f}, {row.iqm_ci_high:.1f}] |"
                )
            lines.append("")
        path = root / study / "robustness_attacks.csv"
        if path.is_file():
            # per variant, attack and budget: the median over the seeds of each seed's mean return [min, max]
            attacks = pd.read_csv(path)
            attacks = attacks[attacks["attack"] != "strongest"]
            grouped = attacks.groupby(["model", "attack", "eps"], sort=False)["mean_return"]
            lines += [f"### {study}: observation attacks (median over seeds [min, max])", ""]
            lines += ["| variant | attack | eps | return |", "|---|---|---|---|"]
            for (model, attack, eps), returns in grouped:
                lines.append(
                    f"| {model} | {attack} | {eps:g} | {returns.median():.1f} [{returns.min():.1f}, {returns.max():.1f}] |"
                )
            lines.append("")
    text = "\n".join(lines)
    print(text)
    with atomic_path(root / "table.md") as tmp:
        tmp.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["train", "evaluate", "report"])
    parser.add_argument("--task", default="cartpole", choices=sorted(TASKS))
    parser.add_argument("--timesteps", type=int, default=None, help="training budget (default: the task's)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--variants", nargs="+", default=None, help="default: all of the task's")
    parser.add_argument("--eval-seed", type=int, default=1000, help="seed of the evaluation's episode 0")
    parser.add_argument("--studies", nargs="+", default=None, help="default: all of the task's")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/results/robust_dqn")
    args = parser.parse_args()
    th.set_num_threads(1)
    {"train": train, "evaluate": evaluate, "report": report}[args.command](args)


if __name__ == "__main__":
    main()
