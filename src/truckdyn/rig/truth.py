"""Richer "truth" models for model-form checks of the component fits (issue 17).

Bench data made by the model that is then fitted say nothing about model-form error. These two
models are built from other physics than the fitted ones; they only *produce* bench records (they
are not force elements of the vehicle engine).

:class:`HydraulicDamper`: a valve-level monotube damper after the physical models of Lang (1977,
*A study of the characteristics of automotive hydraulic dampers at high stroking frequencies*,
PhD thesis, University of Michigan) and Duym (2000, *Vehicle System Dynamics* 33, 261-285); see
Dixon, *The Shock Absorber Handbook*, 2nd ed., Wiley 2007 (fluid mechanics, valves, gas force).
Gauge pressures, SI, ``x`` extension from mid-stroke, ``v = dx/dt``, force tension positive.
Piston area ``A_p``, rod area ``A_r``, annulus ``A_a = A_p - A_r``.

* Gas chamber behind a massless floating piston (the compression chamber's pressure), polytropic:
  ``p_c(x) = (p_g0 + p_atm) (V_g0 / (V_g0 + A_r x))^n - p_atm``.
* Rebound chamber pressure ``p_r``, oil compressibility (effective bulk modulus ``B``, entrained
  air included): ``(V_r / B) dp_r/dt = A_a v - Q(p_r - p_c)``, ``V_r = V_r0 - A_a x``.
* Piston valve flow (positive from the rebound to the compression chamber): a sharp-edged
  orifice law with a laminar regularisation,
  ``Q(dp) = sign(dp) Cd A(dp) sqrt(2/rho) |dp| / sqrt(|dp| + p_t)``, with
  ``A(dp) = A_bleed + min(g (|dp| - p_crack), A_max)^+`` per direction (a bleed orifice and a
  spring-loaded blow-off disc stack that opens linearly above its cracking pressure).
* Force: ``F = p_r A_a - p_c A_p + F_s tanh(v / v_s)`` (rod-seal and piston-band friction,
  Coulomb, smoothed). At rest ``F = -p_g0 A_r``: the gas force pushes the rod out. By default
  the record is reported as a dyno reports it after gas-force compensation, ``F + p_g0 A_r``
  (``subtract_gas_force``); the stroke dependence of the gas force stays in the data.

Integrated with the two-stage L-stable SDIRK of Alexander (1977) (as the Besinger driver), the
stage equation solved for ``p_r`` by safeguarded Newton; ``nsub`` steps per sample interval.

:class:`MultiLeafFriction`: a multi-leaf spring whose interleaf friction is a set of Dahl
elements in parallel (Dahl, *AIAA Journal* 14 (1976) 1675-1682, exponent 1; the parallel
arrangement of Iwan, *J. Appl. Mech.* 33 (1966) 893-900), each with a slip force proportional
to the clamping normal force, which grows with the load (the friction band of a leaf spring
widens with load: Fancher et al., SAE 800905, 1980; Cebon, *Handbook of Vehicle-Road
Interaction*, 1999, ch. 5). Compression-positive test frame (``d`` deflection, ``P`` load):
``P = k d + sum_j z_j``, ``dz_j/dd = sigma_j (1 - z_j sign(dd) / S_j)``, ``S_j = mu_j (N0 +
max(k d, 0))`` (``N0`` the U-bolt clamp preload). For fixed ``S_j`` each element relaxes
exponentially towards ``+-S_j`` with the decay length ``S_j / sigma_j``: one element with a
load-independent slip force *is* Fancher's model (envelopes ``k d +- mu N0``, ``beta = mu N0 /
sigma``), which is the limit the tests check; several elements and a load-dependent slip force
are not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from truckdyn.errors import InputError

P_ATM = 101_325.0  # Pa
_GAMMA = 1.0 - 1.0 / math.sqrt(2.0)

# packed parameters of the hydraulic damper
(_AA, _AR, _PG0, _VG0, _N, _VR0, _B, _RHO, _CD, _PT, _ABR, _PCR, _GR, _AMR, _ABC, _PCC, _GC,
 _AMC, _FS, _VS) = range(20)


@njit(cache=True, inline="always")
def _gas(p: np.ndarray, x: float) -> float:
    return (p[_PG0] + P_ATM) * (p[_VG0] / (p[_VG0] + p[_AR] * x)) ** p[_N] - P_ATM


@njit(cache=True, inline="always")
def _flow(p: np.ndarray, dp: float) -> tuple[float, float]:
    """Valve flow Q(dp) (m^3/s) and dQ/d(dp)."""
    a = abs(dp)
    if dp >= 0.0:
        ab, pc, g, am = p[_ABR], p[_PCR], p[_GR], p[_AMR]
    else:
        ab, pc, g, am = p[_ABC], p[_PCC], p[_GC], p[_AMC]
    area = ab
    darea = 0.0
    if a > pc:
        open_ = g * (a - pc)
        if open_ < am:
            area += open_
            darea = g
        else:
            area += am
    k = p[_CD] * math.sqrt(2.0 / p[_RHO])
    s = math.sqrt(a + p[_PT])
    phi = a / s                                   # |dp| / sqrt(|dp| + p_t)
    dphi = (a + 2.0 * p[_PT]) / (2.0 * s * s * s)
    q = k * area * phi
    dq = k * (darea * phi + area * dphi)
    return (q if dp >= 0.0 else -q), dq


@njit(cache=True)
def _rate(p: np.ndarray, x: float, v: float, pr: float) -> tuple[float, float]:
    pc = _gas(p, x)
    q, dq = _flow(p, pr - pc)
    c = p[_B] / (p[_VR0] - p[_AA] * x)
    return c * (p[_AA] * v - q), -c * dq


@njit(cache=True)
def _stage(p: np.ndarray, a: float, hg: float, x: float, v: float, y0: float) -> float:
    """Solve ``y = a + hg f(x, v, y)`` for the rebound pressure (g' = 1 - hg f_y > 0)."""
    y = y0
    lo = -np.inf
    hi = np.inf
    for _ in range(200):
        f, fy = _rate(p, x, v, y)
        g = y - a - hg * f
        if g > 0.0:
            hi = min(hi, y)
        elif g < 0.0:
            lo = max(lo, y)
        else:
            return y
        yn = y - g / (1.0 - hg * fy)
        if not (lo < yn < hi) and math.isfinite(lo) and math.isfinite(hi):
            yn = 0.5 * (lo + hi)
        if abs(yn - y) <= 1e-10 * (abs(y) + p[_PG0] + 1.0):
            return yn
        y = yn
    return y


@njit(cache=True)
def _steady_dp(p: np.ndarray, q: float) -> float:
    """``dp`` with ``Q(dp) = q`` (the quasi-static pressure drop), by Newton-bisection."""
    lo, hi = -1e9, 1e9
    y = 0.0
    for _ in range(300):
        f, df = _flow(p, y)
        g = f - q
        if g > 0.0:
            hi = y
        elif g < 0.0:
            lo = y
        else:
            return y
        yn = y - g / df
        if not (lo < yn < hi):
            yn = 0.5 * (lo + hi)
        if abs(yn - y) <= 1e-12 * (abs(y) + 1.0):
            return yn
        y = yn
    return y


@njit(cache=True)
def _drive(p: np.ndarray, t: np.ndarray, x: np.ndarray, v: np.ndarray, nsub: int,
           out: np.ndarray) -> None:
    g = _GAMMA
    pr = _gas(p, x[0]) + _steady_dp(p, p[_AA] * v[0])
    for i in range(t.shape[0]):
        if i > 0:
            h = (t[i] - t[i - 1]) / nsub
            for m in range(nsub):
                s1 = (m + g) / nsub
                s2 = (m + 1.0) / nsub
                x1 = x[i - 1] + s1 * (x[i] - x[i - 1])
                v1 = v[i - 1] + s1 * (v[i] - v[i - 1])
                y1 = _stage(p, pr, h * g, x1, v1, pr)
                k1 = (y1 - pr) / (h * g)
                a = pr + h * (1.0 - g) * k1
                x2 = x[i - 1] + s2 * (x[i] - x[i - 1])
                v2 = v[i - 1] + s2 * (v[i] - v[i - 1])
                pr = _stage(p, a, h * g, x2, v2, y1)
        pc = _gas(p, x[i])
        out[i] = pr * p[_AA] - pc * (p[_AA] + p[_AR]) + p[_FS] * math.tanh(v[i] / p[_VS])


@dataclass(frozen=True)
class HydraulicDamper:
    """Valve-level monotube damper with gas pressure and seal friction (see the module docs).

    Defaults: a heavy-vehicle damper with a 50 mm piston and a 20 mm rod, 20 bar gas charge,
    rebound about 3 and compression about 1 kN at 0.05 m/s, blow-off above 15 (rebound) and
    6 bar (compression), 100 N of seal friction.
    """

    piston_diameter: float = 0.050       # m
    rod_diameter: float = 0.020          # m
    gas_pressure: float = 2.0e6          # Pa (gauge, at x = 0)
    gas_volume: float = 1.0e-4           # m^3 (at x = 0)
    polytropic_index: float = 1.1
    rebound_volume: float = 2.0e-4       # m^3, rebound chamber at x = 0
    bulk_modulus: float = 0.8e9          # Pa, effective (oil with entrained air)
    density: float = 870.0               # kg/m^3
    discharge_coefficient: float = 0.7
    laminar_pressure: float = 1.0e4      # Pa, transition from laminar to orifice flow
    rebound_bleed: float = 2.0e-6        # m^2
    rebound_crack: float = 1.5e6         # Pa
    rebound_gain: float = 1.9e-12        # m^2/Pa
    rebound_max: float = 2.0e-5          # m^2
    compression_bleed: float = 3.5e-6    # m^2
    compression_crack: float = 0.6e6     # Pa
    compression_gain: float = 2.5e-12    # m^2/Pa
    compression_max: float = 3.0e-5      # m^2
    friction: float = 100.0              # N
    friction_speed: float = 2.0e-3       # m/s
    substeps: int = 8                    # SDIRK steps per sample interval
    #: report the force as a dyno does after its gas-force compensation: the static gas force at
    #: mid-stroke, ``-p_g0 A_r``, is subtracted (its change with the stroke remains)
    subtract_gas_force: bool = True

    def __post_init__(self) -> None:
        for name, val in self.__dict__.items():
            if name == "subtract_gas_force":
                continue
            if name in ("friction", "compression_gain", "rebound_gain"):
                ok = math.isfinite(val) and val >= 0.0
            else:
                ok = math.isfinite(val) and val > 0.0
            if not ok:
                raise InputError(f"{name}: must be finite and positive, got {val!r}")
        if self.rod_diameter >= self.piston_diameter:
            raise InputError("rod_diameter: must be smaller than piston_diameter")

    @property
    def rod_area(self) -> float:
        return 0.25 * math.pi * self.rod_diameter ** 2

    @property
    def annulus_area(self) -> float:
        return 0.25 * math.pi * self.piston_diameter ** 2 - self.rod_area

    def packed(self) -> np.ndarray:
        return np.array([self.annulus_area, self.rod_area, self.gas_pressure, self.gas_volume,
                         self.polytropic_index, self.rebound_volume, self.bulk_modulus,
                         self.density, self.discharge_coefficient, self.laminar_pressure,
                         self.rebound_bleed, self.rebound_crack, self.rebound_gain,
                         self.rebound_max, self.compression_bleed, self.compression_crack,
                         self.compression_gain, self.compression_max, self.friction,
                         self.friction_speed], dtype=float)

    def gas_force(self, x: np.ndarray | float) -> np.ndarray:
        """Force at rest (N, negative: the gas pushes the rod out)."""
        x = np.asarray(x, dtype=float)
        pc = (self.gas_pressure + P_ATM) * (self.gas_volume / (self.gas_volume
                                                               + self.rod_area * x)) \
            ** self.polytropic_index - P_ATM
        return -pc * self.rod_area

    def steady_force(self, v: float, x: float = 0.0) -> float:
        """Quasi-static force at constant speed ``v`` (``Q = A_a v``), for checks."""
        p = self.packed()
        dp = float(_steady_dp(p, self.annulus_area * v))
        pc = float(_gas(p, x))
        f = ((pc + dp) * self.annulus_area - pc * (self.annulus_area + self.rod_area)
             + self.friction * math.tanh(v / self.friction_speed))
        return f + self.gas_pressure * self.rod_area if self.subtract_gas_force else f

    def simulate(self, t: np.ndarray, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Force history along the imposed ``x(t)``, ``v(t)`` (linear between samples),
        started from the quasi-static state at ``v[0]``."""
        t = np.ascontiguousarray(t, dtype=float)
        out = np.empty(t.size)
        _drive(self.packed(), t, np.ascontiguousarray(x, dtype=float),
               np.ascontiguousarray(v, dtype=float), int(self.substeps), out)
        if self.subtract_gas_force:
            out += self.gas_pressure * self.rod_area
        return out


@dataclass(frozen=True)
class MultiLeafFriction:
    """Leaf spring with Dahl interleaf friction elements in parallel (see the module docs).

    ``k`` (N/m) the leaves' bending stiffness, ``clamp_load`` ``N0`` (N), ``mu`` the friction
    ratio and ``sigma`` (N/m) the Dahl stiffness of each interface, ``load_dependent``: the slip
    force grows with the elastic load (``False``: constant, Fancher's limit).
    """

    k: float = 8.0e5
    clamp_load: float = 3.0e3
    mu: tuple[float, ...] = (0.03, 0.05, 0.04)
    sigma: tuple[float, ...] = (3.0e6, 1.0e6, 3.0e5)
    load_dependent: bool = True

    def __post_init__(self) -> None:
        if len(self.mu) != len(self.sigma) or not self.mu:
            raise InputError("mu, sigma: need one value of each per interface")
        for name in ("k", "clamp_load"):
            if not getattr(self, name) > 0.0:
                raise InputError(f"{name}: must be > 0")
        if min(self.mu) <= 0.0 or min(self.sigma) <= 0.0:
            raise InputError("mu, sigma: must be > 0")

    def load_history(self, deflection: np.ndarray, initial: np.ndarray | None = None
                     ) -> np.ndarray:
        """Load (N, compression positive) along ``deflection`` (m), piecewise linear, from
        the friction states ``initial`` (default 0: the spring assembled at that deflection)."""
        d = np.asarray(deflection, dtype=float)
        mu = np.asarray(self.mu, dtype=float)
        sig = np.asarray(self.sigma, dtype=float)
        z = np.zeros(mu.size) if initial is None else np.array(initial, dtype=float)
        out = np.empty(d.size)
        dmax = 0.002 * max(float(np.ptp(d)), 1e-6)  # substeps: the slip force is frozen
        out[0] = self.k * d[0] + z.sum()
        for i in range(1, d.size):
            delta = d[i] - d[i - 1]
            n = max(1, math.ceil(abs(delta) / dmax))
            step = delta / n
            for m in range(n):
                mid = d[i - 1] + (m + 0.5) * step
                normal = self.clamp_load + (max(self.k * mid, 0.0) if self.load_dependent
                                            else 0.0)
                slip = mu * normal
                zs = math.copysign(1.0, step) * slip if step != 0.0 else z
                z = zs + (z - zs) * np.exp(-sig * abs(step) / slip)
            out[i] = self.k * d[i] + z.sum()
        return out


__all__ = ["HydraulicDamper", "MultiLeafFriction"]
