"""The scenarios of a study: their stable ids, their order and their rows in the store.

A scenario is one simulation: a vehicle with parameter overrides, a speed, an ISO 8608 road
class and a road seed. Its id is the first 16 hex digits of the SHA-256 of the canonical JSON
(sorted keys, shortest float repr) of those inputs together with the study's fingerprint (the
settings that decide how a scenario is computed: duration, steps, road generation, metrics) and
the digest of the vehicle's description. So the same study always makes the same ids, a changed
vehicle file or setting makes new ones, and adding values to a grid keeps the ids of the
scenarios that were already there.

Order (:func:`iter_scenarios`): vehicle, then the parameter grid axes as declared, then the
samples, then the speed and road-class axes, then the seeds, with the last varying fastest, so
that consecutive scenarios (a chunk sent to one worker) mostly share one assembled vehicle.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator
from typing import Any

from truckdyn.study.spec import StudySpec, column_value, run_duration
from truckdyn.study.structures import FLAT
from truckdyn.study.vehicles import canonical_json, digest

#: the input columns of every row, before the parameter columns
INPUT_COLUMNS = ("scenario_id", "status", "error", "vehicle", "speed_m_s", "road_class", "seed",
                 "duration_s")
#: bookkeeping columns after the metrics (``dt_s``: the integration step the scenario used)
META_COLUMNS = ("dt_s", "elapsed_s", "worker", "finished_at", "history", "overrides")
#: prefix of the columns of vehicle parameters (``param.axles[1].suspension.damper.Ce``)
PARAM_PREFIX = "param."


def scenario_id(fingerprint: str, vehicle: str, vehicle_digest: str,
                overrides: dict[str, Any], speed: float, road_class: str, seed: int) -> str:
    """The stable id of a scenario (16 hex digits)."""
    return digest({"study": fingerprint, "vehicle": vehicle, "vehicle_digest": vehicle_digest,
                   "overrides": overrides, "speed": speed, "road_class": road_class,
                   "seed": seed}, 16)


def iter_scenarios(spec: StudySpec) -> Iterator[dict[str, Any]]:
    """Every scenario of ``spec`` as a plain dict, lazily (memory does not grow with the count)."""
    fp = spec.fingerprint
    outer = [(k, v) for k, v in spec.grid if k not in ("speed", "road_class")]
    inner = [(k, v) for k, v in spec.grid if k in ("speed", "road_class")]
    samples: list[tuple[Any, ...]] = spec.sample_rows or [()]
    skeys = spec.sample_keys
    for o in itertools.product(*[vals for _, vals in outer]):
        for srow in samples:
            for i in itertools.product(*[vals for _, vals in inner]):
                inputs: dict[str, Any] = dict(spec.fixed)
                overrides: dict[str, Any] = {}
                for (k, _), v in zip(outer, o, strict=True):
                    (inputs if k == "vehicle" else overrides)[k] = v
                for k, v in zip(skeys, srow, strict=True):
                    (inputs if k in ("vehicle", "speed", "road_class") else overrides)[k] = v
                for (k, _), v in zip(inner, i, strict=True):
                    inputs[k] = v
                veh = inputs["vehicle"]
                vd = spec.vehicles[veh].digest
                speed = float(inputs["speed"])
                # a smooth road is the same for every seed: one run
                seeds = spec.seeds[:1] if inputs["road_class"] == FLAT else spec.seeds
                for seed in seeds:
                    yield {"id": scenario_id(fp, veh, vd, overrides, speed,
                                             inputs["road_class"], seed),
                           "vehicle": veh, "overrides": overrides, "speed": speed,
                           "road_class": inputs["road_class"], "seed": seed,
                           "duration": run_duration(spec, speed)}


def make_row(sc: dict[str, Any], result: dict[str, Any], parameters: list[str],
             metrics: list[str]) -> dict[str, Any]:
    """One row of the store: the scenario's inputs, its status, metrics and bookkeeping."""
    row: dict[str, Any] = {
        "scenario_id": sc["id"], "status": result.get("status", "failed"),
        "error": result.get("error"), "vehicle": sc["vehicle"], "speed_m_s": sc["speed"],
        "road_class": sc["road_class"], "seed": int(sc["seed"]),
        "duration_s": float(d) if (d := result.get("duration_s", sc["duration"])) is not None
        else float("nan")}
    for p in parameters:
        row[PARAM_PREFIX + p] = column_value(sc["overrides"][p]) if p in sc["overrides"] else None
    got = result.get("metrics") or {}
    for m in metrics:
        v = got.get(m)
        row[m] = float(v) if v is not None else float("nan")
    row["dt_s"] = float(result.get("dt_s", float("nan")))
    row["elapsed_s"] = float(result.get("elapsed_s", float("nan")))
    row["worker"] = str(result.get("worker", ""))
    row["finished_at"] = float(result.get("finished_at", time.time()))
    row["history"] = result.get("history_path")
    row["overrides"] = canonical_json(sc["overrides"])
    return row


def failed_result(sc: dict[str, Any], message: str) -> dict[str, Any]:
    """The result of a scenario that could not run (its worker died, its task failed)."""
    return {"id": sc["id"], "status": "failed", "error": message, "finished_at": time.time()}


__all__ = ["INPUT_COLUMNS", "META_COLUMNS", "PARAM_PREFIX", "failed_result", "iter_scenarios",
           "make_row", "scenario_id"]
