"""The controllers as the engine sees them (arrays only) and their compiled updates.

Each actuator ``a`` writes the command of its controlled element ``el[a]`` (slot
:data:`~truckdyn.components.controlled.COMMAND_SLOT` of the packed row, which the element's own
kernel then follows, with its lag and limits). Its desired force (N, element frame, tension
positive) is ``F_d = gq[a] . q + gv[a] . q' + ga[a] . q'' + gz[a] . r`` (``r`` the road
elevations under the contacts, as the tyres see them) and the damper's relative velocity
``v_r = gr[a] . q'``. The command is, for a force device (``dev = 0``), ``clip(F_d, lo, hi)``;
for a variable damper (``dev = 1``) a coefficient in ``[lo, hi] = [c_min, c_max]``: on-off
(``mode = 1``) ``c_max`` when ``F_d v_r > 0`` (the damper can push the way the law asks) else
``c_min``; continuous (``mode = 0``) ``clip(F_d / v_r, c_min, c_max)`` when ``F_d v_r > 0`` else
``c_min`` (the clipped law of Karnopp et al. 1974); for a magnetorheological damper
(``dev = 2``, Bingham model ``F = (c0 + c0_i I) v + (fy + fy_i I) tanh(v / v0)``) a current in
``[0, i_max]``: on-off ``i_max`` or 0 by the same rule, continuous the current whose force is
``F_d`` at ``v_r`` (the model inverted), clipped, 0 where ``F_d v_r <= 0``; for a modified
Bouc-Wen MR damper (``dev = 3``) ``u_max`` where ``F_d v_r > 0``, else 0 (switched).

Timing: ``every[a] = 0``: a continuous-time controller, evaluated from the state of every
Runge-Kutta stage (no acceleration feedback, ``ga = 0``). ``every[a] = m > 0``: sampled at the
steps ``k`` with ``k mod m = 0`` (period ``m dt``) and held over the period (zero-order hold);
its acceleration sensor reads the last acceleration the engine evaluated (the end stage of the
previous step, with the command then held); ``F_d`` and ``v_r`` pass a first-order low-pass
filter discretised exactly for a held input, ``y_k = y_(k-1) + alpha (u_k - y_(k-1))``,
``alpha = 1 - exp(-T / tau_f)`` (``alpha = 1``: none) and a delay of ``nd[a]`` samples. A
linear filter on ``F_d`` equals the same filter on every sensor signal it is made of.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from truckdyn import _jitcache

_jitcache.refresh(__file__)


class ControlData(NamedTuple):
    """Actuators of a run (see the module docstring); ``na`` may be zero."""

    el: np.ndarray  # (na,) int64 controlled element
    every: np.ndarray  # (na,) int64 steps per sample, 0: continuous
    mode: np.ndarray  # (na,) int64 0 continuous, 1 on-off
    dev: np.ndarray  # (na,) int64 0 force, 1 variable damper
    lo: np.ndarray  # (na,) lower command limit (N or N s/m)
    hi: np.ndarray  # (na,) upper command limit
    gq: np.ndarray  # (na, n + 1) feedback rows (the last column: the sink slot, zero)
    gv: np.ndarray
    ga: np.ndarray
    gr: np.ndarray  # (na, n + 1) the damper's relative velocity row
    gz: np.ndarray  # (na, n_contacts) road feedback rows
    mp: np.ndarray  # (na, 5) MR damper model [c0, c0_i, fy, fy_i, 1/v0] (dev 2)
    ix: np.ndarray  # (na, w) int64 coordinates the rows use (padding: the sink slot n)
    nzr: np.ndarray  # (na,) int64 1 when the actuator has road feedback
    alpha: np.ndarray  # (na,) sensor filter coefficient (1: none)
    nd: np.ndarray  # (na,) int64 sensor delay, samples
    buf: np.ndarray  # (na, 2, L) delay lines of F_d and v_r (scratch, zeroed)
    fs: np.ndarray  # (na, 2) filter states (scratch, zeroed)
    pos: np.ndarray  # (na,) int64 delay-line positions (scratch)
    cc: np.ndarray  # (na, 5 + w) int64 [el, every, dev, mode, nzr, ix...]: what the
    cv: np.ndarray  # continuous controllers need, in two arrays (the engine's right-hand side
    # takes them as two arguments, not nineteen): cv (na, 7 + 3 (n + 1) + n_contacts) float
    # [lo, hi, mp (5), gq, gv, gr, gz]


#: first columns of the packed rows ``cc`` and ``cv``
CC_IX = 5
CV_G = 7


def no_control(n: int) -> ControlData:
    """No actuator (a passive vehicle with ``n`` coordinates)."""
    z = np.zeros(0, dtype=np.int64)
    e = np.zeros(0)
    r = np.zeros((0, n + 1))
    return ControlData(z, z.copy(), z.copy(), z.copy(), e, e.copy(), r, r.copy(), r.copy(),
                       r.copy(), np.zeros((0, 0)), np.zeros((0, 5)),
                       np.zeros((0, 1), dtype=np.int64), z.copy(), e.copy(), z.copy(),
                       np.zeros((0, 2, 1)), np.zeros((0, 2)), z.copy(),
                       np.zeros((0, CC_IX + 1), dtype=np.int64), np.zeros((0, CV_G + 3 * (n + 1))))


@njit(cache=True, inline="always")
def device_command(ctl: ControlData, a: int, fd: float, vr: float) -> float:
    """The command of actuator ``a``'s device for the desired force ``fd`` at relative
    velocity ``vr``."""
    return _command(ctl.dev[a], ctl.mode[a], ctl.lo[a], ctl.hi[a], ctl.mp[a, 0], ctl.mp[a, 1],
                    ctl.mp[a, 2], ctl.mp[a, 3], ctl.mp[a, 4], fd, vr)


@njit(cache=True, inline="always")
def _command(dev: int, mode: int, lo: float, hi: float, c0: float, c0i: float, fy: float,
             fyi: float, iv0: float, fd: float, vr: float) -> float:
    if dev == 3:  # switched (a modified Bouc-Wen MR damper)
        return hi if fd * vr > 0.0 else lo
    if dev == 2:
        if fd * vr > 0.0:
            if mode == 1:
                return hi
            sv = np.tanh(vr * iv0)
            den = c0i * vr + fyi * sv
            if den == 0.0:
                return lo
            i = (fd - c0 * vr - fy * sv) / den
            if i > hi:
                return hi
            if i < lo:
                return lo
            return i
        return lo
    if dev == 1:
        if fd * vr > 0.0:
            if mode == 1:
                return hi
            c = fd / vr
            if c > hi:
                return hi
            if c < lo:
                return lo
            return c
        return lo
    if fd > hi:
        return hi
    if fd < lo:
        return lo
    return fd


@njit(cache=True, inline="always")
def continuous_commands(cc: np.ndarray, cv: np.ndarray, q: np.ndarray, qd: np.ndarray,
                        zr: np.ndarray, par: np.ndarray) -> None:
    """Commands of the continuous controllers from one stage's state (written into ``par``),
    from the packed rows ``cc``, ``cv`` (see :class:`ControlData`)."""
    w = cc.shape[1] - CC_IX
    n1 = q.shape[0]
    nc = cv.shape[1] - CV_G - 3 * n1
    ov, orr, oz = CV_G + n1, CV_G + 2 * n1, CV_G + 3 * n1
    for a in range(cc.shape[0]):
        if cc[a, 1] != 0:
            continue
        fd = 0.0
        vr = 0.0
        for k in range(w):
            j = cc[a, CC_IX + k]
            fd += cv[a, CV_G + j] * q[j] + cv[a, ov + j] * qd[j]
            vr += cv[a, orr + j] * qd[j]
        if cc[a, 4] != 0:
            for c in range(nc):
                fd += cv[a, oz + c] * zr[c]
        par[cc[a, 0], 0] = _command(cc[a, 2], cc[a, 3], cv[a, 0], cv[a, 1], cv[a, 2],
                                    cv[a, 3], cv[a, 4], cv[a, 5], cv[a, 6], fd, vr)


@njit(cache=True, inline="always")
def sampled_commands(ctl: ControlData, step: int, q: np.ndarray, qd: np.ndarray,
                     qdd: np.ndarray, zr: np.ndarray, par: np.ndarray) -> None:
    """Commands of the sampled controllers due at ``step`` (filter, delay, zero-order hold);
    ``zr``: the road under the contacts now (the previous step's end stage)."""
    w = ctl.ix.shape[1]
    nc = ctl.gz.shape[1]
    nl = ctl.buf.shape[2]
    for a in range(ctl.el.shape[0]):
        m = ctl.every[a]
        if m == 0 or step % m != 0:
            continue
        fd = 0.0
        vr = 0.0
        for k in range(w):
            j = ctl.ix[a, k]
            fd += ctl.gq[a, j] * q[j] + ctl.gv[a, j] * qd[j] + ctl.ga[a, j] * qdd[j]
            vr += ctl.gr[a, j] * qd[j]
        if ctl.nzr[a] != 0:
            for c in range(nc):
                fd += ctl.gz[a, c] * zr[c]
        al = ctl.alpha[a]
        if al < 1.0:
            ctl.fs[a, 0] += al * (fd - ctl.fs[a, 0])
            ctl.fs[a, 1] += al * (vr - ctl.fs[a, 1])
            fd = ctl.fs[a, 0]
            vr = ctl.fs[a, 1]
        d = ctl.nd[a]
        if d > 0:
            k = ctl.pos[a]
            ctl.buf[a, 0, k] = fd
            ctl.buf[a, 1, k] = vr
            j = (k - d) % nl
            fd = ctl.buf[a, 0, j]
            vr = ctl.buf[a, 1, j]
            ctl.pos[a] = (k + 1) % nl
        par[ctl.el[a], 0] = device_command(ctl, a, fd, vr)
