"""Shared statistics: confidence intervals for success counts (one helper, every caller).

Used by ``quad-ctrl analyze`` (region of attraction) and meant for every report that prints a
fraction of successes out of a number of random draws.
"""

from __future__ import annotations

import math

from scipy.stats import beta

__all__ = ["CI95_KIND", "clopper_pearson", "success_text"]

#: what ``success_ci95`` is, for the JSON outputs that carry one
CI95_KIND = (
    "exact two-sided 95 % Clopper-Pearson interval of the success probability "
    "(quad_ctrl.stats.clopper_pearson)"
)


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) two-sided confidence interval of a binomial proportion.

    With ``k`` successes in ``n`` independent draws and alpha = 1 - level:
    lo = Beta^-1(alpha / 2; k, n - k + 1) (0 when k = 0) and
    hi = Beta^-1(1 - alpha / 2; k + 1, n - k) (1 when k = n). The interval covers the true
    success probability with probability at least ``level`` for every value of it
    (Clopper and Pearson, Biometrika 26 (1934) 404-413).

    Args:
        k: successes, 0 <= k <= n.
        n: draws, n >= 1.
        level: confidence level, 0 < level < 1 (default 0.95).

    Returns:
        (lower, upper) bounds of the success probability [-].

    Raises:
        ValueError: for counts or a level outside those ranges.
    """
    if isinstance(k, bool) or isinstance(n, bool) or int(k) != k or int(n) != n:
        raise ValueError(f"clopper_pearson: k and n must be whole numbers, got k={k}, n={n}")
    k, n = int(k), int(n)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"clopper_pearson: need n >= 1 and 0 <= k <= n, got k={k}, n={n}")
    if not (math.isfinite(level) and 0.0 < level < 1.0):
        raise ValueError(f"clopper_pearson: level must be in (0, 1), got {level}")
    alpha = 1.0 - level
    lo = 0.0 if k == 0 else float(beta.ppf(alpha / 2.0, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - alpha / 2.0, k + 1, n - k))
    return lo, hi


def success_text(k: int, n: int) -> str:
    """``k/n (rate, 95 % Clopper-Pearson interval [lo, hi])``: a success count as printed.

    ``n = 0`` reads ``0/0 (no runs)``. Numbers to 4 significant digits.
    """
    if n == 0:
        return "0/0 (no runs)"
    lo, hi = clopper_pearson(k, n)
    return f"{k}/{n} ({k / n:.4g}, 95 % Clopper-Pearson interval [{lo:.4g}, {hi:.4g}])"
