"""Settings files: `--config file.toml` onto frozen config dataclasses (stdlib tomllib); comparing
the settings a run folder was written with against a resumed run's."""

from __future__ import annotations

import json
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


def flatten(d: dict, prefix: str = "") -> dict:
    """{"a.b": v} for {"a": {"b": v}}: nested settings as one level of dotted names."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def changed_settings(old: dict, new: dict, ignore: tuple[str, ...] = (), limit: int = 3,
                     legacy: dict | None = None) -> str:
    """The settings in which a run folder's record `old` differs from this run's `new`, e.g.
    "config.noise: missing there, 'per-pair' here", so that a refused resume says why (a user whose
    plmd gained a setting since the folder was written sees which). Top-level keys in `ignore` may
    differ. `legacy` maps a dotted setting added later to the value its absence means (what plmd
    did before the setting existed): a record without it resumes when this run asks for that
    value, and is refused, naming the setting, when it asks for another. Empty when nothing differs."""
    as_json = lambda d: json.loads(json.dumps({k: v for k, v in d.items() if k not in ignore}, default=str))
    a, b = flatten(as_json(old)), flatten(as_json(new))  # as written to disk: tuples are lists there
    for key, value in (legacy or {}).items():
        parent = key.rpartition(".")[0] + "."
        if key not in a and any(k.startswith(parent) for k in a):  # the block exists, written before the key
            a[key] = value

    def shown(d: dict, k: str, where: str) -> str:
        text = repr(d[k]) if k in d else "missing"
        return (text if len(text) <= 40 else text[:37] + "...") + f" {where}"

    keys = [k for k in dict.fromkeys([*a, *b]) if a.get(k, ...) != b.get(k, ...)]
    lines = [f"{k}: {shown(a, k, 'there')}, {shown(b, k, 'here')}" for k in keys[:limit]]
    return "; ".join(lines) + (f"; and {len(keys) - limit} more" if len(keys) > limit else "")
