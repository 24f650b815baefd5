"""Scalar metrics of a run (the ``metrics`` object of ``truckdyn simulate --json``).

The one definition of the run metrics is :func:`truckdyn.analysis.chapter.evaluate_run`: every
value is computed over the record after the settling interval ``skip``
(:func:`truckdyn.analysis.chapter.default_skip`: 3 s, at most half the record), which covers
the road's fade-in and the start transients of the vehicle and of the weighting filters.
:func:`run_metrics` gives it as a JSON-ready dict; the studies (:mod:`truckdyn.study.worker`),
the reports and the frequency domain use the same values under the same names:

* ``skip_s``: the settling interval left out (s).
* ``body``: RMS of the vertical acceleration at the CG (m/s^2), of the pitch and (spatial) roll
  accelerations (rad/s^2), and, with a seat, the seat's RMS and ISO 2631-1 Wk-weighted RMS.
* ``axles`` by axle name (the sum of its tyres): static tyre load (N), RMS and maximum of the
  dynamic tyre load (N), the dynamic load coefficient DLC = std(F) / F_static (Sweatman 1983),
  the fourth-power dynamic load stress factor ``dlsf`` = mean((F/F_static)^4) and its Gaussian
  estimate 1 + 6 DLC^2 + 3 DLC^4 (Eisenmann 1975), the RMS and peak suspension deflection (m,
  from static; the axle's springs, or its dampers when it has none, pooled) and the fraction of
  the time a tyre of the axle is off the ground.
* ``ride`` by body point name (``cg``, ``seat``, the towed units' ``cg_<unit>``): ISO 2631-1
  Wk evaluations (a_w, VDV, MTVV, crest factor).
* ``couplings`` (multi-unit vehicles) by constraint (``<unit>.kingpin``): the static kingpin
  load, the RMS of its dynamic part and its extremes (N).
* ``structure`` (runs on structures): ``max_displacement_m``, ``midspan_displacement_min_m``
  per span, the dynamic amplification ``daf`` (:func:`truckdyn.analysis.chapter.
  structure_metrics`).
* ``control`` (controlled vehicles) by controlled damper: the energy it dissipated and
  supplied (J), its mean absorbed power (W) and its command's mean and RMS
  (:mod:`truckdyn.control.metrics`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # a run may be a RunRecord: no xarray import for metrics
    import xarray as xr

    from truckdyn.solve.record import RunRecord


_NAN = float("nan")


def _ride(r: Any) -> dict[str, float]:
    if r is None:
        return {"aw_m_s2": _NAN, "vdv_m_s1_75": _NAN, "mtvv_m_s2": _NAN, "crest_factor": _NAN}
    return {"aw_m_s2": float(r.a_w), "vdv_m_s1_75": float(r.vdv), "mtvv_m_s2": float(r.mtvv),
            "crest_factor": float(r.crest_factor)}


def metrics_of(ev: Any) -> dict[str, Any]:
    """The ``metrics`` dict of a :class:`truckdyn.analysis.chapter.RunEvaluation`."""
    body: dict[str, Any] = {"accel_rms_m_s2": float(ev.body_accel_rms)}
    if ev.pitch_accel_rms is not None:
        body["pitch_accel_rms_rad_s2"] = float(ev.pitch_accel_rms)
    if ev.roll_accel_rms is not None:
        body["roll_accel_rms_rad_s2"] = float(ev.roll_accel_rms)
    ride: dict[str, Any] = {"cg": _ride(ev.body)}
    if ev.seat_accel_rms is not None:
        body["seat_accel_rms_m_s2"] = float(ev.seat_accel_rms)
        body["seat_aw_m_s2"] = float(ev.seat.a_w) if ev.seat is not None else (
            0.0 if ev.seat_accel_rms == 0.0 else _NAN)
        ride["seat"] = _ride(ev.seat)
    axles: dict[str, Any] = {}
    for a, ax in ev.axles.items():
        r, w = ax.road, ax.travel
        axles[a] = {
            "static_load_N": float(r.static),
            "tire_force_rms_N": float(r.dlc * r.static),
            "tire_force_max_N": float(r.peak * r.static),
            "dlc": float(r.dlc),
            "dlsf": float(r.dlsf),
            "dlsf_gaussian": float(r.dlsf_gaussian),
            "suspension_deflection_rms_m": float(w.rms),
            "suspension_deflection_peak_m": float(w.peak),
            "lift_off_fraction": float(r.liftoff_fraction),
        }
    for name, r in ev.points.items():
        ride[name] = _ride(r)
    out: dict[str, Any] = {"skip_s": float(ev.skip), "body": body, "axles": axles, "ride": ride}
    if ev.couplings:
        out["couplings"] = {k: dict(v) for k, v in ev.couplings.items()}
    if ev.structure is not None:
        out["structure"] = dict(ev.structure)
    return out


def run_metrics(ds: xr.Dataset | RunRecord, skip: float | None = None) -> dict[str, Any]:
    """The ``metrics`` dict of a run dataset or :class:`~truckdyn.solve.record.RunRecord` (see
    the module docstring); ``skip`` in s."""
    from truckdyn.analysis.chapter import evaluate_run
    from truckdyn.control.metrics import add_control_metrics

    return add_control_metrics(metrics_of(evaluate_run(ds, skip=skip)), ds)


def flatten(metrics: dict[str, Any]) -> dict[str, float]:
    """Dotted names of a ``metrics`` dict (``body.accel_rms_m_s2``, ``axles.rear.dlc``,
    ``ride.seat.aw_m_s2``) to floats."""
    out: dict[str, float] = {}

    def walk(prefix: str, d: Any) -> None:
        if isinstance(d, dict):
            for k, v in d.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(d, list | tuple):
            for i, v in enumerate(d):
                walk(f"{prefix}[{i}]", v)
        else:
            out[prefix] = float(d)

    walk("", metrics)
    return out


__all__ = ["flatten", "metrics_of", "run_metrics"]
