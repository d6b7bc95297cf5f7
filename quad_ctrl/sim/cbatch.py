"""MuJoCo's batch C API (``mujoco/mjbatch.h``) through ctypes, callable from numba.

The closed loop of B > 1 vehicles steps an ``mjBatch``: the same engine and numbers as
``mujoco.batch.Batch`` (its Python wrapper, which does not expose the C pointer), but the numba
window driver calls ``mjb_step`` itself, so no Python runs per physics step for a compiled law.

Only what the loop needs is wrapped: make/delete, state components as numpy views of the state
rows, warning counters, expand/set_const/set_models, reset, forward and step.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

__all__ = ["CBatch", "mjb_step"]

_U64 = ctypes.c_uint64
_INT = ctypes.c_int


class _Config(ctypes.Structure):
    _fields_ = [("nthread", ctypes.c_int), ("persistent", ctypes.c_ubyte)]


def _lib() -> ctypes.CDLL:
    pkg = Path(mujoco.__file__).parent
    libs = sorted(pkg.glob("libmujoco.so*")) + sorted(pkg.glob("libmujoco*.dylib"))
    libs += sorted(pkg.glob("mujoco*.dll"))
    if not libs:
        raise ImportError(f"MuJoCo's shared library was not found in {pkg}")
    return ctypes.CDLL(str(libs[0]))


_L = _lib()


def _fn(name: str, restype: Any, *argtypes: Any) -> Any:
    f = getattr(_L, name)
    f.restype = restype
    f.argtypes = list(argtypes)
    return f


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
#: numba-callable: mjb_step(b, ids, nid, nstep, stage) -> failed simulations
mjb_step = _fn("mjb_step", _INT, _U64, _U64, _INT, _INT, _INT)

_STAGE_ACC = int(mujoco.mjtStage.mjSTAGE_ACC)


class CBatch:
    """``nsim`` simulations of a copy of ``model`` on ``nthread`` threads (0: one per CPU).

    ``address`` is the ``mjBatch*`` for numba; :meth:`component` views a state component of
    every row (writable: the simulation's state at its next call).
    """

    def __init__(self, model: mujoco.MjModel, nsim: int, nthread: int = 0) -> None:
        cfg = _Config()
        _default_config(ctypes.byref(cfg))
        cfg.nthread = int(nthread)
        err = ctypes.create_string_buffer(1000)
        self.address = int(_make(model._address, int(nsim), ctypes.byref(cfg), err, 1000) or 0)
        if not self.address:
            raise RuntimeError(f"mjb_makeBatch failed: {err.value.decode(errors='replace')}")
        self.model = model  # the batch holds a copy; this keeps sizes for the views
        self.nsim = int(nsim)
        self.nstate = int(_nstate(self.address))
        self.nthread = int(_nthread(self.address))
        self._models: list[mujoco.MjModel] = []

    def close(self) -> None:
        """Free the batch (views taken from it must not be used afterwards)."""
        if self.address:
            _delete(self.address)
            self.address = 0

    def __del__(self) -> None:
        self.close()

    # -- views ------------------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        """The state rows (nsim, nstate), in mj_getState order (a view)."""
        ptr = ctypes.cast(_state(self.address), ctypes.POINTER(ctypes.c_double))
        return np.ctypeslib.as_array(ptr, shape=(self.nsim, self.nstate))

    def offset(self, bit: mujoco.mjtState) -> tuple[int, int]:
        """(first column, size) of a state component in the state rows."""
        size = _INT(0)
        first = _component(self.address, int(bit), ctypes.byref(size))
        if not first:
            raise ValueError(f"mjb_stateComponent: {bit!r} is not one bit of mjSTATE_INTEGRATION")
        return (first - _state(self.address)) // 8, size.value

    def component(self, bit: mujoco.mjtState) -> np.ndarray:
        """A state component of every row, (nsim, size) (a strided, writable view)."""
        off, size = self.offset(bit)
        return self.state()[:, off : off + size]

    def warning_number(self) -> np.ndarray:
        """Warning counters ``number`` (nsim, mjNWARNING) int32 (a view)."""
        n = self.nsim * int(mujoco.mjtWarning.mjNWARNING) * 2
        ptr = ctypes.cast(_warning(self.address), ctypes.POINTER(ctypes.c_int))
        raw = np.ctypeslib.as_array(ptr, shape=(n,))
        return raw.reshape(self.nsim, int(mujoco.mjtWarning.mjNWARNING), 2)[:, :, 1]

    # -- model ------------------------------------------------------------------------------------
    def expand(self, name: str) -> np.ndarray:
        """Per-simulation values of a float64 model field, (nsim, size) (a view)."""
        size, elem = _INT(0), _INT(0)
        ptr = _expand(self.address, name.encode(), ctypes.byref(size), ctypes.byref(elem))
        if not ptr or elem.value != 8:
            raise ValueError(f"mjb_expand: {name!r} is not an expandable float64 model field")
        arr = ctypes.cast(ptr, ctypes.POINTER(ctypes.c_double))
        return np.ctypeslib.as_array(arr, shape=(self.nsim, size.value))

    def set_const(self) -> None:
        """mj_setConst on each simulation's model."""
        self.check(_set_const(self.address, 0, 0), "mjb_setConst")

    def set_models(self, models: Sequence[mujoco.MjModel]) -> None:
        """Run simulation i on ``models[i]`` (kept alive by the batch object)."""
        self._models = list(models)
        ptrs = (ctypes.c_uint64 * self.nsim)(*[m._address for m in self._models])
        _set_models(self.address, ctypes.addressof(ptrs))

    # -- calls ------------------------------------------------------------------------------------
    def reset(self, keyframe: int) -> None:
        """Every simulation to keyframe ``keyframe``, then the forward stages."""
        keys = (ctypes.c_int * self.nsim)(*([int(keyframe)] * self.nsim))
        self.check(_reset(self.address, 0, 0, ctypes.addressof(keys), _STAGE_ACC), "mjb_reset")

    def forward(self) -> None:
        """mj_forward on every simulation."""
        self.check(_forward(self.address, 0, 0, _STAGE_ACC), "mjb_forward")

    def step(self) -> None:
        """One mj_step of every simulation."""
        self.check(mjb_step(self.address, 0, 0, 1, 0), "mjb_step")

    def check(self, nfail: int, what: str) -> None:
        """Raise RuntimeError naming the first failed simulation if ``nfail`` > 0."""
        if nfail:
            status = ctypes.cast(_status(self.address), ctypes.POINTER(ctypes.c_int))
            bad = [k for k in range(self.nsim) if status[k]]
            msg = _error(self.address, bad[0]).decode(errors="replace") if bad else ""
            raise RuntimeError(f"{what}: {nfail} simulation(s) failed, first {bad[:1]}: {msg}")
