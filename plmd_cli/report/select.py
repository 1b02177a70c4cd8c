"""Which records answer a cell's spec, and the cells they give.

Several runs can answer one spec: shards of one run (same episodes, same checkpoint) are merged,
episode by episode; otherwise one group of runs is used (the pinned default checkpoint first, then
the most episodes) and the others are counted in a note, never averaged in silently.
"""

from __future__ import annotations

from dataclasses import dataclass

from plmd_cli.report.cells import Cell, Source, mean_cell, rate_cell, time_cell, wilson
from plmd_cli.report.oracle import ORACLES
from plmd_cli.report.records import EvalRun, ModelId, NavRun, Records
from plmd_cli.report.specs import DEFAULT_DIFFUSE, DEFAULT_WEIGHTS, AssistSpec, EvalNeed, ModelSpec, NavNeed, NavSpec, weights_key


def default_scene_set() -> str:
    """The scene-set id navigate records for its default held-out houses."""
    from plmd_cli.nav.config import HELD_OUT_HOUSES  # lazily: nav's config pulls the mapper in
    from plmd_cli.nav.scenes import scene_set_id

    return scene_set_id(house_seeds=HELD_OUT_HOUSES)


def model_label(m: ModelId | None) -> str | None:
    if m is None or m.variant is None:
        return None
    return ModelSpec(m.variant, m.fusion or "", m.T or 0).label()


def assist_matches(a, spec: AssistSpec | None) -> bool:
    if spec is None or a is None:
        return spec is None and a is None
    m = a.model
    if not spec.model.matches(m.variant, m.fusion, m.T):
        return False
    steps_ok = a.steps in (None, m.usual_steps) if spec.steps is None else (a.steps or m.usual_steps) == spec.steps
    return (steps_ok and (a.diffuse or DEFAULT_DIFFUSE) == tuple(spec.diffuse)
            and a.clustering == spec.clustering and a.image_replacement == spec.image_replacement
            and a.samples == spec.samples and a.goal == spec.goal and a.belief == spec.belief
            and weights_key(a.weights or DEFAULT_WEIGHTS) == weights_key(spec.weights))


def _with_shard(cmd: tuple[str, ...], i: int, n: int) -> tuple[str, ...]:
    out = list(cmd)
    if "--shard" in out and out.index("--shard") + 1 < len(out):
        out[out.index("--shard") + 1] = f"{i}/{n}"
    else:
        out += ["--shard", f"{i}/{n}"]
    return tuple(out)


@dataclass(frozen=True)
class NavResult:
    runs: tuple[NavRun, ...]
    episodes: tuple[dict, ...]
    others: int  # matching runs left out

    def missing_shards(self) -> list[tuple[int, int]]:
        shards = {r.shard for r in self.runs if r.shard}
        if not shards:
            return []
        n = max(s[1] for s in shards)
        return [(i, n) for i in range(n) if i not in {s[0] for s in shards}]

    def unfinished(self) -> list[NavRun]:
        return [r for r in self.runs if r.num_episodes and len(r.episodes) < r.num_episodes]

    @property
    def partial(self) -> bool:
        return bool(self.unfinished() or self.missing_shards())

    def resume(self) -> tuple[tuple[tuple[str, ...], ...], str]:
        """(commands that finish this result, what they finish)."""
        cmds, what = [], []
        for r in self.unfinished():
            if r.command:
                cmds.append(r.command)
            what.append(f"{r.rel} ({len(r.episodes)} of {r.num_episodes} episodes done)")
        base = next((r.command for r in self.runs if r.command and r.shard), None)
        for i, n in self.missing_shards():
            if base:
                cmds.append(_with_shard(base, i, n))
            what.append(f"shard {i}/{n}, not started")
        return tuple(cmds), "finishes " + ", ".join(what)

    def source(self) -> Source:
        r = self.runs[0]
        m = r.assist.model if r.assist else None
        return Source("nav", "+".join(x.rel for x in self.runs), r.task, r.scene_set, r.episodes_sha256, model_label(m),
                      m.sha256 if m else None, r.machine, r.device, nav_settings=r.settings)

    def marks(self) -> tuple[str, ...]:
        r = self.runs[0]
        return (r.assist.model.mark,) if r.assist and r.assist.model.mark else ()


class Context:
    """The records of one report, with the choices that every table shares."""

    def __init__(self, records: Records, default_model: ModelSpec, default_sha: str | None,
                 strategies: dict[str, str], default_arch: tuple[str, int] = ("small", 128)):
        self.records = records
        self.default_model = default_model
        self.default_sha = default_sha
        self.default_arch = default_arch  # (arch, resolution) of the default checkpoint, for the FLOPs rows
        self.strategies = strategies
        self.choice_notes: list[str] = []

    # ---- navigation ------------------------------------------------------------------------------

    def nav(self, spec: NavSpec, scene_set: str | None = None) -> NavResult | None:
        cands = [r for r in self.records.nav if r.task == spec.task and r.strategy == spec.strategy
                 and assist_matches(r.assist, spec.plmd) and (scene_set is None or r.scene_set == scene_set)]
        if not cands:
            return None
        groups: dict[tuple, list[NavRun]] = {}
        for r in cands:
            sha = r.assist.model.sha256 if r.assist else None
            # Runs merge only when nothing but the episodes they cover can differ.
            groups.setdefault((r.scene_set, r.episodes_sha256, sha, r.seed, r.settings), []).append(r)
        results = []
        for runs in groups.values():
            seen, episodes = set(), []
            for r in runs:
                for ep in r.episodes:
                    if ep["episode_id"] not in seen:
                        seen.add(ep["episode_id"])
                        episodes.append(ep)
            results.append(NavResult(tuple(runs), tuple(episodes), len(cands) - len(runs)))

        def rank(res: NavResult):
            sha = res.runs[0].assist.model.sha256 if res.runs[0].assist else None
            pinned = spec.plmd is not None and spec.plmd.model == self.default_model and sha == self.default_sha
            return (not pinned, -len(res.episodes), res.runs[0].rel)

        best = min(results, key=rank)
        if best.others:
            self.choice_notes.append(f"{best.others} other run(s) also match {best.runs[0].rel}'s settings; "
                                     f"the report uses {'+'.join(r.rel for r in best.runs)} ({len(best.episodes)} episodes).")
        return best

    def scene_sets(self, task: str | None = None) -> list[str | None]:
        """Scene sets of the navigation records (of one task), the most episodes first."""
        count: dict = {}
        for r in self.records.nav:
            if task is None or r.task == task:
                count[r.scene_set] = count.get(r.scene_set, 0) + len(r.episodes)
        return sorted(count, key=lambda s: (-count[s], str(s)))

    def episodes_source(self, task: str, scene_set: str | None) -> tuple[str | None, int | None]:
        """(episodes file, count) a new run of this task needs to meet the existing runs' episodes.

        On navigate's own held-out houses no file is needed (its episode generator is seeded);
        on another scene set, the file (and count) of an existing run of that set."""
        if scene_set is None or scene_set == default_scene_set():
            return None, None
        for r in sorted(self.records.nav, key=lambda r: r.rel):
            if r.task == task and r.scene_set == scene_set and r.episodes_file and not r.shard:
                return r.episodes_file, r.num_episodes
        return None, None

    def nav_cells(self, spec: NavSpec, planned: bool = True, scene_set: str | None = None) -> dict[str, Cell]:
        """{"sr", "spl", "soft_spl", "steps", "calls", "plmd_s", "wall_s"} cells of the spec's episodes.

        `scene_set` restricts the records to one scene set (tables with a column per scene set);
        without it any scene set answers, and the table's checks warn when they differ."""
        res = self.nav(spec, scene_set)
        plan_set = scene_set if scene_set is not None else next(iter(self.scene_sets(spec.task)), None)
        need = NavNeed(spec, plan_set, *self.episodes_source(spec.task, plan_set)) if planned else None
        if res is None or not res.episodes:
            return {k: Cell(need=need) for k in ("sr", "spl", "soft_spl", "steps", "calls", "plmd_s", "wall_s")}
        eps = res.episodes
        if need is not None and res.partial:
            cmds, note = res.resume()
            need = NavNeed(spec, need.scene_set, need.episodes_file, need.episodes_count, cmds, note)
        kw = dict(source=res.source(), marks=res.marks(), partial=res.partial, need=need if res.partial else None)
        wall = [e["wall_s"] for e in eps]
        plmd = [e["plmd_s"] if spec.plmd else (e["plmd_s"] or 0.0) for e in eps]
        return {
            "sr": rate_cell([e["success"] for e in eps], **kw),
            "spl": mean_cell([e["spl"] for e in eps], **kw),
            "soft_spl": mean_cell([e["soft_spl"] for e in eps], **kw),
            "steps": mean_cell([e["steps"] for e in eps], **kw),
            "calls": mean_cell([e["plmd_calls"] if spec.plmd else (e["plmd_calls"] or 0.0) for e in eps], **kw),
            "plmd_s": time_cell(plmd, wall, **kw),
            "wall_s": mean_cell(wall, **kw),
        }

    def base(self, task: str) -> str:
        return self.strategies[task]

    # ---- evaluation ------------------------------------------------------------------------------

    def _eval_model_ok(self, run: EvalRun, variant: str, model: ModelSpec | None) -> bool:
        if variant not in run.aggregate:
            return False
        if variant != "plmd" or model is None:
            return True
        m = run.models.get("plmd")
        return m is not None and model.matches(m.variant, m.fusion, m.T)

    def evaluation(self, variant: str, model: ModelSpec | None = None) -> EvalRun | None:
        """The evaluation that scores `variant` (for plmd: with a checkpoint of `model`).

        Baselines come preferably from the run that scores the default model, so that the rows of
        one table are scored on the same pairs; val pairs before any other split's."""
        if variant == "plmd" and model is None:
            model = self.default_model
        anchor = None if variant == "plmd" else self.evaluation("plmd", self.default_model)
        cands = [r for r in self.records.evals if self._eval_model_ok(r, variant, model)]
        if not cands:
            return None

        def rank(r: EvalRun):
            m = r.models.get("plmd")
            pinned = m is not None and m.sha256 == self.default_sha and model == self.default_model
            faithful = m is None or r.steps in (None, m.usual_steps)
            return (r is not anchor, r.split != "val", not r.plain_beliefs, not pinned, not faithful,
                    -r.pairs, r.rel)

        return min(cands, key=rank)

    def eval_cell(self, variant: str, metric: str, model: ModelSpec | None = None, planned: bool = True,
                  rate: bool = False, category: str | None = None) -> Cell:
        """`category`: a goal hit rate over that goal category's trials only."""
        run = self.evaluation(variant, model)
        agg = run.aggregate.get(variant, {}) if run else {}
        if category is not None:
            per = (agg.get("goal_hits_by_category") or {}).get(category, {})
            agg = {**per, "goal_trials": per.get("trials")}
        value = agg.get(metric)
        if run is None or value is None:
            # Only a missing evaluation is planned: rerunning one that lacks a metric (an older
            # format) would resume it and change nothing.
            if not planned or run is not None or variant in ORACLES:  # the oracles are asked for by name
                return Cell()
            if variant not in ("plmd", "oneshot") and self.evaluation("plmd", self.default_model) is not None:
                return Cell()  # the default model's evaluation exists but predates this row (an older format)
            if variant == "oneshot":
                return Cell(need=EvalNeed(ModelSpec("oneshot", self.default_model.fusion, self.default_model.T), "oneshot"))
            return Cell(need=EvalNeed(model or self.default_model))
        m = run.models.get("plmd" if variant == "plmd_mode" else variant)
        src = Source("eval", run.rel, None, run.scene_set, None, model_label(m), m.sha256 if m else None, run.machine,
                     run.device, run.settings(m) if m else None)
        marks = (m.mark,) if m is not None and m.mark else ()
        if rate:  # a hit rate over goal trials: a proportion, so it gets a Wilson interval
            suffix = metric[len("goal_hit_rate"):]
            n = agg.get(f"goal_trials{suffix}", agg.get("goal_trials"))
            if isinstance(n, int) and n > 0:
                lo, hi = wilson(value * n, n)
                return Cell(value=float(value), n=n, lo=lo, hi=hi, source=src, marks=marks)
        n = agg.get(f"{metric}_n", agg.get("pairs"))
        return Cell(value=float(value), n=n if isinstance(n, int) else None, source=src, marks=marks)
