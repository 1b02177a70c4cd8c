"""The paper-style navigation picture, as PNG frames and an animated GIF (pillow).

One row per robot: its RGB view; its own label map with the path walked (trajectory colour), the
robot (red) and its current long-term goal (cyan); and PLMD's completed map with the goal
candidates ringed, the best in magenta (without PLMD: the scene's true map, the goal in cyan).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from plmd_cli.core.io import atomic_save_png, atomic_write_bytes
from plmd_cli.labelmap import labels_to_rgb

VIEW_H = 240  # every panel is this tall
TITLE_H = 16
TARGET_COLOR = (0, 190, 255)  # the robot's current long-term goal
BEST_COLOR, OTHER_COLOR = (255, 0, 255), (150, 0, 170)  # PLMD's best cluster core, the others


def _bounds(scene) -> tuple[int, int, int, int]:
    rows, cols = np.nonzero(scene.floor)
    pad = 10
    h, w = scene.grid.shape
    return max(0, rows.min() - pad), min(h, rows.max() + pad + 1), max(0, cols.min() - pad), min(w, cols.max() + pad + 1)


class VideoRecorder:
    def __init__(self, folder: str | Path, episode_id: str, robots, title: str) -> None:
        self.folder = Path(folder) / str(episode_id)
        self.gif = Path(folder) / f"{episode_id}.gif"
        self.robots = robots
        self.title = title
        self.box = _bounds(robots[0].scene)
        r0, r1, _c0, _c1 = self.box
        self.scale = VIEW_H / (r1 - r0)
        self.truth = robots[0].scene.topdown_labels(robots[0].palette)
        self.frames: list[Image.Image] = []
        self.paths: list[str] = []

    def _map_panel(self, labels: np.ndarray, robot, marks: list[tuple[str, np.ndarray, tuple]]) -> Image.Image:
        r0, r1, c0, c1 = self.box
        # rows grow with y: flip so that +y points up, as on a floor plan
        rgb = labels_to_rgb(labels[r0:r1, c0:c1], robot.palette)[::-1]
        w = max(1, int(round((c1 - c0) * self.scale)))
        img = Image.fromarray(np.ascontiguousarray(rgb)).resize((w, VIEW_H), Image.NEAREST)
        draw = ImageDraw.Draw(img)

        def xy(rc):
            return ((rc[1] - c0 + 0.5) * self.scale, (r1 - 1 - rc[0] + 0.5) * self.scale)

        pal = robot.palette.reserved
        traj = [xy(robot.grid.world_to_cell(x, y)) for x, y in robot.positions]
        if len(traj) > 1:
            draw.line(traj, fill=tuple(pal.get("trajectory", (255, 128, 128))), width=2)
        for kind, cells, color in marks:
            for rc in cells[:: max(1, len(cells) // 200)]:
                x, y = xy(rc)
                rad = 6 if kind == "ring" else 2
                draw.ellipse([x - rad, y - rad, x + rad, y + rad], outline=color, width=2)
        x, y = xy(robot.cell)
        draw.ellipse([x - 4, y - 4, x + 4, y + 4], fill=(230, 0, 0))
        return img

    def _row(self, robot) -> Image.Image:
        view = Image.fromarray(robot.obs.rgb).resize((VIEW_H * 4 // 3, VIEW_H), Image.BILINEAR)
        marks = [("dot", robot.target.cells, TARGET_COLOR)] if robot.target is not None else []
        own = self._map_panel(robot.labels(), robot, marks)
        a = robot.assist
        if a is not None and a.completed is not None:
            cand = [("ring", np.array([[c.row, c.col]]), BEST_COLOR if k == 0 else OTHER_COLOR)
                    for k, c in enumerate(a.clusters[:5])]
            third, name = self._map_panel(a.completed, robot, cand), f"PLMD completion (call {a.calls})"
        else:
            rows, cols = robot.goal.cells
            third, name = self._map_panel(self.truth, robot, [("dot", np.stack([rows, cols], 1), TARGET_COLOR)]), "true map"
        parts = [view, own, third]
        for img, text in zip(parts, (f"robot {robot.index} view", "robot map", name)):
            d = ImageDraw.Draw(img)
            d.rectangle([0, 0, 6 * len(text) + 6, 12], fill=(255, 255, 255))
            d.text((3, 0), text, fill=(0, 0, 0))
        row = Image.new("RGB", (sum(p.width for p in parts) + 4 * (len(parts) - 1), VIEW_H), (255, 255, 255))
        x = 0
        for p in parts:
            row.paste(p, (x, 0))
            x += p.width + 4
        return row

    def capture(self, t: int, status: str = "") -> None:
        rows = [self._row(r) for r in self.robots]
        width = max(r.width for r in rows)
        frame = Image.new("RGB", (width, TITLE_H + sum(r.height + 2 for r in rows)), (255, 255, 255))
        ImageDraw.Draw(frame).text((4, 2), f"{self.title}  step {t}  {status}", fill=(0, 0, 0))
        y = TITLE_H
        for r in rows:
            frame.paste(r, (0, y))
            y += r.height + 2
        path = self.folder / f"frame_{t:04d}.png"
        atomic_save_png(path, np.asarray(frame))
        self.paths.append(str(path))
        self.frames.append(frame.quantize(colors=128, method=Image.Quantize.MEDIANCUT))

    def finish(self) -> str | None:
        if not self.frames:
            return None
        buf = io.BytesIO()
        self.frames[0].save(buf, format="GIF", save_all=True, append_images=self.frames[1:], duration=120, loop=0)
        atomic_write_bytes(self.gif, buf.getvalue())
        return str(self.gif)
