"""Linear-quadratic regulator (LQR) for active suspensions, from truckdyn's linear state space.

The (linearised) passive vehicle (:func:`truckdyn.solve.statespace.linear_system`:
``M q'' + C q' + K q = K_r r + C_r r' - G_u^T u``, one force ``u_a`` per actuator in the element
frame, tension positive, ``G_u`` the dampers' rows) is driven by the road ``r`` under its
contacts, modelled for the design as white-noise velocity with a low-frequency cut-off,
``r' = -beta r + w`` (Dodds & Robson, J. Sound Vib. 31 (1973) 175-183: waviness 2;
``beta = 2 pi`` :data:`ROAD_CUTOFF_HZ`), each contact on its own. With the state
``z = [q, q', r]`` (``z' = A z + B u + B_w w``) the regulator minimises

    J = E[ sum_i w_i y_i^2 + rho sum_a u_a^2 ],    y = C_y z + E_y u

over the outputs ``y_i`` named in ``weights`` (any output of
:func:`truckdyn.solve.statespace.output_names`: ``accel:cg``, ``deflection:<damper>``,
``tire_force:<tyre>`` ...; an acceleration depends on ``u`` directly, ``E_y = -Y_a M^-1 G_u^T``)
with ``rho`` the entry's ``force_weight``. With ``Q = C_y^T W C_y``, ``N = C_y^T W E_y``,
``R = E_y^T W E_y + rho I`` the optimal feedback is ``u = -K z``, ``K = R^-1 (B^T P + N^T)``,
``P`` the stabilising solution of ``A^T P + P A - (P B + N) R^-1 (B^T P + N^T) + Q = 0``
(Anderson & Moore, *Optimal Control: Linear Quadratic Methods*, 1990, ch. 2-3; for vehicle
suspensions Hrovat, "Survey of advanced suspension developments and related optimal control
applications", Automatica 33 (1997) 1781-1817). The feedback on ``r`` with that on ``q`` is a
feedback on the tyres' deflections: without it the regulator, designed for a road at rest,
would hold the body at its static height against every long wave of the road. Every state is
taken as measured (no estimator). A nonlinear passive vehicle is linearised first (describing
functions, :func:`truckdyn.solve.statespace.frequency_model`).
"""

from __future__ import annotations

import math

import numpy as np

from truckdyn.control.laws import Feedback, LawContext, LawSpec, register
from truckdyn.errors import InputError

#: the road model's cut-off in the design (Hz): below the vehicles' body modes (~1 Hz)
ROAD_CUTOFF_HZ = 0.1


def design(ctx: LawContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(K, A, B)`` of the entry (``u = -K z``, ``z = [q, q', r]``)."""
    from scipy.linalg import solve_continuous_are

    from truckdyn.solve.statespace import frequency_model, linear_system, output_matrices

    e = ctx.entry
    w = ctx.where
    if ctx.entry.gain is not None:
        raise InputError(f"{w}.gain: law 'lqr' has weights and force_weight, not a gain")
    if not e.weights:
        raise InputError(f"{w}.weights: law 'lqr' needs the weights of its outputs "
                         "(e.g. weights = {{ 'accel:cg' = 1.0 }})")
    if e.force_weight is None:
        raise InputError(f"{w}.force_weight: law 'lqr' needs the weight of the actuator "
                         "forces (1/N^2)")
    for name, val in e.weights.items():
        if not (math.isfinite(val) and val >= 0):
            raise InputError(f"{w}.weights.{name}: must be finite and >= 0, got {val!r}")
    lin, _ = frequency_model(ctx.model, linearize=True)
    s = linear_system(lin)
    n, nc = s.n_dof, s.n_contacts
    try:
        om = output_matrices(s, list(e.weights))
    except InputError as exc:
        raise InputError(f"{w}.weights: {exc}") from None
    beta = 2.0 * math.pi * ROAD_CUTOFF_HZ
    minv = np.linalg.inv(s.M)
    a21, a22 = -minv @ s.K, -minv @ s.C
    a2r = minv @ (s.Kr - beta * s.Cr)
    m = 2 * n + nc
    a = np.zeros((m, m))
    a[:n, n:2 * n] = np.eye(n)
    a[n:2 * n, :n] = a21
    a[n:2 * n, n:2 * n] = a22
    a[n:2 * n, 2 * n:] = a2r
    a[2 * n:, 2 * n:] = -beta * np.eye(nc)
    gu = np.array([sn.rel for sn in ctx.sensors]).T  # (n, na)
    bu = np.zeros((m, gu.shape[1]))
    bu[n:2 * n] = -minv @ gu
    cy = np.hstack([om.Yq + om.Ya @ a21, om.Yv + om.Ya @ a22,
                    om.Yr + om.Ya @ a2r - beta * om.Yrd])
    ey = om.Ya @ bu[n:2 * n]
    wm = np.diag(np.array(list(e.weights.values()), dtype=float))
    q = cy.T @ wm @ cy
    nn = cy.T @ wm @ ey
    r = ey.T @ wm @ ey + float(e.force_weight) * np.eye(gu.shape[1])
    try:
        p = solve_continuous_are(a, bu, q, r, s=nn)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError(f"{w}.weights: no stabilising LQR solution ({exc})") from None
    k = np.linalg.solve(r, bu.T @ p + nn.T)
    return k, a, bu


def build(ctx: LawContext) -> list[Feedback]:
    k, _, _ = design(ctx)
    n = ctx.model.n_dof
    return [Feedback(-k[i, :n], -k[i, n:2 * n], ctx.zeros(), -k[i, 2 * n:])
            for i in range(len(ctx.sensors))]


register(LawSpec("lqr", build, linear=True, gain_unit="",
                 doc="u = -K x from the Riccati equation (Anderson & Moore 1990)"))
