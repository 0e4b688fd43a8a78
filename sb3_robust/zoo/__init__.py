"""
Bridge to rl_zoo3: registers the sb3_robust algorithms, their optuna samplers and their default configs.

rl_zoo3 reads ``rl_zoo3.utils.ALGOS`` when ``train()`` builds its parser, so :func:`register_zoo` must run first;
the ``sb3-robust`` console script does this.

Importing this package is cheap (no torch, SB3 or rl_zoo3), so that ``sb3-robust --help`` answers at once:
``ALGOS`` imports the algorithms on first access, and the ExperimentManager subclass lives in
:mod:`sb3_robust.zoo.experiment`, imported by :func:`register_zoo`.
"""

from __future__ import annotations

import importlib
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

#: algorithm name (``--algo``) → ``"module:class"``; :data:`ALGOS` imports them on first access
ALGO_CLASSES: dict[str, str] = {
    "ar_ddpg": "sb3_robust.ar_ddpg:ActionRobustDDPG",
    "gamid_td3": "sb3_robust.gamid_td3:GamidTD3",
    "aeap": "sb3_robust.aeap:AEAP",
    "cvar_reinforce": "sb3_robust.cvar_reinforce:CVaRReinforce",
    "cvar_ac": "sb3_robust.cvar_ac:CVaRActorCritic",
    "robust_dqn": "sb3_robust.robust_dqn:RobustDQN",
}


def _algos() -> dict[str, type[BaseAlgorithm]]:
    """The algorithm classes of :data:`ALGO_CLASSES`, imported (torch and SB3 with them)."""
    algos = {}
    for name, target in ALGO_CLASSES.items():
        module, _, attribute = target.partition(":")
        algos[name] = getattr(importlib.import_module(module), attribute)
    return algos


def _loaded_algos() -> dict[str, type[BaseAlgorithm]]:
    """:data:`ALGOS`, built once (the same dict object on every access)."""
    if "ALGOS" not in globals():
        globals()["ALGOS"] = _algos()
    return globals()["ALGOS"]


def __getattr__(name: str) -> Any:
    # PEP 562: ``ALGOS`` (algorithm name → class) is built on first access, which imports torch and SB3
    if name == "ALGOS":
        return _loaded_algos()
    raise AttributeError(f"module 'sb3_robust.zoo' has no attribute {name!r}")


class UsageError(ValueError):
    """A bad command-line argument: the ``sb3-robust`` CLI prints the message on one line and exits with status 2."""


def config_path(algo: str) -> Path:
    """
    Path of the shipped rl-zoo config ``zoo_configs/<algo>.yml``.

    :param algo: algorithm name, e.g. ``"ar_ddpg"``
    :return: the path (it may not exist for algorithms we do not ship a config for)
    """
    return Path(str(files("sb3_robust.zoo_configs").joinpath(f"{algo}.yml")))


def register_zoo() -> None:
    """
    Add the sb3_robust algorithms to rl_zoo3's ALGOS, HYPERPARAMS_SAMPLER and HYPERPARAMS_CONVERTER, and make
    ``rl_zoo3.train`` use :class:`~sb3_robust.zoo.experiment.RobustExperimentManager` (idempotent).
    """
    import rl_zoo3
    import rl_zoo3.enjoy
    import rl_zoo3.exp_manager
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.train
    import rl_zoo3.utils

    from sb3_robust.zoo.experiment import RobustExperimentManager
    from sb3_robust.zoo.samplers import SAMPLERS

    # train.py, enjoy.py and the package namespace import ALGOS by name: they share the same dict object
    rl_zoo3.utils.ALGOS.update(_loaded_algos())
    for algo, (sampler, converter) in SAMPLERS.items():
        rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER[algo] = sampler
        rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER[algo] = converter
    # train() builds its manager from the name ExperimentManager in rl_zoo3/train.py's namespace (rl_zoo3 2.9.2)
    rl_zoo3.train.ExperimentManager = RobustExperimentManager  # type: ignore[misc]  # replacing the class is the point


__all__ = ["ALGOS", "ALGO_CLASSES", "UsageError", "config_path", "register_zoo"]  # ALGOS: served by the module __getattr__
