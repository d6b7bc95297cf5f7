"""One vehicle of the closed loop stepped by an outside agent, one control period at a time.

The reinforcement-learning environments (:mod:`quad_ctrl.env`, :mod:`quad_ctrl.gym_env`) run
through this: the agent's action takes the place of the controller's command, and everything
else a run has (sensors with latency, delay, noise and the estimator, the mixer, rotor delay,
lag and faults, disturbances and their forces, the outer loop's collective, health checks) is
the one loop's (:func:`quad_ctrl.sim.drivers.advance`).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from quad_ctrl import rotations
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.scenario import Scenario
from quad_ctrl.sim import drivers
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.configure import clear_vehicle, configure_vehicle, site_position
from quad_ctrl.sim.loop import _Group
from quad_ctrl.sim.outcome import TERMINATIONS, describe
from quad_ctrl.sim.setup import Member
from quad_ctrl.sim.untimed import untimed

__all__ = ["Session"]

F64 = NDArray[np.float64]


class Session:
    """A B = 1 loop on the caller's ``MjModel``/``MjData``, commanded from outside.

    After construction (and after every :meth:`step`) the loop waits at a control step: the
    readings of that step are in :attr:`gyro`, :attr:`quat`, :attr:`accel`; give the command
    with :meth:`command`, then call :meth:`step` to run to the next control step.

    Args:
        scenario: the scenario (its sensors, rotors, disturbances, limits, outer loop).
        model, data: the model to step (its plant inertia already set) and its data.
        quat0_wxyz, omega0_body: the initial attitude and body rate [rad/s] (default: the
            scenario's ``[initial]``).
        max_steps: physics steps after which the session reports ``completed``.
    """

    def __init__(
        self,
        scenario: Scenario,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        quat0_wxyz: Any = None,
        omega0_body: Any = None,
        max_steps: int | None = None,
    ) -> None:
        self.scenario = scenario
        self.g = _Group([Member(scenario, "agent", None, None)], False, 0, None,
                        agent=(model, data))  # fmt: skip
        self.model, self.data = model, data
        self._law = drivers.law_pointer(drivers.no_law).address  # the drivers' *_at entries
        self._step = drivers.step_fn().address
        self._m_adr, self._d_adr = model._address, data._address
        self._start(quat0_wxyz, omega0_body, max_steps)

    def begin(
        self,
        scenario: Scenario,
        *,
        quat0_wxyz: Any = None,
        omega0_body: Any = None,
        max_steps: int | None = None,
    ) -> None:
        """A new episode on the same model and data: as a new Session of these arguments.

        The caller has reset the data (and set the plant inertia) as for a new Session; the
        loop's arrays are configured again from ``scenario`` (the group is not rebuilt: its
        model facts are read once). ``scenario`` is the session's scenario with another
        ``seed`` (the loop's buffers are sized by the rest of it).

        Raises:
            ValueError: ``scenario`` differs from the session's in more than its seed.
        """
        sf = self.scenario.file
        if scenario.file.model_copy(update={"seed": sf.seed}) != sf:
            raise ValueError("Session.begin: the scenario differs from the session's but its seed")
        g = self.g
        g.members[0] = mem = Member(scenario, "agent", None, None)
        clear_vehicle(g, 0)
        configure_vehicle(g, 0, mem)
        g.vi[0, L.VI_REF_STEP] = 1  # as assign_slots: slot 0 of each window, one per step
        g.ref_constant.clear()
        g.engine_errors.clear()
        g.set_n_max(int(g.n_steps[0]))
        g.time[0] = 0.0  # the time buffer as the group made it
        self.scenario = scenario
        self._start(quat0_wxyz, omega0_body, max_steps)

    def _start(self, quat0_wxyz: Any, omega0_body: Any, max_steps: int | None) -> None:
        """The episode's initial state and length, its forward stages and first readings."""
        g = self.g
        q = g.quad
        if quat0_wxyz is not None:
            q0 = np.asarray(quat0_wxyz, dtype=float)
            g.qpos[0, q.qpos_quat_adr : q.qpos_quat_adr + 4] = q0 / np.linalg.norm(q0)
        if omega0_body is not None:
            g.qvel[0, q.qvel_rot_adr : q.qvel_rot_adr + 3] = np.asarray(omega0_body, dtype=float)
        qn = g.qpos[0, q.qpos_quat_adr : q.qpos_quat_adr + 4]
        g.pos0[0] = site_position(g, 0, rotations.quat_to_matrix(qn))
        if max_steps is not None:
            g.vi[0, L.VI_NSTEPS] = int(max_steps)
            g.set_n_max(int(max_steps))
        mujoco.mj_forward(self.model, self.data)
        self.i = 0
        self.i_end = 0
        self.code = L.OK
        self._advance(resume=False)

    # -- readings of the waiting control step ---------------------------------------------------
    @property
    def gyro(self) -> F64:
        """Gyro reading, body frame [rad/s] (noise and bias included)."""
        return self.g.meas[0, L.MS_GYRO : L.MS_GYRO + 3].copy()

    @property
    def quat(self) -> F64:
        """Attitude the flight computer sees (sensor or estimate), (w, x, y, z)."""
        return self.g.meas[0, L.MS_QUAT : L.MS_QUAT + 4].copy()

    @property
    def accel(self) -> F64:
        """Accelerometer reading (specific force), body frame [m/s^2]."""
        return self.g.meas[0, L.MS_ACCEL : L.MS_ACCEL + 3].copy()

    @property
    def running(self) -> bool:
        """True while the loop waits for a command (no termination yet)."""
        return self.code == L.NEED_COMMAND

    @property
    def termination(self) -> str | None:
        """None while running, else ``completed`` or the failure's name."""
        if self.running:
            return None
        return TERMINATIONS.get(int(self.g.status[0, L.ST_CODE]), "unknown")

    @property
    def message(self) -> str:
        """Detail of the termination."""
        st = self.g.status[0]
        text = describe(int(st[L.ST_CODE]), int(st[L.ST_DETAIL]), st[L.ST_STEP] * self.g.h, "agent")
        if int(st[L.ST_CODE]) == L.MUJOCO_ERROR:
            text = f"{text}: {self.g.engine_errors.get(0, '')}"
        return text

    # -- commands ---------------------------------------------------------------------------------
    def command(self, *, torque_body: Any = None, rotor_thrust: Any = None) -> None:
        """The command of the waiting control step: a body torque [N m] or four thrusts [N].

        Rotor thrusts are given to the loop as the wrench they make (collective and torque,
        through the allocation matrix), which the mixer turns back into the same thrusts when
        they are within the rotors' range.
        """
        out = self.g.out[0]
        out[:] = 0.0
        if rotor_thrust is not None:
            f = np.asarray(rotor_thrust, dtype=float).reshape(4)
            w = self.g.alloc[0] @ f
            out[KA.OUT_THRUST] = w[0]
            out[KA.OUT_HAS_THRUST] = 1.0
            out[KA.OUT_TORQUE : KA.OUT_TORQUE + 3] = w[1:]
        else:
            out[KA.OUT_TORQUE : KA.OUT_TORQUE + 3] = np.asarray(torque_body, dtype=float).reshape(3)

    def step(self) -> None:
        """Apply the command and run to the next control step (or the end)."""
        if self.running:
            self._advance(resume=True)

    def _advance(self, *, resume: bool) -> None:
        g = self.g
        with untimed(blas=False):  # MuJoCo's timer callback off (quad_ctrl.sim.untimed)
            while True:
                if self.i >= self.i_end:  # a new window of disturbance and reference tracks
                    i0 = self.i
                    self.i_end = i0 + g.window
                    g._fill_window(i0, self.i_end)
                    self._args = g.loop_arrays(i0)
                code, self.i = drivers.drive_single_at(
                    self._law, self._step, self._m_adr, self._d_adr, self.i, self.i_end, resume,
                    g.time, g.errbuf, self._args,
                )  # fmt: skip
                resume = False
                if code == L.MUJOCO_ERROR:
                    g.engine_failed()
                if code != L.OK:
                    self.code = code
                    return
