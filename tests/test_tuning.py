"""
Crash-tolerant tuning: workers SIGKILLed mid-trial on the embedded journal storage and on a real PostgreSQL
server, the study total, per-worker seeds, the report, and one-line errors for bad tuning arguments.

The PostgreSQL tests need a server on 127.0.0.1 (``.ci/postgres.sh`` starts one; ``SB3_ROBUST_POSTGRES_URL``
names it). They skip when none can be reached, unless ``SB3_ROBUST_REQUIRE_POSTGRES=1`` (set by ``.ci/run``),
where they fail instead. They and the tests that kill workers are marked ``crash``: ``make test-crash`` (and CI)
runs them, ``make test`` does not.
"""

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import optuna
import pytest
from optuna.trial import FrozenTrial, TrialState

from sb3_robust.zoo import cli
from sb3_robust.zoo.tuning import (
    HEARTBEAT_ATTR,
    SURPLUS_ATTR,
    WORKER_ATTR,
    HeartbeatRDBStorage,
    JournalHeartbeatStorage,
    StudyTotal,
    TuningOptions,
    UsageError,
    completed_trial,
    is_surplus,
    make_storage,
    process_alive,
    process_start,
    worker_seed,
)

WORKER = Path(__file__).parent / "tuning_worker.py"


def _worker(storage: str, study: str, total: int, markers: Path, sleep: float = 1.0, grace: int = 30):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    command = [sys.executable, str(WORKER), storage, study, str(total), str(sleep), str(markers), "1", str(grace)]
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _started(markers: Path, pid: int) -> list[int]:
    """The trials worker ``pid`` has started, in order."""
    return sorted(int(path.name.split("-")[0]) for path in markers.glob(f"*-{pid}"))


def _kill_in_trial(process: subprocess.Popen, markers: Path, n_started: int, timeout: float = 60.0) -> int:
    """SIGKILL ``process`` once it is in its ``n_started``-th trial (mid-trial); return that trial's number."""
    deadline = time.monotonic() + timeout
    while len(_started(markers, process.pid)) < n_started:
        assert process.poll() is None, process.communicate()[0]
        assert time.monotonic() < deadline, "the worker started no trial in time"
        time.sleep(0.05)
    time.sleep(0.2)  # well inside the 1 s trial
    process.send_signal(signal.SIGKILL)
    process.wait()
    return _started(markers, process.pid)[-1]


def _finish(process: subprocess.Popen, timeout: float = 120.0) -> None:
    output, _ = process.communicate(timeout=timeout)
    assert process.returncode == 0, output


def _check_after_kill(study: optuna.Study, total: int, killed_trial: int, killed_pid: int) -> None:
    """The killed trial is FAIL and retried; the study has its total; every COMPLETE trial is there; no twins."""
    trials = study.get_trials()
    by_number = {trial.number: trial for trial in trials}
    assert not [t.number for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    assert by_number[killed_trial].state == TrialState.FAIL
    retries = [t for t in trials if t.system_attrs.get("failed_trial") == killed_trial]
    assert len(retries) == 1, [(t.number, t.state) for t in retries]
    assert retries[0].state == TrialState.COMPLETE
    assert retries[0].params == by_number[killed_trial].params
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    assert len(complete) == total
    # what the killed worker completed before the kill is still there
    assert [t for t in complete if t.user_attrs[WORKER_ATTR].endswith(f":{killed_pid}")]
    # no two trials share parameters (a retry shares its failed original's, by design)
    proposed = [t for t in trials if "failed_trial" not in t.system_attrs and not t.user_attrs.get(SURPLUS_ATTR)]
    keys = [tuple(sorted(t.params.items())) for t in proposed]
    assert len(set(keys)) == len(keys)
    # only the killed trial failed for a reason other than being surplus
    failed = [t.number for t in trials if t.state == TrialState.FAIL and not t.user_attrs.get(SURPLUS_ATTR)]
    assert failed == [killed_trial]


def _study(storage: optuna.storages.BaseStorage, name: str) -> optuna.Study:
    return optuna.load_study(study_name=name, storage=storage)


@pytest.mark.crash
def test_journal_kill_one_of_two_workers(tmp_path):
    """Embedded storage: a surviving worker fails the dead worker's trial at once and retries it."""
    journal = str(tmp_path / "study.log")
    markers = tmp_path / "markers"
    markers.mkdir()
    a = _worker(journal, "kill", 6, markers)
    b = _worker(journal, "kill", 6, markers)
    killed = _kill_in_trial(a, markers, n_started=2)
    _finish(b)
    study = _study(make_storage(journal, journal, TuningOptions()), "kill")
    _check_after_kill(study, 6, killed, a.pid)


@pytest.mark.crash
def test_journal_restart_after_the_only_worker_is_killed(tmp_path):
    """Embedded storage: the worker restarted (the same command) recognises its dead predecessor's trial."""
    journal = str(tmp_path / "study.log")
    markers = tmp_path / "markers"
    markers.mkdir()
    a = _worker(journal, "restart", 3, markers)
    killed = _kill_in_trial(a, markers, n_started=2)
    study = _study(make_storage(journal, journal, TuningOptions()), "restart")
    assert study.trials[killed].state == TrialState.RUNNING  # what a killed worker leaves
    _finish(_worker(journal, "restart", 3, markers))
    _check_after_kill(study, 3, killed, a.pid)


@pytest.mark.crash
def test_postgres_kill_one_of_two_workers(tmp_path, postgres_url):
    """PostgreSQL: the heartbeat goes stale, a surviving worker fails the trial, and it is retried."""
    name = f"kill-{uuid.uuid4().hex[:8]}"
    markers = tmp_path / "markers"
    markers.mkdir()
    # heartbeat 1 s, grace 6 s: a live worker slowed by a loaded machine is not taken for dead
    a = _worker(postgres_url, name, 6, markers, grace=6)
    b = _worker(postgres_url, name, 6, markers, grace=6)
    try:
        killed = _kill_in_trial(a, markers, n_started=2)
        _finish(b)
        storage = make_storage(postgres_url, "unused.log", TuningOptions(heartbeat_interval=1, grace_period=6))
        _check_after_kill(_study(storage, name), 6, killed, a.pid)
    finally:
        optuna.delete_study(study_name=name, storage=postgres_url)


@pytest.mark.crash
def test_postgres_storage_has_a_heartbeat_and_retries(postgres_url):
    storage = make_storage(postgres_url, "unused.log", TuningOptions(heartbeat_interval=2, grace_period=7))
    assert isinstance(storage, HeartbeatRDBStorage) and isinstance(storage, optuna.storages.RDBStorage)
    assert storage.get_heartbeat_interval() == 2
    import pickle

    again = pickle.loads(pickle.dumps(storage))  # rl_zoo3 pickles the study, storage included
    assert isinstance(again, HeartbeatRDBStorage) and again.get_heartbeat_interval() == 2
    assert isinstance(storage.get_heartbeat_stale_trial_callback(), optuna.storages.RetryHeartbeatStaleTrialCallback)


def test_journal_heartbeat_records_the_worker(tmp_path):
    storage = JournalHeartbeatStorage(tmp_path / "sub" / "s.log", heartbeat_interval=5, grace_period=20)
    study = optuna.create_study(storage=storage, study_name="beat")
    trial = study.ask()
    storage.record_heartbeat(trial._trial_id)
    beat = study.trials[0].system_attrs[HEARTBEAT_ATTR]
    assert beat["pid"] == os.getpid() and beat["trial_id"] == trial._trial_id
    assert storage._get_stale_trial_ids(study._study_id) == []  # this process is alive
    # a heartbeat of a process that is gone, on this host: stale at once
    storage.set_trial_system_attr(trial._trial_id, HEARTBEAT_ATTR, {**beat, "pid": 2**22 + 12345, "start": 1})
    assert storage._get_stale_trial_ids(study._study_id) == [trial._trial_id]
    # another host: judged by time only
    storage.set_trial_system_attr(trial._trial_id, HEARTBEAT_ATTR, {**beat, "host": "elsewhere/x"})
    assert storage._get_stale_trial_ids(study._study_id) == []
    storage.set_trial_system_attr(trial._trial_id, HEARTBEAT_ATTR, {**beat, "host": "elsewhere/x", "time": 0.0})
    assert storage._get_stale_trial_ids(study._study_id) == [trial._trial_id]
    # a heartbeat copied from another trial (a retry not yet beating) is not this trial's
    storage.set_trial_system_attr(trial._trial_id, HEARTBEAT_ATTR, {**beat, "pid": 2**22 + 1, "trial_id": -5})
    assert storage._get_stale_trial_ids(study._study_id) == []


_DIE_AFTER_ASK = (
    "import os, sys, warnings, optuna\n"
    "from sb3_robust.zoo.tuning import TuningOptions, make_storage\n"
    "warnings.simplefilter('ignore')\n"
    "storage = make_storage(sys.argv[1], sys.argv[1], TuningOptions(heartbeat_interval=1, grace_period=2))\n"
    "optuna.load_study(study_name=sys.argv[2], storage=storage).ask()\n"
    "print(os.getpid(), flush=True)\n"
    "os._exit(0)  # dies holding the trial, before any heartbeat thread\n"
)


def _die_after_ask(storage: str, study: optuna.Study, queued: bool) -> tuple[FrozenTrial, int]:
    """A process takes a trial of ``study`` (a new one, or the queued one) and dies at once; return the trial, pid."""
    if queued:
        study.enqueue_trial({"x": 1.0})
    done = subprocess.run(
        [sys.executable, "-c", _DIE_AFTER_ASK, storage, study.study_name], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    (trial,) = study.get_trials(states=(TrialState.RUNNING,))
    assert trial.system_attrs.get("fixed_params", {}) == ({"x": 1.0} if queued else {})
    return trial, int(done.stdout)


@pytest.mark.crash
@pytest.mark.parametrize("queued", [False, True], ids=["new", "queued retry"])
def test_a_trial_beats_before_its_objective_runs(tmp_path, queued):
    """A worker killed right after it takes a trial (before optuna's heartbeat thread beats) leaves a trial that
    is stale at once, not only a grace period (3 minutes by default) after its start."""
    path = str(tmp_path / "s.log")
    storage = JournalHeartbeatStorage(path)
    study = optuna.create_study(storage=storage, study_name="early")
    trial, pid = _die_after_ask(path, study, queued)
    beat = trial.system_attrs[HEARTBEAT_ATTR]
    assert (beat["trial_id"], beat["pid"]) == (trial._trial_id, pid)
    assert storage._get_stale_trial_ids(study._study_id) == [trial._trial_id]
    # a trial added in another state (a finished one, or one queued for later) gets no heartbeat
    study.add_trial(optuna.trial.create_trial(value=1.0))
    study.enqueue_trial({"x": 2.0})
    assert [HEARTBEAT_ATTR in t.system_attrs for t in study.trials[-2:]] == [False, False]


@pytest.mark.crash
@pytest.mark.parametrize("queued", [False, True], ids=["new", "queued retry"])
def test_a_postgres_trial_beats_before_its_objective_runs(postgres_url, queued):
    """On PostgreSQL a trial with no heartbeat is never stale: a worker killed right after it takes a trial must
    still leave one that goes stale after the grace period."""
    options = TuningOptions(heartbeat_interval=1, grace_period=2)
    storage = make_storage(postgres_url, "unused.log", options)
    name = f"early-{uuid.uuid4().hex[:8]}"
    study = optuna.create_study(storage=storage, study_name=name)
    try:
        trial, _ = _die_after_ask(postgres_url, study, queued)
        deadline = time.monotonic() + 30
        while storage._get_stale_trial_ids(study._study_id) != [trial._trial_id]:
            assert time.monotonic() < deadline, "the dead worker's trial never went stale"
            time.sleep(0.5)
    finally:
        optuna.delete_study(study_name=name, storage=storage)


_HOLD_THE_LOCK = (
    "import os, signal, sys, time, warnings, optuna\n"
    "from sb3_robust.zoo.tuning import JournalHeartbeatStorage\n"
    "warnings.simplefilter('ignore')\n"
    "storage = JournalHeartbeatStorage('logs/a2c/optuna.log', lock_grace_period=3)  # relative, as the CLI's\n"
    "if sys.argv[1] == 'die':\n"
    "    optuna.create_study(storage=storage, study_name='s')\n"
    "    storage._backend._lock.acquire()  # as in the middle of an append\n"
    "    os.kill(os.getpid(), signal.SIGKILL)\n"
    "start = time.monotonic()\n"
    "optuna.load_study(study_name='s', storage=storage).add_trial(optuna.trial.create_trial(value=1.0))\n"
    "print(time.monotonic() - start)\n"
)


@pytest.mark.crash
def test_a_lock_left_by_a_killed_worker_is_broken(tmp_path):
    """A worker killed while it appends to the journal leaves optuna's lock file behind. With the journal named by a
    relative path (the CLI's default ``logs/<algo>/optuna.log``), the others must break it after the lock grace
    period, not wait forever."""

    def run(mode: str) -> subprocess.CompletedProcess:
        command = [sys.executable, "-c", _HOLD_THE_LOCK, mode]
        return subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=90)

    died = run("die")
    assert died.returncode == -signal.SIGKILL, died.stderr
    assert (tmp_path / "logs" / "a2c" / "optuna.log.lock").is_symlink()
    went_on = run("write")
    assert went_on.returncode == 0, went_on.stderr
    assert 3.0 <= float(went_on.stdout) < 30.0, went_on.stdout
    assert not (tmp_path / "logs" / "a2c" / "optuna.log.lock").exists()
    storage = JournalHeartbeatStorage(tmp_path / "logs" / "a2c" / "optuna.log")
    assert [t.value for t in optuna.load_study(study_name="s", storage=storage).trials] == [1.0]


def test_process_liveness():
    assert process_alive(os.getpid(), process_start(os.getpid()))
    assert not process_alive(os.getpid(), -1)  # the same id, another start time: a reused id
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    start = process_start(done.pid)
    done.wait()
    assert not process_alive(done.pid, start)


def test_study_total_counts_finished_trials(tmp_path):
    study = optuna.create_study(storage=make_storage(None, tmp_path / "s.log", TuningOptions()), study_name="t")
    for value in (1.0, 2.0):
        study.add_trial(optuna.trial.create_trial(value=value))
    study.add_trial(optuna.trial.create_trial(state=TrialState.FAIL))
    study.add_trial(optuna.trial.create_trial(state=TrialState.PRUNED))
    trial = study.ask()  # number 4: three finished trials before it
    assert not is_surplus(study, trial, 4)
    assert is_surplus(study, trial, 3)
    stopped = []
    study.stop = lambda: stopped.append(True)  # type: ignore[method-assign]
    StudyTotal(4)(study, study.trials[0])
    assert not stopped
    StudyTotal(3)(study, study.trials[0])
    assert stopped


def test_worker_seeds_differ():
    seeds = {worker_seed(0, index, n) for index in range(4) for n in (0, 5)}
    assert len(seeds) == 8


def test_completed_trial_errors(tmp_path):
    study = optuna.create_study(storage=make_storage(None, tmp_path / "s.log", TuningOptions()), study_name="t")
    study.add_trial(optuna.trial.create_trial(value=1.0))
    study.add_trial(optuna.trial.create_trial(state=TrialState.FAIL))
    assert completed_trial(study, 0).value == 1.0
    with pytest.raises(UsageError, match=r"--trial-id: no trial 7 .*trials 0 to 1"):
        completed_trial(study, 7)
    with pytest.raises(UsageError, match=r"--trial-id: trial 1 is FAIL, not COMPLETE \(complete trials: 0\)"):
        completed_trial(study, 1)


# ----------------------------------------------------------------------------------------- the command line

TUNE = ["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "200"]
TRAIN = ["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "200"]

BAD_TUNING_ARGS = [
    ([*TUNE, "--n-trials", "0"], "argument --n-trials: must be >= 1, got 0"),
    ([*TUNE, "--n-trials", "-3"], "argument --n-trials: must be >= 1, got -3"),
    ([*TUNE, "--n-trials", "many"], "argument --n-trials: invalid int value: 'many'"),
    ([*TUNE, "--n-workers", "0"], "argument --n-workers: must be >= 1, got 0"),
    ([*TUNE, "--n-workers", "two"], "argument --n-workers: invalid int value: 'two'"),
    ([*TUNE, "--heartbeat-interval", "0"], "argument --heartbeat-interval: must be >= 1, got 0"),
    ([*TUNE, "--heartbeat-interval", "10", "--grace-period", "5"], "argument --grace-period: must be longer"),
    ([*TUNE, "--max-retry", "-1"], "argument --max-retry: must be >= 0, got -1"),
    ([*TUNE, "--n-jobs", "0"], "argument --n-jobs: must be >= 1, got 0"),
    ([*TUNE, "--n-startup-trials", "-1"], "argument --n-startup-trials: must be >= 0, got -1"),
    ([*TUNE, "--n-evaluations", "0"], "argument --n-evaluations: must be >= 1, got 0"),
    ([*TUNE, "--eval-episodes", "0"], "argument --eval-episodes: must be >= 1, got 0"),
    ([*TUNE, "--max-total-trials", "0"], "argument --max-total-trials: must be >= 1, got 0"),
    (["tune", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "0"], "argument -n/--n-timesteps: must be >= 1"),
    ([*TUNE, "--study-name", " "], "argument --study-name: must not be empty"),
    ([*TUNE, "--storage", "study.db"], "argument --storage: 'study.db' is neither a journal file"),
    ([*TUNE, "--storage", "sqlite:///s.db", "--n-workers", "2"], "argument --storage: SQLite is not for parallel"),
    ([*TUNE, "--storage", "postgresql://u:secret@127.0.0.1:1/db"], "argument --storage: cannot open postgresql://u:***@"),
    ([*TUNE, "--sampler", "bogus"], "argument --sampler: invalid choice: 'bogus'"),
    ([*TUNE, "--trial-id", "0"], "argument --trial-id: it trains with a stored trial, it cannot be used with -optimize"),
    ([*TRAIN, "--trial-id", "99"], "argument --trial-id: no trial 99 in study 'ar_ddpg_Pendulum-v1' (it has trials 0 to 2)"),
    ([*TRAIN, "--trial-id", "-1"], "argument --trial-id: must be >= 0, got -1"),
    ([*TRAIN, "--trial-id", "1"], "argument --trial-id: trial 1 is FAIL, not COMPLETE (complete trials: 0, 2)"),
    ([*TRAIN, "--trial-id", "0", "--study-name", "nope"], "argument --study-name: no study 'nope' in"),
    ([*TRAIN, "--resume", "no_such_run"], "argument --resume: no checkpoint in 'no_such_run'"),
    ([*TRAIN, "--keep-checkpoints", "0"], "argument --keep-checkpoints: must be >= 1, got 0"),
]


@pytest.mark.parametrize(("argv", "message"), BAD_TUNING_ARGS, ids=[" ".join(a[1][:60].split()) for a in BAD_TUNING_ARGS])
def test_bad_tuning_arguments_are_one_line_errors(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "folder.log").mkdir()
    journal = tmp_path / "logs" / "ar_ddpg" / "optuna.log"
    study = optuna.create_study(
        storage=make_storage(None, journal, TuningOptions()), study_name="ar_ddpg_Pendulum-v1", direction="maximize"
    )
    for state in (TrialState.COMPLETE, TrialState.FAIL, TrialState.COMPLETE):
        value = 1.0 if state == TrialState.COMPLETE else None
        study.add_trial(optuna.trial.create_trial(state=state, value=value, params={}, distributions={}))
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert message in lines[0], err
    assert lines[0].startswith(f"sb3-robust {argv[0]}: error: ")
    assert "secret" not in err
    assert not (tmp_path / "logs" / "ar_ddpg" / "Pendulum-v1_1").exists() or argv[0] == "train"


def test_storage_that_is_a_folder(tmp_path):
    with pytest.raises(UsageError, match=r"argument --storage: .* is a folder"):
        make_storage(str(tmp_path), tmp_path / "x.log", TuningOptions())


def _running_trial_of_a_worker(journal: Path, study_name: str, timeout: float = 120.0) -> tuple[int, int]:
    """Wait for a RUNNING trial that a worker has claimed and that is training (its parameters sampled: the same
    ones on two polls 0.25 s apart); return (trial number, worker pid)."""
    deadline = time.monotonic() + timeout
    seen: dict[int, dict] = {}
    while time.monotonic() < deadline:
        if journal.is_file():
            try:
                study = optuna.load_study(study_name=study_name, storage=make_storage(str(journal), journal, TuningOptions()))
            except KeyError:
                study = None
            running = study.get_trials(states=(TrialState.RUNNING,)) if study else []
            for trial in running:
                if WORKER_ATTR in trial.user_attrs and trial.params and seen.get(trial.number) == trial.params:
                    return trial.number, int(trial.user_attrs[WORKER_ATTR].rsplit(":", 1)[1])
            seen = {trial.number: trial.params for trial in running}
        time.sleep(0.25)
    raise AssertionError("no worker started a trial in time")


@pytest.mark.crash
def test_cli_tune_with_two_workers_survives_a_killed_worker(tmp_path):
    """``sb3-robust tune --n-workers 2``: one worker is SIGKILLed mid-trial; the other retries its trial, the study
    reaches --n-trials, the launcher says which worker died, the report is written; a rerun adds no trial."""
    from helpers import _cli, explain

    argv = [
        "tune",
        "--algo",
        "a2c",
        "--env",
        "CartPole-v1",
        # trials of a few seconds: long enough for the poll to see one running on a quiet machine (1 000 steps
        # take under a second, and the whole study could end between two polls)
        "-n",
        "6000",
        "--n-trials",
        "3",
        "--eval-episodes",
        "1",
        "--n-evaluations",
        "1",
        "--seed",
        "3",
        "-f",
        "logs",
    ]
    env = dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    # the output goes to files, not pipes: nothing reads a pipe while the test waits, and a full pipe would stall
    # the workers that write to it
    out_path, err_path = tmp_path / "launcher.out", tmp_path / "launcher.err"
    with open(out_path, "w") as out_file, open(err_path, "w") as err_file:
        launcher = subprocess.Popen(
            [*_cli(), *argv, "--n-workers", "2"],
            cwd=tmp_path,
            env=env,
            stdout=out_file,
            stderr=err_file,
            start_new_session=True,
        )
    journal = tmp_path / "logs" / "a2c" / "optuna.log"
    try:
        killed, pid = _running_trial_of_a_worker(journal, "a2c_CartPole-v1")
        os.kill(pid, signal.SIGKILL)
        launcher.wait(timeout=300)
    finally:
        if launcher.poll() is None:  # a hang: stop the launcher and its workers, then say where they were
            os.killpg(launcher.pid, signal.SIGKILL)
            launcher.wait()
            states = [
                t.state.name for t in _study(make_storage(str(journal), journal, TuningOptions()), "a2c_CartPole-v1").trials
            ]
            pytest.fail(f"the launcher did not finish; trials {states}\n{err_path.read_text()[-4000:]}")
    out, err = out_path.read_text(), err_path.read_text()
    assert launcher.returncode == 1, f"{out[-3000:]}\n{err[-3000:]}"
    assert "was killed by SIGKILL; rerun the same command to finish the study" in err
    study = _study(make_storage(str(journal), journal, TuningOptions()), "a2c_CartPole-v1")
    trials = study.get_trials()
    assert trials[killed].state == TrialState.FAIL
    retry = [t for t in trials if t.system_attrs.get("failed_trial") == killed]
    assert len(retry) == 1 and retry[0].state == TrialState.COMPLETE and retry[0].params == trials[killed].params
    assert len(study.get_trials(states=(TrialState.COMPLETE, TrialState.PRUNED))) == 3
    assert not study.get_trials(states=(TrialState.RUNNING, TrialState.WAITING))
    seeds = {t.user_attrs.get("sampler_seed") for t in trials if WORKER_ATTR in t.user_attrs}
    assert len(seeds) == 2  # each worker its own sampler seed
    report = tmp_path / "logs" / "a2c" / "report_a2c_CartPole-v1"
    for name in ("trials.csv", "best_trial.yml", "summary.md", "optimization_history.png", "param_importances.png"):
        assert (report / name).stat().st_size > 0, name
    import yaml

    best = yaml.safe_load((report / "best_trial.yml").read_text())
    assert best["number"] == study.best_trial.number and best["value"] == pytest.approx(study.best_trial.value)
    assert f"--trial-id {study.best_trial.number}" in (report / "summary.md").read_text()
    # --n-trials is the study's total: the same command again runs no trial
    rerun = subprocess.run([*_cli(), *argv], cwd=tmp_path, env=env, text=True, capture_output=True, timeout=300)
    assert rerun.returncode == 0, explain(rerun)
    assert "3 of 3 trials finished" in rerun.stdout, explain(rerun)
    assert len(_study(make_storage(str(journal), journal, TuningOptions()), "a2c_CartPole-v1").trials) == len(trials)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"heartbeat_interval": 0}, ValueError, "heartbeat_interval"),
        ({"heartbeat_interval": 1.5}, TypeError, "heartbeat_interval"),
        ({"heartbeat_interval": 5, "grace_period": 5}, ValueError, "grace_period"),
        ({"lock_grace_period": 0}, ValueError, "lock_grace_period"),
    ],
)
def test_journal_storage_checks_its_arguments(tmp_path, kwargs, error, match):
    with pytest.raises(error, match=match):
        JournalHeartbeatStorage(tmp_path / "s.log", **kwargs)


def test_a_surplus_trial_is_reported_as_surplus(tmp_path, capfd):
    """A trial started while the study's last trials run elsewhere is surplus: one line, no traceback, no FAIL in
    the printed summary, trials.csv or summary.md."""
    import threading

    import pandas as pd

    from sb3_robust.zoo.tuning import run_study
    from sb3_robust.zoo.tuning_report import write_tuning_report

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize")
    running = [study.ask() for _ in range(2)]  # the study's 2 trials, running in "other workers"
    finish = threading.Timer(0.5, lambda: [study.tell(trial, 1.0) for trial in running])
    finish.start()
    try:
        run_study(study, lambda trial: pytest.fail("a surplus trial ran its objective"), total=2)
    finally:
        finish.join()
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err and "SurplusTrial" not in out + err, out + err
    assert "Trial 2 is surplus (not run): the study's 2 trials are finished or running" in out
    surplus = study.trials[2]
    assert surplus.state == TrialState.FAIL and surplus.user_attrs[SURPLUS_ATTR] is True  # optuna's record
    paths = write_tuning_report(study, tmp_path / "report")
    assert list(pd.read_csv(paths["trials_csv"])["state"]) == ["COMPLETE", "COMPLETE", "SURPLUS"]
    summary = paths["summary_md"].read_text()
    assert "Trials: 2 COMPLETE, 1 SURPLUS." in summary and "FAIL" not in summary
    # the summary printed at the end of tuning
    import argparse

    from sb3_robust.zoo import config_path, register_zoo
    from sb3_robust.zoo.experiment import RobustExperimentManager

    register_zoo()
    manager = RobustExperimentManager(
        argparse.Namespace(), "ar_ddpg", "Pendulum-v1", str(tmp_path), n_timesteps=100, optimize_hyperparameters=True,
        config=str(config_path("ar_ddpg")), study_name="s",
    )  # fmt: skip
    manager.write_report(study)
    out = capfd.readouterr().out
    assert "Trials: 2 COMPLETE, 1 SURPLUS" in out and "FAIL" not in out, out


def _open_at(url: str, barrier: Any, results: Any) -> None:
    """A forked worker: wait for the others, then open the storage (all at once, on a database with no tables)."""
    try:
        barrier.wait(30)
        make_storage(url, "unused.log", TuningOptions(heartbeat_interval=1, grace_period=6))
        results.put("ok")
    except BaseException as error:  # report every failure to the parent
        results.put(f"{type(error).__name__}: {error}")


@pytest.mark.crash
def test_concurrent_first_open_of_a_new_database(postgres_url):
    """Workers that start together on a new database all open it: one creates optuna's tables, and the others,
    refused by PostgreSQL while it does (a unique violation in its catalogue), try again."""
    import multiprocessing

    import sqlalchemy

    schema = f"race_{uuid.uuid4().hex[:8]}"
    engine = sqlalchemy.create_engine(postgres_url)
    with engine.begin() as connection:
        connection.execute(sqlalchemy.text(f"CREATE SCHEMA {schema}"))
    url = f"{postgres_url}?options=-csearch_path%3D{schema}"
    try:
        context = multiprocessing.get_context("fork")
        barrier, results = context.Barrier(4), context.Queue()
        workers = [context.Process(target=_open_at, args=(url, barrier, results)) for _ in range(4)]
        for worker in workers:
            worker.start()
        outcomes = [results.get(timeout=120) for _ in workers]
        for worker in workers:
            worker.join(60)
        assert outcomes == ["ok"] * 4, outcomes
    finally:
        with engine.begin() as connection:
            connection.execute(sqlalchemy.text(f"DROP SCHEMA {schema} CASCADE"))
        engine.dispose()
