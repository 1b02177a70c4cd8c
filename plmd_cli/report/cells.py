"""A report table as data: cells with their n and interval, columns with header groups, rows.

Renderers (render.py) only format these; every number is computed here, once, so the rich,
markdown, LaTeX, CSV and JSON renderings of a table can never disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Z95 = 1.959963984540054  # two-sided 95 % normal quantile


def wilson(successes: float, n: int, z: float = Z95) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate: honest at small n and at 0 or 1, where the
    normal (Wald) interval collapses to a point."""
    if n <= 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # At 0 or n successes the bound on that side is exactly 0 or 1 (rounding would leave 1 - 1e-16).
    lo = 0.0 if successes <= 0 else max(0.0, centre - half)
    hi = 1.0 if successes >= n else min(1.0, centre + half)
    return (lo, hi)


@dataclass(frozen=True)
class Source:
    """Where a cell's number came from, for the mixed-provenance checks (checks.py)."""

    kind: str  # "nav" | "eval" | "bench"
    rel: str  # record folder(s) relative to --runs, joined with "+"
    task: str | None = None
    scene_set: str | None = None
    episodes: str | None = None  # episodes file sha256 (navigation)
    model: str | None = None  # ModelSpec.label() of the checkpoint, when one was used
    checkpoint: str | None = None  # weights sha256
    machine: str | None = None
    device: str | None = None
    settings: str | None = None  # evaluation of a learned variant: sampling steps, samples, reference
    nav_settings: tuple | None = None  # navigation: the run's task settings (max steps, success distance, ...)


@dataclass(frozen=True)
class Cell:
    value: float | None = None
    n: int | None = None
    lo: float | None = None  # 95 % Wilson interval (rates)
    hi: float | None = None
    share: float | None = None  # PLMD's share of the wall time (time cells)
    marks: tuple[str, ...] = ()
    source: Source | None = None
    need: object | None = None  # what would fill (or finish) the cell: a specs.*Need
    partial: bool = False  # filled from an unfinished run

    @property
    def missing(self) -> bool:
        return self.value is None


MISSING = Cell()


@dataclass(frozen=True)
class Column:
    key: str
    label: str
    groups: tuple[str, ...] = ()  # header levels above the label, outermost first ("ON",) or ("ON", "hm3d")
    kind: str = "mean"  # "rate" (SR: Wilson interval) | "mean" | "seconds" (with a share) | "count" | "diff" (paired, 95 % CI)
    digits: int = 3

    @property
    def title(self) -> str:
        return " ".join((*self.groups, self.label))


@dataclass(frozen=True)
class Row:
    labels: tuple[str, ...]
    cells: dict
    rule: bool = False  # a rule above this row (the paper's \midrule between sections)


@dataclass
class Table:
    name: str
    title: str
    caption: str
    row_header: tuple[str, ...]
    columns: list[Column]
    rows: list[Row] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    scene_set_columns: bool = False  # scene sets are a column dimension (main, cluster-weights)
    name_labels: int = 0  # how many row labels name a row in messages (0: all; main's "Training" does not)

    def cells(self):
        """(row, column, cell) over every cell, in reading order."""
        for row in self.rows:
            for col in self.columns:
                yield row, col, row.cells.get(col.key, MISSING)

    def cell_name(self, row: Row, col: Column) -> str:
        labels = row.labels[: self.name_labels] if self.name_labels else row.labels
        return f"{' / '.join(x for x in labels if x)} | {col.title}"


# ---- cells from episodes and aggregates ----------------------------------------------------------


def rate_cell(values: list[float], **kw) -> Cell:
    if not values:
        return Cell(**kw)
    k, n = sum(values), len(values)
    lo, hi = wilson(k, n)
    return Cell(value=k / n, n=n, lo=lo, hi=hi, **kw)


def mean_cell(values: list[float | None], **kw) -> Cell:
    vals = [v for v in values if v is not None]
    return Cell(value=sum(vals) / len(vals), n=len(vals), **kw) if vals else Cell(**kw)


def time_cell(part: list[float | None], total: list[float | None], **kw) -> Cell:
    """Mean seconds per episode of `part`, with its share of `total` (sums over the same episodes)."""
    pairs = [(p, t) for p, t in zip(part, total) if p is not None]
    if not pairs:
        return Cell(**kw)
    tot = sum(t for p, t in pairs if t is not None)
    share = sum(p for p, t in pairs if t is not None) / tot if tot > 0 else None
    return Cell(value=sum(p for p, _ in pairs) / len(pairs), n=len(pairs), share=share, **kw)


# ---- text of a cell (shared by every renderer) ---------------------------------------------------


def number(value: float, digits: int) -> str:
    return f"{value:.{digits}f}"


def cell_parts(cell: Cell, col: Column) -> tuple[str, str]:
    """(main text, detail text): '0.620', '[0.48, 0.74] n=50'; ('--', '') for a missing cell."""
    if cell.missing:
        return "--", ""
    main = (f"{cell.value:+.{col.digits}f}" if col.kind == "diff" else number(cell.value, col.digits)) + "".join(cell.marks)
    detail = []
    if col.kind == "rate" and cell.lo is not None:
        detail.append(f"[{cell.lo:.2f}, {cell.hi:.2f}]")
    if col.kind == "diff" and cell.lo is not None:
        detail.append(f"[{cell.lo:+.3f}, {cell.hi:+.3f}]")
    if col.kind == "seconds" and cell.share is not None:
        main += f" ({100 * cell.share:.1f}%)"
    if cell.n is not None:
        detail.append(f"n={cell.n}" + ("*" if cell.partial else ""))
    return main, " ".join(detail)
