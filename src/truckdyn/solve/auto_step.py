"""``dt = "auto"``: the largest stable step, and a smaller one when a run diverges anyway.

:func:`truckdyn.solve.stability.stable_step` chooses the step from the modes of the truck at
rest (its static linearisation). A severe event (a step of 0.2-0.3 m in the road, a bump-stop
impact) drives the nonlinear elements far from that state, into stiffer regions; RK4 can then
diverge at 4 ms although 2 ms integrates the same run well. :func:`simulate_auto` runs with the
chosen step and, when the engine reports a divergence (:class:`~truckdyn.errors.ConvergenceError`),
runs again with half the step, up to :data:`MAX_HALVINGS` times, saying so through ``on_retry``.
The dataset records the step used (``dt_s``), the first step tried (``dt_auto_first_s``) and the
number of halvings (``dt_retries``). Every step tried divides the recording interval, so the
recorded times are the same whatever step was used.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from truckdyn.errors import ConvergenceError
from truckdyn.solve.run_args import DEFAULT_OUTPUT_DT, check_output_dt, check_step

#: largest step of ``auto`` (s)
DT_MAX = 4e-3
#: largest step of ``auto`` with the exponential scheme (s), taken when the recording interval
#: asked for allows it (:func:`auto_dt_max`)
EXP_DT_MAX = 8e-3
#: how often a diverged run is retried with half the step
MAX_HALVINGS = 3


def is_auto(dt: Any) -> bool:
    """Whether a ``dt`` argument or option asks for the automatic step."""
    return isinstance(dt, str) and dt.strip().lower() == "auto"


def auto_dt_max(scheme: str = "rk4", output_dt: float | None = None) -> float:
    """The largest step ``dt = "auto"`` may take (s): the one definition for ``simulate``, the
    command line and studies.

    The record cannot be finer than the step, so the step follows the outputs: at most the
    recording interval asked for (``output_dt``), and without one the 4 ms record the default
    outputs need (the ISO 2631-1 ride metrics: the Wk band up to 80 Hz needs at least 160 Hz).
    RK4 goes up to :data:`DT_MAX` (4 ms); the exponential scheme, stable at 8 ms, up to
    :data:`EXP_DT_MAX` when the record allows it. At 4 ms the exponential scheme costs 1.0-1.5x
    what it costs at 8 ms for the built-in trucks, and its element forces are 2-4x closer to a
    fine reference (``BENCHMARKS.md``).
    """
    limit = DT_MAX if scheme == "rk4" else EXP_DT_MAX
    out = DEFAULT_OUTPUT_DT if output_dt is None else float(output_dt)
    return min(limit, out)


def auto_step(model: Any, dt_max: float = DT_MAX, output_dt: float | None = None,
              scheme: str = "rk4") -> float:
    """The largest stable step up to ``dt_max`` that divides the recording interval."""
    from truckdyn.solve.stability import stable_step

    if model.x_static is None:
        model.equilibrium()
    out = DEFAULT_OUTPUT_DT if output_dt is None else float(output_dt)
    return stable_step(model, min(dt_max, out), out, scheme)


def simulate_auto(model: Any, profile: Any, speed: Any, *, dt_max: float = DT_MAX,
                  output_dt: Any = None, max_halvings: int = MAX_HALVINGS,
                  on_retry: Callable[[str], None] | None = None,
                  simulate: Callable[..., Any] | None = None, dt_first: float | None = None,
                  **kw: Any) -> Any:
    """:func:`~truckdyn.solve.simulate.simulate` with the automatic step and its retries.

    ``output_dt`` (s) defaults to 4 ms (or ``dt_max`` when larger); ``kw`` goes to ``simulate``
    (``duration``/``distance``, ``seed``, ``output_dtype``, ...). ``on_retry(message)`` is told
    of each retry. ``dt_first``: the first step when already known (a study worker keeps it
    with the assembled model), else :func:`auto_step`. Raises the last
    :class:`ConvergenceError` when even the smallest step diverges, with the steps tried in its
    message.
    """
    if simulate is None:
        from truckdyn.solve.simulate import simulate
    dt_max = check_step(dt_max, "dt_max")
    from truckdyn.control.pack import largest_step

    dt_max = min(dt_max, largest_step(model))  # a sampled controller: at most its period
    out = check_output_dt(output_dt, dt_max, "output_dt", "dt_max") if output_dt is not None \
        else max(DEFAULT_OUTPUT_DT, dt_max)
    if int(max_halvings) < 0:
        raise ValueError("max_halvings must be >= 0")
    first = dt = float(dt_first) if dt_first is not None else auto_step(
        model, dt_max, out, kw.get("scheme", "rk4"))
    tried: list[float] = []
    for attempt in range(int(max_halvings) + 1):
        tried.append(dt)
        try:
            ds = simulate(model, profile, speed, dt=dt, output_dt=out, **kw)
        except ConvergenceError as exc:
            if attempt == int(max_halvings):
                steps = ", ".join(f"{1e3 * d:g} ms" for d in tried)
                raise ConvergenceError(f"{exc} (dt auto: diverged at every step tried: "
                                       f"{steps})") from None
            if on_retry is not None:
                on_retry(f"diverged at dt = {1e3 * dt:g} ms, retrying with "
                         f"{0.5e3 * dt:g} ms")
            dt = 0.5 * dt
            continue
        ds.attrs["dt_s"] = float(dt)
        ds.attrs["dt_auto_first_s"] = float(first)
        ds.attrs["dt_retries"] = int(attempt)
        return ds
    raise AssertionError("unreachable")  # pragma: no cover


__all__ = ["DT_MAX", "EXP_DT_MAX", "MAX_HALVINGS", "auto_dt_max", "auto_step", "is_auto",
           "simulate_auto"]
