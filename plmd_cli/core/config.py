"""Settings files: `--config file.toml` onto frozen config dataclasses (stdlib tomllib)."""

from __future__ import annotations

import tomllib
from pathlib import Path

from plmd_cli.core.errors import PlmdError


def defaults_of(*classes) -> dict:
    """{field name: default} over dataclasses (later classes win); for CLI option defaults."""
    from dataclasses import MISSING, fields

    out = {}
    for cls in classes:
        for f in fields(cls):
            if f.default is not MISSING:
                out[f.name] = f.default
            elif f.default_factory is not MISSING:
                out[f.name] = f.default_factory()
    return out


def _type_ok(value, default) -> bool:
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, str):
        return isinstance(value, str)
    if isinstance(default, tuple):
        return isinstance(value, list)
    return True  # None defaults and nested settings: the config class validates them


def read_toml_settings(path: Path, table: str, defaults: dict) -> dict:
    """Settings from a TOML file (its top level or a `[table]`), checked by name and type against
    `defaults` ({name: default value}); one PlmdError sentence for each kind of mistake."""
    try:
        doc = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise PlmdError(f"--config {path} does not exist.") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise PlmdError(f"--config {path} is not valid TOML ({e}).") from None
    doc = doc.get(table, doc)
    unknown = sorted(set(doc) - set(defaults))
    if unknown:
        raise PlmdError(f"--config {path}: unknown setting(s) {', '.join(unknown)}; use the names of `plmd {table} --help` "
                        "with _ for -.")
    for key, value in doc.items():
        if not _type_ok(value, defaults[key]):
            raise PlmdError(f"--config {path}: '{key}' must be a {type(defaults[key]).__name__}, got {value!r}.")
    return dict(doc)
