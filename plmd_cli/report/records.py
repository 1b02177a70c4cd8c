"""Reading the run records under a runs folder: navigation runs, evaluations, benchmarks.

A report must survive a runs folder that holds anything: a record that does not parse, comes from
another tool or another format version is skipped with a warning naming the file, never trusted
and never fatal. The three kinds (see docs/report/README.md for the fields each table reads):

- navigation run folder: run.json ("plmd-navigation") + episodes.jsonl, one line per episode;
- evaluation folder: evaluation.json ("plmd-evaluation", format_version 1 or 2);
- benchmark folder: benchmark.json, the JSON a benchmarks/*.py script prints.

Which checkpoint a record used is re-read from the checkpoint folder (torch-free) when it is still
there and holds the same weights; otherwise the record's own word is used and the cell is marked.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

from plmd_cli.core.config import flatten
from plmd_cli.core.errors import PlmdError
from plmd_cli.diffusion.checkpoint import CHECKPOINT_FORMAT, checkpoint_identity, read_checkpoint_config
from plmd_cli.report.metrics import goal_hits_by_category

NAVIGATION_FORMAT = "plmd-navigation"
EVALUATION_FORMAT = "plmd-evaluation"
BENCHMARK_FORMAT = "plmd-benchmark"
NAVIGATION_VERSIONS = (1,)
EVALUATION_VERSIONS = (1, 2)

# Marks on cells whose model was not read from its checkpoint folder (footnotes in every format).
MARK_RECORDED = "\u2020"  # dagger: the folder is missing; the variant is what the record says
MARK_CHANGED = "\u2021"  # double dagger: the folder now holds other weights than the run used
MARK_TEXT = {
    MARK_RECORDED: "checkpoint folder missing; the model is as the record describes it",
    MARK_CHANGED: "the checkpoint folder now holds other weights than the run used; the model is as the record describes it",
}


class BadRecord(Exception):
    """Why one record is skipped (becomes a warning naming the file)."""


@dataclass(frozen=True)
class ModelId:
    """A checkpoint as a record used it."""

    variant: str | None
    fusion: str | None
    T: int | None
    sha256: str | None
    path: str | None
    mark: str = ""  # "" | MARK_RECORDED | MARK_CHANGED
    default_steps: int | None = None  # the checkpoint's sampling steps when none are asked for (None: T)

    @property
    def usual_steps(self) -> int | None:
        """The sampling steps the model is normally run with: its default_steps, else T."""
        return self.default_steps or self.T


@dataclass(frozen=True)
class Assist:
    model: ModelId
    diffuse: tuple[int, int] | None
    steps: int | None
    clustering: bool
    image_replacement: bool
    weights: tuple[float, ...] | None
    samples: int = 1
    goal: str = "candidate"  # how the belief steers (records before it existed: the paper's candidate)
    belief: str = "chain"  # chain | first-step


@dataclass(frozen=True)
class NavRun:
    rel: str  # folder relative to the runs folder
    task: str
    strategy: str
    assist: Assist | None
    scene_set: str | None
    episodes_file: str | None
    episodes_sha256: str | None
    num_episodes: int | None
    seed: int | None
    episodes: tuple[dict, ...]
    machine: str | None
    device: str | None
    duplicates: int = 0  # episode lines repeated (e.g. two workers finished the same episode)
    shard: tuple[int, int] | None = None  # (i, n) of `plmd navigate --shard i/n`
    command: tuple[str, ...] | None = None  # the recorded command as `plmd navigate ...`
    settings: tuple[tuple[str, str], ...] = ()  # run.json config.nav flattened, less task and strategy
    skipped: tuple[dict, ...] = ()  # episodes the scenes could not serve: {"episode_id", "skipped": reason}


@dataclass(frozen=True)
class EvalRun:
    rel: str
    version: int
    aggregate: dict
    models: dict  # {"plmd" | "oneshot": ModelId}
    scene_set: str
    pairs: int
    steps: int | None  # sampling steps (None: the checkpoint's T)
    samples: int
    machine: str | None
    device: str | None
    sampler: str = "sde"
    reference: str = "truth"
    noise: str = "shared"  # records before evaluate's --noise drew one noise for every pair
    split: str = "val"  # the tables are of val pairs; another split (e.g. new houses scored as train) ranks after
    obstacle_threshold: float | None = None  # the decided maps' rule (None: the argmax, which the tables prefer)
    views: int = 1  # dihedral views the learned beliefs were averaged over (1, the paper's one pass, preferred)

    @property
    def plain_beliefs(self) -> bool:
        """The learned maps read as the nets give them: one view, each cell's argmax."""
        return self.obstacle_threshold is None and self.views == 1

    def settings(self, model: ModelId | None) -> str:
        """How the learned variants were sampled and scored: cells of one table should agree."""
        steps = self.steps or (model.T if model else None)
        rule = f", obstacle where P >= {self.obstacle_threshold:g}" if self.obstacle_threshold is not None else ""
        views = f", beliefs over {self.views} views" if self.views != 1 else ""
        return (f"{steps or '?'} steps, {self.samples} sample(s), {self.sampler}, {self.noise} noise, "
                f"against the {self.reference}{rule}{views}")


@dataclass(frozen=True)
class BenchRun:
    rel: str
    completion: tuple[dict, ...]
    navigation: tuple[dict, ...]
    machine: str | None


@dataclass
class Records:
    root: Path
    nav: list[NavRun] = field(default_factory=list)
    evals: list[EvalRun] = field(default_factory=list)
    bench: list[BenchRun] = field(default_factory=list)
    checkpoints: dict = field(default_factory=dict)  # rel path -> checkpoint_identity() of folders found
    warnings: list[str] = field(default_factory=list)  # skipped records
    notes: list[str] = field(default_factory=list)  # unfinished work worth knowing about


# ---- helpers -------------------------------------------------------------------------------------


def _load_json(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise BadRecord(f"not readable JSON ({type(e).__name__}: {str(e)[:80]})") from None
    if not isinstance(doc, dict):
        raise BadRecord("not a JSON object")
    return doc


def _machine(prov: dict) -> str | None:
    m = prov.get("machine")
    if isinstance(m, dict):
        name = m.get("node") or m.get("cpu") or json.dumps(m, sort_keys=True)
        return f"{name} ({m['cpu_model']})" if m.get("cpu_model") else name
    return str(m) if m else None


def _num(x, what: str, allow_none: bool = True) -> float | None:
    if x is None and allow_none:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise BadRecord(f"{what} is {x!r}, not a number")
    return float(x)


def resolve_checkpoint(path: str | None, sha: str | None, recorded: dict | None, roots: list[Path]) -> ModelId:
    """The model a record used: from its folder when that still holds the same weights, else from
    a folder under a root's checkpoints/ that holds them (a run's folder copied there to ship)."""
    recorded = recorded or {}
    rec_T, rec_steps = recorded.get("T"), recorded.get("default_steps")
    # (default_steps too: without it a run at the model's usual 25 steps would read as "25 of T=100")
    from_record = ModelId(recorded.get("variant"), recorded.get("fusion"), int(rec_T) if isinstance(rec_T, int) else None,
                          sha, path, default_steps=rec_steps if isinstance(rec_steps, int) and rec_steps > 0 else None)
    folder = _folder_model(path, roots) if path else None
    if folder is not None and not (sha and folder.sha256 and sha != folder.sha256):
        return folder if folder.sha256 else replace(folder, sha256=sha)
    shipped = _shipped_model(sha, roots) if sha else None
    if shipped is not None:
        return shipped
    if folder is not None:
        return replace(from_record if from_record.variant else replace(folder, sha256=sha), mark=MARK_CHANGED)
    return replace(from_record, mark=MARK_RECORDED if from_record.variant else "")


def _folder_model(path: str, roots: list[Path]) -> ModelId | None:
    """The model in checkpoint folder `path` (relative paths tried under each root); None if absent
    or unreadable (an unreadable folder is as good as a missing one)."""
    p = Path(path)
    for cand in ([p] if p.is_absolute() else [r / p for r in roots]):
        if not (cand / "config.json").is_file():
            continue
        try:
            ident = checkpoint_identity(cand)
        except PlmdError:
            return None
        model = ident["model"]
        return ModelId(model.get("variant"), model.get("fusion"), model.get("T"), ident["checkpoint_sha256"], path,
                       default_steps=model.get("default_steps") or None)
    return None


def _shipped_model(sha: str, roots: list[Path]) -> ModelId | None:
    """The folder under a root's checkpoints/ whose weights have this sha256, named as found."""
    for root in dict.fromkeys(r.resolve() for r in roots):
        for folder in sorted(p for p in (root / "checkpoints").glob("*") if p.is_dir()):
            model = _folder_model(str(folder), [])
            if model is not None and model.sha256 == sha:
                shown = os.path.relpath(folder)
                return replace(model, path=folder.as_posix() if shown.startswith("..") else Path(shown).as_posix())
    return None


# ---- navigation ----------------------------------------------------------------------------------


def plmd_command(argv, name: str) -> tuple[str, ...] | None:
    """A recorded sys.argv (`/path/.venv/bin/plmd navigate ...`, `.../plmd_cli/__main__.py navigate
    ...`) as the command a user types: ('plmd', 'navigate', ...); None if it is not one."""
    if not isinstance(argv, list) or not all(isinstance(a, str) for a in argv) or name not in argv:
        return None
    return ("plmd", *argv[argv.index(name):])


def explicit_plugin(command: tuple[str, ...] | None, assist: "Assist | None") -> tuple[str, ...] | None:
    """The recorded command with the plug-in settings it left to their defaults spelled out, so it
    reruns what was recorded even after a default changed (a bare `--plmd` recorded before
    --plmd-goal / --plmd-belief existed ran the paper's candidate on the chain)."""
    if command is None or assist is None:
        return command
    extra = [(flag, value) for flag, value in (("--plmd-goal", assist.goal), ("--plmd-belief", assist.belief))
             if flag not in command and not any(a.startswith(flag + "=") for a in command)]
    return (*command, *(x for pair in extra for x in pair))


def _episode(line: dict, where: str) -> dict:
    if not isinstance(line, dict):
        raise BadRecord(f"{where} is not a JSON object")
    if "success" not in line or "spl" not in line:
        raise BadRecord(f"{where} lacks 'success' or 'spl'")
    s = line["success"]
    if s not in (0, 1, True, False):
        raise BadRecord(f"{where} has success {s!r} (want 0/1 or true/false)")
    out = {"episode_id": str(line.get("episode_id", "")), "success": float(bool(s)),
           "spl": _num(line["spl"], f"{where} spl", allow_none=False)}
    for key in ("soft_spl", "distance_to_goal", "steps", "wall_s", "plmd_s", "plmd_calls"):
        out[key] = _num(line.get(key), f"{where} {key}")
    return out


def read_episodes(path: Path) -> tuple[list[dict], int]:
    """(episodes, duplicates dropped); the torn last line of an interrupted run is ignored."""
    if not path.is_file():
        return [], 0
    try:
        lines = path.read_text(encoding="utf-8").split("\n")
    except (OSError, UnicodeDecodeError) as e:
        raise BadRecord(f"{path.name} is not readable ({type(e).__name__})") from None
    episodes, seen, dups = [], set(), 0
    for i, text in enumerate(lines[:-1], 1):  # after the last newline: empty, or a torn write
        if not text.strip():
            continue
        try:
            ep = _episode(json.loads(text), f"{path.name} line {i}")
        except json.JSONDecodeError:
            raise BadRecord(f"{path.name} line {i} is not JSON") from None
        if ep["episode_id"] in seen:
            dups += 1
            continue
        seen.add(ep["episode_id"])
        episodes.append(ep)
    return episodes, dups


def read_navigation(folder: Path, rel: str, roots: list[Path]) -> NavRun:
    doc = _load_json(folder / "run.json")
    if doc.get("format") != NAVIGATION_FORMAT:
        raise BadRecord(f"format is {doc.get('format')!r}, not {NAVIGATION_FORMAT!r}")
    if doc.get("format_version") not in NAVIGATION_VERSIONS:
        raise BadRecord(f"format_version {doc.get('format_version')!r} is not one this plmd reads ({NAVIGATION_VERSIONS})")
    task, strategy = doc.get("task"), doc.get("strategy")
    if not isinstance(task, str) or not isinstance(strategy, str):
        raise BadRecord("it lacks 'task' or 'strategy'")
    assist = None
    p = doc.get("plmd")
    if p is not None:
        if not isinstance(p, dict):
            raise BadRecord("'plmd' is neither null nor an object")
        recorded = p.get("model") if isinstance(p.get("model"), dict) else {k: p.get(k) for k in ("variant", "fusion", "T")}
        model = resolve_checkpoint(p.get("checkpoint"), p.get("checkpoint_sha256"), recorded, roots)
        try:
            diffuse = tuple(int(x) for x in p["diffuse"]) if p.get("diffuse") is not None else None
            weights = tuple(float(w) for w in p["weights"]) if p.get("weights") is not None else None
            steps = int(p["steps"]) if p.get("steps") is not None else None
            samples = int(p.get("samples") or 1)
        except (TypeError, ValueError):
            raise BadRecord("its 'plmd' block has a malformed diffuse, weights or steps") from None
        if diffuse is not None and len(diffuse) != 2:
            raise BadRecord(f"'plmd.diffuse' is {p['diffuse']!r}, not [start, every]")
        assist = Assist(model, diffuse, steps, bool(p.get("clustering", True)), bool(p.get("image_replacement", False)),
                        weights, samples, str(p.get("goal") or "candidate"), str(p.get("belief") or "chain"))
    episodes, dups = read_episodes(folder / "episodes.jsonl")
    n = doc.get("num_episodes")
    sh = doc.get("shard")
    shard = (int(sh[0]), int(sh[1])) if isinstance(sh, list) and len(sh) == 2 and all(isinstance(x, int) for x in sh) else None
    nav = (doc.get("config") or {}).get("nav") if isinstance(doc.get("config"), dict) else None
    settings = tuple(sorted((k, json.dumps(v, sort_keys=True)) for k, v in flatten(nav or {}).items()
                            if k not in ("task", "strategy")))
    return NavRun(rel, task.lower(), strategy, assist, doc.get("scene_set"), doc.get("episodes_file"), doc.get("episodes_sha256"),
                  n if isinstance(n, int) else None, doc.get("seed"), tuple(episodes), _machine(doc), doc.get("device"),
                  dups, shard, explicit_plugin(plmd_command(doc.get("command"), "navigate"), assist), settings,
                  tuple(x for x in (doc.get("skipped") or []) if isinstance(x, dict) and "episode_id" in x))


# ---- evaluation ----------------------------------------------------------------------------------


def read_evaluation(folder: Path, rel: str, roots: list[Path]) -> EvalRun:
    doc = _load_json(folder / "evaluation.json")
    if doc.get("format") != EVALUATION_FORMAT:
        raise BadRecord(f"format is {doc.get('format')!r}, not {EVALUATION_FORMAT!r}")
    version = doc.get("format_version")
    if version not in EVALUATION_VERSIONS:
        raise BadRecord(f"format_version {version!r} is not one this plmd reads ({EVALUATION_VERSIONS})")
    agg = doc.get("aggregate")
    if not isinstance(agg, dict) or not all(isinstance(v, dict) for v in agg.values()):
        raise BadRecord("it has no 'aggregate' table of variants")
    _add_hits_by_category(agg, doc.get("records"))
    cfg = (doc.get("config") or {}) if isinstance(doc.get("config"), dict) else {}
    prov = doc.get("provenance") if isinstance(doc.get("provenance"), dict) else {}
    dataset = doc.get("dataset") if isinstance(doc.get("dataset"), dict) else {}
    models = {}
    for name, m in (prov.get("models") or {}).items():
        if isinstance(m, dict) and name in agg:
            models[name] = resolve_checkpoint(m.get("checkpoint"), m.get("checkpoint_sha256"), m.get("model"), roots)
    if "plmd" in agg and "plmd" not in models:  # format 1: the checkpoint path and weights hash only
        sha = (doc.get("checkpoint_files") or {}).get("model.safetensors")
        models["plmd"] = resolve_checkpoint(cfg.get("checkpoint"), sha, None, roots)
    # Without a recorded scene set, the dataset folder's name and the split name the pairs (the
    # name, not the path: the same dataset is often given relative here and absolute there).
    root = Path(str(dataset.get("root", cfg.get("data", "?")))).name
    scene_set = prov.get("scene_set") or f"{root}:{dataset.get('split', cfg.get('split', '?'))}"
    pairs = dataset.get("pairs")
    return EvalRun(rel, version, agg, models, str(scene_set), pairs if isinstance(pairs, int) else 0,
                   cfg.get("steps"), int(cfg.get("samples") or 1), _machine(prov), prov.get("device"),
                   str(cfg.get("sampler") or "sde"), str(cfg.get("reference") or "truth"),
                   str(cfg.get("noise") or "shared"), str(dataset.get("split", cfg.get("split", "val"))),
                   _num(cfg.get("obstacle_threshold"), "config.obstacle_threshold"),
                   int(_num(cfg.get("views", 1), "config.views", allow_none=False)))


def _add_hits_by_category(agg: dict, records) -> None:
    """Evaluations written before the per-category aggregate existed still hold every pair's
    goal hits: derive it from them, as `plmd evaluate` does today."""
    if not isinstance(records, list):
        return
    for variant, a in agg.items():
        if "goal_hits_by_category" not in a:
            rows = [r["variants"][variant] for r in records
                    if isinstance(r, dict) and isinstance((r.get("variants") or {}).get(variant), dict)]
            if rows:
                a["goal_hits_by_category"] = goal_hits_by_category(rows)


# ---- benchmarks ----------------------------------------------------------------------------------


def read_benchmark(folder: Path, rel: str) -> BenchRun:
    doc = _load_json(folder / "benchmark.json")
    if doc.get("format") not in (None, BENCHMARK_FORMAT):
        raise BadRecord(f"format is {doc.get('format')!r}, not {BENCHMARK_FORMAT!r}")
    results = doc.get("results")
    if not isinstance(results, list) or not results:
        raise BadRecord("it has no 'results' list")
    completion = tuple(r for r in results if isinstance(r, dict) and "gflops_per_step" in r)
    navigation = tuple(r for r in results if isinstance(r, dict) and "episodes_per_min" in r)
    if len(completion) + len(navigation) != len(results):
        raise BadRecord("some results are neither completion entries (gflops_per_step) nor navigation entries (episodes_per_min)")
    return BenchRun(rel, completion, navigation, _machine(doc))


# ---- the scan ------------------------------------------------------------------------------------


def _is_checkpoint(folder: Path) -> bool:
    try:
        return json.loads((folder / "config.json").read_text()).get("format") == CHECKPOINT_FORMAT
    except (OSError, ValueError, AttributeError):
        return False


def load_records(runs: str | os.PathLike, cwd: str | os.PathLike | None = None) -> Records:
    """Every record under `runs` (any depth); records do not nest, so a record folder is not entered."""
    root = Path(runs)
    if not root.is_dir():
        raise PlmdError(f"{root} is not a folder of run records; pass --runs DIR (the --out folders of navigate / evaluate).")
    cwd = Path(cwd) if cwd else Path.cwd()
    roots = [cwd, root, root.parent]  # where a relative checkpoint path in a record may be anchored
    recs = Records(root)
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        folder = Path(dirpath)
        rel = folder.relative_to(root).as_posix()
        files = set(filenames)
        readers = [("run.json", lambda: recs.nav.append(read_navigation(folder, rel, roots))),
                   ("evaluation.json", lambda: recs.evals.append(read_evaluation(folder, rel, roots))),
                   ("benchmark.json", lambda: recs.bench.append(read_benchmark(folder, rel)))]
        found = False
        for name, read in readers:
            if name in files:
                found = True
                try:
                    read()
                except BadRecord as e:
                    recs.warnings.append(f"skipped {(folder / name)}: {e}.")
        if not found and "pairs.jsonl" in files and "config.json" in files:
            recs.notes.append(f"{folder} holds an unfinished evaluation (no evaluation.json yet); rerunning its "
                              "plmd evaluate command resumes it.")
            found = True
        if not found and "config.json" in files and _is_checkpoint(folder):
            try:
                recs.checkpoints[rel] = checkpoint_identity(folder) | {"config": read_checkpoint_config(folder)}
            except PlmdError as e:
                recs.warnings.append(f"skipped checkpoint {folder}: {e}")
            found = True
        if found or {"manifest.jsonl", "collect_config.json"} & files:  # a record, checkpoint or dataset: nothing inside to read
            dirnames[:] = []
    for run in recs.nav:
        if run.duplicates:
            recs.notes.append(f"{root / run.rel / 'episodes.jsonl'} repeats {run.duplicates} episode(s); the first record of each counts.")
    return recs
