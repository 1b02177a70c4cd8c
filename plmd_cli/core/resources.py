"""Where plmd finds the data files it ships: palettes and the default checkpoint.

The files live at the top of the repository (`palettes/*.json`, `checkpoints/<name>/`). A wheel
carries a copy of them inside the package, under `plmd_cli/_data/` (setup.py copies them there
when it builds the wheel); an editable install (`pip install -e .`, what `make test` does) and a
plain clone read them where they are. Every lookup goes through this module, in this order:

Checkpoint (the model `plmd complete`, `plmd navigate --plmd` and `plmd report` use):
  1. `--checkpoint DIR`, where the command has that option;
  2. `$PLMD_CHECKPOINT`, when it is set (used as given: a wrong path is an error, not skipped);
  3. `./checkpoints/plmd-deep-h420` in the current working directory, when that folder exists;
  4. the copy installed with plmd (`plmd_cli/_data/checkpoints/plmd-deep-h420` in a wheel, the
     clone's `checkpoints/plmd-deep-h420` in an editable install).
  If none of these exists the command stops with one sentence naming the places it tried.

Palette (`--palette NAME`, and the palette a dataset or checkpoint recorded):
  1. a path to a palette JSON file (an argument that ends in .json or names a file);
  2. `NAME.json` in `$PLMD_PALETTE_DIR`, when it is set;
  3. `NAME.json` in `./palettes/` in the current working directory;
  4. the palettes installed with plmd (`plmd_cli/_data/palettes/`, or the clone's `palettes/`).
  `plmd palette list` lists the names found in 2-4. A palette recorded by a dataset or
  checkpoint is checked against its sha256 wherever it is found, so a changed copy in an earlier
  place fails loudly instead of silently changing colours.

This module is in `core` (no domain knowledge): callers pass the checkpoint name.
"""

from __future__ import annotations

import os
from pathlib import Path

from plmd_cli.core.errors import PlmdError

CHECKPOINT_ENV = "PLMD_CHECKPOINT"
PALETTE_ENV = "PLMD_PALETTE_DIR"
CHECKPOINTS, PALETTES = "checkpoints", "palettes"

_PACKAGE = Path(__file__).resolve().parents[1]  # .../plmd_cli
PACKAGE_DATA = _PACKAGE / "_data"  # what a wheel carries (setup.py writes it; never in the repository)


def installed_root() -> Path | None:
    """The folder holding the installed `palettes/` and `checkpoints/`: `plmd_cli/_data` in a
    wheel, else the source checkout that holds this plmd_cli (editable install or clone); None if
    neither (a wheel built without its data)."""
    if PACKAGE_DATA.is_dir():
        return PACKAGE_DATA
    checkout = _PACKAGE.parent
    # Beside an installed package the parent is site-packages: only a project checkout counts.
    if (checkout / "pyproject.toml").is_file() and (checkout / PALETTES).is_dir():
        return checkout
    return None


def installed_dir(kind: str) -> Path | None:
    """The installed `palettes` or `checkpoints` folder, None when there is none."""
    root = installed_root()
    return root / kind if root is not None and (root / kind).is_dir() else None


def default_checkpoint(name: str) -> Path:
    """The checkpoint folder to use when no --checkpoint is given (steps 2-4 of the order above).

    Raises PlmdError naming every place tried when none exists."""
    env = os.environ.get(CHECKPOINT_ENV)
    if env:
        return Path(env)
    local = Path.cwd() / CHECKPOINTS / name
    if local.is_dir():
        return local
    installed = installed_dir(CHECKPOINTS)
    if installed is not None and (installed / name).is_dir():
        return installed / name
    shipped = (installed_root() or PACKAGE_DATA) / CHECKPOINTS / name
    raise PlmdError(
        f"no checkpoint found: none was named, ${CHECKPOINT_ENV} is not set, {local} does not exist and "
        f"plmd was installed without its copy ({shipped}); name a checkpoint folder (--checkpoint) or set {CHECKPOINT_ENV}."
    )


def palette_dirs() -> list[Path]:
    """The folders searched for `NAME.json`, first match wins (steps 2-4 of the order above);
    absolute, without repeats, existing or not."""
    dirs = []
    if env := os.environ.get(PALETTE_ENV):
        dirs.append(Path(env).absolute())
    dirs.append(Path.cwd() / PALETTES)
    if (installed := installed_dir(PALETTES)) is not None:
        dirs.append(installed)
    out: list[Path] = []
    seen: set[Path] = set()
    for d in dirs:
        key = d.resolve()
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out
