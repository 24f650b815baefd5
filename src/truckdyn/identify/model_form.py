"""Model-form checks: which model does this damper (leaf spring) need? Cross-validation.

A fit's own error says how well a model *can* follow the records it was fitted to; whether it
has the right form shows when it predicts records it has not seen (cross-validation; e.g.
Hastie, Tibshirani & Friedman, *The Elements of Statistical Learning*, 2nd ed., Springer 2009,
sec. 7.10). The tests are split into two groups of different excitation and each model is
fitted on one group and validated on the other, both ways:

* dampers: the sine tests (the matrix) and the other tests (random excitation, or any test
  without a frequency);
* leaf springs: the stepwise tests (name ``stepwise...``) and the others (sine cycles, ...), or
  the first test and the rest.

For every model and direction the report gives the fit NRMSE (on the fitting group), the
validation NRMSE (the fitted element driven along the other group's recorded motion, RMS error
over the range of the measured force, as :func:`truckdyn.identify.result.nrmse`), the limit the
fit fell back to and the parameters the data did not determine. The model to use is the one
with the lowest validation error (:meth:`ModelFormReport.best`); a richer model whose validation
error is not lower than a simpler one's has no support in the data. Validation runs start as
the fits do: sine tests in their periodic steady state (one period run first), the others from
the measured first force (the Besinger series spring carrying it; leaf springs at the measured
first load).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from truckdyn.errors import InputError
from truckdyn.identify.result import FitResult, nrmse
from truckdyn.rig.damper_data import DamperTest, DamperTestData
from truckdyn.rig.leaf_spring import LeafSpringTest


@dataclass
class ModelFormRow:
    """One model fitted on one group of tests and validated on the other."""

    model: str
    fit_on: str
    validate_on: str
    fit_nrmse: float
    validation_nrmse: float
    limit: str | None = None
    unidentified: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {"model": self.model, "fit_on": self.fit_on, "validate_on": self.validate_on,
                "fit_nrmse": num(self.fit_nrmse),
                "validation_nrmse": num(self.validation_nrmse), "limit": self.limit,
                "unidentified": dict(self.unidentified)}


@dataclass
class ModelFormReport:
    """Cross-validation of several models (see the module docstring)."""

    component: str
    groups: dict[str, list[str]]
    rows: list[ModelFormRow]

    def validation_error(self, model: str) -> float:
        """Mean validation NRMSE of ``model`` over both directions."""
        vals = [r.validation_nrmse for r in self.rows if r.model == model]
        return float(np.mean(vals)) if vals else math.inf

    def best(self) -> str:
        """The model with the lowest mean validation NRMSE."""
        models = list(dict.fromkeys(r.model for r in self.rows))
        return min(models, key=self.validation_error)

    def to_json(self) -> dict[str, Any]:
        return {"component": self.component, "groups": self.groups,
                "rows": [r.to_json() for r in self.rows], "best": self.best()}


def _row(model: str, res: FitResult, fit_on: str, validate_on: str, err: float) -> ModelFormRow:
    return ModelFormRow(model, fit_on, validate_on, float(res.nrmse), err,
                        res.extra.get("limit"), res.unidentified())


# --------------------------------------------------------------------------------------------
# dampers
# --------------------------------------------------------------------------------------------


def _predict_damper(element: object, test: DamperTest) -> np.ndarray:
    from truckdyn.components.dampers import BesingerDamper
    from truckdyn.rig.damper import simulate_damper

    t, x, v = test.time, test.displacement, test.velocity
    if test.is_sine and test.cycles >= 1.5:
        period = 1.0 / test.frequency
        nw = int(np.searchsorted(t, t[0] + period))
        # one period first (the samples before t0 + T), then the record shifted by exactly one
        # period: the periodic steady state, as the fit does
        t2 = np.concatenate([t[:nw], t + period])
        x2 = np.concatenate([x[:nw], x])
        v2 = np.concatenate([v[:nw], v])
        return simulate_damper(element, t2, x2, v2)[nw:]
    if isinstance(element, BesingerDamper):  # the spring carries the measured first force
        s0 = np.array([element.spring_deflection(float(test.force[0]))])
        return simulate_damper(element, t, x, v, s0=s0)
    return simulate_damper(element, t, x, v)


def damper_groups(data: DamperTestData) -> dict[str, list[DamperTest]]:
    """The two groups of a damper cross-validation: sine tests and the others."""
    sines = [t for t in data if t.is_sine]
    others = [t for t in data if not t.is_sine]
    if not sines or not others:
        raise InputError(f"{data.source or 'data'}: cross-validation needs sine tests and at "
                         "least one other test (random excitation); got "
                         f"{len(sines)} sine and {len(others)} other tests")
    return {"sine": sines, "random": others}


def cross_validate_damper(data: DamperTestData | str | os.PathLike[str] | list[DamperTest],
                          models: Sequence[str] = ("besinger", "bilinear", "linear")
                          ) -> ModelFormReport:
    """Fit each damper model on the sine tests and validate it on the others, and the reverse.

    ``data``: damper test data (or a CSV path) with sine tests and at least one other test.
    Returns a :class:`ModelFormReport`.
    """
    from truckdyn.identify.damper import _as_data, fit_damper

    ds = _as_data(data)
    groups = damper_groups(ds)
    rows = []
    for model in models:
        for a, b in (("sine", "random"), ("random", "sine")):
            res = fit_damper(DamperTestData(groups[a], source=ds.source), model, compare=False)
            meas = np.concatenate([t.force for t in groups[b]])
            pred = np.concatenate([_predict_damper(res.model, t) for t in groups[b]])
            rows.append(_row(model, res, a, b, nrmse(meas, pred)))
    return ModelFormReport("damper", {k: [t.name for t in v] for k, v in groups.items()}, rows)


# --------------------------------------------------------------------------------------------
# leaf springs
# --------------------------------------------------------------------------------------------


def leaf_spring_groups(tests: Sequence[LeafSpringTest]) -> dict[str, list[LeafSpringTest]]:
    """Stepwise tests and the others (or the first test and the rest)."""
    tests = list(tests)
    if len(tests) < 2:
        raise InputError("cross-validation needs at least two leaf-spring tests")
    step = [t for t in tests if t.name.startswith("stepwise")]
    rest = [t for t in tests if not t.name.startswith("stepwise")]
    if step and rest:
        return {"stepwise": step, "other": rest}
    return {"first": tests[:1], "rest": tests[1:]}


def cross_validate_leaf_spring(tests: Sequence[LeafSpringTest],
                               models: Sequence[str] = ("fancher", "linear")
                               ) -> ModelFormReport:
    """Fit each leaf-spring model on one group of tests and validate it on the other, both
    ways (groups: :func:`leaf_spring_groups`). Returns a :class:`ModelFormReport`."""
    from truckdyn.identify.leaf_spring import fit_leaf_spring
    from truckdyn.rig.leaf_spring import load_history

    groups = leaf_spring_groups(tests)
    (na, ga), (nb, gb) = groups.items()
    rows = []
    for model in models:
        for a, b, fit_set, val_set in ((na, nb, ga, gb), (nb, na, gb, ga)):
            res = fit_leaf_spring(fit_set, model)
            meas = np.concatenate([t.force for t in val_set])
            pred = np.concatenate([load_history(res.model, t.deflection, t.time,
                                                initial_load=float(t.force[0]))
                                   for t in val_set])
            rows.append(_row(model, res, a, b, nrmse(meas, pred)))
    return ModelFormReport("leaf spring", {k: [t.name for t in v] for k, v in groups.items()},
                           rows)


__all__ = ["ModelFormReport", "ModelFormRow", "cross_validate_damper",
           "cross_validate_leaf_spring", "damper_groups", "leaf_spring_groups"]
