"""Shared test fixtures: small deterministic maps and a CLI runner."""

from __future__ import annotations

import subprocess
import sys
from typing import NamedTuple

import numpy as np
import pytest

from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN


def house_like_labels(h: int = 96, w: int = 128, n: int = 15, seed: int = 0) -> np.ndarray:
    """A label grid that looks like a partially explored floor plan: rooms, 3-cell walls,
    door gaps, furniture blobs and an unknown region."""
    rng = np.random.default_rng(seed)
    labels = np.full((h, w), FREE, dtype=np.int16)
    labels[:3, :] = labels[-3:, :] = labels[:, :3] = labels[:, -3:] = OBSTACLE
    for c in rng.choice(np.arange(20, w - 20), size=2, replace=False):
        labels[:, c : c + 3] = OBSTACLE
        door = rng.integers(10, h - 25)
        labels[door : door + 16, c : c + 3] = FREE
    for _ in range(8):
        r, c = rng.integers(5, h - 15), rng.integers(5, w - 15)
        labels[r : r + rng.integers(6, 12), c : c + rng.integers(6, 12)] = CATEGORY_BASE + rng.integers(0, n)
    labels[h // 2 :, w // 2 :] = UNKNOWN
    return labels


@pytest.fixture
def house_labels() -> np.ndarray:
    return house_like_labels()


def run_cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    """Run `python -m plmd_cli ARGS` as a user would; returns the completed process."""
    return subprocess.run(
        [sys.executable, "-m", "plmd_cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


class CliResult(NamedTuple):
    code: int
    out: str
    err: str


@pytest.fixture
def cli(capsys):
    """In-process `plmd ARGS` -> CliResult(code, out, err); fails the test on any traceback.

    Faster than run_cli's subprocess, which stays for what only a real process shows (the
    console script, exit codes at the OS level)."""
    from plmd_cli.cli.app import main

    def run(*args) -> CliResult:
        capsys.readouterr()  # drop what the test printed before
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else int(e.code is not None)
        out, err = capsys.readouterr()
        assert "Traceback" not in out + err, err
        return CliResult(code, out, err)

    return run
