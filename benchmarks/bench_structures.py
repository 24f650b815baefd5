"""Vehicles on structures in the engine, side by side with a plain Newmark solution
(run: python benchmarks/bench_structures.py).

Prints, on one machine:

* the five-axle tractor-semitrailer (``five-axle-artic-planar``: leaf steer axle, levelled air
  springs elsewhere) crossing the 25 m simply supported bridge (40 elements, modes up to
  500 Hz) at 90 km/h: the whole ``simulate`` call after compilation (target < 20 ms);
* the spatial three-axle truck (``three-axle-balanced-spatial``) over a 100 m pavement strip on
  a Kelvin foundation at 72 km/h with the modes below 100, 300 and 600 Hz: the peak deflection
  under the wheels against the finest, and the speed over real time (target >= 100 x with
  enough modes for 1 %);
* the same bridge crossing by the linear equivalent of the artic, integrated by a plain
  NumPy/SciPy Newmark scheme (average acceleration; the coupled mass, damping and stiffness
  matrices assembled at every step from the mode shapes at the tyres, one linear solve per step,
  the way a researcher writes it) and by ``simulate``: the mid-span deflection of both and the
  ratio of their times.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from truckdyn.solve.simulate import crossing, simulate
from truckdyn.solve.statespace import linear_system
from truckdyn.structure import load_structure
from truckdyn.vehicle import load_vehicle

BRIDGE = {"structure": {"type": "beam", "start": 0.0, "length": 25.0, "E": 3.5e10,
                        "I": 1.3901, "mass_per_length": 18358.0, "damping_ratio": 0.03,
                        "supports": [0.0, 25.0], "elements": 40, "max_frequency": "500 Hz"}}


def strip(f_max: float) -> dict:
    return {"structure": {"type": "beam", "start": 0.0, "length": 100.0, "width": 2.5,
                          "layers": [{"thickness": 0.2, "E": 5e9, "density": 2400.0}],
                          "supports": [], "elements": 800, "max_frequency": f"{f_max} Hz",
                          "foundation": {"type": "kelvin", "k": 1.25e8, "c": 2.5e5}}}


def best_of(fn, n: int = 5) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def newmark_crossing(model, br, speed: float, start: float, distance: float, dt: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Mid-span deflection of a linear vehicle crossing ``br`` by Newmark (average acceleration)
    on the coupled system ``[q, eta]``: a plain NumPy implementation, independent of the engine.

    Vehicle: ``M q'' + C q' + K q = tyre terms`` from its linear system; each tyre ``e`` with
    stiffness ``k_e``, damping ``c_e`` and row ``g_e`` sees the deflection ``w_c = phi(X_c) .
    eta`` of the bridge at its contact; the tyre force couples ``q`` and ``eta``.
    """
    s = linear_system(model)
    n, nm = s.n_dof, br.n_modes
    offs = np.array([c.offset for c in model.contacts])
    tires = [i for i, e in enumerate(s.elements) if e.role == "tire"]
    k_t = s.k[tires]
    c_t = s.c[tires]
    g_t = s.G[tires]  # (nt, n)
    cont = [s.elements[i].contact for i in tires]
    k_v = s.K - g_t.T @ (k_t[:, None] * g_t)  # the vehicle without its tyres
    c_v = s.C - g_t.T @ (c_t[:, None] * g_t)
    s_start = start - offs.max()
    nsteps = int(np.ceil(distance / speed / dt))
    mid = br.midspan_stations[0]
    rec = br.recovery["displacement"].matrix[mid]
    om2 = br.omega**2
    dmp = br.damping
    big_m = np.zeros((n + nm, n + nm))
    big_m[:n, :n] = s.M
    big_m[n:, n:] = np.eye(nm)
    u = np.zeros(n + nm)
    v = np.zeros(n + nm)

    def matrices(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # tyre i: deflection g_i q - phi_i eta, rate g_i q' - phi_i eta' - u dphi_i eta, so with
        # B = [g, -phi] and Bd = [0, -u dphi] over [q, eta]: K = diag(K_v, Omega^2) + B^T k B
        # + B^T c Bd, C = diag(C_v, D) + B^T c B; the static tyre loads press on the bridge
        x = s_start + speed * t + offs[cont] - br.start
        phi = br.shapes(x)  # (nt, nm), zero off the bridge
        dphi = br.shapes(x, derivative="dw")
        b = np.hstack([g_t, -phi])
        bd = np.hstack([np.zeros_like(g_t), -speed * dphi])
        kk = np.zeros((n + nm, n + nm))
        cc = np.zeros((n + nm, n + nm))
        kk[:n, :n] = k_v
        cc[:n, :n] = c_v
        kk[n:, n:] = np.diag(om2)
        cc[n:, n:] = dmp
        kk += b.T @ (k_t[:, None] * b) + b.T @ (c_t[:, None] * bd)
        cc += b.T @ (c_t[:, None] * b)
        f = np.zeros(n + nm)
        f[n:] = phi.T @ s.f_static[tires]
        return kk, cc, f

    kk, cc, f = matrices(0.0)
    a = np.linalg.solve(big_m, f - cc @ v - kk @ u)
    out = np.zeros(nsteps + 1)
    ts = np.arange(nsteps + 1) * dt
    for i in range(1, nsteps + 1):
        kk, cc, f = matrices(ts[i])
        keff = big_m * (4 / dt**2) + cc * (2 / dt) + kk
        rhs = f + big_m @ (4 / dt**2 * u + 4 / dt * v + a) + cc @ (2 / dt * u + v)
        un = np.linalg.solve(keff, rhs)
        vn = 2 / dt * (un - u) - v
        a = 4 / dt**2 * (un - u) - 4 / dt * v - a
        u, v = un, vn
        out[i] = rec @ u[n:]
    return ts, out


def main() -> None:
    print(f"python {sys.version.split()[0]}")
    # ---- the artic over the bridge
    artic = load_vehicle("five-axle-artic-planar")
    br = load_structure(BRIDGE)
    v = 90 / 3.6
    start, dist = crossing(artic, [br])
    run = lambda: simulate(artic, "flat", v, distance=dist, dt=4e-3, structure=br)  # noqa: E731
    ds = run()
    t = best_of(run)
    print(f"\nfive-axle-artic-planar over the 25 m bridge (40 elements, {br.n_modes} modes to "
          f"{br.frequencies_hz[-1]:.0f} Hz) at 90 km/h, {float(ds.time[-1]):.2f} s:")
    print(f"  simulate {t * 1e3:6.1f} ms (target < 20 ms)  dt 4 ms")

    # ---- the three-axle truck over a pavement strip
    truck = load_vehicle("three-axle-balanced-spatial")
    u = 72 / 3.6
    print("\nthree-axle-balanced-spatial over a 100 m pavement strip on a Kelvin foundation "
          "at 72 km/h:")
    peaks = {}
    for f_max in (100.0, 300.0, 600.0):
        st = load_structure(strip(f_max))
        start, dist = crossing(truck, [st])
        run = lambda st=st, dist=dist: simulate(truck, "flat", u, distance=dist,  # noqa: E731
                                                dt=4e-3, structure=st)
        ds = run()
        t = best_of(run, 3)
        w = ds["structure_deflection_at_contact"].values if \
            "structure_deflection_at_contact" in ds else ds["structure_displacement"].values
        peaks[f_max] = (st.n_modes, float(-w.min()), float(ds.time[-1]) / t, t)
    ref = peaks[600.0][1]
    for f_max, (nm, pk, x, t) in peaks.items():
        print(f"  modes < {f_max:4.0f} Hz: {nm:4d} modes, peak deflection {pk * 1e3:.4f} mm "
              f"({(pk / ref - 1) * 100:+.2f} % of the 600 Hz run), {t * 1e3:6.1f} ms, "
              f"{x:6.0f} x real time")

    # ---- the plain Newmark solution of the same coupled system
    lin = load_vehicle("five-axle-artic-planar-linear")
    br2 = load_structure(BRIDGE)
    start, dist = crossing(lin, [br2])
    dt_nm = 1e-3
    t0 = time.perf_counter()
    tn, wn = newmark_crossing(lin, br2, v, start, dist, dt_nm)
    t_nm = time.perf_counter() - t0
    run = lambda: simulate(lin, "flat", v, distance=dist, dt=1e-3, output_dt=1e-3,  # noqa: E731
                           structure=br2, start=start)
    ds = run()
    t_eng = best_of(run)
    mid = int(br2.midspan_stations[0])
    we = np.interp(tn, ds["time"].values, ds["structure_displacement"].values[:, mid])
    err = np.max(np.abs(we - wn)) / np.max(np.abs(wn))
    print(f"\nthe linear artic over the bridge at 1 ms ({tn.size - 1} steps, {br2.n_modes} "
          "modes):")
    print(f"  NumPy/SciPy Newmark {t_nm * 1e3:8.1f} ms   simulate {t_eng * 1e3:6.1f} ms   "
          f"ratio {t_nm / t_eng:6.0f} x; mid-span deflections agree to {err * 100:.2f} % of "
          "the peak")


if __name__ == "__main__":
    main()
