"""What a run computes before its first step, for ``run`` and ``validate`` alike.

:func:`preflight` is the one path: MuJoCo's compile of the model (:func:`check_model`), the
rotors' authority against the disturbance peak (the authority LP of
:mod:`quad_ctrl.studies.authority`), and with ``set_up`` (``validate``) each controller's
run set up exactly as the loop does it (the controller built, its compiled law, the plant
models, MjData at the hover keyframe, the delay rings and logs sized, the vehicle configured,
``mj_forward``), with no physics step. The numerical work runs under
``numpy.errstate(all="raise")``: an overflow or a NaN in it is a refusal naming the scenario
and the controller, never a traceback later.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from quad_ctrl.errors import ConfigError, escape_text

__all__ = ["preflight"]


def preflight(
    scenario: Any, labels: Sequence[str], *, set_up: bool = False
) -> dict[str, Any] | None:
    """Check everything a run computes before stepping; the authority report (or None).

    Args:
        scenario: the loaded scenario.
        labels: controller labels to be run.
        set_up: also set every run up as the loop does (no step; ``validate``).

    Raises:
        ConfigError: the model does not compile, a number overflows, or a controller cannot be
            built (naming the scenario, the controller and the error).
    """
    from quad_ctrl.resources import check_model
    from quad_ctrl.studies.authority import authority_report

    src = escape_text(scenario.source)
    check_model(scenario)
    try:
        with np.errstate(all="raise"):
            authority = authority_report(scenario)
    except (FloatingPointError, OverflowError, ZeroDivisionError, ValueError) as exc:
        raise ConfigError(
            f"{src}: the rotors' authority against the disturbances cannot be computed: "
            f"{type(exc).__name__}: {exc}"
        ) from None
    if set_up:
        for lab in labels:
            _set_up(scenario, lab, src)
    return authority


def _set_up(scenario: Any, label: str, src: str) -> None:
    from quad_ctrl.sim.loop import _Group
    from quad_ctrl.sim.setup import member

    m = member(scenario, label, False)
    if m.error is not None:
        raise ConfigError(f"{src}: controllers.{label}: cannot be built: {m.error}")
    try:
        with np.errstate(all="raise"), warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # e.g. scipy's Riccati on NaN
            _Group([m], False, 1, None)
    except ConfigError:
        raise
    except (
        FloatingPointError,
        OverflowError,
        ZeroDivisionError,
        ValueError,
        RuntimeWarning,
    ) as exc:
        raise ConfigError(
            f"{src}: controllers.{label}: the run cannot be set up: {type(exc).__name__}: {exc}"
        ) from None
