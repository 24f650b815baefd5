"""Assembled vehicles: equilibrium, balance-beam load equalisation, accuracy, bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from truckdyn.errors import InputError
from truckdyn.road.generate import generate_profile
from truckdyn.solve.simulate import simulate
from truckdyn.vehicle import library_names, load_vehicle
from truckdyn.vehicle.model import G

ROOT = Path(__file__).resolve().parents[1]


def test_every_library_vehicle_loads_and_carries_its_weight() -> None:
    for name in library_names():
        m = load_vehicle(name)
        total = sum(m.static_loads.values())
        assert total == pytest.approx(G * m.meta["total_mass"], rel=1e-6), name


def test_balance_beam_shares_the_load_by_its_arms() -> None:
    # beam CG at the pivot, arms 0.70 m each: the two tandem axles carry equal loads
    # (moment balance of a massless beam about its pivot: F2 l2 = F3 l3, so F2/F3 = l3/l2),
    # unlike the independent tandem
    bal = load_vehicle("three-axle-balanced-planar")
    assert bal.static_loads["middle"] == pytest.approx(bal.static_loads["rear"], rel=1e-6)
    ind = load_vehicle("three-axle-independent-planar")
    assert ind.static_loads["middle"] != pytest.approx(ind.static_loads["rear"], rel=1e-2)


def test_moment_balance_of_a_two_axle_truck() -> None:
    # statics by hand: axle loads from the lever rule about the laden CG
    m = load_vehicle("two-axle-planar")
    cfg = m.meta["config"]
    mb = cfg["body"]["mass"] + cfg["payload"]["mass"]
    xcg = cfg["payload"]["mass"] * cfg["payload"]["x"] / mb
    xf, xr = cfg["axles"][0]["x"], cfg["axles"][1]["x"]
    front = mb * G * (xcg - xr) / (xf - xr) + cfg["axles"][0]["mass"] * G
    assert m.static_loads["front"] == pytest.approx(front, rel=1e-6)


@pytest.mark.parametrize("name", ["three-axle-balanced-spatial", "two-axle-planar-seat"])
def test_smooth_road_gives_no_motion_for_nonlinear_trucks(name: str) -> None:
    m = load_vehicle(name)
    road = generate_profile(road_class="A", length=400.0, n_tracks=2, track_width=2.0, seed=1)
    flat = type(road)(x0=road.x0, dx=road.dx, z=np.zeros_like(road.z),
                      track_width=road.track_width)
    ds = simulate(m, flat, speed=20.0, duration=5.0, dt=2e-3)
    assert float(np.abs(ds["displacement"]).max()) < 1e-9
    assert float(np.abs(ds["acceleration"]).max()) < 1e-6


def _metrics(ds) -> np.ndarray:
    return np.array([float(ds["accel_cg"].std()),
                     *ds["tire_force"].std("time").values,
                     *ds["deflection"].where(ds.element_role == "spring", drop=True)
                     .std("time").values])


def test_halving_dt_changes_rms_by_less_than_half_a_percent() -> None:
    m = load_vehicle("three-axle-balanced-spatial")
    road = generate_profile(road_class="C", length=600.0, n_tracks=2, track_width=2.0, seed=3)
    a = _metrics(simulate(m, road, 20.0, duration=20.0, dt=2e-3, output_dt=4e-3))
    b = _metrics(simulate(m, road, 20.0, duration=20.0, dt=1e-3, output_dt=4e-3))
    np.testing.assert_allclose(a, b, rtol=5e-3)


def test_engine_agrees_with_solve_ivp_radau() -> None:
    from truckdyn.solve.reference import simulate_reference

    m = load_vehicle("two-axle-planar")
    road = generate_profile(road_class="C", length=300.0, seed=5)
    fast = simulate(m, road, 15.0, duration=3.0, dt=1e-3, output_dt=5e-3)
    ref = simulate_reference(m, road, 15.0, duration=3.0, output_dt=5e-3, rtol=1e-8,
                             atol=1e-10)
    for var in ("accel_cg", "tire_force"):
        a = fast[var].values
        b = ref[var].values
        err = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean((b - b.mean()) ** 2))
        assert err < 5e-3, (var, err)


def test_linearized_vehicle_is_linear_and_keeps_static_state() -> None:
    m = load_vehicle("two-axle-spatial")
    lin = m.linearized()
    assert {e.component.model for e in lin.elements} <= {"linearized", "point", "linear"}
    np.testing.assert_allclose(lin.x_static, m.x_static, rtol=1e-9, atol=1e-12)
    assert lin.meta["linearized"]["amplitude_m"] == 0.01


def test_bad_vehicle_files_name_the_field(tmp_path: Path) -> None:
    base = (ROOT / "src/truckdyn/vehicle/builtin/quarter-truck.toml").read_text()
    cases = {
        'mass = "-500 kg"': ("axles[0].mass", base.replace('mass = "500 kg"',
                                                           'mass = "-500 kg"')),
        "tire": ("axles[0].tire", base.replace('tire = { model = "point", k = "2e6 N/m", '
                                               'c = "0 N*s/m" }', "")),
        "model": ("unknown", base.replace('model = "linear", c', 'model = "magic", c')),
        "units": ("mass", base.replace('mass = "4000 kg"', 'mass = "4000 m"')),
    }
    for label, (needle, text) in cases.items():
        p = tmp_path / f"{label.split()[0]}.toml"
        p.write_text(text)
        with pytest.raises(InputError, match=needle.replace("[", r"\[").replace("]", r"\]")):
            load_vehicle(p)


def test_include_a_fitted_params_file(tmp_path: Path) -> None:
    (tmp_path / "damper.toml").write_text('model = "linear"\nc = 15000.0\n[meta]\nnrmse = 0.01\n')
    text = (ROOT / "src/truckdyn/vehicle/builtin/quarter-truck.toml").read_text().replace(
        'suspension.damper = { model = "linear", c = "1.5e4 N*s/m" }',
        'suspension.damper = { include = "damper.toml" }')
    (tmp_path / "v.toml").write_text(text)
    m = load_vehicle(tmp_path / "v.toml")
    assert m.elements[1].component.c == 15000.0


def test_beam_pivot_outside_axles_is_refused(tmp_path: Path) -> None:
    text = (ROOT / "src/truckdyn/vehicle/builtin/three-axle-balanced-planar.toml").read_text()
    (tmp_path / "v.toml").write_text(text.replace("pivot_x = -2.78", "pivot_x = -5.0"))
    with pytest.raises(InputError, match="pivot"):
        load_vehicle(tmp_path / "v.toml")


def test_cli_simulate_json_and_errors(tmp_path: Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "truckdyn", *args], capture_output=True,
                              text=True, timeout=300)

    r = run("simulate", "quarter-truck", "--road", "C", "--speed", "72km/h", "--duration",
            "5s", "--json", "--out", str(tmp_path / "run.nc"))
    assert r.returncode == 0, r.stderr
    import json

    out = json.loads(r.stdout)
    assert out["speed_m_s"] == pytest.approx(20.0)
    ax = out["metrics"]["axles"]["front"]
    assert ax["static_load_N"] == pytest.approx(4500 * G)
    assert 0 < ax["dlc"] < 1
    assert (tmp_path / "run.nc").exists()
    for args, needle in [(("simulate", "no-such-truck"), "unknown vehicle"),
                         (("simulate", "quarter-truck", "--dt", "0.2"), "too large"),
                         (("simulate", "quarter-truck", "--road", "Z9"), "--road"),
                         (("simulate", "quarter-truck", "--speed", "3 kg"), "--speed")]:
        r = run(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert needle in r.stderr and "Traceback" not in r.stderr


def test_a_new_vehicle_does_not_compile_the_engine_again() -> None:
    from truckdyn.solve import engine

    road = generate_profile(road_class="C", length=300.0, n_tracks=2, track_width=2.0, seed=2)
    simulate(load_vehicle("quarter-truck"), road, 20.0, duration=0.5, dt=2e-3)
    n_sig = len(engine._integrate.signatures)
    for name in ("three-axle-balanced-spatial", "two-axle-planar-seat-linear-unladen"):
        simulate(load_vehicle(name), road, 20.0, duration=0.5, dt=5e-4)
    assert len(engine._integrate.signatures) == n_sig


def test_cab_on_mounts_carries_cab_and_seat() -> None:
    from truckdyn.vehicle.assemble import assemble, parse_config
    from truckdyn.vehicle.library import load_config

    raw, _, _ = load_config("two-axle-planar-seat")
    raw["cab"] = {"mass": "900 kg", "pitch_inertia": "800 kg*m**2", "x": 2.3,
                  "mounts": [{"x": 2.9, "spring": {"model": "linear", "k": "4e5 N/m"},
                              "damper": {"model": "linear", "c": "8e3 N*s/m"}},
                             {"x": 1.7, "spring": {"model": "linear", "k": "4e5 N/m"},
                              "damper": {"model": "linear", "c": "8e3 N*s/m"}}]}
    m = assemble(parse_config(raw))
    assert {"z_cab", "theta_cab"} <= set(m.dofs)
    mounts = [i for i, e in enumerate(m.elements) if e.role == "cab_spring"]
    carried = -sum(m.static_force(m.elements[i], float(m.x_static[i])) for i in mounts)
    assert carried == pytest.approx(G * (900 + raw["seat"]["mass"]), rel=1e-6)
    # moments about the cab CG: the seat (at x = 2.3 = cab CG) loads both mounts equally
    f = [-m.static_force(m.elements[i], float(m.x_static[i])) for i in mounts]
    assert f[0] == pytest.approx(f[1], rel=1e-6)
    flat = generate_profile(road_class="A", length=300.0, seed=1)
    flat = type(flat)(x0=flat.x0, dx=flat.dx, z=np.zeros_like(flat.z))
    ds = simulate(m, flat, 20.0, duration=2.0, dt=2e-3)
    assert float(np.abs(ds["displacement"]).max()) < 1e-9
    assert "accel_cab" in ds


def test_divergence_is_reported_with_time_and_element() -> None:
    from truckdyn.errors import ConvergenceError

    m = load_vehicle("quarter-truck")
    road = generate_profile(road_class="E", length=400.0, seed=1)
    with pytest.raises(ConvergenceError, match=r"diverged at t = .* s"):
        simulate(m, road, 20.0, duration=20.0, dt=0.08, check_dt=False)


def test_variable_speed_history(tmp_path: Path) -> None:
    # the CG position is the integral of the speed history (trapezoid between points)
    m = load_vehicle("quarter-truck")
    road = generate_profile(road_class="C", length=600.0, seed=4)
    ds = simulate(m, road, (np.array([0.0, 10.0]), np.array([10.0, 30.0])), duration=10.0,
                  dt=2e-3)
    travel = float(ds["position"][-1] - ds["position"][0])
    assert travel == pytest.approx(0.5 * (10 + 30) * 10, rel=1e-3)
    p = tmp_path / "speed.csv"
    p.write_text("time [s],speed [km/h]\n0,36\n10,108\n")
    r = subprocess.run([sys.executable, "-m", "truckdyn", "simulate", "quarter-truck",
                        "--speed-profile", str(p), "--duration", "10s", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    import json

    assert json.loads(r.stdout)["speed_m_s"] == pytest.approx(20.0, rel=2e-2)


def test_export_netcdf_csv_mat_round_trip(tmp_path: Path) -> None:
    from scipy.io import loadmat

    from truckdyn.solve.export import load_run, save_run

    m = load_vehicle("two-axle-planar-seat")
    road = generate_profile(road_class="C", length=200.0, seed=8)
    ds = simulate(m, road, 15.0, duration=2.0, dt=2e-3)
    save_run(ds, tmp_path / "run.nc")
    back = load_run(tmp_path / "run.nc")
    np.testing.assert_array_equal(back["tire_force"].values, ds["tire_force"].values)
    assert back["lift_off"].dtype == bool
    assert back.attrs["vehicle"] == ds.attrs["vehicle"]
    save_run(ds, tmp_path / "run.csv")
    import pandas as pd

    tab = pd.read_csv(tmp_path / "run.csv")
    assert "time [s]" in tab.columns
    col = next(c for c in tab.columns if c.startswith("tire_force:front.tire"))
    np.testing.assert_allclose(tab[col].values, ds["tire_force"].sel(tire="front.tire").values,
                               rtol=1e-8)
    save_run(ds, tmp_path / "run.mat")
    mat = loadmat(tmp_path / "run.mat")
    np.testing.assert_allclose(mat["accel_seat"].ravel(), ds["accel_seat"].values)
    with pytest.raises(InputError, match="unknown format"):
        save_run(ds, tmp_path / "run.xlsx")
    (tmp_path / "other.nc").write_bytes(b"not netcdf")
    with pytest.raises(InputError, match=r"other\.nc"):
        load_run(tmp_path / "other.nc")


def test_a_long_road_gives_the_same_run_as_the_stretch_it_needs(tmp_path: Path) -> None:
    # simulate prepares only the stretch of road the run rolls over (plus the enveloping base)
    # when that is under half the road:
    # the same run on a 20x longer road must be bit-identical, with and without enveloping
    text = (Path(__file__).parents[1] / "src/truckdyn/vehicle/builtin/quarter-truck.toml"
            ).read_text().replace('c = "0 N*s/m" }', 'c = "0 N*s/m", envelope_length = "0.5 m" }')
    p = tmp_path / "env.toml"
    p.write_text(text)
    long_road = generate_profile(road_class="D", length=2000.0, seed=4)
    # 80 m of travel, 0.5 m enveloping base, dx = 5 cm: a road this short is used whole
    short_road = long_road.crop(long_road.x0, long_road.x0 + 80.55)
    for m in (load_vehicle("quarter-truck"), load_vehicle(p)):
        a = simulate(m, long_road, 20.0, duration=4.0, dt=2e-3)
        b = simulate(m, short_road, 20.0, duration=4.0, dt=2e-3)
        for name in ("displacement", "tire_force", "road"):
            np.testing.assert_array_equal(a[name].values, b[name].values)


def test_time_step_check_covers_the_soft_compression_of_a_besinger_damper(tmp_path: Path) -> None:
    # an asymmetric damper with little compression damping: at rest its slope is
    # (Ce + Cc)/2 and the linearised modes allow ~4.6 ms, but at v_d = -sqrt(2) alpha the slope
    # is c2 - 1.0887 c1 = 680 N s/m and the series spring relaxes in 680/k1 = 0.11 ms
    import re

    from truckdyn.solve.stability import RK4_LIMIT, check_time_step, modes, stable_step

    text = (Path(__file__).parents[1] / "src/truckdyn/vehicle/builtin/two-axle-planar.toml"
            ).read_text()
    text = re.sub(r"Cc = [0-9.e+]+, Ce = [0-9.e+]+", "Cc = 1500.0, Ce = 20000.0", text)
    p = tmp_path / "soft.toml"
    p.write_text(text)
    m = load_vehicle(p)
    assert RK4_LIMIT / float(modes(m)[0]["abs"]) > 4e-3  # the modes alone would accept 2 ms
    with pytest.raises(InputError, match=r"element rear\.damper0.*time constant down to 0\.000113"):
        check_time_step(m, 2e-3)
    dt_ok = stable_step(m, dt=4e-3, output_dt=4e-3)
    assert dt_ok <= 2.78 * 680 / 6e6 and dt_ok >= 0.25e-3
    check_time_step(m, dt_ok)
    # the refusal is right: 2 ms gives RMS results several per cent off, the accepted step
    # agrees with a step four times smaller within 0.5 %
    road = generate_profile(road_class="D", length=400.0, seed=3)

    def rms(dt: float) -> np.ndarray:
        ds = simulate(m, road, 20.0, duration=15.0, dt=dt, output_dt=4e-3, check_dt=False)
        return np.array([float(ds["accel_cg"].std()), *ds["tire_force"].std("time").values])

    fine = rms(dt_ok / 4)
    assert np.max(np.abs(rms(2e-3) / fine - 1)) > 0.03
    assert np.max(np.abs(rms(dt_ok) / fine - 1)) < 0.005


TRIDEM = """
name = "tridem"
mode = "planar"
[body]
mass = "12000 kg"
pitch_inertia = "40000 kg*m^2"
[[axles]]
name = "front"
x = "3.0 m"
mass = "700 kg"
suspension.spring = { model = "linear", k = "6e5 N/m" }
suspension.damper = { model = "linear", c = "2e4 N*s/m" }
tire = { model = "point", k = "1.8e6 N/m" }
[[axles]]
name = "r1"
x = "-1.8 m"
mass = "900 kg"
suspension.spring = { model = "linear", k = "1.2e6 N/m" }
suspension.damper = { model = "linear", c = "2e4 N*s/m" }
tire = { model = "point", k = "3.5e6 N/m" }
[[axles]]
name = "r2"
x = "-3.1 m"
mass = "900 kg"
suspension.spring = { model = "linear", k = "0.8e6 N/m" }
suspension.damper = { model = "linear", c = "2e4 N*s/m" }
tire = { model = "point", k = "3.5e6 N/m" }
[[axles]]
name = "r3"
x = "-4.4 m"
mass = "900 kg"
suspension.spring = { model = "linear", k = "1.2e6 N/m" }
suspension.damper = { model = "linear", c = "2e4 N*s/m" }
tire = { model = "point", k = "3.5e6 N/m" }
[[groups]]
name = "tridem"
type = "balance_beam"
axles = ["r1", "r2", "r3"]
pivot_x = "-2.9 m"
mass = "80 kg"
inertia = "20 kg*m^2"
"""


def test_tridem_on_one_beam_balances_the_moments_about_its_pivot(tmp_path: Path) -> None:
    # one rigid beam over three axles: in equilibrium sum_i (x_i - x_p) F_i = 0 for the spring
    # forces at the beam points over the axles (I_b beta'' = sum of their moments), and the tyres
    # carry the whole weight; the body's own lever rule then fixes the front load
    p = tmp_path / "tridem.toml"
    p.write_text(TRIDEM)
    m = load_vehicle(p)
    assert "beta_tridem" in m.dofs and m.n_dof == 7
    assert m.x_static is not None
    spring = {e.axle: -m.static_force(e, float(x)) for e, x in zip(m.elements, m.x_static,
                                                                     strict=True)
              if e.role == "spring"}  # compression positive
    xs = {"r1": -1.8, "r2": -3.1, "r3": -4.4}
    moment = sum((xs[a] - (-2.9)) * spring[a] for a in xs)
    assert abs(moment) < 1e-6 * max(spring.values())
    total = (12000 + 80 + 700 + 3 * 900) * G
    assert sum(m.static_loads.values()) == pytest.approx(total, rel=1e-9)
    # the body (its weight at its CG, x = 0) and the beam (its weight at the pivot) hang on the
    # front spring and the tridem springs: forces and moments about the CG
    body = 12000 * G + 80 * G
    assert spring["front"] + sum(spring[a] for a in xs) == pytest.approx(body, rel=1e-9)
    assert spring["front"] * 3.0 + sum(spring[a] * xs[a] for a in xs) == pytest.approx(
        80 * G * -2.9, abs=1e-6 * body)


def test_engine_right_hand_side_has_no_reference_counting() -> None:
    # the engine's right-hand side runs 4 times per step for every element; compiled with
    # numba's refcount runtime it spent three quarters of its time in atomic incref/decref
    # (BENCHMARKS.md). Compile it afresh for the engine's argument types and read the LLVM IR:
    # no NRT refcount call may remain (and with the runtime on, there are some: the check bites)
    from numba import njit

    from truckdyn.components.base import MAXSTATE
    from truckdyn.solve import engine

    if not engine.RHS_OPTIONS:
        pytest.skip("this numba has no _nrt option: the engine runs with the runtime (slower)")
    m = load_vehicle("three-axle-balanced-spatial")
    vm = m.engine_data()
    n, ne, nc = m.n_dof, len(m.elements), len(m.contacts)
    ns = int(m.state_offsets()[1])
    st = np.zeros(ns + MAXSTATE)
    st[:ns] = m.s_static
    qdd, dst, xe, fe = np.zeros(n + 1), np.zeros(ns + MAXSTATE), np.zeros(ne), np.zeros(ne)
    rd = engine.still_road(nc, 1)
    sd = engine.NO_STRUCTURE
    e0 = np.zeros(0)
    from truckdyn.control.kernels import no_control

    ctl = no_control()
    args = (np.zeros(n + 1), np.zeros(n + 1), st, e0, e0, 0, vm, ctl, rd, sd,
            np.zeros(nc), np.zeros(nc), np.zeros((nc, 0)), np.zeros((nc, 0)),
            np.zeros(nc, dtype=np.int64), e0, qdd, dst, np.zeros(0), xe, fe, np.zeros(ne),
            np.full(1, -1, dtype=np.int64))
    engine._rhs(*args)
    # at rest in static equilibrium on a flat road: no acceleration, no state rates
    assert np.abs(qdd).max() < 1e-9 and np.abs(dst).max() < 1e-9
    sig = engine._rhs.signatures[0]
    for opts, refcounted in ((engine.RHS_OPTIONS, False), ({}, True)):
        f = njit(cache=False, fastmath=engine.FASTMATH, **opts)(engine._rhs.py_func)
        f.compile(sig)
        ir = f.inspect_llvm(sig)
        assert ("NRT_incref" in ir or "NRT_decref" in ir) == refcounted, opts


def test_engine_step_loop_has_no_reference_counting() -> None:
    # the step loop inlines the right-hand side (with every element kernel) once; it must be
    # compiled without the refcount runtime too, or the saving of the inlining is lost to
    # atomic incref/decref pairs per element and stage. Called here directly (at rest in
    # static equilibrium on a flat road: it stays there) so that numba lists its signature
    from truckdyn.components.base import MAXSTATE
    from truckdyn.control.kernels import no_control
    from truckdyn.solve import engine

    if not engine.RHS_OPTIONS:
        pytest.skip("this numba has no _nrt option: the engine runs with the runtime (slower)")
    m = load_vehicle("three-axle-balanced-spatial")
    vm = m.engine_data()
    n, ne, nc = m.n_dof, len(m.elements), len(m.contacts)
    nstate = int(m.state_offsets()[1])
    ns = nstate + MAXSTATE
    st = np.zeros(ns)
    st[:nstate] = m.s_static
    nsteps = 20
    z = np.zeros
    wk = engine.make_work(n, ns, ne, nc, 0, 0)
    out = engine.make_outputs(nsteps + 1, n, ne, nc)
    q, qd = z(n + 1), z(n + 1)
    engine._steps(vm, no_control(), engine.still_road(nc, nsteps), engine.NO_STRUCTURE,
                  engine.NO_MODAL_STEP, None, nstate, 1e-3, nsteps, 1, q, qd, st,
                  z(0), z(0), wk, out)
    assert out.status[0] == engine.OK
    assert np.abs(out.q).max() < 1e-9 and np.abs(out.qdd).max() < 1e-9
    # compiled afresh with the options the engine declares for it (the IR of a function loaded
    # from numba's cache cannot be inspected): dropping the refcount-free option from its
    # decorator brings the NRT calls back (the check on _rhs above shows that they appear)
    from numba import njit

    opts = {k: v for k, v in engine._steps.targetoptions.items() if k != "nopython"}
    assert opts.get("_nrt") is False
    sig = engine._steps.signatures[0]
    f = njit(cache=False, **opts)(engine._steps.py_func)
    f.compile(sig)
    ir = f.inspect_llvm(sig)
    assert "NRT_incref" not in ir and "NRT_decref" not in ir


def test_block_inverse_keeps_exact_zeros() -> None:
    """M^-1 block by block: equal to the dense inverse, with exact zeros between coordinates
    that share no mass term (also when a block's coordinates are not adjacent, or couple only
    through a third)."""
    from truckdyn.vehicle.model import block_inverse

    rng = np.random.default_rng(2)
    n = 9
    groups = [[0, 4, 7], [1], [2, 8], [3, 5, 6]]
    m = np.zeros((n, n))
    for g in groups:
        a = rng.standard_normal((len(g), len(g)))
        m[np.ix_(g, g)] = a @ a.T + len(g) * np.eye(len(g))
    m[0, 7] = m[7, 0] = 0.0  # 0 and 7 couple through 4 only
    inv = block_inverse(m)
    np.testing.assert_allclose(inv, np.linalg.inv(m), rtol=1e-12, atol=1e-14)
    lab = np.zeros(n, dtype=int)
    for k, g in enumerate(groups):
        lab[g] = k
    assert np.all(inv[lab[:, None] != lab[None, :]] == 0.0)
    # kept by the matrix's bytes: the same inverse again, each call a new array
    again = block_inverse(m)
    assert np.array_equal(again, inv) and again is not inv
    again[0, 0] = 99.0
    assert block_inverse(m)[0, 0] == inv[0, 0]
    m2 = m.copy()
    m2[1, 1] *= 2.0  # another matrix: another inverse
    assert block_inverse(m2)[1, 1] == pytest.approx(0.5 * inv[1, 1], rel=1e-14)


def test_outputs_are_separate_zeroed_arrays_carved_from_one_block() -> None:
    from truckdyn.solve import engine

    nrec, n, ne, nc, nm, na = 7, 3, 4, 2, 1, 2
    out = engine.make_outputs(nrec, n, ne, nc, nm, "float32", na)
    shapes = {"q": (nrec, n), "qd": (nrec, n), "qdd": (nrec, n), "x": (nrec, ne),
              "f": (nrec, ne), "r": (nrec, nc), "eta": (nrec, nm), "etad": (nrec, nm),
              "cmd": (nrec, na), "pw": (nrec, na)}
    for k, (name, shape) in enumerate(shapes.items()):
        a = getattr(out, name)
        assert a.shape == shape and a.dtype == np.float32 and a.flags.c_contiguous, name
        assert not a.any(), name
        a[...] = k + 1  # each its own memory: no array overlaps another
    for k, name in enumerate(shapes):
        assert np.all(getattr(out, name) == k + 1), name
    assert out.status.dtype == np.int64 and out.status.shape == (3,)


def test_rows_of_h_sum_to_the_dense_product() -> None:
    """The engine's accelerations by rows of ``H = M^-1 G^T``: each row summed in element order
    equals the dense product ``H f`` (to rounding), with the exact zeros of ``H`` left out; two
    stacked vehicles' rows are the block-diagonal of their own."""
    from truckdyn.solve.engine import h_rows
    from truckdyn.solve.simulate import _stack
    from truckdyn.vehicle.model import block_inverse

    rng = np.random.default_rng(5)
    a, b = load_vehicle("two-axle-planar"), load_vehicle("three-axle-balanced-spatial")
    for m in (a, b):
        hm = block_inverse(m.mass) @ m.row_matrix().T
        ptr, e, v = h_rows(hm)
        assert v.size == np.count_nonzero(hm) and np.all(v != 0.0)
        f = rng.standard_normal(hm.shape[1])
        rows = np.array([np.sum(v[ptr[i]:ptr[i + 1]] * f[e[ptr[i]:ptr[i + 1]]])
                         for i in range(hm.shape[0])])
        np.testing.assert_allclose(rows, hm @ f, rtol=1e-12, atol=1e-12 * np.abs(hm @ f).max())
        assert all(np.all(np.diff(e[ptr[i]:ptr[i + 1]]) > 0) for i in range(hm.shape[0]))
    vm, _, _ = _stack([a, b])
    pa, pb = a.engine_data(), b.engine_data()
    np.testing.assert_array_equal(vm.hr_ptr, np.concatenate(
        [pa.hr_ptr, pb.hr_ptr[1:] + pa.hr_v.size]))
    np.testing.assert_array_equal(vm.hr_e, np.concatenate([pa.hr_e, pb.hr_e + pa.kind.size]))
    np.testing.assert_array_equal(vm.hr_v, np.concatenate([pa.hr_v, pb.hr_v]))
    np.testing.assert_array_equal(vm.g_n, np.concatenate([pa.g_n, pb.g_n]))


@pytest.mark.parametrize("output_dtype", ["float64", "float32"])
def test_point_histories_are_the_coordinate_combinations(output_dtype: str) -> None:
    """Each point's acceleration and displacement is its row of coordinate coefficients
    (``model.points``) applied to the coordinate histories, summed in the row's order: the
    same bits as the numpy sums written out here."""
    m = load_vehicle("five-axle-artic-spatial")
    road = generate_profile(road_class="C", length=200.0, n_tracks=2, track_width=2.0, seed=5)
    ds = simulate(m, road, 20.0, duration=4.0, dt=4e-3, output_dtype=output_dtype,
                  as_record=True)
    q = ds["displacement"].values.astype(float)
    qdd = ds["acceleration"].values.astype(float)
    assert len(m.points) >= 4
    for name, row in m.points.items():
        acc = np.zeros(q.shape[0])
        disp = np.zeros(q.shape[0])
        for j, c in row.items():
            acc += c * qdd[:, j]
            disp += c * q[:, j]
        assert np.array_equal(ds[f"accel_{name}"].values, acc), name
        assert np.array_equal(ds[f"disp_{name}"].values, disp), name
