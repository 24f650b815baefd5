"""The component registry: every force-element model, in one place.

Each model module (``dampers.py``, ``springs.py``, ``tires.py``, ``air_spring.py``, ...) ends with
one :func:`register` call per model. The registration is everything the rest of truckdyn knows
about a model:

* its **family** (``"damper"``, ``"spring"``, ``"tire"``) and its **name in files**
  (``model = "besinger"``);
* its **parameters** (:class:`Param`): name, SI unit, meaning; defaults are the dataclass's
  own field defaults, so they are written once;
* the **named slots** of its packed row (:meth:`ModelSpec.slot`: no magic indices outside the
  model's own module);
* its compiled **kernel** (one signature for all: ``kernel(p, e, x, v, s, o, ds) -> F``),
  dispatched by the generated :mod:`truckdyn.components.dispatch`, and, where the kernel
  iterates, its form for the lanes of a batch (``lanes``: the same arithmetic across lanes);
* examples and a sampler of operating points, with which the test suite checks every registered
  model automatically (kernel against reference, linearisation against finite differences,
  time constant against the explicit integrator's stability, round trip through a file).

The component class provides the rest of the contract (:class:`~truckdyn.components.base.
ForceElement`): ``force``/``state_rate`` references, ``initial_state``, ``packed``,
``time_constant(v_max)``, ``linearize``, ``is_linear``. Adding a model is one module with its
classes and kernels plus its :func:`register` calls; :data:`MODEL_MODULES` lists the modules the
registry imports (every module of this package that registers models).

:func:`parse_component` is the one unit-aware parser of component tables in vehicle files, fit
results and rig inputs; its errors name the place: ``axles[0].suspension.damper.Cc: ...``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, Literal

import numpy as np

from truckdyn.errors import InputError
from truckdyn.units import to_si

#: modules that register models (imported, in this order, on first use of the registry)
MODEL_MODULES = (
    "truckdyn.components.dampers",
    "truckdyn.components.springs",
    "truckdyn.components.air_spring",
    "truckdyn.components.tires",
    "truckdyn.components.linearized",
    "truckdyn.components.controlled",
)

#: the families and what they are
FAMILIES = {
    "damper": "shock absorbers (force from the deflection rate, possibly with memory)",
    "spring": "suspension springs: steel, leaf, air, stops (force from the deflection)",
    "tire": "tyre vertical force at the road contact",
    "internal": "elements truckdyn builds itself (linear equivalents); not written in files",
    "controlled": "commanded by a controller ([[control]]): semi-active dampers, actuators; "
                  "accepted as a suspension's damper",
}


@dataclass(frozen=True)
class Param:
    """One parameter of a model as written in files.

    ``unit`` is the SI unit the value is converted to (``""`` dimensionless); it may name another
    parameter in braces (``"m**-{n}"``), which is then read first. ``type`` is ``"quantity"``
    (a number or a string with a unit), ``"list"`` (a list of quantities) or ``"choice"`` (one of
    ``choices``).
    """

    name: str
    unit: str = ""
    doc: str = ""
    type: Literal["quantity", "list", "choice"] = "quantity"
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class ModelSpec:
    """A registered model (see the module docstring)."""

    family: str
    name: str
    cls: type
    kernel: Callable[..., float]
    params: tuple[Param, ...]
    slots: tuple[str, ...]
    doc: str = ""
    #: a few instances for the generic tests (different parameter regions)
    examples: Callable[[], Sequence[Any]] = field(default=lambda: ())
    #: ``sample(rng, element) -> (x, v, s)``: a random operating point the model is meant for
    sample: Callable[[np.random.Generator, Any], tuple[float, float, np.ndarray]] | None = None
    #: build the element from parsed keyword arguments (default: ``cls(**kw)``)
    build: Callable[[dict[str, Any]], Any] | None = None
    #: the kernel's form for the lanes of a batch (``lanes(p, e, X, V, S, o, DS, F, W)``,
    #: :mod:`truckdyn.solve.lanes`), for a kernel whose loop, early returns or state access
    #: keep a compiler from running it across lanes as it stands; default: ``kernel`` lane by
    #: lane
    lanes: Callable[..., None] | None = None

    @property
    def kind(self) -> int:
        return int(self.cls.kind)  # type: ignore[attr-defined]

    @property
    def n_states(self) -> int:
        return int(self.cls.n_states)  # type: ignore[attr-defined]

    @property
    def kernel_path(self) -> tuple[str, str]:
        """``(module, function name)`` of the compiled kernel."""
        return self.kernel.py_func.__module__, self.kernel.py_func.__name__  # type: ignore

    @property
    def lanes_path(self) -> tuple[str, str] | None:
        """``(module, function name)`` of the kernel's lane form, if it has one."""
        if self.lanes is None:
            return None
        return self.lanes.py_func.__module__, self.lanes.py_func.__name__  # type: ignore

    def slot(self, name: str) -> int:
        """Index of the named slot of the packed row."""
        try:
            return self.slots.index(name)
        except ValueError:
            raise KeyError(f"{self.family} model '{self.name}' has no packed slot {name!r} "
                           f"(slots: {', '.join(self.slots)})") from None

    def defaults(self) -> dict[str, Any]:
        """Defaults of the parameters that have one (from the dataclass fields)."""
        out: dict[str, Any] = {}
        for f in fields(self.cls):
            if f.default is not MISSING:
                out[f.name] = f.default
            elif f.default_factory is not MISSING:
                out[f.name] = f.default_factory()
        return out

    def required(self) -> list[str]:
        d = self.defaults()
        return [p.name for p in self.params if p.name not in d]

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)


_REGISTRY: dict[tuple[str, str], ModelSpec] = {}
_BY_KIND: dict[int, ModelSpec] = {}
_LOADED = False


def register(spec: ModelSpec) -> ModelSpec:
    """Register a model (called once per model at the end of its module)."""
    if spec.family not in FAMILIES:
        raise ValueError(f"unknown family {spec.family!r}")
    key = (spec.family, spec.name)
    old = _REGISTRY.get(key)
    if old is not None and old.cls is not spec.cls:
        raise ValueError(f"{spec.family} model {spec.name!r} registered twice")
    other = _BY_KIND.get(spec.kind)
    if other is not None and other.cls is not spec.cls:
        raise ValueError(f"kernel code {spec.kind} of {spec.name!r} is already used by "
                         f"{other.family} model {other.name!r}")
    names = {f.name for f in fields(spec.cls)}
    for p in spec.params:
        if p.name not in names:
            raise ValueError(f"{spec.name}: parameter {p.name!r} is not a field of "
                             f"{spec.cls.__name__}")
    _REGISTRY[key] = spec
    _BY_KIND[spec.kind] = spec
    return spec


def _load() -> None:
    global _LOADED
    if not _LOADED:
        _LOADED = True
        for mod in MODEL_MODULES:
            importlib.import_module(mod)


def registered(family: str) -> list[ModelSpec]:
    """The models of ``family`` registered so far (no import of further modules)."""
    return [s for s in _REGISTRY.values() if s.family == family]


def models(family: str | None = None) -> list[ModelSpec]:
    """Every registered model (of one family), by family and kernel code (an order that does
    not depend on which module was imported first)."""
    _load()
    fam = list(FAMILIES)
    out = [s for s in _REGISTRY.values() if family is None or s.family == family]
    return sorted(out, key=lambda s: (fam.index(s.family), s.kind))


def names(family: str) -> list[str]:
    """The model names of a family, as written in files."""
    return [s.name for s in models(family)]


def get(family: str, name: str) -> ModelSpec:
    _load()
    try:
        return _REGISTRY[(family, name)]
    except KeyError:
        raise KeyError(f"no {family} model {name!r}") from None


def spec_of(element: Any) -> ModelSpec:
    """The registration of an element (by its kernel code)."""
    _load()
    try:
        return _BY_KIND[int(element.kind)]
    except (KeyError, AttributeError):
        raise KeyError(f"{element!r} is not a registered element model") from None


def slot(element: Any, name: str) -> int:
    """Index of the named slot of ``element``'s packed row."""
    return spec_of(element).slot(name)


def _prefix(where: str) -> str:
    if not where:
        return ""
    return where + " " if where.endswith(":") else where + "."


def _convert(spec: ModelSpec, p: Param, value: Any, done: Mapping[str, Any], place: str) -> Any:
    if p.type == "choice":
        if not isinstance(value, str) or value not in p.choices:
            raise InputError(f"{place}: expected one of {', '.join(map(repr, p.choices))}, "
                             f"got {value!r}")
        return value
    unit = p.unit
    if "{" in unit:
        known = {**spec.defaults(), **done}
        unit = unit.format(**{k: f"{float(v):g}" for k, v in known.items()
                              if isinstance(v, int | float) and not isinstance(v, bool)})
    if p.type == "list":
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise InputError(f"{place}: expected a list of quantities in {unit or '1'}, got "
                             f"{value!r}")
        return tuple(to_si(v, unit, f"{place}[{i}]") for i, v in enumerate(value))
    return to_si(value, unit, place)


def build_from_params(spec: ModelSpec, d: Mapping[str, Any], where: str = "") -> Any:
    """Build a ``spec`` element from a table of its parameters (``model``/``meta`` ignored)."""
    prefix = _prefix(where)
    known = [p.name for p in spec.params]
    for key in d:
        if key in ("model", "meta"):
            continue
        if key not in known:
            raise InputError(f"{prefix}{key}: unknown parameter of the {spec.family} model "
                             f"'{spec.name}' (known: {', '.join(known)})")
    kw: dict[str, Any] = {}
    # parameters whose unit names another parameter are read after it
    order = sorted(spec.params, key=lambda p: "{" in p.unit)
    for p in order:
        if p.name in d:
            kw[p.name] = _convert(spec, p, d[p.name], kw, f"{prefix}{p.name}")
    for name in spec.required():
        if name not in kw:
            unit = spec.param(name).unit or "dimensionless"
            raise InputError(f"{prefix}{name}: missing parameter of the {spec.family} model "
                             f"'{spec.name}' ({unit})")
    try:
        return spec.build(kw) if spec.build is not None else spec.cls(**kw)
    except InputError as exc:
        raise InputError(f"{prefix}{exc}") from None


def parse_component(d: Any, where: str = "", family: str | None = None,
                    other_families: bool = True) -> Any:
    """Build an element from its config table: ``{"model": "besinger", "Cc": "4 kN*s/m", ...}``.

    ``family`` is where the model name is looked up first (``"damper"`` for a suspension's
    damper); with ``other_families`` a model of another family is accepted too (a spring model
    given as a suspension damper acts in parallel just the same). Values are SI numbers or strings
    with units (:func:`truckdyn.units.to_si`). Errors name ``where`` and the key.
    """
    _load()
    label = where or (family or "component")
    prefix = _prefix(where)
    if not isinstance(d, Mapping):
        raise InputError(f"{label}: expected a table with 'model' and parameters, got "
                         f"{type(d).__name__}")
    fams = [family] if family else []
    if other_families or not fams:
        fams += [f for f in FAMILIES if f not in fams and f != "internal"]
    known = [n for f in fams[:1] for n in names(f)] if family else sorted(
        {s.name for s in models() if s.family != "internal"})
    if "model" not in d:
        raise InputError(f"{prefix}model: missing (which {family or 'component'} model? "
                         f"known: {', '.join(known)})")
    name = d["model"]
    spec = None
    if isinstance(name, str):
        for f in fams:
            if (f, name) in _REGISTRY:
                spec = _REGISTRY[(f, name)]
                break
    if spec is None:
        everything = sorted({s.name for s in models() if s.family in fams})
        raise InputError(f"{prefix}model: unknown {family or 'component'} model {name!r} "
                         f"(known: {', '.join(everything)})")
    return build_from_params(spec, d, where)


def component_from_toml(path: Any, family: str | None = None) -> Any:
    """Read an element from a TOML file: top-level ``model`` plus parameters (a fit result), or
    a ``[<family>]`` table. Errors name the file."""
    from pathlib import Path

    from truckdyn.files import parse_toml

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read file ({exc})") from None
    doc = parse_toml(data, str(p))
    if "model" not in doc and family and isinstance(doc.get(family), Mapping):
        return parse_component(doc[family], f"{p}: {family}", family)
    return parse_component(doc, str(p) + ":", family)


def to_dict(element: Any) -> dict[str, Any]:
    """The config table of an element (read back by :func:`parse_component`)."""
    return element.to_dict()  # type: ignore[no-any-return]


def positive(name: str, value: float, allow_zero: bool = False) -> None:
    """InputError ``"<name>: must be finite and > 0"`` (or ``>= 0``) unless it is."""
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not (math.isfinite(value) and ok):
        need = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name}: must be finite and {need}, got {value!r}")


def reference_table() -> list[dict[str, str]]:
    """One row per parameter of every model in files: family, model, key, unit, default, doc."""
    rows = []
    for s in models():
        if s.family == "internal":
            continue
        defaults = s.defaults()
        for p in s.params:
            if p.name in defaults:
                dv = defaults[p.name]
                default = "none" if dv is None else (
                    ", ".join(map(str, dv)) if isinstance(dv, tuple) else str(dv))
            else:
                default = "required"
            unit = p.unit if p.type != "choice" else " | ".join(p.choices)
            rows.append({"family": s.family, "model": s.name, "key": p.name,
                         "unit": unit or "1", "default": default, "doc": p.doc})
    return rows
