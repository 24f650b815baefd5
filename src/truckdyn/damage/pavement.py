"""A pavement for damage: layers, tyre contact, evaluation points, and its response table.

:class:`Pavement` is the structure (:class:`~truckdyn.damage.burmister.Structure`), the tyre
inflation pressure (the contact is a circle of uniform pressure ``p``, radius
``a = sqrt(F / (pi p))``), the asphalt temperature, the permanent-deformation law of every
layer and the depth of subgrade that deforms.

:class:`ResponseTable` holds the Burmister responses of one tyre: for tyre loads on a grid
``loads`` (N) and radial distances ``r`` (m), the horizontal radial and tangential strains at
the bottom of the asphalt, the vertical strain on top of the subgrade and at the middle of every
rutting sublayer (with ``[pavement] plate``, the strains at the bottom of the asphalt come from
that layered plate instead: :mod:`truckdyn.damage.plate_response`). A wheel (one or two tyres at
lateral offsets from an evaluation point) is then superposed: tyres on a line through the point
(the axle direction ``y``) give ``eps_yy = sum eps_r(|d_i|)``, ``eps_xx = sum eps_t(|d_i|)`` and
no shear, so the largest horizontal strain is ``max(eps_xx, eps_yy)``. The Burmister solution is
evaluated at :data:`SOLVED_LOADS` loads and splined (cubic, in the load) onto the table's finer
grid of :data:`TABLE_LOADS` loads, on which the damage laws are evaluated and then interpolated
linearly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from truckdyn.damage import transfer
from truckdyn.damage.burmister import Layer, Structure, strain_grid
from truckdyn.errors import InputError
from truckdyn.units import to_si

#: tyre loads of the table (N): 0 to this, per tyre
TABLE_MAX_LOAD = 150e3
TABLE_LOADS = 601
#: loads at which the Burmister solution is evaluated (a cubic spline in the load gives the rest)
SOLVED_LOADS = 76
TABLE_R_MAX = 1.2
TABLE_R_POINTS = 49


@dataclass(frozen=True)
class RutLayer:
    """How one layer deforms permanently: its power law and the sublayers it is split into."""

    law: transfer.PowerLaw
    sublayers: int


@dataclass(frozen=True)
class Pavement:
    structure: Structure
    tyre_pressure: float = 700e3
    temperature_c: float = 25.0
    subgrade_depth: float = 1.0
    rut: tuple[RutLayer, ...] = field(default_factory=tuple)
    #: ``[pavement] plate``: the fatigue strain from this plate (a
    #: :class:`~truckdyn.structure.plate.PlateModel`) instead of the half-space
    plate: Any = None
    #: the plate's raw description (``{"structure": {...}}``), for fingerprints
    plate_raw: dict[str, Any] | None = None

    @property
    def asphalt_bottom(self) -> tuple[float, int]:
        """Depth (m) and layer index of the bottom of the bound asphalt layers."""
        idx = [i for i, lay in enumerate(self.structure.layers) if lay.material == "asphalt"]
        if not idx or idx[-1] == len(self.structure.layers) - 1:
            raise InputError("pavement: needs an asphalt layer above the subgrade for fatigue")
        i = idx[-1]
        return float(self.structure.interfaces[i]), i

    def sublayers(self) -> list[tuple[float, float, int]]:
        """(mid-depth, thickness, layer) of every rutting sublayer."""
        out = []
        tops = self.structure.tops()
        for i, (lay, rl) in enumerate(zip(self.structure.layers, self.rut, strict=True)):
            h = lay.thickness if lay.thickness is not None else self.subgrade_depth
            hs = h / rl.sublayers
            for k in range(rl.sublayers):
                out.append((float(tops[i] + (k + 0.5) * hs), float(hs), i))
        return out


def _num(d: dict[str, Any], key: str, unit: str, where: str, default: Any = None) -> float:
    if key not in d:
        if default is None:
            raise InputError(f"{where}.{key}: missing")
        return float(default)
    return to_si(d[key], unit, f"{where}.{key}")


DEFAULT_LAYERS = [
    {"name": "asphalt", "material": "asphalt", "thickness": "150 mm", "modulus": "3000 MPa",
     "poisson": 0.35},
    {"name": "base", "material": "granular", "thickness": "300 mm", "modulus": "300 MPa",
     "poisson": 0.35, "mu": 0.3, "alpha": 0.8},
    {"name": "subgrade", "material": "subgrade", "modulus": "60 MPa", "poisson": 0.4,
     "mu": 0.3, "alpha": 0.8},
]


#: the keys of a ``[pavement]`` table
PAVEMENT_KEYS = ("tyre_pressure", "temperature_c", "subgrade_depth", "layers", "plate")


def parse_pavement(d: dict[str, Any] | None, where: str = "pavement",
                   base_dir: Any = None) -> Pavement:
    """Build a :class:`Pavement` from a TOML table (quantities with units; see docs); a
    ``plate`` file is found relative to ``base_dir`` (the traffic file's folder)."""
    d = dict(d or {})
    extra = sorted(set(d) - set(PAVEMENT_KEYS))
    if extra:
        raise InputError(f"{where}: unknown key(s) {', '.join(extra)} (allowed: "
                         f"{', '.join(PAVEMENT_KEYS)})")
    layers_in = d.get("layers", DEFAULT_LAYERS)
    if not isinstance(layers_in, list) or not layers_in:
        raise InputError(f"{where}.layers: a list of layers from the surface down")
    layers, rut = [], []
    temp = float(d.get("temperature_c", 25.0)) if not isinstance(d.get("temperature_c"), str) \
        else float(d["temperature_c"])
    for i, ld in enumerate(layers_in):
        w = f"{where}.layers[{i}]"
        if not isinstance(ld, dict):
            raise InputError(f"{w}: a table")
        last = i == len(layers_in) - 1
        mat = str(ld.get("material", "subgrade" if last else "granular"))
        if mat not in ("asphalt", "granular", "subgrade"):
            raise InputError(f"{w}.material: 'asphalt', 'granular' or 'subgrade', got {mat!r}")
        if last and "thickness" in ld:
            raise InputError(f"{w}.thickness: the last layer is the half-space (no thickness)")
        h = None if last else _num(ld, "thickness", "m", w)
        e = _num(ld, "modulus", "Pa", w)
        nu = float(ld.get("poisson", 0.35))
        layers.append(Layer(modulus=e, poisson=nu, thickness=h, name=str(ld.get("name", "")),
                            material=mat))
        n_sub = int(ld.get("sublayers", 2 if not last else 4))
        if n_sub < 1:
            raise InputError(f"{w}.sublayers: at least 1, got {n_sub}")
        if mat == "asphalt":
            try:
                law = transfer.mepdg_ac_law(temp, float(ld.get("k1", 1.0)))
            except InputError as exc:
                raise InputError(f"{w}: {exc}") from None
        else:
            try:
                law = transfer.vesys_law(float(ld.get("mu", 0.3)), float(ld.get("alpha", 0.8)))
            except InputError as exc:
                raise InputError(f"{w}: {exc}") from None
        rut.append(RutLayer(law, n_sub))
    try:
        st = Structure(tuple(layers))
    except InputError as exc:
        raise InputError(str(exc).replace("pavement.", f"{where}.", 1)) from None
    p = _num(d, "tyre_pressure", "Pa", where, 700e3)
    if not p > 0.0:
        raise InputError(f"{where}.tyre_pressure: must be positive, got {p} Pa")
    depth = _num(d, "subgrade_depth", "m", where, 1.0)
    if not depth > 0.0:
        raise InputError(f"{where}.subgrade_depth: must be positive, got {depth} m")
    plate, plate_raw = None, None
    if "plate" in d:
        plate, plate_raw = _plate(d["plate"], f"{where}.plate", base_dir)
    pav = Pavement(structure=st, tyre_pressure=p, temperature_c=temp, subgrade_depth=depth,
                   rut=tuple(rut), plate=plate, plate_raw=plate_raw)
    e_ac = st.layers[pav.asphalt_bottom[1]].modulus if plate is None else \
        float(plate.description.layers[0].E)
    transfer.check_range("ai_fatigue.modulus", [e_ac])
    return pav


def _plate(source: Any, where: str, base_dir: Any = None) -> tuple[Any, dict[str, Any]]:
    """The plate of ``[pavement] plate`` (a structure file or shipped example of type plate)."""
    from pathlib import Path

    from truckdyn.structure import load_structure
    from truckdyn.structure.library import resolve
    from truckdyn.structure.schema import read_structure_file

    if not isinstance(source, str) or not source.strip():
        raise InputError(f"{where}: a [structure] file or a shipped example of type 'plate', "
                         f"got {source!r}")
    src: Any = source.strip()
    if base_dir is not None and not Path(src).is_absolute() and (Path(base_dir) / src).exists():
        src = Path(base_dir) / src
    try:
        raw = read_structure_file(resolve(src))
        model = load_structure(raw)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    if model.description.type != "plate" or not model.description.layers:
        raise InputError(f"{where}: {source!r} is a {model.description.type}, not a layered "
                         "plate (a strip has no transverse strain: use a plate)")
    if model.width / 2 < TABLE_R_MAX:
        raise InputError(f"{where}: the plate is {model.width:g} m wide; the response table "
                         f"needs tyres up to {TABLE_R_MAX:g} m either side of its centre")
    return model, raw


@dataclass(frozen=True)
class ResponseTable:
    """Strains under one tyre, tabulated over tyre load and radial distance (see module)."""

    loads: np.ndarray  # (K,) N per tyre
    r: np.ndarray  # (R,) m
    fat_r: np.ndarray  # (K, R) radial strain at the bottom of the asphalt
    fat_t: np.ndarray  # (K, R) tangential strain there
    sub_z: np.ndarray  # (K, R) vertical strain on top of the subgrade (tension positive)
    rut_z: np.ndarray  # (K, R, S) vertical strain at the middle of every rutting sublayer
    asphalt_modulus: float

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("loads", "r", "fat_r", "fat_t", "sub_z", "rut_z",
                                              "asphalt_modulus")}

    def wheel_tables(self, offsets: Sequence[float], rows: slice = slice(None)
                     ) -> tuple[np.ndarray, ...]:
        """Per-load tables for tyres at lateral ``offsets`` (m) from the point: the largest
        horizontal strain, the compressive strain on the subgrade (positive) and at every
        sublayer (K,) / (K, S), each for a load per tyre on ``loads`` (only the loads
        ``loads[rows]`` if given, a slice of step 1: the same values, row for row)."""
        from truckdyn.damage._superpose import superpose

        lo, hi, step = rows.indices(self.loads.size)
        if step != 1:
            raise ValueError(f"rows: a slice of step 1, got step {step}")
        d = np.minimum(np.abs(np.asarray(offsets, dtype=float).ravel()), self.r[-1])  # beyond: ~0
        # (R, K, 3 + S): radial, tangential, subgrade, sublayers
        acc = superpose(self._packed(), self.r, d, lo, max(lo, hi))
        # tyres on the axle line: eps_yy = sum eps_r, eps_xx = sum eps_t
        return np.maximum(acc[:, 0], acc[:, 1]), -acc[:, 2], -acc[:, 3:]

    def _packed(self) -> np.ndarray:
        p = self.__dict__.get("_packed_cache")
        if p is None:
            p = np.ascontiguousarray(np.concatenate(
                [self.fat_r.T[:, :, None], self.fat_t.T[:, :, None], self.sub_z.T[:, :, None],
                 np.moveaxis(self.rut_z, 1, 0)], axis=2))
            object.__setattr__(self, "_packed_cache", p)
        return p

    def damage_tables(self, offsets: Sequence[float], inv_b: np.ndarray,
                      rows: slice = slice(None)) -> np.ndarray:
        """Per-load damage of one load application by tyres at lateral ``offsets`` (m) from the
        point, columns: tensile strain, 1/N_f (Asphalt Institute fatigue), 1/N_d (subgrade
        criterion), then ``eps_s^(1/b_s)`` of every rutting sublayer; shape (K, 3 + S), or
        only the rows ``rows`` of it (the loads a pass's tyres reach: the same values).

        On the load grid of the table these are exact; between its points (0.25 kN apart by
        default) they are interpolated linearly in the load: within 0.1 % of evaluating the
        laws on interpolated strains for tyre loads above about 12.5 kN, and within 0.6 % down
        to 5 kN (the steepest, the rutting sums of strain to the fifth power, measured), where
        a tyre's damage is negligible."""
        return self.damage_tables_many([offsets], inv_b, [rows])[0]

    def damage_tables_many(self, offsets: Sequence[Sequence[float]], inv_b: np.ndarray,
                           rows: Sequence[slice]) -> list[np.ndarray]:
        """:meth:`damage_tables` for several tyre arrangements ``offsets[i]`` and load rows
        ``rows[i]`` at once: the damage laws run once over all their rows (the same values as
        one by one; a pass needs ten tables)."""
        parts = [self.wheel_tables(o, r) for o, r in zip(offsets, rows, strict=True)]
        et = np.concatenate([p[0] for p in parts])
        ec = np.concatenate([p[1] for p in parts])
        er = np.concatenate([p[2] for p in parts])
        out = np.zeros((et.size, 3 + er.shape[1]))
        out[:, 0] = et
        out[:, 1] = 1.0 / transfer.ai_fatigue_cycles(et, self.asphalt_modulus)
        out[:, 2] = 1.0 / transfer.ai_subgrade_cycles(ec)
        out[:, 3:] = np.clip(er, 0.0, None) ** inv_b[None, :]
        ends = np.cumsum([p[0].size for p in parts])
        return [out[e - p[0].size:e] for p, e in zip(parts, ends, strict=True)]


def response_table(pav: Pavement, max_load: float = TABLE_MAX_LOAD, n_loads: int = TABLE_LOADS,
                   r_max: float = TABLE_R_MAX, n_r: int = TABLE_R_POINTS) -> ResponseTable:
    """Tabulate the Burmister strains of ``pav`` (see :class:`ResponseTable`)."""
    loads = np.linspace(0.0, max_load, n_loads)
    r = np.linspace(0.0, r_max, n_r)
    z_f, i_f = pav.asphalt_bottom
    i_sub = len(pav.structure.layers) - 1
    z_s = float(pav.structure.tops()[i_sub])
    subs = pav.sublayers()
    p = pav.tyre_pressure
    solved = np.linspace(0.0, max_load, min(SOLVED_LOADS, n_loads))
    radii = np.sqrt(solved[1:] / (math.pi * p))
    pts = [(z_f, i_f), (z_s, i_sub)] + [(zm, li) for zm, _h, li in subs]
    g = strain_grid(pav.structure, p, radii, r, pts)
    # strains vanish with the load: add the zero row and spline in the load
    full = {k: np.concatenate([np.zeros((v.shape[0], 1, n_r)), v], axis=1) for k, v in g.items()}

    def on_grid(a: np.ndarray) -> np.ndarray:
        return CubicSpline(solved, a, axis=0)(loads) if solved.size < loads.size else a

    fat_r = on_grid(full["eps_r"][0])
    fat_t = on_grid(full["eps_t"][0])
    sub_z = on_grid(full["eps_z"][1])
    rut_z = on_grid(np.moveaxis(full["eps_z"][2:], 0, -1))
    e_ac = pav.structure.layers[i_f].modulus
    if pav.plate is not None:  # the fatigue strain from the plate: radial = eps_yy (module doc)
        from truckdyn.damage.plate_response import plate_strains

        ex, ey, _w = plate_strains(pav.plate, solved, r, p)
        fat_r, fat_t = on_grid(ey), on_grid(ex)
        e_ac = float(pav.plate.description.layers[0].E)
    return ResponseTable(loads=loads, r=r, fat_r=fat_r, fat_t=fat_t, sub_z=sub_z, rut_z=rut_z,
                         asphalt_modulus=e_ac)


__all__ = ["DEFAULT_LAYERS", "PAVEMENT_KEYS", "Pavement", "ResponseTable", "RutLayer",
           "parse_pavement", "response_table"]
