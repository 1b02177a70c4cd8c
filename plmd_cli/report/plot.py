"""Figure 5 as a PNG: SR and SPL per Diffuse@[x,y] schedule, one panel per task, point size = mean
episode steps (as the paper's figure), SR with its 95 % Wilson interval.

Drawn with Pillow (already a dependency) rather than matplotlib, which the project does not carry.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from plmd_cli.core.io import atomic_save_png
from plmd_cli.report.cells import MISSING, Table

SR_COLOUR = (31, 119, 180)
SPL_COLOUR = (255, 127, 14)
GRID = (225, 225, 225)
INK = (40, 40, 40)
PANEL_W, PANEL_H, PAD = 360, 300, 50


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


def write_frequency_plot(table: Table, path: str | Path) -> Path:
    return atomic_save_png(path, frequency_figure(table))
