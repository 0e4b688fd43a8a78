"""
The main demo: train ActionRobustDDPG (PR-MDP) and SB3's DDPG on one MuJoCo task with the same networks,
budget and exploration noise, evaluate both over a body-mass grid, print the table and write a CSV and a PNG.

Run it with ``make demo`` (or ``python -m sb3_robust.demo --out demo_output``). The same training recipe,
over more seeds and with a mass-randomised DDPG as a third contender, is ``benchmarks/robustness.py``.
"""

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise

from sb3_robust import ActionRobustDDPG
from sb3_robust.evaluation import evaluate_robustness, format_table, robustness_summary, summarize, write_report
from sb3_robust.wrappers import MassShiftWrapper

#: The task and recipe of the demo (and of ``benchmarks/robustness.py``).
DEMO_ENV_ID = "InvertedDoublePendulum-v5"
DEMO_TIMESTEPS = 30_000
VARIANTS = ("ar_ddpg", "ar_ddpg_nr", "ddpg", "ddpg_mass_rand")
DEMO_MASSES = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)


def common_kwargs(env_id: str, seed: int) -> dict[str, Any]:
    """
    The settings every contender shares: networks, batch, warm-up, Gaussian exploration noise σ = 0.1.

    :param env_id: the environment id (for the action dimension)
    :param seed: the seed
    :return: constructor keyword arguments
    """
    n_actions = gym.make(env_id).action_space.shape[0]
    return dict(
        learning_starts=1_000,
        batch_size=128,
        policy_kwargs=dict(net_arch=[64, 64]),
        action_noise=NormalActionNoise(np.zeros(n_actions), 0.1 * np.ones(n_actions)),
        seed=seed,
    )


def make_model(variant: str, env_id: str, seed: int) -> BaseAlgorithm:
    """
    Build one contender.

    :param variant: ``"ar_ddpg"`` (PR-MDP, α = 0.1, N = 10), ``"ar_ddpg_nr"`` (NR-MDP, α = 0.1, N = 1), ``"ddpg"``,
        or ``"ddpg_mass_rand"``
        (DDPG trained with the masses of all bodies drawn per episode from U[0.5, 2.0])
    :param env_id: the environment id
    :param seed: the seed
    :return: the model, not trained yet
    """
    kwargs = common_kwargs(env_id, seed)
    if variant == "ar_ddpg":
        return ActionRobustDDPG("MlpPolicy", env_id, mixture="probabilistic", alpha=0.1, n_actor_steps=10, **kwargs)
    if variant == "ar_ddpg_nr":
        return ActionRobustDDPG("MlpPolicy", env_id, mixture="noisy", alpha=0.1, n_actor_steps=1, **kwargs)
    if variant == "ddpg":
        return DDPG("MlpPolicy", env_id, **kwargs)
    if variant == "ddpg_mass_rand":
        return DDPG("MlpPolicy", MassShiftWrapper(gym.make(env_id), scale_range=(0.5, 2.0)), **kwargs)
    raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")


def main(argv: Sequence[str] | None = None) -> None:
    """
    Command-line entry point.

    :param argv: arguments (default: ``sys.argv[1:]``)
    """
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default=DEMO_ENV_ID)
    parser.add_argument("--timesteps", type=int, default=DEMO_TIMESTEPS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes per mass")
    parser.add_argument("--out", default="demo_output")
    args = parser.parse_args(argv)
    th.set_num_threads(1)

    models = {}
    for variant in ("ar_ddpg", "ddpg"):
        print(f"Training {variant} on {args.env} for {args.timesteps} steps (seed {args.seed})")
        start = time.time()
        model = make_model(variant, args.env, args.seed)
        model.learn(args.timesteps, progress_bar=True)
        print(f"  {variant}: {args.timesteps / (time.time() - start):.0f} steps/s")
        models[variant] = model

    print(f"Evaluating over relative masses {list(DEMO_MASSES)}, {args.episodes} episodes each")
    df = evaluate_robustness(models, args.env, mass_scales=DEMO_MASSES, n_episodes=args.episodes, progress_bar=True)
    print(format_table(summarize(df)))
    print(format_table(robustness_summary(df)))
    paths = write_report(df, Path(args.out), prefix="demo")
    for kind, path in paths.items():
        print(f"{kind}: {path}")


if __name__ == "__main__":
    main()
