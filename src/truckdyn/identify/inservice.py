"""In-service identification: linear-equivalent suspension parameters of a known vehicle from
accelerations (and deflections) measured while it drives over an unknown road.

Method (theory, sources and the justification of the choices: ``docs/theory/inservice.md``).
The road is not measured, so the fit uses *transmissibilities*, ratios of measured responses
that do not depend on it. With ``n_t`` road tracks (1 planar, 2 spatial) every output obeys
``Y(f) = H_y(f; theta, u) Z(f)`` with ``H`` the track responses of the linear state space at the
speed ``u`` (:func:`truckdyn.solve.frequency.frequency_response`, axle delays folded in). Taking
``n_t`` reference signals ``x`` (default: the first axle's heave, and roll for two tracks)
eliminates ``Z``:

    Y(f) = T(f; theta) X(f),       T = H_y H_x^-1.

``T`` is estimated from the record by the H1 estimator ``T^ = S_yx S_xx^-1`` on Welch-averaged
cross-spectra (Hann windows, 50 % overlap; Bendat & Piersol, *Random Data*, 4th ed., Wiley 2010: the
estimates of frequency-response functions and their statistical errors), with the random
error of each line ``E|T^ - T|^2 = S_nn [S_xx^-1]_ii / n_d`` (``S_nn`` the
part of ``S_yy`` not coherent with the references, ``n_d`` the number of independent averages).
The parameters minimise the weighted frequency-domain output error (Ljung, *System
Identification*, 2nd ed., 1999, prediction-error methods in the frequency domain; Pintelon &
Schoukens, *System Identification: A Frequency Domain Approach*, 2nd ed., 2012)

    V(theta) = sum_lines sum_y |T_y(f; theta) - T^_y(f)|^2 / E|T^_y - T_y|^2

where the model ``T_y(f; theta)`` is what the estimate converges to for the model
(:func:`expected_transmissibility`: the model's cross-spectra smoothed by the Hann window's
spectral window, which removes the leakage bias of delayed responses), over the band's lines
where the (multiple) coherence of ``y`` with the references is at least ``min_coherence``,
every second Welch line (the Hann window correlates neighbouring lines by
-2/3, lines two apart by 1/6). It is solved by ``scipy.optimize.least_squares`` in
``log theta`` (positive parameters, relative steps). The covariance is the Gauss-Newton one,
``s^2 (J^T J)^-1`` with ``s^2 = max(1, V / (N - p))`` (a misfit larger than the stated random
error widens the uncertainty; Seber & Wild, *Nonlinear Regression*, 1989, ch. 2), mapped to
``theta`` by the delta method.

Parameters are groups of element constants (:func:`parameter_groups`): per axle the
suspension stiffness ``k:<axle>`` (sum of ``k`` of the axle's spring and damper elements, N/m)
and damping ``c:<axle>`` (sum of ``c``, N s/m), both sides of a spatial axle together;
``k:seat``/``c:seat`` and ``k:cab``/``c:cab`` when the vehicle has them; the tyre stiffness
``k_tire:<axle>`` on request. A group scales its elements by one factor, so the split between
elements (e.g. the spring's and the damper's share of a linearised axle) is the nominal one.
Masses and geometry are known (the *known topology*); a nonlinear vehicle is replaced by its
linear equivalent first (:func:`truckdyn.solve.statespace.frequency_model`).

Identifiability: a parameter is flagged (``identifiable = False`` with the reason) and held at
its nominal value, the others being refitted, instead of being reported with a meaningless
value, when the exact transmissibilities ``H_y H_x^-1`` do not determine it (relative standard
error above :data:`MAX_REL_STD` from their Jacobian at the nominal values, before the fit), or
when after the fit its relative standard error exceeds :data:`MAX_REL_STD` or its correlation
with another exceeds :data:`MAX_CORRELATION` in magnitude (:func:`identifiability_flags`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from truckdyn.errors import InputError
from truckdyn.identify.measurements import Measurements
from truckdyn.solve.statespace import (
    LinearSystem,
    frequency_model,
    linear_system,
    with_element_kc,
)
from truckdyn.vehicle.model import VehicleModel

#: default analysis band (Hz): body modes from 0.5 Hz to beyond the wheel hop
DEFAULT_BAND = (0.5, 25.0)
#: default Welch segment length (s): 0.12 Hz resolution at 8.192 s
DEFAULT_SEGMENT = 8.0
#: lines with a (multiple) coherence below this are not fitted
MIN_COHERENCE = 0.5
#: relative standard error above which a parameter is flagged not identifiable
MAX_REL_STD = 0.5
#: correlation magnitude above which a pair of parameters is flagged
MAX_CORRELATION = 0.99
#: half width (Welch bins) and sub-steps per bin of the spectral-window model of the H1 estimate
KERNEL_BINS = 4
KERNEL_SUBSTEPS = 8
#: equivalent-number-of-averages factor of 50 %-overlapped Hann segments (Welch 1967)
WELCH_HANN_50 = 1.0 / 1.056


@dataclass(frozen=True)
class ParameterGroup:
    """One identified constant: ``kind`` ``"k"`` (N/m) or ``"c"`` (N s/m) of ``elements``
    (indices into the model's elements); ``nominal`` is the sum over them."""

    name: str
    kind: str
    elements: tuple[int, ...]
    nominal: float

    @property
    def unit(self) -> str:
        return "N/m" if self.kind == "k" else "N*s/m"


def _group_key(role: str, axle: str | None) -> str | None:
    if role == "tire":
        return f"tire:{axle}"
    if role.startswith("seat_"):
        return "seat"
    if role.startswith("cab_"):
        return "cab"
    if role in ("spring", "damper"):
        return str(axle)
    return None


def parameter_groups(model: VehicleModel | LinearSystem, tires: bool = False
                     ) -> list[ParameterGroup]:
    """The parameters of a vehicle (module docstring), in element order; tyres only when
    ``tires``."""
    s = model if isinstance(model, LinearSystem) else linear_system(
        frequency_model(model, linearize=True)[0])
    keys: dict[str, list[int]] = {}
    for i, e in enumerate(s.elements):
        key = _group_key(e.role, e.axle)
        if key is not None:
            keys.setdefault(key, []).append(i)
    out = []
    for key, idx in keys.items():
        if key.startswith("tire:"):
            if tires:
                kk = float(sum(s.k[i] for i in idx))
                if kk > 0:
                    out.append(ParameterGroup(f"k_tire:{key[5:]}", "k", tuple(idx), kk))
            continue
        for kind, vals in (("k", s.k), ("c", s.c)):
            tot = float(sum(vals[i] for i in idx))
            if tot > 0:
                out.append(ParameterGroup(f"{kind}:{key}", kind, tuple(idx), tot))
    return out


def scaled_kc(s: LinearSystem, groups: Sequence[ParameterGroup], values: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Element ``(k, c)`` with every group scaled to its value in ``values``."""
    k = s.k.copy()
    c = s.c.copy()
    for g, v in zip(groups, values, strict=True):
        f = float(v) / g.nominal
        arr = k if g.kind == "k" else c
        for i in g.elements:
            arr[i] = (s.k if g.kind == "k" else s.c)[i] * f
    return k, c


def apply_parameters(model: VehicleModel, values: Mapping[str, float],
                     where: str = "parameters") -> VehicleModel:
    """The linear equivalent of ``model`` with the named parameters (``{"k:front": 9e5}``, SI)
    set; unknown names are refused."""
    lin, _ = frequency_model(model, linearize=True)
    s = linear_system(lin)
    groups = {g.name: g for g in parameter_groups(s, tires=True)}
    chosen, vals = [], []
    for name, v in values.items():
        if name not in groups:
            raise InputError(f"{where}: unknown parameter {name!r} (known: {', '.join(groups)})")
        fv = float(v)
        if not (math.isfinite(fv) and fv > 0.0):
            raise InputError(f"{where}: {name} = {v!r}: must be a positive number")
        chosen.append(groups[name])
        vals.append(fv)
    k, c = scaled_kc(s, chosen, np.array(vals))
    elems = []
    for e, ki, ci, k0, c0 in zip(lin.elements, k, c, s.k, s.c, strict=True):
        comp = e.component
        ch: dict[str, float] = {}
        if ki != k0:
            ch["k"] = float(ki)
        if ci != c0:
            ch["c"] = float(ci)
        elems.append(replace(e, component=replace(comp, **ch)) if ch else e)
    return lin.with_elements(elems)


# ------------------------------------------------------------------------------ spectra
def _segments(meas: Measurements, names: Sequence[str], segment: float
              ) -> tuple[np.ndarray, np.ndarray, int]:
    """``(f, X, K)``: Hann-windowed, detrended rFFTs ``X[signal, segment, line]`` of 50 %
    overlapped segments of ``segment`` s (rounded to a power of two of samples)."""
    from scipy.signal import detrend

    fs = 1.0 / meas.dt
    nper = int(2 ** round(math.log2(max(16.0, segment * fs))))
    n = meas.time.size
    if n < 2 * nper:
        raise InputError(f"{meas.source or 'measurements'}: {meas.duration:g} s of data is too "
                         f"short for {nper / fs:g} s segments (need at least two); give a "
                         "shorter segment or a longer record")
    step = nper // 2
    starts = np.arange(0, n - nper + 1, step)
    win = np.hanning(nper + 1)[:-1]  # periodic Hann
    data = np.stack([meas.signals[k] for k in names])
    idx = starts[:, None] + np.arange(nper)[None, :]
    seg = detrend(data[:, idx], axis=-1, type="linear") * win
    x = np.fft.rfft(seg, axis=-1)
    f = np.fft.rfftfreq(nper, 1.0 / fs)
    return f, x, int(starts.size)


def _cross(xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """Averaged cross-spectra ``S[line, a, b] = mean_seg Xa conj(Xb)`` (unscaled)."""
    return np.einsum("asf,bsf->fab", xa, np.conj(xb)) / xa.shape[1]


@dataclass(frozen=True)
class TransmissibilityEstimate:
    """Measured transmissibilities ``T[line, response, reference]`` with their random error
    ``var`` (``E|T^ - T|^2``), multiple ``coherence`` of each response with the references
    and the ``mask`` of fitted lines."""

    f: np.ndarray
    T: np.ndarray
    var: np.ndarray
    coherence: np.ndarray
    mask: np.ndarray
    references: list[str]
    responses: list[str]
    n_averages: float
    resolution: float = 0.0


def estimate_transmissibility(meas: Measurements, references: Sequence[str],
                              responses: Sequence[str], band: tuple[float, float] = DEFAULT_BAND,
                              segment: float = DEFAULT_SEGMENT,
                              min_coherence: float = MIN_COHERENCE) -> TransmissibilityEstimate:
    """H1 estimate of the transmissibilities from ``references`` to ``responses`` on every
    second Welch line in ``band`` (module docstring)."""
    f, x, nseg = _segments(meas, list(references) + list(responses), segment)
    nr = len(references)
    sel = np.flatnonzero((f >= band[0]) & (f <= band[1]))[::2]
    if sel.size < 4:
        raise InputError(f"band {band[0]:g}-{band[1]:g} Hz: fewer than 4 frequency lines at "
                         f"{f[1]:g} Hz resolution")
    xr_, xy = x[:nr][:, :, sel], x[nr:][:, :, sel]
    sxx = _cross(xr_, xr_)
    syx = _cross(xy, xr_)
    syy = np.real(np.einsum("asf,asf->fa", xy, np.conj(xy))) / nseg
    try:
        sxx_inv = np.linalg.inv(sxx)
    except np.linalg.LinAlgError:
        raise InputError("reference signals are linearly dependent (choose other references)"
                         ) from None
    t = syx @ sxx_inv
    snn = syy - np.real(np.einsum("fab,fbc,fac->fa", syx, sxx_inv, np.conj(syx)))
    snn = np.maximum(snn, 1e-300)
    coh = np.clip(1.0 - snn / np.maximum(syy, 1e-300), 0.0, 1.0)
    nd = nseg * WELCH_HANN_50
    diag = np.real(np.einsum("fii->fi", sxx_inv))
    var = snn[:, :, None] * diag[:, None, :] / nd
    mask = coh >= min_coherence
    return TransmissibilityEstimate(f[sel], t, var, coh, mask, list(references), list(responses),
                                    nd, float(f[1] - f[0]))


def model_transmissibility(s: LinearSystem, f: np.ndarray, speed: float,
                           references: Sequence[str], responses: Sequence[str]) -> np.ndarray:
    """``T = H_y H_x^-1`` of the linear system ``s`` at ``f`` Hz and ``speed`` m/s."""
    from truckdyn.solve.frequency import frequency_response

    h = frequency_response(s, f, speed=speed, outputs=list(references) + list(responses),
                           inputs="tracks").values
    nr = len(references)
    return h[:, nr:, :] @ np.linalg.inv(h[:, :nr, :])


def hann_kernel(b: np.ndarray) -> np.ndarray:
    """Spectral window ``|W(b)|^2 / |W(0)|^2`` of a Hann window at ``b`` bins from a line
    (``W(b) ~ sinc(b) / (1 - b^2)``; Harris 1978)."""
    b = np.asarray(b, dtype=float)
    den = 1.0 - b ** 2
    near = np.abs(den) < 1e-9
    w = np.where(near, 0.5, np.sinc(b) / np.where(near, 1.0, den))
    return w ** 2  # type: ignore[no-any-return]


def expected_transmissibility(s: LinearSystem, est: TransmissibilityEstimate, speed: float,
                              waviness: float = 2.0) -> np.ndarray:
    """What the H1 estimate of :func:`estimate_transmissibility` converges to for the linear
    system ``s`` driven by an ISO road (``G_d ~ n^-waviness``, level immaterial): the ratio of
    the model's cross-spectra smoothed by the Hann spectral window, ``(K * S_yx)(K * S_xx)^-1``.
    It differs from ``H_y H_x^-1`` by the leakage of the finite segments, notably for delayed
    responses (the rear axle's to the front axle's road: the time-delay bias of cross-spectral
    estimates, Bendat & Piersol)."""
    from truckdyn.solve.frequency import frequency_response

    df = est.resolution
    span, sub = KERNEL_BINS, KERNEL_SUBSTEPS
    fg = np.arange(est.f[0] - span * df, est.f[-1] + span * df + 0.5 * df / sub, df / sub)
    fg = fg[fg > 0.0]
    h = frequency_response(s, fg, speed=speed,
                           outputs=list(est.references) + list(est.responses),
                           inputs="tracks").values
    nr = len(est.references)
    g = (fg / speed) ** (-float(waviness))
    hx, hy = h[:, :nr, :], h[:, nr:, :]
    sxx = np.einsum("frt,f,fst->frs", hx, g, np.conj(hx))
    syx = np.einsum("fyt,f,fst->fys", hy, g, np.conj(hx))
    b = (fg[None, :] - est.f[:, None]) / df
    w = np.where(np.abs(b) <= span, hann_kernel(b), 0.0)  # (lines, grid)
    sx = np.einsum("kf,frs->krs", w, sxx)
    sy = np.einsum("kf,fys->kys", w, syx)
    return sy @ np.linalg.inv(sx)  # type: ignore[no-any-return]


def default_references(s: LinearSystem, names: Sequence[str]) -> list[str]:
    """The first ``n_tracks`` measured accelerations of the coordinates the tyres act on
    (the front axle's heave, and its roll for two tracks)."""
    from truckdyn.solve.frequency import track_names

    nt = len(track_names(s))
    from truckdyn.identify.measurements import tire_dofs as _tire_dofs

    tire_dofs = _tire_dofs(s)
    cand = [f"acceleration:{d}" for d in tire_dofs if f"acceleration:{d}" in names]
    if len(cand) < nt:
        raise InputError(f"vehicle '{s.name}': needs {nt} reference signal(s), the measured "
                         "acceleration of the axle coordinates (e.g. acceleration:"
                         f"{tire_dofs[0] if tire_dofs else 'z_front'}); name them with "
                         "references= (--references)")
    return cand[:nt]


# ------------------------------------------------------------------------------ result
@dataclass(frozen=True)
class IdentifiedParameter:
    """One parameter: nominal and identified value (SI), standard error (None when not
    identifiable), and whether it was identifiable with the reason when not."""

    name: str
    unit: str
    nominal: float
    value: float
    std: float | None
    identifiable: bool
    reason: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "unit": self.unit, "nominal": self.nominal,
                "value": self.value, "std": self.std,
                "rel_std": None if self.std is None else self.std / self.value,
                "identifiable": self.identifiable, "reason": self.reason or None}


@dataclass(frozen=True)
class VehicleIdentification:
    """Result of :func:`identify_vehicle`."""

    vehicle: str
    parameters: list[IdentifiedParameter]
    correlation: np.ndarray
    estimate: TransmissibilityEstimate
    T_nominal: np.ndarray
    T_fit: np.ndarray
    speed: float
    chi2: float
    n_residuals: int
    seconds: float
    notes: list[str] = field(default_factory=list)
    model: VehicleModel | None = None

    @property
    def values(self) -> dict[str, float]:
        """Identified values (SI) by parameter name."""
        return {p.name: p.value for p in self.parameters}

    def to_dict(self) -> dict[str, Any]:
        free = [p.name for p in self.parameters if p.identifiable]
        return {"vehicle": self.vehicle, "speed_m_s": self.speed,
                "parameters": [p.as_dict() for p in self.parameters],
                "correlation": {"parameters": free,
                                "matrix": np.round(self.correlation, 6).tolist()},
                "references": self.estimate.references, "responses": self.estimate.responses,
                "band_hz": [float(self.estimate.f[0]), float(self.estimate.f[-1])],
                "n_lines": int(self.estimate.f.size), "n_residuals": self.n_residuals,
                "chi2_per_dof": self.chi2 / max(1, self.n_residuals - len(free)),
                "seconds": self.seconds, "notes": self.notes}


def identifiability_flags(cov_log: np.ndarray, names: Sequence[str]) -> list[tuple[int, str]]:
    """Parameters to hold, with the reason, from the covariance of ``log theta``: every one
    whose relative standard error exceeds :data:`MAX_REL_STD`; failing that, of the pair with
    the largest correlation above :data:`MAX_CORRELATION` in magnitude, the one with the larger
    error (one at a time: the other may become well determined once it is held)."""
    sd = np.sqrt(np.abs(np.diag(cov_log)))
    bad = [(j, f"relative standard error {sd[j]:.2g} > {MAX_REL_STD:g}: the measured "
            "responses barely depend on it") for j in range(len(names))
           if not (sd[j] <= MAX_REL_STD)]
    if bad:
        return bad
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_log / np.outer(sd, sd)
    pairs = [(abs(corr[a, b]), a, b) for a in range(len(names))
             for b in range(a + 1, len(names)) if abs(corr[a, b]) > MAX_CORRELATION]
    if not pairs:
        return []
    _, a, b = max(pairs)
    worse, other = (a, b) if sd[a] >= sd[b] else (b, a)
    return [(worse, f"correlation {corr[a, b]:+.3f} with {names[other]}: only their "
             "combination is identified")]


def _residual_fn(s: LinearSystem, groups: Sequence[ParameterGroup], est: TransmissibilityEstimate,
                 speed: float, leakage: bool = True) -> Any:
    sig = np.sqrt(est.var / 2.0)
    keep = np.broadcast_to(est.mask[:, :, None], est.T.shape)

    def model_t(values: np.ndarray) -> np.ndarray:
        k, c = scaled_kc(s, groups, values)
        sv = with_element_kc(s, k, c)
        if leakage:
            return expected_transmissibility(sv, est, speed)
        return model_transmissibility(sv, est.f, speed, est.references, est.responses)

    def resid(values: np.ndarray) -> np.ndarray:
        d = (model_t(values) - est.T) / sig
        d = d[keep]
        return np.concatenate([d.real, d.imag])

    return model_t, resid


def identify_vehicle(model: VehicleModel, meas: Measurements,
                     parameters: Sequence[str] | None = None, tires: bool = False,
                     references: Sequence[str] | None = None,
                     band: tuple[float, float] = DEFAULT_BAND, segment: float = DEFAULT_SEGMENT,
                     min_coherence: float = MIN_COHERENCE) -> VehicleIdentification:
    """Identify the linear-equivalent suspension parameters of ``model`` from ``meas``.

    ``parameters``: names to fit (default every group of :func:`parameter_groups`, tyres with
    ``tires``); the others stay nominal. ``references``: the signals ``x`` (default
    :func:`default_references`); every other measured signal is a response. ``band`` (Hz),
    ``segment`` (s, Welch segment), ``min_coherence``: see the module docstring.
    """
    import time

    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    lin, notes = frequency_model(model, linearize=True)
    s = linear_system(lin)
    all_groups = parameter_groups(s, tires=True)
    by_name = {g.name: g for g in all_groups}
    if parameters:
        for p in parameters:
            if p not in by_name:
                raise InputError(f"parameter {p!r}: unknown (known: {', '.join(by_name)})")
        groups = [by_name[p] for p in parameters]
    else:
        groups = [g for g in all_groups if tires or not g.name.startswith("k_tire:")]
    if not groups:
        raise InputError(f"vehicle '{model.name}': nothing to identify")
    refs = list(references) if references else default_references(s, meas.names)
    for r in refs:
        if r not in meas.signals:
            raise InputError(f"reference {r!r}: not among the measured signals "
                             f"({', '.join(meas.names)})")
    resps = [n for n in meas.names if n not in refs]
    if not resps:
        raise InputError("identification needs at least one measured signal besides the "
                         f"references ({', '.join(refs)})")
    b = (float(band[0]), float(band[1]))
    if not (0.0 < b[0] < b[1] < 0.5 / meas.dt):
        raise InputError(f"band {band!r}: need 0 < f1 < f2 < {0.5 / meas.dt:g} Hz (Nyquist)")
    est = estimate_transmissibility(meas, refs, resps, b, segment, min_coherence)
    if int(est.mask.sum()) < 2 * len(groups):
        raise InputError(f"only {int(est.mask.sum())} frequency lines with coherence >= "
                         f"{min_coherence:g}: too few for {len(groups)} parameters (more "
                         "signal, a longer record or a wider band)")
    model_t, resid = _residual_fn(s, groups, est, meas.speed)
    nominal = np.array([g.nominal for g in groups])
    free = np.ones(len(groups), dtype=bool)
    values = nominal.copy()
    reasons: dict[int, str] = {}
    # structural identifiability: the exact transmissibilities H_y H_x^-1 at the nominal values
    # (the leakage model of the estimate must not make a parameter seem identifiable)
    _, plain = _residual_fn(s, groups, est, meas.speed, leakage=False)
    r0 = plain(nominal)
    jac0 = np.empty((r0.size, len(groups)))
    for j in range(len(groups)):
        v = nominal.copy()
        v[j] *= math.exp(1e-4)
        jac0[:, j] = (plain(v) - r0) / 1e-4
    norms = np.linalg.norm(jac0, axis=0)
    try:
        sd0 = np.sqrt(np.abs(np.diag(np.linalg.inv(jac0.T @ jac0))))
    except np.linalg.LinAlgError:
        sd0 = np.full(len(groups), np.inf)
    for j in range(len(groups)):
        if not (sd0[j] <= MAX_REL_STD) or norms[j] < 1e-6 * norms.max():
            free[j] = False
            reasons[j] = ("the transmissibilities between the measured signals do not depend "
                          f"on it (relative standard error {sd0[j]:.2g}): not identifiable "
                          "from these signals")
    cov_log = np.zeros((0, 0))
    chi2 = 0.0
    nres = 0
    for _round in range(len(groups)):
        idx = np.flatnonzero(free)
        if idx.size == 0:
            break

        def fun(lv: np.ndarray, idx: np.ndarray = idx) -> np.ndarray:
            v = values.copy()
            v[idx] = np.exp(lv)
            return resid(v)  # type: ignore[no-any-return]

        sol = least_squares(fun, np.log(values[idx]), method="trf", x_scale=1.0,
                            diff_step=1e-5, max_nfev=200 * idx.size)
        values[idx] = np.exp(sol.x)
        jac = sol.jac
        nres = sol.fun.size
        chi2 = float(sol.fun @ sol.fun)
        s2 = max(1.0, chi2 / max(1, nres - idx.size))
        jtj = jac.T @ jac
        try:
            cov_log = s2 * np.linalg.inv(jtj)
        except np.linalg.LinAlgError:
            cov_log = s2 * np.linalg.pinv(jtj)
            cov_log[np.diag_indices_from(cov_log)] = np.inf
        bad = identifiability_flags(cov_log, [groups[j].name for j in idx])
        if not bad:
            break
        for j, why in bad:
            free[idx[j]] = False
            values[idx[j]] = nominal[idx[j]]
            reasons[int(idx[j])] = why
    idx = np.flatnonzero(free)
    sd = np.sqrt(np.maximum(np.diag(cov_log), 0.0)) if idx.size else np.zeros(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_log / np.outer(sd, sd) if idx.size else np.zeros((0, 0))
    params = []
    pos = {int(j): n for n, j in enumerate(idx)}
    for j, g in enumerate(groups):
        if free[j]:
            v = float(values[j])
            params.append(IdentifiedParameter(g.name, g.unit, g.nominal, v,
                                              float(v * sd[pos[j]]), True))
        else:
            params.append(IdentifiedParameter(g.name, g.unit, g.nominal, g.nominal, None, False,
                                              reasons.get(j, "") + "; held at the nominal "
                                              "value"))
    ident = apply_parameters(lin, {g.name: float(values[j]) for j, g in enumerate(groups)})
    return VehicleIdentification(
        vehicle=model.name, parameters=params, correlation=np.asarray(corr),
        estimate=est, T_nominal=model_t(nominal), T_fit=model_t(values), speed=meas.speed,
        chi2=chi2, n_residuals=nres, seconds=time.perf_counter() - t0, notes=notes,
        model=ident)


__all__ = ["DEFAULT_BAND", "DEFAULT_SEGMENT", "IdentifiedParameter", "ParameterGroup",
           "TransmissibilityEstimate", "VehicleIdentification", "apply_parameters",
           "default_references", "estimate_transmissibility", "expected_transmissibility",
           "hann_kernel", "identifiability_flags", "identify_vehicle",
           "model_transmissibility", "parameter_groups", "scaled_kc"]
