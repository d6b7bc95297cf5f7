"""``report.md`` and a self-contained ``report.html`` from ``report.json``'s content.

Both are drawn from the one ``report.json`` dictionary, so their numbers are its numbers.
The HTML embeds every figure as a ``data:`` URI (it opens without the folder or a network);
the Markdown links the figures beside it.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

from quad_ctrl.studies.margins import AXES

__all__ = [
    "BLANKS_NOTE",
    "cell_text",
    "fmt",
    "html_text",
    "markdown_text",
    "matrix_rows",
    "metric_cells",
    "settling_column",
    "verdict",
]

#: the metrics the per-group table shows (all are in results.parquet)
SHOWN_METRICS = (
    ("iae", "IAE [rad s]"),
    ("peak_error", "peak error [rad]"),
    ("final_error", "final error [rad]"),
    ("settling_time", "settling time [s]"),
    ("overshoot", "overshoot [-]"),
)


def fmt(v: Any, spec: str = ".3g") -> str:
    """A table number: ``-`` for none, ``<1e-4`` below it, else ``spec``."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int | float):
        if 0 <= v < 1e-4:
            return "<1e-4"
        return format(v, spec)
    return str(v)


#: what a table's ``-`` and ``nan`` mean, under every table of runs
BLANKS_NOTE = (
    "-: no value (settling time: not settled within the run; overshoot and rise time: no "
    "step; otherwise not recorded); nan: the summary.json holds a non-finite number; "
    "overshoot [-]: progress along the step axis beyond 1 (README, metrics)"
)


def settling_column(
    cells: list[dict[str, Any]], *, differ_line: bool = True
) -> tuple[list[str], list[str]]:
    """Each cell's settling time tagged with its definition, and the definitions' lines.

    A settling time reads ``4.62 (1)``; line ``(1)`` says the event and band it is measured
    from (:func:`quad_ctrl.studies.report.tables.settling_definition`), one line per distinct
    definition; with more than one (and ``differ_line``), a line says the rows measure
    different tasks.
    """
    defs: list[str] = []
    shown = []
    for c in cells:
        d = c.get("settling_definition") or "not recorded"
        if d not in defs:
            defs.append(d)
        shown.append(f"{fmt(c['settling_time'])} ({defs.index(d) + 1})")
    lines = [f"settling time ({i + 1}): {d}" for i, d in enumerate(defs)]
    if len(defs) > 1 and differ_line:
        lines.append(
            "the settling times use different bands or events: the rows compare different tasks"
        )
    return shown, lines


def verdict(cell: dict[str, Any]) -> str:
    """pass, or FAIL with the failed criteria (``max_`` dropped) and a termination not completed."""
    if cell["acceptance_pass"] is None:
        return cell["termination"]
    if cell["acceptance_pass"]:
        return "pass"
    crit = [c.removeprefix("max_") for c in cell["failed_criteria"].split(",") if c]
    if not cell["completed"]:
        crit.append(cell["termination"])
    return f"FAIL ({', '.join(crit)})"


def cell_text(cell: dict[str, Any]) -> str:
    """A matrix cell: the verdict, then the headline number."""
    return f"{verdict(cell)} {fmt(cell['headline_value'])}"


def matrix_rows(doc: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """The summary matrix: a row per scenario x vehicle, a column per controller."""
    labels: list[str] = []
    for g in doc["groups"]:
        labels += [lab for lab in g["cells"] if lab not in labels]
    rows = []
    for g in doc["groups"]:
        row = [f"`{g['scenario']}`", g["vehicle"]]
        row += [cell_text(g["cells"][lab]) if lab in g["cells"] else "" for lab in labels]
        rows.append(row)
    return ["scenario", "vehicle", *labels], rows


def _md_table(head: list[str], rows: list[list[str]]) -> list[str]:
    cell = lambda s: str(s).replace("|", "/")  # noqa: E731
    out = ["| " + " | ".join(cell(h) for h in head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return out


def metric_cells(c: dict[str, Any], settling: str) -> list[str]:
    """A run's :data:`SHOWN_METRICS` as table cells (``settling``: its tagged settling time)."""
    return [settling if m == "settling_time" else fmt(c[m]) for m, _ in SHOWN_METRICS]


def _group_tables(
    g: dict[str, Any],
) -> list[tuple[str, list[str], list[list[str]], list[str]]]:
    """(title, head, rows, notes) of a group: results, then margins if any was linearised."""
    head = ["controller", "result", "headline", *(t for _, t in SHOWN_METRICS), "termination"]
    rows = []
    settle, notes = settling_column(list(g["cells"].values()))
    for (lab, c), st in zip(g["cells"].items(), settle, strict=True):
        hl = f"{c['headline']} {fmt(c['headline_value'])}"
        rows.append([lab, verdict(c), hl, *metric_cells(c, st), c["termination"]])
    out = [("Runs (measured)", head, rows, [*notes, BLANKS_NOTE])]
    if any(c["linearised"] for c in g["cells"].values()):
        mh = ["controller", "axis", "gain margins down / up [dB]", "phase margin [deg]",
              "crossover [Hz]",
              "delay margin [ms]", "Ms", "Mt", "bandwidth [Hz]"]  # fmt: skip
        mrows = []
        for lab, c in g["cells"].items():
            if not c["linearised"]:
                mrows.append([lab, "-", c.get("margins_reason") or "not linearised", *[""] * 6])
                continue
            for ax in AXES:
                dm = c[f"delay_margin_s_{ax}"]
                gm = f"{fmt(c[f'gain_margin_down_db_{ax}'])} / {fmt(c[f'gain_margin_up_db_{ax}'])}"
                mrows.append([lab, ax, gm,
                              fmt(c[f"phase_margin_deg_{ax}"]), fmt(c[f"crossover_hz_{ax}"]),
                              fmt(None if dm is None else 1e3 * dm),
                              fmt(c[f"sensitivity_peak_{ax}"], ".4g"),
                              fmt(c[f"complementary_sensitivity_peak_{ax}"], ".4g"),
                              fmt(c[f"bandwidth_hz_{ax}"])])  # fmt: skip
            if c["disk_margin_alpha"] is not None:
                dg = c["disk_gain_margin_db"]
                mrows.append([lab, "all (MIMO disk)", "-" if dg is None else f"+/- {fmt(dg)}",
                              fmt(c["disk_phase_margin_deg"]), "", "", "", "", ""])  # fmt: skip
        out.append((g["margins_title"], mh, mrows, []))
    return out


def _sweep_table(s: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    head = ["controller", "runs", "successes", "success rate", "95 % CI (Clopper-Pearson)"]
    rows = []
    for lab, c in s["controllers"].items():
        lo, hi = c["success_ci95"]
        rows.append([lab, str(c["runs"]), str(c["successes"]), fmt(c["success_rate"], ".3f"),
                     f"[{fmt(lo, '.3f')}, {fmt(hi, '.3f')}]"])  # fmt: skip
    return head, rows


def _header_lines(doc: dict[str, Any]) -> list[tuple[str, str]]:
    h = doc["header"]
    return [
        ("package", f"quad_ctrl {h['version']}"),
        ("git commit", h["git_commit"] or "none (not a git checkout)"),
        ("machine", h["machine"]),
        ("date (UTC)", h["date_utc"]),
        ("command", h["command"]),
        ("suite", h["suite"]),
    ]


def markdown_text(doc: dict[str, Any]) -> str:
    """report.md."""
    out = [f"# Report {doc['name']}", ""]
    if doc["description"]:
        out += [doc["description"], ""]
    out += [f"- {k}: `{v}`" for k, v in _header_lines(doc)]
    out += ["", doc["notes"]["numbers"], ""]
    if doc["groups"]:
        out += ["## Summary", "", doc["notes"]["matrix"], ""]
        out += [*_md_table(*matrix_rows(doc)), ""]
    for g in doc["groups"]:
        out += [f"## `{g['scenario']}` on {g['vehicle']}", "", f"Files: `{g['run_dir']}/`", ""]
        for title, head, rows, notes in _group_tables(g):
            out += [f"{title}:", "", *_md_table(head, rows), ""]
            out += [*(f"- {n}" for n in notes), *([""] if notes else [])]
        out += [f"![{f}]({g['run_dir']}/{f})" for f in g["figures"]] + [""]
    for s in doc["sweeps"]:
        out += [f"## Sweep `{s['sweep']}` on {s['vehicle']}", "", f"Files: `{s['folder']}/`", ""]
        out += [*_md_table(*_sweep_table(s)), ""]
        out += [f"![{f}]({s['folder']}/{f})" for f in s["figures"]] + [""]
    return "\n".join(out).rstrip() + "\n"


def _html_table(head: list[str], rows: list[list[str]]) -> str:
    e = html.escape
    th = "".join(f"<th>{e(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def _img(folder: Path, rel: str) -> str:
    data = base64.b64encode((folder / rel).read_bytes()).decode("ascii")
    alt = html.escape(rel)
    img = f'<img alt="{alt}" src="data:image/png;base64,{data}">'
    return f"<figure>{img}<figcaption>{alt}</figcaption></figure>"


_CSS = (
    "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
    "table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;"
    "padding:2px 6px;font-size:90%}th{background:#eee}img{max-width:100%}"
    "figure{margin:0.5em 0}figcaption{font-size:80%;color:#555}"
)


def html_text(doc: dict[str, Any], folder: Path) -> str:
    """report.html: the same content with every figure embedded (``data:`` URIs)."""
    e = html.escape
    out = [f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>Report "
           f"{e(doc['name'])}</title><style>{_CSS}</style></head><body>",
           f"<h1>Report {e(doc['name'])}</h1>"]  # fmt: skip
    if doc["description"]:
        out.append(f"<p>{e(doc['description'])}</p>")
    out.append(_html_table(["", ""], [[k, v] for k, v in _header_lines(doc)]))
    out.append(f"<p>{e(doc['notes']['numbers'])}</p>")
    if doc["groups"]:
        out += ["<h2>Summary</h2>", f"<p>{e(doc['notes']['matrix'])}</p>"]
        out.append(_html_table(*matrix_rows(doc)))
    for g in doc["groups"]:
        out.append(f"<h2>{e(g['scenario'])} on {e(g['vehicle'])}</h2>")
        out.append(f"<p>Files: <code>{e(g['run_dir'])}/</code></p>")
        for title, head, rows, notes in _group_tables(g):
            out += [f"<h3>{e(title)}</h3>", _html_table(head, rows)]
            out += [f"<p>{e(n)}</p>" for n in notes]
        out += [_img(folder, f"{g['run_dir']}/{f}") for f in g["figures"]]
    for s in doc["sweeps"]:
        out.append(f"<h2>Sweep {e(s['sweep'])} on {e(s['vehicle'])}</h2>")
        out.append(f"<p>Files: <code>{e(s['folder'])}/</code></p>")
        out.append(_html_table(*_sweep_table(s)))
        out += [_img(folder, f"{s['folder']}/{f}") for f in s["figures"]]
    out.append("</body></html>")
    return "\n".join(out) + "\n"
