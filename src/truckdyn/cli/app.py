"""The typer application objects shared by the command modules.

Each feature registers its commands in its own module (``cli/damper.py``, ``cli/road.py``, ...) on
these objects; :mod:`truckdyn.cli` imports them all and attaches the groups that have commands.
"""

from __future__ import annotations

import typer


def _hide_flag_types() -> None:
    """Show on/off flags in ``--help`` without a value type (typer prints ``<bool>`` for them,
    which reads as if the flag took a value)."""
    try:
        from typer.core import TyperOption
    except ImportError:  # another typer layout: leave its help as it is
        return
    orig = getattr(TyperOption, "display_type_rich", None)
    if orig is None or getattr(orig, "_truckdyn", False):
        return

    def display_type_rich(self, ctx):  # type: ignore[no-untyped-def]
        return None if getattr(self, "is_flag", False) else orig(self, ctx)

    display_type_rich._truckdyn = True  # type: ignore[attr-defined]
    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_hide_flag_types()

app = typer.Typer(
    name="truckdyn",
    help="Heavy-vehicle suspension dynamics: rigs, fits, trucks, roads, ride, road damage.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
rig_app = typer.Typer(help="Virtual test rigs: synthetic bench-test data.", no_args_is_help=True)
fit_app = typer.Typer(help="Identify component parameters from test data.", no_args_is_help=True)
road_app = typer.Typer(help="ISO 8608 road profiles: generate and analyse.", no_args_is_help=True)
study_app = typer.Typer(help="Sweeps and Monte Carlo studies.", no_args_is_help=True)
identify_app = typer.Typer(help="In-service identification: suspension parameters and road "
                           "profile from measurements on a driving vehicle.",
                           no_args_is_help=True)

GROUPS = {"rig": rig_app, "fit": fit_app, "road": road_app, "study": study_app,
          "identify": identify_app}

STATE = {"debug": False}


def _version(value: bool) -> None:
    if value:
        from truckdyn import __version__

        print(f"truckdyn {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show the full traceback on errors."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """truckdyn: from bench tests of real components to ride comfort and road damage."""
    STATE["debug"] = debug
