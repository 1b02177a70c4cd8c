"""Golden renderings: every table of `plmd report` in every format, from the fixture records.

The fixture (tests/report/fixture_runs.py) holds filled, missing, partial and marked cells, a
mixed-checkpoint case, a corrupt and a foreign record, so the goldens show all of them. After an
intended change of the layout, regenerate with:

    PLMD_UPDATE_GOLDEN=1 OMP_NUM_THREADS=1 .venv/bin/python -m pytest tests/report/test_report_golden.py
and review the diff of tests/report/golden/.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from plmd_cli.report.build import ReportConfig, build_report
from plmd_cli.report.render import FORMATS, render
from plmd_cli.report.tables import TABLES
from tests.report.fixture_runs import build_runs

GOLDEN = Path(__file__).parent / "golden"
EXT = {"rich": "txt", "markdown": "md", "latex": "tex", "csv": "csv", "json": "json"}
UPDATE = os.environ.get("PLMD_UPDATE_GOLDEN") == "1"


@pytest.fixture(scope="module")
def fixture_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    build_runs(root)
    return root


def render_table(name: str, fmt: str) -> str:
    """Rendered from the current folder, where the fixture's records name their checkpoints."""
    report = build_report(name, ReportConfig(runs="runs", checkpoint="ckpt/plmd"))
    return render(report.tables, fmt, report.records.warnings, report.notes, width=160)


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("name", list(TABLES))
def test_golden(fixture_root, monkeypatch, name, fmt):
    monkeypatch.chdir(fixture_root)
    text = render_table(name, fmt)
    path = GOLDEN / f"{name}.{EXT[fmt]}"
    if UPDATE:
        path.parent.mkdir(exist_ok=True)
        path.write_text(text)
    assert path.exists(), f"no golden {path}; run with PLMD_UPDATE_GOLDEN=1 and review it"
    assert text == path.read_text(), f"{path} differs; if the change is intended, regenerate (see the module docstring)"
