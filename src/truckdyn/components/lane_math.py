"""``x ** y`` for the element kernels, written so that a loop over the lanes of a batch
vectorises: :func:`pow_nonneg`, built from :func:`log_positive` and :func:`exp_scaled`.

Why: LLVM vectorises a loop only if every call in it has a vector form, and libm's ``pow``,
``log`` and ``exp`` have none here (numba links no vector math library; Intel's SVML would give
other bits than libm, so a lane would no longer equal its single run). A kernel with ``x ** y``
(the air spring's polytropic law) therefore ran lane by lane in :mod:`truckdyn.solve.lanes`.
These functions are plain arithmetic, compares and selects, inlined into every kernel that uses
them, so the single-run engine and each lane compute the same bits.

Method (the textbook reduction of Cody & Waite, *Software Manual for the Elementary Functions*,
1980; the ``log`` arrangement of Sun's fdlibm ``e_log.c``), with Taylor coefficients (exact
rationals, so no fitted constants), the polynomials evaluated by Estrin's scheme and every
product that feeds a sum an explicit multiply-add (:func:`fma`):

* ``log x``: ``x = 2^k m`` with ``m`` in ``[sqrt(2)/2, sqrt(2))`` (read from the bits; a
  subnormal ``x`` is first scaled by ``2^54``), ``f = m - 1`` (exact), ``s = f / (2 + f)``, and
  ``log(1 + f) = 2 atanh(s) = f - (f^2/2 - s (f^2/2 + R))`` with ``R = sum_{j>=1} 2 s^(2j) /
  (2j + 1)`` (ten terms: ``|s| <= 0.1716``, the first left out is below ``2^-60`` of ``s``);
  ``log x = k ln2_hi + (log(1 + f) + k ln2_lo)`` with ``ln 2`` split so that ``k ln2_hi`` is
  exact.
* ``exp z``: ``z = n ln 2 + r`` with ``n = round(z / ln 2)`` and ``|r| <= ln(2)/2`` (``ln 2``
  split as above), ``e^r`` by its Taylor series to ``r^13 / 13!`` (the first left out is below
  ``2^-57``), times ``2^n`` as two powers of two (so that results near overflow and in the
  subnormal range come out right; ``z`` is clamped to ``+-1100`` first, beyond which the result
  is ``inf`` or 0 anyway).
* ``x^y = exp(y log x)`` for finite ``x > 0``; ``x = 0``, ``x = inf`` and ``y = 0`` as IEEE 754
  ``pow``; ``x < 0`` or NaN gives NaN (for every ``y``, unlike libm's ``pow`` for an integer
  ``y``: the kernels' bases are densities, and a negative one is a diverged run).

Accuracy (``tests/test_lane_math.py``, against libm over ``1e-300 < x < 1e300``): ``log`` and
``exp`` within 1 ulp; ``x^y`` within ``2 + 2 |y ln x|`` ulp, the error that any ``exp(y log
x)`` without extra precision has (at the air spring's densities, 0.1-100 kg/m^3 with ``n`` of
1-1.4: below 2.5e-15 relative).
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from truckdyn.components.base import KERNEL_FASTMATH


def _split_ln2() -> tuple[float, float]:
    """``ln 2 = hi + lo``: ``hi`` with 21 significant bits (so ``k hi`` is exact for
    ``|k| < 2^32``), ``lo`` the rest rounded (ln 2 to 50 digits from :mod:`decimal`)."""
    with localcontext() as ctx:
        ctx.prec = 50
        ln2 = Decimal(2).ln()
        m, e = math.frexp(float(ln2))
        hi = math.ldexp(math.floor(math.ldexp(m, 21)), e - 21)
        lo = float(ln2 - Decimal(hi))
    return hi, lo


LN2_HI, LN2_LO = _split_ln2()
INV_LN2 = 1.0 / math.log(2.0)
SQRT2 = math.sqrt(2.0)
#: smallest normal double
TINY = 2.2250738585072014e-308
TWO54 = 2.0**54
#: ``1.5 2^52``: adding and subtracting it rounds a double below ``2^51`` to an integer
ROUNDER = 6755399441055744.0
#: ``|z|`` beyond which ``exp z`` is ``inf`` or 0 (clamped so that ``2^n`` stays representable)
Z_CLAMP = 1100.0
# Taylor coefficients: atanh's 2/(2j + 1) (j = 1..10) and exp's 1/j! (j = 2..13)
_A1, _A2, _A3, _A4, _A5, _A6, _A7, _A8, _A9, _A10 = (2.0 / (2 * j + 1) for j in range(1, 11))
_E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13 = (
    1.0 / math.factorial(j) for j in range(2, 14))
_MANT = 0x000FFFFFFFFFFFFF
_ONE_BITS = 0x3FF0000000000000


@intrinsic
def _bits(typingctx, x):  # type: ignore[no-untyped-def]
    """The bits of a float64 as an int64 (an LLVM bitcast: no memory, vectorises)."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _float(typingctx, i):  # type: ignore[no-untyped-def]
    """The float64 whose bits are the int64 ``i``."""
    if i != types.int64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def sqrt_ieee(typingctx, x):  # type: ignore[no-untyped-def]
    """IEEE square root of a float64 as the LLVM intrinsic ``llvm.sqrt.f64`` (NaN below 0).

    ``math.sqrt`` in numba is a call of libm's ``sqrt``, which LLVM lowers in scalar code to
    the instruction plus a branch to the library for a negative argument (to set ``errno``),
    and in vector code to the vector instruction alone. The branch splits the scalar code into
    blocks, and what the compiler does with the code around it (multiply-add fusion) depends on
    the blocks; the intrinsic is the same instruction, without a branch, in both, so a lane
    and its single run see the same code."""
    if not isinstance(x, types.Number):
        return None

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.sqrt", [ir.DoubleType()])
        return builder.call(fn, [context.cast(builder, args[0], signature.args[0],
                                              types.float64)])

    return types.float64(x), codegen


@intrinsic
def fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]
    """``a b + c`` rounded once, as the LLVM intrinsic ``llvm.fma.f64`` (vectorises; one
    instruction where the machine has FMA).

    The kernels write every product that feeds a sum this way. Left to the compiler's
    contraction (the ``contract`` flag), whether ``a b + c`` becomes a multiply-add depends on
    the code around it (a product with a second use, or in another block, is not fused), and
    the lanes and the engine's one run differed there in the last digit."""
    if not all(isinstance(t, types.Number) for t in (a, b, c)):
        return None
    sig = types.float64(a, b, c)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        xs = [context.cast(builder, v, t, types.float64)
              for v, t in zip(args, signature.args, strict=True)]
        return builder.call(fn, xs)

    return sig, codegen


@njit(cache=True, inline="always")
def _pow2(n: int) -> float:
    """``2^n`` for ``-1022 <= n <= 1023`` (built from its exponent bits)."""
    return _float((n + 1023) << 52)


@njit(cache=True, inline="always")
def log_positive(x: float) -> float:
    """Natural logarithm of a finite ``x > 0`` (see the module docstring; other ``x`` give
    meaningless numbers: :func:`pow_nonneg` keeps them out)."""
    sub = x < TINY
    xs = x * TWO54 if sub else x
    b = _bits(xs)
    k = ((b >> 52) & 0x7FF) - (1023 + 54 if sub else 1023)
    m = _float((b & _MANT) | _ONE_BITS)
    big = m > SQRT2
    m = 0.5 * m if big else m
    k = k + 1 if big else k
    f = m - 1.0
    s = f / (2.0 + f)
    s2 = s * s
    # R = s2 (A1 + A2 s2 + ... + A10 s2^9) by Estrin's scheme (pairs, then pairs of pairs: a
    # short dependency chain for a scalar caller), added to f^2/2 in the same multiply-add
    s4 = s2 * s2
    s8 = s4 * s4
    lo = fma(s4, fma(s2, _A4, _A3), fma(s2, _A2, _A1))
    hi = fma(s8, fma(s2, _A10, _A9), fma(s4, fma(s2, _A8, _A7), fma(s2, _A6, _A5)))
    hfsq = 0.5 * f * f
    t = fma(s2, fma(s8, hi, lo), hfsq)  # f^2/2 + R
    kf = float(k)
    return fma(kf, LN2_HI, fma(kf, LN2_LO, f - fma(-s, t, hfsq)))


@njit(cache=True, inline="always")
def exp_scaled(z: float) -> float:
    """``e^z`` (see the module docstring): ``inf`` above about 709.8, 0 below about -745,
    NaN for NaN."""
    zc = Z_CLAMP if z > Z_CLAMP else (-Z_CLAMP if z < -Z_CLAMP else z)
    nf = fma(zc, INV_LN2, ROUNDER) - ROUNDER  # the nearest integer (no reassociation)
    r = fma(-nf, LN2_LO, fma(-nf, LN2_HI, zc))
    # e^r = 1 + (r + r^2 P(r)), P = 1/2! + r/3! + ... + r^11/13! by Estrin's scheme
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    pr = fma(r8, fma(r2, fma(r, _E13, _E12), fma(r, _E11, _E10)),
             fma(r4, fma(r2, fma(r, _E9, _E8), fma(r, _E7, _E6)),
                 fma(r2, fma(r, _E5, _E4), fma(r, _E3, _E2))))
    er = 1.0 + fma(r2, pr, r)
    n = int(nf) if zc == zc else 0  # NaN: any n (er is NaN)
    n1 = n >> 1
    return er * _pow2(n1) * _pow2(n - n1)


@njit(cache=True, inline="always")
def pow_nonneg(x: float, y: float) -> float:
    """``x ** y`` for ``x >= 0`` and finite ``y`` (see the module docstring): ``0^y`` is 0 for
    ``y > 0``, ``inf`` for ``y < 0``; ``inf^y`` the other way round; ``x^0 = 1``; ``x < 0`` and
    NaN give NaN."""
    # Every lane computes the general case (a meaningless number for the special ``x``),
    # then one select per special case. Not ``0 < x < inf`` as one test: LLVM folds such a pair
    # of compares into ``llvm.is.fpclass``, which its loop vectoriser cannot vectorise.
    r = exp_scaled(y * log_positive(x))
    if x == math.inf:
        r = math.inf if y > 0.0 else (0.0 if y < 0.0 else 1.0)
    if x == 0.0:
        r = 0.0 if y > 0.0 else (math.inf if y < 0.0 else 1.0)
    if not x >= 0.0:  # negative or NaN
        r = math.nan
    return r


@njit(cache=True, fastmath=KERNEL_FASTMATH)
def pow_kernel(x: float, y: float) -> float:
    """:func:`pow_nonneg` as the kernels compile it (their fast-math flags), callable from
    Python (the tests, and Python-level code that must give the kernels' bits)."""
    return pow_nonneg(x, y)


@njit(cache=True, fastmath=KERNEL_FASTMATH)
def log_kernel(x: float) -> float:
    """:func:`log_positive` with the kernels' flags (the tests)."""
    return log_positive(x)


@njit(cache=True, fastmath=KERNEL_FASTMATH)
def exp_kernel(z: float) -> float:
    """:func:`exp_scaled` with the kernels' flags (the tests)."""
    return exp_scaled(z)


__all__ = ["exp_kernel", "exp_scaled", "fma", "log_kernel", "log_positive", "pow_kernel",
           "pow_nonneg", "sqrt_ieee"]
