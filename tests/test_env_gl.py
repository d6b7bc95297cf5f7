"""MUJOCO_GL is chosen only when something renders (issue 24: EGL beside triton segfaults).

Run in a fresh interpreter without MUJOCO_GL (the suite's conftest sets it for itself): importing
quad_ctrl and stepping the RL environments sets no MUJOCO_GL and loads no EGL library; the first
render then selects EGL and draws a real image headless.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from conftest import run_cli

pytest.importorskip("gymnasium")

ROOT = Path(__file__).resolve().parents[1]

_PROBE = r"""
import os
import numpy as np
import quad_ctrl, quad_ctrl.env, quad_ctrl.gym_env, quad_ctrl.vector_env
from quad_ctrl.gym_env import AttitudeEnv
def egl_loaded():
    return "libEGL" in open("/proc/self/maps").read()
env = AttitudeEnv("paper", time_limit=0.01, render_mode="rgb_array", width=48, height=32)
env.reset(seed=0)
env.step(np.zeros(3, dtype=np.float32))
print("before", os.environ.get("MUJOCO_GL"), egl_loaded())
img = env.render()
print("after", os.environ.get("MUJOCO_GL"), egl_loaded(), img.shape, int(img.std() > 1.0))
"""


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc/self/maps (Linux)")
@pytest.mark.slow
def test_no_gl_backend_until_the_first_render_then_egl():
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["PYTHONPATH"] = str(ROOT)
    out = run_cli([sys.executable, "-c", _PROBE], env=env)
    assert out.returncode == 0, out.stderr
    lines = dict(ln.split(" ", 1) for ln in out.stdout.splitlines())
    assert lines["before"] == "None False"  # imported and stepped: no MUJOCO_GL, no EGL loaded
    assert lines["after"] == "egl True (32, 48, 3) 1"  # rendered headless through EGL
    assert "GLFWError" not in out.stderr and "DISPLAY" not in out.stderr  # dm_control kept quiet
