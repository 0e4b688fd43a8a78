"""
The policy of CVaRReinforce: SB3's ActorCriticPolicy with its actor only (a policy gradient with no critic).
"""

from collections.abc import Sequence
from typing import Any, cast

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    MlpExtractor,
    NatureCNN,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_robust.common.checks import check_float_sequence


class ReinforcePolicy(ActorCriticPolicy):
    """
    Stochastic policy π_θ(a|s) for episodic policy gradients: SB3's ``ActorCriticPolicy`` (Categorical for
    Discrete actions, a diagonal Gaussian with state-independent log std for Box) without its value network, which a
    likelihood-ratio method such as REINFORCE does not use.

    The features extractor, the policy MLP (``net_arch``, a list of layer sizes), the action head and their
    (orthogonal) initialisation are ActorCriticPolicy's; ``value_net`` is ``None`` and the optimizer holds only the
    actor's parameters.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The sizes of the policy network's hidden layers (None: [64, 64]; [] for a CNN)
    :param activation_fn: Activation function
    :param ortho_init: Whether to use or not orthogonal initialization
    :param log_std_init: Initial value for the log standard deviation (Box actions)
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    :param action_bias_init: Initial bias of the action head, one number per logit (Discrete actions) or per action
        dimension (the Gaussian's mean, Box actions), set after the (orthogonal) initialisation; None keeps it at 0.
        A prior on the first policy: e.g. a goal bias, the warm start of the Random Barrier report's experiment
    """

    value_net: None  # type: ignore[assignment]

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        log_std_init: float = 0.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        action_bias_init: Sequence[float] | None = None,
    ):
        if action_bias_init is not None:
            action_bias_init = check_float_sequence("action_bias_init", action_bias_init)
        self.action_bias_init = None if action_bias_init is None else [float(value) for value in action_bias_init]
        if net_arch is not None and not (isinstance(net_arch, (list, tuple)) and all(isinstance(n, int) for n in net_arch)):
            raise TypeError(f"net_arch must be a list of layer sizes (the policy has no value network), got {net_arch!r}")
        if net_arch is None:
            net_arch = [] if features_extractor_class == NatureCNN else [64, 64]
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=list(net_arch),
            activation_fn=activation_fn,
            ortho_init=ortho_init,
            log_std_init=log_std_init,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            share_features_extractor=True,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )

    def _build_mlp_extractor(self) -> None:
        # the actor's layers only: MlpExtractor's value branch is empty (identity, no parameters)
        layers = cast(list[int], self.net_arch)  # a list here (__init__), never SB3's dict(pi=..., vf=...)
        self.mlp_extractor = MlpExtractor(
            self.features_dim, net_arch=dict(pi=layers, vf=[]), activation_fn=self.activation_fn, device=self.device
        )

    def _build(self, lr_schedule: Schedule) -> None:
        # ActorCriticPolicy._build (SB3 2.x) builds mlp_extractor, action_net (+ log_std), value_net, the orthogonal
        # init and the optimizer; we drop value_net and rebuild the optimizer over what is left
        # (tests/test_cvar_reinforce.py::test_policy_has_no_value_network)
        super()._build(lr_schedule)
        self.value_net = None  # type: ignore[assignment]
        if self.action_bias_init is not None:
            head = cast(nn.Linear, self.action_net)
            if len(self.action_bias_init) != head.out_features:
                raise ValueError(
                    f"action_bias_init must have {head.out_features} entries (one per action output), "
                    f"got {self.action_bias_init!r}"
                )
            with th.no_grad():
                head.bias.copy_(th.as_tensor(self.action_bias_init, dtype=head.bias.dtype))
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        for key in ("use_sde", "squash_output", "full_std", "use_expln"):
            data.pop(key, None)
        data["action_bias_init"] = self.action_bias_init
        return data

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> th.Tensor:  # type: ignore[override]
        """
        Sample (or take the mode of) π_θ(·|s).

        :param obs: Observation
        :param deterministic: Whether to sample or use deterministic actions
        :return: the actions
        """
        return self._predict(obs, deterministic=deterministic)

    def log_prob(self, obs: PyTorchObs, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        """
        ``log π_θ(a|s)`` and the entropy of ``π_θ(·|s)``, with gradients.

        :param obs: Observations, batch first
        :param actions: The actions taken, batch first
        :return: log-probabilities, shape (B,), and entropies, shape (B,) (None where SB3 has no closed form)
        """
        distribution = self.get_distribution(obs)
        return distribution.log_prob(actions), distribution.entropy()

    def evaluate_actions(self, obs: PyTorchObs, actions: th.Tensor) -> Any:
        """
        ActorCriticPolicy's (value, log-probability, entropy): not available here.

        :param obs: Observations
        :param actions: Actions
        :raises NotImplementedError: the policy has no value network (use :meth:`log_prob`)
        """
        raise NotImplementedError(f"{type(self).__name__} has no value network: use log_prob(obs, actions)")

    def predict_values(self, obs: PyTorchObs) -> th.Tensor:
        """
        ActorCriticPolicy's value estimate: not available here.

        :param obs: Observations
        :raises NotImplementedError: the policy has no value network
        """
        raise NotImplementedError(f"{type(self).__name__} has no value network")


class ReinforceCnnPolicy(ReinforcePolicy):
    """
    :class:`ReinforcePolicy` with SB3's NatureCNN features extractor (image observations).

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The sizes of the policy network's hidden layers after the CNN (None: none)
    :param activation_fn: Activation function
    :param ortho_init: Whether to use or not orthogonal initialization
    :param log_std_init: Initial value for the log standard deviation (Box actions)
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        log_std_init: float = 0.0,
        features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ):
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            ortho_init,
            log_std_init,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
        )


class ReinforceMultiInputPolicy(ReinforcePolicy):
    """
    :class:`ReinforcePolicy` for Dict observations (SB3's CombinedExtractor).

    :param observation_space: Observation space (a Dict)
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The sizes of the policy network's hidden layers (None: [64, 64])
    :param activation_fn: Activation function
    :param ortho_init: Whether to use or not orthogonal initialization
    :param log_std_init: Initial value for the log standard deviation (Box actions)
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        log_std_init: float = 0.0,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ):
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            ortho_init,
            log_std_init,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
        )


MlpPolicy = ReinforcePolicy
CnnPolicy = ReinforceCnnPolicy
MultiInputPolicy = ReinforceMultiInputPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy", "ReinforceCnnPolicy", "ReinforceMultiInputPolicy", "ReinforcePolicy"]
