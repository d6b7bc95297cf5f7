"""Allocation-free, refcount-free numba kernels: the :func:`kernel` decorator and stack scratch.

The closed loop's per-step code runs for every vehicle and physics step, so its cost is in the
small things. Measured here (``perf`` on the paper run, numba 0.68): with numba's default
runtime (NRT), every array argument and every array view taken by a slice costs an atomic
reference-count increment and decrement, and every ``np.empty`` a heap allocation; together
they were about 15 % of a closed-loop step, most of the loop's own work.

:func:`kernel` compiles with the runtime off (``_nrt=False``): arrays are then borrowed (no
reference counting at all) and cannot be allocated. Temporaries come from the stack instead:
``stack_empty(n)``, ``stack_zeros(n)`` and ``stack_empty2(n, m)`` (literal sizes) return
float64 arrays that live until the function that called them returns. A compiled law
(:mod:`quad_ctrl.controllers.kernel_api`) may use both; a plain ``@numba.njit`` law works too,
at that cost.

Rules inside a :func:`kernel`: no ``np.empty``/``np.zeros``/array expressions that allocate,
no returning an array made inside, sizes of stack arrays written as integer literals, and a
stack array never returned or stored beyond its function.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numba
from llvmlite import ir
from numba import types
from numba.core import caching, cgutils, errors
from numba.extending import intrinsic

__all__ = [
    "function_at",
    "kernel",
    "package_stamp",
    "stack_empty",
    "stack_empty2",
    "stack_zeros",
]

_PACKAGE = Path(__file__).resolve().parent.parent


@cache
def package_stamp() -> str:
    """sha256 of every ``.py`` file of the package (names and contents), once per process.

    numba keys a cached kernel on its own source file only, but the loop's kernels inline
    kernels of other files and freeze the layout's constants: a change in any of them would
    leave a stale compiled kernel behind. Every kernel of the package is therefore keyed on the
    whole package's source (about 1 ms to hash).
    """
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


#: cache folders that passed numba's writability check in this process
_WRITABLE: set[str] = set()


class _PackageStamp:
    """Cache-locator mixin: kernels defined in the package are stamped with the package's hash."""

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        try:
            inside = Path(py_file).resolve().is_relative_to(_PACKAGE)
        except OSError:
            return None
        return super().from_function(py_func, py_file) if inside else None  # type: ignore[misc]

    def get_source_stamp(self) -> str:
        return package_stamp()

    def ensure_cache_path(self) -> None:
        """The cache folder check of numba (make it, write a temporary file) once per folder.

        numba runs it for every decorated function at import, about 70 file creations for the
        package; a folder that passed stays writable for the process (it is only re-made if
        removed since).
        """
        path = self.get_cache_path()
        if path in _WRITABLE and os.path.isdir(path):
            return
        super().ensure_cache_path()  # type: ignore[misc]
        _WRITABLE.add(path)


class _UserProvidedLocator(_PackageStamp, caching.UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR`` when set."""


class _InTreeLocator(_PackageStamp, caching.InTreeCacheLocator):
    """``__pycache__`` beside the source when writable."""


class _UserWideLocator(_PackageStamp, caching.UserWideCacheLocator):
    """The user's cache folder otherwise."""


if os.environ.get("NUMBA_CACHE_LOCATOR_CLASSES") is None:
    caching.CacheImpl._locator_classes[:0] = [
        _UserProvidedLocator,
        _InTreeLocator,
        _UserWideLocator,
    ]


def kernel(fn: Callable[..., Any] | None = None, **options: Any) -> Any:
    """``numba.njit(cache=True, _nrt=False, **options)``: the decorator of the loop's kernels.

    A compilation for a function-object argument (a dispatcher, e.g. a plugin's law handed to
    a driver) is never written to the disk cache: its type is new in every process, so each
    process would add an entry that no later one can use.
    """
    opts = {"cache": True, "_nrt": False, **options}
    if fn is None:
        return lambda f: kernel(f, **options)
    disp = numba.njit(**opts)(fn)
    cache = getattr(disp, "_cache", None)
    if cache is not None and hasattr(cache, "save_overload"):
        save = cache.save_overload

        def save_overload(sig: Any, data: Any) -> None:
            args = sig.args if hasattr(sig, "args") else sig  # a signature or its argument tuple
            if not any(isinstance(t, types.Dispatcher) for t in args):
                save(sig, data)

        cache.save_overload = save_overload
    if cache is not None and hasattr(cache, "_load_overload"):
        cache.load_overload = _light_loader(cache, bool(opts["_nrt"]))
    return disp


def _light_loader(cache: Any, nrt: bool) -> Callable[[Any, Any], Any]:
    """A kernel's ``load_overload`` without numba's full target refresh before the disk read.

    numba refreshes its whole target context before every cache read: it imports and installs
    every lowering registry (``numba.np.arraymath``, which imports ``scipy.linalg``, and some
    200 other modules), 0.4 s of a warm ``quad-ctrl run`` that only loads compiled code. A
    loaded kernel needs none of it: its machine code is linked already, the C helpers and math
    symbols are in place from the context's creation, and what remains is the typing of
    first-class function arguments (the drivers' law and step pointers,
    :mod:`numba.experimental.function_type`) and, for a kernel compiled with the runtime
    (``nrt``: ``kernel(_nrt=True)``), the runtime's symbols (``rtsys.initialize``, which
    compiles them: 15-30 ms, for nothing when no kernel uses them; a kernel that uses them
    and is loaded without them crashes the process). A miss compiles as before (the compiler
    refreshes the context itself); a read that fails any other way is tried again the numba
    way, after the full refresh.
    """
    full = cache.load_overload

    def load_overload(sig: Any, target_context: Any) -> Any:
        try:
            _ready_for_loading(target_context, nrt)
            return cache._load_overload(sig, target_context)
        except Exception:
            return full(sig, target_context)

    return load_overload


_READY: set[tuple[int, bool]] = set()


def _ready_for_loading(target_context: Any, nrt: bool) -> None:
    """What a cached kernel needs of numba before it is loaded and called (once per context)."""
    if (id(target_context), nrt) in _READY:
        return
    import numba.experimental.function_type  # noqa: F401  (typeof of a C function pointer)

    if nrt:
        from numba.core.runtime import rtsys

        rtsys.initialize(target_context)
    _READY.add((id(target_context), nrt))


def _literal(x: Any) -> int:
    if not isinstance(x, types.IntegerLiteral):
        raise errors.RequireLiteralValue(x)
    n = int(x.literal_value)
    if n <= 0:
        raise errors.TypingError(f"stack array sizes must be positive literals, got {n}")
    return n


def _stack_array(shape: tuple[int, ...], zero: bool) -> tuple[types.Array, Any]:
    """Array type and codegen of a C-contiguous float64 array on the caller's stack."""
    count = 1
    for s in shape:
        count *= s
    aryty = types.Array(types.float64, len(shape), "C")

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        from numba.np.arrayobj import make_array, populate_array  # compiling only

        ety = context.get_value_type(types.float64)
        ptr = cgutils.alloca_once(builder, ety, size=count)  # in the entry block
        itemsize = context.get_abi_sizeof(ety)
        if zero:
            cgutils.memset(builder, ptr, cgutils.intp_t(count * itemsize), 0)
        intp = context.get_value_type(types.intp)
        strides, step = [], itemsize
        for s in reversed(shape):
            strides.insert(0, step)
            step *= s
        ary = make_array(aryty)(context, builder)
        populate_array(
            ary,
            data=ptr,
            shape=[intp(s) for s in shape],
            strides=[intp(s) for s in strides],
            itemsize=intp(itemsize),
            meminfo=None,
        )
        return ary._getvalue()

    return aryty, codegen


@intrinsic
def stack_empty(typingctx: Any, n: Any) -> Any:
    """(n,) float64 on the caller's stack, uninitialised; ``n`` an integer literal."""
    aryty, codegen = _stack_array((_literal(n),), False)
    return aryty(n), codegen


@intrinsic
def stack_zeros(typingctx: Any, n: Any) -> Any:
    """(n,) float64 zeros on the caller's stack; ``n`` an integer literal."""
    aryty, codegen = _stack_array((_literal(n),), True)
    return aryty(n), codegen


@intrinsic
def stack_empty2(typingctx: Any, n: Any, m: Any) -> Any:
    """(n, m) float64 on the caller's stack, uninitialised; literal sizes."""
    aryty, codegen = _stack_array((_literal(n), _literal(m)), False)
    return aryty(n, m), codegen


def function_at(sig: Any) -> Any:
    """An intrinsic: the first-class function of type ``sig`` at a C address (an int).

    What numba's unboxing of a ``WrapperAddressProtocol`` argument makes (the C pointer, no
    Python object, no jit entry), built in compiled code: unboxing one costs ~10 us of Python
    per call (it unpickles the signature and calls ``__wrapper_address__``). A kernel that
    takes the address as an ``int`` stays cacheable on disk (no address is frozen into it).
    """
    fnty = types.FunctionType(sig)

    @intrinsic
    def at(typingctx: Any, address: Any) -> Any:
        if not isinstance(address, types.Integer):
            return None

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            voidptr = context.get_value_type(types.voidptr)
            f = cgutils.create_struct_proxy(fnty)(context, builder)
            f.c_addr = builder.inttoptr(args[0], voidptr)
            f.py_addr = ir.Constant(voidptr, None)
            f.jit_addr = ir.Constant(voidptr, None)
            return f._getvalue()

        return fnty(address), codegen

    return at
