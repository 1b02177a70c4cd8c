"""Mixed-provenance warnings: the cells of one table should be comparable.

A table compares its rows; that comparison is only fair when the cells were measured on the same
scene set and episodes, with the same checkpoint for the same model, and (for times) on the same
machine. Each check names the values it found and a cell of each, so the reader can find the run.
"""

from __future__ import annotations

from plmd_cli.report.cells import Table


def _short(value: str | None) -> str:
    if value is None:
        return "unrecorded"
    return value[:12] if len(value) == 64 and all(c in "0123456789abcdef" for c in value) else value


def _describe(groups: dict) -> str:
    return "; ".join(f"{_short(v)} ({len(names)} cell{'s' if len(names) > 1 else ''}, e.g. '{names[0]}')"
                     for v, names in groups.items())


def _split(items, key) -> dict:
    out: dict = {}
    for name, src in items:
        out.setdefault(key(src), []).append(name)
    return out


def provenance_warnings(table: Table, default_model: str | None = None, default_sha: str | None = None) -> list[str]:
    """Warnings for `table`; `default_model` / `default_sha`: the pinned default checkpoint's
    ModelSpec label and weights hash (cells of that model should come from it)."""
    items = [(table.cell_name(r, c), c, cell.source) for r, c, cell in table.cells() if cell.source is not None]
    nav = [(n, s) for n, _, s in items if s.kind == "nav"]
    evals = [(n, s) for n, _, s in items if s.kind == "eval"]
    out = []
    if not table.scene_set_columns:
        groups = _split(nav, lambda s: s.scene_set)
        if len(groups) > 1:
            out.append(f"{table.name}: navigation cells come from {len(groups)} scene sets: {_describe(groups)}.")
    for task in sorted({s.task for _, s in nav if s.task}):
        # Within one scene set the rows of a task should share one episodes file (across scene
        # sets they cannot, and the scene-set check above speaks for that).
        scoped = [(n, s) for n, s in nav if s.task == task]
        for scene_set in sorted({s.scene_set for _, s in scoped}, key=str):
            groups = _split([(n, s) for n, s in scoped if s.scene_set == scene_set], lambda s: s.episodes)
            if len(groups) > 1:
                out.append(f"{table.name}: {task.upper()} cells compare different episode files: {_describe(groups)}.")
    # Strategy knobs (prior.*, mco.*, iin.*) differ between strategies by design; the task rules
    # and the agent's behaviour should not.
    shared = lambda s: tuple(kv for kv in (s.nav_settings or ()) if not kv[0].startswith(("prior.", "mco.", "iin.")))  # noqa: E731
    groups = _split([(n, s) for n, s in nav if s.nav_settings is not None], shared)
    if len(groups) > 1:
        dicts = [dict(g) for g in groups]
        keys = sorted({k for d in dicts for k in d if any(e.get(k) != d.get(k) for e in dicts)})
        labelled = {", ".join(f"{k}={dict(g).get(k, 'unset')}" for k in keys): names for g, names in groups.items()}
        out.append(f"{table.name}: navigation cells ran with different settings: {_describe(labelled)}.")
    groups = _split(evals, lambda s: s.scene_set)
    if len(groups) > 1:
        out.append(f"{table.name}: map-quality cells come from {len(groups)} datasets: {_describe(groups)}.")
    groups = _split([(n, s) for n, s in evals if s.settings], lambda s: s.settings)
    if len(groups) > 1:
        out.append(f"{table.name}: models were evaluated with different settings: {_describe(groups)}.")
    for model in sorted({s.model for _, _, s in items if s.model}):
        groups = _split([(n, s) for n, _, s in items if s.model == model], lambda s: s.checkpoint)
        pinned = model == default_model and default_sha is not None
        if len(groups) > 1 or (pinned and set(groups) != {default_sha}):
            out.append(f"{table.name}: cells of model {model} come from {len(groups)} checkpoint(s): {_describe(groups)}"
                       + (f" (the default checkpoint is {_short(default_sha)})." if pinned else "."))
    timed = [(n, s) for n, c, s in items if c.kind == "seconds"]
    groups = _split(timed, lambda s: s.machine)
    if len(groups) > 1:
        out.append(f"{table.name}: times were measured on {len(groups)} machines: {_describe(groups)}.")
    # A run without PLMD records no device (it ran no model): only recorded devices are compared.
    groups = _split([(n, s) for n, s in timed if s.device], lambda s: s.device)
    if len(groups) > 1:
        out.append(f"{table.name}: PLMD times come from {len(groups)} devices: {_describe(groups)}.")
    return out
