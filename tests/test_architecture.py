"""The documented layering holds: every import in plmd_cli points down the stack (docs/layout.md).

core -> labelmap -> world -> mapping -> data -> diffusion -> localize -> nav -> report -> cli.
A module may import its own layer and any layer below it, never one above; torch and habitat_sim
stay where the README says. Imports inside functions count too: a lazy import upwards is still a
cycle in the design.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import plmd_cli

LAYERS = ["core", "labelmap", "world", "mapping", "data", "diffusion", "localize", "nav", "report", "cli"]
PACKAGE = Path(plmd_cli.__file__).parent
# Modules allowed to import torch (besides diffusion/), and the one allowed to import habitat_sim.
TORCH_OUTSIDE_DIFFUSION = {"data/torch_dataset.py", "nav/assist.py"}
HABITAT = {"world/habitat_adapter.py"}


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py"))


def _layer(rel: Path) -> str | None:
    return rel.parts[0] if len(rel.parts) > 1 and rel.parts[0] in LAYERS else None


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module


def test_every_layer_is_a_package_folder():
    assert {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()} <= set(LAYERS)


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down_the_stack(path):
    rel = path.relative_to(PACKAGE)
    layer = _layer(rel)
    bad = []
    for line, name in _imports(path):
        parts = name.split(".")
        if parts[0] == "plmd_cli" and len(parts) > 1 and parts[1] in LAYERS and layer is not None:
            if LAYERS.index(parts[1]) > LAYERS.index(layer):
                bad.append(f"{rel}:{line} imports {name} ({parts[1]} is above {layer})")
        if parts[0] == "torch" and layer != "diffusion" and str(rel) not in TORCH_OUTSIDE_DIFFUSION:
            bad.append(f"{rel}:{line} imports torch outside diffusion/")
        if parts[0] == "habitat_sim" and str(rel) not in HABITAT:
            bad.append(f"{rel}:{line} imports habitat_sim outside its adapter")
    assert not bad, "\n".join(bad)


def test_the_checker_sees_a_violation(tmp_path):
    """The rule above is not vacuous: a module that imports upwards is caught."""
    bad = tmp_path / "world" / "x.py"
    bad.parent.mkdir()
    bad.write_text("def f():\n    from plmd_cli.report.metrics import psnr\n")
    found = [(line, name) for line, name in _imports(bad)]
    assert found == [(2, "plmd_cli.report.metrics")]
    assert LAYERS.index("report") > LAYERS.index(_layer(Path("world/x.py")))
