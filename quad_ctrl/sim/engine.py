"""MuJoCo's pipeline stages the loop cannot use, switched off on its models where provably inert.

The loop (:mod:`quad_ctrl.sim.loop`) reads only ``qpos``/``qvel`` (and writes ``ctrl``,
``qfrc_applied``, ``xfrc_applied``): its sensors are computed from the state
(:mod:`quad_ctrl.sim.sensors`), never from ``sensordata``. Three of MuJoCo's stages then do work
nobody reads, or work whose result is exactly zero, and :func:`configure_engine` switches them
off (``mjOption.disableflags``) on every model the loop steps, each only under its condition:

========================  ===============================  ====================================
setting                   MuJoCo flag                      applied when (checked per model)
========================  ===============================  ====================================
``sensor``                ``mjDSBL_SENSOR``                always: the loop reads no
                                                           ``sensordata`` (no engine plugin)
``constraint``            ``mjDSBL_CONSTRAINT``            no constraint row can exist: contacts
                                                           off (no ``[vehicle] ground``), no
                                                           equality, joint or tendon limit,
                                                           friction loss, flex or plugin
``passive``               ``mjDSBL_SPRING | _DAMPER``      every passive force is exactly zero:
                                                           no stiffness, damping (joint, dof,
                                                           tendon, flex, actuator), gravity
                                                           compensation, fluid (``density`` =
                                                           ``viscosity`` = 0), plugin or
                                                           ``mjcb_passive``
========================  ===============================  ====================================

Why each is bit-identical: MuJoCo's sensor stage writes only ``sensordata`` (and the
accelerometer's ``cacc``/``cfrc_*``, which no later stage of the step reads); with no constraint
row the constraint solver's ``qacc`` is ``qacc_smooth`` copied; the passive stage's forces are
sums of products with those zero coefficients, i.e. exact zeros, which it skips adding. The
test (``tests/test_engine_flags.py``) steps every shipped scenario's model with and without
each setting and compares ``qpos``/``qvel`` bit for bit at every physics step, and the closed
loop's log. Measured gain per scenario: ``benchmarks/engine_flags.py``.

Left on: everything a scenario with ``[vehicle] ground`` needs (contacts, the constraint solver
and its warm start: ``mjDSBL_WARMSTART`` changes the landing's log by 7.6e-5, so it is no
candidate at any tolerance). The other disable flags (``FILTERPARENT``, ``MIDPHASE``,
``EULERDAMP``, ``ISLAND``, ``NATIVECCD``) act only on collisions or the Euler integrator's
damping and measured no gain above the noise on the shipped scenarios; ``mjENBL_ENERGY`` is
off already and ``noslip_iterations`` is 0. No setting measured here agrees within 1e-12
without agreeing bit for bit, so there is no opt-in tier.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = [
    "AUTOMATIC",
    "EngineSetting",
    "applied_settings",
    "automatic_bits",
    "configure_engine",
    "engine_record",
]

_D = mujoco.mjtDisableBit


def _no_plugin(m: mujoco.MjModel) -> bool:
    return int(m.nplugin) == 0


def _all_zero(m: mujoco.MjModel, *fields: str) -> bool:
    return all(not np.any(np.asarray(getattr(m, f))) for f in fields if hasattr(m, f))


def _no_constraint(m: mujoco.MjModel) -> bool:
    """No constraint row can be made: contacts off, no equality, limit, friction loss or flex."""
    contacts_off = bool(m.opt.disableflags & int(_D.mjDSBL_CONTACT))
    return (
        contacts_off
        and int(m.neq) == 0
        and int(m.nflex) == 0
        and _no_plugin(m)
        and _all_zero(m, "jnt_limited", "tendon_limited", "dof_frictionloss", "tendon_frictionloss")
    )


#: model fields whose nonzero entries make a passive force (MuJoCo 4.0.1's names)
_PASSIVE_FIELDS = (
    "jnt_stiffness", "jnt_stiffnesspoly", "dof_damping", "dof_dampingpoly", "tendon_stiffness",
    "tendon_stiffnesspoly", "tendon_damping", "tendon_dampingpoly", "actuator_damping",
    "actuator_dampingpoly", "flex_stiffness", "flex_damping", "flex_edgestiffness",
    "flex_edgedamping", "body_gravcomp",
)  # fmt: skip


def _no_passive(m: mujoco.MjModel) -> bool:
    """Every passive force of the model is exactly zero (no source of one)."""
    return (
        float(m.opt.density) == 0.0
        and float(m.opt.viscosity) == 0.0
        and int(m.nflex) == 0
        and _no_plugin(m)
        and mujoco.get_mjcb_passive() is None
        and _all_zero(m, *_PASSIVE_FIELDS)
    )


@dataclass(frozen=True)
class EngineSetting:
    """One automatic setting: its name, the ``mjtDisableBit`` bits and when it applies.

    Attributes:
        name: the setting's name (as reported and tested).
        bits: the ``mjOption.disableflags`` bits it sets.
        applies: whether the bits change nothing the loop computes on this model.
    """

    name: str
    bits: int
    applies: Callable[[mujoco.MjModel], bool]


#: the settings :func:`configure_engine` applies, each where its condition holds
AUTOMATIC: tuple[EngineSetting, ...] = (
    EngineSetting("sensor", int(_D.mjDSBL_SENSOR), _no_plugin),
    EngineSetting("constraint", int(_D.mjDSBL_CONSTRAINT), _no_constraint),
    EngineSetting("passive", int(_D.mjDSBL_SPRING | _D.mjDSBL_DAMPER), _no_passive),
)


def applied_settings(m: mujoco.MjModel) -> list[str]:
    """Names of the :data:`AUTOMATIC` settings whose condition holds on model ``m``."""
    return [s.name for s in AUTOMATIC if s.applies(m)]


def automatic_bits(m: mujoco.MjModel) -> int:
    """The ``disableflags`` bits :func:`configure_engine` sets on model ``m``."""
    bits = 0
    for s in AUTOMATIC:
        if s.applies(m):
            bits |= s.bits
    return bits


def configure_engine(m: mujoco.MjModel) -> mujoco.MjModel:
    """Switch off, in place, the stages of ``m`` the loop cannot use (bit-identical); ``m``.

    Called once on each model the loop compiles (:mod:`quad_ctrl.sim.setup`), before any
    ``MjData`` or batch is made from it.
    """
    m.opt.disableflags |= automatic_bits(m)
    return m


def engine_record(m: mujoco.MjModel) -> dict[str, object]:
    """What a run's outputs say of the MuJoCo engine settings of model ``m`` (summary.json).

    Returns:
        ``disabled``: the :data:`AUTOMATIC` settings the loop switched off on ``m`` (its
        ``sensordata`` then stays zero); ``disableflags``: every ``mjtDisableBit`` set in
        ``m.opt.disableflags`` (those settings' bits and the model's own, e.g. contacts off
        without ``[vehicle] ground``), by MuJoCo's names in bit order; ``integrator``: the
        ``mjtIntegrator`` name; ``timestep_s``: the physics step [s].
    """
    flags = int(m.opt.disableflags)
    bits = [b for b in _D.__members__.values() if b.name != "mjNDISABLE"]
    return {
        "disabled": applied_settings(m),
        "disableflags": [b.name for b in sorted(bits, key=int) if flags & int(b)],
        "integrator": mujoco.mjtIntegrator(int(m.opt.integrator)).name,
        "timestep_s": float(m.opt.timestep),
    }
