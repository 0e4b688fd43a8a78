"""
Training recipes shared by the demo (``make demo``, :mod:`sb3_robust.demo`) and the benchmark studies
(``benchmarks/specs/*.yml``, run by ``sb3-robust benchmark``).

One place for the settings every contender shares, so that a figure in the README, a benchmark table and a user's
own run of the same recipe are made the same way:

- the demo's: :class:`~sb3_robust.CVaRReinforce` with and without its risk constraint on the Random Barrier's route
  decision (:func:`make_route_choice_model`; the study ``benchmarks/specs/random_barrier_route_choice.yml``);
- :data:`RECIPES`, the named recipes of the studies' contenders (``recipe:`` in a spec): zoo hyperparameters, so
  that ``sb3-robust train --algo ALGO -params ...`` trains the same model.
"""

from __future__ import annotations

from typing import Any

import yaml
from stable_baselines3 import DDPG
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.utils import update_learning_rate

from sb3_robust.common.checks import check_choice, check_float, check_int

#: The demo's task: the Random Barrier world reduced to its route decision (one step per episode)
DEMO_ENV_ID = "sb3_robust/RouteChoice-v0"
#: The demo's training budget per method (env steps = episodes: 300 updates of N = 100 episodes)
DEMO_TIMESTEPS = 30_000
#: The demo's evaluation axis: factors on the hidden wall's probability 0.03 (0.03 to 0.3)
DEMO_WALL_FACTORS = (1.0, 2.0, 3.0, 4.0, 6.0, 10.0)
#: The risk constraints of :func:`make_route_choice_model`, changing only the constraint of the zoo config's
#: ``sb3_robust/RandomBarrier-v0`` block (``zoo_configs/cvar_reinforce.yml``)
ROUTE_CHOICE_METHODS: dict[str, dict[str, Any]] = {
    # risk-neutral REINFORCE
    "reinforce": dict(constraint=None),
    # CVaR_0.95 of the cost (the negated return) at most -300
    "cvar": dict(constraint="cvar", confidence=0.95, threshold=-300.0),
    # the chance constraint P(return < 300) <= 1 %; λ's step is 30 because the violation it follows is a
    # probability (with the config's 0.1, λ would need thousands of updates to outweigh the return)
    "var": dict(constraint="var", confidence=0.99, threshold=-300.0, lagrange_lr=30.0),
}
#: The config block's keys that are the constraint (each method sets its own)
CONSTRAINT_KEYS = ("constraint", "confidence", "threshold", "lagrange_lr")


def route_choice_config() -> dict[str, Any]:
    """
    The zoo config's ``sb3_robust/RandomBarrier-v0`` block of CVaRReinforce as constructor arguments, without
    ``n_timesteps``, ``policy`` and the constraint: N = 100 episodes per update, γ = 1, rewards scaled by 0.01, θ's
    step 3e-3 decaying after κ = 50 updates, the leave-one-out baseline, an entropy bonus of 0.01.

    :return: constructor keyword arguments
    """
    from sb3_robust.zoo import config_path

    with open(config_path("cvar_reinforce")) as file:
        block = dict(yaml.safe_load(file)["sb3_robust/RandomBarrier-v0"])
    for key in ("n_timesteps", "policy", *CONSTRAINT_KEYS):
        block.pop(key, None)
    return block


def make_route_choice_model(method: str, seed: int = 0, wall_prob: float | None = None) -> BaseAlgorithm:
    """
    Build one contender of the demo: CVaRReinforce on the route decision, one env seeded with ``seed``.

    :param method: a key of :data:`ROUTE_CHOICE_METHODS` (``"reinforce"``, ``"cvar"`` or ``"var"``)
    :param seed: the seed of the model and of its env
    :param wall_prob: the hidden wall's probability during training (None: the world's 0.03)
    :return: the model, not trained yet
    :raises ValueError: for an unknown method or a negative seed
    """
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_robust import CVaRReinforce
    from sb3_robust.envs.route_choice import RouteChoiceEnv

    check_choice("method", method, ROUTE_CHOICE_METHODS)
    seed = check_int("seed", seed, 0)
    env_kwargs = {} if wall_prob is None else {"wall_prob": wall_prob}
    env = make_vec_env(RouteChoiceEnv, n_envs=1, seed=seed, env_kwargs=env_kwargs)
    return CVaRReinforce("MlpPolicy", env, seed=seed, **{**route_choice_config(), **ROUTE_CHOICE_METHODS[method]})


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


#: The original ActionRobustRL code's settings as zoo hyperparameters, shared by every contender of the robustness
#: studies: networks [64, 64], batch 128, a 1 000-step warm-up, the critic's learning rate 1e-3, τ = 0.01 and
#: Gaussian exploration noise σ = 0.1 (in SB3's [-1, 1] action units).
TESSLER_HYPERPARAMS: dict[str, Any] = {
    "learning_starts": 1_000,
    "batch_size": 128,
    "learning_rate": CRITIC_LEARNING_RATE,
    "tau": TAU,
    "policy_kwargs": "dict(net_arch=[64, 64])",
    "noise_type": "normal",
    "noise_std": 0.1,
}


#: The original ActionRobustRL code's recipe, all of it (its main.py, ddpg.py and network.py; 2 000 000 steps there):
#: cycles of 100 env steps then 50 gradient steps of batch 64, τ = 0.01, γ = 0.99, Ornstein-Uhlenbeck exploration
#: noise σ = 0.2, observations normalised with running statistics (returns not), a replay of 10^6, the critic on 1e-3
#: with weight decay 1e-2 and a LayerNorm after each hidden layer, the actor (and adversary) on 1e-4, [64, 64] tanh
#: networks initialised N(0, 0.02) with U(±3e-3) output layers. (The code's actor and adversary losses evaluate
#: Q(s, μ(s')), s' the next state: a defect we do not copy; ours use Q(s, μ(s)).)
TESSLER_ORIGINAL: dict[str, Any] = {
    "learning_starts": 100,
    "batch_size": 64,
    "buffer_size": 1_000_000,
    "learning_rate": CRITIC_LEARNING_RATE,
    "actor_learning_rate": ACTOR_LEARNING_RATE,
    "tau": TAU,
    "gamma": 0.99,
    "train_freq": 100,
    "gradient_steps": 50,
    "noise_type": "ornstein-uhlenbeck",
    "noise_std": 0.2,
    "normalize": "dict(norm_obs=True, norm_reward=False)",
    "policy_kwargs": (
        "dict(net_arch=[64, 64], activation_fn='tanh', critic_layer_norm=True, critic_weight_decay=1e-2, "
        "weight_init='tessler')"
    ),
}


def _constraint_defaults() -> dict[str, Any]:
    """CVaRReinforce's own defaults of :data:`CONSTRAINT_KEYS`: a method sets those it needs, over these (as
    :func:`route_choice_config` leaves them out of the config block)."""
    import inspect

    from sb3_robust.cvar_reinforce import CVaRReinforce

    parameters = inspect.signature(CVaRReinforce).parameters
    return {key: parameters[key].default for key in CONSTRAINT_KEYS}


#: rl_zoo3's tuned DQN settings for CartPole-v1 (its hyperparams/dqn.yml, its [256, 256] network included): RobustDQN's
#: benchmark (Ince et al.) and its ablations share them. The zoo trains them for 50 000 steps; on this machine
#: SB3's DQN with them has not settled there on every seed (benchmarks/specs/robust_dqn_cartpole.yml trains 100 000)
INCE_CARTPOLE: dict[str, Any] = {
    "learning_rate": 2.3e-3,
    "batch_size": 64,
    "buffer_size": 100_000,
    "learning_starts": 1000,
    "gamma": 0.99,
    "target_update_interval": 10,
    "train_freq": 256,
    "gradient_steps": 128,
    "exploration_fraction": 0.16,
    "exploration_final_eps": 0.04,
    "policy_kwargs": "dict(net_arch=[256, 256])",
}
#: The same with a learning rate ten times smaller (2.3e-4): one explanation tested of the CartPole result, whose
#: runs swing between 100 and 500 from one evaluation to the next (benchmarks/specs/robust_dqn_cartpole_slow.yml)
INCE_CARTPOLE_SLOW: dict[str, Any] = {**INCE_CARTPOLE, "learning_rate": 2.3e-4}
#: The Random Barrier world's DQN settings: 100-step episodes, four actions, one gradient step every 4 env steps,
#: a [64, 64] network
INCE_BARRIER: dict[str, Any] = {
    **INCE_CARTPOLE,
    "policy_kwargs": "dict(net_arch=[64, 64])",
    "learning_rate": 1e-3,
    "train_freq": 4,
    "gradient_steps": 1,
    "exploration_fraction": 0.2,
    "exploration_final_eps": 0.05,
}
#: DQN settings that reach the goal in the Random Barrier world (benchmarks/specs/robust_dqn_world.yml): the rewards
#: scaled by 0.01 for training (ScaleReward: TD errors of a few units, not hundreds; the world is unchanged), a
#: slower learning rate (1e-4) and target (every 1 000 steps), ε decaying over half the budget from a 5 000-step
#: warm-up. With INCE_BARRIER (CartPole's rates on the raw rewards) every run learns to crash at its second step (-55)
#: rather than wander for 100 steps (-500): the goal's +500 is found by ε-greedy, but not kept.
INCE_WORLD: dict[str, Any] = {
    **INCE_BARRIER,
    "learning_rate": 1e-4,
    "learning_starts": 5_000,
    "target_update_interval": 1_000,
    "exploration_fraction": 0.5,
    "env_wrapper": [{"sb3_robust.wrappers.ScaleReward": {"scale": 0.01}}],
}
#: RobustDQN's observation adversary (L-inf budget 0.05), and EPOpt's worst fraction with its warm start (every
#: episode admitted in the first half of 50 000 steps)
INCE_ADVERSARY: dict[str, Any] = {"adversary_budget": 0.05, "attenuation": 1.0, "protagonist_steps": 4, "adversary_steps": 1}
INCE_EPOPT: dict[str, Any] = {"worst_fraction": 0.2, "worst_fraction_episodes": 10, "worst_fraction_start": 25_000}
#: the same on CartPole's 100 000 steps: every episode admitted in the first half
CARTPOLE_EPOPT: dict[str, Any] = {**INCE_EPOPT, "worst_fraction_start": 50_000}
#: The Random Barrier report's own protocol (its Table 1; docs/modules/cvar_reinforce.md): a linear softmax policy
#: (``net_arch=[]``: logits = W x + b on the 5 observations) started with a goal bias (the "up" logit at +2: the
#: first policy goes up with probability 0.71), plain gradient steps (SGD), N = 1 000 episodes per update for 10
#: updates (:class:`~sb3_robust.common.callbacks.StopTrainingOnUpdates`; the step budget is only a cap),
#: ζ_1(k) = 0.01/(k+1)^0.65 for λ, ζ_2(k) = 0.01/(k+1)^0.55 for θ, λ_0 = 100, Θ = [-100, 100], γ = 1, the rewards
#: unscaled, no baseline and no entropy bonus
GOAL_BIAS = 2.0
CHOW_PROTOCOL: dict[str, Any] = {
    "policy": "MlpPolicy",
    "policy_kwargs": f"dict(net_arch=[], optimizer_class=th.optim.SGD, action_bias_init=[{GOAL_BIAS}, 0.0, 0.0, 0.0])",
    "n_episodes_per_update": 1000,
    "gamma": 1.0,
    "learning_rate": 0.01,
    "step_size_exponents": [0.65, 0.55, 0.51],
    "step_size_offset": 1.0,
    "policy_bound": 100.0,
    "lagrange_init": 100.0,
    "lagrange_max": 100.0,
    "lagrange_lr": 0.01,
    "reward_scale": 1.0,
    "baseline": False,
    "ent_coef": 0.0,
    "callback": [{"sb3_robust.common.callbacks.StopTrainingOnUpdates": {"max_updates": 10}}],
}
#: The protocol's constraints: the report's chance constraint (at most 1 % of the episodes return less than 300),
#: and CVaR_0.95 of the cost at most -300 with ν on the quantile step (20 cost units: the rewards are unscaled)
CHOW_METHODS: dict[str, dict[str, Any]] = {
    "reinforce": dict(constraint=None),
    "var": dict(constraint="var", confidence=0.99, threshold=-300.0),
    "cvar": dict(constraint="cvar", confidence=0.95, threshold=-300.0, var_step="quantile", var_lr=20.0),
}
#: The two explanations tested where the protocol's result does not hold: the rewards scaled by 0.01 (the report's
#: own suggestion: λ's step is a probability, too small beside returns of hundreds), and 3 times the updates
CHOW_VARIANTS: dict[str, dict[str, Any]] = {
    "": {},
    "_scaled": {"reward_scale": 0.01},
    "_long": {"callback": [{"sb3_robust.common.callbacks.StopTrainingOnUpdates": {"max_updates": 30}}]},
}
#: The ensembles' shared settings (GamidTD3, AEAP and TD3 side by side): batch 256, a 1 000-step warm-up,
#: [64, 64] networks, Gaussian exploration noise σ = 0.1; for the Fetch tasks HER with 4 future goals, γ = 0.95 and
#: observations normalised as rl-zoo's Fetch configs do
ENSEMBLE_HYPERPARAMS: dict[str, Any] = {
    "learning_starts": 1_000,
    "batch_size": 256,
    "policy_kwargs": "dict(net_arch=[64, 64])",
    "noise_type": "normal",
    "noise_std": 0.1,
}
FETCH_HYPERPARAMS: dict[str, Any] = {
    **ENSEMBLE_HYPERPARAMS,
    "policy": "MultiInputPolicy",
    "gamma": 0.95,
    "normalize": "dict(norm_obs=True, norm_reward=False)",
    "replay_buffer_class": "HerReplayBuffer",
    "replay_buffer_kwargs": "dict(n_sampled_goal=4, goal_selection_strategy='future')",
}
#: The double integrator's recipe (docs/guide/double_integrator.md): a linear actor (u = 6 tanh(w x + b): the LQR
#: policy is linear) and [64, 64] critics, learning rate 1e-3 decayed linearly to 0, batch 256, a 100-step warm-up,
#: noise σ = 0.1, the env's γ = 0.99; TD3's target smoothing noise 0.05 (TD3, GamidTD3, AEAP)
INTEGRATOR_HYPERPARAMS: dict[str, Any] = {
    "learning_starts": 100,
    "learning_rate": "lin_1e-3",
    "batch_size": 256,
    "gamma": 0.99,
    "policy_kwargs": "dict(net_arch=dict(pi=[], qf=[64, 64]), n_critics=2)",
    "noise_type": "normal",
    "noise_std": 0.1,
}
INTEGRATOR_TD3: dict[str, Any] = {**INTEGRATOR_HYPERPARAMS, "target_policy_noise": 0.05}

#: Named recipes of ``sb3-robust benchmark`` specs (a contender's ``recipe:``): the zoo key each trains, its
#: hyperparameters in zoo-config syntax (the contender's own go over them), optionally ``zoo_block`` (an env id
#: whose block of ``zoo_configs/<algo>.yml`` they start from) and, where SB3 has no such algorithm, ``class`` (the
#: ``"module:Name"`` that trains them). A contender with a recipe takes nothing else from the zoo config.
RECIPES: dict[str, dict[str, Any]] = {
    # ActionRobustDDPG against DDPG, the original ActionRobustRL code's settings (benchmarks/specs/ar_ddpg_*.yml).
    # PR-MDP: α = 0.1, N = 10 actor steps per adversary step, actor and adversary on 1e-4
    "tessler_pr": {
        "algo": "ar_ddpg",
        "hyperparams": {
            **TESSLER_HYPERPARAMS,
            "mixture": "probabilistic",
            "alpha": 0.1,
            "n_actor_steps": 10,
            "actor_learning_rate": ACTOR_LEARNING_RATE,
        },
    },
    # NR-MDP: α = 0.1, N = 1
    "tessler_nr": {
        "algo": "ar_ddpg",
        "hyperparams": {
            **TESSLER_HYPERPARAMS,
            "mixture": "noisy",
            "alpha": 0.1,
            "n_actor_steps": 1,
            "actor_learning_rate": ACTOR_LEARNING_RATE,
        },
    },
    # DDPG with the actor on 1e-4 and the critic on 1e-3 (SB3's DDPG has one rate: SplitRateDDPG)
    "tessler_ddpg": {
        "algo": "ddpg",
        "class": "sb3_robust.recipes:SplitRateDDPG",
        "hyperparams": {**TESSLER_HYPERPARAMS, "actor_learning_rate": ACTOR_LEARNING_RATE},
    },
    # the original code's whole recipe (benchmarks/specs/ar_ddpg_hopper.yml, ar_ddpg_alpha.yml): PR-MDP with N = 10,
    # NR-MDP with N = 1, and DDPG as α = 0 of the same class (DDPG's update exactly, on the same networks)
    "tessler_original_pr": {
        "algo": "ar_ddpg",
        "hyperparams": {**TESSLER_ORIGINAL, "mixture": "probabilistic", "alpha": 0.1, "n_actor_steps": 10},
    },
    "tessler_original_nr": {
        "algo": "ar_ddpg",
        "hyperparams": {**TESSLER_ORIGINAL, "mixture": "noisy", "alpha": 0.1, "n_actor_steps": 1},
    },
    "tessler_original_ddpg": {"algo": "ar_ddpg", "hyperparams": {**TESSLER_ORIGINAL, "alpha": 0.0}},
    # RobustDQN against DQN and DQN with domain randomisation on CartPole, and the ablations (benchmarks/specs/
    # robust_dqn_cartpole.yml); the randomised contenders add the training wrapper in the spec
    "ince_cartpole_dqn": {"algo": "dqn", "hyperparams": INCE_CARTPOLE},
    "ince_cartpole_robust_dqn": {
        "algo": "robust_dqn",
        "hyperparams": {**INCE_CARTPOLE, "loss_alpha": 1.0, **INCE_ADVERSARY, **CARTPOLE_EPOPT},
    },
    "ince_cartpole_adversary_only": {
        "algo": "robust_dqn",
        "hyperparams": {**INCE_CARTPOLE, "loss_alpha": 2.0, **INCE_ADVERSARY},
    },
    "ince_cartpole_slow_dqn": {"algo": "dqn", "hyperparams": INCE_CARTPOLE_SLOW},
    "ince_cartpole_slow_robust_dqn": {
        "algo": "robust_dqn",
        "hyperparams": {**INCE_CARTPOLE_SLOW, "loss_alpha": 1.0, **INCE_ADVERSARY, **CARTPOLE_EPOPT},
    },
    # the ablations at the smaller learning rate (benchmarks/specs/robust_dqn_cartpole_slow_ablations.yml)
    "ince_cartpole_slow_adversary_only": {
        "algo": "robust_dqn",
        "hyperparams": {**INCE_CARTPOLE_SLOW, "loss_alpha": 2.0, **INCE_ADVERSARY},
    },
    "ince_cartpole_slow_barron_only": {"algo": "robust_dqn", "hyperparams": {**INCE_CARTPOLE_SLOW, "loss_alpha": 1.0}},
    "ince_cartpole_slow_worst_fraction_only": {
        "algo": "robust_dqn",
        "hyperparams": {**INCE_CARTPOLE_SLOW, "loss_alpha": 2.0, **CARTPOLE_EPOPT},
    },
    "ince_cartpole_barron_only": {"algo": "robust_dqn", "hyperparams": {**INCE_CARTPOLE, "loss_alpha": 1.0}},
    "ince_cartpole_worst_fraction_only": {
        "algo": "robust_dqn",
        "hyperparams": {**INCE_CARTPOLE, "loss_alpha": 2.0, **CARTPOLE_EPOPT},
    },
    # the same in the Random Barrier world (an adversary budget of 0.02)
    "ince_barrier_dqn": {"algo": "dqn", "hyperparams": INCE_BARRIER},
    "ince_barrier_robust_dqn": {
        "algo": "robust_dqn",
        "hyperparams": {**INCE_BARRIER, "loss_alpha": 1.0, **INCE_ADVERSARY, "adversary_budget": 0.02, **INCE_EPOPT},
    },
    # the world's recipe that reaches the goal, for RobustDQN's success-against-obstacles study (robust_dqn_world.yml);
    # the worst fraction admits every episode in the first third of 150 000 steps
    "ince_world_dqn": {"algo": "dqn", "hyperparams": INCE_WORLD},
    "ince_world_robust_dqn": {
        "algo": "robust_dqn",
        "hyperparams": {
            **INCE_WORLD,
            "loss_alpha": 1.0,
            **INCE_ADVERSARY,
            "adversary_budget": 0.02,
            **INCE_EPOPT,
            "worst_fraction_start": 50_000,
        },
    },
    # CVaRReinforce with and without its constraint: the zoo config's Random Barrier block, changing only the
    # constraint (ROUTE_CHOICE_METHODS), in the world and on its route decision (benchmarks/specs/random_barrier_*.yml)
    **{
        f"barrier_{method}": {
            "algo": "cvar_reinforce",
            "zoo_block": "sb3_robust/RandomBarrier-v0",
            "hyperparams": {**_constraint_defaults(), **constraint},
        }
        for method, constraint in ROUTE_CHOICE_METHODS.items()
    },
    # the report's protocol in the world itself, each method with the same warm start (benchmarks/specs/
    # random_barrier_protocol.yml), and its two variants
    **{
        f"chow_{method}{variant}": {
            "algo": "cvar_reinforce",
            "hyperparams": {**CHOW_PROTOCOL, **constraint, **changes},
        }
        for method, constraint in CHOW_METHODS.items()
        for variant, changes in CHOW_VARIANTS.items()
    },
    # GamidTD3 and AEAP against TD3 (benchmarks/specs/ensembles_*.yml): K = 3 actors; AEAP's presets
    "ensemble_td3": {"algo": "td3", "hyperparams": ENSEMBLE_HYPERPARAMS},
    "ensemble_gamid_td3": {"algo": "gamid_td3", "hyperparams": ENSEMBLE_HYPERPARAMS},
    "ensemble_aeap_conservative": {"algo": "aeap", "hyperparams": {**ENSEMBLE_HYPERPARAMS, "preset": "conservative"}},
    "ensemble_aeap_aggressive": {"algo": "aeap", "hyperparams": {**ENSEMBLE_HYPERPARAMS, "preset": "aggressive"}},
    "fetch_td3": {"algo": "td3", "hyperparams": FETCH_HYPERPARAMS},
    "fetch_gamid_td3": {"algo": "gamid_td3", "hyperparams": FETCH_HYPERPARAMS},
    "fetch_aeap_conservative": {"algo": "aeap", "hyperparams": {**FETCH_HYPERPARAMS, "preset": "conservative"}},
    "fetch_aeap_aggressive": {"algo": "aeap", "hyperparams": {**FETCH_HYPERPARAMS, "preset": "aggressive"}},
    # every continuous learner on the double integrator, scored against the LQR optimum (benchmarks/specs/
    # double_integrator.yml)
    "integrator_ddpg": {"algo": "ddpg", "hyperparams": INTEGRATOR_HYPERPARAMS},
    "integrator_td3": {"algo": "td3", "hyperparams": INTEGRATOR_TD3},
    "integrator_ar_ddpg": {
        "algo": "ar_ddpg",
        "hyperparams": {**INTEGRATOR_HYPERPARAMS, "mixture": "probabilistic", "alpha": 0.1},
    },
    "integrator_ar_ddpg_nr": {"algo": "ar_ddpg", "hyperparams": {**INTEGRATOR_HYPERPARAMS, "mixture": "noisy", "alpha": 0.1}},
    "integrator_gamid_td3": {
        "algo": "gamid_td3",
        "hyperparams": {**INTEGRATOR_TD3, "policy_kwargs": "dict(net_arch=dict(pi=[], qf=[64, 64]), n_critics=2, n_actors=3)"},
    },
    # the critic target through the greedy target actor ("max"; with "random" the greedy policy lands at
    # 1.05-1.08 x optimal, docs/modules/aeap.md)
    "integrator_aeap": {
        "algo": "aeap",
        "hyperparams": {**INTEGRATOR_TD3, "preset": "conservative", "target_actor": "max"},
    },
}


__all__ = [
    "ACTOR_LEARNING_RATE",
    "CARTPOLE_EPOPT",
    "CHOW_METHODS",
    "CHOW_PROTOCOL",
    "CHOW_VARIANTS",
    "CONSTRAINT_KEYS",
    "CRITIC_LEARNING_RATE",
    "DEMO_ENV_ID",
    "DEMO_TIMESTEPS",
    "DEMO_WALL_FACTORS",
    "ENSEMBLE_HYPERPARAMS",
    "FETCH_HYPERPARAMS",
    "GOAL_BIAS",
    "INCE_ADVERSARY",
    "INCE_BARRIER",
    "INCE_CARTPOLE",
    "INCE_CARTPOLE_SLOW",
    "INCE_EPOPT",
    "INCE_WORLD",
    "INTEGRATOR_HYPERPARAMS",
    "INTEGRATOR_TD3",
    "RECIPES",
    "ROUTE_CHOICE_METHODS",
    "TAU",
    "TESSLER_HYPERPARAMS",
    "TESSLER_ORIGINAL",
    "SplitRateDDPG",
    "make_route_choice_model",
    "route_choice_config",
]
