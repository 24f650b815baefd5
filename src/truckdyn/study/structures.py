"""The structure of a study: a bridge or pavement every scenario's vehicle crosses.

``study.structure`` names a ``[structure]`` TOML file (relative to the study file) or a shipped
example (``truckdyn structure examples``); ``study.start`` is the first axle's road position at
``t = 0`` (default: far enough before the structure for the road's fade-in, as
``truckdyn simulate --structure``). Parameter paths that begin with ``structure.`` vary the
structure (``"structure.E"``, ``"structure.damping_ratio"``, ``"structure.length"``); every
other path varies the vehicle. Without ``study.duration``/``study.distance`` a run ends when the
last axle has left the structure (:func:`truckdyn.solve.simulate.crossing`), and
``road_class = "flat"`` gives a smooth road, so that the structure's own response is the only
excitation.

The structure's raw description is part of the study fingerprint: a changed structure file is a
different study.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from truckdyn.errors import InputError
from truckdyn.study.paths import check_path, with_overrides
from truckdyn.study.vehicles import canonical_json, digest

#: the prefix of the parameter paths into the structure description
PREFIX = "structure."
#: the road class of a smooth road (only with a structure)
FLAT = "flat"


@dataclass(frozen=True)
class StructureInfo:
    """A study's structure: its source, raw description (``{"structure": {...}}``), start."""

    source: str
    raw: dict[str, Any]
    start: float | None
    digest: str

    def payload(self) -> dict[str, Any]:
        """Plain data for the workers."""
        return {"source": self.source, "raw": self.raw, "start": self.start}


def is_structure_path(path: str) -> bool:
    """True for a parameter path into the structure (``structure.E``)."""
    return path.startswith(PREFIX)


def resolve_structure(source: Any, study_dir: Path | None, start: float | None,
                      where: str) -> StructureInfo:
    """Read ``study.structure`` (a file relative to the study, or a shipped example) and check
    it builds."""
    from truckdyn.structure.library import resolve
    from truckdyn.structure.schema import read_structure_file

    if not isinstance(source, str) or not source.strip():
        raise InputError(f"{where}: expected a [structure] TOML file or a shipped example name, "
                         f"got {source!r}")
    p = Path(source.strip())
    if study_dir is not None and not p.is_absolute() and (study_dir / p).exists():
        p = study_dir / p
    try:
        path = resolve(p if p.exists() else source.strip())
        raw = read_structure_file(path)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    if set(raw) != {"structure"}:
        keys = ", ".join(repr(k) for k in raw) or "nothing"
        raise InputError(f"{where}: {path}: expected only a [structure] table, found {keys}")
    info = StructureInfo(source=source.strip(), raw=raw, start=start,
                         digest=digest({"raw": raw, "start": start}, 16))
    build_structure_model(info.payload(), {}, where)
    return info


def split_overrides(overrides: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(vehicle overrides, structure overrides)`` of a scenario."""
    veh = {k: v for k, v in overrides.items() if not is_structure_path(k)}
    st = {k: v for k, v in overrides.items() if is_structure_path(k)}
    return veh, st


def check_structure_path(info: StructureInfo, path: str, where: str) -> None:
    """Raise when ``path`` does not name a key of the structure description."""
    try:
        check_path(info.raw, path)
    except InputError as exc:
        raise InputError(f"{where}: structure '{info.source}': {exc}") from None


def build_structure_model(payload: dict[str, Any], overrides: dict[str, Any],
                          where: str = "structure") -> Any:
    """The reduced structure model of a scenario (its description with ``overrides``)."""
    from truckdyn.structure import load_structure

    raw = with_overrides(payload["raw"], overrides) if overrides else payload["raw"]
    try:
        return load_structure(raw)
    except InputError as exc:
        raise InputError(f"{where}: structure '{payload['source']}': {exc}") from None


def structure_metric_names(model: Any) -> tuple[list[str], list[str]]:
    """The flattened metric names of a run over ``model`` (a structure): (default, extra), as
    :func:`truckdyn.analysis.chapter.structure_metrics` gives them."""
    spans = len(model.midspan_stations)
    base = ["structure.max_displacement_m", "structure.daf"]
    base += [f"structure.midspan_displacement_min_m[{k}]" for k in range(spans)]
    extra = [f"structure.quasi_static_midspan_min_m[{k}]" for k in range(spans)]
    rec = getattr(model, "recovery", {})
    extra += [name for key, name in (("bending_moment", "structure.max_bending_moment_Nm"),
                                     ("strain", "structure.max_strain")) if key in rec]
    return base, extra


def run_travel(model: Any, speed: float, duration: float | None, structure: Any = None,
               start: float | None = None) -> tuple[float | None, float]:
    """``(start, travel)`` of a study run of ``model`` at ``speed`` (m/s) for ``duration`` (s):
    the first axle's start (None: the road's own) and the distance driven (m). Over a structure
    the start defaults to the fade-in before it, and without a duration the run is the crossing
    (:func:`truckdyn.solve.simulate.crossing`, the one definition)."""
    if structure is None:
        assert duration is not None
        return None, speed * duration
    from truckdyn.solve.simulate import crossing

    x0, cross = crossing(model, [structure], start)
    return x0, cross if duration is None else speed * duration


def structure_key(payload: dict[str, Any], overrides: dict[str, Any]) -> str:
    """The cache key of a scenario's structure."""
    return canonical_json([payload["raw"], overrides])


__all__ = ["FLAT", "PREFIX", "StructureInfo", "build_structure_model", "check_structure_path",
           "is_structure_path", "resolve_structure", "run_travel", "split_overrides",
           "structure_key", "structure_metric_names"]
