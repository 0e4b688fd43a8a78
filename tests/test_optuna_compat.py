"""Tests of sb3_robust/zoo/optuna_compat.py: the one home of optuna's private names, and its version check."""

import ast
import warnings
from pathlib import Path

import optuna
import pytest
from optuna.storages import RDBStorage
from optuna.trial import FrozenTrial

import sb3_robust
from sb3_robust.zoo import optuna_compat
from sb3_robust.zoo.optuna_compat import (
    SUPPORTED_OPTUNA,
    HeartbeatStorage,
    OptunaVersionWarning,
    check_optuna_version,
    optuna_version_supported,
)


@pytest.mark.parametrize(
    ("version", "supported"),
    [("5.0.0", True), ("5.1.0", True), ("5.9.1.dev0", True), ("4.5.0", False), ("6.0.0", False), ("6.0.0rc1", False)],
)
def test_version_range(version: str, supported: bool) -> None:
    assert SUPPORTED_OPTUNA == ("5.0", "6.0")
    assert optuna_version_supported(version) is supported


def test_the_installed_optuna_is_supported() -> None:
    """A new optuna outside the range fails here first: read its source for the names below, then widen the range."""
    assert optuna_version_supported(optuna.__version__), optuna.__version__


def test_outside_the_range_warns_once_naming_the_version(monkeypatch) -> None:
    monkeypatch.setattr(optuna_compat, "_checked", set())
    with pytest.warns(OptunaVersionWarning, match=r"optuna 4\.2\.0 is installed.*optuna >= 5\.0, < 6\.0"):
        check_optuna_version("4.2.0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_optuna_version("4.2.0")  # once per version
        check_optuna_version("5.1.0")  # inside the range: silent


def test_a_storage_built_with_another_optuna_warns(monkeypatch, tmp_path) -> None:
    """The check runs when the feature is used: building a heartbeat storage."""
    from sb3_robust.zoo.tuning import JournalHeartbeatStorage

    monkeypatch.setattr(optuna_compat, "_checked", set())
    monkeypatch.setattr(optuna, "__version__", "6.1.0")
    with pytest.warns(OptunaVersionWarning, match=r"optuna 6\.1\.0"):
        JournalHeartbeatStorage(tmp_path / "study.log", heartbeat_interval=1)


def test_the_private_names_are_where_the_adapter_expects_them() -> None:
    from optuna.storages._heartbeat import BaseHeartbeat

    assert "_get_stale_trial_ids" in BaseHeartbeat.__abstractmethods__
    assert issubclass(HeartbeatStorage, BaseHeartbeat)
    assert callable(RDBStorage._create_new_trial)
    trial = optuna.trial.create_trial(value=1.0)
    assert isinstance(trial, FrozenTrial) and hasattr(trial, "_trial_id")
    import optuna.study._optimize as optimize_module

    assert optimize_module.__name__ == optuna_compat.OPTIMIZE_LOGGER
    assert "_logger = logging.get_logger(__name__)" in Path(optimize_module.__file__).read_text()


def test_a_heartbeat_storage_reports_its_stale_trials_through_the_public_name() -> None:
    class Storage(HeartbeatStorage):
        def record_heartbeat(self, trial_id: int) -> None:
            pass

        def stale_trial_ids(self, study_id: int) -> list[int]:
            return [study_id, 7]

        def get_heartbeat_interval(self) -> int:
            return 1

        def get_heartbeat_stale_trial_callback(self) -> None:
            return None

    assert Storage()._get_stale_trial_ids(3) == [3, 7]


def test_no_other_module_names_a_private_optuna_name() -> None:
    """``optuna.x._y`` imports and ``._trial_id`` reads live in optuna_compat.py only."""
    root = Path(sb3_robust.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        if path.name == "optuna_compat.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("optuna"):
                private = [part for part in node.module.split(".") if part.startswith("_")]
                private += [alias.name for alias in node.names if alias.name.startswith("_")]
                if private:
                    offenders.append(f"{path.relative_to(root)}:{node.lineno} {node.module} {private}")
            if isinstance(node, ast.Attribute) and node.attr == "_trial_id":
                offenders.append(f"{path.relative_to(root)}:{node.lineno} ._trial_id")
            if isinstance(node, ast.Constant) and node.value == "optuna.study._optimize":
                offenders.append(f"{path.relative_to(root)}:{node.lineno} the optimize logger")
    assert not offenders, offenders


def test_the_rdb_hook_sees_every_new_trial(tmp_path) -> None:
    """``on_trial_created`` runs for each trial a study creates, through optuna's cache of the storage too."""
    from sb3_robust.zoo.optuna_compat import TrialCreationHookRDBStorage

    created = []

    class Storage(TrialCreationHookRDBStorage):
        def on_trial_created(self, trial: FrozenTrial) -> None:
            created.append((trial.number, trial.state.name))

    study = optuna.create_study(storage=Storage(f"sqlite:///{tmp_path / 'study.db'}"))
    study.ask()
    study.enqueue_trial({"x": 1.0})
    study.optimize(lambda trial: trial.suggest_float("x", 0, 2), n_trials=1)
    assert created == [(0, "RUNNING"), (1, "WAITING")]
