"""`plmd collect`: explore scenes with FBE and write the label-map dataset (paper 3.2, A.5).

`--explorer paths2d` replaces the rendered FBE episode by shortest-path walks with 2-D ray-cast
views of the true map (data/paths2d.py): ~15x cheaper, true labels, no rendering.

Per (scene, episode) unit: a random start, F FBE steps, a label-map snapshot every `every` steps;
the map at step F is the ground truth s_gt/c_gt. Each earlier snapshot t gives the mask m_t (its
observed cells) and a pair (input = m_t * target, target), plus the scene's true map cropped and
rotated the same way. Every random choice is drawn from a generator seeded by (seed, scene,
episode[, step, aug]), so a unit's bytes do not depend on which worker runs it, or when.
"""

from __future__ import annotations

import contextlib
import functools
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.pairs import snapshot_pairs, split_by_names, split_by_scene
from plmd_cli.data.paths2d import path_views_episode
from plmd_cli.data.store import DatasetWriter
from plmd_cli.labelmap import UNKNOWN, load_palette
from plmd_cli.mapping.explore import ExploreConfig, FrontierExplorer, explored_fraction, run_exploration
from plmd_cli.mapping.mapper import MapperConfig, SemanticMapper


@dataclass(frozen=True)
class CollectConfig:
    scenes: int = 10  # procedural houses generate_house(seed + i), i < scenes
    scene_dir: str | None = None  # or every scene found in this folder
    seed: int = 0
    steps: int = 500  # F
    every: int = 25
    resolution: int = 128
    semantics: str = "noisy"  # noisy (segmentation stand-in) | gt
    palette: str = "plmd"
    episodes_per_scene: int = 1
    augment: int = 1  # views per snapshot: view 0 unrotated, views >= 1 random rotation + flip
    min_pixels: int = 100  # drop pairs whose input has fewer observed (non-white) pixels
    val_fraction: float = 0.2
    crop_margin: int = 2
    mapper: MapperConfig = field(default_factory=MapperConfig)
    explore: ExploreConfig = field(default_factory=ExploreConfig)
    # Options added after collections were made: recorded only when set, so an older run's
    # collect_config.json stays byte-identical and resumes.
    layout: str | None = None  # layout of .npy/.npz top-down maps in scene_dir (None: detected)
    metres_per_pixel: float | None = None  # cell size of scene_dir maps that state none
    val_scenes: tuple[str, ...] | None = None  # held-out scenes by name (--split-file), else val_fraction
    explorer: str = "fbe"  # "fbe": rendered FBE episodes; "paths2d": data/paths2d.py
    family: str = "default"  # the procedural houses' generator family (plmd_cli.world.families)

    def validate(self) -> None:
        def bad(msg: str) -> None:
            raise PlmdError(msg)

        if self.scene_dir is None and self.scenes < 1:
            bad(f"--scenes must be at least 1 (got {self.scenes}).")
        from plmd_cli.world.families import DEFAULT_FAMILY, family_options

        family_options(self.family)
        if self.scene_dir is not None and self.family != DEFAULT_FAMILY:
            bad("--family picks procedural houses; a --scene-dir brings its own scenes (generate them with "
                "`plmd scenes generate --family` instead).")
        if self.steps < 1:
            bad(f"--steps must be at least 1 (got {self.steps}).")
        if self.every < 1 or self.every >= self.steps:
            bad(f"--every must lie in [1, --steps) (got {self.every} with --steps {self.steps}).")
        if not 8 <= self.resolution <= 2048:
            bad(f"--resolution must lie in [8, 2048] (got {self.resolution}); the paper uses 256, plmd 128.")
        if self.explorer not in EXPLORERS:
            bad(f"--explorer must be one of {', '.join(EXPLORERS)} (got '{self.explorer}').")
        if self.semantics not in ("noisy", "gt"):
            bad(f"--semantics must be 'noisy' or 'gt' (got '{self.semantics}').")
        if self.episodes_per_scene < 1:
            bad(f"--episodes-per-scene must be at least 1 (got {self.episodes_per_scene}).")
        if self.augment < 1:
            bad(f"--augment must be at least 1 (got {self.augment}); 1 means no rotated copies.")
        if not 0.0 <= self.val_fraction < 1.0:
            bad(f"--val-fraction must lie in [0, 1) (got {self.val_fraction}).")
        if self.scene_dir is None and (self.layout is not None or self.metres_per_pixel is not None):
            bad("--layout and --metres-per-pixel describe top-down maps in --scene-dir (or --from-maps); "
                "procedural houses need neither.")
        if self.metres_per_pixel is not None and not 0.001 <= self.metres_per_pixel <= 1.0:
            bad(f"--metres-per-pixel must lie in [0.001, 1] (got {self.metres_per_pixel}); SemExp maps use 0.05.")

    def to_dict(self) -> dict:
        d = asdict(self)
        for key, unset in LATE_FIELDS.items():
            if d[key] == unset:
                del d[key]
        return d


# field -> its value when not set: left out of the recorded config then
LATE_FIELDS = {"layout": None, "metres_per_pixel": None, "val_scenes": None, "explorer": "fbe", "family": "default"}
EXPLORERS = ("fbe", "paths2d")


# ---- scenes ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SceneRef:
    index: int
    key: str  # short id used in file names: h0003 for procedural houses, s0003 for scene folders
    source: str  # "procedural:<seed>" or a path
    name: str  # the scene's name in the manifest and the split table


def scene_refs(cfg: CollectConfig) -> list[SceneRef]:
    if cfg.scene_dir is None:
        from plmd_cli.world.families import house_name, procedural_source

        return [SceneRef(i, f"h{i:04d}", procedural_source(cfg.seed + i, cfg.family), house_name(cfg.seed + i, cfg.family))
                for i in range(cfg.scenes)]
    root = Path(cfg.scene_dir)
    if not root.is_dir():
        raise PlmdError(f"--scene-dir {root} is not a folder; give a folder of scene files.")
    try:
        entries = sorted(p for p in root.iterdir() if not p.name.startswith("."))
    except OSError as e:
        raise PlmdError(f"--scene-dir {root} cannot be read ({e.strerror}); check its permissions.") from None
    if not entries:
        raise PlmdError(f"--scene-dir {root} is empty; put scene files (or scene folders) in it.")
    return [SceneRef(i, f"s{i:04d}", str(p), p.name.split(".")[0]) for i, p in enumerate(entries)]


@functools.lru_cache(maxsize=2)
def load_ref(source: str, layout: str | None = None, metres_per_pixel: float | None = None):
    from plmd_cli import world

    if source.startswith("procedural:"):
        from plmd_cli.world.families import DEFAULT_FAMILY, family_house, parse_procedural

        family, seed = parse_procedural(source)
        name = None if family == DEFAULT_FAMILY else f"house-{family}-{seed:06d}"
        return world.scene_from_house(family_house(family, seed), name=name)
    try:
        return world.load_scene(source, layout=layout, metres_per_pixel=metres_per_pixel)
    except PlmdError:
        raise
    except Exception as e:  # noqa: BLE001 - any unreadable scene becomes one clear sentence
        raise PlmdError(f"scene {source} could not be loaded ({type(e).__name__}: {e}); "
                        "check that it is a supported scene file.") from None


def check_scenes(refs: list[SceneRef], cfg: CollectConfig | None = None) -> dict[str, dict]:
    """Load each scene file once up front, so a bad file fails before any work starts; returns
    the quality report of each top-down-map scene ({scene name: report})."""
    quality = {}
    for ref in refs:
        if not ref.source.startswith("procedural:"):
            scene = load_ref(ref.source, *_scene_options(cfg))
            if getattr(scene, "quality", None):
                quality[ref.name] = scene.quality
    return quality


def _scene_options(cfg: CollectConfig | None) -> tuple:
    return (None, None) if cfg is None else (cfg.layout, cfg.metres_per_pixel)


def split_scenes(refs: list[SceneRef], seed: int, val_fraction: float,
                 val_scenes: tuple[str, ...] | None = None, where: str = "--split-file") -> dict[int, str]:
    """{scene index: split}: the named held-out scenes (split_by_names), else split_by_scene."""
    if val_scenes is not None:
        return split_by_names([r.index for r in refs], {r.index: r.name for r in refs}, val_scenes, where)
    return split_by_scene([r.index for r in refs], seed, val_fraction)


# ---- one unit --------------------------------------------------------------------------------
def unit_name(ref: SceneRef, episode: int) -> str:
    return f"{ref.key}_e{episode:02d}"


def category_map_for(scene_categories: list[str], palette) -> list[int]:
    out = []
    for name in scene_categories:
        k = palette.find_category(name)
        out.append(-1 if k is None else k)
    return out


def make_simulator(cfg: CollectConfig, seed: int):
    from plmd_cli import world

    seg = world.SegmentationNoise() if cfg.semantics == "noisy" else None
    return world.EmbeddedSimulator(segmentation=seg, seed=seed)


def explore_episode(cfg: CollectConfig, scene, episode_seed: list[int],
                    snapshot_steps: set[int], on_step: Callable | None = None):
    """Run one FBE episode; returns (mapper, {step: labels}, start pose)."""
    palette = load_palette(cfg.palette)
    rng = np.random.default_rng(episode_seed)
    sim = make_simulator(cfg, int(rng.integers(2**31)))
    mapper = SemanticMapper(scene.grid, palette.n, sim.sensor, category_map_for(list(scene.categories), palette),
                            cfg.mapper)
    explorer = FrontierExplorer(mapper, sim.agent, cfg.explore, seed=int(rng.integers(2**31)))
    start = scene.sample_start(rng)
    snaps: dict[int, np.ndarray] = {}

    def step(t, m, obs):
        if t in snapshot_steps:
            snaps[t] = m.labels()
        if on_step is not None:
            on_step(t, m, obs)

    run_exploration(sim, scene, start, cfg.steps, mapper, explorer, step)
    return mapper, snaps, start


def episode_snapshots(cfg: CollectConfig, scene, truth: np.ndarray, seed_key: list[int], steps: set[int]):
    """One episode with cfg's explorer: ({step: label map}, the map at the last step, the explored
    share of the navigable area or None)."""
    if cfg.explorer == "paths2d":
        seen, final = path_views_episode(scene, truth, np.random.default_rng(seed_key), cfg.steps, steps)
        snaps = {t: np.where(m, truth, UNKNOWN).astype(np.int16) for t, m in seen.items()}
        target = np.where(final, truth, UNKNOWN).astype(np.int16)
        return snaps, target, float((final & scene.navigable).sum() / max(1, int(scene.navigable.sum())))
    mapper, snaps, _start = explore_episode(cfg, scene, seed_key, steps)
    nav = getattr(scene, "navigable", None)
    return snaps, mapper.labels(), explored_fraction(mapper, nav) if nav is not None else None


def collect_unit(cfg: CollectConfig, root: str, ref: SceneRef, episode: int, split: str) -> dict:
    """Explore one episode and write its pairs + shard. Runs in a worker process."""
    palette = load_palette(cfg.palette)
    writer = DatasetWriter(root, cfg.to_dict(), palette)
    unit = unit_name(ref, episode)
    scene = load_ref(ref.source, *_scene_options(cfg))
    steps = set(range(cfg.every, cfg.steps + 1, cfg.every)) | {cfg.steps}
    truth = np.asarray(scene.topdown_labels(palette), dtype=np.int16)
    snaps, target, explored = episode_snapshots(cfg, scene, truth, [cfg.seed, ref.index, episode], steps)
    writer.write_episode_map(unit, "final", target)
    writer.write_episode_map(unit, "truth", truth)
    base = {"split": split, "scene": ref.name, "episode": episode}
    records = []
    for t in sorted(s for s in snaps if s < cfg.steps):
        records += snapshot_pairs(writer, unit, t, snaps[t], target, truth, cfg,
                                  [cfg.seed, ref.index, episode, t], base, scene.grid.metres_per_pixel)
    writer.finish_unit(unit, records)
    return {"unit": unit, "pairs": len(records), "explored_fraction": explored}


def _call(fn_and_args):
    fn, args = fn_and_args
    return fn(*args)


def _no_progress(n: int = 1, status: str | None = None) -> None:
    return None


def run_jobs(fn: Callable, jobs: list[tuple], workers: int):
    """Yield fn(*job) for every job, in completion order; `workers` > 1 uses spawned processes.

    Each job writes only its own files, so the order in which they finish does not matter.
    """
    if workers == 1 or len(jobs) <= 1:
        for job in jobs:
            yield fn(*job)
        return
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # no fork: workers start clean (no inherited threads or locks)
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
        futures = [pool.submit(_call, (fn, job)) for job in jobs]
        for fut in as_completed(futures):
            yield fut.result()


# ---- the whole run ---------------------------------------------------------------------------
def collect(cfg: CollectConfig, out: str | os.PathLike, workers: int = 1,
            progress: Callable | None = None, split_source: str = "--split-file") -> dict:
    """Collect (or resume) a dataset in `out`.

    `progress(total)` returns a context manager yielding `advance(n=1, status=None)`
    (plmd_cli.cli.output.progress has that shape); `split_source` names cfg.val_scenes' file in
    messages. The result holds the quality report of every top-down-map scene.
    """
    cfg.validate()
    if workers < 1:
        raise PlmdError(f"--workers must be at least 1 (got {workers}).")
    palette = load_palette(cfg.palette)
    refs = scene_refs(cfg)
    quality = check_scenes(refs, cfg)
    split = split_scenes(refs, cfg.seed, cfg.val_fraction, cfg.val_scenes, split_source)
    writer = DatasetWriter(out, cfg.to_dict(), palette)
    complete = writer.open()
    units = [(ref, ep) for ref in refs for ep in range(cfg.episodes_per_scene)]
    names = [unit_name(r, e) for r, e in units]
    todo = [(r, e) for r, e in units if not writer.unit_done(unit_name(r, e))]
    results = []
    with (progress(len(units)) if progress else contextlib.nullcontext(_no_progress)) as advance:
        if len(units) > len(todo):
            advance(len(units) - len(todo), status="resumed")
        jobs = [] if complete else [(cfg, str(out), r, e, split[r.index]) for r, e in todo]
        for res in run_jobs(collect_unit, jobs, workers):
            results.append(res)
            advance(1, status=f"{res['unit']}: {res['pairs']} pairs")
    scene_split = {r.name: split[r.index] for r in refs}
    meta = writer.finalize(names, scene_split, cfg.resolution)
    fr = [r["explored_fraction"] for r in results if r.get("explored_fraction") is not None]
    return {
        "out": str(out), "counts": meta["counts"], "resumed_units": len(units) - len(todo),
        "ran_units": len(results),
        "mean_explored_fraction": float(np.mean(fr)) if fr else None,
        **({"scene_quality": quality} if quality else {}),
    }
