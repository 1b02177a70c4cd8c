"""The research probes moved to experiments/probes/ still run from there, and the scripts that keep
results/ small (publish_results.sh, archive_experiment.py) do what they say.

One subprocess checks every probe, so torch is imported once: each Python probe answers --help as a
file run from its folder (its folder first on sys.path, as `python experiments/probes/X.py` puts
it), and every import it makes anywhere in its body (the sibling modules included, which several
import only after parsing their arguments) resolves from there. The shell probes start hours of
training, so they are parsed (bash -n) and every repository path they name must exist.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBES = ROOT / "experiments" / "probes"
PY_PROBES = ("blocked_split", "frontier_classifier", "goal_ceiling", "goal_head_probe", "mode_confusion", "oneshot_probe", "pick_rules",
             "room_head_probe", "tta_probe")
SH_PROBES = ("ablate_anneal_houses", "ablate_end_share", "ablate_finetune")

CHECK = r'''
import ast, contextlib, importlib, io, json, runpy, sys
from pathlib import Path
out = {}
for f in map(Path, sys.argv[1:]):
    sys.path.insert(0, str(f.parent))
    try:
        tree = ast.parse(f.read_text())
        missing = []
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                try:
                    mod = importlib.import_module(node.module)
                    for a in node.names:
                        if a.name != "*" and not hasattr(mod, a.name):
                            try:  # a submodule (from PIL import Image)
                                importlib.import_module(f"{node.module}.{a.name}")
                            except ImportError:
                                missing.append(f"{node.module}.{a.name}")
                except ImportError as e:
                    missing.append(f"{node.module} ({e})")
            elif isinstance(node, ast.Import):
                for a in node.names:
                    try:
                        importlib.import_module(a.name)
                    except ImportError as e:
                        missing.append(f"{a.name} ({e})")
        code, text = None, ""
        if "__main__" in f.read_text():
            sys.argv = [str(f), "--help"]
            buf = io.StringIO()
            try:
                with contextlib.redirect_stdout(buf):
                    runpy.run_path(str(f), run_name="__main__")
            except SystemExit as e:
                code = e.code
            text = buf.getvalue()
        out[f.stem] = {"missing": missing, "help_exit": code, "usage": "usage:" in text}
    finally:
        sys.path.remove(str(f.parent))
print(json.dumps(out))
'''


def test_every_python_probe_runs_from_experiments_probes():
    files = [PROBES / f"{name}.py" for name in PY_PROBES]
    assert all(f.is_file() for f in files), [str(f) for f in files if not f.is_file()]
    res = subprocess.run([sys.executable, "-c", CHECK, *map(str, files)], capture_output=True, text=True, cwd=ROOT,
                         timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    got = json.loads(res.stdout.strip().splitlines()[-1])
    for name in PY_PROBES:
        assert got[name]["missing"] == [], (name, got[name])
        if name != "oneshot_probe":  # a module the head probes import, not a command
            assert got[name]["help_exit"] == 0 and got[name]["usage"], (name, got[name])


def test_shell_probes_parse_and_name_paths_that_exist():
    for name in SH_PROBES:
        f = PROBES / f"{name}.sh"
        subprocess.run(["bash", "-n", str(f)], check=True)
        text = f.read_text()
        assert 'cd "$(dirname "$0")/../.."' in text  # runs from anywhere, paths relative to the root
        for path in set(re.findall(r"(?<![\w/.-])((?:experiments|scripts|benchmarks|checkpoints)/[\w./-]*\w)", text)):
            assert (ROOT / path).exists() or (ROOT / path).parent.exists(), (name, path)
        assert "benchmarks/mode_confusion" not in text and "scripts/ablate_" not in text


def test_no_probe_is_left_at_its_old_place():
    for name in PY_PROBES:
        assert not (ROOT / "benchmarks" / f"{name}.py").exists()
    for name in ("pick_rules.py", "blocked_split.py", *(f"{n}.sh" for n in SH_PROBES)):
        assert not (ROOT / "scripts" / name).exists()


def _evaluation(folder: Path, extra_variant: str = "plmd") -> None:
    folder.mkdir(parents=True)
    records = [{"id": f"p{i}", "scene": f"house-{i}", "variants": {extra_variant: {
        "psnr": 10.0 + i, "goal_hits_prob": {"bed": i % 2 == 0}, "goal_hits": {"bed": False}}}} for i in range(4)]
    doc = {"format": "plmd-evaluation", "format_version": 2,
           "aggregate": {extra_variant: {"psnr": 11.5, "pairs": 4, "goal_trials": 4, "goal_hit_rate_prob": 0.5}},
           "dataset": {"root": "data-x", "split": "val", "pairs": 4}, "config": {}, "records": records}
    (folder / "evaluation.json").write_text(json.dumps(doc))
    (folder / "pairs.jsonl").write_text("\n".join(json.dumps(r) for r in records) + "\n")
    (folder / "grid.png").write_bytes(b"\x89PNG not really")


def test_archive_experiment_keeps_the_aggregate_and_drops_the_per_pair_lists(tmp_path):
    _evaluation(tmp_path / "runs" / "eval-x")
    probe = tmp_path / "runs" / "probe"
    probe.mkdir()
    (probe / "out.json").write_text(json.dumps({"aggregates": {"a@1": {"psnr": 1.0}}, "pairs_records": [{"id": 1}] * 50}))
    script = ROOT / "scripts" / "archive_experiment.py"
    for src in ("eval-x", "probe"):
        subprocess.run([sys.executable, str(script), str(tmp_path / "runs" / src), str(tmp_path / "experiments" / src)],
                       check=True, capture_output=True, text=True, cwd=tmp_path)
    ev = json.loads((tmp_path / "experiments/eval-x/evaluation.json").read_text())
    assert "records" not in ev and ev["archived"]["dropped"] == ["records"] and ev["archived"]["records"] == 4
    assert ev["aggregate"]["plmd"]["psnr"] == 11.5
    assert ev["aggregate"]["plmd"]["goal_hits_by_category"]["bed"]["trials"] == 4  # folded in before the drop
    assert not (tmp_path / "experiments/eval-x/pairs.jsonl").exists()
    assert (tmp_path / "experiments/eval-x/grid.png").read_bytes() == b"\x89PNG not really"
    pr = json.loads((tmp_path / "experiments/probe/out.json").read_text())
    assert "pairs_records" not in pr and pr["aggregates"] == {"a@1": {"psnr": 1.0}} and pr["archived"]["records"] == 50


def test_publish_results_copies_only_the_records_the_tables_read(tmp_path):
    runs = tmp_path / "runs"
    for name in ("eval-default", "eval-oracles", "eval-some-experiment"):
        _evaluation(runs / name)
    (runs / "nav" / "on-fbe").mkdir(parents=True)
    (runs / "nav" / "on-fbe" / "run.json").write_text("{}")
    (runs / "nav" / "on-fbe" / "episodes.jsonl").write_text("")
    (runs / "bench-complete").mkdir()
    (runs / "bench-complete" / "benchmark.json").write_text("{}")
    subprocess.run(["bash", str(ROOT / "scripts" / "publish_results.sh"), str(runs), str(tmp_path / "results")],
                   check=True, capture_output=True, text=True, env={**os.environ, "PYTHON": sys.executable})
    got = sorted(p.relative_to(tmp_path / "results").as_posix() for p in (tmp_path / "results").rglob("*") if p.is_file())
    assert got == ["bench-complete/benchmark.json", "eval-default/evaluation.json", "eval-default/grid.png",
                   "eval-oracles/evaluation.json", "eval-oracles/grid.png", "nav/on-fbe/episodes.jsonl", "nav/on-fbe/run.json"]
    # the tables read the aggregates: the per-pair list stays behind, its goal hits folded in
    doc = json.loads((tmp_path / "results" / "eval-default" / "evaluation.json").read_text())
    assert "records" not in doc and doc["archived"]["records"] == 4
    assert doc["aggregate"]["plmd"]["goal_hits_by_category"]
