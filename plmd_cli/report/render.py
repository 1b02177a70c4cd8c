"""Tables as rich text, Markdown, LaTeX (booktabs, the paper's style), CSV and JSON.

All five read the same cells (cells.cell_parts), so a number is formatted once. Warnings travel
with the document formats (Markdown, LaTeX as comments, JSON); the CLI also prints them on stderr.
"""

from __future__ import annotations

import csv
import io
import json

from plmd_cli.report.cells import MISSING, Column, Table, cell_parts

FORMATS = ("rich", "markdown", "latex", "csv", "json")


def _label_cells(table: Table, row) -> list[str]:
    return [*row.labels, *[""] * (len(table.row_header) - len(row.labels))]


# ---- rich ----------------------------------------------------------------------------------------


def rich_tables(tables: list[Table]) -> list:
    """rich renderables (a Table, then its notes) for a console."""
    from rich.table import Table as RichTable
    from rich.text import Text

    out = []
    for t in tables:
        rt = RichTable(title=t.title, caption=t.caption, caption_justify="left", show_lines=False)
        for h in t.row_header:
            rt.add_column(h, no_wrap=True)
        for c in t.columns:
            # Never cut a number: a column is at least as wide as its widest value (details may wrap).
            widest = max((len(cell_parts(r.cells.get(c.key, MISSING), c)[0]) for r in t.rows), default=2)
            rt.add_column("\n".join((*c.groups, c.label)), justify="right", min_width=widest)
        for row in t.rows:
            if row.rule:
                rt.add_section()
            cells = []
            for c in t.columns:
                main, detail = cell_parts(row.cells.get(c.key, MISSING), c)
                cells.append(main + ("\n" + detail if detail else ""))
            rt.add_row(*_label_cells(t, row), *cells)
        out.append(rt)
        for note in t.notes:
            out.append(Text(note))
    return out


def render_rich(tables: list[Table], width: int = 160) -> str:
    from rich.console import Console

    buf = io.StringIO()
    console = Console(file=buf, width=width, color_system=None, force_terminal=False, legacy_windows=False)
    for r in rich_tables(tables):
        console.print(r)
    return buf.getvalue()


# ---- markdown ------------------------------------------------------------------------------------


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def render_markdown(tables: list[Table]) -> str:
    parts = []
    for t in tables:
        lines = [f"### {t.title}", "", t.caption, ""]
        lines.append("| " + " | ".join([*t.row_header, *(_md(c.title) for c in t.columns)]) + " |")
        lines.append("|" + "---|" * len(t.row_header) + "---:|" * len(t.columns))
        for row in t.rows:
            cells = [" ".join(p for p in cell_parts(row.cells.get(c.key, MISSING), c) if p) for c in t.columns]
            lines.append("| " + " | ".join(_md(x) for x in [*_label_cells(t, row), *cells]) + " |")
        if t.notes or t.warnings:
            lines.append("")
        lines += [f"- {_md(n)}" for n in t.notes]
        lines += [f"- **warning:** {_md(w)}" for w in t.warnings]
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


# ---- LaTeX ---------------------------------------------------------------------------------------

LATEX_LABELS = {"(Diffusion) w/o G_phi": r"(Diffusion) w/o $\mathcal{G}_\phi$", "PLMD": r"\textbf{PLMD}"}
_MARKS = {"\u2020": r"\textsuperscript{\dag}", "\u2021": r"\textsuperscript{\ddag}", "\u00a7": r"\textsuperscript{\S}"}
_ESCAPE = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{",
           "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def latex_escape(text: str) -> str:
    out = "".join(_ESCAPE.get(ch, ch) for ch in text)
    for mark, tex in _MARKS.items():
        out = out.replace(mark, tex)
    return out


def _header_rows(t: Table) -> list[str]:
    """One header line per group level (with \\cmidrule under each span), then the labels."""
    depth = max((len(c.groups) for c in t.columns), default=0)
    first = len(t.row_header) + 1  # 1-based column of the first data column
    lines = []
    for level in range(depth):
        spans: list[tuple[tuple, int]] = []
        for c in t.columns:
            key = c.groups[: level + 1] if len(c.groups) > level else None
            if spans and spans[-1][0] == key:
                spans[-1] = (key, spans[-1][1] + 1)
            else:
                spans.append((key, 1))
        cells, rules, col = [""] * len(t.row_header), [], first
        for key, width in spans:
            text = latex_escape(key[-1]) if key else ""
            cells.append(rf"\multicolumn{{{width}}}{{c}}{{{text}}}" if width > 1 else text)
            if key:
                rules.append(rf"\cmidrule(lr){{{col}-{col + width - 1}}}")
            col += width
        lines.append(" & ".join(cells) + r" \\")
        lines.append(" ".join(rules))
    lines.append(" & ".join([*(latex_escape(h) for h in t.row_header), *(latex_escape(c.label) for c in t.columns)]) + r" \\")
    return lines


def _latex_cell(cell, col: Column) -> str:
    main, detail = cell_parts(cell, col)
    if cell.missing:
        return "--"
    return latex_escape(main) + (rf" {{\scriptsize {latex_escape(detail)}}}" if detail else "")


def render_latex(tables: list[Table]) -> str:
    parts = []
    for t in tables:
        lines = [f"% plmd report {t.name} (needs \\usepackage{{booktabs}})", r"\begin{table}[t]", r"\centering",
                 rf"\caption{{{latex_escape(t.title)}. {latex_escape(t.caption)}}}", rf"\label{{tab:plmd-{t.name}}}",
                 rf"\begin{{tabular}}{{{'l' * len(t.row_header)}{'c' * len(t.columns)}}}", r"\toprule"]
        lines += _header_rows(t)
        lines.append(r"\midrule")
        for i, row in enumerate(t.rows):
            if row.rule and i:
                lines.append(r"\midrule")
            labels = [LATEX_LABELS.get(x, latex_escape(x)) for x in _label_cells(t, row)]
            cells = [_latex_cell(row.cells.get(c.key, MISSING), c) for c in t.columns]
            lines.append(" & ".join(labels + cells) + r" \\")
        lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
        lines += [f"% note: {n}" for n in t.notes] + [f"% warning: {w}" for w in t.warnings]
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


# ---- CSV and JSON --------------------------------------------------------------------------------


def _num(x):
    return None if x is None else round(float(x), 6)


def render_csv(tables: list[Table]) -> str:
    """One line per row, one column per value: 'ON SR', 'ON SR n', 'ON SR ci_low', 'ON SR ci_high'
    (rates), '... share' (times). Several tables: blocks each after a '# name: title' line."""
    out = io.StringIO()
    for k, t in enumerate(tables):
        if len(tables) > 1:
            out.write(("\n" if k else "") + f"# {t.name}: {t.title}\n")
        w = csv.writer(out, lineterminator="\n")
        header = list(t.row_header)
        for c in t.columns:
            header += [c.title, f"{c.title} n"]
            header += [f"{c.title} ci_low", f"{c.title} ci_high"] if c.kind in ("rate", "diff") else []
            header += [f"{c.title} share"] if c.kind == "seconds" else []
        w.writerow(header)
        for row in t.rows:
            line = _label_cells(t, row)
            for c in t.columns:
                cell = row.cells.get(c.key, MISSING)
                line += [_num(cell.value), cell.n]
                line += [_num(cell.lo), _num(cell.hi)] if c.kind in ("rate", "diff") else []
                line += [_num(cell.share)] if c.kind == "seconds" else []
            w.writerow(["" if v is None else v for v in line])
    return out.getvalue()


def table_json(t: Table) -> dict:
    rows = []
    for row in t.rows:
        cells = {}
        for c in t.columns:
            cell = row.cells.get(c.key, MISSING)
            cells[c.key] = {"value": _num(cell.value), "n": cell.n,
                            "ci95": [_num(cell.lo), _num(cell.hi)] if cell.lo is not None else None,
                            "share": _num(cell.share), "marks": list(cell.marks), "partial": cell.partial,
                            "runs": cell.source.rel.split("+") if cell.source else [],
                            "planned": cell.need is not None}
        rows.append({"labels": list(row.labels), "rule": row.rule, "cells": cells})
    return {"name": t.name, "title": t.title, "caption": t.caption, "row_header": list(t.row_header),
            "columns": [{"key": c.key, "label": c.label, "groups": list(c.groups), "kind": c.kind, "digits": c.digits}
                        for c in t.columns],
            "rows": rows, "notes": t.notes, "warnings": t.warnings}


def report_json(tables: list[Table], warnings: list[str], notes: list[str]) -> dict:
    return {"tables": [table_json(t) for t in tables], "warnings": warnings, "notes": notes}


def render(tables: list[Table], fmt: str, warnings: list[str] = (), notes: list[str] = (), width: int = 160) -> str:
    """`warnings` and `notes`: the report's own (skipped records, unfinished runs), beside each
    table's; Markdown and LaTeX list them after the tables, JSON holds both kinds."""
    if fmt == "rich":
        return render_rich(tables, width)
    if fmt == "csv":
        return render_csv(tables)
    if fmt == "json":
        every = [w for t in tables for w in t.warnings] + list(warnings)
        return json.dumps(report_json(tables, every, list(notes)), indent=2, sort_keys=True) + "\n"
    if fmt == "markdown":
        tail = [f"- {_md(n)}" for n in notes] + [f"- **warning:** {_md(w)}" for w in warnings]
        return render_markdown(tables) + ("\n" + "\n".join(tail) + "\n" if tail else "")
    if fmt == "latex":
        tail = [f"% note: {n}" for n in notes] + [f"% warning: {w}" for w in warnings]
        return render_latex(tables) + ("\n".join(tail) + "\n" if tail else "")
    raise ValueError(fmt)
