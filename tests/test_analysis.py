"""Robustness analysis: the L2 gain of a known linear case, the HJI terms, the analyze command."""

import json

import numpy as np
import pytest
from conftest import PAPER
from scipy.spatial.transform import Rotation

from quad_ctrl import load_scenario, parse_scenario
from quad_ctrl.analysis import hji_value, l2_gain_search, linear_axis_gain
from quad_ctrl.cli import main
from quad_ctrl.rotations import quat_to_matrix, vee_y

LINEAR = """
seed = 0
duration = 40.0
[physics]
timestep = 0.001
[control]
period = 0.001
[vehicle]
mount = "stand"
actuation = "torque"
[controllers.h]
controller = "hinf"
a = 0.08
b = 0.1
inertia_nominal = [0.0042, 0.0042, 0.0084]
"""


def test_empirical_l2_gain_matches_the_closed_form_hinf_norm():
    # plant = the controller's J, 1 mN m: the linear regime, where the gain is |G(j w)|
    sc = parse_scenario(LINEAR, "linear.toml")
    freqs = np.array([0.5, 1.0, 1.6, 2.5, 4.0])
    res = l2_gain_search(sc, "h", freqs, 0.001, 40.0)
    gx = np.array(res["gain_per_axis"])[:, 0]
    expected = linear_axis_gain(0.08, 0.1, 0.0042, 2 * np.pi * freqs)
    np.testing.assert_allclose(gx, expected, rtol=0.03)
    w = np.logspace(-2, 3, 20000)
    hinf_norm = linear_axis_gain(0.08, 0.1, 0.0042, w).max()
    assert res["worst_gain"] <= hinf_norm * 1.03
    assert np.argmax(gx) == np.argmax(expected)


def _v(params, j, r, w):
    y = vee_y(r)
    return 0.5 * (
        params.c_effective * np.sum(y * y, -1)
        - 2 * params.b * np.sum(y * (j * w), -1)
        + params.a * np.sum(w * (j * w), -1)
    )


def test_hji_terms_against_finite_differences():
    sc = load_scenario(PAPER)
    p = sc.controller("hinf").params
    j = np.array(p.inertia_nominal)
    rng = np.random.default_rng(0)
    q = Rotation.random(50, random_state=1).as_quat()[:, [3, 0, 1, 2]]
    w = rng.normal(0, 1, (50, 3))
    hv = hji_value(p, j, q, w)
    # rebuild H from V by finite differences along the drift (u = d = 0) and the input direction
    eps = 1e-6
    r = quat_to_matrix(q)
    s = np.zeros((50, 3, 3))
    s[:, 0, 1], s[:, 0, 2], s[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    s[:, 1, 0], s[:, 2, 0], s[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    wdot = -np.cross(w, j * w) / j
    vxf = (
        _v(p, j, r + eps * r @ s, w + eps * wdot) - _v(p, j, r - eps * r @ s, w - eps * wdot)
    ) / (2 * eps)
    vxg = np.stack(
        [
            (_v(p, j, r, w + eps * e / j) - _v(p, j, r, w - eps * e / j)) / (2 * eps)
            for e in np.eye(3)
        ],
        axis=1,
    )
    y = vee_y(r)
    h_fd = (
        vxf
        + 0.5 * (1 / p.gamma**2 - 1) * np.sum(vxg**2, 1)
        + 0.5 * (np.sum(y * y, 1) + np.sum(w * w, 1))
    )
    np.testing.assert_allclose(hv, h_fd, rtol=1e-6, atol=1e-8)
    # u = -g^T V_x^T is the hinf law b Y - a omega
    np.testing.assert_allclose(-vxg, p.b * y - p.a * w, atol=1e-6)


def test_analyze_command(tmp_path, capsys):
    out = tmp_path / "an"
    argv = ["analyze", str(PAPER), "--out", str(out), "--nfreq", "3", "--gain-duration", "5",
            "--roa-samples", "6", "--hji-samples", "4000"]  # fmt: skip
    short = tmp_path / "p.toml"
    short.write_text(PAPER.read_text().replace("duration = 10.0", "duration = 4.0"))
    argv[1] = str(short)
    assert main(argv) == 0
    res = json.loads((out / "analysis.json").read_text())
    for lab in ("hinf", "composite"):
        e = res["controllers"][lab]
        assert e["l2_gain"]["gamma"] == pytest.approx(np.sqrt(2))
        assert e["l2_gain"]["below_gamma"] == (e["l2_gain"]["worst_gain"] < np.sqrt(2))
        assert 0 <= e["region_of_attraction"]["success_rate"] <= 1
        # with c* and h = [Y; omega] the HJI holds only in a region (paper-notes: ~60 deg)
        assert 40 < e["hji"]["holds_up_to_deg"] < 90
    assert {p.name for p in out.glob("*.png")} == {"l2_gain.png", "roa.png", "hji.png"}
    assert main(["analyze", str(short), "--controller", "nope", "--out", str(tmp_path / "x")]) == 2
