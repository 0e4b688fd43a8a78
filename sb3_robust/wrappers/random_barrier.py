"""Random barriers for planar navigation envs: the red wall of the Random Barrier world, at a random place."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_robust.common.checks import check_float, check_float_sequence, check_probability
from sb3_robust.envs.random_barrier import MAX_EXTENT, MAX_REWARD, Barrier

#: How many centres are drawn, at most, for one appearance before giving up (each one covering the agent)
PLACEMENT_TRIES = 20
#: The observation key (Dict observations) that shows the barrier
BARRIER_KEY = "barrier"

Position = Callable[[Any], Sequence[float]]
Region = tuple[tuple[float, float], tuple[float, float]]


def maze_region(env: gym.Env) -> Region | None:
    """
    Extent of the free cells of a gymnasium-robotics maze (PointMaze, AntMaze): the bounding box of the cells that are
    not walls, in world coordinates.

    A cell ``(i, j)`` of ``env.unwrapped.maze`` is centred at ``x = (j + 0.5) s - x_map_center``,
    ``y = y_map_center - (i + 0.5) s`` (``s = maze_size_scaling``) and spans ``s`` along each axis; walls are the
    cells equal to 1. For ``PointMaze_UMaze`` (5 x 5 cells, the outer ring walls, ``s = 1``) it is
    ``((-1.5, -1.5), (1.5, 1.5))``.

    :param env: An environment, possibly wrapped
    :return: ``((low_x, low_y), (high_x, high_y))``, or None if the environment is not a maze
    """
    maze = getattr(env.unwrapped, "maze", None)
    needed = ("maze_map", "maze_size_scaling", "x_map_center", "y_map_center")
    if maze is None or not all(hasattr(maze, name) for name in needed):
        return None
    cells = np.array([(i, j) for i, row in enumerate(maze.maze_map) for j, cell in enumerate(row) if cell != 1])
    if len(cells) == 0:
        return None
    scale = float(maze.maze_size_scaling)
    x_low, x_high = cells[:, 1].min() * scale - maze.x_map_center, (cells[:, 1].max() + 1) * scale - maze.x_map_center
    y_low, y_high = maze.y_map_center - (cells[:, 0].max() + 1) * scale, maze.y_map_center - cells[:, 0].min() * scale
    return (float(x_low), float(y_low)), (float(x_high), float(y_high))


def _check_region(region: Any) -> np.ndarray:
    """``region`` as a (2, 2) float64 array ``[[low_x, low_y], [high_x, high_y]]`` with low < high on both axes."""
    if isinstance(region, (str, bytes)) or not isinstance(region, (Sequence, np.ndarray)):
        raise TypeError(f"region must be a pair of points ((low_x, low_y), (high_x, high_y)), got {region!r}")
    if len(region) != 2:
        raise ValueError(f"region must be a pair of points ((low_x, low_y), (high_x, high_y)), got {region!r}")
    low, high = (
        check_float_sequence(f"region[{i}]", point, -MAX_EXTENT, MAX_EXTENT) for i, point in enumerate(region)
    )  # bounded: the centre is shown in a float32 observation
    if len(low) != 2 or len(high) != 2:
        raise ValueError(f"region must be a pair of points ((low_x, low_y), (high_x, high_y)), got {region!r}")
    if not (low[0] < high[0] and low[1] < high[1]):
        raise ValueError(f"region must satisfy low < high on both axes, got {region!r}")
    return np.array([low, high], dtype=np.float64)


class RandomBarrierWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """
    Random barrier: a rectangular obstacle that appears at a random step and place; touching it ends the episode.

    The red-wall mechanism of :class:`~sb3_robust.envs.random_barrier.RandomBarrierEnv` (the same
    :class:`~sb3_robust.envs.random_barrier.Barrier`) for other planar navigation environments whose observation
    gives the agent's position, gymnasium-robotics' PointMaze first of all. At each step, while no barrier is
    present, one appears with probability ``barrier_prob`` (one draw), before the environment steps: an
    axis-aligned rectangle of half-widths ``half_size``, its centre drawn uniformly in ``region``, redrawn (up to
    ``PLACEMENT_TRIES`` = 20 times) while the rectangle covers the agent's current position; if every draw
    covers it, no barrier appears at this step. Once present the barrier stays until ``reset()``.

    If the agent's position after the step (``position_fn`` of the new observation) lies in the closed rectangle,
    the episode ends: ``terminated=True``, the reward is ``crash_penalty`` (replacing the environment's) and
    ``info["crash"]`` and ``info["barrier_crash"]`` are True. Both are False otherwise (``info["crash"]`` is True
    if the environment itself reported a crash), and ``info["barrier_present"]`` and ``info["barrier_appeared"]``
    (at this step) are added after every step (``info["barrier_present"]`` after ``reset()`` too). For
    goal-conditioned environments (PointMaze with HER), :meth:`compute_reward` gives ``crash_penalty`` for the
    transitions that touched the barrier, whatever the relabelled goal, and the environment's reward otherwise.
    Contact is tested for the position as a point (PointMaze: the ball's centre, not its radius).

    The agent sees the barrier: a ``Dict`` observation gets a key ``"barrier"``, a float32 ``Box`` of shape
    ``(3,)`` holding ``[present, centre_x, centre_y]`` (zeros while absent); a flat ``Box`` observation gets the
    same three numbers appended. The bounds are ``[0, 1]`` for ``present`` and ``region`` for the centre, widened
    to include 0 (the value while absent).

    The draws use ``self.np_random``, which a Gymnasium wrapper forwards to the environment's generator: after
    ``reset(seed=...)`` the barrier's timing and places are reproducible. (They also advance that generator, so
    the initial states of later unseeded episodes differ from those of the unwrapped environment.)

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import sb3_robust  # imports gymnasium-robotics, which registers PointMaze
        >>> from sb3_robust.wrappers import RandomBarrierWrapper
        >>> env = RandomBarrierWrapper(gym.make("PointMaze_UMaze-v3"), barrier_prob=1.0)
        >>> env.region  # the free cells of the U-maze
        ((-1.5, -1.5), (1.5, 1.5))
        >>> obs, info = env.reset(seed=0)
        >>> obs["barrier"], info["barrier_present"]
        (array([0., 0., 0.], dtype=float32), False)
        >>> obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        >>> info["barrier_present"], bool(obs["barrier"][0])
        (True, True)
        >>> env.close()

    Change logs:
        v0.1.0 - Initially added

    :param env: A planar navigation environment with a ``Box`` or ``Dict`` observation
    :param barrier_prob: Probability that the barrier appears at a step while it is absent, in ``[0, 1]``
    :param half_size: Half-widths ``(hx, hy)`` of the barrier, or one number for a square; numbers in ``(0, 1e6]``
    :param region: ``((low_x, low_y), (high_x, high_y))``, the box the barrier's centre is drawn in, with
        ``low < high`` on both axes and coordinates in ``[-1e6, 1e6]`` (``MAX_EXTENT``); default for a
        gymnasium-robotics maze: the extent of its free cells (:func:`maze_region`), required for other environments
    :param crash_penalty: Reward of the step that touches the barrier (a number in ``[-1e6, 1e6]``)
    :param position_fn: ``position_fn(obs) -> (x, y)``, the agent's position in the environment's observation;
        default: ``obs["achieved_goal"][:2]`` for a ``Dict`` observation with ``"achieved_goal"`` (PointMaze: the
        ball's position), ``obs[:2]`` for a ``Box`` observation
    :raises TypeError: If a number is not a real number (strings and booleans included), ``half_size`` or
        ``region`` is not a pair, ``position_fn`` is not callable, or the observation space is neither a 1-D
        float ``Box`` nor a ``Dict``
    :raises ValueError: If ``barrier_prob`` is not in ``[0, 1]``, a half-width is not in ``(0, 1e6]``, a region
        coordinate or ``crash_penalty`` is not in ``[-1e6, 1e6]``, a number is NaN or infinite, ``region`` does not
        have ``low < high`` or is missing for an environment that is not a maze,
        ``position_fn`` is missing for a ``Dict`` observation without ``"achieved_goal"``, or the ``Dict``
        observation already has a ``"barrier"`` key
    """

    def __init__(
        self,
        env: gym.Env,
        barrier_prob: float = 0.03,
        half_size: float | Sequence[float] = (0.5, 0.5),
        region: Region | None = None,
        crash_penalty: float = -50.0,
        position_fn: Position | None = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self,
            barrier_prob=barrier_prob,
            half_size=half_size,
            region=region,
            crash_penalty=crash_penalty,
            position_fn=position_fn,
        )
        gym.Wrapper.__init__(self, env)
        self.barrier_prob = check_probability("barrier_prob", barrier_prob)
        self._barrier = Barrier(half_size)
        self.crash_penalty = check_float("crash_penalty", crash_penalty, -MAX_REWARD, MAX_REWARD)
        if position_fn is not None and not callable(position_fn):
            raise TypeError(f"position_fn must be a callable obs -> (x, y) or None, got {position_fn!r}")
        if region is None:
            region = maze_region(env)
            if region is None:
                raise ValueError(
                    "region must be given ((low_x, low_y), (high_x, high_y)) for an environment that is not a "
                    f"gymnasium-robotics maze, got None for {env.unwrapped!r}"
                )
        self._region = _check_region(region)
        self._position_fn = self._default_position_fn(env.observation_space) if position_fn is None else position_fn
        self.observation_space = self._barrier_observation_space(env.observation_space)
        self._position = np.zeros(2)

    @staticmethod
    def _default_position_fn(space: spaces.Space) -> Position:
        if isinstance(space, spaces.Dict) and "achieved_goal" in space.spaces:
            return lambda obs: obs["achieved_goal"][:2]
        if isinstance(space, spaces.Box):
            return lambda obs: obs[:2]
        raise ValueError(
            "position_fn must be given for an observation that is neither a Box nor a Dict with 'achieved_goal', "
            f"got None for {space}"
        )

    def _barrier_observation_space(self, space: spaces.Space) -> spaces.Space:
        low = np.array([0.0, *np.minimum(self._region[0], 0.0)])
        high = np.array([1.0, *np.maximum(self._region[1], 0.0)])
        if isinstance(space, spaces.Dict):
            if BARRIER_KEY in space.spaces:
                raise ValueError(f"the observation must not have a {BARRIER_KEY!r} key already, got {space}")
            barrier = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
            return spaces.Dict({**space.spaces, BARRIER_KEY: barrier})
        if isinstance(space, spaces.Box) and len(space.shape) == 1 and np.issubdtype(space.dtype, np.floating):
            return spaces.Box(
                np.concatenate([space.low, low]).astype(space.dtype),
                np.concatenate([space.high, high]).astype(space.dtype),
                dtype=space.dtype,
            )
        raise TypeError(f"RandomBarrierWrapper needs a 1-D float Box or a Dict observation space, got {space}")

    # ------------------------------------------------------------------------------------------- state
    @property
    def region(self) -> Region:
        """The box ``((low_x, low_y), (high_x, high_y))`` the barrier's centre is drawn in."""
        (low_x, low_y), (high_x, high_y) = self._region.tolist()
        return (low_x, low_y), (high_x, high_y)

    @property
    def half_size(self) -> np.ndarray:
        """Half-widths ``(hx, hy)`` of the barrier (a copy)."""
        return self._barrier.half_size.copy()

    @property
    def barrier_present(self) -> bool:
        """Whether the barrier has appeared in this episode."""
        return self._barrier.present

    @property
    def barrier_center(self) -> np.ndarray | None:
        """Centre of the present barrier (a copy), None while it is absent."""
        center = self._barrier.center
        return None if not self._barrier.present or center is None else center.copy()

    @property
    def position(self) -> np.ndarray:
        """The agent's position in the last observation, as ``position_fn`` gives it (a copy)."""
        return self._position.copy()

    # ---------------------------------------------------------------------------------------------- MDP
    def _read_position(self, obs: Any) -> np.ndarray:
        position = np.asarray(self._position_fn(obs), dtype=np.float64).reshape(-1)
        if position.shape != (2,) or not np.all(np.isfinite(position)):
            raise ValueError(f"position_fn must return 2 finite numbers (x, y), got {position!r}")
        return position

    def _observe(self, obs: Any) -> Any:
        barrier = np.zeros(3)
        if self._barrier.present:
            barrier[0], barrier[1:] = 1.0, self._barrier.center
        if isinstance(self.observation_space, spaces.Dict):
            return {key: barrier.astype(np.float32) if key == BARRIER_KEY else obs[key] for key in self.observation_space}
        return np.concatenate([obs, barrier]).astype(self.observation_space.dtype)

    def _place(self, rng: np.random.Generator) -> np.ndarray | None:
        """A centre drawn uniformly in the region whose rectangle does not cover the agent, or None after all tries."""
        for _ in range(PLACEMENT_TRIES):
            center = rng.uniform(self._region[0], self._region[1])
            if not self._barrier.covers(self._position, center):
                return center
        return None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """
        Remove the barrier and reset the environment (whose generator the barrier draws use).

        :param seed: Seed of the environment (and so of the barrier draws)
        :param options: Passed to the environment
        :return: The first observation (barrier absent) and the environment's info with ``"barrier_present"``
        """
        self._barrier.remove()
        obs, info = self.env.reset(seed=seed, options=options)
        self._position = self._read_position(obs)
        info["barrier_present"] = False
        return self._observe(obs), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """
        Draw the barrier's appearance, step the environment, and end the episode if the agent touches the barrier.

        :param action: Passed to the environment
        :return: The transition with the barrier in the observation; on contact, reward ``crash_penalty`` and
            ``terminated=True``; ``info`` with ``"crash"``, ``"barrier_crash"``, ``"barrier_present"`` and
            ``"barrier_appeared"``
        :raises ValueError: If ``position_fn`` does not return 2 finite numbers
        """
        appeared = self._barrier.try_appear(self.np_random, self.barrier_prob, self._place)
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._position = self._read_position(obs)
        crash = self._barrier.contains(self._position)
        if crash:
            reward, terminated = self.crash_penalty, True
        info["crash"] = crash or bool(info.get("crash", False))
        info["barrier_crash"] = crash
        info["barrier_present"] = self._barrier.present
        info["barrier_appeared"] = appeared
        return self._observe(obs), reward, terminated, truncated, info

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """
        Goal-conditioned reward (for HER's relabelling): the environment's ``compute_reward``, replaced by
        ``crash_penalty`` where the agent touched the barrier (``info["barrier_crash"]``), whatever the goal.

        :param achieved_goal: Achieved goal(s), one or a batch
        :param desired_goal: Desired goal(s), one or a batch
        :param info: The step's info dict, or a sequence (array) of info dicts for a batch
        :return: The reward(s), a float or an array like the environment's
        :raises AttributeError: If the environment has no ``compute_reward`` (it is not goal-conditioned)
        """
        reward = self.env.get_wrapper_attr("compute_reward")(achieved_goal, desired_goal, info)
        if isinstance(info, dict):
            return self.crash_penalty if info.get("barrier_crash", False) else reward
        crashed = np.array([bool(item.get("barrier_crash", False)) for item in info], dtype=bool)
        return np.where(crashed, self.crash_penalty, reward)
