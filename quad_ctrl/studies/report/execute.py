"""Running a report's groups: each scenario x vehicle is one run folder, written as ``run`` does.

A group's controllers run as one call of the one loop (:func:`quad_ctrl.sim.loop.run_loop`,
batched where their structure allows; batched runs equal single runs bit for bit), their CSVs,
figures and ``summary.json`` go through the run command's writers, and the margins of each
controller through :func:`quad_ctrl.studies.margins.engine_margins` into ``margins.json``,
``bode.png`` and ``nyquist.png``. A finished group folder is the resume checkpoint: its
``summary.json`` carries the group's identity (``report_group``), and ``--resume`` reads a
folder whose identity matches instead of running it again, if every file it lists is as the
folder's manifest records it (size and sha256): a missing file reruns the group, a changed one
is refused (exit 2, naming it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from quad_ctrl import signals
from quad_ctrl.studies.report.schema import Group

__all__ = ["GROUP_FILES", "finished_group", "run_group"]

#: files of a group folder besides the CSVs and run figures
GROUP_FILES = ("summary.json", "margins.json", "bode.png", "nyquist.png")


def finished_group(
    folder: Path, group: Group, margins: bool, figures: tuple[str, ...]
) -> dict[str, Any] | None:
    """The stored record of ``group`` in ``folder`` if it is complete and the same group.

    The same group: the same identity (scenario, vehicle, labels, version), asked for the same
    studies (margins or not, the same figures).
    """
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = summary.get("files") if isinstance(summary, dict) else None
    names = [f for f in files if isinstance(f, str)] if isinstance(files, list) else []
    if not _intact(folder, list(dict.fromkeys(["summary.json", *names]))):
        return None
    tag = summary.get("report_group") if isinstance(summary, dict) else None
    if not isinstance(tag, dict) or tag.get("identity") != group.identity():
        return None
    if tag.get("asked") != {"margins": margins, "figures": list(figures)}:
        return None
    margins: dict[str, Any] = {}
    if tag.get("margins"):
        try:
            margins = json.loads((folder / "margins.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
    if set(summary.get("runs", {})) != set(group.labels):
        return None
    return {"summary": summary, "margins": margins.get("controllers", {})}


def _intact(folder: Path, names: list[str]) -> bool:
    """Whether every file of a finished group is as quad-ctrl wrote it (the folder's manifest).

    A file listed without its size and sha256, or missing, makes the group unfinished (it is
    run again: quad-ctrl rewrites its own files). The manifest unreadable or missing: the same.

    Raises:
        OutputError: a file changed since quad-ctrl wrote it (its size or sha256 differs from
            the manifest): the user's data now, never reused or overwritten (as ``sweep
            --resume`` treats an edited chunk).
    """
    from quad_ctrl.errors import OutputError, escape_text
    from quad_ctrl.outputs.fileio import _hash_file
    from quad_ctrl.outputs.manifest import MANIFEST

    try:
        entries = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))["files"]
        if not isinstance(entries, dict):
            return False
    except (OSError, ValueError, KeyError, TypeError):
        return False
    changed = []
    for name in names:
        entry = entries.get(name)
        target = folder / name
        if not isinstance(entry, dict) or "sha256" not in entry:
            return False
        if not target.is_file() or target.is_symlink():
            return False  # gone: run the group again
        if _hash_file(target) != (entry.get("size"), entry["sha256"]):
            changed.append(name)
    if changed:
        shown = ", ".join(escape_text(n) for n in changed[:3])
        it = "it" if len(changed) == 1 else "them"
        raise OutputError(
            f"{escape_text(folder)}: --resume: {shown} changed since quad-ctrl wrote {it} "
            f"(sha256 differs from the manifest); quad-ctrl never reuses or overwrites {it}: "
            "move it away or choose another --out"
        )
    return True


def _margins(group: Group) -> dict[str, dict[str, Any]]:
    from quad_ctrl.studies.margins import engine_margins

    out = {}
    for lab in group.labels:
        signals.raise_if_requested()
        out[lab] = engine_margins(group.scenario, lab)
    return out


def _margin_files(
    od: Any, margins: dict[str, dict[str, Any]], figures: tuple[str, ...]
) -> list[str]:
    """Stage margins.json (without the frequency responses) and the Bode/Nyquist figures."""
    import quad_ctrl.outputs.figstyle as figstyle
    from quad_ctrl.outputs import strictjson
    from quad_ctrl.studies.margins.figures import margin_figures

    tmp = od.stage_dir()
    ctrl = {lab: {"margins": m} for lab, m in margins.items()}
    names = od.adopt_dir(tmp, margin_figures(tmp, ctrl, figstyle.plt, figstyle, figures))
    lean = {lab: {k: v for k, v in m.items() if k != "loop_response"} for lab, m in margins.items()}
    od.stage_text("margins.json", strictjson.dumps({"controllers": lean}, indent=2) + "\n")
    return [*names, "margins.json"]


def run_group(
    folder: Path,
    group: Group,
    *,
    margins: bool,
    figures: tuple[str, ...],
    force: bool,
    max_memory: int | None,
) -> dict[str, Any]:
    """Run ``group`` into its own run folder ``folder``; returns its record (as stored).

    ``figures``: the run figures (keys of :data:`quad_ctrl.outputs.plots.FIGURES`) and margin
    figures (``bode.png``, ``nyquist.png``) to draw, of those that apply; () for none.
    """
    from quad_ctrl import mjlog
    from quad_ctrl.outputs import OutputDir
    from quad_ctrl.outputs.csvfile import write_csvs
    from quad_ctrl.outputs.summary import write_summary
    from quad_ctrl.sim.dryrun import preflight
    from quad_ctrl.sim.loop import run_loop
    from quad_ctrl.sim.runner import result_from_outcome
    from quad_ctrl.studies.acceptance import evaluate

    sc = group.scenario
    authority = preflight(sc, list(group.labels))
    with OutputDir(folder, force=force, command="run") as od:
        od.claim([f"{lab}.csv" for lab in group.labels] + list(GROUP_FILES))
        mjlog.take()
        outs = run_loop([(sc, lab) for lab in group.labels], record=True, max_memory=max_memory)
        signals.raise_if_requested()
        results = {o.label: result_from_outcome(o) for o in outs}
        acceptance = {lab: evaluate(sc, r) for lab, r in results.items()}
        written = write_csvs(od, results)
        if figures:
            from quad_ctrl.outputs.figrun import facts_from_scenario
            from quad_ctrl.outputs.plots import series_from_result, write_figures

            series = {k: series_from_result(v) for k, v in results.items()}
            facts = facts_from_scenario(sc)
            written += write_figures(od.path, series, staging=od, facts=facts, only=figures)
        m = _margins(group) if margins else {}
        if m:
            written += _margin_files(od, m, figures)
        artifacts: dict[str, Any] = {}
        if authority is not None:
            artifacts["authority"] = authority
        if any(acceptance.values()):
            artifacts["acceptance"] = acceptance
        tag = {
            "identity": group.identity(),
            "key": group.key,
            "margins": bool(m),
            "asked": {"margins": margins, "figures": list(figures)},
        }
        extra = {"mujoco_warnings": mjlog.take(), "report_group": tag}
        write_summary(od, sc, results, written, artifacts, extra=extra)
    rec = finished_group(folder, group, margins, figures)
    if rec is None:  # written just now: unreadable means the disk lied
        raise RuntimeError(f"{folder}: the group's outputs cannot be read back")
    return rec
