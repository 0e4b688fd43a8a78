from __future__ import annotations

import warnings
from typing import Any, ClassVar, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import obs_as_tensor, update_learning_rate
from stable_baselines3.common.vec_env import VecEnv

from sb3_robust.common.base import RobustAlgorithmMixin
from sb3_robust.common.checks import Check, check_bool, check_choice, check_int, float_in, int_at_least, one_of, optional
from sb3_robust.common.risk import check_exponents, check_timescale_order, empirical_cvar, empirical_var, rockafellar_uryasev
from sb3_robust.cvar_reinforce.buffers import EpisodeBatch, EpisodeBuffer
from sb3_robust.cvar_reinforce.lagrangian import LAGRANGIAN_CHECKS, ON_POLICY_CHECKS, LagrangianMixin, step_costs_from_info
from sb3_robust.cvar_reinforce.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, ReinforcePolicy

#: the values of ``constraint``
CONSTRAINTS = ("cvar", "var", None)
#: the values of ``var_step``: ν's step along ∂_ν L (the paper's) or along ∂_ν L / λ
VAR_STEPS = ("lagrangian", "quantile")
#: the ``info`` key whose value at an episode's last step says whether it ended in a crash (Random Barrier's)
CRASH_INFO_KEY = "crash"


def check_constraint(name: str, value: Any) -> str | None:
    """
    :param name: parameter name, used in the message
    :param value: ``"cvar"``, ``"var"``, None or ``"none"`` (risk-neutral)
    :return: the constraint (None for ``"none"``)
    :raises ValueError: for anything else
    """
    return check_choice(name, None if value == "none" else value, CONSTRAINTS)


class LagrangianTerms(NamedTuple):
    """
    One iteration's estimates from N episodes (all in the algorithm's cost units).

    ``weights`` (N,): w_j, the factor of ∇_θ log P_θ(ξ_j) in ∇_θ L; ``nu_gradient``: ∂_ν L (0 where ν is not used);
    ``lagrange_gradient``: ∇_λ L, the constraint's estimated violation (positive: violated).
    """

    weights: th.Tensor
    nu_gradient: float
    lagrange_gradient: float


def cvar_lagrangian_terms(
    objective_costs: th.Tensor,
    constraint_costs: th.Tensor,
    nu: float,
    lagrange_multiplier: float,
    confidence: float,
    threshold: float,
) -> LagrangianTerms:
    """
    The sample gradients of the CVaR Lagrangian L(ν, θ, λ) = E[J] + λ(ν + E[(D − ν)⁺]/(1 − α) − β)
    (Chow, Ghavamzadeh, Janson & Pavone, JMLR 2018, Algorithm 1), from N episodes with objective costs J_j and
    constraint costs D_j, with 1_j = 1{D_j >= ν}:

    - ∇_θ L ≈ (1/N) Σ_j ∇_θ log P_θ(ξ_j) · w_j,  w_j = J_j + λ/(1 − α) · (D_j − ν) · 1_j
    - ∂_ν L ≈ λ (1 − 1/((1 − α)N) Σ_j 1_j)
    - ∇_λ L ≈ ν − β + 1/((1 − α)N) Σ_j (D_j − ν) · 1_j

    :param objective_costs: J_j, shape (N,)
    :param constraint_costs: D_j, shape (N,)
    :param nu: ν, the VaR estimate
    :param lagrange_multiplier: λ >= 0
    :param confidence: α in (0, 1)
    :param threshold: β, the bound on CVaR_α(D)
    :return: the weights w (N,), ∂_ν L and ∇_λ L
    """
    tail = (constraint_costs >= nu).to(constraint_costs.dtype)  # 1_j, (N,)
    excess = (constraint_costs - nu) * tail  # (D_j − ν) 1_j = (D_j − ν)⁺, (N,)
    weights = objective_costs + lagrange_multiplier / (1.0 - confidence) * excess
    nu_gradient = lagrange_multiplier * (1.0 - tail.mean().item() / (1.0 - confidence))
    lagrange_gradient = nu - threshold + excess.mean().item() / (1.0 - confidence)
    return LagrangianTerms(weights, nu_gradient, lagrange_gradient)


def var_lagrangian_terms(
    objective_costs: th.Tensor,
    constraint_costs: th.Tensor,
    lagrange_multiplier: float,
    confidence: float,
    threshold: float,
) -> LagrangianTerms:
    """
    The sample gradients of the chance-constrained (VaR) Lagrangian L(θ, λ) = E[J] + λ(P(D >= β) − (1 − α)),
    i.e. the constraint VaR_α(D) <= β written as P(D >= β) <= 1 − α (JMLR 2018, §4.3), with 1_j = 1{D_j >= β}:

    - ∇_θ L ≈ (1/N) Σ_j ∇_θ log P_θ(ξ_j) · w_j,  w_j = J_j + λ · 1_j
    - ∇_λ L ≈ (1/N) Σ_j 1_j − (1 − α)

    :param objective_costs: J_j, shape (N,)
    :param constraint_costs: D_j, shape (N,)
    :param lagrange_multiplier: λ >= 0
    :param confidence: α in (0, 1)
    :param threshold: β, the cost level whose exceedance probability is bounded by 1 − α
    :return: the weights w (N,), ∂_ν L = 0 and ∇_λ L
    """
    exceed = (constraint_costs >= threshold).to(constraint_costs.dtype)  # 1_j, (N,)
    weights = objective_costs + lagrange_multiplier * exceed
    return LagrangianTerms(weights, 0.0, exceed.mean().item() - (1.0 - confidence))


def leave_one_out_baseline(weights: th.Tensor) -> th.Tensor:
    """
    w_j − mean_{i≠j} w_i: a baseline independent of episode j, so the likelihood-ratio gradient stays unbiased.

    :param weights: (N,), N >= 2
    :return: (N,)
    """
    n = weights.numel()
    return weights - (weights.sum() - weights) / (n - 1)


class CVaRReinforce(LagrangianMixin, RobustAlgorithmMixin, OnPolicyAlgorithm):
    """
    CVaR-constrained policy gradient (CVaR-PG): episodic REINFORCE on the Lagrangian of a CVaR (or VaR) constraint
    on the episode cost, with the VaR estimate ν, the policy θ and the Lagrange multiplier λ updated on three
    Robbins–Monro timescales.

    Paper: "Risk-Constrained Reinforcement Learning with Percentile Risk Criteria" (Chow, Ghavamzadeh, Janson &
    Pavone), JMLR 18(167), 2018; first as "Algorithms for CVaR Optimization in MDPs" (Chow & Ghavamzadeh), NeurIPS 2014

    Original implementation: not published

    Problem: min_θ E[J] subject to CVaR_α(D) <= β (``constraint="cvar"``) or P(D >= β) <= 1 − α
    (``constraint="var"``, the chance constraint VaR_α(D) <= β), with J = −Σ_t γ^t r_t the objective cost and D
    the constraint cost: J itself, or Σ_t γ^t info[``cost_info_key``]. Every ``n_episodes_per_update`` complete
    episodes, with k the update count:

    - θ ← Γ_Θ[θ − ζ_2(k) ∇_θ L],  ν ← Γ_N[ν − ζ_3(k) ∂_ν L],  λ ← Γ_Λ[λ + ζ_1(k) ∇_λ L] (simultaneously, from
      ν_k, θ_k, λ_k; see :func:`cvar_lagrangian_terms` and :func:`var_lagrangian_terms`); with
      ``var_step="quantile"`` ν steps along ∂_ν L / λ = 1 − P̂(D >= ν)/(1 − α) instead (ours: the same fixed point,
      the α-quantile of D, at a speed that does not depend on λ);
    - ζ_i(k) = c_i/(1 + k/κ)^{p_i}, c = (``lagrange_lr``, ``learning_rate``, ``var_lr``), p = ``step_size_exponents``,
      p_1 > p_2 > p_3 in (0.5, 1]: λ slowest, ν fastest; κ = ``step_size_offset`` (1: the paper's c_i/(k + 1)^{p_i});
    - Γ_Λ clips λ to [0, λ_max] and λ_max doubles whenever λ reaches it; Γ_N clips ν to ``var_bounds`` (default:
      the range of the costs seen so far); Γ_Θ clips every policy parameter to [−``policy_bound``, ``policy_bound``]
      when given.

    ``constraint=None`` (or ``lagrange_max=0``) is risk-neutral REINFORCE on J: λ ≡ 0 and ν is not moved.
    A rollout is the first N episodes to start (an unbiased sample for any number of envs); ``learn()`` stops at
    ``total_timesteps`` and drops a rollout that is not complete by then (warning when a call made no update).
    θ's step goes through the policy's optimizer (Adam by default; ``policy_kwargs=dict(optimizer_class=th.optim.SGD)``
    for the paper's plain gradient step), whose learning rate is set to ζ_2(k) before each update.
    See ``docs/modules/cvar_reinforce.md`` for the logged values and where we depart from the paper.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: c_2, θ's step size at the first update (it decays as ζ_2(k)); it can be a function of the
        current progress remaining (from 1 to 0), which then multiplies the decay
    :param n_episodes_per_update: N, the complete episodes collected before each update
    :param gamma: Discount factor of the episode cost (the paper's CVaR results assume γ < 1; VaR allows γ = 1)
    :param ent_coef: Entropy coefficient in [0, 1e6]: θ's loss subtracts ``ent_coef`` times the mean entropy of π_θ
        over the rollout's steps (0: none, the paper's; a small bonus keeps the policy exploring while λ grows)
    :param max_grad_norm: The maximum value for the gradient clipping of θ's step (None: no clipping, the paper's)
    :param constraint: ``"cvar"``, ``"var"`` or None (risk-neutral REINFORCE; the string ``"none"`` too)
    :param confidence: α in (0, 1), the confidence level of the VaR / CVaR
    :param threshold: β, the bound on CVaR_α(D) or VaR_α(D), in the env's cost units (a cost is a negated reward
        unless ``cost_info_key`` is given); required with a constraint
    :param cost_info_key: the ``info`` key holding each step's constraint cost (None: the cost is the negated reward,
        so D = J)
    :param reward_scale: c in [1e-6, 1e6]: the updates see rewards c·r and costs c·cost, and β, ν's initial value
        and bounds are scaled with them (so that λ's step, whose size is the violation's, suits costs of any unit:
        λ barely moves on Random Barrier's unscaled returns of hundreds); logged values are in the env's units
    :param lagrange_init: λ_0 >= 0
    :param lagrange_max: the initial λ_max in [``lagrange_init``, 1e6] (it doubles whenever λ reaches it, up to 1e6;
        0 keeps λ ≡ 0)
    :param lagrange_lr: c_1 in [0, 1e6], λ's step size at the first update
    :param var_init: ν_0 in the env's cost units, at most 1e12 in absolute value (None: the first batch's empirical VaR_α of D)
    :param var_lr: c_3 in [0, 1e6], ν's step size at the first update (in the scaled cost units)
    :param var_bounds: (low, high), ν's projection interval in the env's cost units, within ±1e12 (None: the range
        of D seen so far)
    :param step_size_exponents: (p_1, p_2, p_3), the decay exponents of λ's, θ's and ν's step sizes
    :param step_size_offset: κ > 0: the step sizes are ζ_i(k) = c_i/(1 + k/κ)^{p_i} (κ = 1: the paper's
        c_i/(k + 1)^{p_i}; a larger κ keeps them near c_i for about κ updates, then they decay at the same rates)
    :param policy_bound: Γ_Θ: clip every policy parameter to [−bound, bound] after each step (None: no projection)
    :param baseline: subtract from each episode's weight the mean of the others' (unbiased; lowers the variance)
    :param var_step: ν's step direction with the CVaR constraint: ``"lagrangian"`` ∂_ν L = λ(1 − P̂(D >= ν)/(1 − α)),
        the paper's, whose speed grows with λ (and is 0 while λ = 0); ``"quantile"`` ∂_ν L / λ = 1 − P̂(D >= ν)/(1 − α),
        the Rockafellar–Uryasev subgradient: the same fixed point (the α-quantile of D) at a speed set by ``var_lr``
        alone, so ν stays the fastest timescale whatever λ does
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation
    :param verbose: Verbosity level: 0 for no output, 1 for info messages (such as device or wrappers used), 2 for
        debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
        Setting it to auto, the code will be run on the GPU if possible.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    _supported_action_space_types: ClassVar[tuple[type[spaces.Space], ...]] = (spaces.Box, spaces.Discrete)
    #: checked in ``__init__`` and again after ``load()``; the relations in ``_check_hyperparameter_relations``
    hyperparameter_checks: ClassVar[dict[str, Check]] = {
        **ON_POLICY_CHECKS,
        "n_episodes_per_update": int_at_least(1),  # N (>= 2 with the baseline)
        "max_grad_norm": optional(float_in(0.0, low_open=True)),
        "constraint": check_constraint,
        **LAGRANGIAN_CHECKS,
        "step_size_exponents": lambda name, value: check_exponents(name, value, 0.5, low_open=True),  # Robbins–Monro
        "policy_bound": optional(float_in(0.0, low_open=True)),
        "baseline": check_bool,
        "var_step": one_of(*VAR_STEPS),
    }
    policy: ReinforcePolicy
    rollout_buffer: EpisodeBuffer  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[ReinforcePolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        n_episodes_per_update: int = 100,
        gamma: float = 0.99,
        ent_coef: float = 0.0,
        max_grad_norm: float | None = None,
        constraint: str | None = "cvar",
        confidence: float = 0.95,
        threshold: float | None = None,
        cost_info_key: str | None = None,
        reward_scale: float = 1.0,
        lagrange_init: float = 0.0,
        lagrange_max: float = 100.0,
        lagrange_lr: float = 0.01,
        var_init: float | None = None,
        var_lr: float = 1.0,
        var_bounds: tuple[float, float] | None = None,
        step_size_exponents: tuple[float, float, float] = (0.65, 0.55, 0.51),
        step_size_offset: float = 1.0,
        policy_bound: float | None = None,
        baseline: bool = False,
        var_step: str = "lagrangian",
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        super().__init__(
            policy=policy,
            env=env,
            learning_rate=learning_rate,
            # OnPolicyAlgorithm's rollout length, advantage and value settings: unused (a rollout is N whole
            # episodes, the policy has no critic)
            n_steps=1,
            gamma=gamma,
            gae_lambda=1.0,
            ent_coef=ent_coef,
            vf_coef=0.0,
            max_grad_norm=max_grad_norm,  # type: ignore[arg-type]  # None: no clipping
            use_sde=False,
            sde_sample_freq=-1,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
            supported_action_spaces=self._supported_action_space_types,
        )
        self.n_episodes_per_update = n_episodes_per_update
        self.constraint = constraint
        self.confidence = confidence
        self.threshold = threshold
        self.cost_info_key = cost_info_key
        self.reward_scale = reward_scale
        self.lagrange_init = lagrange_init
        self.lagrange_max = lagrange_max
        self.lagrange_lr = lagrange_lr
        self.var_init = var_init
        self.var_lr = var_lr
        self.var_bounds = var_bounds
        self.step_size_exponents = step_size_exponents
        self.step_size_offset = step_size_offset
        self.policy_bound = policy_bound
        self.baseline = baseline
        self.var_step = var_step
        # User errors before any network is built (and again in _setup_model, after load())
        self._check_hyperparameters()
        # Plain-Python state lives here, not in _setup_model (which load() calls after restoring the saved values):
        # whether ν has its initial value yet, the range of the constraint costs seen (Γ_N's default interval)
        self._nu_initialised = self.var_init is not None
        self._cost_range: list[float] | None = None
        self._episodes_left = 0  # episodes of the rollout still to end when learn() stopped it (for its warning)
        if _init_setup_model:
            self._setup_model()

    def _check_hyperparameter_relations(self) -> None:
        super()._check_hyperparameter_relations()  # λ_0 <= λ_max, ν_0 in var_bounds
        # λ slowest, ν fastest: ζ_1 = o(ζ_2), ζ_2 = o(ζ_3), the three timescales of the convergence proof
        check_timescale_order("step_size_exponents", self.step_size_exponents)
        if self.baseline:  # the leave-one-out baseline needs another episode
            check_int("n_episodes_per_update", self.n_episodes_per_update, 2)

    def _setup_model(self) -> None:
        # Again after load() (which skips __init__): the saved values and the caller's overrides
        self._check_hyperparameters()
        self._check_threshold()
        if not hasattr(self, "_episodes_left"):  # a file saved before it existed
            self._episodes_left = 0
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space, self.action_space, self.lr_schedule, **self.policy_kwargs
        )
        self.policy = self.policy.to(self.device)
        self.rollout_buffer = EpisodeBuffer(
            self.n_episodes_per_update, self.observation_space, self.action_space, self.n_envs, self.gamma, self.device
        )
        # λ, λ_max and ν (ν in the env's cost units), saved with the model: load() restores them over these
        self._init_lagrangian()

    # ------------------------------------------------------------------------------------------------- rollouts

    def _step_costs(self, rewards: np.ndarray, infos: list[dict[str, Any]]) -> np.ndarray:
        """The constraint cost of each env's step: ``info[cost_info_key]``, or the negated reward."""
        if self.cost_info_key is None:
            return -np.asarray(rewards, dtype=np.float64)
        return step_costs_from_info(infos, self.cost_info_key)

    def collect_rollouts(  # type: ignore[override]
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: EpisodeBuffer,
        n_rollout_steps: int,
    ) -> bool:
        """
        Collect the first ``n_episodes_per_update`` episodes to start, all played to their end, with the current
        policy (OnPolicyAlgorithm's ``collect_rollouts``, whose fixed step count is replaced by a count of whole
        episodes).

        With several envs the episodes that start after the N-th one are played but not used (keeping the first N
        to *end* instead would over-sample the short ones), and every env starts a fresh episode at the next
        collection: each episode is played by one policy θ_k from its first step. The collection stops, unused, when
        ``learn()``'s ``total_timesteps`` is reached first (an env whose episodes never end cannot hang it).

        :param env: The training environment
        :param callback: Callback that will be called at each step
            (and at the beginning and end of the rollout)
        :param rollout_buffer: Buffer to fill with episodes
        :param n_rollout_steps: unused (OnPolicyAlgorithm.learn passes ``n_steps``)
        :return: True if the episodes were collected, False if the callback stopped the rollout or the budget
            of ``learn()`` ran out first
        """
        self.policy.set_training_mode(False)
        if self._last_obs is None or rollout_buffer.has_open_steps:
            # the open episodes began under the previous policy (or a callback stopped the last collection)
            self._last_obs = env.reset()  # type: ignore[assignment]
            self._last_episode_starts = np.ones((env.num_envs,), dtype=bool)
        rollout_buffer.reset()
        callback.on_rollout_start()

        while not rollout_buffer.full:
            with th.no_grad():
                actions = self.policy(obs_as_tensor(self._last_obs, self.device)).cpu().numpy()  # type: ignore[arg-type]
            # the Gaussian is unbounded: clip what the env gets, keep the sampled action for log π_θ(a|s)
            clipped_actions = actions
            if isinstance(self.action_space, spaces.Box):
                clipped_actions = np.clip(actions, self.action_space.low, self.action_space.high)
            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += env.num_envs

            # the names SB3's collect_rollouts gives its callbacks (self.locals), spelled out
            callback.update_locals(
                {
                    "self": self,
                    "env": env,
                    "callback": callback,
                    "rollout_buffer": rollout_buffer,
                    "n_rollout_steps": n_rollout_steps,
                    "actions": actions,
                    "clipped_actions": clipped_actions,
                    "new_obs": new_obs,
                    "rewards": rewards,
                    "dones": dones,
                    "infos": infos,
                }
            )
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            rollout_buffer.add(self._last_obs, actions, rewards, self._step_costs(rewards, infos), dones, infos)  # type: ignore[arg-type]
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones
            if self.num_timesteps >= self._total_timesteps and not rollout_buffer.full:
                # learn()'s budget is spent before the N episodes ended: no update on a partial (biased) batch
                self._episodes_left = rollout_buffer.n_episodes - len(rollout_buffer.complete)
                return False

        crashed = np.array(rollout_buffer.crashed)
        if not np.isnan(crashed).all():
            self.logger.record("rollout/crash_rate", float(np.nanmean(crashed)))
        callback.update_locals({"self": self, "env": env, "rollout_buffer": rollout_buffer, "crashed": crashed})
        callback.on_rollout_end()
        return True

    # ---------------------------------------------------------------------------------------------------- update

    def _lagrangian_terms(self, objective_costs: th.Tensor, constraint_costs: th.Tensor, nu: float) -> LagrangianTerms:
        """The sample gradients for the configured constraint, in the scaled cost units (ν and β scaled)."""
        if self.constraint is None:
            return LagrangianTerms(objective_costs, 0.0, 0.0)
        lagrange_multiplier, beta = float(self.lagrange_multiplier), self._scaled_threshold()
        if self.constraint == "cvar":
            return cvar_lagrangian_terms(objective_costs, constraint_costs, nu, lagrange_multiplier, self.confidence, beta)
        return var_lagrangian_terms(objective_costs, constraint_costs, lagrange_multiplier, self.confidence, beta)

    def train(self) -> None:
        """Update ν, θ and λ from the episodes of the last rollout (one iteration k of the algorithm)."""
        self.policy.set_training_mode(True)
        batch: EpisodeBatch = self.rollout_buffer.get()
        n_episodes = batch.returns.numel()
        scale, alpha = self.reward_scale, self.confidence
        # J_j = −c Σ_t γ^t r_t (the objective cost) and D_j = c Σ_t γ^t cost_t (the constraint cost), (N,)
        objective_costs = -scale * batch.returns
        constraint_costs = scale * batch.costs
        env_costs = batch.costs.cpu().numpy()
        low, high = float(env_costs.min()), float(env_costs.max())
        self._cost_range = (
            [low, high] if self._cost_range is None else [min(low, self._cost_range[0]), max(high, self._cost_range[1])]
        )
        # ν is used by the CVaR constraint only, and not at all while λ ≡ 0 (no constraint, or λ_max = 0)
        uses_nu = self.constraint == "cvar" and not self._multiplier_is_zero
        if uses_nu and not self._nu_initialised:
            # ν_0: the first batch's empirical VaR_α of D [ours: the paper leaves ν_0 free]
            self.nu.fill_(empirical_var(env_costs, alpha))
            self._nu_initialised = True
        nu = scale * float(self.nu)  # ν_k, scaled

        terms = self._lagrangian_terms(objective_costs, constraint_costs, nu)
        weights = leave_one_out_baseline(terms.weights) if self.baseline else terms.weights

        # θ_{k+1} = Γ_Θ[θ_k − ζ_2(k) (1/N) Σ_j ∇_θ log P_θ(ξ_j) w_j], log P_θ(ξ_j) = Σ_t log π_θ(a_t|s_t)
        policy_step = self._step_size(1, self.lr_schedule(self._current_progress_remaining))
        update_learning_rate(self.policy.optimizer, policy_step)
        log_prob, entropy = self.policy.log_prob(batch.observations, batch.actions)  # (T,) over all steps
        step_weights = weights.to(log_prob.dtype)[batch.episode_index]  # w_{j(t)}, (T,)
        policy_loss = (step_weights * log_prob).sum() / n_episodes
        loss = policy_loss
        if self.ent_coef > 0.0:
            if entropy is None:
                raise ValueError(f"ent_coef={self.ent_coef} needs an entropy, which this action distribution lacks")
            loss = loss - self.ent_coef * entropy.mean()  # an entropy bonus [ours: not in the paper]
        self.policy.optimizer.zero_grad()
        loss.backward()
        if self.max_grad_norm is not None:
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
        self.policy.optimizer.step()
        if self.policy_bound is not None:
            with th.no_grad():
                for parameter in self.policy.parameters():
                    parameter.clamp_(-self.policy_bound, self.policy_bound)

        if uses_nu:
            # ν_{k+1} = Γ_N[ν_k − ζ_3(k) ∂_ν L], from ν_k and λ_k; "quantile": ∂_ν L / λ = 1 − P̂(D >= ν)/(1 − α)
            nu_gradient = terms.nu_gradient
            if self.var_step == "quantile":
                nu_gradient = 1.0 - (constraint_costs >= nu).to(th.float64).mean().item() / (1.0 - alpha)
            self._update_nu(nu_gradient, self.var_bounds if self.var_bounds is not None else self._cost_range)
            self.logger.record("train/nu_gradient", nu_gradient)
        if self.constraint is not None:
            # λ_{k+1} = Γ_Λ[λ_k + ζ_1(k) ∇_λ L], from ν_k
            self._update_lagrange_multiplier(terms.lagrange_gradient)

        self._n_updates += 1
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/learning_rate", policy_step)
        self.logger.record("train/policy_loss", policy_loss.item())
        if entropy is not None:
            self.logger.record("train/entropy", entropy.mean().item())
        self.logger.record("train/cost_mean", float(env_costs.mean()))
        self.logger.record("train/var", float(self.nu) if self.constraint == "cvar" else empirical_var(env_costs, alpha))
        self.logger.record("train/cvar", empirical_cvar(env_costs, alpha))
        self.logger.record("train/lagrange_multiplier", float(self.lagrange_multiplier))
        self.logger.record("train/lagrange_multiplier_max", float(self.lagrange_multiplier_max))
        if self.constraint == "cvar":
            # H_α(D, ν_k) − β in the env's units: the λ step's direction
            self.logger.record("train/constraint_violation", terms.lagrange_gradient / scale)
        elif self.constraint == "var":
            # P̂(D >= β) − (1 − α)
            self.logger.record("train/constraint_violation", terms.lagrange_gradient)
        elif self.threshold is not None:
            self.logger.record(
                "train/constraint_violation",
                rockafellar_uryasev(env_costs, empirical_var(env_costs, alpha), alpha) - self.threshold,
            )

    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "CVaRReinforce",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> CVaRReinforce:
        """
        Return a trained model.

        :param total_timesteps: The total number of samples (env steps) to train on: a collection still incomplete
            when it is reached is stopped and not used (a warning says so when this call made no update at all)
        :param callback: callback(s) called at every step with state of the algorithm.
        :param log_interval: The number of updates (of N episodes each) between two logs
        :param tb_log_name: the name of the run for TensorBoard logging
        :param reset_num_timesteps: whether or not to reset the current timestep number (used in logging)
        :param progress_bar: Display a progress bar using tqdm and rich.
        :return: the trained model
        """
        n_updates = self._n_updates
        self._episodes_left = 0
        super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
        if self._n_updates == n_updates and self._episodes_left:
            ended = self.n_episodes_per_update - self._episodes_left
            warnings.warn(
                f"{type(self).__name__}.learn(total_timesteps={total_timesteps}) made no update: only {ended} of "
                f"n_episodes_per_update={self.n_episodes_per_update} episodes ended within the budget (an update "
                "needs whole episodes; give an env whose episodes never end a time limit, e.g. gymnasium's TimeLimit)",
                UserWarning,
                stacklevel=2,
            )
        return self


__all__ = [
    "CVaRReinforce",
    "LagrangianTerms",
    "cvar_lagrangian_terms",
    "leave_one_out_baseline",
    "step_costs_from_info",
    "var_lagrangian_terms",
]
