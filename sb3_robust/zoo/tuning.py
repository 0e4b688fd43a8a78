"""
Crash-tolerant optuna studies for ``sb3-robust tune``.

Storage (:func:`make_storage`):

- the embedded default, a journal file (``JournalStorage`` on a ``JournalFileBackend``): several worker processes
  on one machine share it with no server. Optuna's journal storage has no heartbeat, so
  :class:`JournalHeartbeatStorage` adds one: each running trial records its worker (host, process id, process
  start time) and the time, every ``heartbeat_interval`` seconds. A trial whose worker on this host is gone, or
  whose last heartbeat is older than ``grace_period``, is stale: optuna's own ``fail_stale_trials`` (run by every
  worker before each trial) marks it FAIL and ``RetryHeartbeatStaleTrialCallback`` queues it again.
- ``postgresql://...`` (or another database URL): optuna's ``RDBStorage`` with its heartbeat and the same retry
  callback, for workers on several machines.

The private optuna names the storages need sit behind :mod:`sb3_robust.zoo.optuna_compat`, which checks the
installed optuna version. Only ``tune`` (``-optimize``, ``--trial-id``) imports this module: ``train`` does not.

The study total (:class:`StudyTotal`): ``--n-trials`` counts the finished trials (COMPLETE and PRUNED) of the
study, across workers and restarts; failed trials do not count, and a retried trial takes the place of the one it
retries.
"""

from __future__ import annotations

import logging
import os
import re
import socket
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.storages import BaseStorage, JournalStorage, RetryHeartbeatStaleTrialCallback
from optuna.storages.journal import JournalFileBackend, JournalFileSymlinkLock
from optuna.trial import FrozenTrial, TrialState

from sb3_robust.common.checks import check_int
from sb3_robust.zoo import UsageError
from sb3_robust.zoo.options import TuningOptions
from sb3_robust.zoo.optuna_compat import (
    OPTIMIZE_LOGGER,
    HeartbeatStorage,
    TrialCreationHookRDBStorage,
    check_optuna_version,
    trial_storage_id,
)

#: trial system attribute holding the worker's heartbeat (see :class:`JournalHeartbeatStorage`)
HEARTBEAT_ATTR = "sb3_robust:heartbeat"
#: trial user attributes set by a worker
WORKER_ATTR = "worker"
SAMPLER_SEED_ATTR = "sampler_seed"
SURPLUS_ATTR = "surplus"
DIVERGED_ATTR = "diverged"
#: trial states that count towards the study total
FINISHED_STATES = (TrialState.COMPLETE, TrialState.PRUNED)


def _boot_id() -> str:
    """This boot of the machine (Linux), so that a process id is not matched across reboots."""
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return ""


#: this machine, as heartbeats name it
HOST = f"{socket.gethostname()}/{_boot_id()}"


def process_start(pid: int) -> int | None:
    """
    When a process started (clock ticks since boot, Linux's ``/proc/<pid>/stat``), to tell a live worker from a
    new process that reuses a dead worker's id.

    :param pid: the process id
    :return: the start time, ``None`` where it cannot be read (the process is gone, or not Linux)
    """
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # the command name (field 2) is in parentheses and may hold spaces: count the fields after its ')'
    return int(stat[stat.rindex(")") + 2 :].split()[19])


def process_alive(pid: int, start: int | None) -> bool:
    """
    Whether the process ``pid`` that started at ``start`` still runs (on this machine).

    :param pid: the process id
    :param start: its start time (:func:`process_start`), ``None`` if unknown
    :return: True while it runs (a zombie process, dead but not reaped, counts as gone)
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # someone else's process: it exists
    now = process_start(pid)
    if now is None:
        return start is None  # not Linux: the id exists, nothing more is known
    if start is not None and now != start:
        return False
    try:
        state = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return state[state.rindex(")") + 2] != "Z"


class FirstHeartbeatMixin:
    """
    Mixin for optuna storages with a heartbeat: a trial gets its first heartbeat as soon as this process creates it
    RUNNING or takes it from the queue (``set_trial_state_values`` to RUNNING), before the objective runs.

    Optuna's heartbeat thread starts with the trial and beats concurrently with the objective, so a worker killed
    early in a trial could leave a RUNNING trial with no heartbeat: on the journal file it would be stale only a
    grace period after its start, and ``RDBStorage`` never takes a trial with no heartbeat for stale, so it would
    stay RUNNING forever.
    """

    def set_trial_state_values(self, trial_id: int, state: TrialState, values: Sequence[float] | None = None) -> bool:
        """
        Set a trial's state (and values); a trial this process takes to RUNNING (a queued retry) beats at once.

        :param trial_id: the trial's storage id
        :param state: the new state
        :param values: the objective values of a finished trial
        :return: whether the state was set (``False``: another worker took the trial first)
        """
        changed = super().set_trial_state_values(trial_id, state, values)  # type: ignore[misc]
        if changed and state == TrialState.RUNNING and self.get_heartbeat_interval() is not None:  # type: ignore[attr-defined]
            self.record_heartbeat(trial_id)  # type: ignore[attr-defined]
        return changed


class JournalHeartbeatStorage(FirstHeartbeatMixin, JournalStorage, HeartbeatStorage):
    """
    Optuna's ``JournalStorage`` on a file, with a heartbeat, so that a worker killed mid-trial does not leave its
    trial RUNNING forever.

    Every ``heartbeat_interval`` seconds, optuna's heartbeat thread of a running trial calls
    :meth:`record_heartbeat`, which stores the worker (this host, the process id and its start time) and the time
    in the trial's system attribute ``sb3_robust:heartbeat``. The first heartbeat is recorded as soon as this
    process creates the trial or takes it from the queue, before the objective runs. A RUNNING trial is stale when
    its worker ran on this host and is gone, or its last heartbeat is older than ``grace_period``; a trial with no
    heartbeat of its own (a plain optuna worker's) is judged by its start time. Before each trial every worker runs
    optuna's ``fail_stale_trials``, which marks the stale trials FAIL (one worker wins; the journal rejects the
    others' update) and passes each to ``heartbeat_stale_trial_callback``.

    The journal's lock is optuna's ``JournalFileSymlinkLock`` (so plain optuna workers can share the file), on the
    file's absolute path: the lock is a symbolic link to the journal, and optuna's check of a lock left by a killed
    worker follows it. With a relative path such as ``logs/a2c/optuna.log`` the link dangles from the journal's
    folder, so that check never sees the lock's age: the other workers then wait forever, spinning.

    :param path: the journal file (its folder is created)
    :param heartbeat_interval: seconds between heartbeats (each is a line in the journal)
    :param grace_period: seconds without a heartbeat after which a trial of another host is stale
    :param heartbeat_stale_trial_callback: called with each trial failed as stale (e.g.
        ``RetryHeartbeatStaleTrialCallback``)
    :param lock_grace_period: seconds after which a lock file left by a worker killed while it wrote to the journal
        is broken (optuna's default: 30)
    """

    def __init__(
        self,
        path: str | os.PathLike,
        heartbeat_interval: int = 60,
        grace_period: int | None = None,
        heartbeat_stale_trial_callback: Callable[[optuna.Study, FrozenTrial], None] | None = None,
        lock_grace_period: int = 30,
    ) -> None:
        check_optuna_version()
        check_int("heartbeat_interval", heartbeat_interval, low=1)
        if grace_period is not None:
            check_int("grace_period", grace_period, low=heartbeat_interval + 1)
        check_int("lock_grace_period", lock_grace_period, low=1)
        self.path = Path(path).absolute()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        lock = JournalFileSymlinkLock(str(self.path), grace_period=lock_grace_period)
        super().__init__(JournalFileBackend(str(self.path), lock_obj=lock))
        self.lock_grace_period = lock_grace_period
        self.heartbeat_interval = heartbeat_interval
        self.grace_period = grace_period if grace_period is not None else 3 * heartbeat_interval
        self.heartbeat_stale_trial_callback = heartbeat_stale_trial_callback
        self._start = process_start(os.getpid())

    def record_heartbeat(self, trial_id: int) -> None:
        """
        Record that this process runs the trial, now.

        :param trial_id: the trial's storage id
        """
        beat: dict[str, Any] = {
            "host": HOST,
            "pid": os.getpid(),
            "start": self._start,
            "time": time.time(),
            "trial_id": trial_id,
        }
        self.set_trial_system_attr(trial_id, HEARTBEAT_ATTR, beat)

    def create_new_trial(self, study_id: int, template_trial: FrozenTrial | None = None) -> int:
        """
        Create a trial; a RUNNING one gets its first heartbeat at once (:class:`FirstHeartbeatMixin`).

        :param study_id: the study's storage id
        :param template_trial: the trial to copy (``None``: a new RUNNING trial)
        :return: the trial's storage id
        """
        trial_id = super().create_new_trial(study_id, template_trial)
        if template_trial is None or template_trial.state == TrialState.RUNNING:
            self.record_heartbeat(trial_id)
        return trial_id

    def stale_trial_ids(self, study_id: int) -> list[int]:
        """
        The RUNNING trials whose worker on this host is gone, or whose last heartbeat is older than the grace period.

        :param study_id: the study's storage id
        :return: their storage ids
        """
        now = time.time()
        stale = []
        for trial in self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,)):
            beat = trial.system_attrs.get(HEARTBEAT_ATTR)
            # A retried trial carries the heartbeat of the trial it retries until its own worker beats
            trial_id = trial_storage_id(trial)
            if not isinstance(beat, dict) or beat.get("trial_id") != trial_id:
                started = trial.datetime_start.timestamp() if trial.datetime_start is not None else now
                if now - started > self.grace_period:
                    stale.append(trial_id)
            else:
                dead = beat.get("host") == HOST and not process_alive(int(beat["pid"]), beat.get("start"))
                if dead or now - float(beat["time"]) > self.grace_period:
                    stale.append(trial_id)
        return stale

    def get_heartbeat_interval(self) -> int:
        """The seconds between heartbeats."""
        return self.heartbeat_interval

    def get_heartbeat_stale_trial_callback(self) -> Callable[[optuna.Study, FrozenTrial], None] | None:
        """The callback run on each trial failed as stale."""
        return self.heartbeat_stale_trial_callback

    def __reduce__(self) -> tuple[Any, ...]:
        # pickled with the study (rl_zoo3 and users pickle studies): rebuilt from its settings
        return (
            type(self),
            (
                self.path,
                self.heartbeat_interval,
                self.grace_period,
                self.heartbeat_stale_trial_callback,
                self.lock_grace_period,
            ),
        )


class HeartbeatRDBStorage(FirstHeartbeatMixin, TrialCreationHookRDBStorage):
    """
    Optuna's ``RDBStorage`` (PostgreSQL across machines) whose trials beat as soon as they run
    (:class:`FirstHeartbeatMixin`): ``RDBStorage`` takes a RUNNING trial with no heartbeat for alive forever.
    """

    def on_trial_created(self, trial: FrozenTrial) -> None:
        """
        Record the first heartbeat of a trial created RUNNING (every creation, :mod:`~sb3_robust.zoo.optuna_compat`).

        :param trial: the new trial
        """
        if trial.state == TrialState.RUNNING and self.get_heartbeat_interval() is not None:
            self.record_heartbeat(trial_storage_id(trial))


def mask_url(url: str) -> str:
    """
    A database URL with its password hidden, for messages.

    :param url: the URL
    :return: ``scheme://user:***@host/db``
    """
    return re.sub(r"(://[^:/@]+:)[^@]*@", r"\1***@", url)


_DATABASE_URL = re.compile(r"^[a-z][a-z0-9+.-]*://")


def is_database_url(storage: str) -> bool:
    """
    Whether ``storage`` is a database URL (``postgresql://``, ``sqlite:///``, ...) rather than a journal file.

    :param storage: the ``--storage`` value
    :return: True for a URL
    """
    return bool(_DATABASE_URL.match(storage))


#: how often a worker tries to open a database whose tables another worker is creating at the same moment
SCHEMA_RACE_ATTEMPTS = 5


def _is_schema_race(error: Exception) -> bool:
    """Whether ``error`` is another process creating optuna's tables at the same moment (on a new database, two
    workers that start together both run ``CREATE TABLE``/``CREATE TYPE``; PostgreSQL refuses the second with a
    unique violation in its catalogue, or "already exists")."""
    from sqlalchemy.exc import IntegrityError, ProgrammingError

    text = str(error)
    return isinstance(error, (IntegrityError, ProgrammingError)) and ("already exists" in text or "duplicate key" in text)


def _open_rdb_storage(storage: str, options: TuningOptions, retry: RetryHeartbeatStaleTrialCallback) -> BaseStorage:
    """:class:`HeartbeatRDBStorage` on ``storage``, tried again (after 0.2, 0.4, ... s) while another worker is
    creating the tables (``tests/test_tuning.py::test_concurrent_first_open_of_a_new_database``)."""

    def open_storage() -> BaseStorage:
        return HeartbeatRDBStorage(
            storage,
            engine_kwargs={"pool_pre_ping": True},
            heartbeat_interval=options.heartbeat_interval,
            grace_period=options.grace,
            heartbeat_stale_trial_callback=retry,
        )

    for attempt in range(1, SCHEMA_RACE_ATTEMPTS):
        try:
            return open_storage()
        except Exception as error:
            if not _is_schema_race(error):
                raise
            time.sleep(0.2 * attempt)
    return open_storage()


def make_storage(storage: str | None, default_path: str | os.PathLike, options: TuningOptions) -> BaseStorage:
    """
    The optuna storage for ``--storage``.

    :param storage: ``None`` (the embedded default at ``default_path``), a journal file path, or a database URL
        (``postgresql://user:password@host:port/db``; ``sqlite:///file.db`` for one worker)
    :param default_path: the journal file used when ``storage`` is ``None``
    :param options: the heartbeat and retry settings (and ``n_workers``, which SQLite refuses)
    :return: the storage, with a heartbeat and ``RetryHeartbeatStaleTrialCallback``
    :raises UsageError: for a value that is none of these, a database that cannot be reached, SQLite with several
        workers, or a journal path that is a folder
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        retry = RetryHeartbeatStaleTrialCallback(max_retry=options.max_retry)
    if storage is None or not is_database_url(storage):
        path = Path(default_path if storage is None else storage)
        if path.is_dir():
            raise UsageError(f"argument --storage: {str(path)!r} is a folder; give a journal file such as study.log")
        if storage is not None and path.suffix not in (".log", ".journal", ".jsonl"):
            raise UsageError(
                f"argument --storage: {storage!r} is neither a journal file (ending in .log) nor a database URL "
                "(postgresql://user:password@host:port/database)"
            )
        return JournalHeartbeatStorage(path, options.heartbeat_interval, options.grace, retry)
    if storage.startswith("sqlite") and options.n_workers > 1:
        raise UsageError(
            "argument --storage: SQLite is not for parallel workers (its file locks serialise them and time out); "
            "use the default journal file on one machine or postgresql:// across machines"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        try:
            return _open_rdb_storage(storage, options, retry)
        except ImportError as error:
            raise UsageError(
                f"argument --storage: no database driver for {mask_url(storage)} "
                "(for PostgreSQL: pip install 'psycopg[binary]', or sb3_robust[postgres])"
            ) from error
        except Exception as error:  # sqlalchemy's OperationalError, ArgumentError, ...
            reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
            raise UsageError(f"argument --storage: cannot open {mask_url(storage)}: {reason}") from error


def study_names(storage: BaseStorage) -> list[str]:
    """
    The names of the studies in a storage.

    :param storage: the storage
    :return: the names, sorted
    """
    return sorted(study.study_name for study in storage.get_all_studies())


def load_existing_study(storage: BaseStorage, study_name: str, where: str) -> optuna.Study:
    """
    Load a study that must exist.

    :param storage: the storage
    :param study_name: its name
    :param where: the storage as the user gave it, for the message
    :return: the study
    :raises UsageError: naming ``--study-name`` and the studies that exist
    """
    try:
        return optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        names = study_names(storage)
        known = f"studies there: {', '.join(names)}" if names else "it holds no study"
        raise UsageError(f"argument --study-name: no study {study_name!r} in {where} ({known})") from None


def completed_trial(study: optuna.Study, number: int) -> FrozenTrial:
    """
    A COMPLETE trial of the study, by number.

    :param study: the study
    :param number: the trial number (``--trial-id``)
    :return: the trial
    :raises UsageError: naming ``--trial-id`` for a number that does not exist or a trial that did not complete
    """
    trials = study.get_trials(deepcopy=False)
    if number < 0 or number >= len(trials):
        span = f"trials 0 to {len(trials) - 1}" if trials else "no trial"
        raise UsageError(f"argument --trial-id: no trial {number} in study {study.study_name!r} (it has {span})")
    trial = trials[number]
    if trial.state != TrialState.COMPLETE:
        done = [t.number for t in trials if t.state == TrialState.COMPLETE]
        hint = f"complete trials: {_short_list(done)}" if done else "no trial has completed yet"
        raise UsageError(f"argument --trial-id: trial {number} is {trial.state.name}, not COMPLETE ({hint})")
    return trial


def _short_list(numbers: Sequence[int], limit: int = 10) -> str:
    """``0, 1, 2, ...`` for a message."""
    shown = ", ".join(map(str, numbers[:limit]))
    return shown + (", ..." if len(numbers) > limit else "")


def n_finished(study: optuna.Study) -> int:
    """
    The trials that count towards the study total.

    :param study: the study
    :return: the number of COMPLETE and PRUNED trials
    """
    return len(study.get_trials(deepcopy=False, states=FINISHED_STATES))


def is_surplus(study: optuna.Study, trial: optuna.Trial | FrozenTrial, total: int) -> bool:
    """
    Whether a trial just started is beyond the study total: at least ``total`` trials with smaller numbers are
    finished, running or waiting (failed ones do not count: a stale trial is replaced by its retry). Two workers
    that start a trial at the same moment cannot both pass this for the last place: trial numbers are unique.

    :param study: the study
    :param trial: the trial
    :param total: the study total
    :return: True if the trial should not run
    """
    live = (*FINISHED_STATES, TrialState.RUNNING, TrialState.WAITING)
    ahead = sum(1 for other in study.get_trials(deepcopy=False, states=live) if other.number < trial.number)
    return ahead >= total


class SurplusTrial(Exception):
    """Raised by the objective for a trial beyond the study total (it ends FAIL, marked ``surplus``)."""


class StudyTotal:
    """
    A ``study.optimize`` callback that stops the worker once the study has ``total`` finished trials.

    A worker whose last trial was surplus (the others were running the remaining ones) waits while trials of
    other workers run, failing the stale ones (``fail_stale_trials``), and goes on if one of them is queued
    again, so that a worker killed near the end of a study is still replaced.

    :param total: the study total (COMPLETE and PRUNED trials)
    :param poll: seconds between checks while waiting
    """

    def __init__(self, total: int, poll: float = 1.0) -> None:
        self.total = total
        self.poll = poll

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        """
        Stop ``study`` if it is complete; wait after a surplus trial.

        :param study: the study
        :param trial: the trial that just ended
        """
        while True:
            if n_finished(study) >= self.total:
                study.stop()
                return
            if not trial.user_attrs.get(SURPLUS_ATTR):
                return
            if study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
                return  # a retry is queued: run it
            if not study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
                return  # nothing runs and the total is not reached (a trial failed): go on
            time.sleep(self.poll)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                optuna.storages.fail_stale_trials(study)


def run_study(
    study: optuna.Study,
    objective: Callable[[optuna.Trial], float],
    total: int,
    n_jobs: int = 1,
    sampler_seed: int | None = None,
    catch: tuple[type[Exception], ...] = (),
) -> None:
    """
    Run trials of ``study`` until it has ``total`` finished trials (:class:`StudyTotal`), as one worker of many.

    Each trial records the worker (``host:pid``) and its sampler seed in its user attributes; a trial beyond the
    total (:func:`is_surplus`: the other workers run the remaining ones) ends FAIL, marked ``surplus``, without
    running ``objective``. Stale trials of dead workers are failed and retried by optuna before each trial when
    the storage has a heartbeat (:func:`make_storage`).

    :param study: the study
    :param objective: the objective
    :param total: the study total
    :param n_jobs: threads (optuna's ``n_jobs``)
    :param sampler_seed: this worker's sampler seed, recorded with each trial
    :param catch: the exceptions of ``objective`` that fail its trial and let the worker go on (optuna's ``catch``)
    """

    quiet = _SurplusLogFilter()

    def run(trial: optuna.Trial) -> float:
        if is_surplus(study, trial, total):
            trial.set_user_attr(SURPLUS_ATTR, True)
            quiet.numbers.add(trial.number)
            print(f"Trial {trial.number} is surplus (not run): the study's {total} trials are finished or running")
            raise SurplusTrial(f"trial {trial.number} is beyond the study total of {total} trials")
        trial.set_user_attr(WORKER_ATTR, f"{socket.gethostname()}:{os.getpid()}")
        trial.set_user_attr(SAMPLER_SEED_ATTR, sampler_seed)
        return objective(trial)

    if n_finished(study) >= total:
        return
    logger = logging.getLogger(OPTIMIZE_LOGGER)
    logger.addFilter(quiet)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", ".*beyond the study total.*")
            callbacks = [StudyTotal(total)]
            study.optimize(run, n_jobs=n_jobs, callbacks=callbacks, catch=(SurplusTrial, *catch), gc_after_trial=True)
    finally:
        logger.removeFilter(quiet)


class _SurplusLogFilter(logging.Filter):
    """
    Drop optuna's warnings on a surplus trial (``Trial N failed with parameters ... because of the following
    error: SurplusTrial(...)`` with its traceback, and ``Trial N failed with value None``): it did not fail, it
    was not run, and :func:`run_study` says so in one line.
    """

    def __init__(self) -> None:
        super().__init__()
        self.numbers: set[int] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        """
        Keep every record but optuna's warnings on a surplus trial.

        :param record: the log record
        :return: whether to log it
        """
        match = re.match(r"Trial (\d+) failed", record.getMessage())
        return match is None or int(match.group(1)) not in self.numbers


def worker_seed(seed: int, worker_index: int, n_existing: int) -> int:
    """
    The sampler seed of one worker: distinct for every worker and every restart (the process id and the number
    of trials already in the study are mixed in), so that no two workers propose the same parameters because
    they share ``--seed``.

    :param seed: ``--seed``
    :param worker_index: the worker's index on this machine
    :param n_existing: the trials in the study when the worker starts
    :return: a seed in ``[0, 2**32)``
    """
    host = int.from_bytes(HOST.encode()[:8].ljust(8, b"\0"), "little")
    entropy = [seed % 2**32, worker_index, n_existing, os.getpid(), host]
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def safe_name(name: str) -> str:
    """
    A study name as a file name.

    :param name: the study name
    :return: the name with characters other than letters, digits, ``.``, ``_`` and ``-`` replaced by ``_``
    """
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def run_workers(argv: Sequence[str], n_workers: int, command: Sequence[str] | None = None) -> list[int]:
    """
    Run ``n_workers`` tuning worker processes of the same study and wait for them (``--n-workers``).

    :param argv: the ``tune`` arguments, without ``--n-workers``
    :param n_workers: how many processes
    :param command: the program to run (default: this Python running ``sb3_robust.zoo.cli tune``)
    :return: the workers' exit codes (negative: killed by that signal)
    """
    import signal
    import subprocess

    command = list(command or [sys.executable, "-m", "sb3_robust.zoo.cli", "tune"])
    workers = [
        subprocess.Popen([*command, *argv, "--n-workers", str(n_workers), "--worker-index", str(index)])
        for index in range(n_workers)
    ]

    def forward(signum: int, _frame: Any) -> None:
        for worker in workers:
            if worker.poll() is None:
                worker.send_signal(signum)

    previous = {sig: signal.signal(sig, forward) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return [worker.wait() for worker in workers]
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def describe_exit(codes: Sequence[int]) -> str | None:
    """
    A line on the workers that did not end cleanly.

    :param codes: the workers' exit codes
    :return: the line, ``None`` if all exited with 0
    """
    import signal

    bad = []
    for index, code in enumerate(codes):
        if code < 0:
            bad.append(f"worker {index} was killed by {signal.Signals(-code).name}")
        elif code > 0:
            bad.append(f"worker {index} exited with status {code}")
    return "; ".join(bad) or None


__all__ = [
    "DIVERGED_ATTR",
    "FINISHED_STATES",
    "HEARTBEAT_ATTR",
    "HOST",
    "SAMPLER_SEED_ATTR",
    "SURPLUS_ATTR",
    "WORKER_ATTR",
    "FirstHeartbeatMixin",
    "HeartbeatRDBStorage",
    "JournalHeartbeatStorage",
    "StudyTotal",
    "SurplusTrial",
    "TuningOptions",
    "UsageError",
    "completed_trial",
    "describe_exit",
    "is_database_url",
    "is_surplus",
    "load_existing_study",
    "make_storage",
    "mask_url",
    "n_finished",
    "process_alive",
    "process_start",
    "run_study",
    "run_workers",
    "safe_name",
    "study_names",
    "worker_seed",
]
