"""`plmd report transfer`: every PLMD model on every held-out set, against the baselines and
against each other, pair by pair.

The evaluation records under --runs are grouped by the dataset they scored (its folder and
manifest), and within a set only the pairs every record of it scored are used, so each row of a
set sees the same pairs with the same noise. Per set: unknown filled as free and chance (the
baselines the targets name), the one-shot baseline where a record has it, and each PLMD
checkpoint's posterior mode. Differences are paired (pair by pair, and goal trial by goal trial)
with a 95 % bootstrap interval that resamples whole houses (pairs of one house are not
independent), BOOTSTRAP times with a fixed seed: PSNR on unknown cells against free-fill, the
goal hit from the probabilities against a random in-house cell, and both against the reference
model (--checkpoint, default the shipped one).
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from plmd_cli.report.cells import Cell, Column, Row, Source, Table

BOOTSTRAP = 2_000
BASELINES = (("free", "unknown filled as free"), ("chance", "chance (random in-house cell)"),
             ("oneshot", "one-shot per-cell classifier"))


def house_bootstrap(diffs: list[float], houses: list[str], resamples: int = BOOTSTRAP, seed: int = 0):
    """(mean, lo, hi): the mean of paired differences and its 95 % interval, resampling houses."""
    if not diffs:
        return None
    by_house: dict[str, list[float]] = defaultdict(list)
    for d, h in zip(diffs, houses):
        by_house[h].append(d)
    sums = np.array([sum(v) for v in by_house.values()])
    counts = np.array([len(v) for v in by_house.values()])
    idx = np.random.default_rng(seed).integers(0, len(sums), size=(resamples, len(sums)))
    means = sums[idx].sum(axis=1) / counts[idx].sum(axis=1)
    return float(sum(diffs) / len(diffs)), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def _paired(diffs_by_house: list[tuple[float, str]]):
    """(house_bootstrap of the differences, their count) from (difference, house) pairs."""
    return house_bootstrap([d for d, _ in diffs_by_house], [h for _, h in diffs_by_house]), len(diffs_by_house)


def _diff_cell(result, n: int, source: Source) -> Cell:
    if result is None:
        return Cell()
    mean, lo, hi = result
    return Cell(mean, n, lo, hi, source=source)


def _columns() -> list[Column]:
    return [
        Column("pairs", "pairs", (), "count", 0),
        Column("psnr", "PSNR unknown", (), "mean", 2),
        Column("d_psnr_free", "vs free-fill", ("paired dPSNR",), "diff", 2),
        Column("d_psnr_ref", "vs reference", ("paired dPSNR",), "diff", 2),
        Column("semantic_miou", "mIoU", (), "mean", 3),
        Column("hit", "goal hit (prob.)", (), "mean", 3),
        Column("d_hit_chance", "vs chance", ("paired d goal hit",), "diff", 3),
        Column("d_hit_ref", "vs reference", ("paired d goal hit",), "diff", 3),
    ]


def _load(root: Path, rel: str) -> dict:
    return json.loads((root / rel / "evaluation.json").read_text(encoding="utf-8"))


def _trials(variant: dict, key: str) -> dict[str, float]:
    """Goal trials of one pair: category -> hit (1/0) or, for chance, its probability."""
    return {c: float(v) for c, v in (variant.get(key) or {}).items() if v is not None}


def transfer(ctx) -> Table:
    table = Table("transfer", "Transfer: every PLMD model on every held-out set, paired with the baselines and the reference",
                  "Per dataset, the pairs every record of it scored (same pairs, same noise); PLMD rows are each "
                  "checkpoint's posterior mode. Differences are paired by pair (PSNR) and by goal trial (goal hit from "
                  f"the probabilities, against chance's probability of a random in-house cell), with a 95 % bootstrap over "
                  f"houses ({BOOTSTRAP:,} resamples); reference: the --checkpoint model (default: the shipped one).",
                  ("set", "method"), _columns(), name_labels=2)
    root = ctx.records.root
    groups: dict[tuple[str, str], list] = defaultdict(list)  # (dataset path, manifest sha) -> runs
    loaded = {}
    for run in ctx.records.evals:
        if run.split == "val":
            doc = loaded[run.rel] = _load(root, run.rel)
            data = (doc.get("dataset") or {}).get("root") or (doc.get("config") or {}).get("data") or "?"
            groups[(str(data), (doc.get("provenance") or {}).get("dataset_manifest_sha256", ""))].append(run)
    for key in sorted(groups):
        docs = {run.rel: loaded[run.rel] for run in sorted(groups[key], key=lambda r: r.rel)}
        common = set.intersection(*({r["id"] for r in d.get("records") or []} for d in docs.values()))
        if not common:
            continue
        name = key[0]
        # variant rows: (label, rel, variant, model sha)
        rows: list[tuple[str, str, str, str | None]] = []
        for variant, label in BASELINES:
            rel = next((rel for rel, d in docs.items() if variant in d["variants"]), None)
            if rel is not None:
                rows.append((label, rel, variant, None))
        seen = set()
        for run in sorted(groups[key], key=lambda r: r.rel):
            model = run.models.get("plmd")
            if model is None or "plmd_mode" not in docs[run.rel]["variants"] or model.sha256 in seen:
                continue
            seen.add(model.sha256)
            folder = Path(model.path or "?").name
            ref = " (reference)" if model.sha256 == ctx.default_sha else ""
            rows.append((f"PLMD {folder}{ref}, posterior mode", run.rel, "plmd_mode", model.sha256))
        per = {rel: {r["id"]: r for r in d["records"] if r["id"] in common} for rel, d in docs.items()}
        if sum(k[0] == name for k in groups) > 1:
            name = f"{name} {key[1][:8]}"  # two datasets of one folder name: tell them apart by manifest
        ids = sorted(common)
        house = {i: per[rows[0][1]][i]["scene"] for i in ids}

        def values(rel, variant, metric):
            return [per[rel][i]["variants"][variant].get(metric) for i in ids]

        def trials(rel, variant, key):
            return [_trials(per[rel][i]["variants"][variant], key) for i in ids]

        def paired_psnr(a, b):
            pa, pb = values(*a, "psnr"), values(*b, "psnr")
            return _paired([(x - y, house[i]) for x, y, i in zip(pa, pb, ids) if x is not None and y is not None])

        def paired_hits(a, b, b_key):
            ta, tb = trials(*a, "goal_hits_prob"), trials(*b, b_key)
            return _paired([(x[c] - y[c], house[i]) for x, y, i in zip(ta, tb, ids) for c in x if c in y])

        free = next(((rel, v) for _, rel, v, _ in rows if v == "free"), None)
        chance = next(((rel, v) for _, rel, v, _ in rows if v == "chance"), None)
        reference = next(((rel, v) for _, rel, v, sha in rows if sha is not None and sha == ctx.default_sha), None)
        first = True
        for label, rel, variant, sha in rows:
            src = Source("eval", rel)
            psnr = [v for v in values(rel, variant, "psnr") if v is not None]
            miou = [v for v in values(rel, variant, "semantic_miou") if v is not None]
            cells = {"pairs": Cell(len(ids), source=src),
                     "psnr": Cell(float(np.mean(psnr)), len(psnr), source=src) if psnr else Cell(),
                     "semantic_miou": Cell(float(np.mean(miou)), len(miou), source=src) if miou and variant != "chance" else Cell()}
            hit_key = "goal_hits" if variant == "chance" else "goal_hits_prob"
            hits = [v for t in trials(rel, variant, hit_key) for v in t.values()]
            if hits and variant != "free":
                cells["hit"] = Cell(float(np.mean(hits)), len(hits), source=src)
            if variant not in ("free", "chance"):
                if free is not None:
                    res, n = paired_psnr((rel, variant), free)
                    cells["d_psnr_free"] = _diff_cell(res, n, src)
                if chance is not None:
                    res, n = paired_hits((rel, variant), chance, "goal_hits")
                    cells["d_hit_chance"] = _diff_cell(res, n, src)
                if reference is not None and (rel, variant) != reference and sha is not None:
                    res, n = paired_psnr((rel, variant), reference)
                    cells["d_psnr_ref"] = _diff_cell(res, n, src)
                    res, n = paired_hits((rel, variant), reference, "goal_hits_prob")
                    cells["d_hit_ref"] = _diff_cell(res, n, src)
            table.rows.append(Row((f"{name} ({len({house[i] for i in ids})} houses)", label), cells, rule=first))
            first = False
    return table
