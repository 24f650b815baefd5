"""Quick start: what a command's start-up imports (timings live in benchmarks/, not here).

``truckdyn --help`` must not pay for the numerical stack: building the command tree imports
typer and truckdyn's command modules only; numpy, pint, scipy, xarray, pandas, numba and
matplotlib are imported by the commands that use them, when they run.
"""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("numpy", "pint", "scipy", "xarray", "pandas", "numba", "matplotlib", "pydantic")


def test_the_command_tree_imports_no_numerical_library() -> None:
    code = ("import sys, truckdyn.cli; "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "", f"importing truckdyn.cli imported {out}"


def test_a_plain_number_converts_without_pint() -> None:
    code = ("import sys; from truckdyn.units import to_si; v = to_si(2.5, 'm', 'x'); "
            "print(v, 'pint' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["2.5", "False"]
