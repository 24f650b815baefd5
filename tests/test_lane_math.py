"""The kernels' own ``log``, ``exp`` and ``x ** y`` (:mod:`truckdyn.components.lane_math`)
against the C library's, over the whole double range, and their special values (IEEE 754
``pow``, but NaN for every negative base)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from truckdyn.components.lane_math import (
    LN2_HI,
    LN2_LO,
    exp_kernel,
    log_kernel,
    pow_kernel,
)

RNG = np.random.default_rng(20261224)


def ulps(got: float, ref: float) -> float:
    """``|got - ref|`` in units of the last place of ``ref``."""
    return abs(got - ref) / float(np.spacing(abs(ref)))


def test_ln2_split_is_exact_enough() -> None:
    # hi has 21 significant bits, so k * hi is exact for |k| < 2^32
    m, _ = math.frexp(LN2_HI)
    assert math.ldexp(m, 21) == math.floor(math.ldexp(m, 21))
    assert LN2_HI + LN2_LO == math.log(2.0)
    assert abs(LN2_LO) < 1e-6


def test_log_within_one_ulp_over_the_double_range() -> None:
    xs = np.concatenate([10.0 ** RNG.uniform(-307, 308, 4000), RNG.uniform(0.5, 2.0, 4000),
                         10.0 ** RNG.uniform(-323, -308, 500),  # subnormal
                         [5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                          math.sqrt(2.0), math.sqrt(2.0) * (1 + 2**-52), 0.5, 2.0]])
    worst = max(ulps(log_kernel(float(x)), math.log(x)) for x in xs if x != 1.0)
    assert worst <= 1.0
    assert log_kernel(1.0) == 0.0
    for k in (-1074, -1022, -1, 1, 10, 1023):
        assert ulps(log_kernel(math.ldexp(1.0, k)), k * math.log(2.0)) <= 1.0


def test_exp_within_one_ulp_and_its_limits() -> None:
    zs = np.concatenate([RNG.uniform(-708.0, 709.0, 4000), RNG.uniform(-1.0, 1.0, 4000),
                         [-708.3, 709.78, 1e-300, -1e-300, 0.5 * math.log(2.0)]])
    worst = max(ulps(exp_kernel(float(z)), math.exp(z)) for z in zs)
    assert worst <= 1.0
    assert exp_kernel(0.0) == 1.0
    assert exp_kernel(710.0) == math.inf and exp_kernel(1e300) == math.inf
    assert exp_kernel(-746.0) == 0.0 and exp_kernel(-1e300) == 0.0
    assert exp_kernel(math.inf) == math.inf and exp_kernel(-math.inf) == 0.0
    assert math.isnan(exp_kernel(math.nan))
    # results in the subnormal range: to within an ulp of the smallest normal
    for z in (-710.0, -720.0, -740.0):
        assert abs(exp_kernel(z) - math.exp(z)) <= 2.0 * 5e-324 + 1e-16 * math.exp(z)


def test_pow_error_bound() -> None:
    """Within 2 ulp plus the error of any exp(y ln x) in double precision: the rounding of
    ``z = y ln x`` (``|z| 2^-53`` absolute, so relative in the result), ``2 |z|`` ulp."""
    for _ in range(6000):
        x = float(10.0 ** RNG.uniform(-300, 300))
        y = float(RNG.uniform(0.2, 3.0))
        z = y * math.log(x)
        if not -700.0 < z < 700.0:
            continue
        assert ulps(pow_kernel(x, y), math.pow(x, y)) <= 2.0 + 2.0 * abs(z), (x, y)


def test_pow_at_gas_densities() -> None:
    """Where the air spring uses it (densities 0.1-100 kg/m^3, polytropic index 1-1.4): within
    about 1e-15 relative of libm (|y ln x| < 7)."""
    x = RNG.uniform(0.1, 100.0, 20000)
    y = RNG.uniform(1.0, 1.4, 20000)
    got = np.array([pow_kernel(float(a), float(b)) for a, b in zip(x, y, strict=True)])
    ref = x**y
    assert np.max(np.abs(got / ref - 1.0)) < 2.5e-15
    assert pow_kernel(3.0, 1.0) == pytest.approx(3.0, rel=1e-15)
    assert pow_kernel(4.0, 0.5) == pytest.approx(2.0, rel=1e-15)
    assert pow_kernel(2.0, 10.0) == pytest.approx(1024.0, rel=1e-14)


@pytest.mark.parametrize(("x", "y", "want"), [
    (0.0, 1.3, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, math.inf),
    (math.inf, 1.3, math.inf), (math.inf, 0.0, 1.0), (math.inf, -2.0, 0.0),
    (1.0, 1.3, 1.0), (7.5, 0.0, 1.0), (1e300, 3.0, math.inf), (1e-300, 3.0, 0.0),
])
def test_pow_special_values(x: float, y: float, want: float) -> None:
    assert pow_kernel(x, y) == want


@pytest.mark.parametrize("x", [-1.0, -0.5, -math.inf, math.nan])
def test_pow_of_a_negative_base_or_nan_is_nan(x: float) -> None:
    # even for an integer exponent (libm: (-1)^1 = -1): a negative density is a diverged run
    assert math.isnan(pow_kernel(x, 1.0))
    assert math.isnan(pow_kernel(x, 1.3))
