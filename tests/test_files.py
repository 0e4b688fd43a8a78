"""Atomic writes (``sb3_robust.common.files``): a failure or a kill mid-write keeps the previous file."""

import doctest
import subprocess
import sys

import pandas as pd
import pytest

from sb3_robust.common import files
from sb3_robust.common.files import atomic_path
from sb3_robust.evaluation import write_report
from sb3_robust.evaluation.report import ReportExistsError


def test_doctest() -> None:
    failures, tests = doctest.testmod(files)
    assert tests > 0 and failures == 0


def test_exception_keeps_the_previous_file(tmp_path) -> None:
    target = tmp_path / "table.csv"
    target.write_text("good\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "good\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]  # no temporary file left


def test_sigkill_mid_write_keeps_the_previous_file(tmp_path) -> None:
    target = tmp_path / "table.csv"
    target.write_text("good\n")
    code = (
        "import os, signal\n"
        "from sb3_robust.common.files import atomic_path\n"
        f"with atomic_path({str(target)!r}) as tmp:\n"
        "    tmp.write_text('half')\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60, check=False)
    assert result.returncode == -9
    assert target.read_text() == "good\n"


def test_write_report_replaces_its_files(tmp_path) -> None:
    """A second report over the first one (``overwrite=True``) replaces every file, with no temporary file left."""
    df = pd.DataFrame(
        {
            "model": ["a"] * 4,
            "member": 0,
            "body_mass": [0.5, 0.5, 1.0, 1.0],
            "noise_mode": "pr",
            "noise_prob": 0.0,
            "attack": "none",
            "eps": 0.0,
            "source": "grid",
            "trial": -1,
            "episode": [0, 1, 0, 1],
            "seed": [0, 1, 0, 1],
            "return": [1.0, 2.0, 3.0, 4.0],
            "episode_length": 10,
        }
    )
    first = write_report(df, tmp_path, env_id="Test-v0")
    with pytest.raises(ReportExistsError, match="already holds a report"):
        write_report(df, tmp_path, env_id="Test-v0")  # never replaced without asking
    second = write_report(df.assign(**{"return": df["return"] * 10}), tmp_path, env_id="Test-v0", overwrite=True)
    assert first == second
    assert pd.read_csv(second["episodes"])["return"].tolist() == [10.0, 20.0, 30.0, 40.0]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(path.name for path in second.values())


def test_atomic_path_gives_the_usual_permissions(tmp_path) -> None:
    """Not mkstemp's 0600: a report is readable by whoever could read a file written with open()."""
    import os
    import stat

    from sb3_robust.common.files import atomic_path

    umask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "report.csv") as path:
            path.write_text("a\n")
        (tmp_path / "plain.csv").write_text("a\n")
    finally:
        os.umask(umask)
    mode = stat.S_IMODE((tmp_path / "report.csv").stat().st_mode)
    assert mode == stat.S_IMODE((tmp_path / "plain.csv").stat().st_mode) == 0o644


def _killed_mid_write(target) -> None:
    """A forked child that dies (SIGKILL) inside ``atomic_path(target)``, leaving its temporary file."""
    import multiprocessing
    import os
    import signal

    def child() -> None:
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            os.kill(os.getpid(), signal.SIGKILL)

    process = multiprocessing.get_context("fork").Process(target=child)
    process.start()
    process.join(60)
    assert process.exitcode == -signal.SIGKILL


def test_a_later_write_removes_what_killed_writes_left(tmp_path) -> None:
    """Killed saves leave model-sized temporary files; the next write of the same target removes them, and only
    those: another target's, a running writer's and another machine's stay."""
    import os

    target = tmp_path / "model.zip"
    target.write_text("good\n")
    for _ in range(3):  # each killed write removes what the one before it left
        _killed_mid_write(target)
    left = [p.name for p in tmp_path.iterdir() if p != target]
    assert len(left) == 1 and left[0].startswith(".model.zip-") and left[0].endswith(".zip")
    other_target = tmp_path / ".other.zip-host-1-abcd.zip"
    running = tmp_path / f".model.zip-{files._host()}-{os.getppid()}-abcd.zip"  # pytest's parent: alive
    other_host = tmp_path / ".model.zip-elsewhere-999999-abcd.zip"
    for path in (other_target, running, other_host):
        path.write_text("keep")
    with atomic_path(target) as tmp:
        tmp.write_text("new\n")
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["model.zip", other_target.name, running.name, other_host.name]
    )


def test_a_model_save_removes_what_a_killed_save_left(tmp_path) -> None:
    from sb3_robust import AEAP

    model = AEAP("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8]))
    target = tmp_path / "aeap.zip"
    model.save(target)
    _killed_mid_write(target)
    assert len(list(tmp_path.iterdir())) == 2
    model.save(target)
    assert [p.name for p in tmp_path.iterdir()] == ["aeap.zip"]
