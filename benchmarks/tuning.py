"""
Tuning throughput: trials per hour with 1, 2 and 4 worker processes on one study, on the embedded journal storage
and on PostgreSQL.

Two measurements:

- ``storage``: the storage alone. Each worker process runs trials whose objective suggests three parameters (random
  sampler) and sleeps ``--sleep`` seconds (no CPU), through the package's study loop (:func:`sb3_robust.zoo.tuning.run_study`:
  the study total, the surplus check, the heartbeat thread and the stale-trial check before each trial). With W
  workers the ideal is W / sleep trials per second; the shortfall is what the storage costs, and whether workers
  block each other on it. Timed from the first trial's start to the last one's end (the processes' start-up, about
  2 s each, is not the storage's).
- ``study``: a small real study through the command line, ``sb3-robust tune --algo a2c --env CartPole-v1 -n 1000
  --n-trials T --n-workers W``: trials per hour of wall time, start-up and the report included, and the mean
  length of the finished trials (each row samples different trials). The trials are CPU-bound and short next to a
  process's start-up, so on a 2-core machine more workers do not finish sooner.

Usage::

    python benchmarks/tuning.py storage --workers 1 2 4 --trials 40 --sleep 0.25 [--postgres URL]
    python benchmarks/tuning.py study --workers 1 2 4 --trials 8 [--postgres URL]

``--postgres`` defaults to ``$SB3_ROBUST_POSTGRES_URL`` (``.ci/postgres.sh`` starts a server and prints its URL);
without a reachable server only the journal rows are measured. Results (markdown) go to stdout and, with
``--out``, to a file, written atomically.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import optuna

from sb3_robust.common.files import atomic_path
from sb3_robust.zoo.tuning import FINISHED_STATES, TuningOptions, make_storage, n_finished, run_study, worker_seed


def storage_worker(storage_arg: str, study_name: str, total: int, sleep: float, index: int) -> None:
    """One worker of the ``storage`` measurement (run as a subprocess)."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    options = TuningOptions(n_workers=2, heartbeat_interval=5)
    storage = make_storage(storage_arg, storage_arg, options)
    study = optuna.create_study(storage=storage, study_name=study_name, load_if_exists=True, direction="maximize")
    seed = worker_seed(0, index, len(study.trials))
    # the random sampler, so that the storage's cost is not hidden behind TPE's (which grows with the trials)
    study.sampler = optuna.samplers.RandomSampler(seed=seed)

    def objective(trial: optuna.Trial) -> float:
        x = trial.suggest_float("x", -10.0, 10.0)
        y = trial.suggest_float("y", 1e-5, 1.0, log=True)
        layers = trial.suggest_categorical("layers", [1, 2, 3])
        time.sleep(sleep)
        return -(x**2) - y - layers

    run_study(study, objective, total, sampler_seed=seed)


def _storages(postgres: str | None, folder: Path) -> list[tuple[str, str]]:
    """(label, --storage value) for the journal and, when reachable, PostgreSQL."""
    found = [("journal", str(folder / "study.log"))]
    if postgres:
        try:
            make_storage(postgres, "unused.log", TuningOptions())
            found.append(("postgresql", postgres))
        except ValueError as error:
            print(f"PostgreSQL skipped: {error}", file=sys.stderr)
    return found


def _fresh(storage: str, folder: Path) -> None:
    """Start a measurement on an empty journal (PostgreSQL rows use a new study name each time)."""
    if not storage.startswith("postgresql"):
        Path(storage).unlink(missing_ok=True)


def measure_storage(workers: list[int], trials: int, sleep: float, postgres: str | None) -> list[str]:
    """The ``storage`` table."""
    rows = [
        "| storage | workers | trials | trial span s | trials/hour | ideal trials/hour | of ideal | wall s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for label, storage in _storages(postgres, Path(tmp)):
            for count in workers:
                _fresh(storage, Path(tmp))
                name = f"bench-{uuid.uuid4().hex[:8]}"
                start = time.perf_counter()
                processes = [
                    subprocess.Popen(
                        [sys.executable, __file__, "storage-worker", storage, name, str(trials), str(sleep), str(index)]
                    )
                    for index in range(count)
                ]
                codes = [process.wait() for process in processes]
                wall = time.perf_counter() - start
                assert codes == [0] * count, codes
                study = optuna.load_study(study_name=name, storage=make_storage(storage, storage, TuningOptions()))
                done = n_finished(study)
                assert done == trials, done
                finished = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
                span = (max(t.datetime_complete for t in finished) - min(t.datetime_start for t in finished)).total_seconds()
                per_hour = 3600 * done / span
                ideal = 3600 * count / sleep
                rows.append(
                    f"| {label} | {count} | {done} | {span:.1f} | {per_hour:.0f} | {ideal:.0f} | {per_hour / ideal:.0%} "
                    f"| {wall:.1f} |"
                )
                print(rows[-1], flush=True)
                if label == "postgresql":
                    optuna.delete_study(study_name=name, storage=storage)
    return rows


def measure_study(workers: list[int], trials: int, postgres: str | None) -> list[str]:
    """The ``study`` table."""
    rows = ["| storage | workers | trials | mean trial s | wall s | trials/hour |", "|---|---|---|---|---|---|"]
    cli = [sys.executable, "-m", "sb3_robust.zoo.cli"]
    base = ["tune", "--algo", "a2c", "--env", "CartPole-v1", "-n", "1000", "--n-trials", str(trials)]
    base += ["--eval-episodes", "2", "--n-evaluations", "1", "--seed", "0", "--verbose", "0"]
    env = dict(os.environ, OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    for count in workers:
        for label, storage in _storages(postgres, Path(tempfile.gettempdir())):
            folder = Path(tempfile.mkdtemp(prefix="tuning-bench-"))
            name = f"bench-{uuid.uuid4().hex[:8]}"
            extra = ["--study-name", name, "-f", str(folder / "logs")]
            if label == "postgresql":
                extra += ["--storage", storage]
            start = time.perf_counter()
            result = subprocess.run(
                [*cli, *base, *extra, "--n-workers", str(count)], env=env, cwd=folder, capture_output=True, text=True
            )
            wall = time.perf_counter() - start
            assert result.returncode == 0, result.stderr[-3000:]
            where = storage if label == "postgresql" else str(folder / "logs" / "a2c" / "optuna.log")
            study = optuna.load_study(study_name=name, storage=make_storage(where, where, TuningOptions()))
            done = n_finished(study)
            # the sampled trials differ between rows (each worker its own seed): their mean length tells the rows apart
            finished = study.get_trials(states=FINISHED_STATES)
            mean = sum((t.datetime_complete - t.datetime_start).total_seconds() for t in finished) / max(len(finished), 1)
            rows.append(f"| {label} | {count} | {done} | {mean:.1f} | {wall:.1f} | {3600 * done / wall:.0f} |")
            print(rows[-1], flush=True)
            if label == "postgresql":
                optuna.delete_study(study_name=name, storage=storage)
            shutil.rmtree(folder, ignore_errors=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for command in ("storage", "study"):
        p = sub.add_parser(command)
        p.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4])
        p.add_argument("--trials", type=int, default=40 if command == "storage" else 8)
        p.add_argument("--postgres", default=os.environ.get("SB3_ROBUST_POSTGRES_URL"))
        p.add_argument("--out", default=None)
        if command == "storage":
            p.add_argument("--sleep", type=float, default=0.25)
    worker = sub.add_parser("storage-worker")
    for name in ("storage", "study_name", "total", "sleep", "index"):
        worker.add_argument(name)
    args = parser.parse_args()
    if args.command == "storage-worker":
        storage_worker(args.storage, args.study_name, int(args.total), float(args.sleep), int(args.index))
        return
    if args.command == "storage":
        rows = measure_storage(args.workers, args.trials, args.sleep, args.postgres)
    else:
        rows = measure_study(args.workers, args.trials, args.postgres)
    header = f"{args.command}: {' '.join(sys.argv[1:])} (optuna {optuna.__version__}, {os.cpu_count()} cores)"
    text = "\n".join([header, "", *rows]) + "\n"
    print(text)
    if args.out:
        with atomic_path(args.out) as tmp:
            tmp.write_text(text)


if __name__ == "__main__":
    main()
