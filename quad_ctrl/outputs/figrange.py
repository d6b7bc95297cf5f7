"""Axis ranges of quad_ctrl figures: the bulk of the data, and an inset for what lies beyond.

The y axis follows the bulk of the data, the 1st-99th percentiles (:data:`PERCENTILES`) with a
margin (:data:`MARGIN`), reaching at most :data:`REACH` of the bulk's span beyond it
(:func:`bulk_limits`); whatever lies beyond (the initial transient, typically) is drawn in an
inset at full range, never cut silently (:func:`bulk_ylim_with_inset`). One of the rules of
:mod:`quad_ctrl.outputs.figstyle`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "INSET_MIN_SAMPLES",
    "MARGIN",
    "PERCENTILES",
    "REACH",
    "TAME",
    "bulk_limits",
    "bulk_ylim_with_inset",
    "finite_values",
    "is_inset",
]

#: the "bulk of the data": these percentiles [%]
PERCENTILES = (1.0, 99.0)
#: how far beyond the bulk the range may reach to keep a tail in view, fraction of its span [-]
REACH = 0.5
#: margin added on each side of the range, as a fraction of its span [-]
MARGIN = 0.05

_INSET_TAG = "_quad_ctrl_inset"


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


#: fewest samples an inset shows after the last one beyond the main range [-]
INSET_MIN_SAMPLES = 20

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
    is outside the main range (from the first sample to a quarter of that span, and at least
    :data:`INSET_MIN_SAMPLES` samples, after the last one outside), and its title says so, so
    no data is cut silently and no inset covers a span without data.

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
    x_all = np.unique(finite_values([c[0] for c in curves]))
    x_end = float(x_all[-1])
    window = max(t_last_out - x_first, 1e-9)
    x_hi = min(x_end, t_last_out + 0.25 * window) if t_last_out < x_end else x_end
    # the window holds data: at least INSET_MIN_SAMPLES samples past the last one outside
    # (a lone outlier at t = 0 otherwise gave a window of 2.5e-10 s with nothing in it)
    k_last = int(np.searchsorted(x_all, t_last_out, side="left"))
    x_hi = max(x_hi, float(x_all[min(k_last + INSET_MIN_SAMPLES, x_all.size - 1)]))
    if np.count_nonzero((x_all >= x_first) & (x_all <= x_hi)) < 2:
        return None  # one sample in all: nothing an inset could show beyond the main view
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
    inset.set_xlim(x_first, x_hi)
    inset.axhspan(lo, hi, color="0.85", zorder=0, lw=0)
    inset.tick_params(labelsize=6, pad=1)
    inset.set_title(
        f"full range, first {x_hi - x_first:.3g} {x_unit} (shaded: main view; "
        f"{n_out} of {n_all} samples beyond)",
        fontsize=6,
        pad=2,
    )
    inset.grid(True, alpha=0.3)
    return inset
