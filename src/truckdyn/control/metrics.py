"""Run metrics of the controlled dampers: energy and commands (``metrics["control"]``).

Per actuator (the controlled damper's name), over the run after the settling skip, from the
recorded ``control_power`` ``P`` (W absorbed, ``F v``) and ``control_command``:
``energy_dissipated_J = int max(P, 0) dt``, ``energy_supplied_J = int max(-P, 0) dt``,
``mean_power_W`` (the mean absorbed power, supplied counted negative), ``command_mean`` and
``command_rms`` (in the command's unit: N s/m, A, 1 or N). The integrals are sums over the
recorded samples times the recording interval.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # a run may be a RunRecord: no xarray import for metrics
    import xarray as xr

#: the metrics of each controlled damper (their names in ``metrics["control"][damper]``)
CONTROL_METRICS = ("energy_dissipated_J", "energy_supplied_J", "mean_power_W", "command_mean",
                   "command_rms")


def control_metrics(ds: xr.Dataset, skip: float) -> dict[str, dict[str, float]]:
    """The metrics above for every actuator of ``ds`` (empty without controllers)."""
    if "control_power" not in ds:
        return {}
    t = np.asarray(ds.time.values, dtype=float)
    keep = t >= skip - 1e-12
    dt = float(ds.attrs.get("output_dt_s", t[1] - t[0] if t.size > 1 else 0.0))
    out: dict[str, dict[str, float]] = {}
    for k, name in enumerate(ds.actuator.values):
        p = np.asarray(ds.control_power.values[keep, k], dtype=float)
        c = np.asarray(ds.control_command.values[keep, k], dtype=float)
        out[str(name)] = {
            "energy_dissipated_J": float(np.sum(np.maximum(p, 0.0)) * dt),
            "energy_supplied_J": float(np.sum(np.maximum(-p, 0.0)) * dt),
            "mean_power_W": float(np.mean(p)) if p.size else float("nan"),
            "command_mean": float(np.mean(c)) if c.size else float("nan"),
            "command_rms": float(np.sqrt(np.mean(c * c))) if c.size else float("nan"),
        }
    return out


def add_control_metrics(metrics: dict[str, Any], ds: xr.Dataset) -> dict[str, Any]:
    """``metrics`` (of :func:`truckdyn.solve.summary.run_metrics`) with ``control`` added."""
    cm = control_metrics(ds, float(metrics.get("skip_s", 0.0)))
    if cm:
        metrics["control"] = cm
    return metrics
