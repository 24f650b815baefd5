"""Runs in the engine's lanes (truckdyn.solve.lanes) are their single runs, bit for bit.

The oracle is the one-run engine (itself checked against solve_ivp and stored references in
test_engine_reference.py): a lane does the arithmetic of its single run, so every history must
be the same bits, for every element model (their lane forms against their kernels), for the
built-in trucks, for a batch filled up with copies, for a lane that diverges beside others, and
for a study chunk against its scenarios run one by one.
"""

from __future__ import annotations

import numpy as np
import pytest

from truckdyn.components import registry
from truckdyn.components.base import LANES, MAXSTATE
from truckdyn.errors import ConvergenceError, InputError
from truckdyn.road.generate import generate_profile
from truckdyn.road.profile import RoadProfile
from truckdyn.solve import lanes
from truckdyn.solve.simulate import simulate, simulate_lanes
from truckdyn.vehicle import load_vehicle

SPECS = list(registry.models())


@pytest.mark.parametrize("spec", SPECS, ids=[f"{s.family}-{s.name}" for s in SPECS])
def test_every_lane_form_gives_its_kernels_bits(spec: registry.ModelSpec) -> None:
    rng = np.random.default_rng(7)
    assert spec.sample is not None
    for el in spec.examples():
        for _ in range(6):  # LANES different operating points at a time
            pts = [spec.sample(rng, el) for _ in range(LANES)]
            x = np.array([p[0] for p in pts])
            v = np.array([p[1] for p in pts])
            s = np.zeros((LANES, MAXSTATE))
            for k, p in enumerate(pts):
                s[k, : p[2].size] = p[2]
            f, ds, f1, ds1 = lanes.lanes_and_singles(el.kind, el.packed(), x, v, s)
            np.testing.assert_array_equal(f, f1)
            np.testing.assert_array_equal(ds, ds1)


def _roads(m, n: int, length: float = 260.0, dx: float = 0.05) -> list[RoadProfile]:
    spatial = m.mode == "spatial"
    return [generate_profile(road_class="D", length=length, dx=dx, n_tracks=2 if spatial else 1,
                             track_width=2.0 if spatial else None, seed=11 + i)
            for i in range(n)]


def _same(a, b) -> None:
    """Two runs' records hold the same variables and coordinates, bit for bit (a sign of zero
    included), and the same attributes."""
    for part in ("data_vars", "coords"):
        va, vb = getattr(a, part), getattr(b, part)
        assert va.keys() == vb.keys() and va
        for k, x in va.items():
            assert x.dims == vb[k].dims, k
            assert x.values.tobytes() == vb[k].values.tobytes(), k
    assert a.attrs.keys() == b.attrs.keys()
    for k, x in a.attrs.items():
        assert np.array_equal(x, b.attrs[k]) if isinstance(x, np.ndarray) else x == b.attrs[k], k


@pytest.mark.parametrize("name", ["quarter-truck", "two-axle-planar", "truck-trailer-planar",
                                  "three-axle-balanced-spatial"])
def test_batched_runs_are_their_single_runs_bit_for_bit(name: str, monkeypatch) -> None:
    m = load_vehicle(name)
    n = LANES + lanes.MIN_LANES + 3  # a full batch, and one filled up with copies of its last
    roads = _roads(m, n)
    speeds = [12.0 + 0.25 * i for i in range(n)]
    calls = []
    real = lanes.integrate_lanes
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: calls.append(1) or real(*a))
    got = simulate_lanes(m, roads, speeds, 8.0, dt=4e-3, seeds=list(range(n)), as_record=True)
    assert calls == [1, 1]
    for i in range(n):
        one = simulate(m, roads[i], speeds[i], duration=8.0, dt=4e-3, seed=i, as_record=True)
        _same(got[i], one)


def test_air_springs_with_a_reservoir_in_lanes_are_their_single_runs(tmp_path) -> None:
    """Air springs with every part (reservoir through pipe and orifice, levelling valve) in
    the lanes: the case where the compiler fused other products into multiply-adds, divided
    by reciprocals and branched for errno in the single run than in the vector loop, until the
    kernel wrote them out (``fma``, ``sqrt_ieee``, no 'arcp')."""
    from importlib.resources import files

    text = (files("truckdyn.vehicle") / "builtin" / "truck-trailer-planar.toml").read_text()
    full = ("supply_pressure = 8.5e5, reservoir_volume = 0.04, orifice_diameter = 0.02, "
            "pipe_diameter = 0.008, pipe_length = 2.0 }")
    assert text.count("supply_pressure = 8.5e5 }") == 3
    path = tmp_path / "reservoirs.toml"
    path.write_text(text.replace("supply_pressure = 8.5e5 }", full))
    m = load_vehicle(path)
    assert sum(e.component.reservoir_volume > 0 for e in m.elements
               if type(e.component).__name__ == "AirSpring") == 3
    n = lanes.MIN_LANES
    roads = _roads(m, n)
    speeds = [12.0 + 0.25 * i for i in range(n)]
    got = simulate_lanes(m, roads, speeds, 6.0, dt=2e-3, as_record=True)
    for i in range(n):
        _same(got[i], simulate(m, roads[i], speeds[i], duration=6.0, dt=2e-3, as_record=True))


def test_lanes_of_their_own_lengths_and_records_are_their_single_runs(monkeypatch) -> None:
    m = load_vehicle("two-axle-planar")
    n = lanes.LANES
    roads = _roads(m, n)
    speeds = [10.0 + 0.35 * i for i in range(n)]  # each its own steps over the distance
    outs = [4e-3 * (1 + i % 3) for i in range(n)]
    calls = []
    real = lanes.integrate_lanes
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: calls.append(a[5]) or real(*a))
    got = simulate_lanes(m, roads, speeds, distance=120.0, dt=4e-3, output_dt=np.array(outs),
                         as_record=True)
    assert len(calls) == 1 and len(set(calls[0])) == n  # one batch, every lane its own steps
    for i in range(n):
        _same(got[i], simulate(m, roads[i], speeds[i], distance=120.0, dt=4e-3,
                               output_dt=outs[i], as_record=True))
    with pytest.raises(InputError, match="output_dt: 2 values"):
        simulate_lanes(m, roads, speeds, distance=120.0, output_dt=outs[:2])


def test_lanes_of_too_unequal_lengths_go_one_per_call(monkeypatch) -> None:
    """A batch runs every lane for its longest lane's steps: a full batch whose lanes' steps
    add up to less than half of that (:data:`~truckdyn.solve.lanes.MIN_LANES` longest lanes)
    costs more than its runs one per call, as a half-empty batch of equal lanes does."""
    m = load_vehicle("two-axle-planar")
    n = lanes.LANES
    roads = _roads(m, n)
    calls = []
    real = lanes.integrate_lanes
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: calls.append(a[5]) or real(*a))
    # one slow run and 31 at four times its speed: 31 / 4 + 1 < 16 lanes' worth of steps
    speeds = [4.0] + [16.0] * (n - 1)
    got = simulate_lanes(m, roads, speeds, distance=40.0, dt=4e-3, as_record=True)
    assert calls == []
    _same(got[0], simulate(m, roads[0], 4.0, distance=40.0, dt=4e-3, as_record=True))
    # at twice its speed: 31 / 2 + 1 > 16, a batch
    speeds = [8.0] + [16.0] * (n - 1)
    simulate_lanes(m, roads, speeds, distance=40.0, dt=4e-3, as_record=True)
    assert len(calls) == 1


def test_lanes_take_quantities_with_units_as_simulate_does() -> None:
    m = load_vehicle("two-axle-planar")
    n = lanes.MIN_LANES
    roads = _roads(m, n)
    got = simulate_lanes(m, roads, ["54 km/h"] * n, "5 s", dt="4 ms", output_dt="8 ms",
                         as_record=True)
    _same(got[2], simulate(m, roads[2], 15.0, duration=5.0, dt=4e-3, output_dt=8e-3,
                           as_record=True))
    bad = simulate_lanes(m, roads, ["54 km/h"] * (n - 1) + ["1+1 km/h"], "5 s", dt="4 ms",
                         as_record=True, errors="return")
    assert isinstance(bad[-1], InputError) and str(bad[-1]).startswith(f"run {n - 1}: speed")
    with pytest.raises(InputError, match="run 0: dt"):
        simulate_lanes(m, roads, [15.0] * n, 5.0, dt="auto")


def test_a_diverging_lane_stops_alone_with_its_single_runs_error() -> None:
    m = load_vehicle("two-axle-planar")
    n = lanes.MIN_LANES
    roads = _roads(m, n)
    bad = roads[3]
    roads[3] = RoadProfile(x0=bad.x0, dx=bad.dx, z=bad.z * 400.0, meta=dict(bad.meta))
    got = simulate_lanes(m, roads, [15.0] * n, 6.0, dt=4e-3, as_record=True, errors="return")
    with pytest.raises(ConvergenceError) as single:
        simulate(m, roads[3], 15.0, duration=6.0, dt=4e-3)
    assert isinstance(got[3], ConvergenceError)
    assert str(got[3]) == str(single.value)
    for i in (0, 4, n - 1):
        _same(got[i], simulate(m, roads[i], 15.0, duration=6.0, dt=4e-3, as_record=True))
    with pytest.raises(ConvergenceError):
        simulate_lanes(m, roads, [15.0] * n, 6.0, dt=4e-3)


def test_runs_that_cannot_share_a_batch_go_one_per_call(monkeypatch) -> None:
    m = load_vehicle("two-axle-planar")
    n = lanes.MIN_LANES
    roads = _roads(m, n) + _roads(m, 2, dx=0.1)  # another grid: too few for a batch
    roads.insert(2, _roads(m, 1, length=30.0)[0])  # too short for its run
    speeds = [14.0] * len(roads)
    calls = []
    real = lanes.integrate_lanes
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: calls.append(1) or real(*a))
    got = simulate_lanes(m, roads, speeds, 6.0, dt=4e-3, as_record=True, errors="return")
    assert calls == [1]
    assert isinstance(got[2], InputError) and "long" in str(got[2])
    for i in (0, len(roads) - 1):
        _same(got[i], simulate(m, roads[i], 14.0, duration=6.0, dt=4e-3, as_record=True))
    with pytest.raises(InputError, match="errors"):
        simulate_lanes(m, roads, speeds, 6.0, errors="ignore")
    with pytest.raises(InputError, match="speeds"):
        simulate_lanes(m, roads, speeds[:-1], 6.0)


def test_a_controlled_vehicle_runs_one_per_call_with_the_same_results(monkeypatch) -> None:
    from tests.test_control import quarter

    m = quarter([{"law": "skyhook", "dampers": ["front"], "gain": "2e4 N s/m"}])
    roads = _roads(m, lanes.MIN_LANES)
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: pytest.fail("batched"))
    got = simulate_lanes(m, roads, [15.0] * len(roads), 4.0, dt=2e-3, as_record=True)
    # every run: the runs share the model's engine arrays, not the commands a controller
    # writes into its parameter table
    for i in (0, 1, len(roads) - 1):
        _same(got[i], simulate(m, roads[i], 15.0, duration=4.0, dt=2e-3, as_record=True))


def test_a_study_chunk_in_lanes_equals_its_scenarios_one_by_one(tmp_path, monkeypatch) -> None:
    from truckdyn.study.spec import load_study
    from truckdyn.study.worker import run_chunk, run_scenario

    f = tmp_path / "s.toml"
    f.write_text(f"""
[study]
name = "lanes"
vehicle = "two-axle-planar"
duration = "6 s"
dt = "4 ms"
seeds = {{ count = {lanes.MIN_LANES + 1}, start = 1 }}
metrics = ["body.accel_rms_m_s2", "axles.front.dlc"]
keep_time_histories = true

[grid]
speed = ["50 km/h", "70 km/h"]
road_class = ["C"]
""")
    spec = load_study(f)
    settings = spec.worker_settings()
    scs = list(spec.scenarios())
    assert len(scs) == 2 * (lanes.MIN_LANES + 1)
    calls = []
    real = lanes.integrate_lanes
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: calls.append(1) or real(*a))
    got = run_chunk(settings, scs)
    assert calls == [1]  # both speeds in one batch
    for sc, r in zip(scs, got, strict=True):
        one = run_scenario(settings, sc)
        assert r["status"] == one["status"] == "ok"
        assert r["id"] == sc["id"] and r["dt_s"] == one["dt_s"]
        assert r["metrics"] == one["metrics"]
        for v in one["history"].data_vars:
            np.testing.assert_array_equal(r["history"][v].values, one["history"][v].values,
                                          err_msg=v)


# one type at one payload (it may share the lanes), every pass at its own speed
TRAFFIC = """
name = "lanes"
seed = 5
life = {{ years = 1, updates = 1, passes_per_update = {n} }}
road = {{ profile = "D", seed = 9 }}
section = {{ start = "20 m", length = "24 m", grid = "0.2 m" }}
volume = {{ vehicles_per_day = 300 }}

[[vehicles]]
name = "two"
vehicle = "two-axle-spatial"
share = 1.0
speed = {{ distribution = "uniform", min = "60 km/h", max = "85 km/h" }}
"""


def test_traffic_passes_in_lanes_give_the_same_rows_and_sums(tmp_path, monkeypatch) -> None:
    from truckdyn.wear import life
    from truckdyn.wear import passes as P
    from truckdyn.wear.traffic import load_traffic

    f = tmp_path / "t.toml"
    # own speeds (60-85 km/h), so own lengths: enough passes that their steps fill half a
    # batch (simulate_lanes)
    f.write_text(TRAFFIC.format(n=lanes.MIN_LANES + 8))
    setup = life.prepare(load_traffic(f))
    prof = setup.profile
    settings = {**setup.base, "profile": {"x0": prof.x0, "dx": prof.dx, "z": np.asarray(prof.z),
                                          "track_width": prof.track_width},
                "profile_key": f"{setup.fingerprint}:0", "weight": 10.0}
    plan = life.plan_epoch(setup, 0)
    assert len({p["speed"] for p in plan}) == len(plan)  # every pass its own length
    calls = []
    real = lanes.integrate_lanes
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: calls.append(1) or real(*a))
    rows, sums = P.run_chunk(settings, plan)
    assert calls == [1]
    monkeypatch.setattr(P, "lane_runs", lambda *a: {})
    rows1, sums1 = P.run_chunk(settings, plan)
    assert calls == [1]
    timing = {"elapsed_s", "cpu_s", "finished_at"}
    for a, b in zip(rows, rows1, strict=True):
        assert a["status"] == "ok"
        assert {k: v for k, v in a.items() if k not in timing} == \
            {k: v for k, v in b.items() if k not in timing}
    for k in sums:
        np.testing.assert_array_equal(sums[k], sums1[k], err_msg=k)


@pytest.fixture
def kept_blocks():
    lanes.keep_blocks(True)
    try:
        yield
    finally:
        lanes.keep_blocks(False)


def test_a_workers_kept_block_is_reused_only_when_its_records_are_gone(kept_blocks) -> None:
    a = lanes.make_lane_outputs(50, 3, 4, 2, lanes=20)
    first = id(a.q.base)  # the block stays alive in the pool: its id is its own
    a.q[:] = 7.0
    b = lanes.make_lane_outputs(40, 3, 4, 2, lanes=20)  # a's records live: a new block
    assert id(b.q.base) != first and np.all(a.q == 7.0) and np.all(b.q == 0.0)
    del a  # freed: the pool keeps b's block now (an id may then come back)
    c = lanes.make_lane_outputs(30, 3, 4, 2, lanes=20)  # b's block is the kept one, in use
    assert id(c.q.base) != id(b.q.base) and np.all(c.q == 0.0)
    kept = id(c.q.base)
    del b, c
    d = lanes.make_lane_outputs(30, 3, 4, 2, lanes=20)  # fits in the free kept block
    assert id(d.q.base) == kept
    del d
    e = lanes.make_lane_outputs(300, 3, 4, 2, lanes=20)  # larger than the kept block
    assert id(e.q.base) != kept and e.q.shape == (20, 300, 3)
    f32 = lanes.make_lane_outputs(30, 3, 4, 2, "float32", lanes=20)  # one block per dtype
    assert f32.q.dtype == np.float32 and id(f32.q.base) != id(e.q.base)
    lanes.keep_blocks(False)
    g = lanes.make_lane_outputs(30, 3, 4, 2, lanes=20)
    assert np.all(g.q == 0.0) and not lanes._BLOCKS


def test_batches_in_a_reused_block_are_their_single_runs(kept_blocks, monkeypatch) -> None:
    """A kept block holds the last batch's values; a shorter batch after a longer one reads
    none of them (every row a lane reaches is written): the same bits as single runs."""
    m = load_vehicle("two-axle-planar")
    n = lanes.MIN_LANES
    roads = _roads(m, n)
    speeds = [14.0 + 0.1 * i for i in range(n)]
    reused = []
    real = lanes._block
    monkeypatch.setattr(lanes, "_block",
                        lambda *a: (lambda b: reused.append(b.base is not None) or b)(real(*a)))
    simulate_lanes(m, roads, speeds, 8.0, dt=4e-3, as_record=True)  # records dropped
    got = simulate_lanes(m, roads[::-1], speeds, 4.0, dt=4e-3, as_record=True)
    assert reused == [False, True]  # a new block, then the kept one
    for i in (0, 5, n - 1):
        _same(got[i], simulate(m, roads[::-1][i], speeds[i], duration=4.0, dt=4e-3,
                               as_record=True))
