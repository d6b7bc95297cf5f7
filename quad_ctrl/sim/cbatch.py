"""MuJoCo's batch C API (``mujoco/mjbatch.h``) through ctypes, callable from numba.

The closed loop of B > 1 vehicles steps an ``mjBatch``: the same engine and numbers as
``mujoco.batch.Batch`` (its Python wrapper, which does not expose the C pointer), but the numba
window driver calls ``mjb_step`` itself, so no Python runs per physics step for a compiled law.
The library and the mirrored structs come from :mod:`quad_ctrl.sim.mjbinding` (checked there).

Only what the loop needs is wrapped: make/delete, state components as numpy views of the state
rows, warning counters, per-simulation status and errors, expand/set_const/set_models, reset,
forward and step. An engine error inside a call is trapped per simulation by the batch API
itself (``setjmp`` in ``libmujoco``): the call returns the number of failed simulations, and
:meth:`CBatch.errors` names them. After :meth:`CBatch.close` every method raises
:class:`BatchClosedError` (views taken before must not be used).
"""

from __future__ import annotations

import ctypes
import functools
import re
from collections.abc import Sequence

import mujoco
import numpy as np

from quad_ctrl.sim.mjbinding import BatchConfig as _Config
from quad_ctrl.sim.mjbinding import WarningStat
from quad_ctrl.sim.mjbinding import function as _fn

__all__ = ["BatchClosedError", "CBatch", "EngineError", "is_engine_error", "mjb_step"]

_U64 = ctypes.c_uint64
_INT = ctypes.c_int


class EngineError(RuntimeError):
    """MuJoCo raised an error in some simulations of a batch call (set-up: reset, forward).

    Attributes:
        errors: simulation index -> MuJoCo's message.
    """

    def __init__(self, what: str, errors: dict[int, str]) -> None:
        first = next(iter(errors.items()), (-1, ""))
        super().__init__(
            f"{what}: {len(errors)} simulation(s) failed, first {first[0]}: {first[1]}"
            if errors
            else what
        )
        self.errors = errors


def is_engine_error(exc: BaseException) -> bool:
    """Whether MuJoCo's engine raised (``mju_error``) ``exc``.

    Through the Python binding (``mujoco.FatalError``), a batch (:class:`EngineError`), or the
    compiler, which reports an engine error inside it as a ValueError "... engine error: ...".
    """
    return isinstance(exc, (mujoco.FatalError, EngineError)) or "engine error" in str(exc)


class BatchClosedError(RuntimeError):
    """A method of a :class:`CBatch` was called after :meth:`CBatch.close`."""


_default_config = _fn("mjb_defaultConfig", None, ctypes.POINTER(_Config))
_make = _fn("mjb_makeBatch", _U64, _U64, _INT, ctypes.POINTER(_Config), ctypes.c_char_p, _INT)
_delete = _fn("mjb_deleteBatch", None, _U64)
_nstate = _fn("mjb_nstate", _INT, _U64)
_nthread = _fn("mjb_nthread", _INT, _U64)
_state = _fn("mjb_state", _U64, _U64)
_component = _fn("mjb_stateComponent", _U64, _U64, _INT, ctypes.POINTER(_INT))
_warning = _fn("mjb_warning", _U64, _U64)
_expand = _fn("mjb_expand", _U64, _U64, ctypes.c_char_p, ctypes.POINTER(_INT), ctypes.POINTER(_INT))
_set_const = _fn("mjb_setConst", _INT, _U64, _U64, _INT)
_set_models = _fn("mjb_setModels", None, _U64, _U64)
_reset = _fn("mjb_reset", _INT, _U64, _U64, _INT, _U64, _INT)
_forward = _fn("mjb_forward", _INT, _U64, _U64, _INT, _INT)
_status = _fn("mjb_status", _U64, _U64)
_error = _fn("mjb_error", ctypes.c_char_p, _U64, _INT)
_persistent = _fn("mjb_persistent", _INT, _U64)
_get_data = _fn("mjb_getData", None, _U64, _INT, _U64)
#: numba-callable: mjb_step(b, ids, nid, nstep, stage) -> failed simulations
mjb_step = _fn("mjb_step", _INT, _U64, _U64, _INT, _INT, _INT)

_STAGE_ACC = int(mujoco.mjtStage.mjSTAGE_ACC)


@functools.cache
def _data_sizes() -> tuple[str, ...]:
    """The model sizes that shape mjData's arrays (from mujoco's introspection of mjData)."""
    from mujoco.introspect import structs

    m = mujoco.MjModel.from_xml_string("<mujoco/>")
    names = {"narena"}
    for f in structs.STRUCTS["mjData"].fields:
        for ext in getattr(f, "array_extent", None) or ():
            if isinstance(ext, str):
                names.update(n for n in re.findall(r"n[a-z_]+", ext) if hasattr(m, n))
    return tuple(sorted(names))


def _sizes(m: mujoco.MjModel) -> tuple[int, ...]:
    """The sizes of ``m`` that make an mjData's layout (``mjb_setModels``'s check)."""
    return tuple(int(getattr(m, n)) for n in _data_sizes())


class CBatch:
    """``nsim`` simulations of a copy of ``model`` on ``nthread`` threads (0: one per CPU).

    ``address`` is the ``mjBatch*`` for numba; :meth:`component` views a state component of
    every row (writable: the simulation's state at its next call). ``persistent``: one mjData
    per simulation (the loop uses the default, one per thread).
    """

    def __init__(
        self, model: mujoco.MjModel, nsim: int, nthread: int = 0, *, persistent: bool = False
    ) -> None:
        cfg = _Config()
        _default_config(ctypes.byref(cfg))
        cfg.nthread = int(nthread)
        cfg.persistent = int(persistent)
        err = ctypes.create_string_buffer(1000)
        self._address = int(_make(model._address, int(nsim), ctypes.byref(cfg), err, 1000) or 0)
        if not self._address:
            raise EngineError(f"mjb_makeBatch failed: {err.value.decode(errors='replace')}", {})
        self.model = model  # the batch holds a copy; this keeps sizes for the views
        self.nsim = int(nsim)
        self.nstate = int(_nstate(self._address))
        self.nthread = int(_nthread(self._address))
        self.persistent = bool(_persistent(self._address))
        self._models: list[mujoco.MjModel] = []

    @property
    def address(self) -> int:
        """The ``mjBatch*`` (raises :class:`BatchClosedError` once closed)."""
        if not self._address:
            raise BatchClosedError("the mjBatch was closed: it cannot be used any more")
        return self._address

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return not self._address

    def close(self) -> None:
        """Free the batch (idempotent; views taken from it must not be used afterwards)."""
        if self._address:
            _delete(self._address)
            self._address = 0

    def __del__(self) -> None:
        if getattr(self, "_address", 0) and callable(_delete):  # not at interpreter exit
            self.close()

    # -- views ------------------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        """The state rows (nsim, nstate), in mj_getState order (a view)."""
        ptr = ctypes.cast(_state(self.address), ctypes.POINTER(ctypes.c_double))
        return np.ctypeslib.as_array(ptr, shape=(self.nsim, self.nstate))

    def offset(self, bit: mujoco.mjtState) -> tuple[int, int]:
        """(first column, size) of a state component in the state rows."""
        c = int(bit)
        if c <= 0 or c & (c - 1) or not c & int(mujoco.mjtState.mjSTATE_INTEGRATION):
            # checked here: MuJoCo's own check is an mju_error, which would end the process
            raise ValueError(f"mjb_stateComponent: {bit!r} is not one bit of mjSTATE_INTEGRATION")
        size = _INT(0)
        first = _component(self.address, c, ctypes.byref(size))
        return (first - _state(self.address)) // 8, size.value

    def component(self, bit: mujoco.mjtState) -> np.ndarray:
        """A state component of every row, (nsim, size) (a strided, writable view)."""
        off, size = self.offset(bit)
        return self.state()[:, off : off + size]

    def warnings(self) -> ctypes.Array[WarningStat]:
        """The warning counters as ctypes structs, (nsim * mjNWARNING), row-major (writable)."""
        n = self.nsim * int(mujoco.mjtWarning.mjNWARNING)
        return (WarningStat * n).from_address(_warning(self.address))

    def status(self) -> np.ndarray:
        """Each simulation's status of the last call, (nsim,) int32: nonzero if it failed."""
        ptr = ctypes.cast(_status(self.address), ctypes.POINTER(ctypes.c_int))
        return np.ctypeslib.as_array(ptr, shape=(self.nsim,))

    def error(self, sim: int) -> str:
        """MuJoCo's message of simulation ``sim``'s last call ("" if it did not fail)."""
        return (_error(self.address, int(sim)) or b"").decode(errors="replace")

    def errors(self) -> dict[int, str]:
        """Failed simulation -> MuJoCo's message, of the last call."""
        return {int(k): self.error(k) for k in np.flatnonzero(self.status())}

    def get_data(self, sim: int, data: mujoco.MjData) -> None:
        """Simulation ``sim``'s state into ``data`` (``mjb_getData``; the batch's sizes)."""
        if data.nbuffer != mujoco.MjData(self.model).nbuffer:
            raise ValueError("get_data: the MjData's sizes differ from the batch's")
        _get_data(self.address, int(sim), data._address)

    def warning_number(self) -> np.ndarray:
        """Warning counters ``number`` (nsim, mjNWARNING) int32 (a view)."""
        n = self.nsim * int(mujoco.mjtWarning.mjNWARNING) * 2
        ptr = ctypes.cast(_warning(self.address), ctypes.POINTER(ctypes.c_int))
        raw = np.ctypeslib.as_array(ptr, shape=(n,))
        return raw.reshape(self.nsim, int(mujoco.mjtWarning.mjNWARNING), 2)[:, :, 1]

    # -- model ------------------------------------------------------------------------------------
    def expand(self, name: str) -> np.ndarray:
        """Per-simulation values of a float64 model field, (nsim, size) (a view)."""
        if self._models:  # MuJoCo's check is an mju_error (the process would end)
            raise ValueError("mjb_expand: the batch runs on caller models (set_models)")
        size, elem = _INT(0), _INT(0)
        ptr = _expand(self.address, name.encode(), ctypes.byref(size), ctypes.byref(elem))
        if not ptr or elem.value != 8:
            raise ValueError(f"mjb_expand: {name!r} is not an expandable float64 model field")
        arr = ctypes.cast(ptr, ctypes.POINTER(ctypes.c_double))
        return np.ctypeslib.as_array(arr, shape=(self.nsim, size.value))

    def set_const(self, ids: Sequence[int] | None = None) -> None:
        """mj_setConst on each simulation's model (``ids``: on those simulations only)."""
        if self._models:
            raise ValueError("mjb_setConst: the batch runs on caller models (set_models)")
        ptr, nid, _keep = self._ids(ids)
        if nid >= 0:
            self.check(_set_const(self.address, ptr, nid), "mjb_setConst")

    def set_models(self, models: Sequence[mujoco.MjModel]) -> None:
        """Run simulation i on ``models[i]`` (kept alive by the batch object).

        Each model must give mjData the batch model's layout (MuJoCo's check is an mju_error,
        which would end the process, so it is made here first: equal sizes and arena).
        """
        ms = list(models)
        if len(ms) != self.nsim:
            raise ValueError(f"set_models: {len(ms)} models for {self.nsim} simulations")
        ref = self.model
        for k, m in enumerate(ms):
            same = _sizes(m) == _sizes(ref) and m.opt.enableflags == ref.opt.enableflags
            if m is not ref and not same:
                raise ValueError(f"set_models: model {k} does not give mjData the batch's layout")
        self._models = ms
        ptrs = (ctypes.c_uint64 * self.nsim)(*[m._address for m in self._models])
        _set_models(self.address, ctypes.addressof(ptrs))

    # -- calls ------------------------------------------------------------------------------------
    def _ids(self, ids: Sequence[int] | None) -> tuple[int, int, object]:
        """(pointer, count, owner) of a C int array of simulation ids; (0, 0): all of them."""
        if ids is None:
            return 0, 0, None
        sel = [int(k) for k in ids]
        if any(not 0 <= k < self.nsim for k in sel):
            raise ValueError(f"simulation ids {sel} are not all in [0, {self.nsim})")
        arr = (ctypes.c_int * max(len(sel), 1))(*sel)
        return (ctypes.addressof(arr), len(sel), arr) if sel else (0, -1, arr)

    def reset(self, keyframe: int, ids: Sequence[int] | None = None) -> None:
        """Every simulation (``ids``: those) to keyframe ``keyframe``, then the forward stages."""
        if not -1 <= keyframe < self.model.nkey:
            raise ValueError(f"mjb_reset: keyframe {keyframe} is not in [-1, {self.model.nkey})")
        ptr, nid, _keep = self._ids(ids)
        if nid < 0:
            return
        keys = (ctypes.c_int * self.nsim)(*([int(keyframe)] * self.nsim))  # per sim or per id
        self.check(_reset(self.address, ptr, nid, ctypes.addressof(keys), _STAGE_ACC), "mjb_reset")

    def forward(self, ids: Sequence[int] | None = None) -> None:
        """mj_forward on every simulation (``ids``: on those only)."""
        ptr, nid, _keep = self._ids(ids)
        if nid < 0:
            return
        self.check(_forward(self.address, ptr, nid, _STAGE_ACC), "mjb_forward")

    def step(self) -> None:
        """One mj_step of every simulation."""
        self.check(mjb_step(self.address, 0, 0, 1, 0), "mjb_step")

    def check(self, nfail: int, what: str) -> None:
        """Raise :class:`EngineError` naming the failed simulations if ``nfail`` > 0."""
        if nfail:
            raise EngineError(what, self.errors())
