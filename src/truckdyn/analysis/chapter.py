"""The chapter's study: nonlinear versus linearised trucks on ISO 8608 roads, and run evaluation.

Yang, Chen & Li, *Dynamics of Vehicle-Road Coupled System* (Springer 2015), ch. 2, compare the
response of a two-axle and a three-axle (balanced tandem) truck with nonlinear suspension
(hysteretic leaf springs, Besinger dampers) against the linearised vehicle on random roads, and
report that the nonlinear suspension improves ride comfort and lowers the dynamic tyre forces.
:func:`chapter_study` repeats that comparison over road classes, speeds and load states; both
versions of a vehicle drive over the *same* road realisation (common random numbers), so their
difference is the model's and not the road's.

:func:`evaluate_run` turns one run (:func:`truckdyn.solve.simulate.simulate`) into the study's
metrics, all computed by :mod:`truckdyn.metrics` over the record after a start interval ``skip``
(:func:`default_skip`). This is the one definition of the run metrics: ``truckdyn simulate
--json`` (:func:`truckdyn.solve.summary.run_metrics`), the studies, the reports and the
frequency domain (:func:`truckdyn.solve.frequency.response_metrics`, stationary: no skip) use
it:

* ride: RMS and ISO 2631-1 Wk-weighted a_w (with VDV, MTVV, crest factor) of the vertical body
  acceleration at the CG and, with a seat, at the seat; the Annex C comfort category (of the
  seat, else of the body CG);
* exposure: Directive 2002/44/EC A(8) and daily VDV for ``exposure_hours`` a day at this a_w
  (vertical axis only, k_z = 1, the run taken as representative of the whole exposure);
* per axle (the sum of its tyres): DLC = std(F)/F_static (Sweatman 1983), the fourth-power
  dynamic load stress factor E[(F/F_s)^4] from the record and its Gaussian estimate
  1 + 6 DLC^2 + 3 DLC^4 (Eisenmann 1975), peak F/F_s, the fraction of the time any tyre of the
  axle is off the ground, and the RMS and peak suspension travel (deflection from static of
  the axle's springs, or of its dampers when it has none, pooled over them: the RMS over time
  and springs);
* per axle group (a balance-beam tandem of the vehicle file, or two adjacent axles less than
  2 m apart): the load sharing coefficients and the spread of the instantaneous shares
  (:func:`truckdyn.metrics.load_sharing`).

Units: SI throughout (m/s^2, m, N, s); the results table has a ``name [unit]`` header.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from truckdyn.errors import InputError
from truckdyn.files import check_output_dir, write_text
from truckdyn.metrics import (
    DailyExposure,
    LoadSharing,
    RideMetrics,
    RoadFriendliness,
    Workspace,
    daily_exposure,
    load_sharing,
    ride_metrics,
    road_friendliness,
    workspace,
)
from truckdyn.solve.record import is_run_data
from truckdyn.solve.stability import stable_step
from truckdyn.units import to_si

if TYPE_CHECKING:  # imported where used: a run's metrics need neither (truckdyn simulate --json)
    import pandas as pd
    import xarray as xr

#: the vehicles of the chapter: a two-axle truck (with a driver seat) and a three-axle truck
#: with a balanced (walking-beam) rear tandem
CHAPTER_VEHICLES: tuple[str, ...] = ("two-axle-planar-seat", "three-axle-balanced-planar")
#: name of the results table written by :func:`chapter_study` in ``out_dir``
RESULTS_FILE = "chapter_results.csv"
#: name of the study's parameter file in ``out_dir``
PARAMS_FILE = "chapter_study.json"
#: default start interval left out of every metric (s), at most half the record
DEFAULT_SKIP = 3.0
#: adjacent axles closer than this (m) form an axle group when the vehicle file has none
TANDEM_SPREAD = 2.0
#: default daily exposure for the 2002/44/EC verdict (h)
EXPOSURE_HOURS = 8.0

# ------------------------------------------------------------------ results table columns
#: SI unit of each column of the results table ("" dimensionless, None for text)
_META_COLUMNS: dict[str, str | None] = {
    "vehicle": None, "model": None, "laden": "", "road_class": None, "gd_n0": "m^3",
    "seed": "", "speed": "m/s", "duration": "s", "skip": "s", "dt": "s", "axles": None,
    "run_file": None,
}
_RUN_COLUMNS: dict[str, str | None] = {
    "body_accel_rms": "m/s^2", "body_aw": "m/s^2", "body_vdv": "m/s^1.75",
    "pitch_accel_rms": "rad/s^2", "roll_accel_rms": "rad/s^2",
    "seat_accel_rms": "m/s^2", "seat_aw": "m/s^2", "seat_vdv": "m/s^1.75",
    "seat_mtvv": "m/s^2", "seat_crest_factor": "", "comfort": None, "comfort_of": None,
    "a8": "m/s^2", "a8_verdict": None, "daily_vdv": "m/s^1.75",
    "daf": "", "structure_max_displacement": "m",
}
_AXLE_COLUMNS: dict[str, str] = {
    "static_load": "N", "dlc": "", "dlsf": "", "dlsf_gaussian": "", "peak": "",
    "liftoff": "", "travel_rms": "m", "travel_peak": "m", "lsc": "", "share_std": "",
}
_TEXT_COLUMNS = {k for k, u in {**_META_COLUMNS, **_RUN_COLUMNS}.items() if u is None}


def column_unit(name: str) -> str | None:
    """SI unit of a results-table column (``""`` dimensionless, None for a text column)."""
    if name in _META_COLUMNS:
        return _META_COLUMNS[name]
    if name in _RUN_COLUMNS:
        return _RUN_COLUMNS[name]
    base = name.split(":", 1)[0]
    if ":" in name and base in _AXLE_COLUMNS:
        return _AXLE_COLUMNS[base]
    return ""


# ------------------------------------------------------------------ describing a run
def check_run(ds: Any, where: str = "run") -> xr.Dataset:
    """``ds`` if it is a truckdyn run dataset, else :class:`InputError` naming ``where``."""
    if not is_run_data(ds) or ds.attrs.get("truckdyn_kind") != "run":
        raise InputError(f"{where}: not a truckdyn run result (attribute truckdyn_kind != 'run')")
    for v in ("tire_force", "accel_cg", "deflection"):
        if v not in ds:
            raise InputError(f"{where}: run result without the variable '{v}'")
    # the JSON attributes the evaluation and the report read, by their shape (a file edited by
    # hand gave TypeError / AttributeError tracebacks)
    for key, kind, item in (("axles", list, str), ("static_loads_N", dict, (int, float)),
                            ("control", list, dict), ("linearization", dict, None),
                            ("vehicle_config", dict, None), ("road", dict, None)):
        if key not in ds.attrs:
            continue
        raw = ds.attrs[key]
        try:
            val = json.loads(raw) if isinstance(raw, str) else raw
        except (ValueError, RecursionError):
            val = None
        bad = not isinstance(val, kind)
        if not bad and item is not None:
            vals = val.values() if isinstance(val, dict) else val
            bad = any(not isinstance(x, item) or isinstance(x, bool) for x in vals)
        if bad:
            what = kind.__name__ + ("" if item is None else
                                    " of " + getattr(item, "__name__", "numbers"))
            raise InputError(f"{where}: attribute '{key}' is not what a truckdyn run records "
                             f"(a {what}); the file was edited?")
    return ds


def _json_attr(ds: xr.Dataset, key: str, default: Any) -> Any:
    raw = ds.attrs.get(key)
    if raw is None:
        return default
    try:
        return json.loads(raw) if isinstance(raw, str) else raw
    except json.JSONDecodeError:
        return default


def vehicle_config(ds: xr.Dataset) -> dict[str, Any]:
    """The vehicle's TOML content recorded in the run (``{}`` when absent)."""
    cfg = _json_attr(ds, "vehicle_config", {})
    return cfg if isinstance(cfg, dict) else {}


def road_meta(ds: xr.Dataset) -> dict[str, Any]:
    """The road's metadata recorded in the run (class, Gd(n0), seed, ...; ``{}`` when absent)."""
    m = _json_attr(ds, "road", {})
    return m if isinstance(m, dict) else {}


def run_kind(ds: xr.Dataset) -> str:
    """``"linear"`` or ``"nonlinear"``: the run's ``model_kind`` attribute when present, else
    ``"linear"`` for a linearised vehicle (name ending "(linearised)") or one whose components
    are all linear, else ``"nonlinear"``."""
    kind = ds.attrs.get("model_kind")
    if kind in ("linear", "nonlinear"):
        return str(kind)
    name = str(ds.attrs.get("vehicle", ""))
    if name.endswith("(linearised)"):
        return "linear"
    from truckdyn.components.registry import parse_component
    from truckdyn.errors import InputError

    cfg = vehicle_config(ds)
    for comp in _iter_components(cfg):
        try:
            if not parse_component(comp).is_linear():
                return "nonlinear"
        except InputError:
            return "nonlinear"  # not readable as a component: do not call it linear
    return "linear"


def _iter_components(obj: Any) -> Iterable[dict[str, Any]]:
    if isinstance(obj, dict):
        if "model" in obj:
            yield obj
        for v in obj.values():
            yield from _iter_components(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _iter_components(v)


def base_vehicle(ds: xr.Dataset) -> str:
    """The vehicle's name without the linearisation mark."""
    b = ds.attrs.get("base_vehicle")
    if b:
        return str(b)
    name = str(ds.attrs.get("vehicle", "vehicle"))
    return name.removesuffix(" (linearised)")


def axle_groups(ds: xr.Dataset) -> list[tuple[str, list[str], str]]:
    """Axle groups of the run's vehicle as ``(name, axles, kind)``.

    The vehicle file's ``[[groups]]`` (e.g. ``balance_beam``) when it has any; otherwise runs
    of adjacent axles less than :data:`TANDEM_SPREAD` apart (kind ``"independent"``).
    """
    axles = list(_json_attr(ds, "axles", []))
    cfg = vehicle_config(ds)
    out: list[tuple[str, list[str], str]] = []
    for g in cfg.get("groups", []) or []:
        members = [a for a in g.get("axles", []) if a in axles]
        if len(members) >= 2:
            out.append((str(g.get("name", "+".join(members))), members,
                        str(g.get("type", "group"))))
    if out:
        return out
    xs = {str(a.get("name")): a.get("x") for a in cfg.get("axles", []) or []
          if isinstance(a, dict)}
    pos = [(float(xs[a]), a) for a in axles if isinstance(xs.get(a), (int, float))]
    pos.sort(reverse=True)
    run: list[str] = []
    last = None
    for x, a in pos:
        if last is not None and abs(last - x) < TANDEM_SPREAD:
            run.append(a)
        else:
            if len(run) >= 2:
                out.append(("+".join(run), run, "independent"))
            run = [a]
        last = x
    if len(run) >= 2:
        out.append(("+".join(run), run, "independent"))
    return out


# ------------------------------------------------------------------ evaluating a run
@dataclass(frozen=True)
class AxleEvaluation:
    """Road friendliness and working space of one axle (tyre forces summed over its wheels)."""

    road: RoadFriendliness
    travel: Workspace


@dataclass(frozen=True)
class RunEvaluation:
    """The study's metrics of one run (see the module docstring); SI units.

    ``body`` / ``seat``: ISO 2631-1 Wk evaluations of the vertical acceleration at the body CG
    and at the seat (None when absent or zero); ``exposure``: 2002/44/EC daily exposure at the
    governing a_w (seat, else body) for ``exposure_hours``; ``axles``: per axle; ``sharing``:
    per axle group ``(axles, kind, LoadSharing)``.
    """

    vehicle: str
    model: str
    laden: bool
    road_class: str
    gd_n0: float
    seed: int
    speed: float
    duration: float
    skip: float
    dt: float
    body_accel_rms: float
    pitch_accel_rms: float | None
    roll_accel_rms: float | None
    seat_accel_rms: float | None
    body: RideMetrics | None
    seat: RideMetrics | None
    exposure: DailyExposure | None
    exposure_hours: float
    axles: dict[str, AxleEvaluation]
    sharing: dict[str, tuple[list[str], str, LoadSharing]] = field(default_factory=dict)
    #: ISO 2631-1 Wk evaluations at the CGs of the towed units (``cg_<unit>``)
    points: dict[str, RideMetrics | None] = field(default_factory=dict)
    #: per coupling (``<unit>.kingpin``): static load and RMS and extremes of the dynamic part
    couplings: dict[str, dict[str, float]] = field(default_factory=dict)
    #: the structures' response (see :func:`structure_metrics`), None without structures
    structure: dict[str, Any] | None = None

    @property
    def comfort_of(self) -> str:
        """Which point governs the comfort verdict: ``"seat"``, ``"body CG"`` or ``""``."""
        if self.seat is not None:
            return "seat"
        return "body CG" if self.body is not None else ""

    @property
    def comfort(self) -> str:
        """ISO 2631-1 Annex C category of the governing a_w (``""`` when none)."""
        m = self.seat if self.seat is not None else self.body
        return m.comfort if m is not None else ""

    def row(self) -> dict[str, Any]:
        """One flat row of the results table (see :func:`column_unit` for the units)."""
        nan = float("nan")

        def opt(v: float | None) -> float:
            return nan if v is None else float(v)

        r: dict[str, Any] = {
            "vehicle": self.vehicle, "model": self.model, "laden": bool(self.laden),
            "road_class": self.road_class, "gd_n0": self.gd_n0, "seed": int(self.seed),
            "speed": self.speed, "duration": self.duration, "skip": self.skip, "dt": self.dt,
            "axles": ",".join(self.axles), "body_accel_rms": self.body_accel_rms,
            "body_aw": opt(self.body.a_w if self.body else None),
            "body_vdv": opt(self.body.vdv if self.body else None),
            "pitch_accel_rms": opt(self.pitch_accel_rms),
            "roll_accel_rms": opt(self.roll_accel_rms),
            "seat_accel_rms": opt(self.seat_accel_rms),
            "seat_aw": opt(self.seat.a_w if self.seat else None),
            "seat_vdv": opt(self.seat.vdv if self.seat else None),
            "seat_mtvv": opt(self.seat.mtvv if self.seat else None),
            "seat_crest_factor": opt(self.seat.crest_factor if self.seat else None),
            "comfort": self.comfort, "comfort_of": self.comfort_of,
            "a8": opt(self.exposure.a8 if self.exposure else None),
            "a8_verdict": self.exposure.verdict("a8") if self.exposure else "",
            "daily_vdv": opt(self.exposure.vdv if self.exposure else None),
        }
        for a, ev in self.axles.items():
            r[f"static_load:{a}"] = ev.road.static
            r[f"dlc:{a}"] = ev.road.dlc
            r[f"dlsf:{a}"] = ev.road.dlsf
            r[f"dlsf_gaussian:{a}"] = ev.road.dlsf_gaussian
            r[f"peak:{a}"] = ev.road.peak
            r[f"liftoff:{a}"] = ev.road.liftoff_fraction
            r[f"travel_rms:{a}"] = ev.travel.rms
            r[f"travel_peak:{a}"] = ev.travel.peak
        for _g, (members, _kind, ls) in self.sharing.items():
            for a, lsc, sd in zip(members, ls.lsc, ls.instantaneous_std, strict=True):
                r[f"lsc:{a}"] = float(lsc)
                r[f"share_std:{a}"] = float(sd)
        if self.structure is not None:
            r["daf"] = float(self.structure["daf"])
            r["structure_max_displacement"] = float(self.structure["max_displacement_m"])
        return r


def axle_suspension(elem_axle: np.ndarray, elem_role: np.ndarray, axle: str) -> np.ndarray:
    """Indices of the elements whose deflection is an axle's suspension travel: its springs,
    or its dampers when it has no spring (a run's ``element_axle`` and ``element_role``)."""
    springs = (elem_axle == axle) & (elem_role == "spring")
    if not springs.any():
        springs = (elem_axle == axle) & (elem_role == "damper")
    return np.flatnonzero(springs)


def default_skip(duration: float) -> float:
    """:data:`DEFAULT_SKIP` seconds, at most half of a record of ``duration`` s.

    The start interval covers the road's fade-in and the start transient of the vehicle and of
    the weighting filters (whose step response decays within about 5 s, docs/theory/metrics.md).
    """
    return min(DEFAULT_SKIP, 0.5 * duration)


def _ride(a: np.ndarray, fs: float, skip: float) -> RideMetrics | None:
    try:
        return ride_metrics(a, fs, "Wk", axis="z", skip=skip)
    except InputError:  # zero signal (smooth road) or a sample rate below the Wk band
        return None


def evaluate_run(ds: xr.Dataset, skip: float | None = None,
                 exposure_hours: float = EXPOSURE_HOURS, where: str = "run") -> RunEvaluation:
    """Evaluate one run dataset (see the module docstring); ``skip`` in s (default
    :func:`default_skip`), ``exposure_hours`` the daily exposure of the 2002/44/EC verdict."""
    check_run(ds, where)
    t = np.asarray(ds["time"].values, dtype=float)
    if t.size < 4:
        raise InputError(f"{where}: a run of {t.size} samples is too short to evaluate")
    dt_out = float(ds.attrs.get("output_dt_s", t[1] - t[0]))
    fs = 1.0 / dt_out
    duration = float(t[-1] - t[0]) + dt_out
    skip_s = default_skip(duration) if skip is None else to_si(
        skip, "s", f"{where}: skip", finite=True, nonnegative=True)
    if not skip_s < duration - 2 * dt_out:
        raise InputError(f"{where}: skip = {skip_s:g} s leaves nothing of the "
                         f"{duration:g} s record")
    n0 = round(skip_s * fs)
    tail = slice(n0, None)

    acc_cg = np.asarray(ds["accel_cg"].values, dtype=float)
    body = _ride(acc_cg, fs, skip_s)
    dofs = [str(d) for d in ds["dof"].values]
    acc = np.asarray(ds["acceleration"].values, dtype=float)

    def rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.square(a[tail]))))

    pitch = rms(acc[:, dofs.index("theta")]) if "theta" in dofs else None
    roll = rms(acc[:, dofs.index("phi")]) if "phi" in dofs else None
    seat = seat_rms = None
    if "accel_seat" in ds:
        a_seat = np.asarray(ds["accel_seat"].values, dtype=float)
        seat = _ride(a_seat, fs, skip_s)
        seat_rms = rms(a_seat)
    gov = seat if seat is not None else body
    exposure = None
    if gov is not None:
        exposure = daily_exposure(gov.a_w, gov.duration, exposure_hours, vdv=gov.vdv)

    axles_names = [str(a) for a in _json_attr(ds, "axles", [])]
    static = {str(k): float(v) for k, v in _json_attr(ds, "static_loads_N", {}).items()}
    tire_axle = np.asarray(ds["tire_axle"].values).astype(str)
    elem_axle = np.asarray(ds["element_axle"].values).astype(str)
    elem_role = np.asarray(ds["element_role"].values).astype(str)
    tf = np.asarray(ds["tire_force"].values, dtype=float)
    defl = np.asarray(ds["deflection"].values, dtype=float)
    axles: dict[str, AxleEvaluation] = {}
    axle_force: dict[str, np.ndarray] = {}
    # every axle's suspension columns of the deflections in one pass (by take: C-ordered,
    # raveled below without a copy), each axle's a slice of them
    springs_of = {a: axle_suspension(elem_axle, elem_role, a) for a in axles_names}
    spring_cols = np.concatenate([springs_of[a] for a in axles_names] or [np.zeros(0, int)])
    spring_defl = np.take(defl[tail], spring_cols, axis=1)
    first_col = np.cumsum([0] + [springs_of[a].size for a in axles_names])
    for ia, a in enumerate(axles_names):
        sel = np.flatnonzero(tire_axle == a)
        if not sel.size:
            continue
        # the axle's columns once (indexing gives a Fortran-ordered copy, whose short rows
        # numpy sums fast)
        tfa = tf[tail][:, sel]
        f = tfa.sum(axis=1)
        axle_force[a] = f
        fr = road_friendliness(f, static.get(a))
        # lift-off: the fraction of the time any tyre of the axle is off the ground
        fr = replace(fr, liftoff_fraction=float(np.mean(np.any(tfa <= 0.0, axis=1))))
        # suspension travel pooled over the axle's springs (left and right of a spatial
        # model), time by time
        travel = workspace(spring_defl[:, first_col[ia]:first_col[ia + 1]].ravel()) \
            if springs_of[a].size else workspace(np.zeros(2))
        axles[a] = AxleEvaluation(road=fr, travel=travel)
    sharing: dict[str, tuple[list[str], str, LoadSharing]] = {}
    for name, members, kind in axle_groups(ds):
        if all(m in axle_force for m in members):
            sharing[name] = (members, kind,
                             load_sharing(np.vstack([axle_force[m] for m in members])))
    points = {str(v)[len("accel_"):]: _ride(np.asarray(ds[v].values, dtype=float), fs, skip_s)
              for v in ds.data_vars if str(v).startswith("accel_cg_")}
    couplings: dict[str, dict[str, float]] = {}
    if "coupling_force" in ds:
        cf = np.asarray(ds["coupling_force"].values, dtype=float)[tail]
        stat = {str(k): float(v) for k, v in _json_attr(ds, "coupling_loads_N", {}).items()}
        for j, name in enumerate(str(c) for c in ds["coupling"].values):
            dyn = cf[:, j] - stat.get(name, float(np.mean(cf[:, j])))
            couplings[name] = {"static_N": stat.get(name, float("nan")),
                               "dynamic_rms_N": float(np.sqrt(np.mean(dyn**2))),
                               "min_N": float(cf[:, j].min()), "max_N": float(cf[:, j].max())}
    rm = road_meta(ds)
    return RunEvaluation(
        vehicle=base_vehicle(ds), model=run_kind(ds), laden=bool(int(ds.attrs.get("laden", 0))),
        road_class=str(rm.get("class", "")), gd_n0=float(rm.get("gd_n0", float("nan"))),
        seed=int(ds.attrs.get("seed", rm.get("seed", -1))),
        speed=float(ds.attrs.get("speed_m_s", float("nan"))), duration=duration, skip=skip_s,
        dt=float(ds.attrs.get("dt_s", float("nan"))), body_accel_rms=rms(acc_cg),
        pitch_accel_rms=pitch, roll_accel_rms=roll, seat_accel_rms=seat_rms, body=body,
        seat=seat, exposure=exposure, exposure_hours=float(exposure_hours), axles=axles,
        sharing=sharing, points=points, couplings=couplings, structure=structure_metrics(ds))


def structure_metrics(ds: xr.Dataset) -> dict[str, Any] | None:
    """The structures' response in a run (None without structures), over the whole record (the
    crossing is the event; no settling interval):

    * ``max_displacement_m``: the largest downward deflection at any station, as a positive
      number (m);
    * ``midspan_displacement_min_m``: per span, the most negative mid-span deflection (m, signed,
      upward positive);
    * ``daf``: the dynamic amplification factor, the largest downward mid-span deflection over
      the largest downward mid-span deflection of the same vehicle crawling over the structure
      at quasi-static speed (its static tyre loads at its positions, the modal static solution:
      ``structure_quasi_static_midspan``);
    * ``max_bending_moment_Nm`` (beams) and ``max_strain`` (pavements): the largest magnitudes.
    """
    if "structure_displacement" not in ds:
        return None
    w = np.asarray(ds["structure_displacement"].values, dtype=float)
    mids = np.asarray(ds["span_station"].values, dtype=int)
    wm = w[:, mids]
    out: dict[str, Any] = {"max_displacement_m": float(max(0.0, -w.min())),
                           "midspan_displacement_min_m": [float(v) for v in wm.min(axis=0)]}
    qs = np.asarray(ds["structure_quasi_static_midspan"].values, dtype=float)
    ref = -qs.min()
    out["daf"] = float(-wm.min() / ref) if ref > 0 else float("nan")
    out["quasi_static_midspan_min_m"] = [float(v) for v in qs.min(axis=0)]
    for key, var in (("max_bending_moment_Nm", "structure_bending_moment"),
                     ("max_strain", "structure_strain")):
        if var in ds:
            out[key] = float(np.nanmax(np.abs(np.asarray(ds[var].values, dtype=float))))
    return out


# ------------------------------------------------------------------ nonlinear versus linear
#: what makes a nonlinear and a linear run a pair: the same vehicle, load state, road (class and
#: seed: the same realisation) and speed
PAIR_KEYS = ("vehicle", "laden", "road_class", "speed", "seed")


def pair_runs(df: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The nonlinear and the linear rows of a results table that form pairs (:data:`PAIR_KEYS`,
    the speed to 1e-6 m/s), each indexed by those keys, in the same order (the one definition
    of the pairing, used by the report and the demo)."""
    keys = [k for k in PAIR_KEYS if k in df.columns]
    d = df.assign(speed=df["speed"].astype(float).round(6)) if "speed" in df else df
    nl = d[d["model"] == "nonlinear"].drop_duplicates(keys).set_index(keys)
    li = d[d["model"] == "linear"].drop_duplicates(keys).set_index(keys)
    common = nl.index.intersection(li.index)
    return nl.loc[common], li.loc[common]


# ------------------------------------------------------------------ results table I/O
def write_results(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write a results table: ``.csv`` with ``name [unit]`` headers (SI), or ``.parquet``."""
    from truckdyn.files import atomic_output

    p = Path(path)
    if p.suffix.lower() not in (".parquet", ".csv"):
        raise InputError(f"{p}: unknown results format '{p.suffix}' (use .csv or .parquet)")
    with atomic_output(p) as tmp:
        if p.suffix.lower() == ".parquet":
            df.to_parquet(tmp, index=False)
        else:
            out = df.copy()
            cols = []
            for c in out.columns:
                u = column_unit(str(c))
                cols.append(f"{c} [{u}]" if u else str(c))
            out.columns = cols
            out.to_csv(tmp, index=False, float_format="%.9g")
    return p


#: columns a results table must have
REQUIRED_COLUMNS = ("vehicle", "model", "road_class", "speed")


def read_results(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read a results table written by :func:`write_results` (units converted to SI).

    Errors name the file and the column: a missing required column (vehicle, model,
    road_class, speed), an unknown unit, a non-numeric value in a numeric column.
    """
    import pandas as pd

    from truckdyn.tables import parse_header
    from truckdyn.units import unit_factor

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    try:
        if p.suffix.lower() == ".parquet":
            df = pd.read_parquet(p)
            units = {str(c): column_unit(str(c)) or "" for c in df.columns}
        else:
            raw = pd.read_csv(p, keep_default_na=True)
            names, units = [], {}
            for c in raw.columns:
                name, unit = parse_header(str(c))
                names.append(name)
                units[name] = unit
            raw.columns = names
            df = raw
    except InputError as exc:
        raise InputError(f"{p}: header: {exc}") from None
    except Exception as exc:
        raise InputError(f"{p}: not a readable results table ({exc})") from None
    for c in REQUIRED_COLUMNS:
        if c not in df.columns:
            raise InputError(f"{p}: missing column '{c}' (not a truckdyn results table)")
    for c in df.columns:
        si = column_unit(str(c))
        if c in _TEXT_COLUMNS or si is None:
            # an all-empty text column (no failures) is read as float: make it text first
            df[c] = df[c].astype(object).fillna("").astype(str)
            continue
        if c == "laden":
            df[c] = df[c].astype(str).str.lower().isin(("true", "1", "1.0"))
            continue
        vals = pd.to_numeric(df[c], errors="coerce")
        bad = vals.isna() & df[c].notna() & (df[c].astype(str).str.lower() != "nan")
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0]) + 1
            raise InputError(f"{p}, column '{c}', row {row}: not a number: {df[c].iloc[row - 1]!r}")
        unit = units.get(str(c), "")
        if unit and si:
            try:
                vals = vals * unit_factor(unit, si)
            except InputError as exc:
                raise InputError(f"{p}, column '{c}': {exc}") from None
        df[c] = vals.astype(float)
    if "seed" in df.columns and df["seed"].notna().all():
        df["seed"] = df["seed"].astype(np.int64)
    return df


# ------------------------------------------------------------------ the study
def _progress_fn(progress: Callable[[int, int, str], None] | bool | None
                 ) -> Callable[[int, int, str], None] | None:
    if progress is True:
        def _print(done: int, total: int, label: str) -> None:
            print(f"[{done}/{total}] {label}", file=sys.stderr, flush=True)
        return _print
    if callable(progress):
        return progress
    return None


def _pick(values: Sequence[Any], target: Any, key: Callable[[Any], float]) -> Any:
    return min(values, key=lambda v: abs(key(v) - key(target)))


def chapter_study(vehicles: Sequence[str] = CHAPTER_VEHICLES,
                  classes: Sequence[str] = ("B", "C", "D", "E"),
                  speeds_kmh: Sequence[float] = (20, 40, 60, 80, 100),
                  duration: float = 60.0, seed: int = 1,
                  laden: Sequence[bool] = (True, False),
                  out_dir: str | os.PathLike[str] | None = None,
                  progress: Callable[[int, int, str], None] | bool | None = None, *,
                  models: Sequence[str] = ("nonlinear", "linear"), dt: float = 4e-3,
                  output_dt: float = 4e-3, skip: float | None = None,
                  keep_runs: str | Callable[[dict[str, Any]], bool] = "representative",
                  representative: tuple[str, float] = ("C", 60.0),
                  linearization: tuple[float, float] = (0.01, 1.5)) -> pd.DataFrame:
    """Run the chapter's grid and return one row per run (:meth:`RunEvaluation.row`).

    For every vehicle (built-in name or TOML file) and load state, the nonlinear vehicle and its
    linear equivalent (:meth:`VehicleModel.linearized` with ``linearization = (amplitude m,
    frequency Hz)``) drive ``duration`` s at each speed (km/h) over one road realisation per class
    (``generate_profile(class, seed=seed)``, the same length for every run, so all vehicles,
    models and speeds see the same road; the classes differ only by the scale
    ``sqrt(Gd(n0))`` of the same realisation). Each model integrates with the largest step up to
    ``dt`` that is stable for it (:func:`stable_step`), recording every ``output_dt``.

    ``out_dir``: when given, writes :data:`RESULTS_FILE` (CSV, ``name [unit]`` headers),
    :data:`PARAMS_FILE` (the study's parameters) and run files under ``runs/``: for
    ``keep_runs="representative"`` the runs at the class and speed nearest ``representative``
    (every vehicle, load state and model), ``"all"`` every run, ``"none"`` none, or a callable
    that gets each run's results row (:meth:`RunEvaluation.row`, with ``vehicle`` the base
    name and ``speed`` in m/s, plus ``representative``: whether the run is at the
    representative class and speed) and returns whether to keep that run. ``truckdyn report
    out_dir`` turns the folder into the chapter report. ``progress``: a callable
    ``(done, total, label)`` or True (lines on stderr).

    ``vehicles`` may name built-in vehicles or vehicle TOML files (their components may come
    from identification, e.g. ``truckdyn demo``'s trucks); a file's results are labelled with
    its stem.
    """
    import pandas as pd

    from truckdyn.road.generate import generate_profile
    from truckdyn.road.iso8608 import CLASS_GD
    from truckdyn.solve.export import save_run
    from truckdyn.solve.simulate import FADE_IN, simulate
    from truckdyn.vehicle.library import load_vehicle

    vehicles = [str(v) for v in vehicles]
    classes = [str(c).strip().upper() for c in classes]

    speeds = [3.6 * to_si(v, "m/s", "speeds_kmh", finite=True, positive=True)
              if isinstance(v, str)
              else to_si(v, "km/h", "speeds_kmh", finite=True, positive=True)
              for v in speeds_kmh]
    lad = [bool(v) for v in laden]
    kinds = [str(m) for m in models]
    if not vehicles or not classes or not speeds or not lad or not kinds:
        raise InputError("chapter_study: vehicles, classes, speeds_kmh, laden and models must "
                         "not be empty")
    for c in classes:
        if c not in CLASS_GD:
            raise InputError(f"classes: unknown ISO 8608 class {c!r} (A-H)")
    for v in speeds:
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"speeds_kmh: speeds must be positive, got {v:g}")
    for m in kinds:
        if m not in ("nonlinear", "linear"):
            raise InputError(f"models: {m!r} is neither 'nonlinear' nor 'linear'")
    duration = to_si(duration, "s", "duration", finite=True, positive=True)
    dt = to_si(dt, "s", "dt", finite=True, positive=True)
    output_dt = to_si(output_dt, "s", "output_dt", finite=True, positive=True)
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration: must be positive, got {duration}")
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(output_dt) and output_dt >= dt):
        raise InputError(f"dt = {dt:g} s, output_dt = {output_dt:g} s: need 0 < dt <= output_dt")
    if not callable(keep_runs) and keep_runs not in ("representative", "all", "none"):
        raise InputError(f"keep_runs: {keep_runs!r} is not 'representative', 'all' or 'none'")
    skip_s = default_skip(duration) if skip is None else to_si(
        skip, "s", "skip", finite=True, nonnegative=True)
    if not skip_s < duration:
        raise InputError(f"skip: {skip_s:g} s leaves nothing of the {duration:g} s runs")
    from truckdyn.vehicle.model import check_linearisation

    if not (isinstance(linearization, tuple | list) and len(linearization) == 2):
        raise InputError(f"linearization: (amplitude, frequency), got {linearization!r}")
    amp, freq = check_linearisation(*linearization, ("linearization amplitude",
                                                     "linearization frequency"))
    rep_class = _pick(classes, representative[0].upper(), lambda c: "ABCDEFGH".index(c))
    rep_speed = _pick(speeds, float(representative[1]), float)

    # the models first: the road must be long enough for the longest wheelbase
    built: list[tuple[str, bool, str, Any, float]] = []
    span = 0.0
    for veh in vehicles:
        for ld in lad:
            nl = load_vehicle(veh, laden=ld)
            for kind in kinds:
                model = nl if kind == "nonlinear" else nl.linearized(amplitude=amp,
                                                                      frequency=freq)
                offs = [c.offset for c in model.contacts]
                span = max(span, max(offs) - min(offs))
                built.append((veh, ld, kind, model, stable_step(model, dt, output_dt)))
    length = max(speeds) / 3.6 * duration + span + FADE_IN + 20.0
    roads: dict[tuple[str, int, float | None], Any] = {}
    out = check_output_dir(out_dir, "out_dir") if out_dir is not None else None
    if out is not None:
        check_output_dir(out / "runs", "out_dir")
    prog = _progress_fn(progress)
    total = len(built) * len(classes) * len(speeds)
    done = 0
    rows: list[dict[str, Any]] = []
    for veh, ld, kind, model, step in built:
        spatial = model.mode == "spatial"
        n_tracks = 2 if spatial else 1
        tw = float(model.meta.get("track_width", 2.0)) if spatial else None
        for c in classes:
            key = (c, n_tracks, tw)
            if key not in roads:
                roads[key] = generate_profile(road_class=c, length=length, n_tracks=n_tracks,
                                              track_width=tw, seed=seed)
            road = roads[key]
            for v in speeds:
                ds = simulate(model, road, v / 3.6, duration=duration, dt=step,
                              output_dt=output_dt, check_dt=False, seed=seed)
                base = Path(veh).stem if veh.endswith(".toml") else veh
                ds.attrs.update(model_kind=kind, base_vehicle=base, study="chapter",
                                linearization=json.dumps({"amplitude_m": amp,
                                                          "frequency_hz": freq}))
                ev = evaluate_run(ds, skip=skip_s, where=f"{veh} {kind} {c} {v:g} km/h")
                row = ev.row()
                row["vehicle"] = base
                row["run_file"] = ""
                at_rep = c == rep_class and v == rep_speed
                if callable(keep_runs):
                    keep = bool(keep_runs({**row, "representative": at_rep}))
                else:
                    keep = keep_runs == "all" or (keep_runs == "representative" and at_rep)
                if out is not None and keep:
                    fname = (f"runs/{base}_{'laden' if ld else 'unladen'}_{kind}_{c}_"
                             f"{v:g}kmh.nc")
                    save_run(ds, out / fname)
                    row["run_file"] = fname
                rows.append(row)
                done += 1
                if prog is not None:
                    prog(done, total, f"{base} {'laden' if ld else 'unladen'} {kind} class {c} "
                         f"{v:g} km/h")
    df = pd.DataFrame(rows)
    front = list(_META_COLUMNS)
    df = df[[c for c in front if c in df.columns] + [c for c in df.columns if c not in front]]
    if out is not None:
        write_results(df, out / RESULTS_FILE)
        params = {"study": "chapter", "vehicles": vehicles, "classes": classes,
                  "speeds_kmh": speeds, "duration_s": duration, "seed": seed,
                  "laden": lad, "models": kinds, "dt_s": dt, "output_dt_s": output_dt,
                  "skip_s": skip_s,
                  "keep_runs": keep_runs if isinstance(keep_runs, str) else "custom",
                  "representative": [rep_class, rep_speed], "road_length_m": length,
                  "linearization": {"amplitude_m": amp, "frequency_hz": freq}}
        write_text(out / PARAMS_FILE, json.dumps(params, indent=2) + "\n")
    return df


__all__ = [
    "CHAPTER_VEHICLES",
    "DEFAULT_SKIP",
    "EXPOSURE_HOURS",
    "PARAMS_FILE",
    "RESULTS_FILE",
    "AxleEvaluation",
    "RunEvaluation",
    "axle_groups",
    "base_vehicle",
    "chapter_study",
    "check_run",
    "column_unit",
    "default_skip",
    "evaluate_run",
    "read_results",
    "road_meta",
    "run_kind",
    "stable_step",
    "vehicle_config",
    "write_results",
]
