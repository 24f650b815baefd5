"""The compiled kernels against the Python evaluation of the same structures."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from tests.structure_rk4 import rk4_moving_loads
from truckdyn.components.kernels import NO_NRT
from truckdyn.structure import empty_structure_data, load_structure, pack_structures
from truckdyn.structure import kernels as K

BRIDGE = {"type": "beam", "start": "10 m", "length": 25.0, "E": 3.5e10, "I": 1.3901,
          "mass_per_length": 18358.0, "supports": [0.0, 25.0], "elements": 30, "modes": 6}
TIMO = {**BRIDGE, "start": "40 m", "theory": "timoshenko", "G": 1.4e10, "shear_area": 5.0,
        "area": 8.0, "supports": [{"at": 0, "type": "fixed"}, 17.0], "elements": 34, "modes": 5,
        "foundation": {"type": "kelvin", "k": 5e7, "c": 1e5}}
STRIP = {"type": "beam", "start": "70 m", "length": 30.0, "width": 1.0, "supports": [],
         "layers": [{"thickness": 0.2, "E": 5e9, "density": 2400}], "elements": 60, "modes": 12,
         "foundation": {"type": "nonlinear", "k": 5e7, "k3": 2e13, "c": 1e5}}
PLATE = {"type": "plate", "start": "105 m", "length": 5.0, "width": 3.75, "y_center": 0.4,
         "layers": [{"thickness": 0.1, "E": 5e9, "nu": 0.35, "density": 2300},
                    {"thickness": 0.25, "E": 3e10, "nu": 0.15, "density": 2400}],
         "modes_x": 4, "modes_y": 3, "damping_ratio": 0.02,
         "foundation": {"type": "kelvin", "k": 5e7, "c": 1e5}}


@pytest.fixture(scope="module")
def models():
    return [load_structure(d) for d in (BRIDGE, TIMO, STRIP, PLATE)]


@pytest.fixture(scope="module")
def sd(models):
    return pack_structures(models)


@njit(cache=True, **NO_NRT)
def _shapes(sd, x, y, phi, dphi):
    return K.shapes_at(sd, x, y, phi, dphi)


@njit(cache=True, **NO_NRT)
def _deflection(sd, x, y, vx, eta, etad):
    return K.deflection_at(sd, x, y, vx, eta, etad)


@njit(cache=True, **NO_NRT)
def _force(sd, x, y, f, gen):
    return K.add_point_force(sd, x, y, f, gen)


@njit(cache=True, **NO_NRT)
def _acc(sd, eta, etad, gen, acc):
    K.modal_accelerations(sd, eta, etad, gen, acc)


@njit(cache=True, **NO_NRT)
def _fnl(sd, eta, gen):
    K.foundation_forces(sd, eta, gen)


@njit(cache=True, **NO_NRT)
def _energy(sd, eta, etad):
    T, V = K.modal_energy(sd, eta, etad)
    return T, V, K.dissipation_power(sd, etad)


@njit(cache=True, **NO_NRT)
def _recover(rec, eta, out):
    K.recover(rec, eta, out)


def _python_shapes(models, sd, x, y):
    phi = np.zeros(sd.n_modes)
    dphi = np.zeros(sd.n_modes)
    for s, m in enumerate(models):
        y0, y1 = m.description.lateral_range()
        if m.start <= x <= m.end and y0 <= y <= y1:
            sl = slice(sd.m0[s], sd.m1[s])
            phi[sl] = m.shapes([x - m.start], [y])[0]
            dphi[sl] = m.shapes([x - m.start], [y], derivative="dw")[0]
    return phi, dphi


def test_packing(models, sd):
    assert sd.n_structures == 4
    assert list(sd.m0) == [0, 6, 11, 23] and sd.n_modes == 23 + 12
    assert list(sd.kind) == [0, 0, 0, 1]
    assert list(sd.full_damping) == [0, 1, 0, 0]
    assert sd.g1[2] - sd.g0[2] == 60 * 4 and sd.g1[0] == sd.g0[0]
    for f in sd._fields:
        a = getattr(sd, f)
        assert a.flags.c_contiguous and a.dtype in (np.float64, np.int64), f
    np.testing.assert_allclose(sd.omega, np.concatenate([m.omega for m in models]))


def test_shapes_and_slopes_match_python(models, sd):
    rng = np.random.default_rng(3)
    xs = np.concatenate([[0.0, 10.0, 35.0, 52.0, 57.0, 70.0, 100.0, 105.0, 110.0, 111.0],
                         rng.uniform(0.0, 115.0, 200)])
    phi = np.zeros(sd.n_modes)
    dphi = np.zeros(sd.n_modes)
    scale = max(np.abs(m.recovery["displacement"].matrix).max() for m in models)
    for x in xs:
        for y in (0.0, 1.2, -1.9, 2.4):
            phi[:] = np.nan  # the entries of other structures' modes stay as they were
            dphi[:] = np.nan
            s = _shapes(sd, x, y, phi, dphi)
            p_ref, d_ref = _python_shapes(models, sd, x, y)
            mine = np.zeros(sd.n_modes, dtype=bool)
            if s >= 0:
                mine[sd.m0[s]:sd.m1[s]] = True
            assert np.all(np.isnan(phi[~mine])) and np.all(np.isnan(dphi[~mine]))
            assert not np.any(p_ref[~mine]) and not np.any(d_ref[~mine])  # zero there
            np.testing.assert_allclose(phi[mine], p_ref[mine], rtol=1e-10, atol=1e-13 * scale)
            np.testing.assert_allclose(dphi[mine], d_ref[mine], rtol=1e-9, atol=1e-12 * scale)
            assert (s >= 0) == bool(np.any(p_ref) or np.any(d_ref) or
                                    any(m.start <= x <= m.end for m in models[:3]))


def test_rigid_road_outside(sd):
    phi = np.ones(sd.n_modes)
    dphi = np.ones(sd.n_modes)
    for x, y in ((5.0, 0.0), (36.0, 0.0), (103.0, 0.0), (107.0, 2.4), (200.0, 0.0)):
        assert _shapes(sd, x, y, phi, dphi) == -1
        assert np.all(phi == 1.0) and np.all(dphi == 1.0)  # no structure's modes: untouched
        gen = np.zeros(sd.n_modes)
        assert _force(sd, x, y, -1e5, gen) == -1 and not np.any(gen)
        assert _deflection(sd, x, y, 20.0, np.ones(sd.n_modes), np.ones(sd.n_modes)) == (0, 0)
    empty = empty_structure_data()
    assert empty.n_modes == 0 and empty.n_structures == 0
    z = np.zeros(0)
    assert _shapes(empty, 12.0, 0.0, z, z) == -1
    assert _deflection(empty, 12.0, 0.0, 10.0, z, z) == (0.0, 0.0)


def test_deflection_force_and_accelerations(models, sd):
    rng = np.random.default_rng(7)
    eta = rng.normal(size=sd.n_modes) * 1e-3
    etad = rng.normal(size=sd.n_modes) * 1e-2
    for x, y, vx in ((22.0, 0.0, 25.0), (47.3, 1.0, 12.0), (80.1, -1.0, 30.0),
                     (107.2, 0.9, 15.0)):
        p, d = _python_shapes(models, sd, x, y)
        w, wt = _deflection(sd, x, y, vx, eta, etad)
        assert w == pytest.approx(p @ eta, rel=1e-12, abs=1e-18)
        assert wt == pytest.approx(p @ etad + vx * (d @ eta), rel=1e-12, abs=1e-18)
        gen = np.zeros(sd.n_modes)
        _force(sd, x, y, -2e4, gen)
        np.testing.assert_allclose(gen, -2e4 * p, rtol=1e-12, atol=1e-18)
    gen = rng.normal(size=sd.n_modes)
    acc = np.zeros(sd.n_modes)
    _acc(sd, eta, etad, gen, acc)
    ref = np.concatenate([g - m.damping @ ed - m.omega**2 * e + m.nonlinear_modal_forces(e)
                          for m, g, e, ed in zip(models, np.split(gen, sd.m1[:-1]),
                                                 np.split(eta, sd.m1[:-1]),
                                                 np.split(etad, sd.m1[:-1]), strict=True)])
    np.testing.assert_allclose(acc, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_nonlinear_foundation_forces_and_energy(models, sd):
    """The kernel's 4-point Gauss rule against a 10-point rule in Python, for a deflection
    large enough that the cubic term matters (|w| ~ 10 mm, k3 w^2 / k = 40)."""
    strip = models[2]
    rng = np.random.default_rng(11)
    eta = np.zeros(sd.n_modes)
    e_strip = rng.normal(size=strip.n_modes) * 0.01 / np.abs(strip.shapes([15.0])).max()
    eta[sd.m0[2]:sd.m1[2]] = e_strip
    gen = np.zeros(sd.n_modes)
    _fnl(sd, eta, gen)
    ref = strip.nonlinear_modal_forces(e_strip, n_gauss=10)
    assert np.max(np.abs(strip.shapes(np.linspace(0, 30, 301)) @ e_strip)) > 5e-3
    np.testing.assert_allclose(gen[sd.m0[2]:sd.m1[2]], ref, rtol=5e-3, atol=5e-3 * np.abs(
        ref).max())
    assert not np.any(np.delete(gen, np.arange(sd.m0[2], sd.m1[2])))
    etad = rng.normal(size=sd.n_modes)
    T, V, P = _energy(sd, eta, etad)
    T_ref = sum(m.modal_energy(e, ed)[0] for m, e, ed in zip(
        models, np.split(eta, sd.m1[:-1]), np.split(etad, sd.m1[:-1]), strict=True))
    V_ref = sum(m.modal_energy(e, ed)[1] for m, e, ed in zip(
        models, np.split(eta, sd.m1[:-1]), np.split(etad, sd.m1[:-1]), strict=True))
    P_ref = sum(ed @ m.damping @ ed for m, ed in zip(models, np.split(etad, sd.m1[:-1]),
                                                    strict=True))
    assert T == pytest.approx(T_ref, rel=1e-12)
    assert V == pytest.approx(V_ref, rel=5e-3)
    assert P == pytest.approx(P_ref, rel=1e-12)


def test_recover(models):
    m = models[0]
    eta = np.linspace(-1, 1, m.n_modes) * 1e-3
    for name, r in m.recovery.items():
        out = np.zeros(r.matrix.shape[0])
        _recover(r.matrix, eta, out)
        np.testing.assert_allclose(out, r.matrix @ eta, rtol=1e-12, atol=1e-30, err_msg=name)
        np.testing.assert_allclose(out, m.recover(eta)[name][0], rtol=1e-12, atol=1e-30)


def test_one_compilation_for_every_structure(models):
    """The structure is data: beams, plates and sets of them share one compiled version."""
    nm = max(m.n_modes for m in models)
    phi = np.zeros(nm)
    for m in models:
        sd = m.kernel_data()
        _shapes(sd, m.start + 1.0, 0.0, phi[: sd.n_modes], phi[: sd.n_modes].copy())
    _shapes(pack_structures(models[:2]), 20.0, 0.0, np.zeros(11), np.zeros(11))
    _shapes(empty_structure_data(), 20.0, 0.0, np.zeros(0), np.zeros(0))
    assert len(_shapes.signatures) == 1


def test_rk4_on_the_kernels_conserves_energy(models):
    """A load crossing the undamped bridge, then a damped plate and the nonlinear strip: the
    energy of the structure equals the work of the loads minus what damping dissipated."""
    sd = models[0].kernel_data()
    r = rk4_moving_loads(sd, [{"P": 2e5, "x0": 5.0, "v": 20.0}], t_end=1.6, dt=2e-4)
    T, V, W, Dd = r["energy"].T
    assert np.max(T + V) > 0 and np.all(Dd == 0)
    np.testing.assert_allclose(T + V, W - Dd, atol=1e-6 * np.max(T + V))
    for m, load in ((models[3], {"P": 5e4, "x0": 104.0, "v": 15.0, "y": 0.7}),
                    (models[2], {"P": 5e4, "x0": 72.0, "v": 15.0})):
        sd = m.kernel_data()
        r = rk4_moving_loads(sd, [load], t_end=0.3, dt=1e-4)
        T, V, W, Dd = r["energy"].T
        assert Dd[-1] > 0.01 * W[-1]
        np.testing.assert_allclose(T + V, W - Dd, atol=1e-4 * np.max(np.abs(W)))
