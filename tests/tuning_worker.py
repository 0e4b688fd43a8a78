"""
A tuning worker for the kill tests of tests/test_tuning.py: the package's storage, study total and retry
machinery (``make_storage``, ``run_study``, ``worker_seed``) around a cheap objective that sleeps.

Usage: ``python tests/tuning_worker.py STORAGE STUDY TOTAL SLEEP MARKER_DIR [HEARTBEAT GRACE]``. Each trial writes
``MARKER_DIR/<trial number>-<pid>`` when it starts, so a test can kill a worker mid-trial.
"""

import os
import sys
import time
from pathlib import Path

import optuna

from sb3_robust.zoo.tuning import TuningOptions, make_storage, run_study, worker_seed


def main() -> None:
    storage_arg, study_name, total, sleep, markers = sys.argv[1:6]
    heartbeat = int(sys.argv[6]) if len(sys.argv) > 6 else 1
    grace = int(sys.argv[7]) if len(sys.argv) > 7 else 30
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    options = TuningOptions(n_workers=2, heartbeat_interval=heartbeat, grace_period=grace)
    storage = make_storage(storage_arg, storage_arg, options)
    study = optuna.create_study(storage=storage, study_name=study_name, load_if_exists=True, direction="maximize")
    seed = worker_seed(0, 0, len(study.trials))  # the same --seed for every worker, as a user would pass
    study.sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=3)

    def objective(trial: optuna.Trial) -> float:
        x = trial.suggest_float("x", -10.0, 10.0)
        layers = trial.suggest_categorical("layers", [1, 2, 3])
        (Path(markers) / f"{trial.number}-{os.getpid()}").touch()
        time.sleep(float(sleep))
        return -(x**2) - layers

    run_study(study, objective, int(total), sampler_seed=seed)


if __name__ == "__main__":
    main()
