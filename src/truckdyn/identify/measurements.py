"""Measurements taken on a driving vehicle: accelerations and suspension deflections over time.

The in-service identification (:mod:`truckdyn.identify.inservice`) and the road reconstruction
(:mod:`truckdyn.identify.road_profile`) read the same :class:`Measurements`: a uniformly sampled
``time`` (s), the travel ``speed`` (m/s, constant within :data:`SPEED_TOLERANCE`), and signals
named like the outputs of the linear state space (:func:`truckdyn.solve.statespace.
output_names`), in SI:

- ``accel:<point>`` vertical acceleration of a named body point (``cg``, ``over_front``,
  ``seat``, ...), m/s^2;
- ``acceleration:<dof>`` acceleration of a coordinate (an axle's heave ``z_front``), m/s^2 or
  rad/s^2;
- ``deflection:<element>`` dynamic deflection of an element (from static, extension positive), m.

Sources: a CSV table with units in the header (:func:`truckdyn.tables.read_table`: ``time [s]``,
``accel:cg [m/s^2]``, ``deflection:front.spring0 [mm]``, optional ``speed [km/h]`` and
``position [m]``; a column mapping ``accel:cg=AccZ_cab`` reads other programs' files), or the
netCDF of a run (``truckdyn simulate --out run.nc``), from which the named signals are taken.
Accelerations include no gravity (a measured signal must have its static 1 g removed).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from truckdyn.errors import InputError
from truckdyn.solve.statespace import LinearSystem
from truckdyn.vehicle.model import VehicleModel

#: relative spread of the speed column (max - min over the mean) accepted as constant
SPEED_TOLERANCE = 0.05
#: relative spread of the time steps accepted as uniform sampling
TIME_TOLERANCE = 1e-4
#: measurable output kinds and their SI units
KINDS = ("accel", "acceleration", "deflection")


@dataclass(frozen=True)
class Measurements:
    """Signals measured on a vehicle at a constant speed (see the module docstring).

    ``time`` (s, uniform), ``signals`` (output name -> SI array of the same length), ``speed``
    (m/s), ``position`` (m, the body CG along the road; None when not measured), ``source``
    (where the data come from) and ``noise`` (stated sensor noise, RMS in SI per signal; empty
    when not stated).
    """

    time: np.ndarray
    signals: Mapping[str, np.ndarray]
    speed: float
    position: np.ndarray | None = None
    source: str = ""
    noise: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=float)
        where = self.source or "measurements"
        if t.ndim != 1 or t.size < 64:
            raise InputError(f"{where}: time: need at least 64 samples, got {t.size}")
        d = np.diff(t)
        dt = (t[-1] - t[0]) / (t.size - 1)
        if not (dt > 0.0) or np.max(np.abs(d - dt)) > TIME_TOLERANCE * dt:
            i = int(np.argmax(np.abs(d - dt))) + 1
            raise InputError(f"{where}: time: not uniformly sampled (row {i}: step "
                             f"{d[i - 1]:g} s, mean step {dt:g} s)")
        if not self.signals:
            raise InputError(f"{where}: no measured signal (expected columns such as "
                             "'accel:cg [m/s^2]' or 'deflection:front.spring0 [mm]')")
        sig = {}
        for k, v in self.signals.items():
            a = np.asarray(v, dtype=float)
            if a.shape != t.shape:
                raise InputError(f"{where}: signal {k!r}: {a.size} samples, time has {t.size}")
            if not np.all(np.isfinite(a)):
                raise InputError(f"{where}: signal {k!r}: not finite at row "
                                 f"{int(np.argmax(~np.isfinite(a))) + 1}")
            sig[str(k)] = a
        u = float(self.speed)
        if not (math.isfinite(u) and u > 0.0):
            raise InputError(f"{where}: speed: must be a positive number (m/s), got {self.speed!r}")
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "signals", sig)
        object.__setattr__(self, "speed", u)
        for k in self.noise:
            if k not in sig:
                raise InputError(f"{where}: noise of {k!r}: not a measured signal (measured: "
                                 f"{', '.join(sig)})")
        object.__setattr__(self, "noise", {str(k): float(v) for k, v in self.noise.items()})

    @property
    def dt(self) -> float:
        """Sampling interval (s)."""
        return float((self.time[-1] - self.time[0]) / (self.time.size - 1))

    @property
    def names(self) -> list[str]:
        return list(self.signals)

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    def cg_position(self) -> np.ndarray:
        """Body CG position along the road (m): measured, or ``speed * (t - t0)``."""
        if self.position is not None:
            return np.asarray(self.position, dtype=float)
        return self.speed * (self.time - self.time[0])


def measurable_outputs(model: VehicleModel | LinearSystem) -> dict[str, str]:
    """Every signal name a measurement of ``model`` may carry, with its SI unit (the names
    depend on the topology only: a nonlinear vehicle is not linearised for them)."""
    rot = {d for d in model.dofs if not d.startswith("z")}
    out = {f"accel:{p}": "m/s^2" for p in model.points}
    out.update({f"acceleration:{d}": "rad/s^2" if d in rot else "m/s^2" for d in model.dofs})
    out.update({f"deflection:{e.name}": "m" for e in model.elements})
    return out


def tire_dofs(model: VehicleModel | LinearSystem) -> list[str]:
    """The coordinates the tyres act on (axle heave, and roll when spatial), in DOF order."""
    g = model.G if isinstance(model, LinearSystem) else model.row_matrix()
    idx = sorted({int(j) for i, e in enumerate(model.elements) if e.role == "tire"
                  for j in np.flatnonzero(g[i])})
    return [model.dofs[j] for j in idx]


def default_outputs(model: VehicleModel | LinearSystem) -> list[str]:
    """The signals taken from a run when none are named: every body point's acceleration
    (``cg`` left out when there are others) and the acceleration of every coordinate the tyres
    act on."""
    names = [f"accel:{p}" for p in model.points if p != "cg" or len(model.points) == 1]
    names += [f"acceleration:{d}" for d in tire_dofs(model)]
    return names


def _check_names(names: Sequence[str], known: Mapping[str, str], where: str) -> None:
    for n in names:
        if n not in known:
            raise InputError(f"{where}: unknown signal {n!r} for this vehicle (known: "
                             f"{', '.join(known)})")


def from_run(ds: object, model: VehicleModel | LinearSystem, outputs: Sequence[str] | None = None,
             source: str = "run") -> Measurements:
    """The signals ``outputs`` (default :func:`default_outputs`) of a simulated run (an
    :class:`xarray.Dataset` of :func:`truckdyn.solve.simulate.simulate`)."""
    import xarray as xr

    assert isinstance(ds, xr.Dataset)
    known = measurable_outputs(model)
    names = list(outputs) if outputs else default_outputs(model)
    _check_names(names, known, source)
    sig = {}
    for n in names:
        kind, _, what = n.partition(":")
        if kind == "accel":
            v = ds[f"accel_{what}"].values
        elif kind == "acceleration":
            v = ds["acceleration"].sel(dof=what).values
        else:
            v = ds["deflection"].sel(element=what).values
        sig[n] = np.asarray(v, dtype=float)
    u = float(ds.attrs.get("speed_m_s", float("nan")))
    pos = np.asarray(ds["position"].values, dtype=float) if "position" in ds else None
    t = np.asarray(ds.time.values, dtype=float)
    if pos is not None and pos.size > 2:
        v = np.diff(pos) / np.diff(t)
        mean = float((pos[-1] - pos[0]) / (t[-1] - t[0]))
        if not mean > 0.0 or (v.max() - v.min()) > SPEED_TOLERANCE * mean:
            raise InputError(f"{source}: the speed varies from {v.min():.3g} to {v.max():.3g} "
                             f"m/s; the identification needs a constant speed (within "
                             f"{SPEED_TOLERANCE:.0%}): cut the record")
        if not math.isfinite(u):
            u = mean
    if not math.isfinite(u):
        raise InputError(f"{source}: the run has no constant speed and no position")
    return Measurements(time=t, signals=sig, speed=u, position=pos, source=source)


def read_measurements(path: str | os.PathLike[str], model: VehicleModel | LinearSystem,
                      columns: str | Mapping[str, str] | None = None,
                      speed: float | None = None, outputs: Sequence[str] | None = None,
                      noise: Mapping[str, float] | None = None) -> Measurements:
    """Read measurements of ``model`` from a CSV with units or a run's netCDF (``.nc``).

    ``columns``: a column mapping (``"time=Zeit,accel:cg=AccZ"``) for files of other programs;
    ``speed`` (m/s) replaces or supplies the speed; ``outputs`` selects signals (a run: which to
    take, default :func:`default_outputs`; a CSV: its columns, default all measured ones);
    ``noise``: stated sensor noise RMS per signal (SI).
    """
    from truckdyn.tables import ColumnSpec, parse_column_mapping, read_table

    p = Path(path)
    known = measurable_outputs(model)
    if p.suffix.lower() == ".nc":
        from truckdyn.solve.export import load_run

        m = from_run(load_run(p), model, outputs, source=str(p))
        u = m.speed if speed is None else float(speed)
        return Measurements(m.time, m.signals, u, m.position, str(p), dict(noise or {}))
    specs = [ColumnSpec("time", "s"), ColumnSpec("speed", "m/s", required=False),
             ColumnSpec("position", "m", required=False)]
    specs += [ColumnSpec(n, u.replace("^", "**"), required=False) for n, u in known.items()]
    mapping = parse_column_mapping(columns, [s.name for s in specs])
    tab = read_table(p, specs, mapping=mapping, min_rows=64)
    names = [n for n in tab if n in known]
    if outputs:
        _check_names(outputs, known, str(p))
        missing = [n for n in outputs if n not in tab]
        if missing:
            raise InputError(f"{p}: no column {missing[0]!r}")
        names = list(outputs)
    u = speed
    if u is None:
        if "speed" not in tab:
            raise InputError(f"{p}: no 'speed' column; give the speed (--speed)")
        sp = tab["speed"]
        mean = float(np.mean(sp))
        if not mean > 0.0:
            raise InputError(f"{p}, column 'speed': mean speed {mean:g} m/s is not positive")
        if (sp.max() - sp.min()) > SPEED_TOLERANCE * mean:
            raise InputError(f"{p}, column 'speed': varies from {sp.min():g} to {sp.max():g} "
                             f"m/s; the identification needs a constant speed (within "
                             f"{SPEED_TOLERANCE:.0%}): cut the record")
        u = mean
    return Measurements(time=tab["time"], signals={n: tab[n] for n in names}, speed=float(u),
                        position=tab.get("position"), source=str(p), noise=dict(noise or {}))


def write_measurements(path: str | os.PathLike[str], meas: Measurements,
                       model: VehicleModel | LinearSystem) -> Path:
    """Write measurements as a CSV with SI units (``time``, ``speed`` and every signal)."""
    from truckdyn.tables import write_table

    known = measurable_outputs(model)
    cols: dict[str, np.ndarray] = {"time": meas.time,
                                   "speed": np.full(meas.time.size, meas.speed)}
    units = {"time": "s", "speed": "m/s"}
    for n, v in meas.signals.items():
        cols[n] = v
        units[n] = known[n]
    return write_table(path, cols, units)


__all__ = ["KINDS", "Measurements", "default_outputs", "from_run", "measurable_outputs",
           "read_measurements", "tire_dofs", "write_measurements"]
