"""Name → class maps for YAML configs (activation functions by name, so no config needs eval of strings), and the
replay buffer SB3 picks, picked again after ``load()``."""

from typing import Any

from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer, ReplayBuffer
from torch import nn

#: The replay buffers SB3's OffPolicyAlgorithm._setup_model picks when ``replay_buffer_class`` is None
AUTO_REPLAY_BUFFERS = (ReplayBuffer, DictReplayBuffer, NStepReplayBuffer)

#: Activation functions by name, so YAML configs can say ``activation_fn: relu`` without eval of strings.
ACTIVATION_FNS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "elu": nn.ELU,
    "leaky_relu": nn.LeakyReLU,
    "gelu": nn.GELU,
    "silu": nn.SiLU,
    "selu": nn.SELU,
}


def resolve_activation_fn(activation_fn: type[nn.Module] | str) -> type[nn.Module]:
    """
    Map an activation-function name (case-insensitive, e.g. ``"relu"`` or ``"ReLU"``) to its ``torch.nn`` class.

    :param activation_fn: a ``torch.nn.Module`` subclass (returned unchanged) or one of :data:`ACTIVATION_FNS`
    :return: the activation class
    :raises ValueError: for an unknown name
    :raises TypeError: for anything else
    """
    if isinstance(activation_fn, str):
        key = activation_fn.lower()
        if key not in ACTIVATION_FNS:
            raise ValueError(f"activation_fn must be one of {sorted(ACTIVATION_FNS)}, got {activation_fn!r}")
        return ACTIVATION_FNS[key]
    if isinstance(activation_fn, type) and issubclass(activation_fn, nn.Module):
        return activation_fn
    raise TypeError(f"activation_fn must be a torch.nn.Module class or its name, got {activation_fn!r}")


def reselect_replay_buffer(model: Any) -> None:
    """
    Let SB3 choose the replay buffer again from the model's current ``n_steps`` and ``gamma`` where it chose it
    (``replay_buffer_class=None``): SB3 saves the class it picked, and for n-step returns the ``n_steps`` and
    ``gamma`` it gave the buffer, so without this ``load(path, n_steps=3)`` or ``load(path, gamma=0.9)`` would keep
    the saved buffer's (1-step, or the old n and γ: SB3 only warns that ``n_steps`` is ignored).

    :param model: an off-policy model, before ``OffPolicyAlgorithm._setup_model`` builds its buffer; its
        ``_auto_replay_buffer`` says whether the buffer was chosen by SB3 (models saved without it: assumed when
        the class is one SB3 picks)
    """
    if getattr(model, "_auto_replay_buffer", True) and model.replay_buffer_class in AUTO_REPLAY_BUFFERS:
        model.replay_buffer_class = None
        # a copy: SB3 keeps (and updates) the caller's dict itself
        model.replay_buffer_kwargs = {
            key: value for key, value in model.replay_buffer_kwargs.items() if key not in ("n_steps", "gamma")
        }


__all__ = ["ACTIVATION_FNS", "AUTO_REPLAY_BUFFERS", "reselect_replay_buffer", "resolve_activation_fn"]
