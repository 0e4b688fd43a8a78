"""
Fetch sparse-reward tasks (FetchReach/Push/Slide/PickAndPlace-v4 of gymnasium-robotics) under current MuJoCo.

**The bug.** ``gymnasium_robotics/utils/mujoco_utils.py`` reads a joint's type as a numpy integer
(``model.jnt_type[joint_id]``, an ``np.int32``) and, for a hinge or slide joint, checks it with
``assert joint_type in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)`` (in gymnasium-robotics 1.4.2:
line 142 in ``set_joint_qpos``, and lines 167, 192 and 213 in ``set_joint_qvel``, ``get_joint_qpos`` and
``get_joint_qvel``). Tuple membership compares from the tuple element's side, ``enum == np.int32``. MuJoCo 3.12
and later (4.x included) are built with a newer pybind11 (3.1, as upstream reports say), whose enum ``__eq__``
returns False for a numpy integer instead of deferring to numpy, so the check fails for every hinge and slide
joint: ``gym.make("FetchReach-v4")`` dies with a bare ``AssertionError`` while setting the robot's initial joint
positions. (``np.int32 == enum``, numpy on the left, is still right: the free- and ball-joint branches work.)

**Affected versions.** gymnasium-robotics up to 1.4.2, the latest release (fixed upstream in
Farama-Foundation/Gymnasium-Robotics PR #330, not released), with mujoco >= 3.12. MuJoCo < 3.12 is not affected.

**The fix** (:func:`apply_mujoco_joint_type_fix`) replaces, in ``gymnasium_robotics.utils.mujoco_utils``, each of
those four joint accessors that fails on a hinge or slide joint, by a wrapper that handles hinge and slide joints
itself (comparing the joint type as a Python ``int``) and hands every other call (free and ball joints, unknown
names) to the original function. It feature-detects rather than reading version numbers: each accessor is called
on a two-joint probe model (one hinge, one slide joint), and only one that raises ``AssertionError`` there is
replaced. So the fix disables itself when it is not needed: with mujoco < 3.12, with a gymnasium-robotics that
contains the upstream fix, and under ``python -O`` (which strips the assert). It is idempotent (a replaced
function is marked and never wrapped twice), and a no-op when gymnasium-robotics is not installed.

**Entry points.** :func:`make_fetch_reach`, :func:`make_fetch_push`, :func:`make_fetch_slide` and
:func:`make_fetch_pick_and_place` apply the fix, then build gymnasium-robotics' MuJoCo Fetch environment, sparse
reward by default. :func:`register_fetch_envs` (run by ``import sb3_robust``) points the four ids
``FetchReach-v4``, ``FetchPush-v4``, ``FetchSlide-v4`` and ``FetchPickAndPlace-v4`` at them, keeping
gymnasium-robotics' time limit (50 steps) and kwargs, so ``gym.make("FetchReach-v4")`` works after
``import sb3_robust``. A worker process that builds the env from the registered entry point string imports this
module and so applies the fix too.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import io
import sys
import warnings
import weakref
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import register, registry

from sb3_robust.common.checks import check_choice, check_str

#: The ids that :func:`register_fetch_envs` points at our entry points → entry point string
FETCH_ENTRY_POINTS: dict[str, str] = {
    "FetchReach-v4": "sb3_robust.envs.fetch:make_fetch_reach",
    "FetchPush-v4": "sb3_robust.envs.fetch:make_fetch_push",
    "FetchSlide-v4": "sb3_robust.envs.fetch:make_fetch_slide",
    "FetchPickAndPlace-v4": "sb3_robust.envs.fetch:make_fetch_pick_and_place",
}

#: The joint accessors of ``gymnasium_robotics.utils.mujoco_utils`` that carry the check:
#: name → (address array of ``MjModel``, state array of ``MjData``, whether it sets a value)
_JOINT_ACCESSORS: dict[str, tuple[str, str, bool]] = {
    "set_joint_qpos": ("jnt_qposadr", "qpos", True),
    "set_joint_qvel": ("jnt_dofadr", "qvel", True),
    "get_joint_qpos": ("jnt_qposadr", "qpos", False),
    "get_joint_qvel": ("jnt_dofadr", "qvel", False),
}

#: Attribute set on our wrappers: a function carrying it is never wrapped again
_FIX_MARKER = "_sb3_robust_joint_type_fix"

#: Accessors found to handle hinge and slide joints (not probed again)
_VERIFIED: weakref.WeakSet[Callable[..., Any]] = weakref.WeakSet()

_PROBE_XML = """
<mujoco>
  <worldbody>
    <body>
      <joint name="hinge" type="hinge"/>
      <joint name="slide" type="slide"/>
      <geom size="0.1" mass="1"/>
    </body>
  </worldbody>
</mujoco>
"""

_INSTALL_HINT = 'the Fetch tasks need gymnasium-robotics: pip install "sb3_robust[robotics]"'


@functools.cache
def _probe_model() -> tuple[Any, Any]:
    """A tiny MuJoCo model with one hinge and one slide joint, and its data (built once)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(_PROBE_XML)
    return model, mujoco.MjData(model)


def _fails_on_scalar_joints(function: Callable[..., Any], sets_value: bool) -> bool:
    """
    Whether a joint accessor raises ``AssertionError`` on a hinge or a slide joint (the bug this module fixes).

    :param function: the accessor, with gymnasium-robotics' signature ``(model, data, name[, value])``
    :param sets_value: whether it is a setter (called with the value 0.0)
    :return: True if it raised ``AssertionError``; False if it worked, or failed in any other way (which the
        fix would not cure, so it leaves the function alone)
    """
    model, data = _probe_model()
    for joint in ("hinge", "slide"):
        try:
            if sets_value:
                function(model, data, joint, 0.0)
            else:
                function(model, data, joint)
        except AssertionError:
            return True
        except Exception:
            return False
    return False


def _with_scalar_joint_fix(
    original: Callable[..., Any], address_field: str, state_field: str, sets_value: bool
) -> Callable[..., Any]:
    """
    Wrap a joint accessor so that it handles hinge and slide joints itself and hands every other call to ``original``.

    :param original: gymnasium-robotics' accessor
    :param address_field: the ``MjModel`` array of the joint's first index (``jnt_qposadr`` or ``jnt_dofadr``)
    :param state_field: the ``MjData`` array it reads or writes (``qpos`` or ``qvel``)
    :param sets_value: whether ``original`` is a setter ``(model, data, name, value)`` or a getter ``(model, data, name)``
    :return: the wrapper (``__wrapped__`` is ``original``)
    """
    import mujoco

    scalar_types = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))

    def scalar_joint_address(model: Any, name: str) -> int | None:
        """The joint's index in ``state_field`` if it is a hinge or slide joint, else None (left to ``original``)."""
        joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        # int(): the comparison that fails is enum == np.int32
        if joint_id == -1 or int(model.jnt_type[joint_id]) not in scalar_types:
            return None
        return int(getattr(model, address_field)[joint_id])

    if sets_value:

        @functools.wraps(original)
        def fixed(model: Any, data: Any, name: str, value: Any) -> Any:
            address = scalar_joint_address(model, name)
            if address is None:
                return original(model, data, name, value)
            # what the original does for a one-dimensional joint
            getattr(data, state_field)[address : address + 1] = np.array(value)
            return None

    else:

        @functools.wraps(original)
        def fixed(model: Any, data: Any, name: str) -> Any:
            address = scalar_joint_address(model, name)
            if address is None:
                return original(model, data, name)
            return getattr(data, state_field)[address : address + 1].copy()

    setattr(fixed, _FIX_MARKER, True)
    return fixed


def _fix_joint_accessors(module: Any) -> tuple[str, ...]:
    """
    Replace, in ``module``, each joint accessor that fails on hinge and slide joints (see :func:`apply_mujoco_joint_type_fix`).

    :param module: ``gymnasium_robotics.utils.mujoco_utils`` (or a stand-in with the same function names)
    :return: the names of the functions replaced by this call
    """
    replaced = []
    for name, (address_field, state_field, sets_value) in _JOINT_ACCESSORS.items():
        original = getattr(module, name, None)
        if not callable(original) or getattr(original, _FIX_MARKER, False) or original in _VERIFIED:
            continue
        if not _fails_on_scalar_joints(original, sets_value):
            _VERIFIED.add(original)
            continue
        setattr(module, name, _with_scalar_joint_fix(original, address_field, state_field, sets_value))
        replaced.append(name)
    return tuple(replaced)


def apply_mujoco_joint_type_fix() -> tuple[str, ...]:
    """
    Make gymnasium-robotics' joint accessors work with mujoco >= 3.12, where they need it (idempotent).

    Each of ``set_joint_qpos``, ``set_joint_qvel``, ``get_joint_qpos`` and ``get_joint_qvel`` in
    ``gymnasium_robotics.utils.mujoco_utils`` is called on a probe model with a hinge and a slide joint; one that
    raises ``AssertionError`` there (gymnasium-robotics <= 1.4.2 with mujoco >= 3.12, see the module docstring) is
    replaced by a wrapper that handles hinge and slide joints itself and calls the original for every other
    joint. A function that works, or that was already replaced, is left alone, so the call does nothing with
    mujoco < 3.12, with a gymnasium-robotics that has the upstream fix, under ``python -O``, or when called again.
    The gymnasium-robotics environments look these functions up in the module at each call, so the fix reaches
    environments built before it too.

    :return: the names of the functions replaced by this call: empty when nothing needed fixing, when this was
        already done, or when gymnasium-robotics (or mujoco) is not installed
    """
    try:
        from gymnasium_robotics.utils import mujoco_utils
    except ImportError:
        return ()
    return _fix_joint_accessors(mujoco_utils)


def _make_fetch(class_name: str, module_name: str, reward_type: str, kwargs: dict[str, Any]) -> gym.Env:
    """
    Apply the fix, then build ``gymnasium_robotics.envs.fetch.<module_name>.<class_name>``.

    :param class_name: the gymnasium-robotics class, e.g. ``MujocoFetchReachEnv``
    :param module_name: its module in ``gymnasium_robotics.envs.fetch``, e.g. ``reach``
    :param reward_type: ``"sparse"`` or ``"dense"``
    :param kwargs: further constructor arguments
    :return: the environment (unwrapped: ``gym.make`` adds the time limit)
    :raises TypeError: if ``reward_type`` is not a string
    :raises ValueError: if ``reward_type`` is neither ``"sparse"`` nor ``"dense"``
    :raises ImportError: if gymnasium-robotics is not installed
    """
    check_choice("reward_type", check_str("reward_type", reward_type), ("sparse", "dense"))
    apply_mujoco_joint_type_fix()
    try:
        module = importlib.import_module(f"gymnasium_robotics.envs.fetch.{module_name}")
    except ModuleNotFoundError as error:
        if error.name is not None and error.name.split(".")[0] == "gymnasium_robotics":
            raise ImportError(_INSTALL_HINT) from error
        raise
    return getattr(module, class_name)(reward_type=reward_type, **kwargs)


def make_fetch_reach(reward_type: str = "sparse", **kwargs: Any) -> gym.Env:
    """
    FetchReach (MuJoCo, gymnasium-robotics' ``MujocoFetchReachEnv``): move the gripper to a target position.

    The entry point of ``FetchReach-v4`` after ``import sb3_robust``: applies :func:`apply_mujoco_joint_type_fix`
    first. Observation: a ``Dict`` with ``observation``, ``achieved_goal`` and ``desired_goal``; ``info["is_success"]``.

    :param reward_type: ``"sparse"`` (-1 until the goal is within 5 cm, then 0) or ``"dense"`` (minus the distance)
    :param kwargs: further arguments of ``MujocoFetchReachEnv`` (e.g. ``render_mode``)
    :return: the environment
    :raises TypeError: if ``reward_type`` is not a string
    :raises ValueError: if ``reward_type`` is neither ``"sparse"`` nor ``"dense"``
    :raises ImportError: if gymnasium-robotics is not installed
    """
    return _make_fetch("MujocoFetchReachEnv", "reach", reward_type, kwargs)


def make_fetch_push(reward_type: str = "sparse", **kwargs: Any) -> gym.Env:
    """
    FetchPush (MuJoCo, gymnasium-robotics' ``MujocoFetchPushEnv``): push a block to a target position on the table.

    The entry point of ``FetchPush-v4`` after ``import sb3_robust``: applies :func:`apply_mujoco_joint_type_fix`
    first. Observation: a ``Dict`` with ``observation``, ``achieved_goal`` and ``desired_goal``; ``info["is_success"]``.

    :param reward_type: ``"sparse"`` (-1 until the block is within 5 cm of the goal, then 0) or ``"dense"``
        (minus the distance)
    :param kwargs: further arguments of ``MujocoFetchPushEnv`` (e.g. ``render_mode``)
    :return: the environment
    :raises TypeError: if ``reward_type`` is not a string
    :raises ValueError: if ``reward_type`` is neither ``"sparse"`` nor ``"dense"``
    :raises ImportError: if gymnasium-robotics is not installed
    """
    return _make_fetch("MujocoFetchPushEnv", "push", reward_type, kwargs)


def make_fetch_slide(reward_type: str = "sparse", **kwargs: Any) -> gym.Env:
    """
    FetchSlide (MuJoCo, gymnasium-robotics' ``MujocoFetchSlideEnv``): slide a puck to a target out of reach.

    The entry point of ``FetchSlide-v4`` after ``import sb3_robust``: applies :func:`apply_mujoco_joint_type_fix`
    first. Observation: a ``Dict`` with ``observation``, ``achieved_goal`` and ``desired_goal``; ``info["is_success"]``.

    :param reward_type: ``"sparse"`` (-1 until the puck is within 5 cm of the goal, then 0) or ``"dense"``
        (minus the distance)
    :param kwargs: further arguments of ``MujocoFetchSlideEnv`` (e.g. ``render_mode``)
    :return: the environment
    :raises TypeError: if ``reward_type`` is not a string
    :raises ValueError: if ``reward_type`` is neither ``"sparse"`` nor ``"dense"``
    :raises ImportError: if gymnasium-robotics is not installed
    """
    return _make_fetch("MujocoFetchSlideEnv", "slide", reward_type, kwargs)


def make_fetch_pick_and_place(reward_type: str = "sparse", **kwargs: Any) -> gym.Env:
    """
    FetchPickAndPlace (MuJoCo, gymnasium-robotics' ``MujocoFetchPickAndPlaceEnv``): pick a block and place it at a target.

    The target is on the table or in the air. The entry point of ``FetchPickAndPlace-v4`` after ``import sb3_robust``:
    applies :func:`apply_mujoco_joint_type_fix` first. Observation: a ``Dict`` with ``observation``, ``achieved_goal`` and
    ``desired_goal``; ``info["is_success"]``.

    :param reward_type: ``"sparse"`` (-1 until the block is within 5 cm of the goal, then 0) or ``"dense"``
        (minus the distance)
    :param kwargs: further arguments of ``MujocoFetchPickAndPlaceEnv`` (e.g. ``render_mode``)
    :return: the environment
    :raises TypeError: if ``reward_type`` is not a string
    :raises ValueError: if ``reward_type`` is neither ``"sparse"`` nor ``"dense"``
    :raises ImportError: if gymnasium-robotics is not installed
    """
    return _make_fetch("MujocoFetchPickAndPlaceEnv", "pick_and_place", reward_type, kwargs)


def _import_gymnasium_robotics() -> None:
    """
    ``import gymnasium_robotics`` (which registers its ids) without its import-time notice on stderr.

    gymnasium-robotics prints a notice about its Adroit environments (from ``farama_notifications``) whenever it
    is imported; ``import sb3_robust`` imports it only to register the Fetch ids, so that notice is dropped. Anything
    else written to stderr during the import (warnings included) is written out again.
    """
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured):
            import gymnasium_robotics  # noqa: F401
    finally:
        text = captured.getvalue()
        try:
            from farama_notifications import notifications

            for notice in notifications.get("gymnasium_robotics", {}).values():
                text = text.replace(f"{notice}\n", "")
        except Exception:  # nosec: the notices are optional, the rest of stderr is written out anyway
            pass
        if text:
            sys.stderr.write(text)


def register_fetch_envs() -> None:
    """
    Point ``FetchReach-v4``, ``FetchPush-v4``, ``FetchSlide-v4`` and ``FetchPickAndPlace-v4`` at our entry points.

    Does nothing when gymnasium-robotics is not installed. Otherwise imports it (which registers its ids; a later
    ``import gymnasium_robotics`` is then a no-op and cannot undo this), and re-registers each of the four ids
    with the entry point string in :data:`FETCH_ENTRY_POINTS`, keeping gymnasium-robotics' ``max_episode_steps``,
    ``kwargs``, ``reward_threshold`` and ``nondeterministic``. Idempotent. If gymnasium-robotics is installed
    but fails to import, warns and leaves the registry as it is.
    """
    try:
        _import_gymnasium_robotics()
    except ModuleNotFoundError as error:
        if error.name == "gymnasium_robotics":
            return  # the robotics extra is not installed
        warnings.warn(f"gymnasium-robotics is installed but cannot be imported ({error!r}): Fetch ids left as they are")
        return
    except Exception as error:
        warnings.warn(f"gymnasium-robotics is installed but cannot be imported ({error!r}): Fetch ids left as they are")
        return
    for env_id, entry_point in FETCH_ENTRY_POINTS.items():
        original = registry.get(env_id)
        if original is None or original.entry_point == entry_point:
            continue
        del registry[env_id]  # re-register without gymnasium's "Overriding environment" warning
        register(
            id=env_id,
            entry_point=entry_point,
            max_episode_steps=original.max_episode_steps,
            kwargs=dict(original.kwargs),
            reward_threshold=original.reward_threshold,
            nondeterministic=original.nondeterministic,
        )


__all__ = [
    "FETCH_ENTRY_POINTS",
    "apply_mujoco_joint_type_fix",
    "make_fetch_pick_and_place",
    "make_fetch_push",
    "make_fetch_reach",
    "make_fetch_slide",
    "register_fetch_envs",
]
