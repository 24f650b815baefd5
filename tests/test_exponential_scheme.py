"""The engine's exponential scheme (ETDRK4 with the fast modes and relaxing states exact).

Oracles: the matrix exponential of the linear model (exactness of the linear part at any
step), a fine RK4 run (accuracy and convergence), RK4's own instability at the same step,
separate runs (the stacking of several vehicles), and exact sums of the phi-functions' series.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.linalg

from truckdyn.control.kernels import no_control
from truckdyn.errors import ConvergenceError, InputError
from truckdyn.road.generate import generate_profile
from truckdyn.solve import engine
from truckdyn.solve.etd import phi123, stiff_step
from truckdyn.solve.simulate import VehicleRun, simulate, simulate_vehicles
from truckdyn.solve.stability import check_time_step, jacobian, stable_step
from truckdyn.solve.stiff import fast_block, relaxing_elements, stiff_data
from truckdyn.vehicle import load_vehicle

SPEED = 60 / 3.6


@pytest.fixture(scope="module")
def road() -> object:
    return generate_profile(road_class="C", length=300.0, n_tracks=1, seed=3)


def _series(k: int, z: float) -> float:
    """phi_k(z) = sum_j z^j / (j + k)! summed exactly (math.fsum) to 60 terms."""
    return math.fsum(z ** j / math.factorial(j + k) for j in range(60))


@pytest.mark.parametrize("z", [-40.0, -7.5, -2.0, -1.0, -0.999, -0.3, -1e-3, -1e-9, 0.0, 0.5])
def test_phi_functions_match_their_series(z: float) -> None:
    got = phi123(z)
    for k in range(4):
        want = math.exp(z) if k == 0 else _series(k, z)
        if abs(z) > 10 and k > 0:  # the series cancels badly there: the closed form
            want = {1: math.expm1(z) / z, 2: (math.expm1(z) - z) / z ** 2,
                    3: (math.expm1(z) - z - z * z / 2) / z ** 3}[k]
        assert got[k] == pytest.approx(want, rel=2e-13, abs=1e-300)


def test_linear_part_is_exact_at_any_step() -> None:
    """A linear truck (no internal states) with every mode in the linear part: free vibration
    at dt = 20 ms equals expm(A t) y0, where RK4 at that step is far off (or unstable)."""
    m = load_vehicle("two-axle-planar-linear")
    m.equilibrium()
    n = m.n_dof
    _diag, lam, v, w = fast_block(m)
    a = jacobian(m)
    dt, nsteps = 0.02, 100
    y0 = np.zeros(2 * n)
    y0[0], y0[1] = 0.01, 0.004  # body bounce and pitch: small, no tyre leaves the road
    vm = m.engine_data()
    ne, nc = len(m.elements), len(m.contacts)

    def run(xs: object) -> np.ndarray:
        out = engine.make_outputs(nsteps + 1, n, ne, nc)
        engine.integrate(vm, no_control(), engine.still_road(nc, nsteps), engine.NO_STRUCTURE,
                         engine.NO_MODAL_STEP, xs, 0, np.zeros(1), dt, nsteps, 1,
                         y0[:n].copy(), y0[n:].copy(), out)
        return np.hstack([out.q, out.qd]) if out.status[0] == engine.OK else None

    keep = lam.imag >= 0
    vv = v[:, keep] * np.where(lam[keep].imag > 0, 2.0, 1.0)
    xs_all = stiff_step(n, dt, lam[keep], vv, w[keep])
    got = run(xs_all)
    t = np.arange(nsteps + 1) * dt
    want = np.array([scipy.linalg.expm(a * ti) @ y0 for ti in t])
    scale = np.abs(want).max(axis=0)
    assert np.abs(got - want).max(axis=0).max() < 1e-6 * scale.max()
    rk4 = run(engine.RK4_STEP)
    assert rk4 is None or np.abs(rk4 - want).max() > 1e-2 * scale.max()


def test_stable_and_accurate_where_rk4_is_refused(road: object) -> None:
    """The balanced tandem at 8 ms: RK4 is refused (and diverges when forced); the
    exponential scheme runs, within 1 % of a fine RK4 run in every tyre load's and the body's
    and axles' acceleration RMS (the beam's angular acceleration, which rings at 73 Hz, above
    the 62.5 Hz Nyquist frequency of the 8 ms record: within 1.5 %), and within 3 % at 16 ms
    (the body and axles only)."""
    m = load_vehicle("three-axle-balanced-planar")
    with pytest.raises(InputError):
        check_time_step(m, 8e-3)
    check_time_step(m, 8e-3, "exponential")
    with pytest.raises(ConvergenceError):
        simulate(m, road, SPEED, duration=10.0, dt=8e-3, check_dt=False)
    ref = simulate(m, road, SPEED, duration=10.0, dt=5e-4, output_dt=8e-3)

    def rms(ds: object, var: str) -> np.ndarray:
        x = ds[var].values[250:]  # after the fade-in
        x = x - x.mean(axis=0)
        return np.sqrt((x ** 2).mean(axis=0))

    for dt, tol in ((8e-3, 0.01), (16e-3, 0.03)):
        ds = simulate(m, road, SPEED, duration=10.0, dt=dt, output_dt=16e-3 if dt > 8e-3
                      else 8e-3, scheme="exponential", check_dt=False)
        assert ds.attrs["scheme"] == "exponential"
        r = ref.isel(time=slice(None, None, 2)) if dt > 8e-3 else ref
        for var in ("tire_force", "acceleration"):
            a, b = rms(ds, var), rms(r, var)
            if var == "acceleration":
                # the beam's angular acceleration rings at 73 Hz, above the Nyquist frequency
                # of the record (62.5 Hz at 8 ms, 31 Hz at 16 ms): at 16 ms the body and axles
                # only, at 8 ms the beam with a wider margin (1.1 % measured)
                if dt <= 8e-3:
                    assert abs(a[5] - b[5]) / b[5] < 0.015
                a, b = a[:5], b[:5]
            assert np.max(np.abs(a - b) / b) < tol, (dt, var)


def test_converges_to_the_fine_solution(road: object) -> None:
    """Halving the step shrinks the error against a fine RK4 run as fast as RK4's own (two-axle
    truck with Besinger dampers, their series-spring states in the exponential part); at 8 ms,
    past RK4's stability check, the error is a fraction of RK4's. Both converge at first order
    at small steps: the road profile is linear between its points, so the road velocity under
    a tyre jumps at every point, and each jump costs any fixed-step method O(dt^2) locally."""
    m = load_vehicle("two-axle-planar")
    assert relaxing_elements(m) == {"front.damper0", "rear.damper0"}
    ref = simulate(m, road, SPEED, duration=6.0, dt=6.25e-5, output_dt=8e-3)
    z = ref["displacement"].values

    def err(dt: float, scheme: str) -> float:
        ds = simulate(m, road, SPEED, duration=6.0, dt=dt, output_dt=8e-3, scheme=scheme,
                      check_dt=False)
        return float(np.abs(ds["displacement"].values - z).max() / np.abs(z).max())

    steps = (8e-3, 4e-3, 2e-3, 1e-3)
    e_exp = [err(dt, "exponential") for dt in steps]
    e_rk4 = [err(dt, "rk4") for dt in steps]
    assert e_exp[0] < 0.2 * e_rk4[0] and e_exp[0] < 0.003
    for a, b in itertools.pairwise(e_exp):
        assert b < a / 1.5, e_exp
    for a, b in zip(e_exp[1:], e_rk4[1:], strict=True):
        assert a < 1.25 * b, (e_exp, e_rk4)


@pytest.mark.parametrize("name", ["two-axle-planar", "three-axle-balanced-planar"])
def test_element_forces_within_half_a_percent_at_8_ms(road: object, name: str) -> None:
    """The step target: at 8 ms every element force's RMS (about its mean) within 0.5 % of an
    RK4 run at dt/8 = 1 ms (recorded at the same instants). Without the damper states'
    sub-steps across the kinks of their law and the axle-hop modes in the linear part, the
    dampers were 0.52-0.59 % off here (BENCHMARKS.md)."""
    m = load_vehicle(name)
    ref = simulate(m, road, SPEED, duration=15.0, dt=1e-3, output_dt=8e-3, check_dt=False)
    ds = simulate(m, road, SPEED, duration=15.0, dt=8e-3, output_dt=8e-3, scheme="exponential")

    def rms(d: object) -> np.ndarray:
        f = d["force"].values[250:]  # after the fade-in
        f = f - f.mean(axis=0)
        return np.sqrt((f ** 2).mean(axis=0))

    a, b = rms(ds), rms(ref)
    assert np.max(np.abs(a - b) / b) < 0.005


def test_kink_substeps_only_for_states_faster_than_the_step() -> None:
    """Sub-steps for the relaxing states with ``|d s'/d s| dt > 1.2`` at rest: the two-axle
    truck's dampers (200-214 1/s) at 8 ms, not at 4 ms; the articulated truck's (125 1/s) not
    at 8 ms."""
    from truckdyn.solve.stiff import KINK_STEP_MIN, static_state_slopes

    two = load_vehicle("two-axle-planar")
    slopes = static_state_slopes(two)
    assert np.all(slopes[slopes < 0] * -8e-3 > KINK_STEP_MIN)
    assert stiff_data([two], 8e-3, "exponential").dsub.tolist() == [1, 1]
    assert stiff_data([two], 4e-3, "exponential").dsub.tolist() == [0, 0]
    artic = load_vehicle("five-axle-artic-planar")
    xs = stiff_data([artic], 8e-3, "exponential")
    assert xs.didx.size > 0 and not xs.dsub.any()


def test_kink_substeps_resolve_a_blow_off() -> None:
    """A step through a Besinger damper's knee into its blow-off branch: the sub-stepped state
    at the step's end equals the state integrated by a fine RK4 along the same prescribed
    damper speed (an independent scalar integration, 4096 steps), where the frozen-Jacobian
    ETDRK4 of the step misses it."""
    from truckdyn.components.kernels import element_eval

    m = load_vehicle("two-axle-planar")
    m.equilibrium()
    vm = m.engine_data()
    e = [el.name for el in m.elements].index("rear.damper0")
    p = vm.par[e]
    kind = int(vm.kind[e])
    h = 8e-3
    # the damper speed rises linearly from 0.1 to 1.2 m/s over the step: through the knee
    v0, v1 = 0.1, 1.2

    def rate(y: float, v: float) -> float:
        s = np.array([y, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        ds = np.zeros_like(s)
        element_eval(kind, p, 0.0, v, s, ds)
        return float(ds[0])

    def fine(y: float, n: int = 4096) -> float:
        hs = h / n
        for i in range(n):
            t = i * hs
            va, vb, vc = (v0 + (v1 - v0) * (t + c * hs) / h for c in (0.0, 0.5, 1.0))
            k1 = rate(y, va)
            k2 = rate(y + 0.5 * hs * k1, vb)
            k3 = rate(y + 0.5 * hs * k2, vb)
            k4 = rate(y + hs * k3, vc)
            y += hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return y

    y0 = 0.0
    y_true = fine(y0)
    # the frozen-Jacobian answer: the state relaxing with the start's slope under the same
    # speed history (ETDRK4 is exact for that linear law), here by the same fine integration
    d = 1e-9
    lam0 = (rate(y0 + d, v0) - rate(y0, v0)) / d
    b0 = rate(y0, v0)

    def frozen(n: int = 4096) -> float:
        y = y0
        hs = h / n
        for i in range(n):
            t = (i + 0.5) * hs
            va = v0 + (v1 - v0) * t / h
            y += hs * (b0 + (va - v0) + lam0 * (y - y0))
        return y

    y_frozen = frozen()
    # one element on coordinate 0 (x = q0, x' = q0'), the damper's row; the step's end
    # holds the frozen answer, which _kink_substeps checks and replaces
    from truckdyn.components.base import MAXSTATE
    from truckdyn.solve.etd import stiff_step

    one = engine.EngineModel(
        kind=np.array([kind], np.int64), par=np.ascontiguousarray(p.reshape(1, -1)),
        x0=np.zeros(1), soff=np.zeros(1, np.int64), rin=np.full(1, -1, np.int64),
        g_idx=np.zeros((1, 1), np.int64), g_val=np.ones((1, 1)), a0=np.zeros(1),
        hr_ptr=np.array([0, 1], np.int64), hr_e=np.zeros(1, np.int64), hr_v=np.ones(1),
        g_n=np.ones(1, np.int64))
    xs = stiff_step(1, h, diag_states=np.zeros(1, np.int64),
                    diag_elements=np.zeros(1, np.int64), diag_substep=np.ones(1, np.int64))
    wk = engine.make_work(1, 1 + MAXSTATE, 1, 0, 0, 0, 1)
    wk.sv[:, 0] = (0.0, v0, y0)
    wk.lam[0] = lam0
    wk.acc[0, 0] = wk.acc[3, 0] = (v1 - v0) / h  # the damper's acceleration: constant
    q = np.array([0.5 * (v0 + v1) * h, 0.0])
    qd = np.array([v1, 0.0])
    st = np.zeros(1 + MAXSTATE)
    st[0] = y_frozen
    engine._kink_substeps(one, xs, h, q, qd, st, wk, False)
    assert abs(y_frozen - y_true) > 0.05 * abs(y_true)  # the frozen slope misses the knee
    assert abs(st[0] - y_true) < 2e-3 * abs(y_true), (st[0], y_true, y_frozen)


def test_rk4_scheme_is_the_default_engine(road: object) -> None:
    m = load_vehicle("two-axle-planar")
    a = simulate(m, road, SPEED, duration=2.0, dt=4e-3)
    b = simulate(m, road, SPEED, duration=2.0, dt=4e-3, scheme="rk4")
    assert a.attrs["scheme"] == "rk4"
    np.testing.assert_array_equal(a["force"].values, b["force"].values)
    assert stiff_data([m], 4e-3, "rk4").on == 0
    with pytest.raises(InputError, match="scheme"):
        simulate(m, road, SPEED, duration=2.0, dt=4e-3, scheme="implicit")


def test_stacked_vehicles_equal_separate_runs(road: object) -> None:
    """Two vehicles on one road (no structure) are two independent runs, with the fast modes
    and relaxing states of each at its own place in the stacked vector."""
    a = load_vehicle("three-axle-balanced-planar")
    b = load_vehicle("two-axle-planar")
    both = simulate_vehicles([VehicleRun(a, SPEED, None, 0.0), VehicleRun(b, SPEED, None, 0.0)],
                             road, duration=4.0, dt=8e-3, scheme="exponential")
    for m, ds in zip((a, b), both, strict=True):
        one = simulate_vehicles([VehicleRun(m, SPEED, None, 0.0)], road, duration=4.0, dt=8e-3,
                                scheme="exponential")[0]
        np.testing.assert_allclose(ds["force"].values, one["force"].values, rtol=1e-10,
                                   atol=1e-6)


def test_auto_step_follows_the_record(road: object) -> None:
    """``dt = "auto"`` with the exponential scheme goes to 8 ms when the record asked for is
    8 ms; without one it stays at 4 ms, the record the ride metrics need (at 8 ms they are
    NaN), as RK4's auto does."""
    from truckdyn.solve.auto_step import auto_dt_max
    from truckdyn.solve.summary import run_metrics

    m = load_vehicle("two-axle-planar-seat")
    # RK4 is held below 8 ms by the dampers' series springs (tau 2.13 ms: dt <= 5.6 ms, so 4 ms
    # divides the 8 ms record); the exponential scheme takes them exactly
    assert stable_step(m, 8e-3, 8e-3) == pytest.approx(4e-3)
    assert stable_step(m, 8e-3, 8e-3, "exponential") == pytest.approx(8e-3)
    assert auto_dt_max("rk4", 8e-3) == auto_dt_max("rk4") == 4e-3
    assert auto_dt_max("exponential") == 4e-3
    assert auto_dt_max("exponential", 8e-3) == auto_dt_max("exponential", 0.1) == 8e-3
    # never above a finer record (it was refused: "below the integration step dt_max")
    assert auto_dt_max("exponential", 2e-3) == auto_dt_max("rk4", 2e-3) == 2e-3
    ds = simulate(m, road, SPEED, duration=1.0, dt="auto", output_dt="2 ms")
    assert ds.attrs["dt_s"] == pytest.approx(2e-3) and ds.attrs["output_dt_s"] == 2e-3
    ds = simulate(m, road, SPEED, duration=4.0, dt="auto", scheme="exponential")
    assert ds.attrs["dt_s"] == pytest.approx(4e-3)
    assert np.isfinite(run_metrics(ds)["ride"]["seat"]["aw_m_s2"])
    ds = simulate(m, road, SPEED, duration=4.0, dt="auto", scheme="exponential",
                  output_dt="8 ms")
    assert ds.attrs["dt_s"] == pytest.approx(8e-3)
    assert np.isnan(run_metrics(ds)["ride"]["seat"]["aw_m_s2"])


def test_cli_scheme_option(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from .helpers_cli import run

    rc, out, err = run(capsys, "simulate", "two-axle-planar", "--duration", "2s", "--dt", "8ms",
                       "--scheme", "exponential", "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert res["scheme"] == "exponential" and res["dt_s"] == pytest.approx(8e-3)
    for extra, dt in (([], 4e-3), (["--output-dt", "8ms"], 8e-3)):  # auto follows the record
        rc, out, err = run(capsys, "simulate", "two-axle-planar", "--duration", "2s", "--dt",
                           "auto", "--scheme", "exponential", "--json", *extra)
        assert rc == 0, err
        assert json.loads(out)["dt_s"] == pytest.approx(dt)
    rc, out, err = run(capsys, "simulate", "two-axle-planar", "--duration", "2s", "--dt", "8ms")
    assert rc == 2 and "rear.damper0" in err and "Traceback" not in err
    rc, out, err = run(capsys, "simulate", "two-axle-planar", "--scheme", "<b>x</b>")
    assert rc == 2 and "--scheme" in err and "Traceback" not in err


def test_a_defective_fast_mode_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """A fast mode whose left and right eigenvectors are orthogonal (a defective eigenvalue)
    has no projection: the scheme refuses it with the step that RK4 would need, rather than
    integrating with an ill-defined linear part."""
    import truckdyn.solve.stiff as stiff

    m = load_vehicle("three-axle-balanced-planar")
    diag, lam, v, w = fast_block(m)
    fast = int(np.argmax(np.abs(lam)))
    w_bad = w.copy()
    w_bad[fast] = np.inf  # what fast_block stores for a mode below COSINE_MIN
    monkeypatch.setattr(stiff, "fast_block", lambda model: (diag, lam, v, w_bad))
    with pytest.raises(InputError, match="not diagonalisable"):
        stiff_data([m], 8e-3, "exponential")
    stiff_data([m], 1e-3, "exponential")  # below the limit the mode stays in RK4's part
