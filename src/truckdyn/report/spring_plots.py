"""Plots of leaf-spring tests and fits: force-deflection loops, measured against fitted.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state, no display
needed). Axes are in the compression-positive bench frame of the leaf-spring rig (deflection in
mm, load in kN). For a Fancher spring the loading and unloading envelopes are drawn dashed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from truckdyn.components.springs import FancherLeafSpring, Spring
from truckdyn.identify.leaf_spring import reversal_deadband
from truckdyn.rig.leaf_spring import LeafSpringTest, load_history


def _as_list(tests: LeafSpringTest | Sequence[LeafSpringTest]) -> list[LeafSpringTest]:
    return [tests] if isinstance(tests, LeafSpringTest) else list(tests)


def _envelopes(ax: Any, spring: Spring | None, d_min: float, d_max: float) -> None:
    if not isinstance(spring, FancherLeafSpring):
        return
    d = np.linspace(d_min, d_max, 2)
    ax.plot(d * 1e3, spring.upper(d) / 1e3, "--", color="0.45", lw=0.9, label="envelopes")
    ax.plot(d * 1e3, spring.lower(d) / 1e3, "--", color="0.45", lw=0.9)


def _finish_loops(ax: Any, items: Sequence[LeafSpringTest], spring: Spring | None) -> None:
    """Envelopes over the tests' deflection range, labels, grid and legend of a loop panel."""
    d_all = np.concatenate([t.deflection for t in items])
    _envelopes(ax, spring, float(d_all.min()), float(d_all.max()))
    ax.set_xlabel("deflection (compression) [mm]")
    ax.set_ylabel("load [kN]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def plot_leaf_spring_test(tests: LeafSpringTest | Sequence[LeafSpringTest],
                          spring: Spring | None = None, title: str | None = None) -> Figure:
    """Force-deflection loops (left) and the deflection and force histories (right)."""
    items = _as_list(tests)
    fig = Figure(figsize=(11, 4.4), layout="constrained")
    ax, ax_t = fig.subplots(1, 2)
    for t in items:
        ax.plot(t.deflection * 1e3, t.force / 1e3, lw=0.9, label=t.name or None)
    _finish_loops(ax, items, spring)
    ax_f = ax_t.twinx()
    offset = 0.0
    for t in items:
        tt = t.time - t.time[0] + offset
        ax_t.plot(tt, t.deflection * 1e3, color="C0", lw=0.9)
        ax_f.plot(tt, t.force / 1e3, color="C3", lw=0.8)
        offset = float(tt[-1])
    ax_t.set_xlabel("time [s] (tests end to end)")
    ax_t.set_ylabel("deflection [mm]", color="C0")
    ax_f.set_ylabel("load [kN]", color="C3")
    ax_t.grid(alpha=0.3)
    fig.suptitle(title or "Leaf-spring test on the virtual rig", fontsize=11)
    return fig


def plot_leaf_spring_fit(tests: LeafSpringTest | Sequence[LeafSpringTest], result: Any,
                         title: str | None = None) -> Figure:
    """Measured loops (dots) against the fitted model along the same paths (lines).

    ``result`` is a :class:`~truckdyn.identify.result.FitResult` of ``fit_leaf_spring``; the
    fitted Fancher model starts each test from its fitted initial load.
    """
    items = _as_list(tests)
    spring = result.model
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    ax, ax_r = fig.subplots(1, 2)
    offset = 0.0
    for i, t in enumerate(items):
        color = f"C{i % 10}"
        ax.plot(t.deflection * 1e3, t.force / 1e3, ".", ms=2.0, color=color, alpha=0.5,
                label=f"{t.name or 'test'} measured")
        if spring is None:
            continue
        info = result.tests[i] if i < len(result.tests) else {}
        p0 = info.get("initial_load")
        widths = result.extra.get("deadband") or []
        d_model = t.deflection
        if i < len(widths) and widths[i] > 0.0:  # the path the fit saw
            d_model = reversal_deadband(t.deflection, widths[i])
        pred = load_history(spring, d_model, t.time, initial_load=p0)
        ax.plot(t.deflection * 1e3, pred / 1e3, "-", lw=1.1, color=color,
                label=f"fitted ({info.get('nrmse', float('nan')):.1%} NRMSE)")
        tt = t.time - t.time[0] + offset
        ax_r.plot(tt, (t.force - pred) / 1e3, lw=0.6, color=color)
        offset = float(tt[-1])
    _finish_loops(ax, items, spring)
    ax_r.set_xlabel("time [s] (tests end to end)")
    ax_r.set_ylabel("measured - fitted [kN]")
    ax_r.grid(alpha=0.3)
    pars = ", ".join(f"{k} = {v:.4g}" for k, v in result.params.items())
    fig.suptitle(title or f"{result.model_name} fit: {pars} (SI)", fontsize=10)
    return fig




__all__ = ["plot_leaf_spring_fit", "plot_leaf_spring_test"]
