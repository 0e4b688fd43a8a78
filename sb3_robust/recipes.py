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
from stable_baselines3.common.utils import update_learning_rate

from sb3_robust.common.checks import check_choice, check_float, check_seed, check_str

#: The task and budget of the demo (and of ``benchmarks/robustness.py``).
DEMO_ENV_ID = "InvertedDoublePendulum-v5"
DEMO_TIMESTEPS = 30_000
#: Relative masses of the demo's evaluation grid.
DEMO_MASSES = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)
#: The contenders :func:`make_model` builds.
VARIANTS = ("ar_ddpg", "ar_ddpg_nr", "ddpg", "ddpg_mass_rand")


#: Learning rates of the original ActionRobustRL code: critic 1e-3, actor (and adversary) 1e-4, Polyak τ = 0.01.
CRITIC_LEARNING_RATE = 1e-3
ACTOR_LEARNING_RATE = 1e-4
TAU = 0.01


class SplitRateDDPG(DDPG):
    """
    SB3's DDPG with the actor on its own learning rate (SB3's DDPG uses one rate for actor and critic).

    Everything else is SB3's DDPG: ``train()`` only sets the actor optimizer's rate after SB3 has set both to
    ``learning_rate``. With ``actor_learning_rate == learning_rate`` it is DDPG exactly.

    :param args: SB3 DDPG's positional arguments
    :param actor_learning_rate: the actor's learning rate (a constant)
    :param kwargs: SB3 DDPG's keyword arguments
    """

    def __init__(self, *args: Any, actor_learning_rate: float = ACTOR_LEARNING_RATE, **kwargs: Any) -> None:
        self.actor_learning_rate = check_float("actor_learning_rate", actor_learning_rate, 0.0, low_open=True)
        super().__init__(*args, **kwargs)

    def _update_learning_rate(self, optimizers: Any) -> None:
        """
        SB3's update of every optimizer to ``learning_rate``, then the actor's to ``actor_learning_rate``.

        :param optimizers: the optimizers SB3's ``train()`` passes (actor and critic)
        """
        super()._update_learning_rate(optimizers)
        update_learning_rate(self.actor.optimizer, self.actor_learning_rate)


def common_kwargs(seed: int | None) -> dict[str, Any]:
    """
    The settings every contender shares: networks [64, 64], batch 128, a 1 000-step warm-up, the critic's learning
    rate 1e-3 and τ = 0.01 (the original code's; the actor's 1e-4 is set by :func:`make_model`).

    The Gaussian exploration noise (σ = 0.1 in SB3's [-1, 1] action units) needs the action dimension and is set by
    :func:`make_model` once the model has its env.

    :param seed: the seed
    :return: constructor keyword arguments
    """
    return dict(
        learning_starts=1_000,
        batch_size=128,
        learning_rate=CRITIC_LEARNING_RATE,
        tau=TAU,
        policy_kwargs=dict(net_arch=[64, 64]),
        seed=seed,
    )


def make_model(variant: str, env_id: str = DEMO_ENV_ID, seed: int | None = 0) -> BaseAlgorithm:
    """
    Build one contender of the demo and of the robustness benchmark.

    :param variant: ``"ar_ddpg"`` (PR-MDP, α = 0.1, N = 10), ``"ar_ddpg_nr"`` (NR-MDP, α = 0.1, N = 1), ``"ddpg"``,
        or ``"ddpg_mass_rand"`` (DDPG trained with the masses of all bodies drawn per episode from U[0.5, 2.0])
    :param env_id: the environment id
    :param seed: the seed
    :return: the model, not trained yet, with Gaussian exploration noise σ = 0.1, the actors (and the adversary) on
        learning rate 1e-4, the critics on 1e-3 (DDPG as :class:`SplitRateDDPG`)
    :raises ValueError: for an unknown variant
    """
    import gymnasium as gym

    from sb3_robust.ar_ddpg import ActionRobustDDPG
    from sb3_robust.wrappers import MassShiftWrapper

    check_choice("variant", variant, VARIANTS)
    check_str("env_id", env_id)
    kwargs = common_kwargs(check_seed("seed", seed))
    model: BaseAlgorithm
    ar_kwargs = dict(actor_learning_rate=ACTOR_LEARNING_RATE, **kwargs)
    if variant == "ar_ddpg":
        model = ActionRobustDDPG("MlpPolicy", env_id, mixture="probabilistic", alpha=0.1, n_actor_steps=10, **ar_kwargs)
    elif variant == "ar_ddpg_nr":
        model = ActionRobustDDPG("MlpPolicy", env_id, mixture="noisy", alpha=0.1, n_actor_steps=1, **ar_kwargs)
    elif variant == "ddpg":
        model = SplitRateDDPG("MlpPolicy", env_id, **kwargs)
    else:
        env = MassShiftWrapper(gym.make(env_id), scale_range=(0.5, 2.0))
        model = SplitRateDDPG("MlpPolicy", env, **kwargs)
    n_actions = int(np.prod(model.action_space.shape))
    # Exploration noise ε ~ N(0, 0.1²) on the actor's action (SB3 rescales actions to [-1, 1])
    model.action_noise = NormalActionNoise(np.zeros(n_actions), 0.1 * np.ones(n_actions))
    return model


__all__ = [
    "ACTOR_LEARNING_RATE",
    "CRITIC_LEARNING_RATE",
    "DEMO_ENV_ID",
    "DEMO_MASSES",
    "DEMO_TIMESTEPS",
    "TAU",
    "VARIANTS",
    "SplitRateDDPG",
    "common_kwargs",
    "make_model",
]
