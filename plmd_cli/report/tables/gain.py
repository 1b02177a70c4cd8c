"""`plmd report gain`: what the plug-in buys, episode by episode.

For every episode set (a task and an episodes file) and every strategy run on it without PLMD,
each run of the same strategy with PLMD on the same episodes is paired with it by episode id:
the difference of SR and SPL over the episodes both ran, with a 95 % bootstrap interval over
episodes (BOOTSTRAP resamples, a fixed seed), the exact McNemar p of SR, and the share of the gap
to `oracle-map` (on the same episodes) that the plug-in closes. Rows that differ only in the
belief (chain, first step, the one-shot checkpoint) or the goal rule sit side by side, each
against the same base row, and each is paired with the reference model's first-step run of the
same goal rule and schedule too (that run at another schedule: with the default schedule's).
Episodes a scene could not serve are counted, not scored.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from plmd_cli.nav.plugin_options import default_diffuse
from plmd_cli.report.cells import Cell, Column, Row, Source, Table, mean_cell, rate_cell
from plmd_cli.report.specs import STRATEGY_LABELS, TASK_LABELS, TASKS, ModelSpec

BOOTSTRAP = 10_000
ORACLE = "oracle-map"


def paired_difference(a: list[float], b: list[float], resamples: int = BOOTSTRAP, seed: int = 0) -> tuple[float, float, float]:
    """(mean of a - b, 95 % percentile bootstrap interval over the pairs); a and b pair by position."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    if d.size == 0:
        return math.nan, math.nan, math.nan
    idx = np.random.default_rng(seed).integers(0, d.size, size=(resamples, d.size))
    means = d[idx].mean(axis=1)
    return float(d.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def mcnemar_p(a: list[bool], b: list[bool]) -> float:
    """Exact two-sided McNemar p of paired successes: a binomial test on the discordant pairs."""
    wins = sum(1 for x, y in zip(a, b) if x and not y)
    losses = sum(1 for x, y in zip(a, b) if y and not x)
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * tail)


SHIPPED_ONESHOT = "oneshot-deep-h420"


def plugin_label(run, default_sha: str | None = None) -> str:
    """What assisted a run: the model (PLMD or the one-shot baseline, named by its folder unless it
    is a shipped one), the belief and the goal rule."""
    a = run.assist
    variant = a.model.variant or "?"
    model = "one-shot" if variant == "oneshot" else ("PLMD" if variant == "plmd" else variant)
    folder = Path(a.model.path or "").name
    shipped = a.model.sha256 == default_sha if variant != "oneshot" else folder == SHIPPED_ONESHOT
    # A folder named as the queue names it (ModelSpec.name: "ir-sde", "fusion-cnn") says nothing new.
    named = ModelSpec(variant, a.model.fusion or "spade", a.model.T or 100).name(ModelSpec())
    if folder and not shipped and folder != named:
        model += f" {folder}"
    belief = "one call" if variant == "oneshot" else ("first step" if a.belief == "first-step" else "chain")
    if a.belief == "uniform":  # the control: no model was called
        return f"+ uniform belief (control, {a.goal})"
    extras = []
    if a.model.fusion and a.model.fusion != "spade" and variant != "oneshot":
        extras.append(f"{a.model.fusion} fusion")
    if a.model.T and a.model.T != 100:
        extras.append(f"T={a.model.T}")
    if a.steps and a.steps != a.model.usual_steps:
        extras.append(f"{a.steps} steps")
    if a.diffuse and tuple(a.diffuse) != default_diffuse(a.belief):
        extras.append(f"@{a.diffuse[0]},{a.diffuse[1]}")
    if not a.clustering:
        extras.append("no clustering")
    if a.image_replacement:
        extras.append("image replacement")
    return f"+ {model} ({belief}, {a.goal}{', ' + ', '.join(extras) if extras else ''})"


def _success(episode: dict) -> float:
    return float(bool(episode.get("success")))


def _by_episode(run) -> dict[str, dict]:
    return {e["episode_id"]: e for e in run.episodes}


def _columns() -> list[Column]:
    return [Column("sr", "SR", (), "rate"), Column("spl", "SPL", ()),
            Column("dsr", "dSR", ("paired",), "diff"), Column("dspl", "dSPL", ("paired",), "diff"),
            Column("p", "McNemar p", ("paired",), "mean", 3), Column("gap", "gap closed", ("paired",), "mean", 2),
            Column("dsr_control", "dSR", ("vs uniform",), "diff"), Column("dspl_control", "dSPL", ("vs uniform",), "diff"),
            Column("dsr_first", "dSR", ("vs first step",), "diff"), Column("dspl_first", "dSPL", ("vs first step",), "diff"),
            Column("share", "PLMD time", (), "mean", 2), Column("skipped", "skipped", (), "count", 0)]


def gain(ctx) -> Table:
    table = Table("gain", "What the plug-in buys: paired differences on the same episodes",
                  "Each assisted row against the same strategy without PLMD on the same episodes (pairs by episode "
                  f"id): dSR and dSPL with a 95 % bootstrap interval over episodes ({BOOTSTRAP:,} resamples), the "
                  "exact McNemar p of SR, the share of the gap to oracle-map closed ((SR - base) / (oracle - base), "
                  "same episodes), the same differences against the uniform control of the same strategy, goal rule and schedule "
                  "(the rule on a belief that knows nothing: what the model adds to the rule), the same against the "
                  "reference model's first-step belief under the same goal rule and schedule (what another belief "
                  "changes; for that belief at another schedule, against the default schedule), PLMD's share of wall "
                  "time, and the episodes the scenes could not serve.",
                  ("Episodes", "Method"), _columns(), name_labels=2)
    groups: dict[tuple[str, str], list] = defaultdict(list)
    for run in ctx.records.nav:
        groups[(run.task, run.episodes_sha256 or run.rel)].append(run)
    order = sorted(groups, key=lambda k: (TASKS.index(k[0]) if k[0] in TASKS else 9, k[1]))
    for key in order:
        runs = sorted(groups[key], key=lambda r: r.rel)
        oracle = next((r for r in runs if r.strategy == ORACLE and r.assist is None), None)
        bases = [r for r in runs if r.assist is None and r.strategy != ORACLE]
        name = f"{TASK_LABELS.get(key[0], key[0])} {runs[0].scene_set or ''} ({len(runs[0].episodes)} ep.)"
        first = True
        for base in bases:
            assisted = [r for r in runs if r.assist is not None and r.strategy == base.strategy]
            if not assisted:
                continue
            table.rows.append(Row((name, STRATEGY_LABELS.get(base.strategy, base.strategy)), _plain(base), rule=first))
            first = False
            # A control pairs with the runs of its goal rule and schedule (the chain's default
            # schedule is later than the first step's: a control at another one is not like with like).
            controls = {_rule(r): r for r in assisted if r.assist.belief == "uniform"}
            # Another belief (the chain, the one-shot model) against the reference model's first
            # step under the same rule and schedule: the rows that differ only in the belief; the
            # first step at another schedule against the default schedule: only in the schedule.
            firsts = {_rule(r): r for r in assisted if r.assist.belief == "first-step" and _is_reference(r, ctx.default_sha)}
            for run in assisted:
                cells = _paired(run, base, oracle)
                control = controls.get(_rule(run))
                if control is not None and control is not run:
                    cells |= _differences(run, control, "_control")
                first_step = firsts.get(_rule(run))
                if first_step is run:  # the first step at another schedule: against the default one
                    first_step = firsts.get((run.assist.goal, default_diffuse("first-step")))
                if first_step is not None and first_step is not run and run.assist.belief != "uniform":
                    cells |= _differences(run, first_step, "_first")
                table.rows.append(Row((name, "  " + plugin_label(run, ctx.default_sha)), cells))
        if oracle is not None and not first:
            table.rows.append(Row((name, STRATEGY_LABELS[ORACLE]), _plain(oracle)))
    if not table.rows:
        table.notes.append("no strategy has runs with and without PLMD on the same episodes file yet.")
    return table


def default_plugin(assist) -> bool:
    """The plug-in with Table 3's ablations off (clustering on, no image replacement)."""
    return assist.clustering and not assist.image_replacement


def _is_reference(run, default_sha: str | None) -> bool:
    """A run of the reference model (--checkpoint) at the plug-in's default settings and steps."""
    a = run.assist
    return (a.model.sha256 == default_sha and a.model.variant == "plmd" and default_plugin(a)
            and a.steps in (None, 0, a.model.usual_steps))


def _rule(run) -> tuple:
    """A plug-in run's goal rule and schedule."""
    a = run.assist
    return a.goal, tuple(a.diffuse or default_diffuse(a.belief))


def _source(run) -> Source:
    return Source("nav", run.rel, run.task, run.scene_set, run.episodes_sha256, machine=run.machine)


def _plain(run) -> dict[str, Cell]:
    eps = list(run.episodes)
    src = _source(run)
    return {"sr": rate_cell([_success(e) for e in eps], source=src),
            "spl": mean_cell([e.get("spl") for e in eps], source=src),
            "skipped": Cell(value=float(len(run.skipped)), n=len(eps) + len(run.skipped), source=src)}


def _differences(run, other, suffix: str = "") -> dict[str, Cell]:
    """dSR and dSPL of `run` against `other` over the episodes both ran."""
    mine, theirs = _by_episode(run), _by_episode(other)
    ids = sorted(set(mine) & set(theirs))
    if not ids:
        return {}
    out = {}
    for key, field in (("dsr", "success"), ("dspl", "spl")):  # success is a bool: float() is 0 / 1
        d, lo, hi = paired_difference([float(mine[i].get(field) or 0.0) for i in ids],
                                      [float(theirs[i].get(field) or 0.0) for i in ids])
        out[key + suffix] = Cell(value=d, n=len(ids), lo=lo, hi=hi, source=_source(run))
    return out


def _paired(run, base, oracle) -> dict[str, Cell]:
    mine, theirs = _by_episode(run), _by_episode(base)
    ids = sorted(set(mine) & set(theirs))
    cells = _plain(run)
    cells["sr"] = rate_cell([_success(mine[i]) for i in ids], source=_source(run))
    cells["spl"] = mean_cell([mine[i].get("spl") for i in ids], source=_source(run))
    if not ids:
        return cells
    cells |= _differences(run, base)
    cells["p"] = Cell(value=mcnemar_p([bool(mine[i].get("success")) for i in ids],
                                      [bool(theirs[i].get("success")) for i in ids]), n=len(ids))
    if oracle is not None:
        orc = _by_episode(oracle)
        both = [i for i in ids if i in orc]
        rates = [np.mean([_success(run_eps[i]) for i in both]) for run_eps in (orc, mine, theirs)] if both else None
        if rates is not None and rates[0] - rates[2] > 0:
            cells["gap"] = Cell(value=float((rates[1] - rates[2]) / (rates[0] - rates[2])), n=len(both))
    wall = sum(float(mine[i].get("wall_s") or 0.0) for i in ids)
    if wall > 0:
        cells["share"] = Cell(value=sum(float(mine[i].get("plmd_s") or 0.0) for i in ids) / wall, n=len(ids))
    return cells
