"""Rich tables shared by the ``fit`` commands."""

from __future__ import annotations

from rich.table import Table

from truckdyn.identify.result import FitResult


def params_table(res: FitResult, title: str, value_header: str = "value (SI)") -> Table:
    """Parameters of a fit with their standard errors and, when the fit assessed them, whether
    the data determine them (``no: <reason>``)."""
    tab = Table(title=title)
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
    return tab
