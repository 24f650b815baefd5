"""LQR on the quarter truck: the time-domain cost over a long random road against the cost of
the closed loop from its Lyapunov equation; the closed loops built are stable.

The road is a first-order (Ornstein-Uhlenbeck) process along the road, ``z_(k+1) = phi z_k +
sigma N(0, 1)``, ``phi = exp(-a dx)``, on a grid ``dx`` (white slope with a low-frequency
cut-off, stationary; the classic road model of Dodds & Robson, J. Sound Vib. 31 (1973)
175-183, with waviness 2 and a cut-off). The engine interpolates it linearly, so the road's
vertical velocity under the tyre is piecewise constant over ``dx / u``: for the quarter truck's
frequencies (< 20 Hz, against ``u / dx = 400 Hz``) and ``a dx << 1`` it is
``r' = -beta r + w`` with ``beta = a u`` and white noise ``w`` of two-sided intensity
``S = u sigma^2 / dx`` (``E[w(t) w(t')] = S delta(t - t')``). With the augmented state
``z = [q, q', r]`` the closed loop ``z' = F z + b w`` has the stationary covariance ``P`` of
``F P + P F^T + S b b^T = 0`` and the cost ``J = sum_i w_i c_i P c_i^T + rho K P K^T``
(Anderson & Moore, *Optimal Control*, 1990, ch. 2). The time-domain average over 800 s has a
statistical error of about 3 % (correlation times under 0.3 s): 10 % is the tolerance.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from truckdyn.road.profile import RoadProfile
from truckdyn.solve.simulate import simulate
from truckdyn.solve.statespace import linear_system

from .test_control import quarter

WEIGHTS = {"accel:cg": 1.0, "tire_force:front.tire": 1.0 / 3000.0**2,
           "deflection:front.damper0": 1.0 / 0.03**2}
RHO = 1.0 / 4000.0**2


def lqr_quarter() -> object:
    return quarter([{"law": "lqr", "dampers": ["front"], "weights": WEIGHTS,
                     "force_weight": RHO}])


CUT = 0.05  # 1/m: the road's cut-off a (0.16 Hz at 20 m/s, below the body mode)


def lyapunov_cost(model: object, speed: float, sigma: float, dx: float) -> float:
    passive = quarter()
    s = linear_system(passive)
    n = s.n_dof
    act = model.controls[0]  # type: ignore[attr-defined]
    kq, kv = act.feedback.gq, act.feedback.gv
    kr = np.zeros(1) if act.feedback.gz is None else act.feedback.gz
    minv = np.linalg.inv(s.M)
    g = act.rel
    # z = [q, q', r]: q'' = M^-1 (-K q - C q' + K_r r - g u), u = kq q + kv q' + kr r
    f = np.zeros((2 * n + 1, 2 * n + 1))
    f[:n, n:2 * n] = np.eye(n)
    f[n:2 * n, :n] = -minv @ (s.K + np.outer(g, kq))
    f[n:2 * n, n:2 * n] = -minv @ (s.C + np.outer(g, kv))
    f[n:2 * n, 2 * n] = (minv @ s.Kr)[:, 0] - minv @ g * kr[0]
    assert np.allclose(s.Cr, 0.0)  # the tyre has no damping: white road velocity is fine
    f[2 * n, 2 * n] = -CUT * speed
    b = np.zeros(2 * n + 1)
    b[2 * n] = 1.0
    intensity = speed * sigma**2 / dx
    p = solve_continuous_lyapunov(f, -intensity * np.outer(b, b))
    acc = f[n:2 * n]  # q'' as a row over z
    iz = passive.dofs.index("z")
    it = [e.name for e in passive.elements].index("front.tire")
    idp = [e.name for e in passive.elements].index("front.damper0")
    kt = s.k[it]
    rows = {"accel:cg": acc[iz],
            "tire_force:front.tire": -kt * np.concatenate([s.G[it], np.zeros(n), [-1.0]]),
            "deflection:front.damper0": np.concatenate([s.G[idp], np.zeros(n), [0.0]])}
    u = np.concatenate([kq, kv, kr])
    cost = sum(w * rows[k] @ p @ rows[k] for k, w in WEIGHTS.items())
    return float(cost + RHO * u @ p @ u)


def test_lqr_closed_loop_is_stable_and_better_than_passive() -> None:
    m = lqr_quarter()
    s = linear_system(m)  # the controlled vehicle is linear: its K, C hold the feedback
    n = s.n_dof
    a = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(s.M, s.K), -np.linalg.solve(s.M, s.C)]])
    assert np.max(np.linalg.eigvals(a).real) < 0.0
    # the optimum is no worse than the passive suspension (u = 0 is a feasible control)
    sig, dx, u = 1e-3, 0.05, 20.0
    passive_cost = lyapunov_cost(quarter([{"law": "skyhook", "dampers": ["front"],
                                           "gain": 0.0}]), u, sig, dx)
    assert lyapunov_cost(m, u, sig, dx) < passive_cost


def test_lqr_time_domain_cost_matches_the_lyapunov_cost() -> None:
    m = lqr_quarter()
    speed, dx, sigma, dur = 20.0, 0.05, 1e-3, 800.0
    rng = np.random.default_rng(7)
    npts = int((speed * dur + 40.0) / dx)
    phi = np.exp(-CUT * dx)
    noise = sigma * rng.standard_normal(npts)
    z = np.zeros(npts)
    for k in range(1, npts):
        z[k] = phi * z[k - 1] + noise[k]
    road = RoadProfile(x0=0.0, dx=dx, z=z[None, :], meta={"class": "first-order"})
    ds = simulate(m, road, speed, duration=dur, dt=1e-3, output_dt=4e-3)
    keep = ds.time.values > 10.0
    acc = ds.accel_cg.values[keep]
    tf = (ds.tire_force.values[:, 0] - ds.tire_force.values[0, 0])[keep]
    d = ds.deflection.sel(element="front.damper0").values[keep]
    u = ds.control_command.values[keep, 0]
    j_time = float(np.mean(WEIGHTS["accel:cg"] * acc**2
                           + WEIGHTS["tire_force:front.tire"] * tf**2
                           + WEIGHTS["deflection:front.damper0"] * d**2 + RHO * u**2))
    j_lyap = lyapunov_cost(m, speed, sigma, dx)
    assert abs(j_time - j_lyap) < 0.10 * j_lyap, (j_time, j_lyap)
