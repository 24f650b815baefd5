"""Passive against controlled: the same vehicle with and without its ``[[control]]`` entries on
the same road, at the same speed, step and seed.

:func:`comparison` is the one definition of what is compared (used by the CLI ``truckdyn control
compare`` and the report's :func:`truckdyn.report.control_plots.comparison_section`), every
figure taken from :func:`truckdyn.solve.summary.run_metrics` of the run after its settling
interval: ride comfort (the ISO 2631-1 ``a_w`` and the RMS vertical acceleration at the body's
CG), per axle the dynamic load coefficient and the RMS suspension deflection (travel), and the
controllers' energy (dissipated and supplied, :mod:`truckdyn.control.metrics`; zero for the
passive run). :func:`run_pair` makes the two runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import xarray as xr

from truckdyn.errors import InputError
from truckdyn.vehicle.model import VehicleModel


def summary(ds: xr.Dataset, skip: float | None = None) -> dict[str, Any]:
    """The compared figures of one run (SI; see the module docstring)."""
    from truckdyn.solve.summary import run_metrics

    m = run_metrics(ds, skip=skip)
    ctl = m.get("control", {})
    cg = m.get("ride", {}).get("cg", {})
    return {"aw_cg_m_s2": float(cg.get("aw_m_s2", math.nan)),
            "accel_rms_cg_m_s2": float(m["body"]["accel_rms_m_s2"]),
            "axles": {a: {"dlc": float(v["dlc"]),
                          "suspension_deflection_rms_m": float(v["suspension_deflection_rms_m"])}
                      for a, v in m["axles"].items()},
            "energy_dissipated_J": float(sum(v["energy_dissipated_J"] for v in ctl.values())),
            "energy_supplied_J": float(sum(v["energy_supplied_J"] for v in ctl.values())),
            "skip_s": float(m["skip_s"])}


def comparison(runs: Sequence[tuple[str, xr.Dataset]], skip: float | None = None
               ) -> list[dict[str, Any]]:
    """:func:`summary` of every ``(label, dataset)``, with its ``label``."""
    return [{"label": label, **summary(ds, skip)} for label, ds in runs]


def table(rows: Sequence[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """``(header, rows)`` of :func:`comparison` for display (mm, kJ)."""
    axles = list(rows[0]["axles"]) if rows else []
    header = ["run", "a_w CG [m/s²]", "RMS accel CG [m/s²]"]
    header += [f"DLC {a}" for a in axles] + [f"RMS travel {a} [mm]" for a in axles]
    header += ["controllers dissipated [kJ]", "supplied [kJ]"]
    out = []
    for s in rows:
        ax = s["axles"]
        out.append([s["label"], s["aw_cg_m_s2"], s["accel_rms_cg_m_s2"],
                    *[ax[a]["dlc"] for a in axles],
                    *[1e3 * ax[a]["suspension_deflection_rms_m"] for a in axles],
                    1e-3 * s["energy_dissipated_J"], 1e-3 * s["energy_supplied_J"]])
    return header, out


def run_pair(controlled: VehicleModel, passive: VehicleModel, profile: Any, speed: float,
             duration: float | None = None, distance: float | None = None,
             dt: float | str = "auto", output_dt: float | None = None, seed: int | None = None,
             on_retry: Any = None) -> tuple[xr.Dataset, xr.Dataset]:
    """``(passive run, controlled run)`` on ``profile`` at ``speed``: the controlled vehicle
    first (``dt = "auto"``: the largest stable step its controllers allow), then the passive
    one with the controlled run's step and recording interval."""
    from truckdyn.solve.auto_step import is_auto, simulate_auto
    from truckdyn.solve.simulate import simulate

    if not controlled.controls:
        raise InputError(f"vehicle '{controlled.name}': no [[control]] entry: nothing to "
                         "compare with the passive vehicle")
    kw = {"duration": duration, "distance": distance, "seed": seed}
    if is_auto(dt):
        ctl = simulate_auto(controlled, profile, speed, output_dt=output_dt, on_retry=on_retry,
                            **kw)
    else:
        ctl = simulate(controlled, profile, speed, dt=dt, output_dt=output_dt, **kw)
    pas = simulate(passive, profile, speed, dt=float(ctl.attrs["dt_s"]),
                   output_dt=float(ctl.attrs["output_dt_s"]), **kw)
    return pas, ctl


__all__ = ["comparison", "run_pair", "summary", "table"]
