"""scripts/paired_difference.py: paired differences of evaluate records, bootstrapped by house."""

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "paired_difference.py"


def _run(folder: Path, values: dict[str, tuple[str, float, float]]) -> None:
    folder.mkdir(parents=True)
    lines = [json.dumps({"id": pid, "scene": scene, "variants": {"model": {"psnr": a}, "free": {"psnr": b}}})
             for pid, (scene, a, b) in values.items()]
    (folder / "pairs.jsonl").write_text("\n".join(lines) + "\n")


def _diff(*args) -> dict:
    out = subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_a_constant_gain_has_a_zero_width_interval_and_house_noise_widens_it(tmp_path):
    pairs = {f"p{i}": (f"house-{i % 4}", 10.0 + i % 4, 9.0 + i % 4) for i in range(16)}
    _run(tmp_path / "same", pairs)
    got = _diff(tmp_path / "same", "model", tmp_path / "same", "free")
    assert got["mean_difference"] == 1.0 and got["interval_95"] == [1.0, 1.0]
    assert got["pairs"] == 16 and got["houses"] == 4 and got["a_better_pairs"] == 16
    # One house gains 4 dB, the others nothing: the mean is 1, and the interval spans 0 to 4.
    noisy = {pid: (scene, b + (4.0 if scene == "house-0" else 0.0), b) for pid, (scene, _, b) in pairs.items()}
    _run(tmp_path / "noisy", noisy)
    got = _diff(tmp_path / "noisy", "model", tmp_path / "noisy", "free")
    lo, hi = got["interval_95"]
    assert got["mean_difference"] == 1.0 and lo < 0.5 and hi > 1.5


def test_goal_hits_are_paired_per_trial_over_the_goals_both_runs_scored(tmp_path):
    folder = tmp_path / "goals"
    folder.mkdir()
    rows = [  # pair 1: two trials, the model hits one more; pair 2: the free row lacks "tv", so one trial
        {"id": "p1", "scene": "h0", "variants": {"model": {"goal_hits_prob": {"bed": True, "tv": True}},
                                                  "free": {"goal_hits_prob": {"bed": True, "tv": False}}}},
        {"id": "p2", "scene": "h1", "variants": {"model": {"goal_hits_prob": {"bed": False, "tv": True}},
                                                  "free": {"goal_hits_prob": {"bed": False}}}},
    ]
    (folder / "pairs.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    got = _diff(folder, "model", folder, "free", "--metric", "goal_hits_prob")
    assert got["unit"] == "goal trials" and got["pairs"] == 3
    assert abs(got["mean_difference"] - 1 / 3) < 1e-4 and got["a_better_pairs"] == 1 and got["a_worse_pairs"] == 0


def test_tta_probe_files_are_read_and_runs_of_different_houses_pool(tmp_path):
    """A experiments/probes/tta_probe.py --out file holds the same per-pair records; "A+B" pools two record
    sets whose pair ids and house names repeat (each collect names its first house h0000)."""
    def probe(path: Path, gain: float) -> Path:
        rows = [{"id": f"h000{i}_e00", "scene": f"house-00000{i}",
                 "variants": {"new@1": {"psnr": 10.0 + gain}, "old@1": {"psnr": 10.0}}} for i in range(3)]
        path.write_text(json.dumps({"aggregates": {}, "pairs_records": rows}))
        return path

    a, b = probe(tmp_path / "a.json", 1.0), probe(tmp_path / "b.json", 3.0)
    assert _diff(a, "new@1", a, "old@1")["mean_difference"] == 1.0
    pooled = _diff(f"{a}+{b}", "new@1", f"{a}+{b}", "old@1")
    assert pooled["pairs"] == 6 and pooled["houses"] == 6 and pooled["mean_difference"] == 2.0
