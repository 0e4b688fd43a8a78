"""
A benchmark study on optuna's storages: one trial per cell, chosen by a ``GridSampler`` over the cells.

The study lives where ``sb3-robust tune`` keeps its studies (:func:`sb3_robust.zoo.tuning.make_storage`): the journal
file ``<out>/benchmark.log`` by default, a PostgreSQL URL for workers on several machines. Its name is
:attr:`~sb3_robust.benchmark.spec.Spec.study_name` (the spec's name and hash). What the tuner does for a trial it
does for a cell: every running trial beats; a trial whose worker died is failed as stale by the next worker to
start a trial and queued again with the same cell (optuna's ``RetryHeartbeatStaleTrialCallback``); the retry
finds the cell's finished model or its newest checkpoint (:func:`~sb3_robust.benchmark.cells.train_cell`).

Each COMPLETE trial holds its cell's per-episode table (user attribute ``episodes``) and what the cell did
(``cell_info``: seconds, steps trained, the checkpoint it resumed from, the worker), so that the report can be
written on any machine that reaches the storage. A cell never completes twice: ``GridSampler`` gives trial ``i < n``
the grid point ``i``, and a trial whose cell another trial has completed or is running is refused before it
trains (:class:`DuplicateCell`).
"""

from __future__ import annotations

import contextlib
import ctypes
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_robust.benchmark.cells import (
    TrainedModel,
    cell_folder,
    evaluate_cell,
    learning_curves,
    pruning_rounds,
    train_cell,
)
from sb3_robust.benchmark.spec import Spec
from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation.report import source_commit
from sb3_robust.zoo.options import TuningOptions
from sb3_robust.zoo.tuning import SurplusTrial, make_storage, run_study

#: the grid parameter: a cell's id
CELL_PARAM = "cell"
#: trial user attributes
EPISODES_ATTR = "episodes"
INFO_ATTR = "cell_info"
ERROR_ATTR = "error"
DUPLICATE_ATTR = "duplicate"
#: study user attributes
SPEC_ATTR = "spec"
SPEC_HASH_ATTR = "spec_hash"


class DuplicateCell(SurplusTrial):
    """A trial whose cell another trial has completed or is running: it ends FAIL without training."""


class CellError(Exception):
    """A cell whose training or evaluation raised: its trial ends FAIL (the message is in its ``error`` attribute)."""


def default_storage_path(out: Path) -> Path:
    """
    The journal file of a study (the default ``--storage``).

    :param out: the study's output folder
    :return: ``<out>/benchmark.log``
    """
    return out / "benchmark.log"


def open_study(spec: Spec, storage: str | None, out: Path, options: TuningOptions) -> optuna.Study:
    """
    Create the study of a spec, or load it.

    :param spec: the spec
    :param storage: ``--storage`` (``None``: the journal file in ``out``)
    :param out: the study's output folder
    :param options: heartbeat and retry settings
    :return: the study, its sampler a ``GridSampler`` over the cells
    """
    backend = make_storage(storage, default_storage_path(out), options)
    cells = [cell.id for cell in spec.cells()]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        sampler = optuna.samplers.GridSampler({CELL_PARAM: cells}, seed=0)
        study = optuna.create_study(
            study_name=spec.study_name, storage=backend, sampler=sampler, direction="maximize", load_if_exists=True
        )
    if SPEC_HASH_ATTR not in study.user_attrs:
        study.set_user_attr(SPEC_ATTR, spec.data)
        study.set_user_attr(SPEC_HASH_ATTR, spec.hash)
    return study


def completed(study: optuna.Study) -> dict[str, FrozenTrial]:
    """
    The COMPLETE trial of each cell.

    :param study: the study
    :return: cell id → its trial (the first by number, should a cell have completed twice)
    """
    done: dict[str, FrozenTrial] = {}
    for trial in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        done.setdefault(trial.params[CELL_PARAM], trial)
    return done


def _is_duplicate(study: optuna.Study, trial: optuna.Trial, cell_id: str) -> bool:
    """Whether another trial has completed ``cell_id`` or runs it (with a smaller number: the earlier one wins)."""
    for other in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.RUNNING)):
        if other.number == trial.number or other.params.get(CELL_PARAM) != cell_id:
            continue
        if other.state == TrialState.COMPLETE or other.number < trial.number:
            return True
    return False


def _has_failed(study: optuna.Study, cell_id: str) -> bool:
    """Whether a trial of ``cell_id`` failed with an error of its own (not as a stale trial of a dead worker)."""
    return any(
        other.params.get(CELL_PARAM) == cell_id and ERROR_ATTR in other.user_attrs
        for other in study.get_trials(deepcopy=False, states=(TrialState.FAIL,))
    )


def enqueue_missing(spec: Spec, study: optuna.Study) -> list[str]:
    """
    Queue again each missing cell that has trials, none of them COMPLETE, RUNNING or WAITING (``--resume``): a cell
    that failed with an error of its own, or whose run was interrupted (Ctrl-C) or whose retries ran out. A missing
    cell with no trial at all is the sampler's to give.

    :param spec: the spec
    :param study: the study
    :return: the cells queued
    """
    live = (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)
    taken = {_cell_of(trial) for trial in study.get_trials(deepcopy=False, states=live)}
    tried = {_cell_of(trial) for trial in study.get_trials(deepcopy=False, states=(TrialState.FAIL,))}
    queued = []
    for cell in spec.cells():
        if cell.id in tried and cell.id not in taken:
            study.enqueue_trial({CELL_PARAM: cell.id})
            queued.append(cell.id)
    return queued


def _cell_of(trial: FrozenTrial) -> str | None:
    """A trial's cell: its parameter, or the parameter it is queued with."""
    return trial.params.get(CELL_PARAM) or trial.system_attrs.get("fixed_params", {}).get(CELL_PARAM)


def _nominal_mean(df: Any) -> float:
    """The mean return of the noise-free, unattacked grid episodes (the trial's value)."""
    rows = df[(df["source"] == "grid") & (df["noise_prob"] == 0.0) & (df["attack"] == "none")]
    return float(rows["return"].mean()) if len(rows) else float(df["return"].mean())


def make_objective(spec: Spec, study: optuna.Study, out: Path) -> Callable[[optuna.Trial], float]:
    """
    The objective of a worker: train and evaluate the trial's cell.

    :param spec: the spec
    :param study: the study
    :param out: the study's output folder
    :return: the objective (the value is the mean nominal return)
    """
    ids = [cell.id for cell in spec.cells()]

    def objective(trial: optuna.Trial) -> float:
        cell_id = str(trial.suggest_categorical(CELL_PARAM, ids))
        # A trial beyond the grid (GridSampler then repeats a random cell) never repeats a done or failed cell;
        # a queued one (a retry, or a failed cell queued again by --resume) runs its cell unless it is done
        frozen = next(other for other in study.get_trials(deepcopy=False) if other.number == trial.number)
        queued = "fixed_params" in frozen.system_attrs
        if _is_duplicate(study, trial, cell_id) or (not queued and _has_failed(study, cell_id)):
            print(f"trial {trial.number}: cell {cell_id} is done, running or failed in another trial: not run", flush=True)
            if not _unstarted(spec, study) and not study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
                study.stop()
            trial.set_user_attr(DUPLICATE_ATTR, True)  # not a failure of the cell: the report does not count it
            raise DuplicateCell(cell_id)
        cell = spec.cell(cell_id)
        folder = cell_folder(out, cell, spec)
        print(f"trial {trial.number}: cell {cell_id} ({folder})", flush=True)
        try:
            models: list[TrainedModel] = []
            info: dict[str, Any] = {"trained": 0, "resumed_from": None, "train_seconds": 0.0}
            if cell.contender.policy is None:
                models, info = train_cell(cell, spec, folder)
            start = time.perf_counter()
            tables = evaluate_cell(cell, spec, models)
            info["eval_seconds"] = round(time.perf_counter() - start, 3)
        except Exception as error:
            first = str(error).strip().splitlines()[0] if str(error).strip() else ""
            trial.set_user_attr(ERROR_ATTR, f"{type(error).__name__}: {first}")
            raise CellError(f"cell {cell_id}: {type(error).__name__}: {error}") from error
        folder.mkdir(parents=True, exist_ok=True)
        for name, df in tables.items():
            with atomic_path(folder / f"episodes_{name}.csv") as tmp:
                df.to_csv(tmp, index=False)
        info["source"] = source_commit()  # the code that trained and evaluated this cell
        info["models"] = [str(model.model) for model in models]
        info["seeds"] = [model.seed for model in models]
        info["curves"] = learning_curves(cell, folder) if models else {}
        rounds = pruning_rounds(models)
        if rounds:  # AEAP's pruning rounds, per seed
            info["pruning"] = rounds
        trial.set_user_attr(INFO_ATTR, info)
        stored = {name: {"columns": list(df.columns), "rows": df.to_numpy().tolist()} for name, df in tables.items()}
        trial.set_user_attr(EPISODES_ATTR, stored)
        df = next(iter(tables.values()))
        value = _nominal_mean(df)
        resumed = f", resumed from step {info['resumed_from']}" if info["resumed_from"] is not None else ""
        n_episodes = sum(len(table) for table in tables.values())
        print(
            f"trial {trial.number}: cell {cell_id} done: trained {info['trained']} steps in {info['train_seconds']:.1f} s"
            f"{resumed}, {n_episodes} evaluation episodes in {info['eval_seconds']:.1f} s, nominal mean {value:.2f}",
            flush=True,
        )
        return value

    return objective


def run_worker(spec: Spec, storage: str | None, out: Path, options: TuningOptions) -> None:
    """
    Run trials of the study until every cell is finished or running (one worker of many).

    :param spec: the spec
    :param storage: ``--storage``
    :param out: the study's output folder
    :param options: heartbeat and retry settings
    """
    from sb3_robust.zoo.tuning import worker_seed

    study = open_study(spec, storage, out, options)
    seed = worker_seed(0, options.worker_index or 0, len(study.trials))
    run_study(study, make_objective(spec, study, out), len(spec.cells()), sampler_seed=seed, catch=(CellError,))


def _die_with_parent() -> None:
    """In a worker process: be killed (SIGKILL) when the launcher dies (Linux ``prctl(PR_SET_PDEATHSIG)``)."""
    # not Linux: a killed launcher leaves its workers running to the end of their trials
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _fail_stale(study: optuna.Study) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)


def missing_cells(spec: Spec, study: optuna.Study) -> list[str]:
    """
    The cells with no COMPLETE trial.

    :param spec: the spec
    :param study: the study
    :return: their ids, in the spec's order
    """
    done = completed(study)
    return [cell.id for cell in spec.cells() if cell.id not in done]


def run_launcher(
    spec: Spec,
    argv: Sequence[str],
    storage: str | None,
    out: Path,
    options: TuningOptions,
    command: Sequence[str] | None = None,
    poll: float = 0.5,
) -> list[str]:
    """
    Run ``options.n_workers`` worker processes on the study while cells are left to run.

    A worker that died (killed, or exited with an error) leaves its trial RUNNING: the launcher fails it as stale
    (at once for a worker of this machine on the journal file; after the grace period on PostgreSQL), which queues
    its retry, and starts a worker in its place. The launcher ends when no cell is left to start, queued or
    running (running on another machine included: the report needs every cell). The workers are killed with the
    launcher (Linux), so that a killed launcher leaves no process behind; ``--resume`` then finishes the cells.

    :param spec: the spec
    :param argv: the worker's arguments (the spec and the storage options)
    :param storage: ``--storage``
    :param out: the study's output folder
    :param options: ``--n-workers`` and the heartbeat and retry settings
    :param command: the worker program (default: this Python running ``sb3_robust.benchmark.cli``)
    :param poll: seconds between checks of the workers
    :return: the cells still missing at the end (empty: the study is complete)
    """
    launcher = _Launcher(spec, open_study(spec, storage, out, options), options, command, argv)

    def forward(signum: int, _frame: Any) -> None:
        launcher.signal(signum)
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, forward) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        launcher.run(poll)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return missing_cells(spec, launcher.study)


class _Launcher:
    """The worker processes of :func:`run_launcher`, started, reaped and replaced."""

    def __init__(
        self, spec: Spec, study: optuna.Study, options: TuningOptions, command: Sequence[str] | None, argv: Sequence[str]
    ) -> None:
        self.spec, self.study, self.n_workers = spec, study, options.n_workers
        self.command = [*(command or [sys.executable, "-m", "sb3_robust.benchmark.cli"]), *argv]
        # every start beyond the first workers replaces a dead one: at most max_retry + 1 per cell
        self.budget = options.n_workers + (options.max_retry + 1) * len(spec.cells())
        self.started = 0
        self.workers: dict[int, subprocess.Popen[bytes]] = {}

    def start(self, index: int) -> None:
        self.started += 1
        argv = [*self.command, "--worker-index", str(index)]
        self.workers[index] = subprocess.Popen(argv, preexec_fn=_die_with_parent)

    def signal(self, signum: int) -> None:
        for worker in self.workers.values():
            if worker.poll() is None:
                worker.send_signal(signum)

    def reap(self) -> list[int]:
        """Forget the workers that ended, saying how a worker that did not exit cleanly ended."""
        ended = [index for index, worker in self.workers.items() if worker.poll() is not None]
        for index in ended:
            code = self.workers.pop(index).returncode
            if code != 0:
                why = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exited with status {code}"
                print(f"benchmark: worker {index} {why}", flush=True)
        return ended

    def top_up(self, again: bool) -> int:
        """Fail the stale trials (queuing their retries) and start workers for the cells left to run."""
        _fail_stale(self.study)
        waiting = self.study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
        to_run = len(waiting) + len(_unstarted(self.spec, self.study))
        free = [index for index in range(self.n_workers) if index not in self.workers]
        for index in free[:to_run]:
            if self.started >= self.budget:
                break
            if again:
                print(f"benchmark: worker {index} started again ({to_run} cell(s) to run)", flush=True)
            self.start(index)
        return to_run

    def run(self, poll: float) -> None:
        for index in range(self.n_workers):
            self.start(index)
        while True:
            time.sleep(poll)
            ended = self.reap()
            if not ended and self.workers:
                continue
            to_run = self.top_up(again=bool(ended))
            if self.workers or (to_run and self.started < self.budget):
                continue
            if self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)) and self.started < self.budget:
                continue  # a cell runs elsewhere, or its dead worker's trial is not stale yet: wait
            return


def _unstarted(spec: Spec, study: optuna.Study) -> list[str]:
    """The cells no trial has taken yet (none COMPLETE, RUNNING or WAITING, none failed with an error)."""
    live = (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)
    taken = {_cell_of(trial) for trial in study.get_trials(deepcopy=False, states=live)}
    return [cell.id for cell in spec.cells() if cell.id not in taken and not _has_failed(study, cell.id)]


def episodes_table(trial: FrozenTrial, evaluation: str) -> Any:
    """
    The per-episode table a COMPLETE trial stored for one evaluation.

    :param trial: the trial
    :param evaluation: the evaluation's name
    :return: a DataFrame with the evaluator's columns and dtypes
    """
    import pandas as pd

    stored = trial.user_attrs[EPISODES_ATTR][evaluation]
    df = pd.DataFrame(stored["rows"], columns=stored["columns"])
    ints = [key for key in ("member", "trial", "episode", "seed", "episode_length") if key in df]
    floats = [key for key in df.columns if key not in ints and key not in ("model", "noise_mode", "attack", "source")]
    return df.astype({**{key: np.int64 for key in ints}, **{key: float for key in floats}})


__all__ = [
    "CELL_PARAM",
    "EPISODES_ATTR",
    "INFO_ATTR",
    "CellError",
    "DuplicateCell",
    "completed",
    "enqueue_missing",
    "episodes_table",
    "make_objective",
    "missing_cells",
    "open_study",
    "run_launcher",
    "run_worker",
]
