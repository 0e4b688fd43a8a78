"""
Tests of the ``sb3-robust`` command line's start-up and threads: each command's ``--help`` imports nothing heavy
(the zoo commands' help comes from sb3_robust/zoo/zoo_options.py, which must print what rl_zoo3's parser prints),
``train`` imports no tuning machinery, and every command uses one torch thread unless ``--num-threads`` says
otherwise.
"""

import subprocess
import sys

import pytest
import torch as th

from sb3_robust.zoo import cli, zoo_options
from sb3_robust.zoo.parsers import NUM_THREADS_HELP

TIMEOUT = 120
HEAVY = ("torch", "stable_baselines3", "rl_zoo3", "optuna", "pandas", "matplotlib", "sb3_robust.ar_ddpg")


def _run(code: str, cwd) -> subprocess.CompletedProcess:
    result = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr[-3000:]
    return result


@pytest.mark.parametrize("command", ["train", "tune", "enjoy", "robustness"])
def test_command_help_imports_nothing_heavy(tmp_path, command) -> None:
    """``sb3-robust COMMAND --help`` answers without torch, SB3, rl_zoo3 or optuna (seconds of imports)."""
    code = (
        "import sys\n"
        "from sb3_robust.zoo.cli import main\n"
        f"try:\n    main([{command!r}, '--help'])\nexcept SystemExit as error:\n    assert error.code == 0, error.code\n"
        f"print('IMPORTED', sorted(name for name in {HEAVY!r} if name in sys.modules))\n"
    )
    result = _run(code, tmp_path)
    assert result.stdout.startswith(f"usage: sb3-robust {command} "), result.stdout[:200]
    assert "--num-threads" in result.stdout
    assert "IMPORTED []" in result.stdout, result.stdout[-500:]


def _help(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as error:
        cli.main(argv)
    assert error.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize(
    "argv", [["train", "--help"], ["tune", "--algo", "ar_ddpg", "--help"], ["enjoy", "-h"]], ids=["train", "tune", "enjoy"]
)
def test_recorded_help_is_rl_zoo3s_help(capsys, monkeypatch, argv) -> None:
    """The help built from the record is, character for character, the one rl_zoo3's own parser prints."""
    monkeypatch.setenv("COLUMNS", "100")
    assert zoo_options.record_available(), f"rl_zoo3 {zoo_options.installed_version()}: record the options again"
    recorded = _help(capsys, argv)
    monkeypatch.setattr(zoo_options, "RECORDED_VERSION", "0.0.0")  # the record no longer fits: rl_zoo3's parser
    assert not zoo_options.record_available()
    upstream = _help(capsys, argv)
    assert recorded == upstream
    assert NUM_THREADS_HELP.split(";")[0] in " ".join(recorded.split())


def test_the_record_is_the_installed_rl_zoo3s() -> None:
    """With the recorded version installed, recording again gives the record (else the record is not used)."""
    if not zoo_options.record_available():
        pytest.skip(f"rl_zoo3 {zoo_options.installed_version()} is not the recorded {zoo_options.RECORDED_VERSION}")
    assert zoo_options.zoo_algos() == zoo_options.ZOO_ALGOS
    for script in ("train", "enjoy"):
        assert zoo_options.record_options(script) == zoo_options.OPTIONS[script], script


def test_train_imports_no_tuning_machinery(tmp_path) -> None:
    """A ``train`` run (stopped where it would build the model) imports neither our tuning modules nor optuna's
    storages adapter; rl_zoo3's ExperimentManager imports optuna itself (rl_zoo3/exp_manager.py)."""
    code = (
        "import sys\n"
        "import sb3_robust.zoo.experiment as experiment\n"
        "def stop(self):\n    raise SystemExit(0)\n"
        "experiment.RobustExperimentManager.setup_experiment = stop\n"
        "from sb3_robust.zoo.cli import main\n"
        "try:\n"
        "    main(['train', '--algo', 'ar_ddpg', '--env', 'Pendulum-v1', '-n', '100', '-f', 'logs'])\n"
        "except SystemExit as error:\n    assert not error.code, error.code\n"
        "ours = ('sb3_robust.zoo.tuning', 'sb3_robust.zoo.tuning_report', 'sb3_robust.zoo.optuna_compat')\n"
        "print('IMPORTED', sorted(name for name in ours if name in sys.modules))\n"
    )
    result = _run(code, tmp_path)
    assert "IMPORTED []" in result.stdout, result.stdout[-500:]


class _Stop(Exception):
    pass


@pytest.mark.parametrize(("flags", "expected"), [([], 1), (["--num-threads", "2"], 2), (["--num-threads", "-1"], 3)])
def test_train_uses_one_torch_thread_unless_told(monkeypatch, tmp_path, flags, expected) -> None:
    """``--num-threads`` defaults to 1 (rl_zoo3's own default, -1, keeps torch's), applied before the model is built."""
    from sb3_robust.zoo.experiment import RobustExperimentManager

    def stop(self):
        raise _Stop(th.get_num_threads())

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(RobustExperimentManager, "setup_experiment", stop)
    th.set_num_threads(3)
    try:
        with pytest.raises(_Stop) as stopped:
            cli.main(["train", "--algo", "ar_ddpg", "--env", "Pendulum-v1", "-n", "100", "-f", "logs", *flags])
    finally:
        th.set_num_threads(1)
    assert stopped.value.args == (expected,)


@pytest.mark.parametrize("command", ["tune", "enjoy"])
def test_other_zoo_commands_default_to_one_thread(command) -> None:
    parser = cli._zoo_parser(command)
    zoo_options.add_recorded_options(parser, "enjoy" if command == "enjoy" else "train")
    assert parser.parse_args([]).num_threads == 1
    assert parser.parse_args(["--num-threads", "4"]).num_threads == 4


def test_robustness_uses_one_torch_thread_unless_told(monkeypatch, tmp_path) -> None:
    """``robustness --num-threads`` (default 1) is applied before the models play."""
    from stable_baselines3 import DQN

    import sb3_robust.evaluation

    model_file = tmp_path / "dqn.zip"
    DQN("MlpPolicy", "CartPole-v1", policy_kwargs={"net_arch": [8]}, buffer_size=100).save(model_file)

    def stop(*args, **kwargs):
        raise _Stop(th.get_num_threads())

    monkeypatch.setattr(sb3_robust.evaluation, "evaluate_robustness", stop)
    argv = ["--env", "CartPole-v1", "--model", f"dqn={model_file}", "--episodes", "1", "--out", str(tmp_path / "out")]
    th.set_num_threads(3)
    try:
        with pytest.raises(_Stop) as default:
            cli.robustness(argv)
        with pytest.raises(_Stop) as two:
            cli.robustness([*argv, "--num-threads", "2"])
    finally:
        th.set_num_threads(1)
    assert (default.value.args, two.value.args) == ((1,), (2,))
