"""Deterministic road events: bumps, potholes, steps, ramps and speed humps.

Each function returns an :class:`Event`, a frozen description whose :meth:`Event.height` gives
the elevation change (m) at any distance. Place it on a profile with :meth:`Event.on` (or
``profile.with_events(...)``), or alone on a flat road with :meth:`Event.alone`. ``at`` is always
the distance (m) where the event *starts*; ``length`` its extent along the road (m). ``track`` is
``None`` (both tracks), 0 (left) or 1 (right). Heights are positive up; a pothole's depth is
positive down.

Shapes (s = x - at, L = length, h = height):

- half-sine bump: ``h sin(pi s / L)`` on ``0 <= s <= L`` (slope jumps at the ends);
- cosine bump (haversine): ``h/2 (1 - cos(2 pi s / L))`` (smooth ends);
- pothole: a trapezoid of depth d, vertical walls when ``edge = 0``, else linear edges of
  horizontal length ``edge`` inside the length ``L``; ``shape="cosine"`` gives a smooth dip;
- step: ``h`` for ``s >= 0`` (sampled, a step is a ramp over one spacing on the grid);
- ramp: ``h s / L`` on ``0 <= s <= L``, then ``h`` (a change of level);
- speed hump (``shape``): ``"circular"`` arc of chord L and rise h (the round-top hump of the UK
  Highways (Road Humps) Regulations 1999 is 3.7 m long, 50-100 mm high), ``"sinusoidal"`` (the
  cosine profile), ``"parabolic"`` ``h (1 - (2 s / L - 1)^2)``, or ``"flat"`` (a speed table:
  ramps of length ``ramp`` up and down with a plateau between).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from truckdyn.errors import InputError
from truckdyn.road.profile import RoadProfile


@dataclass(frozen=True)
class Event:
    """A deterministic elevation change along the road.

    ``kind`` names the shape, ``params`` its dimensions (SI), ``at`` its start (m), ``extent``
    the distance (m) over which it differs from its final level, ``track`` None/0/1.
    """

    kind: str
    at: float
    extent: float
    params: dict[str, float] = field(default_factory=dict)
    track: int | None = None

    def height(self, x: np.ndarray) -> np.ndarray:
        """Elevation change (m) at distances ``x`` (m)."""
        s = np.asarray(x, dtype=float) - self.at
        return _SHAPES[self.kind](s, **self.params)

    def on(self, profile: RoadProfile) -> RoadProfile:
        """The profile with this event added on its track(s)."""
        tracks = range(profile.n_tracks) if self.track is None else [self.track]
        z = np.array(profile.z)
        for t in tracks:
            if t >= profile.n_tracks:
                raise InputError(f"event {self.kind} at {self.at:g} m: track {t} does not exist "
                                 f"(the profile has {profile.n_tracks} track(s))")
        if self.at + self.extent < profile.x0 or self.at > profile.x_end:
            raise InputError(f"event {self.kind} at {self.at:g} m lies outside the profile "
                             f"[{profile.x0:g}, {profile.x_end:g}] m")
        dz = self.height(profile.x)
        for t in tracks:
            z[t] += dz
        meta = dict(profile.meta)
        meta["events"] = [*meta.get("events", []), self.describe()]
        return profile.replace(z=z, meta=meta)

    def alone(self, length: float | None = None, dx: float = 0.01, before: float = 5.0,
              after: float = 5.0, n_tracks: int = 1, track_width: float | None = None,
              ) -> RoadProfile:
        """The event on a flat road from ``at - before`` to ``at + extent + after`` (or
        ``length`` m from ``at - before``), spacing ``dx``."""
        x0 = self.at - before
        total = self.extent + before + after if length is None else float(length)
        prof = flat_profile(total, dx, n_tracks=n_tracks, track_width=track_width, x0=x0)
        return self.on(prof)

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description (for metadata)."""
        d: dict[str, Any] = {"kind": self.kind, "at": self.at, **self.params}
        if self.track is not None:
            d["track"] = self.track
        return d


def flat_profile(length: float, dx: float, n_tracks: int = 1, track_width: float | None = None,
                 x0: float = 0.0) -> RoadProfile:
    """A perfectly flat road (z = 0) of ``length`` m at spacing ``dx`` m."""
    if not (length > 0.0) or not (dx > 0.0):
        raise InputError(f"flat profile: length {length!r} m and dx {dx!r} m must be positive")
    n = round(length / dx) + 1
    if n_tracks not in (1, 2):
        raise InputError(f"flat profile: n_tracks = {n_tracks!r} must be 1 or 2")
    if n_tracks == 2 and track_width is None:
        raise InputError("flat profile: two tracks need a track_width (m)")
    return RoadProfile(x0=x0, dx=dx, z=np.zeros((n_tracks, n)),
                       track_width=track_width if n_tracks == 2 else None,
                       meta={"method": "flat"})


# ---------------------------------------------------------------------- shapes (s = x - at)
def _in(s: np.ndarray, length: float) -> np.ndarray:
    return (s >= 0.0) & (s <= length)


def _half_sine(s: np.ndarray, height: float, length: float) -> np.ndarray:
    return np.where(_in(s, length), height * np.sin(math.pi * np.clip(s, 0, length) / length), 0.0)


def _cosine(s: np.ndarray, height: float, length: float) -> np.ndarray:
    sc = np.clip(s, 0, length)
    return np.where(_in(s, length), 0.5 * height * (1.0 - np.cos(2.0 * math.pi * sc / length)),
                    0.0)


def _pothole(s: np.ndarray, depth: float, length: float, edge: float) -> np.ndarray:
    if edge <= 0.0:
        return np.where((s >= 0.0) & (s < length), -depth, 0.0)
    up = np.clip(s / edge, 0.0, 1.0)
    down = np.clip((length - s) / edge, 0.0, 1.0)
    return -depth * np.minimum(up, down)


def _pothole_cos(s: np.ndarray, depth: float, length: float) -> np.ndarray:
    return -_cosine(s, depth, length)


def _step(s: np.ndarray, height: float) -> np.ndarray:
    return np.where(s >= 0.0, height, 0.0)


def _ramp(s: np.ndarray, height: float, length: float) -> np.ndarray:
    return height * np.clip(s / length, 0.0, 1.0)


def _circular(s: np.ndarray, height: float, length: float) -> np.ndarray:
    r = (0.25 * length * length + height * height) / (2.0 * height)
    c = s - 0.5 * length
    inside = _in(s, length)
    val = np.sqrt(np.maximum(r * r - c * c, 0.0)) - (r - height)
    return np.where(inside, np.maximum(val, 0.0), 0.0)


def _parabolic(s: np.ndarray, height: float, length: float) -> np.ndarray:
    u = 2.0 * s / length - 1.0
    return np.where(_in(s, length), height * (1.0 - u * u), 0.0)


def _flat_top(s: np.ndarray, height: float, length: float, ramp: float) -> np.ndarray:
    up = np.clip(s / ramp, 0.0, 1.0)
    down = np.clip((length - s) / ramp, 0.0, 1.0)
    return np.where(_in(s, length), height * np.minimum(up, down), 0.0)


_SHAPES: dict[str, Callable[..., np.ndarray]] = {
    "half_sine_bump": _half_sine, "cosine_bump": _cosine, "pothole": _pothole,
    "pothole_cosine": _pothole_cos, "step": _step, "ramp": _ramp,
    "speed_hump_circular": _circular, "speed_hump_sinusoidal": _cosine,
    "speed_hump_parabolic": _parabolic, "speed_hump_flat": _flat_top,
}


# ---------------------------------------------------------------------- public constructors
def _pos(name: str, value: float, kind: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise InputError(f"{kind}: {name} = {value!r} must be a positive number (m)")
    return v


def _fin(name: str, value: float, kind: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{kind}: {name} = {value!r} must be a finite number (m)")
    return v


def _track(track: int | None, kind: str) -> int | None:
    if track is None:
        return None
    if track not in (0, 1):
        raise InputError(f"{kind}: track {track!r} must be None (both), 0 (left) or 1 (right)")
    return int(track)


def _height_length(k: str, height: float, length: float, at: float,
                   track: int | None) -> Event:
    """An event of kind ``k`` given by its height and length (checked)."""
    L = _pos("length", length, k)
    return Event(k, _fin("at", at, k), L, {"height": _fin("height", height, k), "length": L},
                 _track(track, k))


def half_sine_bump(height: float, length: float, at: float, track: int | None = None) -> Event:
    """Half-sine bump ``h sin(pi (x - at)/L)`` of height ``height`` and length ``length`` (m)."""
    return _height_length("half_sine_bump", height, length, at, track)


def cosine_bump(height: float, length: float, at: float, track: int | None = None) -> Event:
    """Cosine (haversine) bump ``h/2 (1 - cos(2 pi (x - at)/L))`` (m)."""
    return _height_length("cosine_bump", height, length, at, track)


def pothole(depth: float, length: float, at: float, edge: float = 0.0, shape: str = "box",
            track: int | None = None) -> Event:
    """Pothole of ``depth`` (m, positive down) and ``length`` (m).

    ``shape="box"``: vertical walls (``edge = 0``) or linear edges of horizontal length ``edge``;
    ``shape="cosine"``: a smooth cosine dip.
    """
    k = "pothole"
    L = _pos("length", length, k)
    d = _pos("depth", depth, k)
    if shape == "cosine":
        return Event("pothole_cosine", _fin("at", at, k), L, {"depth": d, "length": L},
                     _track(track, k))
    if shape != "box":
        raise InputError(f"pothole: shape {shape!r} unknown (expected box or cosine)")
    e = float(edge)
    if not (0.0 <= e <= 0.5 * L):
        raise InputError(f"pothole: edge = {edge!r} m must be between 0 and length/2")
    return Event(k, _fin("at", at, k), L, {"depth": d, "length": L, "edge": e}, _track(track, k))


def step(height: float, at: float, track: int | None = None) -> Event:
    """Step of ``height`` (m; negative for a step down) at distance ``at`` (m)."""
    k = "step"
    return Event(k, _fin("at", at, k), 0.0, {"height": _fin("height", height, k)},
                 _track(track, k))


def ramp(height: float, length: float, at: float, track: int | None = None) -> Event:
    """Linear change of level by ``height`` (m) over ``length`` (m), starting at ``at``."""
    return _height_length("ramp", height, length, at, track)


def speed_hump(height: float, length: float, at: float, shape: str = "circular",
               ramp: float | None = None, track: int | None = None) -> Event:
    """Speed hump of ``height`` and ``length`` (m); ``shape`` circular, sinusoidal, parabolic or
    flat (a speed table with ramps of length ``ramp`` m, default length/4)."""
    k = "speed_hump"
    L = _pos("length", length, k)
    h = _pos("height", height, k)
    a = _fin("at", at, k)
    tr = _track(track, k)
    if shape in ("circular", "sinusoidal", "parabolic"):
        return Event(f"speed_hump_{shape}", a, L, {"height": h, "length": L}, tr)
    if shape == "flat":
        r = 0.25 * L if ramp is None else _pos("ramp", ramp, k)
        if r > 0.5 * L:
            raise InputError(f"speed_hump: ramp = {r:g} m must be at most length/2")
        return Event("speed_hump_flat", a, L, {"height": h, "length": L, "ramp": r}, tr)
    raise InputError(f"speed_hump: shape {shape!r} unknown "
                     "(expected circular, sinusoidal, parabolic or flat)")


EVENT_FUNCTIONS: dict[str, Callable[..., Event]] = {
    "half-sine-bump": half_sine_bump, "cosine-bump": cosine_bump, "pothole": pothole,
    "step": step, "ramp": ramp, "speed-hump": speed_hump,
}
"""Event constructors by their CLI name."""
