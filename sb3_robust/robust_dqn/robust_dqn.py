from typing import Any, ClassVar, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, Schedule
from stable_baselines3.common.utils import FloatSchedule, update_learning_rate
from stable_baselines3.dqn.dqn import DQN
from torch.nn import functional as F

from sb3_robust.common.base import RobustOffPolicyMixin
from sb3_robust.common.checks import (
    OFF_POLICY_CHECKS,
    Check,
    check_float,
    check_learning_rate,
    check_probability,
    float_in,
    int_at_least,
    optional,
)
from sb3_robust.common.losses import barron_loss
from sb3_robust.robust_dqn.buffers import WorstFractionReplayBuffer, select_replay_buffer
from sb3_robust.robust_dqn.policies import (
    CnnPolicy,
    MlpPolicy,
    MultiInputPolicy,
    RobustDQNPolicy,
    check_robust_dqn_policy_kwargs,
)

#: Bounds of the positive scales, so that training stays inside float32's range: Barron's z = (x/c)² and its
#: gradient x/c² (c = loss_scale), the disturbance cost γ_H²·wᵀw (γ_H = attenuation, ‖w‖∞ ≤ ε_w = adversary_budget) and
#: the softmax logits Q/T (T = adversary_temperature). ``tests/test_robust_dqn.py::test_trains_finite_at_the_bounds``
#: trains at every bound.
LOSS_SCALE_RANGE = (1e-4, 1e4)
ADVERSARY_BUDGET_MAX = 1e3
ATTENUATION_MAX = 1e3
TEMPERATURE_RANGE = (1e-3, 1e3)


def check_loss_alpha(name: str, value: Any) -> float:
    """
    α of Barron's loss on the TD error: a number in [−inf, 2]. α = −inf is the limit of Barron's family (Welsch)
    and is allowed; NaN and non-numbers are not. α > 2 grows faster than ½·(x/c)² (α = +inf as exp(½(x/c)²), which
    overflows float32 from abs(x/c) ≈ 13): not a robust TD loss.

    :param name: parameter name (``loss_alpha``)
    :param value: the value given
    :return: α as a Python float
    :raises TypeError: for a non-number
    :raises ValueError: for NaN or a value above 2
    """
    alpha = value if isinstance(value, (float, np.floating)) and np.isinf(value) else check_float(name, value)
    if alpha > 2.0:
        raise ValueError(
            f"{name} must be in [-inf, 2] (above 2 Barron's loss grows faster than L2 and overflows float32 on "
            f"large TD errors), got {value!r}"
        )
    return float(alpha)


def adversary_reward(reward: th.Tensor, perturbation: th.Tensor, attenuation: float) -> th.Tensor:
    """
    The adversary's reward, zero-sum with the protagonist's but for the disturbance cost: r₂ = −(r₁ + r_w),
    r_w = γ_H²·wᵀw, so that r₁ + r₂ = −γ_H²·wᵀw (the disturber pays for the size of its disturbance; H∞ attenuation
    level γ_H).

    :param reward: the protagonist's reward r₁ (or its value), shape (B,) or (B, 1)
    :param perturbation: the perturbations w, shape ``(B, *obs_shape)``
    :param attenuation: γ_H
    :return: r₂, the shape of ``reward``
    """
    disturbance = attenuation**2 * perturbation.reshape(perturbation.shape[0], -1).pow(2).sum(dim=1)  # r_w, (B,)
    return -(reward + disturbance.reshape(reward.shape))


class RobustDQN(RobustOffPolicyMixin, DQN):
    """
    Robust Deep Q-Network (RobustDQN): a dueling double DQN trained with Barron's general robust loss against a
    learned observation adversary (RARL-style alternating phases, H∞ disturbance cost), optionally on the worst
    fraction of the episodes of a parameter-randomised env (EPOpt's CVaR over model parameters).

    Paper: Ince, Shin & Tsourdos, "Optimization of a Robust Reinforcement Learning Policy", AIAA SciTech 2023,
    https://doi.org/10.2514/6.2023-0967; with Barron, "A General and Adaptive Robust Loss Function", CVPR 2019;
    Pinto et al., "Robust Adversarial Reinforcement Learning", ICML 2017; Rajeswaran et al., "EPOpt", ICLR 2017.

    Original implementation: none published; our choices (the adversary's objective, the phases, the replay
    adaptation of EPOpt) are listed in the docs (``docs/modules/robust_dqn.md``).

    Every robustness mechanism is off unless asked for: with ``loss_alpha=2``, ``loss_scale=1``,
    ``adversary_budget=0`` and ``worst_fraction=1`` this is a (dueling) double DQN with ½·MSE.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: The learning rate of the Q-network (and of the adversary when ``adversary_learning_rate``
        is None); it can be a function of the current progress remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1) default 1 for hard update
    :param gamma: the discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (see ``train_freq``)
        Set to ``-1`` means to do as many gradient steps as steps done in the environment
        during the rollout.
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``, it will be automatically selected (:class:`WorstFractionReplayBuffer` when
        ``worst_fraction < 1``).
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer
        at a cost of more complexity.
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the Q-value network.
    :param target_update_interval: update the target network every ``target_update_interval``
        environment steps.
    :param exploration_fraction: fraction of entire training period over which the exploration rate is reduced
    :param exploration_initial_eps: initial value of random action probability
    :param exploration_final_eps: final value of random action probability
    :param max_grad_norm: The maximum value for the gradient clipping (of each player's update)
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param loss_alpha: α ∈ [−inf, 2] of Barron's loss ρ(x, α, c) on the TD error: 2 is ½·L2, 1 pseudo-Huber,
        0 Cauchy, −2 Geman-McClure, ``-inf`` Welsch (above 2 the loss grows faster than L2: refused)
    :param loss_scale: c ∈ [1e-4, 1e4] of Barron's loss (the TD error's scale where the loss bends; the bounds keep
        (x/c)² and its gradient x/c² inside float32)
    :param adversary_budget: ε_w ∈ [0, 1e3], the bound of the observation perturbation (‖w‖∞ ≤ ε_w, in the units
        of the observations the policy sees); 0 switches the adversary off
    :param attenuation: γ_H ∈ [0, 1e3], the H∞ attenuation level: the adversary pays r_w = γ_H²·wᵀw
    :param adversary_temperature: T ∈ [1e-3, 1e3] of the softmax over Q(s + w, ·) that makes the protagonist's
        greedy choice differentiable in the adversary's loss
    :param protagonist_steps: gradient steps of a protagonist phase (the adversary frozen)
    :param adversary_steps: gradient steps of an adversary phase (the protagonist frozen)
    :param adversary_learning_rate: learning rate (or schedule) of the adversary; ``None`` uses ``learning_rate``
    :param worst_fraction: ε ∈ (0, 1] of EPOpt: only the episodes whose return is among the lowest ⌈ε·N⌉ of each
        N finished ones enter the replay buffer; 1 keeps every episode (plain domain randomisation when the env
        randomises its parameters)
    :param worst_fraction_episodes: N, the episodes ranked together
    :param worst_fraction_start: EPOpt's warm start: before this many env steps every episode is admitted
        (ε = 1), so that the first Q-values are learnt from all the data
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation (``dueling``,
        ``adversary_net_arch``, ``net_arch``, ...)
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
    _supported_action_space_types = (spaces.Discrete,)
    policy: RobustDQNPolicy
    #: checked in ``__init__`` and again after ``load()``
    hyperparameter_checks: ClassVar[dict[str, Check]] = {
        **OFF_POLICY_CHECKS,
        "policy_kwargs": check_robust_dqn_policy_kwargs,
        "target_update_interval": int_at_least(1),
        "exploration_fraction": check_probability,
        "exploration_initial_eps": check_probability,
        "exploration_final_eps": check_probability,
        "max_grad_norm": float_in(0.0, low_open=True),
        "stats_window_size": int_at_least(1),
        "loss_alpha": check_loss_alpha,
        "loss_scale": float_in(*LOSS_SCALE_RANGE),
        "adversary_budget": float_in(0.0, ADVERSARY_BUDGET_MAX),
        "attenuation": float_in(0.0, ATTENUATION_MAX),
        "adversary_temperature": float_in(*TEMPERATURE_RANGE),
        "protagonist_steps": int_at_least(1),
        "adversary_steps": int_at_least(1),
        "adversary_learning_rate": optional(check_learning_rate),
        # ε ∈ (0, 1] and N ≥ 1, as the WorstFractionReplayBuffer checks them
        "worst_fraction": float_in(0.0, 1.0, low_open=True),
        "worst_fraction_episodes": int_at_least(1),
        "worst_fraction_start": int_at_least(0),
    }

    def __init__(
        self,
        policy: str | type[RobustDQNPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 32,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 4,
        gradient_steps: int = 1,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        target_update_interval: int = 10000,
        exploration_fraction: float = 0.1,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.05,
        max_grad_norm: float = 10,
        stats_window_size: int = 100,
        loss_alpha: float = 1.0,
        loss_scale: float = 1.0,
        adversary_budget: float = 0.0,
        attenuation: float = 1.0,
        adversary_temperature: float = 1.0,
        protagonist_steps: int = 4,
        adversary_steps: int = 1,
        adversary_learning_rate: float | Schedule | None = None,
        worst_fraction: float = 1.0,
        worst_fraction_episodes: int = 10,
        worst_fraction_start: int = 0,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        super().__init__(
            policy=policy,
            env=env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            target_update_interval=target_update_interval,
            exploration_fraction=exploration_fraction,
            exploration_initial_eps=exploration_initial_eps,
            exploration_final_eps=exploration_final_eps,
            max_grad_norm=max_grad_norm,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.loss_alpha = loss_alpha
        self.loss_scale = loss_scale
        self.adversary_budget = adversary_budget
        self.attenuation = attenuation
        self.adversary_temperature = adversary_temperature
        self.protagonist_steps = protagonist_steps
        self.adversary_steps = adversary_steps
        self.adversary_learning_rate = adversary_learning_rate
        self.worst_fraction = worst_fraction
        self.worst_fraction_episodes = worst_fraction_episodes
        self.worst_fraction_start = worst_fraction_start
        # User errors before any network is built (and again in _setup_model, after load())
        self._check_hyperparameters()
        if "adversary" in self.policy_kwargs:
            raise ValueError(
                f"policy_kwargs['adversary'] is set by adversary_budget (> 0 builds the adversary), got "
                f"policy_kwargs={policy_kwargs!r}"
            )
        # Whether the replay buffer is chosen for the user (from n_steps and worst_fraction): chosen again after load()
        self._auto_replay_buffer = replay_buffer_class is None
        # The adversary network exists when the model is created with a budget (load() keeps the saved choice)
        self.policy_kwargs["adversary"] = self.adversary_budget > 0
        if _init_setup_model:
            self._setup_model()

    def _check_hyperparameter_relations(self) -> None:
        if self.worst_fraction < 1.0 and self.n_steps > 1:
            raise ValueError(
                f"worst_fraction < 1 stages whole episodes in its own buffer, which has no n-step returns: use "
                f"n_steps=1, got n_steps={self.n_steps} with worst_fraction={self.worst_fraction}"
            )

    def _setup_model(self) -> None:
        # Again after load() (which skips __init__): the saved values and the caller's overrides
        self._check_hyperparameters()
        if self.adversary_budget > 0 and not self.policy_kwargs.get("adversary", False):
            raise ValueError(
                f"adversary_budget={self.adversary_budget} needs the adversary network, which this model was built "
                "without (adversary_budget=0 when it was created): train a new model with adversary_budget > 0"
            )
        select_replay_buffer(self)
        super()._setup_model()
        lr = self.learning_rate if self.adversary_learning_rate is None else self.adversary_learning_rate
        self.adversary_lr_schedule = FloatSchedule(lr)
        if self.adversary is not None:
            update_learning_rate(self.adversary.optimizer, self.adversary_lr_schedule(1.0))

    def _create_aliases(self) -> None:
        super()._create_aliases()
        self.adversary = self.policy.adversary

    @property
    def adversary_active(self) -> bool:
        """Whether the observation adversary plays (``adversary_budget > 0``)."""
        return self.adversary_budget > 0 and self.adversary is not None

    def is_adversary_step(self, update_index: int) -> bool:
        """
        Whether gradient step number ``update_index`` (1-based) belongs to an adversary phase.

        Phases alternate (RARL): ``protagonist_steps`` protagonist steps, then ``adversary_steps`` adversary steps.
        Without an adversary every step is the protagonist's.

        :param update_index: the 1-based index of the gradient step (``self._n_updates``)
        :return: True in an adversary phase
        """
        if not self.adversary_active:
            return False
        return (update_index - 1) % (self.protagonist_steps + self.adversary_steps) >= self.protagonist_steps

    def perturbation(self, observation: th.Tensor) -> th.Tensor:
        """
        The adversary's perturbation w(s) = ε_w · u(s) of a batch of observations (‖w‖∞ ≤ ε_w); zero when the
        adversary is off. Gradients flow to the adversary unless the caller disables them.

        :param observation: observations as the policy sees them, shape ``(B, *obs_shape)``
        :return: w, shape ``(B, *obs_shape)``
        """
        if not self.adversary_active:
            return th.zeros_like(observation, dtype=th.float32)
        # ε_w rounded down to float32 (0.05 in float32 is 0.0500000007): |u| ≤ 1 then gives |w| ≤ ε_w exactly
        budget = np.float32(self.adversary_budget)
        if float(budget) > self.adversary_budget:
            budget = np.nextafter(budget, np.float32(0.0))
        return float(budget) * self.adversary(observation)  # type: ignore[misc]

    def perturb(self, observation: np.ndarray) -> np.ndarray:
        """
        The observations the protagonist sees under the adversary: s + w(s) (numpy in, numpy out), e.g. to
        evaluate ``model.predict(model.perturb(obs))`` under the learned adversary. The identity when it is off.

        :param observation: observations, shape ``(*obs_shape)`` or ``(B, *obs_shape)``
        :return: s + w(s), the same shape
        """
        if not self.adversary_active:
            return observation
        self.policy.set_training_mode(False)
        with th.no_grad():
            obs_tensor, vectorized = self.policy.obs_to_tensor(observation)
            obs_tensor = cast(th.Tensor, obs_tensor)  # the adversary needs Box observations (Dict ones are refused)
            perturbed = obs_tensor + self.perturbation(obs_tensor)
        perturbed_np = perturbed.cpu().numpy()
        return perturbed_np if vectorized else perturbed_np[0]

    def _sample_action(
        self,
        learning_starts: int,
        action_noise: Any = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        # Overrides OffPolicyAlgorithm._sample_action (stable_baselines3/common/off_policy_algorithm.py, SB3 2.x) for
        # Discrete actions: after the warm-up the protagonist acts ε-greedily on s + w(s), the observation the
        # adversary lets it see. tests/test_robust_dqn.py::test_rollouts_act_on_the_perturbed_observation checks it.
        if self.num_timesteps < learning_starts or not self.adversary_active:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        if self._last_obs is None:  # set by OffPolicyAlgorithm._setup_learn before any rollout
            raise RuntimeError("_sample_action called before learn() reset the env (self._last_obs is None)")
        # DQN.predict's ε-greedy choice, with the same draws (np.random.rand, then action_space.sample per env)
        if np.random.rand() < self.exploration_rate:
            action = np.array([self.action_space.sample() for _ in range(n_envs)])
        else:
            with th.no_grad():  # rollouts run in evaluation mode (collect_rollouts sets it)
                obs_tensor = cast(th.Tensor, self.policy.obs_to_tensor(self._last_obs)[0])  # Box observations
                # argmax_a Q(s + w(s), a), shape (n_envs,)
                action = self.q_net._predict(obs_tensor + self.perturbation(obs_tensor)).cpu().numpy().reshape(-1)
        return action, action

    def _on_step(self) -> None:
        # DQN's exploration schedule and target updates, then EPOpt's warm start for the next ranked round
        super()._on_step()
        if isinstance(self.replay_buffer, WorstFractionReplayBuffer):
            self.replay_buffer.admit_all = self.num_timesteps < self.worst_fraction_start

    def _setup_learn(self, total_timesteps: int, callback: Any = None, *args: Any, **kwargs: Any) -> Any:
        # A reset of the envs cuts the staged episodes short: they never finish, so they are dropped
        resets = kwargs.get("reset_num_timesteps", args[0] if args else True) or self._last_obs is None
        result = super()._setup_learn(total_timesteps, callback, *args, **kwargs)
        if isinstance(self.replay_buffer, WorstFractionReplayBuffer):
            if resets:
                self.replay_buffer.discard_partial_episodes()
            self.replay_buffer.admit_all = self.num_timesteps < self.worst_fraction_start
        return result

    def _td_loss(self, replay_data: Any, perturbed: bool) -> th.Tensor:
        """
        The protagonist's loss: Barron's ρ of the double-DQN TD error, on s + w(s) and s′ + w(s′) when
        ``perturbed`` (the adversary frozen, no gradient to it).

        :param replay_data: a replay batch
        :param perturbed: whether the protagonist sees the adversary's perturbations
        :return: the scalar loss
        """
        observations, next_observations = replay_data.observations, replay_data.next_observations
        if perturbed:
            with th.no_grad():
                # w(s) and w(s′) in one forward of the frozen adversary (evaluation mode: rows are independent)
                both = th.cat([observations, next_observations])  # (2B, *obs_shape)
                perturbed_both = both + self.perturbation(both)
                observations, next_observations = perturbed_both.split(len(observations))  # s + w(s), s′ + w(s′)
        # For n-step replay, discount factor is gamma**n_steps (when no early termination)
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        with th.no_grad():
            # Double DQN: a* = argmax_a Q(s′, a) from the online network, evaluated by the target Q′(s′, a*)
            next_actions = self.q_net(next_observations).argmax(dim=1, keepdim=True)  # (B, 1)
            next_q_values = th.gather(self.q_net_target(next_observations), dim=1, index=next_actions)  # (B, 1)
            # y = r + γ·m·Q′(s′, a*), m = 1 − terminated (time-outs are handled by the buffer)
            target_q_values = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values
        current_q_values = th.gather(self.q_net(observations), dim=1, index=replay_data.actions.long())  # (B, 1)
        # Barron's general robust loss ρ(x, α, c) of the TD error x = Q(s, a) − y, averaged over the batch
        return barron_loss(current_q_values - target_q_values, self.loss_alpha, self.loss_scale).mean()

    def _adversary_loss(self, observations: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        The adversary's loss (the protagonist frozen): minus its reward r₂ = −(r₁ + γ_H²·wᵀw), with the
        protagonist's value standing for r₁ (zero sum, one critic as in Morimoto & Doya's robust RL): the value
        Σ_a softmax(Q(s + w, ·)/T)_a · Q(s, a) of the choice the protagonist would make on s + w, judged by its
        value on the true s.

        :param observations: true observations s, shape ``(B, *obs_shape)``
        :return: the scalar loss and the perturbations w, shape ``(B, *obs_shape)``
        """
        perturbation = self.perturbation(observations)  # w(s), (B, *obs_shape)
        with th.no_grad():
            true_q_values = self.q_net(observations)  # Q(s, ·), (B, n_actions)
        # Gradient through the perturbed input only: the protagonist's weights get none
        self.q_net.requires_grad_(False)
        try:
            seen_q_values = self.q_net(observations + perturbation)  # Q(s + w, ·), (B, n_actions)
        finally:
            self.q_net.requires_grad_(True)
        choice = F.softmax(seen_q_values / self.adversary_temperature, dim=1)  # (B, n_actions)
        protagonist_value = (choice * true_q_values).sum(dim=1)  # (B,)
        return -adversary_reward(protagonist_value, perturbation, self.attenuation).mean(), perturbation

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # The structure of DQN.train (stable_baselines3/dqn/dqn.py, SB3 2.x: replay sampling with the VecNormalize
        # env, n-step discounts, gradient clipping) with the double-DQN target, Barron's loss and the alternating
        # phases. tests/test_robust_dqn.py::test_reduces_to_double_dqn_with_half_mse compares one update with a
        # double DQN built from SB3's DQN and fails if upstream changes.
        if self.replay_buffer is None or self.replay_buffer.size() == 0:
            return  # the worst-fraction buffer admits its first episodes only when a round of them has finished
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        if self.adversary is not None:
            adversary_lr = self.adversary_lr_schedule(self._current_progress_remaining)
            update_learning_rate(self.adversary.optimizer, adversary_lr)
            self.logger.record("train/adversary_learning_rate", adversary_lr)

        losses, adversary_losses, perturbation_norms = [], [], []
        phase = None
        for _ in range(gradient_steps):
            self._n_updates += 1
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            adversary_phase = self.is_adversary_step(self._n_updates)
            if adversary_phase != phase and self.adversary is not None:
                # The frozen player in evaluation mode (its batch-norm statistics stay), the other in training mode
                self.q_net.set_training_mode(not adversary_phase)
                self.adversary.set_training_mode(adversary_phase)
            phase = adversary_phase
            if adversary_phase:
                # Adversary phase: the protagonist frozen (no gradient, no optimizer step: bitwise unchanged)
                adversary_loss, perturbation = self._adversary_loss(replay_data.observations)
                adversary_losses.append(adversary_loss.item())
                perturbation_norms.append(perturbation.detach().flatten(1).abs().amax(dim=1).mean().item())
                self.adversary.optimizer.zero_grad()  # type: ignore[union-attr]
                adversary_loss.backward()
                th.nn.utils.clip_grad_norm_(self.adversary.parameters(), self.max_grad_norm)  # type: ignore[union-attr]
                self.adversary.optimizer.step()  # type: ignore[union-attr]
                continue
            # Protagonist phase: the adversary frozen (no gradient, no optimizer step)
            loss = self._td_loss(replay_data, perturbed=self.adversary_active)
            losses.append(loss.item())
            self.policy.optimizer.zero_grad()
            loss.backward()
            # Clip the gradient norm of the Q-network (SB3's DQN clips the policy's parameters: the same set)
            th.nn.utils.clip_grad_norm_(self.q_net.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if len(losses) > 0:
            self.logger.record("train/loss", np.mean(losses))
        if len(adversary_losses) > 0:
            self.logger.record("train/adversary_loss", np.mean(adversary_losses))
            self.logger.record("train/perturbation_norm", np.mean(perturbation_norms))
        if isinstance(self.replay_buffer, WorstFractionReplayBuffer) and self.replay_buffer.n_transitions_ranked > 0:
            self.logger.record("rollout/admitted_fraction", self.replay_buffer.admitted_fraction)

    def load_replay_buffer(self, path: Any, truncate_last_traj: bool = True) -> None:
        """
        Load a replay buffer from a pickle file (SB3's ``load_replay_buffer``); a worst-fraction buffer takes this
        model's ε and N (a ``load()`` override of ``worst_fraction`` applies to the loaded buffer too).

        :param path: Path to the pickled replay buffer.
        :param truncate_last_traj: as in SB3 (for HER buffers)
        """
        super().load_replay_buffer(path, truncate_last_traj)
        if isinstance(self.replay_buffer, WorstFractionReplayBuffer):
            self.replay_buffer.worst_fraction = self.worst_fraction
            self.replay_buffer.n_episodes = self.worst_fraction_episodes

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "adversary"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, torch_variables = super()._get_torch_save_params()
        if self.policy.adversary is not None:
            state_dicts = [*state_dicts, "policy.adversary.optimizer"]
        return state_dicts, torch_variables


__all__ = ["RobustDQN", "adversary_reward"]
