"""
Tests of Barron's robust loss (sb3_robust.common.losses).

References are computed with mpmath at 100 digits from the formula itself, so that they carry no cancellation.
Tolerances, all relative unless said otherwise:

- float64 against the reference: 1e-12 (the implementation measures below 5e-15);
- closed forms against the formula at nearby α: 1e-6;
- α = 2 ± ε against L2: the true relative gap is about (ε/2)·(log1p(z/ε) + 1) (ρ is not differentiable in α at 2),
  4e-4 at |x| = c for ε = 1e-4: that bound is tested at ε = 1e-4, and 1e-6 at ε = 1e-10;
- α = 0 ± ε against Cauchy: ρ is smooth there, ρ(±ε) = ρ(0) ± ε·ρ'(0) + O(ε²), to 1e-6 at ε = 1e-4;
- α = −A against Welsch: the true gap is below 2/A;
- float32 against float64: 1e-5;
- at the dtype's edges (where (x/c)² overflows, ρ from its logarithm): 1e-12 in float64, 2e-5 in float32, and one
  rounding (plus 1e-5) in float16 and bfloat16, computed in float32.

Each test loops over its α (and c) rather than being parametrized by them, so that the whole table runs as a few
tests; a failure message names the α and c.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
import torch as th
import torch.nn.functional as F

from sb3_robust.common import losses
from sb3_robust.common.losses import barron_loss

mpmath.mp.dps = 100

XS = [0.0, 1e-8, -1e-8, 1e-4, 0.1, -0.5, 1.0, 2.0, -10.0, 1e3, -1e3]
SCALES = [0.1, 1.0, 7.5]
SPECIAL = [2.0, 1.0, 0.0, -2.0, -math.inf, math.inf]
NEAR = [2 - 1e-4, 2 + 1e-4, 2 - 1e-8, 2 + 1e-12, 1e-4, -1e-4, 1e-9, 1 + 1e-7, 1 - 1e-7, -2 + 1e-6]
GENERIC = [0.5, -1.0, 1.5, 3.0, 5.0, 10.0, -7.0, -1e6, 1e6, -1e20]
ALL_ALPHAS = SPECIAL + NEAR + GENERIC


def reference(x: float, alpha: float | mpmath.mpf, scale: float | mpmath.mpf) -> mpmath.mpf:
    """ρ at 100 digits: the formula itself for a finite α outside {0, 2}, the limit otherwise (α, c: mpf welcome)."""
    z = (mpmath.mpf(x) / mpmath.mpf(scale)) ** 2
    if alpha == 2:
        return z / 2
    if alpha == 0:
        return mpmath.log(z / 2 + 1)
    if alpha == -math.inf:
        return 1 - mpmath.exp(-z / 2)
    if alpha == math.inf:
        return mpmath.exp(z / 2) - 1
    a = mpmath.mpf(alpha)
    b = abs(a - 2)
    return b / a * ((z / b + 1) ** (a / 2) - 1)


def reference_tensor(x: th.Tensor, alpha: float, scale: float) -> th.Tensor:
    return th.tensor([float(reference(v, alpha, scale)) for v in x.tolist()], dtype=th.float64)


def cauchy_slope(z: th.Tensor) -> th.Tensor:
    """dρ/dα at α = 0: −L/2 + z/(2(z + 2)) + L²/4 with L = log1p(z/2)."""
    log_term = th.log1p(z / 2)
    return -log_term / 2 + z / (2 * (z + 2)) + log_term**2 / 4


def x64() -> th.Tensor:
    return th.tensor(XS, dtype=th.float64)


def closed_form(z: th.Tensor, alpha: float) -> th.Tensor:
    """The closed forms as the paper writes them (no rearrangement)."""
    if alpha == 2:
        return z / 2
    if alpha == 1:
        return th.sqrt(z + 1) - 1
    if alpha == 0:
        return th.log(z / 2 + 1)
    if alpha == -2:
        return 2 * z / (z + 4)
    if alpha == -math.inf:
        return 1 - th.exp(-z / 2)
    return th.exp(z / 2) - 1


@pytest.mark.parametrize("scale", SCALES)
def test_matches_reference(scale):
    x = x64()
    for alpha in ALL_ALPHAS:
        expected = reference_tensor(x, alpha, scale)
        for given in (alpha, th.tensor(alpha, dtype=th.float64)):
            loss = barron_loss(x, given, scale)
            assert loss.dtype == th.float64
            th.testing.assert_close(loss, expected, rtol=1e-12, atol=0.0, msg=f"alpha={given!r}, scale={scale}")


@pytest.mark.parametrize(
    ("alpha", "nearby"),
    [
        (2.0, [2 - 1e-10, 2 + 1e-10]),
        (0.0, [-1e-10, 1e-10]),
        (1.0, [1 - 1e-10, 1 + 1e-10]),
        (-2.0, [-2 - 1e-10, -2 + 1e-10]),
        (-math.inf, [-1e12]),
        (math.inf, [1e12]),
    ],
)
def test_closed_forms_match_the_formula(alpha, nearby):
    """The closed forms (dispatched at α exactly), the paper's closed forms, and the formula at nearby α agree."""
    x = x64()
    for scale in SCALES:
        z = (x / scale) ** 2
        exact = barron_loss(x, alpha, scale)
        finite = th.isfinite(exact)  # α = +∞ overflows at |x/c| >= 38, as exp(z/2) does
        assert th.equal(finite, th.isfinite(closed_form(z, alpha)))
        # the paper's closed forms, written naively, cancel at tiny z (those are compared with the reference above)
        visible = finite & (z > 1e-2)
        th.testing.assert_close(exact[visible], closed_form(z, alpha)[visible], rtol=1e-12, atol=0.0)
        for near in nearby:
            th.testing.assert_close(
                exact[finite], barron_loss(x, near, scale)[finite], rtol=1e-6, atol=0.0, msg=f"{near=}, {scale=}"
            )


def test_special_cases_match_the_formula_without_dispatch():
    """α = 1 and α = −2 are not singular for the formula: its two evaluations there agree with the closed forms."""
    x = x64()
    for scale in SCALES:
        z = (x / scale) ** 2
        th.testing.assert_close(barron_loss(x, 1.0, scale), losses._from_one(z, 1.0), rtol=1e-14, atol=0.0)
        th.testing.assert_close(barron_loss(x, -2.0, scale), losses._below_one(z, -2.0), rtol=1e-14, atol=0.0)
        # a tensor α dispatches only the singular points: at 1 and −2 it runs the formula
        th.testing.assert_close(barron_loss(x, th.tensor(1.0, dtype=th.float64), scale), barron_loss(x, 1.0, scale))
        th.testing.assert_close(barron_loss(x, th.tensor(-2.0, dtype=th.float64), scale), barron_loss(x, -2.0, scale))


def test_continuity_at_two():
    x = x64()[1:]  # x = 0 is tested exactly elsewhere
    for sign in (-1.0, 1.0):
        for scale in SCALES:
            z = (x / scale) ** 2
            l2 = barron_loss(x, 2.0, scale)
            for eps in (1e-4, 1e-6):
                difference = barron_loss(x, 2.0 + sign * eps, scale) - l2
                gap = difference.abs() / l2
                assert th.all(gap <= eps / 2 * (th.log1p(z / eps) + 1)), (sign, scale, eps, gap)
                resolved = gap > 1e-13
                assert th.all(sign * difference[resolved] > 0), (sign, scale, eps)  # ρ increases with α
            th.testing.assert_close(barron_loss(x, 2.0 + sign * 1e-10, scale), l2, rtol=1e-6, atol=0.0)


def test_continuity_at_zero():
    x = x64()
    for eps in (-1e-4, 1e-4):
        for scale in SCALES:
            z = (x / scale) ** 2
            cauchy = barron_loss(x, 0.0, scale)
            th.testing.assert_close(barron_loss(x, eps, scale), cauchy + eps * cauchy_slope(z), rtol=1e-6, atol=0.0)
            th.testing.assert_close(barron_loss(x, eps * 1e-6, scale), cauchy, rtol=1e-6, atol=0.0)


def test_large_negative_alpha_approaches_welsch():
    x = x64()
    for scale in SCALES:
        welsch = barron_loss(x, -math.inf, scale)
        for big in (1e6, 1e12, 1e24):
            th.testing.assert_close(
                barron_loss(x, -big, scale), welsch, rtol=2.5 / big + 1e-14, atol=0.0, msg=f"{big=}, {scale=}"
            )


def test_huge_alpha_uses_the_infinite_forms():
    x = x64()[:9]  # |x| <= 10: exp(z/2) is finite
    for big, limit in ((1e25, math.inf), (-1e30, -math.inf)):
        assert th.equal(barron_loss(x, big, 1.0), barron_loss(x, limit, 1.0))
        th.testing.assert_close(barron_loss(x, big / 10, 1.0), barron_loss(x, limit, 1.0), rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("dtype", [th.float64, th.float32])
def test_zero_nonnegative_monotone_even(dtype):
    x = th.cat([th.zeros(1), th.logspace(-10, 3, 300), th.linspace(0.01, 60.0, 500)]).sort().values.to(dtype)
    for alpha in ALL_ALPHAS:
        for given in (alpha, th.tensor(alpha, dtype=dtype)):
            loss = barron_loss(x, given, 1.5)
            assert loss[0].item() == 0.0, given
            assert not th.isnan(loss).any(), given
            assert th.all(loss >= 0), given
            assert th.all(loss[1:] >= loss[:-1]), given
            assert th.equal(barron_loss(-x, given, 1.5), loss), given


@pytest.mark.parametrize("dtype", [th.float64, th.float32])
def test_gradient_near_zero(dtype):
    """dρ/dx = x/c²·(1 + O(z)) near 0; at 0 it is 0."""
    for alpha in ALL_ALPHAS:
        for scale in SCALES:
            x = th.tensor([0.0, 1e-4 * scale, -3e-5 * scale, 1e-6 * scale], dtype=dtype, requires_grad=True)
            alpha_tensor = th.tensor(alpha, dtype=dtype, requires_grad=True)
            for given in (alpha, alpha_tensor):
                (grad,) = th.autograd.grad(barron_loss(x, given, scale).sum(), x)
                assert grad[0].item() == 0.0, (given, scale)
                rtol = 1e-6 if dtype == th.float64 else 1e-5
                th.testing.assert_close(grad, x.detach() / scale**2, rtol=rtol, atol=0.0, msg=f"{given=}, {scale=}")


@pytest.mark.parametrize("dtype", [th.float64, th.float32])
def test_two_is_half_mse(dtype):
    gen = th.Generator().manual_seed(0)
    current_q = th.randn(256, 1, generator=gen, dtype=dtype) * 5
    target_q = th.randn(256, 1, generator=gen, dtype=dtype) * 5
    loss = barron_loss(current_q - target_q, 2, 1).mean()
    expected = 0.5 * F.mse_loss(current_q, target_q)
    th.testing.assert_close(loss, expected, rtol=1e-12 if dtype == th.float64 else 1e-6, atol=0.0)
    assert th.equal(barron_loss(current_q - target_q, 2.0, 1.0), 0.5 * (current_q - target_q) ** 2)


FLOAT32_ALPHAS = [2 - 1e-4, 2 + 1e-4, 2 - 1e-7, 2 + 1e-7, 1e-4, -1e-4, 1e-7, -1e-7, 1 + 1e-7, -1e6, -1e30, -math.inf]


def test_float32_near_the_limits():
    for alpha in FLOAT32_ALPHAS + SPECIAL[:5] + GENERIC[:4]:
        x32 = th.tensor([*XS, 1e5, -3e8], dtype=th.float32, requires_grad=True)
        expected = barron_loss(x32.detach().double(), alpha, 0.7)  # the same (rounded) x, in float64
        loss = barron_loss(x32, alpha, 0.7)
        assert loss.dtype == th.float32
        assert th.isfinite(loss).all(), alpha
        th.testing.assert_close(loss.double(), expected, rtol=1e-5, atol=0.0, msg=f"{alpha=}")
        (grad,) = th.autograd.grad(loss.sum(), x32)
        assert th.isfinite(grad).all(), alpha


def test_float32_no_overflow_of_z_over_b():
    """Near α = 2, z/|α − 2| overflows float32 long before ρ ≈ z/2 does: ρ stays finite and right."""
    for alpha in (2 - 1e-7, 2 + 1e-7, 2 - 1e-12, 1.5, 1.9):
        x = th.tensor([1e15, -1e18, 3.0], dtype=th.float32, requires_grad=True)
        loss = barron_loss(x, alpha, 1.0)
        assert th.isfinite(loss).all(), alpha
        expected = reference_tensor(x.detach().double(), alpha, 1.0)
        th.testing.assert_close(loss.double(), expected, rtol=1e-5, atol=0.0, msg=f"{alpha=}")
        (grad,) = th.autograd.grad(loss.sum(), x)
        assert th.isfinite(grad).all(), alpha


#: α at the dtype's edges: the closed forms, a general α on each side of 1, and one below −2
EDGE_ALPHAS = [2.0, 1.0, 0.0, -2.0, -math.inf, 0.5, 1.5, -5.0]
#: relative tolerance at the edges (half precision: one rounding of the float32 value)
EDGE_RTOL = {th.float64: 1e-12, th.float32: 2e-5, th.float16: 2**-11 + 1e-5, th.bfloat16: 2**-8 + 1e-5}


@pytest.mark.parametrize("dtype", [th.float16, th.bfloat16, th.float32, th.float64], ids=lambda dtype: str(dtype)[6:])
def test_finite_wherever_representable(dtype):
    """
    ρ is finite, and right, wherever its value fits the dtype, although z = (x/c)² may not (float16: z overflows
    from |x/c| = 256, so x = 300 at α = 2 must give 45 000); inf only where the value does not fit. Gradients in x
    are finite wherever ρ is (c = 1: |dρ/dx| <= |x|).
    """
    largest = th.finfo(dtype).max
    edge = math.sqrt(largest) * math.sqrt(2)  # ½(x/c)² = the dtype's largest
    for scale in (1.0, 1e-3):
        values = [largest, largest / 3, edge * scale * 0.999, edge * scale * 1.001, math.sqrt(largest) * 1.01 * scale]
        x = th.tensor([*values, 300.0, -1e3, 1.0], dtype=dtype)
        for alpha in EDGE_ALPHAS:
            expected = [float(reference(value, alpha, scale)) for value in x.double().tolist()]
            fits = th.tensor([value <= largest * (1 - 2 * th.finfo(dtype).eps) for value in expected])
            fuzzy = th.tensor([abs(value / largest - 1) < 4 * th.finfo(dtype).eps for value in expected])  # rounding
            for given in (alpha, th.tensor(alpha)):
                leaf = x.clone().requires_grad_(True)
                loss = barron_loss(leaf, given, scale)
                assert loss.dtype == dtype
                assert th.equal(th.isfinite(loss)[~fuzzy], fits[~fuzzy]), (given, scale, x, loss, expected)
                th.testing.assert_close(
                    loss[fits].double(),
                    th.tensor(expected, dtype=th.float64)[fits],
                    rtol=EDGE_RTOL[dtype],
                    atol=0.0,
                    msg=f"{given=}, {scale=}",
                )
                if scale == 1.0:
                    (grad,) = th.autograd.grad(loss[fits].sum(), leaf)
                    assert th.isfinite(grad).all(), (given, grad)


def test_shape_dtype_device():
    for shape in ((), (5,), (4, 3), (2, 3, 4)):
        x = th.randn(shape, generator=th.Generator().manual_seed(1), dtype=th.float32)
        for alpha in (0.5, 2.0, th.tensor(0.5), th.tensor(-math.inf, dtype=th.float64)):
            loss = barron_loss(x, alpha, 2.0)
            assert loss.shape == x.shape
            assert loss.dtype == x.dtype
            assert loss.device == x.device


def test_tensor_alpha_and_scale_broadcast():
    x = th.linspace(-3, 3, 12, dtype=th.float64).reshape(4, 3)
    alphas = [-math.inf, 0.0, 2.0 + 1e-4]
    scales = [0.5, 1.0, 2.0, 4.0]
    loss = barron_loss(x, th.tensor(alphas, dtype=th.float64), th.tensor(scales, dtype=th.float64).reshape(4, 1))
    assert loss.shape == (4, 3)
    for i, scale in enumerate(scales):
        for j, alpha in enumerate(alphas):
            th.testing.assert_close(loss[i, j], barron_loss(x[i, j], alpha, scale), rtol=1e-14, atol=0.0)
    # a float32 x keeps its dtype with float64 parameters
    loss32 = barron_loss(x.float(), th.tensor(alphas, dtype=th.float64), th.tensor(2.0, dtype=th.float64))
    assert loss32.dtype == th.float32


def test_gradient_wrt_alpha_and_scale():
    """Gradients in α and c against the reference's numerical derivative (in mpmath), every special α included."""
    x = th.tensor([0.0, 0.3, -1.2, 4.0, 50.0], dtype=th.float64)
    scale_value = 1.3
    for alpha_value in [0.0, 1.0, -2.0, 0.5, 3.0, 1e-4, -5.0, 2 - 1e-3]:
        alpha = th.tensor(alpha_value, dtype=th.float64, requires_grad=True)
        scale = th.tensor(scale_value, dtype=th.float64, requires_grad=True)
        for k in range(len(x)):
            grad_alpha, grad_scale = th.autograd.grad(barron_loss(x[k], alpha, scale), (alpha, scale))
            a, c, v = mpmath.mpf(alpha_value), mpmath.mpf(scale_value), float(x[k])
            if alpha_value == 0.0:
                expected_alpha = float(cauchy_slope((x[k] / scale_value) ** 2))
            else:
                expected_alpha = float(mpmath.diff(lambda s, v=v, c=c: reference(v, s, c), a))
            expected_scale = float(mpmath.diff(lambda s, v=v, a=alpha_value: reference(v, a, s), c))
            assert math.isclose(grad_alpha.item(), expected_alpha, rel_tol=1e-8, abs_tol=1e-12)
            assert math.isclose(grad_scale.item(), expected_scale, rel_tol=1e-8, abs_tol=1e-12)


def test_cauchy_slope_is_the_derivative_at_zero():
    """The α-gradient given at α = 0 exactly is the formula's derivative there (mpmath, from both sides)."""
    for v in [0.3, 2.0, 40.0]:
        z = mpmath.mpf(v) ** 2
        expected = float(cauchy_slope(th.tensor(float(z), dtype=th.float64)))
        for h in (mpmath.mpf("1e-30"), mpmath.mpf("-1e-30")):
            numeric = (reference(v, h, 1.0) - reference(v, 0.0, 1.0)) / h
            assert math.isclose(float(numeric), expected, rel_tol=1e-12)


def test_mixed_tensor_alpha_has_finite_gradients():
    """The branches not taken add no NaN, every special α present (x = 1e3 overflows exp(z/2) in the branch of +∞)."""
    alphas = th.tensor([-math.inf, -2.0, 0.0, 1.0, 2.0, 2 + 1e-4, 0.5, -1e30, 1e30, math.inf], requires_grad=True)
    big = barron_loss(th.full((1, 10), 1e3), alphas, 0.9)
    assert th.isfinite(big[0, :-2]).all() and th.isinf(big[0, -2:]).all()  # exp(z/2) overflows, as it should
    (grad_alpha,) = th.autograd.grad(big[0, :-2].sum(), alphas)
    assert th.isfinite(grad_alpha).all()
    x = th.tensor([0.0, 1e-3, 3.0], requires_grad=True).reshape(3, 1).expand(3, 10)  # α must not widen x
    scale = th.tensor(0.9, requires_grad=True)
    loss = barron_loss(x, alphas, scale)
    assert loss.shape == (3, 10)
    assert th.isfinite(loss).all()
    grads = th.autograd.grad(loss.sum(), (x, alphas, scale))
    for grad in grads:
        assert th.isfinite(grad).all()
    grad_alpha = grads[1]
    assert grad_alpha[4] == 0.0  # α = 2: the closed form (the derivative is unbounded there)
    assert grad_alpha[0] == 0.0  # α = −∞
    assert grad_alpha[2] > 0  # α = 0: the derivative of the formula, not 0


def test_numpy_and_int_parameters():
    x = x64()
    th.testing.assert_close(barron_loss(x, np.float64(0.5), np.float32(2.0)), barron_loss(x, 0.5, 2.0))
    assert th.equal(barron_loss(x, 2, 1), barron_loss(x, 2.0, 1.0))
    assert th.equal(barron_loss(x, np.float64(-np.inf), 1), barron_loss(x, -math.inf, 1.0))
    assert th.equal(barron_loss(x, -(10**400), 1), barron_loss(x, -math.inf, 1.0))


X = th.ones(3, 2)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"x": [1.0, 2.0]}, TypeError, r"x must be a floating-point torch.Tensor, got \[1.0, 2.0\]"),
        ({"x": np.ones(3)}, TypeError, "x must be a floating-point torch.Tensor"),
        ({"x": 1.5}, TypeError, "x must be a floating-point torch.Tensor, got 1.5"),
        (
            {"x": th.ones(3, dtype=th.int64)},
            TypeError,
            "x must be a floating-point torch.Tensor, got a tensor of dtype torch.int64",
        ),
        ({"x": th.ones(3, dtype=th.bool)}, TypeError, "x must be a floating-point torch.Tensor"),
        ({"scale": 0.0}, ValueError, r"scale must be in \(0, inf\), got 0.0"),
        ({"scale": -1.0}, ValueError, r"scale must be in \(0, inf\), got -1.0"),
        ({"scale": math.nan}, ValueError, "scale must be a finite number, got nan"),
        ({"scale": math.inf}, ValueError, "scale must be a finite number, got inf"),
        ({"scale": "1"}, TypeError, "scale must be a number, got '1'"),
        ({"scale": True}, TypeError, "scale must be a number, got True"),
        ({"scale": th.tensor([1.0, 0.0])}, ValueError, r"scale must be in \(0, inf\) everywhere, got \[1.0, 0.0\]"),
        ({"scale": th.tensor(math.nan)}, ValueError, r"scale must be in \(0, inf\) everywhere, got nan"),
        ({"scale": th.tensor(2)}, TypeError, "scale must be a number or a floating-point tensor, got a tensor of dtype"),
        (
            {"scale": th.ones(3)},
            ValueError,
            r"scale must be broadcastable .* got scale of shape \(3,\) and x of shape \(3, 2\)",
        ),
        ({"alpha": math.nan}, ValueError, r"alpha must be a number in \[-inf, inf\] \(not NaN\), got nan"),
        ({"alpha": np.float32("nan")}, ValueError, r"alpha must be a number in \[-inf, inf\] \(not NaN\)"),
        ({"alpha": "2"}, TypeError, "alpha must be a number, got '2'"),
        ({"alpha": True}, TypeError, "alpha must be a number, got True"),
        ({"alpha": np.bool_(False)}, TypeError, "alpha must be a number, got"),
        ({"alpha": None}, TypeError, "alpha must be a number, got None"),
        (
            {"alpha": th.tensor([0.0, math.nan])},
            ValueError,
            r"alpha must be a number in \[-inf, inf\] \(not NaN\), got \[0.0, nan\]",
        ),
        (
            {"alpha": th.tensor(True)},
            TypeError,
            "alpha must be a number or a floating-point tensor, got a tensor of dtype torch.bool",
        ),
        (
            {"alpha": th.ones(2, 2)},
            ValueError,
            r"alpha must be broadcastable .* got alpha of shape \(2, 2\) and x of shape \(3, 2\)",
        ),
        ({"alpha": th.ones(3, 3, 2)}, ValueError, r"alpha must be broadcastable .* got alpha of shape \(3, 3, 2\)"),
    ],
)
def test_bad_inputs(kwargs, error, match):
    arguments = {"x": X, "alpha": 1.0, "scale": 1.0, **kwargs}
    with pytest.raises(error, match=match):
        barron_loss(**arguments)
