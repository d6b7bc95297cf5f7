"""Where a free-flying vehicle starts: initial.position / initial.velocity and their default."""

import csv

import mujoco
import numpy as np
import pytest
from conftest import PAPER, SCENARIOS
from test_run_figures import circle_text

from quad_ctrl import load_scenario, run_scenario
from quad_ctrl.cli import main
from quad_ctrl.rotations import euler_zyx_to_quat
from quad_ctrl.sim.initial import START_TOL_M, place_free_vehicle, reference_start
from quad_ctrl.vehicle.build import build_model


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _with_initial(text: str, lines: str) -> str:
    return text.replace("[sensors]", f"[initial]\n{lines}\n\n[sensors]", 1)


def test_reference_start_is_the_closed_form_at_t0(tmp_path):
    sc = load_scenario(_write(tmp_path, circle_text()))
    np.testing.assert_allclose(reference_start(sc.file), [0.8, 0.0, 1.0], atol=1e-15)
    eight = load_scenario(SCENARIOS / "figure_eight.toml")
    np.testing.assert_allclose(reference_start(eight.file), [0.0, 0.0, 1.0], atol=1e-15)
    assert reference_start(load_scenario(SCENARIOS / "waypoints.toml").file) is None  # from p0
    assert reference_start(load_scenario(SCENARIOS / "gust.toml").file) is None  # attitude


def test_a_circle_centred_on_the_start_now_starts_on_it_and_passes(tmp_path, capsys):
    """The issue's case: 0.8 m off at t = 0 before; now on the circle, and inside acceptance."""
    p = _write(tmp_path, circle_text())
    assert main(["run", str(p), "--out", str(tmp_path / "run"), "--controller", "hinf"]) == 0
    out, err = capsys.readouterr()
    assert "warning" not in err
    assert "max_position_peak_error" in out and "FAIL" not in out
    # the old start (the keyframe, at the centre) fails the same acceptance, and warns
    far = _write(tmp_path, _with_initial(circle_text(), "position = [0.0, 0.0, 1.0]"), "far.toml")
    assert main(["run", str(far), "--out", str(tmp_path / "far"), "--controller", "hinf"]) == 1
    out, err = capsys.readouterr()
    assert "max_position_peak_error        0.8 <= 0.25     FAIL" in out
    lines = [ln for ln in err.splitlines() if "initial.position" in ln]
    assert len(lines) == 1  # one line
    assert lines[0].startswith("quad-ctrl: warning: the circle reference starts at (0.8, 0, 1) m")
    assert "0.8 m from initial.position" in lines[0] and f"{START_TOL_M:g} m" in lines[0]


def test_a_circle_centred_away_from_the_keyframe_starts_on_it_and_passes(tmp_path, capsys):
    text = circle_text().replace("center = [0.0, 0.0, 1.0]", "center = [2.0, -1.0, 1.5]")
    assert "center = [2.0, -1.0, 1.5]" in text
    out = tmp_path / "run"
    assert (
        main(["run", str(_write(tmp_path, text)), "--out", str(out), "--controller", "hinf"]) == 0
    )
    assert "FAIL" not in capsys.readouterr().out
    with open(out / "hinf.csv", newline="") as f:
        first = next(csv.DictReader(f))
    start = [float(first[f"pos_{a}"]) for a in "xyz"]
    np.testing.assert_allclose(start, [2.8, -1.0, 1.5], atol=1e-12)  # center + (r, 0, 0)
    np.testing.assert_allclose([float(first[f"pos_ref_{a}"]) for a in "xyz"], start, atol=0)


def test_explicit_position_within_the_tolerance_does_not_warn(tmp_path, capsys):
    near = _with_initial(circle_text(), "position = [0.8, 0.04, 1.0]")  # 0.04 m < 0.05 m
    assert main(["validate", str(_write(tmp_path, near))]) == 0
    assert "warning" not in capsys.readouterr().err
    far = _with_initial(circle_text(), "position = [0.8, 0.06, 1.0]")
    assert main(["validate", str(_write(tmp_path, far, "far.toml"))]) == 0
    assert "0.06 m from initial.position" in capsys.readouterr().err  # validate says it too


def test_initial_position_and_velocity_are_the_first_state(tmp_path):
    text = (SCENARIOS / "gust.toml").read_text().replace("duration = 5.0", "duration = 0.05")
    text = text.replace("[altitude]", "[initial]\nposition = [0.3, -0.2, 1.4]\n"
                        "velocity = [0.5, 0.0, -0.1]\n\n[altitude]", 1)  # fmt: skip
    sc = load_scenario(_write(tmp_path, text))
    r = next(iter(run_scenario(sc, [sc.controllers[0].label]).values()))
    # quadrotor: CoM = imu site = body origin; the first row is the state at t = 0
    np.testing.assert_array_equal(r.pos_world[0], [0.3, -0.2, 1.4])
    np.testing.assert_array_equal(r.vel_world[0], [0.5, 0.0, -0.1])
    assert r.pos_world[1, 0] > 0.3  # moving along +x
    np.testing.assert_allclose(r.pos_ref_world[0, :2], [0.3, -0.2], atol=0)  # start x, y held


def test_site_is_placed_with_its_velocity_on_an_offset_imu(tmp_path):
    """x2_class: imu 3.4 cm from the CoM, 2 cm above the origin; checked by MuJoCo itself."""
    m = build_model("free", vehicle="x2_class")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    q0 = euler_zyx_to_quat((0.3, -0.4, 0.5))
    w0 = np.array([1.0, -2.0, 0.5])
    d.qpos[3:7], d.qvel[3:6] = q0, w0
    gust = load_scenario(SCENARIOS / "gust.toml").file
    ini = gust.initial.model_copy(
        update={"position": (0.1, 0.2, 1.3), "velocity": (0.4, -0.3, 0.2)}
    )
    sf = gust.model_copy(update={"initial": ini})
    site = m.site("imu")
    assert place_free_vehicle(sf, d.qpos[0:3], d.qvel[0:3], m.site_pos[site.id], q0, w0)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.site_xpos[site.id], [0.1, 0.2, 1.3], atol=1e-14)
    v = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, site.id, v, 0)  # world axes
    np.testing.assert_allclose(v[3:], [0.4, -0.3, 0.2], atol=1e-12)


def test_hover_with_a_position_starts_there(tmp_path):
    text = (
        (SCENARIOS / "figure_eight.toml").read_text().replace("duration = 20.0", "duration = 0.1")
    )
    a, b = text.index("[reference]"), text.index("[sensors]")
    text = text[:a] + '[reference]\ntype = "hover"\nposition = [0.5, 0.5, 2.0]\n\n' + text[b:]
    sc = load_scenario(_write(tmp_path, text))
    r = run_scenario(sc, ["hinf"])["hinf"]
    np.testing.assert_allclose(r.pos_world[0], [0.5, 0.5, 2.0], atol=1e-12)
    np.testing.assert_allclose(r.pos_ref_world[0], [0.5, 0.5, 2.0], atol=0)
    assert np.max(np.abs(r.pos_world - [0.5, 0.5, 2.0])) < 0.01  # hovers there


@pytest.mark.parametrize("key", ["position", "velocity"])
def test_refused_on_the_stand_naming_the_key(tmp_path, capsys, key):
    text = PAPER.read_text().replace("[initial]", f"[initial]\n{key} = [0.0, 0.0, 1.0]", 1)
    p = _write(tmp_path, text)
    assert main(["run", str(p), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert f"initial.{key}: applies to free flight" in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()  # nothing written
