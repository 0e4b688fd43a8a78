"""
The ``sb3-robust`` command line: rl_zoo3's ``train`` and ``enjoy`` with the sb3_robust algorithms and configs,
``tune`` (``train -optimize``), and ``robustness`` (mass and action-noise grid evaluation of trained models).

Examples::

    sb3-robust train --algo ar_ddpg --env Hopper-v5            # uses zoo_configs/ar_ddpg.yml
    sb3-robust tune --algo ar_ddpg --env Pendulum-v1 --n-trials 20 --storage study.log
    sb3-robust enjoy --algo ar_ddpg --env Hopper-v5 -f logs/
    sb3-robust robustness --env Hopper-v5 --model ar_ddpg=logs/ar_ddpg/Hopper-v5_1 --model td3=td3_hopper.zip

Nothing heavy (torch, SB3, rl_zoo3) is imported before a command runs: ``sb3-robust --help`` answers at once.
"""

from __future__ import annotations

import argparse
import os
import sys
import types
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

PROG = "sb3-robust"

#: command → (one line for ``sb3-robust --help``, the description of ``sb3-robust COMMAND --help``)
COMMANDS: dict[str, tuple[str, str]] = {
    "train": (
        "train an agent (rl_zoo3's train, our configs by default)",
        "Train an agent with rl_zoo3's train script, the sb3_robust algorithms registered (--algo ar_ddpg) and "
        "zoo_configs/<algo>.yml as the default config (-conf for your own). A warm-up (learning_starts) from the "
        "config that the budget -n would not pass is scaled to 10% of the budget, with a warning.",
    ),
    "tune": (
        "tune hyperparameters with optuna (train -optimize)",
        "Tune hyperparameters with optuna: rl_zoo3's train script with -optimize (added if missing), the "
        "sb3_robust samplers and zoo_configs/<algo>.yml as the default config. Each trial trains for -n steps; a "
        "warm-up (learning_starts) from the config that a trial would not pass is scaled to 10% of it.",
    ),
    "enjoy": (
        "replay a trained agent (rl_zoo3's enjoy)",
        "Replay a trained agent with rl_zoo3's enjoy script, the sb3_robust algorithms registered.",
    ),
    "robustness": (
        "evaluate models over a mass x action-noise grid",
        "Evaluate trained models over a body-mass grid and a mass x action-noise grid of a MuJoCo environment; "
        "print the tables and write CSVs and PNGs to --out.",
    ),
}


class _DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's ``ArgumentDefaultsHelpFormatter``, without ``(default: None)`` and on required options."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.required or action.default is None:
            return action.help
        return super()._get_help_string(action)


def _main_parser() -> argparse.ArgumentParser:
    """The top-level parser: it lists the commands, one line each (each command parses its own arguments)."""
    from sb3_robust import __version__

    width = max(map(len, COMMANDS)) + 2
    commands = "\n".join(f"  {name:<{width}}{summary}" for name, (summary, _) in COMMANDS.items())
    parser = argparse.ArgumentParser(
        prog=PROG,
        usage="%(prog)s [-h] [--version] COMMAND [ARGS ...]",
        description="Robust RL algorithms for Stable-Baselines3, trained, tuned and evaluated through the RL Zoo.",
        epilog=f"commands:\n{commands}\n\nRun '{PROG} COMMAND --help' for the options of a command.",
        # the command table as written: one line per command
        formatter_class=argparse.RawDescriptionHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return parser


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


@contextmanager
def _our_parser(module: types.ModuleType, command: str) -> Iterator[None]:
    """
    Make the parser that an rl_zoo3 script builds ours: prog ``sb3-robust COMMAND``, our description, and the
    defaults shown in ``--help``.

    Upstream code this depends on (rl_zoo3 2.9.2): ``train()`` in rl_zoo3/train.py and ``enjoy()`` in
    rl_zoo3/enjoy.py each build their parser as ``parser = argparse.ArgumentParser()``, looking ``argparse`` up in
    their module's namespace (``import argparse``). For the duration of the call that name is replaced by a copy
    of the argparse module whose ``ArgumentParser`` fills in our settings; nothing else changes.
    ``tests/test_zoo.py::test_zoo_scripts_build_a_bare_parser`` fails if upstream stops building it that way.

    :param module: ``rl_zoo3.train`` or ``rl_zoo3.enjoy``
    :param command: the ``sb3-robust`` command, a key of :data:`COMMANDS`
    """

    def argument_parser(*args: Any, **kwargs: Any) -> argparse.ArgumentParser:
        kwargs.setdefault("prog", f"{PROG} {command}")
        kwargs.setdefault("description", COMMANDS[command][1])
        kwargs.setdefault("formatter_class", _DefaultsHelpFormatter)
        return argparse.ArgumentParser(*args, **kwargs)

    original = module.argparse
    module.argparse = types.SimpleNamespace(**{**vars(argparse), "ArgumentParser": argument_parser})
    try:
        yield
    finally:
        module.argparse = original


def _run_zoo(script: str, argv: list[str], command: str | None = None) -> None:
    """
    Run an rl_zoo3 script (``train`` or ``enjoy``) with our algorithms registered.

    :param script: ``"train"`` or ``"enjoy"``
    :param argv: its arguments
    :param command: the ``sb3-robust`` command that runs it, for the help and the error messages (default: ``script``)
    """
    from sb3_robust.zoo import register_zoo

    register_zoo()
    import rl_zoo3.enjoy
    import rl_zoo3.train

    command = command or script
    module = {"train": rl_zoo3.train, "enjoy": rl_zoo3.enjoy}[script]
    function = {"train": rl_zoo3.train.train, "enjoy": rl_zoo3.enjoy.enjoy}[script]
    saved_argv = sys.argv
    sys.argv = [f"{PROG} {command}", *argv]
    try:
        with _our_parser(module, command):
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


def _one_line(error: BaseException) -> str:
    """An exception's message on one line (for ``parser.error``)."""
    return " ".join(str(error).split())


def _robustness_parser() -> argparse.ArgumentParser:
    """
    The parser of ``sb3-robust robustness``. It imports nothing heavy (``--help`` answers at once): the default mass
    grid, :data:`sb3_robust.evaluation.grid.DEFAULT_MASS_SCALES`, is filled in after parsing.
    """
    parser = argparse.ArgumentParser(
        prog=f"{PROG} robustness",
        description=COMMANDS["robustness"][1],
        formatter_class=_DefaultsHelpFormatter,
    )
    parser.add_argument("--env", required=True, help="Gymnasium id of a MuJoCo environment, e.g. Hopper-v5")
    parser.add_argument(
        "--model",
        action="append",
        required=True,
        metavar="[NAME:]ALGO=PATH",
        help="a trained model: algorithm name (ar_ddpg, td3, sac, ddpg, ...) and a .zip or an rl_zoo3 run folder; "
        "repeat for several models",
    )
    parser.add_argument(
        "--masses",
        type=float,
        nargs="+",
        default=None,
        help="relative masses, each > 0 (default: the protocol's 21 masses 0.5, 0.55, ..., 1.0, 1.1, ..., 2.0)",
    )
    parser.add_argument("--noise", type=float, nargs="+", default=[0.0], help="action-perturbation probabilities p in [0, 1]")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per mass with p = 0 (the mass sweep)")
    parser.add_argument("--noise-episodes", type=int, default=10, help="episodes per (mass, p) cell with p > 0")
    parser.add_argument("--bodies", type=str, nargs="+", default=None, help="scale only these bodies (default: all)")
    parser.add_argument("--seed", type=int, default=0, help="seed of episode 0 (episode i uses seed + i)")
    parser.add_argument("--out", type=str, default="robustness", help="output folder for the CSVs and PNGs")
    return parser


def _check_grid(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """
    Check the grid and the episode counts; a bad value is a one-line parser error.

    :param parser: the ``robustness`` parser
    :param args: its parsed arguments (``masses`` and ``noise`` become tuples of floats)
    """
    from sb3_robust.common.checks import check_float_sequence, check_int, check_seed

    try:
        args.masses = check_float_sequence("--masses", args.masses, low=0.0, low_open=True, unique=True)
        args.noise = check_float_sequence("--noise", args.noise, low=0.0, high=1.0, unique=True)
        check_int("--episodes", args.episodes, low=1)
        check_int("--noise-episodes", args.noise_episodes, low=1)
        check_seed("--seed", args.seed)
    except (TypeError, ValueError) as error:
        parser.error(_one_line(error))


def _parse_models(parser: argparse.ArgumentParser, specs: list[str], env_id: str) -> dict[str, tuple[str, Path, Path | None]]:
    """
    Resolve the ``--model`` arguments, without loading anything; a bad one is a one-line parser error.

    :param parser: the ``robustness`` parser
    :param specs: the ``--model`` values, ``[NAME:]ALGO=PATH``
    :param env_id: the ``--env`` value (names the model file of a run folder)
    :return: name → (algorithm, model file, VecNormalize statistics file or None)
    """
    import rl_zoo3.utils

    models: dict[str, tuple[str, Path, Path | None]] = {}
    for spec in specs:
        if "=" not in spec:
            parser.error(f"--model must be [NAME:]ALGO=PATH, got {spec!r}")
        head, path = spec.split("=", 1)
        name, _, algo = head.rpartition(":")
        name = name or algo
        if algo not in rl_zoo3.utils.ALGOS:
            parser.error(f"unknown algorithm {algo!r} in --model; choose from {sorted(rl_zoo3.utils.ALGOS)}")
        if name in models:
            parser.error(f"--model: two models are named {name!r}; name them NAME:ALGO=PATH")
        try:
            model_file, stats_file = _find_model(Path(path), env_id)
        except FileNotFoundError as error:
            parser.error(f"--model {spec}: {error}")
        models[name] = (algo, model_file, stats_file)
    return models


def _check_env(parser: argparse.ArgumentParser, env_id: str, body_names: list[str] | None) -> None:
    """
    Build the environment and wrap it in the mass shift, as the evaluation will
    (:func:`sb3_robust.evaluation.check_mass_env`); a failure is a one-line parser error.

    :param parser: the ``robustness`` parser
    :param env_id: the ``--env`` value
    :param body_names: the ``--bodies`` value
    """
    import gymnasium as gym

    from sb3_robust.evaluation import check_mass_env

    try:
        check_mass_env(env_id, body_names=body_names)
    except (gym.error.Error, ImportError) as error:
        parser.error(f"--env {env_id}: cannot make it ({type(error).__name__}: {_one_line(error)})")
    except TypeError as error:
        # not a MuJoCo env: MassShiftWrapper scales env.unwrapped.model.body_mass
        parser.error(f"--env: {_one_line(error)}")
    except ValueError as error:
        # an unknown body, or an env that already shifts its masses
        parser.error(f"--env/--bodies: {_one_line(error)}")


def robustness(argv: Sequence[str]) -> None:
    """
    ``sb3-robust robustness``: evaluate trained models over a mass grid (and a mass × action-noise grid).

    Every argument is checked (the grid, the models' paths, the environment, which must be MuJoCo, and the
    output folder) before any model is loaded: a mistake is a one-line error, not a traceback after a long run.

    :param argv: command-line arguments (see ``--help``)
    """
    parser = _robustness_parser()
    args = parser.parse_args(list(argv))
    if args.masses is None:
        from sb3_robust.evaluation import DEFAULT_MASS_SCALES

        args.masses = list(DEFAULT_MASS_SCALES)
    _check_grid(parser, args)

    from sb3_robust.zoo import register_zoo

    register_zoo()  # the --model algorithms: ours and the zoo's
    specs = _parse_models(parser, args.model, args.env)
    _check_env(parser, args.env, args.bodies)

    from sb3_robust.common.checks import check_output_dir

    try:
        out = check_output_dir("--out", args.out)
    except (TypeError, ValueError) as error:
        parser.error(_one_line(error))

    import gymnasium as gym
    import rl_zoo3.utils
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from sb3_robust.evaluation import evaluate_robustness, format_table, robustness_summary, summarize, write_report

    models, stats = {}, {}
    for name, (algo, model_file, stats_file) in specs.items():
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
    paths = write_report(df, out, env_id=args.env)
    for kind, file in paths.items():
        print(f"{kind}: {file}")


def main(argv: Sequence[str] | None = None) -> None:
    """
    Entry point of the ``sb3-robust`` console script.

    :param argv: arguments (default: ``sys.argv[1:]``)
    """
    args = list(sys.argv[1:] if argv is None else argv)
    parser = _main_parser()
    if not args or args[0].startswith("-"):
        parser.parse_args(args)  # --help and --version exit here, an unknown option is an error
        parser.error("a command is required")
    command, rest = args[0], args[1:]
    if command not in COMMANDS:
        parser.error(f"unknown command {command!r} (choose from {', '.join(COMMANDS)})")
    # Importing sb3_robust (done above, for its version) registers its Gymnasium environments (DoubleIntegrator-v0)
    os.environ.setdefault("MPLBACKEND", "Agg")
    if command == "train":
        _run_zoo("train", _with_default_config(rest))
    elif command == "tune":
        flags = rest if ("-optimize" in rest or "--optimize-hyperparameters" in rest) else [*rest, "-optimize"]
        _run_zoo("train", _with_default_config(flags), command="tune")
    elif command == "enjoy":
        _run_zoo("enjoy", rest)
    else:
        robustness(rest)


if __name__ == "__main__":
    main()
