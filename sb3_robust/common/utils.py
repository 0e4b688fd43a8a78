"""Small helpers shared by the algorithms (argument checks, name → class maps for YAML configs)."""

from typing import Any, ClassVar

from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.vec_env import VecEnv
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


def check_choice(name: str, value: Any, choices: tuple[Any, ...]) -> None:
    """
    Raise a ``ValueError`` naming ``name`` unless ``value`` is one of ``choices``.

    :param name: parameter name, used in the message
    :param value: the value given
    :param choices: the allowed values
    """
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")


def check_range(name: str, value: Any, low: float, high: float, *, integer: bool = False) -> None:
    """
    Raise a ``TypeError``/``ValueError`` naming ``name`` unless ``low <= value <= high`` (and an int if ``integer``).

    :param name: parameter name, used in the message
    :param value: the value given
    :param low: lowest allowed value (inclusive)
    :param high: highest allowed value (inclusive)
    :param integer: whether the value must be an integer
    """
    kinds: tuple[type, ...] = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise TypeError(f"{name} must be {'an int' if integer else 'a number'}, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {value!r}")


class SpaceCheckMixin:
    """
    Mixin for SB3 algorithms: an unsupported action space raises a ``TypeError`` (SB3 itself only asserts,
    which ``python -O`` removes), both when the model is built and when a saved one is loaded with a new env.

    Classes using it set ``_supported_action_space_types``.
    """

    _supported_action_space_types: ClassVar[tuple[type[spaces.Space], ...]] = (spaces.Box,)

    @classmethod
    def _wrap_env(cls, env: GymEnv, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:
        action_space = env.action_space
        if not isinstance(action_space, cls._supported_action_space_types):
            names = ", ".join(space.__name__ for space in cls._supported_action_space_types)
            raise TypeError(f"{cls.__name__} supports action spaces of type {names} only, got env.action_space={action_space}")
        return BaseAlgorithm._wrap_env(env, verbose, monitor_wrapper)
