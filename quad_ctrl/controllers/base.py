"""The controller contract: typed parameters, batched observations in, body torque out.

A controller sees only what a flight computer would: the IMU's gyro and accelerometer, the
attitude quaternion sensor, the torque actually applied over the previous control period, the
attitude reference and the control period. It never reads MuJoCo's qpos/qvel.

Every array carries a leading batch axis ``B`` (``B = 1`` for a single run) so the same code
can be evaluated for many vehicles at once.

A controller may log signals of its own (a sliding variable, an estimate, an error norm): it
declares them by name on the class (``extra_signals``, optionally ``extra_units``), returns
them from ``compute`` as ``Command(extra={name: (B,) array})``, and its compiled form writes
them to ``out[OUT_EXTRA + j]`` (:mod:`quad_ctrl.controllers.kernel_api`). The loop records
them per control step like its own signals: CSV columns ``extra_<name>`` and the recording's
``/<label>/extra/<name>`` entities.
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from quad_ctrl.controllers.kernel_api import CompiledLaw

__all__ = [
    "EXTRA_PREFIX",
    "MAX_EXTRA_SIGNALS",
    "Command",
    "CompiledLaw",
    "Controller",
    "ControllerParams",
    "Observation",
    "check_extra_signals",
    "extra_values",
    "is_signal_name",
]

F64 = NDArray[np.float64]

#: most extra signals a controller may declare
MAX_EXTRA_SIGNALS = 16
#: prefix of their CSV columns (no fixed column begins with it: they can never clash)
EXTRA_PREFIX = "extra_"
#: a signal's name: a letter, then letters, digits or '_' (at most 32 characters)
_EXTRA_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
#: longest unit text [characters]
_MAX_UNIT = 32
#: integers up to this magnitude are exact in float64 (53-bit significand)
_EXACT_INT = 2**53


class ControllerParams(BaseModel):
    """Base of every controller's parameter schema (strict: no coercion, no unknown keys).

    Subclasses declare fields with units in their descriptions; the scenario loader validates
    the scenario's ``[controllers.<label>]`` table against it.
    """

    model_config = ConfigDict(
        strict=True,
        extra="forbid",
        frozen=True,
        allow_inf_nan=False,
        populate_by_name=False,
        defer_build=True,
    )


@dataclass(frozen=True, slots=True)
class Observation:
    """What a controller receives at one control step (arrays with leading batch axis B).

    Attributes:
        gyro_body: (B, 3) body angular rate from the gyro [rad/s].
        quat_wxyz: (B, 4) attitude from the quaternion sensor, body to world.
        accel_body: (B, 3) specific force from the accelerometer [m/s^2].
        torque_applied_body: (B, 3) torque actually applied over the previous control period
            (after saturation) [N m]; zeros at the first step.
        quat_ref_wxyz: (B, 4) attitude reference (identity by default).
        dt: control period [s].
        t: simulation time of this control step [s].
        omega_ref_body: (B, 3) body-rate feed-forward of the reference [rad/s] (zeros for a
            constant reference).
        alpha_ref_body: (B, 3) angular-acceleration feed-forward [rad/s^2] (zeros likewise).
    """

    gyro_body: F64
    quat_wxyz: F64
    accel_body: F64
    torque_applied_body: F64
    quat_ref_wxyz: F64
    dt: float
    t: float
    omega_ref_body: F64 | None = None
    alpha_ref_body: F64 | None = None


@dataclass(frozen=True, slots=True)
class Command:
    """A controller's output: a body torque, or body rates for the runner's inner rate loop.

    Attributes:
        torque_body: (B, 3) requested body torque [N m] (None when ``rate_body`` is given).
        dhat_body: (B, 3) disturbance estimate [N m], or None without an observer.
        rate_body: (B, 3) body-rate command [rad/s]; the runner's inner rate loop turns it into
            torque, tau = J_rate k_rate (rate_body - gyro) (``[rate_loop]`` of the scenario).
        thrust: (B,) collective thrust [N] overriding the scenario's (fixed or altitude-hold)
            collective for rotor actuation, or None.
        extra: the controller's extra signals, name -> (B,) array (units as the class
            declares), exactly the names of :attr:`Controller.extra_signals`; None when it
            declares none. Logged per control step, never fed back into the loop.
    """

    torque_body: F64 | None = None
    dhat_body: F64 | None = None
    rate_body: F64 | None = None
    thrust: F64 | None = None
    extra: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        if (self.torque_body is None) == (self.rate_body is None):
            raise ValueError("a Command needs exactly one of torque_body and rate_body")
        if self.extra is not None and not isinstance(self.extra, Mapping):
            got = type(self.extra).__name__
            raise TypeError(f"Command.extra must be a mapping name -> (B,) array, got {got}")


def is_signal_name(name: str) -> bool:
    """True for a valid extra signal name: a letter, then letters, digits or '_' (<= 32)."""
    return _EXTRA_NAME.fullmatch(name) is not None


def check_extra_signals(cls: type) -> tuple[tuple[str, ...], tuple[str | None, ...]]:
    """The (names, units) of a controller class's extra signals; ValueError if ill-declared.

    Both are sequences (a tuple or a list) of str. Names: each a letter then letters, digits
    or '_' (at most 32 characters), unique even ignoring case, at most
    :data:`MAX_EXTRA_SIGNALS`; their CSV columns ``extra_<name>`` cannot clash with a fixed
    column (none begins with ``extra_``). Units: ``extra_units`` empty (None each: not
    declared) or one printable text of at most 32 characters per name.
    """
    who = f"controller class {getattr(cls, '__qualname__', cls)!s}"
    names, units = getattr(cls, "extra_signals", ()), getattr(cls, "extra_units", ())
    for key, value in (("extra_signals", names), ("extra_units", units)):
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise ValueError(
                f"{who}: {key} must be a sequence (tuple or list) of strings, got {value!r:.60}"
            )
        for v in value:
            if not isinstance(v, str):
                raise ValueError(f"{who}: {key} must hold strings, got {v!r:.40}")
    if len(names) > MAX_EXTRA_SIGNALS:
        raise ValueError(
            f"{who}: extra_signals declares {len(names)} signals, at most {MAX_EXTRA_SIGNALS}"
        )
    seen: dict[str, str] = {}  # lower-cased name -> the name as declared
    for n in names:
        if not is_signal_name(n):
            raise ValueError(
                f"{who}: extra signal {n!r:.40} is not a name (a letter, then letters, digits "
                "or '_', at most 32 characters)"
            )
        if n in seen.values():
            raise ValueError(f"{who}: extra signal {n!r} is declared twice in extra_signals")
        if n.lower() in seen:  # extra_S_x and extra_s_x merge where case is ignored
            raise ValueError(
                f"{who}: extra signals {seen[n.lower()]!r} and {n!r} differ only in case (their "
                "CSV columns would merge in tools and file systems that ignore case)"
            )
        seen[n.lower()] = n
    if units and len(units) != len(names):
        raise ValueError(
            f"{who}: extra_units has {len(units)} entries for {len(names)} extra_signals "
            f"{tuple(names)!r:.80} (one unit per signal, or none)"
        )
    for n, u in zip(names, units, strict=False):
        if not u.isprintable() or len(u) > _MAX_UNIT or "," in u:
            raise ValueError(
                f"{who}: the unit of extra signal {n!r} ({u!r:.40}) must be printable, without "
                f"commas, at most {_MAX_UNIT} characters"
            )
    return tuple(names), tuple(units) if units else (None,) * len(names)


def extra_values(name: str, value: Any, n: int) -> F64:
    """A returned extra signal as the float64 (n,) array the log holds, or ValueError.

    The log stores float64 and writes it exactly (17 digits), so a value is taken only if it
    converts to float64 without change, and refused otherwise (the message names the signal;
    the loop adds the controller):

    * real numbers only: bool (logged 0 / 1), integers, floats; not complex (the imaginary part
      would be dropped), text or objects;
    * every float16 / float32 value is exact in float64 (it is logged as that exact value:
      ``float16(0.1)`` is 0.0999755859375); a longer float (longdouble) must round-trip;
    * an integer beyond 2**53 must be exactly representable (``int64(2**63 - 1)`` is not: it
      would be logged as 9.223372036854776e18), so a counter or a hash is never rounded;
    * a numpy masked array with masked entries is refused: the log has no missing values, and
      logging the data under the mask would present it as measured (fill it first,
      ``np.ma.filled(v, fill)``, with the value that means "missing" to you).

    Args:
        name: the signal's declared name (for messages).
        value: what ``Command.extra[name]`` holds (an array-like).
        n: the batch size B.

    Returns:
        (n,) float64 array, equal to ``value`` element for element.
    """
    if isinstance(value, np.ma.MaskedArray):
        masked = int(np.count_nonzero(np.ma.getmaskarray(value)))
        if masked:
            raise ValueError(
                f"returned extra signal {name!r} as a masked array with {masked} masked "
                "value(s); the log holds no missing values (fill them, np.ma.filled(v, fill))"
            )
        value = np.ma.getdata(value)
    raw = np.asarray(value)
    if raw.dtype.kind not in "biuf":  # complex (its imaginary part), text, objects
        raise ValueError(
            f"returned extra signal {name!r} of dtype {raw.dtype}, expected real numbers"
        )
    v = raw.astype(np.float64)
    if v.shape != (n,):
        raise ValueError(f"returned extra signal {name!r} of shape {v.shape}, expected ({n},)")
    inexact: Any = None
    if raw.dtype.kind in "iu" and raw.dtype.itemsize > 4:  # int32 and narrower are all exact
        big = np.flatnonzero((raw > _EXACT_INT) | (raw < -_EXACT_INT))
        bad = [i for i in big if int(v[i]) != int(raw[i])]  # exact integer comparison
        inexact = raw[bad[0]] if bad else None
    elif raw.dtype.kind == "f" and raw.dtype.itemsize > 8:  # longdouble: must round-trip
        bad_f = np.flatnonzero((v.astype(raw.dtype) != raw) & ~np.isnan(raw))
        inexact = raw[bad_f[0]] if bad_f.size else None
    if inexact is not None:
        raise ValueError(
            f"returned extra signal {name!r} holding {inexact!s} ({raw.dtype}), which float64 "
            f"cannot hold exactly (it would be logged as {float(inexact)!r}); the log is "
            "float64: return floats, or integers of magnitude at most 2**53"
        )
    return v


class Controller(ABC):
    """Base class of attitude controllers.

    Subclasses set ``Params`` (a :class:`ControllerParams` subclass) and implement
    :meth:`reset` and :meth:`compute`. Register with
    ``@CONTROLLERS.register("name")`` or the ``quad_ctrl.controllers`` entry-point group.

    Args:
        params: validated parameters.
        dt: control period [s].
        batch_size: number of vehicles evaluated together.
    """

    Params: ClassVar[type[ControllerParams]] = ControllerParams
    #: True if the controller estimates the disturbance (``Command.dhat_body`` is set).
    has_observer: ClassVar[bool] = False
    #: Parameters a generic test (or a user trying the plugin) can build the controller with,
    #: e.g. ``{"kp": 0.8, "kd": 0.1}``; a plugin whose ``Params`` has required keys should declare
    #: them. ``None``: none declared (quad_ctrl's own test suite then skips generic plugin tests).
    example_params: ClassVar[dict[str, Any] | None] = None
    #: names of the controller's own signals, logged per control step (CSV ``extra_<name>``,
    #: recording ``/<label>/extra/<name>``): ``compute`` returns them as ``Command.extra``,
    #: the compiled law writes signal j to ``out[OUT_EXTRA + j]`` (checked by
    #: :func:`check_extra_signals` when the class is defined and when a run is set up).
    extra_signals: ClassVar[tuple[str, ...]] = ()
    #: their units, one text per name (e.g. ``("rad", "N m")``), or () for undeclared.
    extra_units: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        names, _ = check_extra_signals(cls)  # a bad declaration fails where it is defined
        if "extra_signals" in vars(cls):
            cls.extra_signals = names  # a list, as users write it, kept as the tuple it means
        if "extra_units" in vars(cls):
            cls.extra_units = tuple(cls.extra_units)

    def __init__(self, params: ControllerParams, *, dt: float, batch_size: int = 1) -> None:
        if not isinstance(params, self.Params):
            raise TypeError(f"{type(self).__name__} needs {self.Params.__name__}")
        self.params = params
        self.dt = float(dt)
        self.batch_size = int(batch_size)

    @abstractmethod
    def reset(self) -> None:
        """Forget all internal state (called before every run)."""

    @abstractmethod
    def compute(self, obs: Observation) -> Command:
        """The command for one control step."""

    def nominal_inertia(self) -> F64 | None:
        """The controller's model of the diagonal inertia [kg m^2] (x, y, z), if it has one."""
        return None

    def compiled(self) -> CompiledLaw | None:
        """The law as a numba kernel (:mod:`quad_ctrl.controllers.kernel_api`), or None.

        With a kernel the closed loop runs the law inside its compiled code (no Python per
        step); without one it calls :meth:`compute` once per control step for the whole batch.
        """
        return None
