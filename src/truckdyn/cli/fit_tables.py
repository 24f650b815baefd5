"""Rich tables shared by the ``fit`` commands."""

from __future__ import annotations

from rich.table import Table

from truckdyn.identify.model_form import ModelFormReport
from truckdyn.identify.result import FitResult


def params_table(res: FitResult, title: str, value_header: str = "value (SI)") -> Table:
    """Parameters of a fit with their standard errors and, when the fit assessed them, whether
    the data determine them (``no: <reason>``). Flags of quantities of the fit's own
    parametrisation that are not among the parameters (the band half-widths of a leaf-spring
    fit) follow as rows of their own; a limit the fit fell back to is the table's caption."""
    limit = res.extra.get("limit")
    tab = Table(title=title, caption=f"limit model: {limit}" if limit else None)
    tab.add_column("parameter")
    tab.add_column(value_header, justify="right")
    tab.add_column("std. error", justify="right")
    flags = res.identifiability.flags if res.identifiability is not None else None
    if flags is not None:
        tab.add_column("identifiable")
    for k, v in res.params.items():
        row = [k, f"{v:.5g}", f"{res.stderr.get(k, float('nan')):.3g}"]
        if flags is not None:
            f = flags.get(k)
            row.append("" if f is None else "yes" if f.identifiable else f"no: {f.reason}")
        tab.add_row(*row)
    for k, f in (flags or {}).items():
        if k not in res.params:
            tab.add_row(k, f"{f.value:.5g}", f"{f.stderr:.3g}",
                        "yes" if f.identifiable else f"no: {f.reason}")
    return tab


def model_form_table(rep: ModelFormReport) -> Table:
    """Cross-validation: fit and validation NRMSE of every model, both directions."""
    tab = Table(title=f"model-form check ({rep.component}): best = {rep.best()} (lowest mean "
                "validation NRMSE)")
    for col in ("model", "fitted on", "fit NRMSE", "validated on", "validation NRMSE",
                "limit / not identified"):
        tab.add_column(col, justify="right" if "NRMSE" in col else "left")
    for r in rep.rows:
        notes = "; ".join([*([r.limit] if r.limit else []), *r.unidentified])
        tab.add_row(r.model, r.fit_on, f"{r.fit_nrmse:.2%}", r.validate_on,
                    f"{r.validation_nrmse:.2%}", notes)
    return tab
