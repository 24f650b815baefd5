"""The result of a component identification, shared by the damper and leaf-spring fits.

Like a fitted estimator: parameters by the model's own names (SI), their standard errors from the
Jacobian at the optimum, the normalised RMS error overall and per test, convergence flags and a
``.model``: the fitted force element, ready to go into a vehicle (``to_toml`` writes the file a
vehicle config includes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from truckdyn.components.base import ForceElement
from truckdyn.identify.identifiability import Identifiability


def nrmse(measured: np.ndarray, predicted: np.ndarray) -> float:
    """RMS of the error divided by the range (max - min) of the measurement."""
    measured = np.asarray(measured, dtype=float)
    rng = float(np.ptp(measured))
    if rng == 0.0:
        return math.inf
    return float(np.sqrt(np.mean((np.asarray(predicted) - measured) ** 2)) / rng)


def stderr_from_jacobian(jac: np.ndarray, residual: np.ndarray, n_params: int) -> np.ndarray:
    """Standard errors sqrt(diag(s^2 (J^T J)^-1)), s^2 = sum r^2 / (m - n).

    ``jac`` is the Jacobian of the residuals with respect to the parameters in the units the
    errors are wanted in. Singular directions get ``inf``.
    """
    m = residual.size
    dof = max(m - n_params, 1)
    s2 = float(residual @ residual) / dof
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    tol = np.finfo(float).eps * max(jac.shape) * (sv[0] if sv.size else 0.0)
    inv = np.where(sv > tol, 1.0 / np.where(sv > tol, sv, 1.0) ** 2, np.inf)
    cov_diag = (vt.T ** 2) @ inv
    return np.sqrt(s2 * cov_diag)


@dataclass
class FitResult:
    """Outcome of ``fit_damper`` / ``fit_leaf_spring``."""

    model_name: str
    params: dict[str, float]
    stderr: dict[str, float]
    nrmse: float
    tests: list[dict[str, Any]] = field(default_factory=list)
    model: ForceElement | None = None
    success: bool = True
    message: str = ""
    warnings: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    #: which parameters the data determine (:mod:`truckdyn.identify.identifiability`)
    identifiability: Identifiability | None = None

    def unidentified(self) -> dict[str, str]:
        """Parameters the data do not determine, with the reason (empty if all are)."""
        if self.identifiability is None:
            return {}
        return {k: str(f.reason) for k, f in self.identifiability.flags.items()
                if not f.identifiable}

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict: ``model``, ``params``, ``stderr``, ``nrmse``, ``tests`` and flags."""

        def clean(v: Any) -> Any:
            if isinstance(v, float | np.floating):
                return float(v) if math.isfinite(v) else None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, list | tuple):
                return [clean(x) for x in v]
            if isinstance(v, np.integer):
                return int(v)
            return v

        out = {
            "model": self.model_name,
            "params": self.params,
            "stderr": self.stderr,
            "nrmse": self.nrmse,
            "tests": self.tests,
            "success": self.success,
            "message": self.message,
            "warnings": self.warnings,
        }
        out.update(self.extra)
        if self.identifiability is not None:
            out["identifiability"] = self.identifiability.to_json()
        return clean(out)

    def to_toml(self, path: str | Path, source: str | None = None) -> Path:
        """Write ``model`` and the parameters (SI) as a TOML file a vehicle config can include."""
        finite = all(math.isfinite(float(v)) for v in self.params.values())
        if (not finite or self.extra.get("limit")) and self.model is not None:
            # a limit model (e.g. the rigid limit of a Besinger fit, the frictionless limit of a
            # Fancher fit): write the element handed over, whose parameters are finite and valid
            doc: dict[str, Any] = dict(self.model.to_dict())  # type: ignore[attr-defined]
        else:
            doc = {"model": self.model_name}
            doc.update({k: float(v) for k, v in self.params.items()})
        meta: dict[str, Any] = {"nrmse": float(self.nrmse), "success": self.success}
        if source:
            meta["source"] = str(source)
        doc["meta"] = meta
        from truckdyn.files import write_text

        p = Path(path)
        write_text(p, "# fitted by truckdyn; parameters in SI units\n" + tomli_w.dumps(doc),
                   "--out")
        return p
