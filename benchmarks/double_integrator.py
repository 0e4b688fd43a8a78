"""
Learning benchmark on the double-integrator robot MDP: a learned policy's cost against the exact LQR optimum.

The env's optimal expected discounted return (finite-horizon discounted Riccati recursion, exact) is the oracle.
The learned policy is scored by Monte Carlo on the same initial states as the optimal policy (paired), with the
discounted cost ``-return``; the goal is ``cost <= 1.05 x optimal``.

Usage::

    python benchmarks/double_integrator.py --algos ar_ddpg ddpg --timesteps 30000 --seeds 0 1 2
"""

import argparse
import time

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.noise import NormalActionNoise

import sb3_robust  # noqa: F401  (registers DoubleIntegrator-v0)
from sb3_robust import ActionRobustDDPG
from sb3_robust.common.utils import resolve_activation_fn

ENV_ID = "DoubleIntegrator-v0"


def discounted_cost(env: gym.Env, act, seeds: range, gamma: float) -> np.ndarray:
    """Discounted cost of ``act(obs, t)`` from the initial states drawn with each seed."""
    costs = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        total, t, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs, t))
            total -= gamma**t * reward
            t += 1
            done = terminated or truncated
        costs.append(total)
    return np.array(costs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=["ar_ddpg", "ddpg"], choices=["ar_ddpg", "ar_ddpg_nr", "ddpg"])
    parser.add_argument("--timesteps", type=int, default=30_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--learning-starts", type=int, default=1_000)
    parser.add_argument("--learning-rate", type=float, default=1e-3)
    parser.add_argument("--noise-std", type=float, default=0.1, help="Gaussian exploration noise, in [-1, 1] units")
    parser.add_argument("--net-arch", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--n-critics", type=int, default=1, help="critics (2: the min over twins in the target)")
    parser.add_argument("--activation", default="relu", help="activation function name (relu, tanh, ...)")
    parser.add_argument("--action-limit", type=float, default=None, help="the env's torque limit (default: the env's)")
    args = parser.parse_args()
    th.set_num_threads(1)

    env_kwargs = {} if args.action_limit is None else {"action_limit": args.action_limit}
    env = gym.make(ENV_ID, **env_kwargs)
    base = env.unwrapped
    gamma = base.gamma
    eval_seeds = range(10_000, 10_000 + args.episodes)
    policy = base.optimal_policy()
    optimal = discounted_cost(env, lambda obs, t: policy(base.state, t), eval_seeds, gamma)
    print(
        f"{ENV_ID}: exact optimal expected cost {-base.optimal_expected_return():.4f}, "
        f"Monte Carlo on the {args.episodes} evaluation starts {optimal.mean():.4f}"
    )
    for algo in args.algos:
        ratios = []
        for seed in args.seeds:
            kwargs = dict(
                learning_starts=args.learning_starts,
                learning_rate=args.learning_rate,
                batch_size=256,
                gamma=gamma,
                policy_kwargs=dict(
                    net_arch=args.net_arch, activation_fn=resolve_activation_fn(args.activation), n_critics=args.n_critics
                ),
                action_noise=NormalActionNoise(np.zeros(1), args.noise_std * np.ones(1)),
                seed=seed,
            )
            if algo == "ddpg":
                model = DDPG("MlpPolicy", gym.make(ENV_ID, **env_kwargs), **kwargs)
            else:
                mixture = "noisy" if algo == "ar_ddpg_nr" else "probabilistic"
                model = ActionRobustDDPG("MlpPolicy", gym.make(ENV_ID, **env_kwargs), mixture=mixture, alpha=0.1, **kwargs)
            start = time.time()
            model.learn(args.timesteps)
            learned = discounted_cost(env, lambda obs, t, m=model: m.predict(obs, deterministic=True)[0], eval_seeds, gamma)
            ratio = learned.mean() / optimal.mean()
            ratios.append(ratio)
            print(
                f"{algo} seed {seed}: cost {learned.mean():.4f} = {ratio:.4f} x optimal ({time.time() - start:.0f} s)",
                flush=True,
            )
        print(
            f"{algo}: cost / optimal = {np.mean(ratios):.4f} ± {np.std(ratios):.4f} over {len(ratios)} seeds "
            f"(best {np.min(ratios):.4f}, worst {np.max(ratios):.4f})",
            flush=True,
        )


if __name__ == "__main__":
    main()
