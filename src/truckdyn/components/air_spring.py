"""Air spring: polytropic gas in a bellows, an optional auxiliary reservoir, a levelling valve.

A physical model in datasheet terms (effective area, area gradient, volume, pressure or load at
ride height), after the lumped thermodynamic models of Quaglia & Sorli, *Air suspension
dimensionless analysis and design procedure*, Vehicle System Dynamics 35 (2001) 443-475; Nieto,
Morales, Gonzalez, Chicharro & Pintado, *An analytical model of pneumatic suspensions based on an
experimental characterization*, J. Sound Vib. 313 (2008) 290-307 (air spring, pipe, auxiliary
tank; nonlinear and linearised); and Docquier, Fisette & Jeanmart, *Multiphysic modelling of
railway vehicles equipped with pneumatic suspensions*, Vehicle System Dynamics 45 (2007) 505-524
(a component model of the pneumatic circuit: volumes, pipes, restrictions, valves). The derivation
and the closed forms are in ``docs/theory/air-springs.md``.

Frame and signs (the element frame of :mod:`truckdyn.components.base`)
----------------------------------------------------------------------
``x`` is the deflection from **ride height** (design height), extension positive; ``z = -x`` is
the compression. The force is tension positive: a charged air spring pushes, ``F < 0``, and its
load is ``P = -F = (p - p_atm) A(z)``. All pressures in the parameters are **gauge** pressures;
inside, the gas law uses absolute pressures ``p``.

Physics
-------
* Effective area ``A(z) = area + area_gradient z`` (``area_gradient = dA/dz`` per metre of
  **compression**: positive when the area grows as the spring is compressed, as on a rolling lobe
  with a flared piston).
* Bellows volume from the area: ``V_b(z) = volume - integral_0^z A = volume - area z -
  area_gradient z^2 / 2``. With ``A = -dV/dz`` the force ``(p - p_atm) A`` is the virtual work of
  the gas, so a closed spring is conservative.
* Each gas volume (bellows, reservoir) follows the polytropic law ``p = p0 (rho / rho0)^n``
  referred to the ride-height state: ``p0`` the absolute ride-height pressure, ``rho0 = p0 / (R
  T)`` (``R`` of dry air, ``T`` = ``temperature``), ``n`` = ``polytropic_index`` from 1
  (isothermal) to 1.4 (adiabatic). The internal states are the gas masses ``m_b`` (bellows) and
  ``m_r`` (reservoir), kg; ``rho = m / V``. Differentiating, ``dp/dt = n p (m'/m - V'/V)``, the
  usual lumped energy balance with a polytropic index.
* Reservoir connection: a laminar pipe (Hagen-Poiseuille, pressure drop ``a Q``, ``a = 128 mu L /
  (pi d^4)``) in series with an orifice (turbulent, ``rho Q |Q| / (2 (C_d A_o)^2) = b Q |Q|``).
  Solved for the volume flow, ``Q = 2 dp / (a + sqrt(a^2 + 4 b |dp|))``; the ``|dp|`` of the
  orifice is regularised as ``sqrt(dp^2 + dp_t^2)`` (``dp_t`` = ``orifice_transition``), which for
  an orifice alone is the regularised root ``dp / (dp^2 + dp_t^2)^(1/4)`` of the Modelica Standard
  Library (``Modelica.Fluid.Utilities.regRoot``): smooth at ``dp = 0``, so the kernel stays
  explicit-integrable. The mass flow bellows -> reservoir is ``rho_m Q``, ``rho_m`` the mean of
  the two densities. Gas inertia in the pipe is not modelled (short pipes only).
* Levelling valve (``valve_flow > 0``): closed while ``|x| <= valve_dead_band``; beyond, its
  opening grows linearly over ``valve_opening`` to full. Filling (spring too low, ``x <
  -band``) from the supply, exhausting (too high) to atmosphere, through a linear conductance:
  ``m' = +- valve_flow u (dp_valve / dp_valve0)``, with ``u`` the opening (0..1) and
  ``dp_valve / dp_valve0`` the pressure difference across the valve relative to its value at the
  ride-height charge (``supply - p0`` filling, ``p0 - p_atm`` exhausting). So ``valve_flow`` is
  the mass flow of the fully open valve at the ride-height charge, and the height error beyond
  the dead band decays with the levelling time constant ``rho0 area valve_opening /
  valve_flow`` (:meth:`AirSpring.levelling_time_constant`), seconds for real valves.

Linear equivalent at ride height (``docs/theory/air-springs.md``):
``k = n p A^2 / V + (p - p_atm) dA/dz`` without a reservoir (:func:`gas_stiffness`); with a
reservoir the complex stiffness of :meth:`AirSpring.closed_form_stiffness`,
``K(iw) = (p - p_atm) dA/dz + k_0 + dk iw / (iw + w_c)``: from the combined-volume stiffness
``k_0`` at low frequency to the bellows-only one at high frequency, with a damping peak at
``w_c``, the relaxation rate of the flow between the volumes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np
from numba import njit

from truckdyn.components import kinds, registry
from truckdyn.components.base import LANES, V_MAX, ElementBase, Linearization, pack
from truckdyn.components.lane_math import fma, pow_nonneg, sqrt_ieee
from truckdyn.components.registry import Param, register
from truckdyn.errors import InputError

#: Specific gas constant of dry air, J/(kg K).
R_AIR = 287.05
#: Standard atmosphere, Pa.
P_ATM = 101325.0
#: Operating envelope over which :meth:`AirSpring.time_constant` bounds the relaxation: absolute
#: gas pressures from atmospheric up to this multiple of the ride-height absolute pressure, and
#: deflections within half the gas-column height ``volume / area`` of ride height.
ENVELOPE_PRESSURE = 3.0

SLOTS = ("area", "area_gradient", "volume", "p_atm", "n", "p0/rho0^n", "reservoir_volume",
         "pipe_resistance", "orifice_coefficient", "orifice_transition^2", "fill_conductance",
         "exhaust_conductance", "valve_dead_band", "1/valve_opening", "supply_abs",
         "1/reservoir_volume")


# --------------------------------------------------------------------------- compiled kernel
@njit(cache=True, inline="always")
def _air_spring_at(p: np.ndarray, e: int, x: float, m_b: float, m_r: float, reservoir: bool,
                   valve: bool) -> tuple[float, float, float]:
    """``(F, dm_b/dt, dm_r/dt)`` of :class:`AirSpring` at deflection ``x`` and gas masses
    ``m_b``, ``m_r`` (row ``e`` of ``p``, :data:`SLOTS`; ``reservoir`` and ``valve`` whether it
    has them), shared by the kernel and its lane form so that both compute the same bits. The
    polytropic law's power is :func:`~truckdyn.components.lane_math.pow_nonneg` (libm's ``pow``
    does not vectorise).

    Every product that feeds a sum is an explicit multiply-add
    (:func:`~truckdyn.components.lane_math.fma`): left to the compiler, the lanes (the case
    known, the row's numbers hoisted out of the loop) and the engine's one run (the case a
    branch) fused different ones, and a lane's last digit differed from its single run's."""
    a0, a1, v0, p_atm, n, k = p[e, 0], p[e, 1], p[e, 2], p[e, 3], p[e, 4], p[e, 5]
    z = -x
    area = fma(a1, z, a0)
    vb = fma(-z, fma(0.5 * a1, z, a0), v0)
    rho_b = m_b / vb
    r_b = pow_nonneg(rho_b, n)
    gauge = fma(k, r_b, -p_atm)  # p_b - p_atm
    mdot = 0.0
    if reservoir:
        rho_r = m_r * p[e, 15]
        dp = fma(k, r_b, -(k * pow_nonneg(rho_r, n)))  # p_b - p_r
        rho_m = 0.5 * (rho_b + rho_r)
        lam = p[e, 7]
        root = sqrt_ieee(fma(4.0 * p[e, 8] * rho_m, sqrt_ieee(fma(dp, dp, p[e, 9])), lam * lam))
        mdot = 2.0 * rho_m * dp / (lam + root)
    d_b = -mdot
    if valve:  # exhausting above the band, filling below it; written with selects only
        band = p[e, 12]
        high = x > band
        u = min(1.0, ((x - band) if high else (-x - band)) * p[e, 13])
        dpv = gauge if high else fma(-k, r_b, p[e, 14])
        on = (high or x < -band) and dpv > 0.0
        gain = -p[e, 11] if high else p[e, 10]
        d_b = fma(gain * u if on else 0.0, dpv if on else 0.0, -mdot)
    return -gauge * area, d_b, mdot


@njit(cache=True, inline="always")
def air_spring_kernel_at(p: np.ndarray, e: int, x: float, v: float, s: np.ndarray, o: int,
                         ds: np.ndarray) -> float:
    """Force and gas-mass rates of :class:`AirSpring` (row :data:`SLOTS`, states ``m_b, m_r``)."""
    f, d_b, d_r = _air_spring_at(p, e, x, s[o], s[o + 1], p[e, 6] > 0.0, p[e, 10] > 0.0)
    ds[o] = d_b
    ds[o + 1] = d_r
    return f


@njit(cache=True, inline="always")
def _air_spring_lanes(p: np.ndarray, e: int, W: np.ndarray, reservoir: bool, valve: bool
                      ) -> None:
    for l in range(LANES):
        f, d_b, d_r = _air_spring_at(p, e, W[2 * LANES + l], W[l], W[LANES + l], reservoir,
                                     valve)
        W[3 * LANES + l] = d_b
        W[4 * LANES + l] = d_r
        W[5 * LANES + l] = f


@njit(cache=True, inline="always")
def air_spring_lanes_at(p: np.ndarray, e: int, X: np.ndarray, V: np.ndarray, S: np.ndarray,
                        o: int, DS: np.ndarray, F: np.ndarray, W: np.ndarray) -> None:
    """:func:`air_spring_kernel_at` for the :data:`~truckdyn.components.base.LANES` lanes of a
    batch (:mod:`truckdyn.solve.lanes`; the arguments of
    :func:`~truckdyn.components.dampers.besinger_lanes_at`), the same bits lane by lane.

    Arranged so that the compiler runs the lanes in vector registers: the states and
    deflections are copied into the flat scratch row ``W`` first and the rates and forces out
    of it last, so that the loop that computes reads and writes parts of one row that the
    compiler can tell apart (it does not vectorise a loop that reads the strided rows of ``S``
    and writes those of ``DS``, and inside the engine it did not take the vector path for one
    that reads ``X`` and writes ``F``); and the loop is written out for each combination of
    reservoir and valve, so that neither branch is taken in every lane and masked (the kernel,
    one element at a time, branches).
    """
    for l in range(LANES):
        W[l] = S[l, o]
        W[LANES + l] = S[l, o + 1]
        W[2 * LANES + l] = X[e, l]
    reservoir = p[e, 6] > 0.0
    valve = p[e, 10] > 0.0
    if reservoir and valve:
        _air_spring_lanes(p, e, W, True, True)
    elif reservoir:
        _air_spring_lanes(p, e, W, True, False)
    elif valve:
        _air_spring_lanes(p, e, W, False, True)
    else:
        _air_spring_lanes(p, e, W, False, False)
    for l in range(LANES):
        DS[l, o] = W[3 * LANES + l]
        DS[l, o + 1] = W[4 * LANES + l]
        F[e, l] = W[5 * LANES + l]


# --------------------------------------------------------------------------- helpers
def gas_stiffness(pressure_abs: float, area: float, volume: float, polytropic_index: float,
                  area_gradient: float = 0.0, atmospheric_pressure: float = P_ATM) -> float:
    """Closed-form stiffness (N/m) of a closed air spring: ``n p A^2 / V + (p - p_atm) dA/dz``.

    ``pressure_abs`` absolute (Pa), ``area`` (m^2), ``volume`` (m^3), ``area_gradient`` dA/dz per
    metre of compression (m). ``n = 1`` gives the isothermal (slow) limit, ``n = 1.4`` the
    adiabatic (fast) one.
    """
    return (polytropic_index * pressure_abs * area * area / volume
            + (pressure_abs - atmospheric_pressure) * area_gradient)


def _num(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise InputError(f"{name}: must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {value!r}")
    return v


def _positive(name: str, value: float, unit: str) -> None:
    if not value > 0.0:
        raise InputError(f"{name}: must be positive, got {value:g} {unit}".rstrip())


def _nonneg(name: str, value: float, unit: str) -> None:
    if value < 0.0:
        raise InputError(f"{name}: must not be negative, got {value:g} {unit}".rstrip())


_OPTIONAL = ("pressure", "load")


@dataclass(frozen=True)
class AirSpring(ElementBase):
    """Air spring with polytropic gas, optional auxiliary reservoir and levelling valve.

    Parameters (SI; pressures **gauge**; see the module docstring for the equations):

    * ``area`` (m^2): effective area at ride height; ``area_gradient`` (m): ``dA/dz`` per metre
      of compression;
    * ``volume`` (m^3): bellows gas volume at ride height;
    * ``pressure`` (Pa, gauge) **or** ``load`` (N): the charge at ride height, exactly one
      (``load = pressure * area``);
    * ``polytropic_index``: 1 (isothermal) to 1.4 (adiabatic); ``atmospheric_pressure`` (Pa);
      ``temperature`` (K) of the gas at the ride-height charge;
    * ``reservoir_volume`` (m^3, 0 = none), connected through an orifice (``orifice_diameter``,
      m, 0 = none; ``discharge_coefficient``; ``orifice_transition``, Pa) and/or a laminar pipe
      (``pipe_diameter``, ``pipe_length``, m, both 0 = none; ``gas_viscosity``, Pa s);
    * levelling valve: ``valve_flow`` (kg/s, 0 = no valve: the default), ``valve_dead_band``
      (m), ``valve_opening`` (m), ``supply_pressure`` (Pa, gauge).

    States: ``[m_b, m_r]``, the gas masses (kg) in the bellows and the reservoir (``m_r = 0``
    and constant without a reservoir). Frame: ``x`` extension from ride height, force tension
    positive (``F < 0`` when charged).
    """

    area: float
    volume: float
    pressure: float | None = None
    load: float | None = None
    area_gradient: float = 0.0
    polytropic_index: float = 1.4
    atmospheric_pressure: float = P_ATM
    temperature: float = 293.15
    reservoir_volume: float = 0.0
    orifice_diameter: float = 0.0
    discharge_coefficient: float = 0.6
    pipe_diameter: float = 0.0
    pipe_length: float = 0.0
    gas_viscosity: float = 1.81e-5
    orifice_transition: float = 200.0
    valve_flow: float = 0.0
    valve_dead_band: float = 0.01
    valve_opening: float = 0.01
    supply_pressure: float = 8.0e5

    kind: ClassVar[int] = kinds.AIR_SPRING
    n_states: ClassVar[int] = 2
    model: ClassVar[str] = "air"

    # ------------------------------------------------------------------ validation
    def __post_init__(self) -> None:
        for f in fields(self):
            val = getattr(self, f.name)
            if f.name in _OPTIONAL and val is None:
                continue
            object.__setattr__(self, f.name, _num(f.name, val))
        if (self.pressure is None) == (self.load is None):
            if self.pressure is None:
                raise InputError("pressure: give the gauge pressure or the load at ride height "
                                 "(exactly one of 'pressure' and 'load')")
            raise InputError("load: give the gauge pressure or the load at ride height, not "
                             "both")
        _positive("area", self.area, "m^2")
        _positive("volume", self.volume, "m^3")
        _positive("atmospheric_pressure", self.atmospheric_pressure, "Pa")
        _positive("temperature", self.temperature, "K")
        if self.pressure is not None and not self.pressure > 0.0:
            raise InputError(f"pressure: the gauge pressure at ride height must be above "
                             f"atmospheric (> 0 Pa), got {self.pressure:g} Pa (an absolute "
                             f"pressure of {self.pressure + self.atmospheric_pressure:g} Pa)")
        if self.load is not None and not self.load > 0.0:
            raise InputError(f"load: the load at ride height must be positive (an air spring "
                             f"only pushes; a load <= 0 means a pressure at or below "
                             f"atmospheric), got {self.load:g} N")
        n = self.polytropic_index
        if not 1.0 <= n <= 1.4:
            raise InputError(f"polytropic_index: must be between 1 (isothermal) and 1.4 "
                             f"(adiabatic), got {n:g}")
        limit = 2.0 * self.area ** 2 / self.volume
        if not abs(self.area_gradient) < limit:
            raise InputError(f"area_gradient: |dA/dz| must be below 2 area^2/volume = "
                             f"{limit:.4g} m, got {self.area_gradient:g} m (the effective area "
                             "would vanish within half the gas-column height volume/area of "
                             "ride height)")
        for name in ("reservoir_volume", "orifice_diameter", "pipe_diameter", "pipe_length",
                     "valve_flow", "valve_dead_band"):
            _nonneg(name, getattr(self, name), "")
        _positive("gas_viscosity", self.gas_viscosity, "Pa s")
        _positive("orifice_transition", self.orifice_transition, "Pa")
        _positive("valve_opening", self.valve_opening, "m")
        if not 0.0 < self.discharge_coefficient <= 1.0:
            raise InputError(f"discharge_coefficient: must be in (0, 1], got "
                             f"{self.discharge_coefficient:g}")
        if (self.pipe_diameter > 0.0) != (self.pipe_length > 0.0):
            which = "pipe_length" if self.pipe_diameter > 0.0 else "pipe_diameter"
            raise InputError(f"{which}: a pipe needs both pipe_diameter and pipe_length (> 0), "
                             "or neither")
        has_link = self.orifice_diameter > 0.0 or self.pipe_diameter > 0.0
        if self.reservoir_volume > 0.0 and not has_link:
            raise InputError("reservoir_volume: a reservoir needs a connection: give "
                             "orifice_diameter and/or pipe_diameter with pipe_length")
        if self.reservoir_volume == 0.0 and has_link:
            which = "orifice_diameter" if self.orifice_diameter > 0.0 else "pipe_diameter"
            raise InputError(f"{which}: a connection is given but reservoir_volume is 0")
        if self.supply_pressure + self.atmospheric_pressure < self.atmospheric_pressure:
            raise InputError(f"supply_pressure: gauge supply pressure below atmospheric, got "
                             f"{self.supply_pressure:g} Pa")
        if self.valve_flow > 0.0 and not self.supply_pressure > self.ride_pressure:
            raise InputError(f"supply_pressure: the levelling valve needs a supply above the "
                             f"ride-height pressure ({self.ride_pressure:g} Pa gauge), got "
                             f"{self.supply_pressure:g} Pa")

    # ------------------------------------------------------------------ datasheet quantities
    @property
    def ride_pressure(self) -> float:
        """Gauge pressure (Pa) at ride height, from ``pressure`` or ``load / area``."""
        return float(self.pressure) if self.pressure is not None else float(self.load) / self.area

    @property
    def ride_load(self) -> float:
        """Load (N, pushing) at ride height: ``ride_pressure * area``."""
        return self.ride_pressure * self.area

    @property
    def ride_pressure_abs(self) -> float:
        """Absolute pressure ``p0`` (Pa) at ride height."""
        return self.ride_pressure + self.atmospheric_pressure

    @property
    def ride_density(self) -> float:
        """Gas density ``rho0 = p0 / (R T)`` (kg/m^3) at the ride-height charge."""
        return self.ride_pressure_abs / (R_AIR * self.temperature)

    @property
    def gas_height(self) -> float:
        """Height ``volume / area`` (m) of the equivalent gas column at ride height."""
        return self.volume / self.area

    @property
    def has_reservoir(self) -> bool:
        return self.reservoir_volume > 0.0

    @property
    def levelled(self) -> bool:
        """True when the spring has a levelling valve (``valve_flow > 0``)."""
        return self.valve_flow > 0.0

    @property
    def pipe_resistance(self) -> float:
        """Laminar pipe resistance ``a = 128 mu L / (pi d^4)`` (Pa s/m^3; 0 without a pipe)."""
        if self.pipe_diameter <= 0.0:
            return 0.0
        return 128.0 * self.gas_viscosity * self.pipe_length / (math.pi * self.pipe_diameter**4)

    @property
    def orifice_coefficient(self) -> float:
        """``1 / (2 (C_d A_o)^2)`` (1/m^4): orifice pressure drop ``rho Q^2`` times it (0 without
        an orifice)."""
        if self.orifice_diameter <= 0.0:
            return 0.0
        cda = self.discharge_coefficient * math.pi * self.orifice_diameter**2 / 4.0
        return 0.5 / (cda * cda)

    def _valve_conductances(self) -> tuple[float, float]:
        if not self.levelled:
            return 0.0, 0.0
        fill = self.valve_flow / (self.supply_pressure - self.ride_pressure)
        exhaust = self.valve_flow / self.ride_pressure
        return fill, exhaust

    def levelling_time_constant(self) -> float:
        """Time constant (s) of the levelling in the proportional range of the valve at the
        ride-height charge: ``rho0 area valve_opening / valve_flow`` (``inf`` without a valve).

        Under a constant load the pressure is constant, so a height change ``dx`` needs the mass
        ``rho0 A dx``, and the valve supplies ``valve_flow (|x| - band) / valve_opening``.
        """
        if not self.levelled:
            return math.inf
        return self.ride_density * self.area * self.valve_opening / self.valve_flow

    # ------------------------------------------------------------------ geometry and gas
    def area_at(self, x: float | np.ndarray) -> float | np.ndarray:
        """Effective area (m^2) at deflection ``x`` (extension positive)."""
        return self.area - self.area_gradient * x

    def bellows_volume(self, x: float | np.ndarray) -> float | np.ndarray:
        """Bellows volume (m^3) at deflection ``x``: ``volume - area z - dA/dz z^2 / 2``,
        ``z = -x``."""
        z = -np.asarray(x, dtype=float) if np.ndim(x) else -float(x)
        return self.volume - self.area * z - 0.5 * self.area_gradient * z * z

    def pressure_of_density(self, rho: float | np.ndarray) -> float | np.ndarray:
        """Absolute pressure (Pa) of gas of density ``rho``: ``p0 (rho / rho0)^n``."""
        return self.ride_pressure_abs * (rho / self.ride_density) ** self.polytropic_index

    def density_of_pressure(self, p_abs: float | np.ndarray) -> float | np.ndarray:
        """Density (kg/m^3) of gas at absolute pressure ``p_abs``: ``rho0 (p / p0)^(1/n)``."""
        return self.ride_density * (p_abs / self.ride_pressure_abs) ** (1.0 / self.polytropic_index)

    def pressures(self, x: float, s: np.ndarray) -> tuple[float, float]:
        """Absolute pressures (Pa) of the bellows and the reservoir (``nan`` without one)."""
        pb = float(self.pressure_of_density(float(s[0]) / float(self.bellows_volume(x))))
        if not self.has_reservoir:
            return pb, math.nan
        return pb, float(self.pressure_of_density(float(s[1]) / self.reservoir_volume))

    def gauge_pressure(self, x: float | np.ndarray, s: np.ndarray) -> float | np.ndarray:
        """Bellows gauge pressure (Pa) at deflection(s) ``x`` with state(s) ``s`` (``(..., 2)``).
        """
        s = np.asarray(s, dtype=float)
        vb = self.bellows_volume(x)
        return self.pressure_of_density(s[..., 0] / vb) - self.atmospheric_pressure

    def flow(self, pb: float, pr: float, rho_b: float, rho_r: float) -> float:
        """Mass flow (kg/s) from the bellows to the reservoir (pipe and orifice in series)."""
        if not self.has_reservoir:
            return 0.0
        dp = pb - pr
        rho = 0.5 * (rho_b + rho_r)
        a = self.pipe_resistance
        b = rho * self.orifice_coefficient  # orifice drop = b Q |Q|
        adp = math.hypot(dp, self.orifice_transition)
        return rho * 2.0 * dp / (a + math.sqrt(a * a + 4.0 * b * adp))

    def valve_rate(self, x: float, pb: float) -> float:
        """Mass flow (kg/s) into the bellows through the levelling valve at deflection ``x`` and
        absolute bellows pressure ``pb`` (negative: exhausting)."""
        if not self.levelled:
            return 0.0
        fill, exhaust = self._valve_conductances()
        band = self.valve_dead_band
        if abs(x) <= band:
            return 0.0
        u = min(1.0, (abs(x) - band) / self.valve_opening)
        if x < 0.0:
            return fill * u * max(0.0, self.supply_pressure + self.atmospheric_pressure - pb)
        return -exhaust * u * max(0.0, pb - self.atmospheric_pressure)

    # ------------------------------------------------------------------ element API
    def packed(self) -> np.ndarray:
        p0, rho0, n = self.ride_pressure_abs, self.ride_density, self.polytropic_index
        fill, exhaust = self._valve_conductances()
        vr = self.reservoir_volume
        return pack([self.area, self.area_gradient, self.volume, self.atmospheric_pressure, n,
                     p0 / rho0**n, vr, self.pipe_resistance, self.orifice_coefficient,
                     self.orifice_transition**2, fill, exhaust, self.valve_dead_band,
                     1.0 / self.valve_opening, self.supply_pressure + self.atmospheric_pressure,
                     1.0 / vr if vr > 0.0 else 0.0])

    def force(self, x: float, v: float, s: np.ndarray) -> float:
        """Force (N, tension positive): ``-(p_b - p_atm) A(x)``."""
        pb, _ = self.pressures(x, s)
        return float(-(pb - self.atmospheric_pressure) * self.area_at(x))

    def state_rate(self, x: float, v: float, s: np.ndarray) -> np.ndarray:
        """``[m_b', m_r']``: valve inflow minus flow to the reservoir, and that flow."""
        pb, pr = self.pressures(x, s)
        vb = float(self.bellows_volume(x))
        mdot = 0.0
        if self.has_reservoir:
            mdot = self.flow(pb, pr, float(s[0]) / vb, float(s[1]) / self.reservoir_volume)
        return np.array([self.valve_rate(x, pb) - mdot, mdot])

    def initial_state(self, x: float, v: float = 0.0) -> np.ndarray:
        """State of the spring charged to its datasheet pressure/load at ride height and then
        held at ``x`` (valve closed): the gas mass of the ride-height charge,
        ``rho0 (volume + reservoir_volume)``, shared so that bellows and reservoir are in
        pressure equilibrium at ``x``. ``v`` is not used (the gas has no rate-dependent state
        besides the flow)."""
        rho0 = self.ride_density
        total = rho0 * (self.volume + self.reservoir_volume)
        vb = float(self.bellows_volume(x))
        if not vb > 0.0:
            raise InputError(f"deflection {x:g} m leaves no bellows volume")
        vr = self.reservoir_volume
        return np.array([total * vb / (vb + vr), total * vr / (vb + vr)])

    def charged_state(self, x: float, force: float) -> np.ndarray:
        """State at rest at deflection ``x`` that gives the element force ``force`` (N, tension
        positive, so negative), valve closed and reservoir in pressure equilibrium with the
        bellows: the charge a levelling valve leaves at static equilibrium.

        ``p = p_atm - force / A(x)``, both volumes at the density ``rho(p)`` of the polytropic law.
        """
        x = float(x)
        force = float(force)
        if not force < 0.0:
            raise InputError(f"air spring: cannot carry a static force of {force:g} N (tension "
                             "positive): an air spring only pushes (force < 0)")
        area = float(self.area_at(x))
        vb = float(self.bellows_volume(x))
        if not (area > 0.0 and vb > 0.0):
            raise InputError(f"air spring: deflection {x:g} m is outside the spring's geometry")
        rho = float(self.density_of_pressure(self.atmospheric_pressure - force / area))
        return np.array([rho * vb, rho * self.reservoir_volume])

    def params(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for f in fields(self):
            val = getattr(self, f.name)
            if val is not None:
                out[f.name] = float(val)
        return out

    # ------------------------------------------------------------------ linearisation
    def _flow_partials(self, pb: float, pr: float, rho_b: float, rho_r: float
                       ) -> tuple[float, float]:
        """``(d mdot / d dp, d mdot / d rho_m)`` of :meth:`flow`."""
        dp = pb - pr
        rho = 0.5 * (rho_b + rho_r)
        a, bt, dt = self.pipe_resistance, self.orifice_coefficient, self.orifice_transition
        s = math.hypot(dp, dt)
        r = math.sqrt(a * a + 4.0 * bt * rho * s)
        d = a + r
        dr_ddp = 2.0 * bt * rho * (dp / s) / r if r > 0.0 else 0.0
        dr_drho = 2.0 * bt * s / r if r > 0.0 else 0.0
        m_dp = 2.0 * rho / d - 2.0 * rho * dp * dr_ddp / (d * d)
        m_rho = 2.0 * dp / d - 2.0 * rho * dp * dr_drho / (d * d)
        return m_dp, m_rho

    def linearize(self, x: float, v: float = 0.0, s: np.ndarray | None = None
                  ) -> Linearization:
        """Analytic small-signal model about ``(x, s)`` (default ``s``: :meth:`initial_state`).

        ``F_x = n p A^2 / V_b + (p - p_atm) dA/dz`` (the closed form), ``F_s = [-n p A / m_b, 0]``;
        the state part is the flow and valve laws differentiated (derivation in
        ``docs/theory/air-springs.md``). Nothing depends on ``v``.
        """
        x = float(x)
        s = self.initial_state(x) if s is None else np.asarray(s, dtype=float)
        mb, mr = float(s[0]), float(s[1])
        n, pa = self.polytropic_index, self.atmospheric_pressure
        area = float(self.area_at(x))
        vb = float(self.bellows_volume(x))
        pb, pr = self.pressures(x, s)
        dpb_dx = -n * pb * area / vb
        dpb_dmb = n * pb / mb
        f_x = -dpb_dx * area + (pb - pa) * self.area_gradient
        f_s = np.array([-area * dpb_dmb, 0.0])
        m_x = m_b = m_r = 0.0
        if self.has_reservoir:
            vr = self.reservoir_volume
            rho_b, rho_r = mb / vb, mr / vr
            m_dp, m_rho = self._flow_partials(pb, pr, rho_b, rho_r)
            m_x = m_dp * dpb_dx + m_rho * 0.5 * (-rho_b * area / vb)
            m_b = m_dp * dpb_dmb + m_rho * 0.5 / vb
            m_r = -m_dp * n * pr / mr + m_rho * 0.5 / vr
        w_x = w_b = 0.0
        if self.levelled and abs(x) > self.valve_dead_band:
            fill, exhaust = self._valve_conductances()
            excess = abs(x) - self.valve_dead_band
            u = min(1.0, excess / self.valve_opening)
            du = (1.0 / self.valve_opening) if excess < self.valve_opening else 0.0
            if x < 0.0:
                dpv = self.supply_pressure + pa - pb
                if dpv > 0.0:  # u(x) = (-x - band) / opening
                    w_x = fill * (-du * dpv - u * dpb_dx)
                    w_b = -fill * u * dpb_dmb
            else:
                dpv = pb - pa
                if dpv > 0.0:
                    w_x = -exhaust * (du * dpv + u * dpb_dx)
                    w_b = -exhaust * u * dpb_dmb
        s_x = np.array([w_x - m_x, m_x])
        s_s = np.array([[w_b - m_b, -m_r], [m_b, m_r]])
        return Linearization(float(f_x), 0.0, f_s, s_x, np.zeros(2), s_s)

    def time_constant(self, v_max: float = V_MAX) -> float:
        """Lower bound (s) of the relaxation time of the gas states over the operating envelope
        (:data:`ENVELOPE_PRESSURE`; rate independent, so ``v_max`` is not used).

        The state Jacobian's spectral radius is at most its largest row sum,
        ``|dm'/dm_b| + |dm'/dm_r| + |d(valve)/dm_b|``, bounded term by term at the densest gas, the
        smallest bellows volume and zero pressure difference (where the regularised orifice
        conducts most): ``inf`` without reservoir and valve.
        """
        if not (self.has_reservoir or self.levelled):
            return math.inf
        n, p0, rho0 = self.polytropic_index, self.ride_pressure_abs, self.ride_density
        pa = self.atmospheric_pressure
        rho_hi = rho0 * ENVELOPE_PRESSURE ** (1.0 / n)
        rho_lo = rho0 * (pa / p0) ** (1.0 / n)
        vb_min = float(self.bellows_volume(-0.5 * self.gas_height))
        p_over_m = n * p0 * (rho_hi / rho0) ** (n - 1.0) / rho0  # n p / rho at rho_hi
        lam = 0.0
        if self.has_reservoir:
            vr = self.reservoir_volume
            a, bt, dt = self.pipe_resistance, self.orifice_coefficient, self.orifice_transition
            g0 = 2.0 * rho_hi / (a + math.sqrt(a * a + 4.0 * bt * rho_hi * dt))
            dp_max = ENVELOPE_PRESSURE * p0 - pa
            q_max = 2.0 * dp_max / (a + math.sqrt(a * a + 4.0 * bt * rho_lo * dp_max))
            lam += g0 * p_over_m * (1.0 / vb_min + 1.0 / vr) + q_max * 0.5 * (1.0 / vb_min
                                                                              + 1.0 / vr)
        if self.levelled:
            lam += max(self._valve_conductances()) * p_over_m / vb_min
        return 1.0 / lam

    def is_linear(self) -> bool:
        return False

    # ------------------------------------------------------------------ closed forms
    def closed_form_stiffness(self, frequency: float, x: float = 0.0) -> complex:
        """Complex dynamic stiffness ``K(iw)`` (N/m) at ``frequency`` Hz for small motions about
        rest at ``x`` (valve closed), from the linearised equations in closed form:

        ``K = (p - p_atm) dA/dz + k_0 + dk iw / (iw + w_c)``, ``k_b = n p A^2 / V_b``,
        ``k_0 = n p A^2 / (V_b + V_r)``, ``dk = k_b - k_0``, ``w_c = G (n p / rho) (1/V_b +
        1/V_r)``, ``G = 2 rho / (a + sqrt(a^2 + 4 b rho dp_t))`` the flow conductance
        ``dm'/d(dp)`` at zero pressure difference. Without a reservoir ``K = k_b + (p - p_atm)
        dA/dz``. ``Re K`` is the stiffness, ``Im K / w`` the damping (derivation in
        ``docs/theory/air-springs.md``).
        """
        s = self.initial_state(float(x))
        pb, _ = self.pressures(float(x), s)
        area = float(self.area_at(x))
        vb = float(self.bellows_volume(x))
        n = self.polytropic_index
        k_area = (pb - self.atmospheric_pressure) * self.area_gradient
        k_b = n * pb * area * area / vb
        if not self.has_reservoir:
            return complex(k_b + k_area, 0.0)
        vr = self.reservoir_volume
        rho = float(s[0]) / vb
        a, bt = self.pipe_resistance, self.orifice_coefficient
        g = 2.0 * rho / (a + math.sqrt(a * a + 4.0 * bt * rho * self.orifice_transition))
        w_c = g * n * pb / rho * (1.0 / vb + 1.0 / vr)
        k_0 = n * pb * area * area / (vb + vr)
        iw = 1j * 2.0 * math.pi * float(frequency)
        return k_area + k_0 + (k_b - k_0) * iw / (iw + w_c)

    def relaxation_rate(self, x: float = 0.0) -> float:
        """``w_c`` (rad/s) of :meth:`closed_form_stiffness` (``inf`` without a reservoir: the
        bellows alone)."""
        if not self.has_reservoir:
            return math.inf
        s = self.initial_state(float(x))
        pb, _ = self.pressures(float(x), s)
        vb = float(self.bellows_volume(x))
        rho = float(s[0]) / vb
        a, bt = self.pipe_resistance, self.orifice_coefficient
        g = 2.0 * rho / (a + math.sqrt(a * a + 4.0 * bt * rho * self.orifice_transition))
        return g * self.polytropic_index * pb / rho * (1.0 / vb + 1.0 / self.reservoir_volume)

    def stiffness_damping(self, x: float, frequency: float = 0.0) -> tuple[float, float]:
        """Equivalent linear ``(k, c)`` about rest at ``x`` at ``frequency`` Hz.

        For ``frequency > 0`` from :meth:`linearize` (as every element); at 0 Hz the gas mass is
        conserved and the state matrix singular, so the limit is taken from
        :meth:`closed_form_stiffness` (valve closed): ``k_0`` and ``c = dk / w_c``.
        """
        if frequency > 0.0:
            return super().stiffness_damping(x, frequency)
        k = self.closed_form_stiffness(0.0, x).real
        if not self.has_reservoir:
            return float(k), 0.0
        s = self.initial_state(float(x))
        pb, _ = self.pressures(float(x), s)
        area = float(self.area_at(x))
        vb = float(self.bellows_volume(x))
        n = self.polytropic_index
        dk = n * pb * area**2 / vb - n * pb * area**2 / (vb + self.reservoir_volume)
        return float(k), float(dk / self.relaxation_rate(x))


#: Representative rear-axle air spring of a truck or semitrailer, one spring (trailing-arm
#: suspension, two springs per axle): the effective area and ride-height pressure of the worked
#: trailing-arm example of Firestone's *Airide Design Guide* (1T15M-6 sleeve at 13 in: 7,045 lbf
#: at 100 psig, operated at 90 psig), volume and area gradient assumed; docs/theory/air-springs.md.
DEFAULT_AIR_SPRING = AirSpring(area=0.04545, volume=0.020, pressure=6.2e5, area_gradient=0.03,
                               polytropic_index=1.4)


def _sample(rng: np.random.Generator, sp: Any) -> tuple[float, float, np.ndarray]:
    """Operating points inside the envelope: deflection within a third of the gas-column height,
    bellows pressure 0.5-2 times the ride-height one (above atmospheric), a reservoir pressure
    near it (a fifth of the points within 1 Pa of it, where the orifice law is regularised)."""
    x = rng.uniform(-1.0, 1.0) * sp.gas_height / 3.0
    v = rng.uniform(-V_MAX, V_MAX)
    p0, pa = sp.ride_pressure_abs, sp.atmospheric_pressure
    lo = max(0.5, 1.05 * pa / p0)
    pb = p0 * rng.uniform(lo, 2.0)
    if rng.uniform() < 0.2:
        pr = pb + rng.uniform(-1.0, 1.0)
    else:
        pr = min(max(pb * (1.0 + rng.uniform(-0.3, 0.3)), 1.05 * pa), 2.5 * p0)
    mb = float(sp.density_of_pressure(pb)) * float(sp.bellows_volume(x))
    mr = float(sp.density_of_pressure(pr)) * sp.reservoir_volume
    return x, v, np.array([mb, mr])


def _examples() -> list[AirSpring]:
    return [
        DEFAULT_AIR_SPRING,
        AirSpring(area=0.065, volume=0.030, load=3.3e4, area_gradient=-0.02,
                  polytropic_index=1.3, reservoir_volume=0.025, orifice_diameter=0.012),
        AirSpring(area=0.05, volume=0.025, pressure=5.0e5, area_gradient=0.04,
                  polytropic_index=1.0, reservoir_volume=0.04, pipe_diameter=0.015,
                  pipe_length=1.5, orifice_diameter=0.02, valve_flow=3.0e-3,
                  valve_dead_band=0.005, valve_opening=0.02),
        AirSpring(area=0.04, volume=0.02, pressure=4.0e5, reservoir_volume=0.01,
                  pipe_diameter=0.008, pipe_length=2.0),
    ]


register(registry.ModelSpec(
    "spring", "air", AirSpring, air_spring_kernel_at,
    (Param("area", "m**2", "effective area at ride height"),
     Param("volume", "m**3", "bellows gas volume at ride height"),
     Param("pressure", "Pa", "gauge pressure at ride height (give this or load)"),
     Param("load", "N", "load carried at ride height (give this or pressure)"),
     Param("area_gradient", "m", "dA/dz, change of effective area per metre of compression"),
     Param("polytropic_index", "", "polytropic index n, 1 isothermal .. 1.4 adiabatic"),
     Param("atmospheric_pressure", "Pa", "ambient pressure"),
     Param("temperature", "K", "gas temperature at the ride-height charge"),
     Param("reservoir_volume", "m**3", "auxiliary reservoir volume, 0 = none"),
     Param("orifice_diameter", "m", "orifice between bellows and reservoir, 0 = none"),
     Param("discharge_coefficient", "", "orifice discharge coefficient C_d"),
     Param("pipe_diameter", "m", "inner diameter of the laminar pipe to the reservoir, 0 = none"),
     Param("pipe_length", "m", "length of the pipe to the reservoir, 0 = none"),
     Param("gas_viscosity", "Pa*s", "dynamic viscosity of the gas (pipe flow)"),
     Param("orifice_transition", "Pa",
           "pressure difference below which the orifice law turns from square-root to linear"),
     Param("valve_flow", "kg/s",
           "levelling valve: mass flow fully open at the ride-height charge, 0 = no valve"),
     Param("valve_dead_band", "m", "levelling valve: half-width of the closed band of height"),
     Param("valve_opening", "m", "levelling valve: height error beyond the band to full opening"),
     Param("supply_pressure", "Pa", "levelling valve: gauge pressure of the air supply")),
    SLOTS, "air spring: polytropic gas, effective area, optional reservoir and levelling valve",
    examples=_examples, sample=_sample, lanes=air_spring_lanes_at))

__all__ = [
    "DEFAULT_AIR_SPRING",
    "ENVELOPE_PRESSURE",
    "P_ATM",
    "R_AIR",
    "AirSpring",
    "air_spring_kernel_at",
    "air_spring_lanes_at",
    "gas_stiffness",
]
