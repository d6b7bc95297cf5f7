"""The one ctypes binding of MuJoCo's C library: checked once, and engine errors trapped.

quad_ctrl calls two things of ``libmujoco`` that the Python binding does not expose as C
pointers: the batch API (``mujoco/mjbatch.h``, :mod:`quad_ctrl.sim.cbatch`) and, for a single
run, ``mj_step`` from compiled code (:mod:`quad_ctrl.sim.drivers`). This module is the only one
that loads the library, and it loads it once:

* the exact file of the installed ``mujoco`` package (``libmujoco.so.<version>`` next to
  ``mujoco/__init__.py``), and only if the Python binding has already loaded that very file
  (``RTLD_NOLOAD``), so both bindings share one engine and one set of handlers;
* only for a ``mujoco.__version__`` in :data:`LAYOUTS`, the versions whose headers the mirrored
  structs were copied from; every mirrored struct's ``ctypes.sizeof`` and field offsets must
  equal the recorded ones, and ``mj_versionString()`` must name the same version;
* :func:`probe`, at first use, writes fields through ctypes and reads them back through the
  Python binding (a batch's config, state rows and warning counters, and a trapped error's
  message against ``mujoco.FatalError``'s).

Anything else raises :class:`~quad_ctrl.errors.MuJoCoBindingError` naming the installed and the
supported versions (the CLI's exit 2), instead of calling into a library of unknown layout.

Engine errors in the single run's ``mj_step`` are trapped by :mod:`quad_ctrl.sim.mjtrap`; the
batch API traps them per simulation itself.
"""

from __future__ import annotations

import ctypes
import os
import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_ctrl.errors import MuJoCoBindingError

__all__ = [
    "LAYOUTS",
    "BatchConfig",
    "LogMessage",
    "WarningStat",
    "check_layouts",
    "check_version",
    "function",
    "library",
    "library_path",
    "probe",
]


class BatchConfig(ctypes.Structure):
    """``mjBatchConfig`` (mjbatch.h)."""

    _fields_ = [("nthread", ctypes.c_int), ("persistent", ctypes.c_ubyte)]


class WarningStat(ctypes.Structure):
    """``mjWarningStat`` (mjdata.h): one warning counter of ``mjb_warning``'s rows."""

    _fields_ = [("lastinfo", ctypes.c_int), ("number", ctypes.c_int)]


class LogMessage(ctypes.Structure):
    """``mjLogMessage`` (mjtype.h): what the trapping log handler reads."""

    _fields_ = [
        ("level", ctypes.c_int),
        ("topic", ctypes.c_int),
        ("subject", ctypes.c_char * 1024),
        ("body", ctypes.c_char_p),
        ("func", ctypes.c_char_p),
        ("file", ctypes.c_char_p),
        ("line", ctypes.c_int),
        ("timestamp", ctypes.c_ubyte),
    ]


_STRUCTS: dict[str, type[ctypes.Structure]] = {
    "mjBatchConfig": BatchConfig,
    "mjWarningStat": WarningStat,
    "mjLogMessage": LogMessage,
}

#: mujoco version -> struct name -> (sizeof [bytes], {field: offset [bytes]}), from its headers
#: (64-bit platforms). A version is supported only once its headers are compared and recorded.
LAYOUTS: dict[str, dict[str, tuple[int, dict[str, int]]]] = {
    "4.0.1": {
        "mjBatchConfig": (8, {"nthread": 0, "persistent": 4}),
        "mjWarningStat": (8, {"lastinfo": 0, "number": 4}),
        "mjLogMessage": (
            1064,
            {
                "level": 0,
                "topic": 4,
                "subject": 8,
                "body": 1032,
                "func": 1040,
                "file": 1048,
                "line": 1056,
                "timestamp": 1060,
            },
        ),
    },
}


def check_version(version: str | None = None) -> str:
    """``mujoco.__version__`` (or ``version``) if the mirrored layouts are recorded for it."""
    v = mujoco.__version__ if version is None else version
    if v not in LAYOUTS:
        raise MuJoCoBindingError(
            f"mujoco {v} is installed, but quad_ctrl's binding of MuJoCo's C library "
            f"(mjbatch.h structs) was written for mujoco {', '.join(sorted(LAYOUTS))}; install a "
            f"supported version (pip install 'mujoco=={max(LAYOUTS)}')"
        )
    return v


def check_layouts(version: str) -> None:
    """Every mirrored struct's ``ctypes.sizeof`` and field offsets equal ``LAYOUTS[version]``."""
    rec = LAYOUTS[version]
    for name, cls in _STRUCTS.items():
        if name not in rec:
            raise MuJoCoBindingError(f"mujoco {version}: no recorded layout of {name}")
        size, offsets = rec[name]
        got = {f[0]: getattr(cls, f[0]).offset for f in cls._fields_}
        if ctypes.sizeof(cls) != size or got != offsets:
            raise MuJoCoBindingError(
                f"mujoco {version}: the ctypes mirror of {name} ({ctypes.sizeof(cls)} bytes, "
                f"offsets {got}) differs from the recorded layout ({size} bytes, offsets "
                f"{offsets}); refusing to call into the library"
            )


def library_path(version: str) -> Path:
    """The file of ``libmujoco`` of mujoco ``version`` in the installed package."""
    pkg = Path(mujoco.__file__).parent
    if sys.platform.startswith("linux"):
        return pkg / f"libmujoco.so.{version}"
    if sys.platform == "darwin":
        return pkg / f"libmujoco.{version}.dylib"
    raise MuJoCoBindingError(
        f"quad_ctrl's MuJoCo C binding supports Linux and macOS, not {sys.platform}"
    )


_LIB: ctypes.CDLL | None = None


def library() -> ctypes.CDLL:
    """The checked ``libmujoco`` the Python binding loaded (loaded here once per process)."""
    global _LIB
    if _LIB is not None:
        return _LIB
    version = check_version()
    check_layouts(version)
    path = library_path(version)
    try:  # RTLD_NOLOAD: only the library already in the process, never a second copy
        lib = ctypes.CDLL(str(path), mode=os.RTLD_NOLOAD)
    except OSError as exc:
        raise MuJoCoBindingError(
            f"mujoco {version}: {path} is not the library the Python binding loaded ({exc})"
        ) from None
    lib.mj_versionString.restype = ctypes.c_char_p
    lib.mj_versionString.argtypes = []
    c_version = lib.mj_versionString().decode()
    if c_version != version:
        raise MuJoCoBindingError(
            f"{path} reports version {c_version}, but mujoco {version} is installed"
        )
    _LIB = lib
    return lib


def function(name: str, restype: Any, *argtypes: Any) -> Any:
    """The library's C function ``name`` with its ctypes signature (numba can call it)."""
    f = getattr(library(), name)
    f.restype = restype
    f.argtypes = list(argtypes)
    return f


# --------------------------------------------------------------------------------------------
# the probe

_PROBED = False
_PROBE_XML = """<mujoco><option integrator="Euler"/><worldbody><body><freejoint/>
<geom size="0.1" mass="1"/></body></worldbody></mujoco>"""


def probe(*, force: bool = False) -> dict[str, Any]:
    """Write fields through ctypes, read them back through the Python binding (once).

    Checks a batch's config (``mjb_nthread``, ``mjb_persistent``), its state rows (qpos) and
    warning counters (lastinfo, number) against ``mjb_getData`` into a Python ``MjData``, and
    the message of a trapped error (``mj_step`` with an invalid integrator) against
    ``mujoco.FatalError``'s for the same call. Returns what was read; raises
    :class:`MuJoCoBindingError` on any difference.
    """
    global _PROBED
    if _PROBED and not force:
        return {}
    from quad_ctrl.sim.cbatch import CBatch
    from quad_ctrl.sim.mjtrap import ERRBUF_LEN, message, trapped_step

    m = mujoco.MjModel.from_xml_string(_PROBE_XML)
    b = CBatch(m, 2, nthread=1, persistent=True)
    try:
        got: dict[str, Any] = {"nthread": b.nthread, "persistent": b.persistent}
        qpos = b.component(mujoco.mjtState.mjSTATE_QPOS)
        qpos[1, :3] = (0.25, -0.5, 0.75)
        w = int(mujoco.mjtWarning.mjWARN_BADQACC)
        raw = b.warnings()  # ctypes WarningStat, (nsim * mjNWARNING)
        nw = int(mujoco.mjtWarning.mjNWARNING)
        raw[nw + w].lastinfo, raw[nw + w].number = 17, 3
        d = mujoco.MjData(m)
        b.get_data(1, d)
        got.update(
            qpos=tuple(float(x) for x in d.qpos[:3]),
            warning=(int(d.warning[w].lastinfo), int(d.warning[w].number)),
            number_view=int(b.warning_number()[1, w]),
        )
    finally:
        b.close()
    want = {"nthread": 1, "persistent": True, "qpos": (0.25, -0.5, 0.75), "warning": (17, 3),
            "number_view": 3}  # fmt: skip
    bad = m.__copy__()
    bad.opt.integrator = 99
    expect = ""
    try:
        mujoco.mj_step(bad, mujoco.MjData(bad))
    except mujoco.FatalError as exc:
        expect = str(exc)
    d = mujoco.MjData(bad)
    buf, t = np.zeros(ERRBUF_LEN, np.uint8), np.zeros(1)
    rc = trapped_step()(bad._address, d._address, buf.ctypes.data, t.ctypes.data)
    mujoco.mj_resetData(bad, d)
    got["trapped"], want["trapped"] = (rc, message(buf)), (1, expect)
    if got != want:
        raise MuJoCoBindingError(
            f"mujoco {mujoco.__version__}: the ctypes binding reads {got}, the Python binding "
            f"{want}; refusing to use the C library"
        )
    _PROBED = True
    return got
