"""The JSON documents truckdyn keeps in its cache folder: bounded, atomic, and only shortcuts.

Oracles: a fresh solve of the same model (a kept or a tampered equilibrium gives the same
static state), the count of documents left (bounded), a fresh finite-difference Jacobian.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from truckdyn import _jitcache


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(_jitcache, "cache_dir", lambda: tmp_path)
    return tmp_path


def test_store_keeps_the_newest_documents(folder: Path) -> None:
    for i in range(10):
        _jitcache.store_json(f"things/{i}.json", {"i": i}, keep=3)
        os.utime(folder / "things" / f"{i}.json", ns=(i * 10**9, i * 10**9))
    left = sorted(p.name for p in (folder / "things").iterdir())
    assert left == ["7.json", "8.json", "9.json"]
    assert _jitcache.stored_json("things/9.json") == {"i": 9}
    assert _jitcache.stored_json("things/0.json") is None
    (folder / "things" / "bad.json").write_text("{not json")
    assert _jitcache.stored_json("things/bad.json") is None


def test_kept_equilibrium_is_checked_before_use(folder: Path) -> None:
    from truckdyn.vehicle import load_vehicle

    fresh = load_vehicle("three-axle-balanced-planar")  # solved, and kept in the folder
    docs = list((folder / "equilibria").glob("*.json"))
    assert len(docs) == 1
    again = load_vehicle("three-axle-balanced-planar")  # from the kept document
    np.testing.assert_array_equal(again.q_static, fresh.q_static)
    np.testing.assert_array_equal(again.s_static, fresh.s_static)
    doc = json.loads(docs[0].read_text())
    doc["q"] = [x + 0.01 for x in doc["q"]]  # 1 cm off: does not balance the weight
    docs[0].write_text(json.dumps(doc))
    tampered = load_vehicle("three-axle-balanced-planar")
    np.testing.assert_allclose(tampered.q_static, fresh.q_static, rtol=1e-9, atol=1e-12)


def test_kept_jacobian_equals_a_fresh_one(folder: Path) -> None:
    from truckdyn.solve.stability import _jacobian, jacobian
    from truckdyn.vehicle import load_vehicle

    m = load_vehicle("two-axle-planar")
    a = jacobian(m)
    assert len(list((folder / "jacobians").glob("*.json"))) == 1
    np.testing.assert_array_equal(jacobian(m), a)
    np.testing.assert_array_equal(_jacobian(m, 1e-7), a)
    m2 = load_vehicle("two-axle-planar-unladen")  # another model: another document
    jacobian(m2)
    assert len(list((folder / "jacobians").glob("*.json"))) == 2


def test_equilibrium_key_sees_every_digit_of_a_table() -> None:
    """Two components whose tables differ in the 12th digit have different keys (a numpy repr
    would round them to the same text), and equal ones the same key."""
    from dataclasses import dataclass
    from types import SimpleNamespace

    from truckdyn.vehicle.model import _equilibrium_key

    @dataclass(frozen=True)
    class Table:
        v: np.ndarray
        gain: float

    def key(table: np.ndarray) -> str:
        model = SimpleNamespace(elements=[SimpleNamespace(component=Table(table, 2.0))])
        return _equilibrium_key(model, np.eye(2), np.ones(2), [], 1e-9)

    a = np.linspace(0.0, 1.0, 2000)
    b = a.copy()
    b[1234] += 1e-12
    assert repr(Table(a, 2.0)) == repr(Table(b, 2.0))
    assert key(a) != key(b)
    assert key(a) == key(a.copy())


_CACHED_MODULE = """
from numba import njit


@njit(cache=True)
def one_more(x):
    return x + 1.0


one_more(1.0)
"""


def _compile_in_child(pkg: Path, env_cache: Path | None) -> str:
    """Compile a cached numba function of ``pkg/cached_mod.py`` in a fresh process (with
    ``NUMBA_CACHE_DIR`` = ``env_cache`` if given); the folder ``numba_cache_path`` names."""
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    if env_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(env_cache)
    code = (f"import sys; sys.path.insert(0, {str(pkg)!r}); import cached_mod; "
            "from truckdyn import _jitcache; "
            "print(_jitcache.numba_cache_path(cached_mod.__file__))")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300, check=True)
    return done.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("user_dir", [False, True])
def test_stale_kernels_are_dropped_where_numba_keeps_them(tmp_path: Path, user_dir: bool) -> None:
    # oracle: the folder numba itself wrote the compiled function's index to, in a fresh
    # process, beside the source or in NUMBA_CACHE_DIR
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "cached_mod.py").write_text(_CACHED_MODULE)
    env_cache = tmp_path / "numba-cache" if user_dir else None
    named = Path(_compile_in_child(pkg, env_cache))
    written = {p.parent for p in tmp_path.rglob("cached_mod.*.nbi")}
    assert written == {named}
    assert (named.parent == env_cache) if user_dir else (named == pkg / "__pycache__")
    # a stamp of other dependencies: refresh drops the compiled function, stamps anew
    from numba.core import config

    saved = config.CACHE_DIR
    try:
        config.CACHE_DIR = str(env_cache) if user_dir else ""
        (named / "cached_mod.deps-stamp").write_text("another build")
        _jitcache.refresh(str(pkg / "cached_mod.py"))
        assert not list(named.glob("cached_mod.*.nb[ic]"))
        assert (named / "cached_mod.deps-stamp").read_text() == _jitcache.digest()
        # the same stamp again: nothing is dropped
        (named / "cached_mod.x.nbi").write_text("")
        _jitcache.refresh(str(pkg / "cached_mod.py"))
        assert (named / "cached_mod.x.nbi").exists()
    finally:
        config.CACHE_DIR = saved
