"""
Policies of RobustDQN: a dueling Q-network (Wang et al. 2016) with its target, and the observation adversary.
"""

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.dqn.policies import DQNPolicy, QNetwork
from torch import nn
from torch.nn import functional as F

from sb3_robust.common.checks import check_bool, check_critic_policy_kwargs, check_int_sequence


def check_robust_dqn_policy_kwargs(name: str, value: Any) -> dict[str, Any]:
    """
    ``policy_kwargs`` of RobustDQN: SB3's (:func:`~sb3_robust.common.checks.check_critic_policy_kwargs`), a bool
    ``dueling`` and a list of positive layer widths ``adversary_net_arch``, where given.

    :param name: parameter name (``policy_kwargs``)
    :param value: the policy keyword arguments
    :return: the mapping as a dict (empty for ``None``)
    :raises TypeError: for a value of the wrong kind
    :raises ValueError: for a layer width below 1
    """
    policy_kwargs = check_critic_policy_kwargs(name, value)
    if "dueling" in policy_kwargs:
        check_bool(f"{name}['dueling']", policy_kwargs["dueling"])
    if policy_kwargs.get("adversary_net_arch") is not None:
        check_int_sequence(f"{name}['adversary_net_arch']", policy_kwargs["adversary_net_arch"], 1, min_length=0)
    return policy_kwargs


class DuelingQNetwork(QNetwork):
    """
    Dueling Q-network: a shared trunk, then a state-value head V(s) and an advantage head A(s, a), combined as
    Q(s, a) = V(s) + A(s, a) − mean_a′ A(s, a′) (Wang et al., "Dueling Network Architectures for Deep
    Reinforcement Learning", ICML 2016, eq. 9).

    The trunk is ``net_arch`` (the hidden layers of SB3's QNetwork); the two heads are linear layers on its last
    hidden layer (the paper's two fully connected streams reduced to their output layers), computed as one
    ``Linear(d, 1 + n_actions)`` (row 0: V, rows 1..n: A) followed by the fixed aggregation matrix
    ``[1 | I − 1/n]``, which maps (V, A) to V + A − mean A in one matrix product.

    :param observation_space: Observation space
    :param action_space: Action space
    :param features_extractor: the features extractor
    :param features_dim: its number of features
    :param net_arch: the hidden layers of the shared trunk
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    """

    #: the aggregation matrix [1 | I − 1/n] (a buffer, not saved), shape (n_actions, 1 + n_actions)
    aggregation: th.Tensor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor, features_dim, net_arch, activation_fn, normalize_images
        )
        # Replace SB3's single stream by the trunk and the two heads
        self.q_net = nn.Sequential(*create_mlp(self.features_dim, -1, self.net_arch, self.activation_fn))
        trunk_dim = self.net_arch[-1] if len(self.net_arch) > 0 else self.features_dim
        n_actions = int(self.action_space.n)
        # V(s) and A(s, ·) in one layer: output column 0 is V, columns 1..n are A
        self.value_advantage = nn.Linear(trunk_dim, 1 + n_actions)
        # Q = V + A − mean A as a matrix: Q_a = Σ_j M[a, j]·(V, A)_j with M = [1 | I − 1/n], shape (n, 1 + n)
        aggregation = th.cat([th.ones(n_actions, 1), th.eye(n_actions) - 1.0 / n_actions], dim=1)
        self.register_buffer("aggregation", aggregation, persistent=False)

    def value_and_advantage(self, obs: PyTorchObs) -> th.Tensor:
        """
        The two streams before their aggregation.

        :param obs: Observation
        :return: (V(s), A(s, ·)) side by side, shape (B, 1 + n_actions)
        """
        return self.value_advantage(self.q_net(self.extract_features(obs, self.features_extractor)))

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """
        Predict the Q-values.

        :param obs: Observation
        :return: Q(s, ·) = V(s) + A(s, ·) − mean_a A(s, a), shape (B, n_actions)
        """
        # (B, 1 + n) @ M^T → (B, n)
        return F.linear(self.value_and_advantage(obs), self.aggregation)


class ObservationAdversary(BasePolicy):
    """
    The observation adversary's direction network u(s) ∈ (−1, 1)^d (tanh output), one entry per observation
    entry; RobustDQN plays the perturbation w(s) = ε_w · u(s), so ‖w(s)‖∞ ≤ ε_w by construction.

    :param observation_space: Observation space (a non-image ``Box``)
    :param action_space: the protagonist's action space (unused; kept for SB3's ``BasePolicy``)
    :param features_extractor: the adversary's own features extractor
    :param features_dim: its number of features
    :param net_arch: the hidden layers
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not (observations are not images here)
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Space,
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        net_arch: list[int],
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.features_dim = features_dim
        obs_dim = int(np.prod(observation_space.shape))
        self.mu = nn.Sequential(*create_mlp(features_dim, obs_dim, net_arch, activation_fn, squash_output=True))

    def forward(self, obs: th.Tensor) -> th.Tensor:
        """
        The direction of the perturbation.

        :param obs: observations, shape ``(B, *obs_shape)``
        :return: u(s) ∈ (−1, 1), shape ``(B, *obs_shape)``
        """
        direction = self.mu(self.extract_features(obs, self.features_extractor))  # (B, obs_dim)
        return direction.reshape(obs.shape)

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self(observation)  # type: ignore[arg-type]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                features_extractor=self.features_extractor,
            )
        )
        return data


class RobustDQNPolicy(DQNPolicy):
    """
    Policy of RobustDQN: a (dueling) Q-network and its target, as SB3's DQNPolicy, and optionally the observation
    adversary with its own optimizer.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant); the adversary's optimizer starts at it too
        (RobustDQN sets its own rate at every update)
    :param net_arch: The hidden layers of the Q-network (the dueling trunk)
    :param activation_fn: Activation function
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default (also the adversary's)
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    :param dueling: use the dueling head Q = V + A − mean A (True, the paper) or SB3's plain Q-network (False)
    :param adversary: build the observation adversary (RobustDQN sets this from ``adversary_budget``)
    :param adversary_net_arch: hidden layers of the adversary (``None``: the Q-network's ``net_arch``, or
        [64, 64] when that is empty)
    """

    q_net: QNetwork
    q_net_target: QNetwork

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        dueling: bool = True,
        adversary: bool = False,
        adversary_net_arch: list[int] | None = None,
    ) -> None:
        self.dueling = dueling
        self.has_adversary = adversary
        self.adversary_net_arch = adversary_net_arch
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        self.adversary: ObservationAdversary | None = None
        if self.has_adversary:
            if not isinstance(self.observation_space, spaces.Box) or is_image_space(self.observation_space):
                raise TypeError(
                    "the observation adversary perturbs flat Box observations (adversary_budget > 0), got "
                    f"observation_space={self.observation_space}"
                )
            self.adversary = self.make_adversary()
            self.adversary.optimizer = self.optimizer_class(  # type: ignore[call-arg]
                self.adversary.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
            )

    def make_q_net(self) -> QNetwork:
        """
        A Q-network with its own features extractor: dueling (``dueling=True``) or SB3's ``QNetwork``.

        :return: the network
        """
        if not self.dueling:
            return super().make_q_net()
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return DuelingQNetwork(**net_args).to(self.device)

    def make_adversary(self) -> ObservationAdversary:
        """
        The observation adversary, with its own features extractor.

        :return: the network
        """
        net_arch = self.adversary_net_arch
        if net_arch is None:
            net_arch = list(self.net_arch) if len(self.net_arch) > 0 else [64, 64]
        net_args = self._update_features_extractor(
            {**self.net_args, "net_arch": net_arch}, features_extractor=self.make_features_extractor()
        )
        return ObservationAdversary(**net_args).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(dueling=self.dueling, adversary=self.has_adversary, adversary_net_arch=self.adversary_net_arch)
        return data

    def set_training_mode(self, mode: bool) -> None:
        """
        Put the Q-network and the adversary in training or evaluation mode (the target stays in evaluation mode).

        :param mode: if true, set to training mode, else set to evaluation mode
        """
        super().set_training_mode(mode)
        if self.adversary is not None:
            self.adversary.set_training_mode(mode)


MlpPolicy = RobustDQNPolicy


class CnnPolicy(RobustDQNPolicy):
    """
    RobustDQN policy for image observations (NatureCNN features; the adversary needs flat observations).

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The hidden layers of the Q-network (the dueling trunk)
    :param activation_fn: Activation function
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    :param dueling: use the dueling head (True) or SB3's plain Q-network (False)
    :param adversary: build the observation adversary (refused for images)
    :param adversary_net_arch: hidden layers of the adversary
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        dueling: bool = True,
        adversary: bool = False,
        adversary_net_arch: list[int] | None = None,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
            dueling,
            adversary,
            adversary_net_arch,
        )


class MultiInputPolicy(RobustDQNPolicy):
    """
    RobustDQN policy for Dict observations (HER); the adversary needs flat observations.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The hidden layers of the Q-network (the dueling trunk)
    :param activation_fn: Activation function
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    :param dueling: use the dueling head (True) or SB3's plain Q-network (False)
    :param adversary: build the observation adversary (refused for Dict observations)
    :param adversary_net_arch: hidden layers of the adversary
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        dueling: bool = True,
        adversary: bool = False,
        adversary_net_arch: list[int] | None = None,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
            dueling,
            adversary,
            adversary_net_arch,
        )


__all__ = [
    "CnnPolicy",
    "DuelingQNetwork",
    "MlpPolicy",
    "MultiInputPolicy",
    "ObservationAdversary",
    "RobustDQNPolicy",
    "check_robust_dqn_policy_kwargs",
]
