"""
Bridge to rl_zoo3: registers the sb3_robust algorithms, their optuna samplers and their default configs.

rl_zoo3 reads ``rl_zoo3.utils.ALGOS`` when ``train()`` builds its parser, so :func:`register_zoo` must run first;
the ``sb3-robust`` console script does this.
"""

from importlib.resources import files
from pathlib import Path

from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_robust.ar_ddpg import ActionRobustDDPG

#: algorithm name (``--algo``) → class
ALGOS: dict[str, type[BaseAlgorithm]] = {
    "ar_ddpg": ActionRobustDDPG,
}


def config_path(algo: str) -> Path:
    """
    Path of the shipped rl-zoo config ``zoo_configs/<algo>.yml``.

    :param algo: algorithm name, e.g. ``"ar_ddpg"``
    :return: the path (it may not exist for algorithms we do not ship a config for)
    """
    return Path(str(files("sb3_robust.zoo_configs").joinpath(f"{algo}.yml")))


class _TrialId(int):
    """A trial id that is true even when it is 0 (rl_zoo3 2.9 tests ``if ... and self.trial_id:``)."""

    def __bool__(self) -> bool:
        return True


def _experiment_manager_class() -> type:
    """rl_zoo3's ExperimentManager, with ``--trial-id 0`` honoured (upstream silently ignores trial 0)."""
    from rl_zoo3.exp_manager import ExperimentManager

    class RobustExperimentManager(ExperimentManager):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            if self.trial_id is not None:
                self.trial_id = _TrialId(self.trial_id)

    return RobustExperimentManager


def register_zoo() -> None:
    """
    Add the sb3_robust algorithms to rl_zoo3's ALGOS, HYPERPARAMS_SAMPLER and HYPERPARAMS_CONVERTER, and make
    ``rl_zoo3.train`` use an ExperimentManager that honours ``--trial-id 0`` (idempotent).
    """
    import rl_zoo3
    import rl_zoo3.enjoy
    import rl_zoo3.exp_manager
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.train
    import rl_zoo3.utils

    from sb3_robust.zoo.samplers import SAMPLERS

    # train.py, enjoy.py and the package namespace import ALGOS by name: they share the same dict object
    rl_zoo3.utils.ALGOS.update(ALGOS)
    for algo, (sampler, converter) in SAMPLERS.items():
        rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER[algo] = sampler
        rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER[algo] = converter
    if not getattr(rl_zoo3.train.ExperimentManager, "_sb3_robust", False):
        manager = _experiment_manager_class()
        manager._sb3_robust = True
        rl_zoo3.train.ExperimentManager = manager


__all__ = ["ALGOS", "config_path", "register_zoo"]
