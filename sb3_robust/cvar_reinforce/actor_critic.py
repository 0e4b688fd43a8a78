"""
The actor-critic CVaR algorithm of Chow, Ghavamzadeh, Janson & Pavone (JMLR 2018, Algorithm 2): A2C on the augmented
MDP whose state carries the remaining cost budget x, with ν updated by a finite difference of the critic (SPSA).
"""

from __future__ import annotations

from collections import deque
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sb3_robust.common.callbacks import DivergenceGuardMixin
from sb3_robust.common.checks import (
    CheckedLoadMixin,
    SpaceCheckMixin,
    check_bool,
    check_float,
    check_float_sequence,
    check_int,
    check_off_policy_args,
)
from sb3_robust.common.files import AtomicSaveMixin
from sb3_robust.common.risk import empirical_cvar
from sb3_robust.cvar_reinforce.cvar_reinforce import step_costs_from_info
from sb3_robust.cvar_reinforce.lagrangian import RISK_ARGUMENTS, LagrangianMixin, check_rate, check_risk_arguments

#: how many episode starts s_0 the ν step averages the critic over
INITIAL_STATES = 256
#: exponent of the finite-difference width Δ_k = spsa_delta / (1 + k/κ)^p (Spall's recommended 0.101)
SPSA_DELTA_EXPONENT = 0.101
#: the bounds of ``spsa_delta`` (float32 safety: ν ± Δ is fed to the critic in float32)
SPSA_DELTA_BOUNDS = (1e-6, 1e6)


def check_actor_critic_exponents(name: str, exponents: Any) -> tuple[float, ...]:
    """
    The decay exponents (p_1, p_2, p_3) of λ's, θ's and ν's step sizes in CVaRActorCritic: each in [0, 1] and
    non-increasing, so that the speeds keep the paper's order critic >= ν >= θ >= λ (the critic's step, A2C's
    learning rate, never decays: exponent 0). (0, 0, 0), the default, is constant steps: λ ≡ 0 is then A2C.

    :param name: parameter name, used in the message
    :param exponents: the three exponents, λ's first
    :return: the exponents as floats
    :raises TypeError: if not a sequence of three numbers
    :raises ValueError: if one is outside [0, 1] or they increase
    """
    values = check_float_sequence(name, exponents, low=0.0, high=1.0)
    if len(values) != 3:
        raise ValueError(f"{name} must hold 3 exponents (λ, θ, ν), got {exponents!r}")
    if not values[0] >= values[1] >= values[2]:
        raise ValueError(
            f"{name} must not increase from λ to ν (the speeds must keep critic >= ν >= θ >= λ), got {exponents!r}"
        )
    return tuple(values)


class BudgetVecEnv(VecEnvWrapper):
    """
    The augmented MDP of the CVaR actor-critic: every observation gets the remaining cost budget x appended, and the
    rewards become the augmented MDP's (negated) costs: the objective's plus the constraint's terminal cost.

    With c_t the step's constraint cost in the scaled units (``reward_scale`` times the negated reward, or times
    ``info[cost_info_key]``): x_0 = ν at each episode start and x_{t+1} = (x_t − c_t)/γ, so that γ^T x_T = ν − D with
    D = Σ_t γ^t c_t the episode's discounted constraint cost. The reward of step t is the objective's, ``reward_scale``
    times the env's reward r_t (J = −Σ_t γ^t r_t: the reward is kept when the constraint cost comes from an ``info``
    key), and the last step of an episode also gets −γ λ (−x_T)⁺/(1 − α), the paper's terminal cost
    λ(−x_T)⁺/(1 − α) one step later: the discounted return is then −(J + λ(D − ν)⁺/(1 − α)), the negated Lagrangian
    term of one episode. A time-limit truncation ends the episode like a termination (the cost bound is over the
    episode as played): ``TimeLimit.truncated`` is cleared so that SB3 does not bootstrap it. (x grows as γ^−t while
    the budget is not spent: γ^−T times the scaled costs must stay within float32's range.)

    With ``shape_rewards=False`` the rewards are left as they are (for evaluation: x still follows the costs).

    :param venv: the vectorised env; its observations must be flat ``Box`` spaces
    :param gamma: γ of the cost and of x's update, in (0, 1]
    :param confidence: α, the CVaR's confidence level
    :param reward_scale: c > 0, the scale of the costs
    :param cost_info_key: the ``info`` key of each step's cost (None: the negated reward)
    :param shape_rewards: whether to replace the rewards by the augmented MDP's
    """

    def __init__(
        self,
        venv: VecEnv,
        gamma: float,
        confidence: float,
        reward_scale: float = 1.0,
        cost_info_key: str | None = None,
        shape_rewards: bool = True,
    ):
        space = venv.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"the augmented state (s, x) needs flat Box observations, got env.observation_space={space}")
        low = np.append(space.low, -np.inf).astype(np.float32)
        high = np.append(space.high, np.inf).astype(np.float32)
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))
        self.gamma, self.confidence, self.reward_scale = gamma, confidence, reward_scale
        self.cost_info_key = cost_info_key
        self.shape_rewards = shape_rewards
        #: ν (scaled units) and λ: set by the algorithm before each rollout
        self.nu, self.lagrange_multiplier = 0.0, 0.0
        self.budget = np.zeros(self.num_envs)
        self._cost = np.zeros(self.num_envs)  # D so far, scaled
        self._discount = np.ones(self.num_envs)  # γ^t
        self._start_nu = np.zeros(self.num_envs)  # ν at each episode's start
        #: raw first observations of recent episodes (the s_0 of the ν step)
        self.initial_observations: deque[np.ndarray] = deque(maxlen=INITIAL_STATES)
        #: per finished episode: (D, (D − ν)⁺), scaled; the algorithm empties it after each update (not kept when
        #: ``shape_rewards`` is False: an evaluation env has no algorithm to empty it)
        self.finished: list[tuple[float, float]] = []

    def _augment(self, observations: np.ndarray, budget: np.ndarray) -> np.ndarray:
        return np.concatenate([observations, budget[:, None]], axis=1).astype(np.float32)  # (n_envs, obs_dim + 1)

    def _start(self, env: int, observation: np.ndarray) -> None:
        self.budget[env] = self._start_nu[env] = self.nu
        self._cost[env], self._discount[env] = 0.0, 1.0
        self.initial_observations.append(np.array(observation, dtype=np.float32))

    def reset(self) -> VecEnvObs:
        """
        Reset every env; each episode starts with the budget x_0 = ν.

        :return: the augmented first observations
        """
        observations = self.venv.reset()
        for env in range(self.num_envs):
            self._start(env, observations[env])
        return self._augment(observations, self.budget)  # type: ignore[arg-type]

    def step_wait(self) -> VecEnvStepReturn:
        """
        Step every env, update the budgets, add the terminal cost at the episodes' ends.

        :return: augmented observations, rewards, dones, infos
        """
        observations, rewards, dones, infos = self.venv.step_wait()
        if self.cost_info_key is None:
            costs = -np.asarray(rewards, dtype=np.float64)
        else:
            costs = step_costs_from_info(infos, self.cost_info_key)
        costs = self.reward_scale * costs  # c_t, the constraint's cost, scaled
        self._cost += self._discount * costs
        self._discount *= self.gamma
        budget = (self.budget - costs) / self.gamma  # x_{t+1} = (x_t − c_t)/γ
        shaped = self.reward_scale * np.asarray(rewards, dtype=np.float64)  # −(the objective's cost), scaled
        for env in np.flatnonzero(dones):
            # the terminal cost λ(−x_T)⁺/(1 − α) at T, one step after the last action: γ times it on that step
            excess = max(self._cost[env] - self._start_nu[env], 0.0)  # (D − ν)⁺ = γ^T (−x_T)⁺
            shaped[env] -= self.gamma * self.lagrange_multiplier * max(-budget[env], 0.0) / (1.0 - self.confidence)
            if self.shape_rewards:  # training: the algorithm empties it after each update
                self.finished.append((float(self._cost[env]), excess))
            info = infos[env]
            if "terminal_observation" in info:
                info["terminal_observation"] = self._augment(info["terminal_observation"][None], budget[env : env + 1])[0]
            info["TimeLimit.truncated"] = False  # the episode ended: no bootstrap
            self._start(env, observations[env])  # the VecEnv has reset it
            budget[env] = self.budget[env]
        self.budget = budget
        out_rewards = shaped.astype(np.float32) if self.shape_rewards else rewards
        return self._augment(observations, self.budget), out_rewards, dones, infos  # type: ignore[arg-type]


class CVaRActorCritic(AtomicSaveMixin, LagrangianMixin, CheckedLoadMixin, DivergenceGuardMixin, SpaceCheckMixin, A2C):
    """
    CVaR-constrained actor-critic (CVaR-AC): A2C on the augmented MDP (s, x) of a CVaR constraint, with the VaR
    estimate ν updated by a finite difference of the critic and the Lagrange multiplier λ by the episodes' tail.

    Paper: "Risk-Constrained Reinforcement Learning with Percentile Risk Criteria" (Chow, Ghavamzadeh, Janson &
    Pavone), JMLR 18(167), 2018, Algorithm 2 (actor-critic, SPSA for ν)

    Original implementation: not published

    Problem: min_θ E[J] subject to CVaR_α(D) <= β, J = −Σ_t γ^t r_t the objective cost and D = Σ_t γ^t c_t the
    constraint cost (J itself, or the costs ``info[cost_info_key]``), both times ``reward_scale``. The env is wrapped
    in :class:`BudgetVecEnv`: the policy and the critic see (s, x), x_0 = ν, x' = (x − c)/γ, and the reward is the
    scaled r plus, at an episode's end, minus the terminal cost λ(−x_T)⁺/(1 − α). Every rollout of ``n_steps``,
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

    Use :meth:`wrap_env` to evaluate the policy: it acts on (s, x), and x must follow the costs. With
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

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": ActorCriticPolicy}
    _supported_action_space_types: ClassVar[tuple[type[spaces.Space], ...]] = (spaces.Box, spaces.Discrete)
    #: the constructor arguments checked at construction and again after load()
    checked_arguments: ClassVar[tuple[str, ...]] = (
        "learning_rate",
        "n_steps",
        "gamma",
        "gae_lambda",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
        "normalize_advantage",
        *RISK_ARGUMENTS,
        "spsa_delta",
        "stats_window_size",
        "tensorboard_log",
        "policy_kwargs",
        "verbose",
        "seed",
    )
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
        arguments = locals()
        use_rms_prop = check_bool("use_rms_prop", use_rms_prop)
        rms_prop_eps = check_float("rms_prop_eps", rms_prop_eps, 0.0, low_open=True)
        # (load() builds the model with the default arguments and no env first, then checks the saved values)
        checked = self._check_arguments({name: arguments[name] for name in self.checked_arguments}, _init_setup_model)
        if env is not None:
            env = self._budget_env(env, checked, verbose)
        super().__init__(
            policy,
            env,
            learning_rate=checked["learning_rate"],
            n_steps=checked["n_steps"],
            gamma=checked["gamma"],
            gae_lambda=checked["gae_lambda"],
            ent_coef=checked["ent_coef"],
            vf_coef=checked["vf_coef"],
            max_grad_norm=checked["max_grad_norm"],
            rms_prop_eps=rms_prop_eps,
            use_rms_prop=use_rms_prop,
            normalize_advantage=checked["normalize_advantage"],
            stats_window_size=checked["stats_window_size"],
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=checked["verbose"],
            seed=checked["seed"],
            device=device,
            _init_setup_model=False,
        )
        self._store_checked(checked)
        self._cost_range: list[float] | None = None
        if _init_setup_model:
            self._setup_model()

    @classmethod
    def _check_arguments(cls, args: dict[str, Any], complete: bool = True) -> dict[str, Any]:
        """
        Check the constructor arguments (``__init__``) or the model's attributes after ``load()``.

        :param args: argument name → value, for the names of ``checked_arguments``
        :param complete: whether these are the final values (False while ``load()`` builds the model)
        :return: the checked values, converted to plain Python types
        """
        checked = check_off_policy_args(
            {
                name: args[name]
                for name in ("learning_rate", "n_steps", "gamma", "verbose", "seed", "policy_kwargs", "tensorboard_log")
            }
        )
        if checked["gamma"] == 0.0:
            raise ValueError("gamma must be in (0, 1] (the budget update divides by it), got 0.0")
        checked["gae_lambda"] = check_float("gae_lambda", args["gae_lambda"], 0.0, 1.0)
        checked["ent_coef"] = check_rate("ent_coef", args["ent_coef"])
        checked["vf_coef"] = check_rate("vf_coef", args["vf_coef"])
        checked["max_grad_norm"] = check_float("max_grad_norm", args["max_grad_norm"], 0.0, low_open=True)
        checked["normalize_advantage"] = check_bool("normalize_advantage", args["normalize_advantage"])
        checked["stats_window_size"] = check_int("stats_window_size", args["stats_window_size"], 1)
        checked["spsa_delta"] = check_float("spsa_delta", args["spsa_delta"], *SPSA_DELTA_BOUNDS)
        checked.update(check_risk_arguments(args, "cvar", complete, check_actor_critic_exponents))
        return checked

    @classmethod
    def _budget_env(cls, env: GymEnv | str, settings: dict[str, Any], verbose: int = 0) -> BudgetVecEnv:
        """The user's env (an id, a Gymnasium env or a VecEnv) as the augmented MDP's (a BudgetVecEnv)."""
        if isinstance(env, BudgetVecEnv):
            return env
        venv = cls._wrap_env(maybe_make_env(env, verbose), verbose)  # Monitor + VecEnv, as SB3 does
        return BudgetVecEnv(
            venv, settings["gamma"], settings["confidence"], settings["reward_scale"], settings["cost_info_key"]
        )

    def _setup_model(self) -> None:
        self._recheck_arguments()  # load() skips __init__: the saved values and the caller's overrides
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
        )

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], ["lagrange_multiplier", "lagrange_multiplier_max", "nu"]

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """
        Set the env to train on, wrapped as the augmented MDP if it is not a :class:`BudgetVecEnv` already.

        :param env: The environment for learning a policy
        :param force_reset: Force call to ``reset()`` before training
        """
        settings = dict(gamma=self.gamma, confidence=self.confidence, reward_scale=self.reward_scale)
        super().set_env(self._budget_env(env, {**settings, "cost_info_key": self.cost_info_key}), force_reset)

    def wrap_env(self, env: GymEnv | str) -> BudgetVecEnv:
        """
        The env as the policy sees it, for evaluation: observations (s, x) with x_0 = the current ν, rewards unchanged.

        :param env: an env id, a Gymnasium env or a VecEnv
        :return: the augmented VecEnv
        """
        venv = env.venv if isinstance(env, BudgetVecEnv) else env
        if not isinstance(venv, VecEnv):
            venv = self._wrap_env(maybe_make_env(venv, self.verbose), self.verbose)  # Monitor + VecEnv, as SB3 does
        budget = BudgetVecEnv(venv, self.gamma, self.confidence, self.reward_scale, self.cost_info_key, shape_rewards=False)
        budget.nu = self.reward_scale * float(self.nu)
        return budget

    @classmethod
    def load(cls, path: Any, env: Any = None, device: Any = "auto", custom_objects: Any = None, **kwargs: Any) -> Any:
        """
        Load the model from a zip file (SB3's ``load``); an env that is not a :class:`BudgetVecEnv` is wrapped with
        the saved γ, α, scale and cost key first.

        :param path: path to the file (or a file-like) where to load the agent from
        :param env: the new environment to run the loaded model on (can be None if you only need prediction)
        :param device: device on which the code should run
        :param custom_objects: dictionary of objects to replace upon loading, as in SB3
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
                settings = {
                    name: kwargs.get(name, data.get(name)) for name in ("gamma", "confidence", "reward_scale", "cost_info_key")
                }
                env = cls._budget_env(env, settings)
        model = super().load(path, env=env, device=device, custom_objects=custom_objects, **kwargs)
        if rms_prop_eps is not None:  # after the saved optimizer state (and its eps) is restored
            for group in model.policy.optimizer.param_groups:
                group["eps"] = rms_prop_eps
            model.policy.optimizer_kwargs["eps"] = rms_prop_eps
            model.policy_kwargs.setdefault("optimizer_kwargs", {})["eps"] = rms_prop_eps
        return model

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
        if isinstance(self.env, BudgetVecEnv):
            self.env.nu = self.reward_scale * float(self.nu)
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
            # ∂_ν L ≈ λ + (V_D(s_0, ν + Δ) − V_D(s_0, ν − Δ))/(2Δ)
            initial = np.stack(env.initial_observations)
            delta = self.spsa_delta / (1.0 + k / self.step_size_offset) ** SPSA_DELTA_EXPONENT
            difference = (self._critic_cost(initial, nu + delta) - self._critic_cost(initial, nu - delta)) / (2 * delta)
            self._update_nu(lagrange + difference, bounds, k)
            self.logger.record("train/nu_gradient", lagrange + difference)
        if len(finished):
            # ∇_λ L ≈ ν − β + mean_j (D_j − ν)⁺/(1 − α), over the episodes that ended in this rollout
            violation = nu - scale * self.threshold + finished[:, 1].mean() / (1.0 - alpha)  # type: ignore[operator]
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


__all__ = ["BudgetVecEnv", "CVaRActorCritic"]
