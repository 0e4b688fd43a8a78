"""
Robustness benchmark: ActionRobustDDPG (PR-MDP) vs DDPG vs DDPG trained under mass randomisation,
over relative masses 0.5–2.0, several seeds, the demo's recipe (``sb3_robust.recipes``).

Usage (each ``run`` call can go to its own core; ``report`` merges what is there)::

    python benchmarks/robustness.py run --seeds 0 1 2 --out benchmarks/results/robustness
    python benchmarks/robustness.py run --seeds 3 4 --out benchmarks/results/robustness
    python benchmarks/robustness.py report --out benchmarks/results/robustness

Per seed and mass the evaluation averages ``--episodes`` episodes of the noise-free actor; the report gives, per
variant, the mean ± std over seeds of that average for every mass, the worst case over masses and the normalised
area under the curve, and a plot with one curve per variant.
"""

import argparse
import time
from pathlib import Path

import pandas as pd
import torch as th

from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation import DEFAULT_MASS_SCALES, evaluate_robustness, plot_mass_sweep, robustness_summary
from sb3_robust.recipes import DEMO_ENV_ID, DEMO_TIMESTEPS, VARIANTS, make_model


def run(args: argparse.Namespace) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        for variant in args.variants:
            csv = out / f"{variant}_seed{seed}.csv"
            if csv.exists():
                continue
            start = time.time()
            model = make_model(variant, args.env, seed)
            model.learn(args.timesteps)
            train_s = time.time() - start
            df = evaluate_robustness(
                {variant: model}, args.env, mass_scales=DEFAULT_MASS_SCALES, n_episodes=args.episodes, seed=1000 * seed
            )
            df["seed"] = seed
            df["train_steps_per_s"] = args.timesteps / train_s
            with atomic_path(csv) as tmp:  # a run whose CSV exists is complete: a killed one is redone on rerun
                df.to_csv(tmp, index=False)
            nominal = df[df.mass_scale == 1.0]["return"].mean()
            print(f"{variant} seed {seed}: {args.timesteps / train_s:.0f} steps/s, nominal return {nominal:.1f}", flush=True)


def report(args: argparse.Namespace) -> None:
    out = Path(args.out)
    df = pd.concat([pd.read_csv(f) for f in sorted(out.glob("*_seed*.csv"))], ignore_index=True)
    # per (variant, seed, mass): mean over the episodes; then mean ± std over seeds
    per_seed = df.groupby(["model", "seed", "mass_scale"], as_index=False)["return"].mean()
    table = per_seed.groupby(["model", "mass_scale"])["return"].agg(["mean", "std", "count"]).unstack("model")
    pd.set_option("display.width", 200)
    print(table.round(1).to_string())
    # worst case and area per seed, then mean ± std over seeds
    per_seed_summary = []
    for seed, group in per_seed.groupby("seed"):
        summary = robustness_summary(group.assign(noise_prob=0.0))
        summary["seed"] = seed
        per_seed_summary.append(summary)
    summary = pd.concat(per_seed_summary).groupby("model")[["nominal_return", "worst_case_return", "normalized_auc"]]
    summary = summary.agg(["mean", "std", "count"])
    print(summary.round(1).to_string())
    summary.to_csv(out / "summary.csv")
    table.to_csv(out / "mass_table.csv")
    # the plot: mean over seeds with an interquartile band (seed-level means as "episodes")
    plot_mass_sweep(
        per_seed.assign(noise_prob=0.0, episode=per_seed.seed),
        out / "mass_sweep.png",
        title=f"{args.env}: return vs relative mass, {df.seed.nunique()} seeds",
        samples="seeds",
    )
    (out / "table.md").write_text(markdown_table(per_seed, pd.concat(per_seed_summary)))
    print(f"wrote {out / 'summary.csv'}, {out / 'mass_table.csv'}, {out / 'table.md'}, {out / 'mass_sweep.png'}")


def markdown_table(per_seed: pd.DataFrame, per_seed_summary: pd.DataFrame, masses=(0.5, 0.7, 0.9, 1.0, 1.2, 1.5, 2.0)) -> str:
    """Mean ± std over seeds at a few masses, the worst case and the normalised area, as a Markdown table."""
    header = "| variant | seeds | " + " | ".join(f"m = {m}" for m in masses) + " | worst case | area (normalised) |"
    lines = [header, "|---" * (len(masses) + 4) + "|"]
    for model, group in per_seed.groupby("model"):
        cells = []
        for mass in masses:
            values = group[group.mass_scale == mass]["return"]
            cells.append(f"{values.mean():.0f} ± {values.std():.0f}")
        summary = per_seed_summary[per_seed_summary.model == model]
        worst, area = summary.worst_case_return, summary.normalized_auc
        lines.append(
            f"| {model} | {group.seed.nunique()} | "
            + " | ".join(cells)
            + f" | {worst.mean():.0f} ± {worst.std():.0f} | {area.mean():.0f} ± {area.std():.0f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["run", "report"])
    parser.add_argument("--env", default=DEMO_ENV_ID)
    parser.add_argument("--timesteps", type=int, default=DEMO_TIMESTEPS)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--variants", nargs="+", default=["ar_ddpg", "ddpg", "ddpg_mass_rand"], choices=VARIANTS)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--out", default="benchmarks/results/robustness")
    args = parser.parse_args()
    th.set_num_threads(1)
    run(args) if args.command == "run" else report(args)


if __name__ == "__main__":
    main()
