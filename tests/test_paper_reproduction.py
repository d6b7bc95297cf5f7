"""The paper scenario against an independent scipy integration, and the paper's claim."""

import dataclasses

import numpy as np
import pytest
import reference
from conftest import PAPER

from quad_ctrl import load_scenario, run
from quad_ctrl.rotations import geodesic_angle

SC = load_scenario(PAPER)
J_PLANT = 1.4 * np.array([0.0042, 0.0042, 0.0084])
J_NOM = [0.004, 0.004, 0.0084]


@pytest.fixture(scope="module")
def results():
    return {lab: run(SC, lab) for lab in ("hinf", "composite")}


def _reference(observer, sampled, latency="none"):
    q0, w0 = reference.initial([0.25, 0.25, 0.25], [10.8982, -1.6821, 0.1])
    return reference.simulate(
        a=2.1708,
        b=2.0,
        lam=1.0,
        j_nom=J_NOM,
        j_plant=J_PLANT,
        d_of_t=lambda t: np.array([2.0, 2.0, 2.5]) * np.exp(-t),
        q0=q0,
        w0=w0,
        duration=10.0,
        period=0.001,
        h=0.001,
        observer=observer,
        sampled=sampled,
        latency=latency,
    )


@pytest.mark.slow
@pytest.mark.parametrize("label", ["hinf", "composite"])
def test_matches_continuous_time_equations(results, label):
    # continuous laws, continuous disturbance: the sampled testbed (no sensor latency, the
    # paper's model) differs by the zero-order hold only, O(h)
    ts, qs = _reference(observer=label == "composite", sampled=False)
    r = results[label]
    np.testing.assert_allclose(r.t[: len(ts)], ts, atol=1e-12)
    err = geodesic_angle(r.quat_wxyz[: len(ts)], qs)
    assert err.max() < 0.01
    assert np.sqrt(np.mean(err**2)) < 0.002


@pytest.mark.slow
@pytest.mark.parametrize("label", ["hinf", "composite"])
def test_matches_sampled_equations_to_integration_accuracy(results, label):
    # the same documented timing (ZOH, readings at the sample), integrated by scipy DOP853
    ts, qs = _reference(observer=label == "composite", sampled=True)
    err = geodesic_angle(results[label].quat_wxyz[: len(ts)], qs)
    assert err.max() < 1e-7


@pytest.mark.slow
@pytest.mark.parametrize("label", ["hinf", "composite"])
def test_one_step_latency_matches_its_sampled_equations(label):
    # sensors.latency = "one_step": the readings of the state one physics step old
    f = SC.file
    one = dataclasses.replace(
        SC,
        file=f.model_copy(update={"sensors": f.sensors.model_copy(update={"latency": "one_step"})}),
    )
    ts, qs = _reference(observer=label == "composite", sampled=True, latency="one_step")
    err = geodesic_angle(run(one, label).quat_wxyz[: len(ts)], qs)
    assert err.max() < 1e-7


def test_paper_claim_composite_beats_hinf(results):
    h, c = results["hinf"], results["composite"]
    assert h.completed and c.completed
    assert c.metrics.iae < h.metrics.iae
    assert c.metrics.peak_error < h.metrics.peak_error
    band = SC.file.metrics.settling_band
    assert h.metrics.final_error < band and c.metrics.final_error < band
    assert h.metrics.settling_time is not None and c.metrics.settling_time is not None


def test_observer_tracks_the_lumped_disturbance(results):
    c = results["composite"]
    # J mismatch makes the observer estimate d plus model error; late in the run (omega ~ 0)
    # the model error vanishes and dhat -> d with the first-order lag 1/lambda of d = D e^-t:
    # e = d - dhat obeys edot = ddot - lambda e, e(0) = D, so e = D (1 - t) e^-t for lambda = 1
    # (plus a model-error transient that also decays as e^-t).
    late = c.t > 6.0
    e = c.dist_body[late] - c.dhat_body[late]
    expected = np.array([2.0, 2.0, 2.5]) * ((1 - c.t[late]) * np.exp(-c.t[late]))[:, None]
    assert np.max(np.abs(e - expected)) < 5e-4


def test_halving_the_physics_step_changes_metrics_little(results):
    fine = dataclasses.replace(
        SC,
        file=SC.file.model_copy(
            update={"physics": SC.file.physics.model_copy(update={"timestep": 0.0005})}
        ),
    )
    for lab in ("hinf", "composite"):
        a, b = results[lab].metrics, run(fine, lab).metrics
        for key in ("iae", "ise", "peak_error", "control_energy", "l2_ratio"):
            assert getattr(b, key) == pytest.approx(getattr(a, key), rel=0.02), key
        assert b.settling_time == pytest.approx(a.settling_time, abs=0.05)


def test_a_too_long_control_period_fails():
    # stable only for a period below ~2 J / a = 3.7 ms (paper-notes); 10 ms must not converge
    coarse = dataclasses.replace(
        SC,
        file=SC.file.model_copy(
            update={
                "control": SC.file.control.model_copy(update={"period": 0.01}),
                "duration": 3.0,
            }
        ),
    )
    r = run(coarse, "hinf")
    assert r.termination != "completed" or r.metrics.final_error > 0.1
