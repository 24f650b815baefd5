"""Identification of an air spring from rig data (force, and the bellows pressure if measured).

The air spring's response depends on the path through its gas states (the flow to an auxiliary
reservoir), so the fit is made through the model's response along each recorded displacement,
simulated from the record's first sample at rest with the charge of the parameters
(:meth:`~truckdyn.components.air_spring.AirSpring.initial_state`, as the virtual rig records):

    minimise  sum_tests sum_i [ (F_model,i - F_i) / s_F ]^2 + [ (p_model,i - p_i) / s_p ]^2

over ``theta``: the effective area, its gradient, the bellows volume, the ride-height gauge
pressure and the polytropic index; with a reservoir also its volume and the orifice and/or pipe
diameter (``reservoir="orifice" | "pipe" | "orifice+pipe"``; the pipe length, the discharge
coefficient, the gas constants and the orifice transition are held at their given values). Any
parameter can be held fixed instead (``fixed={"volume": 0.02}``). ``s_F`` and ``s_p`` are the
noise levels of the channels: a first pass weights them by their spread, a second pass by the
RMS of the first pass's residuals (scipy ``least_squares``, trust-region reflective, finite
difference Jacobian; positive parameters on log scales, the index bounded to [1, 1.4]). The
standard errors are the square roots of the diagonal of the sandwich
``(J^T J)^-1 (sum_g s_g^2 J_g^T J_g) (J^T J)^-1`` with one residual variance ``s_g^2`` per
record ``g`` (a test's force, or its pressure;
:func:`~truckdyn.identify.identifiability.covariance`): they hold for independent noise whose
level differs between the tests, as a bench's does when it is a fraction of each test's spread
(with one variance for all, the volume's and the index's came out a third too small). An index
that ends on a bound (:data:`INDEX_BOUNDS`) is named in the identifiability notes: its error and
the volume's are then those of an interior optimum, larger than the scatter of repeated fits.

What the data determine. With the pressure channel, ``A(x) = -F / p`` gives the area and its
gradient directly and ``p(x)`` the gas law; the polytropic index and the volume are separated
only by the curvature of ``p(x)`` (``p ~ (V0 / V)^n``): amplitudes of some centimetres, or a
stroke test, help. Without the pressure channel the area and the pressure are nearly
interchangeable (only the atmospheric term ``p_atm A`` tells them apart): hold the charge
pressure fixed at the test protocol's value (a warning says so). A reservoir shows as the
frequency dependence of stiffness and damping, so the test frequencies must span its relaxation
frequency ``w_c / 2 pi``. The levelling valve is not identified (a bench test does not use it).
Real air springs also exchange heat with the rubber, so their apparent index rises from about 1
at quasi-static strokes towards 1.4 with frequency; the model has one index, fitted to all tests.

**Limits and fall-back** (``docs/theory/identification.md``). ``area_gradient = 0`` (a constant
effective area) is an interior point of its linear scale: a gradient within three standard
errors of it is refitted at 0 and kept there when the likelihood ratio accepts
(:func:`~truckdyn.identify.identifiability.limit_test`). A reservoir connection has two ends,
and both are the closed spring: a connection so narrow that no gas flows in the tested band
(the bellows alone) and one so wide that reservoir and bellows act as one volume (their sum).
The closed spring, its volume free, is therefore fitted first (cheap: no fast gas state); it
starts the reservoir fit, which searches only connections the tests can see (diameters whose
relaxation frequency lies within :data:`CONNECTION_BAND` of the tested frequencies, reservoirs
of at least :data:`MIN_RESERVOIR` of the bellows volume: beyond, the response is one of the
limits to the tests' resolution, and the fast state would demand hundreds of integration steps
per sample). The closed spring refitted with the reservoir fit's weights is the limit model of
the likelihood-ratio test; when it is accepted the result is the closed spring
(``reservoir_volume = 0``; ``extra["reservoir"] = "none"``, ``extra["requested_reservoir"]``,
``extra["limit"]``, the connection's parameters flagged with the reason). An ``orifice+pipe``
fit is tested in the same way against each restriction alone (a pipe of no resistance is the
orifice variant, an orifice of no restriction the pipe variant) and falls back to the better of
those the data are consistent with.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from scipy.optimize import least_squares

from truckdyn.components.air_spring import AirSpring
from truckdyn.errors import InputError
from truckdyn.identify.identifiability import (
    Limit,
    assess,
    autocorrelation_factor,
    chi2_quantile,
    covariance,
    limit_test,
)
from truckdyn.identify.result import FitResult, nrmse
from truckdyn.rig.air_spring import (
    AirSpringTest,
    AirSpringTestData,
    read_air_spring_csv,
    simulate_air_spring,
)

#: Limits of the air-spring parameters (finite points at which the model is simpler)
AIR_LIMITS = {"area_gradient": Limit(0.0, "a constant effective area")}
RESERVOIRS = ("none", "orifice", "pipe", "orifice+pipe")
BASE_PARAMS = ("area", "area_gradient", "volume", "pressure", "polytropic_index")
#: parameters fitted on a log scale (positive)
_LOG = {"area", "volume", "pressure", "reservoir_volume", "orifice_diameter", "pipe_diameter"}
#: the polytropic index's search bounds: isothermal (1) to adiabatic (1.4, a diatomic gas)
INDEX_BOUNDS = ((1.0, "isothermal"), (1.4, "adiabatic"))
#: gauge pressure assumed as a start when neither the pressure channel nor a fixed pressure
#: tells it (Pa)
_START_PRESSURE = 5.0e5
#: most RK4 steps per sample interval a trial spring may need (faster ones are rejected)
MAX_SUBSTEPS = 200

Data = AirSpringTestData | AirSpringTest | str | os.PathLike[str]


def _as_tests(data: Data | Sequence[Data]) -> list[AirSpringTest]:
    items = [data] if isinstance(data, AirSpringTestData | AirSpringTest | str | os.PathLike) \
        else list(data)
    tests: list[AirSpringTest] = []
    for item in items:
        if isinstance(item, AirSpringTestData):
            tests += list(item)
        elif isinstance(item, AirSpringTest):
            tests.append(item)
        elif isinstance(item, str | os.PathLike):
            tests += list(read_air_spring_csv(item))
        else:
            raise InputError(f"fit_air_spring: expected air-spring tests or a CSV path, got "
                             f"{type(item).__name__}")
    if not tests:
        raise InputError("fit_air_spring: no test data given")
    return tests


def free_parameters(reservoir: str, fixed: Mapping[str, float] = {}) -> list[str]:
    """The parameters a fit with this ``reservoir`` connection identifies (not ``fixed``)."""
    if reservoir not in RESERVOIRS:
        raise InputError(f"reservoir: unknown connection {reservoir!r} (known: "
                         f"{', '.join(RESERVOIRS)})")
    names = list(BASE_PARAMS)
    if reservoir != "none":
        names.append("reservoir_volume")
        if "orifice" in reservoir:
            names.append("orifice_diameter")
        if "pipe" in reservoir:
            names.append("pipe_diameter")
    return [k for k in names if k not in fixed]


class _Problem:
    """Simulated force and pressure of every test for a parameter vector."""

    def __init__(self, tests: list[AirSpringTest], names: list[str], base: dict[str, float],
                 use_pressure: bool, skip: float) -> None:
        self.tests = tests
        self.names = names
        self.base = base
        self.use_pressure = use_pressure
        self.masks = [t.time - t.time[0] >= skip for t in tests]
        self.f_meas = np.concatenate([t.force[m] for t, m in zip(tests, self.masks,
                                                                 strict=True)])
        self.p_meas = (np.concatenate([t.pressure[m] for t, m in  # type: ignore[index]
                                       zip(tests, self.masks, strict=True)])
                       if use_pressure else np.zeros(0))
        self.w_f = 1.0 / max(float(np.std(self.f_meas)), 1e-300)
        self.w_p = 1.0 / max(float(np.std(self.p_meas)), 1e-300) if use_pressure else 0.0
        self.bad = 1e3 * math.sqrt(self.f_meas.size + self.p_meas.size)
        self.dt_max = max(float(np.max(np.diff(t.time))) for t in tests)

    def segments(self) -> list[slice]:
        """Slices of the residual vector that are separate records (per test and channel)."""
        sizes = [int(np.count_nonzero(m)) for m in self.masks]
        out, at = [], 0
        for _ in range(2 if self.use_pressure else 1):
            for n in sizes:
                out.append(slice(at, at + n))
                at += n
        return out

    def spring(self, theta: np.ndarray) -> AirSpring:
        kw: dict[str, Any] = dict(self.base)
        kw.update(zip(self.names, map(float, theta), strict=True))
        return AirSpring(**kw)

    def predict(self, theta: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        sp = self.spring(theta)
        step = integration_step(sp)
        if step is not None and step * MAX_SUBSTEPS < self.dt_max:
            raise InputError(f"the gas states relax too fast for the record's sampling "
                             f"(more than {MAX_SUBSTEPS} integration steps per sample)")
        fs, ps = [], []
        for t in self.tests:
            f, p, _ = simulate_air_spring(sp, t.time, t.displacement, max_dt=step)
            fs.append(f)
            ps.append(p)
        return fs, ps

    def residual(self, theta: np.ndarray) -> np.ndarray:
        n = self.f_meas.size + self.p_meas.size
        try:
            fs, ps = self.predict(theta)
        except InputError:
            return np.full(n, self.bad / math.sqrt(n))
        f = np.concatenate([x[m] for x, m in zip(fs, self.masks, strict=True)])
        r = [(f - self.f_meas) * self.w_f]
        if self.use_pressure:
            p = np.concatenate([x[m] for x, m in zip(ps, self.masks, strict=True)])
            r.append((p - self.p_meas) * self.w_p)
        out = np.concatenate(r)
        if not np.all(np.isfinite(out)):
            return np.full(n, self.bad / math.sqrt(n))
        return out


def integration_step(spring: AirSpring) -> float | None:
    """RK4 step (s) of the fit's simulations: half the inverse of the fastest relaxation rate of
    the gas states at rest at ride height (``None`` without a reservoir: no fast state). The
    force then differs from the rig's finer integration by a few 1e-4 of its spread (measured
    on the registered examples), far below bench noise, at a fifth of the cost."""
    if not spring.has_reservoir:
        return None
    lam = float(np.max(np.abs(np.linalg.eigvals(spring.linearize(0.0).s_s))))
    return 0.5 / lam if lam > 0.0 else None


def _slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope dy/dx of a straight line (x centred)."""
    xc = x - x.mean()
    den = float(xc @ xc)
    return float(xc @ (y - y.mean())) / den if den > 0.0 else math.nan


def _start(tests: list[AirSpringTest], names: list[str], base: dict[str, float],
           use_pressure: bool, start: AirSpring | None) -> dict[str, float]:
    """Starting values from the data (see the module docstring), or from ``start``."""
    if start is not None:
        sp = start.params()
        sp.setdefault("pressure", start.ride_pressure)
        return {k: float(sp.get(k, 0.0)) for k in names}
    pa = base.get("atmospheric_pressure", 101325.0)
    n0 = base.get("polytropic_index", 1.3)
    x = np.concatenate([t.displacement for t in tests])
    f = np.concatenate([t.force for t in tests])
    out: dict[str, float] = {}
    if use_pressure:
        pg = np.concatenate([t.pressure for t in tests])  # type: ignore[misc]
        ok = pg > 0.05 * float(np.max(pg))
        grad_neg, a0 = np.polyfit(x[ok], -f[ok] / pg[ok], 1)  # A = A0 - A' x
        p0g = float(np.polyfit(x, pg, 2)[-1])
        area, grad = float(a0), float(-grad_neg)
        pressure = float(base.get("pressure", p0g))
    else:
        load = float(-np.polyfit(x, f, 2)[-1])
        pressure = float(base.get("pressure", _START_PRESSURE))
        area = float(base.get("area", load / pressure))
        grad = 0.0
    area = float(base.get("area", area))
    p0 = pressure + pa
    # gas stiffness per test from the force slope: k = n p A^2 / V + p_g A'
    sines = sorted((t for t in tests if t.is_sine), key=lambda t: t.frequency) or tests
    k_fast = _slope(sines[-1].displacement, sines[-1].force)
    k_slow = _slope(sines[0].displacement, sines[0].force)
    gas_fast = max(k_fast - pressure * grad, 1e-3 * k_fast)
    gas_slow = max(k_slow - pressure * grad, 1e-3 * k_slow)
    volume = float(base.get("volume", n0 * p0 * area**2 / gas_fast))
    out.update({"area": area, "area_gradient": grad, "volume": volume, "pressure": pressure,
                "polytropic_index": n0})
    if "reservoir_volume" in names or "reservoir_volume" in base:
        v_total = n0 * p0 * area**2 / gas_slow
        out["reservoir_volume"] = float(base.get("reservoir_volume",
                                                 max(v_total - volume, 0.2 * volume)))
    if "orifice_diameter" in names:
        out["orifice_diameter"] = 0.01
    if "pipe_diameter" in names:
        out["pipe_diameter"] = 0.01
    return {k: out[k] for k in names}


def _scan_connection(prob: _Problem, names: list[str], theta: np.ndarray) -> np.ndarray:
    """Start the orifice/pipe diameter(s) at the best point of a logarithmic scan (the flow
    law makes the objective far from quadratic in them), over diameters whose small-signal
    relaxation frequency lies within a wide band around the tested frequencies."""
    idx = [names.index(k) for k in ("orifice_diameter", "pipe_diameter") if k in names]
    if not idx:
        return theta
    freqs = [t.frequency for t in prob.tests if t.is_sine] or [1.0]
    f_lo, f_hi = min(freqs) / 30.0, max(freqs) * 300.0
    best, best_cost = theta, math.inf
    for d in np.geomspace(1.0e-3, 0.05, 17):
        th = theta.copy()
        th[idx] = d
        try:
            fc = prob.spring(th).relaxation_rate() / (2.0 * math.pi)
        except InputError:
            continue
        if not f_lo <= fc <= f_hi:
            continue
        r = prob.residual(th)
        cost = float(r @ r)
        if cost < best_cost:
            best, best_cost = th, cost
    return best


def fit_air_spring(data: Data | Sequence[Data], *, reservoir: str = "none",
                   fixed: Mapping[str, Any] | None = None, start: AirSpring | None = None,
                   skip: float = 0.0, max_nfev: int | None = None) -> FitResult:
    """Identify an air spring (model ``"air"``) from rig tests.

    ``data``: :class:`~truckdyn.rig.air_spring.AirSpringTestData`, tests, CSV paths, or a list
    of them (fitted together). ``reservoir``: the connection to identify, ``"none"`` (no
    reservoir), ``"orifice"``, ``"pipe"`` or ``"orifice+pipe"``. ``fixed``: parameters held at
    the given SI values (any :class:`AirSpring` parameter; a pipe needs ``pipe_length``).
    ``start``: starting values (default: from the data). ``skip``: seconds at the start of each
    record left out of the residuals (for records that do not start at rest). ``max_nfev``: most
    model evaluations per pass.

    Returns a :class:`~truckdyn.identify.result.FitResult`: ``params`` holds every parameter of
    the fitted spring (fitted and fixed, SI), ``stderr`` the fitted ones, ``nrmse`` of the force
    (per test in ``tests``, with the pressure's), ``.model`` the spring; ``extra["fitted"]``
    names the fitted parameters. Bad data raise :class:`~truckdyn.errors.InputError`.
    """
    tests = _as_tests(data)
    fixed = dict(fixed or {})
    known = {f.name for f in fields(AirSpring)}
    for k in fixed:
        if k not in known:
            raise InputError(f"fixed: {k}: not a parameter of the air spring "
                             f"(known: {', '.join(sorted(known))})")
        fixed[k] = float(fixed[k])
    if "load" in fixed:
        raise InputError("fixed: load: hold the charge as 'pressure' (gauge, Pa)")
    names = free_parameters(reservoir, fixed)
    if reservoir == "none" and fixed.get("reservoir_volume", 0.0) > 0.0:
        raise InputError("fixed: reservoir_volume: given, but reservoir='none'")
    if "pipe" in reservoir and "pipe_length" not in fixed:
        if start is None or start.pipe_length <= 0.0:
            raise InputError("fixed: pipe_length: a pipe fit needs the pipe length "
                             "(e.g. fixed={'pipe_length': 1.0}, CLI --fix pipe_length=1m)")
        fixed["pipe_length"] = start.pipe_length
    if not (math.isfinite(skip) and skip >= 0.0):
        raise InputError(f"skip: must be a non-negative time, got {skip!r}")
    use_pressure = all(t.pressure is not None for t in tests)
    base = dict(fixed)
    if start is not None:
        for k, v in start.params().items():
            if k not in names and k not in base and k != "load":
                base[k] = v
        if "pressure" not in names and "pressure" not in base:
            base["pressure"] = start.ride_pressure
    # 1. the simpler model first: the closed spring (no reservoir), the start of the others and
    # the limit both ends of a reservoir connection reduce to (see the module docstring)
    names0 = [k for k in names if k not in _CONNECTION]
    base0 = base if reservoir == "none" else {  # (a start's reservoir stays held with none)
        k: v for k, v in base.items() if k not in (*_CONNECTION, "pipe_length")}
    simple = _fit(tests, names0, base0, use_pressure, skip, start, max_nfev)
    chosen, limit, reason = simple, None, None
    stages: dict[str, Any] = {"none": {"nfev": simple.nfev, "cost": simple.cost}}
    if reservoir != "none":
        full = _fit(tests, names, base, use_pressure, skip, start, max_nfev, simple)
        stages[reservoir] = {"nfev": full.nfev, "cost": full.cost}
        chosen = full
        if full.ok:
            # the closed spring under the weights of the full fit, then the likelihood ratio
            again = _fit(tests, names0, base0, use_pressure, skip, None, max_nfev, simple,
                         weights=(full.prob.w_f, full.prob.w_p), passes=1)
            stages["none, refitted"] = {"nfev": again.nfev, "cost": again.cost}
            k_extra = len(names) - len(names0)
            kappa = autocorrelation_factor(full.res.fun, full.prob.segments())
            if limit_test(full.cost, again.cost, full.m, len(names), kappa,
                          chi2_quantile(k_extra)):
                chosen, limit = again, "none"
                fc = full.model.relaxation_rate() / (2.0 * math.pi) if full.model else math.nan
                freqs = [t.frequency for t in tests if t.is_sine] or [math.nan]
                reason = (AIR_CONNECTION_LIMITS["one_volume"] if fc > max(freqs)
                          else AIR_CONNECTION_LIMITS["closed"])
        if limit is None and reservoir == "orifice+pipe" and full.ok:
            # each restriction's own limit: the other alone (a pipe of no resistance, d -> inf,
            # is the orifice variant; an orifice of none, the pipe variant)
            kappa = autocorrelation_factor(full.res.fun, full.prob.segments())
            best: tuple[str, _Fit] | None = None
            for variant, drop in (("orifice", "pipe_diameter"), ("pipe", "orifice_diameter")):
                names_v = [k for k in names if k != drop]
                base_v = {k: v for k, v in base.items()
                          if not (drop == "pipe_diameter" and k == "pipe_length")}
                sub = _fit(tests, names_v, base_v, use_pressure, skip, None, max_nfev, full,
                           weights=(full.prob.w_f, full.prob.w_p), passes=1)
                stages[variant] = {"nfev": sub.nfev, "cost": sub.cost}
                if sub.ok and limit_test(full.cost, sub.cost, full.m, len(names), kappa) and (
                        best is None or sub.cost < best[1].cost):
                    best = (variant, sub)
            if best is not None:
                limit, chosen = best
                reason = AIR_CONNECTION_LIMITS[limit]
    # 2. the constant effective area (area_gradient = 0), by the likelihood ratio
    grad_limit = False
    if chosen.ok and "area_gradient" in chosen.names:
        i = chosen.names.index("area_gradient")
        if abs(chosen.theta[i]) < 3.0 * chosen.stderr[i]:
            fixed_g = dict(chosen.base, area_gradient=0.0)
            names_g = [k for k in chosen.names if k != "area_gradient"]
            flat = _fit(tests, names_g, fixed_g, use_pressure, skip, None, max_nfev, chosen,
                        weights=(chosen.prob.w_f, chosen.prob.w_p), passes=1)
            kappa = autocorrelation_factor(chosen.res.fun, chosen.prob.segments())
            stages["area_gradient = 0"] = {"nfev": flat.nfev, "cost": flat.cost}
            if flat.ok and limit_test(chosen.cost, flat.cost, chosen.m, len(chosen.names),
                                      kappa):
                chosen, grad_limit = flat, True
    return _result(chosen, tests, reservoir, limit, reason, grad_limit, stages)


#: the connection's search band: relaxation frequencies from the lowest tested frequency over
#: this factor to the highest times it (beyond, the tests see one of the closed-spring limits)
CONNECTION_BAND = 10.0
#: smallest reservoir searched, as a fraction of the bellows volume (the closed-spring limit)
MIN_RESERVOIR = 0.02
#: parameters of a reservoir connection (absent from the closed spring)
_CONNECTION = ("reservoir_volume", "orifice_diameter", "pipe_diameter")
#: the two ends of a connection, both the closed spring (in different volumes)
AIR_CONNECTION_LIMITS = {
    "closed": "no reservoir (a closed connection: no flow to a reservoir in the tested band)",
    "one_volume": "one volume (the reservoir so freely connected that it acts with the bellows "
                  "as a single volume in the tested band)",
    "orifice": "the orifice alone (a pipe of negligible resistance)",
    "pipe": "the pipe alone (an orifice of negligible restriction)",
}


class _Fit:
    """One least-squares fit of a set of free parameters (two passes: channel weights)."""

    def __init__(self, prob: _Problem, names: list[str], base: dict[str, float],
                 theta: np.ndarray, res: Any, stderr: np.ndarray, jac: np.ndarray,
                 nfev: int) -> None:
        self.prob, self.names, self.base, self.theta, self.res = prob, names, base, theta, res
        self.stderr, self.jac, self.nfev = stderr, jac, nfev
        self.cost = float(res.fun @ res.fun)
        self.m = int(res.fun.size)
        self.ok = bool(res.status > 0 and np.all(np.isfinite(theta)))
        self.model: AirSpring | None = None
        try:
            self.model = prob.spring(theta)
        except InputError as exc:
            self.ok = False
            self.error = str(exc)

    def values(self) -> dict[str, float]:
        return dict(zip(self.names, map(float, self.theta), strict=True))


def _connection_bounds(prob: _Problem, names: list[str], theta: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Search bounds of the connection diameter(s), from the data: the diameters whose
    small-signal relaxation frequency lies within a wide band around the tested frequencies
    (outside it the connection has no effect the tests can see: the closed-spring limits)."""
    lo = np.full(len(names), -np.inf)
    hi = np.full(len(names), np.inf)
    idx = [names.index(k) for k in ("orifice_diameter", "pipe_diameter") if k in names]
    if not idx:
        return lo, hi
    freqs = [t.frequency for t in prob.tests if t.is_sine] or [1.0]
    f_lo, f_hi = min(freqs) / CONNECTION_BAND, max(freqs) * CONNECTION_BAND
    ok = []
    grid = np.geomspace(2.0e-4, 0.2, 41)
    for d in grid:
        th = theta.copy()
        th[idx] = d
        try:
            fc = prob.spring(th).relaxation_rate() / (2.0 * math.pi)
        except InputError:
            continue
        if f_lo <= fc <= f_hi:
            ok.append(d)
    if ok:
        lo[idx], hi[idx] = math.log(min(ok)), math.log(max(ok))
    else:
        lo[idx], hi[idx] = math.log(grid[0]), math.log(grid[-1])
    return lo, hi


def _fit(tests: list[AirSpringTest], names: list[str], base: dict[str, float],
         use_pressure: bool, skip: float, start: AirSpring | None, max_nfev: int | None,
         prev: _Fit | None = None, weights: tuple[float, float] | None = None,
         passes: int = 2) -> _Fit:
    """Fit ``names`` (the others held at ``base``), starting from ``prev``'s values where it
    has them and from the data (or ``start``) elsewhere."""
    prob = _Problem(tests, names, base, use_pressure, skip)
    if prob.f_meas.size < len(names) + 2:
        raise InputError(f"fit_air_spring: {prob.f_meas.size} samples are too few for "
                         f"{len(names)} parameters")
    th0 = _start(tests, names, base, use_pressure, start)
    if prev is not None:
        pv = prev.values()
        th0.update({k: pv[k] for k in names if k in pv})
        if "reservoir_volume" in names and "volume" in pv and "reservoir_volume" not in pv:
            # the closed spring's volume lies between the bellows' and the total one
            th0["reservoir_volume"] = max(th0["reservoir_volume"], 0.2 * pv["volume"])
    theta0 = np.array([th0[k] for k in names])
    theta0 = _scan_connection(prob, names, theta0)
    logs = np.array([k in _LOG for k in names])
    scale = np.ones(len(names))
    if "area_gradient" in names:
        a, v = th0.get("area", base.get("area", 0.05)), th0.get("volume", base.get("volume",
                                                                                  0.02))
        scale[names.index("area_gradient")] = a * a / v

    def theta_of(u: np.ndarray) -> np.ndarray:
        return np.where(logs, np.exp(np.where(logs, u, 0.0)), u * scale)

    def u_of(theta: np.ndarray) -> np.ndarray:
        return np.where(logs, np.log(np.where(logs, theta, 1.0)), theta / scale)

    lo, hi = _connection_bounds(prob, names, theta0)
    if "polytropic_index" in names:
        i = names.index("polytropic_index")
        lo[i], hi[i] = INDEX_BOUNDS[0][0], INDEX_BOUNDS[1][0]
    if "reservoir_volume" in names:  # smaller reservoirs change no stiffness the tests can see
        v = th0.get("volume", base.get("volume", 0.02))
        lo[names.index("reservoir_volume")] = math.log(MIN_RESERVOIR * v)
    u0 = np.clip(u_of(theta0), lo, hi)
    nfev = max_nfev if max_nfev is not None else 60 * len(names)

    def run(u_start: np.ndarray) -> Any:
        return least_squares(lambda u: prob.residual(theta_of(u)), u_start, bounds=(lo, hi),
                             method="trf", x_scale="jac", max_nfev=nfev, xtol=1e-10,
                             ftol=1e-12, gtol=1e-10, diff_step=1e-6)

    if weights is not None:
        prob.w_f, prob.w_p = weights
    res = run(u0)
    total = int(res.nfev)
    if passes > 1:
        # second pass: weight each channel by the RMS of its residuals (its noise level)
        nf = prob.f_meas.size
        r = res.fun
        rms_f = float(np.sqrt(np.mean(r[:nf] ** 2))) / prob.w_f
        if rms_f > 0.0:
            prob.w_f = 1.0 / rms_f
        if use_pressure:
            rms_p = float(np.sqrt(np.mean(r[nf:] ** 2))) / prob.w_p
            if rms_p > 0.0:
                prob.w_p = 1.0 / rms_p
        res = run(res.x)
        total += int(res.nfev)
    theta = theta_of(res.x)
    # standard errors in the physical parameters: d r / d theta = d r / d u * d u / d theta
    dudth = np.where(logs, 1.0 / theta, 1.0 / scale)
    jac = res.jac * dudth[None, :]
    # one residual variance per record (test and channel): the bench's noise is a fraction of
    # each test's spread, and one variance for all (the plain s^2 (J^T J)^-1) made the
    # volume's and the index's errors a third too small (docs/theory/air-springs.md)
    se = np.sqrt(np.maximum(np.diag(covariance(jac, res.fun, records=prob.segments())), 0.0))
    fit = _Fit(prob, names, base, theta, res, se, jac, total)
    fit.start = dict(zip(names, map(float, theta0), strict=True))  # type: ignore[attr-defined]
    fit.at_bound = [k for i, k in enumerate(names)  # type: ignore[attr-defined]
                    if k in ("orifice_diameter", "pipe_diameter")
                    and min(abs(res.x[i] - lo[i]), abs(res.x[i] - hi[i])) < 1e-6]
    return fit


def _result(fit: _Fit, tests: list[AirSpringTest], reservoir: str, limit: str | None,
            reason: str | None, grad_limit: bool, stages: dict[str, Any]) -> FitResult:
    """The :class:`FitResult` of the chosen fit (``limit``: ``"none"`` when a reservoir fit
    fell back to the closed spring, ``"orifice"`` or ``"pipe"`` when an orifice+pipe fit fell
    back to one restriction, for ``reason``; ``grad_limit``: area_gradient = 0)."""
    prob, names, base, theta, res = fit.prob, fit.names, fit.base, fit.theta, fit.res
    use_pressure = prob.use_pressure
    ok = fit.ok
    message = str(res.message) if ok else (
        f"fit of the air spring did not converge in {res.nfev} model evaluations"
        if res.status == 0 else f"fit of the air spring failed: {res.message}")
    model = fit.model
    if model is None:
        message = f"fitted parameters are not a valid air spring: {getattr(fit, 'error', '')}"
    params = model.params() if model is not None else {
        **base, **dict(zip(names, map(float, theta), strict=True))}
    stderr = dict(zip(names, map(float, fit.stderr), strict=True))
    fs, ps = prob.predict(theta) if model is not None else ([], [])
    per_test = []
    for i, t in enumerate(tests):
        row: dict[str, Any] = {"name": t.name, "n": t.n}
        if fs:
            row["nrmse"] = nrmse(t.force, fs[i])
            if use_pressure:
                row["pressure_nrmse"] = nrmse(t.pressure, ps[i])  # type: ignore[arg-type]
        per_test.append(row)
    total = nrmse(np.concatenate([t.force for t in tests]), np.concatenate(fs)) if fs \
        else math.inf
    warnings = []
    if not use_pressure and "pressure" in names:
        warnings.append("no pressure channel: the area and the charge pressure are nearly "
                        "interchangeable in the force alone; hold the pressure fixed at the "
                        "test's charge (fixed={'pressure': ...}, CLI --fix pressure=...)")
    for k in names:
        if ok and not stderr[k] < abs(params[k]) and k != "area_gradient":
            warnings.append(f"{k} is not determined by the data (standard error "
                            f"{stderr[k]:.3g} >= |value|)")
    fitted = list(names)
    limits = dict(AIR_LIMITS)
    fixed_at_limit = []
    if grad_limit:
        fixed_at_limit.append("area_gradient")
        fitted.append("area_gradient")
        stderr["area_gradient"] = 0.0
    requested = free_parameters(reservoir, {})
    if limit == "none":
        for k in _CONNECTION:
            if k in requested and k not in base:
                limits[k] = Limit(0.0, str(reason))
                fixed_at_limit.append(k)
                fitted.append(k)
                stderr[k] = 0.0
    if limit in ("orifice", "pipe"):
        dropped = "pipe_diameter" if limit == "orifice" else "orifice_diameter"
        limits[dropped] = Limit(math.inf, str(reason))
        fixed_at_limit.append(dropped)
        fitted.append(dropped)
        stderr[dropped] = 0.0
    extra: dict[str, Any] = {"fitted": fitted, "fixed": sorted(k for k in base
                                                               if k not in fitted),
                             "start": getattr(fit, "start", None),
                             "reservoir": limit if limit else reservoir,
                             "requested_reservoir": reservoir,
                             "channels": ["force"] + (["pressure"] if use_pressure else []),
                             "n_samples": int(prob.f_meas.size), "nfev": int(res.nfev),
                             "stages": stages, "limit": None,
                             "frame": "displacement = extension from ride height, force "
                                      "tension positive, pressure gauge"}
    if model is not None and model.has_reservoir:
        fc = model.relaxation_rate() / (2.0 * math.pi)
        extra["relaxation_frequency"] = fc
        freqs = [t.frequency for t in tests if t.is_sine]
        if freqs and not min(freqs) < fc < max(freqs):
            warnings.append(f"the reservoir's relaxation frequency {fc:.3g} Hz lies outside the "
                            f"tested {min(freqs):g}-{max(freqs):g} Hz: the connection is poorly "
                            "determined")
    at_bound = list(getattr(fit, "at_bound", []))
    ident = assess(fit.jac, res.fun, names, theta, limits=limits, at_bound=at_bound,
                   fixed_at_limit=fixed_at_limit, segments=prob.segments(),
                   record_variance=True)
    if ok and "polytropic_index" in names:
        for bound, law in INDEX_BOUNDS:
            if abs(params["polytropic_index"] - bound) <= 1e-9:
                ident.notes.append(
                    f"polytropic_index ended on its bound {bound:g} ({law}): the data would put "
                    "it beyond; its standard error, and the volume's, are those of an interior "
                    "optimum, larger than the scatter of repeated fits")
    notes = []
    if limit == "none":
        notes.append(f"reservoir '{reservoir}' not needed: data consistent with {reason}; the "
                     "fit falls back to the closed spring (no reservoir)")
    elif limit:
        notes.append(f"connection '{reservoir}' not needed: data consistent with {reason}; the "
                     f"fit falls back to the '{limit}' connection")
    if grad_limit:
        notes.append("data consistent with a constant effective area: area_gradient = 0")
    if notes:
        extra["limit"] = "; ".join(notes)
        warnings += notes
    for k in at_bound:
        warnings.append(f"{k} is at its search bound ({params[k]:.4g} m): the connection is "
                        "not determined by these data")
    return FitResult(model_name="air", params=params, stderr=stderr, nrmse=total,
                     tests=per_test, model=model, success=ok, message=message,
                     warnings=warnings, extra=extra, identifiability=ident)


def write_fit_toml(res: FitResult, path: str | os.PathLike[str], source: str | None = None
                   ) -> Path:
    """Write the fitted spring as a component table (``model = "air"`` plus every parameter in
    SI, and a ``[meta]`` table a vehicle file ignores), atomically."""
    doc: dict[str, Any] = {"model": res.model_name}
    doc.update({k: float(v) for k, v in res.params.items()})
    meta: dict[str, Any] = {"nrmse": float(res.nrmse), "success": bool(res.success),
                            "fitted": list(res.extra.get("fitted", []))}
    meta["stderr"] = {k: float(v) for k, v in res.stderr.items() if math.isfinite(v)}
    if source:
        meta["source"] = str(source)
    doc["meta"] = meta
    from truckdyn.files import write_text

    p = Path(path)
    text = "# air spring fitted by truckdyn; parameters in SI units, pressures gauge\n" + \
        tomli_w.dumps(doc)
    return write_text(p, text, "--out")


__all__ = ["BASE_PARAMS", "RESERVOIRS", "fit_air_spring", "free_parameters", "write_fit_toml"]
