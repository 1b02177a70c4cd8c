"""Command modules, in the order `plmd --help` lists them.

Each module defines `register(app: typer.Typer) -> None`. List a module here only once its
command works end to end: the CLI never shows a command that is a stub.
"""

COMMAND_MODULES: list[str] = [
    "scenes",
    "collect",
    "train",
    "complete",
    "localize",
    "evaluate",
    "navigate",
    "report",
    "palette",
    "maps",
]
