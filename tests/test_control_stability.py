"""The pre-run stability check of sampled controllers against the engine itself.

The check (:func:`truckdyn.control.build.sampled_monodromy`) models the sampled loop as the
engine runs it: zero-order hold, sensor filter, delay (whole samples) and actuator lag. Its
oracle here is independent of it: runs of the engine. A gain stable without delay but unstable
with one is refused before the run with a one-line message; forced through the engine (the
check bypassed by setting the delay on the built actuator), the run grows at the rate the check
predicts (fitted to the envelope of a free response started by a 1 um bump, small enough that
the tyre never leaves the road), and the stable loop's run decays at its predicted rate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy.signal import find_peaks

from truckdyn.control.build import _passive_state_space, sampled_monodromy
from truckdyn.errors import ConvergenceError, InputError
from truckdyn.road.profile import RoadProfile
from truckdyn.solve.simulate import simulate

from .test_control import quarter

FS, GAIN = 50.0, 3e5  # skyhook sampled at 50 Hz: c T / m_s = 1.5 (a free body: < 2 without
# delay, < 1 with one sample of delay, z^2 - z + cT/m_s = 0)
ENTRY = {"law": "skyhook", "dampers": ["front"], "gain": GAIN, "sample_rate": FS}


def bump(height: float) -> RoadProfile:
    """A half-sine bump 1 m long at 20 m, flat elsewhere."""
    dx = 0.01
    x = np.arange(0.0, 200.0, dx)
    z = np.where((x > 20.0) & (x < 21.0), height * np.sin(np.pi * (x - 20.0)), 0.0)
    return RoadProfile(x0=0.0, dx=dx, z=z[None, :], meta={"class": "bump"})


def predicted_rate(model: Any) -> float:
    """``ln |mu_max| / T_c``: the growth rate (1/s) the check computes for ``model``'s loop."""
    psi, tc = sampled_monodromy(_passive_state_space(quarter(None)), model.controls)
    return math.log(float(np.max(np.abs(np.linalg.eigvals(psi))))) / tc


def envelope_rate(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Slope of ``ln |y|`` through the peaks of ``|y|`` in ``[t0, t1]`` (1/s; through every
    sample when ``y`` does not oscillate there, an overdamped mode)."""
    p, _ = find_peaks(np.abs(y))
    p = p[(t[p] > t0) & (t[p] < t1)]
    if p.size < 3:
        p = np.flatnonzero((t > t0) & (t < t1))
        assert np.all(np.sign(y[p]) == np.sign(y[p[0]]))
    return float(np.polyfit(t[p], np.log(np.abs(y[p])), 1)[0])


def test_a_delay_that_destabilises_is_refused_in_one_line() -> None:
    quarter([ENTRY])  # stable without delay
    with pytest.raises(InputError) as exc:
        quarter([{**ENTRY, "delay": 1 / FS}])
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("control[0].gain: the sampled closed loop is unstable at 50 Hz "
                          "(zero-order hold, a delay of 1 sample(s))"), msg


@pytest.mark.parametrize("extra", [
    {},
    {"filter": "8 Hz"},
    {"limits": {"bandwidth": "15 Hz"}},
])
def test_the_forced_run_grows_at_the_predicted_rate(extra: dict[str, Any]) -> None:
    m = quarter([{**ENTRY, **extra}])
    act = m.controls[0]
    stable_rate = predicted_rate(m)
    assert stable_rate < 0.0
    with pytest.raises(InputError, match="sampled closed loop is unstable"):
        quarter([{**ENTRY, **extra, "delay": "20 ms"}])
    act.delay = 1 / FS  # past the check: the engine runs the unstable loop
    rate = predicted_rate(m)
    assert rate > 1.0
    ds = simulate(m, bump(1e-6), 10.0, duration=3.5, dt=1e-3, output_dt=1e-3)
    t = ds.time.values
    for dof in ("z", "z_front"):
        y = ds.displacement.sel(dof=dof).values
        assert np.max(np.abs(y)) < 0.02  # the tyre (2.2 cm static deflection) stays down
        assert envelope_rate(t, y, 2.5, 3.5) == pytest.approx(rate, rel=0.02)
    # a longer run leaves the linear range: it diverges or bounces on its tyre, >> the bump
    try:
        ds = simulate(m, bump(1e-6), 10.0, duration=10.0, dt=1e-3)
        assert np.max(np.abs(ds.displacement.sel(dof="z").values)) > 1e-2
    except ConvergenceError as exc:
        assert "diverged" in str(exc)
    # the stable loop: the free response decays at its predicted rate
    act.delay = 0.0
    ds = simulate(m, bump(1e-3), 10.0, duration=8.0, dt=1e-3, output_dt=1e-3)
    y = ds.displacement.sel(dof="z").values
    t = ds.time.values
    assert np.max(np.abs(y[t > 7.0])) < 0.05 * np.max(np.abs(y))
    assert envelope_rate(t, y, 6.0, 8.0) == pytest.approx(stable_rate, rel=0.01)


def test_two_rates_are_checked_over_their_common_period() -> None:
    """Entries at 100 Hz and 40 Hz on one axle's two dampers share a 50 ms period: the
    lifted loop equals the single-rate one when both rates are the same."""
    from truckdyn.control.build import sample_instants

    m = quarter([ENTRY])
    a = m.controls[0]
    from dataclasses import replace

    b = replace(a, sample_rate=40.0)
    c = replace(a, sample_rate=100.0)
    tc, events = sample_instants([b, c])
    assert tc == pytest.approx(0.05)
    assert [t for t, _ in events] == pytest.approx([0.0, 0.01, 0.02, 0.025, 0.03, 0.04])
    assert events[0][1] == [0, 1] and events[3][1] == [0]
    # half the gain at the same rate twice is the full gain once (the forces add)
    half = replace(a, feedback=replace(a.feedback, gv=0.5 * a.feedback.gv))
    pas = _passive_state_space(quarter(None))
    one, _ = sampled_monodromy(pas, [a])
    two, _ = sampled_monodromy(pas, [half, half])
    assert np.max(np.abs(np.linalg.eigvals(one))) == pytest.approx(
        np.max(np.abs(np.linalg.eigvals(two))), rel=1e-9)
