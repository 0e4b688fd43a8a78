"""
The Lagrangian machinery shared by CVaRReinforce and CVaRActorCritic (Chow, Ghavamzadeh, Janson & Pavone,
"Risk-Constrained Reinforcement Learning with Percentile Risk Criteria", JMLR 2018): the checks of the risk
arguments, the learned scalars λ, λ_max and ν, and their projected Robbins–Monro steps.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th

from sb3_robust.common.checks import (
    OFF_POLICY_CHECKS,
    Check,
    check_float,
    check_interval,
    check_str,
    float_in,
    int_at_least,
    optional,
)
from sb3_robust.common.risk import project, step_size

#: the measure each constraint bounds, for messages
MEASURES = {"cvar": "CVaR", "var": "VaR"}
#: float32 safety: the bounds of ``reward_scale`` (c), so that c times a cost of up to 1e12 and the products below
#: stay far inside float32's range (3.4e38) in the policy's loss and in the augmented observations
REWARD_SCALE_BOUNDS = (1e-6, 1e6)
#: the largest λ_max (``lagrange_max``; λ_max doubles whenever λ reaches it, up to this cap)
LAGRANGE_CAP = 1e6
#: the largest step-size constant c_i (``lagrange_lr``, ``var_lr``) and coefficient (``ent_coef``, ``vf_coef``)
RATE_CAP = 1e6
#: the largest magnitude of a cost level in the env's units (``threshold``, ``var_init``, ``var_bounds``)
COST_CAP = 1e12


def check_rate(name: str, value: object) -> float:
    """
    A non-negative step-size constant or loss coefficient, at most :data:`RATE_CAP` (float32 safety).

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the value as a float
    :raises TypeError: if it is not a number
    :raises ValueError: if it is outside [0, :data:`RATE_CAP`]
    """
    return check_float(name, value, 0.0, RATE_CAP)


def check_cost_level(name: str, value: object) -> float:
    """
    A cost level in the env's units (β, ν), within ±:data:`COST_CAP` (float32 safety).

    :param name: parameter name, used in the message
    :param value: the value given
    :return: the value as a float
    """
    return check_float(name, value, -COST_CAP, COST_CAP)


def check_cost_interval(name: str, value: object) -> tuple[float, float]:
    """
    An interval of cost levels ``(low, high)`` in the env's units, within ±:data:`COST_CAP`.

    :param name: parameter name, used in the message
    :param value: the value given
    :return: ``(low, high)`` as floats
    """
    return check_interval(name, value, -COST_CAP, COST_CAP)


#: SB3's on-policy arguments that both algorithms take (the checks and messages of the off-policy table)
ON_POLICY_CHECKS: dict[str, Check] = {
    **{name: OFF_POLICY_CHECKS[name] for name in ("learning_rate", "gamma", "policy_kwargs", "tensorboard_log")},
    "ent_coef": check_rate,
    "stats_window_size": int_at_least(1),
    "verbose": OFF_POLICY_CHECKS["verbose"],
    "seed": OFF_POLICY_CHECKS["seed"],
}
#: the risk constraint's arguments, shared by both algorithms (``step_size_exponents`` is each one's: its timescale
#: rule differs). Every scale, budget and step size has float32-safe bounds. ``lagrange_init <= lagrange_max`` and
#: ``var_init`` in ``var_bounds`` are :meth:`LagrangianMixin._check_hyperparameter_relations`
LAGRANGIAN_CHECKS: dict[str, Check] = {
    "confidence": float_in(0.0, 1.0, low_open=True, high_open=True),  # α
    "threshold": optional(check_cost_level),  # β: required with a constraint (LagrangianMixin._check_threshold)
    "cost_info_key": optional(check_str),
    "reward_scale": float_in(*REWARD_SCALE_BOUNDS),
    "lagrange_max": float_in(0.0, LAGRANGE_CAP),
    "lagrange_init": float_in(),  # λ_0 in [0, λ_max]
    "lagrange_lr": check_rate,  # c_1
    "var_init": optional(check_cost_level),  # ν_0
    "var_lr": check_rate,  # c_3
    "var_bounds": optional(check_cost_interval),  # Γ_N's interval
    "step_size_offset": float_in(0.0, low_open=True),  # κ
}


def step_costs_from_info(infos: list[dict[str, Any]], key: str) -> np.ndarray:
    """
    The cost of each env's step, ``info[key]``.

    :param infos: the step infos of a VecEnv
    :param key: the ``cost_info_key``
    :return: (n_envs,) float64
    :raises ValueError: naming ``cost_info_key`` if an info lacks the key or holds no number there
    """
    try:
        return np.array([float(info[key]) for info in infos])
    except KeyError:
        keys = sorted(name for name in infos[0] if name != "terminal_observation")
        raise ValueError(f"cost_info_key={key!r} is not in the env's step info (its keys: {keys})") from None
    except (TypeError, ValueError):
        values = [info[key] for info in infos]
        raise ValueError(f"cost_info_key={key!r} must hold a number in every step's info, got {values!r}") from None


class LagrangianMixin:
    """
    λ, λ_max and ν of a risk-constrained algorithm, as float64 tensors saved with the model (the second list of
    ``_get_torch_save_params``: SB3's pattern for a learned scalar), and their projected steps.

    ν is kept in the env's cost units; the algorithms work in the scaled units (``reward_scale`` times them).
    Classes using it take the arguments of :data:`LAGRANGIAN_CHECKS` and ``step_size_exponents``, and set
    ``constraint`` (``"cvar"``, ``"var"`` or None).
    """

    constraint: str | None
    confidence: float
    threshold: float | None
    reward_scale: float
    lagrange_init: float
    lagrange_max: float
    lagrange_lr: float
    var_init: float | None
    var_lr: float
    var_bounds: tuple[float, float] | None
    step_size_exponents: tuple[float, ...]
    step_size_offset: float
    device: th.device
    lagrange_multiplier: th.Tensor
    lagrange_multiplier_max: th.Tensor
    nu: th.Tensor
    _n_updates: int

    def _check_hyperparameter_relations(self) -> None:
        """λ_0 in [0, λ_max] and ν_0 in Γ_N's interval."""
        check_float("lagrange_init", self.lagrange_init, 0.0, self.lagrange_max)
        bounds = self.var_bounds
        if self.var_init is not None and bounds is not None and not bounds[0] <= self.var_init <= bounds[1]:
            raise ValueError(f"var_init must lie in var_bounds={bounds}, got {self.var_init!r}")

    def _check_threshold(self) -> None:
        """
        A constraint needs its bound β. Checked in ``_setup_model`` only: ``load()`` builds the model with the
        default ``threshold=None`` before it applies the saved value.

        :raises ValueError: for a constraint without a threshold
        """
        if self.constraint is not None and self.threshold is None:
            raise ValueError(
                f"threshold (β, the bound on the {MEASURES[self.constraint]}) is required with "
                f"constraint={self.constraint!r}, got None"
            )

    def _scaled_threshold(self) -> float:
        """
        β in the scaled units (``reward_scale`` times ``threshold``), for a model with a constraint.

        :return: c·β
        :raises ValueError: if the model has no threshold
        """
        self._check_threshold()
        if self.threshold is None:
            raise ValueError("threshold is None: a risk-neutral model has no bound β")
        return self.reward_scale * self.threshold

    def _init_lagrangian(self) -> None:
        """
        Create λ_0 (0 without a constraint), λ_max and ν_0; ``load()`` then restores the saved values over them
        (so a risk-neutral model loaded with a constraint starts from λ = 0 under λ_max = ``lagrange_max``).
        """
        constrained = self.constraint is not None
        self.lagrange_multiplier = th.tensor(self.lagrange_init if constrained else 0.0, dtype=th.float64, device=self.device)
        self.lagrange_multiplier_max = th.tensor(self.lagrange_max, dtype=th.float64, device=self.device)
        self.nu = th.tensor(0.0 if self.var_init is None else self.var_init, dtype=th.float64, device=self.device)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], ["lagrange_multiplier", "lagrange_multiplier_max", "nu"]

    @property
    def _multiplier_is_zero(self) -> bool:
        """λ ≡ 0: no constraint, or λ_max = 0 (λ_max only doubles from a positive value): ν then gets no step."""
        return self.constraint is None or float(self.lagrange_multiplier_max) == 0.0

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
        Load the model from a zip file (SB3's ``load``). An override of ``lagrange_max``, ``lagrange_init``,
        ``var_init`` or ``var_bounds`` takes effect on the saved λ_max, λ and ν (SB3 would restore the saved tensors
        over it): λ_max = ``lagrange_max`` (λ clipped to it), λ = ``lagrange_init``, ν = ``var_init`` (None:
        CVaRReinforce takes the next batch's VaR), ν projected onto ``var_bounds``.

        :param path: path to the file (or a file-like) where to load the agent from
        :param env: the new environment to run the loaded model on (can be None if you only need prediction)
        :param device: device on which the code should run
        :param custom_objects: dictionary of objects to replace upon loading, as in SB3
        :param print_system_info: whether to print the system info of the saved model and of this machine
        :param force_reset: force a ``reset()`` before training (as in SB3)
        :param kwargs: extra arguments to change the model when loading (constructor arguments only)
        :return: new model instance with loaded parameters
        """
        overrides = dict(kwargs)
        if "lagrange_max" in kwargs and "lagrange_init" not in kwargs:
            # λ_0 is history once trained: a lower λ_max keeps the saved λ_0 within the check lagrange_init <= lagrange_max
            from stable_baselines3.common.save_util import load_from_zip_file

            data = load_from_zip_file(path, device=device, custom_objects=custom_objects, load_data=True)[0] or {}
            saved, lagrange_max = data.get("lagrange_init"), kwargs["lagrange_max"]
            if isinstance(saved, float) and isinstance(lagrange_max, (int, float)) and saved > lagrange_max:
                kwargs["lagrange_init"] = lagrange_max
        model = super().load(  # type: ignore[misc]  # a mixin: super() is the SB3 algorithm's
            path,
            env=env,
            device=device,
            custom_objects=custom_objects,
            print_system_info=print_system_info,
            force_reset=force_reset,
            **kwargs,
        )
        model._apply_risk_overrides(overrides)
        return model

    def _apply_risk_overrides(self, overrides: dict[str, Any]) -> None:
        """Set the saved λ_max, λ and ν to the ``load()`` overrides (already checked by ``_setup_model``)."""
        if "lagrange_max" in overrides:
            self.lagrange_multiplier_max.fill_(self.lagrange_max)
            self.lagrange_multiplier.clamp_(0.0, self.lagrange_max)
        if "lagrange_init" in overrides:
            self.lagrange_multiplier.fill_(self.lagrange_init if self.constraint is not None else 0.0)
        if "var_init" in overrides:
            self.nu.fill_(0.0 if self.var_init is None else self.var_init)
            if hasattr(self, "_nu_initialised"):
                self._nu_initialised = self.var_init is not None
        if "var_bounds" in overrides and self.var_bounds is not None:
            self.nu.fill_(project(float(self.nu), self.var_bounds))

    def _step_size(self, which: int, scale: float, iteration: int | None = None) -> float:
        """ζ_i(k) = scale / (1 + k/κ)^{p_i}; ``which`` 0: λ, 1: θ, 2: ν; k the update count unless ``iteration``."""
        k = self._n_updates if iteration is None else iteration
        return step_size(scale, self.step_size_exponents[which], k, self.step_size_offset)

    def _update_nu(self, nu_gradient: float, bounds: tuple[float, float] | list[float], iteration: int | None = None) -> None:
        """
        ν_{k+1} = Γ_N[ν_k − ζ_3(k) ∂_ν L]: the gradient and ζ_3 in the scaled units, Γ_N's interval in the env's.

        :param nu_gradient: ∂_ν L, in the scaled units
        :param bounds: Γ_N's interval, in the env's cost units
        :param iteration: k (None: the update count)
        """
        scale = self.reward_scale
        nu = scale * float(self.nu) - self._step_size(2, self.var_lr, iteration) * nu_gradient
        self.nu.fill_(project(nu / scale, bounds))

    def _update_lagrange_multiplier(self, lagrange_gradient: float, iteration: int | None = None) -> None:
        """
        λ_{k+1} = Γ_Λ[λ_k + ζ_1(k) ∇_λ L], Γ_Λ the clip to [0, λ_max]: λ rises while the constraint is violated
        (∇_λ L > 0). When λ reaches λ_max, λ_max doubles, up to :data:`LAGRANGE_CAP` (float32 safety): our choice,
        the paper's Γ_Λ projects onto a fixed [0, λ_max].

        :param lagrange_gradient: ∇_λ L, the constraint's estimated violation (in the scaled units)
        :param iteration: k (None: the update count)
        """
        lagrange_max = float(self.lagrange_multiplier_max)
        step = self._step_size(0, self.lagrange_lr, iteration)
        new_lagrange = project(float(self.lagrange_multiplier) + step * lagrange_gradient, (0.0, lagrange_max))
        if lagrange_max > 0.0 and new_lagrange >= lagrange_max:
            self.lagrange_multiplier_max.fill_(min(2.0 * lagrange_max, max(LAGRANGE_CAP, lagrange_max)))
        self.lagrange_multiplier.fill_(new_lagrange)


__all__ = [
    "COST_CAP",
    "LAGRANGE_CAP",
    "LAGRANGIAN_CHECKS",
    "MEASURES",
    "ON_POLICY_CHECKS",
    "RATE_CAP",
    "REWARD_SCALE_BOUNDS",
    "LagrangianMixin",
    "check_cost_interval",
    "check_cost_level",
    "check_rate",
    "step_costs_from_info",
]
