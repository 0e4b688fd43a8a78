"""
rl_zoo3's ``ExperimentManager`` for sb3_robust: the warm-up fits the budget, ``--trial-id 0`` is honoured, tuning
survives killed workers (:mod:`sb3_robust.zoo.tuning`), ``--save-freq`` checkpoints resume
(:mod:`sb3_robust.common.checkpoints`), every save is atomic, and a divergence guard is on.

:func:`sb3_robust.zoo.register_zoo` makes ``rl_zoo3.train`` use :class:`RobustExperimentManager`, for every
algorithm (the zoo's own ``td3``, ``sac``, ... too).
"""

from __future__ import annotations

import contextlib
import inspect
import numbers
import os
import re
import shutil
import sys
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import rl_zoo3
from packaging.version import Version
from rl_zoo3.callbacks import SaveVecNormalizeCallback
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import ALGOS
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from sb3_robust.common.callbacks import DivergenceError, DivergenceGuard
from sb3_robust.common.checkpoints import STATE_FILE, ResumableCheckpoint, check_checkpoint, read_checkpoint_state
from sb3_robust.common.files import atomic_save
from sb3_robust.zoo import UsageError
from sb3_robust.zoo.options import RunOptions

if TYPE_CHECKING:
    import optuna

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


_MISSING = object()


def _set_divergence_guard(model: BaseAlgorithm, on: bool) -> None:
    """
    Turn the guard that sb3_robust's algorithms add in ``learn()`` (``DivergenceGuardMixin``) on or off; other
    algorithms (the zoo's ``td3``, ...) have none and are left as they are.

    :param model: the model
    :param on: the setting
    """
    if type(model).__module__.startswith("sb3_robust.") or hasattr(model, "divergence_guard"):
        guarded: Any = model  # DivergenceGuardMixin's attribute, not BaseAlgorithm's
        guarded.divergence_guard = on


class _TrialId(int):
    """A trial id that is true even when it is 0, for the truthiness test of :func:`trial_id_zero_is_ignored`."""

    def __bool__(self) -> bool:
        return True


#: the options the next :class:`RobustExperimentManager` takes (the CLI replaces them for its run)
RUN_OPTIONS = RunOptions()


def run_options(options: RunOptions) -> None:
    """
    Set the options of the managers built from now on (the ``sb3-robust`` CLI calls it before rl_zoo3's train).

    :param options: the options
    """
    global RUN_OPTIONS
    RUN_OPTIONS = options


class AtomicEvalCallback(EvalCallback):
    """
    SB3's ``EvalCallback`` whose ``best_model.zip`` is written atomically, whatever the algorithm (SB3's zoo
    algorithms write theirs in place).

    :param args: SB3's ``EvalCallback`` arguments
    :param best_model_save_path: the folder of ``best_model.zip`` (``None``: not saved)
    :param kwargs: SB3's ``EvalCallback`` keyword arguments
    """

    def __init__(self, *args: Any, best_model_save_path: str | None = None, **kwargs: Any) -> None:
        kwargs["best_model_save_path"] = None  # SB3 does not save it: _on_step does, atomically
        super().__init__(*args, **kwargs)
        self.atomic_best_model_save_path = best_model_save_path

    def _init_callback(self) -> None:
        super()._init_callback()
        if self.atomic_best_model_save_path is not None:
            os.makedirs(self.atomic_best_model_save_path, exist_ok=True)

    def _on_step(self) -> bool:
        best = self.best_mean_reward
        # callback_on_new_best (the VecNormalize statistics) runs inside; the model is saved right after it
        continue_training = super()._on_step()
        if self.best_mean_reward > best and self.atomic_best_model_save_path is not None:
            atomic_save(self.model.save, os.path.join(self.atomic_best_model_save_path, "best_model"), "zip")
        return continue_training


class AtomicSaveVecNormalizeCallback(SaveVecNormalizeCallback):
    """rl_zoo3's ``SaveVecNormalizeCallback``, writing ``vecnormalize.pkl`` atomically."""

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            vec_normalize = self.model.get_vec_normalize_env()
            if vec_normalize is not None:
                name = f"{self.name_prefix}_{self.num_timesteps}_steps.pkl" if self.name_prefix else "vecnormalize.pkl"
                atomic_save(lambda path: vec_normalize.save(str(path)), os.path.join(self.save_path, name))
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

    Tuning (``-optimize``): the study lives in the embedded journal file ``<log folder>/<algo>/optuna.log`` unless
    ``--storage`` names another (a journal file or ``postgresql://...``), under the name ``<algo>_<env>`` unless
    ``--study-name`` is given, so that rerunning a command resumes its study. ``--n-trials`` (or
    ``--max-total-trials``) is the study's total of finished trials, over all workers and restarts. Each worker
    samples with its own seed; a trial whose worker died is failed and retried (see :mod:`sb3_robust.zoo.tuning`);
    a trial whose training diverges is pruned. At the end a report is written to
    ``<log folder>/<algo>/report_<study>/``.

    Training: ``--save-freq N`` writes a resumable checkpoint (model, replay buffer, ``VecNormalize`` statistics,
    counters) every N steps to ``<run>/checkpoints/``; ``-i <run>/checkpoints/step_.../model.zip`` (what
    ``sb3-robust train --resume <run>`` passes) continues that run in its folder with the same step counter and
    buffer. Final models, ``best_model.zip`` and ``vecnormalize.pkl`` are written atomically, and a
    :class:`~sb3_robust.common.callbacks.DivergenceGuard` stops a run that diverges.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.options = replace(RUN_OPTIONS, tuning=replace(RUN_OPTIONS.tuning))
        self._study_total: int | None = None
        self._sampler_seed: int | None = None
        self.storage_given = self.storage
        if self.optimize_hyperparameters or self.trial_id is not None:
            self._check_tuning_args()
            if self.study_name is None:
                self.study_name = f"{self.algo}_{self.env_name.gym_id}"
            self._storage: optuna.storages.BaseStorage | None = None
            self.tuning_storage()  # a bad --storage is reported before anything runs
            # rl_zoo3 loads --trial-id only when self.storage is set: the embedded default counts
            self.storage = self.storage_given or str(Path(self.log_folder) / self.algo / "optuna.log")
        if self.options.seeds is not None:
            self._check_stacked_algorithm()
        # rl_zoo3 reads -n <= 0 as "not given" and trains the config's budget: -n is checked for every run
        # (-1, rl_zoo3's "not given", is caught by the CLI, which sees whether -n was given)
        if self.n_timesteps != -1 and self.n_timesteps < 1:
            raise UsageError(f"argument -n/--n-timesteps: must be >= 1, got {self.n_timesteps}")
        # A checkpoint of ours (-i .../checkpoints/step_N/model.zip): continue that run, in its folder
        self.checkpoint: Path | None = None
        if self.continue_training and (Path(self.trained_agent).parent / STATE_FILE).is_file():
            self.checkpoint = Path(self.trained_agent).parent
            try:
                check_checkpoint(self.checkpoint)
            except ValueError as error:
                raise UsageError(f"argument -i/--trained-agent: {error}") from None
            run_dir = self.checkpoint.parent.parent if self.checkpoint.parent.name == "checkpoints" else None
            if run_dir is not None:
                self.save_path = str(run_dir)
                self.params_path = f"{self.save_path}/{self.env_name}"

    def _check_tuning_args(self) -> None:
        """Check the tuning arguments before anything runs, raising :class:`UsageError` naming the argument."""
        self.options.tuning.check()
        checks: list[tuple[str, Any, int]] = [
            ("--n-jobs", self.n_jobs, 1),
            ("--n-startup-trials", self.n_startup_trials, 0),
            ("--eval-episodes", self.n_eval_episodes, 1),
        ]
        if self.optimize_hyperparameters:
            checks.append(("--n-trials", self.n_trials, 1))
        if self.max_total_trials is not None:
            checks.append(("--max-total-trials", self.max_total_trials, 1))
        if self.n_evaluations is not None:
            checks.append(("--n-evaluations", self.n_evaluations, 1))
        if self.trial_id is not None:
            checks.append(("--trial-id", int(self.trial_id), 0))
        for flag, value, low in checks:
            if value < low:
                raise UsageError(f"argument {flag}: must be >= {low}, got {value}")
        if self.study_name is not None and not self.study_name.strip():
            raise UsageError("argument --study-name: must not be empty")
        if self.optimize_hyperparameters and self.trial_id is not None:
            raise UsageError("argument --trial-id: it trains with a stored trial, it cannot be used with -optimize")
        if self.optimize_hyperparameters and self.continue_training:
            raise UsageError("argument -i/--trained-agent: it cannot be used with -optimize")

    # ----------------------------------------------------------------------------------------------- tuning
    # The tuning methods import optuna and sb3_robust.zoo.tuning when they run: a training run imports neither.

    def tuning_storage(self) -> optuna.storages.BaseStorage:
        """The study's storage: ``--storage``, or the embedded journal file ``<log folder>/<algo>/optuna.log``."""
        from sb3_robust.zoo.tuning import make_storage

        if getattr(self, "_storage", None) is None:
            default = Path(self.log_folder) / self.algo / "optuna.log"
            self._storage = make_storage(self.storage_given, default, self.options.tuning)
        assert self._storage is not None
        return self._storage

    def _storage_label(self) -> str:
        """The storage as messages name it."""
        from sb3_robust.zoo.tuning import mask_url

        if self.storage_given is None:
            return str(Path(self.log_folder) / self.algo / "optuna.log")
        return mask_url(self.storage_given)

    def load_trial(self, storage: str, study_name: str, trial_id: int | None = None, convert: bool = True) -> dict[str, Any]:
        """
        The parameters of a stored trial (``--trial-id``) or of the best trial, as constructor arguments.

        :param storage: ignored: the run's storage is used (``--storage`` or the embedded default)
        :param study_name: the study
        :param trial_id: the trial number (``None``: the best trial)
        :param convert: convert the sampled parameters to constructor arguments (rl_zoo3's converters)
        :return: the parameters
        :raises UsageError: for an unknown study, a trial that does not exist or did not complete
        """
        import optuna
        from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER

        from sb3_robust.zoo.tuning import completed_trial, load_existing_study

        study = load_existing_study(self.tuning_storage(), study_name, self._storage_label())
        if trial_id is None:
            if not study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
                raise UsageError(f"argument --study-name: study {study_name!r} has no complete trial yet")
            params = dict(study.best_trial.params)
        else:
            params = dict(completed_trial(study, int(trial_id)).params)
        if convert and self.algo in HYPERPARAMS_CONVERTER:
            return HYPERPARAMS_CONVERTER[self.algo](params)
        return params

    def objective(self, trial: optuna.Trial) -> float:
        """
        rl_zoo3's objective with a divergence guard, and a diverging trial pruned; with ``--no-divergence-guard``
        the trial's model trains without any guard (``model.divergence_guard = False`` on sb3_robust's algorithms,
        whose ``learn()`` would add one).

        :param trial: the trial
        :return: the trial's last mean evaluation reward
        """
        import optuna

        from sb3_robust.zoo.tuning import DIVERGED_ATTR

        specified = self.specified_callbacks
        algo_class = ALGOS[self.algo]
        if self.options.divergence_guard:
            listed = specified if isinstance(specified, list) else ([] if specified is None else [specified])
            self.specified_callbacks = [*listed, "sb3_robust.common.callbacks.DivergenceGuard"]
        else:
            # ExperimentManager.objective (rl_zoo3/exp_manager.py, 2.9.2) builds the trial's model inline as
            # ALGOS[self.algo](...): for the duration of the trial that entry builds it with the guard off
            def unguarded(*args: Any, **kwargs: Any) -> BaseAlgorithm:
                model = algo_class(*args, **kwargs)
                _set_divergence_guard(model, False)
                return model

            ALGOS[self.algo] = unguarded  # type: ignore[assignment]
        try:
            return super().objective(trial)
        except DivergenceError as error:
            trial.set_user_attr(DIVERGED_ATTR, str(error))
            print(f"Trial {trial.number} pruned: {error}")
            raise optuna.TrialPruned(str(error)) from error
        finally:
            self.specified_callbacks = specified
            ALGOS[self.algo] = algo_class

    def hyperparameters_optimization(self) -> None:
        """
        Run this worker's share of the study (until it has ``--n-trials`` finished trials), then write the report
        (unless this process is one of the workers of ``--n-workers``, whose launcher writes it).
        """
        import optuna

        from sb3_robust.zoo.tuning import n_finished, run_study, worker_seed

        options = self.options.tuning
        if self.tensorboard_log is not None:
            warnings.warn("Tensorboard log is deactivated when running hyperparameter optimization", stacklevel=2)
            self.tensorboard_log = None
        storage = self.tuning_storage()
        assert self.study_name is not None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study = optuna.create_study(
                storage=storage,
                study_name=self.study_name,
                load_if_exists=True,
                direction="maximize",
                pruner=self._create_pruner(self.pruner),
            )
        # Each worker its own seed (``--seed`` mixed with the worker, the process and the study's size)
        self._sampler_seed = worker_seed(self.seed, options.worker_index or 0, len(study.trials))
        seed, self.seed = self.seed, self._sampler_seed
        try:
            study.sampler = self._create_sampler(self.sampler)
        finally:
            self.seed = seed
        if "command" not in study.user_attrs:
            study.set_user_attr("command", " ".join(sys.orig_argv))
            for key in sorted(self._hyperparams):
                study.set_user_attr(key, str(self._hyperparams[key]))
        total = self.max_total_trials if self.max_total_trials is not None else self.n_trials
        self._study_total = total
        if options.mode != "run":
            if options.mode == "report":
                self.write_report(study)
            return
        done = n_finished(study)
        if self.verbose > 0:
            print(
                f"Study {self.study_name!r} in {self._storage_label()}: {done} of {total} trials finished, "
                f"sampler {self.sampler} (seed {self._sampler_seed}), pruner {self.pruner}"
            )
        with contextlib.suppress(KeyboardInterrupt):
            run_study(study, self.objective, total, n_jobs=self.n_jobs, sampler_seed=self._sampler_seed)
        if options.worker_index is None:
            self.write_report(study)

    def report_dir(self) -> Path:
        """Where the study's report goes: ``<log folder>/<algo>/report_<study>/``."""
        from sb3_robust.zoo.tuning import safe_name

        assert self.study_name is not None
        return Path(self.log_folder) / self.algo / f"report_{safe_name(self.study_name)}"

    def write_report(self, study: optuna.Study | None = None) -> dict[str, Path]:
        """
        Print the best trial and write the study's report (:func:`~sb3_robust.zoo.tuning_report.write_tuning_report`).

        :param study: the study (default: loaded from the run's storage)
        :return: the files written
        """
        import optuna

        from sb3_robust.zoo.tuning import load_existing_study, n_finished
        from sb3_robust.zoo.tuning_report import SURPLUS_STATE, trial_counts, write_tuning_report

        if study is None:
            assert self.study_name is not None
            study = load_existing_study(self.tuning_storage(), self.study_name, self._storage_label())
        command = f"sb3-robust train --algo {self.algo} --env {self.env_name.gym_id} --study-name {self.study_name}"
        if self.storage_given is not None:
            command += f" --storage {self.storage_given}"
        if self.log_folder != "logs" and self.storage_given is None:
            command += f" -f {self.log_folder}"
        paths = write_tuning_report(study, self.report_dir(), command)
        finished = n_finished(study)
        print(f"Finished trials: {finished} of {self._study_total or finished}")
        counts = trial_counts(study)
        print("Trials: " + ", ".join(f"{count} {state}" for state, count in counts.items()))
        if SURPLUS_STATE in counts:
            print(f"{counts[SURPLUS_STATE]} {SURPLUS_STATE}: not run, the study total was reached by other trials")
        complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        if complete:
            best = study.best_trial
            print(f"Best trial: {best.number}, value {best.value}")
            for key, value in best.params.items():
                print(f"    {key}: {value}")
        else:
            print("No trial has completed yet.")
        print(f"Report written to {self.report_dir()}")
        return paths

    # --------------------------------------------------------------------------------------- training runs

    def setup_experiment(self) -> tuple[BaseAlgorithm, dict[str, Any]] | None:
        """
        rl_zoo3's set-up (config, env, model), with every bad hyperparameter a :class:`UsageError` before training:
        a value that the algorithm refuses while the model is built or loaded (``-params alpha:1.5``, a wrong type)
        names ``-params`` where the value came from there. Tuning checks the config and ``-params`` the same way,
        on a model built without networks, before the first trial. With ``--no-divergence-guard`` the model
        trains without a guard (``model.divergence_guard = False`` on sb3_robust's algorithms).

        :return: the model and the saved hyperparameters (``None`` when tuning)
        """
        self._building_model = False
        existed = os.path.isdir(self.save_path)
        try:
            result = super().setup_experiment()
            if result is None and self.options.tuning.mode != "report":
                self._check_trial_arguments()
            if result is not None and self.options.seeds is not None:
                # MultiSeed's own checks (what it does not stack, its normalize settings) are hyperparameter errors too
                result = self._multiseed(*result)
        except (ValueError, TypeError) as error:
            if not self._building_model:
                raise
            if not existed:
                # the run folder this call created (its monitor file only): not to be taken for a run later
                shutil.rmtree(self.save_path, ignore_errors=True)
            if isinstance(error, UsageError):
                raise
            raise self._hyperparameter_error(error) from error
        if result is not None and self.options.seeds is not None:
            return result
        if result is not None:
            self._guard_saved = vars(result[0]).get("divergence_guard", _MISSING)
            if not self.options.divergence_guard:
                _set_divergence_guard(result[0], False)
        return result

    def _load_multiseed(self, env: Any) -> Any:
        """``--resume`` of a ``--seeds`` run: the MultiSeed of its checkpoint, with the replay buffer and streams."""
        from sb3_robust.common.checkpoints import REPLAY_BUFFER_FILE
        from sb3_robust.multiseed import MultiSeed

        env.close()
        if self.checkpoint is None:
            raise UsageError("argument --seeds: not with -i/--trained-agent (a stacked run starts from new agents)")
        state = read_checkpoint_state(self.checkpoint)
        if state.get("seeds") != self.options.seeds:
            raise UsageError(
                f"argument --seeds: the checkpoint {str(self.checkpoint)!r} trained seeds {state.get('seeds')}, "
                f"not {self.options.seeds}"
            )
        multi = MultiSeed.load(
            self.checkpoint / "model.zip",
            env=self.env_name.gym_id,
            device=self.device,
            env_kwargs=self.env_kwargs,
            wrapper_class=self.env_wrapper,
        )
        from sb3_robust.multiseed.multiseed import check_normalize

        wanted = check_normalize(self._normalize_settings())
        if multi.normalize != wanted:
            raise UsageError(
                f"argument --seeds: the checkpoint {str(self.checkpoint)!r} normalises with {multi.normalize}, the "
                f"config block and -params with {wanted}: resume with the settings it was trained with"
            )
        multi.load_replay_buffer(self.checkpoint / REPLAY_BUFFER_FILE)
        multi.tensorboard_log = self.tensorboard_log
        multi.verbose = self.verbose
        return multi

    def _normalize_settings(self) -> dict[str, Any] | None:
        """The config's ``normalize`` as MultiSeed takes it: rl_zoo3's VecNormalize arguments (its ``gamma`` the
        algorithm's), each agent's statistics built with them; None without ``normalize``."""
        return dict(self.normalize_kwargs) if self.normalize else None

    def _check_stacked_algorithm(self) -> None:
        """``--seeds`` with an algorithm that MultiSeed does not stack: a usage error before any folder is made."""
        from sb3_robust.multiseed.multiseed import UPDATES

        if ALGOS[self.algo] not in UPDATES:
            names = ", ".join(sorted(key for key, value in ALGOS.items() if value in UPDATES))
            raise UsageError(f"argument --seeds: {self.algo} is not stacked (MultiSeed trains {names})")

    def _multiseed(self, model: BaseAlgorithm, saved_hyperparams: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        """
        ``--seeds``: the run's hyperparameters and env, as a :class:`~sb3_robust.MultiSeed` of one agent per seed.
        Its own checks replace the divergence guard; evaluation during training (one model at a time) is dropped.

        :param model: the single model rl_zoo3 built (its env is closed; it only checked the hyperparameters)
        :param saved_hyperparams: the hyperparameters saved with the run
        :return: the MultiSeed and the saved hyperparameters
        """
        from sb3_robust.multiseed import MultiSeed

        self.callbacks = [callback for callback in self.callbacks if not isinstance(callback, EvalCallback | DivergenceGuard)]
        if isinstance(model, MultiSeed):  # resumed from its checkpoint
            return model, saved_hyperparams
        algorithm = ALGOS[self.algo]
        stacked_only = [
            (self.n_envs != 1, f"n_envs {self.n_envs} (one env per agent)"),
            (bool(self.frame_stack), "frame_stack"),
            (self.vec_env_wrapper is not None, "a vec_env_wrapper"),
        ]
        for present, what in stacked_only:
            if present:
                raise UsageError(f"argument --seeds: the config block sets {what}, which a stacked run does not take")
        assert model.env is not None
        model.env.close()
        hyperparams = dict(self._hyperparams)
        policy = hyperparams.pop("policy")
        multi = MultiSeed(
            algorithm,
            policy,
            self.env_name.gym_id,
            seeds=list(self.options.seeds or ()),
            env_kwargs=self.env_kwargs,
            wrapper_class=self.env_wrapper,
            tensorboard_log=self.tensorboard_log,
            verbose=self.verbose,
            device=self.device,
            normalize=self._normalize_settings(),
            **hyperparams,
        )
        print(f"Training {len(multi.seeds)} agents in one process (seeds {multi.seeds})")
        return multi, saved_hyperparams

    def _check_trial_arguments(self) -> None:
        """Build the model of the config and ``-params`` without its networks (the algorithm's checks run)."""
        algo = ALGOS[self.algo]
        if "_init_setup_model" not in inspect.signature(algo).parameters:
            return
        self._building_model = True
        env = self.create_envs(1, no_log=True)
        try:
            builder: Any = algo  # our algorithms take SB3's _init_setup_model (checked above)
            builder(env=env, seed=None, device="cpu", _init_setup_model=False, **self._hyperparams)
        finally:
            env.close()

    def _hyperparameter_error(self, error: Exception) -> UsageError:
        """
        A one-line error for a hyperparameter refused while the model is built: ``argument -params: ...`` where
        the message names a ``-params`` key, else naming the config (or ``-i``, for a model file it refuses).

        :param error: the algorithm's error
        :return: the error to raise
        """
        text = str(error).strip()
        message = text.splitlines()[0] if text else type(error).__name__
        given = [key for key in self.custom_hyperparams or {} if re.search(rf"\b{re.escape(str(key))}\b", message)]
        if given:
            return UsageError(f"argument -params: {message}")
        if self.continue_training and not isinstance(error, TypeError) and self.trained_agent in message:
            return UsageError(f"argument -i/--trained-agent: {message}")
        return UsageError(f"the hyperparameters of {self.algo} for {self.env_name.gym_id} (from {self.config}): {message}")

    def _preprocess_action_noise(
        self, hyperparams: dict[str, Any], saved_hyperparams: dict[str, Any], env: Any
    ) -> dict[str, Any]:
        # ExperimentManager.setup_experiment (rl_zoo3/exp_manager.py, 2.9.2) calls it right before it builds or
        # loads the model: from here on a ValueError or TypeError is a hyperparameter the algorithm refuses
        # (the noise keys, noise_type and noise_std, are gone from the constructor arguments it returns)
        self._building_model = True
        hyperparams = super()._preprocess_action_noise(hyperparams, saved_hyperparams, env)
        self._check_keys(hyperparams)
        return hyperparams

    def create_log_folder(self) -> None:
        """
        Create the run folder, except when tuning: a tuning run writes nothing there, and an empty run folder
        would be the latest run that ``enjoy`` and ``--exp-id 0`` pick.
        """
        if not self.optimize_hyperparameters:
            super().create_log_folder()

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> Any:
        """
        rl_zoo3's envs; when tuning, with no monitor file in the run folder (nothing else of a tuning run goes
        there, see :meth:`create_log_folder`).

        :param n_envs: how many envs
        :param eval_env: envs for evaluation
        :param no_log: no monitor file
        :return: the vectorised env
        """
        return super().create_envs(n_envs, eval_env=eval_env, no_log=no_log or self.optimize_hyperparameters)

    def create_callbacks(self) -> None:
        """
        rl_zoo3's callbacks with our checkpoints (:class:`~sb3_robust.common.checkpoints.ResumableCheckpoint`
        instead of SB3's ``CheckpointCallback``), atomic evaluation saves, and the divergence guard.
        """
        save_freq, self.save_freq = self.save_freq, -1
        try:
            super().create_callbacks()
        finally:
            self.save_freq = save_freq
        for index, callback in enumerate(self.callbacks):
            if type(callback) is EvalCallback:
                self.callbacks[index] = self._atomic_eval_callback(callback)
        if save_freq > 0:
            self.callbacks.append(
                ResumableCheckpoint(
                    save_freq=save_freq,
                    save_path=os.path.join(self.save_path, "checkpoints"),
                    env_name=str(self.env_name),
                    keep=self.options.keep_checkpoints,
                    verbose=self.verbose,
                )
            )
        if self.options.divergence_guard and not self.optimize_hyperparameters:
            self.callbacks.append(DivergenceGuard())

    def _atomic_eval_callback(self, callback: EvalCallback) -> AtomicEvalCallback:
        """The same evaluation, saving its best model and statistics atomically."""
        on_new_best = callback.callback_on_new_best
        if isinstance(on_new_best, SaveVecNormalizeCallback):
            on_new_best = AtomicSaveVecNormalizeCallback(save_freq=1, save_path=self.params_path)
        return AtomicEvalCallback(
            callback.eval_env,
            callback_on_new_best=on_new_best,
            best_model_save_path=callback.best_model_save_path,
            n_eval_episodes=callback.n_eval_episodes,
            log_path=self.save_path,
            eval_freq=callback.eval_freq,
            deterministic=callback.deterministic,
        )

    def learn(self, model: BaseAlgorithm) -> None:
        """
        Train, as rl_zoo3 does; a run resumed from a checkpoint continues its step counter up to ``-n`` (with
        ``reset_num_timesteps=False``: no second warm-up, the schedules where they were).

        :param model: the model
        """
        if self.checkpoint is None:
            super().learn(model)
            return
        remaining = self.n_timesteps - model.num_timesteps
        print(f"Resuming from {self.checkpoint} at step {model.num_timesteps}: {max(remaining, 0)} steps to go")
        if remaining <= 0:
            return
        # rl_zoo3's learn() (rl_zoo3/exp_manager.py, 2.9.2) with the budget left and reset_num_timesteps=False
        kwargs: dict[str, Any] = {}
        if self.log_interval > -1:
            kwargs["log_interval"] = self.log_interval
        elif self.log_interval < -1:
            kwargs["log_interval"] = None
        if self.callbacks:
            kwargs["callback"] = self.callbacks
        try:
            model.learn(remaining, reset_num_timesteps=False, **kwargs)
        except KeyboardInterrupt:
            pass  # as rl_zoo3: the model is saved
        finally:
            if self.callbacks:
                self.callbacks[0].on_training_end()
            assert model.env is not None
            with contextlib.suppress(EOFError):
                model.env.close()

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: Any) -> BaseAlgorithm:
        if self.options.seeds is not None:
            return self._load_multiseed(env)
        model = super()._load_pretrained_agent(hyperparams, env)
        if self.checkpoint is not None:
            state = read_checkpoint_state(self.checkpoint)
            if model.num_timesteps != state["num_timesteps"]:
                raise UsageError(
                    f"argument -i/--trained-agent: the checkpoint's model is at step {model.num_timesteps}, its "
                    f"state.json at {state['num_timesteps']}"
                )
        return model

    def save_trained_model(self, model: BaseAlgorithm) -> None:
        """
        Save the final model (and the replay buffer with ``--save-replay-buffer``, the ``VecNormalize``
        statistics), each atomically, for every algorithm.

        :param model: the model
        """
        print(f"Saving to {self.save_path}")
        if self.options.seeds is not None:  # a MultiSeed: all agents in one file, and each as its own run's model
            stacked: Any = model
            stacked.save(f"{self.save_path}/{self.env_name}_seeds.zip")
            for seed, agent in zip(stacked.seeds, stacked.models(), strict=True):
                os.makedirs(f"{self.save_path}/seed_{seed}", exist_ok=True)
                atomic_save(agent.save, f"{self.save_path}/seed_{seed}/{self.env_name}", "zip")
                self._save_agent_statistics(agent, f"{self.save_path}/seed_{seed}")
            return
        # the saved model keeps its own guard setting (not --no-divergence-guard of this run)
        saved = getattr(self, "_guard_saved", _MISSING)
        if "divergence_guard" in vars(model) or saved is not _MISSING:
            guarded: Any = model  # DivergenceGuardMixin's attribute, not BaseAlgorithm's
            if saved is _MISSING:
                del guarded.divergence_guard
            else:
                guarded.divergence_guard = saved
        atomic_save(model.save, f"{self.save_path}/{self.env_name}", "zip")
        if hasattr(model, "save_replay_buffer") and self.save_replay_buffer:
            print("Saving replay buffer")
            atomic_save(model.save_replay_buffer, os.path.join(self.save_path, "replay_buffer.pkl"), "pkl")
        if self.normalize:
            vec_normalize = model.get_vec_normalize_env()
            assert vec_normalize is not None
            atomic_save(lambda path: vec_normalize.save(str(path)), os.path.join(self.params_path, "vecnormalize.pkl"))

    def _save_agent_statistics(self, agent: BaseAlgorithm, folder: str) -> None:
        """
        A ``--seeds`` agent's VecNormalize statistics (if it normalises) where a separate run keeps them,
        ``<folder>/<env>/vecnormalize.pkl``, atomically.

        :param agent: the exported agent
        :param folder: its own run folder, ``<run>/seed_<s>``
        """
        vec_normalize = agent.get_vec_normalize_env()
        if vec_normalize is not None:
            os.makedirs(f"{folder}/{self.env_name}", exist_ok=True)
            atomic_save(lambda path: vec_normalize.save(str(path)), f"{folder}/{self.env_name}/vecnormalize.pkl")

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
        if self.checkpoint is not None:
            # A resumed run appends to its monitor files instead of truncating them
            self.monitor_kwargs = {**self.monitor_kwargs, "override_existing": False}
        # A plain-YAML config writes monitor_kwargs' keywords as lists; SB3's Monitor concatenates them with tuples
        self.monitor_kwargs = {
            key: tuple(value) if key in ("info_keywords", "reset_keywords") and isinstance(value, list) else value
            for key, value in self.monitor_kwargs.items()
        }
        self._fit_warm_up(processed[0])
        return processed

    def _check_keys(self, hyperparams: dict[str, Any]) -> None:
        """
        Refuse a constructor argument that the algorithm does not have, before anything is built.

        :param hyperparams: the constructor arguments
        :raises UsageError: naming ``-params`` (or the config) and the key
        """
        algo = ALGOS.get(self.algo)
        if algo is None:
            return
        parameters = inspect.signature(algo).parameters
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
            return
        for key in hyperparams:
            if key not in parameters:
                where = "argument -params" if key in (self.custom_hyperparams or {}) else f"the config {self.config}"
                raise UsageError(f"{where}: unknown key {key!r}: {algo.__name__} has no argument {key!r}")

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
    "RUN_OPTIONS",
    "TRIAL_ID_WORKAROUND",
    "WARM_UP_FRACTION",
    "AtomicEvalCallback",
    "AtomicSaveVecNormalizeCallback",
    "RobustExperimentManager",
    "RunOptions",
    "resolve_replay_buffer_class",
    "run_options",
    "trial_id_zero_is_ignored",
]
