"""A navigation run: a folder with run.json, episodes.json.gz (when generated) and episodes.jsonl.

- run.json (format "plmd-navigation", version 1): what made the numbers (task, strategy, the
  PLMD block with the checkpoint's weights hash, the episodes file and its sha256, the scene set,
  seed, command, resolved config, plmd version, machine, device). Written before the first
  episode; once episodes are recorded, a rerun in the same folder must have the same settings,
  or it is refused.
- episodes.jsonl: one record per finished episode, appended (and fsynced) as episodes finish. A
  rerun skips the episodes already there, so a killed run resumes where it stopped; a torn last
  line from a kill is cut off first.
- skipped.jsonl: the episodes the scenes cannot serve (a goal no navigable floor sees, which
  scenes built from top-down maps can lack), one line each with the reason; they count neither
  for nor against SR, and run.json, summary.json and `plmd report` give their number and ids.
  `skip_unservable=False` refuses the run at the first one instead.
- summary.json: the means, rewritten at the end of every run.
With --shard i/n the run covers every n-th episode starting at i, in <out>/shard-i-of-n/, so a
job array over i = 0..n-1 covers each episode exactly once.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from plmd_cli import __version__
from plmd_cli.core.config import changed_settings
from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import append_jsonl, atomic_write_json, read_jsonl, sha256_file
from plmd_cli.core.provenance import machine
from plmd_cli.nav.config import AssistConfig, NavConfig
from plmd_cli.nav.episodes import Episode, load_episodes, save_episodes, shard
from plmd_cli.nav.generate import EpisodeSpec, generate_episodes
from plmd_cli.nav.metrics import summarize
from plmd_cli.nav.scenes import scene_set_id

RUN_FORMAT = "plmd-navigation"
RUN_VERSION = 1
EPISODES_NAME = "episodes.json.gz"
RECORDS_NAME = "episodes.jsonl"
SKIPPED_NAME = "skipped.jsonl"
# run.json fields that may differ between a run and its resumption
VOLATILE = ("command", "machine", "plmd_version", "device", "skipped")


@dataclass(frozen=True)
class RunSpec:
    out: str
    config: NavConfig
    assist: AssistConfig | None = None
    episodes_file: str | None = None  # a habitat episode file; else `generate` makes one
    generate: EpisodeSpec | None = None
    scene_dir: str | None = None  # where the file's scene_ids live (None: procedural houses)
    limit: int | None = None  # only the first N episodes of the file
    seed: int = 0
    shard: tuple[int, int] | None = None  # (i, n)
    video: tuple[str, ...] = ()  # episode ids to film
    skip_unservable: bool = True  # record episodes the scenes cannot serve as skipped (else refuse the run)

    def folder(self) -> Path:
        out = Path(self.out)
        return out / f"shard-{self.shard[0]}-of-{self.shard[1]}" if self.shard else out


def repair_records(path: Path) -> None:
    """Cut a torn last line (a kill mid-write) so the next append starts on a fresh line."""
    if not path.is_file():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def episodes_for(spec: RunSpec, folder: Path, progress=None) -> tuple[list[Episode], Path, str]:
    """(all episodes of the run before sharding, the episodes file, the scene-set id)."""
    task = spec.config.task
    if spec.episodes_file is not None:
        path = Path(spec.episodes_file)
        episodes = load_episodes(path, task)
        if spec.limit is not None:
            episodes = episodes[: spec.limit]
        return episodes, path, scene_set_id(scene_dir=spec.scene_dir, scene_ids=[e.scene_id for e in episodes]) \
            if spec.scene_dir else scene_set_id(scene_ids=[e.scene_id for e in episodes])
    gen = spec.generate or EpisodeSpec(task=task, seed=spec.seed)
    if gen.task != task:
        raise PlmdError(f"the episode generator is set up for {gen.task.upper()}, the run for {task.upper()}.")
    path = folder / EPISODES_NAME
    if path.is_file():  # a resumed run keeps the file it started with
        return load_episodes(path, task), path, gen.scene_set()
    with (progress("generating episodes", gen.num_episodes) if progress else contextlib.nullcontext(None)) as advance:
        episodes, goals = generate_episodes(gen, advance)
    save_episodes(path, episodes, task, goals, {"scene_set": gen.scene_set(), "generator": gen.to_dict()})
    return episodes, path, gen.scene_set()


def run_document(spec: RunSpec, episodes_path: Path, scene_set: str, num_episodes: int) -> dict:
    plmd = None
    if spec.assist is not None:
        from plmd_cli.nav.assist import checkpoint_provenance

        plmd = checkpoint_provenance(spec.assist)
    return {
        "format": RUN_FORMAT, "format_version": RUN_VERSION, "task": spec.config.task, "strategy": spec.config.strategy,
        "plmd": plmd, "episodes_file": str(episodes_path), "episodes_sha256": sha256_file(episodes_path),
        "scene_set": scene_set, "scene_dir": spec.scene_dir, "num_episodes": num_episodes, "seed": spec.seed,
        "shard": list(spec.shard) if spec.shard else None, "command": list(sys.argv),
        "config": {"nav": spec.config.to_dict(), "plmd": spec.assist.to_dict() if spec.assist else None,
                   "limit": spec.limit},
        "plmd_version": __version__, "machine": machine() | {"python": platform.python_version()},
        "device": spec.assist.device if spec.assist else None,
    }


def _without_limit(doc: dict) -> dict:
    """A run document less its episode count: the first N episodes of a file are the N-episode set,
    so a run may be extended (or cut short) with another --num-episodes and keep its records."""
    config = {k: v for k, v in (doc.get("config") or {}).items() if k != "limit"}
    return {**doc, "config": config}


def _no_progress(n: int = 1, status: str | None = None) -> None:
    return None


# Plug-in settings added after runs were recorded, and what a run.json without them ran: the
# paper's goal candidate on the chain's sample (all there was before --plmd-goal / --plmd-belief).
LEGACY_SETTINGS = {"config.plmd.goal": "candidate", "config.plmd.belief": "chain"}


def navigate(spec: RunSpec, workers: int = 1, progress: Callable | None = None) -> dict:
    """Run (or resume) the episodes of `spec`; returns the summary (see the module docstring).

    `progress(description, total)` returns a context manager yielding advance(n=1, status=None)."""
    from plmd_cli.nav.strategies import check_strategy

    check_strategy(spec.config.strategy, spec.config.task)
    if workers < 1:
        raise PlmdError(f"--workers must be at least 1 (got {workers}).")
    folder = spec.folder()
    folder.mkdir(parents=True, exist_ok=True)
    everything, ep_path, scene_set = episodes_for(spec, folder, progress)
    mine = shard(everything, *spec.shard) if spec.shard else everything
    doc = run_document(spec, ep_path, scene_set, len(mine))
    run_json = folder / "run.json"
    records_path = folder / RECORDS_NAME
    repair_records(records_path)
    records = read_jsonl(records_path)
    if run_json.is_file() and records:  # a run that has recorded nothing yet may be restarted with other settings
        try:
            old = json.loads(run_json.read_text())
        except ValueError:
            old = {}
        changed = changed_settings(_without_limit(old), _without_limit(doc), ignore=VOLATILE + ("num_episodes",),
                                   legacy=LEGACY_SETTINGS)
        if changed:
            raise PlmdError(f"{folder} holds a navigation run with other settings ({changed}); use another --out, "
                            "or delete it to start over.")
    skipped_path = folder / SKIPPED_NAME
    repair_records(skipped_path)
    skipped = read_jsonl(skipped_path)
    doc["skipped"] = skipped
    atomic_write_json(run_json, doc)
    done = {r["episode_id"] for r in records} | {r["episode_id"] for r in skipped}
    todo = [e for e in mine if e.episode_id not in done]
    wanted_video = set(spec.video)
    video_dir = str(folder / "video")
    jobs = [(e, spec.config, spec.assist, spec.seed, spec.scene_dir, video_dir if e.episode_id in wanted_video else None)
            for e in todo]
    from plmd_cli.data.collect import run_jobs
    from plmd_cli.nav.episode import run_episode

    with (progress(f"{spec.config.task.upper()} {spec.config.strategy}{' + PLMD' if spec.assist else ''}", len(mine))
          if progress else contextlib.nullcontext(_no_progress)) as advance:
        if done:
            advance(len(mine) - len(todo), status="resumed")
        for rec in run_jobs(run_episode, jobs, workers):
            if "skipped" in rec:
                if not spec.skip_unservable:
                    raise PlmdError(f"{rec['skipped']} (--skip-unservable records such episodes as skipped instead)")
                append_jsonl(skipped_path, rec)
                skipped.append(rec)
                advance(1, status=f"skipped episode {rec['episode_id']}")
                continue
            if rec.get("video"):
                rec["video"] = os.path.relpath(rec["video"], folder)
            append_jsonl(records_path, rec)
            records.append(rec)
            s = summarize(records)
            advance(1, status=f"SR {s['success']:.2f} SPL {s['spl']:.2f} ({len(records)}/{len(mine)})")
    ids = {e.episode_id for e in mine}
    summary = summarize([r for r in records if r["episode_id"] in ids])
    skipped = [r for r in skipped if r["episode_id"] in ids]
    summary["skipped"] = len(skipped)
    result = {"out": str(folder), "task": spec.config.task, "strategy": spec.config.strategy,
              "plmd": spec.assist is not None, "episodes": len(mine), "ran": len(todo), "resumed": len(mine) - len(todo),
              "summary": summary, "scene_set": scene_set, "episodes_file": str(ep_path),
              "skipped": [{"episode_id": r["episode_id"], "reason": r["skipped"]} for r in skipped]}
    if skipped:
        doc["skipped"] = skipped
        atomic_write_json(run_json, doc)
    atomic_write_json(folder / "summary.json", result)
    return result
