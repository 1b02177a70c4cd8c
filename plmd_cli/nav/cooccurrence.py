"""Object co-occurrence from the training houses' true maps: the offline scorer of `prior`,
`mcoconav` and `iin`'s prior explorer, in place of their language models' common sense.

For every training house (procedural seeds 0..419, the houses the shipped model learned from;
navigation runs on other houses) we take navigable points on a 0.5 m lattice of its true label
map and note which categories have a cell within R = 4 m of each point. Then

    P(g | c) = (points with both g and c within R + a * P(g)) / (points with c within R + a)

with a = 20 points of additive smoothing towards the base rate P(g) (points with g within R /
all points). A frontier's score is the largest P(g | c) over the categories c mapped near it
(P(g | g) = 1: the goal itself is the strongest cue), or the base rate when none is.

The table ships as package data (cooccurrence.json); rebuild it with

    python -m plmd_cli.nav.cooccurrence --seeds 0-419 --out plmd_cli/nav/cooccurrence.json
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError

DEFAULT_PATH = Path(__file__).with_name("cooccurrence.json")
SMOOTHING_POINTS = 20.0


@dataclass(frozen=True)
class Cooccurrence:
    radius_m: float
    base: dict  # {goal category: P(goal within R)}
    given: dict  # {goal category: {category: P(goal within R | category within R)}}

    def score(self, goal: str, present) -> float:
        """P(goal near here | the categories `present` near here): the strongest single cue."""
        if goal in present:
            return 1.0
        table = self.given.get(goal, {})
        cues = [table[c] for c in present if c in table]
        return max(cues) if cues else float(self.base.get(goal, 0.0))


@lru_cache(maxsize=4)
def load_cooccurrence(path: str | None = None) -> Cooccurrence:
    p = Path(path) if path else DEFAULT_PATH
    try:
        doc = json.loads(p.read_text())
        return Cooccurrence(float(doc["radius_m"]), dict(doc["base"]), {g: dict(t) for g, t in doc["given"].items()})
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise PlmdError(f"co-occurrence table {p} is unreadable ({type(e).__name__}); rebuild it with "
                        "`python -m plmd_cli.nav.cooccurrence`.") from None


def categories_near(labels: np.ndarray, rc: tuple[int, int], radius_cells: float, palette) -> set[str]:
    """Palette categories with a cell within `radius_cells` of `rc` on a label grid."""
    from plmd_cli.labelmap import CATEGORY_BASE

    r, c = int(rc[0]), int(rc[1])
    k = int(np.ceil(radius_cells))
    h, w = labels.shape
    r0, r1, c0, c1 = max(0, r - k), min(h, r + k + 1), max(0, c - k), min(w, c + k + 1)
    if r0 >= r1 or c0 >= c1:
        return set()
    yy, xx = np.ogrid[r0 - r : r1 - r, c0 - c : c1 - c]
    patch = labels[r0:r1, c0:c1][(yy * yy + xx * xx) <= radius_cells * radius_cells]
    found = np.unique(patch[patch >= CATEGORY_BASE]) - CATEGORY_BASE
    return {palette.categories[int(i)] for i in found if 0 <= i < palette.n}


def house_counts(seed: int, palette, radius_m: float, stride_m: float = 0.5) -> tuple[int, np.ndarray, np.ndarray]:
    """(points, per-category near counts (n,), pairwise near-both counts (n, n)) of one house."""
    from scipy import ndimage

    from plmd_cli.labelmap import CATEGORY_BASE
    from plmd_cli.world import generate_house, scene_from_house

    scene = scene_from_house(generate_house(seed))
    labels = scene.topdown_labels(palette)
    res = scene.grid.metres_per_pixel
    step = max(1, int(round(stride_m / res)))
    lattice = np.zeros(scene.grid.shape, dtype=bool)
    lattice[::step, ::step] = True
    pts = np.nonzero(lattice & scene.navigable)
    near = np.zeros((palette.n, pts[0].size), dtype=bool)
    for k in range(palette.n):
        cells = labels == CATEGORY_BASE + k
        if cells.any():
            near[k] = ndimage.distance_transform_edt(~cells)[pts] * res <= radius_m
    nf = near.astype(np.int64)
    return pts[0].size, nf.sum(axis=1), nf @ nf.T


def build(seeds: list[int], palette_name: str = "plmd", radius_m: float = 4.0, goals=None, progress=None) -> dict:
    from plmd_cli.labelmap import load_palette
    from plmd_cli.nav.config import HM3D_GOALS

    palette = load_palette(palette_name)
    goal_names = sorted({palette.categories[palette.category_index(g)] for g in (goals or HM3D_GOALS)})
    n = palette.n
    points, single, pair = 0, np.zeros(n, np.int64), np.zeros((n, n), np.int64)
    for i, seed in enumerate(seeds):
        p, s, pp = house_counts(seed, palette, radius_m)
        points, single, pair = points + p, single + s, pair + pp
        if progress is not None:
            progress(i + 1, len(seeds))
    cats = list(palette.categories)
    base, given = {}, {}
    for g in goal_names:
        gi = cats.index(g)
        pg = single[gi] / max(points, 1)
        base[g] = round(float(pg), 5)
        given[g] = {c: round(float((pair[gi, ci] + SMOOTHING_POINTS * pg) / (single[ci] + SMOOTHING_POINTS)), 5)
                    for ci, c in enumerate(cats) if c != g}
    return {"format": "plmd-cooccurrence", "format_version": 1, "palette": palette.name, "radius_m": radius_m,
            "smoothing_points": SMOOTHING_POINTS, "houses": f"{min(seeds)}-{max(seeds)}" if seeds else "",
            "num_houses": len(seeds), "points": int(points),
            "near_counts": {c: int(single[k]) for k, c in enumerate(cats)}, "base": base, "given": given}


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def main(argv: list[str] | None = None) -> None:
    from plmd_cli.core.io import atomic_write_json

    ap = argparse.ArgumentParser(description="Build the co-occurrence table from training houses' true maps.")
    ap.add_argument("--seeds", default="0-419", help="house seeds, e.g. 0-419 (the training houses)")
    ap.add_argument("--radius", type=float, default=4.0)
    ap.add_argument("--palette", default="plmd")
    ap.add_argument("--out", default=str(DEFAULT_PATH))
    args = ap.parse_args(argv)
    doc = build(_seeds(args.seeds), args.palette, args.radius,
                progress=lambda i, n: print(f"\r{i}/{n} houses", end="", file=sys.stderr, flush=True))
    print(file=sys.stderr)
    atomic_write_json(args.out, doc)
    print(json.dumps({"out": args.out, "houses": doc["num_houses"], "points": doc["points"], "base": doc["base"]}))


if __name__ == "__main__":
    main()
