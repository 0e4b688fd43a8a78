from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise, NormalActionNoise, VectorizedActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.type_aliases import GymEnv, PyTorchObs, Schedule
from stable_baselines3.common.utils import LinearSchedule

from sb3_robust.common.checks import Check, check_bool, check_probability, float_in
from sb3_robust.common.ensemble import ensemble_q_values, mean_pairwise_distance, select_actors
from sb3_robust.common.ensemble_td3 import EnsembleTD3
from sb3_robust.gamid_td3.policies import CnnPolicy, GamidTD3Policy, MlpPolicy, MultiInputPolicy

#: K when ``policy_kwargs`` does not set ``n_actors`` (the original code's MuJoCo setting)
DEFAULT_N_ACTORS = 3
#: The bounds of σ (``mixture_std``), in SB3's [-1, 1] action units. Below the lower one the entropy term's scale
#: 1/(2σ²) and its gradient ‖μ_i − μ_j‖/σ² approach float32's range (σ = 1e-30 makes 2σ² a float32 0, hence 0/0);
#: above the upper one every component covers the whole action box many times over (and σ² overflows a float
#: near 1e154).
MIXTURE_STD_BOUNDS = (1e-4, 100.0)


class MixtureActionNoise(NormalActionNoise):
    """
    The mixture components' exploration noise N(0, σ²I), σ = ``mixture_std`` (GamidTD3 with ``mixture_noise=True``).

    A class of its own so that GamidTD3 recognises the noise it built (also inside SB3's ``VectorizedActionNoise``)
    and builds it again from the current σ after ``load()``, where a user's noise is kept.

    :param mean: the mean of the noise (zeros)
    :param sigma: the scale of the noise (σ in every action dimension)
    :param dtype: the type of the noise samples
    """


def is_mixture_noise(action_noise: ActionNoise | None) -> bool:
    """
    Whether ``action_noise`` is the noise GamidTD3 built from ``mixture_std`` (alone or vectorised by SB3).

    :param action_noise: the model's action noise
    :return: True for a :class:`MixtureActionNoise` or a ``VectorizedActionNoise`` of one
    """
    if isinstance(action_noise, VectorizedActionNoise):
        action_noise = action_noise.base_noise
    return isinstance(action_noise, MixtureActionNoise)


def diversity_loss(actions: th.Tensor, std: float) -> th.Tensor:
    """
    The variational (Hershey & Olsen) entropy term of GamidTD3's actor loss, per state:
    Σ_i log Σ_j exp(−‖μ_i(s) − μ_j(s)‖² / (2σ²)), j = i included (the term is then bounded: log 1 = 0 for K = 1).

    Minimising it pushes the means apart (a repulsive potential); the original code's positive exponent attracts
    them, which tests/test_gamid_td3.py::test_diversity_step_repels pins.

    :param actions: the actors' actions μ_1(s)..μ_K(s), shape (B, K, action_dim)
    :param std: σ, the mixture components' shared standard deviation (in SB3's [-1, 1] action units)
    :return: shape (B,)
    """
    # Squared distances, not th.cdist: the gradient of ‖·‖ at 0 (the j = i terms) is NaN, that of ‖·‖² is 0
    squared = (actions.unsqueeze(2) - actions.unsqueeze(1)).pow(2).sum(dim=3)  # (B, K, K)
    # The scale 1/(2σ²) computed in Python's float64 and capped at the dtype's largest value (never a float32
    # division by 2σ², which is 0 for σ ≲ 1e-23, nor an infinite factor, whose product with the j = i distance 0 is
    # NaN); the log-sum-exp is stable for any exponent in [−inf, 0], and the j = i term (exponent 0) keeps each
    # logarithm in [0, log K]. The checks bound σ further (MIXTURE_STD_BOUNDS) so that the gradient stays moderate.
    scale = min(0.5 / std / std, th.finfo(actions.dtype).max)  # two divisions: σ² underflows to 0 for σ < 1e-162
    return th.logsumexp(-scale * squared, dim=2).sum(dim=1)  # (B,): log-sum-exp over j, sum over i


class GamidTD3(EnsembleTD3):
    """
    Gaussian Mixture of Deterministic actors (Gamid) on TD3: a uniform mixture of K deterministic actors
    μ_1..μ_K with a shared covariance σ²I, trained to maximise Q and, through a repulsive variational-KL entropy
    term, to stay apart.

    Paper: "Comparing Deterministic and Soft Policy Gradients for Optimizing Gaussian Mixture Actors", TMLR 2024

    Original implementation: https://github.com/Pi-Star-Lab/gamid-pg

    Acting: the actor with the highest min_k Q_k(s, μ_i(s)) (with probability ``random_actor_prob`` a uniformly
    drawn actor instead) plus the exploration noise: ``action_noise`` (none by default, as TD3), or with
    ``mixture_noise=True`` the paper's N(0, σ²I), a sample of the chosen mixture component; evaluation
    (``deterministic=True``) is greedy, with no random actor. Critic target: through the greedy *target* actor
    i* = argmax_i min_k Q′_k(s′, μ′_i(s′)), with TD3's smoothing. Every ``policy_delay`` steps all K actors minimise
    (1 − τ)·Σ_i −Q_1(s, μ_i(s)) + τ·Σ_i log Σ_j exp(−‖μ_i(s) − μ_j(s)‖²/(2σ²)), τ the temperature on a linear
    schedule. With K = 1 (and the default noise) it is exactly TD3, update and behaviour (see
    ``docs/modules/gamid_td3.md`` for this and the other choices).

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate for adam optimizer,
        the same learning rate will be used for all networks (Q-Values and Actor networks)
        it can be a function of the current progress remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1)
    :param gamma: the discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (see ``train_freq``)
        Set to ``-1`` means to do as many gradient steps as steps done in the environment
        during the rollout.
    :param action_noise: the action noise type (None by default), this can help
        for hard exploration problem. Cf common.noise for the different action noise type.
        None: no noise, as TD3 (unless ``mixture_noise``)
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``, it will be automatically selected.
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer
        at a cost of more complexity.
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the Q-value network.
    :param policy_delay: Policy and target networks will only be updated once every policy_delay steps
        per training steps. The Q values will be updated policy_delay more often (update every training step).
    :param target_policy_noise: Standard deviation of Gaussian noise added to target policy
        (smoothing noise)
    :param target_noise_clip: Limit for absolute value of target policy smoothing noise.
    :param n_actors: K, the number of actors (the policy argument ``n_actors``; None: ``policy_kwargs``'s, else 3)
    :param temperature_initial: the temperature τ ∈ [0, 1) of the entropy term at the start of training
    :param temperature_final: the temperature τ ∈ [0, 1) at the end of the schedule
    :param temperature_fraction: fraction of the training budget, in (0, 1], over which τ goes linearly from
        ``temperature_initial`` to ``temperature_final`` (then stays there)
    :param random_actor_prob: ε, the probability that a uniformly drawn actor acts instead of the greedy one
        (behaviour only; evaluation is greedy)
    :param mixture_std: σ ∈ [1e-4, 100], the components' shared standard deviation in SB3's [-1, 1] action units:
        the scale of the entropy term's distances (and of the exploration noise with ``mixture_noise``)
    :param mixture_noise: explore with the paper's Gaussian noise N(0, σ²I), σ = ``mixture_std`` (a sample of the
        chosen mixture component), built again from the current σ after ``load()``; exclusive with
        ``action_noise``. False (the default): ``action_noise``, as TD3
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation (``n_actors``: K)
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
    policy: GamidTD3Policy
    #: checked in ``__init__`` and again after ``load()`` (τ = 1 would leave no return term)
    hyperparameter_checks: ClassVar[dict[str, Check]] = {
        **EnsembleTD3.hyperparameter_checks,
        "temperature_initial": float_in(0.0, 1.0, high_open=True),
        "temperature_final": float_in(0.0, 1.0, high_open=True),
        "temperature_fraction": float_in(0.0, 1.0, low_open=True),
        "random_actor_prob": check_probability,
        "mixture_std": float_in(*MIXTURE_STD_BOUNDS),
        "mixture_noise": check_bool,
    }

    def __init__(
        self,
        policy: str | type[GamidTD3Policy],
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
        policy_delay: int = 2,
        target_policy_noise: float = 0.2,
        target_noise_clip: float = 0.5,
        n_actors: int | None = None,
        temperature_initial: float = 0.1,
        temperature_final: float = 0.01,
        temperature_fraction: float = 0.3,
        random_actor_prob: float = 0.05,
        mixture_std: float = 0.1,
        mixture_noise: bool = False,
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
            policy_delay=policy_delay,
            target_policy_noise=target_policy_noise,
            target_noise_clip=target_noise_clip,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.n_actors = n_actors
        self.temperature_initial = temperature_initial
        self.temperature_final = temperature_final
        self.temperature_fraction = temperature_fraction
        self.random_actor_prob = random_actor_prob
        self.mixture_std = mixture_std
        self.mixture_noise = mixture_noise
        # User errors before any network is built (and again in _setup_model, after load())
        self._check_hyperparameters()
        # Whether SB3 picks the replay buffer (from n_steps): it is picked again after load() (see _setup_model)
        self._auto_replay_buffer = replay_buffer_class is None
        self._diversity: float | None = None
        if _init_setup_model:
            self._setup_model()

    def _default_n_actors(self) -> int:
        return DEFAULT_N_ACTORS

    def _check_hyperparameter_relations(self) -> None:
        super()._check_hyperparameter_relations()
        # The model's own mixture noise (after load()) is not a user's action_noise
        if self.mixture_noise and self.action_noise is not None and not is_mixture_noise(self.action_noise):
            raise ValueError(
                f"mixture_noise=True builds the exploration noise from mixture_std: give it or action_noise, "
                f"got action_noise={self.action_noise!r}"
            )

    def _setup_model(self) -> None:
        super()._setup_model()
        self.policy.random_actor_prob = self.random_actor_prob
        # τ: linear from temperature_initial to temperature_final over the first temperature_fraction of training
        self.temperature_schedule = LinearSchedule(self.temperature_initial, self.temperature_final, self.temperature_fraction)
        self.temperature = self.temperature_schedule(self._current_progress_remaining)
        # After load() the saved mixture noise has the saved σ: build it again from the current mixture_std (a
        # load(path, mixture_std=...) override), or drop it (mixture_noise=False); a user's action_noise stays
        if is_mixture_noise(self.action_noise):
            self.action_noise = None
        if self.mixture_noise:
            # The mixture's components N(μ_i(s), σ²I): the behaviour adds Gaussian noise of std σ to the actor's mean
            action_dim = get_action_dim(self.action_space)
            self.action_noise = MixtureActionNoise(np.zeros(action_dim), self.mixture_std * np.ones(action_dim))

    def _target_actions(self, next_observations: PyTorchObs) -> th.Tensor:
        next_actions = self.actor_target(next_observations)  # μ′_i(s′), (B, K, action_dim)
        # i* = argmax_i min_k Q′_k(s′, μ′_i(s′)), state by state
        if self.policy.n_actors == 1:
            return next_actions[:, 0]
        values = self.policy.actor_values(next_observations, next_actions, critic=self.critic_target)  # (B, K)
        return select_actors(next_actions, values.argmax(dim=1))  # μ′_{i*}(s′), (B, action_dim)

    def _actor_loss(self, observations: PyTorchObs) -> th.Tensor:
        actions = self.actor(observations)  # μ_i(s), (B, K, action_dim)
        if self.policy.n_actors == 1:
            # K = 1: the entropy term is the constant log 1 = 0, and we drop the (1 − τ) factor too, so that one
            # actor is exactly TD3's −Q_1(s, μ(s)) (Adam is scale-invariant only up to its ε); never log(0)·0
            # (SB3 annotates q1_forward's obs as a Tensor, but it passes it to extract_features, which takes dicts too)
            return -self.critic.q1_forward(observations, actions[:, 0]).mean()  # type: ignore[arg-type]
        # Return: Σ_i −Q_1(s, μ_i(s)), one critic pass over the B·K pairs
        q_values = ensemble_q_values(self.critic, observations, actions, first_only=True).squeeze(2)  # (B, K)
        # τ on its schedule, at the current progress (updated once per train() call)
        temperature = self.temperature
        loss = (1.0 - temperature) * (-q_values.sum(dim=1)) + temperature * diversity_loss(actions, self.mixture_std)
        self._diversity = mean_pairwise_distance(actions.detach()).item()
        return loss.mean()  # mean over the batch of states

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.temperature = self.temperature_schedule(self._current_progress_remaining)
        self._diversity = None
        super().train(gradient_steps, batch_size)

    def _record_train_stats(self) -> None:
        self.logger.record("train/temperature", self.temperature)
        if self._diversity is not None:
            self.logger.record("train/diversity", self._diversity)


__all__ = ["MIXTURE_STD_BOUNDS", "GamidTD3", "MixtureActionNoise", "diversity_loss", "is_mixture_noise"]
