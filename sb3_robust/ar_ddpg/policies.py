"""Policies for ActionRobustDDPG: SB3's TD3 actor-critic plus an adversary with its own target and optimizer."""

from typing import Any, cast

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, FlattenExtractor, NatureCNN
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.td3.policies import Actor, TD3Policy
from torch import nn

from sb3_robust.common.checks import check_bool, check_choice, check_float
from sb3_robust.common.utils import resolve_activation_fn

#: ``weight_init`` schemes: PyTorch's default init of ``nn.Linear`` (SB3's), or the original ActionRobustRL code's
#: (network.py): hidden weights drawn from N(0, 0.02), each network's output weights from U(-3e-3, 3e-3), the biases
#: left at PyTorch's default
WEIGHT_INITS = ("default", "tessler")


def _tessler_init(network: nn.Module) -> None:
    """The original code's init on one MLP: N(0, 0.02) hidden weights, U(±3e-3) output weights."""
    linears = [module for module in network.modules() if isinstance(module, nn.Linear)]
    for layer in linears[:-1]:
        nn.init.normal_(layer.weight, 0.0, 0.02)
    nn.init.uniform_(linears[-1].weight, -3e-3, 3e-3)


def _with_layer_norm(network: nn.Sequential) -> nn.Sequential:
    """The same MLP with an ``nn.LayerNorm`` after each hidden ``nn.Linear``, before its activation."""
    linears = [module for module in network if isinstance(module, nn.Linear)]
    layers: list[nn.Module] = []
    for module in network:
        layers.append(module)
        if isinstance(module, nn.Linear) and module is not linears[-1]:
            layers.append(nn.LayerNorm(module.out_features))
    return nn.Sequential(*layers)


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
    :param critic_layer_norm: an ``nn.LayerNorm`` after each hidden layer of the critics, before the activation (the
        original ActionRobustRL code's critic); the actor and the adversary have none
    :param critic_weight_decay: the critics' optimizer's ``weight_decay`` (L2; the original code's 1e-2), over
        ``optimizer_kwargs``; the actor's and the adversary's optimizers keep ``optimizer_kwargs``
    :param weight_init: ``"default"`` (PyTorch's, as SB3) or ``"tessler"`` (the original code's: hidden weights
        N(0, 0.02), output weights U(±3e-3), for the actor, the adversary and the critics)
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
        critic_layer_norm: bool = False,
        critic_weight_decay: float = 0.0,
        weight_init: str = "default",
    ):
        # read by make_actor, make_critic and _build, which TD3Policy.__init__ calls
        self.critic_layer_norm = check_bool("critic_layer_norm", critic_layer_norm)
        self.critic_weight_decay = check_float("critic_weight_decay", critic_weight_decay, 0.0)
        self.weight_init = check_choice("weight_init", weight_init, WEIGHT_INITS)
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
        if self.critic_weight_decay > 0:  # the critics' own L2 (TD3Policy gives every optimizer optimizer_kwargs)
            self.critic.optimizer = self.optimizer_class(
                self.critic.parameters(),
                lr=lr_schedule(1),  # type: ignore[call-arg]
                **{**self.optimizer_kwargs, "weight_decay": self.critic_weight_decay},
            )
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

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Actor:
        """
        TD3Policy's actor (also the adversary's architecture), with the ``weight_init`` scheme.

        :param features_extractor: a features extractor to share (None: a new one)
        :return: the actor
        """
        actor = super().make_actor(features_extractor)
        if self.weight_init == "tessler":
            _tessler_init(actor.mu)
        return actor

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        """
        TD3Policy's critics, with ``critic_layer_norm`` and the ``weight_init`` scheme.

        :param features_extractor: a features extractor to share (None: a new one)
        :return: the critics
        """
        critic = super().make_critic(features_extractor)
        for index, q_net in enumerate(critic.q_networks):
            if self.critic_layer_norm:
                q_net = _with_layer_norm(cast(nn.Sequential, q_net))  # create_mlp's Sequential (ContinuousCritic)
                critic.q_networks[index] = q_net
                critic.add_module(f"qf{index}", q_net)  # replaces the registered one: state-dict keys stay qf<i>.*
            if self.weight_init == "tessler":
                _tessler_init(q_net)
        return critic

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            critic_layer_norm=self.critic_layer_norm,
            critic_weight_decay=self.critic_weight_decay,
            weight_init=self.weight_init,
        )
        return data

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
