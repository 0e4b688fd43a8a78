"""
The gradient steps of the supported algorithms for S agents at once, each a line-by-line transcription of the
single-agent ``train()`` it stands for (SB3's td3.py, dqn.py) onto :class:`~sb3_robust.multiseed.stacked.StackedModule`
networks: agent i's step from given weights and its own batch is the single-agent step (tests/test_multiseed.py).
Losses are per agent, shape ``(S,)``; their sum is back-propagated, so agent i's parameters receive the gradient of
agent i's loss alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from torch import nn

from sb3_robust.multiseed.buffer import StackedSamples
from sb3_robust.multiseed.stacked import StackedModule


def polyak(online: StackedModule, target: StackedModule, tau: float) -> None:
    """
    SB3's ``polyak_update`` (θ' ← (1 - τ) θ' + τ θ, the same two element-wise operations) on the stacked tensors.

    :param online: the trained networks θ
    :param target: their targets θ'
    :param tau: τ
    """
    with th.no_grad():
        targets = target.parameters()
        th._foreach_mul_(targets, 1 - tau)
        th._foreach_add_(targets, online.parameters(), alpha=tau)


def stacked_optimizer(optimizers: list[th.optim.Optimizer], stacked: StackedModule) -> th.optim.Optimizer:
    """
    One optimizer of the agents' class and settings over the stacked parameters, with the agents' states stacked
    (a loaded model keeps its Adam moments). Only element-wise optimizers are S independent ones.

    :param optimizers: the agents' own optimizers (same class and settings)
    :param stacked: the stacked parameters they are to train
    :return: the optimizer

    :raises TypeError: for an optimizer whose update couples elements (LBFGS, ...)
    """
    first = optimizers[0]
    if not isinstance(first, ELEMENTWISE_OPTIMIZERS):
        raise TypeError(
            f"optimizer_class: {type(first).__name__} is not element-wise, so one optimizer over stacked parameters "
            f"would couple the agents; use one of {', '.join(cls.__name__ for cls in ELEMENTWISE_OPTIMIZERS)}"
        )
    settings = dict(first.defaults)
    if settings.get("fused") is None and settings.get("foreach") is None and isinstance(first, th.optim.Adam | th.optim.AdamW):
        # A few large stacked tensors: Adam's fused kernel (the same update, element by element) is several times
        # faster than its per-tensor loop on these sizes
        settings["fused"] = True
    elif settings.get("foreach") is None and "foreach" in settings:
        settings["foreach"] = True
    optimizer = type(first)(stacked.parameters(), **settings)
    per_agent = [
        [optimizer_i.state.get(param) for param in optimizer_i.param_groups[0]["params"]] for optimizer_i in optimizers
    ]
    for index, param in enumerate(stacked.parameters()):
        states: list[dict[str, Any]] = [state for agent in per_agent if (state := agent[index])]
        if len(states) < len(optimizers):  # a fresh model: no state yet
            continue
        stacked_state = {key: th.stack([state[key] for state in states]) for key in states[0] if key != "step"}
        if "step" in states[0]:  # one count for all (the agents step together); the fused kernel wants it on the device
            step = states[0]["step"].clone()
            stacked_state["step"] = step.to(param.device) if settings.get("fused") else step
        optimizer.state[param] = stacked_state
    return optimizer


def export_optimizer(optimizer: th.optim.Optimizer, stacked: StackedModule, index: int, target: th.optim.Optimizer) -> None:
    """
    Agent ``index``'s slice of a stacked optimizer's state into its own model's optimizer (same settings).

    :param optimizer: the stacked optimizer
    :param stacked: the parameters it trains
    :param index: the agent
    :param target: the agent's own optimizer, over its own parameters in the same order
    """
    target.param_groups[0]["lr"] = optimizer.param_groups[0]["lr"]
    cpu_step = not (target.defaults.get("fused") or target.defaults.get("capturable"))
    for param, target_param in zip(stacked.parameters(), target.param_groups[0]["params"], strict=True):
        state: dict[str, Any] = optimizer.state.get(param, {})
        if not state:
            continue
        exported = {key: value[index].detach().clone() for key, value in state.items() if key != "step"}
        if "step" in state:  # PyTorch's per-tensor Adam keeps its step count on the CPU
            exported["step"] = state["step"].detach().clone().cpu() if cpu_step else state["step"].detach().clone()
        target.state[target_param] = exported


ELEMENTWISE_OPTIMIZERS: tuple[type[th.optim.Optimizer], ...] = (
    th.optim.Adam,
    th.optim.AdamW,
    th.optim.SGD,
    th.optim.RMSprop,
    th.optim.Adagrad,
)


class StackedUpdate:
    """
    The stacked networks and optimizers of one algorithm, and its gradient step; subclasses name the networks.

    :param models: the S single-agent models (weights, optimizers and settings are read from them)
    """

    #: (the network's attribute on the policy, whether it is trained, the path of its optimizer on the policy)
    networks: tuple[tuple[str, bool, str | None], ...] = ()

    def __init__(self, models: list[BaseAlgorithm]):
        self.modules: dict[str, StackedModule] = {}
        self.optimizers: dict[str, th.optim.Optimizer] = {}
        for name, trained, optimizer_name in self.networks:
            self.modules[name] = StackedModule([getattr(model.policy, name) for model in models], requires_grad=trained)
            if optimizer_name is not None:
                own = [self._optimizer(model, optimizer_name) for model in models]
                self.optimizers[name] = stacked_optimizer(own, self.modules[name])
        self.n_updates = models[0]._n_updates

    @staticmethod
    def _optimizer(model: BaseAlgorithm, optimizer_path: str) -> th.optim.Optimizer:
        """The model's optimizer at ``optimizer_path``, a dotted attribute path on its policy."""
        owner: Any = model.policy
        for name in optimizer_path.split("."):
            owner = getattr(owner, name)
        return owner

    def set_learning_rate(self, learning_rate: float) -> None:
        """
        SB3's ``update_learning_rate`` on every optimizer.

        :param learning_rate: the schedule's value now
        """
        for optimizer in self.optimizers.values():
            for group in optimizer.param_groups:
                group["lr"] = learning_rate

    def export(self, index: int, model: BaseAlgorithm) -> None:
        """
        Agent ``index``'s networks, optimizer states and update count into ``model``.

        :param index: the agent
        :param model: its single-agent model
        """
        with th.no_grad():
            for name, stacked in self.modules.items():
                getattr(model.policy, name).load_state_dict(stacked.agent(index))
        for name, _, optimizer_name in self.networks:
            if optimizer_name is not None:
                export_optimizer(self.optimizers[name], self.modules[name], index, self._optimizer(model, optimizer_name))
        model._n_updates = self.n_updates

    def gradient_step(self, batch: StackedSamples, generators: list[th.Generator]) -> dict[str, th.Tensor]:
        """
        One gradient step of every agent on its own batch.

        :param batch: the agents' batches, stacked
        :param generators: one torch generator per agent (TD3's target noise)
        :return: the per-agent losses, ``(S,)`` each
        """
        raise NotImplementedError

    def act(self, observations: th.Tensor) -> th.Tensor | np.ndarray:
        """
        Every agent's greedy action for its own observations.

        :param observations: ``(S, n, *obs_shape)``
        :return: a tensor in [-1, 1], ``(S, n, action_dim)``, or discrete actions ``(S, n)``
        """
        raise NotImplementedError


class TD3Update(StackedUpdate):
    """
    SB3's ``TD3.train`` for one batch (and DDPG's: TD3 with one critic, ``policy_delay=1`` and no target noise).

    :param models: the S single-agent models (weights, optimizers and settings are read from them)
    """

    networks = (
        ("actor", True, "actor.optimizer"),
        ("actor_target", False, None),
        ("critic", True, "critic.optimizer"),
        ("critic_target", False, None),
    )

    def __init__(self, models: list[BaseAlgorithm]):
        super().__init__(models)
        model: Any = models[0]
        self.gamma = model.gamma
        self.tau = model.tau
        self.policy_delay = model.policy_delay
        self.target_policy_noise = model.target_policy_noise
        self.target_noise_clip = model.target_noise_clip

    def gradient_step(self, batch: StackedSamples, generators: list[th.Generator]) -> dict[str, th.Tensor]:
        actor, critic = self.modules["actor"], self.modules["critic"]
        self.n_updates += 1
        with th.no_grad():
            # Target policy smoothing: each agent's noise from its own generator, drawn as TD3 draws it (DDPG's
            # σ = 0 adds zeros: skipped)
            next_actions = self.modules["actor_target"](batch.next_observations)
            if self.target_policy_noise > 0:
                noise = th.stack(
                    [
                        actions.clone().normal_(0, self.target_policy_noise, generator=generator)
                        for actions, generator in zip(batch.actions, generators, strict=True)
                    ]
                )
                next_actions = next_actions + noise.clamp(-self.target_noise_clip, self.target_noise_clip)
            next_actions = next_actions.clamp(-1, 1)
            # Clipped double Q: min over the critics, (S, B, 1)
            next_q = th.cat(self.modules["critic_target"](batch.next_observations, next_actions), dim=-1)
            next_q, _ = th.min(next_q, dim=-1, keepdim=True)
            target_q = batch.rewards + (1 - batch.dones) * self.gamma * next_q
        # Each critic's mean squared TD error over the agent's batch, summed over the critics: (S,)
        current_q = critic(batch.observations, batch.actions)
        critic_loss = sum(((q - target_q) ** 2).mean(dim=(1, 2)) for q in current_q)
        assert isinstance(critic_loss, th.Tensor)
        self.optimizers["critic"].zero_grad()
        critic_loss.sum().backward()
        self.optimizers["critic"].step()
        losses = {"critic_loss": critic_loss.detach()}
        if self.n_updates % self.policy_delay == 0:
            # Deterministic policy gradient through Q_1 (the critic's parameters are not trained by this loss)
            q_actor = critic(batch.observations, actor(batch.observations), method="q1_forward", detach=True)
            actor_loss = -q_actor.mean(dim=(1, 2))
            self.optimizers["actor"].zero_grad()
            actor_loss.sum().backward()
            self.optimizers["actor"].step()
            polyak(critic, self.modules["critic_target"], self.tau)
            polyak(actor, self.modules["actor_target"], self.tau)
            losses["actor_loss"] = actor_loss.detach()
        return losses

    def act(self, observations: th.Tensor) -> th.Tensor:
        """
        Every agent's deterministic action in [-1, 1] for its own observations.

        :param observations: ``(S, n, *obs_shape)``
        :return: ``(S, n, action_dim)``
        """
        with th.no_grad():
            return self.modules["actor"](observations, detach=True)


def clip_grad_norms(parameters: list[th.Tensor], max_norm: float) -> th.Tensor:
    """
    ``torch.nn.utils.clip_grad_norm_`` for each agent on its own slice: agent i's gradients scaled by
    ``min(1, max_norm / (‖g_i‖ + 1e-6))``, ‖g_i‖ the 2-norm over all of agent i's gradients.

    :param parameters: the stacked parameters (their ``grad`` is scaled in place)
    :param max_norm: the largest norm kept

    :return: every agent's gradient norm before clipping, ``(S,)``
    """
    grads = [param.grad for param in parameters if param.grad is not None]
    norms = th.stack([grad.flatten(1).norm(2, dim=1) for grad in grads]).norm(2, dim=0)
    coef = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for grad in grads:
        grad.mul_(coef.reshape(-1, *([1] * (grad.dim() - 1))))
    return norms


class DQNUpdate(StackedUpdate):
    """
    SB3's ``DQN.train`` for one batch: the TD target of the target network, the Huber loss, per-agent clipping.

    :param models: the S single-agent models (weights, optimizers and settings are read from them)
    """

    networks = (("q_net", True, "optimizer"), ("q_net_target", False, None))

    def __init__(self, models: list[BaseAlgorithm]):
        super().__init__(models)
        model: Any = models[0]
        self.gamma = model.gamma
        self.tau = model.tau
        self.max_grad_norm = model.max_grad_norm

    def gradient_step(self, batch: StackedSamples, generators: list[th.Generator]) -> dict[str, th.Tensor]:
        q_net = self.modules["q_net"]
        self.n_updates += 1
        with th.no_grad():
            next_q, _ = self.modules["q_net_target"](batch.next_observations).max(dim=-1, keepdim=True)
            target_q = batch.rewards + (1 - batch.dones) * self.gamma * next_q
        current_q = th.gather(q_net(batch.observations), dim=-1, index=batch.actions.long())
        loss = nn.functional.smooth_l1_loss(current_q, target_q, reduction="none").mean(dim=(1, 2))
        self.optimizers["q_net"].zero_grad()
        loss.sum().backward()
        clip_grad_norms(q_net.parameters(), self.max_grad_norm)
        self.optimizers["q_net"].step()
        return {"loss": loss.detach()}

    def update_target(self) -> None:
        """The target network's Polyak step (DQN's ``_on_step`` every ``target_update_interval`` steps)."""
        polyak(self.modules["q_net"], self.modules["q_net_target"], self.tau)

    def act(self, observations: th.Tensor) -> np.ndarray:
        """
        Every agent's greedy action for its own observations.

        :param observations: ``(S, n, *obs_shape)``
        :return: ``(S, n)``
        """
        with th.no_grad():
            return self.modules["q_net"](observations, detach=True).argmax(dim=-1).cpu().numpy()
