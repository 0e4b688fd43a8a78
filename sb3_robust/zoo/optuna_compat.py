"""
Every private optuna name that the tuning storages (:mod:`sb3_robust.zoo.tuning`) rely on, in one place, with the
range of optuna versions it was written for.

Optuna has no public API for a storage of one's own with a heartbeat, so this module reaches into it (read in
optuna 5.1's source):

- ``optuna.storages._heartbeat.BaseHeartbeat``: the interface a storage implements so that optuna's heartbeat
  thread and ``optuna.storages.fail_stale_trials`` work with it, and its abstract hook
  ``_get_stale_trial_ids(study_id)``: :class:`HeartbeatStorage` gives it the public name :meth:`stale_trial_ids`;
- ``RDBStorage._create_new_trial``: the one method that both ``RDBStorage.create_new_trial`` and optuna's
  ``_CachedStorage`` (which wraps every ``RDBStorage`` in a study) call to create a trial:
  :class:`TrialCreationHookRDBStorage` calls :meth:`~TrialCreationHookRDBStorage.on_trial_created` after it;
- ``FrozenTrial._trial_id``: a trial's id in its storage (:func:`trial_storage_id`; the public ``number`` counts
  within a study);
- the logger ``optuna.study._optimize`` (:data:`OPTIMIZE_LOGGER`), where ``study.optimize`` logs a failed trial.

:func:`check_optuna_version` warns (:class:`OptunaVersionWarning`, naming the installed version and the range)
when a storage of this module is built with an optuna outside :data:`SUPPORTED_OPTUNA`; ``tests/test_tuning.py``
and ``tests/test_optuna_compat.py`` are where a new optuna release shows what changed.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import optuna
from optuna.storages import RDBStorage
from optuna.storages._heartbeat import BaseHeartbeat
from optuna.trial import FrozenTrial
from packaging.version import Version

#: the optuna versions this module was written for: ``low <= version < high``
SUPPORTED_OPTUNA: tuple[str, str] = ("5.0", "6.0")

#: the logger of optuna's ``study.optimize`` loop (optuna/study/_optimize.py), which logs a failed trial
OPTIMIZE_LOGGER = "optuna.study._optimize"


class OptunaVersionWarning(UserWarning):
    """The installed optuna is outside the versions the tuning storages were written for."""


def optuna_version_supported(version: str) -> bool:
    """
    Whether an optuna version is in :data:`SUPPORTED_OPTUNA`.

    :param version: a version string (``optuna.__version__``)
    :return: True inside the range
    """
    low, high = SUPPORTED_OPTUNA
    return Version(low) <= Version(Version(version).base_version) < Version(high)


_checked: set[str] = set()


def check_optuna_version(version: str | None = None) -> None:
    """
    Warn once per version when the installed optuna (or ``version``) is outside :data:`SUPPORTED_OPTUNA`.

    :param version: the version to check (default: ``optuna.__version__``)
    """
    version = optuna.__version__ if version is None else version
    if version in _checked:
        return
    _checked.add(version)
    if not optuna_version_supported(version):
        low, high = SUPPORTED_OPTUNA
        warnings.warn(
            f"optuna {version} is installed, but sb3_robust's tuning storages (heartbeats, stale-trial retries) use "
            f"optuna's private API as of optuna >= {low}, < {high} (sb3_robust/zoo/optuna_compat.py): if tuning "
            f"fails or leaves trials RUNNING, install optuna >= {low}, < {high}",
            OptunaVersionWarning,
            stacklevel=3,
        )


class HeartbeatStorage(BaseHeartbeat):
    """
    Optuna's heartbeat interface (``BaseHeartbeat``, private) with its stale-trial hook under a public name.

    A subclass implements :meth:`stale_trial_ids` and the public ``record_heartbeat``, ``get_heartbeat_interval``
    and ``get_heartbeat_stale_trial_callback``, and calls :func:`check_optuna_version` in its ``__init__``.
    """

    def stale_trial_ids(self, study_id: int) -> list[int]:
        """
        The RUNNING trials of the study whose worker is gone.

        :param study_id: the study's storage id
        :return: their storage ids
        """
        raise NotImplementedError

    def _get_stale_trial_ids(self, study_id: int) -> list[int]:
        # BaseHeartbeat's hook (optuna/storages/_heartbeat.py), called by optuna.storages.fail_stale_trials
        return self.stale_trial_ids(study_id)


class TrialCreationHookRDBStorage(RDBStorage):
    """Optuna's ``RDBStorage`` calling :meth:`on_trial_created` on every trial it creates; building it checks the
    optuna version."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        check_optuna_version()
        super().__init__(*args, **kwargs)

    def on_trial_created(self, trial: FrozenTrial) -> None:
        """
        Called with each trial this storage has just created.

        :param trial: the new trial
        """

    def _create_new_trial(self, study_id: int, template_trial: FrozenTrial | None = None) -> FrozenTrial:
        # both create_new_trial and optuna's _CachedStorage call it (optuna/storages/_rdb/storage.py)
        trial = super()._create_new_trial(study_id, template_trial)
        self.on_trial_created(trial)
        return trial


def trial_storage_id(trial: FrozenTrial) -> int:
    """
    A trial's id in its storage (optuna's private ``FrozenTrial._trial_id``).

    :param trial: the trial
    :return: the id that the storage's methods take
    """
    return int(trial._trial_id)


#: the callback type of ``heartbeat_stale_trial_callback``
StaleTrialCallback = Callable[[optuna.Study, FrozenTrial], None]

__all__ = [
    "OPTIMIZE_LOGGER",
    "SUPPORTED_OPTUNA",
    "HeartbeatStorage",
    "OptunaVersionWarning",
    "StaleTrialCallback",
    "TrialCreationHookRDBStorage",
    "check_optuna_version",
    "optuna_version_supported",
    "trial_storage_id",
]
