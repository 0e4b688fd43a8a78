"""
The Random Barrier world: a point robot drives to a goal in a walled room where a red wall is sometimes in the way.

:class:`Barrier` is the random-obstacle mechanism (an axis-aligned rectangle that appears on one draw with a fixed
probability and then stays until removed); :class:`RandomBarrierEnv` uses it at a fixed place, drawn once per
episode at ``reset()`` (``wall_mode="episode"``, the default: unseen until the robot runs into it) or at every step
while absent (``wall_mode="step"``: in sight once it appeared), and :class:`~sb3_robust.wrappers.RandomBarrierWrapper`
at every step at random places in other planar navigation environments.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_robust.common.checks import check_bool, check_choice, check_float, check_float_sequence, check_probability
from sb3_robust.envs.actions import check_action

#: Velocity change of one discrete action (and of a full-scale continuous action), in absolute units per step
SPEED_INCREMENT = 0.5
#: Largest speed along each axis, in absolute units per step
MAX_SPEED = 1.0
#: Bounds of ``room_size`` (the robot moves at most ``MAX_SPEED`` per step: a larger room is out of reach)
MIN_ROOM_SIZE, MAX_ROOM_SIZE = 2.0, 1e6
#: Largest magnitude of a barrier's half-widths and centre coordinates (they stay finite in a float32 observation)
MAX_EXTENT = 1e6
#: Largest magnitude of the rewards: a reward, and a return over the 100-step episode, stay far inside float32
MAX_REWARD = 1e6

#: When the red wall comes: "episode" (on the floor from the start with probability wall_prob, unseen until hit),
#: "step" (appears at each step with probability wall_prob while absent, in sight from then on)
WALL_MODES = ("episode", "step")

#: Discrete actions: index → (axis, direction); 0 = up (+y), 1 = down (-y), 2 = left (-x), 3 = right (+x)
ACTIONS: tuple[tuple[int, float], ...] = ((1, 1.0), (1, -1.0), (0, -1.0), (0, 1.0))

# Colours of render(), RGB
FLOOR, SIDE_WALL, GOAL, BARRIER, AGENT = (64, 64, 64), (40, 70, 200), (255, 200, 0), (220, 30, 30), (255, 255, 255)


class Barrier:
    """
    A random obstacle: an axis-aligned rectangle that, while absent, appears with a fixed probability on each draw.

    :meth:`try_appear` is one appearance draw: the caller decides when to draw (:class:`RandomBarrierEnv` once per
    episode at ``reset()`` in its ``"episode"`` wall mode, at each step in its ``"step"`` mode;
    :class:`~sb3_robust.wrappers.RandomBarrierWrapper` at each step). Once present the barrier stays until
    :meth:`remove` (at the end of the episode). The rectangle is closed: a point on its boundary touches it. With a
    fixed ``center`` it always appears there; without one, :meth:`try_appear` takes the centre from a ``place``
    function (a random draw), which may decline (return None): then no barrier appears on that draw.

    :param half_size: Half-widths ``(hx, hy)`` of the rectangle (one number for a square), numbers in
        ``(0, MAX_EXTENT]`` (1e6)
    :param center: Fixed centre ``(cx, cy)``, or None to place the barrier anew each time it appears; coordinates
        in ``[-MAX_EXTENT, MAX_EXTENT]``
    :raises TypeError: If ``half_size`` or ``center`` is not a pair of real numbers
    :raises ValueError: If they do not have two entries, or a number is out of its bounds, NaN or infinite
    """

    def __init__(self, half_size: float | Sequence[float], center: Sequence[float] | None = None) -> None:
        self.center: np.ndarray | None = None
        self.present = False
        self.place(half_size, center)

    @property
    def low(self) -> np.ndarray | None:
        """Lower-left corner ``center - half_size`` (None while no centre is set)."""
        return None if self.center is None else self.center - self.half_size

    @property
    def high(self) -> np.ndarray | None:
        """Upper-right corner ``center + half_size`` (None while no centre is set)."""
        return None if self.center is None else self.center + self.half_size

    def covers(self, position: np.ndarray, center: np.ndarray | None = None) -> bool:
        """
        Whether the closed rectangle centred at ``center`` (default: the barrier's centre) contains ``position``.

        Geometry only: the barrier need not be present.

        :param position: A point ``(x, y)``
        :param center: Centre of the rectangle to test (default: :attr:`center`)
        :return: True if ``|position - center| <= half_size`` on both axes
        """
        center = self.center if center is None else center
        if center is None:
            return False
        (x, y), (cx, cy), (hx, hy) = np.asarray(position, dtype=np.float64)[:2].tolist(), center, self.half_size
        return bool(abs(x - cx) <= hx and abs(y - cy) <= hy)

    def contains(self, position: np.ndarray) -> bool:
        """
        Whether the barrier is present and ``position`` touches it (lies in the closed rectangle).

        :param position: A point ``(x, y)``
        :return: True on contact with a present barrier
        """
        return self.present and self.covers(position)

    def try_appear(
        self,
        rng: np.random.Generator,
        probability: float,
        place: Callable[[np.random.Generator], np.ndarray | None] | None = None,
    ) -> bool:
        """
        One appearance draw (of a step, or of an episode): while absent, the barrier appears with ``probability``.

        One uniform number is drawn from ``rng`` while the barrier is absent, none while it is present. On success
        the barrier appears at its fixed centre, or at ``place(rng)`` if it has none (no barrier if that is None).

        :param rng: The random generator (the environment's ``np_random``)
        :param probability: The appearance probability of one draw
        :param place: Draws a centre ``(cx, cy)`` or declines with None; needed without a fixed centre
        :return: True if the barrier appeared on this draw
        """
        if self.present or not rng.random() < probability:
            return False
        if self._fixed_center is not None:
            center = self._fixed_center.copy()
        else:
            center = None if place is None else place(rng)
            if center is None:
                return False
        self.center = np.asarray(center, dtype=np.float64)
        self.present = True
        return True

    def place(self, half_size: float | Sequence[float], center: Sequence[float] | None = None) -> None:
        """
        Change the rectangle: its half-widths and its fixed centre (None: placed anew at each appearance).

        A present barrier stays present, at the new fixed centre if there is one.

        :param half_size: Half-widths ``(hx, hy)`` (one number for a square), numbers in ``(0, MAX_EXTENT]``
        :param center: Fixed centre ``(cx, cy)`` (coordinates in ``[-MAX_EXTENT, MAX_EXTENT]``), or None
        :raises TypeError: If ``half_size`` or ``center`` is not a pair of real numbers
        :raises ValueError: If they do not have two entries, or a number is out of its bounds, NaN or infinite
        """
        self.half_size = _pair("half_size", half_size, positive=True)
        self._fixed_center = None if center is None else _pair("center", center)
        if self._fixed_center is not None:
            self.center = self._fixed_center.copy()

    def remove(self) -> None:
        """Remove the barrier (it is absent at the start of every episode)."""
        self.present = False
        self.center = None if self._fixed_center is None else self._fixed_center.copy()


def _pair(name: str, value: Any, positive: bool = False) -> np.ndarray:
    """
    A pair of finite numbers of magnitude <= ``MAX_EXTENT`` (a scalar counts for both when ``positive``), each > 0 if
    ``positive``.
    """
    low = 0.0 if positive else -MAX_EXTENT
    values = check_float_sequence(name, value, low=low, high=MAX_EXTENT, low_open=positive, allow_scalar=positive)
    if len(values) not in ((1, 2) if positive else (2,)):
        raise ValueError(f"{name} must be {'a number or ' if positive else ''}a pair (x, y), got {value!r}")
    return np.broadcast_to(np.asarray(values, dtype=np.float64), (2,)).copy()


class RandomBarrierEnv(gym.Env[np.ndarray, np.ndarray | int]):
    """
    Random Barrier world: a point robot drives to a goal in a walled room where a red wall is sometimes in the way.

    The gridless navigation task of the report on risk-constrained MDPs: the robot starts at the bottom of a walled
    square room and drives to a gold goal near the top; each step its action raises its velocity up, down, left or
    right (the opposite direction stops it); with probability ``wall_prob`` a red wall lies across the direct
    route (how and when: ``wall_mode``, below). Reaching the goal gives ``goal_reward`` (+500), each other step
    ``step_reward`` (-5), and touching a side wall or the red wall ``crash_reward`` (-50); the episode ends on the
    goal or on a crash. The straight route is short but risks a crash into the red wall; the detour through a side
    gap is safe but longer: the risk/return trade-off of a CVaR- or chance-constrained agent.

    **Wall modes** (``wall_mode``):

    - ``"episode"`` (the default, and that of the registered ids): at ``reset()``, with probability ``wall_prob``
      (one draw of ``np_random``), the red wall lies on the floor for the whole episode; there is no draw during
      the steps. It is *not* shown in the observation (flag 0) until the robot runs into it: the observation of
      the crash step shows 1. ``info["barrier_present"]`` (of ``reset()`` and of every step) tells the truth,
      ``info["barrier_appeared"]`` is always False. This follows the report's wording ("a box or a toy that was
      sometimes left on the floor", and "the random wall appeared so seldomly" that 1000 episodes per update
      "were needed for the agent to experience it"): the risk of the direct route cannot be seen coming, only
      avoided by the choice of route. With the default layout and ``wall_prob=0.03``, the straight route (7 steps
      up, return 470) crashes in 3 % of the episodes (at step 4, return -65: expected return 453.95), the detour
      (18 steps, return 415) never: a risk-neutral agent drives straight, a risk-averse one takes the detour.
    - ``"step"``: the wall is absent at ``reset()``; at each step while it is absent it appears with probability
      ``wall_prob`` (one draw of ``np_random``), stays until the episode ends and is shown from then on (flag 1,
      ``info["barrier_appeared"]`` True at the step it appeared). The risk is then partly visible and can be
      reacted to: a wall that appears while the robot is still short of it can be seen and stopped before; only
      one that appears at a step whose move ends in it cannot (driven blindly, the straight route returns 470
      with probability ``0.97 ** 5`` ~ 0.86, -65 or -70 otherwise).

    **Layout** (ours: the report gives no coordinates). With ``L = room_size``, the room's interior is the open
    square ``(0, L)^2`` and the robot is a point:

    .. code-block:: text

        start          (0.5 L, 0.1 L), velocity 0 (fixed: the only randomness is the red wall)
        goal           the closed square of centre (0.5 L, 0.85 L), half-width 0.1 L
        red wall       the closed rectangle of centre (0.5 L, 0.5 L), half-widths 0.35 L (x) and 0.05 L (y):
                       across the direct route, with gaps of 0.15 L to both side walls

    **Dynamics.** Velocity ``v = (vx, vy)`` in absolute units per step, each component in
    ``[-MAX_SPEED, MAX_SPEED]`` (1.0). Discrete actions (``Discrete(4)``): 0 = up (+y), 1 = down (-y),
    2 = left (-x), 3 = right (+x); for the action's axis component ``v`` and direction ``d = +-1``: if ``v d < 0``
    (moving the opposite way) ``v = 0`` (stop), else ``v = clip(v + d SPEED_INCREMENT, -MAX_SPEED, MAX_SPEED)``
    (``SPEED_INCREMENT`` = 0.5); the other component is unchanged. Continuous actions (``continuous=True``,
    ``Box(-1, 1, (2,))``) are accelerations: ``v = clip(v + SPEED_INCREMENT clip(a, -1, 1), -MAX_SPEED, MAX_SPEED)``
    componentwise (no stop rule). An action outside the space is an error naming it: a boolean (``True`` is not
    action 1) a TypeError; ``4``, ``1.0``, a continuous action of another shape than ``(2,)`` or with a NaN or
    infinite entry a ValueError (before any random draw). One step:

    1. ``"step"`` mode only: while the red wall is absent, it appears with probability ``wall_prob`` (one draw of
       ``np_random``);
    2. the velocity is updated, then ``position += velocity``;
    3. crash: the position left the open room (a coordinate ``<= 0`` or ``>= L``, ``info["crash_into"] = "side"``)
       or lies in the present red wall (``"barrier"``; in ``"episode"`` mode the wall is seen from then on):
       reward ``crash_reward``, terminated;
    4. else, the position lies in the goal square: reward ``goal_reward``, terminated, ``info["is_success"]``;
    5. else reward ``step_reward``.

    The crash and goal rewards replace the step reward. In ``"step"`` mode a wall that appears at a step is hit at
    that same step if the move ends in it (the robot did not see it coming).

    **Observation** (``Box`` of float32, shape ``(5,)``): ``[x / L, y / L, vx / MAX_SPEED, vy / MAX_SPEED,
    barrier_seen]`` in ``[0, 1] x [0, 1] x [-1, 1] x [-1, 1] x {0, 1}`` (after a side crash the reported
    position is clipped into ``[0, L]``). The last entry is 1 when the red wall is present and in sight: from the
    step it appeared in ``"step"`` mode, only in the crash observation in ``"episode"`` mode. The state is kept in
    float64 (:attr:`position`, :attr:`velocity`). ``info``: ``"crash"``, ``"crash_into"`` (None, ``"side"`` or
    ``"barrier"``), ``"is_success"``, ``"barrier_present"`` (the truth, seen or not) and ``"barrier_appeared"``
    (at this step; always False in ``"episode"`` mode); after ``reset()`` only ``"barrier_present"`` (True only
    in ``"episode"`` mode). :meth:`render` draws the red wall whenever it is present, seen by the robot or not.

    The layout follows ``room_size`` (:meth:`update_geometry`): a
    :class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` scaling ``room_size`` moves the start, the goal and
    the red wall with it, one scaling ``wall_prob`` must keep it in ``[0, 1]``, and the rewards can be scaled too.

    Registered as ``sb3_robust/RandomBarrier-v0`` (discrete) and ``sb3_robust/RandomBarrierContinuous-v0``
    (``continuous=True``), with a 100-step time limit and the default ``wall_mode="episode"`` (pass
    ``wall_mode="step"`` to ``gym.make`` for the other mode).

    :param room_size: Side length ``L`` of the square room, a number in ``[2, 1e6]``
    :param wall_prob: Probability, in ``[0, 1]``, that the red wall lies on the floor in an episode
        (``"episode"`` mode), or that it appears at a step while it is absent (``"step"`` mode)
    :param continuous: Use the continuous action space ``Box(-1, 1, (2,))`` instead of ``Discrete(4)``
    :param goal_reward: Reward on reaching the goal (a number in ``[-1e6, 1e6]``, ``MAX_REWARD``)
    :param step_reward: Reward of every other step that does not crash (a number in ``[-1e6, 1e6]``)
    :param crash_reward: Reward of a crash into a side wall or the red wall (a number in ``[-1e6, 1e6]``)
    :param wall_mode: When the red wall is drawn and when the robot sees it, one of ``WALL_MODES``: ``"episode"``
        (once per episode at ``reset()``, unseen until run into) or ``"step"`` (at each step while absent, seen
        from its appearance on)
    :param render_mode: None or ``"rgb_array"`` (a 200 x 200 image drawn with numpy)
    :raises TypeError: If a number is not a real number (strings and booleans included; numpy scalars are
        numbers) or ``continuous`` is not a bool
    :raises ValueError: If ``room_size`` is not in ``[2, 1e6]``, ``wall_prob`` is not in ``[0, 1]``, a reward is
        not in ``[-1e6, 1e6]``, a number is NaN or infinite,
        ``wall_mode`` is not ``"episode"`` or ``"step"`` (None and non-strings included), or ``render_mode`` is
        not None or ``"rgb_array"``
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    #: Side of the rendered image, in pixels, and width of the drawn side walls
    RENDER_SIZE, RENDER_BORDER = 200, 8

    def __init__(
        self,
        room_size: float = 10.0,
        wall_prob: float = 0.03,
        continuous: bool = False,
        goal_reward: float = 500.0,
        step_reward: float = -5.0,
        crash_reward: float = -50.0,
        wall_mode: str = "episode",
        render_mode: str | None = None,
    ) -> None:
        self.room_size = check_float("room_size", room_size, MIN_ROOM_SIZE, MAX_ROOM_SIZE)
        self.wall_prob = check_probability("wall_prob", wall_prob)
        self.continuous = check_bool("continuous", continuous)
        self.goal_reward = check_float("goal_reward", goal_reward, -MAX_REWARD, MAX_REWARD)
        self.step_reward = check_float("step_reward", step_reward, -MAX_REWARD, MAX_REWARD)
        self.crash_reward = check_float("crash_reward", crash_reward, -MAX_REWARD, MAX_REWARD)
        self.wall_mode = check_choice("wall_mode", wall_mode, WALL_MODES)
        self.render_mode = check_choice("render_mode", render_mode, (None, *self.metadata["render_modes"]))

        self._barrier = Barrier(half_size=(1.0, 1.0), center=(0.0, 0.0))  # placed by update_geometry()
        self.update_geometry()

        self.observation_space = spaces.Box(
            low=np.array([0.0, 0.0, -1.0, -1.0, 0.0], dtype=np.float32),
            high=np.ones(5, dtype=np.float32),
            dtype=np.float32,
        )
        if self.continuous:
            self.action_space: spaces.Space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        else:
            self.action_space = spaces.Discrete(len(ACTIONS))
        self._position = self._start.copy()
        self._velocity = np.zeros(2)
        self._barrier_seen = False

    # ---------------------------------------------------------------------------------------- geometry
    def update_geometry(self) -> None:
        """
        (Re)place the start, the goal and the red wall from :attr:`room_size` (they are proportional to ``L``).

        The constructor calls it; call it again after changing ``room_size`` on a built env
        (:class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` does, after every change of ``room_size``). The
        robot's position is not moved (``reset()`` puts it at the new start), and a present red wall stays present.

        :raises TypeError: If ``room_size`` is not a real number
        :raises ValueError: If ``room_size`` is not in ``[MIN_ROOM_SIZE, MAX_ROOM_SIZE]`` (``[2, 1e6]``)
        """
        size = check_float("room_size", self.room_size, MIN_ROOM_SIZE, MAX_ROOM_SIZE)
        self._start = np.array([0.5 * size, 0.1 * size])
        self._goal_center, self._goal_half_width = np.array([0.5 * size, 0.85 * size]), 0.1 * size
        self._barrier.place(half_size=(0.35 * size, 0.05 * size), center=(0.5 * size, 0.5 * size))

    @property
    def start(self) -> np.ndarray:
        """Start position ``(0.5 L, 0.1 L)`` (a copy)."""
        return self._start.copy()

    @property
    def goal_center(self) -> np.ndarray:
        """Centre ``(0.5 L, 0.85 L)`` of the goal square (a copy)."""
        return self._goal_center.copy()

    @property
    def goal_half_width(self) -> float:
        """Half-width ``0.1 L`` of the goal square."""
        return self._goal_half_width

    @property
    def goal_low(self) -> np.ndarray:
        """Lower-left corner of the closed goal square."""
        return self._goal_center - self._goal_half_width

    @property
    def goal_high(self) -> np.ndarray:
        """Upper-right corner of the closed goal square."""
        return self._goal_center + self._goal_half_width

    @property
    def barrier_low(self) -> np.ndarray:
        """Lower-left corner ``(0.15 L, 0.45 L)`` of the red wall's closed rectangle."""
        return cast(np.ndarray, self._barrier.low)  # the red wall has a fixed centre: never None

    @property
    def barrier_high(self) -> np.ndarray:
        """Upper-right corner ``(0.85 L, 0.55 L)`` of the red wall's closed rectangle."""
        return cast(np.ndarray, self._barrier.high)  # the red wall has a fixed centre: never None

    @property
    def barrier_present(self) -> bool:
        """Whether the red wall is present in this episode (seen by the robot or not: see ``wall_mode``)."""
        return self._barrier.present

    @property
    def position(self) -> np.ndarray:
        """Current position ``(x, y)``, float64, not clipped (a copy)."""
        return self._position.copy()

    @property
    def velocity(self) -> np.ndarray:
        """Current velocity ``(vx, vy)``, float64, in absolute units per step (a copy)."""
        return self._velocity.copy()

    # --------------------------------------------------------------------------------------------- MDP
    def _obs(self) -> np.ndarray:
        size = self.room_size
        (x, y), (vx, vy) = self._position.tolist(), self._velocity.tolist()  # Python floats: faster than numpy ops
        x, y = min(max(x, 0.0), size) / size, min(max(y, 0.0), size) / size  # clipped after a side crash
        # a wall that appeared is in sight ("step"); one on the floor from the start only once run into ("episode")
        barrier = 1.0 if self._barrier.present and (self.wall_mode == "step" or self._barrier_seen) else 0.0
        return np.array([x, y, vx / MAX_SPEED, vy / MAX_SPEED, barrier], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """
        Put the robot at the start, at rest, and remove the red wall; in ``"episode"`` mode, draw whether it lies on
        the floor in this episode (with probability ``wall_prob``, unseen: the observation's flag is 0).

        :param seed: Seed of the environment's random generator (the red wall's appearance draws)
        :param options: Unused
        :return: The first observation and ``{"barrier_present": ...}`` (always False in ``"step"`` mode)
        """
        super().reset(seed=seed)
        self._position = self._start.copy()
        self._velocity = np.zeros(2)
        self._barrier.remove()
        self._barrier_seen = False
        if self.wall_mode == "episode":
            # the wall lies on the floor for this whole episode, unseen until the robot runs into it
            self._barrier.try_appear(self.np_random, self.wall_prob)
        return self._obs(), {"barrier_present": self._barrier.present}

    def _new_velocity(self, action: np.ndarray | int) -> np.ndarray:
        velocity = self._velocity.copy()
        if self.continuous:
            acceleration = check_action(self.action_space, action)  # shape (2,), finite, not booleans
            return np.clip(velocity + SPEED_INCREMENT * np.clip(acceleration, -1.0, 1.0), -MAX_SPEED, MAX_SPEED)
        if not (type(action) is int and 0 <= action < len(ACTIONS)):  # the fast path: a Python int of the space
            action = check_action(self.action_space, action)  # an integer 0..3, not a boolean (True is not 1)
        axis, direction = ACTIONS[action]
        if velocity[axis] * direction < 0:
            velocity[axis] = 0.0  # the opposite direction stops the robot on that axis
        else:
            velocity[axis] = min(max(velocity[axis] + direction * SPEED_INCREMENT, -MAX_SPEED), MAX_SPEED)
        return velocity

    def step(self, action: np.ndarray | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """
        Draw the red wall's appearance (``"step"`` mode only), move the robot, then check for a crash and the goal.

        :param action: ``0..3`` (up, down, left, right), or two accelerations in ``[-1, 1]`` if ``continuous``
        :return: observation, reward (``goal_reward``, ``crash_reward`` or ``step_reward``), terminated (goal or
            crash), truncated (always False: the ``TimeLimit`` of the registration truncates), info
        :raises TypeError: If the action is a boolean (``True`` is not action 1) or, when ``continuous``, not made
            of real numbers
        :raises ValueError: If the action is not one of ``0..3`` (``1.0`` included), or, when ``continuous``, does
            not have shape ``(2,)`` (the message names both shapes) or has a NaN or infinite entry
        """
        velocity = self._new_velocity(action)  # check the action before drawing anything
        appeared = self.wall_mode == "step" and self._barrier.try_appear(self.np_random, self.wall_prob)
        self._velocity = velocity
        self._position = self._position + velocity
        (x, y), (goal_x, goal_y), size = self._position.tolist(), self._goal_center.tolist(), self.room_size
        crash_into = None
        if not (0.0 < x < size and 0.0 < y < size):
            crash_into = "side"  # left the open room
        elif self._barrier.contains(self._position):
            crash_into = "barrier"
            self._barrier_seen = True
        half = self._goal_half_width
        success = crash_into is None and abs(x - goal_x) <= half and abs(y - goal_y) <= half
        if crash_into is not None:
            reward = self.crash_reward
        elif success:
            reward = self.goal_reward
        else:
            reward = self.step_reward
        info = {
            "crash": crash_into is not None,
            "crash_into": crash_into,
            "is_success": success,
            "barrier_present": self._barrier.present,
            "barrier_appeared": appeared,
        }
        return self._obs(), reward, crash_into is not None or success, False, info

    # ------------------------------------------------------------------------------------------ render
    def render(self) -> np.ndarray | None:
        """
        Draw the room: dark grey floor, blue side walls, gold goal, red wall when present, the robot a white square.

        :return: A ``(200, 200, 3)`` uint8 image for ``render_mode="rgb_array"``; None (with Gymnasium's warning)
            when no render mode was given
        """
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'You can specify the render_mode at initialization, e.g. RandomBarrierEnv(render_mode="rgb_array")'
            )
            return None
        size, border = self.RENDER_SIZE, self.RENDER_BORDER
        image = np.empty((size, size, 3), dtype=np.uint8)
        image[:] = SIDE_WALL
        image[border : size - border, border : size - border] = FLOOR
        scale = (size - 2 * border) / self.room_size

        def pixels(low: np.ndarray, high: np.ndarray) -> tuple[slice, slice]:
            """Rows and columns of the world rectangle [low, high] (y up, so rows are flipped)."""
            col0, col1 = (border + np.array([low[0], high[0]]) * scale).round().astype(int)
            row0, row1 = (size - border - np.array([high[1], low[1]]) * scale).round().astype(int)
            clip = lambda i: int(np.clip(i, 0, size))  # noqa: E731
            return slice(clip(row0), clip(max(row1, row0 + 1))), slice(clip(col0), clip(max(col1, col0 + 1)))

        image[pixels(self.goal_low, self.goal_high)] = GOAL
        if self._barrier.present:
            image[pixels(self.barrier_low, self.barrier_high)] = BARRIER
        agent = np.clip(self._position, 0.0, self.room_size)
        half = 3 / scale  # a 6-pixel square
        image[pixels(agent - half, agent + half)] = AGENT
        return image
