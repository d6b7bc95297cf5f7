"""Figure rules shared by every quad_ctrl figure (run, sweep and analysis figures).

The rules, each enforced or applied by one function here:

* Lines of different controllers stay distinguishable when they coincide: every controller index
  has its own colour, line style, width and staggered markers (:func:`controller_style`; the
  first is the widest and is drawn underneath), and two curves equal within ``EQUAL_TOL`` of the
  axis range get a note in the legend (:func:`note_equal_curves`).
* The y axis follows the bulk of the data, the 1st-99th percentiles with a margin (reaching at
  most half the bulk's span beyond it, :func:`bulk_limits`); whatever lies beyond (the initial
  transient, typically) is drawn in an inset at full range, never cut silently
  (:func:`bulk_ylim_with_inset`).
* Every axis has a unit in brackets, ``[-]`` for a pure number (:func:`check_units`, called
  before each figure is saved).
* File names are readable: ``success_vs_disturbance0_rate.png`` (:func:`slug`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "EQUAL_TOL",
    "PERCENTILES",
    "bulk_limits",
    "bulk_ylim_with_inset",
    "check_units",
    "controller_style",
    "equal_curves",
    "has_unit",
    "is_inset",
    "key_unit",
    "note_equal_curves",
    "shared_bin_edges",
    "slug",
]

#: two curves are "equal" when they differ by less than this fraction of the axis range [-]
EQUAL_TOL = 1e-3
#: the "bulk of the data": these percentiles [%]
PERCENTILES = (1.0, 99.0)
#: how far beyond the bulk the range may reach to keep a tail in view, fraction of its span [-]
REACH = 0.5
#: margin added on each side of the range, as a fraction of its span [-]
MARGIN = 0.05

_LINESTYLES: tuple[Any, ...] = ("-", (0, (5, 2)), (0, (1, 1.4)), "-.", (0, (3, 1, 1, 1, 1, 1)))
_WIDTHS = (2.8, 1.7, 1.9, 1.4, 1.3)
_MARKERS = ("o", "s", "^", "D", "v", "P")
_UNIT = re.compile(r"\[[^\[\]]+\]")
_INSET_TAG = "_quad_ctrl_inset"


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


#: largest magnitude an axis range is computed with [axis unit]: finite data beyond it (up to
#: 1.8e308) would overflow span arithmetic to inf, which matplotlib refuses as a limit
TAME = 1e300


def finite_values(values: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """The finite values of ``values``, pooled and clipped to +-:data:`TAME` (for ranges)."""
    pooled = [np.ravel(np.asarray(v, dtype=float)) for v in values]
    x = np.concatenate(pooled) if pooled else np.zeros(0)
    return np.clip(x[np.isfinite(x)], -TAME, TAME)


def bulk_limits(
    values: Sequence[ArrayLike], *, include: Sequence[float] = (), margin: float = MARGIN
) -> tuple[float, float]:
    """Axis limits that follow the bulk of all finite ``values`` (1st-99th percentiles).

    The range is the data's own range clipped to the bulk widened by :data:`REACH` of its span
    on each side (so a tail that would not squash the bulk stays in view, a spike does not),
    then widened by ``margin``.

    Args:
        values: the arrays drawn on the axis (any shapes; pooled).
        include: values that must stay visible (e.g. a band line) [axis unit].
        margin: fraction of the span added on each side [-].

    Returns:
        ``(low, high)`` with ``high > low`` [axis unit]; ``(-1, 1)`` without finite data.
    """
    x = finite_values(values)
    if x.size == 0:
        return (-1.0, 1.0)
    p_lo, p_hi = (float(v) for v in np.percentile(x, PERCENTILES))
    reach = REACH * (p_hi - p_lo)
    lo, hi = max(float(x.min()), p_lo - reach), min(float(x.max()), p_hi + reach)
    for v in include:
        if np.isfinite(v):
            lo, hi = (
                min(lo, float(np.clip(v, -TAME, TAME))),
                max(hi, float(np.clip(v, -TAME, TAME))),
            )
    span = hi - lo
    if span <= 1e-12 * max(1.0, abs(lo), abs(hi)):
        pad = max(abs(lo) * 0.05, 1e-6)
        return (lo - pad, hi + pad)
    return (lo - margin * span, hi + margin * span)


def _outside(y: NDArray[np.float64], lo: float, hi: float) -> NDArray[np.bool_]:
    with np.errstate(invalid="ignore"):
        return np.isfinite(y) & ((y < lo) | (y > hi))


#: candidate inset positions (x0, y0, width, height) in axes fraction, in order of preference
INSET_SLOTS = (
    (0.56, 0.52, 0.42, 0.44),
    (0.56, 0.1, 0.42, 0.4),
    (0.30, 0.52, 0.42, 0.44),
    (0.30, 0.1, 0.42, 0.4),
)


def _free_slot(
    ax: Axes, curves: Sequence[tuple[ArrayLike, ArrayLike, dict[str, Any]]]
) -> tuple[float, float, float, float]:
    """The slot of :data:`INSET_SLOTS` with the fewest samples of the main view inside."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    pts = []
    for x, y, _ in curves:
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if xa.size:
            pts.append(np.column_stack([(xa - x0) / (x1 - x0), (ya - y0) / (y1 - y0)]))
    if not pts:
        return INSET_SLOTS[0]
    p = np.concatenate(pts)
    counts = [
        int(np.sum((p[:, 0] >= a) & (p[:, 0] <= a + w) & (p[:, 1] >= b) & (p[:, 1] <= b + h)))
        for a, b, w, h in INSET_SLOTS
    ]
    return INSET_SLOTS[int(np.argmin(counts))]


def is_inset(ax: Axes) -> bool:
    """True for an inset made by :func:`bulk_ylim_with_inset`."""
    return bool(getattr(ax, _INSET_TAG, False))


def bulk_ylim_with_inset(
    ax: Axes,
    curves: Sequence[tuple[ArrayLike, ArrayLike, dict[str, Any]]],
    *,
    include: Sequence[float] = (),
    x_unit: str = "s",
    bounds: tuple[float, float, float, float] | None = None,
) -> Axes | None:
    """Set the y range of ``ax`` to the bulk of its curves; draw what lies beyond in an inset.

    The inset re-draws every curve at its full range over the time window in which some sample
    is outside the main range (from the first sample to a little after the last one outside),
    and its title says so, so no data is cut silently.

    Args:
        ax: the axes, with the curves already drawn.
        curves: ``(x, y, plot keywords)`` of each curve on ``ax`` [axis units].
        include: y values that must stay inside the main range (band lines) [y unit].
        x_unit: unit of x, for the inset's title.
        bounds: inset position in axes fraction (x0, y0, width, height); default: the one of
            :data:`INSET_SLOTS` that covers the fewest samples of the main view.

    Returns:
        The inset axes, or None when every sample is inside the main range.
    """
    lo, hi = bulk_limits([c[1] for c in curves], include=include)
    ax.set_ylim(lo, hi)
    t_last_out, x_first, n_out, n_all = -np.inf, np.inf, 0, 0
    for x, y, _ in curves:
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if xa.size == 0:
            continue
        x_first = min(x_first, float(np.nanmin(xa)))
        out = _outside(ya, lo, hi)
        n_out += int(out.sum())
        n_all += int(np.isfinite(ya).sum())
        if out.any():
            t_last_out = max(t_last_out, float(xa[out].max()))
    if n_out == 0:
        return None
    x_end = max(float(np.nanmax(np.asarray(c[0], dtype=float))) for c in curves if len(c[0]))
    window = max(t_last_out - x_first, 1e-9)
    x_hi = min(x_end, t_last_out + 0.25 * window) if t_last_out < x_end else x_end
    inset = ax.inset_axes(bounds or _free_slot(ax, curves))
    setattr(inset, _INSET_TAG, True)
    y_full: list[NDArray[np.float64]] = []
    for x, y, kw in curves:
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        sel = (xa >= x_first) & (xa <= x_hi)
        keep = {k: v for k, v in kw.items() if k not in ("label", "markevery", "marker")}
        inset.plot(xa[sel], ya[sel], **keep)
        y_full.append(ya[sel])
    pooled = finite_values(y_full)
    if pooled.size:
        a, b = float(pooled.min()), float(pooled.max())
        pad = 0.06 * (b - a) if b > a else max(abs(a) * 0.05, 1e-6)
        inset.set_ylim(a - pad, b + pad)
    if not x_hi > x_first:  # one sample (a run that ended at once): a range around it
        x_hi = x_first + max(abs(x_first) * 1e-3, 1e-9)
    inset.set_xlim(x_first, x_hi)
    inset.axhspan(lo, hi, color="0.85", zorder=0, lw=0)
    inset.tick_params(labelsize=6, pad=1)
    inset.set_title(
        f"full range, first {x_hi - x_first:.3g} {x_unit} (shaded: main view; "
        f"{100.0 * n_out / max(n_all, 1):.1f} % of samples beyond)",
        fontsize=6,
        pad=2,
    )
    inset.grid(True, alpha=0.3)
    return inset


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


def note_equal_curves(
    ax: Axes, curves: dict[str, tuple[ArrayLike, ArrayLike]], **legend_kw: Any
) -> list[tuple[str, str]]:
    """Draw the legend of ``ax``, with a note for each pair of curves equal within tolerance.

    Call after the y range is final (the tolerance is a fraction of it).

    Returns:
        The equal pairs found.
    """
    lo, hi = ax.get_ylim()
    pairs = equal_curves(curves, hi - lo)
    handles, labels = ax.get_legend_handles_labels()
    for a, b in pairs:
        handles.append(Line2D([], [], linestyle="none"))
        labels.append(f"{a} = {b} (within {EQUAL_TOL:g} of the axis range)")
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

    Insets made by :func:`bulk_ylim_with_inset` share the units of their parent axes and are
    skipped; so are axes with no tick labels shown (turned off).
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


def slug(key: str) -> str:
    """A readable file-name part from a scenario key path.

    ``disturbances[0].rate`` -> ``disturbance0_rate``; ``plant.inertia_scale[2]`` ->
    ``plant_inertia_scale2``; ``initial.omega_body[0]`` -> ``initial_omega_body0``.
    """
    s = re.sub(r"\b(disturbance|fault)s\[(\d+)\]", r"\1\2", key)  # an entry: singular + index
    s = re.sub(r"\[(\d+)\]", r"\1", s)
    s = re.sub(r"[^A-Za-z0-9]+", "_", s)
    return re.sub(r"_+", "_", s).strip("_").lower()


_LAST_BRACKET = re.compile(r"\[([^\[\]]+)\][^\[]*$")


def _unit_of(description: str | None) -> str | None:
    m = _LAST_BRACKET.search(description or "")
    return m.group(1) if m else None


def key_unit(key: str, scenario: Any) -> str | None:
    """The unit of a scenario key path, read from the schemas' field descriptions.

    Args:
        key: a sweep parameter key (``plant.inertia_scale``, ``disturbances[0].rate``,
            ``initial.omega_body[1]``, or ``initial.yaw``/``pitch``/``roll`` of an so3 draw).
        scenario: the base :class:`quad_ctrl.scenario.Scenario` (for disturbance types).

    Returns:
        The unit text (``"1/s"``, ``"-"``), or None when the schema documents none.
    """
    from pydantic import BaseModel

    from quad_ctrl.disturbances import DISTURBANCES
    from quad_ctrl.scenario import ScenarioFile

    names = [re.sub(r"\[\d+\]$", "", p) for p in key.split(".")]
    if names[0] == "initial" and len(names) == 2 and names[1] in ("yaw", "pitch", "roll"):
        return "rad"
    if names[0] == "disturbances" and len(names) == 2:
        if names[1] == "scale":
            return "-"
        m = re.match(r"disturbances\[(\d+)\]", key)
        entries = (getattr(scenario, "raw", None) or {}).get("disturbances", [])
        if m is None or int(m.group(1)) >= len(entries):
            return None
        try:
            params = DISTURBANCES.get(str(entries[int(m.group(1))].get("type"))).Params
        except Exception:  # an unknown type: no unit to read
            return None
        info = params.model_fields.get(names[1])
        return _unit_of(info.description) if info is not None else None
    model: Any = ScenarioFile
    info = None
    for name in names:
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        info = model.model_fields.get(name)
        if info is None:
            return None
        model = info.annotation
    return _unit_of(info.description) if info is not None else None
