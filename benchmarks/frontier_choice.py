"""Which frontier would each belief pick, and is the goal behind it? Prints one JSON document.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/frontier_choice.py [--episodes 30] [--strategy fbe]
        [--episodes-file results/nav-large/episodes-on/episodes.json.gz] [--checkpoint C] [--out F.json]
    .venv/bin/python benchmarks/frontier_choice.py --rescore F.json     # score saved decisions again

Navigation with the shipped plug-in (first-step belief, frontier values) runs as `plmd navigate
--plmd` does, and at every frontier decision it takes, the frontier values are computed three times
on the same frontiers: from the model's belief, from the uniform control (every unknown cell of the
completion window equally likely) and from the truth (the goal's view points, the cells from which
success counts). Every mixture a * model + (1 - a) * uniform (each belief normalised to mass 1 over
the unknown cells) is then scored without running again: mass and mass-weighted cost are linear in
the belief, so a mixture's value per frontier follows from the two.

The model's belief raised to a power below 1 (TEMPERED: flatter, a geometric mixture with the
uniform) is logged too, and the "house" belief: the control on only the unknown cells the
completion calls floor or object (what the model says about where the house is, not where the goal
is in it). Per rule (mix a = 1: the model alone, a = 0: the uniform control):
- hit: the chosen frontier has some true goal mass behind it (the goal is reached through it first);
- match: it is the frontier the truth itself would choose (the most true goal mass per metre);
- true_mass_share: the share of the truth's goal mass behind the chosen frontier.
- hit_vs_uniform: hit minus the uniform control's hit, decision by decision.
Each with a 95 % bootstrap interval over episodes (decisions of one episode are not independent).
This is a proxy: the robot's path follows the model's choices, so later decisions are those of the
shipped plug-in, and a mixture that chose differently would have met other decisions. It says which
weight to try in a navigation row (`plmd report gain` then judges it), not what SR it will give.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ALPHAS = (0.0, 0.25, 0.5, 0.75, 0.9, 1.0)
TEMPERED = (0.25, 0.5)  # the model's belief raised to these powers (flatter: a geometric mixture with uniform)
GEOMETRIC = (0.1, 0.25, 0.5)  # per-piece model^b * uniform^(1 - b)


class DecisionLog:
    """Frontier values of every decision, from the model, the uniform control and the truth."""

    def __init__(self) -> None:
        self.decisions: list[dict] = []
        self.episode = ""

    def record(self, assist, robot, pieces, reach, model) -> None:
        from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN
        from plmd_cli.nav.assist import uniform_belief
        from plmd_cli.nav.belief import frontier_values

        labels = robot.labels()
        unknown = labels == UNKNOWN
        if not model:
            return
        keep = assist.ruled_out | robot.rejected
        uniform_p = np.where(keep, 0.0, uniform_belief(labels, robot.goal.index, robot.palette.n)[robot.goal.index])
        blocked = assist.completed >= OBSTACLE
        res = robot.grid.metres_per_pixel
        min_reach = robot.config.explore.min_goal_distance_m / res
        uniform = frontier_values(pieces, reach, uniform_p, unknown, blocked, res, min_reach)
        truth_p = np.zeros(labels.shape)
        vp = robot.goal.view_points
        rows, cols = robot.grid.world_to_cell(vp[:, 0], vp[:, 1])
        truth_p[rows, cols] = 1.0
        scene = robot.scene
        truth = frontier_values(pieces, reach, truth_p, unknown, scene.obstacle | ~scene.floor, res, min_reach)
        model_p = np.where(keep, 0.0, assist.probabilities)
        totals = {"model": float(model_p[unknown].sum()), "uniform": float(uniform_p[unknown].sum()),
                  "truth": float(truth_p[unknown].sum())}
        if min(totals.values()) <= 0:
            return  # no goal left in unknown space (it is in view): not a frontier question
        beliefs = [("model", model), ("uniform", uniform), ("truth", truth)]
        # The control restricted to the cells the completion calls floor or an object: the model's
        # guess of where the house is, without its guess of where the goal is in it.
        house_p = uniform_p * ((assist.completed == FREE) | (assist.completed >= CATEGORY_BASE))
        totals["house"] = float(house_p[unknown].sum())
        if totals["house"] > 0:
            beliefs.append(("house", frontier_values(pieces, reach, house_p, unknown, blocked, res, min_reach)))
        for power in TEMPERED:
            tempered = np.power(model_p, power)
            totals[f"model^{power:g}"] = float(tempered[unknown].sum())
            beliefs.append((f"model^{power:g}", frontier_values(pieces, reach, tempered, unknown, blocked, res, min_reach)))
        by_piece = {}
        for name, values in beliefs:
            for v in values:
                by_piece.setdefault(v.piece, {})[name] = (v.mass / totals[name], v.cost_m)
        self.decisions.append({"episode": self.episode, "pieces": by_piece})


def choose(pieces: dict, alpha: float) -> int | None:
    """The piece a * model + (1 - a) * uniform picks by mass / (cost + C0_M)."""
    from plmd_cli.nav.belief import C0_M

    best, best_value = None, 0.0
    for k, p in sorted(pieces.items()):
        mm, cm = p.get("model", (0.0, 0.0))
        mu, cu = p.get("uniform", (0.0, 0.0))
        mass = alpha * mm + (1 - alpha) * mu
        if mass <= 0:
            continue
        cost = (alpha * mm * (cm if np.isfinite(cm) else 0.0) + (1 - alpha) * mu * (cu if np.isfinite(cu) else 0.0)) / mass
        value = mass / (cost + C0_M)
        if value > best_value:
            best, best_value = k, value
    return best


def choice_of(pieces: dict, belief: str) -> int | None:
    """The piece one logged belief picks (the most mass per metre), None when none has mass."""
    from plmd_cli.nav.belief import C0_M

    vals = {k: p[belief][0] / (p[belief][1] + C0_M) for k, p in pieces.items() if belief in p and p[belief][0] > 0}
    return max(vals, key=vals.get) if vals else None


def _bootstrap(per_episode: dict[str, list[float]]) -> dict:
    """Mean and 95 % interval resampling whole episodes (report transfer's house bootstrap)."""
    from plmd_cli.report.tables.transfer import house_bootstrap

    values = [v for vs in per_episode.values() for v in vs]
    groups = [e for e, vs in per_episode.items() for _ in vs]
    mean, lo, hi = house_bootstrap(values, groups)
    return {"mean": round(mean, 4), "ci95": [round(lo, 4), round(hi, 4)]}


def mass_weighted_path(decisions: list[dict]) -> dict:
    """Per belief, the median over decisions of the mass-weighted mean path length (metres) to the
    mass behind the frontiers: how far from the robot each belief puts the goal."""
    out = {}
    for belief in ("model", "uniform", "truth"):
        per = []
        for d in decisions:
            mc = [p[belief] for p in d["pieces"].values() if belief in p and p[belief][0] > 0 and np.isfinite(p[belief][1])]
            if mc:
                per.append(sum(m * c for m, c in mc) / sum(m for m, _ in mc))
        if per:
            out[belief] = round(float(np.median(per)), 2)
    return out


def score(decisions: list[dict], rules: dict) -> dict:
    """Per rule (a function of a decision's pieces to the piece it picks): hit, match and the true
    mass share, and the paired difference of hit against the uniform control's, decision by
    decision, all with a bootstrap over episodes."""
    def hit_of(d, k):
        return float(k is not None and d["pieces"][k].get("truth", (0.0, 0.0))[0] > 0)

    out = {}
    for name, rule in rules.items():
        hit, match, share, d_hit = {}, {}, {}, {}
        for d in decisions:
            k = rule(d["pieces"])
            if k is None:
                continue
            true = d["pieces"][k].get("truth", (0.0, 0.0))[0]
            e = d["episode"]
            hit.setdefault(e, []).append(hit_of(d, k))
            match.setdefault(e, []).append(float(k == choice_of(d["pieces"], "truth")))
            share.setdefault(e, []).append(true)
            d_hit.setdefault(e, []).append(hit_of(d, k) - hit_of(d, choose(d["pieces"], 0.0)))
        if hit:
            out[name] = {"decisions": sum(len(v) for v in hit.values()), "hit": _bootstrap(hit),
                         "hit_vs_uniform": _bootstrap(d_hit), "match": _bootstrap(match),
                         "true_mass_share": _bootstrap(share)}
    return out


def choose_geometric(pieces: dict, beta: float) -> int | None:
    """The piece with the most model^b * uniform^(1 - b) mass (per piece, not per cell) per metre of
    the control's cost: the control's area weighted by the model's density relative to it."""
    from plmd_cli.nav.belief import C0_M

    vals = {k: p["model"][0] ** beta * p["uniform"][0] ** (1 - beta) / (p["uniform"][1] + C0_M)
            for k, p in pieces.items() if p.get("model", (0.0,))[0] > 0 and p.get("uniform", (0.0,))[0] > 0}
    return max(sorted(vals), key=vals.get) if vals else None


def rules() -> dict:
    """Linear mixtures a * model + (1 - a) * uniform, the tempered model beliefs, and geometric
    mixtures of the two per piece."""
    out = {f"mix a={a:g}": (lambda pieces, a=a: choose(pieces, a)) for a in ALPHAS}
    out |= {f"model^{p:g}": (lambda pieces, p=p: choice_of(pieces, f"model^{p:g}")) for p in TEMPERED}
    out |= {f"geometric b={b:g}": (lambda pieces, b=b: choose_geometric(pieces, b)) for b in GEOMETRIC}
    # the house belief where the completion left no unknown cell floor or object: the control's pick
    out["house"] = lambda pieces: choice_of(pieces, "house") if any("house" in p for p in pieces.values()) \
        else choose(pieces, 0.0)
    return out


def discrimination(decisions: list[dict]) -> dict:
    """How well one number per piece tells a piece with the goal behind it from one without, over
    every such pair of pieces of one decision (the chance the goal's piece ranks higher, ties half):
    the control's mass (the unknown area behind the piece), the model's mass, the model's density
    relative to the control (model mass / uniform mass: what the model adds to area), and the
    house belief's mass (the area the completion calls floor or object; 0 in older records)."""
    keys = {"uniform_mass": lambda p: p["uniform"][0], "model_mass": lambda p: p["model"][0],
            "model_over_uniform": lambda p: p["model"][0] / p["uniform"][0],
            "house_mass": lambda p: p.get("house", (0.0,))[0]}
    wins, pairs = dict.fromkeys(keys, 0.0), 0
    for d in decisions:
        live = [p for p in d["pieces"].values() if min(p.get("model", (0,))[0], p.get("uniform", (0,))[0]) > 0]
        goal = [p for p in live if p.get("truth", (0.0,))[0] > 0]
        other = [p for p in live if p.get("truth", (0.0,))[0] <= 0]
        for a in goal:
            for b in other:
                pairs += 1
                for name, f in keys.items():
                    wins[name] += 1.0 if f(a) > f(b) else 0.5 if f(a) == f(b) else 0.0
    return {"pairs": pairs} | {name: round(w / pairs, 4) for name, w in wins.items()} if pairs else {"pairs": 0}


def summary(decisions: list[dict]) -> dict:
    return {"decisions": len(decisions), "mass_weighted_path_m": mass_weighted_path(decisions),
            "goal_piece_ranked_higher": discrimination(decisions), "by_rule": score(decisions, rules())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes-file", default="results/nav-large/episodes-on/episodes.json.gz")
    ap.add_argument("--episodes", type=int, default=30, help="the first N episodes of the file")
    ap.add_argument("--strategy", default="fbe")
    ap.add_argument("--checkpoint", default=None, help="default: the shipped checkpoint")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None, help="also write the document (with every decision) here")
    ap.add_argument("--rescore", default=None, metavar="OUT", help="score the decisions of an earlier --out again, no run")
    args = ap.parse_args()
    if args.rescore:
        doc = json.loads(Path(args.rescore).read_text())
        decisions = doc.pop("decision_records")
        print(json.dumps(doc | summary(decisions), indent=1))
        return

    from plmd_cli.core.provenance import machine
    from plmd_cli.diffusion.config import default_checkpoint_dir
    from plmd_cli.nav import assist as assist_module
    from plmd_cli.nav.config import AssistConfig, NavConfig
    from plmd_cli.nav.episode import run_episode
    from plmd_cli.nav.episodes import load_episodes

    log = DecisionLog()
    original = assist_module.PlmdAssist.frontier_values

    def logged(self, robot, pieces, reach, unknown=None):
        values = original(self, robot, pieces, reach, unknown)
        if unknown is None:  # a single robot's own decision (a team passes its merged map)
            log.record(self, robot, pieces, reach, values)
        return values

    assist_module.PlmdAssist.frontier_values = logged
    episodes = load_episodes(args.episodes_file)[: args.episodes]
    task = episodes[0].task
    config = NavConfig(task=task, strategy=args.strategy)
    plug = AssistConfig(checkpoint=args.checkpoint or str(default_checkpoint_dir()))
    t0 = time.perf_counter()
    records = []
    for i, ep in enumerate(episodes):
        log.episode = ep.episode_id
        records.append(run_episode(ep, config, plug, args.seed))
        print(f"episode {i + 1}/{len(episodes)}: {len(log.decisions)} decisions, "
              f"SR so far {np.mean([r.get('success', 0) for r in records]):.2f}", file=sys.stderr, flush=True)
    doc = {"format": "plmd-benchmark", "format_version": 1, "benchmark": "frontier-choice",
           "machine": machine() | {"omp_num_threads": os.environ.get("OMP_NUM_THREADS")},
           "episodes_file": args.episodes_file, "episodes": len(episodes), "strategy": args.strategy,
           "checkpoint": plug.checkpoint, "sr": round(float(np.mean([r.get("success", 0) for r in records])), 4),
           "seconds": round(time.perf_counter() - t0, 1)} | summary(log.decisions)
    print(json.dumps(doc, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(doc | {"decision_records": log.decisions}) + "\n")


if __name__ == "__main__":
    main()
