"""
S copies of one network, their parameters stacked along a leading axis and evaluated in one vectorised call.

:class:`StackedModule` holds the parameters and buffers of S modules of one architecture as ``(S, ...)`` tensors
(``torch.func.stack_module_state``) and runs the module's own ``forward`` (or another of its methods) on all S at
once with ``torch.func.vmap`` over ``torch.func.functional_call``: agent i's output is the module's computation with
agent i's parameters on agent i's inputs, and a loss summed over the agents gives each agent the gradient of its own
loss. One optimizer over the stacked tensors is then S independent optimizers when it is element-wise (Adam, AdamW,
SGD, RMSprop: every state entry and every update of an element depends on that element alone).

SB3's MLP networks on flat observations (the TD3/DDPG ``Actor`` and ``ContinuousCritic``, DQN's ``QNetwork``, each
with a ``FlattenExtractor``) take a faster path with the same arithmetic: each ``nn.Linear`` of agent i becomes slice
i of one ``torch.baddbmm`` (bias + x Wᵀ, :class:`StackedLinear`), equal to agent i's ``F.linear`` to rounding,
without vmap's per-call cost (tests/test_multiseed.py checks both paths against the modules).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import torch as th
from torch import nn
from torch.func import functional_call, stack_module_state, vmap


class _Method(nn.Module):
    """Calls one method of a module as ``forward``, so that ``functional_call`` can run it (e.g. ``q1_forward``)."""

    def __init__(self, module: nn.Module, method: str):
        super().__init__()
        self.module = module
        self.method = method

    def forward(self, *args: Any) -> Any:
        return getattr(self.module, self.method)(*args)


#: Layers without parameters that act element-wise, so that they apply to a stacked (S, B, n) tensor as they are
ELEMENTWISE_LAYERS = (
    nn.ReLU,
    nn.Tanh,
    nn.LeakyReLU,
    nn.ELU,
    nn.SELU,
    nn.GELU,
    nn.SiLU,
    nn.Sigmoid,
    nn.Softplus,
    nn.Identity,
)
Plan = list[tuple[str, Any]]


def sequential_plan(sequential: nn.Module, prefix: str) -> Plan | None:
    """
    The steps of an ``nn.Sequential`` of ``nn.Linear`` and element-wise layers.

    :param sequential: the module
    :param prefix: its parameters' prefix in the state dict of the network that holds it (``"mu."``)
    :return: ``("linear", prefix of the layer)`` and ``("apply", layer)`` steps; None for any other module
    """
    if not isinstance(sequential, nn.Sequential):
        return None
    plan: Plan = []
    for name, layer in sequential.named_children():
        if isinstance(layer, nn.Linear):
            plan.append(("linear", f"{prefix}{name}."))
        elif isinstance(layer, ELEMENTWISE_LAYERS):
            plan.append(("apply", layer))
        else:
            return None
    return plan


#: Weights of at least this many entries per agent (128 × 128) use :class:`StackedLinear`'s backward
LARGE_LAYER = 128 * 128


class StackedLinear(th.autograd.Function):
    """
    ``nn.Linear`` of S agents at once, y_i = x_i W_iᵀ + b_i, as one ``torch.baddbmm``, with the backward pass of
    ``F.linear`` written out (∂x = g W, ∂W = gᵀ x, ∂b = Σ_batch g): autograd's own backward of a product with
    ``W.mT`` returns ∂W transposed, and copying it back into W's layout costs as much as a product on large layers.
    """

    @staticmethod
    def forward(ctx: Any, x: th.Tensor, weight: th.Tensor, bias: th.Tensor | None) -> th.Tensor:
        """
        y = bias + x Wᵀ for every agent.

        :param ctx: autograd's context
        :param x: the inputs, ``(S, B, in)``
        :param weight: the weights, ``(S, out, in)``
        :param bias: the biases, ``(S, out)``, or None
        :return: y, ``(S, B, out)``
        """
        ctx.save_for_backward(x, weight)
        ctx.has_bias = bias is not None
        return th.bmm(x, weight.mT) if bias is None else th.baddbmm(bias.unsqueeze(1), x, weight.mT)

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> tuple[th.Tensor | None, ...]:
        """
        The gradients of ``F.linear``, per agent.

        :param ctx: autograd's context
        :param grad: ∂L/∂y, ``(S, B, out)``
        :return: ∂L/∂x, ∂L/∂W (in W's layout), ∂L/∂b (None where not needed)
        """
        x, weight = ctx.saved_tensors
        grad_x = th.bmm(grad, weight) if ctx.needs_input_grad[0] else None
        grad_weight = th.bmm(grad.mT, x) if ctx.needs_input_grad[1] else None  # (S, out, in): W's own layout
        grad_bias = grad.sum(dim=1) if ctx.has_bias and ctx.needs_input_grad[2] else None
        return grad_x, grad_weight, grad_bias


def run_plan(plan: Plan, params: dict[str, th.Tensor], x: th.Tensor) -> th.Tensor:
    """
    A stacked MLP: agent i's ``x[i]`` through agent i's layers; each Linear is one batched product.

    :param plan: the steps (:func:`sequential_plan`)
    :param params: the stacked parameters, ``(S, ...)`` each
    :param x: the inputs, ``(S, B, n)``
    :return: the outputs, ``(S, B, m)``
    """
    for kind, item in plan:
        if kind != "linear":
            x = item(x)
            continue
        weight, bias = params[item + "weight"], params.get(item + "bias")
        if weight.shape[1] * weight.shape[2] >= LARGE_LAYER:
            x = StackedLinear.apply(x, weight, bias)
        else:  # small layers: autograd's own backward (a Python backward costs more than the copy it saves)
            x = th.bmm(x, weight.mT) if bias is None else th.baddbmm(bias.unsqueeze(1), x, weight.mT)
    return x


def _flat_features(module: nn.Module, obs: th.Tensor) -> th.Tensor:
    """``extract_features`` of a ``FlattenExtractor`` on a Box observation, stacked: (S, B, ...) → (S, B, n)."""
    return obs.float().flatten(2)


def fast_methods(module: nn.Module) -> dict[str, Callable[..., Any]] | None:
    """
    The methods of SB3's MLP actor, critic and Q-network, and of RobustDQN's dueling Q-network and observation
    adversary, as stacked computations. Each mirrors the module's own code: td3/policies.py ``Actor.forward``,
    common/policies.py ``ContinuousCritic.forward``/``q1_forward``, dqn/policies.py ``QNetwork.forward``,
    robust_dqn/policies.py ``DuelingQNetwork.forward`` and ``ObservationAdversary.forward``.

    :param module: the network (its architecture is read, not its tensors)
    :return: method name → function of (stacked parameters, stacked inputs); None for other modules, which take the
        vmap path
    """
    from stable_baselines3.common.policies import ContinuousCritic
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from stable_baselines3.dqn.policies import QNetwork
    from stable_baselines3.td3.policies import Actor

    if not isinstance(getattr(module, "features_extractor", None), FlattenExtractor):
        return None
    # Exact classes: a subclass (a dueling Q-network, ...) may compute something else, and takes the vmap path
    if type(module) is Actor:
        plan = sequential_plan(module.mu, "mu.")
        if plan is None:
            return None
        return {"forward": lambda params, obs: run_plan(plan, params, _flat_features(module, obs))}
    if type(module) is QNetwork:
        plan = sequential_plan(module.q_net, "q_net.")
        if plan is None:
            return None
        return {"forward": lambda params, obs: run_plan(plan, params, _flat_features(module, obs))}
    from sb3_robust.robust_dqn.policies import DuelingQNetwork, ObservationAdversary

    if type(module) is ObservationAdversary:  # robust_dqn/policies.py: u(s) = mu(features), the observation's shape
        plan = sequential_plan(module.mu, "mu.")
        if plan is None:
            return None
        return {"forward": lambda params, obs: run_plan(plan, params, _flat_features(module, obs)).reshape(obs.shape)}
    if type(module) is DuelingQNetwork:  # the trunk, the (V, A) layer, then Q = (V, A) Mᵀ with M = [1 | I − 1/n]
        trunk = sequential_plan(module.q_net, "q_net.")
        if trunk is None:
            return None
        n_actions = int(module.action_space.n)  # type: ignore[attr-defined]
        aggregation = th.cat([th.ones(n_actions, 1), th.eye(n_actions) - 1.0 / n_actions], dim=1)

        def dueling(params: dict[str, th.Tensor], obs: th.Tensor) -> th.Tensor:
            hidden = run_plan(trunk, params, _flat_features(module, obs))
            streams = StackedLinear.apply(hidden, params["value_advantage.weight"], params["value_advantage.bias"])
            return th.nn.functional.linear(streams, aggregation.to(streams.device))

        return {"forward": dueling}
    if type(module) is ContinuousCritic:
        plans = [sequential_plan(q_net, f"qf{index}.") for index, q_net in enumerate(module.q_networks)]
        if any(plan is None for plan in plans):
            return None

        def forward(params: dict[str, th.Tensor], obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
            q_input = th.cat([_flat_features(module, obs), actions], dim=-1)
            return tuple(run_plan(plan, params, q_input) for plan in plans)  # type: ignore[arg-type]

        def q1_forward(params: dict[str, th.Tensor], obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
            return run_plan(plans[0], params, th.cat([_flat_features(module, obs), actions], dim=-1))  # type: ignore[arg-type]

        return {"forward": forward, "q1_forward": q1_forward}
    return None


class StackedModule:
    """
    The parameters and buffers of S modules of one architecture, stacked along a leading axis of size S.

    :param modules: the S modules (same class and shapes); their tensors are copied, the modules are not changed
    :param requires_grad: whether the stacked parameters are trained (leaf tensors with gradients) or a target copy
    """

    def __init__(self, modules: list[nn.Module], requires_grad: bool = True):
        if not modules:
            raise ValueError("modules: need at least one module to stack")
        params, buffers = stack_module_state(modules)  # type: ignore[arg-type]
        self.params: dict[str, th.Tensor] = {
            name: tensor.detach().requires_grad_(requires_grad) for name, tensor in params.items()
        }
        self.buffers: dict[str, th.Tensor] = buffers
        # The architecture without tensors of its own: functional_call supplies every parameter and buffer
        self.template = copy.deepcopy(modules[0]).to("meta")
        self.state_keys = list(modules[0].state_dict())  # without non-persistent buffers
        self.n_agents = len(modules)
        self._calls: dict[str, Callable[..., Any]] = {}
        #: SB3's MLP networks: their methods as batched products (None: every call goes through vmap)
        self.fast = fast_methods(self.template)

    def parameters(self) -> list[th.Tensor]:
        """The stacked parameters, in the modules' ``parameters()`` order."""
        return list(self.params.values())

    def _call(self, method: str) -> Callable[..., Any]:
        if method not in self._calls:
            module: nn.Module = self.template if method == "forward" else _Method(self.template, method)
            prefix = "" if method == "forward" else "module."

            def single(params: dict[str, th.Tensor], buffers: dict[str, th.Tensor], *args: Any) -> Any:
                tensors = {prefix + name: tensor for name, tensor in {**params, **buffers}.items()}
                return functional_call(module, tensors, args)

            self._calls[method] = vmap(single)
        return self._calls[method]

    def __call__(self, *args: th.Tensor, method: str = "forward", detach: bool = False) -> Any:
        """
        Run the module's ``method`` for every agent: each argument is stacked along its first axis (agent i's input
        at index i), and so is every output.

        :param args: the inputs, each of shape ``(S, ...)``
        :param method: the module's method to run (``"forward"``, ``"q1_forward"``, ...)
        :param detach: use the parameters without their gradients (a loss that must not train this module)
        :return: the outputs, stacked
        """
        params = {name: tensor.detach() for name, tensor in self.params.items()} if detach else self.params
        if self.fast is not None:
            return self.fast[method](params, *args)
        return self._call(method)(params, self.buffers, *args)

    def vmap_call(self, *args: th.Tensor, method: str = "forward") -> Any:
        """
        The module's own ``method`` under vmap (the general path; the fast path's reference in the tests).

        :param args: the inputs, each of shape ``(S, ...)``
        :param method: the module's method to run
        :return: the outputs, stacked
        """
        return self._call(method)(self.params, self.buffers, *args)

    def agent_call(self, index: int, *args: th.Tensor, method: str = "forward") -> Any:
        """
        The module's own ``method`` with agent ``index``'s tensors, on unstacked inputs: the computation of agent
        ``index``'s exported module, bit for bit.

        :param index: the agent
        :param args: its inputs (no agent axis)
        :param method: the module's method to run
        :return: its outputs
        """
        module: nn.Module = self.template if method == "forward" else _Method(self.template, method)
        prefix = "" if method == "forward" else "module."
        tensors = {prefix + name: tensor[index] for name, tensor in {**self.params, **self.buffers}.items()}
        return functional_call(module, tensors, args)

    def agent(self, index: int) -> dict[str, th.Tensor]:
        """
        Agent ``index``'s parameters and buffers, as a state dict of the module.

        :param index: the agent
        :return: copies of its tensors
        """
        tensors = {**self.params, **self.buffers}
        return {name: tensors[name][index].detach().clone() for name in self.state_keys}

    def load_agent(self, index: int, module: nn.Module) -> None:
        """
        Copy one module's parameters and buffers into agent ``index``'s slot.

        :param index: the agent
        :param module: a module of the same architecture
        """
        state = module.state_dict()
        tensors = {**self.params, **self.buffers}
        with th.no_grad():
            for name in self.state_keys:
                tensors[name][index].copy_(state[name])
