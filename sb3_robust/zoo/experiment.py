"""
rl_zoo3's ``ExperimentManager`` for sb3_robust: the warm-up fits the budget, and ``--trial-id 0`` is honoured.

:func:`sb3_robust.zoo.register_zoo` makes ``rl_zoo3.train`` use :class:`RobustExperimentManager`, for every
algorithm (the zoo's own ``td3``, ``sac``, ... too).
"""

from __future__ import annotations

import inspect
import numbers
import warnings
from collections.abc import Callable
from typing import Any

import rl_zoo3
from packaging.version import Version
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import ALGOS
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback

#: A warm-up that the budget would not pass is scaled to this fraction of the budget
WARM_UP_FRACTION = 0.1


def resolve_replay_buffer_class(hyperparams: dict[str, Any]) -> None:
    """
    Replace a ``replay_buffer_class`` given by name (``HerReplayBuffer``, as our configs write it) with SB3's class,
    in place, so that rl_zoo3 has no string to eval. Other strings are left to rl_zoo3.

    :param hyperparams: a config block or constructor arguments
    """
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer, ReplayBuffer

    known = {cls.__name__: cls for cls in (HerReplayBuffer, DictReplayBuffer, NStepReplayBuffer, ReplayBuffer)}
    name = hyperparams.get("replay_buffer_class")
    if isinstance(name, str) and name in known:
        hyperparams["replay_buffer_class"] = known[name]


def trial_id_zero_is_ignored(version: str) -> bool:
    """
    Whether this rl_zoo3 version has the upstream bug that silently ignores ``--trial-id 0``.

    ``ExperimentManager.read_hyperparameters`` (rl_zoo3/exp_manager.py, rl_zoo3 2.9.2) loads the stored trial only
    ``if self.storage and self.study_name and self.trial_id:``, which is false for trial 0: the run then trains with
    the config alone and says nothing. The bug is in 2.9.x and older; later versions are taken to be fixed.
    ``tests/test_zoo.py::test_trial_id_gate_matches_upstream`` reads the installed rl_zoo3's source and fails
    if it disagrees with this gate (a fixed 2.9.x: lift the gate; a buggy 2.10: extend it).

    :param version: an rl_zoo3 version string (``rl_zoo3.__version__``)
    :return: True where the workaround is needed
    """
    return Version(version).release[:2] <= (2, 9)


#: The installed rl_zoo3 needs the ``--trial-id 0`` workaround
TRIAL_ID_WORKAROUND = trial_id_zero_is_ignored(rl_zoo3.__version__)


class _TrialId(int):
    """A trial id that is true even when it is 0, for the truthiness test of :func:`trial_id_zero_is_ignored`."""

    def __bool__(self) -> bool:
        return True


class RobustExperimentManager(ExperimentManager):
    """
    rl_zoo3's ``ExperimentManager`` with two changes.

    Warm-up: when the budget (``-n``, or the trial budget of ``-optimize``) is at most ``learning_starts``, SB3
    makes no gradient step at all and says nothing. A ``learning_starts`` that comes from the config (or from the
    algorithm's default) is then scaled to ``WARM_UP_FRACTION`` (10%) of the budget — with HER, to at least one
    episode of the env's time limit, since HER samples finished episodes only — with a warning; one that the user
    set in ``-params`` is kept, with a warning.

    ``--trial-id 0`` loads trial 0 of the study (rl_zoo3 2.9.x ignores it, see :func:`trial_id_zero_is_ignored`).
    """

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """
        Read the config block, the stored trial (``--trial-id``) and the ``-params``, as rl_zoo3 does, trial 0 included.

        :return: the hyperparameters, and the (sorted) copy that is saved as ``config.yml``
        """
        if TRIAL_ID_WORKAROUND and self.trial_id is not None:
            self.trial_id = _TrialId(self.trial_id)
        return super().read_hyperparameters()

    def _preprocess_hyperparams(
        self, hyperparams: dict[str, Any]
    ) -> tuple[dict[str, Any], Callable | None, list[BaseCallback], Callable | None]:
        # ExperimentManager._preprocess_hyperparams (rl_zoo3/exp_manager.py, rl_zoo3 2.9.2) fixes self.n_timesteps
        # (-n, else the config's n_timesteps) and returns the constructor arguments first. A training run, a resumed
        # one (-i) and every tuning trial use these (objective() copies them; rl_zoo3's samplers and ours do not
        # sample learning_starts), so the warm-up is fitted here, once. tests/test_zoo.py::test_warm_up_is_scaled
        # fails if the method stops doing so.
        resolve_replay_buffer_class(hyperparams)
        processed = super()._preprocess_hyperparams(hyperparams)
        # A plain-YAML config writes monitor_kwargs' keywords as lists; SB3's Monitor concatenates them with tuples
        self.monitor_kwargs = {
            key: tuple(value) if key in ("info_keywords", "reset_keywords") and isinstance(value, list) else value
            for key, value in self.monitor_kwargs.items()
        }
        self._fit_warm_up(processed[0])
        return processed

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        """
        Save the run's ``config.yml`` (and ``args.yml``, ``command.txt``) as rl_zoo3 does, with the warm-up the run
        really used: ``ExperimentManager.setup_experiment`` (rl_zoo3/exp_manager.py, rl_zoo3 2.9.2) hands this method
        the hyperparameters read before :meth:`_preprocess_hyperparams` fitted the warm-up.
        ``tests/test_zoo.py::test_cli_train_uses_our_config`` checks the saved value against the model's.

        :param saved_hyperparams: the hyperparameters to save
        """
        fitted = getattr(self, "_fitted_learning_starts", None)
        if fitted is not None:
            saved_hyperparams = type(saved_hyperparams)({**saved_hyperparams, "learning_starts": fitted})
        super()._save_config(saved_hyperparams)

    def _episode_limit(self) -> int:
        """The env's time limit (``max_episode_steps`` of its registration), 0 if it has none."""
        import gymnasium as gym

        try:
            return int(gym.spec(self.env_name.gym_id).max_episode_steps or 0)
        except gym.error.Error:
            return 0

    def _fit_warm_up(self, hyperparams: dict[str, Any]) -> None:
        """
        Scale (or only warn about) a ``learning_starts`` that the budget ``self.n_timesteps`` would not pass.

        :param hyperparams: the constructor arguments, changed in place
        """
        algo = ALGOS.get(self.algo)
        explicit = "learning_starts" in (self.custom_hyperparams or {})
        if "learning_starts" in hyperparams:
            learning_starts = hyperparams["learning_starts"]
            source = "set in -params" if explicit else f"from {self.config}"
        elif algo is not None and not self.continue_training:
            # A resumed model (-i) keeps its saved value, which is not known here
            parameter = inspect.signature(algo).parameters.get("learning_starts")
            if parameter is None or parameter.default is inspect.Parameter.empty:
                return  # not an off-policy algorithm
            learning_starts = parameter.default
            source = f"{algo.__name__}'s default"
        else:
            return
        if isinstance(learning_starts, bool) or not isinstance(learning_starts, numbers.Real):
            return  # the algorithm's own checks report it
        if self.n_timesteps > learning_starts:
            return
        budget = "trial budget" if self.optimize_hyperparameters else "budget"
        problem = f"learning_starts={learning_starts} ({source}) >= the {budget} n_timesteps={self.n_timesteps}"
        if explicit:
            warnings.warn(f"{problem}: this run makes no gradient step.", UserWarning, stacklevel=2)
            return
        scaled = int(self.n_timesteps * WARM_UP_FRACTION)
        if hyperparams.get("replay_buffer_class") is HerReplayBuffer:
            # HER samples from finished episodes only: SB3 raises when training starts before the first one ends
            scaled = max(scaled, self._episode_limit() + 1)
        hyperparams["learning_starts"] = self._fitted_learning_starts = scaled
        warnings.warn(
            f"{problem}: no gradient step would be made, so the warm-up is scaled to learning_starts={scaled} "
            f"({WARM_UP_FRACTION:.0%} of the {budget}). Set learning_starts in -params to choose it.",
            UserWarning,
            stacklevel=2,
        )


__all__ = [
    "TRIAL_ID_WORKAROUND",
    "WARM_UP_FRACTION",
    "RobustExperimentManager",
    "resolve_replay_buffer_class",
    "trial_id_zero_is_ignored",
]
