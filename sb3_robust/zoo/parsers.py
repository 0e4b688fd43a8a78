"""
The parser pieces every ``sb3-robust`` command shares: one-line errors, defaults in the help, and the torch thread
option (``--num-threads``, one thread by default). Imported by :mod:`sb3_robust.zoo.cli` and
:mod:`sb3_robust.zoo.robustness`; it imports nothing heavy.
"""

from __future__ import annotations

import argparse
from typing import NoReturn

#: torch threads the commands use on the CPU unless told otherwise (``--num-threads``)
DEFAULT_NUM_THREADS = 1

#: the help of ``--num-threads`` (train, tune, enjoy: rl_zoo3's option with our default; robustness: ours)
NUM_THREADS_HELP = (
    "torch threads on the CPU (-1: torch's default, one per core). Small networks on a CPU run fastest on one "
    "thread; more threads burn CPU time: measured 452 against 49 CPU-seconds for 1 000 Hopper steps"
)


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's ``ArgumentDefaultsHelpFormatter``, without ``(default: None)`` and on required options."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.required or action.default is None:
            return action.help
        return super()._get_help_string(action)


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (``PROG: error: MESSAGE (see PROG --help)``)."""

    def error(self, message: str) -> NoReturn:  # type: ignore[override]
        """
        Print the error on one line and exit with status 2.

        :param message: argparse's message
        """
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def set_num_threads(n_threads: int) -> None:
    """
    Use ``n_threads`` torch threads (``--num-threads``), as rl_zoo3's train does: a value <= 0 keeps torch's default.

    :param n_threads: the thread count
    """
    if n_threads > 0:
        import torch as th

        th.set_num_threads(n_threads)


__all__ = ["DEFAULT_NUM_THREADS", "NUM_THREADS_HELP", "DefaultsHelpFormatter", "OneLineParser", "set_num_threads"]
