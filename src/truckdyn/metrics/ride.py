"""Ride comfort after ISO 2631-1:1997: a_w, running RMS and MTVV, VDV, crest factor, comfort scale.

Definitions (ISO 2631-1:1997 clause 6 and Annex C); ``a(t)`` is the frequency-weighted
acceleration (m/s^2, or rad/s^2 for rotation) over the duration ``T``:

- weighted RMS (6.2.1): ``a_w = [1/T int_0^T a^2 dt]^(1/2)``;
- crest factor (6.2.1): ``max |a| / a_w``; the basic method is "normally sufficient" up to 9;
- running RMS (6.3.1), integration time ``tau`` (1 s recommended for MTVV):
  linear ``a_w(t0) = [1/tau int_{t0-tau}^{t0} a^2 dt]^(1/2)`` or
  exponential ``a_w(t0) = [1/tau int_{-inf}^{t0} a^2 exp((t - t0)/tau) dt]^(1/2)``;
- MTVV (6.3.1): the largest running RMS;
- VDV (6.3.2): ``[int_0^T a^4 dt]^(1/4)`` in m/s^1.75;
- the basic method may underestimate when ``MTVV / a_w > 1.5`` or ``VDV / (a_w T^(1/4)) > 1.75``
  (6.3.3);
- total value (6.5): ``a_v = (k_x^2 a_wx^2 + k_y^2 a_wy^2 + k_z^2 a_wz^2)^(1/2)``;
- comfort scale (Annex C.2.3), overlapping bands of a_w (or a_v), m/s^2.

The discrete forms use the rectangle rule with the sample interval ``dt = 1/fs``: the linear running
RMS averages the last ``round(tau fs)`` samples and is reported from the first full window on;
the exponential one is the exact solution of ``tau dy/dt = a^2 - y`` for a sample-and-hold input,
``y_n = e^(-dt/tau) y_(n-1) + (1 - e^(-dt/tau)) a_n^2``, started from ``y = 0``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from truckdyn.errors import InputError
from truckdyn.metrics._checks import nonnegative, positive, signal_1d
from truckdyn.metrics.weightings import apply_weighting, get_weighting

#: ISO 2631-1 6.3.3: ratios above which the basic (RMS) method may underestimate the effects.
MTVV_RATIO_LIMIT = 1.5
VDV_RATIO_LIMIT = 1.75
#: ISO 2631-1 6.2.1: crest factors up to this are normally covered by the basic method.
CREST_FACTOR_LIMIT = 9.0

#: ISO 2631-1 Annex C.2.3: the comfort scale (lower, upper) in m/s^2; the bands overlap.
COMFORT_SCALE: tuple[tuple[float, float, str], ...] = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, math.inf, "extremely uncomfortable"),
)

#: Multiplying factors k of ISO 2631-1 for translational x, y, z on the seat surface:
#: health (clause 7.2) 1.4, 1.4, 1; comfort (clause 8.2) 1, 1, 1.
TOTAL_VALUE_FACTORS: dict[str, tuple[float, float, float]] = {
    "health": (1.4, 1.4, 1.0),
    "comfort": (1.0, 1.0, 1.0),
}


def weighted_rms(a: Any) -> float:
    """RMS of an already weighted signal ``a`` (ISO 2631-1 6.2.1), in its units."""
    x = signal_1d(a, "accel")
    return float(math.sqrt(np.mean(x * x)))


def crest_factor(a: Any) -> float:
    """Crest factor ``max|a| / rms(a)`` of a weighted signal (ISO 2631-1 6.2.1); sine: sqrt 2."""
    x = signal_1d(a, "accel")
    rms = math.sqrt(float(np.mean(x * x)))
    if rms == 0.0:
        raise InputError("accel: zero signal, the crest factor is undefined")
    return float(np.max(np.abs(x)) / rms)


def vdv(a: Any, fs: float) -> float:
    """Vibration dose value ``(int a^4 dt)^(1/4)`` (ISO 2631-1 6.3.2), m/s^1.75 for a in m/s^2."""
    fs = positive(fs, "fs", "Hz")
    x = signal_1d(a, "accel")
    x2 = x * x
    return float((np.sum(x2 * x2) / fs) ** 0.25)


def running_rms(a: Any, fs: float, tau: float = 1.0,
                method: Literal["linear", "exponential"] = "linear") -> np.ndarray:
    """Running RMS of a weighted signal (ISO 2631-1 6.3.1), same units as ``a``.

    ``method="linear"``: one value per full window of ``round(tau fs)`` samples, the
    i-th covering samples ``i .. i + n - 1`` (``len(a) - n + 1`` values).
    ``method="exponential"``: one value per sample, from rest.
    """
    fs = positive(fs, "fs", "Hz")
    tau = positive(tau, "tau", "s")
    x = signal_1d(a, "accel")
    x2 = x * x
    if method == "linear":
        n = round(tau * fs)
        if n < 1:
            raise InputError(f"tau: {tau:g} s is shorter than one sample at fs = {fs:g} Hz")
        if n > x.size:
            raise InputError(f"accel: signal of {x.size / fs:g} s is shorter than the running "
                             f"RMS window tau = {tau:g} s")
        c = np.concatenate([[0.0], np.cumsum(x2)])
        ms = (c[n:] - c[:-n]) / n
        return np.sqrt(np.maximum(ms, 0.0))
    if method == "exponential":
        from scipy import signal as _sig

        alpha = math.exp(-1.0 / (tau * fs))
        y = _sig.lfilter([1.0 - alpha], [1.0, -alpha], x2)
        return np.sqrt(np.maximum(y, 0.0))
    raise InputError(f"method: {method!r} is neither 'linear' nor 'exponential'")


def mtvv(a: Any, fs: float, tau: float = 1.0,
         method: Literal["linear", "exponential"] = "linear") -> float:
    """Maximum transient vibration value: the largest running RMS (ISO 2631-1 6.3.1)."""
    return float(np.max(running_rms(a, fs, tau, method)))


def comfort_categories(a_w: float) -> tuple[str, ...]:
    """All ISO 2631-1 Annex C.2.3 comfort bands containing ``a_w`` (m/s^2); bands overlap.

    Band edges belong to both bands that meet there (the standard gives ranges "0,315 m/s^2 to
    0,63 m/s^2" without saying which end is open), except that 0.315 is not "not uncomfortable"
    (given as "less than 0,315 m/s^2") and 2 is not "extremely" ("greater than 2 m/s^2").
    """
    a = nonnegative(a_w, "a_w")
    out = []
    for lo, hi, label in COMFORT_SCALE:
        if label == "not uncomfortable":
            ok = a < hi
        elif label == "extremely uncomfortable":
            ok = a > lo
        else:
            ok = lo <= a <= hi
        if ok:
            out.append(label)
    return tuple(out)


def comfort_category(a_w: float) -> str:
    """ISO 2631-1 Annex C comfort reaction for ``a_w`` (m/s^2) as text.

    Where two bands overlap both are named, e.g. 0.55 m/s^2 -> "a little uncomfortable to fairly
    uncomfortable".
    """
    return " to ".join(comfort_categories(a_w))


def total_value(values: Any, k: Any = "comfort", power: float = 2.0) -> float:
    """Vibration total value over axes: ``(sum (k_i v_i)^p)^(1/p)`` (ISO 2631-1 6.5).

    ``values`` per axis (e.g. a_wx, a_wy, a_wz in m/s^2); ``k`` the multiplying factors, a
    sequence of the same length or a name of :data:`TOTAL_VALUE_FACTORS` (``"health"``:
    1.4, 1.4, 1; ``"comfort"``: 1, 1, 1; both for x, y, z on the seat surface). ``power=2`` for
    RMS values; ``power=4`` sums VDVs the same way (the fourth-power sum is the VDV of the summed
    fourth-power integrands, as for the combination of periods in ISO 2631-1 6.3.2).
    """
    v = signal_1d(values, "values")
    if isinstance(k, str):
        if k not in TOTAL_VALUE_FACTORS:
            raise InputError(f"k: unknown factor set {k!r} (known: "
                             f"{', '.join(TOTAL_VALUE_FACTORS)})")
        kk = np.asarray(TOTAL_VALUE_FACTORS[k], dtype=float)
    else:
        kk = signal_1d(k, "k")
    if kk.shape != v.shape:
        raise InputError(f"k: {kk.size} factors for {v.size} values")
    if np.any(kk < 0.0):
        raise InputError("k: factors must not be negative")
    p = positive(power, "power")
    return float(np.sum(np.abs(kk * v) ** p) ** (1.0 / p))


@dataclass(frozen=True)
class RideMetrics:
    """ISO 2631-1 evaluation of one axis; accelerations in m/s^2, VDV in m/s^1.75, time in s."""

    weighting: str
    axis: str
    duration: float
    a_w: float
    mtvv: float
    vdv: float
    crest_factor: float
    peak: float
    mtvv_ratio: float
    vdv_ratio: float
    tau: float
    running_rms_method: str
    comfort: str

    @property
    def basic_method_sufficient(self) -> bool:
        """ISO 2631-1 6.2.1 / 6.3.3: crest factor <= 9, MTVV/a_w <= 1.5, VDV ratio <= 1.75."""
        return (self.crest_factor <= CREST_FACTOR_LIMIT and self.mtvv_ratio <= MTVV_RATIO_LIMIT
                and self.vdv_ratio <= VDV_RATIO_LIMIT)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready), with ``basic_method_sufficient``."""
        d = asdict(self)
        d["basic_method_sufficient"] = self.basic_method_sufficient
        return d


def ride_metrics(accel: Any, fs: float, weighting: str | None = "Wk", axis: str = "z", *,
                 skip: float = 0.0, tau: float = 1.0,
                 method: Literal["linear", "exponential"] = "linear",
                 check_band: bool = True) -> RideMetrics:
    """ISO 2631-1 ride evaluation of one acceleration record.

    ``accel`` (m/s^2, unweighted; rad/s^2 for rotation) sampled at ``fs`` Hz is weighted with
    ``weighting`` (None: ``accel`` is already weighted); then the first ``skip`` seconds (the
    filter's start transient) are dropped and a_w, MTVV (running RMS with ``tau`` and ``method``),
    VDV, crest factor and peak, the 6.3.3 ratios and the Annex C comfort text are computed over
    the rest (duration ``T``). ``axis`` is a label only.
    """
    fs = positive(fs, "fs", "Hz")
    x = signal_1d(accel, "accel", min_len=2)
    skip = nonnegative(skip, "skip")
    if weighting is None:
        name = "none"
        aw = x
    else:
        name = get_weighting(weighting).name
        aw = apply_weighting(x, fs, name, check_band=check_band)
    n0 = round(skip * fs)
    if n0 >= x.size - 1:
        raise InputError(f"skip: {skip:g} s leaves nothing of the {x.size / fs:g} s signal")
    aw = aw[n0:]
    duration = aw.size / fs
    a_w = float(math.sqrt(np.mean(aw * aw)))
    if a_w == 0.0:
        raise InputError("accel: the weighted signal is zero, the ratios are undefined")
    peak = float(np.max(np.abs(aw)))
    m = mtvv(aw, fs, tau, method)
    v = vdv(aw, fs)
    return RideMetrics(
        weighting=name, axis=str(axis), duration=duration, a_w=a_w, mtvv=m, vdv=v,
        crest_factor=peak / a_w, peak=peak, mtvv_ratio=m / a_w,
        vdv_ratio=v / (a_w * duration ** 0.25), tau=tau, running_rms_method=method,
        comfort=comfort_category(a_w))


__all__ = [
    "COMFORT_SCALE",
    "CREST_FACTOR_LIMIT",
    "MTVV_RATIO_LIMIT",
    "TOTAL_VALUE_FACTORS",
    "VDV_RATIO_LIMIT",
    "RideMetrics",
    "comfort_categories",
    "comfort_category",
    "crest_factor",
    "mtvv",
    "ride_metrics",
    "running_rms",
    "total_value",
    "vdv",
    "weighted_rms",
]
