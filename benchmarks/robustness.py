"""
Robustness benchmark: ActionRobustDDPG (PR-MDP and NR-MDP) vs DDPG vs DDPG trained under mass randomisation, the
demo's recipe (``sb3_robust.recipes``), several training seeds per contender, evaluated with the evaluator
(``sb3_robust.evaluation``): medians and interquartile means across seeds with bootstrap intervals, on the mass axis
the agents were (or were not) trained against and on the joints' damping, which none of them was trained against,
plus a worst-case search over a mass x actuator-strength box.

Usage (``train`` can run on its own core while other work goes on; ``evaluate`` uses --n-jobs worker processes)::

    python benchmarks/robustness.py train --seeds 0 1 2 3 4 --out benchmarks/results/ar_ddpg_robustness
    python benchmarks/robustness.py evaluate --n-jobs 2 --out benchmarks/results/ar_ddpg_robustness
    python benchmarks/robustness.py report --out benchmarks/results/ar_ddpg_robustness

``train`` saves ``models/<variant>_seed<seed>.zip`` (a model file that exists is complete and is skipped: a killed run
is redone on rerun); ``evaluate`` writes one report folder per study (``mass/``, ``damping/``, ``search/``: the CSVs,
PNGs and summary of :func:`sb3_robust.evaluation.write_report`); ``report`` prints the contenders' tables and writes
``table.md``.
"""

import argparse
import time
from pathlib import Path

import pandas as pd
import torch as th

from sb3_robust.ar_ddpg import ActionRobustDDPG
from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation import evaluate_robustness, write_report
from sb3_robust.recipes import ROBUSTNESS_ENV_ID, ROBUSTNESS_TIMESTEPS, VARIANTS, SplitRateDDPG, make_model

#: The studies of ``evaluate``: the parameter axes (factors on the nominal values) and the search settings (their own
#: episode counts: the search costs ``9 x 2 + 8 x 2 + 2`` episodes per run). InvertedDoublePendulum-v5 has no contacts
#: (every geom's contype is 0), so geom friction changes nothing there: the parameters none of the contenders was
#: trained against are the joints' damping and, in the search, the actuator's gear.
STUDIES = {
    "mass": dict(params={"body_mass": (0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0)}),
    "damping": dict(params={"dof_damping": (0.5, 1.0, 2.0, 4.0, 8.0)}),
    "search": dict(
        params={"body_mass": (0.5, 1.0, 2.0), "actuator_gear": (0.5, 1.0, 1.5)},
        n_episodes=2,
        worst_case_search=True,
        search_trials=8,
        search_episodes=2,
    ),
}
LOADERS = {"ar_ddpg": ActionRobustDDPG, "ar_ddpg_nr": ActionRobustDDPG, "ddpg": SplitRateDDPG, "ddpg_mass_rand": SplitRateDDPG}


def train(args: argparse.Namespace) -> None:
    """Train every (seed, variant) whose model file is missing; save the model and its training speed."""
    models = Path(args.out) / "models"
    models.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        for variant in args.variants:
            path = models / f"{variant}_seed{seed}.zip"
            if path.exists():
                continue
            start = time.time()
            model = make_model(variant, args.env, seed)
            model.learn(args.timesteps)
            speed = args.timesteps / (time.time() - start)
            with atomic_path(path) as tmp:  # a model file that exists is complete: a killed run is redone on rerun
                model.save(tmp)
            with open(models / "train_speed.csv", "a") as log:
                log.write(f"{variant},{seed},{args.timesteps},{speed:.1f}\n")
            print(f"{variant} seed {seed}: {speed:.0f} steps/s", flush=True)


def evaluate(args: argparse.Namespace) -> None:
    """Evaluate every variant's trained seeds as one group per variant, one report folder per study."""
    root = Path(args.out)
    models = {}
    for variant in args.variants:
        paths = sorted((root / "models").glob(f"{variant}_seed*.zip"))
        if paths:
            models[variant] = [LOADERS[variant].load(path, device="cpu") for path in paths]
            print(f"{variant}: {len(paths)} seeds", flush=True)
    for study in args.studies:
        start = time.time()
        kwargs = {"n_episodes": args.episodes, **STUDIES[study]}
        df = evaluate_robustness(models, args.env, seed=args.eval_seed, n_jobs=args.n_jobs, **kwargs)
        elapsed = time.time() - start
        write_report(df, root / study, env_id=args.env, metadata={"study": study, "seconds": round(elapsed, 1)})
        print(f"{study}: {len(df)} episodes in {elapsed:.0f} s ({len(df) / elapsed:.2f} episodes/s)", flush=True)


def report(args: argparse.Namespace) -> None:
    """Print the contenders' tables of every study and write them to ``table.md``."""
    root = Path(args.out)
    lines = []
    metrics = ["nominal_return", "worst_case_return", "search_worst_return", "overall_worst_return", "normalized_auc"]
    for study in STUDIES:
        path = root / study / "robustness_contenders.csv"
        if not path.is_file():
            continue
        table = pd.read_csv(path)
        table = table[table["metric"].isin(metrics)]
        lines += [f"### {study}", "", "| variant | metric | seeds | median | IQM [95% CI] |", "|---|---|---|---|---|"]
        for row in table.itertuples(index=False):
            lines.append(
                f"| {row.model} | {row.metric} | {row.n_members} | {row.median:.0f} | "
                f"{row.iqm:.0f} [{row.iqm_ci_low:.0f}, {row.iqm_ci_high:.0f}] |"
            )
        lines.append("")
    text = "\n".join(lines)
    print(text)
    with atomic_path(root / "table.md") as tmp:
        tmp.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["train", "evaluate", "report"])
    parser.add_argument("--env", default=ROBUSTNESS_ENV_ID)
    parser.add_argument("--timesteps", type=int, default=ROBUSTNESS_TIMESTEPS)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--episodes", type=int, default=5, help="episodes per grid cell")
    parser.add_argument("--eval-seed", type=int, default=1000, help="seed of the evaluation's episode 0")
    parser.add_argument("--studies", nargs="+", default=list(STUDIES), choices=list(STUDIES))
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/results/ar_ddpg_robustness")
    args = parser.parse_args()
    th.set_num_threads(1)
    {"train": train, "evaluate": evaluate, "report": report}[args.command](args)


if __name__ == "__main__":
    main()
