"""Time-domain simulation of vehicles on a road, and on structures: the public entry points.

:func:`simulate` runs one vehicle; :func:`simulate_vehicles` several on the same road (each with
its own start position, speed history and lateral position), which matters when the road
carries flexible structures (bridges, pavements: :mod:`truckdyn.structure`) that all of them
load. Both assemble the kernel arrays of the :class:`~truckdyn.vehicle.model.VehicleModel`
(several vehicles: one block-diagonal model), prepare the road rows seen by every tyre contact
(axle delays at the travel speed, enveloping, a short fade-in so the run starts at rest in
static equilibrium), check the time step against the models' fastest modes and the structures'
modes, run the compiled engine (:mod:`truckdyn.solve.engine`) and return the labelled results
as :class:`xarray.Dataset` objects.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from truckdyn.errors import ConvergenceError, InputError
from truckdyn.solve import engine
from truckdyn.solve.record import RunRecord
from truckdyn.solve.stability import check_time_step
from truckdyn.vehicle.model import Contact, VehicleModel

if TYPE_CHECKING:
    import xarray as xr

#: length (m) over which the road is faded in at the start of every contact's path
FADE_IN = 5.0
#: default clear road (m) between a structure and the front axle's fade-in at the start
APPROACH = 2.0


#: largest road position (m) a run may start at: a double keeps 0.1 mm there
MAX_POSITION = 1e9
#: largest lateral offset (m) of a vehicle from the road's reference line
MAX_LATERAL = 100.0


def _road_rows(contacts: Sequence[Contact], profile: Any, x_fade: float,
               starts: np.ndarray | None = None) -> np.ndarray:
    """Road rows under each contact (enveloped when asked), each faded in from where its
    contact starts (``starts``, m; default: the rearmost contact on the profile's start)."""
    n_tracks = int(profile.n_tracks)
    rows = []
    cache: dict[tuple[int, float], np.ndarray] = {}
    for c in contacts:
        tr = min(c.track, n_tracks - 1)
        key = (tr, round(c.envelope_length, 9))
        if key not in cache:
            if c.envelope_length > 0:
                sm = profile.smoothed(c.envelope_length)  # may start later: put on our grid
                cache[key] = np.interp(np.asarray(profile.x, dtype=float),
                                       np.asarray(sm.x, dtype=float),
                                       np.asarray(sm.z[tr], dtype=float))
            else:
                cache[key] = np.asarray(profile.z[tr], dtype=float)
        rows.append(cache[key])
    z = np.array(rows, dtype=float).reshape(len(rows), -1)
    x = np.asarray(profile.x, dtype=float)
    if x_fade <= 0:
        return np.ascontiguousarray(z)
    if starts is None:
        offs = np.array([c.offset for c in contacts], dtype=float)
        starts = x[0] + (offs - offs.min())
    dx = float(x[1] - x[0])
    for i, x_s in enumerate(starts):
        n_end = min(x.size, int(np.ceil((x_s + x_fade - x[0]) / dx)) + 1)
        u = np.clip((x[:n_end] - x_s) / x_fade, 0.0, 1.0)  # only the fade-in stretch
        z[i, :n_end] *= 0.5 - 0.5 * np.cos(np.pi * u)
    return z


@dataclass
class VehicleRun:
    """One vehicle of a run: its model, speed (m/s, or ``(times, speeds)``), where its first
    (frontmost) axle is at the start (m along the road; ``None``: the default of
    :func:`simulate_vehicles`) and its lateral position (m, left positive: the offset of its
    centre line from the road's, which places its tyres on a plate)."""

    model: VehicleModel
    speed: float | tuple[np.ndarray, np.ndarray]
    start: float | None = None
    lateral: float = 0.0


def _speed_history(speed: Any, label: str) -> tuple[float | None, Any]:
    if isinstance(speed, tuple):
        ts, us = (np.asarray(a, dtype=float) for a in speed)
        if ts.ndim != 1 or ts.shape != us.shape or ts.size < 1 or np.any(np.diff(ts) <= 0):
            raise InputError(f"{label}: a history needs increasing times and as many speeds")
        if np.any(us < 0) or not np.all(np.isfinite(us)):
            raise InputError(f"{label}: must not be negative")
        return None, (ts, us)
    try:
        u = float(speed)
    except (TypeError, ValueError):
        raise InputError(f"{label}: expected a speed in m/s (a number), got {speed!r}") from None
    if not (u > 0 and math.isfinite(u)):
        raise InputError(f"{label}: must be positive, got {speed}")
    return u, None


def _travel(u: float | None, hist: Any, dt: float, spd: np.ndarray, pos: np.ndarray,
            s_start: float) -> None:
    """The speed (m/s) and reference position (m, from ``s_start``) at the half-step times
    ``k dt / 2``, into ``spd`` and ``pos`` (in place: no temporary of the run's length beyond
    one, a long run's largest arrays after its outputs)."""
    np.multiply(np.arange(pos.size, dtype=float), 0.5 * dt, out=pos)  # the times
    if u is not None:
        spd.fill(u)
        pos *= u  # the travel u t
    else:
        ts, us = hist
        spd[:] = np.interp(pos, ts, us)
        pos[0] = 0.0
        pos[1:] = np.cumsum(0.5 * (spd[1:] + spd[:-1]) * np.diff(pos))
    pos += s_start


def _duration_for(distance: float, u: float | None, hist: Any) -> float:
    if not distance > 0 or not math.isfinite(distance):
        raise InputError(f"distance: must be positive, got {distance}")
    if u is not None:
        return distance / u
    ts, us = hist
    tt = np.linspace(0, ts[-1] + distance / max(us.max(), 1e-9) * 2, 20001)
    uu = np.interp(tt, ts, us)
    ss = np.concatenate([[0], np.cumsum(0.5 * (uu[1:] + uu[:-1]) * np.diff(tt))])
    if ss[-1] < distance:
        raise InputError("speed: the speed history never covers the distance")
    return float(np.interp(distance, ss, tt))


def _structures(structure: Any) -> list[Any]:
    """The run's structures (none, one model, a list, or files/names to load)."""
    if structure is None:
        return []
    items = structure if isinstance(structure, list | tuple) else [structure]
    if not items:
        return []  # before the import: a run without structures needs no structure schema
    from truckdyn.structure import StructureModel, shared_structure

    out = []
    for it in items:  # a file or name: its modes solved once per content (read-only here)
        out.append(it if isinstance(it, StructureModel) else shared_structure(it))
    return out


def _modal_step(structures: Sequence[Any], dt: float) -> Any:
    """The ETDRK4 coefficients of every mode for the step ``dt`` (cached per structure): modes
    of structures with diagonal modal damping by ETDRK4, the others by RK4."""
    from truckdyn.solve.etd import ModalStep, modal_step

    parts = []
    for st in structures:
        cache = st.__dict__.setdefault("_modal_step_cache", {})
        key = float(dt)
        if key not in cache:
            diag = bool(st.damping_diagonal)
            cache[key] = modal_step(st.omega, st.zeta if diag else np.zeros(st.n_modes), dt,
                                    np.full(st.n_modes, 1 if diag else 0, dtype=np.int64))
        parts.append(cache[key])
    return ModalStep(*(np.ascontiguousarray(np.concatenate([getattr(p, f) for p in parts],
                                                           axis=-1))  # the mode is last
                       for f in ModalStep._fields))


def _rk4_structures(structures: Sequence[Any]) -> list[Any]:
    """The structures whose modes the classical RK4 integrates (a full damping block)."""
    return [st for st in structures if not st.damping_diagonal]


def _tire_stiffness(models: Sequence[VehicleModel]) -> float:
    """Sum of the tangent stiffnesses (N/m) of every tyre at rest: the most the structures can
    feel at once (their stability check)."""
    total = 0.0
    for m in models:
        if m.x_static is None:
            m.equilibrium()
        for e, x in zip(m.elements, m.x_static, strict=True):  # type: ignore[arg-type]
            if e.role == "tire":
                total += float(e.component.linearize(float(x), 0.0).F_x)
    return total


def _structure_step(structures: Sequence[Any], models: Sequence[VehicleModel]) -> float:
    """The largest step the structures' modes allow with the vehicles' tyres on them: no limit
    for modes integrated exactly (ETDRK4), RK4's for a structure with a full damping block."""
    from truckdyn.structure import max_stable_step

    rk4 = _rk4_structures(structures)
    if not rk4:
        return math.inf
    kt = _tire_stiffness(models)
    return min(max_stable_step(s, contact_stiffness=kt) for s in rk4)


def crossing(model: VehicleModel, structures: Sequence[Any],
             start: float | None = None) -> tuple[float, float]:
    """``(start, distance)`` of a run over the structures: the first axle's start (default: the
    5 m fade-in and 2 m of clear road before the first structure) and the travel (m) until the
    last axle is 5 m past the last structure."""
    offs = [c.offset for c in model.contacts]
    first = min(st.start for st in structures)
    end = max(st.end for st in structures)
    x = first - APPROACH - FADE_IN if start is None else float(start)
    return x, end - x + (max(offs) - min(offs)) + 5.0


def flat_road(x0: float, x1: float, dx: float = 0.05) -> Any:
    """A perfectly smooth road (two tracks) from ``x0`` to ``x1`` m: ``--road flat``."""
    from truckdyn.road.profile import RoadProfile

    n = math.ceil((x1 - x0) / dx) + 2
    return RoadProfile(x0=float(x0), dx=float(dx), z=np.zeros((2, n)), track_width=2.0,
                       meta={"class": "flat", "method": "flat"})


def simulate(model: VehicleModel, profile: Any, speed: float | tuple[np.ndarray, np.ndarray],
             duration: float | None = None, distance: float | None = None, dt: float = 1e-3,
             output_dt: float | None = None, check_dt: bool = True, seed: int | None = None,
             output_dtype: str = "float64", structure: Any = None, start: float | None = None,
             lateral: float = 0.0, as_record: bool = False,
             scheme: str = "rk4") -> xr.Dataset | RunRecord:
    """Simulate ``model`` driving over ``profile`` (a :class:`truckdyn.road.RoadProfile`).

    Parameters
    ----------
    speed : constant speed in m/s, or ``(times, speeds)`` for a speed history (linear between
        points, held after the last one).
    duration, distance : length of the run (s or m); give one. A run that is not a whole
        number of recording intervals goes on to the next recorded sample (``duration=1.0``,
        ``output_dt=0.012``: recorded to 1.008 s; the road must reach that far).
    dt : integration step (s). Refused when too large for the model's fastest mode.
    output_dt : recording interval (s), a multiple of ``dt``; default ``max(dt, 4 ms)``.
    output_dtype : ``"float64"`` (default) or ``"float32"`` for the recorded histories (halves
        the memory of long runs; the integration itself is always in double precision).
    structure : flexible structures on the road (a :class:`truckdyn.structure.StructureModel`,
        a ``[structure]`` TOML file or a shipped example name, or a list of them); ``profile``
        may then be ``None`` or ``"flat"`` for a smooth road. The structures' deflections are
        in the dataset (``structure_displacement`` ...). A file or name is read and validated
        on every call, but its modes are solved once per content
        (:func:`truckdyn.structure.shared_structure`).
    start : road position (m) of the vehicle's first axle at ``t = 0``; default: the rearmost
        tyre on the profile's start, or with structures far enough before them for the fade-in.
    lateral : the vehicle's lateral position (m, left positive) on the road.
    as_record : return the same variables as a :class:`~truckdyn.solve.record.RunRecord`
        (numpy arrays, no xarray import; ``.to_dataset()`` gives the dataset).
    scheme : ``"rk4"`` (default: the classical fourth-order Runge-Kutta method) or
        ``"exponential"``: ETDRK4 with the fast modes and the relaxing element states in its
        exact linear part (:mod:`truckdyn.solve.stiff`), stable at steps that RK4 refuses
        (8 ms and more for the built-in trucks; accuracy in ``BENCHMARKS.md``).

    dt : also ``"auto"``: the largest stable step (vehicle and structures) up to 4 ms, or with
        the exponential scheme up to the ``output_dt`` asked for (at most 8 ms; without one
        4 ms, the record the ride metrics need: :func:`truckdyn.solve.auto_step.auto_dt_max`),
        halved and retried when the run diverges
        (:func:`truckdyn.solve.auto_step.simulate_auto`).

    Returns an :class:`xarray.Dataset` over ``time`` (see ``docs/user-guide.md`` for variables).
    """
    from truckdyn.solve.auto_step import auto_dt_max, is_auto, simulate_auto
    from truckdyn.solve.run_args import normalize_run_args
    from truckdyn.solve.stiff import check_scheme
    from truckdyn.units import to_si

    scheme = check_scheme(scheme)
    structures = _structures(structure)
    if is_auto(dt):
        dt_max = auto_dt_max(scheme, None if output_dt is None else
                             to_si(output_dt, "s", "output_dt", positive=True))
        if structures:
            dt_max = min(dt_max, 0.95 * _structure_step(structures, [model]))
        return simulate_auto(model, profile, speed, dt_max=dt_max, output_dt=output_dt,
                             duration=duration, distance=distance, check_dt=check_dt,
                             seed=seed, output_dtype=output_dtype, simulate=simulate,
                             structure=structures or None, start=start, lateral=lateral,
                             as_record=as_record, scheme=scheme)
    profile, speed, duration, distance, dt, output_dt, output_dtype = normalize_run_args(
        profile, speed, duration, distance, dt, output_dt, output_dtype, model=model,
        flat_ok=bool(structures)).astuple()
    if start is not None:
        start = to_si(start, "m", "start", finite=True)
        if abs(start) > MAX_POSITION:  # a float road position this far has no centimetres left
            raise InputError(f"start: {start:g} m is beyond +-{MAX_POSITION:g} m")
    lateral = to_si(lateral, "m", "lateral", finite=True)
    if abs(lateral) > MAX_LATERAL:
        raise InputError(f"lateral: {lateral:g} m is beyond +-{MAX_LATERAL:g} m of the road's "
                         "reference line")
    return simulate_vehicles([VehicleRun(model, speed, start, lateral)], profile,
                             duration=duration, distance=distance, dt=dt, output_dt=output_dt,
                             check_dt=check_dt, seed=seed, output_dtype=output_dtype,
                             structure=structures, as_record=as_record, scheme=scheme)[0]


def simulate_vehicles(runs: Sequence[VehicleRun], profile: Any, duration: float | None = None,
                      distance: float | None = None, dt: float = 1e-3,
                      output_dt: float | None = None, check_dt: bool = True,
                      seed: int | None = None, output_dtype: str = "float64",
                      structure: Any = None, as_record: bool = False, scheme: str = "rk4"
                      ) -> list[xr.Dataset] | list[RunRecord]:
    """Simulate several vehicles on one road (and its structures) in one run.

    Each :class:`VehicleRun` has its own model, speed history, start and lateral position;
    ``distance`` is the first vehicle's travel. The vehicles interact only through the
    structures they load (a run without structures is the same as separate runs). Returns one
    dataset (``as_record``: :class:`~truckdyn.solve.record.RunRecord`) per vehicle, each with
    the structures' outputs. See :func:`simulate` for the other arguments.
    """
    pr = _prepare(runs, profile, duration, distance, dt, output_dt, check_dt, output_dtype,
                  structure, scheme)
    return _datasets(pr, _integrate(pr), seed, as_record)


def _integrate(pr: _Prepared) -> engine.Outputs:
    """The engine's outputs of a prepared run (:class:`ConvergenceError` if it diverges)."""
    out = engine.make_outputs(pr.nrec, pr.n, pr.ne, pr.nc, int(pr.sd.omega.shape[0]),
                              pr.output_dtype, int(pr.ctl.el.shape[0]))
    engine.integrate(pr.vm, pr.ctl, pr.rd, pr.sd, pr.ms, pr.xs, pr.nstate, pr.s_init, pr.dt,
                     pr.nsteps, pr.rec_every, np.zeros(pr.n), np.zeros(pr.n), out)
    if out.status[0] != engine.OK:
        raise _diverged(pr.models, out.status, pr.dt)
    return out


@dataclass
class _Prepared:
    """A run made ready for the engine (:func:`_prepare`): its arguments checked, the road rows
    under its tyres, the vehicles' travel and the engine's arrays."""

    runs: list[VehicleRun]
    models: list[VehicleModel]
    structures: list[Any]
    speeds: list[tuple[float | None, Any]]
    dt: float
    nsteps: int
    rec_every: int
    nrec: int
    scheme: str
    output_dtype: str
    profile: Any
    run_profile: Any
    prof_rows: np.ndarray
    pos_all: np.ndarray
    offs_list: list[np.ndarray]
    vm: engine.EngineModel
    nstate: int
    s_init: np.ndarray
    n: int
    ne: int
    nc: int
    sd: Any
    ms: Any
    ctl: Any
    rd: engine.RoadData
    xs: Any

    @property
    def stacked(self) -> tuple[engine.EngineModel, int, np.ndarray]:
        """The engine model, state count and initial states (:func:`_stack`)."""
        return self.vm, self.nstate, self.s_init


def _prepare(runs: Sequence[VehicleRun], profile: Any, duration: float | None,
             distance: float | None, dt: float, output_dt: float | None, check_dt: bool,
             output_dtype: str, structure: Any, scheme: str,
             stacked: tuple[engine.EngineModel, int, np.ndarray] | None = None) -> _Prepared:
    """Everything of :func:`simulate_vehicles` up to the engine call; ``stacked``: the
    vehicles' :func:`_stack` when the caller has it (the runs of one model in lanes), its
    parameter table copied (controllers write their commands into it)."""
    from truckdyn.solve.stiff import check_scheme

    scheme = check_scheme(scheme)
    if not runs:
        raise InputError("runs: no vehicle to simulate")
    if not (isinstance(dt, int | float) and dt > 0 and math.isfinite(dt)):
        raise InputError(f"dt: must be a positive time step, got {dt}")
    structures = _structures(structure)
    models = [r.model for r in runs]
    for m in models:
        if m.x_static is None:
            m.equilibrium()
    if check_dt:
        for m in models:
            check_time_step(m, dt, scheme)
        if _rk4_structures(structures):  # the others' modes are integrated exactly
            from truckdyn.structure import check_modes_for_step

            check_modes_for_step(_rk4_structures(structures), dt,
                                 contact_stiffness=_tire_stiffness(models))
    asked_output_dt = output_dt is not None
    if output_dt is None:
        output_dt = max(dt, 0.004)
    rec_every = max(1, round(output_dt / dt))
    if abs(rec_every * dt - output_dt) > 1e-9 * output_dt and output_dt > dt:
        raise InputError(f"output_dt: {output_dt} s is not a multiple of dt = {dt} s")
    speeds = [_speed_history(r.speed, "speed" if i == 0 else f"runs[{i}].speed")
              for i, r in enumerate(runs)]
    if (duration is None) == (distance is None):
        raise InputError("give either duration or distance")
    if duration is None:
        assert distance is not None
        duration = _duration_for(float(distance), *speeds[0])
    if not (duration > 0 and math.isfinite(duration)):
        raise InputError(f"duration: must be positive, got {duration}")
    from truckdyn.solve.run_args import check_record_fits

    if asked_output_dt:  # else the steps below would grow to one interval
        check_record_fits(output_dt, duration)
    nsteps = max(1, math.ceil(duration / dt - 1e-9))
    nsteps = math.ceil(nsteps / rec_every) * rec_every
    from truckdyn.solve.run_args import check_steps_memory

    check_steps_memory(nsteps, len(runs), f"{nsteps:.3g} steps of dt = {dt:g} s",
                       "take a larger step (dt / --dt) or a shorter run")
    # the vehicles' speeds and positions at the half steps, in one block
    kin = np.empty((2, len(runs), 2 * nsteps + 1))
    spd_all, pos_all = kin[0], kin[1]

    # ---- where every vehicle is: reference positions at the half steps
    s_front = min((st.start for st in structures), default=None)
    offs_list = []
    lo, hi = math.inf, -math.inf
    for i, (r, (u, hist)) in enumerate(zip(runs, speeds, strict=True)):
        offs = np.array([c.offset for c in r.model.contacts], dtype=float)
        if r.start is not None:
            first = float(r.start)
        elif s_front is not None:
            first = s_front - APPROACH - FADE_IN
        elif profile is not None and not isinstance(profile, str):
            first = float(np.asarray(profile.x, dtype=float)[0]) + float(offs.max() - offs.min())
        else:
            first = 0.0
        s_start = first - float(offs.max())
        _travel(u, hist, float(dt), spd_all[i], pos_all[i], s_start)
        offs_list.append(offs)
        lo = min(lo, s_start + float(offs.min()))
        hi = max(hi, float(pos_all[i, -1]) + float(offs.max()))
        for st in structures:  # a tyre must not start on a structure, nor fade in on it
            for c, o in zip(r.model.contacts, offs, strict=True):
                x_c = s_start + o
                if x_c + FADE_IN > st.start and x_c < st.end:
                    where = "start" if i == 0 else f"runs[{i}].start"
                    raise InputError(
                        f"{where}: tyre {c.name} starts at {x_c:.2f} m, within "
                        f"{FADE_IN:g} m (the fade-in) of or on the structure "
                        f"({st.start:g} .. {st.end:g} m); start the vehicle before "
                        f"{st.start - FADE_IN - float(offs.max() - o):.2f} m")
    if profile is None or (isinstance(profile, str) and profile == "flat"):
        profile = flat_road(lo - 1.0, hi + 1.0)
    elif isinstance(profile, str):
        raise InputError(f"profile: a RoadProfile, 'flat' or None, got {profile!r}")
    x = np.asarray(profile.x, dtype=float)
    x0 = float(x[0])
    if max(abs(x0), abs(float(x[-1]))) > MAX_POSITION:
        raise InputError(f"profile: positions {x0:g} .. {float(x[-1]):g} m reach beyond "
                         f"+-{MAX_POSITION:g} m, where a double no longer resolves the road")
    if lo < x0 - 1e-9:
        raise InputError(f"start: the rearmost tyre starts at {lo:.2f} m, before the road's "
                         f"start ({x0:.2f} m)")
    if hi > float(x[-1]) + 1e-9:
        raise InputError(
            f"road: {float(x[-1] - x0):.1f} m long, the run needs "
            f"{hi - x0:.1f} m (travel plus the wheelbase)")
    pdx = float(x[1] - x[0])
    # only the stretch the run rolls over (plus the enveloping base) is prepared when that is
    # less than half the road: a long road costs no time or memory beyond it (the crop copies)
    env = max((c.envelope_length for m in models for c in m.contacts), default=0.0)
    x_to = hi + env + 2.0 * pdx
    crop = getattr(profile, "crop", None)  # a RoadProfile; other profile-like objects: whole
    short = x_to - x0 < 0.5 * (float(x[-1]) - x0)
    run_profile = crop(x0, x_to) if crop is not None and short else profile
    contacts = [c for m in models for c in m.contacts]
    starts = np.concatenate([p[0] + o for p, o in zip(pos_all, offs_list, strict=True)])
    prof_rows = _road_rows(contacts, run_profile, FADE_IN, starts)

    # ---- the engine's arrays: the vehicles stacked block-diagonally
    if stacked is None:
        vm, nstate, s_init = _stack(models)
    else:
        vm, nstate, s_init = stacked
        vm = vm._replace(par=vm.par.copy())
    n = sum(m.n_dof for m in models)
    ne = sum(len(m.elements) for m in models)
    nrec = nsteps // rec_every + 1
    if output_dtype not in ("float64", "float32"):
        raise InputError(f"output_dtype: 'float64' or 'float32', got {output_dtype!r}")
    if structures:
        from truckdyn.structure import pack_structures

        sd = pack_structures(structures)
        ms = _modal_step(structures, float(dt))
    else:
        sd = engine.NO_STRUCTURE
        ms = engine.NO_MODAL_STEP
    from truckdyn.control.pack import control_data

    ctl = control_data(models, float(dt))
    veh = np.concatenate([np.full(len(m.contacts), i, dtype=np.int64)
                          for i, m in enumerate(models)])
    lat = np.concatenate([np.array([r.lateral + c.lateral for c in r.model.contacts])
                          for r in runs])
    rd = engine.RoadData(prof=prof_rows, px0=x0, pdx=pdx,
                         offs=np.ascontiguousarray(np.concatenate(offs_list)),
                         pos=pos_all, spd=spd_all, veh=veh,
                         lat=np.ascontiguousarray(lat, dtype=float))
    from truckdyn.solve.stiff import stiff_data

    xs = stiff_data(models, float(dt), scheme)
    return _Prepared(runs=list(runs), models=models, structures=structures, speeds=speeds,
                     dt=float(dt), nsteps=int(nsteps), rec_every=int(rec_every), nrec=nrec,
                     scheme=scheme, output_dtype=output_dtype, profile=profile,
                     run_profile=run_profile, prof_rows=prof_rows, pos_all=pos_all,
                     offs_list=offs_list, vm=vm, nstate=nstate, s_init=s_init, n=n, ne=ne,
                     nc=len(contacts), sd=sd, ms=ms, ctl=ctl, rd=rd, xs=xs)


def _diverged(models: Sequence[VehicleModel], status: np.ndarray, dt: float
              ) -> ConvergenceError:
    """The error of a run whose engine status is not OK (``[code, step, element]``)."""
    t_bad = status[1] * dt
    k = int(status[2])
    names = [f"element {e.name}" for m in models for e in m.elements] + [
        f"coordinate {d}" for m in models for d in m.dofs]
    what = names[k] if 0 <= k < len(names) else "a structure's modal coordinate"
    return ConvergenceError(f"simulation diverged at t = {t_bad:.4g} s (first at {what}); "
                            f"try a smaller dt than {dt:g} s")


def _datasets(pr: _Prepared, out: engine.Outputs, seed: int | None, as_record: bool
              ) -> list[xr.Dataset] | list[RunRecord]:
    """The labelled results of a prepared run from the engine's outputs ``out``."""
    runs, structures, speeds, dt, rec_every = pr.runs, pr.structures, pr.speeds, pr.dt, \
        pr.rec_every
    nrec, output_dtype, scheme, profile = pr.nrec, pr.output_dtype, pr.scheme, pr.profile
    run_profile, prof_rows, pos_all, offs_list = pr.run_profile, pr.prof_rows, pr.pos_all, \
        pr.offs_list
    t = np.arange(nrec) * (rec_every * dt)
    struct_vars = _structure_vars(structures, out.eta, output_dtype)
    # the crawling reference of the mid-spans: every vehicle's static loads at its positions
    # (the run's deflections hold them all; one vehicle's alone doubled the DAF of two)
    qs_all = None
    if structures:
        for i, r in enumerate(runs):
            pos_rec = pos_all[i][:: 2 * rec_every][: t.size]
            q_i = np.concatenate([quasi_static_midspans(st, r.model, pos_rec, r.lateral)
                                  for st in structures], axis=1)
            qs_all = q_i if qs_all is None else qs_all + q_i
    datasets = []
    jq = je = jc = ja = 0
    for i, (r, (u, _)) in enumerate(zip(runs, speeds, strict=True)):
        m = r.model
        nq, nel, ncn = m.n_dof, len(m.elements), len(m.contacts)
        meta = {"seed": seed, "speed": u, "dt": dt, "output_dt": rec_every * dt,
                "scheme": scheme,
                "position": np.ascontiguousarray(pos_all[i, :: 2 * rec_every])}
        extra = None
        if structures:
            # the deflection under each tyre: the surface it saw minus the profile there
            xg = np.asarray(run_profile.x, dtype=float)
            pos_rec = pos_all[i][:: 2 * rec_every][: t.size]
            w_c = np.empty((t.size, ncn))
            for k in range(ncn):
                w_c[:, k] = out.r[:, jc + k] - np.interp(pos_rec + offs_list[i][k], xg,
                                                         prof_rows[jc + k])
            extra = _structure_extra(structures, struct_vars,  # (each dataset its own array)
                                     qs_all if len(runs) == 1 else qs_all.copy(),
                                     w_c.astype(out.r.dtype))
        if m.controls:
            from truckdyn.control.outputs import control_extra

            nac = len(m.controls)
            extra = control_extra(m, out.cmd[:, ja:ja + nac], out.pw[:, ja:ja + nac], extra)
            ja += nac
        rec = run_record(m, profile, t, out.q[:, jq:jq + nq], out.qd[:, jq:jq + nq],
                         out.qdd[:, jq:jq + nq], out.x[:, je:je + nel],
                         out.f[:, je:je + nel], out.r[:, jc:jc + ncn], meta, extra)
        datasets.append(rec if as_record else rec.to_dataset())
        jq, je, jc = jq + nq, je + nel, jc + ncn
    return datasets


def simulate_lanes(model: VehicleModel, profiles: Sequence[Any], speeds: Sequence[Any],
                   duration: Any = None, dt: float = 1e-3, output_dt: Any = None,
                   check_dt: bool = True, seeds: Sequence[int | None] | None = None,
                   output_dtype: str = "float64", as_record: bool = False,
                   errors: str = "raise", distance: Any = None
                   ) -> list[xr.Dataset] | list[RunRecord] | list[Any]:
    """Runs of one vehicle, each on its own road at its own speed, integrated
    :data:`~truckdyn.components.base.LANES` at a time in one compiled call
    (:mod:`truckdyn.solve.lanes`).

    Run ``i`` is ``simulate(model, profiles[i], speeds[i], duration=duration, dt=dt, ...,
    seed=seeds[i])`` (RK4, no structures) and gives the same bits, about twice as fast for
    trucks with Besinger dampers and leaf springs (BENCHMARKS.md). ``duration``,
    ``distance`` (give one) and ``output_dt`` are one value for every run or one per run: the
    lanes of a batch may run for different times and record at different intervals. Runs on
    the same road grid share batches; a batch that is not full is filled up with copies of its
    last run (not recorded), and runs that would fill
    less than half a batch (:data:`~truckdyn.solve.lanes.MIN_LANES` lanes' steps: a batch runs
    every lane for its longest lane's steps), runs of a model with
    controllers and runs whose histories would make a batch hold more than
    :data:`~truckdyn.solve.lanes.LANE_MEMORY` go one per call. ``check_dt`` checks the step
    once (the model is the same). ``errors="return"`` puts a run's error
    (:class:`~truckdyn.errors.TruckdynError`: bad input, a diverged run) in its place in the
    list instead of raising it, so that the other runs' results are kept.
    """
    from truckdyn.components.base import LANES
    from truckdyn.errors import TruckdynError
    from truckdyn.solve.lanes import (
        LANE_MEMORY,
        MIN_LANES,
        integrate_lanes,
        lane_record_bytes,
        lanes_supported,
        make_lane_outputs,
    )

    if errors not in ("raise", "return"):
        raise InputError(f"errors: 'raise' or 'return', got {errors!r}")
    if len(profiles) != len(speeds):
        raise InputError(f"profiles and speeds: {len(profiles)} roads for {len(speeds)} speeds")
    nr = len(speeds)

    def each(value: Any, name: str) -> list[Any]:
        if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
            if np.ndim(value) != 1 or len(value) != nr:
                raise InputError(f"{name}: {len(value)} values for {nr} runs")
            return [v.item() if isinstance(v, np.generic) else v for v in value]
        return [value] * nr

    durations = each(duration, "duration")
    distances = each(distance, "distance")
    output_dts = each(output_dt, "output_dt")
    seeds = each(seeds, "seeds")
    results: list[Any] = [None] * nr

    def failed(i: int, exc: TruckdynError) -> None:
        if errors == "raise":
            raise exc
        results[i] = exc

    from truckdyn.solve.run_args import normalize_run_args

    preps: list[tuple[int, _Prepared]] = []
    for i, (prof, u) in enumerate(zip(profiles, speeds, strict=True)):
        try:  # the unit rule and the checks of simulate, run by run
            a = normalize_run_args(prof, u, durations[i], distances[i], dt, output_dts[i],
                                   output_dtype, model=model)
            preps.append((i, _prepare([VehicleRun(model, a.speed)], a.profile, a.duration,
                                      a.distance, a.dt, a.output_dt, check_dt and not preps,
                                      a.output_dtype, None, "rk4",
                                      stacked=preps[0][1].stacked if preps else None)))
        except InputError as exc:  # named by its run
            failed(i, InputError(f"run {i}: {exc}"))
        except TruckdynError as exc:
            failed(i, exc)
    if not preps:
        return results
    first = preps[0][1]
    single: list[tuple[int, _Prepared]] = []
    batches: list[list[tuple[int, _Prepared]]] = []
    if lanes_supported(first.vm, int(first.ctl.el.shape[0]), 0, first.xs.on != 0):
        groups: dict[tuple[Any, ...], list[tuple[int, _Prepared]]] = {}
        for ip in preps:  # runs on the same road grid share a batch
            if _same_model(ip[1], first):
                groups.setdefault(_grid(ip[1]), []).append(ip)
            else:
                single.append(ip)
        for g in groups.values():
            g.sort(key=lambda ip: ip[1].nsteps)  # lanes of similar lengths side by side
            size = min(LANES, LANE_MEMORY // max(1, lane_record_bytes(
                max(p.nrec for _, p in g), first.n, first.ne, first.nc, first.output_dtype)))
            for k in range(0, len(g), max(1, size)):
                part = g[k:k + size]
                # a batch runs every lane to its longest lane's end: one less than half full
                # of steps (fewer than MIN_LANES lanes of equal length, or lanes of lengths so
                # unequal) costs more than its runs one per call
                if sum(p.nsteps for _, p in part) >= MIN_LANES * max(p.nsteps for _, p in part):
                    batches.append(part)
                else:
                    single.extend(part)
    else:
        single = preps
    for chunk in batches:
        lanes_p = [p for _, p in chunk] + [chunk[-1][1]] * (LANES - len(chunk))
        first = lanes_p[0]
        rd = _lane_road(lanes_p)
        lo = make_lane_outputs(max(p.nrec for p in lanes_p), first.n, first.ne, first.nc,
                               first.output_dtype, len(chunk))
        status = integrate_lanes(first.vm, rd, first.nstate, first.s_init, first.dt,
                                 [p.nsteps for p in lanes_p], [p.rec_every for p in lanes_p],
                                 lo)
        for ln, (i, pr) in enumerate(chunk):
            if status[ln, 0] != engine.OK:
                failed(i, _diverged(pr.models, status[ln], pr.dt))
                continue
            k = pr.nrec
            lane = engine.make_outputs(k, 0, 0, 0, 0, pr.output_dtype, 0)._replace(
                q=lo.q[ln, :k], qd=lo.qd[ln, :k], qdd=lo.qdd[ln, :k], x=lo.x[ln, :k],
                f=lo.f[ln, :k], r=lo.r[ln, :k])
            results[i] = _datasets(pr, lane, seeds[i], as_record)[0]
    for i, pr in single:
        try:
            results[i] = _datasets(pr, _integrate(pr), seeds[i], as_record)[0]
        except TruckdynError as exc:
            failed(i, exc)
    return results


def _grid(a: _Prepared) -> tuple[Any, ...]:
    """What the lanes of one batch share besides the vehicle: the step and the road grid."""
    return a.dt, a.rd.px0, a.rd.pdx, a.output_dtype


def _same_model(a: _Prepared, b: _Prepared) -> bool:
    """Whether two prepared single runs have the same engine model and initial states."""
    return np.array_equal(a.s_init, b.s_init) and all(
        np.array_equal(u, w) for u, w in zip(a.vm, b.vm, strict=True))


def _lane_road(preps: Sequence[_Prepared]) -> engine.RoadData:
    """The road data of prepared single runs as the lanes of one batch: their rows one lane
    after the other (a shorter row continued by its last value, where no run reads: each rolls
    within its own rows), their travel as the lanes' vehicles (a shorter run's held at its
    end, at rest, for the steps the longest lane runs on)."""
    width = max(p.rd.prof.shape[1] for p in preps)
    prof = np.empty((sum(p.rd.prof.shape[0] for p in preps), width))
    o = 0
    for p in preps:
        r = p.rd.prof
        prof[o:o + r.shape[0], :r.shape[1]] = r
        prof[o:o + r.shape[0], r.shape[1]:] = r[:, -1:]
        o += r.shape[0]
    # a shorter run's travel held where it ends: its lane goes on at rest on its last point
    steps = max(p.rd.pos.shape[1] for p in preps)
    pos = np.empty((len(preps), steps))
    spd = np.zeros((len(preps), steps))
    for k, p in enumerate(preps):
        m = p.rd.pos.shape[1]
        pos[k, :m] = p.rd.pos[0]
        pos[k, m:] = p.rd.pos[0, -1]
        spd[k, :m] = p.rd.spd[0]
    nc = preps[0].rd.offs.shape[0]
    return engine.RoadData(
        prof=prof, px0=preps[0].rd.px0, pdx=preps[0].rd.pdx,
        offs=np.ascontiguousarray(np.concatenate([p.rd.offs for p in preps])),
        pos=pos, spd=spd,
        veh=np.repeat(np.arange(len(preps), dtype=np.int64), nc),
        lat=np.ascontiguousarray(np.concatenate([p.rd.lat for p in preps])))


def _stack(models: Sequence[VehicleModel]) -> tuple[engine.EngineModel, int, np.ndarray]:
    """Several vehicles as one block-diagonal engine model, their states and initial states."""
    parts = [m.engine_data() for m in models]
    if len(parts) == 1:
        ns = int(models[0].state_offsets()[1])
        s_init = np.zeros(ns + 1)
        s_init[:ns] = models[0].s_static
        return parts[0], ns, s_init
    n_tot = sum(m.n_dof for m in models)
    wg = max(p.g_idx.shape[1] for p in parts)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in engine.EngineModel._fields}
    cols["hr_ptr"].append(np.zeros(1, dtype=np.int64))
    q_off = s_off = c_off = e_off = nnz_off = 0
    s_all = []
    for m, p in zip(models, parts, strict=True):
        n = m.n_dof
        ns = int(m.state_offsets()[1])

        def widen(idx: np.ndarray, val: np.ndarray, w: int, n: int = n,
                  q_off: int = q_off) -> tuple[np.ndarray, np.ndarray]:
            i2 = np.full((idx.shape[0], w), n_tot, dtype=np.int64)
            v2 = np.zeros((idx.shape[0], w))
            real = idx < n  # the model's own sink slot is n
            i2[:, : idx.shape[1]] = np.where(real, idx + q_off, n_tot)
            v2[:, : idx.shape[1]] = np.where(real, val, 0.0)
            return i2, v2

        gi, gv = widen(p.g_idx, p.g_val, wg)
        cols["kind"].append(p.kind)
        cols["par"].append(p.par)
        cols["x0"].append(p.x0)
        cols["soff"].append(p.soff + s_off)
        cols["rin"].append(np.where(p.rin >= 0, p.rin + c_off, -1))
        cols["g_idx"].append(gi)
        cols["g_val"].append(gv)
        cols["g_n"].append(p.g_n)
        cols["hr_ptr"].append(p.hr_ptr[1:] + nnz_off)  # rows of H: block-diagonal
        cols["hr_e"].append(p.hr_e + e_off)
        cols["hr_v"].append(p.hr_v)
        cols["a0"].append(p.a0)
        s_all.append(np.asarray(m.s_static, dtype=float))
        q_off += n
        s_off += ns
        c_off += len(m.contacts)
        e_off += p.kind.shape[0]
        nnz_off += p.hr_v.shape[0]
    vm = engine.EngineModel(**{k: np.ascontiguousarray(np.concatenate(v, axis=0))
                               for k, v in cols.items()})
    s_init = np.zeros(s_off + 1)
    s_init[:s_off] = np.concatenate(s_all) if s_all else np.zeros(0)
    return vm, s_off, s_init


def _structure_vars(structures: Sequence[Any], eta: np.ndarray, dtype: str) -> dict[str, Any]:
    """The structures' outputs at their stations over time (recovered from ``eta``)."""
    if not structures:
        return {}
    eta = np.asarray(eta, dtype=float)
    # the outputs some structure has (a beam without a strain depth has no strain)
    keys = [k for k in ("displacement", "bending_moment", "strain")
            if any(k in st.recovery for st in structures)]
    total = sum(st.stations.size for st in structures)
    # every structure's outputs written into its columns of one array per output (no copies
    # to concatenate); NaN where a structure has no such output
    full = {k: np.empty((eta.shape[0], total)) for k in keys}
    stations, names = [], []
    m0 = c0 = 0
    for st in structures:
        ns = st.stations.size
        cols = {k: v[:, c0:c0 + ns] for k, v in full.items()}
        st.recover(eta[:, m0:m0 + st.n_modes], out=cols)
        for k in keys:
            if k not in st.recovery:
                cols[k][...] = np.nan
        m0 += st.n_modes
        c0 += ns
        stations.append(st.stations)
        names += [st.description.name or f"structure{len(names)}"] * ns
    return {"station": np.concatenate(stations), "station_structure": names,
            **{k: v.astype(dtype, copy=False) for k, v in full.items()}}


def quasi_static_midspans(structure: Any, model: VehicleModel, position: np.ndarray,
                          lateral: float = 0.0) -> np.ndarray:
    """Mid-span deflections (m, upward positive; time x span) of ``structure`` under the
    vehicle's static tyre loads at its positions ``position`` (its reference point along the
    road, m): the vehicle crawling over it at quasi-static speed, by the modal static solution
    ``w_mid = sum_c F_c sum_i phi_i(mid) phi_i(X_c) / omega_i^2`` with the structure's modes
    (its static influence lines; the cubic part of a nonlinear foundation left out)."""
    assert model.x_static is not None
    loads = []
    for e, x in zip(model.elements, model.x_static, strict=True):
        if e.role == "tire":
            c = model.contacts[e.contact]
            loads.append((c.offset, lateral + c.lateral, model.static_force(e, float(x))))
    pos = np.asarray(position, dtype=float)
    plate = structure.description.type == "plate"
    out = np.zeros((pos.size, len(structure.midspans)))
    for k, mid in enumerate(structure.midspans):
        for off, y, f in loads:
            xg, g = structure.static_influence(mid, y if plate else None)
            xl = pos + off - structure.start
            on = (xl >= 0.0) & (xl <= structure.length)
            if plate:  # a tyre beside the plate does not load it
                d = structure.description
                on &= abs(y - d.y_center) <= 0.5 * d.width
            out[:, k] += np.where(on, np.interp(xl, xg, g), 0.0) * f
    return out


def _structure_extra(structures: Sequence[Any], sv: dict[str, Any], quasi_static: Any,
                     w_contact: np.ndarray
                     ) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The structures' variables, coordinates and attributes for a vehicle's dataset
    (``quasi_static``: the run's crawling reference of the mid-spans, time x span)."""
    units = {"displacement": ("m", "structure deflection at the station, upward positive"),
             "bending_moment": ("N m", "bending moment at the station (plates: per metre)"),
             "strain": ("1", "strain at the bottom of the top layer")}
    data: dict[str, Any] = {}
    for key, (unit, name) in units.items():
        if key not in sv:  # no structure of the run has it
            continue
        arr = sv[key]
        data[f"structure_{key}"] = (("time", "station"), arr, {"units": unit, "long_name": name})
    spans = [f"{st.description.name or 'structure'}:{k}" for st in structures
             for k in range(len(st.midspans))]
    data["structure_deflection_at_contact"] = (
        ("time", "contact"), w_contact, {"units": "m", "long_name": "structure deflection "
                                         "under the tyre, upward positive (0 on rigid road)"})
    data["structure_quasi_static_midspan"] = (
        ("time", "span"), quasi_static,
        {"units": "m", "long_name": "mid-span deflection under the static tyre loads of every "
         "vehicle of the run at its position (crawling), upward positive"})
    mids = np.concatenate([np.asarray(st.midspan_stations) + sum(
        s2.stations.size for s2 in structures[:k]) for k, st in enumerate(structures)])
    coords = {"station": ("station", sv["station"], {"units": "m", "long_name":
                                                      "station from the structure's start"}),
              "station_structure": ("station", sv["station_structure"]),
              "span": ("span", spans), "span_station": ("span", mids)}
    attrs = {"structures": json.dumps([st.summary() for st in structures], default=float)}
    return data, coords, attrs


def _coupling_vars(model: VehicleModel, qdd: np.ndarray, fe: np.ndarray) -> dict[str, Any]:
    """The constraint forces of the couplings over time (kingpin loads, N; roll moments, N m)."""
    if model.couplings is None:
        return {}
    lam = model.couplings.loads(np.asarray(qdd, dtype=float), np.asarray(fe, dtype=float))
    return {"coupling_force": (("time", "coupling"), lam.astype(fe.dtype), {
        "units": "N or N m", "long_name": "constraint force of a coupling: the kingpin load "
        "(upward on the towed unit, static included) or the roll moment of a roll-rigid fifth "
        "wheel"})}


def build_dataset(model: VehicleModel, profile: Any, t: np.ndarray, q: np.ndarray,
                  qd: np.ndarray, qdd: np.ndarray, xe: np.ndarray, fe: np.ndarray,
                  road: np.ndarray, meta: dict[str, Any],
                  extra: tuple[dict[str, Any], dict[str, Any], dict[str, Any]] | None = None
                  ) -> xr.Dataset:
    """Label the engine's raw outputs (also used by the ``solve_ivp`` reference); ``extra``:
    further ``(data_vars, coords, attrs)`` built into the same dataset (the structures')."""
    return run_record(model, profile, t, q, qd, qdd, xe, fe, road, meta, extra).to_dataset()


def _point_table(model: VehicleModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points' coordinate combinations (``model.points``) as rows ``ptr`` of ``(idx,
    coef)`` pairs, in the rows' order."""
    ptr = [0]
    idx: list[int] = []
    coef: list[float] = []
    for row in model.points.values():
        idx += [int(j) for j in row]
        coef += [float(c) for c in row.values()]
        ptr.append(len(idx))
    return np.array(ptr, np.int64), np.array(idx, np.int64), np.array(coef, float)


@njit(cache=True)
def _point_rows(a: np.ndarray, ptr: np.ndarray, idx: np.ndarray, coef: np.ndarray,
                out: np.ndarray) -> None:
    """``out[k, t] = sum_i coef[i] a[t, idx[i]]`` over row ``k``'s pairs, in their order, from
    0 (each product and sum rounded, no fused multiply-add: the bits of the numpy row sums this
    replaced); ``a`` is a ``(time, dof)`` history (float32 or float64), ``out`` float64. Term
    by term along the time (each row's sums in the same order; a unit-stride loop over the
    output row)."""
    nt = a.shape[0]
    for k in range(out.shape[0]):
        for t in range(nt):
            out[k, t] = 0.0
        for i in range(ptr[k], ptr[k + 1]):
            c = coef[i]
            j = idx[i]
            for t in range(nt):
                out[k, t] += c * np.float64(a[t, j])


def run_record(model: VehicleModel, profile: Any, t: np.ndarray, q: np.ndarray,
               qd: np.ndarray, qdd: np.ndarray, xe: np.ndarray, fe: np.ndarray,
               road: np.ndarray, meta: dict[str, Any],
               extra: tuple[dict[str, Any], dict[str, Any], dict[str, Any]] | None = None
               ) -> RunRecord:
    """The labelled outputs of :func:`build_dataset` as a :class:`RunRecord` (no xarray)."""
    assert model.x_static is not None
    names = [e.name for e in model.elements]
    tires = [i for i, e in enumerate(model.elements) if e.role == "tire"]
    xe -= model.x_static[None, :].astype(xe.dtype)  # in place: deflection from static
    # a copy, negated in place; by take, C-ordered (indexing the columns gives a
    # Fortran-ordered copy, several times slower to make and to read by rows)
    tf = np.take(fe, tires, axis=1)
    np.negative(tf, out=tf)
    data: dict[str, Any] = {
        "displacement": (("time", "dof"), q, {"units": "m or rad",
                                              "long_name": "displacement from static"}),
        "velocity": (("time", "dof"), qd, {"units": "m/s or rad/s"}),
        "acceleration": (("time", "dof"), qdd, {"units": "m/s^2 or rad/s^2"}),
        "deflection": (("time", "element"), xe,
                       {"units": "m", "long_name": "element deflection from static, "
                        "extension positive"}),
        "force": (("time", "element"), fe, {"units": "N", "long_name": "element force, "
                                            "tension positive (static included)"}),
        "static_force": (("element",), np.array(
            [model.static_force(e, float(x)) for e, x in zip(model.elements, model.x_static,
                                                              strict=True)]), {"units": "N"}),
        "tire_force": (("time", "tire"), tf, {"units": "N", "long_name": "tyre load, "
                                              "compression positive (static included)"}),
        "lift_off": (("time", "tire"), tf <= 0.0, {"long_name": "tyre off the ground"}),
        **_coupling_vars(model, qdd, fe),
        "road": (("time", "contact"), road, {"units": "m",
                                             "long_name": "road elevation under contact"}),
    }
    if model.points:  # rows (point, time), each contiguous, straight from the (time, dof)
        # histories (no transposed copies; no BLAS product: OpenBLAS's threads would spin on
        # for milliseconds after it, doubling the CPU time of a short run)
        ptr, idx, coef = _point_table(model)
        accs = np.empty((len(model.points), t.size))
        disps = np.empty((len(model.points), t.size))
        _point_rows(qdd, ptr, idx, coef, accs)
        _point_rows(q, ptr, idx, coef, disps)
        for k, pname in enumerate(model.points):
            data[f"accel_{pname}"] = ("time", accs[k], {"units": "m/s^2", "long_name":
                                                        f"vertical acceleration at {pname}"})
            data[f"disp_{pname}"] = ("time", disps[k], {"units": "m"})
    if "position" in meta:
        data["position"] = ("time", np.asarray(meta["position"])[: t.size],
                            {"units": "m", "long_name": "body CG position along the road"})
    elem_axle = [e.axle or "" for e in model.elements]
    coupling_coords = ({"coupling": ("coupling", list(model.couplings.names))}
                       if model.couplings is not None else {})
    coords = {"time": ("time", t, {"units": "s"}),
              "dof": ("dof", model.dofs),
              "element": ("element", names),
              "contact": ("contact", [c.name for c in model.contacts]),
              "tire": ("tire", [names[i] for i in tires]),
              "element_axle": ("element", elem_axle),
              "element_role": ("element", [e.role for e in model.elements]),
              "element_side": ("element", [e.side or "" for e in model.elements]),
              "element_unit": ("element", [e.unit or "" for e in model.elements]),
              **coupling_coords,
              "tire_axle": ("tire", [elem_axle[i] for i in tires])}
    if extra is not None:
        data.update(extra[0])
        coords.update(extra[1])
    pm = getattr(profile, "meta", {}) or {}
    attrs = {
        "truckdyn_kind": "run",
        "vehicle": model.name,
        "mode": model.mode,
        "laden": int(bool(model.meta.get("laden", False))),
        "axles": json.dumps(model.axles),
        "static_loads_N": json.dumps(model.static_loads),
        "coupling_loads_N": json.dumps(model.coupling_static),
        "axle_units": json.dumps(model.meta.get("axle_units", {})),
        "axle_groups": json.dumps(model.meta.get("groups", {})),
        "model_kind": "linear" if model.is_linear() else "nonlinear",
        "vehicle_config": json.dumps(model.meta.get("config", {}), default=str),
        "road": json.dumps({k: v for k, v in pm.items()}, default=str),
        "seed": -1 if meta.get("seed") is None else int(meta["seed"]),
        "speed_m_s": float(meta["speed"]) if meta.get("speed") is not None else float("nan"),
        "dt_s": float(meta["dt"]),
        "output_dt_s": float(meta["output_dt"]),
        "scheme": str(meta.get("scheme", "rk4")),
        **({} if extra is None else extra[2]),
    }
    return RunRecord(data, coords, attrs)  # to_dataset: one construction, no per-variable merge
