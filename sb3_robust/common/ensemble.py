"""
An ensemble of K deterministic actors evaluated in one batched forward pass, and the TD3 policy built on it.

Shared by :class:`~sb3_robust.GamidTD3` (a Gaussian mixture of K deterministic actors) and
:class:`~sb3_robust.AEAP` (an adaptive ensemble whose actors are pruned). The actors keep their own parameters
(one ``nn.Sequential`` μ_k each, as SB3's TD3 actor ``mu``), so that one Adam optimizer over all of them updates only
the actors that received a gradient and pruning never deletes modules: a pruned actor is switched off in the
saved ``active`` mask buffer, the state_dict keys stay stable and the survivors keep their Adam state.
The forward pass stacks the actors' weights layer by layer and applies each layer to all actors at once with a
batched matrix product (``torch.baddbmm``): one kernel per layer whatever K is.
"""

from typing import Any, cast

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy, ContinuousCritic
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.td3.policies import TD3Policy
from torch import nn

from sb3_robust.common.checks import check_int
from sb3_robust.common.utils import resolve_activation_fn


class ActorEnsemble(BasePolicy):
    """
    K deterministic actors μ_1..μ_K (SB3's TD3 actor architecture each) on one shared features extractor.

    ``forward`` returns all actors' actions as one ``(B, K, action_dim)`` tensor, computed with one batched
    matrix product per layer; ``forward_actor`` runs one actor alone (exactly SB3's TD3 actor computation).
    Actor k's network ``mu[k]`` is built k-th, by the same ``create_mlp`` call as SB3's TD3 actor ``mu``, so that
    for a given seed actor 0 starts from TD3's initial actor weights.

    :param observation_space: Observation space
    :param action_space: Action space
    :param net_arch: Network architecture of each actor
    :param features_extractor: Network to extract features, shared by the actors
        (a CNN when using images, a nn.Flatten() layer otherwise)
    :param features_dim: Number of features
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not,
         dividing by 255.0 (True by default)
    :param n_actors: Number of actors K (>= 1)
    """

    #: Boolean mask of the actors still in the ensemble (a buffer: saved in the state_dict), shape (K,)
    active: th.Tensor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: nn.Module,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_actors: int = 1,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=True,
        )
        self.net_arch = net_arch
        self.features_dim = features_dim
        self.activation_fn = activation_fn
        self.n_actors = check_int("n_actors", n_actors, 1)
        action_dim = get_action_dim(self.action_space)
        # μ_1..μ_K, one network each
        self.mu = nn.ModuleList(
            nn.Sequential(*create_mlp(features_dim, action_dim, net_arch, activation_fn, squash_output=True))
            for _ in range(self.n_actors)
        )
        self.register_buffer("active", th.ones(self.n_actors, dtype=th.bool))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                features_extractor=self.features_extractor,
                n_actors=self.n_actors,
            )
        )
        return data

    def _load_from_state_dict(
        self,
        state_dict: dict[str, Any],
        prefix: str,
        local_metadata: dict[str, Any],
        strict: bool,
        missing_keys: list[str],
        unexpected_keys: list[str],
        error_msgs: list[str],
    ) -> None:
        # A model saved before the networks were named ``mu`` has them under ``members.``: read those keys as ``mu.``
        # (nn.Module.load_state_dict hands this dict on to the children, which then find the renamed keys);
        # tests/test_ensemble.py::test_a_model_saved_with_the_former_names_loads fails if that stops holding
        old = f"{prefix}members."
        for key in [key for key in state_dict if key.startswith(old)]:
            state_dict[f"{prefix}mu.{key[len(old) :]}"] = state_dict.pop(key)
        super()._load_from_state_dict(state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys, error_msgs)

    @property
    def active_indices(self) -> th.Tensor:
        """The indices of the active actors, shape (n_active,)."""
        return th.nonzero(self.active, as_tuple=False).flatten()

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """
        All actors' actions μ_1(s)..μ_K(s) (inactive actors included: mask them with ``active``).

        :param obs: observation batch (preprocessed)
        :return: actions in [-1, 1], shape (B, K, action_dim)
        """
        features = self.extract_features(obs, self.features_extractor)  # (B, features_dim)
        if self.n_actors == 1:
            return self.mu[0](features).unsqueeze(1)  # (B, 1, action_dim)
        hidden = features.unsqueeze(0).expand(self.n_actors, -1, -1)  # (K, B, features_dim)
        networks = [cast(nn.Sequential, mu_k) for mu_k in self.mu]  # μ_1..μ_K
        for depth, layer in enumerate(networks[0]):
            if isinstance(layer, nn.Linear):
                # The layer's weights of all actors, stacked: (K, out, in) and (K, 1, out)
                linears = [cast(nn.Linear, mu_k[depth]) for mu_k in networks]
                weight = th.stack([linear.weight for linear in linears])
                bias = th.stack([linear.bias for linear in linears]).unsqueeze(1)
                hidden = th.baddbmm(bias, hidden, weight.transpose(1, 2))  # (K, B, out)
            else:
                hidden = layer(hidden)  # element-wise activation (ReLU, ..., the final Tanh)
        return hidden.transpose(0, 1)  # (B, K, action_dim)

    def forward_actor(self, obs: PyTorchObs, index: int) -> th.Tensor:
        """
        One actor's action μ_index(s): only that actor's parameters (and the features extractor's) get gradients.

        :param obs: observation batch (preprocessed)
        :param index: the actor, in ``[0, K)``
        :return: actions in [-1, 1], shape (B, action_dim)
        """
        features = self.extract_features(obs, self.features_extractor)
        return self.mu[index](features)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # Without a critic the ensemble has no greedy choice: the first active actor (the policy selects by Q)
        return self.forward_actor(observation, int(self.active_indices[0]))


def ensemble_q_values(critic: ContinuousCritic, obs: PyTorchObs, actions: th.Tensor, first_only: bool = False) -> th.Tensor:
    """
    Q-values of K candidate actions per state in one critic pass over the B·K (state, action) pairs.

    The critic's features are extracted once per state and repeated K times, with the gradient rules of
    ``ContinuousCritic.forward`` / ``q1_forward`` (stable_baselines3/common/policies.py, SB3 2.x): the features
    learn from the critic loss only when they are not shared with the actor, and never from ``q1_forward``
    (the actor loss). tests/test_ensemble.py::test_ensemble_q_values_match_the_critic fails if upstream changes.

    :param critic: SB3's (twin) critic
    :param obs: observation batch (preprocessed), B states
    :param actions: candidate actions, shape (B, K, action_dim)
    :param first_only: if True, only the first critic Q_1, as ``q1_forward`` (the actor loss)
    :return: Q-values, shape (B, K, n_critics), or (B, K, 1) with ``first_only``
    """
    batch_size, n_candidates, action_dim = actions.shape
    features_learn = th.is_grad_enabled() and not first_only and not critic.share_features_extractor
    with th.set_grad_enabled(features_learn):
        features = critic.extract_features(obs, critic.features_extractor)  # (B, features_dim)
    features = features.repeat_interleave(n_candidates, dim=0)  # (B·K, features_dim), state-major
    q_input = th.cat([features, actions.reshape(batch_size * n_candidates, action_dim)], dim=1)  # (B·K, F + A)
    networks = critic.q_networks[:1] if first_only else critic.q_networks
    q_values = th.cat([q_net(q_input) for q_net in networks], dim=1)  # (B·K, n_critics)
    return q_values.reshape(batch_size, n_candidates, -1)  # (B, K, n_critics)


def mean_pairwise_distance(actions: th.Tensor) -> th.Tensor:
    """
    Mean over states and actor pairs i < j of ‖μ_i(s) − μ_j(s)‖₂ (the ensemble's diversity).

    :param actions: shape (B, K, action_dim)
    :return: a scalar tensor, 0 for K = 1
    """
    n_actors = actions.shape[1]
    if n_actors < 2:
        return actions.new_zeros(())
    distances = th.cdist(actions, actions)  # (B, K, K)
    upper = th.triu_indices(n_actors, n_actors, offset=1, device=actions.device)
    return distances[:, upper[0], upper[1]].mean()


class EnsembleTD3Policy(TD3Policy):
    """
    TD3's actor-critic with an ensemble of ``n_actors`` deterministic actors (and their targets) in place of the
    actor: twin critics, one :class:`ActorEnsemble` with one optimizer, and a target for each.

    The actor ensemble is built first and the critic after it, as in
    :class:`~stable_baselines3.td3.policies.TD3Policy`: with ``n_actors=1`` and a given seed, the initial weights
    are TD3's. ``predict(deterministic=True)`` is greedy: the active actor with the highest min_k Q_k(s, μ_i(s)),
    state by state; the algorithm sets the behaviour (``deterministic=False``) with ``random_actor_prob`` and
    ``acting_actors``.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The specification of the policy and value networks (each actor of the ensemble uses the actor's).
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
    :param n_critics: Number of critic networks to create.
    :param share_features_extractor: Whether to share or not the features extractor
        between the actor and the critic (this saves computation time)
    :param n_actors: Number of actors K in the ensemble (>= 1)
    """

    actor: ActorEnsemble  # type: ignore[assignment]
    actor_target: ActorEnsemble  # type: ignore[assignment]
    #: Behaviour (``deterministic=False``) only, set by the algorithm: with this probability a uniformly drawn
    #: active actor acts instead of the greedy one (GamidTD3's ε); not a constructor argument
    random_actor_prob: float = 0.0
    #: Behaviour only, set by the algorithm: the actor acting in each env, shape (n_envs,) (AEAP); None: greedy
    acting_actors: th.Tensor | None = None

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
        n_critics: int = 2,
        share_features_extractor: bool = False,
        n_actors: int = 1,
    ):
        # Before TD3Policy.__init__, which builds the networks
        self.n_actors = check_int("n_actors", n_actors, 1)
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

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_actors=self.n_actors)
        return data

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> ActorEnsemble:  # type: ignore[override]
        """
        Build an :class:`ActorEnsemble` of ``n_actors`` actors (TD3Policy._build calls it for the actor and its target).

        :param features_extractor: a features extractor to share, or None for a new one
        :return: the ensemble, on the policy's device
        """
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return ActorEnsemble(**actor_kwargs, n_actors=self.n_actors).to(self.device)

    def actor_values(self, obs: PyTorchObs, actions: th.Tensor, critic: ContinuousCritic | None = None) -> th.Tensor:
        """
        q_i(s) = min_k Q_k(s, μ_i(s)) for every actor, inactive actors at −inf (never selected).

        :param obs: observation batch (preprocessed)
        :param actions: the actors' actions, shape (B, K, action_dim)
        :param critic: the critic to use (default: the online critic)
        :return: shape (B, K)
        """
        critic = self.critic if critic is None else critic
        values = ensemble_q_values(critic, obs, actions).min(dim=2).values  # (B, K), min over the twin critics
        return values.masked_fill(~self.actor.active, -th.inf)  # (B, K), the mask broadcasts over B

    def greedy_actors(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """
        argmax_i min_k Q_k(s, μ_i(s)) over the active actors, state by state.

        :param obs: observation batch (preprocessed)
        :param actions: the actors' actions, shape (B, K, action_dim)
        :return: actor indices, shape (B,)
        """
        if self.n_actors == 1:
            return th.zeros(actions.shape[0], dtype=th.long, device=actions.device)
        return self.actor_values(obs, actions).argmax(dim=1)

    def random_actors(self, n_states: int) -> th.Tensor:
        """
        Actors drawn uniformly from the active set, one per state (torch's generator: seeded with the model).

        :param n_states: number of states B
        :return: actor indices, shape (B,)
        """
        active = self.actor.active_indices
        return active[th.randint(len(active), (n_states,), device=active.device)]

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # Called by BasePolicy.predict, which OffPolicyAlgorithm._sample_action calls with deterministic=False.
        # 1. Behaviour actor set by the algorithm (AEAP's acting actor, one per env): that actor's action
        acting = self.acting_actors
        if not deterministic and acting is not None and len(acting) == self._batch_size(observation):
            if bool((acting == acting[0]).all()):
                return self.actor.forward_actor(observation, int(acting[0]))  # (B, action_dim): one actor's cost
            return select_actors(self.actor(observation), acting)
        # 2. Greedy: argmax_i min_k Q_k(s, μ_i(s)) (evaluation, and GamidTD3's behaviour)
        actions = self.actor(observation)  # (B, K, action_dim)
        chosen = self.greedy_actors(observation, actions)  # (B,)
        # 3. With probability random_actor_prob a uniformly drawn active actor instead (GamidTD3's ε)
        if not deterministic and self.random_actor_prob > 0.0 and self.n_actors > 1:
            explore = th.rand(chosen.shape, device=chosen.device) < self.random_actor_prob  # (B,)
            chosen = th.where(explore, self.random_actors(len(chosen)), chosen)
        return select_actors(actions, chosen)

    @staticmethod
    def _batch_size(observation: PyTorchObs) -> int:
        if isinstance(observation, dict):
            return len(next(iter(observation.values())))
        return len(observation)


def select_actors(actions: th.Tensor, indices: th.Tensor) -> th.Tensor:
    """
    Pick one actor's action per state.

    :param actions: shape (B, K, action_dim)
    :param indices: actor per state, shape (B,)
    :return: shape (B, action_dim)
    """
    index = indices.view(-1, 1, 1).expand(-1, 1, actions.shape[2])  # (B, 1, action_dim)
    return actions.gather(1, index).squeeze(1)


class EnsembleCnnPolicy(EnsembleTD3Policy):
    """
    :class:`EnsembleTD3Policy` with SB3's NatureCNN features extractor (image observations).

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param kwargs: the other :class:`EnsembleTD3Policy` arguments
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Box, lr_schedule: Schedule, **kwargs: Any):
        kwargs.setdefault("features_extractor_class", NatureCNN)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)


class EnsembleMultiInputPolicy(EnsembleTD3Policy):
    """
    :class:`EnsembleTD3Policy` for Dict observation spaces (goal-conditioned tasks with HER).

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param kwargs: the other :class:`EnsembleTD3Policy` arguments
    """

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Box, lr_schedule: Schedule, **kwargs: Any):
        kwargs.setdefault("features_extractor_class", CombinedExtractor)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)


__all__ = [
    "ActorEnsemble",
    "EnsembleCnnPolicy",
    "EnsembleMultiInputPolicy",
    "EnsembleTD3Policy",
    "ensemble_q_values",
    "mean_pairwise_distance",
    "select_actors",
]
