"""Every registered controller against the contract; the paper's laws against their equations."""

import numpy as np
import pytest
from conftest import contract_controllers, example_params
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

from quad_ctrl import CONTROLLERS, Observation
from quad_ctrl.controllers import CompositeController, HinfController
from quad_ctrl.errors import UnknownPluginError

PAPER_GAINS = {"a": 2.1708, "b": 2.0, "inertia_nominal": (0.004, 0.004, 0.0084)}
PARAMS = {
    "hinf": PAPER_GAINS,
    "composite": {**PAPER_GAINS, "lambda": 1.0},
    "pid": {"kp": (0.4, 0.4, 0.4), "ki": (0.5, 0.5, 0.5), "kd": (0.1, 0.1, 0.1)},
    "geometric": {"k_R": 0.4, "k_Omega": 0.1},
    "lqr": {"q_att": (25.0, 25.0, 25.0), "q_rate": (0.25, 0.25, 0.25), "r": (400.0, 400.0, 400.0)},
}


def make(name, batch=1, dt=0.001):
    cls = CONTROLLERS.get(name)
    params = PARAMS[name] if name in PARAMS else example_params(name)
    return cls(cls.Params.model_validate(params), dt=dt, batch_size=batch)


def out_of(cmd):
    """The command's vector: a torque, or a body rate for rate-interface controllers."""
    return cmd.torque_body if cmd.torque_body is not None else cmd.rate_body


def obs(batch, seed=0, t=0.0):
    rng = np.random.default_rng(seed)
    q = Rotation.random(batch, random_state=seed).as_quat()[:, [3, 0, 1, 2]]
    return Observation(
        gyro_body=rng.normal(0, 2, (batch, 3)),
        quat_wxyz=q,
        accel_body=np.tile([0, 0, 9.81], (batch, 1)),
        torque_applied_body=rng.normal(0, 0.5, (batch, 3)),
        quat_ref_wxyz=np.tile([1.0, 0, 0, 0], (batch, 1)),
        dt=0.001,
        t=t,
    )


NAMES = contract_controllers(PARAMS)  # built-ins, and plugins with their example_params


@pytest.mark.parametrize("name", NAMES)
def test_output_is_finite_with_batch_shape(name):
    c = make(name, batch=5)
    c.reset()
    cmd = c.compute(obs(5))
    assert out_of(cmd).shape == (5, 3) and np.all(np.isfinite(out_of(cmd)))
    assert (cmd.dhat_body is not None) == c.has_observer


@pytest.mark.parametrize("name", NAMES)
def test_reset_restores_deterministic_behaviour_and_no_aliasing(name):
    c = make(name, batch=3)
    seqs = []
    for _ in range(2):
        c.reset()
        outs = [out_of(c.compute(obs(3, seed=s, t=s * 0.001))) for s in range(5)]
        assert all(outs[i] is not outs[i + 1] for i in range(4))
        seqs.append(np.array(outs))
    np.testing.assert_array_equal(seqs[0], seqs[1])


@pytest.mark.parametrize("name", NAMES)
def test_batch_equals_vehicle_by_vehicle(name):
    batch = make(name, batch=4)
    singles = [make(name, batch=1) for _ in range(4)]
    for c in [batch, *singles]:
        c.reset()
    for step in range(4):
        o = obs(4, seed=step, t=step * 0.001)
        out = out_of(batch.compute(o))
        for k, c in enumerate(singles):
            ok = Observation(
                o.gyro_body[k : k + 1],
                o.quat_wxyz[k : k + 1],
                o.accel_body[k : k + 1],
                o.torque_applied_body[k : k + 1],
                o.quat_ref_wxyz[k : k + 1],
                o.dt,
                o.t,
            )
            np.testing.assert_array_equal(out_of(c.compute(ok))[0], out[k])


def test_hinf_is_b_y_minus_a_omega():
    c = make("hinf", batch=6)
    o = obs(6, seed=3)
    out = c.compute(o).torque_body
    r = Rotation.from_quat(o.quat_wxyz[:, [1, 2, 3, 0]]).as_matrix()
    y = np.stack(
        [r[:, 1, 2] - r[:, 2, 1], r[:, 2, 0] - r[:, 0, 2], r[:, 0, 1] - r[:, 1, 0]], axis=1
    )
    np.testing.assert_allclose(out, 2.0 * y - 2.1708 * o.gyro_body, atol=1e-12)


def test_composite_observer_first_step_and_update():
    c = make("composite")
    h = make("hinf")
    o0 = obs(1, seed=1)
    # z(0) = -lambda J omega(0): dhat(0) = 0, so the first command equals hinf's
    cmd0 = c.compute(o0)
    np.testing.assert_allclose(cmd0.dhat_body, 0.0, atol=1e-15)
    np.testing.assert_allclose(cmd0.torque_body, h.compute(o0).torque_body, atol=1e-15)
    # second step: z1 = e z0 - (1 - e)(lam J w0 - w0 x J w0 + u_applied0), dhat1 = z1 + lam J w1
    o1 = obs(1, seed=2, t=0.001)
    cmd1 = c.compute(o1)
    j = np.array([0.004, 0.004, 0.0084])
    w0, w1, u0 = o0.gyro_body[0], o1.gyro_body[0], o1.torque_applied_body[0]
    e = np.exp(-0.001)
    z1 = e * (-j * w0) - (1 - e) * (j * w0 - np.cross(w0, j * w0) + u0)
    np.testing.assert_allclose(cmd1.dhat_body[0], z1 + j * w1, atol=1e-14)
    np.testing.assert_allclose(
        cmd1.torque_body, h.compute(o1).torque_body - cmd1.dhat_body, atol=1e-14
    )


@pytest.mark.parametrize(
    ("cls", "bad", "match"),
    [
        (HinfController, {"a": 0.0}, "greater than 0"),
        (HinfController, {"a": -1.0}, "greater than 0"),
        (HinfController, {"b": -2.0}, "greater than 0"),
        (HinfController, {"gamma": 1.0}, "greater than 1"),
        (HinfController, {"a": 0.01, "b": 2.0, "c": 1.0}, "a c > b\\^2 J_max"),
        (CompositeController, {"lambda": 0.0}, "greater than 0"),
    ],
)
def test_gain_checks(cls, bad, match):
    base = dict(PARAMS["composite"] if cls is CompositeController else PARAMS["hinf"])
    base.update(bad)
    with pytest.raises(ValidationError, match=match):
        cls.Params.model_validate(base)


def test_c_star_default():
    p = HinfController.Params.model_validate(PAPER_GAINS)
    assert p.c_effective == pytest.approx((1 - 1 / 2) * 2.1708 * 2.0 / 2)  # = 1.0854


def test_unknown_controller_lists_valid_names():
    with pytest.raises(UnknownPluginError, match=r"valid: .*composite.*hinf"):
        CONTROLLERS.get("hinff")


def test_duplicate_registration_is_refused():
    with pytest.raises(ValueError, match="already registered"):
        CONTROLLERS.add("hinf", HinfController)


def test_a_name_is_registered_again_only_from_its_own_origin_with_replace():
    """A notebook cell run twice re-registers its class; a built-in cannot be replaced."""
    from quad_ctrl.registry import Registry

    reg = Registry("controller")
    reg.add("hinf", HinfController)  # a built-in (origin quad_ctrl)
    reg.add("mine", HinfController, origin="my_script")
    with pytest.raises(ValueError, match="replace=True"):
        reg.add("mine", CompositeController, origin="my_script")
    reg.add("mine", CompositeController, origin="my_script", replace=True)
    assert reg.get("mine") is CompositeController
    with pytest.raises(ValueError, match="already registered"):
        reg.add("mine", HinfController, origin="another_script", replace=True)
    with pytest.raises(ValueError, match="already registered"):
        reg.add("hinf", CompositeController, origin="my_script", replace=True)
    assert reg.get("hinf") is HinfController
