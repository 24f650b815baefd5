"""Units at the edges: SI floats inside, quantities like ``"60 km/h"`` or ``"20 mm"`` outside.

All of truckdyn computes in SI (m, kg, s, N, rad). Users may give any quantity as a plain number
(taken as SI: m, m/s, s, N, kg, ...) or as a string ``number [unit]`` converted to the SI unit the
field expects. A unit of the wrong dimension is an :class:`~truckdyn.errors.InputError`.

Quantity strings are read by a small strict grammar of this module, never by an expression
evaluator::

    quantity := number [unit]
    number   := [+-] digits [. digits] [(e|E) [+-] digits]      (finite)
    unit     := ["1" "/"] factor {("*" | "/" | " " | "·") factor}
    factor   := name [("^" | "**") exponent]
    name     := letters (with µ, °, %, digits after the first letter, "_")
    exponent := [+-] up to 2 digits [. up to 3 digits], |exponent| <= 12

so ``"9**9**9 m/s"``, ``"2*3 m"`` or ``"m^(1/2)"`` fail at once; the length of a string is
bounded (:data:`MAX_LENGTH`). Only after the grammar accepted a string are its unit names
looked up in pint's registry (https://pint.readthedocs.io), one name at a time.

pint converts a multiplicative unit by one factor, ``value * factor``. The factors pint gave
are kept in a small JSON table in truckdyn's cache folder (:func:`truckdyn._jitcache.cache_dir`,
named by the pint version and this module's source), so that a later process converts the
same units to the same bits without importing pint and building its registry (a fifth of a
second at every command's start). A unit with an offset (``degC``) is never kept, and a unit
not in the table, a wrong dimension or an unknown name goes through pint as before.
"""

from __future__ import annotations

import hashlib
import math
import numbers
import re
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from truckdyn.errors import InputError

if TYPE_CHECKING:  # pint is imported on the first quantity (a plain number never needs it)
    import pint

#: longest quantity or unit string accepted (characters)
MAX_LENGTH = 64
#: largest magnitude of a unit exponent
MAX_EXPONENT = 12.0
#: most unit factors in one unit expression
MAX_FACTORS = 8
#: most conversion factors kept in the cache folder's table (a bound on its size)
MAX_KEPT_FACTORS = 2048

_UREG: pint.UnitRegistry | None = None

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d{1,3})?")
_NAME = re.compile(r"[A-Za-z_µμΩ°%][A-Za-z_0-9µμΩ°]*")
_EXPONENT = re.compile(r"[+-]?\d{1,2}(?:\.\d{1,3})?")
_NONFINITE = re.compile(r"[+-]?(nan|inf|infinity)\b", re.IGNORECASE)


def ureg() -> pint.UnitRegistry:
    """The package's shared unit registry (created on first use; pint itself is imported then,
    so that commands and scripts that convert no quantity do not pay its import)."""
    global _UREG
    if _UREG is None:
        pint = _import_pint()
        # no cache_folder: pint's cache is a pickle, and truckdyn loads no pickle from disk
        _UREG = pint.UnitRegistry(autoconvert_offset_to_baseunit=True,
                                  on_redefinition="ignore")
        # spatial and temporal frequencies count cycles: 1 cycle/m is 1 1/m here (pint's own
        # cycle is 2 pi radian, which would turn cycles/m into rad/m)
        _UREG.define("cycle = 1 = cyc")
    return _UREG


def _import_pint() -> Any:
    """Import pint without its optional dask support when dask is not loaded yet.

    pint imports ``dask.base`` at its own import when dask is installed (half a second of the
    start of every command that reads a quantity); truckdyn converts plain floats only, never
    dask arrays, so pint is shown no dask then (it is importable as usual afterwards).
    """
    import sys

    if "pint" in sys.modules or "dask" in sys.modules:
        import pint

        return pint
    sys.modules["dask"] = None  # type: ignore[assignment]  # pint then finds no dask
    try:
        import pint
    finally:
        if sys.modules.get("dask", 0) is None:
            del sys.modules["dask"]
    return pint


def _scan_unit(text: str, i: int, what: str) -> tuple[list[tuple[str, float]], int]:
    """Read a unit expression of ``text`` from ``i``: ``([(name, exponent), ...], end)``."""
    factors: list[tuple[str, float]] = []
    n = len(text)
    sign = 1.0
    while i < n and text[i] == " ":
        i += 1
    if text.startswith("1/", i) or text.startswith("1 /", i):
        i = text.index("/", i) + 1
        sign = -1.0
    while True:
        while i < n and text[i] == " ":
            i += 1
        m = _NAME.match(text, i)
        if m is None:
            if i < n and text[i] in "0123456789.*/^+-()":
                raise InputError(f"{what}: expected a unit name at character {i + 1} "
                                 "(no arithmetic between numbers)")
            raise InputError(f"{what}: expected a unit name at character {i + 1}")
        name = m.group(0)
        i = m.end()
        exp = 1.0
        j = i
        while j < n and text[j] == " ":
            j += 1
        op = "^" if text.startswith("^", j) else "**" if text.startswith("**", j) else ""
        if op:
            j += len(op)
            while j < n and text[j] == " ":
                j += 1
            e = _EXPONENT.match(text, j)
            if e is None:
                raise InputError(f"{what}: the exponent after {name!r} must be a small number")
            exp = float(e.group(0))
            if abs(exp) > MAX_EXPONENT:
                raise InputError(f"{what}: exponent {e.group(0)} of {name!r} is larger than "
                                 f"{MAX_EXPONENT:g}")
            i = e.end()
            k = i
            while k < n and text[k] == " ":
                k += 1
            if text.startswith("^", k) or text.startswith("**", k):
                raise InputError(f"{what}: nested powers are not allowed")
        factors.append((name, sign * exp))
        if len(factors) > MAX_FACTORS:
            raise InputError(f"{what}: more than {MAX_FACTORS} unit factors")
        j = i
        while j < n and text[j] == " ":
            j += 1
        if j >= n:
            return factors, j
        c = text[j]
        if c == "/" or c == "*" or c == "·":
            sign = -1.0 if c == "/" else 1.0
            i = j + 1
            continue
        if j > i and _NAME.match(text, j):  # "N m": a space multiplies
            sign = 1.0
            i = j
            continue
        raise InputError(f"{what}: unexpected {c!r} at character {j + 1}")


def parse_quantity(text: str, what: str = "value") -> tuple[float, list[tuple[str, float]]]:
    """Split a quantity string into its number and unit factors by the module's grammar.

    ``parse_quantity("60 km/h") == (60.0, [("km", 1.0), ("h", -1.0)])``. Raises
    :class:`InputError` naming ``what`` for anything else (arithmetic, nested powers, an
    over-long string, ``nan``/``inf``).
    """
    if not isinstance(text, str):
        raise InputError(f"{what}: expected a quantity string, got {text!r}")
    s = text.strip()
    if len(s) > MAX_LENGTH:
        raise InputError(f"{what}: quantity longer than {MAX_LENGTH} characters")
    if not s:
        raise InputError(f"{what}: empty value")
    if _NONFINITE.match(s):
        raise InputError(f"{what}: {text!r} is not a finite number")
    m = _NUMBER.match(s)
    if m is None:
        raise InputError(f"{what}: cannot read quantity {text!r} (expected a number, then "
                         "optionally a unit, e.g. '60 km/h')")
    value = float(m.group(0))
    if not math.isfinite(value):
        raise InputError(f"{what}: {text!r} is not a finite number")
    rest = s[m.end():]
    if not rest.strip():
        return value, []
    try:
        factors, _ = _scan_unit(s, m.end(), what)
    except InputError as exc:
        raise InputError(f"{exc} in {text!r}") from None
    return value, factors


def parse_unit(text: str, what: str = "unit") -> list[tuple[str, float]]:
    """The unit factors of a unit string (``"N*s/m"``, ``"1/m"``, ``"m/s^2"``) by the grammar."""
    s = text.strip()
    if len(s) > MAX_LENGTH:
        raise InputError(f"{what}: unit longer than {MAX_LENGTH} characters")
    if not s:
        return []
    try:
        factors, _ = _scan_unit(s, 0, what)
    except InputError as exc:
        raise InputError(f"{exc} in {text!r}") from None
    return factors


@lru_cache(maxsize=256)
def _unit_of(factors: tuple[tuple[str, float], ...], what: str) -> Any:
    """The pint unit of checked factors, each name looked up in the registry by itself."""
    pint = _import_pint()

    reg = ureg()
    unit = reg.dimensionless
    for name, exp in factors:
        try:
            u = reg.Unit(name)
        except (pint.UndefinedUnitError, AttributeError, ValueError, TypeError):
            raise InputError(f"{what}: unknown unit {name!r}") from None
        except Exception:  # pint raises several kinds on odd names
            raise InputError(f"{what}: unknown unit {name!r}") from None
        unit = unit * u ** (int(exp) if float(exp).is_integer() else exp)
    return unit


@lru_cache(maxsize=64)
def _si(si_unit: str) -> Any:
    """The pint unit of a trusted SI unit name of the code (``"N*s/m"``, ``"m^3"``)."""
    return _unit_of(tuple(parse_unit(si_unit, "SI unit")), "SI unit")


def _factor_key(factors: list[tuple[str, float]], si_unit: str) -> str:
    return " ".join(f"{name}^{exp!r}" for name, exp in factors) + " -> " + si_unit


@lru_cache(maxsize=1)
def _table_name() -> str:
    """The kept table's path in the cache folder: by pint's version and this module's source
    (its registry options and definitions), so a change of either starts a new table."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        pint_version = version("pint")
    except PackageNotFoundError:  # pragma: no cover - pint is a dependency
        pint_version = "unknown"
    h = hashlib.sha256(pint_version.encode())
    h.update(Path(__file__).read_bytes())
    return f"units/factors-{h.hexdigest()[:16]}.json"


@lru_cache(maxsize=1)
def _kept_factors() -> dict[str, float]:
    """The conversion factors kept by earlier processes (only finite positive floats are
    taken from the file; anything else in it is ignored)."""
    from truckdyn._jitcache import stored_json

    doc = stored_json(_table_name())
    if not isinstance(doc, dict):
        return {}
    return {k: v for k, v in doc.items() if isinstance(k, str) and type(v) is float
            and math.isfinite(v) and v > 0.0}


def _keep_factor(key: str, factor: float) -> None:
    from truckdyn._jitcache import store_json

    kept = _kept_factors()
    if len(kept) >= MAX_KEPT_FACTORS or not (math.isfinite(factor) and factor > 0.0):
        return
    kept[key] = factor
    store_json(_table_name(), kept)


def _pint_factor(factors: list[tuple[str, float]], si_unit: str, what: str,
                 text: str) -> tuple[float, bool]:
    """pint's factor from the unit to ``si_unit`` and whether the unit is multiplicative
    (its conversion is ``value * factor``); the errors of a wrong dimension here."""
    pint = _import_pint()

    unit = _unit_of(tuple(factors), what)
    target = _si(si_unit)
    one = ureg().Quantity(1.0, unit)
    try:
        factor = float(one.to(target).magnitude)
    except pint.DimensionalityError:
        raise InputError(f"{what}: {text!r} has units of {one.dimensionality}, expected "
                         f"{si_unit}") from None
    return factor, bool(one._is_multiplicative)


def _convert(value: float, factors: list[tuple[str, float]], si_unit: str, what: str,
             text: str) -> float:
    key = _factor_key(factors, si_unit)
    factor = _kept_factors().get(key)
    if factor is not None:
        out = value * factor  # what pint computes for a multiplicative unit, bit for bit
    else:
        factor, multiplicative = _pint_factor(factors, si_unit, what, text)
        if multiplicative:
            out = value * factor
            _keep_factor(key, factor)
        else:  # an offset unit (degC): pint's whole conversion
            out = float(ureg().Quantity(value, _unit_of(tuple(factors), what))
                        .to(_si(si_unit)).magnitude)
    if not math.isfinite(out):
        raise InputError(f"{what}: {text!r} is out of range")
    return out


@lru_cache(maxsize=512)
def _factor(unit: str, si_unit: str) -> float:
    factors = parse_unit(unit, f"unit '{unit}'")
    try:
        return _convert(1.0, factors, si_unit, f"unit '{unit}'", unit)
    except InputError as exc:
        if "has units of" in str(exc):
            raise InputError(f"unit '{unit}' cannot be converted to '{si_unit}'") from None
        raise


def unit_factor(unit: str, si_unit: str) -> float:
    """Factor that converts a value in ``unit`` to ``si_unit`` (``unit_factor("mm", "m") == 1e-3``).

    An empty ``unit`` means the value is already in ``si_unit``.
    """
    unit = unit.strip()
    if unit == "" or unit == si_unit:
        return 1.0
    return _factor(unit, si_unit)


def _plain_number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, numbers.Real):
        return float(value)
    return None


def to_si(value: Any, si_unit: str, name: str = "value", finite: bool | None = None,
          positive: bool = False, nonnegative: bool = False) -> float:
    """Convert a number (SI) or a string with a unit (``"60 km/h"``) to a float in ``si_unit``.

    Raises :class:`InputError` naming ``name`` when the value cannot be read, has the wrong
    dimension, is ``nan``, is not ``> 0`` (``positive``) or not ``>= 0`` (``nonnegative``).
    Infinity: ``finite=True`` refuses it, ``False`` accepts it also as the string ``"inf"``,
    and the default ``None`` accepts only a float ``inf`` (a TOML ``inf``, e.g. "no blow-off"
    of a damper) and refuses an ``"inf"`` string (options and quantity strings are finite).
    """
    x = _plain_number(value)
    if x is None:
        if not isinstance(value, str):
            raise InputError(f"{name}: expected a number or a quantity in {si_unit}, "
                             f"got {value!r}")
        if finite is False and value.strip().lower() in ("inf", "+inf", "infinity"):
            x = math.inf
        else:
            number, factors = parse_quantity(value, name)
            x = _convert(number, factors, si_unit, name, value) if factors else number
    if math.isnan(x) or (finite and not math.isfinite(x)):
        raise InputError(f"{name}: {value!r} is not a finite number")
    if positive and not x > 0:
        raise InputError(f"{name}: must be positive, got {value!r}")
    if nonnegative and not x >= 0:
        raise InputError(f"{name}: must not be negative, got {value!r}")
    return x


def to_base_units(value: str, name: str = "value") -> float:
    """A quantity string converted to pint's SI base units (``"4 t"`` -> 4000.0 kg)."""
    number, factors = parse_quantity(value, name)
    if not factors:
        return number
    unit = _unit_of(tuple(factors), name)
    return float(ureg().Quantity(number, unit).to_base_units().magnitude)


def is_quantity(value: str) -> bool:
    """Whether ``value`` reads as a quantity string by the grammar (any known unit)."""
    try:
        to_base_units(value)
    except InputError:
        return False
    return True


def parse_list(text: str, si_unit: str, name: str = "value", positive: bool = False,
               nonnegative: bool = False) -> list[float]:
    """Parse a comma-separated list of quantities (``"5mm,10mm"`` or ``"1,1.5,2"``) to SI floats
    (plain numbers in ``si_unit``, like everywhere)."""
    if len(text) > 64 * MAX_LENGTH:
        raise InputError(f"{name}: list longer than {64 * MAX_LENGTH} characters")
    items = [t for t in (s.strip() for s in text.split(",")) if t]
    if not items:
        raise InputError(f"{name}: empty list")
    return [to_si(t, si_unit, name, positive=positive, nonnegative=nonnegative) for t in items]


def format_unit(factors: list[tuple[str, float]]) -> str:
    """A unit string of the grammar from ``(name, exponent)`` factors: ``m^2/s^4``."""
    def one(name: str, e: float) -> str:
        e = abs(e)
        txt = f"{e:g}"
        return name if e == 1 else f"{name}^{txt}"

    num = [one(n, e) for n, e in factors if e > 0]
    den = [one(n, e) for n, e in factors if e < 0]
    s = "*".join(num) if num else "1"
    return s + "".join(f"/{d}" for d in den)


def power_unit(unit: str, power: float) -> str:
    """``unit`` raised to ``power`` as a flat unit string (``power_unit("m/s^2", 2)`` is
    ``"m^2/s^4"``): the grammar has no parentheses."""
    return format_unit([(n, e * power) for n, e in parse_unit(unit)])


def plain(si_unit: str) -> str:
    """The sentence of the plain-number rule for an option's ``--help``."""
    return f"A plain number is in {si_unit}."


__all__ = [
    "MAX_LENGTH",
    "format_unit",
    "is_quantity",
    "parse_list",
    "parse_quantity",
    "parse_unit",
    "plain",
    "power_unit",
    "to_base_units",
    "to_si",
    "unit_factor",
    "ureg",
]
