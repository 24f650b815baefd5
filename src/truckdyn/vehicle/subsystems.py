"""Subsystem builders: each adds its coordinates, elements and output points to the model.

A vehicle is composed of subsystems registered here by type, like the subsystem templates of
multibody vehicle codes (Project Chrono::Vehicle: one class per subsystem type, vehicles
assembled from template files); :func:`truckdyn.vehicle.assemble.assemble` only composes them:

=================  ==========================================================================
registry           types
=================  ==========================================================================
``UNITS``          ``"body"`` (the towing unit), ``"towed"`` (a semitrailer, trailer, dolly)
``COUPLINGS``      ``"fifth_wheel"`` (a pin: exact constraint; roll rigid or elastic),
                   ``"drawbar"`` (no vertical load: places the unit along the road)
``AXLES``          every axle: its heave (and roll) coordinates, or none when ``rigid``
``GROUPS``         ``"balance_beam"`` (walking beam per side), ``"independent"``, ``"tridem"``
``SUSPENSIONS``    ``"leaf"`` (elements at the axle), ``"air"`` (on a trailing arm)
``TIRES``          the tyre(s) of an axle and their road contacts
``EXTRAS``         ``"cab"`` (cab on mounts), ``"seat"`` (driver seat)
=================  ==========================================================================

A builder is a function ``build(b, cfg_part, where)`` taking the
:class:`~truckdyn.vehicle.builder.ModelBuilder`, its part of the
:class:`~truckdyn.vehicle.schema.VehicleConfig` and the key path for messages. Adding a
subsystem type is one function and one registration (:func:`register`). The equations each
builder contributes are in ``docs/theory/vehicles.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from truckdyn.vehicle.builder import ModelBuilder, UnitInfo, add_rows
from truckdyn.vehicle.model import Contact

Builder = Callable[[ModelBuilder, Any, str], None]

UNITS: dict[str, Builder] = {}
COUPLINGS: dict[str, Builder] = {}
AXLES: dict[str, Builder] = {}
GROUPS: dict[str, Builder] = {}
SUSPENSIONS: dict[str, Builder] = {}
TIRES: dict[str, Builder] = {}
EXTRAS: dict[str, Builder] = {}

REGISTRIES = {"units": UNITS, "couplings": COUPLINGS, "axles": AXLES, "groups": GROUPS,
              "suspensions": SUSPENSIONS, "tires": TIRES, "extras": EXTRAS}


def register(kind: str, name: str) -> Callable[[Builder], Builder]:
    """Decorator: register ``build`` as the builder of subsystem type ``name`` of ``kind``."""
    reg = REGISTRIES[kind]

    def deco(fn: Builder) -> Builder:
        if name in reg:
            raise ValueError(f"{kind} builder {name!r} registered twice")
        reg[name] = fn
        return fn

    return deco


# ---------------------------------------------------------------------------------- units
def _laden(mass: float, pitch: float, roll: float, payload: Any, use: bool
           ) -> tuple[float, float, float, float]:
    """Mass, CG shift, pitch and roll inertia of a unit with its payload (parallel axes)."""
    if payload is None or payload.mass <= 0 or not use:
        return mass, 0.0, pitch, roll
    mt = mass + payload.mass
    xcg = payload.mass * payload.x / mt
    iyy = pitch + mass * xcg**2 + payload.pitch_inertia + payload.mass * (payload.x - xcg) ** 2
    return mt, xcg, iyy, roll + payload.roll_inertia


def _add_unit(b: ModelBuilder, name: str, key: str, body: Any, payload: Any,
              position: float) -> None:
    from truckdyn.vehicle.topology import support_positions

    cfg = b.meta["config"]
    use = payload is not None and (payload.enabled if b.meta["laden"] is None
                                   else b.meta["laden"])
    m, xcg, iyy, ixx = _laden(body.mass, body.pitch_inertia, body.roll_inertia, payload, use)
    suffix = "" if name == "body" else f"_{name}"
    iz = b.dof(f"z{suffix}")
    pitch = len(support_positions(cfg, name)) >= 2
    ith = b.dof(f"theta{suffix}") if pitch else -1
    iph = b.dof(f"phi{suffix}") if b.spatial else -1
    b.units[name] = UnitInfo(name, key, m, xcg, position, iz, ith, iph,
                             laden=bool(use and payload.mass > 0))
    b.add_mass({iz: 1.0}, m)
    if ith >= 0:
        b.add_inertia({ith: 1.0}, iyy)
    if iph >= 0:
        b.add_inertia({iph: 1.0}, ixx)
    b.points["cg" if name == "body" else f"cg_{name}"] = {iz: 1.0}


@register("units", "body")
def build_body(b: ModelBuilder, cfg: Any, where: str) -> None:
    """The towing unit: heave ``z`` at its laden CG, pitch ``theta`` (when carried at two
    positions or more), roll ``phi`` (spatial)."""
    _add_unit(b, "body", "body", cfg.body, cfg.payload, 0.0)


@register("units", "towed")
def build_towed(b: ModelBuilder, unit: Any, where: str) -> None:
    """A towed unit: ``z_<unit>``, ``theta_<unit>``, ``phi_<unit>`` (before its coupling
    eliminates any of them), placed along the road by its coupling's geometry."""
    c = unit.coupling
    to = b.units[c.to]
    own = c.kingpin_x if c.type == "fifth_wheel" else c.eye_x
    _add_unit(b, unit.name, where, unit, unit.payload, to.position + c.hitch_x - own)


# ---------------------------------------------------------------------------------- couplings
@register("couplings", "fifth_wheel")
def build_fifth_wheel(b: ModelBuilder, unit: Any, where: str) -> None:
    """A pin in the pitch plane: the towed unit's kingpin moves with the fifth wheel,
    ``z_u + (x_kp - x_cg,u) theta_u = z_t + (x_h - x_cg,t) theta_t``, which eliminates ``z_u``.
    In spatial mode the units roll together (``phi_u = phi_t``, eliminating ``phi_u``), or a
    torsional spring of ``roll_stiffness`` acts between their roll coordinates."""
    c = unit.coupling
    name = unit.name
    kp = b.unit_point(name, c.kingpin_x)
    fw = b.unit_point(c.to, c.hitch_x)
    b.add_constraint(f"{name}.kingpin", add_rows((kp, 1.0), (fw, -1.0)), b.units[name].iz)
    b.points[f"kingpin_{name}"] = kp
    if b.spatial:
        u, t = b.units[name], b.units[c.to]
        roll = {u.iph: 1.0, t.iph: -1.0}
        if c.roll_stiffness == "rigid":
            b.add_constraint(f"{name}.roll", roll, u.iph)
        else:
            from truckdyn.components.springs import LinearSpring

            b.add_element(f"{name}.fifth_wheel.roll", "coupling",
                          LinearSpring(float(c.roll_stiffness)), roll, unit=name)


@register("couplings", "drawbar")
def build_drawbar(b: ModelBuilder, unit: Any, where: str) -> None:
    """A drawbar carries no vertical load or moment: nothing to add in the vertical model (the
    unit's position along the road was set from the hitch and eye positions)."""


# ---------------------------------------------------------------------------------- axles
@register("axles", "axle")
def build_axle(b: ModelBuilder, a: Any, where: str) -> None:
    """An axle on a suspension: heave ``z_<axle>`` and, in spatial mode, roll ``phi_<axle>``.
    With ``suspension = "rigid"`` the axle has no coordinate: its mass moves with its unit at the
    axle's position (the moving sprung mass of the bridge literature when ``mass = 0``)."""
    from truckdyn.vehicle.builder import AxleInfo

    if a.rigid:
        b.axles[a.name] = AxleInfo(a.name, a.unit, a.x, -1)
        b.add_mass(b.unit_point(a.unit, a.x), a.mass)
        b.add_inertia(b.unit_roll(a.unit), a.roll_inertia)
        return
    iz = b.dof(f"z_{a.name}")
    b.add_mass({iz: 1.0}, a.mass)
    iph = -1
    if b.spatial:
        iph = b.dof(f"phi_{a.name}")
        b.add_inertia({iph: 1.0}, a.roll_inertia)
    b.axles[a.name] = AxleInfo(a.name, a.unit, a.x, iz, iph)


# ---------------------------------------------------------------------------------- groups
@register("groups", "balance_beam")
def build_balance_beam(b: ModelBuilder, g: Any, where: str) -> None:
    """A walking beam per side pivoting on the frame at ``pivot_x``: rotation ``beta_<group>``
    (``_left``/``_right`` in spatial mode), nose up positive; its end over axle ``a`` moves by
    ``z_p + (x_a - x_p) beta`` with ``z_p`` the frame's motion at the pivot. The axles' springs
    act between beam end and axle, their dampers between the frame (or the beam end) and the
    axle. The beam's mass sits at the pivot."""
    cfg = b.meta["config"]
    axles = {a.name: a for a in cfg.axles}
    first = axles[g.axles[0]]
    unit = first.unit
    susp0 = first.suspension
    for side, sy, _ in b.sides:
        ys = sy * (susp0.track or first.track)
        ib = b.dof(f"beta_{g.name}" + (f"_{side}" if side else ""))
        pivot = b.unit_point(unit, g.pivot_x, ys)
        b.add_mass(pivot, g.mass)
        b.add_inertia({ib: 1.0}, g.inertia)
        for an in g.axles:
            end = add_rows((pivot, 1.0), ({ib: axles[an].x - g.pivot_x}, 1.0))
            b.upper[(an, side, "spring")] = end
            if g.dampers_on == "beam":
                b.upper[(an, side, "damper")] = end
    b.meta.setdefault("beams", {})[g.name] = {"pivot_x": g.pivot_x, "axles": list(g.axles),
                                              "dampers_on": g.dampers_on}


@register("groups", "independent")
def build_independent_group(b: ModelBuilder, g: Any, where: str) -> None:
    """Axles on independent suspensions, reported as one group: nothing to add."""


@register("groups", "tridem")
def build_tridem(b: ModelBuilder, g: Any, where: str) -> None:
    """Three axles on independent suspensions (an air tridem), reported as one group."""


# ---------------------------------------------------------------------------------- suspensions
def _elements(b: ModelBuilder, a: Any, where: str,
              top: Callable[[str, str | None, float, float], dict[int, float]],
              bottom: Callable[[str, str | None, float, float], dict[int, float]],
              xs: dict[str, float]) -> None:
    """Springs and dampers of an axle, per side: element rows ``top - bottom`` (extension
    positive when the unit moves away from the axle)."""
    s = a.suspension
    ts = s.track or a.track
    for side, sy, _ in b.sides:
        tag = f"{a.name}.{side}" if side else a.name
        for role, specs, listed in (("spring", s.all_springs(), s.springs),
                                    ("damper", s.all_dampers(), s.dampers)):
            for k, spec in enumerate(specs):
                comp = b.component(role, spec, f"{where}.suspension.{role}"
                                   + (f"s[{k}]" if listed else ""))
                row = add_rows((top(role, side, xs[role], sy * ts), 1.0),
                               (bottom(role, side, xs[role], sy * ts), -1.0))
                b.add_element(f"{tag}.{role}{k}", role, comp, row, a.name, side,
                              unit=a.unit)
                if role == "damper":
                    b.elements[-1].mount = top(role, side, xs[role], sy * ts)
    if s.roll_stiffness is not None:
        from truckdyn.components.springs import LinearSpring

        row = add_rows((b.unit_roll(a.unit), 1.0), ({b.axles[a.name].iph: 1.0}, -1.0))
        b.add_element(f"{a.name}.antiroll", "antiroll", LinearSpring(s.roll_stiffness), row,
                      a.name, unit=a.unit)


@register("suspensions", "leaf")
def build_leaf(b: ModelBuilder, a: Any, where: str) -> None:
    """Springs (any spring models) and dampers between the frame (or a balance beam's end)
    above the axle and the axle, at the suspension track (spatial); an optional anti-roll
    stiffness between the unit's and the axle's roll."""
    _elements(b, a, where,
              lambda role, side, x, y: b.upper_point(a.name, side, role, a.x + x, y),
              lambda role, side, x, y: b.axle_point(a.name, y),
              {"spring": 0.0, "damper": 0.0})


@register("suspensions", "air")
def build_air(b: ModelBuilder, a: Any, where: str) -> None:
    """Air springs and dampers on a rigid, massless trailing arm per side (its mass belongs to
    the axle's). The arm pivots on the frame at ``pivot_x`` from the axle; its point at ``x``
    moves by ``z_f(x_p) + (x - x_p)/(0 - x_p) (z_axle - z_f(x_p))``, so an air spring at
    ``spring_x`` sees the axle's motion relative to the frame times the lever ratio
    ``(spring_x - pivot_x)/(0 - pivot_x)``; its upper seat is on the frame at ``spring_x``.
    Without an ``arm`` the elements act at the axle, as in a leaf suspension."""
    arm = a.suspension.arm
    if arm is None:
        build_leaf(b, a, where)
        return
    xs = {"spring": arm.spring_x, "damper": arm.damper_x}

    def bottom(role: str, side: str | None, x: float, y: float) -> dict[int, float]:
        frame_p = b.unit_point(a.unit, a.x + arm.pivot_x, y)
        ratio = (x - arm.pivot_x) / (0.0 - arm.pivot_x)
        return add_rows((frame_p, 1.0 - ratio), (b.axle_point(a.name, y), ratio))

    _elements(b, a, where, lambda role, side, x, y: b.unit_point(a.unit, a.x + x, y), bottom,
              xs)


# ---------------------------------------------------------------------------------- tyres
@register("tires", "tire")
def build_tire(b: ModelBuilder, a: Any, where: str) -> None:
    """One tyre per side between the axle (or, rigid, the unit) at the track and the road;
    its contact lies ``position + x - x_cg(body)`` ahead of the towing unit's laden CG."""
    lead = b.units["body"]
    offset = b.units[a.unit].position + a.x - lead.x_cg
    tire = b.component("tire", a.tire, f"{where}.tire")
    for side, sy, track in b.sides:
        tag = f"{a.name}.{side}" if side else a.name
        b.contacts.append(Contact(f"{tag}.contact", offset, track,
                                  getattr(tire, "envelope_length", 0.0), sy * a.track))
        b.add_element(f"{tag}.tire", "tire", tire, b.axle_point(a.name, sy * a.track), a.name,
                      side, contact=len(b.contacts) - 1, unit=a.unit)


# ---------------------------------------------------------------------------------- cab, seat
@register("extras", "cab")
def build_cab(b: ModelBuilder, cab: Any, where: str) -> None:
    """A cab on mounts: heave ``z_cab`` at its CG and pitch ``theta_cab``; each mount's spring
    and damper act between the cab and the body at the mount's ``x`` (planar: the cab does not
    roll)."""
    izc = b.dof("z_cab")
    ithc = b.dof("theta_cab")
    b.add_mass({izc: 1.0}, cab.mass)
    b.add_inertia({ithc: 1.0}, cab.pitch_inertia)

    def cab_point(x: float, y: float = 0.0) -> dict[int, float]:
        return {izc: 1.0, ithc: x - cab.x}

    for k, mnt in enumerate(cab.mounts):
        row = add_rows((cab_point(mnt.x), 1.0), (b.unit_point("body", mnt.x), -1.0))
        w = f"{where}.mounts[{k}]"
        b.add_element(f"cab.mount{k}.spring", "cab_spring",
                      b.component("spring", mnt.spring, f"{w}.spring"), row, unit="body")
        if mnt.damper is not None:
            b.add_element(f"cab.mount{k}.damper", "cab_damper",
                          b.component("damper", mnt.damper, f"{w}.damper"), row, unit="body")
    b.points["cab"] = {izc: 1.0}
    b.meta["cab_point"] = cab_point


@register("extras", "seat")
def build_seat(b: ModelBuilder, s: Any, where: str) -> None:
    """Driver seat: heave ``z_seat`` (absolute) on a spring and damper mounted on the cab floor
    (with a cab) or on the body at ``(x, y)``."""
    isz = b.dof("z_seat")
    b.add_mass({isz: 1.0}, s.mass)
    cab_point = b.meta.get("cab_point")
    if cab_point is not None:
        mount = cab_point(s.x)
    else:
        mount = b.unit_point("body", s.x, s.y if b.spatial else 0.0)
    row = add_rows(({isz: 1.0}, 1.0), (mount, -1.0))  # extension = upper (seat) - lower
    b.add_element("seat.spring", "seat_spring", b.component("spring", s.spring, "seat.spring"),
                  row, unit="body")
    b.add_element("seat.damper", "seat_damper", b.component("damper", s.damper, "seat.damper"),
                  row, unit="body")
    b.points["seat"] = {isz: 1.0}
    b.points["seat_mount"] = mount
