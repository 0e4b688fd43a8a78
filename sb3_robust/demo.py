"""
The main demo: train ActionRobustDDPG (PR-MDP) and SB3's DDPG on one MuJoCo task with the same networks, budget and
exploration noise (the recipe of :mod:`sb3_robust.recipes`), evaluate both over a body-mass grid, print the tables
and write CSVs and a PNG.

Run it with ``make demo`` (or ``python -m sb3_robust.demo --out demo_output``). The same recipe over more seeds,
with a mass-randomised DDPG as a third contender, is ``benchmarks/robustness.py``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> None:
    """
    Command-line entry point.

    :param argv: arguments (default: ``sys.argv[1:]``)
    """
    from sb3_robust.recipes import DEMO_ENV_ID, DEMO_MASSES, DEMO_TIMESTEPS

    parser = argparse.ArgumentParser(
        prog="python -m sb3_robust.demo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--env", default=DEMO_ENV_ID, help=f"MuJoCo env id (default: {DEMO_ENV_ID})")
    parser.add_argument("--timesteps", type=int, default=DEMO_TIMESTEPS, help=f"training budget (default: {DEMO_TIMESTEPS})")
    parser.add_argument("--seed", type=int, default=0, help="seed of both models (default: 0)")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes per mass (default: 5)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default: 1; results depend on it)")
    parser.add_argument(
        "--out",
        default="demo_output",
        help="output folder (default: demo_output); one that holds an earlier demo report is kept, and the new report "
        "goes to the first free <out>_2, <out>_3, ... unless --overwrite",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier demo report in --out")
    args = parser.parse_args(argv)

    from sb3_robust.common.checks import check_int, check_output_dir, check_seed

    try:
        for name in ("timesteps", "episodes", "threads"):
            check_int(f"--{name}", getattr(args, name), 1)
        check_seed("--seed", args.seed)
        out = check_output_dir("--out", args.out)  # before training, not after
    except (TypeError, ValueError) as error:
        parser.error(str(error))

    import torch as th

    from sb3_robust.evaluation import (
        evaluate_robustness,
        format_table,
        free_report_dir,
        member_summary,
        summarize,
        write_report,
    )
    from sb3_robust.recipes import make_model

    if not args.overwrite and free_report_dir(out, "demo") != out:
        earlier, out = out, check_output_dir("--out", free_report_dir(out, "demo"))
        print(f"{earlier} holds an earlier demo report, which is kept: this one goes to {out} (--overwrite replaces it)")

    th.set_num_threads(args.threads)
    models = {}
    for variant in ("ar_ddpg", "ddpg"):
        print(f"Training {variant} on {args.env} for {args.timesteps} steps (seed {args.seed}, {args.threads} thread(s))")
        start = time.time()
        model = make_model(variant, args.env, args.seed)
        model.learn(args.timesteps, progress_bar=True)
        print(f"  {variant}: {args.timesteps / (time.time() - start):.0f} steps/s")
        models[variant] = model

    print(f"Evaluating over relative masses {list(DEMO_MASSES)}, {args.episodes} episodes each")
    df = evaluate_robustness(models, args.env, params={"body_mass": DEMO_MASSES}, n_episodes=args.episodes, progress_bar=True)
    columns = ["model", "body_mass", "mean", "std", "min", "q25", "median", "q75", "max", "n"]
    print("Per mass (mean, std, min, quartiles and max of the episode returns):")
    print(format_table(summarize(df)[columns]))
    print("Per model (return at nominal mass, worst case over masses, normalised area under the return-vs-mass curve):")
    metrics = ["model", "nominal_return", "worst_case_return", "worst_case_body_mass", "normalized_auc", "cvar_return"]
    print(format_table(member_summary(df)[metrics]))
    paths = write_report(df, out, prefix="demo", env_id=args.env, overwrite=args.overwrite)
    for kind, path in paths.items():
        print(f"{kind}: {path}")


if __name__ == "__main__":
    main()
