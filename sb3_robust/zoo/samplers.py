"""
Optuna hyperparameter samplers and converters for the sb3_robust algorithms (rl_zoo3 format).

Every trial the sampler proposes can train (``tests/test_zoo.py::test_sampler_corners_train`` trains the corners of
the search space under a short trial budget):

- rl_zoo3's TD3 space: batch sizes 2**2 .. 2**11 (SB3 draws a batch with replacement, so a batch larger than the
  buffer still trains), ``gradient_steps = train_freq`` in 1 .. 10, exploration noise ``None``, normal or
  Ornstein-Uhlenbeck with σ in [0, 0.5] (σ = 0 is no exploration noise, not an error);
- α in [0, 0.3] (α = 0 is DDPG) and N in 1 .. 10, inside ActionRobustDDPG's checks (α ∈ [0, 1], N ≥ 1);
- GamidTD3: K in 1 .. 7, the initial temperature τ in [1e-3, 0.5] (log), ε in [0, 0.1], inside its checks
  (τ ∈ [0, 1), ε ∈ [0, 1]);
- AEAP: the preset (N and c), ξ in [0.7, 0.95] and the critic target's member, inside its checks;
- CVaRReinforce: θ's step size in [1e-4, 3e-2] (log), N in {10 .. 200}, γ in {0.95 .. 1}, λ's step size in
  [1e-3, 1] (log), the decay offset κ in {1, 10, 100}, the baseline and the policy size, inside its checks; the
  constraint (its kind, α and β) comes from the config;
- CVaRActorCritic: rl_zoo3's A2C space (``n_steps`` in 32 .. 2048, γ in [0.97, 0.9999], the GAE λ in [0.9, 0.9999],
  the learning rate in [1e-5, 2e-3] (log), gradient clipping in [0.3, 2], the entropy coefficient, the network) plus
  λ's and ν's step sizes in [1e-3, 1] (log) and the finite-difference width Δ_0 in [0.01, 1] (log), inside its checks
  (γ ∈ (0, 1], Δ_0 ∈ [1e-6, 1e6]); the constraint (α and β) comes from the config;
- RobustDQN: rl_zoo3's DQN space (batch sizes 2**2 .. 2**11, ``train_freq`` in 1 .. 10 with
  ``gradient_steps = train_freq // subsample_steps``, the target network's period in 1 .. 20000 (log), the final ε
  in [0, 0.2] reached after a fraction in [0, 0.5] of the run) plus Barron's α in
  {-2, 0, 1, 2} and c in [0.1, 10] (log), the protagonist's phase length in {1, 2, 4, 8}, the attenuation γ_H in
  [0, 10] and the adversary's softmax temperature in [0.1, 10] (log), inside its checks (c > 0, γ_H ≥ 0, T > 0,
  phases ≥ 1); the adversary's budget and the worst fraction come from the config;
- ``learning_starts`` is not sampled: it comes from the config, and
  :class:`~sb3_robust.zoo.experiment.RobustExperimentManager` scales a warm-up that the trial budget would not
  pass, so a short trial does make gradient steps.
"""

from typing import Any

import optuna
from rl_zoo3.hyperparams_opt import (
    convert_offpolicy_params,
    convert_onpolicy_params,
    sample_a2c_params,
    sample_dqn_params,
    sample_td3_params,
)


def sample_ar_ddpg_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Sampler for ActionRobustDDPG: rl_zoo3's TD3/DDPG search space plus α and N.

    The mixture (PR or NR) is not searched: it is a modelling choice, taken from the config.

    :param trial: the optuna trial
    :param n_actions: action dimension (for the exploration noise)
    :param n_envs: number of parallel environments
    :param additional_args: zoo extras (HER settings)
    :return: constructor keyword arguments
    """
    hyperparams = sample_td3_params(trial, n_actions, n_envs, additional_args)
    # α: the adversary's probability (PR) or weight (NR); N: actor steps per adversary step
    hyperparams["alpha"] = trial.suggest_float("alpha", 0.0, 0.3)
    hyperparams["n_actor_steps"] = trial.suggest_int("n_actor_steps", 1, 10)
    return hyperparams


def convert_td3_family_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn the raw parameters of a stored trial (``--trial-id``) back into constructor arguments, for the
    TD3-family samplers of this module (``n_actors`` goes into ``policy_kwargs``).

    :param sampled_params: ``trial.params``
    :return: constructor keyword arguments
    """
    params = dict(sampled_params)
    n_actors = params.pop("n_actors", None)
    hyperparams = convert_offpolicy_params(params)
    if hyperparams.get("noise_type") is None:
        # rl_zoo3 turns noise_type/noise_std into an action noise only when a type is set: drop them otherwise
        hyperparams.pop("noise_type", None)
        hyperparams.pop("noise_std", None)
    if n_actors is not None:
        hyperparams["policy_kwargs"]["n_actors"] = n_actors
    return hyperparams


def sample_gamid_td3_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Sampler for GamidTD3: rl_zoo3's TD3 search space plus K, the initial temperature and ε.

    :param trial: the optuna trial
    :param n_actions: action dimension (for the exploration noise)
    :param n_envs: number of parallel environments
    :param additional_args: zoo extras (HER settings)
    :return: constructor keyword arguments
    """
    hyperparams = sample_td3_params(trial, n_actions, n_envs, additional_args)
    # K: the mixture's components; τ: the entropy term's weight at the start (the schedule ends at the config's)
    hyperparams["policy_kwargs"]["n_actors"] = trial.suggest_int("n_actors", 1, 7)
    hyperparams["temperature_initial"] = trial.suggest_float("temperature_initial", 1e-3, 0.5, log=True)
    hyperparams["random_actor_prob"] = trial.suggest_float("random_actor_prob", 0.0, 0.1)
    return hyperparams


def sample_aeap_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Sampler for AEAP: rl_zoo3's TD3 search space plus the preset (N, c), ξ and the critic target's member.

    :param trial: the optuna trial
    :param n_actions: action dimension (for the exploration noise)
    :param n_envs: number of parallel environments
    :param additional_args: zoo extras (HER settings)
    :return: constructor keyword arguments
    """
    hyperparams = sample_td3_params(trial, n_actions, n_envs, additional_args)
    hyperparams["preset"] = trial.suggest_categorical("preset", ["conservative", "aggressive"])
    hyperparams["performance_threshold"] = trial.suggest_float("performance_threshold", 0.7, 0.95)
    hyperparams["target_actor"] = trial.suggest_categorical("target_actor", ["random", "max"])
    return hyperparams


#: CVaRReinforce's policy sizes, by the names its sampler draws
REINFORCE_NET_ARCH = {"tiny": [32], "small": [64, 64], "medium": [256, 256]}


def convert_cvar_reinforce_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn the raw parameters of a CVaRReinforce trial (``trial.params``, also for ``--trial-id``) into constructor
    arguments: the network size's name becomes ``policy_kwargs``.

    :param sampled_params: ``trial.params``
    :return: constructor keyword arguments
    """
    hyperparams = dict(sampled_params)
    hyperparams["policy_kwargs"] = dict(net_arch=REINFORCE_NET_ARCH[hyperparams.pop("net_arch")])
    return hyperparams


def sample_cvar_reinforce_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Sampler for CVaRReinforce: θ's step size and its decay offset, N, γ, λ's step size, the baseline and the policy
    size. The risk constraint itself (``constraint``, ``confidence``, ``threshold``) is the problem being solved,
    not a hyperparameter: it comes from the config. Every value is inside CVaRReinforce's checks.

    :param trial: the optuna trial
    :param n_actions: action dimension (unused)
    :param n_envs: number of parallel environments (unused)
    :param additional_args: zoo extras (unused)
    :return: constructor keyword arguments
    """
    params = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-2, log=True),
        "n_episodes_per_update": trial.suggest_categorical("n_episodes_per_update", [10, 20, 50, 100, 200]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99, 0.995, 1.0]),
        "lagrange_lr": trial.suggest_float("lagrange_lr", 1e-3, 1.0, log=True),
        "step_size_offset": trial.suggest_categorical("step_size_offset", [1, 10, 100]),
        "baseline": trial.suggest_categorical("baseline", [False, True]),
        "net_arch": trial.suggest_categorical("net_arch", list(REINFORCE_NET_ARCH)),
    }
    return convert_cvar_reinforce_params(params)


def sample_cvar_ac_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Sampler for CVaRActorCritic: rl_zoo3's A2C search space plus λ's and ν's step sizes (c_1, c_3) and the
    finite-difference width Δ_0 of ν's step. The constraint (``confidence``, ``threshold``) is the problem being
    solved: it comes from the config. Every value is inside CVaRActorCritic's checks.

    :param trial: the optuna trial
    :param n_actions: action dimension (unused)
    :param n_envs: number of parallel environments
    :param additional_args: zoo extras (unused)
    :return: constructor keyword arguments
    """
    hyperparams = sample_a2c_params(trial, n_actions, n_envs, additional_args)
    hyperparams["lagrange_lr"] = trial.suggest_float("lagrange_lr", 1e-3, 1.0, log=True)
    hyperparams["var_lr"] = trial.suggest_float("var_lr", 1e-3, 1.0, log=True)
    hyperparams["spsa_delta"] = trial.suggest_float("spsa_delta", 1e-2, 1.0, log=True)
    return hyperparams


def convert_cvar_ac_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn the raw parameters of a stored CVaRActorCritic trial (``--trial-id``) back into constructor arguments:
    rl_zoo3's ``convert_onpolicy_params`` maps the A2C space (``one_minus_gamma`` → ``gamma``,
    ``one_minus_gae_lambda`` → ``gae_lambda``, ``net_arch`` and ``activation_fn`` → ``policy_kwargs``) and copies
    CVaRActorCritic's own parameters, named as its constructor arguments.

    :param sampled_params: ``trial.params``
    :return: constructor keyword arguments
    """
    return convert_onpolicy_params(dict(sampled_params))


def sample_robust_dqn_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Sampler for RobustDQN: rl_zoo3's DQN search space plus Barron's α and c, the protagonist's phase length, the
    attenuation γ_H and the adversary's softmax temperature. Every value is inside RobustDQN's checks.

    The adversary's budget ε_w (``adversary_budget``) and the worst fraction (``worst_fraction``,
    ``worst_fraction_episodes``) define the robustness problem being solved, not hyperparameters: they come from the
    config, as does the adversary's phase length (``adversary_steps``).

    :param trial: the optuna trial
    :param n_actions: action dimension (unused: no action noise)
    :param n_envs: number of parallel environments
    :param additional_args: zoo extras (HER settings)
    :return: constructor keyword arguments
    """
    hyperparams = sample_dqn_params(trial, n_actions, n_envs, additional_args)
    # Barron's ρ(x, α, c) on the TD error: α from Geman-McClure (−2) to ½·L2 (2), c the scale where it bends
    hyperparams["loss_alpha"] = trial.suggest_categorical("loss_alpha", [-2.0, 0.0, 1.0, 2.0])
    hyperparams["loss_scale"] = trial.suggest_float("loss_scale", 0.1, 10.0, log=True)
    # The RARL phases: protagonist steps per adversary phase; the H∞ attenuation γ_H (r_w = γ_H²·wᵀw) and the
    # temperature T of the softmax that makes the protagonist's greedy choice differentiable for the adversary
    hyperparams["protagonist_steps"] = trial.suggest_categorical("protagonist_steps", [1, 2, 4, 8])
    hyperparams["attenuation"] = trial.suggest_float("attenuation", 0.0, 10.0)
    hyperparams["adversary_temperature"] = trial.suggest_float("adversary_temperature", 0.1, 10.0, log=True)
    return hyperparams


def convert_robust_dqn_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn the raw parameters of a stored RobustDQN trial (``--trial-id``) back into constructor arguments.

    rl_zoo3's ``convert_offpolicy_params`` maps the DQN space (``one_minus_gamma`` → ``gamma``, ``batch_size_pow``
    → ``batch_size``, ``train_freq`` / ``subsample_steps`` → ``gradient_steps``, ``net_arch`` → ``policy_kwargs``)
    and copies every other key unchanged: RobustDQN's own parameters are named as its constructor arguments, so
    they pass through as they are.

    :param sampled_params: ``trial.params``
    :return: constructor keyword arguments
    """
    return convert_offpolicy_params(dict(sampled_params))


#: algorithm name → (sampler, converter)
SAMPLERS = {
    "ar_ddpg": (sample_ar_ddpg_params, convert_td3_family_params),
    "gamid_td3": (sample_gamid_td3_params, convert_td3_family_params),
    "aeap": (sample_aeap_params, convert_td3_family_params),
    "cvar_reinforce": (sample_cvar_reinforce_params, convert_cvar_reinforce_params),
    "cvar_ac": (sample_cvar_ac_params, convert_cvar_ac_params),
    "robust_dqn": (sample_robust_dqn_params, convert_robust_dqn_params),
}
