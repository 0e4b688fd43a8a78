"""
The options of an ``sb3-robust`` run that rl_zoo3's parser does not have, as plain data: :class:`TuningOptions`
(``tune``) and :class:`RunOptions` (every run). Nothing here imports optuna, rl_zoo3 or torch, so that ``train``
uses them without the tuning machinery (:mod:`sb3_robust.zoo.tuning`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sb3_robust.zoo import UsageError


@dataclass
class TuningOptions:
    """
    The ``sb3-robust tune`` options that rl_zoo3 does not have.

    :param n_workers: worker processes on this machine (``--n-workers``)
    :param worker_index: this process's index among them (set by the launcher; ``None``: not a launched worker)
    :param heartbeat_interval: seconds between heartbeats of a running trial
    :param grace_period: seconds without a heartbeat after which a trial is stale (default: 3 heartbeats)
    :param max_retry: how many times a stale trial is retried
    :param mode: ``"run"`` (tune, then report), ``"prepare"`` (create the study only: the launcher of
        ``--n-workers``, before it starts them) or ``"report"`` (write the report only)
    """

    n_workers: int = 1
    worker_index: int | None = None
    heartbeat_interval: int = 60
    grace_period: int | None = None
    max_retry: int = 3
    mode: str = "run"

    @classmethod
    def from_args(cls, args: Any) -> TuningOptions:
        """
        The options of parsed arguments that have them (``tune`` and ``benchmark``), checked.

        :param args: an ``argparse.Namespace`` with ``n_workers``, ``worker_index``, ``heartbeat_interval``,
            ``grace_period`` and ``max_retry``
        :return: the options
        :raises UsageError: naming the argument of a bad value
        """
        options = cls(
            n_workers=args.n_workers,
            worker_index=args.worker_index,
            heartbeat_interval=args.heartbeat_interval,
            grace_period=args.grace_period,
            max_retry=args.max_retry,
        )
        options.check()
        return options

    def check(self) -> None:
        """Check the options, raising :class:`~sb3_robust.zoo.UsageError` naming the argument."""
        for flag, value, low in (
            ("--n-workers", self.n_workers, 1),
            ("--heartbeat-interval", self.heartbeat_interval, 1),
            ("--max-retry", self.max_retry, 0),
        ):
            if value < low:
                raise UsageError(f"argument {flag}: must be >= {low}, got {value}")
        if self.grace_period is not None and self.grace_period <= self.heartbeat_interval:
            raise UsageError(
                f"argument --grace-period: must be longer than --heartbeat-interval ({self.heartbeat_interval} s), "
                f"got {self.grace_period}"
            )

    @property
    def grace(self) -> int:
        """The grace period in seconds (given, or three heartbeat intervals)."""
        return self.grace_period if self.grace_period is not None else 3 * self.heartbeat_interval


@dataclass
class RunOptions:
    """
    The options of an ``sb3-robust`` run that rl_zoo3's parser does not have (the CLI sets them, see
    :func:`sb3_robust.zoo.experiment.run_options`).

    :param tuning: the tuning options (``--n-workers``, heartbeats, retries)
    :param divergence_guard: add :class:`~sb3_robust.common.callbacks.DivergenceGuard` to training and to every
        trial (``--no-divergence-guard`` turns it off)
    :param keep_checkpoints: how many ``--save-freq`` checkpoints to keep
    :param seeds: ``--seeds``: train one agent per seed in one process (:class:`~sb3_robust.MultiSeed`)
    """

    tuning: TuningOptions = field(default_factory=TuningOptions)
    divergence_guard: bool = True
    keep_checkpoints: int = 2
    seeds: list[int] | None = None


__all__ = ["RunOptions", "TuningOptions"]
