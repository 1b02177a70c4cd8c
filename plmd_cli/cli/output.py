"""Shared CLI output: human text and progress on stderr, `--json` as one document on stdout.

Every command takes `json_output: JsonOpt = False` and ends with `emit(result, json_output,
human)`, so scripts can rely on stdout holding exactly one JSON document and nothing else.
"""

from __future__ import annotations

import json
import os
import sys
import time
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
if not console.is_terminal:  # a log file or a pipe: tables at their natural width, not cut at 80 columns
    console.width = max(console.width, 160)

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


# Without a terminal (nohup, CI, a cluster job's log file) rich draws no bar; a plain line this
# often is the sign of life a long run's log needs instead.
PLAIN_EVERY_S = float(os.environ.get("PLMD_PROGRESS_EVERY_S", "30"))


@contextmanager
def progress(description: str, total: int | None, disable: bool = False) -> Iterator[Callable[..., None]]:
    """A rich progress bar with ETA on stderr; yields `advance(n=1, status=None)`. When stderr is
    not a terminal, a plain progress line every PLAIN_EVERY_S seconds (and at the end) instead."""
    if not disable and not console.is_terminal:
        with _plain_progress(description, total) as advance:
            yield advance
        return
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


@contextmanager
def _plain_progress(description: str, total: int | None) -> Iterator[Callable[..., None]]:
    state = {"done": 0, "status": "", "last": time.monotonic(), "base": None}
    start = state["last"]

    def line() -> None:
        elapsed = time.monotonic() - start
        done = state["done"]
        parts = [f"{description} {done}" + (f"/{total}" if total else "")]
        if total and done:
            # the rate since the first advance: a resumed run's first jump is not work done now
            base_done, base_time = state["base"] or (0, start)
            rate = (done - base_done) / max(time.monotonic() - base_time, 1e-9)
            eta = _hms((total - done) / rate) if rate > 0 else "?"
            parts.append(f"{done / total:.0%}, {_hms(elapsed)} elapsed, eta {eta}")
        else:
            parts.append(f"{_hms(elapsed)} elapsed")
        sys.stderr.write(" | ".join(parts + ([state["status"]] if state["status"] else [])) + "\n")
        sys.stderr.flush()

    def advance(n: int = 1, status: str | None = None) -> None:
        state["done"] += n
        if state["base"] is None and n > 0:  # status-only calls (a cache being built) are no work yet
            state["base"] = (state["done"], time.monotonic())
        if status is not None:
            state["status"] = status
        now = time.monotonic()
        if now - state["last"] >= PLAIN_EVERY_S:
            state["last"] = now
            line()

    yield advance
    line()


def _hms(seconds: float) -> str:
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"
