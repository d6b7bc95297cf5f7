"""The loop's compiled kernels are keyed on the whole package's source, not their own file only."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba

import quad_ctrl
from quad_ctrl.controllers import jit, laws
from quad_ctrl.sim import kernel, record


def _independent_stamp() -> str:
    root = Path(quad_ctrl.__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def test_kernels_are_stamped_with_the_package_source_so_an_inlined_file_cannot_go_stale() -> None:
    # post_step inlines record() from another file: numba's own stamp (post_step's file only)
    # would keep a stale kernel after an edit of record.py
    jit.package_stamp.cache_clear()  # the files as they are now (the suite may run on edits)
    stamp = _independent_stamp()
    assert jit.package_stamp() == stamp
    for disp in (kernel.post_step, kernel.pre_step, record.record, laws.hinf_law):
        assert isinstance(disp, numba.core.registry.CPUDispatcher)
        assert disp._cache._impl.locator.get_source_stamp() == stamp, disp


def test_the_written_out_mujoco_limits_are_mujocos() -> None:
    import mujoco

    from quad_ctrl import resources

    assert resources.MJ_MINVAL == mujoco.mjMINVAL
    assert resources.MJ_MAXVAL == mujoco.mjMAXVAL
