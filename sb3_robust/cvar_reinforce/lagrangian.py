"""
The Lagrangian machinery shared by CVaRReinforce and CVaRActorCritic: the risk arguments and their checks, the
learned scalars λ, λ_max and ν, and their projected Robbins–Monro steps.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch as th

from sb3_robust.common.checks import ATTRIBUTE_NAMES, check_float, check_interval, check_str
from sb3_robust.common.risk import check_step_size_exponents, project, step_size

#: the constructor arguments of the risk constraint, shared by both algorithms
RISK_ARGUMENTS = (
    "confidence",
    "threshold",
    "cost_info_key",
    "reward_scale",
    "lagrange_init",
    "lagrange_max",
    "lagrange_lr",
    "var_init",
    "var_lr",
    "var_bounds",
    "step_size_exponents",
    "step_size_offset",
)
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


def check_risk_arguments(
    args: dict[str, Any],
    constraint: str | None,
    complete: bool = True,
    check_exponents: Callable[[str, Any], tuple[float, ...]] = check_step_size_exponents,
) -> dict[str, Any]:
    """
    Check the risk constraint's arguments (the names of :data:`RISK_ARGUMENTS`).

    Every scale, budget and step size has float32-safe bounds: ``reward_scale`` in :data:`REWARD_SCALE_BOUNDS`,
    ``lagrange_max`` <= :data:`LAGRANGE_CAP`, ``lagrange_lr`` and ``var_lr`` <= :data:`RATE_CAP`, and the cost levels
    (``threshold``, ``var_init``, ``var_bounds``) within ±:data:`COST_CAP`.

    :param args: argument name → value
    :param constraint: ``"cvar"``, ``"var"`` or None (already checked)
    :param complete: whether these are the final values (False while ``load()`` builds the model from the
        defaults): then a constraint needs a threshold
    :param check_exponents: the check of ``step_size_exponents`` (the algorithm's timescale rule)
    :return: the checked values, converted to plain Python types
    :raises TypeError: for a value of the wrong kind
    :raises ValueError: for a value out of range, or a constraint without a threshold
    """
    checked: dict[str, Any] = {}

    def cost_level(name: str, value: Any) -> float:
        return check_float(name, value, -COST_CAP, COST_CAP)

    def cost_interval(name: str, value: Any) -> tuple[float, float]:
        return check_interval(name, value, -COST_CAP, COST_CAP)

    optional = {"var_init": cost_level, "var_bounds": cost_interval, "cost_info_key": check_str, "threshold": cost_level}
    for name, check in optional.items():
        checked[name] = None if args[name] is None else check(name, args[name])
    if complete and constraint is not None and checked["threshold"] is None:
        raise ValueError(
            f"threshold (β, the bound on the {MEASURES[constraint]}) is required with constraint={constraint!r}, got None"
        )
    checked["confidence"] = check_float("confidence", args["confidence"], 0.0, 1.0, low_open=True, high_open=True)
    checked["reward_scale"] = check_float("reward_scale", args["reward_scale"], *REWARD_SCALE_BOUNDS)
    lagrange_max = checked["lagrange_max"] = check_float("lagrange_max", args["lagrange_max"], 0.0, LAGRANGE_CAP)
    checked["lagrange_init"] = check_float("lagrange_init", args["lagrange_init"], 0.0, lagrange_max)
    checked["lagrange_lr"] = check_rate("lagrange_lr", args["lagrange_lr"])
    checked["var_lr"] = check_rate("var_lr", args["var_lr"])
    checked["step_size_exponents"] = check_exponents("step_size_exponents", args["step_size_exponents"])
    checked["step_size_offset"] = check_float("step_size_offset", args["step_size_offset"], 0.0, low_open=True)
    var_init, bounds = checked["var_init"], checked["var_bounds"]
    if var_init is not None and bounds is not None and not bounds[0] <= var_init <= bounds[1]:
        raise ValueError(f"var_init must lie in var_bounds={bounds}, got {var_init!r}")
    return checked


class LagrangianMixin:
    """
    λ, λ_max and ν of a risk-constrained algorithm, as float64 tensors saved with the model (the second list of
    ``_get_torch_save_params``: SB3's pattern for a learned scalar), and their projected steps.

    ν is kept in the env's cost units; the algorithms work in the scaled units (``reward_scale`` times them).
    Classes using it set ``constraint``, ``lagrange_init``, ``lagrange_max``, ``var_init``, ``var_lr``,
    ``lagrange_lr``, ``step_size_exponents``, ``step_size_offset``, ``reward_scale`` and ``device``.
    """

    lagrange_multiplier: th.Tensor
    lagrange_multiplier_max: th.Tensor
    nu: th.Tensor
    _n_updates: int

    #: constructor arguments the class checks (at construction and after load())
    checked_arguments: tuple[str, ...]
    #: arguments SB3 stores or converts itself (not set from the checked values)
    _stored_by_sb3 = ("tensorboard_log", "policy_kwargs", "learning_rate")

    def _store_checked(self, checked: dict[str, Any]) -> None:
        """Set the checked values as attributes (under SB3's names where they differ)."""
        for name in self.checked_arguments:
            if name not in self._stored_by_sb3:
                setattr(self, ATTRIBUTE_NAMES.get(name, name), checked[name])

    def _recheck_arguments(self) -> None:
        """
        Check the model's values again (``load()`` skips ``__init__``): the saved ones and the caller's overrides,
        which ``load()`` sets under the argument's name.
        """
        for name, attribute in ATTRIBUTE_NAMES.items():
            if name in self.__dict__:
                setattr(self, attribute, self.__dict__.pop(name))
        values = {name: getattr(self, ATTRIBUTE_NAMES.get(name, name)) for name in self.checked_arguments}
        self._store_checked(self._check_arguments(values))  # type: ignore[attr-defined]

    def _init_lagrangian(self) -> None:
        """
        Create λ_0 (0 without a constraint), λ_max and ν_0; ``load()`` then restores the saved values over them
        (so a risk-neutral model loaded with a constraint starts from λ = 0 under λ_max = ``lagrange_max``).
        """
        constrained = getattr(self, "constraint", "cvar") is not None
        device = self.device  # type: ignore[attr-defined]
        self.lagrange_multiplier = th.tensor(self.lagrange_init if constrained else 0.0, dtype=th.float64, device=device)  # type: ignore[attr-defined]
        self.lagrange_multiplier_max = th.tensor(self.lagrange_max, dtype=th.float64, device=device)  # type: ignore[attr-defined]
        self.nu = th.tensor(0.0 if self.var_init is None else self.var_init, dtype=th.float64, device=device)  # type: ignore[attr-defined]

    @property
    def _multiplier_is_zero(self) -> bool:
        """λ ≡ 0: no constraint, or λ_max = 0 (λ_max only doubles from a positive value): ν then gets no step."""
        return getattr(self, "constraint", "cvar") is None or float(self.lagrange_multiplier_max) == 0.0

    @classmethod
    def load(cls, path: Any, env: Any = None, device: Any = "auto", custom_objects: Any = None, **kwargs: Any) -> Any:
        """
        Load the model from a zip file (SB3's ``load``). An override of ``lagrange_max``, ``lagrange_init``,
        ``var_init`` or ``var_bounds`` takes effect on the saved λ_max, λ and ν (SB3 would restore the saved tensors
        over it): λ_max = ``lagrange_max`` (λ clipped to it), λ = ``lagrange_init``, ν = ``var_init`` (None:
        CVaRReinforce takes the next batch's VaR), ν projected onto ``var_bounds``.

        :param path: path to the file (or a file-like) where to load the agent from
        :param env: the new environment to run the loaded model on (can be None if you only need prediction)
        :param device: device on which the code should run
        :param custom_objects: dictionary of objects to replace upon loading, as in SB3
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
        model = super().load(path, env=env, device=device, custom_objects=custom_objects, **kwargs)  # type: ignore[misc]
        model._apply_risk_overrides(overrides)
        return model

    def _apply_risk_overrides(self, overrides: dict[str, Any]) -> None:
        """Set the saved λ_max, λ and ν to the ``load()`` overrides (already checked by ``_setup_model``)."""
        if "lagrange_max" in overrides:
            self.lagrange_multiplier_max.fill_(self.lagrange_max)  # type: ignore[attr-defined]
            self.lagrange_multiplier.clamp_(0.0, self.lagrange_max)  # type: ignore[attr-defined]
        if "lagrange_init" in overrides:
            constrained = getattr(self, "constraint", "cvar") is not None
            self.lagrange_multiplier.fill_(self.lagrange_init if constrained else 0.0)  # type: ignore[attr-defined]
        if "var_init" in overrides:
            var_init = self.var_init  # type: ignore[attr-defined]
            self.nu.fill_(0.0 if var_init is None else var_init)
            if hasattr(self, "_nu_initialised"):
                self._nu_initialised = var_init is not None
        bounds = self.var_bounds  # type: ignore[attr-defined]
        if "var_bounds" in overrides and bounds is not None:
            self.nu.fill_(project(float(self.nu), bounds))

    def _step_size(self, which: int, scale: float, iteration: int | None = None) -> float:
        """ζ_i(k) = scale / (1 + k/κ)^{p_i}; ``which`` 0: λ, 1: θ, 2: ν; k the update count unless ``iteration``."""
        k = self._n_updates if iteration is None else iteration
        return step_size(scale, self.step_size_exponents[which], k, self.step_size_offset)  # type: ignore[attr-defined]

    def _update_nu(self, nu_gradient: float, bounds: tuple[float, float] | list[float], iteration: int | None = None) -> None:
        """
        ν_{k+1} = Γ_N[ν_k − ζ_3(k) ∂_ν L]: the gradient and ζ_3 in the scaled units, Γ_N's interval in the env's.

        :param nu_gradient: ∂_ν L, in the scaled units
        :param bounds: Γ_N's interval, in the env's cost units
        :param iteration: k (None: the update count)
        """
        scale = self.reward_scale  # type: ignore[attr-defined]
        nu = scale * float(self.nu) - self._step_size(2, self.var_lr, iteration) * nu_gradient  # type: ignore[attr-defined]
        self.nu.fill_(project(nu / scale, bounds))

    def _update_lagrange_multiplier(self, lagrange_gradient: float, iteration: int | None = None) -> None:
        """
        λ_{k+1} = Γ_Λ[λ_k + ζ_1(k) ∇_λ L], Γ_Λ the clip to [0, λ_max]: λ rises while the constraint is violated
        (∇_λ L > 0); when λ reaches λ_max, λ_max doubles [seed 002], up to :data:`LAGRANGE_CAP` (float32 safety).

        :param lagrange_gradient: ∇_λ L, the constraint's estimated violation (in the scaled units)
        :param iteration: k (None: the update count)
        """
        lagrange_max = float(self.lagrange_multiplier_max)
        step = self._step_size(0, self.lagrange_lr, iteration)  # type: ignore[attr-defined]
        new_lagrange = project(float(self.lagrange_multiplier) + step * lagrange_gradient, (0.0, lagrange_max))
        if lagrange_max > 0.0 and new_lagrange >= lagrange_max:
            self.lagrange_multiplier_max.fill_(min(2.0 * lagrange_max, max(LAGRANGE_CAP, lagrange_max)))
        self.lagrange_multiplier.fill_(new_lagrange)


__all__ = [
    "COST_CAP",
    "LAGRANGE_CAP",
    "MEASURES",
    "RATE_CAP",
    "REWARD_SCALE_BOUNDS",
    "RISK_ARGUMENTS",
    "LagrangianMixin",
    "check_rate",
    "check_risk_arguments",
]
