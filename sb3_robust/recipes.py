"""
Training recipes shared by the demo (``make demo``, :mod:`sb3_robust.demo`) and the benchmarks (``benchmarks/``).

One place for the settings every contender shares, so that a figure in the README, a benchmark table and a user's
own run of the same recipe are made the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3 import DDPG
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise

from sb3_robust.common.checks import check_choice, check_seed, check_str

#: The task and budget of the demo (and of ``benchmarks/robustness.py``).
DEMO_ENV_ID = "InvertedDoublePendulum-v5"
DEMO_TIMESTEPS = 30_000
#: Relative masses of the demo's evaluation grid.
DEMO_MASSES = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)
#: The contenders :func:`make_model` builds.
VARIANTS = ("ar_ddpg", "ar_ddpg_nr", "ddpg", "ddpg_mass_rand")


def common_kwargs(seed: int | None) -> dict[str, Any]:
    """
    The settings every contender shares: networks [64, 64], batch 128, a 1 000-step warm-up.

    The Gaussian exploration noise (σ = 0.1 in SB3's [-1, 1] action units) needs the action dimension and is set by
    :func:`make_model` once the model has its env.

    :param seed: the seed
    :return: constructor keyword arguments
    """
    return dict(learning_starts=1_000, batch_size=128, policy_kwargs=dict(net_arch=[64, 64]), seed=seed)


def make_model(variant: str, env_id: str = DEMO_ENV_ID, seed: int | None = 0) -> BaseAlgorithm:
    """
    Build one contender of the demo and of the robustness benchmark.

    :param variant: ``"ar_ddpg"`` (PR-MDP, α = 0.1, N = 10), ``"ar_ddpg_nr"`` (NR-MDP, α = 0.1, N = 1), ``"ddpg"``,
        or ``"ddpg_mass_rand"`` (DDPG trained with the masses of all bodies drawn per episode from U[0.5, 2.0])
    :param env_id: the environment id
    :param seed: the seed
    :return: the model, not trained yet, with Gaussian exploration noise σ = 0.1
    :raises ValueError: for an unknown variant
    """
    import gymnasium as gym

    from sb3_robust.ar_ddpg import ActionRobustDDPG
    from sb3_robust.wrappers import MassShiftWrapper

    check_choice("variant", variant, VARIANTS)
    check_str("env_id", env_id)
    kwargs = common_kwargs(check_seed("seed", seed))
    model: BaseAlgorithm
    if variant == "ar_ddpg":
        model = ActionRobustDDPG("MlpPolicy", env_id, mixture="probabilistic", alpha=0.1, n_actor_steps=10, **kwargs)
    elif variant == "ar_ddpg_nr":
        model = ActionRobustDDPG("MlpPolicy", env_id, mixture="noisy", alpha=0.1, n_actor_steps=1, **kwargs)
    elif variant == "ddpg":
        model = DDPG("MlpPolicy", env_id, **kwargs)
    else:
        model = DDPG("MlpPolicy", MassShiftWrapper(gym.make(env_id), scale_range=(0.5, 2.0)), **kwargs)
    n_actions = int(np.prod(model.action_space.shape))
    # Exploration noise ε ~ N(0, 0.1²) on the actor's action (SB3 rescales actions to [-1, 1])
    model.action_noise = NormalActionNoise(np.zeros(n_actions), 0.1 * np.ones(n_actions))
    return model


__all__ = ["DEMO_ENV_ID", "DEMO_MASSES", "DEMO_TIMESTEPS", "VARIANTS", "common_kwargs", "make_model"]
