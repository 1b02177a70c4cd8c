"""The report's figures as PNGs (`plmd report TABLE --plot PATH`):

- frequency: Figure 5, SR and SPL per Diffuse@[x,y] schedule, one panel per task, point size =
  mean episode steps (as the paper's figure), SR with its 95 % Wilson interval;
- quality: the README's map-quality table as bars, one panel per headline metric, one bar per
  method, rates with their 95 % Wilson interval;
- goals: goal hits per goal category as a heat map, methods by categories.

Drawn with Pillow (already a dependency) rather than matplotlib, which the project does not carry.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from plmd_cli.core.io import atomic_save_png
from plmd_cli.report.cells import MISSING, Cell, Table

SR_COLOUR = (31, 119, 180)
SPL_COLOUR = (255, 127, 14)
GRID = (225, 225, 225)
INK = (40, 40, 40)
PANEL_W, PANEL_H, PAD = 360, 300, 50
PLMD_COLOUR, ORACLE_COLOUR, OTHER_COLOUR = SR_COLOUR, (44, 160, 44), (150, 150, 150)
ROW_H, BAR_W, CHAR_W = 18, 150, 6  # bar rows, a metric panel's width, the default font's advance
QUALITY_METRICS = ("psnr", "obstacle_iou", "semantic_miou", "accuracy", "goal_hit_rate", "goal_hit_rate_prob")


def _short(schedule: str) -> str:
    return "none" if schedule.startswith("w/o") else schedule.replace("Diffuse@", "").replace(" steps", "s")


def _range(values: list[float]) -> tuple[float, float]:
    if not values:
        return 0.0, 1.0
    lo = max(0.0, math.floor((min(values) - 0.02) * 20) / 20)
    hi = min(1.0, math.ceil((max(values) + 0.02) * 20) / 20)
    return (lo, hi) if hi > lo else (max(0.0, lo - 0.05), min(1.0, hi + 0.05))


def frequency_figure(table: Table) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default()
    tasks = list(dict.fromkeys(r.labels[0] for r in table.rows))
    width, height = PAD + len(tasks) * (PANEL_W + PAD), PANEL_H + 2 * PAD + 30
    img = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    draw.text((PAD, 12), "PLMD execution frequency: SR (blue, 95% interval) and SPL (orange); point size = mean steps",
              fill=INK, font=font)
    steps_max = max((r.cells.get("steps", MISSING).value or 0.0 for r in table.rows), default=0.0) or 1.0
    for k, task in enumerate(tasks):
        x0, y0 = PAD + k * (PANEL_W + PAD), PAD
        rows = [r for r in table.rows if r.labels[0] == task and not r.cells.get("sr", MISSING).missing]
        values = [v for r in rows for v in (r.cells["sr"].lo, r.cells["sr"].hi, r.cells.get("spl", MISSING).value)
                  if v is not None]
        lo, hi = _range(values)
        draw.rectangle([x0, y0, x0 + PANEL_W, y0 + PANEL_H], outline=INK)
        draw.text((x0 + 4, y0 - 14), task, fill=INK, font=font)

        def y(v: float) -> float:
            return y0 + PANEL_H - (v - lo) / (hi - lo) * PANEL_H

        step = 0.05 if hi - lo <= 0.5 else 0.1
        for i in range(int(round((hi - lo) / step)) + 1):
            v = lo + i * step
            draw.line([x0 + 1, y(v), x0 + PANEL_W - 1, y(v)], fill=GRID)
            draw.text((x0 - 30, y(v) - 6), f"{v:.2f}", fill=INK, font=font)
        if not rows:
            draw.text((x0 + PANEL_W // 2 - 30, y0 + PANEL_H // 2), "no runs", fill=INK, font=font)
            continue
        gap = PANEL_W / (len(rows) + 1)
        for i, r in enumerate(rows):
            x = x0 + gap * (i + 1)
            sr, spl, steps = r.cells["sr"], r.cells.get("spl", MISSING), r.cells.get("steps", MISSING)
            rad = 3 + 9 * math.sqrt((steps.value or 0.0) / steps_max)
            draw.line([x - 6, y(sr.lo), x - 6, y(sr.hi)], fill=SR_COLOUR, width=2)
            draw.ellipse([x - 6 - rad, y(sr.value) - rad, x - 6 + rad, y(sr.value) + rad], fill=SR_COLOUR)
            if not spl.missing:
                draw.rectangle([x + 6 - rad, y(spl.value) - rad, x + 6 + rad, y(spl.value) + rad], fill=SPL_COLOUR)
            label = _short(r.labels[1])
            draw.text((x - 3 * len(label), y0 + PANEL_H + 6 + 12 * (i % 2)), label, fill=INK, font=font)
    return np.asarray(img)


def _row_colour(label: str) -> tuple[int, int, int]:
    """A row's colour from its label (tables/maps.py names the rows): PLMD's, the layout oracles', the rest."""
    from plmd_cli.report.tables.maps import ORACLE_LABELS

    return PLMD_COLOUR if label.startswith("PLMD") else ORACLE_COLOUR if label in ORACLE_LABELS else OTHER_COLOUR


def _row_canvas(title: str, rows, body_w: int):
    """A white image with the title and one labelled line per row: (image, draw, font, x where the
    body starts, y of the first row)."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default()
    label_w = CHAR_W * max((len(r.labels[0]) for r in rows), default=10) + 12
    top = PAD + 10
    img = Image.new("RGB", (label_w + body_w + PAD, top + max(len(rows), 1) * ROW_H + PAD // 2), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    draw.text((PAD // 2, 12), title, fill=INK, font=font)
    for i, r in enumerate(rows):
        draw.text((PAD // 2, top + i * ROW_H + 3), r.labels[0], fill=INK, font=font)
    return img, draw, font, label_w, top


def quality_figure(table: Table) -> np.ndarray:
    """One panel per headline metric (QUALITY_METRICS present in the table), a bar per method that
    has a value there; PLMD's rows blue, the layout oracles green, the baselines grey."""
    columns = [c for key in QUALITY_METRICS for c in table.columns if c.key == key]
    rows = [r for r in table.rows if any(not r.cells.get(c.key, MISSING).missing for c in columns)]
    img, draw, font, label_w, top = _row_canvas(table.title, rows, len(columns) * (BAR_W + PAD))
    for k, col in enumerate(columns):
        x0 = label_w + k * (BAR_W + PAD)
        cells = [r.cells.get(col.key, MISSING) for r in rows]
        hi = max((v for c in cells for v in (c.value, c.hi) if v is not None and math.isfinite(v)), default=1.0)
        scale = BAR_W / (hi * 1.05 if hi > 0 else 1.0)
        draw.text((x0, top - 16), col.label, fill=INK, font=font)
        draw.line([x0, top - 2, x0, top + len(rows) * ROW_H], fill=INK)
        for i, (r, c) in enumerate(zip(rows, cells)):
            y = top + i * ROW_H
            if c.missing or not math.isfinite(c.value):
                draw.text((x0 + 4, y + 3), "--", fill=INK, font=font)
                continue
            end = x0 + max(0.0, c.value) * scale
            if end - x0 >= 1:  # a zero draws no bar (Pillow would draw a 1-px line)
                draw.rectangle([x0, y + 3, end, y + ROW_H - 3], fill=_row_colour(r.labels[0]))
            if c.lo is not None and c.hi is not None:
                draw.line([x0 + c.lo * scale, y + ROW_H // 2, x0 + c.hi * scale, y + ROW_H // 2], fill=INK, width=1)
            draw.text((max(end, x0 + (c.hi or 0.0) * scale) + 4, y + 3), f"{c.value:.{col.digits}f}", fill=INK, font=font)
    return np.asarray(img)


def _heat(value: float) -> tuple[int, int, int]:
    """White at 0 to SR blue at 1."""
    v = min(max(value, 0.0), 1.0)
    return tuple(int(round(255 + (b - 255) * v)) for b in SR_COLOUR)


def goals_figure(table: Table) -> np.ndarray:
    """Methods by goal categories; each cell's colour is its hit rate (white 0, blue 1), its number
    the rate; a column's header gives the category and its goal trials."""
    rows = [r for r in table.rows if any(not c.missing for c in r.cells.values())]
    cell_w = 80
    img, draw, font, label_w, top = _row_canvas(table.title, rows, len(table.columns) * cell_w)
    for k, col in enumerate(table.columns):
        n = next((c.n for r in rows if (c := r.cells.get(col.key, MISSING)).n), None)
        draw.text((label_w + k * cell_w + 4, top - 16), f"{col.label} ({n})" if n else col.label, fill=INK, font=font)
    for i, r in enumerate(rows):
        y = top + i * ROW_H
        for k, col in enumerate(table.columns):
            c: Cell = r.cells.get(col.key, MISSING)
            x = label_w + k * cell_w
            if c.missing:
                draw.text((x + 4, y + 3), "--", fill=INK, font=font)
                continue
            draw.rectangle([x, y, x + cell_w - 2, y + ROW_H - 2], fill=_heat(c.value))
            draw.text((x + 4, y + 3), f"{c.value:.{col.digits}f}", fill=INK if c.value < 0.6 else (255, 255, 255), font=font)
    return np.asarray(img)


FIGURES = {"frequency": frequency_figure, "quality": quality_figure, "goals": goals_figure}


def write_plots(tables: list[Table], path: str | Path) -> list[Path]:
    """Each table that has a figure drawn as a PNG: at `path` when there is one, else at
    `<stem>-<table><suffix>` beside it (`plmd report all --plot fig.png`)."""
    drawn = [t for t in tables if t.name in FIGURES]
    path = Path(path)
    targets = [path] if len(drawn) == 1 else [path.with_name(f"{path.stem}-{t.name}{path.suffix}") for t in drawn]
    return [atomic_save_png(p, FIGURES[t.name](t)) for t, p in zip(drawn, targets)]
