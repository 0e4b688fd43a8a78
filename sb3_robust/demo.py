"""
The main demo: what a risk constraint buys and what it costs.

It trains :class:`~sb3_robust.CVaRReinforce` twice on the Random Barrier world's route decision
(``sb3_robust/RouteChoice-v0``: the straight route returns 470, or -65 when a hidden wall lies across it, 3 % of the
time; the detour returns 415, always), once as risk-neutral REINFORCE and once under the chance constraint
P(return < 300) <= 1 % (VaR-PG), with the recipe of :mod:`sb3_robust.recipes`. It then evaluates both trained
policies with the package's evaluator over the hidden wall's probability, from the 3 % they were trained on to 30 %,
prints the tables and writes the evaluator's report (CSVs, a PNG, a summary) to ``--out``.

REINFORCE learns the straight route: the better mean at 3 %, and a crash in 3 % of its episodes. The constrained
policy learns the detour: 39 less on average at 3 %, almost never a crash, and the better mean once the wall comes
more often than about 10 % of the time. Every random stream is seeded (the envs, the evaluation's episodes, torch,
numpy) and torch runs on one thread, so two runs of the same command print the same tables, to the last digit.

Run it with ``make demo`` (or ``python -m sb3_robust.demo --out demo_output``). The same methods over more seeds are
the study ``benchmarks/specs/random_barrier_route_choice.yml`` (``sb3-robust benchmark``); ActionRobustDDPG
against DDPG over body masses on a MuJoCo task is ``benchmarks/specs/ar_ddpg_robustness.yml``.
"""

from __future__ import annotations

import argparse
import random
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: The demo's methods (keys of :data:`sb3_robust.recipes.ROUTE_CHOICE_METHODS`) and how the tables name them
METHOD_NAMES = {"reinforce": "REINFORCE", "var": "VaR-PG", "cvar": "CVaR-PG"}
DEFAULT_METHODS = ("reinforce", "var")
#: Seed of the evaluation's episode 0 (episode i is reset with EVAL_SEED + i), apart from the training seeds
EVAL_SEED = 10_000
#: The constraint's return level: P(return < 300) is the probability the VaR constraint bounds by 1 %
RETURN_LEVEL = 300.0
#: The per-cell table's columns, in print order
CELL_COLUMNS = ["model", "wall_prob", "mean", "std", "min", "median", "max", "P(return < 300)", "n"]
#: The per-model table's columns, in print order
MODEL_COLUMNS = ["model", "nominal_return", "worst_case_return", "worst_case_wall_prob", "normalized_auc", "cvar_return"]


def run_demo(
    out: str | Path,
    timesteps: int,
    seed: int = 0,
    episodes: int = 1_000,
    methods: Sequence[str] = DEFAULT_METHODS,
    threads: int = 1,
    overwrite: bool = False,
    progress_bar: bool = True,
) -> dict[str, Any]:
    """
    Train, evaluate, print and write the report: the demo's whole code path (:func:`main` calls it).

    :param out: the report's folder (an earlier demo report there is kept unless ``overwrite``: the new one goes to
        the first free ``<out>_2``, ``<out>_3``, ...)
    :param timesteps: the training budget of each method (env steps, one per episode)
    :param seed: the training seed of every method (model and env)
    :param episodes: evaluation episodes per wall probability
    :param methods: keys of :data:`sb3_robust.recipes.ROUTE_CHOICE_METHODS`
    :param threads: torch threads (the figures depend on it)
    :param overwrite: replace an earlier demo report in ``out``
    :param progress_bar: show SB3's progress bar while training and the evaluator's while evaluating
    :return: ``"cells"`` and ``"per_model"`` (the printed tables as DataFrames), ``"text"`` (the printed tables),
        ``"paths"`` (the report's files), ``"out"`` (the folder they are in) and ``"models"`` (the trained models,
        by the tables' names)
    """
    import torch as th

    from sb3_robust.common.checks import check_output_dir
    from sb3_robust.envs.route_choice import WALL_PROB
    from sb3_robust.evaluation import evaluate_robustness, format_table, free_report_dir, write_report
    from sb3_robust.recipes import DEMO_ENV_ID, DEMO_WALL_FACTORS, make_route_choice_model

    out = Path(out)
    if not overwrite and free_report_dir(out, "demo") != out:
        earlier, out = out, check_output_dir("--out", free_report_dir(out, "demo"))
        print(f"{earlier} holds an earlier demo report, which is kept: this one goes to {out} (--overwrite replaces it)")

    th.set_num_threads(threads)
    # SB3 seeds python's, numpy's and torch's global generators from `seed` when a model is built, and the model's
    # env from it; seeded here too, so that nothing before the first model depends on what ran earlier
    random.seed(seed)
    np.random.seed(seed)
    th.manual_seed(seed)
    models = {}
    for method in methods:
        name = METHOD_NAMES[method]
        print(f"Training {name} on {DEMO_ENV_ID} for {timesteps} steps (seed {seed}, {threads} torch thread(s))")
        start = time.perf_counter()
        model = make_route_choice_model(method, seed)
        model.learn(timesteps, progress_bar=progress_bar)
        print(f"  {name}: {timesteps / (time.perf_counter() - start):.0f} steps/s")
        models[name] = model

    probs = [round(WALL_PROB * factor, 6) for factor in DEMO_WALL_FACTORS]
    print(
        f"Evaluating the trained policies (actions sampled, as trained) at wall probabilities {probs}, "
        f"{episodes} episodes each"
    )
    # Episode i of every cell is reset with EVAL_SEED + i and torch's generator is seeded with it: the same hidden
    # walls for every policy, and the same table on every run
    df = evaluate_robustness(
        models,
        DEMO_ENV_ID,
        params={"wall_prob": DEMO_WALL_FACTORS},
        n_episodes=episodes,
        seed=EVAL_SEED,
        deterministic=False,
        progress_bar=progress_bar,
    )
    cells, per_model = demo_tables(df, WALL_PROB)
    text = "\n".join(
        [
            "Per wall probability (episode returns: 470 straight, -65 a crash, 415 the detour):",
            format_table(cells, precision=3),
            "Per model (return at the trained 3 %, worst mean over the wall probabilities and where, mean over them, "
            "mean of the worst 10 % of all episodes):",
            format_table(per_model, precision=1),
        ]
    )
    print(text)
    # torch's CPU kernels (its vector instruction set) decide the last bits of every weight: the report records them
    metadata = dict(
        training_timesteps=timesteps,
        training_seed=seed,
        torch_threads=threads,
        torch_cpu_capability=th.backends.cpu.get_cpu_capability(),
    )
    paths = write_report(df, out, prefix="demo", env_id=DEMO_ENV_ID, metadata=metadata, overwrite=overwrite)
    for kind, path in paths.items():
        print(f"{kind}: {path}")
    return {"cells": cells, "per_model": per_model, "text": text, "paths": paths, "out": out, "models": models}


def demo_tables(df: Any, wall_prob: float) -> tuple[Any, Any]:
    """
    The demo's two tables from the evaluator's per-episode table: per model and wall probability, the returns'
    statistics and the fraction below the constraint's level; per model, the evaluator's robustness metrics.

    :param df: the per-episode table of :func:`~sb3_robust.evaluation.evaluate_robustness` (axis ``wall_prob``, in
        factors on the nominal probability)
    :param wall_prob: the nominal probability the factors multiply
    :return: the per-cell and the per-model table (the wall probabilities as probabilities)
    """
    import pandas as pd

    from sb3_robust.evaluation import member_summary

    grid = df[df["source"] == "grid"]
    returns = grid.groupby(["model", "wall_prob"], sort=False)["return"]
    cells = returns.agg(["mean", "std", "min", "median", "max", "count"]).reset_index()
    cells["P(return < 300)"] = returns.apply(lambda values: float((values < RETURN_LEVEL).mean())).to_numpy()
    cells = cells.rename(columns={"count": "n"})
    cells["wall_prob"] = (cells["wall_prob"] * wall_prob).round(6)
    per_model = member_summary(df)
    per_model["worst_case_wall_prob"] = (per_model["worst_case_wall_prob"] * wall_prob).round(6)
    return pd.DataFrame(cells[CELL_COLUMNS]), pd.DataFrame(per_model[MODEL_COLUMNS])


def main(argv: Sequence[str] | None = None) -> None:
    """
    Command-line entry point.

    :param argv: arguments (default: ``sys.argv[1:]``)
    """
    from sb3_robust.recipes import DEMO_TIMESTEPS, ROUTE_CHOICE_METHODS

    parser = argparse.ArgumentParser(
        prog="python -m sb3_robust.demo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--timesteps", type=int, default=DEMO_TIMESTEPS, help=f"training budget per method (default: {DEMO_TIMESTEPS})"
    )
    parser.add_argument("--seed", type=int, default=0, help="training seed of every method (default: 0)")
    parser.add_argument("--episodes", type=int, default=1_000, help="evaluation episodes per wall probability (default: 1000)")
    parser.add_argument(
        "--methods",
        nargs="+",
        default=list(DEFAULT_METHODS),
        choices=list(ROUTE_CHOICE_METHODS),
        help="reinforce (no constraint), var (P(return < 300) <= 1 %%), cvar (CVaR_0.95 of the cost <= -300) "
        f"(default: {' '.join(DEFAULT_METHODS)})",
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default: 1; the figures depend on it)")
    parser.add_argument(
        "--out",
        default="demo_output",
        help="output folder (default: demo_output); one that holds an earlier demo report is kept, and the new report "
        "goes to the first free <out>_2, <out>_3, ... unless --overwrite",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier demo report in --out")
    parser.add_argument("--no-progress-bar", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)

    from sb3_robust.common.checks import check_int, check_output_dir, check_seed

    try:
        for name in ("timesteps", "episodes", "threads"):
            check_int(f"--{name}", getattr(args, name), 1)
        check_seed("--seed", args.seed)
        out = check_output_dir("--out", args.out)  # before training, not after
    except (TypeError, ValueError) as error:
        parser.error(str(error))

    start, cpu = time.perf_counter(), time.process_time()
    run_demo(
        out,
        args.timesteps,
        seed=args.seed,
        episodes=args.episodes,
        methods=list(dict.fromkeys(args.methods)),
        threads=args.threads,
        overwrite=args.overwrite,
        progress_bar=not args.no_progress_bar,
    )
    print(f"Done in {time.perf_counter() - start:.0f} s ({time.process_time() - cpu:.0f} s of CPU in this process)")


if __name__ == "__main__":
    main()
