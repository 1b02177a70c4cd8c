"""Map-quality evaluation of completions against the true layout, beside simple baselines.

For every pair of a split: the input (masked map), the reference (the scene's true layout `truth`
when the dataset has it, else the explored `target`), and one prediction per variant:

- plmd            the completion model (needs a checkpoint): one reverse chain per pair (or the
                  per-cell vote of --samples chains)
- plmd_mode       the same checkpoint's posterior mode: each cell's most likely label under the
                  first reverse step's belief p(x0 | x_T, mu) (categories from the semantic net,
                  free / obstacle / unknown from the obstacle net; Completion.mode), taken from
                  the same chain run as `plmd`. An aggregate of the completions the model believes
                  in, not a sample, so it pays none of a sample's squared-error price
                  (categorical checkpoints only)
- oneshot         the learned baseline: a one-step per-cell classifier (`plmd train --variant
                  oneshot` on the same data), what a user would pick instead of diffusion
- unknown         unknown cells left unknown (the input itself): the floor
- free            unknown cells filled as free space
- nn_top1         nearest-neighbour retrieval of a TRAIN target using only the observed region
                  (fraction of observed cells whose label differs), pasted into the unknown cells
- nn_top5_oracle  of the 5 nearest TRAIN targets, the one with the best unknown-region PSNR
                  (an upper bound for retrieval, as in the paper's memorization check, Table 5)
- chance          goal finding only: the hit rate of a uniformly random cell of the house
- layout_oracle   on datasets of the embedded houses, asked for by name: K furniture redraws of
  walls_oracle    the house with its rooms kept (or with the room types shuffled), cropped like
                  the pair (report/oracle.py); the map is each cell's most frequent label over
                  the redraws, the goal probabilities the share of redraws with the category
                  there: how good a completion could be if it knew the unseen rooms / walls

Scored region: cells unknown in the input that the reference knows (a cell the reference never
saw cannot be judged). Metrics: see report/metrics.py. Goal hit rate: for each goal category
(default the HM3D ObjectNav six) that the reference holds but the input does not show, the best
localization candidate on the prediction must lie within 1 m of a reference cell of the category;
no candidate counts as a miss. Learned variants are scored a second way too (goal_hit_rate_prob):
the best candidate of their per-category probability map (localize_probability: the cell with the
most goal probability within the hit radius), which is where the goal is likely over all
completions, not where one completion drew it.

Outputs in the run folder: config.json, pairs.jsonl (one record per pair, appended, so an
interrupted run resumes), evaluation.json (config, aggregates, per-pair records; for `report`),
examples/ (PNG predictions of a few pairs spread over the split) and grid.png.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from contextlib import nullcontext
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from plmd_cli.core.config import changed_settings
from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import append_jsonl, atomic_write_json, read_jsonl
from plmd_cli.core.provenance import provenance
from plmd_cli.diffusion.checkpoint import checkpoint_identity
from plmd_cli.diffusion.config import SAMPLERS, VIEW_COUNTS, check_choice
from plmd_cli.labelmap import CATEGORY_BASE, FREE, UNKNOWN, labels_to_rgb, read_label_map, write_label_map
from plmd_cli.localize import LocalizeConfig, ProbabilityConfig, localize, localize_probability
from plmd_cli.data.store import Dataset, open_dataset
from plmd_cli.report.oracle import ORACLES, LayoutOracle
from plmd_cli.report.metrics import (
    BOUNDARY_TOLERANCE,
    PSNR_CAP_DB,
    cell_accuracy,
    chance_goal_hit,
    finite_psnr,
    goal_hit,
    goal_hits_by_category,
    map_metrics,
    psnr,
)

LEARNED = ("plmd", "oneshot")  # variants that need a checkpoint of their own
MODE = "plmd_mode"  # the plmd checkpoint's posterior mode (categorical head)
BASELINES = ("unknown", "free", "nn_top1", "nn_top5_oracle")
ALL_VARIANTS = LEARNED + (MODE,) + BASELINES + ("chance",) + ORACLES
METRIC_KEYS = ("psnr", "psnr_full", "obstacle_iou", "semantic_miou", "boundary_f1", "accuracy", "accuracy_all")
NOISES = ("per-pair", "shared")
OBJECTNAV_GOALS = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")
EVALUATION_FORMAT = "plmd-evaluation"


# EvaluateConfig fields added after evaluations were recorded: what a folder written without one did.
LEGACY_SETTINGS = {"noise": "shared", "retrieval_data": None, "obstacle_threshold": None, "views": 1,
                   "oracle_furnishings": 32}


@dataclass(frozen=True)
class EvaluateConfig:
    data: str
    checkpoint: str | None = None
    oneshot: str | None = None  # checkpoint of the learned oneshot baseline
    split: str = "val"
    variants: tuple[str, ...] = ()  # () = plmd (when a checkpoint is given) + every baseline
    limit: int | None = None
    steps: int | None = None  # sampling steps (None: the checkpoint's default steps, else its T)
    sampler: str = "sde"
    samples: int = 1  # completions per pair; >1 scores their per-cell vote
    precision: str = "auto"  # sampling precision (see Completer)
    seed: int = 0
    # "per-pair": each pair's noise comes from (seed, pair id), so the scores average over noise
    # draws as well as pairs. "shared": every pair gets the same draw, as records made before
    # 2026-12-21 did: a single sample then renders the same layout wherever the input says little.
    noise: str = "per-pair"
    goals: tuple[str, ...] = OBJECTNAV_GOALS
    hit_radius_m: float = 1.0
    metres_per_pixel: float | None = None  # None: from dataset.json, else 0.05
    boundary_tolerance: int = BOUNDARY_TOLERANCE
    retrieval_pool: int = 1000  # at most this many distinct TRAIN targets (seeded subsample)
    # Where the nn baselines retrieve from: this dataset's TRAIN pairs (None: cfg.data's own), so
    # that a folder of new houses, which has no training pairs of its own, can be scored beside them.
    retrieval_data: str | None = None
    retrieval_k: int = 5
    min_cluster_size: int = 10
    examples: int = 4  # pairs drawn in grid.png
    # What a prediction is scored against: "truth" (the scene's real layout, when the pair has
    # one), or "target" (the explored map at step F, the paper's s_gt / c_gt).
    reference: str = "truth"
    # The learned models' decided maps (plmd_mode, oneshot): obstacle or object where their summed
    # probability is at least this (diffusion.complete.decide_mode); None: each cell's argmax.
    obstacle_threshold: float | None = None
    # The learned models' beliefs (plmd_mode, probability goal hits, the oneshot map): the mean
    # over this many rotations and flips of the input (Completer's views; 1: the input's own).
    views: int = 1
    oracle_furnishings: int = 32  # furniture redraws per house behind the layout oracles' beliefs

    def __post_init__(self) -> None:
        check_choice("reference", self.reference, ("truth", "target"))
        check_choice("views", self.views, VIEW_COUNTS)
        if self.obstacle_threshold is not None and not 0 < self.obstacle_threshold <= 1:
            raise PlmdError(f"--obstacle-threshold must lie in (0, 1], got {self.obstacle_threshold}.")
        check_choice("sampler", self.sampler, SAMPLERS)
        check_choice("noise", self.noise, NOISES)

    def pair_seed(self, pair_id: str) -> int:
        """The seed a pair's completions are drawn with (the same in every run with this seed)."""
        if self.noise == "shared":
            return self.seed
        digest = hashlib.sha256(f"{self.seed}:{pair_id}".encode()).digest()
        return int.from_bytes(digest[:4], "little")  # small: the Completer multiplies it into torch's seed

    def resolved_variants(self) -> tuple[str, ...]:
        if not self.variants:  # the oracles are asked for by name: ~20 s per house, embedded houses only
            return tuple(v for v in ALL_VARIANTS
                         if (self.checkpoint_of(v) or v not in LEARNED + (MODE,)) and v not in ORACLES)
        bad = [v for v in self.variants if v not in ALL_VARIANTS]
        if bad:
            raise PlmdError(f"unknown --variants {', '.join(bad)}; choose from {', '.join(ALL_VARIANTS)}.")
        for v in ("plmd", MODE):
            if v in self.variants and not self.checkpoint:
                raise PlmdError(f"--variants {v} needs --checkpoint CKPT (a folder written by plmd train).")
        if "oneshot" in self.variants and not self.oneshot:
            raise PlmdError("--variants oneshot needs --oneshot CKPT (from plmd train --variant oneshot).")
        if any(v in ORACLES for v in self.variants) and self.reference != "truth":
            raise PlmdError("the layout oracles are scored against the true layout; drop --reference target.")
        return tuple(dict.fromkeys(self.variants))

    def checkpoint_of(self, variant: str) -> str | None:
        return {"plmd": self.checkpoint, MODE: self.checkpoint, "oneshot": self.oneshot}.get(variant)


# ---- retrieval baseline --------------------------------------------------------------------------


class RetrievalIndex:
    """Distinct TRAIN targets, compared with a query only on the query's observed cells."""

    def __init__(self, targets: np.ndarray, ids: list[str]):
        self.targets = targets  # (P, H, W) int16
        self.ids = ids

    @classmethod
    def from_dataset(cls, ds: Dataset, pool: int, seed: int) -> "RetrievalIndex":
        seen, recs = set(), []
        for r in ds.split("train"):
            if r["target"] not in seen:
                seen.add(r["target"])
                recs.append(r)
        if not recs:
            raise PlmdError(
                f"{ds.root} has no train pairs, which the nearest-neighbour baselines retrieve from; "
                "drop nn_top1/nn_top5_oracle from --variants."
            )
        if len(recs) > pool:
            pick = np.sort(np.random.default_rng(seed).choice(len(recs), size=pool, replace=False))
            recs = [recs[i] for i in pick]
        return cls(np.stack([ds.read(r, "target") for r in recs]), [r["target"] for r in recs])

    def nearest(self, query: np.ndarray, k: int) -> list[int]:
        observed = query != UNKNOWN
        if not observed.any():
            return list(range(min(k, len(self.ids))))
        mismatch = (self.targets[:, observed] != query[observed]).mean(axis=1)
        order = np.argsort(mismatch, kind="stable")  # stable: ties keep pool order -> deterministic
        return [int(i) for i in order[:k]]


def paste_unknown(inp: np.ndarray, fill: np.ndarray) -> np.ndarray:
    """Observations stay anchored; only unknown cells take the filler's labels."""
    return np.where(inp == UNKNOWN, fill, inp).astype(np.int16)


# ---- per pair ------------------------------------------------------------------------------------


def _jsonable_float(x: float | None):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return None
    return float(x)


def goal_trials(inp, ref, palette, goals) -> dict[str, int]:
    """{category name: label} of the goals the reference holds but the input does not show: the
    goals a method has to find in the unknown part of the map."""
    out = {}
    for goal in goals:
        k = palette.find_category(goal)
        if k is None:
            continue
        lab = CATEGORY_BASE + k
        if (ref == lab).any() and not (inp == lab).any():
            out[palette.categories[k]] = lab
    return out


def goal_hits(pred, trials: dict, ref, palette, metres_per_pixel, cfg: EvaluateConfig, probs=None) -> dict:
    """{goal: hit} over the trials: the best localization candidate of the label map `pred`, or
    of the per-category probabilities `probs` (n, H, W) when given, within the hit radius."""
    out = {}
    lcfg = LocalizeConfig(min_cluster_size=cfg.min_cluster_size)
    for name, lab in trials.items():
        if probs is None:
            res = localize(pred, palette, name, config=lcfg)
        else:
            # Always a guess (floor 0), as the chance row makes one: a shy model is not a better one.
            res = localize_probability(probs, palette, name, metres_per_pixel=metres_per_pixel,
                                       prob=ProbabilityConfig(radius_m=cfg.hit_radius_m, floor=0.0))
        best = (res.best.row, res.best.col) if res.best else None
        out[name] = bool(goal_hit(best, ref, lab, metres_per_pixel, cfg.hit_radius_m))
    return out


def score_prediction(pred, inp, ref, ref_rgb, region, palette, metres_per_pixel, cfg, probs=None,
                     kind: str = "truth") -> dict:
    m = map_metrics(pred, ref, labels_to_rgb(pred, palette), ref_rgb, region, cfg.boundary_tolerance)
    # The scored region holds the cells the reference knows, so with the true layout it is the
    # house: "free" is handed the footprint. accuracy_all scores every unknown cell instead, the
    # outside (unknown in the true layout: no house there) included.
    m["accuracy_all"] = cell_accuracy(pred, ref, inp == UNKNOWN) if kind == "truth" else None
    rec = {k: _jsonable_float(finite_psnr(v) if k.startswith("psnr") else v) for k, v in m.items()}
    rec["identical_region"] = m["psnr"] == math.inf
    trials = goal_trials(inp, ref, palette, cfg.goals)
    rec["goal_hits"] = goal_hits(pred, trials, ref, palette, metres_per_pixel, cfg)
    if probs is not None:
        rec["goal_hits_prob"] = goal_hits(pred, trials, ref, palette, metres_per_pixel, cfg, probs)
    return rec


def score_chance(inp, ref, palette, metres_per_pixel, cfg) -> dict:
    """The chance row: no map, only the expected goal hit of a random in-house cell per trial."""
    trials = goal_trials(inp, ref, palette, cfg.goals)
    return {k: None for k in METRIC_KEYS} | {
        "identical_region": False,
        "goal_hits": {name: chance_goal_hit(ref, lab, metres_per_pixel, cfg.hit_radius_m) for name, lab in trials.items()}}


# ---- aggregate -----------------------------------------------------------------------------------


def aggregate(records: list[dict], variants: tuple[str, ...]) -> dict:
    out = {}
    for v in variants:
        rows = [r["variants"][v] for r in records if v in r["variants"]]
        agg: dict = {"pairs": len(rows)}
        for key in METRIC_KEYS:
            vals = [row[key] for row in rows if row.get(key) is not None]
            agg[key] = float(np.mean(vals)) if vals else None
            agg[f"{key}_n"] = len(vals)
        hits = [h for row in rows for h in row["goal_hits"].values()]
        agg["goal_hit_rate"] = float(np.mean(hits)) if hits else None
        agg["goal_trials"] = len(hits)
        prob_hits = [h for row in rows for h in row.get("goal_hits_prob", {}).values()]
        agg["goal_hit_rate_prob"] = float(np.mean(prob_hits)) if prob_hits else None
        agg["goal_trials_prob"] = len(prob_hits)  # the same trials, for a variant that has both
        agg["goal_hits_by_category"] = goal_hits_by_category(rows)
        agg["identical_region_pairs"] = sum(bool(row.get("identical_region")) for row in rows)
        secs = [row.get("seconds", 0.0) for row in rows]
        agg["seconds_per_pair"] = float(np.mean(secs)) if secs else None
        out[v] = agg
    return out


# ---- example grid --------------------------------------------------------------------------------


def _tile(labels, palette, size: int) -> np.ndarray:
    rgb = labels_to_rgb(labels, palette)
    k = max(1, -(-size // max(rgb.shape[:2])))  # ceil: tiles at least `size` pixels
    return np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)


def example_grid(rows: list[dict], palette, variants: tuple[str, ...], tile: int = 160) -> np.ndarray:
    """rows: {"id", "input", "reference", "reference_kind", variant: labels, "psnr": {variant: dB}}."""
    from PIL import Image, ImageDraw

    # "unknown" is the input itself, which the first column already shows.
    cols = ["input"] + [v for v in variants if v != "unknown"] + ["reference"]
    first = _tile(rows[0]["input"], palette, tile)
    th, tw = first.shape[:2]
    pad, head, label_h = 4, 16, 14
    W = pad + len(cols) * (tw + pad)
    H = head + len(rows) * (th + label_h + pad) + pad
    canvas = Image.new("RGB", (W, H), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for j, c in enumerate(cols):
        draw.text((pad + j * (tw + pad) + 2, 2), c, fill=(0, 0, 0))
    for i, row in enumerate(rows):
        y = head + i * (th + label_h + pad)
        for j, c in enumerate(cols):
            x = pad + j * (tw + pad)
            tile_img = _tile(row[c], palette, tile)
            canvas.paste(Image.fromarray(tile_img), (x, y))
            draw.rectangle([x - 1, y - 1, x + tile_img.shape[1], y + tile_img.shape[0]], outline=(160, 160, 160))
            if c == "input":
                caption = row["id"][:26]
            elif c == "reference":
                caption = row["reference_kind"]
            else:
                p = row["psnr"].get(c)
                caption = f"PSNR {p:.1f} dB" if p is not None else "PSNR -"
            draw.text((x + 2, y + th + 1), caption, fill=(0, 0, 0))
    return np.asarray(canvas)


# ---- the run -------------------------------------------------------------------------------------


def _load_completer(checkpoint: str, ds: Dataset, cfg: EvaluateConfig):
    from plmd_cli.diffusion.complete import Completer  # torch stays out of the baseline path

    return Completer.load(checkpoint, device="cpu", palette=ds.palette, precision=cfg.precision,
                          obstacle_threshold=cfg.obstacle_threshold, views=cfg.views)


def evaluate_pair(pair, ds: Dataset, variants, cfg: EvaluateConfig, metres_per_pixel: float, index, completers: dict,
                  examples_dir, oracle: LayoutOracle | None = None) -> dict:
    """Predict with every variant and score each prediction; writes example PNGs when asked."""
    t0 = time.perf_counter()
    inp = ds.read(pair, "input")
    kind = "truth" if cfg.reference == "truth" and ds.has(pair, "truth") else "target"
    ref = ds.read(pair, kind)
    ref_rgb = labels_to_rgb(ref, ds.palette)
    region = (inp == UNKNOWN) & (ref != UNKNOWN)
    preds: dict[str, np.ndarray] = {}
    record = {"id": pair["id"], "scene": pair.get("scene"), "reference": kind,
              "observed_fraction": float((inp != UNKNOWN).mean()), "region_cells": int(region.sum()),
              "metres_per_pixel": metres_per_pixel,
              "variants": {}}
    near = index.nearest(inp, cfg.retrieval_k) if index is not None else []
    completed = {}  # model -> (Completion, seconds it took)
    oracle_shares: dict = {}
    for v in variants:
        tv = time.perf_counter()
        probs = None
        if v == "chance":
            rec = score_chance(inp, ref, ds.palette, metres_per_pixel, cfg)
            rec["seconds"] = time.perf_counter() - tv
            record["variants"][v] = rec
            continue
        if v in ORACLES:  # the mode of the redraws, and their category shares as goal probabilities
            if kind != "truth":
                raise PlmdError(f"pair {pair['id']} has no true layout, which the layout oracles are scored against.")
            oracle_shares = oracle_shares or oracle.shares(pair, ref)  # both oracles from one set of redraws
            pred = paste_unknown(inp, oracle_shares[v].argmax(0))
            probs = oracle_shares[v][CATEGORY_BASE : CATEGORY_BASE + ds.palette.n] * (inp == UNKNOWN)
        elif v == "unknown":
            pred = inp.copy()
        elif v == "free":
            pred = paste_unknown(inp, np.full_like(inp, FREE))
        elif v == "nn_top1":
            pred = paste_unknown(inp, index.targets[near[0]])
            record["nn_top1"] = index.ids[near[0]]
        elif v == "nn_top5_oracle":
            cands = [paste_unknown(inp, index.targets[i]) for i in near]
            scores = [psnr(labels_to_rgb(c, ds.palette), ref_rgb, region) for c in cands]
            scores = [-math.inf if math.isnan(s) else s for s in scores]
            best = int(np.argmax(scores))
            pred = cands[best]
            record["nn_top5_oracle"] = index.ids[near[best]]
        else:  # a learned variant; plmd and its posterior mode come from one run of the chains
            model = "plmd" if v == MODE else v
            if model not in completed:
                completion = completers[model].complete_all(
                    [inp], steps=cfg.steps, sampler=cfg.sampler, seed=cfg.pair_seed(pair["id"]), samples=cfg.samples)[0]
                completed[model] = (completion, time.perf_counter() - tv)
            completion, model_seconds = completed[model]
            tv = time.perf_counter() - model_seconds  # each variant's time includes the shared chain run
            # A oneshot model's labels are its argmax; with a threshold its decided map is the mode.
            decided = v == MODE or (v == "oneshot" and cfg.obstacle_threshold is not None)
            pred, probs = (completion.mode if decided else completion.labels), completion.probabilities
            pred = np.asarray(pred, dtype=np.int16)
            if pred.shape != inp.shape:
                raise PlmdError(f"the model returned a {pred.shape} map for a {inp.shape} input ({pair['id']}).")
        rec = score_prediction(pred, inp, ref, ref_rgb, region, ds.palette, metres_per_pixel, cfg, probs, kind)
        rec["seconds"] = time.perf_counter() - tv
        record["variants"][v] = rec
        preds[v] = pred
    if examples_dir is not None:
        for v, pred in preds.items():
            write_label_map(examples_dir / f"{pair['id']}_{v}.png", pred, ds.palette)
    record["seconds"] = time.perf_counter() - t0
    return record


def _retrieval_index(ds: Dataset, cfg: EvaluateConfig) -> RetrievalIndex:
    # open_dataset refuses a bank of another palette; the size is checked here.
    bank = open_dataset(cfg.retrieval_data, palette=ds.palette) if cfg.retrieval_data else ds
    if bank.root.resolve() == ds.root.resolve() and cfg.split == "train":
        raise PlmdError(f"the nearest-neighbour baselines retrieve from {ds.root}'s train pairs, which are the pairs "
                        "being scored (each would find its own target); pass --retrieval-data with another dataset "
                        "or drop nn_top1/nn_top5_oracle from --variants.")
    if bank.resolution != ds.resolution:
        raise PlmdError(f"--retrieval-data {bank.root} holds {bank.resolution} px maps, {ds.root} {ds.resolution} px "
                        "ones; retrieval needs maps of one size.")
    return RetrievalIndex.from_dataset(bank, cfg.retrieval_pool, cfg.seed)


def evaluate(
    cfg: EvaluateConfig,
    out_dir: str | Path,
    progress: Callable | None = None,
) -> dict:
    """Run the evaluation described by `cfg` into `out_dir`; returns the evaluation document.

    `progress(description, total)` is a context manager yielding `advance(n=1, status=None)`,
    e.g. plmd_cli.cli.output.progress; None runs silently.
    """
    out_dir = Path(out_dir)
    variants = cfg.resolved_variants()
    ds = open_dataset(cfg.data)
    pairs = ds.split(cfg.split)
    if not pairs:
        splits = sorted({r.get("split") for r in ds.records})
        raise PlmdError(f"{ds.root} has no '{cfg.split}' pairs; its splits are {', '.join(map(str, splits)) or 'none'}.")
    if cfg.limit is not None:
        pairs = pairs[: cfg.limit]
    scales = {p["id"]: ((cfg.metres_per_pixel, "argument") if cfg.metres_per_pixel else ds.metres_per_pixel(p))
              for p in pairs}
    sources = sorted({src for _, src in scales.values()})
    if "default" in sources and cfg.goals:
        unknown = sum(src == "default" for _, src in scales.values())
        raise PlmdError(f"{ds.root}: {unknown} pair(s) do not record their map scale, so a 1 m goal hit cannot be "
                        "measured; pass --metres-per-pixel (or recollect with plmd collect --metres-per-pixel).")

    # Load what can fail before the run folder is created, so a failed start leaves nothing behind.
    completers = {v: _load_completer(cfg.checkpoint_of(v), ds, cfg) for v in LEARNED
                  if v in variants or (v == "plmd" and MODE in variants)}
    if MODE in variants and not completers["plmd"].model.cfg.categorical:
        if cfg.variants:
            raise PlmdError(f"--variants {MODE} needs a checkpoint with a categorical head (plmd train --head "
                            f"categorical); {cfg.checkpoint} has an image head.")
        variants = tuple(v for v in variants if v != MODE)
    if "oneshot" in completers and not completers["oneshot"].model.cfg.spec.oneshot:
        raise PlmdError(f"--oneshot {cfg.oneshot} is a '{completers['oneshot'].variant}' checkpoint; "
                        "train the baseline with plmd train --variant oneshot.")
    needs_nn = any(v.startswith("nn_") for v in variants)
    index = _retrieval_index(ds, cfg) if needs_nn else None
    oracle = LayoutOracle(ds, cfg.oracle_furnishings, cfg.seed) if any(v in ORACLES for v in variants) else None
    config_doc = {"config": asdict(cfg), "variants": list(variants),
                  "checkpoint_files": {v: c.config.get("files") for v, c in completers.items()},
                  "metres_per_pixel_source": sources, "pairs": [p["id"] for p in pairs]}
    config_path = out_dir / "config.json"
    records_path = out_dir / "pairs.jsonl"
    if config_path.exists():
        written = json.loads(config_path.read_text())
        # A setting added since the folder was written did what its legacy value does: an older,
        # unfinished run resumes when this one asks for that, and is refused (naming it) otherwise.
        written["config"] = {**LEGACY_SETTINGS, **written.get("config", {})}
        changed = changed_settings(written, config_doc)
        if changed:
            raise PlmdError(
                f"{out_dir} holds an evaluation with a different configuration ({changed}); pass another --out "
                "or delete that folder."
            )
    else:
        if records_path.exists():
            records_path.unlink()  # records without their config cannot be trusted
        atomic_write_json(config_path, config_doc)
    done = {r["id"]: r for r in read_jsonl(records_path)}

    # Examples spread over the split (consecutive pairs are often the same scene).
    step = max(1, len(pairs) // cfg.examples) if cfg.examples else 1
    example_ids = [p["id"] for p in pairs[::step][: cfg.examples]]
    examples_dir = out_dir / "examples"

    with (progress("evaluate", len(pairs)) if progress else nullcontext(None)) as advance:
        if advance and done:
            advance(sum(p["id"] in done for p in pairs), status="resumed")
        start = time.perf_counter()
        computed = 0
        for pair in pairs:
            if pair["id"] in done:
                continue
            record = evaluate_pair(pair, ds, variants, cfg, scales[pair["id"]][0], index, completers,
                                   examples_dir if pair["id"] in example_ids else None, oracle)
            append_jsonl(records_path, record)
            done[pair["id"]] = record
            computed += 1
            if advance:
                advance(1, status=f"{computed / (time.perf_counter() - start):.2f} pairs/s")
    elapsed = time.perf_counter() - start

    records = [done[p["id"]] for p in pairs]
    doc = {
        "format": EVALUATION_FORMAT,
        "format_version": 2,
        **config_doc,
        "provenance": {
            **provenance("cpu"),
            "models": {v: checkpoint_identity(cfg.checkpoint_of(v)) for v in completers},
            "dataset_manifest_sha256": ds.meta.get("manifest_sha256"),
            # Which houses the numbers are about: tables warn when their cells disagree on it.
            "scene_set": hashlib.sha256("\n".join(sorted({str(p.get("scene")) for p in pairs})).encode()).hexdigest()[:16],
        },
        "dataset": {"root": str(ds.root), "palette": ds.palette.name, "resolution": ds.resolution,
                    "split": cfg.split, "pairs": len(pairs),
                    "references": {k: sum(r["reference"] == k for r in records) for k in ("truth", "target")}},
        "region": "cells unknown in the input and known in the reference",
        "boundary_tolerance_cells": cfg.boundary_tolerance,
        "psnr_cap_db": PSNR_CAP_DB,
        "aggregate": aggregate(records, variants),
        "warnings": [],
        "timing": {"pairs_computed": computed, "seconds": elapsed,
                   "pairs_per_s": computed / elapsed if computed and elapsed > 0 else None},
        "records": records,
    }
    grid_path = out_dir / "grid.png"
    drawn = tuple(v for v in variants if v != "chance")  # chance draws no map
    rows = []
    for pid in example_ids:
        pair = next(p for p in pairs if p["id"] == pid)
        files = {v: examples_dir / f"{pid}_{v}.png" for v in drawn}
        if not all(f.exists() for f in files.values()):
            continue
        kind = done[pid]["reference"]
        row = {"id": pid, "input": ds.read(pair, "input"), "reference": ds.read(pair, kind), "reference_kind": kind,
               "psnr": {v: done[pid]["variants"][v]["psnr"] for v in drawn}}
        row.update({v: read_label_map(f, ds.palette) for v, f in files.items()})
        rows.append(row)
    if rows:
        from plmd_cli.core.io import atomic_save_png

        atomic_save_png(grid_path, example_grid(rows, ds.palette, drawn))
        doc["grid"] = str(grid_path)
    atomic_write_json(out_dir / "evaluation.json", doc)
    return doc
