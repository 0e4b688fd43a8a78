"""
``sb3-robust benchmark``: run a study spec (:mod:`sb3_robust.benchmark.spec`) once across workers and machines, and
write its report.

::

    sb3-robust benchmark SPEC.yml [--n-workers K] [--storage URL] [--out DIR] [--resume]
    sb3-robust benchmark report SPEC.yml [--storage URL] [--out DIR] [--overwrite]
    sb3-robust benchmark check SPEC.yml

A run creates the study (or loads it), trains and evaluates every cell that is missing with ``--n-workers``
processes, and writes the report when every cell is COMPLETE. A study that has trials already is continued only
with ``--resume`` (on another machine too: it joins the study on the same ``--storage``); a finished study trains
nothing. ``check`` reads the spec and lists its cells, training nothing.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_robust.zoo.options import TuningOptions
from sb3_robust.zoo.parsers import DefaultsHelpFormatter, OneLineParser

if TYPE_CHECKING:
    import optuna

    from sb3_robust.benchmark.spec import Spec

PROG = "sb3-robust benchmark"
#: the study's user attribute holding the command that first ran it
COMMAND_ATTR = "command"
DESCRIPTION = (
    "Run a study spec (benchmarks/specs/*.yml): every (contender, env, seed) is one trial of an optuna study over "
    "those cells (GridSampler), on the journal file <out>/benchmark.log or --storage postgresql://... for several "
    "machines. Each cell trains with sb3-robust train, saves its model, is evaluated with the evaluator and stores "
    "its episodes in the study; a cell whose worker died is retried (from its last checkpoint with "
    "checkpoint_freq). 'report' writes the report (IQM with bootstrap intervals per contender and env, "
    "comparisons, curves) to <out>/report/; 'check' reads the spec, builds every contender on every env and "
    "lists the cells."
)


class UsageError(ValueError):
    """A command-line error: printed on one line, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``sb3-robust benchmark``."""
    parser = OneLineParser(
        prog=PROG,
        usage=f"{PROG} [report | check] SPEC.yml [--out DIR] [--storage URL] [--n-workers K] [--resume] [options]",
        description=DESCRIPTION,
        formatter_class=DefaultsHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument("spec", metavar="SPEC.yml", help="the study spec")
    parser.add_argument("--out", default=None, help="the study's folder (default: runs/benchmark/<spec name>)")
    parser.add_argument(
        "--storage",
        default=None,
        help="the study's storage: a journal file (default: <out>/benchmark.log) or postgresql://user:pw@host/db",
    )
    parser.add_argument("--n-workers", type=int, default=1, help="worker processes on this machine")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue a study that has trials (a cell failed or a launcher was killed; on another machine: join it)",
    )
    parser.add_argument("--overwrite", action="store_true", help="report: replace <out>/report instead of a new folder")
    parser.add_argument("--heartbeat-interval", type=int, default=10, help="seconds between heartbeats of a running cell")
    parser.add_argument(
        "--grace-period",
        type=int,
        default=None,
        help="seconds without a heartbeat after which a cell is retried "
        "(default: 3 heartbeats; a dead worker of this machine is noticed at once on the journal file)",
    )
    parser.add_argument("--max-retry", type=int, default=3, help="how many times a cell whose worker died is retried")
    parser.add_argument("--worker-index", type=int, default=None, help=argparse.SUPPRESS)
    return parser


def _options(args: argparse.Namespace) -> TuningOptions:
    """The worker, heartbeat and retry options, checked (a bad value is a usage error naming its option)."""
    from sb3_robust.zoo import UsageError as ZooUsageError

    try:
        return TuningOptions.from_args(args)
    except ZooUsageError as error:
        raise UsageError(str(error)) from None


def _up_to_date(out: Path, spec_hash: str, trials: dict[str, int]) -> Path | None:
    """A report in ``out`` of this spec over these trials, if one is there."""
    for summary in sorted(out.glob("report*/summary.json")):
        try:
            data = json.loads(summary.read_text())
        except (OSError, ValueError):
            continue
        if data.get("spec_hash") == spec_hash and {c["cell"]: c["trial"] for c in data.get("cells", [])} == trials:
            return summary.parent
    return None


def main(argv: Sequence[str] | None = None) -> None:
    """
    Entry point of ``sb3-robust benchmark`` (and of its worker processes).

    :param argv: the arguments after ``benchmark``
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    mode = "run"
    if args_list and args_list[0] in ("report", "check"):
        mode, args_list = args_list[0], args_list[1:]
    parser = build_parser()
    parser.prog = PROG if mode == "run" else f"{PROG} {mode}"
    args = parser.parse_args(args_list)
    try:
        _main(mode, args, args_list)
    except UsageError as error:
        parser.error(str(error))


def _main(mode: str, args: argparse.Namespace, argv: list[str]) -> None:
    from sb3_robust.benchmark.spec import SpecError, load_spec
    from sb3_robust.zoo import UsageError as ZooUsageError

    try:
        spec = load_spec(args.spec)
    except SpecError as error:
        raise UsageError(f"{args.spec}: {error}") from None
    if mode == "check":
        cells = spec.cells()
        _dry_run(spec)
        print(
            f"{spec.name}: {len(cells)} cells (study {spec.study_name}); every contender builds and trains a step on every env"
        )
        for cell in cells:
            print(f"  {cell.id} ({cell.env.budget} steps)")
        return
    out = Path(args.out) if args.out is not None else Path("runs") / "benchmark" / spec.name
    options = _options(args)
    from sb3_robust.benchmark import study as studies
    from sb3_robust.zoo.tuning import mask_url

    try:
        if args.worker_index is not None:
            studies.run_worker(spec, args.storage, out, options)
            return
        study = studies.open_study(spec, args.storage, out, options)
    except ZooUsageError as error:
        raise UsageError(str(error)) from None
    storage = mask_url(args.storage) if args.storage else str(studies.default_storage_path(out))
    command = ["sb3-robust", "benchmark", *([mode] if mode != "run" else []), *argv]
    if mode == "run" and COMMAND_ATTR not in study.user_attrs:
        study.set_user_attr(COMMAND_ATTR, shlex.join(command))  # the command that ran the study, for its reports
    if mode == "report":
        _report(spec, study, out, command, storage, args.overwrite)
        return
    cells = spec.cells()
    if not studies.missing_cells(spec, study):
        print(f"{PROG}: all {len(cells)} cells of {spec.name!r} are finished: nothing to train")
    else:
        _run_cells(spec, study, args, out, options, storage)
    trials = {cell: trial.number for cell, trial in studies.completed(study).items()}
    existing = _up_to_date(out, spec.hash, trials)
    if existing is not None:
        print(f"{PROG}: the report of these cells is in {existing}")
        return
    _report(spec, study, out, command, storage, overwrite=False)


def _run_cells(spec: Any, study: Any, args: argparse.Namespace, out: Path, options: Any, storage: str) -> None:
    """Run the missing cells of a study (``--resume`` for one that has trials); exit 1 if some stay missing."""
    from sb3_robust.benchmark import study as studies

    cells, missing = spec.cells(), studies.missing_cells(spec, study)
    if study.get_trials(deepcopy=False) and not args.resume:
        raise UsageError(
            f"the study {study.study_name!r} in {storage} has {len(cells) - len(missing)} of {len(cells)} cells "
            "finished; --resume finishes the missing ones"
        )
    if not study.get_trials(deepcopy=False):
        _dry_run(spec)  # a new study: every contender builds on every env before anything trains
    if args.resume:
        queued = studies.enqueue_missing(spec, study)
        if queued:
            print(f"{PROG}: cells that failed or were interrupted, queued again: {', '.join(queued)}")
    print(f"{PROG}: {spec.name!r}: {len(missing)} of {len(cells)} cells to run, {args.n_workers} worker(s)", flush=True)
    try:
        if args.n_workers == 1:
            studies.run_worker(spec, args.storage, out, options)
            missing = studies.missing_cells(spec, study)
        else:
            worker_argv = [args.spec, "--out", str(out), *_storage_argv(args)]
            missing = studies.run_launcher(spec, worker_argv, args.storage, out, options)
    except KeyboardInterrupt:
        print(f"\n{PROG}: interrupted; the same command with --resume finishes the missing cells", file=sys.stderr)
        sys.exit(130)
    if missing:
        print(f"{PROG}: {len(missing)} cell(s) not finished: {', '.join(missing)}", file=sys.stderr)
        sys.exit(1)


def _dry_run(spec: Any) -> None:
    """One training step of every (contender, env) (:func:`~sb3_robust.benchmark.cells.dry_run`), as a usage error."""
    from sb3_robust.benchmark.cells import TrainingFailed, dry_run

    seen = set()
    for cell in spec.cells():
        if (cell.contender.name, cell.env.id) in seen:
            continue
        seen.add((cell.contender.name, cell.env.id))
        try:
            dry_run(cell, spec)
        except Exception as error:
            index = [c.name for c in spec.contenders].index(cell.contender.name)
            if isinstance(error, TrainingFailed):
                reason = error.reason  # the zoo's own one-line message
            else:
                reason = f"{type(error).__name__}: {str(error).strip().splitlines()[-1] if str(error).strip() else ''}"
            where = f"contenders[{index}] ({cell.contender.name}) on {cell.env.id}"
            raise UsageError(f"{spec.path or spec.name}: {where} does not build: {reason}") from None


def _storage_argv(args: argparse.Namespace) -> list[str]:
    argv = [] if args.storage is None else ["--storage", args.storage]
    argv += ["--heartbeat-interval", str(args.heartbeat_interval), "--max-retry", str(args.max_retry)]
    return argv + ([] if args.grace_period is None else ["--grace-period", str(args.grace_period)])


def _report(spec: Spec, study: optuna.Study, out: Path, command: list[str], storage: str, overwrite: bool) -> None:
    from sb3_robust.benchmark.report import IncompleteStudy, write_benchmark_report

    try:
        folder = write_benchmark_report(spec, study, out, command, storage, overwrite=overwrite)
    except IncompleteStudy as error:
        raise UsageError(str(error)) from None
    print(f"{PROG}: report written to {folder} ({folder / 'summary.md'})")


if __name__ == "__main__":
    main()
