"""Shared CLI output: human text and progress on stderr, `--json` as one document on stdout.

Every command takes `json_output: JsonOpt = False` and ends with `emit(result, json_output,
human)`, so scripts can rely on stdout holding exactly one JSON document and nothing else.
"""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager
from typing import Annotated, Any, Callable, Iterator

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

console = Console(stderr=True, highlight=False)

JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")]
SeedOpt = Annotated[int, typer.Option("--seed", help="Random seed; the same seed gives the same bytes.")]


def emit(result: Any, json_output: bool, human: Callable[[], None] | None = None) -> None:
    """Print the command's result: JSON on stdout, or the human rendering on stderr."""
    if json_output:
        sys.stdout.write(json.dumps(result, indent=2, sort_keys=True, default=_jsonable) + "\n")
        sys.stdout.flush()
    elif human is not None:
        human()


def _jsonable(obj: Any):
    try:
        import numpy as np

        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
    except ImportError:  # pragma: no cover
        pass
    if hasattr(obj, "__fspath__"):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


@contextmanager
def progress(description: str, total: int | None, disable: bool = False) -> Iterator[Callable[..., None]]:
    """A rich progress bar with ETA on stderr; yields `advance(n=1, **fields)`."""
    bar = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[status]}"),
        console=console,
        transient=False,
        disable=disable,
    )
    with bar:
        task = bar.add_task(description, total=total, status="")

        def advance(n: int = 1, status: str | None = None) -> None:
            if status is None:
                bar.advance(task, n)
            else:
                bar.update(task, advance=n, status=status)

        yield advance
