"""A seeded stand-in for a segmentation network's errors on the semantic frame.

The paper builds its maps from RedNet predictions, not ground truth. This model reproduces the
error types such a network makes, per frame, on the ground-truth semantic frame:
- missed instances: a visible instance is dropped entirely (miss_prob), and instances smaller
  than min_pixels (scaled to the frame size) are always dropped;
- category confusions: a visible instance is labelled as a confusable category (confusion_prob);
- boundary erosion: erosion_px pixels (at 160 px width; scaled) are removed at every instance
  boundary, as networks blur edges;
- false positives: on average false_positives_per_frame blobs of a random category are painted on
  uncategorised surfaces.
The defaults are guesses of the right order for a RedNet-class model (SemExp reports mapping
with noisy predictions being markedly worse than ground truth); `mode="gt"` returns the frame
unchanged. Only `semantic` is changed; `instance` stays ground truth for evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plmd_cli.core.errors import PlmdError

# Which categories a network tends to mix up (by shape / context); others pick any category.
CONFUSABLE = {
    "chair": ("couch",), "couch": ("chair", "bed"), "bed": ("couch",), "potted plant": ("vase",),
    "toilet": ("sink",), "sink": ("toilet",), "tv": ("refrigerator",), "oven": ("refrigerator",),
    "refrigerator": ("oven",), "dining-table": ("chair",), "book": ("clock",), "clock": ("book",),
    "vase": ("bottle", "potted plant"), "cup": ("bottle", "vase"), "bottle": ("cup", "vase"),
}


@dataclass(frozen=True)
class SegmentationNoise:
    mode: str = "noisy"  # "noisy" or "gt"
    miss_prob: float = 0.15
    confusion_prob: float = 0.08
    erosion_px: int = 1
    false_positives_per_frame: float = 0.1
    min_pixels: int = 6

    def __post_init__(self):
        if self.mode not in ("noisy", "gt"):
            raise PlmdError(f"segmentation mode {self.mode!r} is unknown; use 'noisy' or 'gt'.")
        for name in ("miss_prob", "confusion_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise PlmdError(f"segmentation {name} must be in [0, 1], got {getattr(self, name)}.")

    def apply(self, semantic: np.ndarray, instance: np.ndarray, scene, rng: np.random.Generator) -> np.ndarray:
        if self.mode == "gt":
            return semantic
        H, W = semantic.shape
        scale = W / 160.0
        out = semantic.copy()
        cats = scene.categories
        ids, counts = np.unique(instance[instance > 0], return_counts=True)
        per_inst = {}
        for iid, n in zip(ids.tolist(), counts.tolist()):
            k = int(scene.instance_category[iid])
            if k < 0:
                continue
            if n < self.min_pixels * scale * scale or rng.random() < self.miss_prob:
                per_inst[iid] = -1
            elif rng.random() < self.confusion_prob:
                options = [cats.index(c) for c in CONFUSABLE.get(cats[k], ()) if c in cats] or [j for j in range(len(cats)) if j != k]
                per_inst[iid] = int(options[int(rng.integers(len(options)))])
        for iid, k in per_inst.items():
            out[instance == iid] = k
        e = int(round(self.erosion_px * scale))
        if e > 0:
            edge = np.zeros((H, W), bool)
            edge[1:, :] |= instance[1:, :] != instance[:-1, :]
            edge[:-1, :] |= instance[1:, :] != instance[:-1, :]
            edge[:, 1:] |= instance[:, 1:] != instance[:, :-1]
            edge[:, :-1] |= instance[:, 1:] != instance[:, :-1]
            if e > 1:
                from scipy import ndimage

                edge = ndimage.binary_dilation(edge, iterations=e - 1)
            out[edge & (instance > 0)] = -1
        n_fp = rng.poisson(self.false_positives_per_frame)
        free = np.flatnonzero((out.ravel() < 0) & (instance.ravel() == 0))
        for _ in range(int(n_fp)):
            if len(free) == 0:
                break
            c = int(free[rng.integers(len(free))])
            cy, cx = divmod(c, W)
            ry, rx = rng.uniform(0.02, 0.06, 2) * W
            yy, xx = np.ogrid[:H, :W]
            blob = ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= 1.0
            out[blob & (out < 0)] = int(rng.integers(len(cats)))
        return out
