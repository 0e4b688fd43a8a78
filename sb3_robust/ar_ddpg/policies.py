"""Policies for ActionRobustDDPG: SB3's TD3 actor-critic plus an adversary with its own target and optimizer."""

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, FlattenExtractor, NatureCNN
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.td3.policies import Actor, TD3Policy
from torch import nn

from sb3_robust.common.utils import resolve_activation_fn


class ActionRobustPolicy(TD3Policy):
    """
    Policy class for ActionRobustDDPG: actor μ_θ, adversary μ̄_φ (same architecture as the actor),
    one or more critics Q on the *played* action, and a target network for each of the three.

    The actor and the critic are built first, exactly as in :class:`~stable_baselines3.td3.policies.TD3Policy`
    (so, for a given seed, they start from the same weights as SB3's TD3/DDPG); the adversary is built after them.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The specification of the policy and value networks (the adversary uses the actor's).
    :param activation_fn: Activation function, a ``torch.nn.Module`` class or its name
        (``"relu"``, ``"tanh"``, ``"elu"``, ``"leaky_relu"``, ``"gelu"``, ``"silu"``), so YAML configs need no eval
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments
        to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not,
         dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use,
        ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments,
        excluding the learning rate, to pass to the optimizer
    :param n_critics: Number of critic networks to create (1 for DDPG).
    :param share_features_extractor: Whether to share or not the features extractor
        between the actor and the critic (this saves computation time)
    """

    adversary: Actor
    adversary_target: Actor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] | str = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 1,
        share_features_extractor: bool = False,
    ):
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=resolve_activation_fn(activation_fn),
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            n_critics=n_critics,
            share_features_extractor=share_features_extractor,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        # Actor μ_θ, critic Q_ψ and their targets, built by TD3Policy._build (stable_baselines3/td3/policies.py,
        # SB3 2.x) first, so a given seed gives them DDPG's initial weights (the adversary's draws come after);
        # tests/test_ar_ddpg.py::test_alpha_zero_behaviour_is_ddpg fails if that stops holding.
        super()._build(lr_schedule)
        # Adversary μ̄_φ and its target μ̄′, with its own features extractor and optimizer
        self.adversary = self.make_actor(features_extractor=None)
        self.adversary_target = self.make_actor(features_extractor=None)
        self.adversary_target.load_state_dict(self.adversary.state_dict())
        self.adversary.optimizer = self.optimizer_class(
            self.adversary.parameters(),
            lr=lr_schedule(1),  # type: ignore[call-arg]
            **self.optimizer_kwargs,
        )
        self.adversary_target.set_training_mode(False)

    def set_training_mode(self, mode: bool) -> None:
        """
        Put the policy in either training or evaluation mode (affects batch norm / dropout).

        :param mode: if true, set to training mode, else set to evaluation mode
        """
        super().set_training_mode(mode)
        self.adversary.set_training_mode(mode)

    def adversary_predict(self, observation: PyTorchObs) -> th.Tensor:
        """
        Action of the adversary μ̄_φ(s), in [-1, 1] (SB3's rescaled action space).

        :param observation: observation tensor, or dict of tensors (already preprocessed by ``obs_to_tensor``)
        :return: the adversary's action
        """
        return self.adversary(observation)


MlpPolicy = ActionRobustPolicy


class CnnPolicy(ActionRobustPolicy):
    """
    CNN policy class for ActionRobustDDPG (NatureCNN features extractor); parameters as in :class:`ActionRobustPolicy`.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param kwargs: the other :class:`ActionRobustPolicy` arguments
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Box, lr_schedule: Schedule, **kwargs: Any):
        kwargs.setdefault("features_extractor_class", NatureCNN)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)


class MultiInputPolicy(ActionRobustPolicy):
    """
    Policy class for Dict observation spaces (e.g. goal-conditioned tasks with HER); parameters as in
    :class:`ActionRobustPolicy`.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param kwargs: the other :class:`ActionRobustPolicy` arguments
    """

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Box, lr_schedule: Schedule, **kwargs: Any):
        kwargs.setdefault("features_extractor_class", CombinedExtractor)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)


__all__ = ["ActionRobustPolicy", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
