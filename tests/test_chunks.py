"""The tasks of studies and road lives: groups that can share the engine's lanes kept together."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from truckdyn.solve import lanes
from truckdyn.study.chunks import lane_chunks, lane_task_size


def _check(items: list[tuple[int, int | None]], tasks: list[list[tuple[int, int | None]]],
           size: int, lane_size: int, least: int) -> None:
    """Every item once; a task is one group's piece (``least .. lane_size`` items) or a mixed
    task of at most ``size``; a group's pieces and the mixed tasks keep the items' order; no
    group of ``least`` or more is left out of a piece unless its remainder is small."""
    flat = [it for t in tasks for it in t]
    assert sorted(flat) == sorted(items)
    assert len(flat) == len(set(flat))
    pos = {it: i for i, it in enumerate(items)}
    for t in tasks:
        assert [pos[it] for it in t] == sorted(pos[it] for it in t)  # in the items' order
        keys = {k for _, k in t}
        if len(t) >= least and len(keys) == 1 and None not in keys:
            assert len(t) <= lane_size
        else:
            assert len(t) <= size
    # the runs of consecutive equal keys and how much of each a piece of its own holds
    runs: list[list[tuple[int, int | None]]] = []
    for it in items:
        if runs and it[1] is not None and runs[-1][-1][1] == it[1]:
            runs[-1].append(it)
        else:
            runs.append([it])
    pieces = {it for t in tasks if len(t) >= least and len({k for _, k in t}) == 1
              and t[0][1] is not None for it in t}
    for r in runs:
        if len(r) >= least and r[0][1] is not None:
            left = sum(it not in pieces for it in r)
            assert left < least, (len(r), left)  # at most a small rest in a mixed task


def _items(lengths: list[tuple[int | None, int]]) -> list[tuple[int, int | None]]:
    """Items ``(index, key)``: runs of ``n`` consecutive items of each ``(key, n)``."""
    keys = [key for key, n in lengths for _ in range(n)]
    return list(enumerate(keys))


@pytest.mark.parametrize("size, lane_size", [(7, 32), (13, 32), (25, 25), (50, 50), (32, 32),
                                             (3, 16)])
def test_the_groups_stay_together(size: int, lane_size: int) -> None:
    # the chapter's study on two workers: 2 cases of 27 scenarios, tasks of 7 by count
    items = _items([(0, 27), (1, 27)])
    tasks = list(lane_chunks(items, lambda it: it[1], size, lane_size, least=16))
    _check(items, tasks, size, lane_size, 16)
    if lane_size >= 27:
        assert [len(t) for t in tasks] == [27, 27]


def test_long_groups_are_cut_in_pieces_that_fill_a_batch() -> None:
    items = _items([(0, 100), (None, 5), (1, 40), (2, 3), (3, 17), (4, 15), (5, 33)])
    tasks = list(lane_chunks(items, lambda it: it[1], 10, 32, least=16))
    _check(items, tasks, 10, 32, 16)
    sizes = {k: [len(t) for t in tasks if t[0][1] == k and len(t) >= 16] for k in range(6)}
    assert sizes[0] == [32, 32, 18, 18]  # 100: 32 at 64 held, then 36 in two halves
    assert sizes[1] == [20, 20]
    assert sizes[3] == [17]
    assert sizes[5] == [17, 16]
    assert not sizes[2] and not sizes[4]  # too few: with the key-None items, by count


@pytest.mark.parametrize("seed", range(40))
def test_random_sequences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lengths = [(None if rng.random() < 0.15 else int(rng.integers(0, 4)),
                int(rng.integers(1, 80))) for _ in range(int(rng.integers(1, 12)))]
    items = _items(lengths)
    size = int(rng.integers(1, 40))
    lane_size = max(size, int(rng.integers(1, 64)))
    least = int(rng.integers(1, 20))
    tasks = list(lane_chunks(items, lambda it: it[1], size, lane_size, least=least))
    if lane_size < least:  # no task could fill a batch: by count, in order
        assert tasks == [items[i:i + size] for i in range(0, len(items), size)]
    else:
        _check(items, tasks, size, lane_size, least)


def test_the_items_are_read_lazily() -> None:
    """A task is handed out before the items after it are read: a study's scenarios are
    generated as the tasks are sent, and memory does not grow with their count."""
    read = [0]

    def gen():
        for i in range(10_000):
            read[0] += 1
            yield (i, i // 40)

    it = lane_chunks(gen(), lambda x: x[1], 8, 32, least=16)
    first = next(it)
    assert [x[1] for x in first] == [0] * 20 and read[0] <= 41
    assert sum(len(t) for t in it) + len(first) == 10_000


def test_a_chosen_size_bounds_a_groups_tasks_and_the_automatic_one_lets_it_fill_a_batch(
        ) -> None:
    assert lane_task_size(7, chosen=True) == 7
    assert lane_task_size(7, chosen=False) == lanes.LANES
    assert lane_task_size(50, chosen=False) == 50


def test_bad_size() -> None:
    with pytest.raises(ValueError, match="size"):
        list(lane_chunks([1, 2], lambda x: x, 0))


# ---------------------------------------------------------------- studies
STUDY = """
[study]
name = "chunks"
vehicle = "two-axle-planar"
{length}
dt = "4 ms"
seeds = {{ count = {seeds}, start = 1 }}
metrics = ["body.accel_rms_m_s2", "axles.front.dlc"]

[grid]
"body.mass" = [7000.0, 8000.0, 9000.0]
speed = ["50 km/h", "70 km/h"]
road_class = ["C"]
"""


def _study(tmp_path: Path, length: str, seeds: int):
    from truckdyn.study.spec import load_study

    f = tmp_path / "s.toml"
    f.write_text(STUDY.format(length=length, seeds=seeds))
    return load_study(f)


def test_a_studys_tasks_keep_each_case_together(tmp_path: Path) -> None:
    """Three cases of 2 speeds x 9 seeds: by count (tasks of 7, the automatic size for 54
    scenarios on two workers) no task held 16 scenarios of one case; now each case is a task."""
    from truckdyn.study.run import _chunks
    from truckdyn.study.worker import lane_key

    spec = _study(tmp_path, 'distance = "100 m"', 9)
    settings = spec.worker_settings()
    scs = list(spec.scenarios())
    tasks = list(_chunks(spec, settings, {}, False, 7, 32))
    assert [len(t.scenarios) for t in tasks] == [18, 18, 18]
    for t in tasks:  # one case each, both speeds (their durations differ) in one batch
        assert len({lane_key(settings, sc) for sc in t.scenarios}) == 1
        assert len({sc["duration"] for sc in t.scenarios}) == 2
    assert [sc["id"] for t in tasks for sc in t.scenarios] == [sc["id"] for sc in scs]
    # the scenarios stored as done are left out; a chosen size bounds every task
    done = {sc["id"]: "ok" for sc in scs[:5]}
    tasks = list(_chunks(spec, settings, done, False, 7, 7))
    assert max(len(t.scenarios) for t in tasks) == 7
    assert sum(len(t.scenarios) for t in tasks) == len(scs) - 5


def test_a_distance_studys_speeds_share_a_batch_with_their_own_bits(tmp_path: Path,
                                                                    monkeypatch) -> None:
    """A study by distance gives each speed its own duration; the lanes run each its own
    (:func:`~truckdyn.solve.simulate.simulate_lanes`), so that the speeds share a batch, and
    every scenario's result is the same as run alone."""
    from truckdyn.study.worker import run_chunk, run_scenario

    # 10 scenarios a speed: neither speed alone fills half a batch; together their steps do
    # (10 x (1080 + 772) >= 16 x 1080: a batch runs every lane for its longest lane's steps)
    seeds = lanes.MIN_LANES // 2 + 2
    spec = _study(tmp_path, 'distance = "60 m"', seeds)
    settings = spec.worker_settings()
    scs = [sc for sc in spec.scenarios() if sc["overrides"]["body.mass"] == 8000.0]
    assert len(scs) == 2 * seeds
    calls = []
    real = lanes.integrate_lanes
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: calls.append(a[5]) or real(*a))
    got = run_chunk(settings, scs)
    assert len(calls) == 1 and len(set(np.asarray(calls[0])[:len(scs)])) == 2
    for sc, r in zip(scs, got, strict=True):
        one = run_scenario(settings, sc)
        assert r["status"] == one["status"] == "ok"
        assert r["metrics"] == one["metrics"]


# ---------------------------------------------------------------- road life
TRAFFIC = """
name = "chunks"
seed = 5
life = {{ years = 1, updates = 1, passes_per_update = {n} }}
road = {{ profile = "C", seed = 9 }}
section = {{ start = "20 m", length = "20 m", grid = "0.25 m" }}
volume = {{ vehicles_per_day = 300 }}

[[vehicles]]
name = "two"
vehicle = "two-axle-planar"
share = 0.7
overloaded = {{ fraction = 0.5, factor = 1.2 }}
speed = {{ distribution = "uniform", min = "60 km/h", max = "85 km/h" }}

[[vehicles]]
name = "quarter"
vehicle = "quarter-truck"
share = 0.3
"""


def _setup(tmp_path: Path, n: int):
    from truckdyn.wear import life
    from truckdyn.wear.traffic import load_traffic

    f = tmp_path / "t.toml"
    f.write_text(TRAFFIC.format(n=n))
    return life.prepare(load_traffic(f))


def test_a_road_lifes_passes_of_one_type_and_payload_share_a_chunk(tmp_path: Path) -> None:
    from truckdyn.wear import life
    from truckdyn.wear.passes import pass_chunks

    setup = _setup(tmp_path, 120)
    plan = life.plan_epoch(setup, 0)
    groups: dict[tuple[int, float], list[str]] = {}
    for p in plan:
        groups.setdefault((p["type"], p["payload"]), []).append(p["id"])
    assert len(groups) == 3 and min(len(g) for g in groups.values()) >= 2 * lanes.MIN_LANES
    chunks = pass_chunks(plan, 8)  # 120 passes on two workers: chunks of 8 by count
    assert sorted(p["id"] for c in chunks for p in c) == sorted(p["id"] for p in plan)
    for c in chunks:
        assert len({(p["type"], p["payload"]) for p in c}) == 1
        assert lanes.MIN_LANES <= len(c) <= lanes.LANES
        ids = [p["id"] for p in c]
        g = groups[(c[0]["type"], c[0]["payload"])]
        assert ids == [i for i in g if i in set(ids)]  # the plan's order within a group
    # a chosen chunk size bounds every chunk
    assert max(len(c) for c in pass_chunks(plan, 8, lanes=False)) == 8


def test_a_road_life_on_two_workers_runs_its_passes_in_lanes(tmp_path: Path,
                                                             monkeypatch) -> None:
    """The default chunks of 120 passes on two workers (8 by count) filled no batch; now every
    pass runs in the lanes, with the results of a run one pass per chunk."""
    from truckdyn.wear import life
    from truckdyn.wear.summarize import summarize

    setup = _setup(tmp_path, 120)

    class TwoWorkers(life.InlineExecutor):
        workers = 2

    calls = []
    real = lanes.integrate_lanes
    monkeypatch.setattr(lanes, "integrate_lanes", lambda *a: calls.append(1) or real(*a))
    life.run_wear(setup, tmp_path / "lanes", executor=TwoWorkers())
    assert len(calls) >= 3
    calls.clear()
    life.run_wear(setup, tmp_path / "one", executor=TwoWorkers(), chunk_size=1)
    assert calls == []
    a, b = summarize(tmp_path / "lanes"), summarize(tmp_path / "one")
    for key in ("esal", "rut_depth_mm", "iri_m_per_km", "fatigue_damage_max"):
        assert np.allclose(a[key], b[key], rtol=1e-12, atol=0.0), key
