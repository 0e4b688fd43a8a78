"""
The one set of argument checks of sb3_robust: algorithms, wrappers, envs, the evaluator and the CLI use these.

Every check raises a ``TypeError`` (wrong kind of value) or a ``ValueError`` (right kind, wrong value) whose message
names the parameter and shows the value given (``"alpha must be in [0, 1], got 1.5"``), and returns the value
converted to a plain Python type. Numpy scalars are numbers (``np.float32(0.1)`` is a float, ``np.int64(3)`` an
int); booleans are not numbers; strings are not sequences of numbers (``"12"`` is not ``(1, 2)``).
Never ``assert``: ``python -O`` removes asserts.
"""

from __future__ import annotations

import inspect
import math
import numbers
import os
import tempfile
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from gymnasium import spaces

if TYPE_CHECKING:
    from stable_baselines3.common.type_aliases import GymEnv
    from stable_baselines3.common.vec_env import VecEnv


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def _number(bound: float) -> str:
    return str(bound) if isinstance(bound, int) else f"{bound:g}"


def _interval(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    left = "(" if low_open or low is None else "["
    right = ")" if high_open or high is None else "]"
    low_text = "-inf" if low is None else _number(low)
    high_text = "inf" if high is None else _number(high)
    return f"{left}{low_text}, {high_text}{right}"


def _check_bounds(
    name: str, value: float, low: float | None, high: float | None, low_open: bool, high_open: bool, shown: Any
) -> None:
    too_low = low is not None and (value <= low if low_open else value < low)
    too_high = high is not None and (value >= high if high_open else value > high)
    if too_low or too_high:
        raise ValueError(f"{name} must be in {_interval(low, high, low_open, high_open)}, got {shown!r}")


def check_bool(name: str, value: Any) -> bool:
    """
    A boolean (Python or numpy).

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the value as a Python ``bool``
    :raises TypeError: for anything else (``0``, ``1`` and ``"yes"`` included)
    """
    if not _is_bool(value):
        raise TypeError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def check_int(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """
    An integer (Python or numpy, not a bool) in ``[low, high]``.

    :param name: parameter name, used in the message
    :param value: the value given
    :param low: smallest allowed value (``None``: unbounded)
    :param high: largest allowed value (``None``: unbounded)
    :return: the value as a Python ``int``
    :raises TypeError: if the value is not an integer (``2.0`` and ``2.5`` included)
    :raises ValueError: if it is out of bounds
    """
    if _is_bool(value) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int, got {value!r}")
    _check_bounds(name, int(value), low, high, False, False, value)
    return int(value)


def check_float(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """
    A finite real number (Python or numpy, not a bool) in the interval given.

    :param name: parameter name, used in the message
    :param value: the value given
    :param low: lower bound (``None``: unbounded)
    :param high: upper bound (``None``: unbounded)
    :param low_open: exclude ``low`` itself
    :param high_open: exclude ``high`` itself
    :return: the value as a Python ``float``
    :raises TypeError: if the value is not a real number (strings included)
    :raises ValueError: if it is NaN, infinite or out of bounds
    """
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        number = math.inf
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    _check_bounds(name, number, low, high, low_open, high_open, value)
    return number


def check_probability(name: str, value: Any) -> float:
    """
    A probability in ``[0, 1]``.

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the value as a Python ``float``
    :raises TypeError: if the value is not a real number
    :raises ValueError: if it is outside ``[0, 1]`` or NaN
    """
    return check_float(name, value, 0.0, 1.0)


def check_choice(name: str, value: Any, choices: Iterable[Any]) -> Any:
    """
    One of ``choices``.

    :param name: parameter name, used in the message
    :param value: the value given
    :param choices: the allowed values
    :return: the value
    :raises ValueError: if it is not one of them
    """
    choices = tuple(choices)
    try:
        known = bool(value in choices)
    except (TypeError, ValueError):  # an unhashable or incomparable value (a numpy array: ambiguous truth value)
        known = False
    if not known:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value


def check_str(name: str, value: Any) -> str:
    """
    A non-empty string.

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the string
    :raises TypeError: if the value is not a string
    :raises ValueError: if it is empty
    """
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a string, got {value!r}")
    if not value:
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")
    return value


def _as_items(name: str, values: Any, kind: str) -> list[Any]:
    """The elements of an ordered, one-dimensional sequence (a list, a tuple, a range or a 1-D numpy array)."""
    if isinstance(values, np.ndarray):
        if values.ndim != 1:
            raise ValueError(f"{name} must be one-dimensional, got an array of shape {values.shape}")
        return list(values)
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
        # strings are not sequences of numbers; sets have no order; a mapping would give its keys
        raise TypeError(f"{name} must be a sequence (list or tuple) of {kind}, got {values!r}")
    return list(values)


def check_float_sequence(
    name: str,
    values: Any,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    allow_scalar: bool = False,
    unique: bool = False,
    min_length: int = 1,
) -> tuple[float, ...]:
    """
    A sequence of finite real numbers, each in the interval given (a grid of masses, of probabilities, ...).

    :param name: parameter name, used in the message
    :param values: the values given
    :param low: lower bound of every value (``None``: unbounded)
    :param high: upper bound of every value (``None``: unbounded)
    :param low_open: exclude ``low`` itself
    :param high_open: exclude ``high`` itself
    :param allow_scalar: accept a single number as a sequence of one
    :param unique: reject duplicates
    :param min_length: fewest values allowed
    :return: the values as a tuple of Python floats
    :raises TypeError: for a string, a non-iterable, or an element that is not a number
    :raises ValueError: for too few values, duplicates, or a value out of bounds
    """
    if allow_scalar and not _is_bool(values) and isinstance(values, numbers.Real):
        values = [values]
    items = _as_items(name, values, "numbers")
    result = tuple(check_float(f"{name}[{i}]", item, low, high, low_open, high_open) for i, item in enumerate(items))
    if len(result) < min_length:
        raise ValueError(f"{name} must contain at least {min_length} value(s), got {values!r}")
    if unique and len(set(result)) != len(result):
        raise ValueError(f"{name} must not contain duplicates, got {list(result)}")
    return result


def check_int_sequence(
    name: str,
    values: Any,
    low: int | None = None,
    high: int | None = None,
    unique: bool = False,
    min_length: int = 1,
) -> tuple[int, ...]:
    """
    A sequence of integers (indices, seeds), each in ``[low, high]``.

    :param name: parameter name, used in the message
    :param values: the values given
    :param low: smallest allowed value (``None``: unbounded)
    :param high: largest allowed value (``None``: unbounded)
    :param unique: reject duplicates
    :param min_length: fewest values allowed
    :return: the values as a tuple of Python ints
    :raises TypeError: for a string, a non-iterable, or an element that is not an integer (``1.7`` included)
    :raises ValueError: for too few values, duplicates, or a value out of bounds
    """
    items = _as_items(name, values, "ints")
    result = tuple(check_int(f"{name}[{i}]", item, low, high) for i, item in enumerate(items))
    if len(result) < min_length:
        raise ValueError(f"{name} must contain at least {min_length} value(s), got {values!r}")
    if unique and len(set(result)) != len(result):
        raise ValueError(f"{name} must not contain duplicates, got {list(result)}")
    return result


def check_str_sequence(name: str, values: Any, allow_single: bool = False, min_length: int = 1) -> tuple[str, ...]:
    """
    A sequence of non-empty strings (body names, model names).

    :param name: parameter name, used in the message
    :param values: the values given
    :param allow_single: accept one string as a sequence of one
    :param min_length: fewest values allowed (an empty list is usually a mistake: it selects nothing)
    :return: the strings as a tuple
    :raises TypeError: for a non-iterable or an element that is not a string
    :raises ValueError: for too few values or an empty string
    """
    if allow_single and isinstance(values, str):
        values = [values]
    items = _as_items(name, values, "strings")
    result = tuple(check_str(f"{name}[{i}]", item) for i, item in enumerate(items))
    if len(result) < min_length:
        raise ValueError(f"{name} must contain at least {min_length} value(s), got {values!r}")
    return result


def check_interval(
    name: str, value: Any, low: float | None = None, high: float | None = None, low_open: bool = False
) -> tuple[float, float]:
    """
    A pair ``(a, b)`` of finite numbers with ``a <= b``, both in the bounds given (a range to draw from).

    :param name: parameter name, used in the message
    :param value: the value given
    :param low: lower bound of ``a`` (``None``: unbounded)
    :param high: upper bound of ``b`` (``None``: unbounded)
    :param low_open: exclude ``low`` itself
    :return: ``(a, b)`` as Python floats
    :raises TypeError: for a string or anything that is not a pair of numbers
    :raises ValueError: for a pair with ``a > b`` or a bound out of range
    """
    items = _as_items(name, value, "two numbers (low, high)")
    if len(items) != 2:
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}")
    first = check_float(f"{name}[0]", items[0], low, high, low_open)
    second = check_float(f"{name}[1]", items[1], low, high, low_open)
    if first > second:
        raise ValueError(f"{name} must satisfy low <= high, got {value!r}")
    return first, second


def check_mapping(name: str, value: Any, optional: bool = True) -> dict[str, Any]:
    """
    A mapping (``None`` is the empty mapping when ``optional``).

    :param name: parameter name, used in the message
    :param value: the value given
    :param optional: accept ``None``
    :return: a new ``dict``
    :raises TypeError: for anything else
    """
    if value is None and optional:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a mapping{' or None' if optional else ''}, got {value!r}")
    return dict(value)


def check_learning_rate(name: str, value: Any) -> float | Callable[[float], float]:
    """
    A learning rate: a finite number >= 0, or a schedule (a callable of the progress remaining).

    0 freezes the weights: it is the value rl_zoo3's ``enjoy`` and SB3's ``load(custom_objects=...)`` idiom give a
    model loaded for inference only, so it is accepted.

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the value (a float, or the callable unchanged)
    :raises TypeError: for anything else
    :raises ValueError: for a negative, NaN or infinite number
    """
    if callable(value):
        return value
    return check_float(name, value, low=0.0)


def check_seed(name: str, value: Any) -> int | None:
    """
    A seed: ``None`` or an int in ``[0, 2**32)`` (numpy's range).

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the seed as a Python int, or None
    :raises TypeError: for a non-integer
    :raises ValueError: for a negative or too large seed
    """
    if value is None:
        return None
    return check_int(name, value, 0, 2**32 - 1)


def check_train_freq(name: str, value: Any) -> None:
    """
    SB3's ``train_freq``: an int >= 1, or a pair ``(frequency, unit)`` with unit ``"step"`` or ``"episode"``
    (SB3's ``TrainFreq`` after construction or load).

    :param name: parameter name, used in the message
    :param value: the value given
    :raises TypeError: for anything else
    :raises ValueError: for a frequency < 1 or an unknown unit
    """
    if isinstance(value, tuple) and len(value) == 2:
        frequency, unit = value
        unit = getattr(unit, "value", unit)  # SB3's TrainFrequencyUnit enum
        check_int(f"{name}[0]", frequency, 1)
        check_choice(f"{name}[1]", unit, ("step", "episode"))
        return
    if isinstance(value, (list, str)):
        raise TypeError(f"{name} must be an int or a tuple (frequency, unit), got {value!r}")
    check_int(name, value, 1)


def check_train_freq_value(name: str, value: Any) -> int | tuple[int, str]:
    """
    :func:`check_train_freq`, returning the value with plain Python types.

    :param name: parameter name, used in the message
    :param value: the value given
    :return: an int, or a tuple ``(int, "step" | "episode")``
    """
    check_train_freq(name, value)
    if isinstance(value, tuple):
        return int(value[0]), str(getattr(value[1], "value", value[1]))
    return int(value)


#: constructor arguments that SB3 keeps under another attribute name
ATTRIBUTE_NAMES = {"stats_window_size": "_stats_window_size"}


#: A check of one hyperparameter: ``check(name, value)`` returns the value to keep, converted to a plain Python type
#: (SB3 rejects some numpy scalars), or raises a ``TypeError``/``ValueError`` whose message names ``name``
Check = Callable[[str, Any], Any]


def int_at_least(low: int) -> Check:
    """
    :param low: the smallest value allowed
    :return: a :data:`Check` of an int ``>= low``
    """
    return lambda name, value: check_int(name, value, low)


def float_in(low: float | None = None, high: float | None = None, low_open: bool = False, high_open: bool = False) -> Check:
    """
    :param low: lower bound (``None``: unbounded)
    :param high: upper bound (``None``: unbounded)
    :param low_open: exclude ``low`` itself
    :param high_open: exclude ``high`` itself
    :return: a :data:`Check` of a finite number in the interval
    """
    return lambda name, value: check_float(name, value, low, high, low_open, high_open)


def one_of(*choices: Any) -> Check:
    """
    :param choices: the allowed values
    :return: a :data:`Check` that the value is one of ``choices``
    """
    return lambda name, value: check_choice(name, value, choices)


def optional(check: Check) -> Check:
    """
    :param check: the check of a value that is given
    :return: a :data:`Check` that lets ``None`` through and runs ``check`` on anything else
    """
    return lambda name, value: None if value is None else check(name, value)


def _check_layers(name: str, layers: Any) -> list[int]:
    if isinstance(layers, (str, bytes, Mapping)) or not isinstance(layers, Sequence):
        raise TypeError(f"{name} must be a list of layer widths, got {layers!r}")
    return [check_int(f"{name}[{index}]", width, 1) for index, width in enumerate(layers)]


def check_policy_kwargs(policy_kwargs: Any) -> dict[str, Any]:
    """
    ``policy_kwargs`` of any algorithm: a mapping (or ``None``) whose ``net_arch``, where given, is a list of
    positive layer widths (``[64, 64]``; ``[]`` is no hidden layer) or a dict of such lists (``dict(pi=[64],
    qf=[64])``). A width of 0 builds a layer with no units, whose network then outputs a constant: SB3 accepts it
    and trains nothing.

    :param policy_kwargs: the policy keyword arguments
    :return: the mapping as a dict (empty for ``None``)
    :raises TypeError: if it is not a mapping, or ``net_arch`` is not a list or dict of lists of ints
    :raises ValueError: for a layer width below 1
    """
    checked = check_mapping("policy_kwargs", policy_kwargs)
    net_arch = checked.get("net_arch")
    if isinstance(net_arch, Mapping):
        for key, layers in net_arch.items():
            _check_layers(f"policy_kwargs['net_arch'][{key!r}]", layers)
    elif net_arch is not None:
        _check_layers("policy_kwargs['net_arch']", net_arch)
    return checked


def check_gradient_steps(name: str, value: Any) -> int:
    """
    SB3's ``gradient_steps``: ``-1`` (as many as env steps) or an int ``>= 1``.

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the value as a Python int
    :raises TypeError: for a non-integer
    :raises ValueError: for 0 or a value below -1
    """
    steps = check_int(name, value)
    if steps == 0 or steps < -1:
        raise ValueError(f"{name} must be -1 (as many as env steps) or >= 1, got {value!r}")
    return steps


def check_action_noise(name: str, value: Any) -> Any:
    """
    :param name: parameter name, used in the message
    :param value: an SB3 ``ActionNoise`` or ``None``
    :return: the value
    :raises TypeError: for anything else
    """
    from stable_baselines3.common.noise import ActionNoise

    if value is not None and not isinstance(value, ActionNoise):
        raise TypeError(f"{name} must be an SB3 ActionNoise or None, got {value!r}")
    return value


def check_replay_buffer_class(name: str, value: Any) -> Any:
    """
    :param name: parameter name, used in the message
    :param value: an SB3 ``ReplayBuffer`` subclass or ``None``
    :return: the value
    :raises TypeError: for anything else
    """
    from stable_baselines3.common.buffers import ReplayBuffer

    if value is not None and not (isinstance(value, type) and issubclass(value, ReplayBuffer)):
        raise TypeError(f"{name} must be an SB3 ReplayBuffer subclass or None, got {value!r}")
    return value


def check_tensorboard_log(name: str, value: Any) -> Any:
    """
    :param name: parameter name, used in the message
    :param value: a folder path or ``None``
    :return: the value
    :raises TypeError: for anything else
    """
    if value is not None and not isinstance(value, (str, os.PathLike)):
        raise TypeError(f"{name} must be a folder path or None, got {value!r}")
    return value


def check_critic_policy_kwargs(name: str, value: Any) -> dict[str, Any]:
    """
    :func:`check_policy_kwargs`, and ``n_critics`` (where given) an int ``>= 1``.

    :param name: parameter name (``policy_kwargs``)
    :param value: the policy keyword arguments
    :return: the mapping as a dict (empty for ``None``)
    """
    policy_kwargs = check_policy_kwargs(value)
    if "n_critics" in policy_kwargs:
        check_int(f"{name}['n_critics']", policy_kwargs["n_critics"], 1)
    return policy_kwargs


#: The checks of the arguments every SB3 off-policy algorithm shares (DDPG/TD3/SAC/DQN), where SB3 itself would
#: train on nonsense: ``batch_size`` 0 (NaN losses), ``buffer_size`` 0 (silently one transition), ``gamma``
#: outside ``[0, 1]``, ``tau`` outside ``(0, 1]`` (0 freezes the targets), ``learning_starts`` < 0,
#: ``n_critics`` < 1
OFF_POLICY_CHECKS: dict[str, Check] = {
    "learning_rate": check_learning_rate,
    "buffer_size": int_at_least(1),
    "learning_starts": int_at_least(0),
    "batch_size": int_at_least(1),
    "tau": float_in(0.0, 1.0, low_open=True),
    "gamma": float_in(0.0, 1.0),
    "train_freq": check_train_freq_value,
    "gradient_steps": check_gradient_steps,
    "action_noise": check_action_noise,
    "replay_buffer_class": check_replay_buffer_class,
    "replay_buffer_kwargs": check_mapping,
    "optimize_memory_usage": check_bool,
    "n_steps": int_at_least(1),
    "policy_kwargs": check_critic_policy_kwargs,
    "tensorboard_log": check_tensorboard_log,
    "verbose": int_at_least(0),
    "seed": check_seed,
}


def check_output_dir(name: str, path: Any) -> Path:
    """
    A folder the caller can write into: created if missing, then probed with a temporary file, so that a long
    job fails at its start rather than after it has run.

    :param name: parameter name, used in the message
    :param path: the folder
    :return: the folder as a ``Path``
    :raises TypeError: if ``path`` is not a string or a path
    :raises ValueError: if it is a file, cannot be created or is not writable
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{name} must be a folder path, got {path!r}")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{name} must be a folder, got {str(folder)!r}, which is a file")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise ValueError(f"{name} must be a writable folder, got {str(folder)!r} ({error.strerror or error})") from None
    return folder


def warn_if_no_gradient_steps(model: Any, total_timesteps: int, reset_num_timesteps: bool = True) -> None:
    """
    Warn when ``model.learn(total_timesteps)`` will end before ``learning_starts``: SB3 then makes no gradient
    step at all and says nothing (a short ``-n`` run or tuning trial under a long warm-up).

    :param model: an SB3 off-policy algorithm (anything with ``learning_starts`` and ``num_timesteps``)
    :param total_timesteps: the ``learn()`` budget
    :param reset_num_timesteps: as in ``learn()``: whether the step counter restarts at 0
    """
    start = 0 if reset_num_timesteps else int(getattr(model, "num_timesteps", 0))
    learning_starts = getattr(model, "learning_starts", 0)
    if start + total_timesteps <= learning_starts:
        warnings.warn(
            f"learn(total_timesteps={total_timesteps}) ends at step {start + total_timesteps}, before "
            f"learning_starts={learning_starts}: no gradient step will be taken. Lower learning_starts or "
            "raise the budget.",
            UserWarning,
            stacklevel=3,
        )


def check_load_overrides(algorithm: type, overrides: Mapping[str, Any]) -> None:
    """
    The keyword overrides of ``algorithm.load(path, **overrides)`` must be arguments of ``algorithm``'s constructor
    (not of its bases': TD3's ``policy_delay`` is fixed by ActionRobustDDPG): SB3's ``load()`` sets any name it is
    given as an attribute, so a typo (``alpah=0.5``) would be accepted and ignored. Their values are checked by the
    algorithm's own checks after ``load()`` applies them.

    :param algorithm: the algorithm class
    :param overrides: the keyword arguments given to ``load()``
    :raises TypeError: naming the unknown overrides
    """
    known = set(inspect.signature(algorithm).parameters) - {"policy", "env", "_init_setup_model"}
    unknown = sorted(set(overrides) - known)
    if unknown:
        name = algorithm.__name__
        raise TypeError(f"{name}.load() takes constructor arguments of {name} as overrides, got unknown {unknown}")


class SpaceCheckMixin:
    """
    Mixin for SB3 algorithms: an unsupported action space raises a ``TypeError`` naming ``env.action_space``, both
    when the model is built and when a saved one is loaded with a new env (SB3 itself only asserts, which
    ``python -O`` removes).

    It overrides ``BaseAlgorithm._wrap_env`` (stable_baselines3/common/base_class.py, SB3 2.x), the classmethod that
    ``BaseAlgorithm.__init__`` and ``BaseAlgorithm.load`` both call on the user's env before anything else uses it;
    ``tests/test_algorithms.py::test_unsupported_action_space`` fails if a new SB3 stops calling it there.
    Classes using it set ``_supported_action_space_types``.
    """

    _supported_action_space_types: ClassVar[tuple[type[spaces.Space], ...]] = (spaces.Box,)

    @classmethod
    def _wrap_env(cls, env: GymEnv, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:
        if isinstance(env, str):
            # load(path, env="Pendulum-v1"): __init__ makes an env id into an env before this, load() does not
            from stable_baselines3.common.base_class import maybe_make_env

            env = maybe_make_env(env, verbose)
        action_space = getattr(env, "action_space", None)
        if action_space is None:
            raise TypeError(f"env must be a Gymnasium env, a VecEnv or an env id, got {env!r}")
        if not isinstance(action_space, cls._supported_action_space_types):
            names = ", ".join(space.__name__ for space in cls._supported_action_space_types)
            raise TypeError(f"{cls.__name__} supports action spaces of type {names} only, got env.action_space={action_space}")
        return super()._wrap_env(env, verbose, monitor_wrapper)  # type: ignore[misc]


class WarmUpWarningMixin:
    """
    Mixin for SB3 off-policy algorithms: ``learn()`` warns (:func:`warn_if_no_gradient_steps`) when its budget ends
    before ``learning_starts``, then runs SB3's ``learn``; the TensorBoard run is named after the class by default.
    """

    def learn(
        self,
        total_timesteps: int,
        callback: Any = None,
        log_interval: int = 4,
        tb_log_name: str = "",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> Any:
        """
        Return a trained model (SB3's ``learn``; warns first when the budget ends before ``learning_starts``).

        :param total_timesteps: The total number of samples (env steps) to train on
        :param callback: callback(s) called at every step with state of the algorithm.
        :param log_interval: The number of episodes before logging.
        :param tb_log_name: the name of the run for TensorBoard logging (empty: the class name)
        :param reset_num_timesteps: whether or not to reset the current timestep number (used in logging)
        :param progress_bar: Display a progress bar using tqdm and rich.
        :return: the trained model
        """
        warn_if_no_gradient_steps(self, total_timesteps, reset_num_timesteps)
        return super().learn(  # type: ignore[misc]
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name or type(self).__name__,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )


def _constructor_defaults(algorithm: type) -> dict[str, Any]:
    parameters = inspect.signature(algorithm).parameters.values()  # the constructor's, without self
    return {parameter.name: parameter.default for parameter in parameters if parameter.default is not inspect.Parameter.empty}


class CheckedHyperparametersMixin:
    """
    Mixin for SB3 algorithms: one table of checks, :attr:`hyperparameter_checks`, run on the model's attributes by
    :meth:`_check_hyperparameters` in ``__init__`` and again in ``_setup_model`` after ``load()`` (which skips
    ``__init__``, applies the saved values and the caller's overrides, then calls ``_setup_model``); and a
    ``load(path, **overrides)`` that rejects an override that is not a constructor argument
    (:func:`check_load_overrides`) and a file that is not a model of this algorithm
    (:func:`~sb3_robust.common.files.check_model_file`: another algorithm's, plain SB3's, damaged) before SB3 reads
    the file.

    It wraps ``BaseAlgorithm.load`` (stable_baselines3/common/base_class.py, SB3 2.x: ``cls(...,
    _init_setup_model=False)``, the saved values and the overrides set as attributes, ``_setup_model()``);
    ``tests/test_bad_inputs.py::test_load_overrides`` fails if a new SB3 stops applying overrides before
    ``_setup_model``.
    """

    #: constructor argument name → its :data:`Check`, run in this order on the attribute of that name (or the
    #: attribute SB3 keeps it under: :data:`ATTRIBUTE_NAMES`)
    hyperparameter_checks: ClassVar[Mapping[str, Check]] = {}

    def _check_hyperparameters(self) -> None:
        """
        Run :attr:`hyperparameter_checks` on the model's attributes, keep the converted values, then
        :meth:`_check_hyperparameter_relations`. A model saved before an argument existed takes its default.

        :raises TypeError: for a value of the wrong kind
        :raises ValueError: for a value out of range
        """
        defaults: dict[str, Any] | None = None
        for name, check in self.hyperparameter_checks.items():
            attribute = ATTRIBUTE_NAMES.get(name, name)
            if attribute != name and name in vars(self):
                # load(path, stats_window_size=...) sets the constructor's name, SB3 reads the other
                value = getattr(self, name)
                delattr(self, name)
            elif hasattr(self, attribute):
                value = getattr(self, attribute)
            else:
                defaults = _constructor_defaults(type(self)) if defaults is None else defaults
                value = defaults[name]
            setattr(self, attribute, check(name, value))
        self._check_hyperparameter_relations()

    def _check_hyperparameter_relations(self) -> None:
        """The checks that involve several hyperparameters, after each one is checked (none by default)."""

    @classmethod
    def load(
        cls,
        path: Any,
        env: Any = None,
        device: Any = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> Any:
        """
        Load the model from a zip file (SB3's ``load``), rejecting unknown keyword overrides first.

        :param path: path to the file (or a file-like) where to load the agent from
        :param env: the new environment to run the loaded model on (can be None if you only need prediction
            from a trained model); it has priority over any saved environment
        :param device: device on which the code should run
        :param custom_objects: dictionary of objects to replace upon loading, as in SB3
        :param print_system_info: whether to print the system info of the saved model and of this machine
        :param force_reset: force a ``reset()`` before training (as in SB3)
        :param kwargs: extra arguments to change the model when loading (constructor arguments only)
        :return: new model instance with loaded parameters
        :raises TypeError: for an override that is not a constructor argument
        :raises ~sb3_robust.common.files.ModelFileError: (a ``ValueError``) for a file that is not a model of this
            algorithm, naming the file and what it is
        """
        from sb3_robust.common.files import check_model_file

        check_load_overrides(cls, kwargs)
        check_model_file(path, cls, custom_objects)
        # a mixin: super() is BaseAlgorithm, which mypy cannot see from here
        return super().load(  # type: ignore[misc]
            path,
            env=env,
            device=device,
            custom_objects=custom_objects,
            print_system_info=print_system_info,
            force_reset=force_reset,
            **kwargs,
        )


__all__ = [
    "ATTRIBUTE_NAMES",
    "OFF_POLICY_CHECKS",
    "Check",
    "CheckedHyperparametersMixin",
    "SpaceCheckMixin",
    "WarmUpWarningMixin",
    "check_action_noise",
    "check_bool",
    "check_choice",
    "check_critic_policy_kwargs",
    "check_float",
    "check_float_sequence",
    "check_gradient_steps",
    "check_int",
    "check_int_sequence",
    "check_interval",
    "check_learning_rate",
    "check_load_overrides",
    "check_mapping",
    "check_output_dir",
    "check_policy_kwargs",
    "check_probability",
    "check_replay_buffer_class",
    "check_seed",
    "check_str",
    "check_str_sequence",
    "check_tensorboard_log",
    "check_train_freq",
    "check_train_freq_value",
    "float_in",
    "int_at_least",
    "one_of",
    "optional",
    "warn_if_no_gradient_steps",
]
