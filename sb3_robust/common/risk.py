"""
Risk measures of a sample of episode costs and the Robbins–Monro step sizes of the risk-constrained updates.

Convention (Chow, Ghavamzadeh, Janson & Pavone, JMLR 2018): a *cost* is to be minimised, a high cost is bad, and the
risk lies in the upper tail. With confidence level α ∈ (0, 1):

- ``VaR_α(X) = inf{x : P(X <= x) >= α}``, the α-quantile (for a sample: the ⌈αN⌉-th smallest value, numpy's
  ``"inverted_cdf"`` quantile);
- ``CVaR_α(X) = min_ν ν + E[(X − ν)⁺]/(1 − α)`` (Rockafellar & Uryasev 2000), whose minimum is attained at
  ``ν = VaR_α(X)``: for a sample, the empirical distribution's CVaR, the mean of its worst 1 − α.

α is always this confidence level, named ``confidence`` in every signature (CVaR_0.95 is the mean of the worst 5 %).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_robust.common.checks import check_float, check_float_sequence


def _costs(costs: Any) -> np.ndarray:
    values = np.asarray(costs, dtype=np.float64).reshape(-1)
    if values.size == 0:
        raise ValueError("costs must hold at least one value, got an empty sample")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"costs must be finite, got {values[~np.isfinite(values)][:3].tolist()} among them")
    return values


def empirical_var(costs: Any, confidence: float) -> float:
    """
    The empirical value at risk ``VaR_α``: the smallest sample value ``x`` with ``P̂(X <= x) >= α``.

    :param costs: the sample, any shape (flattened)
    :param confidence: α in (0, 1)
    :return: the ⌈αN⌉-th smallest cost
    """
    alpha = check_float("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    values = np.sort(_costs(costs))
    # ⌈αN⌉-th smallest, 1-based; the tolerance keeps αN = 95.00000000000001 from rounding up to 96
    rank = max(1, math.ceil(alpha * values.size - 1e-9))
    return float(values[rank - 1])


def rockafellar_uryasev(costs: Any, nu: float, confidence: float) -> float:
    """
    The Rockafellar–Uryasev function ``H_α(X, ν) = ν + E[(X − ν)⁺]/(1 − α)`` of a sample (the CVaR constraint of
    the Lagrangian, before its minimisation over ν).

    :param costs: the sample, any shape (flattened)
    :param nu: ν, the VaR estimate
    :param confidence: α in (0, 1)
    :return: ``H_α``; its minimum over ν is the sample's CVaR
    """
    alpha = check_float("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    values = _costs(costs)
    return float(nu + np.maximum(values - nu, 0.0).mean() / (1.0 - alpha))


def empirical_cvar(costs: Any, confidence: float) -> float:
    """
    The empirical conditional value at risk ``CVaR_α``: ``H_α`` at ``ν = VaR_α`` (the mean of the worst 1 − α
    of the sample, the atom at the VaR split as the definition requires).

    :param costs: the sample, any shape (flattened)
    :param confidence: α in (0, 1)
    :return: the sample's CVaR (>= its VaR)
    """
    return rockafellar_uryasev(costs, empirical_var(costs, confidence), confidence)


def check_exponents(name: str, exponents: Any, low: float, high: float = 1.0, low_open: bool = False) -> tuple[float, ...]:
    """
    Three step-size decay exponents (λ's, θ's, ν's), each in the interval given.

    :param name: parameter name, used in the message
    :param exponents: the three exponents, λ's first
    :param low: lower bound of each exponent
    :param high: upper bound of each exponent
    :param low_open: exclude ``low`` itself
    :return: the exponents as floats
    :raises TypeError: if not a sequence of numbers
    :raises ValueError: if there are not three, or one is out of bounds
    """
    values = check_float_sequence(name, exponents, low=low, high=high, low_open=low_open)
    if len(values) != 3:
        raise ValueError(f"{name} must hold 3 exponents (λ, θ, ν), got {exponents!r}")
    return values


def check_timescale_order(name: str, exponents: Sequence[float], strict: bool = True) -> None:
    """
    The order of the timescales: λ slowest, ν fastest. ``strict``: ``p_1 > p_2 > p_3``, so that ``ζ_1 = o(ζ_2)`` and
    ``ζ_2 = o(ζ_3)`` (the three timescales of the convergence proof); otherwise ``p_1 >= p_2 >= p_3``, which keeps
    the speeds' order critic >= ν >= θ >= λ when the critic's step does not decay (exponent 0).

    :param name: parameter name, used in the message
    :param exponents: (p_1, p_2, p_3), λ's first
    :param strict: whether the exponents must strictly decrease
    :raises ValueError: if they are out of order
    """
    p_1, p_2, p_3 = exponents
    if strict and not p_1 > p_2 > p_3:
        raise ValueError(
            f"{name} must strictly decrease (λ slowest, ν fastest: ζ_λ = o(ζ_θ), ζ_θ = o(ζ_ν)), got {exponents!r}"
        )
    if not strict and not p_1 >= p_2 >= p_3:
        raise ValueError(
            f"{name} must not increase from λ to ν (the speeds must keep critic >= ν >= θ >= λ), got {exponents!r}"
        )


def check_step_size_exponents(name: str, exponents: Any) -> tuple[float, ...]:
    """
    Exponents ``p_1 > p_2 > p_3`` of the step sizes ``ζ_i(k) = c_i / (k + 1)^{p_i}`` of λ (slowest), θ and ν
    (fastest). Each in (0.5, 1], so that ``Σ_k ζ(k) = ∞`` and ``Σ_k ζ(k)² < ∞`` (Robbins–Monro); strictly
    decreasing (:func:`check_timescale_order`).

    :param name: parameter name, used in the message
    :param exponents: the three exponents, λ's first
    :return: the exponents as floats
    :raises TypeError: if not a sequence of three numbers
    :raises ValueError: if one is outside (0.5, 1] or they do not strictly decrease
    """
    values = check_exponents(name, exponents, 0.5, low_open=True)
    check_timescale_order(name, values)
    return values


def step_size(scale: float, exponent: float, iteration: int, offset: float = 1.0) -> float:
    """
    The Robbins–Monro step size ``scale / (1 + iteration/offset)^exponent``: ``scale / (iteration + 1)^exponent``
    for ``offset = 1`` (the paper's); a larger offset keeps the step near ``scale`` for about ``offset`` iterations
    before it decays at the same rate (the ``a / (A + k)^p`` form of stochastic approximation), which changes
    neither Σζ = ∞, Σζ² < ∞ nor the ordering of timescales.

    :param scale: c, the step at iteration 0
    :param exponent: p
    :param iteration: k >= 0, the number of updates made so far
    :param offset: the iteration scale of the decay, > 0
    :return: ζ(k)
    """
    return scale / (1.0 + iteration / offset) ** exponent


def project(value: float, bounds: Sequence[float]) -> float:
    """
    The projection Γ onto the interval ``bounds = (low, high)`` (a clip).

    :param value: the point
    :param bounds: ``(low, high)``, ``low <= high``; either may be infinite
    :return: the nearest point of the interval
    """
    return float(min(max(value, bounds[0]), bounds[1]))


__all__ = [
    "check_exponents",
    "check_step_size_exponents",
    "check_timescale_order",
    "empirical_cvar",
    "empirical_var",
    "project",
    "rockafellar_uryasev",
    "step_size",
]
