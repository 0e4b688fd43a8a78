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

from sb3_robust.common.losses import barron_loss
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
    settings["lr"] = first.param_groups[0]["lr"]  # the current rate (a model may have set it after construction)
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
        self.lr_schedule = models[0].lr_schedule
        self.device = models[0].device

    @staticmethod
    def _optimizer(model: BaseAlgorithm, optimizer_path: str) -> th.optim.Optimizer:
        """The model's optimizer at ``optimizer_path``, a dotted attribute path on its policy."""
        owner: Any = model.policy
        for name in optimizer_path.split("."):
            owner = getattr(owner, name)
        return owner

    def set_learning_rates(self, progress_remaining: float) -> float:
        """
        SB3's ``_update_learning_rate``: every optimizer at the learning-rate schedule's value.

        :param progress_remaining: from 1 (start) to 0 (end of training)
        :return: the learning rate set (logged as ``train/learning_rate``)
        """
        learning_rate = float(self.lr_schedule(progress_remaining))
        for optimizer in self.optimizers.values():
            for group in optimizer.param_groups:
                group["lr"] = learning_rate
        return learning_rate

    def behaviour(self, observations: np.ndarray, scaled_actions: np.ndarray) -> np.ndarray:
        """
        The actions the agents play, from their policies' (noisy, clipped) actions in [-1, 1]; the policy's own
        actions unless the algorithm mixes in another player.

        :param observations: every agent's observation, ``(S, *obs_shape)``
        :param scaled_actions: every agent's action in [-1, 1], ``(S, action_dim)``
        :return: the actions played, ``(S, action_dim)``
        """
        return scaled_actions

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

    #: the network that acts (the actor, or the Q-network of a greedy policy)
    acting_network = "actor"

    def act(self, observations: th.Tensor, agent: int | None = None, exploring: bool = False) -> th.Tensor | np.ndarray:
        """
        The greedy actions of every agent on its own observations (batched, as in training), or of one agent alone
        through its own network (exactly the computation of its exported model's ``predict``).

        :param observations: ``(S, n, *obs_shape)``; with ``agent``, that agent's ``(n, *obs_shape)``
        :param agent: the agent (None: all, stacked)
        :param exploring: whether the action is a training rollout's (RobustDQN acts on perturbed observations there)
        :return: a tensor in [-1, 1] (``(S, n, action_dim)``, or ``(n, action_dim)`` for one agent), or discrete
            actions as an array (``(S, n)`` or ``(n,)``)
        """
        del exploring  # the policy's own action in rollouts and in predict()
        network = self.modules[self.acting_network]
        with th.no_grad():
            if agent is None:
                return self.output_to_action(network(observations, detach=True))
            return self.output_to_action(network.agent_call(agent, observations))

    def output_to_action(self, output: th.Tensor) -> th.Tensor | np.ndarray:
        """
        The action the acting network's output stands for (the actor's output itself).

        :param output: the network's output
        :return: the action
        """
        return output


class TD3Update(StackedUpdate):
    """
    SB3's ``TD3.train`` for one batch (and DDPG's: TD3 with one critic, ``policy_delay=1`` and no target noise).

    :param models: the S single-agent models (weights, optimizers and settings are read from them)
    """

    networks: tuple[tuple[str, bool, str | None], ...] = (
        ("critic", True, "critic.optimizer"),
        ("critic_target", False, None),
        ("actor", True, "actor.optimizer"),
        ("actor_target", False, None),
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
        self.n_updates += 1
        losses = {"critic_loss": self.critic_step(batch, self.target_q(batch, generators))}
        if self.n_updates % self.policy_delay == 0:
            # Deterministic policy gradient through Q_1 (the critic's parameters are not trained by this loss)
            losses["actor_loss"] = self.player_step(
                "actor", -self.q1(batch.observations, self.modules["actor"](batch.observations))
            )
            self.update_targets()
        return losses

    def next_q(self, next_observations: th.Tensor, next_actions: th.Tensor) -> th.Tensor:
        """
        The next state's value under the target policy, before the min over critics.

        :param next_observations: s′, ``(S, B, obs_dim)``
        :param next_actions: a′ = μ′(s′) (smoothed), ``(S, B, action_dim)``
        :return: Q′_k(s′, a′) of every target critic, ``(S, B, n_critics)``
        """
        return th.cat(self.modules["critic_target"](next_observations, next_actions), dim=-1)

    def target_q(self, batch: StackedSamples, generators: list[th.Generator]) -> th.Tensor:
        """
        TD3's regression target y = r + γ (1 - d) min_k Q′_k(s′, clip(μ′(s′) + clip(ε))), no gradient.

        :param batch: the agents' batches
        :param generators: one torch generator per agent (the target policy noise ε)
        :return: y, ``(S, B, 1)``
        """
        with th.no_grad():
            next_actions = self.modules["actor_target"](batch.next_observations)
            # Target policy smoothing: each agent's noise from its own generator, drawn as TD3 draws it (DDPG's
            # σ = 0 adds zeros: skipped)
            if self.target_policy_noise > 0:
                noise = th.stack(
                    [
                        actions.clone().normal_(0, self.target_policy_noise, generator=generator)
                        for actions, generator in zip(batch.actions, generators, strict=True)
                    ]
                )
                next_actions = next_actions + noise.clamp(-self.target_noise_clip, self.target_noise_clip)
            # Clipped double Q: min over the critics
            next_q, _ = th.min(self.next_q(batch.next_observations, next_actions.clamp(-1, 1)), dim=-1, keepdim=True)
            return batch.rewards + (1 - batch.dones) * self.gamma * next_q

    def critic_step(self, batch: StackedSamples, target_q: th.Tensor) -> th.Tensor:
        """
        One step of every critic on Σ_k MSE(Q_k(s, a), y), each agent's mean over its own batch.

        :param batch: the agents' batches
        :param target_q: y, ``(S, B, 1)``
        :return: the per-agent losses, ``(S,)``
        """
        current_q = self.modules["critic"](batch.observations, batch.actions)
        critic_loss = th.stack([((q - target_q) ** 2).mean(dim=(1, 2)) for q in current_q]).sum(dim=0)
        self.optimizers["critic"].zero_grad()
        critic_loss.sum().backward()
        self.optimizers["critic"].step()
        return critic_loss.detach()

    def q1(self, observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        Q_1(s, a) per agent, averaged over its batch; gradients reach the actions, not the critic.

        :param observations: s, ``(S, B, obs_dim)``
        :param actions: a, ``(S, B, action_dim)``
        :return: ``(S,)``
        """
        return self.modules["critic"](observations, actions, method="q1_forward", detach=True).mean(dim=(1, 2))

    def player_step(self, name: str, loss: th.Tensor) -> th.Tensor:
        """
        One optimizer step of network ``name`` on the per-agent losses ``loss`` (``(S,)``).

        :param name: ``"actor"`` (or ``"adversary"``)
        :param loss: the per-agent losses
        :return: them, detached
        """
        self.optimizers[name].zero_grad()
        loss.sum().backward()
        self.optimizers[name].step()
        return loss.detach()

    def update_targets(self) -> None:
        """Every trained network's Polyak step towards it (the critic first, as SB3)."""
        for name, trained, _ in self.networks:
            if trained:
                polyak(self.modules[name], self.modules[f"{name}_target"], self.tau)


class ActionRobustUpdate(TD3Update):
    """
    :class:`~sb3_robust.ActionRobustDDPG`'s ``train()`` for one batch (ar_ddpg.py: ``_critic_target``,
    ``_actor_loss``, ``_adversary_loss``): the critic on the joint target policy's value, then one player (N actor
    steps per adversary step), then all three targets.

    :param models: the S single-agent models (weights, optimizers and settings are read from them)
    """

    networks = (
        *TD3Update.networks,
        ("adversary", True, "adversary.optimizer"),
        ("adversary_target", False, None),
    )

    def __init__(self, models: list[BaseAlgorithm]):
        super().__init__(models)
        model: Any = models[0]
        self.alpha = model.alpha
        self.mixture = model.mixture
        self.robust_updates = model.robust_updates
        self.other_player = model.other_player
        self.acting_mixture = model.behaviour == "mixture"
        self.is_adversary_step = model.is_adversary_step  # reads only α, N and flip_schedule, shared by all agents
        self.actor_lr_schedule = model.actor_lr_schedule
        # The PR coin flips: one stream per agent, from its seed
        self.mixture_rngs = [np.random.default_rng([int(model.seed or 0), 0xA11]) for model in models]

    def set_learning_rates(self, progress_remaining: float) -> float:
        learning_rate = super().set_learning_rates(progress_remaining)
        actor_lr = float(self.actor_lr_schedule(progress_remaining))  # the actor and the adversary
        for name in ("actor", "adversary"):
            for group in self.optimizers[name].param_groups:
                group["lr"] = actor_lr
        return learning_rate

    def behaviour(self, observations: np.ndarray, scaled_actions: np.ndarray) -> np.ndarray:
        """
        The joint behaviour policy (ar_ddpg.py ``_sample_action``): PR plays clip(μ̄(s)) with probability α per
        agent, NR plays (1 - α) a + α clip(μ̄(s)); with ``behaviour="actor"`` the actor's own action.

        :param observations: every agent's observation, ``(S, *obs_shape)``
        :param scaled_actions: every agent's (noisy, clipped) actor action in [-1, 1], ``(S, action_dim)``
        :return: the actions played, ``(S, action_dim)``
        """
        if not self.acting_mixture:
            return scaled_actions

        def adversary_actions() -> np.ndarray:
            obs = th.as_tensor(observations, device=self.device).unsqueeze(1)
            with th.no_grad():
                actions = self.modules["adversary"](obs, detach=True)[:, 0].cpu().numpy()
            return np.clip(actions, -1, 1)

        if self.mixture == "probabilistic":
            plays = np.array([rng.random() < self.alpha for rng in self.mixture_rngs])
            if not plays.any():
                return scaled_actions
            return np.where(plays[:, None], adversary_actions(), scaled_actions)
        return (1.0 - self.alpha) * scaled_actions + self.alpha * adversary_actions()

    def next_q(self, next_observations: th.Tensor, next_actions: th.Tensor) -> th.Tensor:
        if not self.robust_updates:  # the reverse ablation: DDPG's target
            return super().next_q(next_observations, next_actions)
        critic_target = self.modules["critic_target"]
        next_adversary = self.modules["adversary_target"](next_observations)  # μ̄′(s′)
        if self.mixture == "probabilistic":
            # PR: (1 − α) Q′(s′, μ′(s′)) + α Q′(s′, μ̄′(s′)), both on one stacked (S, 2B) batch
            batch_size = next_actions.shape[1]
            q = th.cat(
                critic_target(th.cat([next_observations] * 2, dim=1), th.cat([next_actions, next_adversary], dim=1)),
                dim=-1,
            )
            return (1.0 - self.alpha) * q[:, :batch_size] + self.alpha * q[:, batch_size:]
        # NR: Q′(s′, (1 − α) μ′(s′) + α μ̄′(s′))
        return th.cat(
            critic_target(next_observations, (1.0 - self.alpha) * next_actions + self.alpha * next_adversary), dim=-1
        )

    def gradient_step(self, batch: StackedSamples, generators: list[th.Generator]) -> dict[str, th.Tensor]:
        self.n_updates += 1
        # The critic on every step (DDPG's target: no target noise, one critic unless configured)
        losses = {"critic_loss": self.critic_step(batch, self.target_q(batch, generators))}
        obs = batch.observations
        if self.is_adversary_step(self.n_updates):
            adversary = self.modules["adversary"](obs)  # μ̄_φ(s)
            if self.mixture == "probabilistic":  # PR: +α Q(s, μ̄_φ(s))
                loss = self.alpha * self.q1(obs, adversary)
            else:  # NR: +Q(s, (1 − α) μ(s) + α μ̄_φ(s)), the actor without gradient
                with th.no_grad():
                    other = self.modules["actor_target" if self.other_player == "target" else "actor"](obs, detach=True)
                loss = self.q1(obs, (1.0 - self.alpha) * other + self.alpha * adversary)
            losses["adversary_loss"] = self.player_step("adversary", loss)
        else:
            actions = self.modules["actor"](obs)  # μ_θ(s)
            if not self.robust_updates:
                loss = -self.q1(obs, actions)
            elif self.mixture == "probabilistic":  # PR: −(1 − α) Q(s, μ_θ(s))
                loss = -(1.0 - self.alpha) * self.q1(obs, actions)
            else:  # NR: −Q(s, (1 − α) μ_θ(s) + α μ̄(s)), the adversary without gradient
                with th.no_grad():
                    other = self.modules["adversary_target" if self.other_player == "target" else "adversary"](
                        obs, detach=True
                    )
                loss = -self.q1(obs, (1.0 - self.alpha) * actions + self.alpha * other)
            losses["actor_loss"] = self.player_step("actor", loss)
        # All three targets after every gradient step
        self.update_targets()
        return losses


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

    networks: tuple[tuple[str, bool, str | None], ...] = (("q_net", True, "optimizer"), ("q_net_target", False, None))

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

    acting_network = "q_net"

    def output_to_action(self, output: th.Tensor) -> th.Tensor | np.ndarray:
        """
        The greedy action: argmax over the Q-values (``QNetwork._predict``).

        :param output: the Q-values, ``(..., n_actions)``
        :return: the actions, an integer array
        """
        return output.argmax(dim=-1).cpu().numpy()


class RobustDQNUpdate(DQNUpdate):
    """
    :class:`~sb3_robust.RobustDQN`'s ``train()`` for one batch (robust_dqn.py ``_td_loss``, ``_adversary_loss``):
    in a protagonist phase Barron's ρ of the double-DQN TD error on s + w(s) and s′ + w(s′), the adversary frozen; in
    an adversary phase minus the adversary's reward, the protagonist frozen; each player's gradient clipped to its own
    norm per agent. EPOpt's worst-fraction replay (``worst_fraction < 1``) is not stacked.

    :param models: the S single-agent models (weights, optimizers and settings are read from them)
    """

    def __init__(self, models: list[BaseAlgorithm]):
        model: Any = models[0]
        self.adversary_active = model.adversary_active
        if self.adversary_active:
            self.networks = (*DQNUpdate.networks, ("adversary", True, "adversary.optimizer"))
        super().__init__(models)
        self.loss_alpha = model.loss_alpha
        self.loss_scale = model.loss_scale
        self.temperature = model.adversary_temperature
        self.attenuation = model.attenuation
        self.is_adversary_step = model.is_adversary_step  # reads only the phase lengths and the budget
        self.adversary_lr_schedule = model.adversary_lr_schedule
        # ε_w as RobustDQN.perturbation scales it (rounded down to float32)
        budget = np.float32(model.adversary_budget)
        if float(budget) > model.adversary_budget:
            budget = np.nextafter(budget, np.float32(0.0))
        self.budget = float(budget)

    def set_learning_rates(self, progress_remaining: float) -> float:
        learning_rate = super().set_learning_rates(progress_remaining)
        if self.adversary_active:
            for group in self.optimizers["adversary"].param_groups:
                group["lr"] = float(self.adversary_lr_schedule(progress_remaining))
        return learning_rate

    def perturbation(self, observations: th.Tensor, detach: bool = False) -> th.Tensor:
        """
        w(s) = ε_w · u(s) of every agent's adversary on its own observations (zero without an adversary).

        :param observations: ``(S, B, *obs_shape)``
        :param detach: without gradients to the adversary
        :return: w, the shape of ``observations``
        """
        if not self.adversary_active:
            return th.zeros_like(observations, dtype=th.float32)
        return self.budget * self.modules["adversary"](observations, detach=detach)

    def act(self, observations: th.Tensor, agent: int | None = None, exploring: bool = False) -> th.Tensor | np.ndarray:
        if exploring and self.adversary_active and agent is None:
            # rollouts: argmax_a Q(s + w(s), a), the observation the adversary lets the protagonist see
            with th.no_grad():
                observations = observations + self.perturbation(observations, detach=True)
        return super().act(observations, agent)

    def gradient_step(self, batch: StackedSamples, generators: list[th.Generator]) -> dict[str, th.Tensor]:
        self.n_updates += 1
        if self.is_adversary_step(self.n_updates):
            return {"adversary_loss": self._adversary_step(batch.observations)}
        q_net = self.modules["q_net"]
        observations, next_observations = batch.observations, batch.next_observations
        if self.adversary_active:
            with th.no_grad():  # s + w(s), s′ + w(s′) of the frozen adversary, in one forward
                both = th.cat([observations, next_observations], dim=1)
                observations, next_observations = (both + self.perturbation(both, detach=True)).split(
                    observations.shape[1], dim=1
                )
        with th.no_grad():
            # Double DQN: a* = argmax_a Q(s′, a) from the online network, evaluated by the target Q′(s′, a*)
            next_actions = q_net(next_observations, detach=True).argmax(dim=-1, keepdim=True)
            next_q = th.gather(self.modules["q_net_target"](next_observations), dim=-1, index=next_actions)
            target_q = batch.rewards + (1 - batch.dones) * self.gamma * next_q
        current_q = th.gather(q_net(observations), dim=-1, index=batch.actions.long())
        # Barron's ρ of the TD error, each agent's mean over its batch
        loss = barron_loss(current_q - target_q, self.loss_alpha, self.loss_scale).mean(dim=(1, 2))
        self.optimizers["q_net"].zero_grad()
        loss.sum().backward()
        clip_grad_norms(q_net.parameters(), self.max_grad_norm)
        self.optimizers["q_net"].step()
        return {"loss": loss.detach()}

    def _adversary_step(self, observations: th.Tensor) -> th.Tensor:
        """The adversary's step: minus r₂ = −(Σ_a softmax(Q(s + w, ·)/T)_a Q(s, a) + γ_H² wᵀw), per agent."""
        q_net = self.modules["q_net"]
        perturbation = self.perturbation(observations)  # w(s), with gradients to the adversary
        with th.no_grad():
            true_q = q_net(observations, detach=True)  # Q(s, ·)
        seen_q = q_net(observations + perturbation, detach=True)  # Q(s + w, ·): gradients reach w only
        choice = nn.functional.softmax(seen_q / self.temperature, dim=-1)
        protagonist_value = (choice * true_q).sum(dim=-1)  # (S, B)
        disturbance = self.attenuation**2 * perturbation.flatten(2).pow(2).sum(dim=-1)  # γ_H² wᵀw, (S, B)
        loss = (protagonist_value + disturbance).mean(dim=1)  # −r₂, averaged over the batch
        self.optimizers["adversary"].zero_grad()
        loss.sum().backward()
        clip_grad_norms(self.modules["adversary"].parameters(), self.max_grad_norm)
        self.optimizers["adversary"].step()
        return loss.detach()
