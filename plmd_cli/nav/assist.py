"""The PLMD plug-in (paper 3.3), per robot, around any strategy.

Diffuse@[start, every]: at global steps start, start + every, ... the robot's own label map goes
to the Completer (which crops the observed region with a margin, resizes it to the model
resolution, runs the two chains and pastes the prediction into the unknown cells only). The
goal category's probabilities from `complete_with_probabilities` go to `localize_probability`
(the places with the most goal probability within 1 m, ranked with the distance weight measured
from the robot); the best place becomes the robot's goal CANDIDATE, which outranks the strategy's
own exploration goal until it is reached, seen to be something else, or replaced at the next call.
No likely place: the base strategy decides. Either way the completed map stays available to the
base strategy's scorer (Robot.context_labels: frontiers scored on the completed map) and, with
`image_replacement`, to everything the strategy reads.

As the paper describes, PLMD generates "until the candidate goal set is identified or the
navigation strategy locates the goal": a scheduled call is skipped (and counted) while the
robot holds a candidate or has located the goal itself.

With `goal="frontier"` or `"blend"` (AssistConfig) no candidate is made: the strategy's frontier
choice asks `frontier_values` how much goal probability lies behind each frontier and at what
path cost (plmd_cli.nav.belief), so every decision uses the whole belief rather than its peak;
the probabilities of cells the robot has seen since the call no longer count. With
`belief="first-step"` the belief comes from the first reverse step alone (Completer.beliefs).

torch is imported only here, and only when the first completion runs (nav/ imports without it);
the Completer is loaded once per process and checkpoint.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from plmd_cli.labelmap import OBSTACLE, UNKNOWN
from plmd_cli.mapping.disc import stamp_disc
from plmd_cli.mapping.frontier import frontier_pieces
from plmd_cli.nav.belief import FrontierValue, best, frontier_values
from plmd_cli.nav.config import AssistConfig
from plmd_cli.nav.robot import CANDIDATE, Target

_COMPLETERS: dict = {}


def get_completer(checkpoint: str, device: str = "cpu", palette=None):
    """The Completer of a checkpoint, loaded at most once per process."""
    key = (str(Path(checkpoint).resolve()), device)
    if key not in _COMPLETERS:
        # imports torch: the one place nav/ needs it
        from plmd_cli.diffusion.complete import Completer

        _COMPLETERS[key] = Completer.load(checkpoint, device=device, palette=palette)
    return _COMPLETERS[key]


def checkpoint_provenance(config: AssistConfig) -> dict:
    """run.json's plmd block: checkpoint path and weights hash, the schedule and the options."""
    from plmd_cli.diffusion.checkpoint import checkpoint_identity

    ident = checkpoint_identity(config.checkpoint)
    model = ident["model"]
    steps = config.steps or model.get("default_steps") or model.get("T")  # what the completer will run
    return {"checkpoint": str(config.checkpoint), "checkpoint_sha256": ident["checkpoint_sha256"],
            "model": model, "diffuse": list(config.diffuse), "steps": steps,
            "samples": config.samples, "goal": config.goal, "belief": config.belief, "clustering": config.clustering,
            "image_replacement": config.image_replacement, "weights": list(config.weights)}


UNIFORM_MARGIN = 0.25  # the Completer's crop margin: the control spreads its mass over the same window


def uniform_belief(labels: np.ndarray, goal_index: int, n: int) -> np.ndarray:
    """The control belief (n, H, W): the goal equally likely in every unknown cell of the square
    around the observed cells grown by UNIFORM_MARGIN of their extent (the window a completion
    covers), nothing elsewhere; no model is called."""
    probs = np.zeros((n, *labels.shape), np.float32)
    rows, cols = np.nonzero(labels != UNKNOWN)
    if rows.size == 0:
        return probs
    side = max(rows.max() - rows.min(), cols.max() - cols.min()) + 1
    pad = int(np.ceil(side * UNIFORM_MARGIN))
    top, left = (rows.min() + rows.max() + 1 - side) // 2 - pad, (cols.min() + cols.max() + 1 - side) // 2 - pad
    r0, c0, r1, c1 = max(0, top), max(0, left), top + side + 2 * pad, left + side + 2 * pad
    window = np.zeros(labels.shape, dtype=bool)
    window[r0:r1, c0:c1] = True
    probs[goal_index] = (window & (labels == UNKNOWN)).astype(np.float32)
    return probs


class PlmdAssist:
    def __init__(self, config: AssistConfig, robot, seed: int) -> None:
        self.config = config
        self.seed = int(seed)  # small: the Completer multiplies it into torch's 64-bit seed
        self.completed: np.ndarray | None = None  # the last completed label grid (full map)
        self.probabilities: np.ndarray | None = None  # its goal-category probability (H, W)
        self.clusters: list = []  # the last call's ranked GoalCandidates (for pictures)
        self.candidate: Target | None = None
        self.ruled_out = np.zeros(robot.grid.shape, dtype=bool)  # candidate areas found empty
        self.calls = 0
        self.skipped = 0
        self.candidates_made = 0
        self.seconds = 0.0

    # ---- the schedule -------------------------------------------------------------------------------
    def step(self, robot, t: int, located: bool) -> None:
        self._drop_if_refuted(robot)
        if not self.config.due(t):
            return
        if located or self.candidate is not None:
            self.skipped += 1
            return
        # loading the model (once per process) is not the plug-in's per-episode cost: not timed
        completer = None if self.config.belief == "uniform" else \
            get_completer(self.config.checkpoint, self.config.device, robot.palette)
        t0 = time.perf_counter()
        self._complete(robot, completer)
        self.seconds += time.perf_counter() - t0

    def _complete(self, robot, completer) -> None:
        from plmd_cli.localize import (
            ClusterWeights,
            localize_probability,
            probable_goal_pixels,
        )

        cfg = self.config
        labels = robot.labels()
        seed = self.seed * 64 + self.calls
        if cfg.belief == "uniform":
            done, probs = labels.copy(), uniform_belief(labels, robot.goal.index, robot.palette.n)
        elif cfg.belief == "first-step":
            (done,) = completer.beliefs([labels], steps=cfg.steps, seed=seed)
            done, probs = done.labels, done.probabilities
        else:
            (done, probs), = completer.complete_with_probabilities([labels], steps=cfg.steps, samples=cfg.samples,
                                                                  seed=seed)
        self.calls += 1
        self.completed = done
        goal_p = probs[robot.goal.index]
        goal_p[self.ruled_out | robot.rejected] = 0.0
        self.probabilities = goal_p
        self.candidate, self.clusters = None, []
        if cfg.goal != "candidate":
            return  # the strategy's frontier choice reads the belief (frontier_values)
        cells_per_m = 1.0 / robot.grid.metres_per_pixel
        if cfg.clustering:
            result = localize_probability(goal_p, robot.palette, robot.goal.category, reference_rc=robot.cell,
                                          weights=ClusterWeights(*cfg.weights), grid=robot.grid)
            self.clusters = result.candidates
            if result.best is not None:
                core = np.array([[result.best.row, result.best.col]])
                self.candidate = Target(CANDIDATE, core, cfg.candidate_radius_m * cells_per_m, "plmd")
        else:  # ablation "w/o clustering": every probable goal pixel (relative to the most likely) is a goal
            cells = np.argwhere(probable_goal_pixels(goal_p)[0])
            if len(cells) >= cfg.min_goal_pixels:
                self.candidate = Target(CANDIDATE, cells, cfg.candidate_radius_m * cells_per_m, "plmd")
        if self.candidate is not None:
            self.candidates_made += 1

    # ---- the belief behind each frontier ------------------------------------------------------------
    def frontier_values(self, robot, pieces: list[np.ndarray], reach: list[np.ndarray],
                        unknown: np.ndarray | None = None) -> list[FrontierValue]:
        """plmd_cli.nav.belief.frontier_values on the last belief (empty before the first call).
        `unknown`: the cells not yet seen (default: the robot's own map's; a team passes its map's)."""
        if self.probabilities is None:
            return []
        if unknown is None:
            unknown = robot.labels() == UNKNOWN
        goal_p = np.where(self.ruled_out | robot.rejected, 0.0, self.probabilities)
        blocked = self.completed >= OBSTACLE
        min_reach = robot.config.explore.min_goal_distance_m / robot.grid.metres_per_pixel
        return frontier_values(pieces, reach, goal_p, unknown, blocked, robot.grid.metres_per_pixel, min_reach)

    def choose_frontier(self, robot, plan, front: np.ndarray, planner) -> tuple[int, int] | None:
        """The cell of the frontier (of a Plan's window mask) with the most goal probability per
        metre, or None (no belief yet, or no mass behind any frontier: the strategy's own rule)."""
        if self.probabilities is None:  # before the first call: no distance field to compute
            return None
        local = frontier_pieces(front, 1)
        src = np.zeros(plan.traversible.shape, dtype=bool)
        src[plan.agent_rc] = True
        dist = planner.distance_to(plan.traversible, src)
        pieces = [p + (plan.window.r0, plan.window.c0) for p in local]
        top = best(self.frontier_values(robot, pieces, [dist[p[:, 0], p[:, 1]] for p in local]))
        return None if top is None else top.cell

    # ---- a candidate's end -------------------------------------------------------------------------
    def resolve(self, robot, target: Target) -> None:
        """The robot reached the candidate (the goal was not there, or it would have been located)
        or cannot reach it: rule the area out and let the base strategy decide."""
        self._rule_out(robot, target.cells)
        self.candidate = None

    def _drop_if_refuted(self, robot) -> None:
        """A candidate whose cells the robot has now seen as something other than the goal."""
        if self.candidate is None:
            return
        labels = robot.labels()
        cells = self.candidate.cells
        seen = labels[cells[:, 0], cells[:, 1]]
        wrong = (seen != UNKNOWN) & (seen != robot.goal.label)
        if wrong.all():
            self._rule_out(robot, cells)
            self.candidate = None
        elif wrong.any():
            self.candidate.cells = cells[~wrong]

    def _rule_out(self, robot, cells: np.ndarray) -> None:
        rad = int(round(self.config.reject_radius_m / robot.grid.metres_per_pixel))
        for r, c in cells[:: max(1, len(cells) // 64)]:  # enough stamps to cover a spread-out set
            stamp_disc(self.ruled_out, (int(r), int(c)), rad)

    def record(self) -> dict:
        return {"plmd_s": round(self.seconds, 4), "plmd_calls": self.calls, "plmd_skipped": self.skipped,
                "plmd_candidates": self.candidates_made}
