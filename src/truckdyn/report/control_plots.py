"""Report sections of controlled suspensions: one run's controllers, and passive against
controlled runs on the same road.

:func:`control_section` (a run with ``[[control]]``, added to its report by
:func:`truckdyn.report.html.run_report_body`): the actuators (law, device, limits, timing),
their run metrics (:mod:`truckdyn.control.metrics`) and a plot of their commands and power.
:func:`comparison_section` compares runs of the same vehicle and road (passive and controlled):
ride comfort (the CG's a_w and RMS acceleration), per axle the dynamic load coefficient and the
RMS suspension deflection, and the controllers' energy. :func:`pareto_figure` plots a comfort
metric against a road-friendliness metric over a set of runs (gains of a study).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from truckdyn.report.html import escape, figure_html, table_html
from truckdyn.report.run_plots import _time, _window


def plot_control(ds: xr.Dataset, skip: float | None = None) -> Figure:
    """Commands (their units) and absorbed power (kW) of every actuator over 10 s after the
    settling interval."""
    t, _ = _time(ds)
    w = _window(ds, skip, None)
    fig = Figure(figsize=(9.0, 5.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    acts = json.loads(ds.attrs.get("control", "[]"))
    for k, name in enumerate(ds.actuator.values):
        unit = acts[k]["command_unit"] if k < len(acts) else ""
        ax1.plot(t[w], ds.control_command.values[w, k], lw=0.8, label=f"{name} [{unit}]")
        ax2.plot(t[w], 1e-3 * ds.control_power.values[w, k], lw=0.8, label=str(name))
    ax1.set_ylabel("command")
    ax1.legend(loc="upper right", fontsize=7, ncol=2)
    ax2.axhline(0.0, color="k", lw=0.5)
    ax2.set_ylabel("absorbed power [kW]")
    ax2.set_xlabel("time [s]")
    return fig


def control_section(ds: xr.Dataset, skip: float | None = None, heading: str = "h2") -> str:
    """The controllers of a run: what they are, their energy and commands, a plot ("" for a
    passive run)."""
    if "control_command" not in ds:
        return ""
    from truckdyn.solve.summary import run_metrics

    acts = json.loads(ds.attrs.get("control", "[]"))
    metrics = run_metrics(ds, skip=skip).get("control", {})
    rows = []
    for a in acts:
        m = metrics.get(a["damper"], {})
        lim = a["limits"]
        timing = ("continuous" if a["sample_rate_hz"] is None
                  else f"{a['sample_rate_hz']:g} Hz")
        rows.append([a["damper"], a["law"], f"{a['device']} ({a['mode']})",
                     f"[{lim[0]:g}, {lim[1]:g}] {a['command_unit']}", timing,
                     m.get("energy_dissipated_J", np.nan), m.get("energy_supplied_J", np.nan),
                     m.get("mean_power_W", np.nan), m.get("command_mean", np.nan)])
    h = f"<{heading}>Suspension control</{heading}>\n"
    h += table_html(["damper", "law", "device", "command range", "timing", "dissipated [J]",
                     "supplied [J]", "mean power [W]", "mean command"], rows, numeric_from=5)
    h += figure_html(plot_control(ds, skip), "Controller commands and the power each "
                     "controlled element absorbs (negative: supplied).")
    return h


def comparison_section(runs: Sequence[tuple[str, xr.Dataset]], skip: float | None = None,
                       heading: str = "h2") -> str:
    """Passive against controlled runs (``(label, dataset)``, the same vehicle and road): the
    figures of :func:`truckdyn.control.compare.comparison` (ride comfort, DLC and RMS
    suspension deflection per axle, the controllers' energy)."""
    from truckdyn.control.compare import comparison, table

    header, rows = table(comparison(runs, skip))
    return (f"<{heading}>Passive and controlled</{heading}>\n<p>"
            + escape("The same vehicle on the same road; the controllers' energy over the "
                     "record after the settling interval.") + "</p>\n"
            + table_html(header, rows))


def pareto_figure(points: Sequence[tuple[str, float, float]], xlabel: str, ylabel: str
                  ) -> Figure:
    """``(label, comfort, road friendliness)`` points (e.g. a_w against DLC for a set of
    gains), with their Pareto front (the points no other point beats in both) joined."""
    fig = Figure(figsize=(6.5, 5.0), layout="constrained")
    ax = fig.subplots()
    xs = np.array([p[1] for p in points], dtype=float)
    ys = np.array([p[2] for p in points], dtype=float)
    ax.plot(xs, ys, "o", ms=4, color="C0")
    for lb, x, y in points:
        ax.annotate(lb, (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
    front = pareto_front(xs, ys)
    order = front[np.argsort(xs[front])]
    ax.plot(xs[order], ys[order], "o-", color="C3", ms=6, mfc="none", lw=1.0,
            label="Pareto front")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    return fig


def pareto_from_store(store: Any, comfort: str = "ride.cg.aw_m_s2",
                      friendliness: str = "axles.*.dlc") -> Figure:
    """The Pareto plot of a study store (e.g. ``control_pareto``): ``comfort`` against
    ``friendliness`` (a metric, or a pattern whose metrics are averaged: the mean DLC of the
    axles by default) for every successful scenario, labelled by its varied parameters."""
    import fnmatch

    from truckdyn.errors import InputError
    from truckdyn.study.summarize import summarize_store

    _, df = summarize_store(store)
    cols = [c for c in df.columns if fnmatch.fnmatchcase(c, friendliness)]
    if comfort not in df.columns or not cols:
        raise InputError(f"{store}: no metric {comfort!r} or {friendliness!r} in the store")
    params = [c for c in df.columns if c.startswith("param.")]
    y = df[cols].to_numpy(dtype=float).mean(axis=1)
    pts = [(", ".join(f"{_num(r[c])}" for c in params), float(r[comfort]), float(yy))
           for (_, r), yy in zip(df.iterrows(), y, strict=True)]
    what = friendliness if len(cols) == 1 else f"mean of {', '.join(cols)}"
    fig = pareto_figure(pts, comfort, what)
    if params:
        fig.axes[0].set_title("points labelled by " + ", ".join(c[len("param."):]
                                                               for c in params), fontsize=8)
    return fig


def _num(v: Any) -> str:
    try:
        return f"{float(v):.3g}"
    except (TypeError, ValueError):
        return str(v)


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated (no other point at most as large in both and
    smaller in one), both to be minimised."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = []
    for i in range(x.size):
        dominated = np.any((x <= x[i]) & (y <= y[i]) & ((x < x[i]) | (y < y[i])))
        if not dominated:
            keep.append(i)
    return np.array(keep, dtype=int)


__all__ = ["comparison_section", "control_section", "pareto_figure", "pareto_from_store",
           "pareto_front", "plot_control"]
