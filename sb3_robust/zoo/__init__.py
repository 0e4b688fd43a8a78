"""
Bridge to rl_zoo3: registers the sb3_robust algorithms, their optuna samplers and their default configs.

rl_zoo3 reads ``rl_zoo3.utils.ALGOS`` when ``train()`` builds its parser, so :func:`register_zoo` must run first;
the ``sb3-robust`` console script does this.
"""

from importlib.resources import files
from pathlib import Path

from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_robust.action_robust import ActionRobustDDPG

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


def register_zoo() -> None:
    """Add the sb3_robust algorithms to rl_zoo3's ALGOS, HYPERPARAMS_SAMPLER and HYPERPARAMS_CONVERTER (idempotent)."""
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


__all__ = ["ALGOS", "config_path", "register_zoo"]
