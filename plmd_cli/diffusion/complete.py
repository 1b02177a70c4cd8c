"""Map completion as one call: the plug-and-play API.

    from plmd_cli.diffusion.complete import Completer
    completer = Completer.load("checkpoints/plmd-small")        # once
    labels_pred = completer.complete_labels(labels)             # int16 (H, W) -> int16 (H, W)
    lp = completer.complete_tensor(map_tensor)                  # (n+4, H, W) -> L^P (n+2, H, W)

Any map size works: the observed content is cropped (a square around it, with a margin so the
model can extend rooms past the frontier), resized to the model resolution with nearest
neighbour, completed by the two chains in lockstep, decoded to palette labels, resized back and
pasted into the unknown cells only. Every observed cell comes back exactly as it went in.

Cropping (`crop`): "content" always crops as above; "none" uses the whole map (padded to a
square); "auto" (default) uses "none" for maps that already have the model's resolution, such as
dataset pairs, whose frame is the one the model was trained on, and "content" otherwise.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch

from plmd_cli.core.errors import PlmdError
from plmd_cli.diffusion.checkpoint import load_checkpoint
from plmd_cli.diffusion.device import autocast_dtype, resolve_device
from plmd_cli.diffusion.model import PlmdModel
from plmd_cli.diffusion.config import CROPS, PRECISIONS, SAMPLERS, VIEW_COUNTS, check_choice
from plmd_cli.diffusion.sample import predict_labels, step_beliefs
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    OBSTACLE,
    UNKNOWN,
    Palette,
    labels_to_tensor,
    resize_nearest,
    tensor_to_labels,
)



# The rotations and flips of a square grid, in the order `views` takes them: a left-right flip and a
# half turn first, so 2 and 4 views already cover both mirror images and opposite sides.
DIHEDRAL_VIEWS = ((0, False), (0, True), (2, False), (2, True), (1, False), (1, True), (3, False), (3, True))


def view_of(grids: np.ndarray, quarter_turns: int, flip: bool) -> np.ndarray:
    """(..., H, W) grids seen in one dihedral view: flipped left-right (if `flip`), then turned."""
    g = grids[..., ::-1] if flip else grids
    return np.ascontiguousarray(np.rot90(g, quarter_turns, axes=(-2, -1)))


def unview(grids: np.ndarray, quarter_turns: int, flip: bool) -> np.ndarray:
    """The inverse of view_of."""
    g = np.rot90(grids, -quarter_turns, axes=(-2, -1))
    return np.ascontiguousarray(g[..., ::-1] if flip else g)


def map_seed(seed: int, index: int) -> int:
    """The seed of map `index` of one completion call, so that batching changes no map's result."""
    return seed * 1_000_003 + index


def decide_mode(small: np.ndarray, label_probs: np.ndarray, obstacle_threshold: float | None = None) -> np.ndarray:
    """Each unknown cell of (B, R, R) grids from its belief (B, L, R, R) over every label: the most
    likely label, or with `obstacle_threshold` θ the most likely blocking one (obstacle or a
    category) where their summed probability is at least θ and the most likely other one (outside,
    free) elsewhere. Blocking cells are the rarer class, so an IoU-optimal decision sits below 0.5:
    θ = 0.25 (chosen on training houses) lifts the shipped model's obstacle IoU on the held-out
    houses from 0.35 to 0.40, and costs 1.8 dB of PSNR (experiments/eval-thr25): a map for planning
    around obstacles, not the default."""
    if obstacle_threshold is None:
        decided = label_probs.argmax(1)
    else:
        blocking = label_probs[:, OBSTACLE:].sum(1) >= obstacle_threshold
        decided = np.where(blocking, OBSTACLE + label_probs[:, OBSTACLE:].argmax(1), label_probs[:, :OBSTACLE].argmax(1))
    return np.where(small != UNKNOWN, small, decided).astype(np.int16)


@dataclass(frozen=True)
class Completion:
    """One completed map: `labels` (a sample, or the vote of several), `probabilities` (n, H, W)
    per category (see complete_with_probabilities) and, for categorical and oneshot models, `mode`:
    each cell's most likely label under the first reverse step's belief (the posterior mode, an
    aggregate over completions rather than one of them). Observed cells are kept in both maps."""

    labels: np.ndarray
    probabilities: np.ndarray
    mode: np.ndarray | None


@dataclass(frozen=True)
class Crop:
    """A square window (may extend past the map; outside cells count as unknown)."""

    top: int
    left: int
    size: int


def content_crop(observed: np.ndarray, margin: float, min_size: int = 1) -> Crop | None:
    """Square around the observed cells, grown by `margin` of their extent on each side."""
    rows, cols = np.nonzero(observed)
    if rows.size == 0:
        return None
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    side = max(r1 - r0, c1 - c0)
    size = max(int(np.ceil(side * (1 + 2 * margin))), min_size, 1)
    top = int((r0 + r1) // 2 - size // 2)
    left = int((c0 + c1) // 2 - size // 2)
    return Crop(top, left, size)


def whole_map_crop(shape: tuple[int, int]) -> Crop:
    h, w = shape
    size = max(h, w)
    return Crop((h - size) // 2, (w - size) // 2, size)


def _window(labels: np.ndarray, crop: Crop) -> np.ndarray:
    h, w = labels.shape
    out = np.full((crop.size, crop.size), UNKNOWN, dtype=labels.dtype)
    r0, c0 = max(crop.top, 0), max(crop.left, 0)
    r1, c1 = min(crop.top + crop.size, h), min(crop.left + crop.size, w)
    if r1 > r0 and c1 > c0:
        out[r0 - crop.top : r1 - crop.top, c0 - crop.left : c1 - crop.left] = labels[r0:r1, c0:c1]
    return out


def _paste_back(labels: np.ndarray, grid: np.ndarray, crop: Crop) -> np.ndarray:
    """A grid at model resolution, scaled back to the crop and pasted into the map's unknown cells."""
    return _paste(labels, resize_nearest(grid, crop.size, crop.size).astype(np.int16), crop)


def _paste(labels: np.ndarray, window: np.ndarray, crop: Crop) -> np.ndarray:
    out = labels.copy()
    h, w = labels.shape
    r0, c0 = max(crop.top, 0), max(crop.left, 0)
    r1, c1 = min(crop.top + crop.size, h), min(crop.left + crop.size, w)
    if r1 > r0 and c1 > c0:
        region = out[r0:r1, c0:c1]
        pred = window[r0 - crop.top : r1 - crop.top, c0 - crop.left : c1 - crop.left]
        unknown = region == UNKNOWN
        region[unknown] = pred[unknown]
    return out


def majority_vote(draws: np.ndarray, n_labels: int) -> np.ndarray:
    """(B, K, H, W) label grids -> (B, H, W): each cell's most frequent label; ties go to the lower label."""
    counts = np.stack([(draws == label).sum(1) for label in range(n_labels)], axis=1)
    return counts.argmax(1).astype(np.int16)


class Completer:
    """A loaded PLMD model that completes label maps in memory."""

    def __init__(self, model: PlmdModel, config: dict | None = None, device: str | torch.device = "cpu",
                 crop_margin: float = 0.25, batch_size: int = 8, crop: str = "auto", precision: str = "auto",
                 obstacle_threshold: float | None = None, views: int = 1):
        """`precision` "auto" (default) samples under bf16 autocast where the hardware has it:
        3.4x faster than fp32 for the deep net on this project's CPU (benchmarks/complete.py), and
        the numerics the networks were trained in; "fp32" gives the same bytes on every CPU.
        `obstacle_threshold`: the posterior mode's decision rule (decide_mode; None: the argmax).
        `views` (1, 2, 4, 8): the belief that the mode and the probabilities are read from is the
        mean over that many rotations and flips of the input (DIHEDRAL_VIEWS), each turned back.
        The nets were trained on rotated and flipped maps, so every view is an input they know;
        where they are not equivariant the mean keeps what the views agree on (8 views: +0.17 dB,
        +0.015 mIoU for the shipped model's mode on the held-out houses, experiments/probes/tta_probe.py).
        A sample (a diffusion model's labels) is one chain in the input's own view either way."""
        check_choice("crop", crop, CROPS)
        check_choice("precision", precision, PRECISIONS)
        if not 0 <= crop_margin <= 4:
            raise PlmdError(f"--margin must lie in [0, 4], got {crop_margin}.")
        if obstacle_threshold is not None and not 0 < obstacle_threshold <= 1:
            raise PlmdError(f"--obstacle-threshold must lie in (0, 1], got {obstacle_threshold}.")
        check_choice("views", views, VIEW_COUNTS)
        self.obstacle_threshold = obstacle_threshold
        self.views = int(views)
        self.crop = crop
        if views > 1 and not (model.cfg.categorical or model.cfg.spec.oneshot):
            raise PlmdError("--views averages a belief, which this checkpoint's image head does not give "
                            "(draw --samples K for a per-cell vote instead).")
        # channels_last lets oneDNN skip layout conversions around every conv: ~25 % faster on CPU.
        self.model = model.eval().to(memory_format=torch.channels_last)
        self.config = config or {}
        self.device = torch.device(device)
        self.crop_margin = float(crop_margin)
        self.batch_size = int(batch_size)
        self.autocast = autocast_dtype(precision, self.device)

    @classmethod
    def load(cls, checkpoint_dir: str | os.PathLike, device: str = "cpu", palette: str | Palette | None = None,
             **kwargs) -> "Completer":
        """`palette`, when given, must be the checkpoint's (the maps you will pass are drawn in it)."""
        dev = resolve_device(device)
        model, cfg = load_checkpoint(checkpoint_dir, dev, palette=palette)
        return cls(model, cfg, dev, **kwargs)

    @property
    def palette(self) -> Palette:
        return self.model.palette

    @property
    def resolution(self) -> int:
        return self.model.cfg.resolution

    @property
    def variant(self) -> str:
        return self.model.cfg.variant

    @property
    def T(self) -> int:
        return self.model.sde.T

    @property
    def default_steps(self) -> int:
        """Reverse steps used when none are asked for: the checkpoint's recommendation, else T."""
        return int(self.model.cfg.default_steps or self.T)

    # ---- the core: many label grids at once ---------------------------------------------------
    def complete_many(self, maps: list[np.ndarray], steps: int | None = None, sampler: str = "sde",
                      seed: int = 0, on_batch=None, crop: str | None = None, samples: int = 1) -> list[np.ndarray]:
        """Complete several label grids (any sizes); chunks of `batch_size` share one chain run.

        The same (map, seed) gives the same result whatever else is in the batch: each map's noise
        comes from its own generator seeded with (seed, position in `maps`). `on_batch(n)` is
        called after each chunk of n maps (progress bars). `samples` > 1 draws that many
        completions per map and keeps each cell's most frequent label (a consensus map: one
        sample is one plausible layout, the vote keeps what the samples agree on).
        """
        return [c.labels for c in self._run(maps, steps, sampler, seed, on_batch, crop, samples, False)]

    def complete_with_probabilities(self, maps: list[np.ndarray], steps: int | None = None, sampler: str = "sde",
                                    seed: int = 0, on_batch=None, crop: str | None = None,
                                    samples: int = 1) -> list[tuple[np.ndarray, np.ndarray]]:
        """As complete_many, plus each map's per-category probability (n, H, W) float32.

        A categorical model gives its class probabilities at the first reverse step, p(x0 | x_T,
        mu): the marginal belief about each cell, where a single sample commits to one layout (a
        oneshot model gives its prediction's). Other models give the frequency of each category
        over the `samples` completions. Observed cells hold their observed category (1) or
        nothing (0); cells outside the completed window hold 0.
        """
        return [(c.labels, c.probabilities) for c in self.complete_all(maps, steps, sampler, seed, on_batch, crop, samples)]

    def complete_all(self, maps: list[np.ndarray], steps: int | None = None, sampler: str = "sde", seed: int = 0,
                     on_batch=None, crop: str | None = None, samples: int = 1) -> list[Completion]:
        """As complete_with_probabilities, plus the posterior mode where the model has one."""
        return self._run(maps, steps, sampler, seed, on_batch, crop, samples, True)

    def beliefs(self, maps: list[np.ndarray], steps: int | None = None, seed: int = 0, on_batch=None,
                crop: str | None = None) -> list[Completion]:
        """The first reverse step's belief of each map, without the rest of the chain: one call of
        each network (a oneshot model's one call). `probabilities` and `mode` are exactly those of
        complete_all with the same seed and steps (the chain's first step draws the same noise);
        `labels` is the mode, since no sample is drawn. This is what navigation reads: the goal
        probabilities and the most likely map, at the cost of a planner step."""
        if not (self.model.cfg.categorical or self.model.cfg.spec.oneshot):
            raise PlmdError("a first-step belief needs a categorical or oneshot checkpoint; this one has an image head "
                            "(use the full chain instead).")
        return self._run(maps, steps, "sde", seed, on_batch, crop, 1, True, belief_only=True)

    def _run(self, maps, steps, sampler, seed, on_batch, crop, samples, want_probs, belief_only=False):
        if int(samples) < 1:
            raise PlmdError(f"samples must be at least 1, got {samples}.")
        check_choice("sampler", sampler, SAMPLERS)
        steps = self.default_steps if steps is None else steps
        if not 1 <= int(steps) <= self.T:
            raise PlmdError(f"steps must lie in 1..{self.T} (the checkpoint's T), got {steps}.")
        crop_mode = crop or self.crop
        check_choice("crop", crop_mode, CROPS)
        # A oneshot map is the argmax of its belief, so with several views it needs the belief.
        want_probs = want_probs or (self.views > 1 and self.model.cfg.spec.oneshot)
        n = self.palette.n
        results: list = [None] * len(maps)
        jobs = []
        for i, labels in enumerate(maps):
            labels = self._check(labels)
            if not (labels != UNKNOWN).any():  # nothing observed: nothing to anchor a completion on
                results[i] = Completion(labels.copy(), np.zeros((n, *labels.shape), np.float32) if want_probs else None,
                                        labels.copy() if want_probs and self.model.cfg.categorical else None)
                continue
            model_frame = labels.shape == (self.resolution, self.resolution)
            if crop_mode == "none" or (crop_mode == "auto" and model_frame):
                window = whole_map_crop(labels.shape)
            else:
                # Never zoom in more than 2x: a few observed cells blown up to the model
                # resolution would be far from the scale the model was trained at.
                window = content_crop(labels != UNKNOWN, self.crop_margin, min_size=self.resolution // 2)
            jobs.append((i, labels, window))
        for k in range(0, len(jobs), self.batch_size):
            chunk = jobs[k : k + self.batch_size]
            R = self.resolution
            small = np.stack([resize_nearest(_window(lab, crop), R, R) for _, lab, crop in chunk])
            seeds = [map_seed(seed, i) for i, _, _ in chunk]
            if belief_only:
                pred, probs, mode = self._first_step(small, steps, seeds)
            else:
                pred, probs, mode = self._complete_voted(small, steps, sampler, seeds, int(samples), want_probs)
            for j, (i, labels, window) in enumerate(chunk):
                results[i] = Completion(_paste_back(labels, pred[j], window),
                                        self._paste_probs(labels, probs[j], window) if want_probs else None,
                                        _paste_back(labels, mode[j], window) if mode is not None else None)
            if on_batch is not None:
                on_batch(len(chunk))
        return results

    def _complete_voted(self, small: np.ndarray, steps, sampler, seeds: list[int], samples: int, want_probs: bool):
        """`samples` completions per map (sample k of map i seeded with (seeds[i], k)), then a
        per-cell vote; category probabilities averaged over the samples."""
        if samples == 1:
            pred, probs, label_probs = self._complete_model_res(small, steps, sampler, seeds, want_probs)
        else:
            many, probs, label_probs = self._complete_model_res(np.repeat(small, samples, axis=0), steps, sampler,
                                                                [s * 1_009 + k for s in seeds for k in range(samples)],
                                                                want_probs)
            pred = majority_vote(many.reshape(len(small), samples, *small.shape[1:]), CATEGORY_BASE + self.palette.n)
            probs, label_probs = (None if a is None else a.reshape(len(small), samples, *a.shape[1:]).mean(1)
                                  for a in (probs, label_probs))
        mode = None
        if label_probs is not None:
            mode = decide_mode(small, label_probs, self.obstacle_threshold)
        return pred, probs, mode

    def _first_step(self, small: np.ndarray, steps, seeds: list[int]):
        """(mode, category probabilities, mode) of (B, R, R) grids from the first step's belief
        (averaged over self.views views, as complete_all does)."""
        label_probs = self.first_step_beliefs(small, seeds, steps)
        if self.views > 1:
            label_probs = self._view_mean(small, label_probs, seeds, steps)
        mode = decide_mode(small, label_probs, self.obstacle_threshold)
        return mode, label_probs[:, CATEGORY_BASE : CATEGORY_BASE + self.palette.n], mode

    def _complete_model_res(self, small: np.ndarray, steps, sampler, seeds: list[int], want_probs: bool = False):
        """(B, R, R) label grids at model resolution -> (completed grids with observed cells kept,
        category probabilities (B, n, R, R) or None, label probabilities (B, L, R, R) or None)."""
        inp = torch.from_numpy(small.astype(np.int64)).to(self.device)
        # One generator per map, so batching does not change any map's result.
        gens = [torch.Generator().manual_seed(s) for s in seeds]
        extras = {} if want_probs else None
        with self._precision():
            pred = predict_labels(self.model, inp, steps, sampler, gens, extras)
        probs = self._category_probs(pred, extras.get("probs")).cpu().numpy() if want_probs else None
        label_probs = extras.get("label_probs") if want_probs else None
        label_probs = None if label_probs is None else label_probs.float().cpu().numpy()
        pred = pred.cpu().numpy().astype(np.int16)
        if label_probs is not None and self.views > 1:
            label_probs = self._view_mean(small, label_probs, seeds, steps)
            probs = label_probs[:, CATEGORY_BASE : CATEGORY_BASE + self.palette.n]
            if self.model.cfg.spec.oneshot:  # its map is its argmax, now of the mean belief
                pred = decide_mode(small, label_probs)
        return pred, probs, label_probs

    def _view_mean(self, small: np.ndarray, first_view: np.ndarray, seeds: list[int], steps) -> np.ndarray:
        """The belief (B, L, R, R) averaged over self.views dihedral views; `first_view` is the
        input's own view's (from the chain run already made, with the same seeds)."""
        others = self.view_beliefs(small, seeds, DIHEDRAL_VIEWS[1 : self.views], steps)
        return (first_view + sum(others)) / self.views

    def view_beliefs(self, small: np.ndarray, seeds: list[int], views, steps: int | None = None) -> list[np.ndarray]:
        """first_step_beliefs of each (quarter turns, flip) view of the grids, turned back to the
        input's frame: what `views` averages (experiments/probes/tta_probe.py scores several counts)."""
        return [unview(self.first_step_beliefs(view_of(small, turns, flip), seeds, steps), turns, flip)
                for turns, flip in views]

    def first_step_beliefs(self, small: np.ndarray, seeds: list[int], steps: int | None = None) -> np.ndarray:
        """(B, R, R) label grids at model resolution -> the belief over every label (B, L, R, R) that
        complete_all reads its mode and probabilities from, for map i seeded with seeds[i] (complete_all
        seeds map i of a call with map_seed(seed, i)), without running the rest of the chain."""
        return self.step_beliefs(small, seeds, (0,), steps)[0]

    def step_beliefs(self, small: np.ndarray, seeds: list[int], at=(0,), steps: int | None = None) -> list[np.ndarray]:
        """first_step_beliefs at each step index of `at` of the same chain run (sample.step_beliefs)."""
        inp = torch.from_numpy(small.astype(np.int64)).to(self.device)
        gens = [torch.Generator().manual_seed(s) for s in seeds]
        with self._precision():
            beliefs = step_beliefs(self.model, inp, tuple(at), self.default_steps if steps is None else steps, gens)
        return [b.float().cpu().numpy() for b in beliefs]

    def _precision(self):
        return torch.autocast(self.device.type, dtype=self.autocast or torch.bfloat16, enabled=self.autocast is not None)

    def _category_probs(self, pred: torch.Tensor, class_probs: torch.Tensor | None) -> torch.Tensor:
        """(B, n, R, R): the head's category probabilities, or the completion's one-hot categories."""
        n = self.palette.n
        if class_probs is None:
            cats = torch.arange(CATEGORY_BASE, CATEGORY_BASE + n, device=pred.device)
            return (pred[:, None] == cats[None, :, None, None]).float()
        first = 1 if self.model.cfg.spec.main == "semantic" else CATEGORY_BASE  # semantic: white, then categories
        return class_probs[:, first : first + n].float()

    def _paste_probs(self, labels: np.ndarray, probs: np.ndarray, crop: Crop) -> np.ndarray:
        n = self.palette.n
        out = np.zeros((n, *labels.shape), np.float32)
        window = np.stack([resize_nearest(p, crop.size, crop.size) for p in probs])
        h, w = labels.shape
        r0, c0 = max(crop.top, 0), max(crop.left, 0)
        r1, c1 = min(crop.top + crop.size, h), min(crop.left + crop.size, w)
        if r1 > r0 and c1 > c0:
            out[:, r0:r1, c0:c1] = window[:, r0 - crop.top : r1 - crop.top, c0 - crop.left : c1 - crop.left]
        observed = labels != UNKNOWN
        out[:, observed] = 0.0
        rows, cols = np.nonzero(observed & (labels >= CATEGORY_BASE))
        out[labels[rows, cols] - CATEGORY_BASE, rows, cols] = 1.0
        return out

    def _check(self, labels: np.ndarray) -> np.ndarray:
        labels = np.asarray(labels)
        if labels.ndim != 2:
            raise PlmdError(f"a label grid must be 2-D (H, W), got shape {labels.shape}.")
        if not np.issubdtype(labels.dtype, np.integer):
            raise PlmdError(f"a label grid must hold integers, got {labels.dtype}.")
        top = CATEGORY_BASE + self.palette.n
        if labels.size and (labels.min() < 0 or labels.max() >= top):
            raise PlmdError(
                f"label values must lie in 0..{top - 1} for palette '{self.palette.name}' "
                f"({self.palette.n} categories) of this checkpoint; got {int(labels.min())}..{int(labels.max())}."
            )
        return labels.astype(np.int16, copy=False)

    # ---- conveniences ---------------------------------------------------------------------------
    def complete_labels(self, labels: np.ndarray, steps: int | None = None, sampler: str = "sde",
                        seed: int = 0, crop: str | None = None, samples: int = 1) -> np.ndarray:
        return self.complete_many([labels], steps, sampler, seed, crop=crop, samples=samples)[0]

    def complete_tensor(self, map_tensor, steps: int | None = None, sampler: str = "sde",
                        seed: int = 0, crop: str | None = None, samples: int = 1):
        """(n+4, H, W) map tensor -> L^P = [S^P (n), C^P (2: obstacle, free/explored)] float32.

        Takes what another navigation stack holds: a numpy array or a torch tensor on any device,
        with or without grad. A tensor comes back as a tensor on the same device (no grad), an
        array as an array.
        """
        is_tensor = torch.is_tensor(map_tensor)
        arr = map_tensor.detach().cpu().float().numpy() if is_tensor else np.asarray(map_tensor)
        n = self.palette.n
        if arr.ndim != 3 or arr.shape[0] != n + 4:
            raise PlmdError(
                f"the map tensor must have shape ({n + 4}, H, W) for palette '{self.palette.name}' "
                f"({n} categories + 4), got {tuple(arr.shape)}."
            )
        labels = tensor_to_labels(arr)
        lp = labels_to_tensor(self.complete_labels(labels, steps, sampler, seed, crop, samples), n)[: n + 2]
        return torch.from_numpy(lp).to(map_tensor.device) if is_tensor else lp
