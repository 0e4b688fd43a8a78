"""Name → class maps for YAML configs (activation functions by name, so no config needs eval of strings)."""

from torch import nn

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


__all__ = ["ACTIVATION_FNS", "resolve_activation_fn"]
