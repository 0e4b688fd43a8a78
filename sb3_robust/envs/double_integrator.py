"""Double-integrator robot MDP (unit-inertia joints, quadratic cost) with its exact LQR oracle."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import scipy.linalg
from gymnasium import spaces

from sb3_robust.common.checks import check_choice, check_float, check_float_sequence, check_int, check_probability
from sb3_robust.envs.actions import check_action

if TYPE_CHECKING:
    from sb3_robust.envs.action_robust_game import ActionRobustGame, StateGrid

LinearPolicy = Callable[[np.ndarray, int], np.ndarray]  # policy(x, t) -> u

#: The games the env's own adversary can play (``adversary=``): the PR-MDP and the NR-MDP of Tessler et al. (2019)
ADVERSARIES = ("probabilistic", "noisy")

#: Largest time step ``dt``
MAX_DT = 1.0
#: Largest magnitude of ``action_limit``, of the cost weights and of the corners of the initial box. With ``dt <=
#: MAX_DT`` and these bounds, any action sequence keeps the float32 observation and reward finite for at least
#: 10^4 steps from the initial box (``|dq| <= 1e6 + t 1e6``, ``|q| <= 1e6 + t^2 1e6``, reward ``<= 1e6 |x|^2 +
#: 1e6 u_max^2 < 1e35`` at ``t = 10^4``): the registered episode has 200.
MAX_MAGNITUDE = 1e6


def _as_vector(
    name: str, value: float | np.ndarray, size: int, low: float | None = None, high: float | None = None
) -> np.ndarray:
    """Broadcast a scalar or per-joint value (finite numbers in ``[low, high]`` if given) to a float64 vector of ``size``."""
    values = check_float_sequence(name, value, low=low, high=high, allow_scalar=True)
    if len(values) not in (1, size):
        raise ValueError(f"{name} must be a scalar or have shape ({size},), got {value!r}")
    return np.broadcast_to(np.asarray(values, dtype=np.float64), (size,)).copy()


class DoubleIntegratorEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    Double-integrator robot MDP: ``n_dof`` unit-inertia joints driven by torques, with a quadratic cost.

    The continuous-state, continuous-action robot MDP of a linearised manipulator, with a learning oracle: since the
    dynamics are linear and the cost quadratic, the discrete-time LQR gives the optimal policy and its
    exact expected return, against which a learned policy can be scored.

    State ``x = (q, dq)`` in R^{2n}, action ``u`` in R^n (torques, clipped to ``[-action_limit, action_limit]``;
    an action of another shape than ``(n,)``, with a NaN or infinite entry, or of booleans is an error naming it,
    and the state is left as it was). Semi-implicit (symplectic) Euler:

    .. code-block:: text

        dq' = dq + dt * u        q' = q + dt * dq'        i.e. x' = A x + B u,
        A = [[I, dt I], [0, I]],  B = [[dt^2 I], [dt I]]

    (explicit Euler, which updates ``q`` with the old velocity, is linear too; we use the semi-implicit form).
    Reward at step t: ``-(x_t^T Q x_t + u_t^T R u_t)`` with the state *before* the step and the applied
    (clipped) action, ``Q = diag(q_weight, dq_weight)``, ``R = r_weight * I``. The observation is ``x`` (float32;
    the state is kept in float64 internally, see ``state``).

    Choices: the joint positions are NOT clipped (joint limits would make the
    dynamics nonlinear and the LQR solution no longer optimal); episodes never terminate by default (only the
    ``TimeLimit`` of the registration, 200 steps, truncates them); a termination on ``||x'|| > 1e3``
    can be enabled with ``max_state_norm=1e3``, and a *truncation* on ``||x'|| > 3`` with
    ``truncate_state_norm=3.0`` (see below). The defaults keep ``Q = I`` and
    torque limit 10 but raise ``R`` from 0.01 to 0.1: with ``R = 0.01`` the optimal action from the corners of
    the initial box reaches 12.1 and would be clipped; with ``R = 0.1`` it peaks at 5.68 (``n_dof=1``), so
    clipping never binds on the optimal path from any initial state (``u_t`` is linear in ``x_0``, so its
    maximum over the box is attained at a corner) and the LQR oracle is exact for the clipped environment.

    ``A`` and ``B`` are derived from ``dt`` (:meth:`update_dynamics`): a
    :class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` offers the fields ``dt`` (``A`` and ``B``
    recomputed), ``Q``, ``R`` (read at every step) and ``action_limit`` (the clipping; the action space keeps
    its bounds, as for Pendulum's ``max_torque``, so only a factor below 1 reaches an SB3 agent, whose actions
    are clipped to the space), and refuses the others (``gamma`` is the oracle's only).

    ``truncate_state_norm`` is a training aid for off-policy learners. The positions are unbounded, so an early,
    random or destabilising policy drives ``||x||`` to ~1e3 within one episode (step costs ~1e6); those
    transitions stay in the replay buffer and the critic, fitting values from ~1 to ~1e8, is wrong by three orders
    of magnitude on the initial box (``docs/guide/double_integrator.md``). Truncating (not terminating) the episode
    once ``||x'||`` exceeds the bound resets the exploration to the initial box without changing the MDP that a
    bootstrapping learner targets: Gymnasium reports ``truncated=True`` and SB3 stores the transition as a time-out
    and bootstraps from ``Q(x', pi(x'))``. (Terminating instead would make leaving the ball free of further cost:
    a different MDP, whose optimum the LQR oracle does not give.) The oracle is unaffected: with the defaults the
    optimal paths from the initial box never leave ``||x|| <= sqrt(2)``, the norm of the box's corners
    (``x_t = Phi_t x_0`` and a norm of a linear map of ``x_0`` is convex, so its maximum over the box is attained
    at a corner, and from a corner the largest norm along the optimal path is the start's), so the optimal policy
    is never truncated under a bound of 3. Evaluate a learned policy without it: a truncated rollout stops
    accruing cost, so it would under-count a bad policy.

    ``adversary`` is for evaluation only: how does a policy do against the optimal adversary of an action-robust
    game (ActionRobustDDPG's PR-MDP or NR-MDP)? The env solves the game for its own parameters
    (:func:`~sb3_robust.envs.action_robust_game.solve_action_robust_game`, cached: every env with the same
    parameters shares one solve, of a few seconds, made at the first step) and at every step ``t``
    (``elapsed_steps``, the steps since ``reset``, clamped to ``horizon - 1``) plays the saddle-point adversary
    ``ubar in {-L, L}``: with ``"probabilistic"`` it replaces the agent's clipped action ``u`` by ``ubar`` with
    probability ``adversary_alpha`` (a coin drawn from ``np_random``, only when ``0 < adversary_alpha < 1``, so
    ``adversary_alpha=0`` draws nothing and replays the adversary-free env exactly); with ``"noisy"`` it applies
    ``(1 - alpha) u + alpha ubar``, ``ubar`` the best response to the agent's ``u``. The reward is that of the
    applied action; ``info`` holds ``"applied_action"``, ``"adversary_action"`` (when ``alpha > 0``) and, for
    ``"probabilistic"``, ``"adversary_acted"``. By the saddle property every actor's expected discounted cost
    against this adversary is at least the game's value (``ActionRobustGame.expected_value()``), with equality for
    the game's optimal actor (:class:`ActionRobustGamePredictor`): cost / value >= 1 is a fair yardstick of a
    policy's robustness. The game is solved on a grid; the values and strategies are exact up to its error.

    :param n_dof: Number of joints ``n`` (the state has dimension ``2n``, the action ``n``)
    :param dt: Integration time step, in ``(0, MAX_DT]`` (``MAX_DT`` = 1)
    :param q_weight: State-cost weight on the joint positions (scalar or one per joint), in ``[0, 1e6]``
    :param dq_weight: State-cost weight on the joint velocities (scalar or one per joint), in ``[0, 1e6]``
    :param r_weight: Action-cost weight: ``R = r_weight * I``, in ``(0, 1e6]``
    :param action_limit: Torque limit ``u_max``: the action space is ``Box(-u_max, u_max)``, in ``(0, 1e6]``
    :param init_low: Lower corner of the uniform initial-state box (scalar or shape ``(2n,)``), in ``[-1e6, 1e6]``
    :param init_high: Upper corner of the uniform initial-state box (scalar or shape ``(2n,)``), in ``[-1e6, 1e6]``
    :param gamma: Discount factor used by the LQR oracle by default
    :param horizon: Horizon used by the LQR oracle by default (match the ``TimeLimit``, 200 when registered)
    :param max_state_norm: If not None, terminate when ``||x'|| > max_state_norm`` (e.g. 1e3)
    :param truncate_state_norm: If not None, truncate (``truncated=True``, ``terminated=False``) when
        ``||x'|| > truncate_state_norm`` and the episode did not terminate (e.g. 3.0, for training only)
    :param render_mode: None or ``"rgb_array"`` (one row per joint: a red dot at ``q`` on a track over
        ``[-2 * init_high, 2 * init_high]``, drawn with numpy)
    :param adversary: None (no adversary), or the action-robust game whose saddle-point adversary the env plays
        against the agent: ``"probabilistic"`` (PR-MDP) or ``"noisy"`` (NR-MDP); ``n_dof=1`` only (see below)
    :param adversary_alpha: The adversary's power ``alpha`` in ``[0, 1]`` (0: the adversary never changes an action)
    :raises TypeError: If ``n_dof`` or ``horizon`` is not an integer (``2.5``, ``2.0`` and booleans included; numpy
        integers are integers), a real-valued parameter is not a real number (strings and booleans included; numpy
        scalars are numbers), or ``render_mode`` is not None or ``"rgb_array"``
    :raises ValueError: If a parameter is out of its domain (``n_dof``, ``horizon`` >= 1; ``dt`` in ``(0, 1]``;
        ``r_weight``, ``action_limit`` in ``(0, 1e6]``; ``max_state_norm``, ``truncate_state_norm`` > 0; ``gamma`` in
        ``(0, 1]``; weights in ``[0, 1e6]``; ``init_low <= init_high``, both in ``[-1e6, 1e6]``), is NaN or infinite,
        or a per-joint value has the wrong length. The bounds (``MAX_DT``, ``MAX_MAGNITUDE``) keep the float32
        observation and reward finite for at least 10^4 steps of any action sequence; or if ``adversary`` is not None,
        ``"probabilistic"`` or ``"noisy"`` (``1`` included), is given with ``n_dof != 1``, or ``adversary_alpha`` is
        not in ``[0, 1]`` (a non-number ``adversary_alpha`` is a ``TypeError``)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        n_dof: int = 1,
        dt: float = 0.1,
        q_weight: float | np.ndarray = 1.0,
        dq_weight: float | np.ndarray = 1.0,
        r_weight: float = 0.1,
        action_limit: float = 10.0,
        init_low: float | np.ndarray = -1.0,
        init_high: float | np.ndarray = 1.0,
        gamma: float = 0.99,
        horizon: int = 200,
        max_state_norm: float | None = None,
        truncate_state_norm: float | None = None,
        render_mode: str | None = None,
        adversary: str | None = None,
        adversary_alpha: float = 0.0,
    ) -> None:
        n = self.n_dof = check_int("n_dof", n_dof, 1)
        dt = check_float("dt", dt, 0.0, MAX_DT, low_open=True)
        r_weight = check_float("r_weight", r_weight, 0.0, MAX_MAGNITUDE, low_open=True)
        action_limit = check_float("action_limit", action_limit, 0.0, MAX_MAGNITUDE, low_open=True)
        gamma = check_float("gamma", gamma, 0.0, 1.0, low_open=True)
        horizon = check_int("horizon", horizon, 1)
        if max_state_norm is not None:
            max_state_norm = check_float("max_state_norm", max_state_norm, 0.0, low_open=True)
        if truncate_state_norm is not None:
            truncate_state_norm = check_float("truncate_state_norm", truncate_state_norm, 0.0, low_open=True)
        if render_mode not in (None, "rgb_array"):
            raise TypeError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if adversary is not None:
            check_choice("adversary", adversary, ADVERSARIES)
            if n != 1:
                raise ValueError(f"adversary needs n_dof=1 (the game is solved on a 2-D state grid), got n_dof={n}")
        adversary_alpha = check_probability("adversary_alpha", adversary_alpha)
        q_w = _as_vector("q_weight", q_weight, n, 0.0, MAX_MAGNITUDE)
        dq_w = _as_vector("dq_weight", dq_weight, n, 0.0, MAX_MAGNITUDE)
        self.init_low = _as_vector("init_low", init_low, 2 * n, -MAX_MAGNITUDE, MAX_MAGNITUDE)
        self.init_high = _as_vector("init_high", init_high, 2 * n, -MAX_MAGNITUDE, MAX_MAGNITUDE)
        if np.any(self.init_low > self.init_high):
            raise ValueError(f"init_low must be <= init_high, got {init_low} and {init_high}")

        self.dt, self.gamma, self.horizon = dt, gamma, horizon
        self.action_limit, self.max_state_norm = action_limit, max_state_norm
        self.truncate_state_norm = truncate_state_norm
        self.render_mode = render_mode
        self.update_dynamics()  # A and B from dt
        self.Q = np.diag(np.concatenate([q_w, dq_w]))
        self.R = r_weight * np.eye(n)

        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(2 * n,), dtype=np.float32)
        self.action_space = spaces.Box(-self.action_limit, self.action_limit, shape=(n,), dtype=np.float32)
        self.state = np.zeros(2 * n)
        self.adversary, self.adversary_alpha = adversary, adversary_alpha
        self.elapsed_steps = 0  # steps since reset: the adversary's time index
        self._adversary_game: tuple[tuple[Any, ...], ActionRobustGame] | None = None  # (its env parameters, game)

    def update_dynamics(self) -> None:
        """
        (Re)compute ``A = [[I, dt I], [0, I]]`` and ``B = [[dt^2 I], [dt I]]`` from :attr:`dt`.

        The constructor calls it; call it again after changing ``dt`` on a built env (
        :class:`~sb3_robust.wrappers.ParameterRandomizationWrapper` does, after every change of ``dt``): ``step``
        and the LQR oracle read ``A`` and ``B``, not ``dt``.

        :raises TypeError: If ``dt`` is not a real number
        :raises ValueError: If ``dt`` is not in ``(0, MAX_DT]``
        """
        dt = check_float("dt", self.dt, 0.0, MAX_DT, low_open=True)
        eye, zero = np.eye(self.n_dof), np.zeros((self.n_dof, self.n_dof))
        self.A = np.block([[eye, dt * eye], [zero, eye]])
        self.B = np.vstack([dt**2 * eye, dt * eye])

    # ----------------------------------------------------------------------------------------- MDP
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """
        Draw ``x_0 ~ U[init_low, init_high]``, or start from ``options["state"]`` if given.

        :param seed: Seed of the environment's random generator
        :param options: Optional ``{"state": x0}`` to start from a given state of shape ``(2n,)``
        :return: The first observation and an empty info dict
        :raises TypeError: If ``options["state"]`` is not a sequence of real numbers
        :raises ValueError: If ``options["state"]`` has the wrong length or is not finite
        """
        super().reset(seed=seed)
        self.elapsed_steps = 0
        if options is not None and "state" in options:
            state = check_float_sequence('options["state"]', options["state"])
            if len(state) != 2 * self.n_dof:
                raise ValueError(f'options["state"] must have shape ({2 * self.n_dof},), got {options["state"]!r}')
            self.state = np.array(state, dtype=np.float64)
        else:
            self.state = self.np_random.uniform(self.init_low, self.init_high)
        return self.state.astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """
        Apply the clipped torque for one time step.

        :param action: Torques of shape ``(n,)``, finite (clipped to ``[-action_limit, action_limit]``)
        :return: observation, reward ``-(x^T Q x + u^T R u)``, terminated (``||x'|| > max_state_norm``), truncated
            (``||x'|| > truncate_state_norm`` and not terminated; the ``TimeLimit`` wrapper adds the time limit), info
        :raises TypeError: If the action is boolean or not made of real numbers
        :raises ValueError: If the action does not have shape ``(n,)`` (the message names both shapes) or has a NaN
            or infinite entry (the state is left as it was)
        """
        u = check_action(self.action_space, action)
        u = np.clip(u, -self.action_limit, self.action_limit)
        x = self.state
        info: dict[str, Any] = {}
        if self.adversary is not None:
            u, info = self._adversary_step(x, u)
        self.elapsed_steps += 1
        reward = -float(x @ self.Q @ x + u @ self.R @ u)
        self.state = self.A @ x + self.B @ u  # dq' = dq + dt u, q' = q + dt dq'
        norm = float(np.linalg.norm(self.state))
        terminated = self.max_state_norm is not None and norm > self.max_state_norm
        truncated = not terminated and self.truncate_state_norm is not None and norm > self.truncate_state_norm
        return self.state.astype(np.float32), reward, terminated, truncated, info

    def _adversary_step(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """The applied action after the adversary's move, and the step's info (class docstring)."""
        alpha = self.adversary_alpha
        if alpha == 0.0:  # the adversary changes nothing: no solve, no coin
            return u, {"applied_action": u.copy()}
        game = self.adversary_game()
        t = min(self.elapsed_steps, game.horizon - 1)
        if self.adversary == "probabilistic":
            adversary_action = np.array([game.adversary_action(x, t)])  # does not depend on u (separable game)
            acted = alpha == 1.0 or bool(self.np_random.random() < alpha)
            applied = adversary_action if acted else u
            return applied, {"applied_action": applied.copy(), "adversary_action": adversary_action, "adversary_acted": acted}
        adversary_action = np.array([game.adversary_action(x, t, float(u[0]))])  # the best response to u
        applied = (1.0 - alpha) * u + alpha * adversary_action
        return applied, {"applied_action": applied.copy(), "adversary_action": adversary_action}

    def adversary_game(self) -> ActionRobustGame:
        """
        The action-robust game the env's adversary plays, solved for the env's current parameters (and cached).

        :return: The :class:`~sb3_robust.envs.action_robust_game.ActionRobustGame` of ``adversary`` and
            ``adversary_alpha``
        :raises ValueError: If the env has no adversary
        """
        if self.adversary is None:
            raise ValueError("adversary_game needs an env built with an adversary, got adversary=None")
        parameters = (
            self.A.tobytes(), self.B.tobytes(), self.Q.tobytes(), self.R.tobytes(), self.init_low.tobytes(),
            self.init_high.tobytes(), self.action_limit, self.gamma, self.horizon,
        )  # fmt: skip
        if self._adversary_game is None or self._adversary_game[0] != parameters:
            from sb3_robust.envs.action_robust_game import solve_action_robust_game

            self._adversary_game = (parameters, solve_action_robust_game(self, self.adversary_alpha, self.adversary))
        return self._adversary_game[1]

    # -------------------------------------------------------------------------------------- oracle
    def render(self) -> np.ndarray | None:
        """
        Render the joint positions: one 24-pixel row per joint, a grey track with a centre tick and a red dot at ``q``.

        :return: an ``(24 * n_dof, 200, 3)`` uint8 image for ``render_mode="rgb_array"``, else None
        """
        if self.render_mode != "rgb_array":
            return None
        height, width = 24, 200
        image = np.full((height * self.n_dof, width, 3), 255, dtype=np.uint8)
        half_span = 2.0 * max(float(np.max(np.abs(self.init_high[: self.n_dof]))), 1e-6)
        for joint in range(self.n_dof):
            top = joint * height
            image[top + height // 2, :] = 160  # the track
            image[top + 4 : top + height - 4, width // 2] = 100  # q = 0
            column = int(np.clip((self.state[joint] / half_span + 1.0) / 2.0 * (width - 1), 0, width - 1))
            image[top + 6 : top + height - 6, max(column - 3, 0) : column + 4] = (220, 30, 30)
        return image

    def _oracle_args(self, horizon: int | None, gamma: float | None) -> tuple[int, float]:
        horizon = check_int("horizon", self.horizon if horizon is None else horizon, 1)
        gamma = check_float("gamma", self.gamma if gamma is None else gamma, 0.0, 1.0, low_open=True)
        return horizon, gamma

    def lqr_gain(self, horizon: int | None = None, gamma: float | None = None) -> np.ndarray:
        """
        Optimal time-varying gains of the finite-horizon discounted LQR, ``u_t = -K_t x_t``.

        Riccati recursion backwards from ``P_H = 0``:
        ``K_t = (R + g B^T P_{t+1} B)^{-1} g B^T P_{t+1} A``,
        ``P_t = Q + K_t^T R K_t + g (A - B K_t)^T P_{t+1} (A - B K_t)``.

        :param horizon: Number of steps ``H`` (default: the env's ``horizon``)
        :param gamma: Discount ``g`` (default: the env's ``gamma``)
        :return: Gains of shape ``(H, n, 2n)``, ``K[t]`` applies at step ``t``
        :raises TypeError: If ``horizon`` is not an integer or ``gamma`` is not a real number
        :raises ValueError: If ``horizon`` < 1 or ``gamma`` is not in ``(0, 1]``
        """
        return self._riccati(horizon, gamma)[0]

    def _riccati(self, horizon: int | None, gamma: float | None) -> tuple[np.ndarray, np.ndarray]:
        horizon, gamma = self._oracle_args(horizon, gamma)
        A, B, Q, R = self.A, self.B, self.Q, self.R
        gains = np.empty((horizon, self.n_dof, 2 * self.n_dof))
        P = np.zeros_like(Q)  # P_H = 0: no terminal cost
        for t in reversed(range(horizon)):
            K = np.linalg.solve(R + gamma * B.T @ P @ B, gamma * B.T @ P @ A)
            closed = A - B @ K
            P = Q + K.T @ R @ K + gamma * closed.T @ P @ closed
            gains[t] = K
        return gains, P

    def optimal_policy(self, horizon: int | None = None, gamma: float | None = None) -> LinearPolicy:
        """
        The optimal (time-varying linear) policy as a callable ``policy(x, t) -> u = -K_t x``.

        :param horizon: Number of steps ``H`` (default: the env's ``horizon``)
        :param gamma: Discount (default: the env's ``gamma``)
        :return: A function of the state (or observation) ``x`` of shape ``(2n,)`` and the step ``t`` in ``[0, H)``
        :raises TypeError: If ``horizon`` is not an integer or ``gamma`` is not a real number
        :raises ValueError: If ``horizon`` < 1 or ``gamma`` is not in ``(0, 1]``
        """
        gains = self.lqr_gain(horizon, gamma)

        def policy(x: np.ndarray, t: int) -> np.ndarray:
            return -gains[t] @ np.asarray(x, dtype=np.float64)

        return policy

    def stationary_lqr_gain(self, gamma: float | None = None) -> np.ndarray:
        """
        Infinite-horizon discounted LQR gain ``K`` (``u = -K x``), the best stationary linear policy as ``H -> inf``.

        Solved with ``scipy.linalg.solve_discrete_are`` on ``(sqrt(g) A, sqrt(g) B)``, which turns the discounted
        problem into an undiscounted one: ``K = (R + g B^T P B)^{-1} g B^T P A``.

        :param gamma: Discount (default: the env's ``gamma``)
        :return: Gain of shape ``(n, 2n)``
        :raises TypeError: If ``gamma`` is not a real number
        :raises ValueError: If ``gamma`` is not in ``(0, 1]``
        """
        _, gamma = self._oracle_args(None, gamma)
        A, B = np.sqrt(gamma) * self.A, np.sqrt(gamma) * self.B
        P = scipy.linalg.solve_discrete_are(A, B, self.Q, self.R)
        return np.linalg.solve(self.R + B.T @ P @ B, B.T @ P @ A)

    def expected_return(self, gain: np.ndarray, horizon: int | None = None, gamma: float | None = None) -> float:
        """
        Exact expected discounted return of the linear policy ``u_t = -K_t x_t`` from the uniform initial state.

        Policy evaluation by the Lyapunov recursion ``P_t = Q + K_t^T R K_t + g (A - B K_t)^T P_{t+1} (A - B K_t)``,
        ``P_H = 0``, then ``E[x_0^T P_0 x_0] = tr(P_0 S) + m^T P_0 m`` with ``m`` the mean and
        ``S = diag((high - low)^2 / 12)`` the covariance of the initial box. Action clipping is ignored: the value
        is exact only while ``|K_t x_t| <= action_limit`` along the trajectories (true for the optimal gains
        with the default parameters, see the class docstring; check it for other gains).

        :param gain: Stationary gain of shape ``(n, 2n)`` or time-varying gains of shape ``(H, n, 2n)``
        :param horizon: Number of steps ``H`` (default: the env's ``horizon``, or ``len(gain)`` if time-varying)
        :param gamma: Discount (default: the env's ``gamma``)
        :return: The expected return ``E[sum_t g^t r_t]`` (a negative number)
        :raises TypeError: If ``horizon`` is not an integer or ``gamma`` is not a real number
        :raises ValueError: If ``horizon`` < 1, ``gamma`` is not in ``(0, 1]`` or ``gain`` has the wrong shape
        """
        gain = np.asarray(gain, dtype=np.float64)
        shape = (self.n_dof, 2 * self.n_dof)
        if gain.ndim == 3 and horizon is None:
            horizon = len(gain)
        horizon, gamma = self._oracle_args(horizon, gamma)
        if gain.shape == shape:
            gain = np.broadcast_to(gain, (horizon, *shape))
        if gain.shape != (horizon, *shape):
            raise ValueError(f"gain must have shape {shape} or {(horizon, *shape)}, got {gain.shape}")
        P = np.zeros_like(self.Q)
        for K in gain[::-1]:
            closed = self.A - self.B @ K
            P = self.Q + K.T @ self.R @ K + gamma * closed.T @ P @ closed
        return -self._initial_quadratic(P)

    def optimal_expected_return(self, horizon: int | None = None, gamma: float | None = None) -> float:
        """
        Exact optimal expected discounted return ``-E[x_0^T P_0 x_0]`` over ``H`` steps from the uniform initial state.

        :param horizon: Number of steps ``H`` (default: the env's ``horizon``)
        :param gamma: Discount (default: the env's ``gamma``)
        :return: The optimal expected return (a negative number)
        :raises TypeError: If ``horizon`` is not an integer or ``gamma`` is not a real number
        :raises ValueError: If ``horizon`` < 1 or ``gamma`` is not in ``(0, 1]``
        """
        return -self._initial_quadratic(self._riccati(horizon, gamma)[1])

    def _initial_quadratic(self, P: np.ndarray) -> float:
        """``E[x_0^T P x_0]`` for ``x_0 ~ U[init_low, init_high]``."""
        mean = (self.init_low + self.init_high) / 2
        variance = (self.init_high - self.init_low) ** 2 / 12
        return float(np.sum(np.diag(P) * variance) + mean @ P @ mean)


def _episode_step(state: tuple[np.ndarray, ...] | None, episode_start: np.ndarray | None) -> int:
    """A predictor's step ``t`` in its episode: 0 at a start (no ``state``, or ``episode_start``), else the count it
    carries in ``state``."""
    start = state is None or (episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]))
    return 0 if start or state is None else int(state[0][0])


class _StepPredictor:
    """
    A fixed policy ``u_t(x)`` of the double integrator with the ``predict`` of an SB3 model: the step ``t`` is
    carried in ``predict``'s ``state`` and reset by ``episode_start``, as the evaluator passes them.
    """

    def _action(self, x: np.ndarray, t: int) -> np.ndarray:
        """The action at state ``x`` (float64, shape ``(2 n_dof,)``) and step ``t``."""
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """
        The policy's action at this step.

        :param observation: the state ``x`` (one observation)
        :param state: ``(t,)`` from the previous call (``None`` or ``episode_start``: t = 0)
        :param episode_start: whether the episode starts here
        :param deterministic: unused (the policy is deterministic)
        :return: the action and the next state ``(t + 1,)``
        """
        t = _episode_step(state, episode_start)
        action = self._action(np.asarray(observation, dtype=np.float64).reshape(-1), t)
        return np.asarray(action, dtype=np.float32).reshape(-1), (np.array([t + 1]),)


def _integrator_of(env_id: str, env_kwargs: dict[str, Any] | None, factory: str, build: Any) -> Any:
    """``build(env.unwrapped)`` for ``env = gym.make(env_id, **env_kwargs)``, which must be a double integrator."""
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        if not isinstance(env.unwrapped, DoubleIntegratorEnv):
            raise TypeError(f"{factory} needs a DoubleIntegratorEnv, got {type(env.unwrapped).__name__} ({env_id!r})")
        return build(env.unwrapped)
    finally:
        env.close()


class LQRPredictor(_StepPredictor):
    """
    The env's optimal policy with the ``predict`` of an SB3 model, so that the evaluator (and a benchmark spec's
    ``policy:`` contender) can play it beside learned policies on the same episodes: ``u_t = -K_t x_t`` with the
    finite-horizon discounted LQR gains, the step ``t`` carried in ``predict``'s ``state`` (reset by
    ``episode_start``, as the evaluator passes it).

    The action is clipped by the env to ``[-action_limit, action_limit]``; where the clip binds, the played policy
    is not the unconstrained optimum whose cost :meth:`DoubleIntegratorEnv.optimal_expected_return` gives.

    :param env: the env whose gains to use (its ``horizon`` and ``gamma`` unless given)
    :param horizon: number of steps ``H``
    :param gamma: discount
    """

    def __init__(self, env: DoubleIntegratorEnv, horizon: int | None = None, gamma: float | None = None) -> None:
        self.gains = env.lqr_gain(horizon, gamma)

    def _action(self, x: np.ndarray, t: int) -> np.ndarray:
        """``u_t = -K_t x`` (the last gain past the horizon)."""
        return -self.gains[min(t, len(self.gains) - 1)] @ x


def optimal_predictor(env_id: str, env_kwargs: dict[str, Any] | None = None) -> LQRPredictor:
    """
    The :class:`LQRPredictor` of ``gym.make(env_id, **env_kwargs)`` (a benchmark spec's ``policy:`` factory).

    :param env_id: a double-integrator id (``DoubleIntegrator-v0``)
    :param env_kwargs: its keyword arguments
    :return: the optimal policy as a predictor
    :raises TypeError: if the env is not a :class:`DoubleIntegratorEnv`
    """
    return _integrator_of(env_id, env_kwargs, "optimal_predictor", LQRPredictor)


class ActionRobustGamePredictor(_StepPredictor):
    """
    The optimal actor of an action-robust game (:func:`~sb3_robust.envs.action_robust_game.solve_action_robust_game`)
    with the ``predict`` of an SB3 model, as :class:`LQRPredictor` is the LQR's: ``u*_t(x)``, the step ``t`` carried in
    ``predict``'s ``state`` (reset by ``episode_start``) and clamped to ``horizon - 1``.

    Against the game's adversary (``DoubleIntegratorEnv(adversary=mixture, adversary_alpha=alpha)``) its expected
    discounted cost is the game's value, the least any actor can guarantee.

    :param env: The env (``n_dof=1``) whose game to solve
    :param alpha: The adversary's power, in ``[0, 1]``
    :param mixture: ``"probabilistic"`` (PR-MDP) or ``"noisy"`` (NR-MDP)
    :param grid: The state grid (default: :func:`~sb3_robust.envs.action_robust_game.default_grid`)
    :param horizon: Number of steps ``H`` (default: the env's)
    :param gamma: Discount (default: the env's)
    """

    def __init__(
        self,
        env: DoubleIntegratorEnv,
        alpha: float = 0.1,
        mixture: str = "probabilistic",
        grid: StateGrid | None = None,
        horizon: int | None = None,
        gamma: float | None = None,
    ) -> None:
        from sb3_robust.envs.action_robust_game import solve_action_robust_game

        self.game = solve_action_robust_game(env, alpha, mixture, grid, horizon, gamma)

    def _action(self, x: np.ndarray, t: int) -> np.ndarray:
        """``u*_t(x)``, the step clamped to ``horizon - 1``."""
        return np.array([self.game.actor_action(x, min(t, self.game.horizon - 1))])


def game_predictor(
    env_id: str, env_kwargs: dict[str, Any] | None = None, alpha: float = 0.1, mixture: str = "probabilistic"
) -> ActionRobustGamePredictor:
    """
    The :class:`ActionRobustGamePredictor` of ``gym.make(env_id, **env_kwargs)`` (a benchmark spec's ``policy:``
    factory, like :func:`optimal_predictor`).

    :param env_id: a double-integrator id (``DoubleIntegrator-v0``)
    :param env_kwargs: its keyword arguments
    :param alpha: the adversary's power, in ``[0, 1]``
    :param mixture: ``"probabilistic"`` (PR-MDP) or ``"noisy"`` (NR-MDP)
    :return: the game's optimal actor as a predictor
    :raises TypeError: if the env is not a :class:`DoubleIntegratorEnv`
    :raises ValueError: if its ``n_dof`` is not 1, ``alpha`` is not in ``[0, 1]`` or ``mixture`` is unknown
    """
    return _integrator_of(env_id, env_kwargs, "game_predictor", lambda env: ActionRobustGamePredictor(env, alpha, mixture))
