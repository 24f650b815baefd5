"""The life of a road: passes in epochs, the profile updated from the permanent deformation.

:func:`run_wear` is the loop. For every epoch (the time between two profile updates) it samples
``passes_per_update`` passes of the traffic (:func:`~truckdyn.wear.traffic.sample_pass`), runs
them in chunks on a study executor (local process pool or Dask) against the current profile,
writes each finished chunk (its sums first, then its rows) to the store, and at the end of the
epoch adds the epoch's sums to the road's, turns the strain-hardening sums into the permanent
deformation of every rutting sublayer (:mod:`truckdyn.damage.transfer`), lowers each wheel
path's profile by the rut depth along the section (so it varies along the road with the dynamic
loads), computes the IRI per segment and writes the epoch's state. Each simulated pass stands for
``w = (vehicles in the epoch) / (passes simulated)`` real vehicles (a failed pass's share goes
to the others of its epoch).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from truckdyn.errors import InputError
from truckdyn.study.vehicles import digest
from truckdyn.wear import passes as P
from truckdyn.wear.store import WearStore
from truckdyn.wear.traffic import MAX_PASSES, Traffic, epochs, sample_pass

#: length over which the rut is tapered in before the section (m)
RUT_TAPER = 20.0
#: the version of how a life is computed, in the store's fingerprint: raised when a change
#: gives other results for the same inputs, so that a store is never resumed across it (2: the
#: first year's volume is vehicles_per_day x 365, and the rut is tapered to its ends' values)
RESULTS_VERSION = 2
IRI_SEGMENT = 100.0


# ---------------------------------------------------------------------------------- the road
def parse_road(spec: str | None, traffic: Traffic, length: float) -> Any:
    """The initial road: a profile CSV file, ``flat``, or an ISO 8608 class with options
    (``C``, ``C:seed=3``); generated roads have two tracks and the isotropic coherence."""
    from truckdyn.road import flat_profile, generate_profile, read_profile_csv

    spec = spec if spec is not None else str(traffic.road.get("profile", "C"))
    text = spec.strip()
    p = Path(text)
    if p.suffix.lower() == ".csv" or p.exists():
        if not p.exists() and traffic.path is not None and (traffic.path.parent / p).exists():
            p = traffic.path.parent / p
        prof = read_profile_csv(p)
        if prof.length < length:
            raise InputError(f"--road {p}: {prof.length:.0f} m long, the run needs "
                             f"{length:.0f} m (run-in, section and the longest vehicle)")
        return prof, {"road": str(p), "digest": digest(np.asarray(prof.z).tolist(), 16)}
    name, _, opts = text.partition(":")
    kw: dict[str, Any] = {}
    for item in filter(None, (s.strip() for s in opts.split(","))):
        k, _, v = item.partition("=")
        if k not in ("seed", "dx"):
            raise InputError(f"--road {spec}: unknown option {k!r} (seed, dx)")
        try:
            kw[k] = int(v) if k == "seed" else float(v)
        except ValueError:
            raise InputError(f"--road {spec}: {k}={v!r} is not a number") from None
    seed = int(kw.get("seed", traffic.road.get("seed", 1)))
    dx = float(kw.get("dx", 0.05))
    track = 1.8
    if name.lower() == "flat":
        prof = flat_profile(length, dx, n_tracks=2, track_width=track)
    else:
        try:
            prof = generate_profile(road_class=name.upper(), length=length, dx=dx, n_tracks=2,
                                    track_width=track, seed=seed)
        except InputError as exc:
            raise InputError(f"--road {spec}: {exc}") from None
    return prof, {"road": text, "class": name.upper(), "seed": seed, "dx": dx}


# ---------------------------------------------------------------------------------- setup
@dataclass
class Setup:
    traffic: Traffic
    profile: Any
    road_info: dict[str, Any]
    epochs: list[tuple[float, float]]
    passes_per_update: int
    base: dict[str, Any]
    fingerprint: str
    sublayers: list[tuple[float, float, int]]

    @property
    def total_passes(self) -> int:
        return self.passes_per_update * len(self.epochs)


def prepare(traffic: Traffic, road: str | None = None, years: float | None = None,
            passes_per_update: int | None = None) -> Setup:
    """Resolve vehicles, tabulate the pavement response, build the road and the settings."""
    from truckdyn.damage.pavement import parse_pavement, response_table
    from truckdyn.study.vehicles import build_model, resolve_vehicle

    where = str(traffic.path or traffic.name)
    try:
        pav = parse_pavement(traffic.pavement, "pavement",
                             traffic.path.parent if traffic.path else None)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    vehicles = []
    longest = 0.0
    static_wheels: list[tuple[float, str, dict[str, Any]]] = []
    for t in traffic.types:
        try:
            info = resolve_vehicle(t.source, traffic.path.parent if traffic.path else None)
        except InputError as exc:
            raise InputError(f"{where}: vehicles '{t.name}'.vehicle: {exc}") from None
        v = info.payload()
        model = build_model(v)
        offs = [c.offset for c in model.contacts]
        longest = max(longest, max(offs) - min(offs))
        n_side = 2.0  # an axle is two wheels (a planar model's axle load is split too)
        for i, a in enumerate(model.axles):
            static_wheels.append((model.static_loads[a] / n_side,
                                  t.tyres["front"] if i == 0 else t.tyres["rear"], t.tyres))
        v["tyres"] = t.tyres
        v["digest"] = info.digest
        vehicles.append(v)
    sec = traffic.section
    x_end = sec["start"] + sec["length"]
    length = x_end + longest + 30.0
    prof, road_info = parse_road(road, traffic, length)
    if prof.n_tracks != 2:
        prof = prof.replace(z=np.vstack([prof.z[0], prof.z[0]]), track_width=1.8)
    x0 = float(prof.x0)
    grid = np.arange(sec["start"], x_end + 1e-9, sec["grid"]) + x0
    eps = epochs(traffic, years)
    ppu = int(passes_per_update or traffic.life["passes_per_update"])
    if not 1 <= ppu <= MAX_PASSES:
        raise InputError(f"--passes: from 1 to {MAX_PASSES} passes per profile update, got {ppu}")
    if ppu < 1:
        raise InputError(f"--passes: at least 1 pass per update, got {ppu}")
    tab = response_table(pav)
    _check_static_strains(tab, static_wheels)
    subs = pav.sublayers()
    laws = [(pav.rut[li].law.c, pav.rut[li].law.b) for _z, _h, li in subs]
    base = {"vehicles": vehicles, "table": tab.to_dict(), "rut_laws": laws,
            "lateral": list(P.LATERAL), "grid": grid, "grid_dx": sec["grid"],
            "dt": traffic.life["dt"]}
    fp_in = {"traffic": traffic.to_dict(), "vehicles": [v["digest"] for v in vehicles],
             "road": road_info, "years": [e[1] for e in eps], "ppu": ppu,
             "pavement": {"layers": [vars(lay) for lay in pav.structure.layers],
                          "p": pav.tyre_pressure, "T": pav.temperature_c,
                          "depth": pav.subgrade_depth, "laws": laws,
                          **({"plate": pav.plate_raw} if pav.plate_raw is not None else {})},
             "lateral": list(P.LATERAL), "exponents": list(P.EXPONENTS),
             "version": RESULTS_VERSION}
    fingerprint = digest(fp_in, 24)
    base["fingerprint"] = fingerprint
    return Setup(traffic=traffic, profile=prof, road_info=road_info, epochs=eps,
                 passes_per_update=ppu, base=base, fingerprint=fingerprint, sublayers=subs)


def _check_static_strains(tab: Any, wheels: list[tuple[float, str, dict[str, Any]]]) -> None:
    """Warn when the fleet's static wheel loads already put the fatigue or subgrade laws
    outside their calibrated strain ranges (dynamic loads spread around these)."""
    from truckdyn.damage.transfer import check_range

    et_all, ec_all = [], []
    for load, kind, ty in wheels:
        offs = [-0.5 * ty["dual_spacing"], 0.5 * ty["dual_spacing"]] if kind == "dual" else [0.0]
        et, ec, _er = tab.wheel_tables(offs)
        f = load / len(offs)
        et_all.append(float(np.interp(f, tab.loads, et)))
        ec_all.append(float(np.interp(f, tab.loads, ec)))
    check_range("ai_fatigue.strain", et_all)
    check_range("ai_subgrade.strain", ec_all)


def pass_id(setup: Setup, epoch: int, index: int) -> str:
    return digest([setup.fingerprint, epoch, index], 20)


def plan_epoch(setup: Setup, epoch: int) -> list[dict[str, Any]]:
    out = []
    for i in range(setup.passes_per_update):
        s = sample_pass(setup.traffic, epoch, i)
        s.update(id=pass_id(setup, epoch, i), epoch=epoch, index=i)
        out.append(s)
    return out


# ---------------------------------------------------------------------------------- state
def rut_along(setup: Setup, sums: dict[str, np.ndarray]) -> np.ndarray:
    """Permanent deformation of the surface (m, positive down) per path, lateral point and
    grid point: sum over sublayers of thickness times the power-law strain."""
    out = np.zeros(sums["rut"].shape[:2] + sums["rut"].shape[3:])
    for s, ((c, b), (_z, h, _li)) in enumerate(zip(setup.base["rut_laws"], setup.sublayers,
                                                   strict=True)):
        out += h * c * np.clip(sums["rut"][:, :, s, :], 0.0, None) ** b
    return out


def centre_index() -> int:
    return list(P.LATERAL).index(0.0)


def updated_profile(setup: Setup, rut_centre: np.ndarray) -> Any:
    """The initial profile lowered by the rut depth of each path's centre line (m, (2, n_x))
    along the section; before the section the rut at its start is tapered in (a half cosine
    over :data:`RUT_TAPER`), after it the rut at its end is held: no step at either end (a
    step to the mean rut there loaded the section's first point by a few per cent)."""
    prof = setup.profile
    x = np.asarray(prof.x)
    grid = setup.base["grid"]
    z = np.array(prof.z, dtype=float, copy=True)
    for t in range(2):
        r = rut_centre[t]
        d = np.interp(x, grid, r)  # r[0] before the section, r[-1] after it
        before = x < grid[0]
        ramp = np.clip((x - (grid[0] - RUT_TAPER)) / RUT_TAPER, 0.0, 1.0)
        d[before] = float(r[0]) * (0.5 - 0.5 * np.cos(np.pi * ramp[before]))
        z[t] -= d
    return prof.replace(z=z)


def section_iri(setup: Setup, prof: Any) -> dict[str, Any]:
    from truckdyn.road.iri import iri

    grid = setup.base["grid"]
    sec = prof.crop(float(grid[0]), float(grid[-1]))
    res = [iri(sec, t, IRI_SEGMENT) for t in range(2)]
    return {"iri_m_per_km": float(np.mean([r.overall for r in res])),
            "iri_tracks": [r.overall for r in res],
            "iri_segments": [r.segments.tolist() for r in res],
            "iri_segment_start": res[0].segment_start.tolist()}


def _summary(setup: Setup, k: int, sums: dict[str, np.ndarray], prof: Any, n_ok: int,
             n_failed: int, elapsed: float) -> dict[str, Any]:
    rut = rut_along(setup, sums)
    per_path = rut.max(axis=1).mean(axis=1)  # max across the path, mean along the section
    years = setup.epochs[k - 1][1] if k > 0 else 0.0
    fat = sums["fatigue"].max(axis=1)
    out = {"epoch": k, "years": years, "passes": int(sums["passes"]),
           "traffic_vehicles": float(sums["weight"]), "esal": float(sums["esal"]),
           "esal_static": float(sums["esal_static"]),
           "rut_depth_mm": 1000.0 * float(per_path.mean()),
           "rut_depth_paths_mm": (1000.0 * per_path).tolist(),
           "rut_depth_max_mm": 1000.0 * float(rut.max(axis=1).max()),
           "fatigue_damage_mean": float(fat.mean()), "fatigue_damage_max": float(fat.max()),
           "subgrade_damage_max": float(sums["subgrade"].max(axis=1).max()),
           "ok": n_ok, "failed": n_failed, "elapsed_s": elapsed}
    out.update(section_iri(setup, prof))
    return out


# ---------------------------------------------------------------------------------- executors
def _map(executor: Any, settings: dict[str, Any], tasks: list[Any]) -> Iterator[tuple[Any, Any]]:
    """``executor.map_unordered`` with the wear chunk function (the Dask executor's own method
    runs study scenarios only, so its client is used directly)."""
    if getattr(executor, "kind", "") == "dask":
        from distributed import as_completed

        from truckdyn.study.executors import scatter_settings

        client = executor.client
        shared = scatter_settings(client, settings)
        futs = {client.submit(P.run_chunk, shared, t.scenarios, pure=False): t for t in tasks}
        for fut in as_completed(list(futs), loop=client.loop):
            t = futs[fut]
            try:
                yield t, fut.result()
            except Exception as exc:
                yield t, exc
            fut.release()
        return
    yield from executor.map_unordered(settings, tasks, fn=P.run_chunk)


class InlineExecutor:
    """Runs the chunks in this process, one after the other (tests, debugging, tiny runs)."""

    kind = "inline"
    workers = 1

    def start(self) -> None:
        pass

    def close(self, cancel: bool = False) -> None:
        pass

    def map_unordered(self, settings: dict[str, Any], tasks: Any, fn: Any = None
                      ) -> Iterator[tuple[Any, Any]]:
        for t in tasks:
            try:
                yield t, (fn or P.run_chunk)(settings, t.scenarios)
            except Exception as exc:
                yield t, exc


class _Progress:
    def __init__(self, total: int, done: int, enabled: bool | None) -> None:
        self.total, self.done0, self.done = total, done, done
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = self.last = time.perf_counter()

    def update(self, n: int, years: float, final: bool = False) -> None:
        self.done += n
        now = time.perf_counter()
        if not self.enabled or (now - self.last < 3.0 and not final):
            return
        self.last = now
        rate = (self.done - self.done0) / max(now - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        print(f"  wear: {self.done}/{self.total} passes ({100 * self.done / max(self.total, 1):.0f}"
              f" %), {years:.2f} years simulated, {rate:.1f} passes/s, ETA {eta:.0f} s",
              file=sys.stderr, flush=True)


@dataclass
class WearResult:
    store: Path
    summaries: list[dict[str, Any]]
    ran: int
    elapsed: float


def run_wear(setup: Setup, store: str | Path, executor: Any = None,
             chunk_size: int | None = None, progress: bool | None = False) -> WearResult:
    """Run (or resume) the road life of ``setup`` into ``store`` (see the module docstring)."""
    from truckdyn.study.executors import LocalExecutor, Task

    st = WearStore(store)
    info = {"traffic": setup.traffic.name, "traffic_text": setup.traffic.text,
            "road": setup.road_info, "epochs": setup.epochs,
            "passes_per_update": setup.passes_per_update,
            "types": [t.name for t in setup.traffic.types],
            "settings": {"road": setup.road_info, "years": setup.epochs[-1][1],
                         "updates": len(setup.epochs), "passes_per_update":
                         setup.passes_per_update, "traffic": digest(setup.traffic.to_dict(), 12),
                         "vehicles": [v["digest"] for v in setup.base["vehicles"]],
                         "results_version": RESULTS_VERSION},
            "grid": [float(setup.base["grid"][0]), float(setup.base["grid"][-1]),
                     setup.base["grid_dx"]],
            "sublayers": setup.sublayers, "rut_laws": setup.base["rut_laws"],
            "lateral": list(P.LATERAL),
            "exponents": list(P.EXPONENTS)}
    st.check_or_create(setup.fingerprint, info)  # before the lock: a bad store leaves no file
    st.lock()
    try:  # again under the lock: another run may have made the store in between
        st.check_or_create(setup.fingerprint, info)
    except BaseException:
        st.unlock()
        raise
    t_start = time.perf_counter()
    ran = 0
    own = executor is None
    try:
        st.cleanup_tmp()
        n_types = len(setup.traffic.types)
        n_x = len(setup.base["grid"])
        n_sub = len(setup.sublayers)
        done_epochs = st.epoch_summaries()
        if not done_epochs:
            zero = P.empty_sums(n_types, n_x, n_sub)
            st.write_epoch(0, {**zero, "z": setup.profile.z},
                           _summary(setup, 0, zero, setup.profile, 0, 0, 0.0))
            done_epochs = st.epoch_summaries()
        k = len(done_epochs) - 1
        n_ep = len(setup.epochs)
        # the fixed settings go to a file the local workers read once (Dask: inline, scattered)
        from truckdyn.study.store import atomic_write_bytes

        static_path = st.root / "static.npz"
        atomic_write_bytes(static_path, P.static_bytes(setup.base))
        todo_total = setup.total_passes
        rows_all = st.read_rows(["pass_id", "status", "epoch", "chunk_id"])
        bar = _Progress(todo_total, min(todo_total, len(rows_all)), progress)
        if k >= n_ep:
            return WearResult(Path(store), done_epochs, 0, 0.0)
        if executor is None:
            executor = LocalExecutor()
        executor.start()
        for e in range(k, n_ep):
            t_ep = time.perf_counter()
            state = st.read_epoch(e)
            prof = setup.profile.replace(z=state["z"])
            plan = plan_epoch(setup, e)
            rows = rows_all[rows_all["epoch"] == e] if len(rows_all) else rows_all
            have = set(rows["pass_id"]) if len(rows) else set()
            todo = [p for p in plan if p["id"] not in have]
            weight = setup.traffic.volume(*setup.epochs[e]) / setup.passes_per_update
            fixed = (setup.base if getattr(executor, "kind", "") == "dask" else
                     {"static_path": str(static_path.resolve()),
                      "fingerprint": setup.fingerprint})
            settings = {**fixed, "profile": {"x0": prof.x0, "dx": prof.dx,
                                                  "z": np.asarray(prof.z),
                                                  "track_width": prof.track_width},
                        "profile_key": f"{setup.fingerprint}:{e}", "weight": weight}
            # about 8 chunks per worker and epoch (the last ones of an epoch finish about
            # together), at most 50 passes each; but the passes of one vehicle type and
            # payload together, in chunks that can fill the engine's lanes (a chosen chunk
            # size bounds them too)
            size = chunk_size or max(1, min(50, math.ceil(len(todo) / (8 * max(
                getattr(executor, "workers", 1), 1)))))
            ep_rows = [dict(r) for r in rows.to_dict("records")] if len(rows) else []
            tasks = [Task(c) for c in P.pass_chunks(todo, size, chunk_size is None)]
            ep_done = len(have)
            for task, res in _map(executor, settings, tasks):
                if isinstance(res, BaseException):
                    rows_out = [{"pass_id": p["id"], "epoch": e, "index": p["index"],
                                 "vehicle_type": p["type_name"], "status": "failed",
                                 "error": f"{type(res).__name__}: {res}",
                                 "finished_at": time.time()} for p in task.scenarios]
                    cid = ""
                else:
                    rows_out, sums = res
                    cid = digest(sorted(r["pass_id"] for r in rows_out), 20)
                    st.write_chunk(cid, sums)
                for r in rows_out:
                    r["chunk_id"] = cid
                st.write_rows(rows_out)
                ep_rows += [{k2: r.get(k2) for k2 in ("pass_id", "status", "chunk_id")}
                            for r in rows_out]
                ran += len(rows_out)
                ep_done += len(rows_out)
                a, b = setup.epochs[e]
                years_done = a + (b - a) * min(1.0, ep_done / setup.passes_per_update)
                bar.update(len(rows_out), years_done)
            # ---- the end of the epoch: sum its chunks (in a fixed order), update the road
            t_end = time.perf_counter()
            status: dict[str, tuple[str, str]] = {}
            for r in ep_rows:  # one per pass: an ok row wins over a failed one
                if r["pass_id"] not in status or r["status"] == "ok":
                    status[r["pass_id"]] = (str(r["status"]), str(r.get("chunk_id") or ""))
            ok_chunks = {c for stt, c in status.values() if stt == "ok"}
            n_ok = sum(1 for stt, _c in status.values() if stt == "ok")
            n_failed = len(status) - n_ok
            inc = P.empty_sums(n_types, n_x, n_sub)
            for cid in sorted(ok_chunks - {""}):
                P.add_sums(inc, st.read_chunk(cid))
            scale = setup.passes_per_update / n_ok if n_ok else 0.0
            cum = {k2: state[k2] for k2 in inc}
            P.add_sums(cum, inc, scale)
            rut = rut_along(setup, cum)[:, centre_index(), :]
            new_prof = updated_profile(setup, rut)
            summ = _summary(setup, e + 1, cum, new_prof, n_ok, n_failed,
                            time.perf_counter() - t_ep)
            summ["client_update_s"] = time.perf_counter() - t_end
            st.write_epoch(e + 1, {**cum, "z": new_prof.z}, summ)
            st.remove_chunks()
        bar.update(0, setup.epochs[-1][1], final=True)
        return WearResult(Path(store), st.epoch_summaries(), ran,
                          time.perf_counter() - t_start)
    finally:
        if own and executor is not None:
            executor.close()
        st.unlock()


__all__ = ["InlineExecutor", "Setup", "WearResult", "parse_road", "plan_epoch", "prepare",
           "run_wear"]
