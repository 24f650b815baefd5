"""One pass of one vehicle over the section, reduced to sums per road point (worker side).

For a pass: assemble the vehicle at its payload (cached per type and payload step), run
:func:`truckdyn.solve.simulate.simulate` over the run-in and the section at the pass's speed
(the passes of a chunk that share a type and payload: in the engine's lanes, :func:`lane_runs`),
and take every tyre's force at the fixed grid points ``x_k`` of the section: the force
interpolated (linearly in time) at the times the tyre's contact, at ``position(t) + offset``,
passes ``x_k``. Per wheel (the tyres of one axle on one side; a planar model's axle load is
split into two equal wheels), the pass then adds to the per-point sums of a chunk:

- ``agg[n]`` = sum w F^n (aggregate force, N^n) and ``agg_static[n]`` = sum w F_static^n for the
  exponents :data:`EXPONENTS` (the weighted stress factor is their ratio);
- ``fatigue`` = sum w / N_f (Miner's damage, Asphalt Institute fatigue law),
  ``subgrade`` = sum w / N_d (Asphalt Institute subgrade criterion) and ``rut[s]`` =
  sum w eps_s^(1/b_s) (strain-hardening sums of every rutting sublayer), each at the
  evaluation points across the wheel path (the tyres shifted by the pass's wander);
- ``pattern[type]`` = sum of the vehicle's dynamic load pattern ``sum_axles (F - F_s) / sum F_s``
  (mean removed) and ``pattern_sq[type]`` = sum of its squared norm, for spatial repeatability.

``w`` is the number of real vehicles a simulated pass stands for. All sums are additive, so a
chunk's sums, an epoch's and a life's are the same kind of object (:func:`empty_sums`,
:func:`add_sums`) and memory does not grow with the number of passes.
"""

from __future__ import annotations

import os
import socket
import time
from collections import OrderedDict
from typing import Any

import numpy as np

#: exponents of the aggregate force and weighted stress factor
EXPONENTS = (1.0, 2.0, 3.0, 4.0, 6.0)
#: evaluation points across each wheel path (m from its centre line)
LATERAL = (-0.3, -0.15, 0.0, 0.15, 0.3)

_MODELS: OrderedDict[str, Any] = OrderedDict()
_PROFILES: OrderedDict[str, Any] = OrderedDict()


def empty_sums(n_types: int, n_x: int, n_sub: int, n_lat: int = len(LATERAL)
               ) -> dict[str, np.ndarray]:
    """Zero sums for a section of ``n_x`` points (two wheel paths)."""
    ne = len(EXPONENTS)
    return {"agg": np.zeros((ne, 2, n_x)), "agg_static": np.zeros((ne, 2)),
            "fatigue": np.zeros((2, n_lat, n_x)), "subgrade": np.zeros((2, n_lat, n_x)),
            "rut": np.zeros((2, n_lat, n_sub, n_x)),
            "pattern": np.zeros((n_types, 2, n_x)), "pattern_sq": np.zeros((n_types, 2)),
            "pattern_n": np.zeros(n_types), "weight": np.zeros(()), "passes": np.zeros(()),
            "esal": np.zeros(()), "esal_static": np.zeros(())}


def add_sums(a: dict[str, np.ndarray], b: dict[str, np.ndarray], scale: float = 1.0) -> None:
    """``a += scale * b`` in place (``passes`` and the pattern sums are not scaled)."""
    for k, v in b.items():
        s = 1.0 if k in ("passes", "pattern", "pattern_sq", "pattern_n") else scale
        a[k] = a[k] + s * np.asarray(v)


def _model(settings: dict[str, Any], k: int, payload: float) -> tuple[Any, float]:
    from truckdyn.solve.stability import stable_step
    from truckdyn.study.vehicles import build_model
    from truckdyn.wear.traffic import scale_payload

    key = f"{settings['fingerprint']}:{k}:{payload:.4f}"
    if key in _MODELS:
        _MODELS.move_to_end(key)
        return _MODELS[key]
    v = dict(settings["vehicles"][k])
    v["raw"] = scale_payload(v["raw"], payload)
    model = build_model(v)
    if model.x_static is None:
        model.equilibrium()
    dt = stable_step(model, settings["dt"], settings["dt"])
    _MODELS[key] = (model, dt)
    while len(_MODELS) > 48:
        _MODELS.popitem(last=False)
    return model, dt


_TABLES: dict[str, Any] = {}


def _table(settings: dict[str, Any]) -> Any:
    from truckdyn.damage.pavement import ResponseTable

    key = settings["fingerprint"]
    if key not in _TABLES:
        _TABLES.clear()
        _TABLES[key] = ResponseTable(**settings["table"])
    return _TABLES[key]


def _profile(settings: dict[str, Any]) -> Any:
    from truckdyn.road.profile import RoadProfile

    key = settings["profile_key"]
    if key not in _PROFILES:
        p = settings["profile"]
        _PROFILES[key] = RoadProfile(x0=p["x0"], dx=p["dx"], z=np.asarray(p["z"]),
                                     track_width=p.get("track_width"))
        while len(_PROFILES) > 2:
            _PROFILES.popitem(last=False)
    return _PROFILES[key]


def wheel_loads(ds: Any, model: Any, x: np.ndarray) -> list[dict[str, Any]]:
    """The wheels of a run (a dataset or a run record) and their forces at road points ``x``
    (m): a list of ``{"axle", "index", "side", "force" (n_x,), "static"}``, side 0 = left
    path, 1 = right."""
    t_force = np.asarray(ds["tire_force"].values, dtype=float)
    pos = np.asarray(ds["position"].values, dtype=float)
    tires = [e for e in model.elements if e.role == "tire"]
    axles = list(model.axles)
    static = {a: float(v) for a, v in model.static_loads.items()}
    planar = model.mode != "spatial"
    out = []
    for i, e in enumerate(tires):
        c = model.contacts[e.contact]
        xc = pos + c.offset
        if xc[0] > x[0] + 1e-9 or xc[-1] < x[-1] - 1e-9:
            from truckdyn.errors import InputError

            raise InputError(f"tyre {e.name}: its path {xc[0]:.1f}-{xc[-1]:.1f} m does not "
                             f"cover the section {x[0]:.1f}-{x[-1]:.1f} m")
        f = np.interp(x, xc, t_force[:, i])
        ai = axles.index(e.axle)
        if planar:
            fs = static[e.axle] / 2.0
            for side in (0, 1):
                out.append({"axle": e.axle, "index": ai, "side": side, "force": 0.5 * f,
                            "static": fs})
        else:
            side = 0 if (e.side or "left") == "left" else 1
            out.append({"axle": e.axle, "index": ai, "side": side, "force": f,
                        "static": static[e.axle] / 2.0})
    return out


def reduce_pass(settings: dict[str, Any], sums: dict[str, np.ndarray], wheels: list[dict],
                sample: dict[str, Any], weight: float) -> dict[str, float]:
    """Add one pass's wheels to ``sums`` (see the module docstring); its scalar results.

    Everything that can fail (the damage tables, the load patterns, the scalar results) is
    computed before the first addition to ``sums``, so that a pass failing there adds
    nothing: its row is failed and the sums hold the other passes only. The additions that
    follow are compiled sums and in-place numpy additions, in the same order as ever (the
    same bits)."""
    from truckdyn.damage.transfer import STANDARD_AXLE

    tab = _table(settings)
    ty = settings["vehicles"][sample["type"]]["tyres"]
    laws = settings["rut_laws"]  # [(c, b)] per sublayer
    inv_b = np.array([1.0 / b for _c, b in laws])
    n_x = wheels[0]["force"].size
    pattern = np.zeros((2, n_x))
    stat_tot = np.zeros(2)
    axle_force: dict[int, np.ndarray] = {}
    axle_static: dict[int, float] = {}
    out_fat = 0
    lateral = list(settings["lateral"])
    from truckdyn.wear._kernels import add_damage, add_powers, load_rows

    expo = np.asarray(EXPONENTS, dtype=float)
    kk = int(tab.loads.size)
    dl = float(tab.loads[1] - tab.loads[0])
    loads = []  # (force history, static load, side) of each wheel
    per_tyre = []  # (side, tyre arrangement, load per tyre)
    reach: dict[str, tuple[int, int]] = {}  # the table rows each arrangement's loads read
    tyres_y: dict[str, np.ndarray] = {}  # each arrangement's tyres across the road (m)
    for wh in wheels:
        f, fs, s = np.ascontiguousarray(wh["force"], dtype=float), wh["static"], wh["side"]
        loads.append((f, fs, s))
        pattern[s] += f - fs
        stat_tot[s] += fs
        axle_force[wh["index"]] = axle_force.get(wh["index"], 0.0) + f
        axle_static[wh["index"]] = axle_static.get(wh["index"], 0.0) + fs
        kind = ty["front"] if wh["index"] == 0 else ty["rear"]
        tyres_y[kind] = (np.array([-0.5, 0.5]) * ty["dual_spacing"] if kind == "dual"
                         else np.array([0.0])) + sample["wander"]
        f_tyre = f / tyres_y[kind].size
        lo, hi = load_rows(f_tyre, dl, kk)
        if kind in reach:
            lo, hi = min(lo, reach[kind][0]), max(hi, reach[kind][1])
        reach[kind] = (lo, hi)
        per_tyre.append((s, kind, f_tyre))
    # the damage tables per tyre arrangement and point, over the loads the pass reaches only
    # (a tenth to a third of the table's 0-150 kN: the same rows, the same sums), the laws
    # evaluated once for all of them
    kinds, nl = list(reach), len(lateral)
    made = tab.damage_tables_many([tyres_y[kind] - y for kind in kinds for y in lateral], inv_b,
                                  [slice(*reach[kind]) for kind in kinds for _y in lateral])
    tables = {kind: np.stack(made[i * nl:(i + 1) * nl]) for i, kind in enumerate(kinds)}
    centre = lateral.index(0.0) if 0.0 in lateral else -1
    k = sample["type"]
    patterns = []  # (side, the pass's load pattern along it, its square sum)
    for s in (0, 1):
        if stat_tot[s] > 0:
            p = pattern[s] / stat_tot[s]
            p = p - p.mean()
            patterns.append((s, p, float(p @ p)))
    e_dyn = sum(float(np.mean((axle_force[a] / STANDARD_AXLE) ** 4)) for a in axle_force)
    e_sta = sum((axle_static[a] / STANDARD_AXLE) ** 4 for a in axle_static)
    gross = sum(axle_static.values())
    dlc = [float(np.std(axle_force[a]) / axle_static[a]) for a in sorted(axle_force)
           if axle_static[a] > 0]
    # the pass's additions to the sums: none before this point
    for f, fs, s in loads:
        add_powers(f, weight, expo, sums["agg"][:, s, :])
        sums["agg_static"][:, s] += weight * fs ** expo
    for s, kind, f_tyre in per_tyre:
        out_fat += add_damage(f_tyre, dl, kk, tables[kind], reach[kind][0], weight,
                              sums["fatigue"][s], sums["subgrade"][s], sums["rut"][s], centre)
    for s, p, p2 in patterns:
        sums["pattern"][k, s] += p
        sums["pattern_sq"][k, s] += p2
    sums["pattern_n"][k] += 1
    sums["esal"] += weight * e_dyn
    sums["esal_static"] += weight * e_sta
    sums["weight"] += weight
    sums["passes"] += 1
    return {"esal": e_dyn, "esal_static": e_sta, "gross_weight_N": gross,
            "dlc_max": max(dlc) if dlc else float("nan"),
            "fatigue_strain_out_of_range": out_fat}


def run_pass(settings: dict[str, Any], p: dict[str, Any], sums: dict[str, np.ndarray],
             ran: Any = None, share: tuple[float, float] = (0.0, 0.0)) -> dict[str, Any]:
    """Run one pass and add it to ``sums``; its row (never raises: errors become a failed row).

    ``ran``: the pass's run already made in the lanes of a batch (:func:`lane_runs`: its
    run record or its error), and ``share`` its part of the batch's wall and CPU time. A
    pass's run stays a :class:`~truckdyn.solve.record.RunRecord` (its wheel loads are the same
    numbers; no xarray dataset is built)."""
    from truckdyn.errors import TruckdynError
    from truckdyn.solve.simulate import simulate

    t0 = time.perf_counter() - share[0]
    c0 = time.process_time() - share[1]
    row = {"pass_id": p["id"], "epoch": p["epoch"], "index": p["index"],
           "vehicle_type": p["type_name"], "payload": p["payload"],
           "overloaded": p["overloaded"], "speed_m_s": p["speed"], "wander_m": p["wander"],
           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        model, dt = _model(settings, p["type"], p["payload"])
        prof = _profile(settings)
        grid = np.asarray(settings["grid"])
        if ran is None:
            ds = simulate(model, prof, p["speed"], distance=_distance(grid, prof), dt=dt,
                          output_dt=_record_steps(settings, p, dt) * dt, check_dt=False,
                          seed=None, as_record=True)
        elif isinstance(ran, Exception):
            raise ran
        else:
            ds = ran
        wheels = wheel_loads(ds, model, grid)
        row.update(reduce_pass(settings, sums, wheels, p, settings["weight"]))
        row.update(status="ok", error="", dt_s=dt)
    except TruckdynError as exc:
        row.update(status="failed", error=str(exc))
    except Exception as exc:  # a bug or a library error: keep the run going, report it
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    row["elapsed_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0
    row["finished_at"] = time.time()
    return row


def _distance(grid: np.ndarray, prof: Any) -> float:
    """A pass's travel (m): the run-in and the section, to its last grid point and 1 m on."""
    return float(grid[-1] - prof.x0) + 1.0


def _record_steps(settings: dict[str, Any], p: dict[str, Any], dt: float) -> int:
    """A pass's steps between records: about one record per grid interval at its speed."""
    return max(1, int(settings["grid_dx"] / (p["speed"] * dt)))


def lane_runs(settings: dict[str, Any], passes: list[dict[str, Any]]
              ) -> dict[str, tuple[Any, tuple[float, float]]]:
    """The runs of the passes that can share the engine's lanes: those of one vehicle type at
    one payload, at least :data:`~truckdyn.solve.lanes.MIN_LANES` of them, integrated by
    :func:`truckdyn.solve.simulate.simulate_lanes` (each lane its own speed, length and record
    interval; the same bits as its run one by one). By pass id: its run record (or its error) and
    its share of the batch's wall and CPU time. A group that fails as a whole is left out (its
    passes then run one by one and report their own errors)."""
    from truckdyn.solve.lanes import MIN_LANES
    from truckdyn.solve.simulate import simulate_lanes

    groups: dict[tuple[int, float], list[dict[str, Any]]] = {}
    for p in passes:
        groups.setdefault((p["type"], p["payload"]), []).append(p)
    out: dict[str, tuple[Any, tuple[float, float]]] = {}
    for (k, payload), g in groups.items():
        if len(g) < MIN_LANES:
            continue
        t0 = time.perf_counter()
        c0 = time.process_time()
        try:
            model, dt = _model(settings, k, payload)
            prof = _profile(settings)
            got = simulate_lanes(model, [prof] * len(g), [p["speed"] for p in g],
                                 distance=_distance(np.asarray(settings["grid"]), prof), dt=dt,
                                 output_dt=[_record_steps(settings, p, dt) * dt for p in g],
                                 check_dt=False, errors="return", as_record=True)
        except Exception:  # each pass of the group then reports its own error
            continue
        share = ((time.perf_counter() - t0) / len(g), (time.process_time() - c0) / len(g))
        out.update({p["id"]: (ds, share) for p, ds in zip(g, got, strict=True)})
    return out


def pass_chunks(passes: list[dict[str, Any]], size: int, lanes: bool = True
                ) -> list[list[dict[str, Any]]]:
    """An epoch's passes still to run as chunks (tasks) of ``size``, each vehicle type at one
    payload together (:func:`lane_runs` batches a chunk's passes of one type and payload):
    the passes ordered by type and payload (the plan's order within each), and cut by
    :func:`~truckdyn.study.chunks.lane_chunks`, up to
    :func:`~truckdyn.study.chunks.lane_task_size` passes of one type and payload in a chunk
    (``lanes`` False: ``size`` is a chosen chunk size and bounds every chunk)."""
    from truckdyn.study.chunks import lane_chunks, lane_task_size

    order = sorted(passes, key=lambda p: (p["type"], p["payload"]))  # stable
    return list(lane_chunks(order, lambda p: (p["type"], p["payload"]), size,
                            lane_task_size(size, not lanes)))


_STATIC: dict[str, dict[str, Any]] = {}


def static_bytes(base: dict[str, Any]) -> bytes:
    """The run's fixed settings (vehicles, response table, laws, grid) as one ``.npz`` (no
    pickle: the table as arrays, the rest as JSON text)."""
    import io
    import json

    rest = {k: v for k, v in base.items() if k not in ("table", "grid")}
    arrays = {f"table.{k}": np.asarray(v) for k, v in base["table"].items()}
    buf = io.BytesIO()
    np.savez(buf, grid=np.asarray(base["grid"]), rest=np.array(json.dumps(rest)), **arrays)
    return buf.getvalue()


def resolve_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """Settings with the fixed part loaded from ``static_path`` (once per process and run)."""
    path = settings.get("static_path")
    if path is None:
        return settings
    import json

    key = f"{path}:{settings['fingerprint']}"
    if key not in _STATIC:
        with np.load(path, allow_pickle=False) as f:
            rest = json.loads(str(f["rest"]))
            table = {k[6:]: f[k] for k in f.files if k.startswith("table.")}
            table["asphalt_modulus"] = float(table["asphalt_modulus"])
            static = {**rest, "table": table, "grid": f["grid"]}
        if static.get("fingerprint") != settings["fingerprint"]:
            from truckdyn.errors import InputError

            raise InputError(f"{path}: made by another run")
        _STATIC.clear()
        _STATIC[key] = static
    return {**_STATIC[key], **settings}


def run_chunk(settings: dict[str, Any], passes: list[dict[str, Any]]
              ) -> tuple[list[dict[str, Any]], dict[str, np.ndarray]]:
    """Run a chunk of passes: their rows and the chunk's sums (weights included)."""
    settings = resolve_settings(settings)
    sums = empty_sums(len(settings["vehicles"]), len(settings["grid"]), len(settings["rut_laws"]),
                      len(settings["lateral"]))
    ran = lane_runs(settings, passes)
    rows = [run_pass(settings, p, sums, *ran.get(p["id"], (None, (0.0, 0.0))))
            for p in passes]  # in the chunk's order: its sums are the same bits
    return rows, sums


__all__ = ["EXPONENTS", "LATERAL", "add_sums", "empty_sums", "lane_runs", "pass_chunks",
           "reduce_pass", "run_chunk", "run_pass", "wheel_loads"]
