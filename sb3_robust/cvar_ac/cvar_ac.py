"""
The actor-critic CVaR algorithm of Chow, Ghavamzadeh, Janson & Pavone ("Risk-Constrained Reinforcement Learning with
Percentile Risk Criteria", JMLR 2018, Algorithm 2): A2C on the augmented MDP whose state carries the remaining cost
budget x (:mod:`sb3_robust.cvar_ac.budget`), with ν updated by a finite difference of the critic (SPSA).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, ClassVar, overload

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.vec_env import VecEnv

from sb3_robust.common.base import RobustAlgorithmMixin
from sb3_robust.common.checks import Check, check_bool, check_float, float_in, int_at_least
from sb3_robust.common.risk import check_exponents, check_timescale_order, empirical_cvar
from sb3_robust.cvar_ac.budget import BudgetVecEnv, BudgetWrapper, augmented_space
from sb3_robust.cvar_ac.policies import MlpPolicy
from sb3_robust.cvar_reinforce.lagrangian import LAGRANGIAN_CHECKS, ON_POLICY_CHECKS, LagrangianMixin, check_rate

#: exponent of the finite-difference width Δ_k = spsa_delta / (1 + k/κ)^p (Spall's recommended 0.101)
SPSA_DELTA_EXPONENT = 0.101
#: the bounds of ``spsa_delta`` (float32 safety: ν ± Δ is fed to the critic in float32)
SPSA_DELTA_BOUNDS = (1e-6, 1e6)


def check_budget_discount(name: str, value: Any) -> float:
    """
    γ of the augmented MDP: in (0, 1], since the budget update x' = (x − c)/γ divides by it.

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the value as a float
    :raises TypeError: if it is not a number
    :raises ValueError: if it is outside (0, 1]
    """
    gamma = check_float(name, value, 0.0, 1.0)
    if gamma == 0.0:
        raise ValueError(f"{name} must be in (0, 1] (the budget update divides by it), got {value!r}")
    return gamma


def _callbacks(callback: Any) -> Iterator[Any]:
    """The callbacks of ``learn()``'s argument (a list, a ``CallbackList``, one callback or None), flattened."""
    if isinstance(callback, (list, tuple)):
        for item in callback:
            yield from _callbacks(item)
    elif isinstance(callback, CallbackList):
        yield from _callbacks(callback.callbacks)
    elif callback is not None:
        yield callback


class CVaRActorCritic(LagrangianMixin, RobustAlgorithmMixin, A2C):
    """
    CVaR-constrained actor-critic (CVaR-AC): A2C on the augmented MDP (s, x) of a CVaR constraint, with the VaR
    estimate ν updated by a finite difference of the critic and the Lagrange multiplier λ by the episodes' tail.

    Paper: "Risk-Constrained Reinforcement Learning with Percentile Risk Criteria" (Chow, Ghavamzadeh, Janson &
    Pavone), JMLR 18(167), 2018, Algorithm 2 (actor-critic, SPSA for ν)

    Original implementation: not published

    Problem: min_θ E[J] subject to CVaR_α(D) <= β, J = −Σ_t γ^t r_t the objective cost and D = Σ_t γ^t c_t the
    constraint cost (J itself, or the costs ``info[cost_info_key]``), both times ``reward_scale``. The env is wrapped
    in :class:`~sb3_robust.cvar_ac.budget.BudgetVecEnv`: the policy and the critic see (s, x), x_0 = ν,
    x' = (x − c)/γ, and the reward is the scaled r plus, at an episode's end, minus the terminal cost
    λ(−x_T)⁺/(1 − α). Every rollout of ``n_steps``,
    with k the update count:

    - θ and the critic V(s, x): A2C's update on the augmented rewards (TD(``gae_lambda``) advantages: 0 is the
      paper's TD(0) critic), θ's learning rate ζ_2(k) = ``learning_rate``/(1 + k/κ)^{p_2}, the critic's
      ``learning_rate`` undecayed (the fastest timescale);
    - ν ← Γ_N[ν − ζ_3(k)(λ + (V_D(s_0, ν + Δ_k) − V_D(s_0, ν − Δ_k))/(2Δ_k))], V_D = −V the critic's cost, averaged
      over recent episode starts s_0 (in one dimension SPSA is this central difference); Δ_k = ``spsa_delta``/(1 +
      k/κ)^0.101;
    - λ ← Γ_Λ[λ + ζ_1(k)(ν − β + mean_j (D_j − ν)⁺/(1 − α))] over the episodes that ended in the rollout (the
      paper's per-step form, with the terminal indicator and 1/(1 − γ), estimates the same quantity); λ_max doubles
      when λ reaches it. ζ_i(k) = c_i/(1 + k/κ)^{p_i} as in :class:`~sb3_robust.cvar_reinforce.CVaRReinforce`,
      p = ``step_size_exponents`` in [0, 1], non-increasing (speeds critic >= ν >= θ >= λ). The default (0, 0, 0) is
      constant steps; the paper's decaying steps, e.g. (0.65, 0.55, 0.51), are the option.

    The policy acts on (s, x), and x must follow the costs: :meth:`wrap_env` gives the env as the policy sees it, and
    the evaluators wrap their env themselves (an ``EvalCallback``'s, rl_zoo3's included, and
    :func:`~sb3_robust.evaluation.evaluate_robustness`'s), with x_0 = the current ν. With
    ``lagrange_max=0`` (λ ≡ 0: ν is not moved) and the default exponents it is A2C on (s, ν_0) with the scaled
    rewards, update for update.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy is not supported: the state is a flat vector)
    :param env: The environment to learn from (if registered in Gym, can be str); flat Box observations
    :param learning_rate: The learning rate of θ and the critic (A2C's); it can be a function of the current
        progress remaining (from 1 to 0); θ's decays further as ζ_2(k) when p_2 > 0, the critic's does not
    :param n_steps: The number of steps to run for each environment per update
    :param gamma: Discount factor
    :param gae_lambda: Factor for trade-off of bias vs variance for Generalized Advantage Estimator (0: TD(0), the
        paper's)
    :param ent_coef: Entropy coefficient for the loss calculation, in [0, 1e6]
    :param vf_coef: Value function coefficient for the loss calculation, in [0, 1e6]
    :param max_grad_norm: The maximum value for the gradient clipping
    :param rms_prop_eps: RMSProp epsilon (> 0). It stabilizes square root computation in denominator
        of RMSProp update; ``load(path, rms_prop_eps=...)`` sets it in the loaded optimizer
    :param use_rms_prop: Whether to use RMSprop (default) or Adam as optimizer; ``load()`` refuses to change it
        (the saved optimizer state is the other optimizer's)
    :param normalize_advantage: Whether to normalize or not the advantage
    :param confidence: α in (0, 1), the confidence level of the CVaR
    :param threshold: β, the bound on CVaR_α(D), in the env's cost units (required)
    :param cost_info_key: the ``info`` key holding each step's cost (None: the negated reward)
    :param reward_scale: c in [1e-6, 1e6]: the rewards and costs are scaled by c (β, ν's initial value and bounds
        too)
    :param lagrange_init: λ_0 >= 0
    :param lagrange_max: the initial λ_max in [``lagrange_init``, 1e6] (it doubles whenever λ reaches it, up to 1e6;
        0 keeps λ ≡ 0)
    :param lagrange_lr: c_1 in [0, 1e6], λ's step size at the first update
    :param var_init: ν_0 in the env's cost units, at most 1e12 in absolute value (None: 0)
    :param var_lr: c_3 in [0, 1e6], ν's step size at the first update (in the scaled cost units)
    :param var_bounds: (low, high), ν's projection interval in the env's cost units, within ±1e12 (None: the range
        of the episode costs seen so far)
    :param step_size_exponents: (p_1, p_2, p_3) in [0, 1], non-increasing: the decay exponents of λ's, θ's and ν's
        step sizes ((0, 0, 0): constant steps, A2C's for θ)
    :param step_size_offset: κ > 0 of the step sizes ζ_i(k) = c_i/(1 + k/κ)^{p_i}
    :param spsa_delta: Δ_0 in [1e-6, 1e6], the finite-difference half-width of the ν step at the first update
        (scaled units)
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

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy}
    _supported_action_space_types: ClassVar[tuple[type[spaces.Space], ...]] = (spaces.Box, spaces.Discrete)
    #: checked in ``__init__`` and again after ``load()``; the relations in ``_check_hyperparameter_relations``
    hyperparameter_checks: ClassVar[dict[str, Check]] = {
        **ON_POLICY_CHECKS,
        "gamma": check_budget_discount,
        "n_steps": int_at_least(1),
        "gae_lambda": float_in(0.0, 1.0),
        "vf_coef": check_rate,
        "max_grad_norm": float_in(0.0, low_open=True),
        "rms_prop_eps": float_in(0.0, low_open=True),
        "use_rms_prop": check_bool,
        "normalize_advantage": check_bool,
        **LAGRANGIAN_CHECKS,
        # in [0, 1]: the critic's step (A2C's rate) never decays, exponent 0, so constant steps are allowed
        "step_size_exponents": lambda name, value: check_exponents(name, value, 0.0),
        "spsa_delta": float_in(*SPSA_DELTA_BOUNDS),  # Δ_0
    }
    #: the Lagrangian's constraint (CVaR only: the chance constraint has no augmented-MDP form here)
    constraint = "cvar"
    env: BudgetVecEnv  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 7e-4,
        n_steps: int = 5,
        gamma: float = 0.99,
        gae_lambda: float = 0.0,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        rms_prop_eps: float = 1e-5,
        use_rms_prop: bool = True,
        normalize_advantage: bool = False,
        confidence: float = 0.95,
        threshold: float | None = None,
        cost_info_key: str | None = None,
        reward_scale: float = 1.0,
        lagrange_init: float = 0.0,
        lagrange_max: float = 100.0,
        lagrange_lr: float = 0.01,
        var_init: float | None = None,
        var_lr: float = 0.1,
        var_bounds: tuple[float, float] | None = None,
        step_size_exponents: tuple[float, float, float] = (0.0, 0.0, 0.0),
        step_size_offset: float = 1.0,
        spsa_delta: float = 0.1,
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
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            rms_prop_eps=rms_prop_eps,
            # A2C's RMSprop is set below, after the checks and on a copy (A2C writes into the caller's policy_kwargs)
            use_rms_prop=False,
            normalize_advantage=normalize_advantage,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.rms_prop_eps = rms_prop_eps
        self.use_rms_prop = use_rms_prop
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
        self.spsa_delta = spsa_delta
        # User errors before any network is built (and again in _setup_model, after load())
        self._check_hyperparameters()
        if self.use_rms_prop and "optimizer_class" not in self.policy_kwargs:  # A2C's (stable_baselines3/a2c/a2c.py)
            optimizer_kwargs = dict(alpha=0.99, eps=self.rms_prop_eps, weight_decay=0)
            self.policy_kwargs = dict(self.policy_kwargs, optimizer_class=th.optim.RMSprop, optimizer_kwargs=optimizer_kwargs)
        if self.env is not None:
            # the augmented MDP (s, x) of the checked γ, α, scale and cost key: what the policy and the critic see
            self.env = self._budget_env(self.env, self.gamma, self.confidence, self.reward_scale, self.cost_info_key)
            self.observation_space = self.env.observation_space
        self._cost_range: list[float] | None = None  # the range of the episode costs seen (Γ_N's default interval)
        self._eval_envs: list[VecEnv] = []  # the EvalCallbacks' envs of the current learn() (their x_0 follows ν)
        if _init_setup_model:
            self._setup_model()

    def _check_hyperparameter_relations(self) -> None:
        super()._check_hyperparameter_relations()  # λ_0 <= λ_max, ν_0 in var_bounds
        # non-increasing: the speeds keep the paper's order critic >= ν >= θ >= λ (the critic's exponent is 0)
        check_timescale_order("step_size_exponents", self.step_size_exponents, strict=False)

    def _setup_model(self) -> None:
        # Again after load() (which skips __init__): the saved values and the caller's overrides
        self._check_hyperparameters()
        self._check_threshold()
        super()._setup_model()
        self._split_optimizer()
        self._init_lagrangian()

    def _split_optimizer(self) -> None:
        """
        A2C's optimizer with two parameter groups, θ's (group 0) and the critic's (group 1), so that θ's step can
        decay (ζ_2) while the critic's does not. The optimizers are element-wise: with equal rates the updates are
        A2C's, bit for bit.
        """
        policy = self.policy
        critic_modules = [policy.mlp_extractor.value_net, policy.value_net]
        if not policy.share_features_extractor:
            critic_modules.append(policy.vf_features_extractor)
        critic_ids = {id(parameter) for module in critic_modules for parameter in module.parameters()}
        actor = [parameter for parameter in policy.parameters() if id(parameter) not in critic_ids]
        critic = [parameter for parameter in policy.parameters() if id(parameter) in critic_ids]
        policy.optimizer = policy.optimizer_class(
            [{"params": actor}, {"params": critic}], lr=self.lr_schedule(1), **policy.optimizer_kwargs
        )  # type: ignore[call-arg]  # torch's Optimizer stub has no lr (SB3's policies.py ignores it too)

    @classmethod
    def _budget_env(
        cls, env: GymEnv | str, gamma: float, confidence: float, reward_scale: float, cost_info_key: str | None
    ) -> BudgetVecEnv:
        """The user's env (an id, a Gymnasium env or a VecEnv) as the augmented MDP's, for training."""
        if isinstance(env, BudgetVecEnv):
            return env
        venv = env if isinstance(env, VecEnv) else cls._wrap_env(maybe_make_env(env, 0))  # Monitor + VecEnv, as SB3
        return BudgetVecEnv(venv, gamma, confidence, reward_scale, cost_info_key)

    @classmethod
    def _wrap_env(cls, env: GymEnv, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:
        venv = super()._wrap_env(env, verbose, monitor_wrapper)
        augmented_space(venv.observation_space)  # a TypeError unless the observations are a flat Box, before SB3's checks
        return venv

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_eval_envs"]

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """
        Set the env to train on, wrapped as the augmented MDP if it is not a
        :class:`~sb3_robust.cvar_ac.budget.BudgetVecEnv` already.

        :param env: The environment for learning a policy
        :param force_reset: Force call to ``reset()`` before training
        """
        budget_env = self._budget_env(env, self.gamma, self.confidence, self.reward_scale, self.cost_info_key)
        super().set_env(budget_env, force_reset)

    @overload
    def wrap_env(self, env: gym.Env) -> BudgetWrapper: ...

    @overload
    def wrap_env(self, env: VecEnv | str) -> BudgetVecEnv: ...

    def wrap_env(self, env: GymEnv | str) -> BudgetWrapper | BudgetVecEnv:
        """
        The env as the policy sees it, for evaluation: observations (s, x) with x_0 = the current ν, the env's own
        rewards. A Gymnasium env stays one (a :class:`~sb3_robust.cvar_ac.budget.BudgetWrapper`: what
        :func:`~sb3_robust.evaluation.evaluate_robustness` plays); a VecEnv or an env id becomes a
        :class:`~sb3_robust.cvar_ac.budget.BudgetVecEnv` (for SB3's ``evaluate_policy``).

        :param env: an env id, a Gymnasium env or a VecEnv
        :return: the augmented env
        """
        nu = self.reward_scale * float(self.nu)
        if isinstance(env, gym.Env):
            return BudgetWrapper(env, nu, self.gamma, self.reward_scale, self.cost_info_key)
        venv = env.venv if isinstance(env, BudgetVecEnv) else env
        if not isinstance(venv, VecEnv):
            venv = self._wrap_env(maybe_make_env(venv, self.verbose), self.verbose)  # Monitor + VecEnv, as SB3 does
        budget = BudgetVecEnv(venv, self.gamma, self.confidence, self.reward_scale, self.cost_info_key, shape_rewards=False)
        budget.nu = nu
        return budget

    @classmethod
    def load(
        cls,
        path: Any,
        env: Any = None,
        device: Any = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> Any:
        """
        Load the model from a zip file (SB3's ``load``); an env that is not a :class:`BudgetVecEnv` is wrapped with
        the saved γ, α, scale and cost key first.

        :param path: path to the file (or a file-like) where to load the agent from
        :param env: the new environment to run the loaded model on (can be None if you only need prediction)
        :param device: device on which the code should run
        :param custom_objects: dictionary of objects to replace upon loading, as in SB3
        :param print_system_info: whether to print the system info of the saved model and of this machine
        :param force_reset: force a ``reset()`` before training (as in SB3)
        :param kwargs: extra arguments to change the model when loading (constructor arguments only);
            ``rms_prop_eps`` is set in the loaded RMSprop optimizer, ``use_rms_prop`` cannot change the optimizer
        :return: new model instance with loaded parameters
        :raises ValueError: for ``use_rms_prop`` other than the saved optimizer's, or ``rms_prop_eps`` with Adam
        """
        use_rms_prop = kwargs.pop("use_rms_prop", None)
        rms_prop_eps = kwargs.pop("rms_prop_eps", None)
        if use_rms_prop is not None:
            use_rms_prop = check_bool("use_rms_prop", use_rms_prop)
        if rms_prop_eps is not None:
            rms_prop_eps = check_float("rms_prop_eps", rms_prop_eps, 0.0, low_open=True)
        wrap = env is not None and not isinstance(env, BudgetVecEnv)
        if wrap or use_rms_prop is not None or rms_prop_eps is not None:
            from sb3_robust.common.files import check_model_file

            check_model_file(path, cls, custom_objects)  # one line for a damaged or foreign file, before reading it
            data, _, _ = load_from_zip_file(path, device=device, custom_objects=custom_objects, load_data=True)
            data = data or {}
            optimizer_class = (data.get("policy_kwargs") or {}).get("optimizer_class", th.optim.Adam)
            saved_rms_prop = isinstance(optimizer_class, type) and issubclass(optimizer_class, th.optim.RMSprop)
            if use_rms_prop is not None and use_rms_prop != saved_rms_prop:
                raise ValueError(
                    f"use_rms_prop cannot be changed by load() (the saved optimizer state is "
                    f"{getattr(optimizer_class, '__name__', optimizer_class)}'s), got {use_rms_prop!r}"
                )
            if rms_prop_eps is not None and not saved_rms_prop:
                raise ValueError(f"rms_prop_eps applies to RMSprop, the saved model uses Adam, got {rms_prop_eps!r}")
            if wrap:
                saved = {**data, **kwargs}  # the saved settings and the overrides
                env = cls._budget_env(env, saved["gamma"], saved["confidence"], saved["reward_scale"], saved["cost_info_key"])
        model = super().load(
            path,
            env=env,
            device=device,
            custom_objects=custom_objects,
            print_system_info=print_system_info,
            force_reset=force_reset,
            **kwargs,
        )
        if rms_prop_eps is not None:  # after the saved optimizer state (and its eps) is restored
            for group in model.policy.optimizer.param_groups:
                group["eps"] = rms_prop_eps
            model.policy.optimizer_kwargs["eps"] = rms_prop_eps
            model.policy_kwargs.setdefault("optimizer_kwargs", {})["eps"] = rms_prop_eps
            model.rms_prop_eps = rms_prop_eps
        return model

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        # An EvalCallback's env (rl_zoo3's too) is the task itself: its episodes are played on (s, x), x_0 = ν
        self._eval_envs = []
        for item in _callbacks(callback):
            if isinstance(item, EvalCallback):
                if not isinstance(item.eval_env, BudgetVecEnv):
                    item.eval_env = self.wrap_env(item.eval_env)
                self._eval_envs.append(item.eval_env)
        return super()._init_callback(callback, progress_bar)

    def collect_rollouts(self, env: VecEnv, callback: Any, rollout_buffer: Any, n_rollout_steps: int) -> bool:  # type: ignore[override]
        """
        A2C's rollout on the augmented MDP, with the wrapper's ν and λ set to the model's first.

        :param env: The training environment (a BudgetVecEnv)
        :param callback: Callback that will be called at each step
        :param rollout_buffer: Buffer to fill with rollouts
        :param n_rollout_steps: Number of experiences to collect per environment
        :return: True if function returned with at least ``n_rollout_steps`` collected
        """
        self._sync_env()
        return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        # before SB3 resets the env: the first episodes start from the model's ν too
        self._sync_env()
        return super()._setup_learn(*args, **kwargs)

    def _sync_env(self) -> None:
        # the training env's ν and λ, and the evaluation envs' ν (x_0 of their next episodes)
        for env in [self.env, *self._eval_envs]:
            if isinstance(env, BudgetVecEnv):
                env.nu = self.reward_scale * float(self.nu)
        if isinstance(self.env, BudgetVecEnv):
            self.env.lagrange_multiplier = float(self.lagrange_multiplier)

    def _update_learning_rate(self, optimizers: Any) -> None:
        # A2C's learning rate at the current progress: θ's decayed as ζ_2(k) (group 0), the critic's not (group 1)
        critic_rate = self.lr_schedule(self._current_progress_remaining)
        learning_rate = self._step_size(1, critic_rate)
        self.logger.record("train/learning_rate", learning_rate)
        self.logger.record("train/critic_learning_rate", critic_rate)
        for optimizer in optimizers if isinstance(optimizers, list) else [optimizers]:
            for index, group in enumerate(optimizer.param_groups):
                group["lr"] = critic_rate if index == 1 else learning_rate

    def _critic_cost(self, initial: np.ndarray, nu: float) -> float:
        """V_D(s_0, ν) = −V(s_0, x_0 = ν), averaged over the episode starts."""
        observations = np.concatenate([initial, np.full((len(initial), 1), nu, dtype=np.float32)], axis=1)
        with th.no_grad():
            values = self.policy.predict_values(th.as_tensor(observations, device=self.device))
        return -float(values.mean())

    def train(self) -> None:
        """A2C's update of θ and the critic, then the ν (finite difference of the critic) and λ steps."""
        super().train()  # θ, w: A2C on the augmented rewards; advances _n_updates
        k = self._n_updates - 1  # ν and λ step with the k that θ's step used
        env = self.env
        scale, alpha = self.reward_scale, self.confidence
        nu, lagrange = scale * float(self.nu), float(self.lagrange_multiplier)
        finished = np.array(env.finished).reshape(-1, 2)
        env.finished = []
        if len(finished):
            low, high = float(finished[:, 0].min()) / scale, float(finished[:, 0].max()) / scale
            self._cost_range = (
                [low, high] if self._cost_range is None else [min(low, self._cost_range[0]), max(high, self._cost_range[1])]
            )
        bounds = self.var_bounds if self.var_bounds is not None else self._cost_range
        # λ ≡ 0 (λ_max = 0): the Lagrangian does not depend on ν, which is not moved (the model is A2C on (s, ν_0))
        if env.initial_observations and bounds is not None and not self._multiplier_is_zero:
            # ∂_ν L ≈ λ + (V_D(s_0, ν + Δ) − V_D(s_0, ν − Δ))/(2Δ), the critic evaluated (eval mode: no batch-norm
            # statistics or dropout from these queries)
            self.policy.set_training_mode(False)
            initial = np.stack(env.initial_observations)
            delta = self.spsa_delta / (1.0 + k / self.step_size_offset) ** SPSA_DELTA_EXPONENT
            difference = (self._critic_cost(initial, nu + delta) - self._critic_cost(initial, nu - delta)) / (2 * delta)
            self._update_nu(lagrange + difference, bounds, k)
            self.logger.record("train/nu_gradient", lagrange + difference)
        if len(finished):
            # ∇_λ L ≈ ν − β + mean_j (D_j − ν)⁺/(1 − α), over the episodes that ended in this rollout
            violation = nu - self._scaled_threshold() + finished[:, 1].mean() / (1.0 - alpha)
            self._update_lagrange_multiplier(violation, k)
            costs = finished[:, 0] / scale
            self.logger.record("train/constraint_violation", violation / scale)
            self.logger.record("train/cvar", empirical_cvar(costs, alpha))
            self.logger.record("train/cost_mean", float(costs.mean()))
        self._sync_env()
        self.logger.record("train/var", float(self.nu))
        self.logger.record("train/lagrange_multiplier", float(self.lagrange_multiplier))
        self.logger.record("train/lagrange_multiplier_max", float(self.lagrange_multiplier_max))

    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 100,
        tb_log_name: str = "CVaRActorCritic",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> CVaRActorCritic:
        """
        Return a trained model.

        :param total_timesteps: The total number of samples (env steps) to train on
        :param callback: callback(s) called at every step with state of the algorithm.
        :param log_interval: The number of rollouts between two logs
        :param tb_log_name: the name of the run for TensorBoard logging
        :param reset_num_timesteps: whether or not to reset the current timestep number (used in logging)
        :param progress_bar: Display a progress bar using tqdm and rich.
        :return: the trained model
        """
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )


__all__ = ["CVaRActorCritic", "check_budget_discount"]
