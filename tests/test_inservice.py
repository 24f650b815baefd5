"""In-service identification: twin experiments and independent oracles.

Twin experiments: a "true" vehicle (a built-in linear vehicle with its suspension constants
changed by +-15-25 %) is simulated by the time-domain engine on an ISO 8608 class C road
(:mod:`truckdyn.road`), white sensor noise of a stated RMS is added (accelerometers 0.05 m/s^2,
deflection sensors 0.5 mm), and the identification starts from the *nominal* vehicle. The true
values are the ones set, the true road the generated profile, its IRI the ASTM E1926 value of
:func:`truckdyn.road.iri` on the true profile: no expected value comes from the fit itself.
Other oracles: the closed-form quarter-car transmissibility, and filtered noise of known
frequency response for the H1 estimate and its stated random error.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from truckdyn.errors import InputError
from truckdyn.identify.inservice import (
    apply_parameters,
    estimate_transmissibility,
    identifiability_flags,
    identify_vehicle,
    model_transmissibility,
    parameter_groups,
)
from truckdyn.identify.measurements import Measurements, from_run, read_measurements
from truckdyn.identify.road_profile import reconstruct_road
from truckdyn.road import fit_gd, iri, iso_class
from truckdyn.road.for_run import road_for_model
from truckdyn.road.profile import RoadProfile
from truckdyn.solve.simulate import simulate
from truckdyn.solve.statespace import linear_system
from truckdyn.vehicle.library import load_vehicle

SPEED = 60.0 / 3.6
#: stated sensor noise (RMS, white over the sampled band)
ACC_NOISE = 0.05  # m/s^2
DEFL_NOISE = 0.5e-3  # m
#: changes from nominal that make the true vehicle
CHANGES = {"k:front": 1.25, "c:front": 0.8, "k:rear": 0.85, "c:rear": 1.2}
#: a parameter is recovered when within this many of its standard errors
N_SIGMA = 3.0


def _noisy(meas: Measurements, seed: int) -> Measurements:
    rng = np.random.default_rng(seed)
    noise = {k: (DEFL_NOISE if k.startswith("deflection:") else ACC_NOISE) for k in meas.names}
    sig = {k: v + rng.normal(0.0, noise[k], v.size) for k, v in meas.signals.items()}
    return Measurements(meas.time, sig, meas.speed, meas.position, "twin", noise)


@functools.cache
def _twin(name: str, duration: float | None = None, distance: float | None = None,
          outputs: tuple[str, ...] | None = None, seed: int = 11):
    """(nominal, true model, true values, true profile, noisy measurements)."""
    nominal = load_vehicle(name)
    groups = parameter_groups(nominal, tires=True)
    true_values = {g.name: g.nominal * CHANGES.get(g.name, 1.0) for g in groups}
    truth = apply_parameters(nominal, true_values)
    travel = distance if distance is not None else SPEED * float(duration)
    prof = road_for_model(truth, "C", travel + 40.0, seed)
    ds = simulate(truth, prof, SPEED, duration=duration, distance=distance, dt=1e-3,
                  output_dt=4e-3, seed=seed)
    meas = _noisy(from_run(ds, truth, outputs=list(outputs) if outputs else None), seed)
    return nominal, truth, true_values, prof, meas


def _check_recovered(res, true_values, names):
    for p in res.parameters:
        if p.name not in names:
            continue
        assert p.identifiable, p
        tv = true_values[p.name]
        assert p.std is not None and p.std < 0.03 * tv, p  # a meaningful uncertainty
        assert abs(p.value - tv) < N_SIGMA * p.std, (p, tv)
        if p.name in CHANGES:  # the fit moved: the nominal value is far outside the bounds
            assert abs(p.nominal - tv) > 10 * p.std


# ------------------------------------------------------------------------- oracles
def test_quarter_car_transmissibility_closed_form():
    """Axle to body acceleration of the quarter truck: (k + j w c) / (k + j w c - w^2 m)."""
    m = load_vehicle("quarter-truck")
    s = linear_system(m)
    ms = float(s.M[0, 0])
    k = sum(s.k[i] for i, e in enumerate(s.elements) if e.role != "tire")
    c = sum(s.c[i] for i, e in enumerate(s.elements) if e.role != "tire")
    f = np.linspace(0.2, 30.0, 50)
    w = 2 * np.pi * f
    t = model_transmissibility(s, f, SPEED, ["acceleration:z_front"], ["accel:cg"])[:, 0, 0]
    exact = (k + 1j * w * c) / (k + 1j * w * c - w ** 2 * ms)
    np.testing.assert_allclose(t, exact, rtol=1e-10)


def test_h1_estimate_and_its_random_error_on_filtered_noise():
    """y = (b/a filter of x) + noise: the estimate matches the filter's response and its
    stated random error is the observed one (|T^ - T|^2 / var averages 1)."""
    from scipy.signal import freqz, lfilter

    rng = np.random.default_rng(3)
    fs, n = 250.0, 250 * 400
    x = rng.normal(size=n)
    b, a = [0.2, 0.3], [1.0, -0.9]
    y = lfilter(b, a, x) + rng.normal(0.0, 0.5, n)
    t = np.arange(n) / fs
    meas = Measurements(t, {"accel:a": x, "accel:b": y}, 10.0)
    est = estimate_transmissibility(meas, ["accel:a"], ["accel:b"], band=(1.0, 100.0),
                                    segment=4.0, min_coherence=0.0)
    _, h = freqz(b, a, worN=est.f, fs=fs)
    ratio = np.abs(est.T[:, 0, 0] - h) ** 2 / est.var[:, 0, 0]
    assert 0.8 < float(np.mean(ratio)) < 1.25
    # |e|^2 / var is exponential with mean 1 for a complex Gaussian error: P(> 9) = 1e-4
    assert float(np.max(ratio)) < 9.0 * 2


def test_identifiability_flags_on_a_known_covariance():
    """Two nearly collinear sensitivity columns: the covariance (J^T J)^-1 correlates them by
    nearly -1 while both relative errors are small; the worse determined one is held."""
    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = a * 1.5 + np.array([1e-3, -1e-3, 2e-3, 0.0])
    c = np.array([1.0, -1.0, 1.0, -1.0])
    jac = 1e5 * np.column_stack([a, b, c])  # well determined, but p and q only together
    cov = np.linalg.inv(jac.T @ jac)
    sd = np.sqrt(np.diag(cov))
    assert cov[0, 1] / (sd[0] * sd[1]) < -0.99 and sd.max() < 0.5
    flags = identifiability_flags(cov, ["p", "q", "r"])
    assert len(flags) == 1
    j, why = flags[0]
    assert j == (0 if sd[0] >= sd[1] else 1)
    assert "correlation" in why and ("q" in why or "p" in why)
    # large relative errors are flagged first, all at once
    flags = identifiability_flags(np.diag([0.01, 0.36, 4.0]), ["p", "q", "r"])
    assert [f[0] for f in flags] == [1, 2]
    assert identifiability_flags(np.diag([0.01, 0.04]), ["p", "q"]) == []


# ------------------------------------------------------------------------- vehicle
def test_two_axle_suspension_recovered_within_uncertainty():
    nominal, _, tv, _, meas = _twin("two-axle-planar-linear", duration=60.0)
    res = identify_vehicle(nominal, meas)
    assert {p.name for p in res.parameters} == set(CHANGES)
    _check_recovered(res, tv, CHANGES)


def test_two_axle_tyres_recovered_within_uncertainty():
    nominal, _, tv, _, meas = _twin("two-axle-planar-linear", duration=60.0)
    res = identify_vehicle(nominal, meas, tires=True)
    names = [p.name for p in res.parameters]
    assert "k_tire:front" in names and "k_tire:rear" in names
    _check_recovered(res, tv, names)


def test_quarter_truck_tyre_flagged_not_identifiable():
    """Axle and body accelerations alone do not see the tyre of a quarter car (the
    transmissibility axle -> body does not contain it): flagged and held nominal, the
    suspension still recovered."""
    nominal, _, tv, _, meas = _twin("quarter-truck", duration=60.0)
    res = identify_vehicle(nominal, meas, tires=True)
    tyre = next(p for p in res.parameters if p.name == "k_tire:front")
    assert not tyre.identifiable and tyre.std is None
    assert tyre.value == tyre.nominal
    assert "do not depend" in tyre.reason
    assert res.to_dict()["parameters"][-1]["identifiable"] is False
    _check_recovered(res, tv, ["k:front", "c:front"])


def test_seat_without_seat_signal_flagged():
    nominal, _, tv, _, meas = _twin("two-axle-planar-seat-linear", duration=60.0,
                                    outputs=("accel:over_front", "accel:over_rear",
                                             "acceleration:z_front", "acceleration:z_rear"))
    res = identify_vehicle(nominal, meas)
    by = {p.name: p for p in res.parameters}
    assert not by["k:seat"].identifiable
    _check_recovered(res, tv, CHANGES)
    c = by["c:seat"]  # weakly seen through the body; when reported, it is right
    assert not c.identifiable or abs(c.value - tv["c:seat"]) < N_SIGMA * c.std


def test_spatial_vehicle_with_deflections_recovered():
    outs = ("accel:over_front", "accel:over_rear", "acceleration:z_front",
            "acceleration:phi_front", "acceleration:z_rear", "acceleration:phi_rear",
            "deflection:rear.left.spring0")
    nominal, _, tv, _, meas = _twin("two-axle-spatial-linear", duration=60.0, outputs=outs)
    res = identify_vehicle(nominal, meas)
    assert res.estimate.references == ["acceleration:z_front", "acceleration:phi_front"]
    _check_recovered(res, tv, CHANGES)


def test_identified_model_carries_the_values():
    nominal, _, _tv, _, meas = _twin("two-axle-planar-linear", duration=60.0)
    res = identify_vehicle(nominal, meas)
    again = {g.name: g.nominal for g in parameter_groups(res.model)}
    for p in res.parameters:
        assert math.isclose(again[p.name], p.value, rel_tol=1e-9)


def test_bad_inputs():
    nominal, _, _, _, meas = _twin("two-axle-planar-linear", duration=60.0)
    with pytest.raises(InputError, match="unknown"):
        identify_vehicle(nominal, meas, parameters=["k:middle"])
    with pytest.raises(InputError, match="reference"):
        identify_vehicle(nominal, meas, references=["accel:seat"])
    with pytest.raises(InputError, match="Nyquist"):
        identify_vehicle(nominal, meas, band=(1.0, 500.0))
    with pytest.raises(InputError, match="positive"):
        apply_parameters(nominal, {"k:front": -1.0})


def test_nonlinear_truck_misfit_visible_and_road_still_improved():
    """Other physics: data of the nonlinear two-axle truck (Besinger dampers, Fancher leaf
    springs; its tyres are linear and held known). The linear equivalent cannot fit exactly:
    the misfit is reported (chi2/dof far above 1, and the standard errors widened by it); the
    identified equivalent still reconstructs the road's IRI within 10 % and better than the
    describing-function linearisation at 10 mm / 1.5 Hz does."""
    truth = load_vehicle("two-axle-planar")
    prof = road_for_model(truth, "C", 1100.0, 4)
    ds = simulate(truth, prof, SPEED, distance=1050.0, dt=5e-4, output_dt=4e-3, seed=4)
    meas = _noisy(from_run(ds, truth), 4)
    res = identify_vehicle(truth, meas)
    d = res.to_dict()
    assert d["chi2_per_dof"] > 5.0
    lin = identify_vehicle(load_vehicle("two-axle-planar-linear"), _twin(
        "two-axle-planar-linear", duration=60.0)[4]).to_dict()
    assert lin["chi2_per_dof"] < 2.0
    errs = {}
    for name, model in (("identified", res.model), ("linearised", truth)):
        rec = reconstruct_road(model, meas)
        true_p, rec_p = _same_stretch(rec, prof)
        it = iri(true_p, segment=None).overall
        errs[name] = abs(iri(rec_p, segment=None).overall - it) / it
        assert rec.road_class == "C"
    assert errs["identified"] < 0.10
    assert errs["identified"] < 0.5 * errs["linearised"]


# ------------------------------------------------------------------------- road
def _same_stretch(rec, prof, trim=30.0):
    p = rec.profile
    zt = np.interp(p.x, prof.x, prof.z[0])
    sl = (p.x > p.x[0] + trim) & (p.x < p.x[-1] - trim)
    x0 = float(p.x[sl][0])
    return (RoadProfile(x0=x0, dx=p.dx, z=zt[sl]), RoadProfile(x0=x0, dx=p.dx, z=p.z[0][sl]))


def test_road_class_c_recovered_1km():
    """1 km of class C at 60 km/h, accelerometers with 0.05 m/s^2 noise on the body over
    both axles and on both axles: class C, IRI within 3 %, the error within the band the
    data resolve consistent with the stated posterior standard deviation."""
    from scipy.signal import butter, sosfiltfilt

    _nominal, truth, _, prof, meas = _twin("two-axle-planar-linear", distance=1000.0)
    rec = reconstruct_road(truth, meas)
    assert rec.road_class == "C"
    true_p, rec_p = _same_stretch(rec, prof)
    assert iso_class(fit_gd(rec_p)[0]) == "C"
    assert iso_class(fit_gd(true_p)[0]) == "C"
    gd_true = fit_gd(true_p)[0]
    assert abs(math.log(rec.gd_n0 / gd_true)) < 0.15
    iri_true = iri(true_p, segment=None).overall
    iri_rec = iri(rec_p, segment=None).overall
    assert abs(iri_rec - iri_true) < 0.03 * iri_true
    # the reported IRI: of the profile without its tapered ends
    d = rec.to_dict()
    x = np.arange(d["iri_from_m"], d["iri_to_m"] + 1e-9, rec.profile.dx)
    iri_span = iri(RoadProfile(x0=float(x[0]), dx=rec.profile.dx,
                               z=np.interp(x, prof.x, prof.z[0])), segment=None).overall
    assert abs(d["tracks"][0]["iri_m_per_km"] - iri_span) < 0.03 * iri_span
    lo, hi = rec.resolved_band
    assert lo < 0.02 and hi > 2.83  # the IRI and ISO bands are resolved
    fs = 1.0 / rec_p.dx
    sos = butter(4, [lo, min(hi, 0.45 * fs)], btype="band", fs=fs, output="sos")
    err = np.std(sosfiltfilt(sos, true_p.z[0]) - sosfiltfilt(sos, rec_p.z[0]))
    assert 0.5 * rec.posterior_std < err < 2.0 * rec.posterior_std
    # the model's response to the reconstructed road reproduces the measured signals
    for k in meas.names:
        r = rec.measured[k] - rec.fitted[k]
        assert np.std(r[500:-500]) < 3.0 * ACC_NOISE


def test_road_from_identified_vehicle():
    """The chain: identify the vehicle from 60 s, then reconstruct 1 km with it."""
    nominal, _, _, _, meas60 = _twin("two-axle-planar-linear", duration=60.0)
    ident = identify_vehicle(nominal, meas60).model
    _, truth, _, prof, meas = _twin("two-axle-planar-linear", distance=1000.0)
    rec = reconstruct_road(ident, meas)
    true_p, rec_p = _same_stretch(rec, prof)
    iri_true = iri(true_p, segment=None).overall
    assert abs(iri(rec_p, segment=None).overall - iri_true) < 0.05 * iri_true
    assert rec.road_class == "C"
    # in the IRI's band (0.03-3 cycles/m) the identified vehicle does as well as the true one
    # and the nominal one, 15-25 % off, visibly worse
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, [0.03, 3.0], btype="band", fs=1.0 / rec_p.dx, output="sos")

    def err(model):
        _, p = _same_stretch(reconstruct_road(model, meas), prof)
        return np.std(sosfiltfilt(sos, p.z[0] - true_p.z[0]))

    e_id, e_true, e_nom = err(ident), err(truth), err(nominal)
    assert e_id < 1.2 * e_true
    assert e_nom > 2.0 * e_id


def test_road_spatial_two_tracks():
    _nominal, truth, _, prof, meas = _twin("two-axle-spatial-linear", distance=600.0)
    rec = reconstruct_road(truth, meas)
    assert rec.profile.n_tracks == 2
    p = rec.profile
    sl = (p.x > p.x[0] + 30) & (p.x < p.x[-1] - 30)
    for t in range(2):
        zt = np.interp(p.x, prof.x, prof.z[t])[sl]
        tp = RoadProfile(x0=float(p.x[sl][0]), dx=p.dx, z=zt)
        rp = RoadProfile(x0=float(p.x[sl][0]), dx=p.dx, z=p.z[t][sl])
        it = iri(tp, segment=None).overall
        assert abs(iri(rp, segment=None).overall - it) < 0.05 * it


# ------------------------------------------------------------------------- files
def test_csv_with_units_and_mapping_round_trip(tmp_path):
    """A CSV in other units and column names (mm, km/h, g-free m/s^2 columns renamed) reads
    back to the same SI signals."""
    nominal, _truth, _, _, meas = _twin("two-axle-planar-linear", duration=60.0)
    path = tmp_path / "logger.csv"
    names = meas.names
    hdr = ["Zeit (s)", "v (km/h)"] + [f"ch{i} [mm/s^2]" for i in range(len(names))]
    rows = [hdr]
    for i in range(meas.time.size):
        rows.append([f"{meas.time[i]:.6f}", f"{meas.speed * 3.6:.9g}"]
                    + [f"{1e3 * meas.signals[n][i]:.9g}" for n in names])
    path.write_text("\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")
    mapping = "time=Zeit,speed=v," + ",".join(f"{n}=ch{i}" for i, n in enumerate(names))
    back = read_measurements(path, nominal, columns=mapping)
    assert back.names == names
    assert math.isclose(back.speed, meas.speed, rel_tol=1e-8)
    for n in names:
        np.testing.assert_allclose(back.signals[n], meas.signals[n], rtol=1e-7, atol=1e-9)


def test_csv_errors(tmp_path):
    m = load_vehicle("two-axle-planar-linear")
    t = np.arange(100) * 0.004
    p = tmp_path / "a.csv"
    p.write_text("time [s],accel:cg [m/s^2]\n" + "\n".join(f"{x},0.1" for x in t),
                 encoding="utf-8")
    with pytest.raises(InputError, match="speed"):
        read_measurements(p, m)
    p.write_text("time [s],accel:cabin [m/s^2]\n" + "\n".join(f"{x},0.1" for x in t),
                 encoding="utf-8")
    with pytest.raises(InputError, match="cabin"):
        read_measurements(p, m, speed=10.0)
    tt = t.copy()
    tt[50] += 0.002
    p.write_text("time [s],accel:cg [m/s^2]\n" + "\n".join(f"{x},0.1" for x in tt),
                 encoding="utf-8")
    with pytest.raises(InputError, match="uniformly"):
        read_measurements(p, m, speed=10.0)
    sp = np.linspace(10, 14, t.size)
    p.write_text("time [s],speed [m/s],accel:cg [m/s^2]\n"
                 + "\n".join(f"{x},{v},0.1" for x, v in zip(t, sp, strict=True)),
                 encoding="utf-8")
    with pytest.raises(InputError, match="constant speed"):
        read_measurements(p, m)


def test_run_with_varying_speed_refused():
    m = load_vehicle("quarter-truck")
    prof = road_for_model(m, "C", 400.0, 1)
    ds = simulate(m, prof, (np.array([0.0, 20.0]), np.array([10.0, 15.0])), duration=20.0,
                  dt=1e-3)
    with pytest.raises(InputError, match="constant speed"):
        from_run(ds, m)
