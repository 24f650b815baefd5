"""Running studies with real processes: resume, failures, kills, executors, the CLI contract.

Oracles: a direct ``simulate`` + metrics call for the same inputs (the study pipeline must give
the same numbers), the results of another executor (local pool with 1 or 2 workers, Dask
LocalCluster: bit-identical), the scenario count (nothing lost, nothing twice) after killing the
client or a worker with SIGKILL, and the time histories saved (their metrics recomputed).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

from truckdyn.cli import main
from truckdyn.errors import InputError
from truckdyn.study import Store, load_study, run_study
from truckdyn.study.executors import DaskExecutor, LocalExecutor

ROOT = Path(__file__).resolve().parents[1]
RESULT_COLUMNS_IGNORED = ("elapsed_s", "worker", "finished_at")


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


TINY = """
[study]
name = "tiny"
vehicle = "quarter-truck"
duration = "2 s"
dt = "4 ms"
seeds = [1, 2]
metrics = ["body.*", "axles.*.dlc", "axles.*.static_load_N", "ride.cg.aw_m_s2"]

[grid]
speed = ["40 km/h", "70 km/h"]
road_class = ["C", "D"]
"body.mass" = [3500.0, 4500.0]
"""

# enough runs (160, some 50 ms each) that a kill lands in the middle of the study
SLOW = """
[study]
name = "slow"
vehicle = "two-axle-planar"
duration = "60 s"
dt = "4 ms"
seeds = { count = 40, start = 1 }
chunk_size = 2

[grid]
speed = ["50 km/h", "80 km/h"]
road_class = ["C", "D"]
"""


def results(store: Path) -> pd.DataFrame:
    df = Store(store).read()
    keep = [c for c in df.columns if c not in RESULT_COLUMNS_IGNORED]
    return df[keep].sort_values("scenario_id").reset_index(drop=True)


def test_run_resume_and_failed_scenarios(tmp_path: Path) -> None:
    text = TINY.replace('"body.mass" = [3500.0, 4500.0]', "") + """
        [samples]
        n = 3
        method = "random"
        [samples.params]
        "body.mass" = { dist = "choice", values = [3500.0, 4500.0, -1.0] }
        """
    spec = load_study(write(tmp_path, text))
    n = spec.count()
    store = tmp_path / "store"
    s1 = run_study(spec, store, executor=LocalExecutor(2))
    df = Store(store).read()
    assert len(df) == n and df["scenario_id"].is_unique
    bad = df[df["param.body.mass"] == -1.0]
    good = df[df["param.body.mass"] != -1.0]
    assert (bad["status"] == "failed").all() and (good["status"] == "ok").all()
    assert s1.done == len(good) and s1.failed == len(bad) and s1.skipped == 0
    assert len(bad) and bad["error"].str.contains("body.mass").all()
    assert bad["body.accel_rms_m_s2"].isna().all()
    # the static load of every successful row: (m_body + m_axle) g
    assert np.allclose(good["axles.front.static_load_N"],
                       (good["param.body.mass"] + 500.0) * 9.81, rtol=1e-12)
    # the same command again skips everything; --retry-failed runs the failures only
    s2 = run_study(spec, store, executor=LocalExecutor(2))
    assert (s2.done, s2.failed, s2.skipped) == (0, 0, n)
    s3 = run_study(spec, store, executor=LocalExecutor(1), retry_failed=True)
    assert (s3.done, s3.failed, s3.skipped) == (0, len(bad), len(good))
    assert len(Store(store).read()) == n
    assert "skipped" in s3.text() and "failure x" in s3.text()


def test_a_row_equals_a_direct_simulation(tmp_path: Path) -> None:
    from truckdyn.road.generate import generate_profile
    from truckdyn.solve.simulate import simulate
    from truckdyn.study.spec import road_length
    from truckdyn.study.vehicles import build_model
    from truckdyn.study.worker import flatten_metrics

    spec = load_study(write(tmp_path, TINY))
    run_study(spec, tmp_path / "store", executor=LocalExecutor(2))
    df = Store(tmp_path / "store").read().set_index("scenario_id")
    sc = list(spec.scenarios())[-3]
    model = build_model(spec.vehicles[sc["vehicle"]], sc["overrides"])
    prof = generate_profile(road_class=sc["road_class"], seed=sc["seed"],
                            length=road_length(sc["speed"] * 2.0,
                                               [c.offset for c in model.contacts], 0.05))
    ds = simulate(model, prof, sc["speed"], duration=2.0, dt=4e-3, check_dt=False,
                  seed=sc["seed"])
    want = flatten_metrics(ds, spec.metrics)
    got = df.loc[sc["id"]]
    for k, v in want.items():
        assert got[k] == v, k
    assert got["param.body.mass"] == sc["overrides"]["body.mass"]


def test_local_pools_and_dask_give_identical_results(tmp_path: Path) -> None:
    spec = load_study(write(tmp_path, TINY))
    run_study(spec, tmp_path / "one", executor=LocalExecutor(1), chunk_size=1)
    run_study(spec, tmp_path / "two", executor=LocalExecutor(2), chunk_size=3)
    s = run_study(spec, tmp_path / "dask", executor=DaskExecutor(workers=2))
    assert s.done == spec.count() and "dask" in s.executor
    ref = results(tmp_path / "one")
    assert len(ref) == spec.count() and (ref["status"] == "ok").all()
    for other in ("two", "dask"):
        pd.testing.assert_frame_equal(ref, results(tmp_path / other), check_exact=True)


def test_dask_settings_are_one_future_keyed_by_their_content() -> None:
    """The settings go to the workers as one future whose key is their content: a dict given
    to ``client.scatter`` would be scattered value by value under its own keys ("dt", ...), so
    that a second run on the same client read the first one's values (a wear run's second
    epoch computed on the first one's road, about one run in four) or hung on a released key."""
    from truckdyn.study.executors import scatter_settings

    ex = DaskExecutor(workers=1)
    ex.start()
    try:
        assert ex.client is not None
        a = scatter_settings(ex.client, {"dt": 0.004, "grid": [1.0, 2.0]})
        b = scatter_settings(ex.client, {"dt": 0.002, "grid": [1.0, 2.0]})
        assert a.key != b.key
        assert scatter_settings(ex.client, {"dt": 0.004, "grid": [1.0, 2.0]}).key == a.key
        assert ex.client.submit(lambda s: s["dt"], a, pure=False).result() == 0.004
        assert ex.client.submit(lambda s: s["dt"], b, pure=False).result() == 0.002
    finally:
        ex.close()


def test_two_local_clusters_at_once_take_no_fixed_port() -> None:
    """A scheduler starts its HTTP server even with the dashboard off, on port 8787 unless told
    otherwise: a second study or road life on the same machine then warned that the port was
    taken. Each local cluster now takes a free loopback port."""
    import warnings

    a, b = DaskExecutor(workers=1), DaskExecutor(workers=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        a.start()
        try:
            b.start()
            try:
                ports = [ex.cluster.scheduler.http_server.port for ex in (a, b)]
            finally:
                b.close()
        finally:
            a.close()
    assert not [w for w in caught if "already in use" in str(w.message)]
    assert ports[0] != ports[1]


def test_time_histories_are_kept_per_scenario(tmp_path: Path) -> None:
    import xarray as xr

    from truckdyn.study.worker import flatten_metrics

    text = TINY.replace('seeds = [1, 2]', 'seeds = [1]\nkeep_time_histories = true')
    text = text.replace('road_class = ["C", "D"]', 'road_class = ["C"]').replace(
        '"body.mass" = [3500.0, 4500.0]', "")
    spec = load_study(write(tmp_path, text))
    run_study(spec, tmp_path / "store", executor=LocalExecutor(1))
    df = Store(tmp_path / "store").read()
    assert len(df) == 2
    for r in df.itertuples():
        path = tmp_path / "store" / r.history
        assert path.name == f"{r.scenario_id}.nc"
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            assert ds.attrs["study_scenario_id"] == r.scenario_id
            again = flatten_metrics(ds.load(), spec.metrics)
        for k, v in again.items():
            assert v == pytest.approx(df.loc[r.Index, k], rel=1e-12), k


def poisoned_chunk(settings: dict, scenarios: list[dict]) -> list[dict]:
    """A task function for the pool: a 'poison' scenario kills its worker process."""
    out = []
    for sc in scenarios:
        if sc.get("poison"):
            os._exit(7)
        time.sleep(0.01)
        out.append({"id": sc["id"], "status": "ok", "pid": os.getpid()})
    return out


def test_a_scenario_that_kills_its_worker_fails_alone_and_the_rest_runs() -> None:
    from truckdyn.study.executors import Task, WorkerLost

    scen = [{"id": f"s{i}", "poison": i == 7} for i in range(20)]
    ex = LocalExecutor(2)
    ex.start()
    try:
        got = list(ex.map_unordered({}, (Task(scen[i:i + 4]) for i in range(0, 20, 4)),
                                    fn=poisoned_chunk))
    finally:
        ex.close()
    ok = [r["id"] for _, res in got if not isinstance(res, BaseException) for r in res]
    lost = [(t.scenarios[0]["id"], res) for t, res in got if isinstance(res, BaseException)]
    assert sorted(ok) == sorted(f"s{i}" for i in range(20) if i != 7)  # each once
    assert len(lost) == 1 and lost[0][0] == "s7" and isinstance(lost[0][1], WorkerLost)
    assert "3 times" in str(lost[0][1])
    assert ex.restarts == 3


# ------------------------------------------------------------------------ real processes
def _cli(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "truckdyn", *args], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_for(cond, proc: subprocess.Popen[str], timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the study ended before the kill: {out}\n{err}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail("timed out waiting for the study to start")
        time.sleep(0.05)


def _parts(store: Path) -> int:
    d = store / "results"
    return len(list(d.glob("part-*.parquet"))) if d.is_dir() else 0


def test_killing_the_client_loses_nothing_and_the_rerun_completes(tmp_path: Path) -> None:
    study = write(tmp_path, SLOW)
    store = tmp_path / "store"
    total = load_study(study).count()
    proc = _cli("study", "run", str(study), "--store", str(store), "--workers", "2")
    _wait_for(lambda: _parts(store) >= 3, proc)
    workers = psutil.Process(proc.pid).children(recursive=True)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    first = Store(store).read()  # readable right after the kill
    assert 0 < len(first) < total and first["scenario_id"].is_unique
    assert (first["status"] == "ok").all()
    deadline = time.monotonic() + 10
    while any(w.is_running() and w.status() != psutil.STATUS_ZOMBIE for w in workers):
        assert time.monotonic() < deadline, "orphan worker processes outlived the client"
        time.sleep(0.1)
    r = subprocess.run([sys.executable, "-m", "truckdyn", "study", "run", str(study),
                        "--store", str(store), "--workers", "2"], cwd=ROOT, text=True,
                       capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"skipped  {len(first):8d}" in r.stdout
    raw = Store(store)._read_all()  # every part, before any dedupe
    assert len(raw) == total and raw["scenario_id"].is_unique
    ids = {sc["id"] for sc in load_study(study).scenarios()}
    assert set(raw["scenario_id"]) == ids and (raw["status"] == "ok").all()


def test_killing_a_worker_the_study_goes_on(tmp_path: Path) -> None:
    study = write(tmp_path, SLOW)
    store = tmp_path / "store"
    total = load_study(study).count()
    proc = _cli("study", "run", str(study), "--store", str(store), "--workers", "2",
                "--progress")
    client = psutil.Process(proc.pid)

    def workers() -> list[psutil.Process]:
        return [p for p in client.children(recursive=True) if p.ppid() != proc.pid]

    _wait_for(lambda: _parts(store) >= 2 and len(workers()) == 2, proc)
    victim = workers()[0]
    victim.kill()
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    df = Store(store).read()
    assert len(df) == total and (df["status"] == "ok").all()
    assert f"done     {total:8d}" in out
    assert df["worker"].nunique() > 2  # the pool was restarted with new processes
    assert "the local pool was restarted 1 time" in out
    assert "ETA" in err and "/s" in err  # the progress lines (stderr is not a terminal)


def test_cli_errors_before_any_work_exit_2(tmp_path: Path, capsys) -> None:
    def run(*args: str) -> tuple[int, str]:
        try:
            main(list(args))
            code = 0
        except SystemExit as exc:
            code = int(exc.code or 0)
        return code, capsys.readouterr().err

    bad_path = write(tmp_path, TINY.replace('"body.mass"', '"body.masss"'), "bad.toml")
    code, err = run("study", "run", str(bad_path), "--store", str(tmp_path / "a"))
    assert code == 2 and "no key 'masss' at body" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a").exists()
    empty = write(tmp_path, TINY.split("[grid]")[0] + "[grid]\n", "empty.toml")
    code, err = run("study", "run", str(empty), "--store", str(tmp_path / "a"))
    assert code == 2 and "[grid] is empty" in err
    # a store made by another study
    other = Store(tmp_path / "theirs")
    other.write_manifest(load_study(write(tmp_path, TINY.replace('"tiny"', '"other"'), "o.toml")))
    code, err = run("study", "run", str(write(tmp_path, TINY)), "--store", str(other.root))
    assert code == 2 and "made by study 'other', not 'tiny'" in err
    assert not other.results.exists()
    code, err = run("study", "run", str(write(tmp_path, TINY)), "--store", str(tmp_path / "b"),
                    "--scheduler", "not a url")
    assert code == 2 and "expected tcp://HOST:PORT" in err
    code, err = run("study", "summarize", str(tmp_path / "nothing"))
    assert code == 2 and "not a study store" in err


def test_unreachable_scheduler_fails_fast_with_exit_2(tmp_path: Path) -> None:
    import socket

    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "truckdyn", "study", "run",
                        str(write(tmp_path, TINY)), "--store", str(tmp_path / "s"),
                        "--scheduler", f"tcp://127.0.0.1:{port}"], cwd=ROOT, text=True,
                       capture_output=True, timeout=60)
    assert r.returncode == 2
    assert "cannot connect" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert time.monotonic() - t0 < 30
    assert not (tmp_path / "s").exists()  # nothing was started or written


def test_run_api_refuses_a_locked_store(tmp_path: Path) -> None:
    spec = load_study(write(tmp_path, TINY))
    st = Store(tmp_path / "s")
    st.lock()
    try:
        with pytest.raises(InputError, match="in use"):
            run_study(spec, tmp_path / "s", executor=LocalExecutor(1))
    finally:
        st.unlock()


SOFT = """
[study]
name = "soft dampers"
vehicle = "two-axle-planar"
road_class = "C"
duration = "3 s"
dt = "{dt}"
metrics = ["body.accel_rms_m_s2", "axles.*.dlc"]

[grid]
speed = ["60 km/h"]
"axles[rear].suspension.damper.Cc" = [12000.0, 3000.0]
"""


def test_auto_step_per_scenario(tmp_path: Path) -> None:
    # a rear damper soft in compression (Cc 3000, Ce 42000) relaxes in 0.2 ms there: at 4 ms it
    # is refused (a failed row naming the element); with dt = "auto" each scenario takes its own
    # stable step and equals a direct simulate at that step
    from truckdyn.solve.simulate import simulate
    from truckdyn.solve.stability import stable_step
    from truckdyn.study.vehicles import build_model
    from truckdyn.study.worker import flatten_metrics, get_road

    fixed = load_study(write(tmp_path, SOFT.format(dt="4 ms"), "fixed.toml"))
    auto = load_study(write(tmp_path, SOFT.format(dt="auto"), "auto.toml"))
    assert auto.dt_auto and not fixed.dt_auto and auto.fingerprint != fixed.fingerprint
    run_study(fixed, tmp_path / "fixed", executor=LocalExecutor(1))
    df = Store(tmp_path / "fixed").read().set_index("param.axles[rear].suspension.damper.Cc")
    assert df.loc[12000.0, "status"] == "ok" and df.loc[3000.0, "status"] == "failed"
    assert "element rear.damper0" in df.loc[3000.0, "error"]
    s = run_study(auto, tmp_path / "auto", executor=LocalExecutor(1))
    assert (s.done, s.failed) == (2, 0)
    got = Store(tmp_path / "auto").read().set_index("param.axles[rear].suspension.damper.Cc")
    assert got.loc[12000.0, "body.accel_rms_m_s2"] == df.loc[12000.0, "body.accel_rms_m_s2"]
    info = auto.vehicles["two-axle-planar"]
    model = build_model(info.payload(), {"axles[rear].suspension.damper.Cc": 3000.0})
    dt = stable_step(model, 4e-3, 4e-3)
    assert dt < 1e-3
    sc = next(c for c in auto.scenarios() if c["overrides"]["axles[rear].suspension.damper.Cc"]
              == 3000.0)
    road = get_road(auto.worker_settings(), sc, model)
    ds = simulate(model, road, sc["speed"], duration=3.0, dt=dt, output_dt=4e-3,
                  check_dt=False, seed=int(sc["seed"]))
    want = flatten_metrics(ds, auto.metrics)
    assert got.loc[3000.0, "body.accel_rms_m_s2"] == want["body.accel_rms_m_s2"]
    # every row records the step it used
    assert got.loc[3000.0, "dt_s"] == dt and got.loc[12000.0, "dt_s"] == 4e-3
    assert df.loc[12000.0, "dt_s"] == 4e-3 and np.isnan(df.loc[3000.0, "dt_s"])


EXPONENTIAL = """
[study]
name = "exponential"
vehicle = "three-axle-balanced-planar"
road_class = "C"
duration = "3 s"
dt = "8 ms"
scheme = "exponential"
seeds = [1]
metrics = ["body.*", "axles.*.dlc"]

[grid]
speed = ["50 km/h", "80 km/h"]
"""


def test_study_with_the_exponential_scheme(tmp_path: Path) -> None:
    """``study.scheme = "exponential"`` runs the balanced tandem at 8 ms, which RK4 refuses
    (checked before any work), and each row equals a direct simulate with that scheme; the
    scheme is part of the study's fingerprint only when it is not RK4 (older stores hold)."""
    from truckdyn.solve.simulate import simulate
    from truckdyn.study.vehicles import build_model
    from truckdyn.study.worker import flatten_metrics, get_road

    spec = load_study(write(tmp_path, EXPONENTIAL))
    assert spec.scheme == "exponential" and spec.settings()["scheme"] == "exponential"
    with pytest.raises(InputError, match=r"beta_tandem|damper"):
        load_study(write(tmp_path, EXPONENTIAL.replace('scheme = "exponential"\n', ""),
                         "rk4.toml"))
    assert "scheme" not in load_study(write(tmp_path, TINY, "tiny.toml")).settings()
    with pytest.raises(InputError, match=r"study\.scheme"):
        load_study(write(tmp_path, EXPONENTIAL.replace('"exponential"', '"implicit"'),
                         "bad.toml"))
    s = run_study(spec, tmp_path / "store", executor=LocalExecutor(1))
    assert (s.done, s.failed) == (2, 0)
    df = Store(tmp_path / "store").read().set_index("scenario_id")
    sc = list(spec.scenarios())[1]
    model = build_model(spec.vehicles[sc["vehicle"]].payload(), sc["overrides"])
    road = get_road(spec.worker_settings(), sc, model)
    ds = simulate(model, road, sc["speed"], duration=3.0, dt=8e-3, check_dt=False,
                  seed=sc["seed"], scheme="exponential")
    # to 1e-9, not bit for bit: in one full CI run the worker's row and this process's run
    # differed by 1e-12 relative (not reproduced here: the test alone, with its file or after
    # the whole suite before it gives the same bits; the RK4 rows above are compared exactly)
    for k, v in flatten_metrics(ds, spec.metrics).items():
        assert df.loc[sc["id"], k] == pytest.approx(v, rel=1e-9), k
    assert df.loc[sc["id"], "dt_s"] == 8e-3
    # dt = "auto": the step follows the record, 4 ms by default (ride metrics allowed), up
    # to 8 ms with an 8 ms study.output_dt (ride metrics then refused)
    auto = EXPONENTIAL.replace('dt = "8 ms"', 'dt = "auto"')
    assert load_study(write(tmp_path, auto, "auto.toml")).dt == 4e-3
    ride = auto.replace('metrics = ["body.*", "axles.*.dlc"]', 'metrics = ["ride.cg.aw_m_s2"]')
    load_study(write(tmp_path, ride, "ride.toml"))
    eight = auto.replace('dt = "auto"', 'dt = "auto"\noutput_dt = "8 ms"')
    assert load_study(write(tmp_path, eight, "eight.toml")).dt == 8e-3
    with pytest.raises(InputError, match=r"ride metrics need a finer study\.output_dt"):
        load_study(write(tmp_path, ride.replace('dt = "auto"',
                                                'dt = "auto"\noutput_dt = "8 ms"'), "ride8.toml"))


def test_a_changed_fixed_input_is_another_study(tmp_path: Path, capsys) -> None:
    """The fixed vehicle, speed or class and the [samples] design are not in the fingerprint
    (older stores hold), so an edit of them made new scenarios beside the old rows and the
    summary averaged both (three trucks in one table). Now the store refuses it; and a store
    that already mixes them (made before they were recorded) has its tables split by the input
    with a warning."""
    import json

    from truckdyn.study import summarize

    base = TINY.replace('speed = ["40 km/h", "70 km/h"]\n', "").replace(
        'vehicle = "quarter-truck"', 'vehicle = "quarter-truck"\nspeed = "40 km/h"')
    store = tmp_path / "store"
    run_study(load_study(write(tmp_path, base)), store, executor=LocalExecutor(1))
    other = base.replace('speed = "40 km/h"', 'speed = "70 km/h"')
    with pytest.raises(InputError, match=r"other values of the fixed inputs \(speed\)"):
        run_study(load_study(write(tmp_path, other, "b.toml")), store,
                  executor=LocalExecutor(1))
    sampled = TINY.replace('"body.mass" = [3500.0, 4500.0]', "") + """
        [samples]
        n = 2
        method = "random"
        [samples.params]
        "body.mass" = { dist = "uniform", low = 3500.0, high = 4500.0 }
        """
    s_store = tmp_path / "sampled"
    run_study(load_study(write(tmp_path, sampled, "c.toml")), s_store, executor=LocalExecutor(1))
    with pytest.raises(InputError, match=r"other values of the \[samples\] design \(n\)"):
        run_study(load_study(write(tmp_path, sampled.replace("n = 2", "n = 3"), "d.toml")),
                  s_store, executor=LocalExecutor(1))
    # a store of the older kind: its manifest does not hold the fixed inputs
    man = json.loads((store / "study.json").read_text())
    del man["fixed"]
    (store / "study.json").write_text(json.dumps(man))
    run_study(load_study(write(tmp_path, other, "b.toml")), store, executor=LocalExecutor(1))
    capsys.readouterr()
    summary, ok = summarize.summarize_store(store)
    assert "speed" in summary.inputs and len(ok) == 2 * load_study(write(tmp_path, base)).count()
    assert "the rows differ in speed" in capsys.readouterr().err


def test_a_store_from_before_a_change_of_results_is_not_resumed(tmp_path: Path) -> None:
    """The semi-active hybrid law changed its results (results version 2): a store made
    before, of a study with such a controller, is refused instead of mixing old and new rows;
    a study without one is resumed as before."""
    import json
    import tomllib

    import tomli_w

    qt = Path(__file__).resolve().parents[1] / "src/truckdyn/vehicle/builtin/quarter-truck.toml"
    d = tomllib.loads(qt.read_text())
    veh = tmp_path / "semi_vehicle.toml"
    d["control"] = [{"law": "hybrid", "alpha": 0.5, "gain": 3e4, "dampers": ["front"],
                     "limits": {"c_min": 1.5e3, "c_max": 4e4}}]
    veh.write_text(tomli_w.dumps(d))
    text = TINY.replace('vehicle = "quarter-truck"', f'vehicle = "{veh.as_posix()}"')
    for name, t in (("semi", text), ("plain", TINY)):
        store = tmp_path / name
        spec = load_study(write(tmp_path, t, f"{name}.toml"))
        run_study(spec, store, executor=LocalExecutor(1))
        man = json.loads((store / "study.json").read_text())
        assert man["results_version"] == 2
        del man["results_version"]  # as a store made before the change
        (store / "study.json").write_text(json.dumps(man))
        if name == "semi":
            with pytest.raises(InputError, match="before the semi-active hybrid law"):
                run_study(spec, store, executor=LocalExecutor(1))
        else:
            s = run_study(spec, store, executor=LocalExecutor(1))
            assert s.skipped == spec.count() and s.done == 0
