"""The action check of our environments and action wrappers: one action of a ``Box`` or ``Discrete`` space."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from gymnasium import spaces


def check_action(space: spaces.Space[Any], action: Any, name: str = "action") -> np.ndarray | int:
    """
    One action of ``space``, checked: its type, its shape and (``Box``) its finiteness or (``Discrete``) its range.

    A ``Box`` action must be an array-like of real numbers of exactly ``space.shape`` (no broadcasting, no
    reshaping: a ``(5,)`` action for a ``(1,)`` space is an error), all finite; it is not clipped to the bounds
    (the environment clips, as SB3 does before stepping). A ``Discrete`` action must be an integer (Python or
    numpy, or a 0-d integer array) in ``[start, start + n)``. Booleans are not actions, in either space.

    :param space: The action space, a ``Box`` or a ``Discrete``
    :param action: The action given
    :param name: The name used in the messages
    :return: The ``Box`` action as a float64 array of ``space.shape``, or the ``Discrete`` action as an ``int``
    :raises TypeError: If the action is a boolean (Python, numpy, or an array of booleans), or not made of real
        numbers (strings, None, objects)
    :raises ValueError: If a ``Box`` action has the wrong shape (the message names the expected and the given
        shape) or a NaN or infinite entry, or a ``Discrete`` action is not an integer of the space (``1.0``
        included)
    """
    if isinstance(space, spaces.Discrete):
        if type(action) is int:  # the common case, first
            value = action
        else:
            if isinstance(action, (bool, np.bool_)) or (isinstance(action, np.ndarray) and action.dtype == np.bool_):
                raise TypeError(f"{name} must be an integer of {space}, not a boolean, got {action!r}")
            if isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer):
                action = action.item()
            if not isinstance(action, numbers.Integral):
                raise ValueError(f"{name} must be an integer in {space}, got {action!r}")
            value = int(action)
        if not space.start <= value < space.start + space.n:
            raise ValueError(f"{name} must be in {space}, got {action!r}")
        return value
    try:
        raw = np.asarray(action)
    except ValueError:  # a ragged nesting
        raw = np.asarray(None)
    if raw.dtype == np.bool_:
        raise TypeError(f"{name} must be real numbers of shape {space.shape}, not booleans, got {action!r}")
    if raw.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be real numbers of shape {space.shape}, got {action!r}")
    array = raw.astype(np.float64)
    if array.shape != space.shape:
        raise ValueError(f"{name} must have shape {space.shape}, got shape {array.shape}: {action!r}")
    # a Python loop is faster than numpy's ufunc overhead for the few entries of an action
    finite = all(map(math.isfinite, array.ravel().tolist())) if array.size <= 16 else bool(np.isfinite(array).all())
    if not finite:
        raise ValueError(f"{name} must be finite (no NaN or inf), got {action!r}")
    return array
