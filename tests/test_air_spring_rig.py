"""Air-spring rig, test data and identification: quasi-static strokes against the gas law,
CSV round trip and errors, noise, and recovery of known parameters from noisy simulated tests
(standard errors checked against the scatter of repeated fits)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from truckdyn.components import registry
from truckdyn.components.air_spring import DEFAULT_AIR_SPRING, AirSpring
from truckdyn.errors import InputError
from truckdyn.identify.air_spring import fit_air_spring, free_parameters, write_fit_toml
from truckdyn.identify.result import FitResult
from truckdyn.rig.air_spring import (
    AirSpringTestData,
    air_spring_tests,
    read_air_spring_csv,
    sine_test,
    stroke_test,
    write_air_spring_csv,
)


def _true(sp: AirSpring, key: str) -> float:
    return sp.ride_pressure if key == "pressure" else float(sp.params()[key])


def gas_law_force(sp: AirSpring, x: np.ndarray) -> np.ndarray:
    """Quasi-static force of the bellows plus reservoir: the gas of both volumes compressed
    together, p (V_b + V_r)^n = p0 (V_0 + V_r)^n."""
    z = -x
    vb = sp.volume - sp.area * z - 0.5 * sp.area_gradient * z * z
    v_all, v0 = vb + sp.reservoir_volume, sp.volume + sp.reservoir_volume
    p = sp.ride_pressure_abs * (v0 / v_all) ** sp.polytropic_index
    return -(p - sp.atmospheric_pressure) * (sp.area + sp.area_gradient * z)


def test_stroke_follows_the_gas_law() -> None:
    st = stroke_test(DEFAULT_AIR_SPRING, 0.06, 0.005)
    assert st.displacement.max() == pytest.approx(0.06) and st.displacement.min() == -0.06
    np.testing.assert_allclose(st.force, gas_law_force(DEFAULT_AIR_SPRING, st.displacement),
                               rtol=1e-12)
    # the pressure channel is the force over the effective area
    area = DEFAULT_AIR_SPRING.area_at(st.displacement)
    np.testing.assert_allclose(st.pressure, -st.force / area, rtol=1e-12)
    # with a reservoir a slow stroke compresses both volumes together (the flow keeps up)
    sp = registry.get("spring", "air").examples()[1]
    st = stroke_test(sp, 0.05, 0.002)
    ref = gas_law_force(sp, st.displacement)
    assert np.max(np.abs(st.force - ref)) < 2e-3 * np.ptp(ref)


def test_sine_test_layout_and_rest_start() -> None:
    t = sine_test(DEFAULT_AIR_SPRING, 2.0, 0.02, cycles=3)
    assert t.time[1] == pytest.approx(1 / 200.0) and t.n == 301
    assert t.force[0] == pytest.approx(-DEFAULT_AIR_SPRING.ride_load)
    assert t.pressure[0] == pytest.approx(DEFAULT_AIR_SPRING.ride_pressure)
    with pytest.raises(InputError, match=r"^amplitude: "):
        sine_test(DEFAULT_AIR_SPRING, 1.0, 0.5)


def test_noise_level_and_seed() -> None:
    clean = air_spring_tests(DEFAULT_AIR_SPRING, (1.0,), (0.02,), cycles=20)
    a = air_spring_tests(DEFAULT_AIR_SPRING, (1.0,), (0.02,), cycles=20, noise=0.02, seed=5)
    b = air_spring_tests(DEFAULT_AIR_SPRING, (1.0,), (0.02,), cycles=20, noise=0.02, seed=5)
    np.testing.assert_array_equal(a[0].force, b[0].force)
    for ch in ("force", "pressure"):
        ref = getattr(clean[0], ch)
        err = getattr(a[0], ch) - ref
        assert np.std(err) == pytest.approx(0.02 * np.std(ref), rel=0.1)
    assert air_spring_tests(DEFAULT_AIR_SPRING, (1.0,), (0.02,), pressure=False)[0].pressure \
        is None


def test_csv_round_trip_and_errors(tmp_path) -> None:
    data = air_spring_tests(DEFAULT_AIR_SPRING, (0.5, 2.0), (0.01,), stroke=0.03)
    path = write_air_spring_csv(data, tmp_path / "bag.csv")
    back = read_air_spring_csv(path)
    assert [t.name for t in back] == [t.name for t in data]
    for t0, t1 in zip(data, back, strict=True):
        np.testing.assert_allclose(t1.force, t0.force, rtol=1e-8)
        np.testing.assert_allclose(t1.pressure, t0.pressure, rtol=1e-8)
        assert (t1.frequency, t1.amplitude) == (t0.frequency, t0.amplitude)
    lines = path.read_text().splitlines()
    assert lines[0] == ("test,time [s],displacement [m],force [N],pressure [Pa],"
                        "frequency [Hz],amplitude [m]")
    # a gauge pressure below atmospheric names the file, the test, the column and the row
    cells = lines[5].split(",")
    cells[4] = "-2000"
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([*lines[:5], ",".join(cells), *lines[6:]]) + "\n")
    with pytest.raises(InputError, match=r"bad\.csv, test 'sine 0\.5 Hz 10 mm', column "
                                         r"'pressure', row 5: gauge pressure -2000 Pa is "
                                         r"below atmospheric"):
        read_air_spring_csv(bad)
    units = tmp_path / "units.csv"
    units.write_text(lines[0].replace("force [N]", "force [kN]").replace("pressure [Pa]",
                                                                         "pressure [bar]")
                     + "\n" + "\n".join(lines[1:]) + "\n")
    t = read_air_spring_csv(units)[0]
    assert t.force[0] == pytest.approx(1e3 * data[0].force[0])
    assert t.pressure[0] == pytest.approx(1e5 * data[0].pressure[0])


def _closed_fit(sp: AirSpring, seed: int) -> FitResult:
    """The closed-spring fit of sines at 0.5, 2 and 5 Hz of 10 and 30 mm and a 60 mm stroke,
    1 % noise."""
    data = air_spring_tests(sp, (0.5, 2.0, 5.0), (0.01, 0.03), cycles=3, stroke=0.06,
                            noise=0.01, seed=seed)
    res = fit_air_spring(data)
    assert res.success, res.message
    return res


def test_fit_recovers_a_closed_spring_with_honest_errors() -> None:
    sp = DEFAULT_AIR_SPRING
    names = free_parameters("none")
    est = []
    on_bound = []
    for seed in range(6):
        res = _closed_fit(sp, seed)
        assert not res.warnings
        est.append([res.params[k] for k in names])
        for k in names:
            err = res.params[k] - _true(sp, k)
            assert abs(err) < 4.0 * res.stderr[k], (k, err, res.stderr[k])
        assert abs(res.params["polytropic_index"] - 1.4) < 0.02
        on_bound.append(res.params["polytropic_index"] >= 1.4 - 1e-9)
        assert on_bound[-1] == any("bound 1.4 (adiabatic)" in n
                                   for n in res.identifiability.notes), seed
        assert res.params["volume"] == pytest.approx(sp.volume, rel=0.02)
        assert res.params["area"] == pytest.approx(sp.area, rel=1e-3)
    # the standard errors describe the scatter of repeated fits (6 seeds: within a factor 2.5).
    # The index is 1.4 here, its upper bound (adiabatic): about 40 % of the fits end on it, so
    # the scatter of the index and of the volume it is tied to is smaller than their errors
    # (those of an interior optimum; test_standard_errors_hold_when_the_noise_differs_between_
    # tests checks them at n = 1.3): for these two only that the errors are not too small
    assert any(on_bound) and not all(on_bound)  # both cases, and the note says which
    scatter = np.std(np.array(est), axis=0, ddof=1)
    for k, s in zip(names, scatter, strict=True):
        low = 0.0 if k in ("volume", "polytropic_index") else 0.4
        assert low < s / res.stderr[k] < 2.5, (k, s, res.stderr[k])


def test_standard_errors_hold_when_the_noise_differs_between_tests() -> None:
    """The rig's noise is a fraction of each test's spread, so the tests differ in noise level.
    Over 60 seeds the z-scores (error / standard error) of every parameter must have an RMS
    within the 3-sigma band of 60 standard normal ones (chi^2_60: 0.67-1.24). One residual
    variance for all the records gave 1.26-1.40 for the area gradient, the volume and the
    index. The index is 1.3 here, inside its bounds [1, 1.4]: at 1.4 some 40 % of the fits end
    on the bound, and the scatter is then smaller than an interior optimum's error."""
    sp = replace(DEFAULT_AIR_SPRING, polytropic_index=1.3)
    names = free_parameters("none")
    z = []
    for seed in range(60):
        res = _closed_fit(sp, seed)
        z.append([(res.params[k] - _true(sp, k)) / res.stderr[k] for k in names])
        flags = res.identifiability.flags
        for k in names:  # the flags' errors: the same per-record variances (white residuals)
            assert flags[k].stderr == pytest.approx(res.stderr[k], rel=0.1), k
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    assert np.all(rms > 0.67) and np.all(rms < 1.24), dict(zip(names, rms.round(3), strict=True))


def test_fit_recovers_a_reservoir_behind_an_orifice() -> None:
    sp = registry.get("spring", "air").examples()[1]
    data = air_spring_tests(sp, (0.3, 1.0, 3.0, 10.0, 30.0), (0.01, 0.025), cycles=3,
                            noise=0.01, seed=2)
    res = fit_air_spring(data, reservoir="orifice")
    assert res.success, res.message
    for k in free_parameters("orifice"):
        err = res.params[k] - _true(sp, k)
        assert abs(err) < 4.0 * res.stderr[k], (k, err, res.stderr[k])
    assert res.params["reservoir_volume"] == pytest.approx(sp.reservoir_volume, rel=0.02)
    assert res.params["orifice_diameter"] == pytest.approx(sp.orifice_diameter, rel=0.01)
    assert res.model is not None
    assert res.model.stiffness_damping(0.0, 2.0) == pytest.approx(
        sp.stiffness_damping(0.0, 2.0), rel=0.02)


def test_fit_with_a_pipe_needs_its_length_and_recovers_the_diameter() -> None:
    sp = AirSpring(area=0.05, volume=0.025, pressure=5.0e5, area_gradient=0.02,
                   reservoir_volume=0.04, pipe_diameter=4.5e-3, pipe_length=2.0)
    data = air_spring_tests(sp, (0.3, 1.0, 3.0, 10.0), (0.005,), cycles=3, noise=0.01,
                            seed=4)
    with pytest.raises(InputError, match=r"^fixed: pipe_length: "):
        fit_air_spring(data, reservoir="pipe")
    res = fit_air_spring(data, reservoir="pipe", fixed={"pipe_length": 2.0})
    assert res.success, res.message
    assert res.params["pipe_diameter"] == pytest.approx(4.5e-3, rel=0.01)
    assert res.params["reservoir_volume"] == pytest.approx(0.04, rel=0.03)
    assert 0.3 < res.extra["relaxation_frequency"] < 10.0


def test_force_only_data_need_the_charge_pressure() -> None:
    sp = DEFAULT_AIR_SPRING
    data = air_spring_tests(sp, (0.5, 2.0), (0.01, 0.04), cycles=3, noise=0.005, seed=8,
                            pressure=False)
    assert not data.has_pressure
    res = fit_air_spring(data)
    assert any("no pressure channel" in w for w in res.warnings)
    res = fit_air_spring(data, fixed={"pressure": sp.ride_pressure})
    assert res.success and not any("no pressure" in w for w in res.warnings)
    assert "pressure" not in res.stderr and res.params["pressure"] == sp.ride_pressure
    assert res.params["area"] == pytest.approx(sp.area, rel=2e-3)
    assert res.params["volume"] == pytest.approx(sp.volume, rel=0.05)


def test_fit_result_file_is_a_component_table(tmp_path) -> None:
    data = air_spring_tests(DEFAULT_AIR_SPRING, (1.0, 3.0), (0.02,), cycles=2)
    res = fit_air_spring(data)
    path = write_fit_toml(res, tmp_path / "sub" / "bag.toml", source="rig")
    again = registry.component_from_toml(path, "spring")
    assert again == res.model
    assert list((tmp_path / "sub").iterdir()) == [path]  # no temporary file left


@pytest.mark.parametrize("kw, match", [
    ({"reservoir": "tank"}, "^reservoir: unknown connection"),
    ({"fixed": {"colour": 1.0}}, "^fixed: colour: not a parameter"),
    ({"fixed": {"load": 2e4}}, "^fixed: load: "),
    ({"skip": -1.0}, "^skip: "),
])
def test_fit_bad_arguments(kw: dict, match: str) -> None:
    data = AirSpringTestData([sine_test(DEFAULT_AIR_SPRING, 1.0, 0.01)])
    with pytest.raises(InputError, match=match):
        fit_air_spring(data, **kw)


def test_levelled_spring_on_the_rig_keeps_its_gas_inside_the_band() -> None:
    sp = replace(DEFAULT_AIR_SPRING, valve_flow=1e-3, valve_dead_band=0.02)
    t = sine_test(sp, 1.0, 0.015)
    closed = sine_test(DEFAULT_AIR_SPRING, 1.0, 0.015)
    np.testing.assert_allclose(t.force, closed.force, rtol=1e-12)


# --- limits: constant area, no reservoir; the fall-back to the closed spring ----------------


def test_constant_area_spring_gives_the_gradient_at_its_limit() -> None:
    """A spring of constant effective area (area_gradient = 0 in the simulation): the fit
    ends at that limit exactly, flags it, and recovers the other parameters (oracle: the
    simulated spring)."""
    sp = replace(DEFAULT_AIR_SPRING, area_gradient=0.0)
    data = air_spring_tests(sp, (0.5, 2.0, 5.0), (0.01, 0.03), cycles=3, stroke=0.06,
                            noise=0.01, seed=1)
    res = fit_air_spring(data)
    assert res.success, res.message
    assert res.params["area_gradient"] == 0.0
    assert "constant effective area" in res.unidentified()["area_gradient"]
    assert "constant effective area" in res.extra["limit"]
    assert res.params["area"] == pytest.approx(sp.area, rel=1e-3)
    assert res.params["volume"] == pytest.approx(sp.volume, rel=0.02)
    # ... while the default spring's gradient is identified (not at the limit)
    res = fit_air_spring(air_spring_tests(DEFAULT_AIR_SPRING, (0.5, 2.0, 5.0), (0.01, 0.03),
                                          cycles=3, stroke=0.06, noise=0.01, seed=1))
    assert res.extra["limit"] is None and "area_gradient" not in res.unidentified()


@pytest.mark.parametrize("kw", [{"reservoir": "orifice"},
                                {"reservoir": "pipe", "fixed": {"pipe_length": 1.0}}],
                         ids=["orifice", "pipe"])
def test_reservoir_fit_to_a_closed_spring_falls_back(kw, tmp_path) -> None:
    """Data of a spring without reservoir fitted with a reservoir connection: the fit falls
    back to the closed spring (reservoir_volume = 0 exactly), flags the connection, and the
    file written is that simpler component."""
    sp = DEFAULT_AIR_SPRING
    data = air_spring_tests(sp, (0.5, 2.0, 5.0), (0.01, 0.03), cycles=3, stroke=0.06,
                            noise=0.01, seed=1)
    res = fit_air_spring(data, **kw)
    assert res.success, res.message
    assert res.extra["reservoir"] == "none" and res.extra["requested_reservoir"] == kw["reservoir"]
    assert res.model is not None and not res.model.has_reservoir
    assert res.params["reservoir_volume"] == 0.0
    why = res.unidentified()
    assert "reservoir_volume" in why and "data consistent with" in why["reservoir_volume"]
    assert "falls back to the closed spring" in res.extra["limit"]
    for k in ("area", "area_gradient", "pressure"):
        assert abs(res.params[k] - _true(sp, k)) < 4.0 * res.stderr[k], k
    js = res.to_json()
    assert js["identifiability"]["parameters"]["reservoir_volume"]["identifiable"] is False
    path = write_fit_toml(res, tmp_path / "bag.toml")
    again = registry.component_from_toml(path, "spring")
    assert again == res.model and again.reservoir_volume == 0.0


def test_orifice_and_pipe_fit_to_an_orifice_reservoir_falls_back_to_the_orifice() -> None:
    """Data of a reservoir behind an orifice alone, fitted with an orifice and a pipe: the pipe
    is not needed (its resistance-free limit is the orifice variant), and the orifice fit's
    values come back (oracle: the simulated spring)."""
    sp = registry.get("spring", "air").examples()[1]
    assert sp.pipe_diameter == 0.0 and sp.orifice_diameter > 0.0
    data = air_spring_tests(sp, (0.3, 1.0, 3.0, 10.0, 30.0), (0.01, 0.025), cycles=3,
                            noise=0.01, seed=2)
    res = fit_air_spring(data, reservoir="orifice+pipe", fixed={"pipe_length": 1.0})
    assert res.success, res.message
    assert res.extra["reservoir"] == "orifice" and res.params["pipe_diameter"] == 0.0
    assert "orifice alone" in res.unidentified()["pipe_diameter"]
    assert res.params["orifice_diameter"] == pytest.approx(sp.orifice_diameter, rel=0.02)
    assert res.params["reservoir_volume"] == pytest.approx(sp.reservoir_volume, rel=0.03)
