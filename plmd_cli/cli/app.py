"""Entry point: builds the typer app from the command modules and maps errors to exit codes.

Exit codes: 0 success; 1 a problem with the user's input or data (PlmdError and plain OS errors
on user files), printed as one sentence; 2 usage errors (typer/click); 3 an internal bug.
Tracebacks are shown only with PLMD_DEBUG=1.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Annotated

import typer

from plmd_cli import __version__
from plmd_cli.cli.commands import COMMAND_MODULES
from plmd_cli.cli.output import console
from plmd_cli.core.errors import PlmdError


def _version_callback(value: bool) -> None:
    if value:
        print(f"plmd {__version__}")
        raise typer.Exit(0)


def build_app() -> typer.Typer:
    app = typer.Typer(
        name="plmd",
        help="Plug-and-play label map diffusion: complete partial label maps, localize goals, navigate.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        rich_markup_mode="rich",
    )

    @app.callback()
    def _root(
        version: Annotated[
            bool,
            typer.Option("--version", callback=_version_callback, is_eager=True, help="Print the version and exit."),
        ] = False,
    ) -> None:
        """plmd command line."""

    for name in COMMAND_MODULES:
        importlib.import_module(f"plmd_cli.cli.commands.{name}").register(app)
    return app


def _fail(message: str, code: int) -> None:
    console.print(f"[bold red]error:[/] {message}", soft_wrap=True)
    sys.exit(code)


def main(argv: list[str] | None = None) -> None:
    debug = os.environ.get("PLMD_DEBUG") == "1"
    try:
        # Standalone mode: typer prints usage errors itself and exits with 2; everything a
        # command raises reaches the handlers below.
        build_app()(args=argv, prog_name="plmd")
    except PlmdError as e:
        if debug:
            raise
        _fail(str(e), 1)
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as e:
        if debug:
            raise
        name = getattr(e, "filename", None) or ""
        _fail(f"{e.strerror or e} : {name}; check the path and try again.", 1)
    except KeyboardInterrupt:
        _fail("interrupted.", 130)
    except Exception as e:  # noqa: BLE001 - the last line of defence against tracebacks
        if debug:
            raise
        _fail(
            f"internal error ({type(e).__name__}: {e}); please report it, "
            "and rerun with PLMD_DEBUG=1 to see the traceback.",
            3,
        )
