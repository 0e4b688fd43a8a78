"""
The ``sb3-robust`` command line: rl_zoo3's ``train`` and ``enjoy`` with the sb3_robust algorithms and configs,
``tune`` (``train -optimize``), and ``robustness`` (mass and action-noise grid evaluation of trained models).

Examples::

    sb3-robust train --algo ar_ddpg --env Hopper-v5            # uses zoo_configs/ar_ddpg.yml
    sb3-robust tune --algo ar_ddpg --env Pendulum-v1 --n-trials 20 --storage study.log
    sb3-robust enjoy --algo ar_ddpg --env Hopper-v5 -f logs/
    sb3-robust robustness --env Hopper-v5 --model ar_ddpg=logs/ar_ddpg/Hopper-v5_1 --model td3=td3_hopper.zip
"""

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

USAGE = "usage: sb3-robust {train,tune,enjoy,robustness} [options]   (sb3-robust COMMAND --help for details)"


def _with_default_config(argv: list[str]) -> list[str]:
    """
    Add ``--conf-file zoo_configs/<algo>.yml`` unless the user gave one (rl_zoo3 only looks in its own folder).

    :param argv: the ``train`` arguments
    :return: the arguments to hand to rl_zoo3
    """
    from sb3_robust.zoo import config_path

    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("-conf", "--conf-file", default=None)
    known, _ = parser.parse_known_args(argv)
    path = config_path(known.algo)
    if known.conf_file is None and path.is_file():
        return [*argv, "--conf-file", str(path)]
    return argv


def _run_zoo(script: str, argv: list[str]) -> None:
    """
    Run an rl_zoo3 script (``train`` or ``enjoy``) with our algorithms registered.

    :param script: ``"train"`` or ``"enjoy"``
    :param argv: its arguments
    """
    from sb3_robust.zoo import register_zoo

    register_zoo()
    import rl_zoo3.enjoy
    import rl_zoo3.train

    function = {"train": rl_zoo3.train.train, "enjoy": rl_zoo3.enjoy.enjoy}[script]
    saved_argv = sys.argv
    sys.argv = [f"sb3-robust {script}", *argv]
    try:
        function()
    finally:
        sys.argv = saved_argv


def _find_model(path: Path, env_id: str) -> tuple[Path, Path | None]:
    """
    Resolve a model argument: a ``.zip`` file, or an rl_zoo3 run folder (``logs/<algo>/<env>_<n>``).

    :param path: the path given
    :param env_id: the environment id (the zoo names the final model ``<env_id>.zip``)
    :return: the model file and the VecNormalize statistics file, if any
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


def robustness(argv: Sequence[str]) -> None:
    """
    ``sb3-robust robustness``: evaluate trained models over a mass grid (and a mass × action-noise grid).

    :param argv: command-line arguments (see ``--help``)
    """
    import gymnasium as gym
    import rl_zoo3.utils
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from sb3_robust.evaluation import (
        DEFAULT_MASS_SCALES,
        evaluate_robustness,
        format_table,
        robustness_summary,
        summarize,
        write_report,
    )
    from sb3_robust.zoo import register_zoo

    register_zoo()
    parser = argparse.ArgumentParser(
        prog="sb3-robust robustness",
        description="Evaluate trained models over a body-mass grid and a mass x action-noise grid; write CSVs and PNGs.",
    )
    parser.add_argument("--env", required=True, help="Gymnasium MuJoCo environment id, e.g. Hopper-v5")
    parser.add_argument(
        "--model",
        action="append",
        required=True,
        metavar="[NAME:]ALGO=PATH",
        help="a trained model: algorithm name (ar_ddpg, td3, sac, ddpg, ...) and a .zip or an rl_zoo3 run folder; "
        "repeat for several models",
    )
    parser.add_argument("--masses", type=float, nargs="+", default=list(DEFAULT_MASS_SCALES), help="relative masses")
    parser.add_argument("--noise", type=float, nargs="+", default=[0.0], help="action-perturbation probabilities p")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per mass (1-D sweep)")
    parser.add_argument("--noise-episodes", type=int, default=10, help="episodes per mass × noise cell")
    parser.add_argument("--bodies", type=str, nargs="+", default=None, help="scale only these bodies (default: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=str, default="robustness", help="output folder for the CSVs and PNGs")
    args = parser.parse_args(list(argv))

    models, stats = {}, {}
    for spec in args.model:
        if "=" not in spec:
            parser.error(f"--model must be [NAME:]ALGO=PATH, got {spec!r}")
        head, path = spec.split("=", 1)
        name, _, algo = head.rpartition(":")
        name = name or algo
        if algo not in rl_zoo3.utils.ALGOS:
            parser.error(f"unknown algorithm {algo!r} in --model; choose from {sorted(rl_zoo3.utils.ALGOS)}")
        if name in models:
            parser.error(f"two models are named {name!r}: name them NAME:ALGO=PATH")
        try:
            model_file, stats_file = _find_model(Path(path), args.env)
        except FileNotFoundError as error:
            parser.error(f"--model {spec}: {error}")
        models[name] = rl_zoo3.utils.ALGOS[algo].load(model_file, device="cpu")
        if stats_file is not None:
            vec_normalize = VecNormalize.load(str(stats_file), DummyVecEnv([lambda: gym.make(args.env)]))
            vec_normalize.training = False
            stats[name] = vec_normalize

    df = evaluate_robustness(
        models,
        args.env,
        mass_scales=args.masses,
        noise_probs=args.noise,
        n_episodes=args.episodes,
        noise_n_episodes=args.noise_episodes,
        body_names=args.bodies,
        seed=args.seed,
        vec_normalize=stats or None,
        progress_bar=True,
    )
    print(format_table(summarize(df)))
    if 0.0 in args.noise:
        print(format_table(robustness_summary(df)))
    paths = write_report(df, args.out)
    for kind, file in paths.items():
        print(f"{kind}: {file}")


def main(argv: Sequence[str] | None = None) -> None:
    """
    Entry point of the ``sb3-robust`` console script.

    :param argv: arguments (default: ``sys.argv[1:]``)
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(USAGE)
        sys.exit(0 if args else 2)
    command, rest = args[0], args[1:]
    # Importing sb3_robust registers its Gymnasium environments (DoubleIntegrator-v0, ...)
    import sb3_robust  # noqa: F401

    os.environ.setdefault("MPLBACKEND", "Agg")
    if command == "train":
        _run_zoo("train", _with_default_config(rest))
    elif command == "tune":
        flags = rest if ("-optimize" in rest or "--optimize-hyperparameters" in rest) else [*rest, "-optimize"]
        _run_zoo("train", _with_default_config(flags))
    elif command == "enjoy":
        _run_zoo("enjoy", rest)
    elif command == "robustness":
        robustness(rest)
    else:
        print(f"unknown command {command!r}\n{USAGE}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
