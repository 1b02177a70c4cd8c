"""Archive an experiment's record in experiments/, its aggregates kept and its per-pair lists dropped.

    .venv/bin/python scripts/archive_experiment.py runs/eval-views8 experiments/eval-views8
    .venv/bin/python scripts/archive_experiment.py experiments/tta-probe experiments/tta-probe --from-git experiments/tta-probe

results/ holds only the records the README's tables read (scripts/publish_results.sh, which
copies its evaluations through this script too: the tables read their aggregates); a record of an
experiment goes to experiments/<name>/ through this script instead, so that the folder stays
small. Every file of SOURCE is copied except:

- evaluation.json: the per-pair "records" list is dropped, after the per-category goal hits it
  holds are folded into the aggregate (so `plmd report quality|goals --runs experiments/<name>`
  still prints every row), and an "archived" block says what was dropped and where it was;
- a benchmarks / probe JSON with a "pairs_records" list (tta_probe.py --out): that list is dropped;
- pairs.jsonl and anything under pairs/ or cache/ (evaluate's per-pair working files).

`--from-git PATH` names where the full record is kept in git history (the last commit that holds
it is written into the "archived" block); without it the block says the full record was not kept.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

SKIP_FILES = {"pairs.jsonl"}
SKIP_DIRS = {"pairs", "cache"}


def _last_commit(path: str) -> str | None:
    try:
        out = subprocess.run(["git", "log", "-1", "--format=%H", "--", path], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip() or None


def _where(from_git: str | None, name: str) -> dict:
    if not from_git:
        return {"full_record": None, "note": f"{name}'s per-pair lists were not kept"}
    commit = _last_commit(from_git)
    full = f"{from_git}/{name}"
    return {"full_record": full, "commit": commit,
            "note": f"git show {commit or '<commit>'}:{full} gives the full file"}


def strip_evaluation(doc: dict, where: dict) -> dict:
    from plmd_cli.report.metrics import goal_hits_by_category  # numpy only

    records = doc.get("records")
    if isinstance(records, list) and isinstance(doc.get("aggregate"), dict):
        for variant, agg in doc["aggregate"].items():
            if isinstance(agg, dict) and "goal_hits_by_category" not in agg:
                rows = [r["variants"][variant] for r in records
                        if isinstance(r, dict) and isinstance((r.get("variants") or {}).get(variant), dict)]
                if rows:
                    agg["goal_hits_by_category"] = goal_hits_by_category(rows)
    out = {k: v for k, v in doc.items() if k != "records"}
    if records is not None:
        out["archived"] = {"dropped": ["records"], "records": len(records) if isinstance(records, list) else None, **where}
    return out


def strip_probe(doc: dict, where: dict) -> dict:
    out = {k: v for k, v in doc.items() if k != "pairs_records"}
    if "pairs_records" in doc:
        out["archived"] = {"dropped": ["pairs_records"], "records": len(doc["pairs_records"]), **where}
    return out


def archive(src: Path, dst: Path, from_git: str | None = None, only: list[str] | None = None) -> list[tuple[str, int, int]]:
    """Copy src into dst as described above (`only`: just the files of these names); returns
    (file, bytes before, bytes after)."""
    if not src.is_dir():
        raise SystemExit(f"{src} is not a folder")
    done = []
    for f in sorted(p for p in src.rglob("*") if p.is_file()):
        rel = f.relative_to(src)
        if f.name in SKIP_FILES or SKIP_DIRS & set(rel.parts[:-1]) or (only and f.name not in only):
            continue
        target = dst / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        before = f.stat().st_size
        doc = None
        if f.suffix == ".json":
            try:
                doc = json.loads(f.read_text(encoding="utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError):
                doc = None
        folder = from_git if rel.parent == Path(".") else f"{from_git}/{rel.parent.as_posix()}"
        where = _where(folder if from_git else None, f.name)
        if isinstance(doc, dict) and "records" in doc and doc.get("format") == "plmd-evaluation":
            target.write_text(json.dumps(strip_evaluation(doc, where), indent=1) + "\n", encoding="utf-8")
        elif isinstance(doc, dict) and "pairs_records" in doc:
            target.write_text(json.dumps(strip_probe(doc, where), indent=1) + "\n", encoding="utf-8")
        else:
            shutil.copyfile(f, target)
        done.append((rel.as_posix(), before, target.stat().st_size))
    return done


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path, help="a record folder (runs/eval-x, a probe's output folder)")
    ap.add_argument("dest", type=Path, help="experiments/<name>")
    ap.add_argument("--from-git", default=None, help="the path whose git history keeps the full record")
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME", help="copy only the files of these names")
    args = ap.parse_args(argv)
    done = archive(args.source, args.dest, args.from_git, args.only)
    print(json.dumps({"dest": str(args.dest), "files": [{"file": f, "bytes": a, "kept": b} for f, a, b in done],
                      "bytes": sum(a for _, a, _ in done), "kept": sum(b for _, _, b in done)}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
