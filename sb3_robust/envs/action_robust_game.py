"""
The exact optimum of the action-robust games of Tessler et al. (2019) on the double integrator, by dynamic
programming on a state grid.

ActionRobustDDPG trains an actor against an adversary. In the PR-MDP (probabilistic robust) the adversary's action
``ubar`` replaces the actor's ``u`` with probability ``alpha``; in the NR-MDP (noisy robust) the applied action is
``a = (1 - alpha) u + alpha ubar``. Both actions lie in ``[-L, L]`` (``L = action_limit``), the actor minimises the
expected discounted cost ``sum_t gamma^t c(x_t, a_t)``, ``c(x, a) = x^T Q x + a^T R a``, the adversary maximises it.
On the :class:`~sb3_robust.envs.double_integrator.DoubleIntegratorEnv` (``n_dof = 1``: state ``x = (q, dq)``,
``x' = A x + B a``) the game is solved backwards over the finite horizon ``H``:

.. code-block:: text

    V_H = 0,    Q_t(x, a) = c(x, a) + gamma V_{t+1}(A x + B a)
    PR:  V_t(x) = (1 - alpha) min_u Q_t(x, u) + alpha max_ubar Q_t(x, ubar)
    NR:  V_t(x) = min_u max_ubar Q_t(x, (1 - alpha) u + alpha ubar)

Why this is the game's value and how it is computed:

- **PR: a saddle point in pure strategies.** The coin decides which player's action is applied, after both have
  chosen, so the expected cost of the pair ``(u, ubar)`` is ``(1 - alpha) Q_t(x, u) + alpha Q_t(x, ubar)``: a sum of
  a term of ``u`` alone and a term of ``ubar`` alone. Its min over ``u`` of the max over ``ubar`` and its max-min are
  the same number, attained by the pure strategies ``u*_t(x) = argmin Q_t(x, .)``, ``ubar*_t(x) = argmax Q_t(x, .)``,
  and ``ubar*`` does not depend on ``u``.
- **NR: the actor moves first.** ``V_t`` is the min-max (the adversary best-responds to the actor's action, as it
  does in the env, :class:`~sb3_robust.envs.double_integrator.DoubleIntegratorEnv` with ``adversary="noisy"``).
  Against that adversary every actor's expected cost is at least ``V`` (by induction over ``t``), with equality for
  the actor ``u*_t(x) = argmin_u max_ubar Q_t(x, (1 - alpha) u + alpha ubar)``. (Since ``Q_t`` is convex in ``u``
  and the adversary's best response lies at one of two endpoints, the min-max is also the value of the game in which
  the adversary mixes over ``{-L, L}`` without seeing ``u``, by Sion's theorem; a deterministic adversary that does
  not see ``u`` could be exploited.)
- **Convexity: two candidates for the adversary.** ``V_H = 0`` is convex; if ``V_{t+1}`` is convex then
  ``Q_t(x, a)`` is jointly convex in ``(x, a)`` (``c`` is convex, the dynamics are linear), so its partial minimum
  over ``u`` in an interval is convex in ``x``, its maximum over ``ubar`` is convex in ``x`` and a convex
  combination of convex functions is convex: ``V_t`` is convex (NR: ``max_ubar Q_t(x, (1 - alpha) u + alpha ubar)``
  is jointly convex in ``(x, u)``, its minimum over ``u`` convex in ``x``). A convex function of ``ubar`` on an
  interval is largest at an endpoint, so the adversary's maximum is over ``ubar in {-L, L}``, exactly.
- **The actor's minimisation** is a convex 1-D problem (NR: of the max of two convex functions): a dense grid of
  :data:`N_DENSE_ACTIONS` actions over ``[-L, L]``, then golden-section search (:data:`N_GOLDEN_STEPS` steps)
  in the bracket around the best grid action, vectorised over all grid states at once, keeping the best of every
  point evaluated (so the refinement never does worse than the grid).

Representation of ``V_t``: the exact unconstrained LQR value ``x^T P_t x`` (the Riccati recursion of
:meth:`~sb3_robust.envs.double_integrator.DoubleIntegratorEnv.lqr_gain`, the game's value at ``alpha = 0`` where
the torque limit does not bind) plus a residual ``W_t(x) = V_t(x) - x^T P_t x`` tabulated on a 2-D grid of
``(q, dq)`` (:class:`StateGrid`: finer near the origin, coarser far out) and interpolated bilinearly
(``scipy.ndimage.map_coordinates`` of order 1). The quadratic carries the curvature, so the grid only has to
resolve the residual (zero at ``alpha = 0`` wherever the limit does not bind: the solver then reproduces the LQR
value to round-off). **Outside the grid** the residual is clamped (the value at the nearest point of the box's edge)
while the quadratic stays exact: a quadratic extrapolation of ``V``. The game is symmetric under ``x -> -x``, so on
a symmetric grid half of it is solved and the other half mirrored.

Accuracy, with the default grid (:func:`default_grid`, 121 x 121) on ``DoubleIntegrator-v0`` with
``action_limit=6``: at ``alpha = 0`` the value is the LQR's to a relative ``1e-8`` in expectation over the initial
box and ``2e-5`` at worst over it. The NR game's paths stay in the initial box and its value is converged to
``1e-5`` (121, 201 and 281 points per axis agree). The PR game is rougher: every adversary move adds a kink to
``V`` (the max of two branches), and the bilinear interpolation of a convex function lies above it, so the value is
biased upwards, by about 0.5 % at ``alpha = 0.05`` and ``0.1``, 1 % at ``0.2`` and 2 % at ``0.3`` (estimated from
the values on 121, 201 and 281 points per axis; the bias shrinks about as ``1 / n`` at small ``alpha``, as
``1 / n^2`` at ``0.3``). Compare a policy with the game on the same grid: :func:`policy_game_cost` shares the
representation and its bias, and ``default_grid(env, (281, 281))`` tightens both (about 5 times the solve time).

Example:

.. code-block:: python

    import gymnasium as gym

    import sb3_robust  # noqa: F401  (registers DoubleIntegrator-v0)
    from sb3_robust.envs.action_robust_game import policy_game_cost, solve_action_robust_game

    env = gym.make("DoubleIntegrator-v0", action_limit=6.0).unwrapped
    game = solve_action_robust_game(env, alpha=0.1, mixture="probabilistic")
    game.expected_value()  # the game's value from the initial box (a cost, > 0)
    gains = env.lqr_gain()
    lqr = policy_game_cost(game, lambda x, t: -x @ gains[t].T, time_varying=True)
    lqr.expected_value() / game.expected_value()  # >= 1: the LQR actor's worst case under the adversary
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from scipy.ndimage import map_coordinates

from sb3_robust.common.checks import (
    check_bool,
    check_choice,
    check_float_sequence,
    check_int,
    check_int_sequence,
    check_interval,
    check_probability,
)

if TYPE_CHECKING:
    from sb3_robust.envs.double_integrator import DoubleIntegratorEnv

#: The two games: ``"probabilistic"`` (PR-MDP) and ``"noisy"`` (NR-MDP)
MIXTURES = ("probabilistic", "noisy")
#: Default number of grid points along ``q`` and along ``dq``
DEFAULT_SIZES = (121, 121)
#: The default grid's half-widths along ``q`` and ``dq``, in units of ``max(corner, 2 L dt)``, and its stretch
#: scale, in units of ``corner`` (the largest magnitude of the initial box's corners; :func:`default_grid`)
Q_BOX, DQ_BOX, SCALE = 20.0, 8.0, 0.4
#: Fewest grid points allowed along each axis
MIN_GRID_POINTS = 11
#: Actions of the actor's dense search over ``[-L, L]`` (before the golden-section refinement)
N_DENSE_ACTIONS = 9
#: Golden-section steps after the dense search: the bracket of two grid spacings shrinks by ``0.618^steps``
#: (``2 L / 4 * 0.618^16 ~ 2e-4 L``; the value's error is second order in it: ``~1e-8 L^2``)
N_GOLDEN_STEPS = 16
#: Default number of adversary actions tried by :func:`policy_game_cost` (evenly spaced over ``[-L, L]``,
#: the endpoints included)
DEFAULT_ADVERSARY_CANDIDATES = 9
#: Midpoints per axis of the quadrature of :meth:`GameCost.expected_value`
N_QUADRATURE = 400
#: Solved games kept in memory (least recently used dropped first)
CACHE_SIZE = 8

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # 0.618...
_CACHE: OrderedDict[tuple[Any, ...], ActionRobustGame] = OrderedDict()

Actor = Callable[..., np.ndarray]  # actor(states) or actor(states, t) -> actions, vectorised over states


@dataclass(frozen=True)
class StateGrid:
    """
    A grid of the state ``(q, dq)``, stretched by ``asinh``: along each axis the nodes are
    ``s sinh(xi)`` for ``xi`` evenly spaced from ``asinh(low / s)`` to ``asinh(high / s)``, with the scale ``s``
    of the axis. Near the origin (``|x| << s``) the nodes are about evenly spaced, ``s`` times the ``xi`` spacing
    apart; beyond ``s`` the spacing grows in proportion to ``|x|``, so a box large enough for the rare long
    excursions of the PR game costs few nodes. A large ``s`` gives an even grid. Values are interpolated bilinearly
    in ``(q, dq)`` between the nodes (a convex combination of the four surrounding nodes' values, hence monotone: a
    larger table interpolates larger everywhere) and clamped outside the box (the value at the nearest point of the
    box's edge).

    :param bounds: The box ``((q_low, q_high), (dq_low, dq_high))``
    :param sizes: Grid points ``(n_q, n_dq)``, each at least ``MIN_GRID_POINTS``
    :param scales: The stretch scales ``(s_q, s_dq)``, each > 0
    :raises TypeError: If an argument is of the wrong kind
    :raises ValueError: If a size is below ``MIN_GRID_POINTS``, a box is empty or a scale is not positive
    """

    bounds: tuple[tuple[float, float], tuple[float, float]]
    sizes: tuple[int, int]
    scales: tuple[float, float]

    def __post_init__(self) -> None:
        bounds = self.bounds
        if isinstance(bounds, (str, bytes)) or not isinstance(bounds, Sequence) or len(bounds) != 2:
            raise TypeError(f"bounds must be a pair ((q_low, q_high), (dq_low, dq_high)), got {bounds!r}")
        box = tuple(check_interval(f"bounds[{axis}]", bounds[axis]) for axis in range(2))
        for axis, (low, high) in enumerate(box):
            if not low < high:
                raise ValueError(f"bounds[{axis}] must satisfy low < high, got {bounds!r}")
        sizes = check_int_sequence("sizes", self.sizes, low=MIN_GRID_POINTS)
        scales = check_float_sequence("scales", self.scales, low=0.0, low_open=True)
        for name, values, given in (("sizes", sizes, self.sizes), ("scales", scales, self.scales)):
            if len(values) != 2:
                raise ValueError(f"{name} must be a pair (q, dq), got {given!r}")
        object.__setattr__(self, "bounds", box)
        object.__setattr__(self, "sizes", sizes)
        object.__setattr__(self, "scales", scales)

    def nodes(self, axis: int) -> np.ndarray:
        """
        The nodes along one axis.

        :param axis: 0 for ``q``, 1 for ``dq``
        :return: Shape ``(n,)``, increasing, from ``low`` to ``high``
        """
        (low, high), n, scale = self.bounds[axis], self.sizes[axis], self.scales[axis]
        nodes = scale * np.sinh(np.linspace(np.arcsinh(low / scale), np.arcsinh(high / scale), n))
        nodes[0], nodes[-1] = low, high  # exact ends
        if self.symmetric:
            nodes = (nodes - nodes[::-1]) / 2  # exactly odd: node k is minus node n - 1 - k
        return nodes

    @property
    def symmetric(self) -> bool:
        """Whether the box is centred on the origin, so that the grid is symmetric under ``x -> -x``."""
        return all(low == -high for low, high in self.bounds)

    def states(self) -> np.ndarray:
        """
        The grid points as states.

        :return: Shape ``(n_q, n_dq, 2)``: ``[i, j] = (nodes(0)[i], nodes(1)[j])``
        """
        q, dq = np.meshgrid(self.nodes(0), self.nodes(1), indexing="ij")
        return np.stack([q, dq], axis=-1)

    @cached_property
    def axis_maps(self) -> tuple[AxisMap, AxisMap]:
        """The maps from a value on each axis to its fractional node index (:func:`_coordinate`)."""
        maps = []
        for axis in range(2):
            (low, high), n, scale = self.bounds[axis], self.sizes[axis], self.scales[axis]
            xi_low = float(np.arcsinh(low / scale))
            maps.append((scale, xi_low, (float(np.arcsinh(high / scale)) - xi_low) / (n - 1), self.nodes(axis)))
        return maps[0], maps[1]

    def coordinates(self, states: np.ndarray) -> np.ndarray:
        """
        Fractional node indices of states, clamped to the box (``scipy.ndimage.map_coordinates`` input): the index
        ``k`` of the cell and the position in it, linear in ``x`` (``k + (x - x_k) / (x_{k+1} - x_k)``), so that the
        interpolation of order 1 is bilinear in ``(q, dq)``.

        :param states: Shape ``(..., 2)``
        :return: Shape ``(2, ...)``
        """
        return np.stack([_coordinate(states[..., axis], *self.axis_maps[axis]) for axis in range(2)])


AxisMap = tuple[float, float, float, np.ndarray]  # (s, xi_low, xi step, nodes) of one axis of a StateGrid


def _coordinate(values: np.ndarray, scale: float, xi_low: float, step: float, nodes: np.ndarray) -> np.ndarray:
    """
    The fractional node index of ``values`` on one axis: the cell ``k`` from the stretched coordinate
    ``(asinh(x / s) - xi_low) / step`` (no search), then the position in the cell, linear in ``x``; clamped to
    ``[0, n - 1]`` (outside the box the nearest edge's value).
    """
    last = len(nodes) - 1
    cell = np.clip(np.floor((np.arcsinh(values / scale) - xi_low) / step), 0, last - 1).astype(np.intp)
    left = nodes[cell]
    return np.clip(cell + (values - left) / (nodes[cell + 1] - left), 0.0, last)


@dataclass(frozen=True, eq=False)
class GameCost:
    """
    A cost-to-go ``V_t(x)`` of the double-integrator game, ``t = 0 .. H``: the exact quadratic ``x^T P_t x`` plus a
    residual ``W_t`` interpolated bilinearly on a ``(q, dq)`` grid and clamped outside it (module docstring).
    Costs are positive (the env's reward is their negative).

    :param alpha: The adversary's power ``alpha`` in ``[0, 1]``
    :param mixture: ``"probabilistic"`` (PR-MDP) or ``"noisy"`` (NR-MDP)
    :param A: Dynamics matrix, shape ``(2, 2)``
    :param B: Input matrix, shape ``(2, 1)``
    :param Q: State-cost matrix, shape ``(2, 2)``
    :param R: Action-cost matrix, shape ``(1, 1)``
    :param action_limit: Both players' action bound ``L``
    :param gamma: Discount factor
    :param horizon: Number of steps ``H``
    :param init_low: Lower corner of the uniform initial box, shape ``(2,)``
    :param init_high: Upper corner of the uniform initial box, shape ``(2,)``
    :param grid: The state grid
    :param P: Quadratic part ``P_t``, shape ``(H + 1, 2, 2)`` (``P_H = 0``)
    :param W: Residual ``W_t`` at the grid points, shape ``(H + 1, n_q, n_dq)`` (``W_H = 0``)
    """

    alpha: float
    mixture: str
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    action_limit: float
    gamma: float
    horizon: int
    init_low: np.ndarray
    init_high: np.ndarray
    grid: StateGrid
    P: np.ndarray
    W: np.ndarray

    def values(self) -> np.ndarray:
        """
        ``V_t`` at the grid points for every ``t``.

        :return: Shape ``(H + 1, n_q, n_dq)``
        """
        states = self.grid.states()
        quadratic = np.einsum("ijk,tkl,ijl->tij", states, self.P, states)  # (H + 1, n_q, n_dq)
        return quadratic + self.W

    def value(self, x: np.ndarray, t: int = 0) -> float | np.ndarray:
        """
        The cost-to-go ``V_t(x)``.

        :param x: A state of shape ``(2,)`` or states of shape ``(..., 2)``
        :param t: The step, in ``[0, H]``
        :return: A float for one state, else an array of shape ``x.shape[:-1]``
        :raises ValueError: If ``x`` does not end in a dimension of 2 or ``t`` is out of range
        :raises TypeError: If ``t`` is not an integer
        """
        states = _states(x)
        t = check_int("t", t, 0, self.horizon)
        values = self._value(states.reshape(-1, 2), t).reshape(states.shape[:-1])
        return float(values) if states.ndim == 1 else values

    def expected_value(self) -> float:
        """
        ``E[V_0(x_0)]`` for ``x_0`` uniform in the initial box: the quadratic part exactly (``tr(P_0 S) + m^T P_0
        m``, ``m`` the mean and ``S`` the covariance of the box), the residual by the midpoint rule on an
        ``N_QUADRATURE x N_QUADRATURE`` tensor grid of the box (deterministic; the residual is piecewise bilinear,
        so the rule's error is far below the grid's).

        :return: The expected cost (a positive number)
        """
        mean = (self.init_low + self.init_high) / 2
        variance = (self.init_high - self.init_low) ** 2 / 12
        quadratic = float(np.sum(np.diag(self.P[0]) * variance) + mean @ self.P[0] @ mean)
        fractions = (np.arange(N_QUADRATURE) + 0.5) / N_QUADRATURE
        q = self.init_low[0] + fractions * (self.init_high[0] - self.init_low[0])
        dq = self.init_low[1] + fractions * (self.init_high[1] - self.init_low[1])
        states = np.stack(np.meshgrid(q, dq, indexing="ij"), axis=-1)  # (N_QUADRATURE, N_QUADRATURE, 2)
        return quadratic + float(np.mean(self._residual(states, 0)))

    # ------------------------------------------------------------------------------------------- internals
    def _residual(self, states: np.ndarray, t: int) -> np.ndarray:
        """``W_t`` at ``states`` of shape ``(..., 2)``: bilinear inside the grid, clamped outside it."""
        return map_coordinates(self.W[t], self.grid.coordinates(states), order=1, mode="nearest")

    def _value(self, states: np.ndarray, t: int) -> np.ndarray:
        """``V_t`` at ``states`` of shape ``(..., 2)``."""
        quadratic = np.einsum("...k,kl,...l->...", states, self.P[t], states)
        return quadratic + self._residual(states, t)

    def _q_value(self, states: np.ndarray, actions: np.ndarray, t: int) -> np.ndarray:
        """
        ``Q_t(x, a) = c(x, a) + gamma V_{t+1}(A x + B a)`` for the applied actions ``a``.

        :param states: Shape ``(N, 2)``
        :param actions: Shape ``(N,)`` or ``(N, M)`` (``M`` actions per state)
        :param t: The step, in ``[0, H)``
        :return: The shape of ``actions``
        """
        return self._lookahead(states, t)(actions)

    def _lookahead(self, states: np.ndarray, t: int) -> Callable[[np.ndarray], np.ndarray]:
        """
        ``a -> Q_t(x, a)`` at fixed ``states`` (shape ``(N, 2)``), for many actions: with ``x' = A x + B a``,
        ``c(x, a) + gamma x'^T P_{t+1} x' = k0 + k1 a + k2 a^2`` is computed once per state, so each call costs the
        grid coordinates of ``x'`` and one interpolation of ``W_{t+1}`` per action.

        :param states: Shape ``(N, 2)``
        :param t: The step, in ``[0, H)``
        :return: A function of actions of shape ``(N,)`` or ``(N, M)`` returning ``Q_t`` of the same shape
        """
        P, b, gamma = self.P[t + 1], self.B[:, 0], self.gamma
        free = states @ self.A.T  # (N, 2): A x, the next state at a = 0
        k0 = np.einsum("nk,kl,nl->n", states, self.Q, states) + gamma * np.einsum("nk,kl,nl->n", free, P, free)
        k1 = 2.0 * gamma * free @ P @ b
        k2 = self.R[0, 0] + gamma * b @ P @ b
        (q_map, dq_map), residual = self.grid.axis_maps, self.W[t + 1]

        def q_value(actions: np.ndarray) -> np.ndarray:
            column = (slice(None),) + (None,) * (actions.ndim - 1)  # (N,) -> (N, 1) against (N, M)
            q_index, dq_index = (*column, 0), (*column, 1)
            i = _coordinate(free[q_index] + b[0] * actions, *q_map)  # the grid coordinates of x' = A x + B a
            j = _coordinate(free[dq_index] + b[1] * actions, *dq_map)
            interpolated = map_coordinates(residual, np.stack([i, j]), order=1, mode="nearest")
            return k0[column] + actions * (k1[column] + k2 * actions) + gamma * interpolated

        return q_value


@dataclass(frozen=True, eq=False)
class ActionRobustGame(GameCost):
    """
    The solved game (:func:`solve_action_robust_game`): its value ``V_t`` (:class:`GameCost`) and its saddle-point
    strategies.

    :param alpha: The adversary's power ``alpha`` in ``[0, 1]``
    :param mixture: ``"probabilistic"`` (PR-MDP) or ``"noisy"`` (NR-MDP)
    :param A: Dynamics matrix, shape ``(2, 2)``
    :param B: Input matrix, shape ``(2, 1)``
    :param Q: State-cost matrix, shape ``(2, 2)``
    :param R: Action-cost matrix, shape ``(1, 1)``
    :param action_limit: Both players' action bound ``L``
    :param gamma: Discount factor
    :param horizon: Number of steps ``H``
    :param init_low: Lower corner of the uniform initial box, shape ``(2,)``
    :param init_high: Upper corner of the uniform initial box, shape ``(2,)``
    :param grid: The state grid
    :param P: Quadratic part ``P_t``, shape ``(H + 1, 2, 2)`` (``P_H = 0``)
    :param W: Residual ``W_t`` at the grid points, shape ``(H + 1, n_q, n_dq)`` (``W_H = 0``)
    :param actor_table: The optimal actor's action ``u*_t`` at the grid points, shape ``(H, n_q, n_dq)``
    """

    actor_table: np.ndarray

    def actor_action(self, x: np.ndarray, t: int) -> float | np.ndarray:
        """
        The optimal actor's action ``u*_t(x)``, interpolated bilinearly in the table of the actions computed at the
        grid points (clamped outside the grid, where the actor is saturated at ``+-L`` in practice).

        :param x: A state of shape ``(2,)`` or states of shape ``(..., 2)``
        :param t: The step, in ``[0, H)``
        :return: A float for one state, else an array of shape ``x.shape[:-1]``
        :raises ValueError: If ``x`` does not end in a dimension of 2 or ``t`` is out of range
        :raises TypeError: If ``t`` is not an integer
        """
        states = _states(x)
        t = check_int("t", t, 0, self.horizon - 1)
        coordinates = self.grid.coordinates(states.reshape(-1, 2))  # (2, N)
        actions = map_coordinates(self.actor_table[t], coordinates, order=1, mode="nearest").reshape(states.shape[:-1])
        return float(actions) if states.ndim == 1 else actions

    def adversary_action(self, x: np.ndarray, t: int, action: float | np.ndarray | None = None) -> float | np.ndarray:
        """
        The adversary's best response ``ubar`` in ``{-L, L}``, by a one-step look-ahead on ``V_{t+1}`` at ``x``
        itself (no interpolation of a policy: the response jumps on a switching curve).

        PR: ``argmax_ubar Q_t(x, ubar)``, which does not depend on the actor's action (``action`` is ignored). NR:
        ``argmax_ubar Q_t(x, (1 - alpha) u + alpha ubar)``, the response to the actor's action ``u`` (default: the
        optimal actor's, where the two candidates are typically tied: the optimal actor equalises them). Ties go to
        ``+L``.

        :param x: A state of shape ``(2,)`` or states of shape ``(..., 2)``
        :param t: The step, in ``[0, H)``
        :param action: The actor's (clipped) action ``u``, a number or one per state (NR only; default ``u*_t(x)``)
        :return: A float for one state, else an array of shape ``x.shape[:-1]``
        :raises ValueError: If ``x`` does not end in a dimension of 2 or ``t`` is out of range
        :raises TypeError: If ``t`` is not an integer
        """
        states = _states(x)
        t = check_int("t", t, 0, self.horizon - 1)
        flat = states.reshape(-1, 2)
        limit = self.action_limit
        candidates = np.array([limit, -limit])
        if self.mixture == "probabilistic":
            applied = np.broadcast_to(candidates, (len(flat), 2))
        else:
            u = self.actor_action(flat, t) if action is None else np.asarray(action, dtype=np.float64)
            u = np.broadcast_to(u, states.shape[:-1]).reshape(-1)
            applied = (1.0 - self.alpha) * u[:, None] + self.alpha * candidates  # (N, 2)
        q_values = self._q_value(flat, np.ascontiguousarray(applied), t)  # (N, 2)
        best = candidates[np.argmax(q_values, axis=1)].reshape(states.shape[:-1])
        return float(best) if states.ndim == 1 else best


# ------------------------------------------------------------------------------------------------- solver
def default_grid(env: DoubleIntegratorEnv, sizes: Sequence[int] = DEFAULT_SIZES) -> StateGrid:
    """
    The default state grid of an env: centred on the origin (the game is symmetric under ``x -> -x``), ``|q| <=
    Q_BOX d`` and ``|dq| <= DQ_BOX d`` with ``d = max(corner, 2 L dt)`` (``corner`` the largest magnitude of the
    initial box's corners, ``L dt`` the largest change of ``dq`` in one step), stretched with the scale ``SCALE
    corner`` on both axes (nodes about ``0.03 corner`` apart at the origin, ``0.08 corner`` at the initial box's edge
    with the default sizes).

    The box is made for the PR game's excursions: there the adversary's action replaces the actor's at random, and a
    run of replacements drives the state far out. With ``action_limit=6`` (box ``|q| <= 24``, ``|dq| <= 9.6``) the
    saddle paths of 3000 episodes from the initial box reach ``|q| = 5.0, |dq| = 4.3`` at ``alpha = 0.1`` and ``9.2,
    6.3`` at ``0.2``, inside the box; at ``0.3`` a few of them leave it (to ``31, 11``), where the value is
    extrapolated. In the NR game the saddle paths stay in the initial box. A state outside the box has the quadratic
    part of its value exactly and the residual of the nearest point of the box's edge.

    :param env: The double-integrator env
    :param sizes: Grid points ``(n_q, n_dq)``
    :return: The grid
    :raises TypeError: If ``env`` is not a double-integrator env
    :raises ValueError: If ``env.n_dof != 1`` or a size is below ``MIN_GRID_POINTS``
    """
    env = _check_env(env)
    corner = float(np.max(np.abs(np.concatenate([env.init_low, env.init_high]))))
    corner = corner if corner > 0 else 1.0  # an initial box reduced to the origin: unit scale
    d = float(f"{max(corner, 2.0 * env.action_limit * env.dt):.12g}")  # 2 * 6 * 0.1 = 1.2, not 1.2000000000000002
    grid_sizes = cast(tuple[int, int], tuple(sizes))  # StateGrid checks them: two integers >= MIN_GRID_POINTS
    return StateGrid(((-Q_BOX * d, Q_BOX * d), (-DQ_BOX * d, DQ_BOX * d)), grid_sizes, (SCALE * corner, SCALE * corner))


def _states(x: Any) -> np.ndarray:
    states = np.asarray(x, dtype=np.float64)
    if states.ndim == 0 or states.shape[-1] != 2:
        raise ValueError(f"x must be a state of shape (2,) or states of shape (..., 2), got shape {states.shape}")
    return states


def _check_env(env: Any, name: str = "env") -> DoubleIntegratorEnv:
    from sb3_robust.envs.double_integrator import DoubleIntegratorEnv

    unwrapped = getattr(env, "unwrapped", env)
    if not isinstance(unwrapped, DoubleIntegratorEnv):
        raise TypeError(f"{name} must be a DoubleIntegratorEnv (or a wrapper of one), got {env!r}")
    if unwrapped.n_dof != 1:
        raise ValueError(f"{name} must have n_dof=1 (a 2-D state grid), got n_dof={unwrapped.n_dof}")
    return unwrapped


def _check_grid(grid: Any, env: DoubleIntegratorEnv, name: str = "grid") -> StateGrid:
    if grid is None:
        return default_grid(env)
    if not isinstance(grid, StateGrid):
        raise TypeError(f"{name} must be a StateGrid or None, got {grid!r}")
    for axis in range(2):
        low, high = grid.bounds[axis]
        if not (low <= env.init_low[axis] and env.init_high[axis] <= high):
            raise ValueError(
                f"{name} must contain the initial box [{env.init_low[axis]}, {env.init_high[axis]}] on axis {axis}, "
                f"got bounds {grid.bounds}"
            )
    return grid


def _lqr_quadratics(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, gamma: float, horizon: int) -> np.ndarray:
    """``P_t``, ``t = 0 .. H``, of the unconstrained discounted LQR (the Riccati recursion of ``lqr_gain``)."""
    P = np.zeros((horizon + 1, 2, 2))  # P_H = 0
    for t in reversed(range(horizon)):
        K = np.linalg.solve(R + gamma * B.T @ P[t + 1] @ B, gamma * B.T @ P[t + 1] @ A)
        closed = A - B @ K
        P[t] = Q + K.T @ R @ K + gamma * closed.T @ P[t + 1] @ closed
    return P


def _minimise(objective: Callable[[np.ndarray], np.ndarray], n_states: int, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """
    ``min_u objective(u)`` over ``u in [-limit, limit]`` for ``n_states`` convex 1-D problems at once.

    A dense grid of ``N_DENSE_ACTIONS`` actions, then golden-section search in the bracket of the two grid spacings
    around each problem's best grid action; the best of every point evaluated is returned.

    :param objective: actions of shape ``(n_states,)`` or ``(n_states, M)`` -> values of the same shape
    :param n_states: number of problems
    :param limit: the action bound
    :return: the minimisers and the minima, each of shape ``(n_states,)``
    """
    dense = np.linspace(-limit, limit, N_DENSE_ACTIONS)
    values = objective(np.ascontiguousarray(np.broadcast_to(dense, (n_states, N_DENSE_ACTIONS))))  # (N, M)
    best_index = np.argmin(values, axis=1)
    rows = np.arange(n_states)
    best_u, best_value = dense[best_index], values[rows, best_index]
    low = dense[np.maximum(best_index - 1, 0)]
    high = dense[np.minimum(best_index + 1, N_DENSE_ACTIONS - 1)]
    c = high - _GOLDEN * (high - low)
    d = low + _GOLDEN * (high - low)
    fc, fd = objective(c), objective(d)
    for _ in range(N_GOLDEN_STEPS):
        # f(c) < f(d): the minimum lies in [low, d], d moves to c and a new c is drawn; else in [c, high], c moves
        # to d and a new d is drawn. One new evaluation per step, for every problem.
        left = fc < fd
        low, high = np.where(left, low, c), np.where(left, d, high)
        c, d = np.where(left, high - _GOLDEN * (high - low), d), np.where(left, c, low + _GOLDEN * (high - low))
        new_value = objective(np.where(left, c, d))
        fc, fd = np.where(left, new_value, fd), np.where(left, fc, new_value)
        for point, value in ((c, fc), (d, fd)):
            better = value < best_value
            best_u, best_value = np.where(better, point, best_u), np.where(better, value, best_value)
    return best_u, best_value


def _model(env: DoubleIntegratorEnv, horizon: int | None, gamma: float | None) -> dict[str, Any]:
    horizon, gamma = env._oracle_args(horizon, gamma)
    return {
        "A": np.array(env.A, dtype=np.float64),
        "B": np.array(env.B, dtype=np.float64),
        "Q": np.array(env.Q, dtype=np.float64),
        "R": np.array(env.R, dtype=np.float64),
        "action_limit": float(env.action_limit),
        "gamma": gamma,
        "horizon": horizon,
        "init_low": np.array(env.init_low, dtype=np.float64),
        "init_high": np.array(env.init_high, dtype=np.float64),
    }


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def solve_action_robust_game(
    env: DoubleIntegratorEnv,
    alpha: float,
    mixture: str = "probabilistic",
    grid: StateGrid | None = None,
    horizon: int | None = None,
    gamma: float | None = None,
) -> ActionRobustGame:
    """
    Solve the PR-MDP or NR-MDP game of ``env`` (``n_dof = 1``) by backward dynamic programming on a state grid (module
    docstring), or return the cached solution of the same problem.

    The solution is cached by the env's parameters (``A``, ``B``, ``Q``, ``R``, ``action_limit``, the initial box),
    ``gamma``, ``horizon``, ``alpha``, ``mixture`` and ``grid``: several env instances (and the env's own
    adversary, ``DoubleIntegratorEnv(adversary=...)``) share one solve. The default grid solves the default env in a
    few seconds per game on one core (the NR game evaluates two candidate actions per actor action: about twice as
    long as PR).

    :param env: A :class:`~sb3_robust.envs.double_integrator.DoubleIntegratorEnv` with ``n_dof=1`` (or a wrapper)
    :param alpha: The adversary's power, in ``[0, 1]``
    :param mixture: ``"probabilistic"`` (PR-MDP: ``ubar`` replaces ``u`` with probability ``alpha``) or ``"noisy"``
        (NR-MDP: ``a = (1 - alpha) u + alpha ubar``)
    :param grid: The state grid, whose box contains the initial box (default: :func:`default_grid`)
    :param horizon: Number of steps ``H`` (default: the env's ``horizon``)
    :param gamma: Discount (default: the env's ``gamma``)
    :return: The solved game
    :raises TypeError: If ``env`` is not a double-integrator env, or an argument is of the wrong kind
    :raises ValueError: If ``env.n_dof != 1``, ``alpha`` is not in ``[0, 1]``, ``mixture`` is unknown, the grid does
        not contain the initial box, ``horizon < 1`` or ``gamma`` is not in ``(0, 1]``
    """
    env = _check_env(env)
    alpha = check_probability("alpha", alpha)
    mixture = check_choice("mixture", mixture, MIXTURES)
    grid = _check_grid(grid, env)
    model = _model(env, horizon, gamma)
    key = (
        *(model[name].tobytes() for name in ("A", "B", "Q", "R", "init_low", "init_high")),
        model["action_limit"],
        model["gamma"],
        model["horizon"],
        alpha,
        mixture,
        grid,
    )
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    game = _solve(model, alpha, mixture, grid)
    _CACHE[key] = game
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return game


def _solve(
    model: dict[str, Any],
    alpha: float,
    mixture: str,
    grid: StateGrid,
) -> ActionRobustGame:
    horizon, limit, sizes = model["horizon"], model["action_limit"], grid.sizes
    P = _lqr_quadratics(model["A"], model["B"], model["Q"], model["R"], model["gamma"], horizon)
    W = np.zeros((horizon + 1, *sizes))  # W_H = 0
    actor_table = np.zeros((horizon, *sizes))
    game = ActionRobustGame(alpha=alpha, mixture=mixture, **model, grid=grid, P=P, W=W, actor_table=actor_table)
    all_states = grid.states().reshape(-1, 2)  # (N, 2), N = n_q n_dq; row N - 1 - k is minus row k if symmetric
    # The game is symmetric under x -> -x (linear dynamics, even cost, symmetric action box): if V_{t+1} is even,
    # Q_t(-x, -a) = Q_t(x, a), so V_t is even and u*_t(-x) = -u*_t(x). On a symmetric grid the first half of the rows
    # (and the middle one) suffices; the rest is mirrored.
    n_solved = (len(all_states) + 1) // 2 if grid.symmetric else len(all_states)
    states = all_states[:n_solved]
    quadratic = np.einsum("nk,tkl,nl->tn", states, P, states)  # (H + 1, n_solved): x^T P_t x
    extremes = np.array([limit, -limit])  # the adversary's two candidates (module docstring: convexity)
    n = len(states)
    for t in reversed(range(horizon)):
        if mixture == "probabilistic":
            # V_t = (1 - alpha) min_u Q_t(x, u) + alpha max_{ubar = +-L} Q_t(x, ubar)
            q_value = game._lookahead(states, t)
            u_best, actor_term = _minimise(q_value, n, limit)
            adversary_term = np.max(q_value(np.broadcast_to(extremes, (n, 2))), axis=1)
            value = (1.0 - alpha) * actor_term + alpha * adversary_term
        else:
            # V_t = min_u max_{ubar = +-L} Q_t(x, (1 - alpha) u + alpha ubar)
            q_value = game._lookahead(states, t)

            def worst(u: np.ndarray, q_value: Callable[[np.ndarray], np.ndarray] = q_value) -> np.ndarray:
                applied = (1.0 - alpha) * u[..., None] + alpha * extremes  # (..., 2): both candidates per u
                return np.max(q_value(applied.reshape(n, -1)).reshape(applied.shape), axis=-1)

            u_best, value = _minimise(worst, n, limit)
        residual, actions = W[t].reshape(-1), actor_table[t].reshape(-1)  # views of the (n_q, n_dq) tables
        residual[:n], actions[:n] = value - quadratic[t], u_best
        if n < len(all_states):
            residual[n:], actions[n:] = residual[: len(all_states) - n][::-1], -actions[: len(all_states) - n][::-1]
    for array in (P, W, actor_table, *(model[name] for name in ("A", "B", "Q", "R"))):
        _frozen(array)
    return game


# -------------------------------------------------------------------------------------- policy evaluation
def policy_game_cost(
    game_or_env: ActionRobustGame | DoubleIntegratorEnv,
    actor: Actor,
    alpha: float | None = None,
    mixture: str | None = None,
    grid: StateGrid | None = None,
    horizon: int | None = None,
    gamma: float | None = None,
    time_varying: bool = False,
    adversary_candidates: int = DEFAULT_ADVERSARY_CANDIDATES,
) -> GameCost:
    """
    The worst-case cost-to-go of a given actor: its cost against the adversary's best response to it, by the game's
    recursion with the actor's minimisation replaced by the actor's action (clipped to ``[-L, L]``, as the env does):

    .. code-block:: text

        J_H = 0,    Q^J_t(x, a) = c(x, a) + gamma J_{t+1}(A x + B a),    u = actor(x)
        PR:  J_t(x) = (1 - alpha) Q^J_t(x, u) + alpha max_ubar Q^J_t(x, ubar)
        NR:  J_t(x) = max_ubar Q^J_t(x, (1 - alpha) u + alpha ubar)

    on the same grid and with the same representation as the game (module docstring). ``J_t >= V_t`` (by induction:
    ``J_{t+1} >= V_{t+1}``, the interpolation is monotone, and the actor's action is one of those the game's actor
    minimises over), with equality for the game's own actor up to the grid's error: the expected values give a
    learned policy's worst-case cost against the game's value. ``J`` need not be convex for an arbitrary actor, so
    the adversary's maximum is taken over ``adversary_candidates`` actions evenly spaced over ``[-L, L]``, the
    endpoints included (the endpoints suffice for a convex ``J``).

    An SB3 model is an actor through ``lambda x: model.predict(x.astype(np.float32), deterministic=True)[0]``.

    :param game_or_env: A solved :class:`ActionRobustGame` (its env parameters, ``alpha``, ``mixture``, grid, box,
        horizon and discount are used), or a double-integrator env (then ``alpha`` and ``mixture`` are required)
    :param actor: ``actor(states) -> actions`` (or ``actor(states, t)`` with ``time_varying``), vectorised: states of
        shape ``(N, 2)``, actions of shape ``(N,)`` or ``(N, 1)``
    :param alpha: The adversary's power in ``[0, 1]`` (with an env only)
    :param mixture: ``"probabilistic"`` or ``"noisy"`` (with an env only)
    :param grid: The state grid (with an env only; default :func:`default_grid`)
    :param horizon: Number of steps (with an env only; default the env's)
    :param gamma: Discount (with an env only; default the env's)
    :param time_varying: Call ``actor(states, t)`` at every step ``t`` instead of ``actor(states)`` once
    :param adversary_candidates: Number of adversary actions tried, at least 2
    :return: The actor's worst-case cost-to-go
    :raises TypeError: If ``game_or_env`` is neither a game nor a double-integrator env, ``actor`` is not callable, or an
        argument is of the wrong kind
    :raises ValueError: If an argument is out of its domain, given with a game, missing with an env, or the actor's
        actions do not have one entry per state or are not finite
    """
    if not callable(actor):
        raise TypeError(f"actor must be a callable actor(states) -> actions, got {actor!r}")
    time_varying = check_bool("time_varying", time_varying)
    adversary_candidates = check_int("adversary_candidates", adversary_candidates, 2)
    if isinstance(game_or_env, GameCost):
        given = {"alpha": alpha, "mixture": mixture, "grid": grid, "horizon": horizon, "gamma": gamma}
        for name, value in given.items():
            if value is not None:
                raise ValueError(f"{name} is taken from the game when game_or_env is a game, got {name}={value!r}")
        source = game_or_env
        model = {name: getattr(source, name) for name in ("A", "B", "Q", "R", "init_low", "init_high")}
        model.update(action_limit=source.action_limit, gamma=source.gamma, horizon=source.horizon)
        alpha, mixture, grid, P = source.alpha, source.mixture, source.grid, source.P
    else:
        env = _check_env(game_or_env, "game_or_env")
        if alpha is None or mixture is None:
            raise ValueError(f"alpha and mixture are required when game_or_env is an env, got {alpha=!r}, {mixture=!r}")
        alpha = check_probability("alpha", alpha)
        mixture = check_choice("mixture", mixture, MIXTURES)
        grid = _check_grid(grid, env)
        model = _model(env, horizon, gamma)
        P = _lqr_quadratics(model["A"], model["B"], model["Q"], model["R"], model["gamma"], model["horizon"])
    horizon, limit = model["horizon"], model["action_limit"]
    sizes = grid.sizes
    W = np.zeros((horizon + 1, *sizes))
    cost = GameCost(alpha=alpha, mixture=mixture, **model, grid=grid, P=P, W=W)
    states = grid.states().reshape(-1, 2)  # (N, 2)
    n = len(states)
    quadratic = np.einsum("nk,tkl,nl->tn", states, P, states)  # (H + 1, N)
    candidates = np.broadcast_to(np.linspace(-limit, limit, adversary_candidates), (n, adversary_candidates))
    actions = None if time_varying else _actor_actions(actor, states, None, limit)
    for t in reversed(range(horizon)):
        u = _actor_actions(actor, states, t, limit) if actions is None else actions  # (N,)
        if mixture == "probabilistic":
            actor_term = cost._q_value(states, u, t)
            adversary_term = np.max(cost._q_value(states, candidates.copy(), t), axis=1)
            value = (1.0 - alpha) * actor_term + alpha * adversary_term
        else:
            applied = (1.0 - alpha) * u[:, None] + alpha * candidates  # (N, candidates)
            value = np.max(cost._q_value(states, applied, t), axis=1)
        W[t] = (value - quadratic[t]).reshape(sizes)
    _frozen(W)
    return cost


def _actor_actions(actor: Actor, states: np.ndarray, t: int | None, limit: float) -> np.ndarray:
    """The actor's actions at ``states`` (shape ``(N, 2)``), as a float64 vector of ``N``, clipped to ``[-L, L]``."""
    raw = actor(states.copy()) if t is None else actor(states.copy(), t)
    actions = np.asarray(raw, dtype=np.float64)
    if actions.shape not in ((len(states),), (len(states), 1)):
        expected = f"({len(states)},) or ({len(states)}, 1)"
        raise ValueError(f"actor must return one action per state, of shape {expected}, got shape {actions.shape}")
    actions = actions.reshape(-1)
    if not np.all(np.isfinite(actions)):
        raise ValueError("actor must return finite actions, got NaN or infinite entries")
    return np.clip(actions, -limit, limit)


__all__ = [
    "DEFAULT_SIZES",
    "MIXTURES",
    "ActionRobustGame",
    "GameCost",
    "StateGrid",
    "default_grid",
    "policy_game_cost",
    "solve_action_robust_game",
]
