"""Per-episode measures with habitat-lab's names and definitions, and their means.

- success: the agent called STOP with distance_to_goal <= success distance;
- spl = success * l / max(l, p): l the geodesic shortest path from the start to the goal (from
  the simulator), p the path the agent walked (sum of its true displacements);
- soft_spl = max(0, 1 - d_T / d_0) * d_0 / max(d_0, p): d_0 and d_T the geodesic distance to the
  goal at the start and at the end (habitat-lab's SoftSPL, which needs no STOP);
- distance_to_goal: geodesic distance from the final position to the nearest goal view point.
"""

from __future__ import annotations

import math

import numpy as np


def spl(success: bool, shortest: float, path_length: float) -> float:
    if not success or not math.isfinite(shortest):
        return 0.0
    if shortest <= 0:
        return 1.0
    return float(shortest / max(shortest, path_length))


def soft_spl(start_distance: float, final_distance: float, path_length: float) -> float:
    if not (math.isfinite(start_distance) and math.isfinite(final_distance)) or start_distance <= 0:
        return 0.0
    progress = max(0.0, 1.0 - final_distance / start_distance)
    return float(progress * start_distance / max(start_distance, path_length))


def path_length(positions: list[tuple[float, float]]) -> float:
    """Metres walked along a list of (x, y) positions."""
    if len(positions) < 2:
        return 0.0
    p = np.asarray(positions, dtype=np.float64)
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


SUMMARY_KEYS = ("success", "spl", "soft_spl", "distance_to_goal", "steps", "wall_s", "plmd_s", "plmd_calls")


def summarize(records: list[dict]) -> dict:
    """Means over episodes (distance_to_goal over finite values) and PLMD's share of wall time."""
    out: dict = {"episodes": len(records)}
    for key in SUMMARY_KEYS:
        vals = [float(r[key]) for r in records if isinstance(r.get(key), (int, float)) and math.isfinite(float(r[key]))]
        out[key] = float(np.mean(vals)) if vals else None
    wall = sum(float(r.get("wall_s") or 0.0) for r in records)
    out["plmd_share"] = (sum(float(r.get("plmd_s") or 0.0) for r in records) / wall) if wall > 0 else None
    out["episodes_per_min"] = (60.0 * len(records) / wall) if wall > 0 else None
    return out
