"""The plate as the pavement response of road life: Navier series against Westergaard.

Oracles: Westergaard's interior solutions for a slab on a dense liquid (the deflection
``P / (8 sqrt(k D))`` under a point load and the bending stress
``3 (1 + nu) P / (2 pi h^2) (ln(l / c) + 0.6159)`` under a small circular load, whose strain at
the bottom under equal biaxial bending is ``sigma (1 - nu) / E``), the series' convergence, and
the superposition the response table relies on (strains linear in the load at a fixed patch).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from truckdyn.damage.pavement import TABLE_R_MAX, parse_pavement, response_table
from truckdyn.damage.plate_response import plate_strains
from truckdyn.errors import InputError
from truckdyn.structure import load_structure

E, NU, H, K = 3e10, 0.15, 0.25, 5e7
D = E * H**3 / (12 * (1 - NU**2))
ELL = (D / K) ** 0.25  # radius of relative stiffness, 0.95 m


def slab(a: float = 8.0) -> object:
    return load_structure({"structure": {
        "type": "plate", "start": 0.0, "length": a, "width": a, "modes": 4,
        "layers": [{"thickness": H, "E": E, "nu": NU, "density": 2400.0}],
        "foundation": {"type": "winkler", "k": K}}})


def test_interior_strain_and_deflection_against_westergaard() -> None:
    pl = slab(8.0)  # 8.5 radii of relative stiffness: the edges do not matter
    P, p = 40e3, 2.8e6  # a small patch: c = 0.067 m, c / l = 0.07
    ex, ey, _w = plate_strains(pl, np.array([P]), np.array([0.0]), p)
    c = math.sqrt(P / (math.pi * p))
    sigma = 3 * (1 + NU) * P / (2 * math.pi * H**2) * (math.log(ELL / c) + 0.6159)
    eps = sigma * (1 - NU) / E
    assert ex[0, 0] == pytest.approx(eps, rel=5e-3)
    assert ey[0, 0] == pytest.approx(ex[0, 0], rel=1e-9)  # axisymmetric at the centre
    # a point load (the smallest patch): the deflection of an infinite slab
    _ex, _ey, w = plate_strains(pl, np.array([P]), np.array([0.0]), 1e12)
    assert w[0, 0] == pytest.approx(-P / (8 * math.sqrt(K * D)), rel=5e-3)


def test_the_series_has_converged() -> None:
    pl = slab(6.0)
    r = np.array([0.0, 0.3, 1.0])
    a = plate_strains(pl, np.array([25e3]), r, 700e3)
    b = plate_strains(pl, np.array([25e3]), r, 700e3, kc_max=120.0)
    for x, y in zip(a[:2], b[:2], strict=True):
        assert np.allclose(x, y, rtol=5e-3, atol=1e-3 * np.abs(y).max())


def test_strains_decay_with_the_lateral_distance_and_scale_with_the_load() -> None:
    pl = slab(6.0)
    r = np.linspace(0.0, 1.2, 7)
    ex, ey, w = plate_strains(pl, np.array([20e3, 40e3]), r, 1e12)  # same (smallest) patch
    assert np.allclose(ex[1], 2 * ex[0]) and np.allclose(ey[1], 2 * ey[0])
    assert np.all(np.diff(-w[0]) < 0)  # deflection decreases away from the load
    assert ex[0, 0] > 0 and ey[0, 0] > 0  # tension at the bottom under the load


def test_the_response_table_takes_the_fatigue_strain_from_the_plate(tmp_path) -> None:
    base = parse_pavement({})
    pav = parse_pavement({"plate": "plate-two-layer"})
    assert pav.plate is not None and pav.plate_raw is not None
    tb, tp = response_table(base, n_loads=41), response_table(pav, n_loads=41)
    k = 30  # 30 * 3.75 kN = 112 kN, exactly a solved load of both grids
    ex, ey, _w = plate_strains(pav.plate, tp.loads[k:k + 1], tp.r, pav.tyre_pressure)
    assert np.allclose(tp.fat_t[k], ex[0], rtol=1e-9, atol=1e-12)
    assert np.allclose(tp.fat_r[k], ey[0], rtol=1e-9, atol=1e-12)
    # the subgrade and rutting strains stay the half-space's
    assert np.array_equal(tp.sub_z, tb.sub_z) and np.array_equal(tp.rut_z, tb.rut_z)
    assert tp.asphalt_modulus == pytest.approx(5e9)
    # the overlay's bottom lies above the composite slab's neutral surface (the stiff concrete
    # pulls it down): the asphalt is in compression there, and has no bottom-up fatigue
    assert pav.plate.section["strain_depth_m"] < 0 and tp.fat_t[k, 0] < 0
    assert tb.fat_t[k, 0] > 0  # while the flexible pavement's asphalt is in tension


def test_bad_plates_are_refused_naming_the_key(tmp_path) -> None:
    with pytest.raises(InputError, match=r"pavement\.plate: .*beam"):
        parse_pavement({"plate": "pavement-strip-kelvin"})
    narrow = tmp_path / "narrow.toml"
    narrow.write_text(
        '[structure]\ntype = "plate"\nstart = 0.0\nlength = 5.0\nwidth = 2.0\nmodes = 4\n'
        'layers = [{ thickness = 0.2, E = 3e10, nu = 0.15, density = 2400.0 }]\n'
        '[structure.foundation]\ntype = "winkler"\nk = 5e7\n')
    with pytest.raises(InputError, match=f"{TABLE_R_MAX:g} m either side"):
        parse_pavement({"plate": str(narrow)})
    with pytest.raises(InputError, match=r"unknown key.*plat"):
        parse_pavement({"plat": "plate-two-layer"})
    with pytest.raises(InputError, match=r"pavement\.plate: .*nowhere"):
        parse_pavement({"plate": "nowhere.toml"})


FLEXIBLE = """[structure]
name = "flexible"
type = "plate"
start = 0.0
length = 6.0
width = 3.75
modes = 4
layers = [{ thickness = 0.15, E = 3e9, nu = 0.35, density = 2300.0 }]
[structure.foundation]
type = "winkler"
k = 5e7
"""


def test_road_life_on_a_plate_pavement(tmp_path) -> None:
    """A wear run with the plate's fatigue strain: its own fingerprint, fatigue damage that
    follows the plate's (tension at the bottom of a flexible slab) and the half-space's ruts."""
    from tests.test_wear_life import SMALL
    from truckdyn.wear import life
    from truckdyn.wear.summarize import maps, summarize
    from truckdyn.wear.traffic import load_traffic

    (tmp_path / "flexible.toml").write_text(FLEXIBLE)
    text = SMALL.format(name="plate", vpd=500.0).replace("[life]", "[pavement]\n"
                                                         'plate = "flexible.toml"\n\n[life]')
    f = tmp_path / "plate.toml"
    f.write_text(text)
    plain = tmp_path / "plain.toml"
    plain.write_text(SMALL.format(name="plate", vpd=500.0))
    setup = life.prepare(load_traffic(f))
    assert setup.fingerprint != life.prepare(load_traffic(plain)).fingerprint
    life.run_wear(setup, tmp_path / "s", executor=life.InlineExecutor())
    s = summarize(tmp_path / "s")
    m = maps(tmp_path / "s")
    assert s["passes"] == setup.total_passes
    assert np.all(np.isfinite(m["fatigue"])) and m["fatigue"].max() > 0
    assert s["rut_depth_mm"][-1] > s["rut_depth_mm"][0]
