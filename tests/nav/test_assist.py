"""The PLMD assist with a real (tiny, just trained) checkpoint: its schedule, its candidates, the
ablations, its provenance, and nav/ importing without torch."""

import math
import subprocess
import sys

import pytest

from plmd_cli.nav.config import AssistConfig, NavConfig
from plmd_cli.nav.episode import run_episode
from tests.nav.worlds import episode, room_scene


@pytest.fixture(scope="module")
def split_room():
    return room_scene(width=6.0, depth=4.0, objects=(("chair", 5.0, 3.2),), split_at=3.0, door=(0.2, 1.4))


def _due(cfg, steps):
    return [t for t in range(1, steps + 1) if cfg.due(t)]


def test_the_assist_runs_its_schedule(tiny_checkpoint, split_room):
    from plmd_cli.nav import assist

    cfg = AssistConfig(checkpoint=str(tiny_checkpoint), goal="candidate", belief="chain", diffuse=(3, 4), steps=4)
    rec = run_episode(episode(starts=((1.0, 3.0, math.pi),)), NavConfig(semantics="gt", max_steps=30), cfg, scene=split_room)
    due = _due(cfg, rec["steps"])
    assert due[:2] == [3, 7]
    assert rec["plmd"] and rec["plmd_calls"] >= 1 and rec["plmd_calls"] + rec["plmd_skipped"] == len(due)
    assert rec["plmd_s"] > 0 and rec["plmd_s"] < rec["wall_s"]
    assert len(assist._COMPLETERS) == 1  # loaded once per process, whatever the number of calls


def test_soft_probabilities_still_give_a_goal_candidate(tiny_categorical_checkpoint, split_room):
    """A categorical head's goal probability is nowhere near 1; candidates come from where it is
    likely relative to the rest of the map (a fixed 0.5 threshold once kept nothing)."""
    for clustering in (True, False):
        cfg = AssistConfig(checkpoint=str(tiny_categorical_checkpoint), goal="candidate", belief="chain", diffuse=(2, 5), steps=3, clustering=clustering)
        rec = run_episode(episode(starts=((1.0, 3.0, math.pi),)), NavConfig(semantics="gt", max_steps=12), cfg,
                          scene=split_room)
        assert rec["plmd_calls"] >= 1 and rec["plmd_candidates"] >= 1, (clustering, rec)


@pytest.mark.parametrize("options", [dict(clustering=False), dict(image_replacement=True), dict(weights=(0.0, 1.0, 0.0))])
def test_the_ablations_run(tiny_checkpoint, split_room, options):
    cfg = AssistConfig(checkpoint=str(tiny_checkpoint), goal="candidate", belief="chain", diffuse=(2, 5), steps=3, **options)
    rec = run_episode(episode(starts=((1.0, 3.0, math.pi),)), NavConfig(semantics="gt", max_steps=12), cfg, scene=split_room)
    assert rec["plmd_calls"] >= 1


def test_mron_robots_each_run_their_own_assist(tiny_checkpoint):
    scene = room_scene(width=8.0, depth=3.0, objects=(("chair", 7.3, 1.5),))
    cfg = AssistConfig(checkpoint=str(tiny_checkpoint), goal="candidate", belief="chain", diffuse=(1, 100), steps=2)
    rec = run_episode(episode(task="mron", starts=((0.5, 1.5, math.pi), (0.8, 1.0, math.pi))),
                      NavConfig(task="mron", strategy="fbe", semantics="gt", max_steps=3), cfg, scene=scene)
    assert rec["plmd_calls"] + rec["plmd_skipped"] == 2  # one scheduled call (t = 1) per robot


def test_run_json_names_the_checkpoint_and_its_weights(tiny_checkpoint, tmp_path):
    import json

    from plmd_cli.nav.episodes import save_episodes
    from plmd_cli.nav.runner import RunSpec, run_document

    path = save_episodes(tmp_path / "e.json.gz", [episode()], "on")
    cfg = AssistConfig(checkpoint=str(tiny_checkpoint), goal="candidate", belief="chain")
    doc = run_document(RunSpec(out=str(tmp_path / "r"), config=NavConfig(), assist=cfg), path, "x", 1)
    sha = json.loads((tiny_checkpoint / "config.json").read_text())["files"]["model.safetensors"]
    assert doc["plmd"]["checkpoint_sha256"] == sha and doc["plmd"]["diffuse"] == [100, 50] and doc["plmd"]["steps"] == 10  # the checkpoint's T: it names no default steps
    assert doc["plmd"]["clustering"] is True and doc["plmd"]["weights"] == [0.5, 0.4, 0.1] and doc["device"] == "cpu"


def test_nav_imports_without_torch():
    code = ("import sys; import plmd_cli.nav.runner, plmd_cli.nav.episode, plmd_cli.nav.assist, "
            "plmd_cli.nav.strategies, plmd_cli.nav.video; assert 'torch' not in sys.modules, 'torch was imported'")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
