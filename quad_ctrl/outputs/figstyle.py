"""Figure rules shared by every quad_ctrl figure (run, sweep and analysis figures).

The rules, each enforced or applied by one function:

* Lines of different controllers stay distinguishable when they coincide: every controller index
  has its own colour, line style, width and staggered markers (:func:`controller_style`; the
  first is the widest and is drawn underneath), and two curves equal within ``EQUAL_TOL`` of the
  axis range get a note in the legend (:func:`note_equal_curves`).
* The y axis follows the bulk of the data, the 1st-99th percentiles with a margin (reaching at
  most half the bulk's span beyond it); whatever lies beyond (the initial transient, typically)
  is drawn in an inset at full range, never cut silently (:mod:`quad_ctrl.outputs.figrange`).
* Every axis has a unit in brackets, ``[-]`` for a pure number (:func:`check_units`, called
  before each figure is saved).
* File names are readable, ``success_vs_disturbance0_rate.png``, and a swept key's unit is read
  from the schema (:mod:`quad_ctrl.outputs.figkeys`).
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from numpy.typing import ArrayLike, NDArray

from quad_ctrl.outputs.figrange import PERCENTILES, finite_values, is_inset

__all__ = [
    "EQUAL_TOL",
    "check_units",
    "controller_style",
    "equal_curves",
    "has_unit",
    "note_equal_curves",
    "shared_bin_edges",
]

#: two curves are "equal" when they differ by less than this fraction of the axis range [-]
EQUAL_TOL = 1e-3

_LINESTYLES: tuple[Any, ...] = ("-", (0, (5, 2)), (0, (1, 1.4)), "-.", (0, (3, 1, 1, 1, 1, 1)))
_WIDTHS = (2.8, 1.7, 1.9, 1.4, 1.3)
_MARKERS = ("o", "s", "^", "D", "v", "P")
_UNIT = re.compile(r"\[[^\[\]]+\]")


def controller_style(index: int) -> dict[str, Any]:
    """Matplotlib line keywords for the ``index``-th controller of a figure.

    Colour, dash pattern, width and marker all differ between indices, and the markers are
    staggered along the line (``markevery`` offsets), so two coinciding curves both show.

    Args:
        index: the controller's position in the figure (0, 1, ...).

    Returns:
        Keywords for ``Axes.plot`` (color, linestyle, linewidth, marker, markevery, markersize,
        markerfacecolor, zorder).
    """
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    k = int(index)
    return {
        "color": colors[k % len(colors)],
        "linestyle": _LINESTYLES[k % len(_LINESTYLES)],
        "linewidth": _WIDTHS[k % len(_WIDTHS)],
        "marker": _MARKERS[k % len(_MARKERS)],
        "markevery": (0.02 + 0.031 * (k % 3), 0.1),
        "markersize": 4.5,
        "markerfacecolor": "none" if k % 2 else None,
        "zorder": 2.0 + 0.1 * k,
    }


def equal_curves(
    curves: dict[str, tuple[ArrayLike, ArrayLike]], axis_range: float, tol: float = EQUAL_TOL
) -> list[tuple[str, str]]:
    """Pairs of curves that differ by less than ``tol`` x ``axis_range`` everywhere.

    Curves on different x grids are compared on the first one's grid (linear interpolation,
    over the common x interval).

    Args:
        curves: label -> (x, y).
        axis_range: the y span of the axis [y unit].
        tol: fraction of the span [-].

    Returns:
        ``(label_a, label_b)`` pairs in drawing order.
    """
    items = [(k, np.asarray(x, float), np.asarray(y, float)) for k, (x, y) in curves.items()]
    pairs = []
    limit = tol * abs(axis_range)
    for i, (ka, xa, ya) in enumerate(items):
        for kb, xb, yb in items[i + 1 :]:
            if xa.size == 0 or xb.size == 0:
                continue
            if xa.shape == xb.shape and np.array_equal(xa, xb):
                diff = ya - yb
            else:
                sel = (xa >= xb.min()) & (xa <= xb.max())
                if not sel.any():
                    continue
                diff = ya[sel] - np.interp(xa[sel], xb, yb)
            diff = diff[np.isfinite(diff)]
            if diff.size and float(np.max(np.abs(diff))) < limit:
                pairs.append((ka, kb))
    return pairs


#: most lines of equal-curve notes in one legend (the rest are counted)
MAX_EQUAL_NOTES = 4
#: characters per line of a legend note (a long group is wrapped, not widened)
NOTE_WIDTH = 48


def equal_groups(labels: Sequence[str], pairs: list[tuple[str, str]]) -> list[list[str]]:
    """The classes of curves joined by equal pairs (each of two or more), in drawing order."""
    parent = {lab: lab for lab in labels}

    def root(x: str) -> str:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in pairs:
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[rb] = ra
    groups: dict[str, list[str]] = {}
    for lab in labels:
        groups.setdefault(root(lab), []).append(lab)
    return [g for g in groups.values() if len(g) > 1]


def note_equal_curves(
    ax: Axes,
    curves: dict[str, tuple[ArrayLike, ArrayLike]],
    *,
    curve_entries: bool = True,
    **legend_kw: Any,
) -> list[tuple[str, str]]:
    """Draw the legend of ``ax``, with a note for each group of curves equal within tolerance.

    Call after the y range is final (the tolerance is a fraction of it). Curves joined by
    equal pairs form one note ``a = b = c`` (at most :data:`MAX_EQUAL_NOTES` lines, then a
    count). ``curve_entries=False`` leaves the curves' own entries out (a panel below one that
    already names them) and keeps the other entries and the notes.

    Returns:
        The equal pairs found.
    """
    lo, hi = ax.get_ylim()
    pairs = equal_curves(curves, hi - lo)
    handles, labels = ax.get_legend_handles_labels()
    if not curve_entries:
        kept = [(h, lab) for h, lab in zip(handles, labels, strict=True) if lab not in curves]
        handles, labels = [h for h, _ in kept], [lab for _, lab in kept]
    groups = equal_groups(list(curves), pairs)
    for g in groups[:MAX_EQUAL_NOTES]:
        handles.append(Line2D([], [], linestyle="none"))
        note = f"{' = '.join(g)} (within {EQUAL_TOL:g} of the axis range)"
        labels.append(textwrap.fill(note, NOTE_WIDTH, break_long_words=False))
    if len(groups) > MAX_EQUAL_NOTES:
        handles.append(Line2D([], [], linestyle="none"))
        labels.append(f"and {len(groups) - MAX_EQUAL_NOTES} more groups of equal curves")
    if handles:
        ax.legend(handles, labels, **legend_kw)
    return pairs


def shared_bin_edges(
    values: Sequence[ArrayLike], bins: int = 40
) -> tuple[NDArray[np.float64], int, int]:
    """One set of histogram bin edges for every group, over the pooled bulk (1st-99th pct).

    Args:
        values: one array per group (controller).
        bins: number of bins.

    Returns:
        ``(edges, n_below, n_above)``: the edges, and how many pooled finite values lie below
        the first or above the last edge (the caller clips them into the end bins and says so).
    """
    x = finite_values(values)
    if x.size == 0:
        return np.linspace(0.0, 1.0, bins + 1), 0, 0
    lo, hi = (float(v) for v in np.percentile(x, PERCENTILES))
    if hi <= lo:
        lo, hi = float(x.min()), float(x.max())
    if hi - lo <= 1e-12 * max(1.0, abs(lo), abs(hi)):  # one value, or below float resolution
        pad = max(abs(lo) * 0.05, 1e-9)
        lo, hi = lo - pad, hi + pad
    edges = np.linspace(lo, hi, bins + 1)
    return edges, int((x < lo).sum()), int((x > hi).sum())


def has_unit(label: str) -> bool:
    """True when ``label`` carries a unit in square brackets (``[rad]``, ``[-]``)."""
    return bool(_UNIT.search(label))


def check_units(fig: Any) -> None:
    """Raise ValueError naming the first axis label without a unit in brackets.

    Insets made by :func:`~quad_ctrl.outputs.figrange.bulk_ylim_with_inset` share the units of
    their parent axes and are skipped; so are axes with no tick labels shown (turned off).
    """
    for ax in fig.axes:
        if is_inset(ax) or not ax.axison:
            continue
        for which, label in (("x", ax.get_xlabel()), ("y", ax.get_ylabel())):
            if which == "x" and not label and _shares_x_with_labelled(ax, fig):
                continue
            if not has_unit(label):
                raise ValueError(f"figure axis {which} label {label!r} has no unit in [brackets]")


def _shares_x_with_labelled(ax: Axes, fig: Any) -> bool:
    """True for an axis of a shared-x stack whose x label sits on another axis."""
    shared = ax.get_shared_x_axes().get_siblings(ax)
    return any(o is not ax and has_unit(o.get_xlabel()) for o in shared if o in fig.axes)
