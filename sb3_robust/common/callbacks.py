"""
Callbacks of sb3_robust: :class:`DivergenceGuard` stops a run as soon as something it trains on or with became
non-finite (nan or ±inf), with a :class:`DivergenceError` that names it, instead of letting SB3 train on NaN (a NaN
reward or observation in the buffer silently turns every weight NaN, and the run goes on as if nothing happened).

The guard reads what SB3's ``collect_rollouts`` (stable_baselines3/common/off_policy_algorithm.py and
on_policy_algorithm.py, SB3 2.x) hands every callback in ``self.locals`` after ``env.step``: ``new_obs``, ``rewards``,
``infos`` (whose ``terminal_observation`` is the next state of an episode's last transition), and, when something is
wrong, the actions sent to the env (``clipped_actions`` on-policy, ``actions`` off-policy), to tell a diverged policy
from a broken env. The step's transition is stored after the callback returns, so a non-finite input is never trained
on. The losses are the ``train/`` values the algorithm's ``train()`` recorded with ``self.logger.record``, which the
logger keeps in ``logger.name_to_value`` until its next dump; SB3 dumps after ``on_rollout_start`` (off-policy within
the rollout, at an episode's end; on-policy between the rollout and ``train()``), so they are read there, after the
previous ``train()``, and at the end of training.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, TypeGuard

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback

from sb3_robust.common.checks import check_bool, check_int

#: ``train/`` keys that are not checked: SB3's ``explained_variance`` is nan by definition when the returns of a rollout
#: are all equal (a diverged value function shows in ``train/value_loss`` anyway)
UNCHECKED_KEYS = frozenset({"train/explained_variance"})

_ENV_CAUSE = "the environment (or a wrapper) returned it; stopped before training on it"


def _finite(value: Any) -> bool:
    """False for a floating-point array with a non-finite element, True otherwise (other dtypes and types too), at
    the cost of one small reduction: this runs on every env step."""
    if not isinstance(value, np.ndarray) or value.dtype.kind != "f":
        return True
    # Σx² is nan or inf if and only if an element is, or the sum overflows: only then the exact (slower) test
    return math.isfinite(np.vdot(value, value)) or bool(np.isfinite(value).all())


def _is_float_array(value: Any) -> TypeGuard[np.ndarray]:
    return isinstance(value, np.ndarray) and value.dtype.kind == "f"


def _is_finite_value(value: Any) -> bool:
    """Whether a logged value is finite; values that are not floating-point numbers (ints, strings, videos) are."""
    if isinstance(value, float):  # Python floats and np.float64
        return math.isfinite(value)
    if isinstance(value, np.floating):
        return bool(np.isfinite(value))
    if _is_float_array(value):
        return bool(np.isfinite(value).all())
    if isinstance(value, th.Tensor) and value.is_floating_point():
        return bool(th.isfinite(value).all())
    return True


def _first_bad(array: np.ndarray) -> tuple[int, float, str]:
    """For an array (n_envs, ...) with a non-finite element: the first such env, the value, and where it is."""
    bad = ~np.isfinite(array.reshape(len(array), -1))  # (n_envs, values per env)
    env_index = int(np.flatnonzero(bad.any(axis=1))[0])
    positions = np.flatnonzero(bad[env_index])
    value = float(array.reshape(len(array), -1)[env_index, positions[0]])
    where = "" if bad.shape[1] == 1 else f" ({len(positions)} of {bad.shape[1]} values, the first at index {positions[0]})"
    return env_index, value, where


def _first_non_finite(value: Any) -> float:
    """The first non-finite element of a logged value (a number, an array or a tensor)."""
    if isinstance(value, th.Tensor):
        value = value.detach().cpu().numpy()
    flat = np.asarray(value, dtype=np.float64).ravel()
    return float(flat[~np.isfinite(flat)][0])


def _value_text(value: float) -> str:
    return repr(float(value))  # 'nan', 'inf', '-inf'


class DivergenceError(FloatingPointError):
    """
    A quantity of a training run became non-finite (nan or ±inf); raised by :class:`DivergenceGuard`.

    :param message: the readable message (what, its value, the step, where it came from and the likely cause)
    :param quantity: what became non-finite: ``"reward"``, ``"observation"``, ``"terminal observation"``,
        ``"action"`` (the policy's action sent to the env), a logger key (``"train/critic_loss"``) or the name of a
        parameter of ``model.policy`` (``"actor.mu.0.weight"``)
    :param value: the (first) non-finite value: ``nan``, ``inf`` or ``-inf``
    :param step: the model's ``num_timesteps`` when it was detected
    :param env_index: for env inputs and actions, the index of the env in the VecEnv (``None`` otherwise)
    :param key: for Dict observations, the observation key (``None`` otherwise)
    """

    def __init__(
        self,
        message: str,
        quantity: str,
        value: float,
        step: int,
        env_index: int | None = None,
        key: str | None = None,
    ) -> None:
        super().__init__(message)
        self.quantity = quantity
        self.value = value
        self.step = step
        self.env_index = env_index
        self.key = key

    def __reduce__(self) -> tuple[Any, ...]:
        # picklable with its fields (worker processes send their errors back pickled)
        return type(self), (str(self), self.quantity, self.value, self.step, self.env_index, self.key)


class DivergenceGuard(BaseCallback):
    """
    Divergence guard: stops training with a :class:`DivergenceError` naming what became non-finite (nan or ±inf),
    instead of training on NaN. Cheap enough to leave on: a few microseconds per env step.

    - ``check_inputs``: every step, the observations (every key of a Dict observation; integer and boolean
      observations, such as images, are skipped), the terminal observations of the episodes that ended, and the
      rewards the env returned, before the algorithm stores them; the first observation of training too. When the
      action sent to the env was itself non-finite, the error names the action (the policy diverged, not the env).
    - ``check_losses``: after every ``train()``, every floating-point value the algorithm recorded under ``train/``
      in its logger (``train/critic_loss``, ``train/actor_loss``, ``train/loss``, ``train/learning_rate``, ...;
      except :data:`UNCHECKED_KEYS`); the message gives the learning rate in use, the likely cause.
    - ``param_check_freq``: every this many env steps, and at the start and end of training, every parameter of
      ``model.policy``; the message names the first non-finite one.

    Example::

        from stable_baselines3 import TD3
        from sb3_robust.common.callbacks import DivergenceGuard

        model = TD3("MlpPolicy", "Pendulum-v1", learning_rate=1e10)
        model.learn(1000, callback=DivergenceGuard())
        # DivergenceError: train/critic_loss became inf at step 102 (update 2, also non-finite:
        # train/actor_loss=nan): the learning rate (1e+10, train/learning_rate) may be too high

    The guard only reads: it draws no random numbers and changes nothing, so a run with it trains exactly as the
    same seeded run without it. It sees a run between SB3's callback hooks, never inside ``train()``: an error that
    the update itself raises on NaN comes first (PPO's Gaussian policy, whose ``torch.distributions.Normal`` rejects
    a nan mean within the epochs of one ``train()``, raises a ``ValueError``).

    :param check_inputs: check the observations and rewards from the env at every step
    :param check_losses: check the ``train/`` values the algorithm logged, after every ``train()``
    :param param_check_freq: check the parameters of ``model.policy`` every this many env steps (0: never)
    :param verbose: verbosity level: 0 no output, 1 what is checked (at the start of training), 2 also every
        parameter scan
    :raises TypeError: if ``check_inputs`` or ``check_losses`` is not a bool, or ``param_check_freq`` or
        ``verbose`` is not an int
    :raises ValueError: if ``param_check_freq`` or ``verbose`` is negative
    """

    def __init__(
        self,
        check_inputs: bool = True,
        check_losses: bool = True,
        param_check_freq: int = 1000,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose=check_int("verbose", verbose, 0))
        self.check_inputs = check_bool("check_inputs", check_inputs)
        self.check_losses = check_bool("check_losses", check_losses)
        self.param_check_freq = check_int("param_check_freq", param_check_freq, 0)
        self._next_param_check = 0
        # whether the algorithm's collect_rollouts passes new_obs and rewards (known at its first step)
        self._inputs_seen = False
        self._inputs_available = True

    # ------------------------------------------------------------------------------------------------ hooks

    def _on_training_start(self) -> None:
        self._inputs_seen, self._inputs_available = False, True
        if self.verbose >= 1:
            checked = [name for name, on in (("env inputs", self.check_inputs), ("train/ losses", self.check_losses)) if on]
            if self.param_check_freq:
                checked.append(f"the policy's parameters every {self.param_check_freq} steps")
            print(f"DivergenceGuard: checking {', '.join(checked) or 'nothing'}")
        if self.check_inputs and self.model._last_obs is not None:
            self._check_observation(self.model._last_obs, "observation", "the start of training")
        if self.param_check_freq:
            self._next_param_check = (self.num_timesteps // self.param_check_freq + 1) * self.param_check_freq
            self._check_parameters()

    def _on_rollout_start(self) -> None:
        if self.check_losses:
            self._check_logged_values()

    def _on_step(self) -> bool:
        if self.check_inputs and self._inputs_available:
            if not self._inputs_seen:
                self._find_inputs()
            if self._inputs_available:
                self._check_inputs()
        if self.param_check_freq and self.num_timesteps >= self._next_param_check:
            self._next_param_check = (self.num_timesteps // self.param_check_freq + 1) * self.param_check_freq
            self._check_parameters()
        return True

    def _on_training_end(self) -> None:
        if self.check_losses:
            self._check_logged_values()
        if self.param_check_freq:
            self._check_parameters()

    # --------------------------------------------------------------------------------------------- env inputs

    def _find_inputs(self) -> None:
        """At the first step: whether the algorithm's ``collect_rollouts`` passes ``new_obs`` and ``rewards``."""
        self._inputs_seen = True
        if "new_obs" not in self.locals or "rewards" not in self.locals:
            self._inputs_available = False
            warnings.warn(
                f"DivergenceGuard: {type(self.model).__name__}.collect_rollouts does not pass new_obs and rewards to "
                "its callbacks: the env inputs are not checked",
                UserWarning,
            )

    def _check_inputs(self) -> None:
        """This step's rewards, observations and terminal observations (the per-step cost of the guard)."""
        locals_ = self.locals
        rewards, obs = locals_["rewards"], locals_["new_obs"]
        if not _finite(rewards):
            self._raise_input(rewards, "reward", None)
        if isinstance(obs, dict):
            self._check_observation(obs, "observation", None)
        elif not _finite(obs):
            self._raise_input(obs, "observation", None)
        for index, info in enumerate(locals_.get("infos", ())):
            if "terminal_observation" in info:
                self._check_terminal_observation(info["terminal_observation"], index)

    def _check_observation(self, obs: Any, quantity: str, context: str | None) -> None:
        if isinstance(obs, dict):
            for key, value in obs.items():
                if not _finite(value):
                    self._raise_input(value, quantity, key, context)
        elif not _finite(obs):
            self._raise_input(obs, quantity, None, context)

    def _check_terminal_observation(self, terminal: Any, env_index: int) -> None:
        """The terminal observation of one env (no env axis), as ``infos[env_index]["terminal_observation"]``."""
        values = terminal if isinstance(terminal, dict) else {None: terminal}
        for key, value in values.items():
            array = np.asarray(value)
            if not _finite(array):
                _, bad_value, where = _first_bad(array.reshape(1, -1))
                self._raise_input_at(env_index, bad_value, where, "terminal observation", key, None)

    def _raise_input(self, array: np.ndarray, quantity: str, key: str | None, context: str | None = None) -> None:
        env_index, value, where = _first_bad(array)
        self._raise_input_at(env_index, value, where, quantity, key, context)

    def _raise_input_at(
        self, env_index: int, value: float, where: str, quantity: str, key: str | None, context: str | None
    ) -> None:
        step = self.model.num_timesteps
        action = self._bad_action(env_index) if context is None else None
        if action is not None:
            parameter = self._first_bad_parameter()
            suspect = f"; first non-finite parameter: {parameter[0]}" if parameter else ""
            raise DivergenceError(
                f"action sent to env {env_index} at step {step} is {_value_text(action)} (and the env returned a "
                f"{_value_text(value)} {quantity}): the policy diverged, not the env{suspect}",
                "action",
                action,
                step,
                env_index,
            )
        name = quantity if key is None else f"{quantity}[{key!r}]"
        when = f"step {step}" if context is None else f"{context} (step {step})"
        raise DivergenceError(
            f"{name} from env {env_index} at {when} is {_value_text(value)}{where}: {_ENV_CAUSE}",
            quantity,
            value,
            step,
            env_index,
            key,
        )

    def _bad_action(self, env_index: int) -> float | None:
        """The first non-finite element of the action sent to env ``env_index`` this step, if any."""
        actions = self.locals.get("clipped_actions", self.locals.get("actions"))
        if not _is_float_array(actions) or len(actions) <= env_index:
            return None
        row = np.asarray(actions[env_index], dtype=np.float64).ravel()
        bad = row[~np.isfinite(row)]
        return float(bad[0]) if len(bad) else None

    # ------------------------------------------------------------------------------------------------- losses

    def _check_logged_values(self) -> None:
        name_to_value = self.model.logger.name_to_value
        bad = [
            (key, value)
            for key, value in name_to_value.items()
            if key.startswith("train/") and not _is_finite_value(value) and key not in UNCHECKED_KEYS
        ]
        if not bad:
            return
        key, value = bad[0][0], _first_non_finite(bad[0][1])
        others = ", ".join(f"{other}={_value_text(_first_non_finite(v))}" for other, v in bad[1:])
        details = ", ".join(filter(None, [f"update {self.model._n_updates}", others and f"also non-finite: {others}"]))
        if "learning_rate" in key:
            cause = "the learning-rate schedule returned a non-finite value"
        else:
            cause = self._learning_rate_cause(key)
        raise DivergenceError(
            f"{key} became {_value_text(value)} at step {self.model.num_timesteps} ({details}): {cause}",
            key,
            value,
            self.model.num_timesteps,
        )

    def _learning_rate(self, key: str = "") -> tuple[float, str] | None:
        """The learning rate in use for the logged ``key`` and where it was read: ``train/<stem>_learning_rate``
        for ``train/<stem>_loss``, else ``train/learning_rate``, else the model's ``lr_schedule``."""
        name_to_value = self.model.logger.name_to_value
        stem = key.removeprefix("train/").removesuffix("_loss")
        candidates = [f"train/{stem}_learning_rate"] if key.endswith("_loss") else []
        for candidate in [*candidates, "train/learning_rate"]:
            if candidate in name_to_value and _is_scalar(name_to_value[candidate]):
                return float(name_to_value[candidate]), candidate
        schedule = getattr(self.model, "lr_schedule", None)
        if callable(schedule):
            try:
                return float(schedule(self.model._current_progress_remaining)), "lr_schedule"
            except (TypeError, ValueError):
                return None
        return None

    def _learning_rate_cause(self, key: str = "") -> str:
        rate = self._learning_rate(key)
        if rate is None:
            return "the update diverged: the learning rate may be too high"
        return f"the learning rate ({rate[0]:g}, {rate[1]}) may be too high"

    # --------------------------------------------------------------------------------------------- parameters

    def _first_bad_parameter(self) -> tuple[str, float, list[str]] | None:
        """The first non-finite parameter of ``model.policy`` (name, value) and the names of all of them, if any."""
        named = [(name, p) for name, p in self.model.policy.named_parameters() if p.is_floating_point()]
        if not named:
            return None
        with th.no_grad():
            finite = th.stack([th.isfinite(p).all() for _, p in named])  # (n_tensors,): one device sync below
            if bool(finite.all()):
                return None
            bad = [name for (name, _), ok in zip(named, finite.tolist(), strict=True) if not ok]
            first = dict(named)[bad[0]]
            value = float(first[~th.isfinite(first)].flatten()[0])
        return bad[0], value, bad

    def _check_parameters(self) -> None:
        found = self._first_bad_parameter()
        step = self.model.num_timesteps
        if self.verbose >= 2:
            print(f"DivergenceGuard: parameters at step {step}: {'non-finite' if found else 'finite'}")
        if found is None:
            return
        name, value, bad = found
        total = sum(1 for p in self.model.policy.parameters() if p.is_floating_point())
        also = f", also {', '.join(bad[1:4])}{', ...' if len(bad) > 4 else ''}" if len(bad) > 1 else ""
        raise DivergenceError(
            f"parameter {name} of the policy is {_value_text(value)} at step {step} ({len(bad)} of {total} tensors "
            f"non-finite{also}): the last update diverged, {self._learning_rate_cause()}",
            name,
            value,
            step,
        )


def _is_scalar(value: Any) -> bool:
    return isinstance(value, (float, int, np.floating, np.integer)) and not isinstance(value, bool)


def _contains_guard(callback: Any) -> bool:
    """Whether a callback (a list, a ``CallbackList``, an ``EveryNTimesteps``, ...) holds a DivergenceGuard."""
    if isinstance(callback, DivergenceGuard):
        return True
    if isinstance(callback, (list, tuple)):
        return any(_contains_guard(item) for item in callback)
    if isinstance(callback, CallbackList):
        return _contains_guard(callback.callbacks)
    inner = getattr(callback, "callback", None) if isinstance(callback, BaseCallback) else None
    return inner is not None and inner is not callback and _contains_guard(inner)


class DivergenceGuardMixin:
    """
    Mixin for sb3_robust's algorithms: every ``learn()`` runs a :class:`DivergenceGuard` with its default settings
    (inputs every step, ``train/`` losses after every update, parameters every 1 000 steps), so a NaN reward or
    observation, or a diverging update, stops training with a one-line :class:`DivergenceError` instead of training
    every weight to NaN. A :class:`DivergenceGuard` among the callbacks given to ``learn()`` replaces the default
    one (to change its settings); ``model.divergence_guard = False`` trains without any (the setting is saved with
    the model).

    It overrides ``BaseAlgorithm._init_callback`` (stable_baselines3/common/base_class.py, SB3 2.x), which
    ``_setup_learn`` calls with ``learn()``'s callback; ``tests/test_divergence_guard.py`` fails if a new SB3 stops
    calling it there.
    """

    #: run a :class:`DivergenceGuard` in every ``learn()`` (set ``False`` on a model to train without one)
    divergence_guard: bool = True

    def _init_callback(self, callback: Any, progress_bar: bool = False) -> BaseCallback:
        if check_bool("divergence_guard", self.divergence_guard) and not _contains_guard(callback):
            if callback is None:
                callbacks = []
            elif isinstance(callback, list):
                callbacks = list(callback)
            else:
                callbacks = [callback if isinstance(callback, BaseCallback) else ConvertCallback(callback)]
            callback = [*callbacks, DivergenceGuard()]
        return super()._init_callback(callback, progress_bar)  # type: ignore[misc]


class StopTrainingOnUpdates(BaseCallback):
    """
    Stop training once the model has made ``max_updates`` updates (its ``_n_updates``, as ``train/n_updates`` logs
    it): at the first env step after the last one, so that the run ends with exactly that many updates whatever the
    step budget (an episodic method's rollout of N episodes has no fixed number of steps). For a protocol counted in
    updates, e.g. the Random Barrier report's 10 updates of 1 000 episodes, with the step budget as a cap.

    As an rl-zoo hyperparameter: ``callback: [{sb3_robust.common.callbacks.StopTrainingOnUpdates: {max_updates: 10}}]``.

    :param max_updates: the number of updates after which training stops (>= 1)
    :param verbose: 1 prints a line when it stops the run
    """

    def __init__(self, max_updates: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.max_updates = check_int("max_updates", max_updates, 1)

    def _on_step(self) -> bool:
        n_updates = int(getattr(self.model, "_n_updates", 0))
        if n_updates < self.max_updates:
            return True
        if self.verbose:
            print(f"StopTrainingOnUpdates: {n_updates} updates made, stopping at step {self.num_timesteps}")
        return False


__all__ = ["UNCHECKED_KEYS", "DivergenceError", "DivergenceGuard", "DivergenceGuardMixin", "StopTrainingOnUpdates"]
