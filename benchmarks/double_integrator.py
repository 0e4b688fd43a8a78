"""
Learning benchmark on the double-integrator robot MDP: a learned policy's cost against the exact LQR optimum.

The env's optimal expected discounted return (finite-horizon discounted Riccati recursion, exact) is the oracle.
The learned policy is scored by Monte Carlo on the same initial states as the optimal policy (paired), with the
discounted cost ``-return``, on an env *without* the training truncation; the goal is ``cost <= 1.05 x optimal``.

The recipe is the defaults of this script (why: ``docs/guide/double_integrator.md``): 30 000 steps, torque limit 6,
the *training* env truncated once ``||x|| > 3`` (``truncate_state_norm=3``: the exploration restarts in the initial
box instead of driving the unbounded positions to ~1e3, and SB3 bootstraps through the truncation, so the learner
targets the same MDP), a linear actor (no hidden layer: ``u = 6 tanh(w x + b)``, the LQR policy is linear) and
[64, 64] ReLU critics (two), learning rate 1e-3 decayed linearly to 0, TD3's target smoothing noise 0.05 instead
of 0.2 (TD3, GamidTD3, AEAP), ``learning_starts=100``, batch 256, Gaussian exploration noise σ = 0.1 (in SB3's
[-1, 1] action units), the env's discount 0.99.

Usage::

    python benchmarks/double_integrator.py --algos ddpg td3 --seeds 0 1 2
    # the recipe before the fix:
    python benchmarks/double_integrator.py --algos ddpg td3 --truncate-state-norm none --actor-arch 64 64 \
        --learning-rate 3e-4 --learning-rate-schedule constant --target-policy-noise 0.2 --episodes 100
    # print what the critic and the replay buffer look like every 2 000 steps:
    python benchmarks/double_integrator.py --algos ddpg --seeds 1 --timesteps 10000 --diagnose-every 2000
"""

from __future__ import annotations

import argparse
import platform
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from datetime import date
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise

import sb3_robust  # noqa: F401  (registers DoubleIntegrator-v0)
from sb3_robust.common.utils import resolve_activation_fn

ENV_ID = "DoubleIntegrator-v0"
ALGOS = ("ddpg", "td3", "ar_ddpg", "ar_ddpg_nr", "gamid_td3", "aeap")
GOAL = 1.05

#: act(observations (N, 2n) float32, states (N, 2n) float64, t) -> actions (N, n)
BatchPolicy = Callable[[np.ndarray, np.ndarray, int], np.ndarray]


def optional_float(text: str) -> float | None:
    """``"none"`` → None, anything else a float (for ``--truncate-state-norm none``)."""
    return None if text.lower() == "none" else float(text)


def versions() -> str:
    """The versions of the packages the figures depend on."""
    names = ("sb3_robust", "stable-baselines3", "gymnasium", "torch", "numpy", "scipy")
    found = []
    for name in names:
        try:
            found.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            found.append(f"{name} (not installed)")
    return f"{', '.join(found)}, python {platform.python_version()}"


def discounted_costs(env_kwargs: dict[str, Any], act: BatchPolicy, seeds: Sequence[int], gamma: float) -> np.ndarray:
    """
    Discounted cost of ``act`` from the initial state drawn with each seed, one env per seed stepped in lockstep
    (one batched ``act`` call per time step). The envs are ``gym.make(ENV_ID, **env_kwargs)`` with the 200-step limit.
    """
    envs = [gym.make(ENV_ID, **env_kwargs) for _ in seeds]
    obs = np.array([env.reset(seed=seed)[0] for env, seed in zip(envs, seeds, strict=True)])
    totals, running = np.zeros(len(envs)), np.ones(len(envs), dtype=bool)
    t = 0
    while running.any():
        states = np.array([env.unwrapped.state for env in envs])
        actions = np.asarray(act(obs, states, t)).reshape(len(envs), -1)
        for i in np.flatnonzero(running):
            obs[i], reward, terminated, truncated, _ = envs[i].step(actions[i])
            totals[i] -= gamma**t * reward
            running[i] = not (terminated or truncated)
        t += 1
    for env in envs:
        env.close()
    return totals


def model_policy(model: Any) -> BatchPolicy:
    """The model's deterministic policy on a batch of observations."""
    return lambda obs, states, t: model.predict(obs, deterministic=True)[0]


def make_model(algo: str, env: gym.Env, kwargs: dict[str, Any]) -> Any:
    """Build one contender; the algorithms of the other modules are imported here, on first use."""
    if algo == "ddpg":
        from stable_baselines3 import DDPG

        return DDPG("MlpPolicy", env, **kwargs)
    if algo == "td3":
        from stable_baselines3 import TD3

        return TD3("MlpPolicy", env, **kwargs)
    if algo in ("ar_ddpg", "ar_ddpg_nr"):
        from sb3_robust import ActionRobustDDPG

        mixture = "noisy" if algo == "ar_ddpg_nr" else "probabilistic"
        return ActionRobustDDPG("MlpPolicy", env, mixture=mixture, alpha=0.1, **kwargs)
    if algo == "gamid_td3":
        from sb3_robust import GamidTD3

        kwargs = dict(kwargs, policy_kwargs=dict(kwargs["policy_kwargs"], n_actors=3))
        return GamidTD3("MlpPolicy", env, **kwargs)
    if algo == "aeap":
        from sb3_robust import AEAP

        # The critic target through the greedy target member ("max"): with the default "random" member the critic
        # learns the value of a random member's action in s', and the greedy policy lands at 1.05-1.08 x optimal
        # (docs/modules/aeap.md, "Results")
        return AEAP("MlpPolicy", env, **{"preset": "conservative", "target_actor": "max", **kwargs})
    raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")


class Diagnostics(BaseCallback):
    """
    Every ``every`` steps, print what explains a bad score: the largest state norm and the largest step cost
    explored since the last print, the share of the replay buffer with ``||x|| > 10``, the first critic's
    predicted cost ``-Q(x_0, pi(x_0))`` on the evaluation starts beside the optimal cost, its TD error (RMS,
    DDPG-style target without TD3's smoothing noise) on 4 096 replayed transitions, and the current cost / optimal.
    """

    def __init__(self, every: int, eval_kwargs: dict[str, Any], starts: np.ndarray, seeds: Sequence[int], optimal: float):
        super().__init__()
        self.every, self.eval_kwargs, self.seeds, self.optimal = every, eval_kwargs, seeds, optimal
        self.starts = th.as_tensor(starts, dtype=th.float32)
        self.last = 0

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every:
            return True
        model, buffer = self.model, self.model.replay_buffer
        size = buffer.buffer_size if buffer.full else buffer.pos
        norms = np.linalg.norm(buffer.observations[:size, 0], axis=1)
        recent = slice(self.last, size) if size > self.last else slice(0, size)
        self.last = size
        line = (
            f"  step {self.num_timesteps}: explored max ||x|| {norms[recent].max():.3g}, "
            f"max step cost {-buffer.rewards[recent, 0].min():.3g}, buffer ||x|| > 10: {np.mean(norms > 10):.1%}"
        )
        critic, actor = getattr(model, "critic", None), getattr(model, "actor", None)
        if critic is not None and actor is not None and hasattr(model, "critic_target"):
            with th.no_grad():
                index = np.random.default_rng(self.num_timesteps).integers(0, size, 4096)
                obs = th.as_tensor(buffer.observations[index, 0])
                next_obs = th.as_tensor(buffer.next_observations[index, 0])
                done = th.as_tensor(buffer.dones[index] * (1 - buffer.timeouts[index]))
                next_q = th.cat(model.critic_target(next_obs, model.actor_target(next_obs)), dim=1).min(dim=1)[0]
                target = th.as_tensor(buffer.rewards[index, 0]) + (1 - done[:, 0]) * model.gamma * next_q
                td = critic(obs, th.as_tensor(buffer.actions[index, 0]))[0][:, 0] - target
                predicted = -critic(self.starts, actor(self.starts))[0].mean().item()
            rms = td.pow(2).mean().sqrt().item()
            line += f", critic cost at the starts {predicted:.4g} (optimal {self.optimal:.4g}), TD RMS {rms:.3g}"
        costs = discounted_costs(self.eval_kwargs, model_policy(model), self.seeds, model.gamma)
        print(f"{line}, cost {costs.mean() / self.optimal:.4f} x optimal", flush=True)
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=["ddpg", "td3"], choices=ALGOS)
    parser.add_argument("--timesteps", type=int, default=30_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=200, help="evaluation starts (seeds 10000, 10001, ...)")
    parser.add_argument("--learning-starts", type=int, default=100)
    parser.add_argument("--learning-rate", type=float, default=1e-3)
    parser.add_argument(
        "--learning-rate-schedule", default="linear", choices=["constant", "linear"], help="linear: decayed to 0"
    )
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--noise-std", type=float, default=0.1, help="Gaussian exploration noise, in [-1, 1] units")
    parser.add_argument("--net-arch", type=int, nargs="+", default=[64, 64], help="the critics' hidden layers")
    parser.add_argument(
        "--actor-arch", type=int, nargs="*", default=[], help="the actor's hidden layers (none: a linear actor)"
    )
    parser.add_argument(
        "--target-policy-noise", type=float, default=0.05, help="TD3's target smoothing noise (td3, gamid_td3, aeap)"
    )
    parser.add_argument("--n-critics", type=int, default=2, help="critics (2: the min over twins in the target)")
    parser.add_argument("--activation", default="relu", help="activation function name (relu, tanh, ...)")
    parser.add_argument("--action-limit", type=float, default=6.0, help="the env's torque limit")
    parser.add_argument(
        "--truncate-state-norm",
        type=optional_float,
        default=3.0,
        help="truncate *training* episodes once ||x|| exceeds this ('none': never); evaluation is never truncated",
    )
    parser.add_argument("--diagnose-every", type=int, default=0, help="print diagnostics every N steps (0: never)")
    parser.add_argument(
        "--aeap-kwargs",
        type=yaml.safe_load,
        default={},
        help='extra AEAP arguments as a YAML mapping, e.g. "{target_actor: max, prune_interval: 5000}"',
    )
    args = parser.parse_args()
    th.set_num_threads(1)

    print(f"# python benchmarks/double_integrator.py {shlex.join(sys.argv[1:])}")
    print(f"# {date.today().isoformat()}: {versions()}, torch threads 1, {platform.machine()} CPU")
    print(f"# recipe: {vars(args)}", flush=True)
    eval_kwargs = {"action_limit": args.action_limit}
    train_kwargs = dict(eval_kwargs, truncate_state_norm=args.truncate_state_norm)
    base = gym.make(ENV_ID, **eval_kwargs).unwrapped
    gamma = base.gamma
    eval_seeds = list(range(10_000, 10_000 + args.episodes))
    gains = base.lqr_gain()
    optimal = discounted_costs(eval_kwargs, lambda obs, states, t: -states @ gains[t].T, eval_seeds, gamma).mean()
    stationary = base.expected_return(base.stationary_lqr_gain()) / base.optimal_expected_return()
    print(
        f"{ENV_ID}: exact optimal expected cost {-base.optimal_expected_return():.4f}, Monte Carlo on the "
        f"{args.episodes} evaluation starts {optimal:.4f}; best stationary linear policy {stationary:.12f} x optimal",
        flush=True,
    )
    starts = np.array([gym.make(ENV_ID, **eval_kwargs).reset(seed=seed)[0] for seed in eval_seeds])
    learning_rate: float | Callable[[float], float] = args.learning_rate
    if args.learning_rate_schedule == "linear":
        learning_rate = lambda progress_remaining, rate=args.learning_rate: rate * progress_remaining  # noqa: E731
    for algo in args.algos:
        ratios = []
        for seed in args.seeds:
            kwargs = dict(
                learning_starts=args.learning_starts,
                learning_rate=learning_rate,
                batch_size=args.batch_size,
                gamma=gamma,
                policy_kwargs=dict(
                    net_arch=dict(pi=args.actor_arch, qf=args.net_arch),
                    activation_fn=resolve_activation_fn(args.activation),
                    n_critics=args.n_critics,
                ),
                action_noise=NormalActionNoise(np.zeros(1), args.noise_std * np.ones(1)),
                seed=seed,
            )
            if algo in ("td3", "gamid_td3", "aeap"):
                kwargs["target_policy_noise"] = args.target_policy_noise
            if algo == "aeap":
                kwargs.update(args.aeap_kwargs)
            model = make_model(algo, gym.make(ENV_ID, **train_kwargs), kwargs)
            callback = None
            if args.diagnose_every:
                callback = Diagnostics(args.diagnose_every, eval_kwargs, starts, eval_seeds, optimal)
            start = time.time()
            model.learn(args.timesteps, callback=callback)
            learned = discounted_costs(eval_kwargs, model_policy(model), eval_seeds, gamma)
            ratio = learned.mean() / optimal
            ratios.append(ratio)
            print(
                f"{algo} seed {seed}: cost {learned.mean():.4f} = {ratio:.4f} x optimal ({time.time() - start:.0f} s)",
                flush=True,
            )
        ratios_array = np.array(ratios)
        print(
            f"{algo}: cost / optimal = {ratios_array.mean():.4f} ± {ratios_array.std():.4f} over {len(ratios)} seeds "
            f"(best {ratios_array.min():.4f}, worst {ratios_array.max():.4f}; "
            f"{np.sum(ratios_array <= GOAL)}/{len(ratios)} within {GOAL} x optimal)",
            flush=True,
        )


if __name__ == "__main__":
    main()
