"""
The TD3 base of the actor-ensemble algorithms (:class:`~sb3_robust.GamidTD3`, :class:`~sb3_robust.AEAP`).

TD3's update (twin critics, target policy smoothing, delayed actor and target updates) with two hooks an ensemble
algorithm fills in: the target action ``_target_actions`` (which target actor acts in s′) and the actor loss
``_actor_loss`` (which actors learn, with which objective). Everything else is TD3's.
"""

from collections import deque
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.td3.td3 import TD3
from torch.nn import functional as F

from sb3_robust.common.base import RobustOffPolicyMixin
from sb3_robust.common.checks import (
    OFF_POLICY_CHECKS,
    Check,
    check_critic_policy_kwargs,
    check_int,
    float_in,
    int_at_least,
    optional,
)
from sb3_robust.common.ensemble import ActorEnsemble, EnsembleTD3Policy
from sb3_robust.common.utils import reselect_replay_buffer

#: The upper bound of ``target_policy_noise`` and ``target_noise_clip``, in SB3's [-1, 1] action units: beyond it
#: the smoothed target action is ±1 whatever the value, and torch cannot draw or clip with a std or bound beyond
#: float32's range (1e300 raises in ``normal_`` and ``clamp``)
TARGET_NOISE_MAX = 10.0


def check_ensemble_policy_kwargs(name: str, value: Any) -> dict[str, Any]:
    """
    ``policy_kwargs`` of an ensemble: :func:`~sb3_robust.common.checks.check_critic_policy_kwargs`, and
    ``n_actors`` (where given) an int ``>= 1``.

    :param name: parameter name (``policy_kwargs``)
    :param value: the policy keyword arguments
    :return: the mapping as a dict (empty for ``None``)
    """
    policy_kwargs = check_critic_policy_kwargs(name, value)
    if "n_actors" in policy_kwargs:
        check_int(f"{name}['n_actors']", policy_kwargs["n_actors"], 1)
    return policy_kwargs


#: TD3's hyperparameters, where SB3 would train on nonsense, and the ensemble size
TD3_CHECKS: dict[str, Check] = {
    **OFF_POLICY_CHECKS,
    "policy_kwargs": check_ensemble_policy_kwargs,
    "policy_delay": int_at_least(1),
    "target_policy_noise": float_in(0.0, TARGET_NOISE_MAX),
    "target_noise_clip": float_in(0.0, TARGET_NOISE_MAX),
    "stats_window_size": int_at_least(1),
    "n_actors": optional(int_at_least(1)),
}


class EnsembleTD3(RobustOffPolicyMixin, TD3):
    """
    TD3 with an :class:`~sb3_robust.common.ensemble.ActorEnsemble` in place of the actor (base class only).

    A subclass's ``__init__`` passes TD3's arguments to ``super().__init__`` (``_init_setup_model=False``), sets
    ``self.n_actors``, ``self._auto_replay_buffer`` and its own arguments, then calls ``_check_hyperparameters()``
    and ``_setup_model()``; it extends :attr:`hyperparameter_checks` and implements ``_target_actions`` and
    ``_actor_loss``. The ensemble size K is the policy argument ``n_actors``: the constructor's ``n_actors`` (else
    :meth:`_default_n_actors`) fills it in when ``policy_kwargs`` does not set it.

    :param args: see the subclasses
    :param kwargs: see the subclasses
    """

    #: checked in ``__init__`` and again after ``load()``
    hyperparameter_checks: ClassVar[dict[str, Check]] = TD3_CHECKS
    #: the actor draws (which actor acts, learns, or acts in s′) come from a generator of their own: TD3's noise
    #: and sampling streams stay TD3's
    random_streams = ("_actor_rng",)
    #: attributes that models saved by earlier versions pickled under another name: former name → name
    renamed_attributes: ClassVar[dict[str, str]] = {"_member_rng": "_actor_rng"}
    policy: EnsembleTD3Policy
    actor: ActorEnsemble  # type: ignore[assignment]
    actor_target: ActorEnsemble  # type: ignore[assignment]
    n_actors: int | None
    _actor_rng: np.random.Generator

    def _default_n_actors(self) -> int:
        """
        :return: the ensemble size K when neither ``n_actors`` nor ``policy_kwargs`` sets it
        """
        return 1

    def _check_hyperparameter_relations(self) -> None:
        # K: the policy argument n_actors, filled in from the constructor's n_actors, else the default
        n_networks = self.policy_kwargs.get("n_actors")
        if self.n_actors is None:
            self.n_actors = self._default_n_actors() if n_networks is None else n_networks
        elif n_networks is not None and n_networks != self.n_actors:
            # a load() override cannot change it either: the saved policy_kwargs build the saved networks
            raise ValueError(
                f"n_actors={self.n_actors} and policy_kwargs['n_actors']={n_networks} disagree: give one "
                f"(n_actors cannot change once the networks exist)"
            )
        self.policy_kwargs["n_actors"] = self.n_actors

    def _setup_model(self) -> None:
        # Again after load() (which skips __init__): the saved values and the caller's overrides
        self._check_hyperparameters()
        for former, name in self.renamed_attributes.items():
            if former in vars(self):  # a model saved before the rename
                setattr(self, name, vars(self).pop(former))
        reselect_replay_buffer(self)
        super()._setup_model()
        # A load(path, stats_window_size=...) override: SB3 keeps the saved episode deques (and their length) when
        # learning goes on with reset_num_timesteps=False
        for name in ("ep_info_buffer", "ep_success_buffer"):
            buffer = getattr(self, name, None)
            if isinstance(buffer, deque) and buffer.maxlen != self._stats_window_size:
                setattr(self, name, deque(buffer, maxlen=self._stats_window_size))
        if not isinstance(self.policy, EnsembleTD3Policy):
            raise TypeError(f"policy must be an EnsembleTD3Policy (or subclass), got {type(self.policy).__name__}")

    def _draw_actors(self, size: int) -> np.ndarray:
        """
        Actors drawn uniformly (with replacement) from the active set, with the model's own generator.

        :param size: how many
        :return: actor indices, shape (size,)
        """
        active = self.actor.active_indices.cpu().numpy()
        return self._actor_rng.choice(active, size=size)

    def _target_actions(self, next_observations: PyTorchObs) -> th.Tensor:
        """
        The target actor's action in s′ before TD3's smoothing noise (no gradient).

        :param next_observations: s′
        :return: shape (B, action_dim)
        """
        raise NotImplementedError

    def _actor_loss(self, observations: PyTorchObs) -> th.Tensor:
        """
        The actor loss on states s (delayed: every ``policy_delay`` gradient steps).

        :param observations: s
        :return: the scalar loss
        """
        raise NotImplementedError

    def _record_train_stats(self) -> None:
        """Log the subclass's ``train/`` values (called at the end of ``train``)."""

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # The structure of TD3.train (stable_baselines3/td3/td3.py, SB3 2.x) with the target action and the actor loss
        # as hooks; tests/test_gamid_td3.py::test_single_actor_is_td3 compares it update by update with
        # SB3's TD3 from the same weights and batch, and fails if upstream changes.
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        # Update learning rate according to lr schedule
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])

        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                # Target policy smoothing: ã = clip(μ′_{i*}(s′) + clip(ε, −c, c), −1, 1), ε ~ N(0, σ̃²), drawn first
                # (as TD3 does, so the torch stream matches TD3's)
                noise = replay_data.actions.clone().data.normal_(0, self.target_policy_noise)
                noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                next_actions = (self._target_actions(replay_data.next_observations) + noise).clamp(-1, 1)
                # y = r + γ·m·min_k Q′_k(s′, ã), m = 1 − terminated (time-outs are handled by the buffer)
                next_q_values = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
                next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)  # (B, 1)
                target_q_values = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

            # Critic loss Σ_k MSE(Q_k(s, a), y)
            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            critic_loss = th.stack([F.mse_loss(current_q, target_q_values) for current_q in current_q_values]).sum()
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            # Delayed policy updates
            if self._n_updates % self.policy_delay == 0:
                actor_loss = self._actor_loss(replay_data.observations)
                actor_losses.append(actor_loss.item())
                # zero_grad sets the gradients to None: Adam skips (and keeps the state of) actors without one
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()

                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                # Copy running stats, see SB3 GH issue #996
                polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if len(actor_losses) > 0:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        self._record_train_stats()


__all__ = ["TARGET_NOISE_MAX", "TD3_CHECKS", "EnsembleTD3", "check_ensemble_policy_kwargs"]
