"""
``sb3-robust robustness``: evaluate trained models over physical-parameter grids, action perturbations and observation
attacks, with a worst-case search, and write the report (:func:`sb3_robust.evaluation.write_report`).

Examples::

    sb3-robust robustness --env Hopper-v5 --model ar:ar_ddpg=logs/ar_ddpg/Hopper-v5_1 --model td3=td3.zip \\
        --param body_mass=0.5:2.0:7 --param geom_friction=0.5:1.5:5 --worst-case search \\
        --obs-attack random,fgsm,pgd --eps 0.01,0.05,0.1 --out report/
    sb3-robust robustness --env CartPole-v1 --model dqn=dqn.zip --param masspole=0.5:3:6 --param length=0.5:2:4
    sb3-robust robustness --env Hopper-v5 --model "td3=runs/td3_seed*/"   # a group: one member per matching path

Every argument is checked (the grids, the models' paths, the env and its parameter fields, the output folder, each
model file against its algorithm, the attacks against the loaded models) before any episode runs: a mistake is a
one-line error, not a traceback after a long run. Nothing heavy is imported before the arguments are parsed
(``--help`` answers at once).

An earlier report is never replaced: when ``--out`` already holds one, the report goes to the first free numbered
folder beside it (``robustness_2``, ``robustness_3``, ...) and the command says which; ``--overwrite`` replaces the
report in ``--out`` instead.
"""

from __future__ import annotations

import argparse
import glob
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sb3_robust.zoo.parsers import DEFAULT_NUM_THREADS, NUM_THREADS_HELP, DefaultsHelpFormatter, OneLineParser, set_num_threads

PROG = "sb3-robust robustness"
DESCRIPTION = (
    "Evaluate trained models over grids of physical parameters (MuJoCo model fields, classic-control attributes) x "
    "action perturbations, under observation attacks, with an optional adversarial worst-case search; print the "
    "contenders' table and write CSVs, PNGs and a summary to --out."
)


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def _split(values: Sequence[str] | None) -> list[str]:
    """``["0.1,0.2", "0.3"]`` → ``["0.1", "0.2", "0.3"]``: comma- or space-separated lists."""
    return [item for value in values or [] for item in value.split(",") if item.strip()]


def build_parser() -> argparse.ArgumentParser:
    """
    The parser of ``sb3-robust robustness``.

    :return: the parser
    """
    # errors are one line, as in train and tune (no usage block)
    parser = OneLineParser(prog=PROG, description=DESCRIPTION, formatter_class=DefaultsHelpFormatter)
    parser.add_argument("--env", required=True, help="Gymnasium id, e.g. Hopper-v5 or CartPole-v1")
    parser.add_argument(
        "--env-kwargs", type=str, nargs="+", default=None, metavar="KEY:VALUE", help="keyword arguments of gym.make"
    )
    parser.add_argument(
        "--model",
        action="append",
        required=True,
        metavar="[NAME:]ALGO=PATH",
        help="a trained model: algorithm name (ar_ddpg, td3, dqn, ...) and a .zip or an rl_zoo3 run folder; a glob "
        "pattern (quoted) makes a group of runs, one member per match (e.g. 'td3=runs/td3_seed*/'); repeat for "
        "several models",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=None,
        metavar="AXIS=VALUES",
        help="a parameter axis and its factors on the nominal value: AXIS is a field (body_mass, geom_friction, "
        "dof_damping, actuator_gear, opt.gravity; masspole, length, force_mag, m, l, g, ...) optionally with rows "
        "(body_mass[torso,thigh]); VALUES is LOW:HIGH:N (N points, both ends included), A,B,C or one number; "
        "repeat for a grid of several axes",
    )
    parser.add_argument("--noise", type=str, nargs="+", default=["0"], help="action-perturbation levels p in [0, 1]")
    parser.add_argument(
        "--noise-mode",
        choices=["pr", "nr"],
        default="pr",
        help="pr: a uniform random action replaces the agent's with probability p; nr: (1 - p)*a + p*u is played",
    )
    parser.add_argument("--episodes", type=int, default=100, help="episodes per grid cell without action noise")
    parser.add_argument("--noise-episodes", type=int, default=10, help="episodes per grid cell with action noise")
    parser.add_argument(
        "--obs-attack",
        type=str,
        nargs="+",
        default=None,
        help="observation attacks at the nominal parameters: random (= uniform), gaussian, fgsm, pgd, mad",
    )
    parser.add_argument("--eps", type=str, nargs="+", default=None, help="attack budgets (L-inf, per dimension)")
    parser.add_argument("--attack-episodes", type=int, default=10, help="episodes per attack and budget")
    parser.add_argument(
        "--attack-scale",
        choices=["raw", "normalized"],
        default="raw",
        help="units of --eps: the observation's own, or the VecNormalize standard deviations of the model",
    )
    parser.add_argument("--attack-steps", type=int, default=10, help="gradient steps of pgd and mad")
    parser.add_argument(
        "--worst-case",
        choices=["grid", "search"],
        default="grid",
        help="grid: the grid's worst point and the box vertices; search: also an optuna search over the box",
    )
    parser.add_argument("--search-trials", type=int, default=30, help="trials of the worst-case search per run")
    parser.add_argument("--search-episodes", type=int, default=5, help="episodes per search trial")
    parser.add_argument("--search-sampler", choices=["auto", "cmaes", "tpe", "random"], default="auto", help="optuna sampler")
    parser.add_argument("--n-jobs", type=int, default=1, help="worker processes playing the episodes (one thread each)")
    parser.add_argument(
        "--batch-size",
        type=int,
        default=1,
        help="episodes of a model played in lockstep with one predict per step (unattacked cells, SB3 models with the "
        "stock predict)",
    )
    parser.add_argument("--num-threads", type=int, default=DEFAULT_NUM_THREADS, help=NUM_THREADS_HELP)
    parser.add_argument("--seed", type=int, default=0, help="seed of episode 0 (episode i uses seed + i)")
    parser.add_argument(
        "--out",
        type=str,
        default="robustness",
        help="output folder of the report; if it already holds a report, the first free numbered folder beside it "
        "(OUT_2, OUT_3, ...) is used, and the command says which",
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="replace an earlier report in --out instead of writing beside it"
    )
    return parser


def _check_numbers(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, Any]:
    """The grids, attacks and counts as evaluate_robustness's arguments; a bad value is a one-line parser error."""
    from sb3_robust.common.checks import check_float_sequence, check_int, check_seed
    from sb3_robust.evaluation import EPS_RANGE, MAX_ATTACK_STEPS, OBS_ATTACKS, parse_grid

    try:
        params: dict[str, tuple[float, ...]] = {}
        for spec in args.param or []:
            if "=" not in spec:
                raise ValueError(f"--param must be AXIS=VALUES (e.g. body_mass=0.5:2:7), got {spec!r}")
            axis, values = spec.split("=", 1)
            if axis.strip() in params:
                raise ValueError(f"--param names the axis {axis.strip()!r} twice")
            try:
                params[axis.strip()] = parse_grid(values)
            except (TypeError, ValueError) as error:
                raise ValueError(f"--param {spec}: {error}") from None
        noise = check_float_sequence("--noise", [_float("--noise", v) for v in _split(args.noise)], 0.0, 1.0, unique=True)
        attacks = _split(args.obs_attack)
        for kind in attacks:
            if kind not in (*OBS_ATTACKS, "random"):
                raise ValueError(f"--obs-attack must be among {['random', *OBS_ATTACKS]}, got {kind!r}")
        eps = [_float("--eps", v) for v in _split(args.eps)]
        if eps:
            eps = list(check_float_sequence("--eps", eps, *EPS_RANGE, unique=True))
        if attacks and not eps:
            raise ValueError("--obs-attack needs budgets: give --eps (e.g. --eps 0.01,0.05,0.1)")
        if eps and not attacks:
            raise ValueError("--eps is given without --obs-attack")
        counts = {
            option: check_int(option, getattr(args, option[2:].replace("-", "_")), low=1)
            for option in (
                "--episodes",
                "--noise-episodes",
                "--attack-episodes",
                "--attack-steps",
                "--search-trials",
                "--search-episodes",
                "--n-jobs",
                "--batch-size",
            )
        }
        check_int("--attack-steps", args.attack_steps, low=1, high=MAX_ATTACK_STEPS)
        check_seed("--seed", args.seed)
        if args.worst_case == "search" and not any(min(v) < max(v) for v in params.values()):
            raise ValueError("--worst-case search needs a --param axis with two values or more (the box it searches)")
    except (TypeError, ValueError) as error:
        parser.error(_one_line(error))
    return dict(
        params=params,
        noise_probs=noise,
        noise_mode=args.noise_mode,
        obs_attacks=attacks,
        eps=eps,
        n_episodes=counts["--episodes"],
        noise_n_episodes=counts["--noise-episodes"],
        attack_n_episodes=counts["--attack-episodes"],
        attack_scale=args.attack_scale,
        attack_steps=counts["--attack-steps"],
        worst_case_search=args.worst_case == "search",
        search_trials=counts["--search-trials"],
        search_episodes=counts["--search-episodes"],
        search_sampler=args.search_sampler,
        seed=args.seed,
        n_jobs=counts["--n-jobs"],
        batch_size=counts["--batch-size"],
    )


def _float(option: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{option} must be numbers, got {text!r}") from None


def find_model(path: Path, env_id: str) -> tuple[Path, Path | None]:
    """
    Resolve a model argument: a ``.zip`` file, or an rl_zoo3 run folder (``logs/<algo>/<env>_<n>``).

    :param path: the path given
    :param env_id: the environment id (the zoo names the final model ``<env_id>.zip``)
    :return: the model file and the VecNormalize statistics file, if any
    :raises FileNotFoundError: if there is no model there
    """
    if path.is_dir():
        candidates = [path / f"{env_id}.zip", path / "best_model.zip"]
        model_file = next((c for c in candidates if c.is_file()), None)
        if model_file is None:
            raise FileNotFoundError(f"no {env_id}.zip or best_model.zip in the run folder {path}")
        stats = path / env_id / "vecnormalize.pkl"
        return model_file, stats if stats.is_file() else None
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    return path, None


def parse_models(
    parser: argparse.ArgumentParser, specs: list[str], env_id: str
) -> dict[str, tuple[str, list[tuple[Path, Path | None]]]]:
    """
    Resolve the ``--model`` arguments, without loading anything; a bad one is a one-line parser error.

    :param parser: the ``robustness`` parser
    :param specs: the ``--model`` values, ``[NAME:]ALGO=PATH`` (PATH may be a glob pattern: a group)
    :param env_id: the ``--env`` value (names the model file of a run folder)
    :return: name → (algorithm, [(model file, VecNormalize statistics file or None), one per member])
    """
    import rl_zoo3.utils

    models: dict[str, tuple[str, list[tuple[Path, Path | None]]]] = {}
    for spec in specs:
        if "=" not in spec:
            parser.error(f"--model must be [NAME:]ALGO=PATH, got {spec!r}")
        head, pattern = spec.split("=", 1)
        name, _, algo = head.rpartition(":")
        name = name or algo
        if algo not in rl_zoo3.utils.ALGOS:
            parser.error(f"unknown algorithm {algo!r} in --model; choose from {sorted(rl_zoo3.utils.ALGOS)}")
        if name in models:
            parser.error(f"--model: two models are named {name!r}; name them NAME:ALGO=PATH")
        paths = sorted(glob.glob(pattern)) if glob.has_magic(pattern) else [pattern]
        if not paths:
            parser.error(f"--model {spec}: the pattern {pattern!r} matches no file or folder")
        members = []
        for path in paths:
            try:
                members.append(find_model(Path(path), env_id))
            except FileNotFoundError as error:
                parser.error(f"--model {spec}: {error}")
        models[name] = (algo, members)
    return models


def _check_env(parser: argparse.ArgumentParser, env_id: str, env_kwargs: dict[str, Any], axes: Sequence[str]) -> None:
    """Build the env and resolve the parameter axes, as the evaluation will; a failure is a one-line parser error."""
    import gymnasium as gym

    from sb3_robust.evaluation import make_plan, parse_axis

    try:
        make_plan(env_id, env_kwargs, [parse_axis(axis) for axis in axes])
    except (gym.error.Error, ImportError) as error:
        parser.error(f"--env {env_id}: cannot make it ({type(error).__name__}: {_one_line(error)})")
    except (TypeError, ValueError) as error:
        parser.error(f"--env {env_id}/--param: {_one_line(error)}")


def _check_model_files(parser: argparse.ArgumentParser, specs: dict[str, tuple[str, list[tuple[Path, Path | None]]]]) -> None:
    """
    Check every model file against its algorithm before anything loads or runs
    (:func:`sb3_robust.common.files.check_model_file`): a truncated, empty or corrupt file, or one saved by another
    algorithm (an sb3_robust file given as a stock SB3 class included), is a one-line parser error naming the file.
    """
    import rl_zoo3.utils

    from sb3_robust.common.files import check_model_file

    for name, (algo, members) in specs.items():
        for model_file, _ in members:
            try:
                check_model_file(model_file, rl_zoo3.utils.ALGOS[algo])
            except ValueError as error:
                parser.error(f"--model {name}: {_one_line(error)}")  # the message names the file


def robustness(argv: Sequence[str]) -> None:
    """
    Run ``sb3-robust robustness`` (see the module's docstring and ``--help``).

    :param argv: command-line arguments
    """
    parser = build_parser()
    args = parser.parse_args(list(argv))
    settings = _check_numbers(parser, args)

    from rl_zoo3.utils import StoreDict

    env_kwargs: dict[str, Any] = {}
    if args.env_kwargs:
        namespace = argparse.Namespace()
        try:
            StoreDict(option_strings=["--env-kwargs"], dest="env_kwargs")(parser, namespace, args.env_kwargs)
        except Exception as error:
            parser.error(f"--env-kwargs must be KEY:VALUE pairs with Python values, got {args.env_kwargs}: {_one_line(error)}")
        env_kwargs = namespace.env_kwargs

    from sb3_robust.zoo import register_zoo

    register_zoo()  # the --model algorithms: ours and the zoo's
    specs = parse_models(parser, args.model, args.env)
    _check_env(parser, args.env, env_kwargs, list(settings["params"]))

    from sb3_robust.common.checks import check_output_dir
    from sb3_robust.evaluation.report import free_report_dir

    try:
        out = check_output_dir("--out", args.out)
        if not args.overwrite:
            out = check_output_dir("--out", free_report_dir(out))
    except (TypeError, ValueError) as error:
        parser.error(_one_line(error))
    if out != Path(args.out):
        print(f"--out {args.out} already holds a report: this one goes to {out} (--overwrite replaces it instead)")
    _check_model_files(parser, specs)

    import gymnasium as gym
    import rl_zoo3.utils
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from sb3_robust.evaluation import contender_summary, evaluate_robustness, format_table, write_report

    set_num_threads(args.num_threads)  # before the models load and play

    models: dict[str, list[Any]] = {}
    stats: dict[str, list[Any]] = {}
    files: dict[str, list[str]] = {}
    for name, (algo, members) in specs.items():
        models[name], stats[name], files[name] = [], [], []
        for model_file, stats_file in members:
            try:
                models[name].append(rl_zoo3.utils.ALGOS[algo].load(model_file, device="cpu"))
            except Exception as error:  # the file passed its check: still one line, naming the file
                reason = f"{type(error).__name__}: {_one_line(error)}"
                parser.error(f"--model {name}: cannot load {model_file} as {algo} ({reason})")
            files[name].append(str(model_file))
            vec_normalize = None
            if stats_file is not None:
                vec_normalize = VecNormalize.load(str(stats_file), DummyVecEnv([lambda: gym.make(args.env, **env_kwargs)]))
                vec_normalize.training = False
            stats[name].append(vec_normalize)
    try:
        df = evaluate_robustness(
            models,
            args.env,
            env_kwargs=env_kwargs,
            vec_normalize={name: values for name, values in stats.items() if any(v is not None for v in values)} or None,
            progress_bar=True,
            **settings,
        )
    except (TypeError, ValueError) as error:
        if "obs_attacks" in str(error) or "attack_scale" in str(error):
            parser.error(_one_line(error).replace("obs_attacks", "--obs-attack").replace("attack_scale", "--attack-scale"))
        raise
    print(format_table(contender_summary(df)))
    from sb3_robust.evaluation.report import ReportExistsError

    while True:
        try:
            paths = write_report(df, out, env_id=args.env, metadata={"model_files": files}, overwrite=args.overwrite)
            break
        except ReportExistsError:  # another run wrote a report there meanwhile: take the next free folder
            out = check_output_dir("--out", free_report_dir(args.out))
    for kind, file in paths.items():
        print(f"{kind}: {file}")
    print(f"report written to {out}")


__all__ = ["build_parser", "find_model", "parse_models", "robustness"]
