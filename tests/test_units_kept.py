"""The conversion factors kept in the cache folder: the same bits as pint, and no pint import.

Oracle: pint's own conversion of the same value (``Quantity(value, unit).to(si)``), which a
multiplicative unit computes as ``value * factor``; the kept table must give exactly that.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from truckdyn import _jitcache, units
from truckdyn.errors import InputError

CASES = [("km/h", "m/s"), ("mm", "m"), ("kN s/m", "N*s/m"), ("kN/mm", "N/m"), ("t", "kg"),
         ("mile/h", "m/s"), ("ft", "m"), ("g_0", "m/s^2"), ("ms", "s"), ("1/km", "1/m"),
         ("cycle/m", "1/m"), ("Hz", "1/s"), ("deg", "rad"), ("lbf", "N"), ("bar", "Pa"),
         ("mm^3", "m^3"), ("kN m^-1", "N/m"), ("µm", "m")]


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    monkeypatch.setattr(_jitcache, "cache_dir", lambda: tmp_path)
    units._kept_factors.cache_clear()
    units._factor.cache_clear()
    yield tmp_path
    units._kept_factors.cache_clear()
    units._factor.cache_clear()


def _pint(value: float, unit: str, si: str) -> float:
    reg = units.ureg()
    return float(reg.Quantity(value, units._unit_of(tuple(units.parse_unit(unit)), "t"))
                 .to(units._si(si)).magnitude)


def test_kept_factors_give_pints_bits(folder: Path) -> None:
    rng = np.random.default_rng(3)
    values = [float(v) for v in rng.standard_normal(20) * 10.0 ** rng.integers(-6, 7, 20)]
    values += [0.0, 1.0, -1.0, 60.0, 1e-300, 1e300]
    for unit, si in CASES:
        for v in values:
            first = units.to_si(f"{v!r} {unit}", si)  # pint's factor, now kept
            assert first == _pint(v, unit, si), (unit, v)
    units._kept_factors.cache_clear()  # as a new process: the table from the file
    kept = units._kept_factors()
    assert len(kept) == len(CASES)
    for unit, si in CASES:
        for v in values:
            assert units.to_si(f"{v!r} {unit}", si) == _pint(v, unit, si), (unit, v)
        assert units.unit_factor(unit, si) == _pint(1.0, unit, si)


def test_offset_units_and_errors_go_through_pint(folder: Path) -> None:
    assert units.to_si("20 degC", "K") == pytest.approx(293.15, abs=1e-12)
    assert units.to_si("20 degC", "K") == pytest.approx(293.15, abs=1e-12)
    assert not any("degC" in k for k in units._kept_factors())
    with pytest.raises(InputError, match="has units of"):
        units.to_si("3 kg", "m")
    with pytest.raises(InputError, match="unknown unit"):
        units.to_si("3 furlongz", "m")
    assert all("kg" not in k and "furlongz" not in k for k in units._kept_factors())


def test_tampered_or_full_table(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    units.to_si("1 km", "m")
    path = folder / units._table_name()
    doc = json.loads(path.read_text())
    doc["km^1.0 -> m"] = -5.0  # not a factor: ignored, pint asked again
    doc["mm^1.0 -> m"] = "0.001"
    doc[""] = float("nan")
    path.write_text(json.dumps(doc))
    units._kept_factors.cache_clear()
    assert units.to_si("2 km", "m") == 2000.0
    assert units.to_si("2 mm", "m") == _pint(2.0, "mm", "m")
    monkeypatch.setattr(units, "MAX_KEPT_FACTORS", 2)
    units._kept_factors.cache_clear()
    path.unlink()
    for u in ("km", "mm", "cm", "ft"):
        units.to_si(f"1 {u}", "m")
    assert len(json.loads(path.read_text())) == 2


def test_a_warm_process_converts_without_pint(tmp_path: Path) -> None:
    env = {**os.environ, "TRUCKDYN_CACHE_DIR": str(tmp_path)}
    code = ("import sys; from truckdyn.units import to_si; "
            "print(repr(to_si('60 km/h', 'm/s')), 'pint' in sys.modules)")
    runs = [subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    assert runs[0] == [repr(60 / 3.6), "True"]  # pint's factor 1000/3600, then kept
    assert runs[1] == [repr(60 / 3.6), "False"]
