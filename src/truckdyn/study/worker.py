"""What a worker process does: run chunks of scenarios, keep assembled vehicles and roads.

The same functions run in the local process pool and on Dask workers. A worker keeps the last
assembled vehicles (keyed by vehicle and overrides) and generated roads in small LRU caches, so
a chunk of scenarios that share a vehicle pays its assembly, static equilibrium and time-step
check once; the compiled engine is loaded once per process (:func:`warm_up`).

Every scenario is run inside ``try``: an error (bad parameter value, diverging run, a bug) becomes
a ``failed`` result with its message and the chunk goes on.
"""

from __future__ import annotations

import os
import signal
import socket
import threading
import time
from collections import OrderedDict
from typing import Any

from truckdyn.study.vehicles import build_model, canonical_json

MODEL_CACHE = 32
ROAD_CACHE = 8
STRUCTURE_CACHE = 8
_MODELS: OrderedDict[str, Any] = OrderedDict()
_ROADS: OrderedDict[str, Any] = OrderedDict()
_STRUCTURES: OrderedDict[str, Any] = OrderedDict()
_WARM = {"done": False}


def _lru_get(cache: OrderedDict[str, Any], key: str) -> Any:
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    return None


def _lru_put(cache: OrderedDict[str, Any], key: str, value: Any, size: int) -> None:
    cache[key] = value
    cache.move_to_end(key)
    while len(cache) > size:
        cache.popitem(last=False)


def get_model(settings: dict[str, Any], sc: dict[str, Any]) -> tuple[Any, float]:
    """The assembled model of a scenario's vehicle and overrides, and its time step (checked
    once; with ``dt_auto`` the largest stable step up to ``dt``)."""
    from truckdyn.solve.stability import check_time_step, stable_step

    v = settings["vehicles"][sc["vehicle"]]
    key = canonical_json([sc["vehicle"], v["raw"], v["laden"], v["linear"], sc["overrides"],
                          settings["dt"], bool(settings.get("dt_auto")),
                          settings.get("output_dt"), settings.get("scheme", "rk4")])
    got = _lru_get(_MODELS, key)
    if got is None:
        model = build_model(v, sc["overrides"])
        if model.x_static is None:
            model.equilibrium()
        dt = float(settings["dt"])
        scheme = settings.get("scheme", "rk4")
        if settings.get("dt_auto"):
            out_dt = settings["output_dt"] or max(dt, 0.004)
            dt = stable_step(model, dt, out_dt, scheme)
        check_time_step(model, dt, scheme)
        got = (model, dt)
        _lru_put(_MODELS, key, got, MODEL_CACHE)
    return got


def get_structure(settings: dict[str, Any], overrides: dict[str, Any]) -> Any:
    """The reduced structure of a scenario (its description with the ``structure.*``
    overrides), or None in a study without one (cached: the modes are computed once)."""
    from truckdyn.study.structures import build_structure_model, structure_key

    payload = settings.get("structure")
    if payload is None:
        return None
    key = structure_key(payload, overrides)
    got = _lru_get(_STRUCTURES, key)
    if got is None:
        got = build_structure_model(payload, overrides)
        _lru_put(_STRUCTURES, key, got, STRUCTURE_CACHE)
    return got


def get_road(settings: dict[str, Any], sc: dict[str, Any], model: Any,
             travel: float | None = None, start: float | None = None) -> Any:
    """The road of a scenario: its class and seed, long enough for the run (cached); with a
    ``start`` it begins under the rearmost tyre there; None for a smooth road (``flat``)."""
    from truckdyn.road.generate import generate_profile
    from truckdyn.study.spec import road_length
    from truckdyn.study.structures import FLAT

    if sc["road_class"] == FLAT:
        return None
    r = settings["road"]
    spatial = model.mode == "spatial"
    offs = [c.offset for c in model.contacts]
    if travel is None:
        travel = sc["speed"] * sc["duration"]
    length = r["length"] or road_length(travel, offs, r["dx"])
    n_tracks = 2 if spatial else 1
    track = float(model.meta.get("track_width", 2.0)) if spatial else None
    key = canonical_json([sc["road_class"], sc["seed"], length, n_tracks, track, r])
    prof = _lru_get(_ROADS, key)
    if prof is None:
        kw: dict[str, Any] = {}
        if r.get("coherence") is not None and spatial:
            kw["coherence"] = r["coherence"]
        prof = generate_profile(road_class=sc["road_class"], length=length, dx=r["dx"],
                                method=r["method"], n_tracks=n_tracks, track_width=track,
                                seed=int(sc["seed"]), **kw)
        _lru_put(_ROADS, key, prof, ROAD_CACHE)
    if start is not None:
        prof = prof.shifted(start - (max(offs) - min(offs)))
    return prof


def flatten_metrics(ds: Any, wanted: list[str] | None = None) -> dict[str, float]:
    """Metrics of a run as flat names (``body.accel_rms_m_s2``, ``axles.middle.dlc``, ...).

    :func:`truckdyn.solve.summary.run_metrics` (the one definition, with its settling skip)
    flattened: ``wanted=None`` gives the default metrics (``body.*`` and the per-axle
    :data:`~truckdyn.study.vehicles.AXLE_METRICS`); with ``wanted`` the names asked for, among
    them the extras ``axles.<axle>.dlsf``, the ISO 2631-1 ride metrics ``ride.<point>.*`` and
    the controlled dampers' ``control.<damper>.*``.
    """
    from truckdyn.solve.summary import flatten, run_metrics
    from truckdyn.study.vehicles import AXLE_METRICS

    m = run_metrics(ds)
    flat = flatten({k: m[k] for k in ("body", "axles", "ride", "structure", "control")
                    if k in m})
    if wanted is None:
        return {k: v for k, v in flat.items() if k.startswith("body.") or (
            k.startswith("axles.") and k.rsplit(".", 1)[1] in AXLE_METRICS) or (
            k.startswith("structure.") and not k.startswith("structure.quasi_static")
            and not k.startswith("structure.max_b") and not k.startswith("structure.max_s"))}
    want = set(wanted)
    return {k: v for k, v in flat.items() if k in want}


def run_scenario(settings: dict[str, Any], sc: dict[str, Any]) -> dict[str, Any]:
    """Run one scenario; never raises: errors become ``status = "failed"`` with the message."""
    from truckdyn.solve.simulate import simulate

    t0 = time.perf_counter()
    out = _result_head(sc)
    try:
        from truckdyn.study.structures import run_travel, split_overrides

        veh_over, st_over = split_overrides(sc["overrides"])
        model, dt = get_model(settings, {**sc, "overrides": veh_over})
        out["dt_s"] = dt
        structure = get_structure(settings, st_over)
        start, travel = run_travel(model, sc["speed"], sc["duration"], structure,
                                   (settings.get("structure") or {}).get("start"))
        prof = get_road(settings, sc, model, travel, start)
        kw: dict[str, Any] = {"scheme": settings.get("scheme", "rk4")}
        length: dict[str, Any] = {"duration": sc["duration"]}
        if structure is not None:
            kw.update(structure=structure, start=start)
            if sc["duration"] is None:
                length = {"distance": travel}
            if not structure.damping_diagonal:  # RK4 modes: their step limit with the tyres
                from truckdyn.solve.simulate import _tire_stiffness
                from truckdyn.structure import check_modes_for_step

                check_modes_for_step([structure], dt, contact_stiffness=_tire_stiffness([model]))
        if settings.get("dt_auto"):
            from truckdyn.solve.auto_step import simulate_auto

            # a diverged run is retried with half the step (up to 3 times); the step used is
            # the row's dt_s
            ds = simulate_auto(model, prof, sc["speed"], dt_max=float(settings["dt"]),
                               output_dt=settings["output_dt"] or max(float(settings["dt"]),
                                                                       0.004),
                               dt_first=dt, check_dt=False, seed=int(sc["seed"]), **length,
                               **kw)
            out["dt_s"] = float(ds.attrs["dt_s"])
        else:
            ds = simulate(model, prof, sc["speed"], dt=dt, output_dt=settings["output_dt"],
                          check_dt=False, seed=int(sc["seed"]), as_record=_as_record(settings),
                          **length, **kw)
        _result_body(settings, sc, ds, out)
    except Exception as exc:
        _result_failed(out, exc)
    return _result_tail(out, time.perf_counter() - t0)


def _as_record(settings: dict[str, Any]) -> bool:
    """Whether a scenario's run may stay a :class:`~truckdyn.solve.record.RunRecord` (its
    metrics are the same numbers; no xarray dataset is built): when the study keeps no
    histories."""
    return not settings.get("keep")


def _result_head(sc: dict[str, Any]) -> dict[str, Any]:
    return {"id": sc["id"], "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _result_body(settings: dict[str, Any], sc: dict[str, Any], ds: Any,
                 out: dict[str, Any]) -> None:
    """A scenario's result from its run's dataset ``ds``: metrics (and the history)."""
    out["duration_s"] = float(ds["time"].values[-1])
    metrics = flatten_metrics(ds, settings["metrics"])
    out.update(status="ok", metrics=metrics)
    if settings.get("keep"):
        ds.attrs["study_scenario_id"] = sc["id"]
        ds.attrs["study_overrides"] = canonical_json(sc["overrides"])
        ds.attrs["road_class"] = sc["road_class"]
        out["history"] = ds


def _result_failed(out: dict[str, Any], exc: Exception) -> None:
    from truckdyn.errors import TruckdynError

    if isinstance(exc, TruckdynError):
        out.update(status="failed", error=str(exc))
    else:  # a bug or a library error: keep the study going, report it
        out.update(status="failed", error=f"{type(exc).__name__}: {exc}")


def _result_tail(out: dict[str, Any], elapsed: float) -> dict[str, Any]:
    out["elapsed_s"] = elapsed
    out["finished_at"] = time.time()
    return out


def lane_key(settings: dict[str, Any], sc: dict[str, Any]) -> str | None:
    """The batch a scenario can share with others of the same vehicle and overrides (each
    lane its own road, speed and duration: :func:`truckdyn.solve.simulate.simulate_lanes`),
    or None: a study with a structure, an automatic step or the exponential scheme runs one
    scenario per call."""
    if (settings.get("structure") is not None or settings.get("dt_auto")
            or settings.get("scheme", "rk4") != "rk4" or sc["duration"] is None):
        return None
    return canonical_json([sc["vehicle"], sc["overrides"]])


def run_lanes(settings: dict[str, Any], group: list[dict[str, Any]]
              ) -> dict[str, dict[str, Any]]:
    """Run scenarios of one :func:`lane_key` in the lanes of the engine; their results by id.

    Each result is what :func:`run_scenario` gives for its scenario (the same bits), but for
    ``elapsed_s``: the group's time shared out. Scenarios whose model, road or run fails to
    prepare come back as ``failed`` with their own message, as from :func:`run_scenario`."""
    from truckdyn.solve.simulate import simulate_lanes
    from truckdyn.study.structures import run_travel, split_overrides

    t0 = time.perf_counter()
    sc0 = group[0]
    model, dt = get_model(settings, {**sc0, "overrides": split_overrides(sc0["overrides"])[0]})
    heads = [{**_result_head(sc), "dt_s": dt} for sc in group]
    roads: list[Any] = []
    runs: list[tuple[int, dict[str, Any]]] = []
    for k, sc in enumerate(group):
        try:
            roads.append(get_road(settings, sc, model,
                                  run_travel(model, sc["speed"], sc["duration"])[1]))
            runs.append((k, sc))
        except Exception as exc:
            _result_failed(heads[k], exc)
    got = simulate_lanes(model, roads, [sc["speed"] for _, sc in runs],
                         [sc["duration"] for _, sc in runs],
                         dt=dt, output_dt=settings["output_dt"], check_dt=False,
                         seeds=[int(sc["seed"]) for _, sc in runs], errors="return",
                         as_record=_as_record(settings))
    for (k, sc), ds in zip(runs, got, strict=True):
        try:
            if isinstance(ds, Exception):
                raise ds
            _result_body(settings, sc, ds, heads[k])
        except Exception as exc:
            _result_failed(heads[k], exc)
    share = (time.perf_counter() - t0) / len(group)
    return {h["id"]: _result_tail(h, share) for h in heads}


def run_chunk(settings: dict[str, Any], scenarios: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Run a chunk of scenarios (the unit of work sent to a worker); results in its order.

    Scenarios of the same vehicle, overrides and duration (:func:`lane_key`) run in the
    engine's lanes, several per compiled call (:func:`run_lanes`); the others, and every
    scenario of a group whose model fails to build, one by one (:func:`run_scenario`)."""
    from truckdyn.solve.lanes import MIN_LANES

    groups: dict[str, list[dict[str, Any]]] = {}
    for sc in scenarios:
        key = lane_key(settings, sc)
        if key is not None:
            groups.setdefault(key, []).append(sc)
    done: dict[str, dict[str, Any]] = {}
    for group in groups.values():
        if len(group) >= MIN_LANES:
            try:
                done.update(run_lanes(settings, group))
            except Exception:  # each scenario of the group then reports its own error
                continue
    return [done.get(sc["id"]) or run_scenario(settings, sc) for sc in scenarios]


def warm_up() -> float:
    """Load the compiled engine and its lanes in this process (0.2 s runs of the quarter
    truck), and keep the lanes' output block from batch to batch
    (:func:`truckdyn.solve.lanes.keep_blocks`: a worker runs one after the other); seconds."""
    t0 = time.perf_counter()
    from truckdyn.solve.lanes import keep_blocks

    keep_blocks(True)
    if not _WARM["done"]:
        from truckdyn.road.generate import generate_profile
        from truckdyn.solve.lanes import MIN_LANES
        from truckdyn.solve.simulate import simulate, simulate_lanes
        from truckdyn.vehicle.library import load_vehicle

        model = load_vehicle("quarter-truck")
        prof = generate_profile(road_class="C", length=20.0, seed=0)
        simulate(model, prof, 10.0, duration=0.2, dt=4e-3, check_dt=False)
        simulate_lanes(model, [prof] * MIN_LANES, [10.0] * MIN_LANES, 0.2, dt=4e-3,
                       check_dt=False, as_record=True)
        _WARM["done"] = True
    return time.perf_counter() - t0


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, counts as dead)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
        return state not in ("Z", "X")
    except (OSError, IndexError):
        return True  # no /proc: trust kill(pid, 0)


def _watch_client(pid: int, period: float = 0.5) -> None:
    while True:
        time.sleep(period)
        if not process_alive(pid):  # the client died: this worker is an orphan, leave now
            os._exit(3)


def init_local_worker(client_pid: int) -> None:
    """Initializer of the local pool's processes.

    Ignores Ctrl-C (the client stops the pool), exits when the client process dies (so a killed
    client leaves no orphan workers; their parent is the fork server, which itself lives as long
    as its children) and loads the engine.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_client, args=(client_pid,), daemon=True).start()
    warm_up()


def worker_info() -> dict[str, Any]:
    """Host and pid of this worker (tests and diagnostics)."""
    return {"host": socket.gethostname(), "pid": os.getpid()}


__all__ = ["flatten_metrics", "get_model", "get_road", "init_local_worker", "run_chunk",
           "run_scenario", "warm_up"]
