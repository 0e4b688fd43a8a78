"""
The ``sb3-robust`` command line: rl_zoo3's ``train`` and ``enjoy`` with the sb3_robust algorithms and configs,
``tune`` (``train -optimize``), and ``robustness`` (parameter grids, action noise and observation attacks on
trained models).

Examples::

    sb3-robust train --algo ar_ddpg --env Hopper-v5            # uses zoo_configs/ar_ddpg.yml
    sb3-robust tune --algo ar_ddpg --env Pendulum-v1 --n-trials 20 --storage study.log
    sb3-robust enjoy --algo ar_ddpg --env Hopper-v5 -f logs/
    sb3-robust robustness --env Hopper-v5 --model ar_ddpg=logs/ar_ddpg/Hopper-v5_1 --model td3=td3_hopper.zip \\
        --param body_mass=0.5:2:7 --obs-attack random,pgd --eps 0.01,0.05

Nothing heavy (torch, SB3, rl_zoo3) is imported before a command runs: ``sb3-robust --help`` answers at once.
"""

from __future__ import annotations

import argparse
import os
import sys
import types
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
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
        "evaluate models over parameter grids, action noise and observation attacks",
        "Evaluate trained models over physical-parameter grids x action perturbations and under observation attacks, "
        "with an optional worst-case search; write CSVs, PNGs and a summary to --out.",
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
