"""
Barron's general and adaptive robust loss.

Paper: J. T. Barron, "A General and Adaptive Robust Loss Function", CVPR 2019, https://arxiv.org/abs/1701.03077

For a residual ``x``, a shape parameter ``α`` and a scale ``c > 0``, with ``z = (x/c)²`` and ``b = |α − 2|``::

    ρ(x, α, c) = b/α · ((z/b + 1)^(α/2) − 1)

and its limits and closed forms::

    α = 2     ½ z                     L2
    α = 1     √(z + 1) − 1            pseudo-Huber / Charbonnier
    α = 0     log(½ z + 1)            Cauchy / Lorentzian
    α = −2    2z / (z + 4)            Geman–McClure
    α = −∞    1 − exp(−½ z)           Welsch / Leclerc
    α = +∞    exp(½ z) − 1            (the paper's limit; not a robust loss: it grows exponentially)

Every α gives ``ρ(0) = 0``, ``ρ >= 0``, ``ρ`` increasing in ``|x|`` and ``ρ ≈ ½ z`` near 0 (``dρ/dx ≈ x/c²``).

Stable evaluation. With ``L = log1p(z/b)`` (computed as ``log z − log b`` where ``z/b`` overflows):

- ``α < 1``: ``ρ = b/α · expm1(α/2 · L)``. Near α = 0 the ``0/0`` of the formula becomes a product of ``b/α`` and an
  ``expm1`` of a small argument, both accurate; no subtraction is left.
- ``α >= 1``: ``ρ = (z · exp(t) + b · expm1(t))/α`` with ``t = (α − 2)/2 · L`` (the same value: ``α/2 · L = L + t``).
  Near α = 2 (``b → 0``) ``t`` is small and no intermediate of size ``z/b`` appears, so nothing overflows and the
  error stays at a few ulp; for α > 2 both terms are positive, for 1 <= α < 2 the second is at most half the first.
- exactly α ∈ {2, 1, 0, −2, ±∞}: the closed forms, written stably (``log1p``, ``−expm1``, ``z/(√(z + 1) + 1)``);
  ``|α| >= 1e25`` is evaluated by the α = ±∞ form, which agrees with the formula there to 5e-20 (relative).
  A tensor α takes a closed form only where the formula is singular (0, 2, ±∞), so that α = 1 or −2 keep their
  gradient in α; at α = 0 the gradient in α is the formula's derivative there, so an adaptive α started at 0 moves.

Range. ρ is finite wherever its value is representable in ``x``'s dtype, although ``z`` may not be:

- float16 and bfloat16 inputs are evaluated in float32 (whose range holds every ``z`` of a half ``x``) and rounded
  once, so ``x = 300`` at α = 2 gives 45 000, not inf;
- where ``z = (x/c)²`` overflows (float32 from ``|x/c| ≈ 1.8e19``, float64 from ``1.3e154``), ``z/b + 1`` is ``z/b``
  to the last bit, and ρ is computed from ``u = |x|/c`` and ``log z = 2·(log|x| − log c)``: ``½ z`` as
  ``(u·√½)²``, Cauchy as ``log z − log 2``, α = 1 as ``u``, Geman–McClure as 2, Welsch as 1, α < 1 as
  ``b/α · expm1(α/2 · (log z − log b))``, α >= 1 as ``u · exp(α/2 · (log z − log b) + log(b/α) − log u) − b/α``;
- the one exception: for α > 2 the sum ``z·exp(t) + b·expm1(t)`` may overflow where ρ, ``α`` times smaller, would
  not (results above ``max/α``).

Note that ρ is continuous but not differentiable in α at α = 2: ``ρ(2 ± ε) − ½z ≈ ±(zε/4)·log(z/ε)``, so α = 2 ± 1e-4
differs from L2 by about 4e-4 (relative) at ``|x| = c``. At α = 0, ρ is smooth in α.
"""

from __future__ import annotations

import math
from typing import Any

import torch as th

from sb3_robust.common.checks import check_float

#: ``|α|`` from which the α = ±∞ closed form is used (its relative difference from the formula is below 5e-20)
_ALPHA_INFINITE = 1e25
_LOG_TWO = math.log(2.0)
_SQRT_HALF = math.sqrt(0.5)


def _describe(value: Any) -> str:
    if isinstance(value, th.Tensor):
        if value.numel() <= 6:
            return f"{value.detach().cpu().tolist()!r} (tensor of dtype {value.dtype})"
        return f"a tensor of shape {tuple(value.shape)} and dtype {value.dtype}"
    return repr(value)


def _check_x(x: Any) -> th.Tensor:
    if not isinstance(x, th.Tensor) or not x.is_floating_point():
        kind = f"a tensor of dtype {x.dtype}" if isinstance(x, th.Tensor) else f"{x!r} of type {type(x).__name__}"
        raise TypeError(f"x must be a floating-point torch.Tensor, got {kind}")
    return x


def _working_dtype(x: th.Tensor) -> th.dtype:
    """The dtype ρ is computed in: float32 for half-precision ``x`` (float16's range cannot hold ``z``), else ``x``'s."""
    return th.float32 if x.dtype in (th.float16, th.bfloat16) else x.dtype


def _check_tensor(name: str, value: th.Tensor, x: th.Tensor) -> th.Tensor:
    """A floating tensor parameter that broadcasts to ``x.shape`` without changing it, in the working dtype and on
    ``x``'s device."""
    if not value.is_floating_point():
        raise TypeError(f"{name} must be a number or a floating-point tensor, got a tensor of dtype {value.dtype}")
    try:
        shape = th.broadcast_shapes(value.shape, x.shape)
    except RuntimeError:
        shape = None
    if shape != x.shape:
        raise ValueError(
            f"{name} must be broadcastable to the shape of x without changing it, got {name} of shape "
            f"{tuple(value.shape)} and x of shape {tuple(x.shape)}"
        )
    return value.to(device=x.device, dtype=_working_dtype(x))


def _check_alpha(alpha: Any, x: th.Tensor) -> float | th.Tensor:
    if isinstance(alpha, th.Tensor):
        alpha = _check_tensor("alpha", alpha, x)
        if bool(th.isnan(alpha).any()):
            raise ValueError(f"alpha must be a number in [-inf, inf] (not NaN), got {_describe(alpha)}")
        return alpha
    try:
        return check_float("alpha", alpha)  # the TypeError of a string, a bool or a non-number
    except ValueError:
        try:
            number = float(alpha)
        except OverflowError:  # an int beyond the float range
            number = -math.inf if alpha < 0 else math.inf
        if math.isnan(number):
            raise ValueError(f"alpha must be a number in [-inf, inf] (not NaN), got {alpha!r}") from None
        return number  # ±inf


def _check_scale(scale: Any, x: th.Tensor) -> float | th.Tensor:
    if isinstance(scale, th.Tensor):
        scale = _check_tensor("scale", scale, x)
        if not bool(((scale > 0) & th.isfinite(scale)).all()):
            raise ValueError(f"scale must be in (0, inf) everywhere, got {_describe(scale)}")
        return scale
    return check_float("scale", scale, low=0.0, low_open=True)


def _log1p_ratio(z: th.Tensor, b: float | th.Tensor) -> th.Tensor:
    """``log1p(z/b)`` for ``b > 0``, as ``log z − log b`` where ``z/b`` overflows (``b`` tiny, ``z`` large)."""
    ratio = z / b
    if isinstance(b, float) and b >= 1.0:
        return th.log1p(ratio)  # z/b <= z: no overflow
    overflow = th.isinf(ratio) & th.isfinite(z)  # no `if overflow.any()`: that would wait for the device
    # masked inputs: the branch not taken must not produce inf or NaN in the backward pass
    log_b = math.log(b) if isinstance(b, float) else th.log(b)
    large = th.log(th.where(overflow, z, th.ones_like(z))) - log_b
    return th.where(overflow, large, th.log1p(th.where(overflow, th.zeros_like(z), z) / b))


def _below_one(z: th.Tensor, alpha: float | th.Tensor) -> th.Tensor:
    """``b/α · expm1(α/2 · L)``: the formula for α < 1, α ∉ {0, −∞}."""
    b = 2.0 - alpha
    return b / alpha * th.expm1(alpha / 2 * _log1p_ratio(z, b))


def _from_one(z: th.Tensor, alpha: float | th.Tensor) -> th.Tensor:
    """``(z · exp(t) + b · expm1(t))/α``, ``t = (α − 2)/2 · L``: the formula for α >= 1, α ∉ {2, +∞}."""
    b = th.abs(alpha - 2.0) if isinstance(alpha, th.Tensor) else abs(alpha - 2.0)
    t = (alpha - 2.0) / 2 * _log1p_ratio(z, b)
    return (z * th.exp(t) + b * th.expm1(t)) / alpha


def _cauchy(z: th.Tensor) -> th.Tensor:
    return th.log1p(z / 2)


def _welsch(z: th.Tensor) -> th.Tensor:
    return -th.expm1(-z / 2)


def _exponential(z: th.Tensor) -> th.Tensor:
    return th.expm1(z / 2)


def _geman_mcclure(z: th.Tensor) -> th.Tensor:
    return 2 * (z / (z + 4))  # not 2z/(z + 4): 2z overflows for z above half the dtype's maximum


def _float_alpha(z: th.Tensor, alpha: float) -> th.Tensor:
    if alpha == 2.0:
        return z / 2
    if alpha == 0.0:
        return _cauchy(z)
    if alpha == 1.0:
        return z / (th.sqrt(z + 1) + 1)
    if alpha == -2.0:
        return _geman_mcclure(z)
    if alpha <= -_ALPHA_INFINITE:
        return _welsch(z)
    if alpha >= _ALPHA_INFINITE:
        return _exponential(z)
    return _below_one(z, alpha) if alpha < 1.0 else _from_one(z, alpha)


def _float_alpha_large(ratio: th.Tensor, log_z: th.Tensor, alpha: float) -> th.Tensor:
    """
    ρ where z overflows, from ``u = |x|/c`` and ``log z`` (``(z/b + 1)^(α/2)`` is ``(z/b)^(α/2)`` there):
    ``(b/α)·(z/b)^(α/2) = u · exp(α/2·(log z − log b) + log(b/α) − log u)`` for α >= 1, exact at α = 1.
    """
    if alpha == 2.0:
        half = ratio * _SQRT_HALF
        return half * half  # ½z = (u·√½)²
    if alpha == 0.0:
        return log_z - _LOG_TWO
    if alpha == 1.0:
        return ratio  # u (the − 1 is below its last bit)
    if alpha == -2.0:
        return th.full_like(log_z, 2.0)
    if alpha <= -_ALPHA_INFINITE:
        return th.ones_like(log_z)
    if alpha >= _ALPHA_INFINITE:
        return th.full_like(log_z, math.inf)
    b = abs(alpha - 2.0)
    log_ratio = log_z - math.log(b)  # log(z/b)
    if alpha < 1.0:
        return b / alpha * th.expm1(alpha / 2 * log_ratio)
    return ratio * th.exp(alpha / 2 * log_ratio + math.log(b / alpha) - log_z / 2) - b / alpha


def _tensor_alpha(z: th.Tensor, alpha: th.Tensor) -> th.Tensor:
    """
    Elementwise dispatch for a tensor α. Only the points where the formula is singular (0, 2, ±∞) take a closed
    form, so that α = 1 or −2 keep their gradient in α; every branch not taken is evaluated at a harmless α or z,
    so that it adds no inf or NaN to the backward pass.
    """
    z, alpha = th.broadcast_tensors(z, alpha)
    is_two, is_zero = alpha == 2, alpha == 0
    negative, positive = alpha <= -_ALPHA_INFINITE, alpha >= _ALPHA_INFINITE
    generic = ~(is_two | is_zero | negative | positive)
    below, above = generic & (alpha < 1), generic & (alpha >= 1)
    # harmless stand-ins: α = −1 (b = 3) and α = 1.5 (t <= 0, so z·exp(t) <= z) where the branch is not taken
    loss = th.where(below, _below_one(z, th.where(below, alpha, -1.0)), _from_one(z, th.where(above, alpha, 1.5)))
    # α = 0: the Cauchy value with the exact derivative in α, −L/2 + z/(2(z + 2)) + L²/4 (L = log1p(z/2)), so that
    # an adaptive α started at 0 still moves
    log_term = _cauchy(z)
    slope = -log_term / 2 + z / (z + 2) / 2 + log_term**2 / 4
    at_zero = th.where(is_zero, alpha, 0.0)  # α − α.detach() would be NaN at α = ±∞
    cauchy = log_term + (at_zero - at_zero.detach()) * slope
    loss = th.where(is_zero, cauchy, loss)
    loss = th.where(is_two, z / 2, loss)
    loss = th.where(negative, _welsch(z), loss)
    return th.where(positive, _exponential(th.where(positive, z, th.zeros_like(z))), loss)


def _tensor_alpha_large(ratio: th.Tensor, log_z: th.Tensor, alpha: th.Tensor) -> th.Tensor:
    """:func:`_float_alpha_large` for a tensor α, every branch evaluated at a harmless α where it is not taken."""
    ratio, log_z, alpha = th.broadcast_tensors(ratio, log_z, alpha)
    is_two, is_zero = alpha == 2, alpha == 0
    negative, positive = alpha <= -_ALPHA_INFINITE, alpha >= _ALPHA_INFINITE
    generic = ~(is_two | is_zero | negative | positive)
    below, above = generic & (alpha < 1), generic & (alpha >= 1)
    below_alpha, above_alpha = th.where(below, alpha, -1.0), th.where(above, alpha, 1.5)
    below_b, above_b = 2.0 - below_alpha, (above_alpha - 2.0).abs()
    # log(z/b), 0 where the branch is not taken
    below_ratio = th.where(below, log_z - th.log(below_b), 0.0)
    above_ratio = th.where(above, log_z - th.log(above_b), 0.0)
    loss = th.where(
        below,
        below_b / below_alpha * th.expm1(below_alpha / 2 * below_ratio),
        ratio * th.exp(above_alpha / 2 * above_ratio + th.log(above_b / above_alpha) - log_z / 2) - above_b / above_alpha,
    )
    # α = 0: log z − log 2, with the derivative in α of the formula there, L²/4 − L/2 + 1/2 (L = log z − log 2)
    log_term = log_z - _LOG_TWO
    at_zero = th.where(is_zero, alpha, 0.0)
    loss = th.where(is_zero, log_term + (at_zero - at_zero.detach()) * (log_term**2 / 4 - log_term / 2 + 0.5), loss)
    half = ratio * _SQRT_HALF
    loss = th.where(is_two, half * half, loss)
    loss = th.where(negative, th.ones_like(loss), loss)
    return th.where(positive, th.full_like(loss, math.inf), loss)


def _evaluate(x: th.Tensor, alpha: float | th.Tensor, scale: float | th.Tensor) -> th.Tensor:
    """ρ in ``x``'s dtype (the working dtype), z = (x/c)² where it fits, ``log z`` where it overflows."""
    ratio = x / scale
    z = ratio * ratio  # not ratio**2, whose backward 2·ratio·grad overflows at |ratio| > max/2
    big = th.isinf(z)  # |x/c| beyond √max
    if x.device.type == "cpu" and not bool(big.any()):
        # the usual case, at the cost of the plain formula (on an accelerator `big.any()` would wait for the device,
        # so both branches are always computed there; the values are the same)
        return _tensor_alpha(z, alpha) if isinstance(alpha, th.Tensor) else _float_alpha(z, alpha)
    # every input masked, so that the branch not taken adds no inf or NaN to the backward pass
    small_z = th.where(big, th.zeros_like(z), z)
    big_ratio = th.where(big, ratio.abs(), th.zeros_like(z))  # u = |x|/c where z overflows (inf where u does)
    abs_x = th.where(big, x.abs(), th.ones_like(x))
    log_scale = math.log(scale) if isinstance(scale, float) else th.log(scale)
    log_z = th.where(big, 2 * (th.log(abs_x) - log_scale), th.zeros_like(z))  # log z = 2·(log|x| − log c)
    if isinstance(alpha, th.Tensor):
        return th.where(big, _tensor_alpha_large(big_ratio, log_z, alpha), _tensor_alpha(small_z, alpha))
    return th.where(big, _float_alpha_large(big_ratio, log_z, alpha), _float_alpha(small_z, alpha))


def barron_loss(x: th.Tensor, alpha: float | th.Tensor, scale: float | th.Tensor) -> th.Tensor:
    """
    Barron's general robust loss ``ρ(x, α, c) = |α − 2|/α · (((x/c)²/|α − 2| + 1)^(α/2) − 1)``, elementwise, with
    its limits at α = 2 (L2), 0 (Cauchy), −∞ (Welsch) and +∞ (``exp(½(x/c)²) − 1``).

    As the TD loss of a value-based learner: ``barron_loss(current_q - target_q, alpha, scale).mean()``;
    ``alpha=2, scale=1`` gives ``0.5 * F.mse_loss(current_q, target_q)`` exactly, ``alpha=1`` pseudo-Huber.
    Gradients flow to ``x`` and to ``alpha`` and ``scale`` when they are tensors (the paper's adaptive loss). At
    α = 2 exactly the derivative in α is unbounded (ρ behaves like ``½z ± (zε/4)·log(z/ε)`` at α = 2 ± ε) and the
    closed form gives it as 0: start an adaptive α away from 2. A tensor ``alpha`` or ``scale`` is checked for NaN
    or a bad value, which waits for the device. The result is finite wherever ρ is representable in ``x``'s dtype
    (half precision is computed in float32; where ``(x/c)²`` overflows, ρ is computed from its logarithm), except
    for α > 2 above ``max/α``.

    :param x: the residuals, a floating-point tensor of any shape
    :param alpha: the shape α, a number in [-inf, inf] or a floating-point tensor that broadcasts to ``x``'s shape
    :param scale: the scale c > 0 (finite), a number or a floating-point tensor that broadcasts to ``x``'s shape
    :return: ρ, a tensor of ``x``'s shape, dtype and device
    :raises TypeError: if ``x`` is not a floating-point tensor, or ``alpha`` or ``scale`` is not a real number (a
        bool or a string) or a floating-point tensor
    :raises ValueError: if ``alpha`` is NaN, ``scale`` is not in (0, inf), or a tensor ``alpha`` or ``scale`` does
        not broadcast to ``x``'s shape
    """
    x = _check_x(x)
    alpha = _check_alpha(alpha, x)
    scale = _check_scale(scale, x)
    working = _working_dtype(x)
    if working != x.dtype:
        # half precision: z = (x/c)² overflows float16 from |x/c| = 256; float32 holds it, one rounding at the end
        return _evaluate(x.to(working), alpha, scale).to(x.dtype)
    return _evaluate(x, alpha, scale)


__all__ = ["barron_loss"]
