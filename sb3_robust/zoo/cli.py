"""
The ``sb3-robust`` command line: rl_zoo3's ``train`` and ``enjoy`` with the sb3_robust algorithms and configs,
``tune`` (``train -optimize``), and ``robustness`` (parameter grids, action noise and observation attacks on
trained models).

Examples::

    sb3-robust train --algo ar_ddpg --env Hopper-v5            # uses zoo_configs/ar_ddpg.yml
    sb3-robust train --algo ar_ddpg --env Hopper-v5 --save-freq 50000     # resumable checkpoints
    sb3-robust train --algo ar_ddpg --env Hopper-v5 --save-freq 50000 --resume logs/ar_ddpg/Hopper-v5_1
    sb3-robust tune --algo ar_ddpg --env Pendulum-v1 --n-trials 20 --n-workers 2
    sb3-robust tune --algo ar_ddpg --env Pendulum-v1 --n-trials 50 --storage postgresql://user:pw@host/db
    sb3-robust enjoy --algo ar_ddpg --env Hopper-v5 -f logs/
    sb3-robust robustness --env Hopper-v5 --model ar_ddpg=logs/ar_ddpg/Hopper-v5_1 --model td3=td3_hopper.zip \\
        --param body_mass=0.5:2:7 --obs-attack random,pgd --eps 0.01,0.05

Nothing heavy (torch, SB3, rl_zoo3, optuna) is imported before a command runs: ``sb3-robust --help`` and each
command's ``--help`` answer at once (the zoo commands' help is built from a record of rl_zoo3's options,
:mod:`sb3_robust.zoo.zoo_options`). ``train`` imports neither :mod:`sb3_robust.zoo.tuning` nor
:mod:`sb3_robust.zoo.optuna_compat` (rl_zoo3's ``ExperimentManager`` imports optuna itself). Every command uses
one torch thread unless ``--num-threads`` says otherwise (:data:`~sb3_robust.zoo.parsers.NUM_THREADS_HELP` says why).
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

from sb3_robust.zoo.parsers import DEFAULT_NUM_THREADS, NUM_THREADS_HELP, DefaultsHelpFormatter, OneLineParser

PROG = "sb3-robust"

#: command → (one line for ``sb3-robust --help``, the description of ``sb3-robust COMMAND --help``)
COMMANDS: dict[str, tuple[str, str]] = {
    "train": (
        "train an agent (rl_zoo3's train, our configs by default)",
        "Train an agent with rl_zoo3's train script, the sb3_robust algorithms registered (--algo ar_ddpg) and "
        "zoo_configs/<algo>.yml as the default config (-conf for your own). A warm-up (learning_starts) from the "
        "config that the budget -n would not pass is scaled to 10% of the budget, with a warning. --save-freq N "
        "writes a resumable checkpoint every N steps; after a crash, the same command with --resume RUN_FOLDER "
        "continues from the last one. A divergence guard stops the run when a loss or an input becomes non-finite.",
    ),
    "tune": (
        "tune hyperparameters with optuna (train -optimize)",
        "Tune hyperparameters with optuna: rl_zoo3's train script with -optimize (added if missing), the "
        "sb3_robust samplers and zoo_configs/<algo>.yml as the default config. Each trial trains for -n steps; a "
        "warm-up (learning_starts) from the config that a trial would not pass is scaled to 10% of it. The study "
        "is kept in <log folder>/<algo>/optuna.log (or --storage, e.g. postgresql://...) under the name "
        "<algo>_<env> (or --study-name): rerunning a command resumes it. --n-trials is the study's total of "
        "finished trials. A trial whose worker died is failed and retried; a diverging trial is pruned. A report "
        "(best trial, table, plots) is written to <log folder>/<algo>/report_<study>/.",
    ),
    "enjoy": (
        "replay a trained agent (rl_zoo3's enjoy)",
        "Replay a trained agent with rl_zoo3's enjoy script, the sb3_robust algorithms registered.",
    ),
    "robustness": (
        "evaluate models over parameter grids, action noise and observation attacks",
        "Evaluate trained models over physical-parameter grids x action perturbations and under observation attacks, "
        "with an optional worst-case search; write CSVs, PNGs and a summary to --out.",
    ),
    "benchmark": (
        "run a study spec once across workers and machines, and report it",
        "Run a study spec (contenders x envs x seeds, trained then evaluated) as one optuna trial per cell; "
        "'benchmark report SPEC' writes its report. See 'sb3-robust benchmark --help'.",
    ),
}


def _main_parser() -> argparse.ArgumentParser:
    """The top-level parser: it lists the commands, one line each (each command parses its own arguments)."""
    from sb3_robust import __version__

    width = max(map(len, COMMANDS)) + 2
    commands = "\n".join(f"  {name:<{width}}{summary}" for name, (summary, _) in COMMANDS.items())
    parser = OneLineParser(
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


def _tune_options(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """
    Split off the ``tune`` options that rl_zoo3 does not have.

    :param argv: the ``tune`` arguments
    :return: our options, and the rest for rl_zoo3
    """
    parser = OneLineParser(prog=f"{PROG} tune", add_help=False, allow_abbrev=False)
    parser.add_argument("--n-workers", type=int, default=1)
    parser.add_argument("--worker-index", type=int, default=None)
    parser.add_argument("--heartbeat-interval", type=int, default=60)
    parser.add_argument("--grace-period", type=int, default=None)
    parser.add_argument("--max-retry", type=int, default=3)
    parser.add_argument("--no-divergence-guard", action="store_true")
    return parser.parse_known_args(argv)


def _train_options(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """
    Split off the ``train`` options that rl_zoo3 does not have.

    :param argv: the ``train`` arguments
    :return: our options, and the rest for rl_zoo3
    """
    parser = OneLineParser(prog=f"{PROG} train", add_help=False, allow_abbrev=False)
    parser.add_argument("--resume", default=None)
    parser.add_argument("--keep-checkpoints", type=int, default=2)
    parser.add_argument("--no-divergence-guard", action="store_true")
    parser.add_argument("--seeds", type=int, nargs="+", default=None)
    return parser.parse_known_args(argv)


#: the help of our own options, added to rl_zoo3's parser so that ``--help`` lists them
_OWN_OPTIONS: dict[str, list[tuple[tuple[str, ...], dict[str, Any]]]] = {
    "train": [
        (
            ("--resume",),
            {
                "metavar": "RUN_FOLDER",
                "help": "continue the run in RUN_FOLDER from its last --save-freq "
                "checkpoint (same step counter, same replay buffer); repeat the run's command with it",
            },
        ),
        (("--keep-checkpoints",), {"type": int, "default": 2, "help": "how many --save-freq checkpoints to keep"}),
        (("--no-divergence-guard",), {"action": "store_true", "help": "do not stop on a non-finite loss or input"}),
        (
            ("--seeds",),
            {
                "type": int,
                "nargs": "+",
                "metavar": "SEED",
                "help": "train one agent per seed in this process, on stacked networks (sb3_robust.MultiSeed: ddpg, "
                "td3, dqn, ar_ddpg, robust_dqn); each agent's model is saved in <run>/seed_<SEED>/",
            },
        ),
    ],
    "tune": [
        (
            ("--n-workers",),
            {
                "type": int,
                "default": 1,
                "help": "worker processes on this machine, each with its own sampler seed, on one study",
            },
        ),
        (("--heartbeat-interval",), {"type": int, "default": 60, "help": "seconds between heartbeats of a running trial"}),
        (
            ("--grace-period",),
            {
                "type": int,
                "default": None,
                "help": "seconds without a heartbeat after which a "
                "trial is failed and retried (default: 3 heartbeats; a worker that died on this "
                "machine is noticed at once with the embedded storage)",
            },
        ),
        (("--max-retry",), {"type": int, "default": 3, "help": "how many times a trial whose worker died is retried"}),
        (("--no-divergence-guard",), {"action": "store_true", "help": "do not prune trials on a non-finite loss or input"}),
    ],
}


def _peek(argv: list[str], *options: tuple[tuple[str, ...], dict[str, Any]]) -> argparse.Namespace:
    """
    Read a few rl_zoo3 options from ``argv`` without consuming them (rl_zoo3's parser reads them again).

    :param argv: the arguments
    :param options: ``(flags, settings)`` of each option, as ``add_argument`` takes them
    :return: their values
    """
    parser = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    for flags, settings in options:
        parser.add_argument(*flags, **settings)
    known, _ = parser.parse_known_args(argv)
    return known


_ALGO = (("--algo",), {"default": "ppo"})
_ENV = (("--env",), {"default": "CartPole-v1"})


def _env_name(env_id: str) -> str:
    """The name rl_zoo3 gives an env's files and run folders (``/`` replaced by ``-``)."""
    from huggingface_sb3 import EnvironmentName

    return str(EnvironmentName(env_id))


def _check_budget(argv: list[str]) -> None:
    """
    ``-n`` must be at least 1: rl_zoo3 reads ``-n`` <= 0 as "not given" and trains the config's whole budget.

    :param argv: the ``train``/``tune`` arguments
    :raises UsageError: for ``-n`` <= 0
    """
    from sb3_robust.zoo import UsageError

    value = _peek(argv, (("-n", "--n-timesteps"), {"default": None})).n_timesteps
    try:
        number = int(value) if value is not None else None
    except ValueError:
        return  # rl_zoo3's parser reports it
    if number is not None and number < 1:
        raise UsageError(f"argument -n/--n-timesteps: must be >= 1, got {number}")


def _check_params(argv: list[str]) -> None:
    """
    Check that every ``-params`` item is ``KEY:VALUE`` with a value that evaluates (rl_zoo3 evaluates it while it
    parses the arguments, where an error is a traceback).

    :param argv: the ``train``/``tune`` arguments
    :raises UsageError: naming the item
    """
    from sb3_robust.zoo import UsageError

    items = _peek(argv, (("-params", "--hyperparams"), {"nargs": "+", "default": None})).hyperparams
    if not items:
        return
    import rl_zoo3.utils

    for item in items:
        key, colon, value = item.partition(":")
        if not colon or not key.isidentifier():
            raise UsageError(f"argument -params: expected KEY:VALUE (e.g. alpha:0.1), got {item!r}")
        try:
            # the same evaluation as rl_zoo3's StoreDict (rl_zoo3/utils.py, 2.9.2), in the same namespace
            eval(value, dict(vars(rl_zoo3.utils)))
        except Exception as error:
            raise UsageError(
                f"argument -params: {key}: the value {value!r} is not a Python value ({type(error).__name__}: {error})"
            ) from None


def _check_model_file(path: str, algo: str, flag: str) -> None:
    """
    Check a model file given to ``train`` (``-i``, or the model of a ``--resume`` checkpoint) before rl_zoo3 loads it.

    :param path: the file
    :param algo: ``--algo``
    :param flag: the argument, for the message
    :raises UsageError: for a missing file, a file that is not a model, or a model of another algorithm
    """
    from sb3_robust.common.files import check_model_file
    from sb3_robust.zoo import UsageError, register_zoo

    if not os.path.isfile(path):
        raise UsageError(f"argument {flag}: no file {path!r}")
    if not path.endswith(".zip"):
        raise UsageError(f"argument {flag}: expected a model .zip file, got {path!r}")
    register_zoo()
    from rl_zoo3.utils import ALGOS

    if algo not in ALGOS:
        return  # rl_zoo3's parser reports --algo
    try:
        check_model_file(path, ALGOS[algo])
    except ValueError as error:  # ModelFileError
        raise UsageError(f"argument {flag}: {error}") from None


def _finished_run(argv: list[str], run: str) -> Path | None:
    """
    The final model of the run in folder ``run`` (or of the run whose checkpoint ``run`` is), if it has finished.

    :param argv: the other ``train`` arguments (for ``--env``)
    :param run: ``--resume``
    :return: the final model, ``None`` while the run has not finished
    """
    from sb3_robust.common.checkpoints import STATE_FILE

    folder = Path(run)
    if (folder / STATE_FILE).is_file() and folder.parent.name == "checkpoints":
        folder = folder.parent.parent  # a checkpoint: its run folder
    elif folder.name == "checkpoints":
        folder = folder.parent
    name = _env_name(_peek(argv, _ENV).env)
    finals = [folder / f"{name}.zip", folder / f"{name}_seeds.zip"]  # one model, or a --seeds run's agents
    return next((final for final in finals if final.is_file()), None)


def _resume_argv(argv: list[str], run: str) -> list[str]:
    """
    The ``train`` arguments that resume the run in folder ``run``: ``-i`` its newest checkpoint's model.

    :param argv: the other ``train`` arguments
    :param run: ``--resume``
    :return: the arguments for rl_zoo3
    :raises UsageError: for a folder with no checkpoint, a checkpoint of another algorithm or missing a part it
        needs (the model, the replay buffer, the VecNormalize statistics), or ``-i`` given too
    """
    from sb3_robust.common.checkpoints import MODEL_FILE, check_checkpoint, latest_checkpoint, read_checkpoint_state
    from sb3_robust.zoo import UsageError

    known = _peek(argv, _ALGO, (("-i", "--trained-agent"), {"default": ""}))
    if known.trained_agent:
        raise UsageError("argument --resume: it cannot be used with -i/--trained-agent (it sets it)")
    try:
        checkpoint = latest_checkpoint(run)
        state = read_checkpoint_state(checkpoint)
    except (FileNotFoundError, ValueError) as error:
        raise UsageError(f"argument --resume: {error}") from None
    from sb3_robust.zoo import register_zoo

    register_zoo()
    from rl_zoo3.utils import ALGOS

    algo = ALGOS.get(known.algo)
    saved = state.get("algorithm", "")
    if algo is not None and saved and saved.rsplit(".", 1)[-1] != algo.__qualname__:
        raise UsageError(
            f"argument --resume: the checkpoint {str(checkpoint)!r} is of {saved.rsplit('.', 1)[-1]}, not of "
            f"--algo {known.algo} ({algo.__qualname__})"
        )
    try:
        check_checkpoint(checkpoint)
    except ValueError as error:
        raise UsageError(f"argument --resume: {error}") from None
    if "seeds" not in state:  # a --seeds run's model.zip holds every agent's model (MultiSeed.load reads it)
        _check_model_file(str(checkpoint / MODEL_FILE), known.algo, "--resume")
    return [*argv, "-i", str(checkpoint / MODEL_FILE)]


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


class _ZooParser(OneLineParser):
    """The parser of a zoo command: rl_zoo3's ``--num-threads`` gets our default (one thread) and help."""

    def add_argument(self, *args: Any, **kwargs: Any) -> argparse.Action:
        """
        ``ArgumentParser.add_argument``; rl_zoo3's ``--num-threads`` (default -1: torch's) defaults to one thread.

        :param args: the flags
        :param kwargs: the settings
        :return: the action
        """
        if "--num-threads" in args:
            # rl_zoo3's train()/enjoy() call th.set_num_threads(args.num_threads) when it is > 0 (rl_zoo3 2.9.2)
            kwargs.update(default=DEFAULT_NUM_THREADS, help=NUM_THREADS_HELP)
        return super().add_argument(*args, **kwargs)


def _zoo_parser(command: str, *args: Any, **kwargs: Any) -> argparse.ArgumentParser:
    """
    The parser of the zoo command ``command``: prog ``sb3-robust COMMAND``, our description, the defaults shown
    in ``--help``, one torch thread by default, and our own options in a group of their own.

    :param command: the ``sb3-robust`` command, a key of :data:`COMMANDS`
    :param args: ``ArgumentParser``'s arguments
    :param kwargs: ``ArgumentParser``'s keyword arguments
    :return: the parser (rl_zoo3 adds its options to it)
    """
    kwargs.setdefault("prog", f"{PROG} {command}")
    kwargs.setdefault("description", COMMANDS[command][1])
    kwargs.setdefault("formatter_class", DefaultsHelpFormatter)
    parser = _ZooParser(*args, **kwargs)
    group = parser.add_argument_group(f"{PROG} options")
    for flags, settings in _OWN_OPTIONS.get(command, []):
        group.add_argument(*flags, **settings)
    return parser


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
        return _zoo_parser(command, *args, **kwargs)

    namespace = vars(module)
    original = namespace["argparse"]
    namespace["argparse"] = types.SimpleNamespace(**{**vars(argparse), "ArgumentParser": argument_parser})
    try:
        yield
    finally:
        namespace["argparse"] = original


def _run_zoo(script: str, argv: list[str], command: str | None = None) -> None:
    """
    Run an rl_zoo3 script (``train`` or ``enjoy``) with our algorithms registered.

    :param script: ``"train"`` or ``"enjoy"``
    :param argv: its arguments
    :param command: the ``sb3-robust`` command that runs it, for the help and the error messages (default: ``script``)
    """
    command = command or script
    if _asks_help(argv):
        _recorded_help(script, argv, command)  # exits with the help where the record fits the installed rl_zoo3
    from sb3_robust.zoo import register_zoo

    register_zoo()
    import rl_zoo3.enjoy
    import rl_zoo3.train

    module = {"train": rl_zoo3.train, "enjoy": rl_zoo3.enjoy}[script]
    function = {"train": rl_zoo3.train.train, "enjoy": rl_zoo3.enjoy.enjoy}[script]
    saved_argv = sys.argv
    sys.argv = [f"{PROG} {command}", *argv]
    try:
        with _our_parser(module, command):
            function()
    finally:
        sys.argv = saved_argv


def _asks_help(argv: list[str]) -> bool:
    """Whether the arguments ask for the help (``-h`` or ``--help``)."""
    return "-h" in argv or "--help" in argv


def _recorded_help(script: str, argv: list[str], command: str) -> None:
    """
    Print the help of a zoo command from the record of rl_zoo3's options (:mod:`sb3_robust.zoo.zoo_options`),
    without importing rl_zoo3, and exit; return (to rl_zoo3's own parser) where the record does not fit the
    installed rl_zoo3 or the arguments do not ask for the help after all.

    :param script: ``"train"`` or ``"enjoy"``
    :param argv: its arguments (``-h`` or ``--help`` among them)
    :param command: the ``sb3-robust`` command
    """
    from sb3_robust.zoo import zoo_options

    if not zoo_options.record_available():
        return
    parser = _zoo_parser(command)
    zoo_options.add_recorded_options(parser, script)
    saved_argv = sys.argv
    sys.argv = [f"{PROG} {command}", *argv]
    try:
        parser.parse_args(argv)  # --help prints and exits here; a bad value exits with rl_zoo3's own message
    finally:
        sys.argv = saved_argv


def robustness(argv: Sequence[str]) -> None:
    """
    ``sb3-robust robustness`` (in :mod:`sb3_robust.zoo.robustness`): evaluate trained models over parameter grids,
    action perturbations and observation attacks, with an optional worst-case search.

    :param argv: command-line arguments (see ``--help``)
    """
    from sb3_robust.zoo.robustness import robustness as run

    run(argv)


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
    from sb3_robust.zoo import UsageError

    try:
        if command == "train":
            _train(rest)
        elif command == "tune":
            _tune(rest)
        elif command == "benchmark":
            from sb3_robust.benchmark.cli import main as benchmark

            benchmark(rest)
        else:
            _other(command, rest)
    except UsageError as error:
        print(f"{PROG} {command}: error: {error}", file=sys.stderr)
        sys.exit(2)


def _train(argv: list[str]) -> None:
    """
    ``sb3-robust train``: rl_zoo3's train with our options (``--resume``, ``--keep-checkpoints``,
    ``--no-divergence-guard``).

    :param argv: the arguments
    """
    if _asks_help(argv):
        _run_zoo("train", argv)  # before anything heavy is imported
        return
    from sb3_robust.zoo import UsageError
    from sb3_robust.zoo.experiment import RunOptions, run_options

    ours, rest = _train_options(argv)
    if ours.keep_checkpoints < 1:
        raise UsageError(f"argument --keep-checkpoints: must be >= 1, got {ours.keep_checkpoints}")
    _check_budget(rest)
    _check_params(rest)
    if ours.seeds is not None:
        _check_seeds_run(ours, rest)
    if ours.resume is not None:
        final = _finished_run(rest, ours.resume)
        if final is not None:
            # its final model is there: retraining from the last checkpoint would replace it
            print(f"{PROG} train: the run in {ours.resume!r} has finished ({str(final)!r}): nothing to resume")
            return
        rest = _resume_argv(rest, ours.resume)
    else:
        trained = _peek(rest, _ALGO, (("-i", "--trained-agent"), {"default": ""}))
        if trained.trained_agent:
            _check_model_file(trained.trained_agent, trained.algo, "-i/--trained-agent")
    run_options(
        RunOptions(divergence_guard=not ours.no_divergence_guard, keep_checkpoints=ours.keep_checkpoints, seeds=ours.seeds)
    )
    from sb3_robust.common.callbacks import DivergenceError

    try:
        _run_zoo("train", _with_default_config(rest))
    except DivergenceError as error:
        # The run stops and saves no model: the last --save-freq checkpoint is the last good state
        print(f"{PROG} train: stopped, the run diverged: {error}", file=sys.stderr)
        sys.exit(1)


def _check_seeds_run(ours: argparse.Namespace, rest: list[str]) -> None:
    """
    ``--seeds``: the seeds themselves, and the options that a stacked run does not take (yet), as usage errors.

    :param ours: our options
    :param rest: rl_zoo3's arguments
    """
    from sb3_robust.multiseed.multiseed import check_seeds
    from sb3_robust.zoo import UsageError

    try:
        check_seeds(ours.seeds)
    except (TypeError, ValueError) as error:
        raise UsageError(f"argument --seeds: {str(error).removeprefix('seeds: ')}") from None
    given = _peek(
        rest,
        (("--seed",), {"type": int, "default": None}),
        (("-i", "--trained-agent"), {"default": ""}),
    )
    refused = [
        ("--seed", given.seed is not None, "each agent's seed is one of --seeds"),
        ("-i/--trained-agent", bool(given.trained_agent), "a stacked run starts from new agents or --resume"),
    ]
    for flag, present, why in refused:
        if present:
            raise UsageError(f"argument --seeds: not with {flag} ({why})")


def _tune(argv: list[str]) -> None:
    """
    ``sb3-robust tune``: rl_zoo3's train with ``-optimize``, our storage and options; with ``--n-workers K``,
    this process creates the study, runs K worker processes on it, and writes the report when they are done.

    :param argv: the arguments
    """
    if _asks_help(argv):
        _run_zoo("train", argv, command="tune")  # before anything heavy is imported
        return
    from dataclasses import replace

    from sb3_robust.zoo.experiment import RunOptions, run_options
    from sb3_robust.zoo.tuning import TuningOptions, describe_exit, run_workers

    ours, rest = _tune_options(argv)
    _check_budget(rest)
    _check_params(rest)
    tuning = TuningOptions.from_args(ours)
    flags = rest if ("-optimize" in rest or "--optimize-hyperparameters" in rest) else [*rest, "-optimize"]
    flags = _with_default_config(flags)
    options = RunOptions(tuning=tuning, divergence_guard=not ours.no_divergence_guard)
    if tuning.n_workers == 1 or tuning.worker_index is not None:
        run_options(options)
        _run_zoo("train", flags, command="tune")
        return
    # The launcher: create the study (checking every argument once), run the workers, write the report
    run_options(replace(options, tuning=replace(tuning, mode="prepare")))
    _run_zoo("train", flags, command="tune")
    extra = ["--heartbeat-interval", str(tuning.heartbeat_interval), "--max-retry", str(tuning.max_retry)]
    if tuning.grace_period is not None:
        extra += ["--grace-period", str(tuning.grace_period)]
    if ours.no_divergence_guard:
        extra.append("--no-divergence-guard")
    codes = run_workers([*flags, *extra], tuning.n_workers)
    run_options(replace(options, tuning=replace(tuning, mode="report")))
    _run_zoo("train", flags, command="tune")
    problem = describe_exit(codes)
    if problem is not None:
        print(f"{PROG} tune: {problem}; rerun the same command to finish the study", file=sys.stderr)
        sys.exit(1)


def _other(command: str, argv: list[str]) -> None:
    """
    ``sb3-robust enjoy`` and ``sb3-robust robustness``.

    :param command: the command
    :param argv: its arguments
    """
    if command == "enjoy":
        _run_zoo("enjoy", argv if _asks_help(argv) else _enjoy_argv(argv))
    else:
        robustness(argv)


#: rl_zoo3's default ``enjoy -f``: a missing model there is downloaded from the Hugging Face hub
_HUB_FOLDER = "rl-trained-agents"


def _enjoy_argv(argv: list[str]) -> list[str]:
    """
    The ``enjoy`` arguments with the run to replay: with ``--exp-id 0`` (the default) rl_zoo3 takes the run folder
    with the highest number, which tuning (or a run that failed before its first save) may have left without a
    model; this picks the latest run folder that holds the model asked for, and checks a given ``--exp-id``.

    :param argv: the ``enjoy`` arguments
    :return: the arguments for rl_zoo3 (``--exp-id N`` added where it was 0)
    :raises UsageError: naming the folder to pass, when the run folder given (or every one) holds no such model
    """
    from sb3_robust.zoo import UsageError

    known = _peek(
        argv, _ALGO, _ENV,
        (("-f", "--folder"), {"default": _HUB_FOLDER}),
        (("--exp-id",), {"default": "0"}),
        (("--load-best",), {"action": "store_true"}),
        (("--load-checkpoint",), {"default": None}),
        (("--load-last-checkpoint",), {"action": "store_true"}),
    )  # fmt: skip
    try:
        exp_id = int(known.exp_id)
    except ValueError:
        return argv  # rl_zoo3's parser reports it
    env_name = _env_name(known.env)
    if known.load_best:
        pattern = "best_model.zip"
    elif known.load_checkpoint is not None:
        pattern = f"rl_model_{known.load_checkpoint}_steps.zip"
    elif known.load_last_checkpoint:
        pattern = "rl_model_*_steps.zip"
    else:
        pattern = f"{env_name}.zip"
    algo_folder = Path(known.folder) / known.algo
    runs = {}
    for path in algo_folder.glob(f"{env_name}_*"):
        number = path.name[len(env_name) + 1 :]
        if path.is_dir() and number.isdigit():
            runs[int(number)] = path
    holding = sorted(number for number, path in runs.items() if any(path.glob(pattern)))
    with_model = f"runs with one: --exp-id {', '.join(map(str, holding))}" if holding else "no run holds one"
    if exp_id > 0:
        run = algo_folder / f"{env_name}_{exp_id}"
        if exp_id not in holding:
            what = "holds no model" if run.is_dir() else "does not exist"
            raise UsageError(f"argument --exp-id: the run folder {str(run)!r} {what} ({pattern}; {with_model})")
        return argv
    if exp_id < 0 or (not runs and known.folder == _HUB_FOLDER):
        return argv  # a model directly in <folder>/<algo>, or one rl_zoo3 downloads
    if not holding:
        if runs:
            folders = ", ".join(path.name for _, path in sorted(runs.items()))
            found = f"none of its run folders ({folders}) holds {pattern}"
        else:
            found = f"it has no run folder {env_name}_<N>"
        raise UsageError(
            f"argument -f/--folder: no trained {known.algo} model for {known.env} in {str(algo_folder)!r}: {found}; "
            "pass -f with the log folder of a finished training run"
        )
    if holding[-1] != max(runs):
        print(f"Run folder {runs[max(runs)]} holds no {pattern}: loading run {holding[-1]} ({runs[holding[-1]]})")
    return [*argv, "--exp-id", str(holding[-1])]


if __name__ == "__main__":
    main()
