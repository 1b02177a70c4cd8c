"""Where plmd finds its palettes and the default checkpoint (plmd_cli/core/resources.py), and that
the packaging configuration ships them (issue 32: a wheel installed outside the clone).

The wheel itself is built and run by scripts/wheel_smoke.sh (CI runs it after make test); these
checks are the fast part: the lookup order, and that setup.py / MANIFEST.in name the files.
"""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import pytest

import plmd_cli
from plmd_cli.core import resources
from plmd_cli.core.errors import PlmdError
from plmd_cli.diffusion.config import DEFAULT_CHECKPOINT, default_checkpoint_dir
from plmd_cli.labelmap import list_palettes, load_palette

REPO = Path(__file__).resolve().parents[1]
SHIPPED_CHECKPOINTS = (DEFAULT_CHECKPOINT, "oneshot-deep-h420")
CHECKPOINT_FILES = ("config.json", "model.safetensors", "MODEL_CARD.md")


@pytest.fixture
def clean_env(monkeypatch, tmp_path):
    """No PLMD_* overrides, and a working directory outside the repository."""
    monkeypatch.delenv(resources.CHECKPOINT_ENV, raising=False)
    monkeypatch.delenv(resources.PALETTE_ENV, raising=False)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return work


@pytest.fixture
def wheel_layout(monkeypatch, tmp_path):
    """plmd as a wheel installs it: site-packages/plmd_cli/_data/{palettes,checkpoints}, no checkout."""
    pkg = tmp_path / "site-packages" / "plmd_cli"
    data = pkg / "_data"
    (data / "checkpoints" / DEFAULT_CHECKPOINT).mkdir(parents=True)
    (data / "palettes").mkdir()
    for p in (REPO / "palettes").glob("*.json"):
        (data / "palettes" / p.name).write_bytes(p.read_bytes())
    (pkg.parent / "checkpoints").mkdir()  # what another distribution may leave in site-packages: never used
    monkeypatch.setattr(resources, "_PACKAGE", pkg)
    monkeypatch.setattr(resources, "PACKAGE_DATA", data)
    return data


@pytest.fixture
def nothing_installed(monkeypatch, tmp_path):
    """A wheel built without its data: neither plmd_cli/_data nor a checkout beside the package."""
    pkg = tmp_path / "site-packages" / "plmd_cli"
    pkg.mkdir(parents=True)
    monkeypatch.setattr(resources, "_PACKAGE", pkg)
    monkeypatch.setattr(resources, "PACKAGE_DATA", pkg / "_data")


# ---- checkpoint ------------------------------------------------------------------------------------


def test_env_var_wins_over_the_working_directory_and_the_installed_copy(clean_env, monkeypatch, tmp_path):
    (clean_env / "checkpoints" / DEFAULT_CHECKPOINT).mkdir(parents=True)
    monkeypatch.setenv(resources.CHECKPOINT_ENV, str(tmp_path / "mine"))
    assert default_checkpoint_dir() == tmp_path / "mine"  # as given, even before it exists


def test_working_directory_checkpoints_come_next(clean_env, wheel_layout):
    local = clean_env / "checkpoints" / DEFAULT_CHECKPOINT
    local.mkdir(parents=True)
    assert default_checkpoint_dir() == local


def test_the_installed_copy_comes_last(clean_env, wheel_layout):
    (clean_env / "checkpoints" / "another-model").mkdir(parents=True)  # not the default: not used
    assert default_checkpoint_dir() == wheel_layout / "checkpoints" / DEFAULT_CHECKPOINT


def test_in_the_clone_the_installed_copy_is_the_repository_checkpoint(clean_env):
    # An editable install (make test) and a clone have no plmd_cli/_data: the checkout's own folder.
    assert not resources.PACKAGE_DATA.exists() or resources.PACKAGE_DATA.parent != REPO / "plmd_cli"
    assert default_checkpoint_dir() == REPO / "checkpoints" / DEFAULT_CHECKPOINT
    assert (default_checkpoint_dir() / "config.json").is_file()


def test_no_checkpoint_anywhere_is_one_error_naming_the_places(clean_env, nothing_installed):
    with pytest.raises(PlmdError) as e:
        default_checkpoint_dir()
    msg = str(e.value)
    assert resources.CHECKPOINT_ENV in msg and str(clean_env / "checkpoints" / DEFAULT_CHECKPOINT) in msg
    assert "_data/checkpoints" in msg and "--checkpoint" in msg


def test_cli_without_any_checkpoint_exits_1_with_one_line(clean_env, nothing_installed, cli):
    code, out, err = cli("complete", "partial.png", "--out", "pred.png")
    assert code == 1 and out == ""
    assert len(err.strip().splitlines()) == 1 and "no checkpoint found" in err
    code, _, err = cli("navigate", "--plmd", "--num-episodes", "1")
    assert code == 1 and "no checkpoint found" in err


def test_report_still_builds_without_a_checkpoint(clean_env, nothing_installed, cli):
    code, out, err = cli("report", "main", "--runs", str(clean_env), "--format", "markdown")
    assert code == 0 and "Table 1" in out
    assert "default checkpoint" in err and "missing" in err


# ---- palettes --------------------------------------------------------------------------------------


def test_palette_list_works_outside_the_repository(clean_env, cli):
    code, out, _ = cli("palette", "list", "--json")
    assert code == 0
    rows = json.loads(out)["palettes"]
    assert {"plmd", "semexp", "mpcat40"} <= {r["name"] for r in rows}
    assert all(Path(r["file"]).parent == REPO / "palettes" for r in rows)


def test_palette_list_from_the_installed_copy(clean_env, wheel_layout):
    assert {"plmd", "semexp", "mpcat40"} <= set(list_palettes())
    assert Path(load_palette("semexp").source).parent == wheel_layout / "palettes"


def _write_palette(folder: Path, description: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    doc = json.loads((REPO / "palettes" / "plmd.json").read_text())
    (folder / "plmd.json").write_text(json.dumps({**doc, "description": description}))


def test_palette_order_env_then_working_directory_then_installed(clean_env, monkeypatch, tmp_path):
    assert load_palette("plmd").description != "cwd"
    _write_palette(clean_env / "palettes", "cwd")
    assert load_palette("plmd").description == "cwd"  # not an older lookup's cached answer
    _write_palette(tmp_path / "env", "env")
    monkeypatch.setenv(resources.PALETTE_ENV, str(tmp_path / "env"))
    assert load_palette("plmd").description == "env"
    assert resources.palette_dirs() == [tmp_path / "env", clean_env / "palettes", REPO / "palettes"]
    # an explicit file beats every folder
    assert load_palette(str(REPO / "palettes" / "plmd.json")).description not in ("cwd", "env")


def test_palette_folders_are_not_repeated_in_the_clone(monkeypatch):
    monkeypatch.delenv(resources.PALETTE_ENV, raising=False)
    monkeypatch.chdir(REPO)
    assert resources.palette_dirs() == [REPO / "palettes"]


# ---- packaging -------------------------------------------------------------------------------------


def _shipped_files() -> list[str]:
    files = [f"palettes/{p.name}" for p in (REPO / "palettes").glob("*.json")]
    files += [f"checkpoints/{c}/{f}" for c in SHIPPED_CHECKPOINTS for f in CHECKPOINT_FILES]
    return sorted(files)


def test_setup_py_copies_the_palettes_and_checkpoints_into_the_wheel_data_folder():
    setup = runpy.run_path(str(REPO / "setup.py"), run_name="plmd_setup")  # not __main__: setup() is not run
    assert {"palettes/plmd.json", "palettes/semexp.json", "palettes/mpcat40.json"} <= set(_shipped_files())
    assert set(_shipped_files()) <= set(setup["data_files"](str(REPO)))
    # where setup.py puts them is where resources looks for them
    assert Path(setup["DATA_PACKAGE_DIR"]) == resources.PACKAGE_DATA.relative_to(Path(plmd_cli.__file__).resolve().parents[1])


def test_manifest_puts_the_same_files_into_the_sdist(monkeypatch):
    from setuptools.command.egg_info import FileList

    monkeypatch.chdir(REPO)
    files = FileList()
    for line in (REPO / "MANIFEST.in").read_text().splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            files.process_template_line(line)
    assert set(_shipped_files()) <= set(files.files)
    assert "setup.py" in files.files
