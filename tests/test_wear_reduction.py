"""A pass's damage reduction: the response table's rows, the batched laws, the compiled
interpolation of the tables at the tyre loads (each against a plain numpy form)."""

from __future__ import annotations

import numpy as np
import pytest

from truckdyn.damage.pavement import parse_pavement, response_table
from truckdyn.wear._kernels import add_damage, load_rows


@pytest.fixture(scope="module")
def tab():
    return response_table(parse_pavement({}))


def _inv_b(tab) -> np.ndarray:
    return np.array([1.0 / b for b in np.linspace(0.2, 0.5, tab.rut_z.shape[2])])


def _offsets(rng: np.random.Generator) -> np.ndarray:
    """One or two tyres, some beyond the table's last radius."""
    n = int(rng.integers(1, 3))
    return rng.uniform(-1.6, 1.6, n)


def test_wheel_tables_against_interpolation_in_the_radius(tab) -> None:
    # independent form: every column interpolated with np.interp in r, summed over the tyres
    rng = np.random.default_rng(3)
    for _ in range(20):
        offs = _offsets(rng)
        d = np.minimum(np.abs(offs), tab.r[-1])
        fr = sum(np.array([np.interp(di, tab.r, row) for row in tab.fat_r]) for di in d)
        ft = sum(np.array([np.interp(di, tab.r, row) for row in tab.fat_t]) for di in d)
        fz = sum(np.array([np.interp(di, tab.r, row) for row in tab.sub_z]) for di in d)
        rz = sum(np.array([[np.interp(di, tab.r, tab.rut_z[k, :, s])
                            for s in range(tab.rut_z.shape[2])]
                           for k in range(tab.loads.size)]) for di in d)
        et, ec, er = tab.wheel_tables(offs)
        scale = np.max(np.abs(tab.fat_r))
        np.testing.assert_allclose(et, np.maximum(fr, ft), rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(ec, -fz, rtol=0, atol=1e-13 * np.max(np.abs(tab.sub_z)))
        np.testing.assert_allclose(er, -rz, rtol=0, atol=1e-13 * np.max(np.abs(tab.rut_z)))


def test_rows_of_the_tables_are_the_full_tables_rows(tab) -> None:
    rng = np.random.default_rng(4)
    inv_b = _inv_b(tab)
    k = tab.loads.size
    for _ in range(30):
        offs = _offsets(rng)
        full = tab.damage_tables(offs, inv_b)
        assert full.shape == (k, 3 + tab.rut_z.shape[2])
        lo = int(rng.integers(0, k - 2))
        hi = int(rng.integers(lo + 2, k + 1))
        part = tab.damage_tables(offs, inv_b, slice(lo, hi))
        assert np.array_equal(part, full[lo:hi])
    assert tab.damage_tables([0.1], inv_b, slice(5, 5)).shape == (0, 3 + tab.rut_z.shape[2])
    with pytest.raises(ValueError, match="step 1"):
        tab.wheel_tables([0.1], slice(0, 10, 2))


def test_several_tables_at_once_are_the_tables_one_by_one(tab) -> None:
    rng = np.random.default_rng(5)
    inv_b = _inv_b(tab)
    offs = [_offsets(rng) for _ in range(10)]
    rows = [slice(int(a), int(a) + int(n)) for a, n in zip(rng.integers(0, 400, 10),
                                                           rng.integers(2, 150, 10), strict=True)]
    many = tab.damage_tables_many(offs, inv_b, rows)
    for o, r, m in zip(offs, rows, many, strict=True):
        assert np.array_equal(m, tab.damage_tables(o, inv_b, r))
    # the columns are the laws of the strain columns (rutting: the positive part's power)
    one = many[0]
    er = tab.wheel_tables(offs[0], rows[0])[2]
    np.testing.assert_array_equal(one[:, 3:], np.clip(er, 0.0, None) ** inv_b)


def test_load_rows_cover_every_row_the_interpolation_reads() -> None:
    kk, dl = 601, 250.0
    rng = np.random.default_rng(6)
    for _ in range(50):
        f = rng.uniform(-20e3, 170e3, int(rng.integers(1, 50)))
        lo, hi = load_rows(f, dl, kk)
        c = np.clip(f, 0.0, dl * (kk - 1))
        j = np.minimum((c / dl).astype(int), kk - 2)
        assert lo == j.min() and hi == j.max() + 2
        assert 0 <= lo < hi <= kk
    assert load_rows(np.array([-5.0, -1.0]), dl, kk) == (0, 2)
    assert load_rows(np.array([1e9]), dl, kk) == (kk - 2, kk)
    assert load_rows(np.array([1e4, np.nan]), dl, kk) == (0, kk)


def test_add_damage_interpolates_the_tables_at_the_loads(tab) -> None:
    # oracle: np.interp of every column in the load (clamped to the grid), weighted
    rng = np.random.default_rng(7)
    inv_b = _inv_b(tab)
    kk = tab.loads.size
    dl = float(tab.loads[1] - tab.loads[0])
    n_x, nl, ns = 300, 5, tab.rut_z.shape[2]
    f = 25e3 + 12e3 * np.sin(np.linspace(0.0, 20.0, n_x)) + rng.normal(0.0, 3e3, n_x)
    f[:3] = [-1e3, 0.0, 1.0e6]  # below the grid, at 0 and beyond its last load
    lo, hi = load_rows(f, dl, kk)
    lateral = np.linspace(-0.3, 0.3, nl)
    tables = np.stack(tab.damage_tables_many([np.array([-0.17, 0.17]) - y for y in lateral],
                                             inv_b, [slice(lo, hi)] * nl))
    tables[:, :, 0] *= 5.0  # strains over the 1000 microstrain counted (any table will do)
    fat0 = rng.uniform(0.0, 1e-6, (nl, n_x))
    fatigue, subgrade, rut = fat0.copy(), np.zeros((nl, n_x)), np.zeros((nl, ns, n_x))
    w = 3.5
    n_out = add_damage(f, dl, kk, tables, lo, w, fatigue, subgrade, rut, 2)
    fc = np.clip(f, 0.0, tab.loads[-1])
    grid = tab.loads[lo:hi]
    for li in range(nl):
        col = [np.interp(fc, grid, tables[li, :, c]) for c in range(3 + ns)]
        np.testing.assert_allclose(fatigue[li], fat0[li] + w * col[1], rtol=1e-12)
        np.testing.assert_allclose(subgrade[li], w * col[2], rtol=1e-12)
        for s in range(ns):
            np.testing.assert_allclose(rut[li, s], w * col[3 + s], rtol=1e-12)
        if li == 2:
            assert n_out == int(np.count_nonzero(col[0] > 1e-3)) > 0
    # the same sums from the whole table (rows from 0)
    whole = np.stack(tab.damage_tables_many([np.array([-0.17, 0.17]) - y for y in lateral],
                                            inv_b, [slice(None)] * nl))
    whole[:, :, 0] *= 5.0
    f2, s2, r2 = fat0.copy(), np.zeros((nl, n_x)), np.zeros((nl, ns, n_x))
    assert add_damage(f, dl, kk, whole, 0, w, f2, s2, r2, 2) == n_out
    assert np.array_equal(f2, fatigue) and np.array_equal(s2, subgrade)
    assert np.array_equal(r2, rut)
    # no point across the path counts the strain when there is no centre
    assert add_damage(f, dl, kk, whole, 0, w, f2, s2, r2, -1) == 0


def test_a_pass_reduced_as_every_wheel_through_the_whole_tables(tab) -> None:
    # oracle: every wheel, at every point across its path, through the whole damage table
    # (all 601 loads) and np.interp in the load; reduce_pass takes the rows its tyres reach
    from truckdyn.damage.pavement import ResponseTable
    from truckdyn.wear import passes as P

    # a weaker pavement's table (four times the horizontal strains), so that some points
    # pass the fatigue law's calibrated 1000 microstrain
    tab = ResponseTable(**{**tab.to_dict(), "fat_r": 4.0 * tab.fat_r, "fat_t": 4.0 * tab.fat_t})
    n_sub = tab.rut_z.shape[2]
    laws = [(0.1, b) for b in np.linspace(0.2, 0.5, n_sub)]
    ty = {"front": "single", "rear": "dual", "dual_spacing": 0.35}
    settings = {"fingerprint": "test-reduction", "table": tab.to_dict(), "rut_laws": laws,
                "lateral": list(P.LATERAL), "vehicles": [{"tyres": ty}]}
    rng = np.random.default_rng(8)
    n_x = 200
    x = np.linspace(0.0, 30.0, n_x)
    wheels = []
    for ai, (fs, amp) in enumerate([(30e3, 8e3), (50e3, 15e3), (52e3, 40e3)]):
        for side in (0, 1):
            f = fs + amp * np.sin(0.7 * x + ai + side) + rng.normal(0.0, 1e3, n_x)
            wheels.append({"axle": f"a{ai}", "index": ai, "side": side, "force": f,
                           "static": fs})
    sample = {"type": 0, "wander": 0.07}
    w = 2.5
    sums = P.empty_sums(1, n_x, n_sub)
    got = P.reduce_pass(settings, sums, wheels, sample, w)
    inv_b = np.array([1.0 / b for _c, b in laws])
    fat = np.zeros((2, len(P.LATERAL), n_x))
    sub = np.zeros_like(fat)
    rut = np.zeros((2, len(P.LATERAL), n_sub, n_x))
    out_of_range = 0
    for wh in wheels:
        kind = ty["front"] if wh["index"] == 0 else ty["rear"]
        ys = (np.array([-0.175, 0.175]) if kind == "dual" else np.array([0.0])) + 0.07
        fc = np.clip(wh["force"] / ys.size, 0.0, tab.loads[-1])
        for li, y in enumerate(P.LATERAL):
            d = tab.damage_tables(ys - y, inv_b)
            col = [np.interp(fc, tab.loads, d[:, c]) for c in range(d.shape[1])]
            fat[wh["side"], li] += w * col[1]
            sub[wh["side"], li] += w * col[2]
            for s in range(n_sub):
                rut[wh["side"], li, s] += w * col[3 + s]
            if y == 0.0:
                out_of_range += int(np.count_nonzero(col[0] > 1e-3))
    np.testing.assert_allclose(sums["fatigue"], fat, rtol=1e-12)
    np.testing.assert_allclose(sums["subgrade"], sub, rtol=1e-12)
    np.testing.assert_allclose(sums["rut"], rut, rtol=1e-12)
    assert got["fatigue_strain_out_of_range"] == out_of_range > 0
    # the aggregate forces of the same wheels: sum w F^n per path
    agg = np.zeros_like(sums["agg"])
    for wh in wheels:
        agg[:, wh["side"]] += w * wh["force"][None, :] ** np.array(P.EXPONENTS)[:, None]
    np.testing.assert_allclose(sums["agg"], agg, rtol=1e-12)
