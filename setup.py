"""Puts the shipped data into the wheel: everything else about the package is in pyproject.toml.

The palettes (`palettes/*.json`) and the shipped checkpoints (`checkpoints/<name>/`) stay at the
top of the repository; a wheel gets a copy of them under `plmd_cli/_data/`, where
plmd_cli/core/resources.py looks for them. An editable install copies nothing: it reads them in the
checkout. MANIFEST.in puts the same files into the sdist, so a wheel built from the sdist has them.
"""

from __future__ import annotations

import glob
import os

from setuptools import setup
from setuptools.command.build_py import build_py

# What a wheel carries, relative to the project root (MANIFEST.in lists the same patterns).
# Only the files a checkpoint is made of and its card: a train_state.pt left by a resumed run stays out.
DATA_PATTERNS = (
    "palettes/*.json",
    "checkpoints/*/config.json",
    "checkpoints/*/model.safetensors",
    "checkpoints/*/*.md",  # MODEL_CARD.md and the HISTORY.md it links to
)
DATA_PACKAGE_DIR = os.path.join("plmd_cli", "_data")


def data_files(root: str = ".") -> list[str]:
    """The data files (paths relative to `root`) that go into plmd_cli/_data/, sorted."""
    found = set()
    for pattern in DATA_PATTERNS:
        found.update(os.path.relpath(p, root) for p in glob.glob(os.path.join(root, pattern)) if os.path.isfile(p))
    return sorted(found)


class build_py_with_data(build_py):
    """build_py that also copies the shipped data into the built package (not in editable mode)."""

    def _data_targets(self) -> list[tuple[str, str]]:
        if self.editable_mode:
            return []
        return [(src, os.path.join(self.build_lib, DATA_PACKAGE_DIR, src)) for src in data_files()]

    def run(self) -> None:
        super().run()
        for src, target in self._data_targets():
            self.mkpath(os.path.dirname(target))
            self.copy_file(src, target, preserve_mode=False)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        return [*super().get_outputs(include_bytecode), *(t for _, t in self._data_targets())]


if __name__ == "__main__":  # setuptools' build backend runs this file as __main__; tests import data_files
    setup(cmdclass={"build_py": build_py_with_data})
