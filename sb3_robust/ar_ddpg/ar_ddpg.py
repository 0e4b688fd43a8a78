import warnings
from typing import Any, ClassVar, cast

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, Schedule
from stable_baselines3.common.utils import FloatSchedule, get_parameters_by_name, polyak_update, update_learning_rate
from stable_baselines3.td3.td3 import TD3
from torch.nn import functional as F

from sb3_robust.ar_ddpg.mixing import MIXTURES, mix_behaviour_actions, robust_next_q
from sb3_robust.ar_ddpg.policies import ActionRobustPolicy, CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_robust.common.base import RobustOffPolicyMixin
from sb3_robust.common.checks import (
    OFF_POLICY_CHECKS,
    Check,
    check_bool,
    check_learning_rate,
    check_probability,
    int_at_least,
    one_of,
    optional,
)
from sb3_robust.common.utils import reselect_replay_buffer

#: Default number of actor steps per adversary step, from the original code: 10 for PR-MDP, 1 for NR-MDP.
DEFAULT_N_ACTOR_STEPS = {"probabilistic": 10, "noisy": 1}


class ActionRobustDDPG(RobustOffPolicyMixin, TD3):
    """
    Action-Robust Deep Deterministic Policy Gradient (AR-DDPG): DDPG on the probabilistic (PR-MDP) or noisy
    (NR-MDP) action-robust MDP, an actor μ_θ (maximises) against an adversary μ̄_φ (minimises) with a critic Q
    of the jointly played action.

    Paper: Tessler, Efroni & Mannor, "Action Robust Reinforcement Learning and Applications in Continuous Control",
    ICML 2019, https://arxiv.org/abs/1901.09184

    Original implementation: https://github.com/tesslerc/ActionRobustRL

    Note: like SB3's DDPG, this is built on TD3 with its tricks removed (one critic, no target smoothing,
    no policy delay). Differences from the original code are listed in the docs (``docs/modules/ar_ddpg.md``).

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate for adam optimizer of the critic (and of the actor and adversary when
        ``actor_learning_rate`` is None); it can be a function of the current progress remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1), applied to all three targets
    :param gamma: the discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (see ``train_freq``)
        Set to ``-1`` means to do as many gradient steps as steps done in the environment
        during the rollout.
    :param action_noise: the exploration noise ε added to the actor's action only (the adversary gets none),
        e.g. ``OrnsteinUhlenbeckActionNoise`` (θ=0.15, σ=0.2 in the paper) or ``NormalActionNoise``
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``, it will be automatically selected.
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer
        at a cost of more complexity.
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the Q-value network.
    :param mixture: ``"probabilistic"`` (PR-MDP: with probability α the adversary's action is played) or
        ``"noisy"`` (NR-MDP: the played action is (1 − α)·a + α·ā)
    :param alpha: α ∈ [0, 1], the adversary's probability (PR) or weight (NR). α = 0 is DDPG exactly: the
        adversary (whose losses have zero gradient then) takes no gradient step and the actor steps on every one,
        so for a given seed the weights follow SB3's DDPG update by update
    :param n_actor_steps: N ≥ 1 actor gradient steps per adversary gradient step (the critic is updated on every
        step; with α = 0 every step is the actor's). ``None`` takes the original code's default: 10 for PR-MDP,
        1 for NR-MDP
    :param flip_schedule: if True, N adversary steps per actor step instead
    :param other_player: which network of the *other* player the NR-MDP policy losses use:
        ``"target"`` (the original code) or ``"online"`` (the paper's Algorithm 5). PR-MDP losses do not involve it
    :param behaviour: who collects the data: ``"mixture"`` (the joint policy, the paper) or ``"actor"``
        (the noisy actor alone while the robust updates are kept: the paper's off-policy action-robustness ablation)
    :param robust_updates: if False, the critic and actor get plain DDPG updates (target Q′(s′, μ′(s′)),
        actor loss −Q(s, μ(s))) while the data is still collected by ``behaviour`` and the adversary is still
        trained: the reverse ablation
    :param actor_learning_rate: learning rate (or schedule) of the actor and of the adversary;
        ``None`` uses ``learning_rate`` (the original code used 1e-4 here and 1e-3 for the critic)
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
    policy: ActionRobustPolicy
    #: checked in ``__init__`` and again after ``load()`` (``n_actor_steps=None`` is resolved by the mixture)
    hyperparameter_checks: ClassVar[dict[str, Check]] = {
        **OFF_POLICY_CHECKS,
        "mixture": one_of(*MIXTURES),
        "alpha": check_probability,
        "n_actor_steps": optional(int_at_least(1)),
        "flip_schedule": check_bool,
        "other_player": one_of("target", "online"),
        "behaviour": one_of("mixture", "actor"),
        "robust_updates": check_bool,
        "actor_learning_rate": optional(check_learning_rate),
    }
    #: the PR-MDP coin flips draw from a generator of their own: the exploration noise stream stays DDPG's
    random_streams = ("_mixture_rng",)
    _mixture_rng: np.random.Generator

    def __init__(
        self,
        policy: str | type[ActionRobustPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        mixture: str = "probabilistic",
        alpha: float = 0.1,
        n_actor_steps: int | None = None,
        flip_schedule: bool = False,
        other_player: str = "target",
        behaviour: str = "mixture",
        robust_updates: bool = True,
        actor_learning_rate: float | Schedule | None = None,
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
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            # DDPG: no TD3 tricks (target_policy_noise is unused: we never add target smoothing noise)
            policy_delay=1,
            target_noise_clip=0.0,
            target_policy_noise=0.1,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.mixture = mixture
        self.alpha = alpha
        self.n_actor_steps = n_actor_steps
        self.flip_schedule = flip_schedule
        self.other_player = other_player
        self.behaviour = behaviour
        self.robust_updates = robust_updates
        self.actor_learning_rate = actor_learning_rate
        # User errors before any network is built (and again in _setup_model, after load())
        self._check_hyperparameters()
        self._n_adversary_actions = 0
        self._n_policy_actions = 0
        # Whether SB3 picks the replay buffer (from n_steps): it is picked again after load() (see _setup_model)
        self._auto_replay_buffer = replay_buffer_class is None
        # Use only one critic (DDPG); on a copy: the caller's dict (often shared between models) stays as given
        if "n_critics" not in self.policy_kwargs:
            self.policy_kwargs = {**self.policy_kwargs, "n_critics": 1}
        if _init_setup_model:
            self._setup_model()

    def _check_hyperparameter_relations(self) -> None:
        if self.n_actor_steps is None:
            self.n_actor_steps = DEFAULT_N_ACTOR_STEPS[self.mixture]

    def _setup_model(self) -> None:
        # Again after load() (which skips __init__): the saved values and the caller's overrides
        self._check_hyperparameters()
        if self.alpha == 1.0 and self.robust_updates:
            # A warning, not an error: α = 1 legitimately trains an adversary against a fixed (e.g. loaded) actor
            warnings.warn(
                f"alpha=1.0 with mixture={self.mixture!r}: the actor gets zero gradient (PR: its loss is "
                "−(1 − α)·Q = 0; NR: the played action is the adversary's alone), so only the critic and the "
                "adversary learn. Use alpha < 1 to train the actor.",
                UserWarning,
                stacklevel=3,
            )
        # The saved PR coin-flip stream survives load() (RobustAlgorithmMixin._setup_model);
        # tests/test_ar_ddpg.py::test_coin_flip_stream_survives_load fails if that stops holding.
        reselect_replay_buffer(self)
        super()._setup_model()
        lr = self.learning_rate if self.actor_learning_rate is None else self.actor_learning_rate
        self.actor_lr_schedule = FloatSchedule(lr)
        for optimizer in (self.actor.optimizer, self.adversary.optimizer):
            update_learning_rate(optimizer, self.actor_lr_schedule(1.0))
        self.adversary_batch_norm_stats = get_parameters_by_name(self.adversary, ["running_"])
        self.adversary_batch_norm_stats_target = get_parameters_by_name(self.adversary_target, ["running_"])

    def _create_aliases(self) -> None:
        super()._create_aliases()
        self.adversary = self.policy.adversary
        self.adversary_target = self.policy.adversary_target

    def is_adversary_step(self, update_index: int) -> bool:
        """
        Whether gradient step number ``update_index`` (1-based) updates the adversary instead of the actor.

        N actor steps, then one adversary step (``update_index % (N + 1) == 0``, as in the original code);
        reversed when ``flip_schedule``. With α = 0 never: the adversary's losses (PR: α·Q; NR: Q of a mixture with
        weight α on it) have zero gradient, and giving its steps to the actor makes the update sequence DDPG's.

        :param update_index: the 1-based index of the gradient step (``self._n_updates``)
        :return: True on an adversary step
        """
        if self.alpha == 0.0:
            return False
        n_actor_steps = cast(int, self.n_actor_steps)  # None is resolved by the mixture in the checks
        minority_step = update_index % (n_actor_steps + 1) == 0
        return minority_step != self.flip_schedule

    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        # Overrides OffPolicyAlgorithm._sample_action (stable_baselines3/common/off_policy_algorithm.py, SB3 2.x) and
        # mirrors its actor branch: predict, scale_action, add the noise, clip, unscale for the env.
        # tests/test_ar_ddpg.py::test_alpha_zero_behaviour_is_ddpg fails if upstream acting changes.
        # Warm-up (uniform random actions) and actor-only collection: exactly SB3's DDPG behaviour
        if self.num_timesteps < learning_starts or self.behaviour == "actor":
            return super()._sample_action(learning_starts, action_noise, n_envs)
        last_obs = self._last_obs  # set by OffPolicyAlgorithm._setup_learn before any rollout
        if last_obs is None:
            raise RuntimeError("_sample_action called before learn() reset the env (self._last_obs is None)")
        # Actor: clip(μ(s) + ε), the same computation as SB3's DDPG
        actor_action, _ = self.predict(last_obs, deterministic=False)
        actor_action = self.policy.scale_action(actor_action)
        if action_noise is not None:
            actor_action = np.clip(actor_action + action_noise(), -1, 1)

        def adversary_action() -> np.ndarray:
            # Adversary: clip(μ̄(s)), no exploration noise
            with th.no_grad():
                obs_tensor, _ = self.policy.obs_to_tensor(last_obs)
                action = self.policy.adversary_predict(obs_tensor).cpu().numpy().reshape(actor_action.shape)
            return np.clip(action, -1, 1)

        buffer_action, adversary_plays = mix_behaviour_actions(
            actor_action, adversary_action, self.alpha, self.mixture, self._mixture_rng
        )
        self._n_adversary_actions += int(adversary_plays.sum())
        self._n_policy_actions += n_envs
        return self.policy.unscale_action(buffer_action), buffer_action

    def _critic_target(self, replay_data: Any) -> th.Tensor:
        """
        The critic's regression target y (no gradient).

        :param replay_data: a replay batch
        :return: y, shape (B, 1)
        """
        # For n-step replay, discount factor is gamma**n_steps (when no early termination)
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        with th.no_grad():
            next_obs = replay_data.next_observations
            next_actor_actions = self.actor_target(next_obs)  # μ′(s′), (B, action_dim)
            if self.robust_updates:
                next_adversary_actions = self.adversary_target(next_obs)  # μ̄′(s′), (B, action_dim)
                # PR: (1 − α)Q′(s′, μ′(s′)) + αQ′(s′, μ̄′(s′));  NR: Q′(s′, (1 − α)μ′(s′) + αμ̄′(s′))
                next_q = robust_next_q(
                    self.critic_target, next_obs, next_actor_actions, next_adversary_actions, self.alpha, self.mixture
                )
            else:
                # Plain DDPG target Q′(s′, μ′(s′)) (reverse ablation)
                next_q = th.cat(self.critic_target(next_obs, next_actor_actions), dim=1)
            next_q, _ = th.min(next_q, dim=1, keepdim=True)  # (B, 1), min over critics (one for DDPG)
            # y = r + γ·m·V′(s′), m = 1 − terminated (time-outs are handled by the buffer)
            return replay_data.rewards + (1 - replay_data.dones) * discounts * next_q

    def _actor_loss(self, observations: th.Tensor) -> th.Tensor:
        """
        Loss of the actor μ_θ on states s. Always Q(s, π(s)), never the original code's Q(s, π(s′)).

        :param observations: s
        :return: the scalar loss
        """
        actions = self.actor(observations)  # μ_θ(s)
        if not self.robust_updates:
            return -self.critic.q1_forward(observations, actions).mean()
        if self.mixture == "probabilistic":
            # PR: −(1 − α)·Q(s, μ_θ(s))
            return -(1.0 - self.alpha) * self.critic.q1_forward(observations, actions).mean()
        # NR: −Q(s, (1 − α)μ_θ(s) + α·μ̄(s)), the adversary from its target (or online) net, no gradient to it
        adversary = self.adversary_target if self.other_player == "target" else self.adversary
        with th.no_grad():
            adversary_actions = adversary(observations)
        mixed = (1.0 - self.alpha) * actions + self.alpha * adversary_actions
        return -self.critic.q1_forward(observations, mixed).mean()

    def _adversary_loss(self, observations: th.Tensor) -> th.Tensor:
        """
        Loss of the adversary μ̄_φ on states s (it minimises Q).

        :param observations: s
        :return: the scalar loss
        """
        adversary_actions = self.adversary(observations)  # μ̄_φ(s)
        if self.mixture == "probabilistic":
            # PR: +α·Q(s, μ̄_φ(s))
            return self.alpha * self.critic.q1_forward(observations, adversary_actions).mean()
        # NR: +Q(s, (1 − α)μ(s) + α·μ̄_φ(s)), the actor from its target (or online) net, no gradient to it
        actor = self.actor_target if self.other_player == "target" else self.actor
        with th.no_grad():
            actor_actions = actor(observations)
        mixed = (1.0 - self.alpha) * actor_actions + self.alpha * adversary_actions
        return self.critic.q1_forward(observations, mixed).mean()

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # The structure of TD3.train (stable_baselines3/td3/td3.py, SB3 2.x: replay sampling with the VecNormalize env,
        # n-step discounts, critic loss summed over critics, Polyak updates, batch-norm stats copies) with the
        # robust targets and the actor/adversary schedule. tests/test_ar_ddpg.py::test_alpha_zero_reduces_to_ddpg_*
        # compare it update by update with SB3's DDPG and fail if upstream changes.
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        # Update learning rates: critic on learning_rate, actor and adversary on actor_learning_rate
        self._update_learning_rate([self.critic.optimizer])
        actor_lr = self.actor_lr_schedule(self._current_progress_remaining)
        update_learning_rate(self.actor.optimizer, actor_lr)
        update_learning_rate(self.adversary.optimizer, actor_lr)

        actor_losses, adversary_losses, critic_losses = [], [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]

            # Critic, on every gradient step: MSE(Q(s, a_played), y)
            target_q_values = self._critic_target(replay_data)
            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            # sum over the critics (one for DDPG)
            critic_loss = th.stack([F.mse_loss(current_q, target_q_values) for current_q in current_q_values]).sum()
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            # One player per step: N actor steps per adversary step (or the flipped schedule)
            if self.is_adversary_step(self._n_updates):
                adversary_loss = self._adversary_loss(replay_data.observations)
                adversary_losses.append(adversary_loss.item())
                self.adversary.optimizer.zero_grad()
                adversary_loss.backward()
                self.adversary.optimizer.step()
            else:
                actor_loss = self._actor_loss(replay_data.observations)
                actor_losses.append(actor_loss.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()

            # All three targets Polyak-updated after every gradient step
            polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
            polyak_update(self.adversary.parameters(), self.adversary_target.parameters(), self.tau)
            # Copy running stats, see SB3 GH issue #996
            polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
            polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)
            polyak_update(self.adversary_batch_norm_stats, self.adversary_batch_norm_stats_target, 1.0)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/actor_learning_rate", actor_lr)
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if len(actor_losses) > 0:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
        if len(adversary_losses) > 0:
            self.logger.record("train/adversary_loss", np.mean(adversary_losses))
        if self.mixture == "probabilistic" and self._n_policy_actions > 0:
            # Fraction of the (post-warm-up) behaviour actions that the adversary played (PR-MDP), since the start
            self.logger.record("rollout/adversary_fraction", self._n_adversary_actions / self._n_policy_actions)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "adversary", "adversary_target"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, torch_variables = super()._get_torch_save_params()
        return [*state_dicts, "adversary.optimizer"], torch_variables


__all__ = ["ActionRobustDDPG"]
