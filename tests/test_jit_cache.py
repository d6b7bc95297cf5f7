"""The loop's compiled kernels are keyed on the whole package's source, not their own file only."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba
import pytest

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


@pytest.mark.slow
@pytest.mark.parametrize("nrt", [False, True])
def test_a_kernel_loaded_from_the_disk_cache_runs_with_and_without_the_runtime(
    tmp_path: Path, nrt: bool
) -> None:
    """The light loader skips the runtime's set-up only for kernels compiled without it.

    A kernel compiled with ``_nrt=True`` allocates (``np.arange``) and needs the runtime's
    symbols when it is loaded in a fresh process; without them the load would not link.
    """
    import os
    import sys

    from tests.conftest import run_cli

    mod = tmp_path / "cached_kernel_mod.py"
    body = "np.arange(n).sum()" if nrt else "n * (n - 1) // 2"
    mod.write_text(
        "import numpy as np\n"
        "from quad_ctrl.controllers.jit import kernel\n"
        f"@kernel(_nrt={nrt})\n"
        f"def total(n):\n    return {body}\n"
    )
    code = "import cached_kernel_mod as m\nprint(m.total(10**6), len(m.total.stats.cache_hits))\n"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=os.pathsep.join(
        [str(tmp_path), str(Path(quad_ctrl.__file__).parents[1])]))  # fmt: skip
    first = run_cli([sys.executable, "-c", code], env=env, cwd=tmp_path)
    second = run_cli([sys.executable, "-c", code], env=env, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert second.returncode == 0, second.stderr
    assert first.stdout.split() == ["499999500000", "0"]  # compiled
    assert second.stdout.split() == ["499999500000", "1"]  # loaded from the cache
