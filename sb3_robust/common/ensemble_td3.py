"""
The TD3 base of the actor-ensemble algorithms (:class:`~sb3_robust.GamidTD3`, :class:`~sb3_robust.AEAP`).

TD3's update (twin critics, target policy smoothing, delayed actor and target updates) with two hooks an ensemble
algorithm fills in: the target action ``_target_actions`` (which member's target actor acts in s′) and the actor
loss ``_actor_loss`` (which members learn, with which objective). Everything else is TD3's.
"""

from collections import deque
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.td3.td3 import TD3
from torch.nn import functional as F

from sb3_robust.common.callbacks import DivergenceGuardMixin
from sb3_robust.common.checks import (
    ATTRIBUTE_NAMES,
    OFF_POLICY_ARGUMENTS,
    CheckedLoadMixin,
    SpaceCheckMixin,
    WarmUpWarningMixin,
    check_bool,
    check_float,
    check_int,
    check_off_policy_args,
)
from sb3_robust.common.ensemble import ActorEnsemble, EnsembleTD3Policy
from sb3_robust.common.files import AtomicReplayBufferMixin, AtomicSaveMixin
from sb3_robust.common.utils import reselect_replay_buffer

#: TD3's arguments that the checks return converted to plain Python types (SB3 rejects some numpy scalars)
BASE_ARGUMENTS = (*OFF_POLICY_ARGUMENTS, "policy_delay", "target_policy_noise", "target_noise_clip", "stats_window_size")
#: TD3's arguments checked but passed on unchanged
PASSED_ARGUMENTS = ("action_noise", "replay_buffer_class", "replay_buffer_kwargs", "policy_kwargs", "tensorboard_log")
#: The upper bound of ``target_policy_noise`` and ``target_noise_clip``, in SB3's [-1, 1] action units: beyond it
#: the smoothed target action is ±1 whatever the value, and torch cannot draw or clip with a std or bound beyond
#: float32's range (1e300 raises in ``normal_`` and ``clamp``)
TARGET_NOISE_MAX = 10.0


def check_td3_args(args: dict[str, Any]) -> dict[str, Any]:
    """
    Check TD3's hyperparameters (the off-policy ones, TD3's own, and ``policy_kwargs['n_actors']``).

    :param args: name → value, for the names in ``BASE_ARGUMENTS``, ``PASSED_ARGUMENTS`` and
        ``optimize_memory_usage``
    :return: the values of ``BASE_ARGUMENTS`` and ``optimize_memory_usage`` as plain Python values
    :raises TypeError: for a value of the wrong kind
    :raises ValueError: for a value out of range
    """
    checked = check_off_policy_args(args)
    checked["optimize_memory_usage"] = check_bool("optimize_memory_usage", args["optimize_memory_usage"])
    checked["policy_delay"] = check_int("policy_delay", args["policy_delay"], 1)
    checked["target_policy_noise"] = check_float("target_policy_noise", args["target_policy_noise"], 0.0, TARGET_NOISE_MAX)
    checked["target_noise_clip"] = check_float("target_noise_clip", args["target_noise_clip"], 0.0, TARGET_NOISE_MAX)
    checked["stats_window_size"] = check_int("stats_window_size", args["stats_window_size"], 1)
    policy_kwargs = args["policy_kwargs"] or {}
    if "n_actors" in policy_kwargs:
        check_int("policy_kwargs['n_actors']", policy_kwargs["n_actors"], 1)
    return checked


class EnsembleTD3(
    AtomicSaveMixin, AtomicReplayBufferMixin, WarmUpWarningMixin, CheckedLoadMixin, DivergenceGuardMixin, SpaceCheckMixin, TD3
):
    """
    TD3 with an :class:`~sb3_robust.common.ensemble.ActorEnsemble` in place of the actor (base class only).

    Subclasses list TD3's constructor arguments and their own (named in ``own_arguments``), call
    :meth:`_init_ensemble` from ``__init__``, implement ``_check_own_arguments``, ``_target_actions`` and
    ``_actor_loss``, and may set the policy's behaviour in ``_configure_policy``.

    :param args: see the subclasses
    :param kwargs: see the subclasses
    """

    #: the subclass's own constructor arguments, checked in ``__init__`` and again after ``load()``
    own_arguments: ClassVar[tuple[str, ...]] = ()
    policy: EnsembleTD3Policy
    actor: ActorEnsemble  # type: ignore[assignment]
    actor_target: ActorEnsemble  # type: ignore[assignment]

    def _init_ensemble(self, arguments: dict[str, Any], default_n_actors: int | None, _init_setup_model: bool) -> None:
        """
        The body of a subclass's ``__init__``: check every argument (before the env or any network is built), call
        TD3's ``__init__`` with the checked values, store the subclass's own arguments, build the model.

        The ensemble size is the policy argument ``n_actors``; the constructor's ``n_actors`` (or else
        ``default_n_actors``) fills it in when ``policy_kwargs`` does not set it.

        :param arguments: the subclass ``__init__``'s ``locals()``
        :param default_n_actors: the ensemble size when neither ``n_actors`` nor ``policy_kwargs`` sets it
        :param _init_setup_model: Whether or not to build the network at the creation of the instance
        """
        arguments = dict(arguments)
        arguments["policy_kwargs"] = self._policy_kwargs_with_n_actors(arguments, default_n_actors)
        checked = self._check_arguments(arguments)
        super().__init__(
            policy=arguments["policy"],
            env=arguments["env"],
            optimize_memory_usage=checked["optimize_memory_usage"],
            device=arguments["device"],
            **{name: arguments[name] for name in PASSED_ARGUMENTS},
            **{name: checked[name] for name in BASE_ARGUMENTS},
            _init_setup_model=False,
        )
        self.__dict__.update({name: checked[name] for name in self.own_arguments})
        self.n_actors = self.policy_kwargs.get("n_actors", 1)
        # Whether SB3 picks the replay buffer (from n_steps): it is picked again after load() (see _setup_model)
        self._auto_replay_buffer = arguments["replay_buffer_class"] is None
        # Plain-Python state lives here (not in _setup_model) so that load() keeps it: a generator of its own for the
        # member draws, so TD3's noise and sampling streams stay TD3's
        self._member_rng = np.random.default_rng(self.seed)
        if _init_setup_model:
            self._setup_model()

    @staticmethod
    def _policy_kwargs_with_n_actors(arguments: dict[str, Any], default: int | None) -> Any:
        """
        ``policy_kwargs`` with ``n_actors`` set from the constructor's ``n_actors`` or ``default``.

        :param arguments: the constructor's arguments (``n_actors``, ``policy_kwargs``)
        :param default: the ensemble size when neither sets it
        :return: the policy keyword arguments (unchanged when they are not a dict: the checks report that)
        :raises ValueError: if ``n_actors`` and ``policy_kwargs['n_actors']`` disagree
        """
        policy_kwargs, n_actors = arguments["policy_kwargs"], arguments["n_actors"]
        if policy_kwargs is not None and not isinstance(policy_kwargs, dict):
            return policy_kwargs
        policy_kwargs = dict(policy_kwargs or {})
        if n_actors is not None:
            n_actors = check_int("n_actors", n_actors, 1)
            if policy_kwargs.get("n_actors", n_actors) != n_actors:
                raise ValueError(
                    f"n_actors={n_actors} and policy_kwargs['n_actors']={policy_kwargs['n_actors']} disagree: give one"
                )
            policy_kwargs["n_actors"] = n_actors
        elif default is not None:
            policy_kwargs.setdefault("n_actors", default)
        return policy_kwargs

    @classmethod
    def _check_arguments(cls, args: dict[str, Any]) -> dict[str, Any]:
        """
        Check the hyperparameters: TD3's (where SB3 would train on nonsense) and the subclass's.

        Called by ``__init__`` on its arguments, before the env or any network is built, and by ``_setup_model``
        on the model's attributes: ``load()`` skips ``__init__``'s checks, then applies the saved values and the
        caller's overrides (``load(path, tau=...)``, the zoo's ``-i model.zip -params ...``) and only then calls
        ``_setup_model``.

        :param args: name → value, at least TD3's checked arguments and ``own_arguments``
        :return: the checked values, as plain Python values
        :raises TypeError: for a value of the wrong kind
        :raises ValueError: for a value out of range
        """
        return {**check_td3_args(args), **cls._check_own_arguments(args)}

    @classmethod
    def _check_own_arguments(cls, args: dict[str, Any]) -> dict[str, Any]:
        """
        Check the subclass's own arguments.

        :param args: name → value
        :return: the values of ``own_arguments``, checked and converted
        """
        raise NotImplementedError

    def _setup_model(self) -> None:
        # Again after load() (which skips __init__): the saved values and the caller's overrides
        names = (*BASE_ARGUMENTS, *PASSED_ARGUMENTS, "optimize_memory_usage", *self.own_arguments)
        # SB3 keeps stats_window_size as _stats_window_size; a load() override arrives under the argument's name
        for name, attribute in ATTRIBUTE_NAMES.items():
            if name in self.__dict__:
                setattr(self, attribute, self.__dict__.pop(name))
        attributes = {name: getattr(self, ATTRIBUTE_NAMES.get(name, name)) for name in names}
        checked = self._check_arguments(attributes)
        self.__dict__.update({ATTRIBUTE_NAMES.get(name, name): value for name, value in checked.items()})
        # OffPolicyAlgorithm._setup_model (SB3 2.x) calls set_random_seed(self.seed), on load() too, which would restart
        # the member draws from the seed and lose the saved stream: keep the generator this model has.
        # tests/test_algorithms.py::test_save_load (the member_rng of extra_state) fails if that stops holding.
        member_rng = self._member_rng
        reselect_replay_buffer(self)
        super()._setup_model()
        self._member_rng = member_rng
        # A load(path, stats_window_size=...) override: SB3 keeps the saved episode deques (and their length) when
        # learning goes on with reset_num_timesteps=False
        for name in ("ep_info_buffer", "ep_success_buffer"):
            buffer = getattr(self, name, None)
            if isinstance(buffer, deque) and buffer.maxlen != self._stats_window_size:
                setattr(self, name, deque(buffer, maxlen=self._stats_window_size))
        if not isinstance(self.policy, EnsembleTD3Policy):
            raise TypeError(f"policy must be an EnsembleTD3Policy (or subclass), got {type(self.policy).__name__}")
        # n_actors is fixed by the networks: load(path, n_actors=...) cannot change it
        n_actors = check_int("n_actors", self.n_actors, 1)
        if n_actors != self.policy.n_actors:
            raise ValueError(
                f"n_actors cannot change once the networks exist: got {n_actors}, the model has {self.policy.n_actors}"
            )
        self._configure_policy()

    def _configure_policy(self) -> None:
        """Set the policy's behaviour (``random_member_prob``, ``acting_members``) from the hyperparameters."""

    @classmethod
    def load(cls, path: Any, env: Any = None, device: Any = "auto", custom_objects: Any = None, **kwargs: Any) -> Any:
        """
        Load the model from a zip file (SB3's ``load``, with the checks of the hyperparameters and overrides).

        A ``seed`` override seeds the member draws too, as it seeds SB3's streams (``_setup_model`` keeps the saved
        member stream otherwise).

        :param path: path to the file (or a file-like) where to load the agent from
        :param env: the new environment to run the loaded model on (can be None if you only need prediction
            from a trained model); it has priority over any saved environment
        :param device: device on which the code should run
        :param custom_objects: dictionary of objects to replace upon loading, as in SB3
        :param kwargs: extra arguments to change the model when loading (constructor arguments only), and SB3's
            ``print_system_info`` and ``force_reset``
        :return: new model instance with loaded parameters
        """
        model = super().load(path, env=env, device=device, custom_objects=custom_objects, **kwargs)
        if kwargs.get("seed") is not None:
            model._member_rng = np.random.default_rng(model.seed)
        return model

    def set_random_seed(self, seed: int | None = None) -> None:
        """
        Set the seed of the pseudo-random generators (python, numpy, pytorch, gym, action space)
        and of the member draws.

        :param seed: the seed
        """
        super().set_random_seed(seed)
        if seed is not None:
            self._member_rng = np.random.default_rng(seed)

    def _draw_members(self, size: int) -> np.ndarray:
        """
        Members drawn uniformly (with replacement) from the active set, with the model's own generator.

        :param size: how many
        :return: member indices, shape (size,)
        """
        active = self.actor.active_indices.cpu().numpy()
        return self._member_rng.choice(active, size=size)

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
        # as hooks; tests/test_gamid_td3.py::test_single_member_is_td3 compares it update by update with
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
                # zero_grad sets the gradients to None: Adam skips (and keeps the state of) members without one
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


__all__ = ["BASE_ARGUMENTS", "PASSED_ARGUMENTS", "TARGET_NOISE_MAX", "EnsembleTD3", "check_td3_args"]
