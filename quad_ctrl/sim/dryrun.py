"""What a run computes before its first step, for ``run`` and ``validate`` alike.

:func:`preflight` is the one path: MuJoCo's compile of the model (:func:`check_model`), the
rotors' authority against the disturbance peak (the authority LP of
:mod:`quad_ctrl.sim.authority`), and with ``set_up`` (``validate``) each controller's
run set up exactly as the loop does it (the controller built, its compiled law, the plant
models, MjData at the hover keyframe, the delay rings and logs sized, the vehicle configured,
``mj_forward``), with no physics step. The numerical work runs under
``numpy.errstate(all="raise", under="ignore")``: an overflow or a NaN in it is a refusal naming
the scenario (an underflow to zero is a correct value, e.g. a fast pole's e^(-p h))
and the controller, never a traceback later.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from quad_ctrl.errors import ConfigError, escape_text
from quad_ctrl.resources import check_steps

__all__ = ["check_model", "preflight"]


def check_model(scenario: Any) -> None:
    """Compile what the loop compiles for ``scenario``; refuse what MuJoCo refuses.

    Also refuses more than :data:`MAX_PHYSICS_STEPS` physics steps. A plant the loop sets on
    the base model (:func:`quad_ctrl.sim.setup.fast_inertia`) compiles that base (once per
    structure, cached) and has its diagonal inertia checked by the compiler's own rules
    (:func:`~quad_ctrl.sim.setup.check_diagonal_inertia`), so a sweep of inertia compiles
    nothing per run; any other plant compiles its own model, as the loop does. Motor lag and
    the delays are the loop's own (not MuJoCo's actuator dynamics): the schema bounds them.

    Raises:
        ConfigError: naming the scenario and MuJoCo's compiler message (e.g. "mass and
            inertia of moving bodies must be larger than mjMINVAL", mjMINVAL = 1e-15).
    """
    from quad_ctrl.sim.setup import check_diagonal_inertia, fast_inertia, model_kwargs
    from quad_ctrl.vehicle.build import build_model

    check_steps(scenario.n_steps, escape_text(scenario.source))
    try:
        j = fast_inertia(scenario)
        if j is None:
            build_model(scenario.file.vehicle.mount, **model_kwargs(scenario))
        else:
            check_diagonal_inertia(j)
    except (ValueError, TypeError) as exc:
        msg = " ".join(str(exc).replace("Error:", "").split())
        raise ConfigError(
            f"{escape_text(scenario.source)}: MuJoCo's compiler refuses the model "
            f"(plant / physics / rotors settings): {escape_text(msg)}"
        ) from None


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
    from quad_ctrl.sim.authority import authority_report

    src = escape_text(scenario.source)
    check_model(scenario)
    _check_start_rate(scenario, src)
    try:
        with np.errstate(all="raise", under="ignore"):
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


def _check_start_rate(scenario: Any, src: str) -> None:
    """Refuse a start beyond the health envelope: the run would end at t = 0, every metric nan."""
    from quad_ctrl.sim.setup import initial_state

    sf = scenario.file
    with np.errstate(all="ignore"):
        omega0 = np.asarray(initial_state(scenario)[1], dtype=float)
        rate = float(np.sqrt(omega0 @ omega0))
    if not rate <= sf.limits.omega_max:
        key = (
            "initial.omega_body" if sf.initial.omega_body is not None else "initial.euler_rates_zyx"
        )
        raise ConfigError(
            f"{src}: {key}: the initial body rate |omega| = {rate:.6g} rad/s exceeds "
            f"limits.omega_max = {sf.limits.omega_max:g} rad/s: the run would end as "
            "out_of_envelope at t = 0; lower the rate or raise limits.omega_max"
        )


def _set_up(scenario: Any, label: str, src: str) -> None:
    from quad_ctrl.sim.loop import _Group
    from quad_ctrl.sim.setup import member

    m = member(scenario, label, False)
    if m.error is not None:
        raise ConfigError(f"{src}: controllers.{label}: cannot be built: {m.error}")
    try:
        with np.errstate(all="raise", under="ignore"), warnings.catch_warnings():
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
