"""The exact discrete motor lag against the closed-form step response."""

import math

import numpy as np
import pytest

from quad_ctrl.motor_lag import lag_coefficients, lag_step, lag_step_all


@pytest.mark.parametrize(("h", "tau"), [(0.001, 0.02), (0.0005, 0.015), (0.002, 0.04)])
def test_step_response_equals_the_closed_form(h, tau):
    e, one_minus_e = lag_coefficients(h, tau)
    assert e == pytest.approx(math.exp(-h / tau), rel=1e-15) and e + one_minus_e == pytest.approx(
        1.0
    )
    f0, u = 1.815, 3.2
    f = f0
    n = round(5 * tau / h)
    for k in range(1, n + 1):
        f = lag_step(f, u, e)
        # f(t) = u + (f0 - u) exp(-t / tau) at t = k h, exactly (up to rounding)
        assert abs(f - (u + (f0 - u) * math.exp(-k * h / tau))) < 1e-9
    # one time constant reaches 63.2 % of the step: the lag's tau is tau, not 20.5 ms for 20 ms
    k_tau = round(tau / h)
    f = f0
    for _ in range(k_tau):
        f = lag_step(f, u, e)
    assert (f - f0) / (u - f0) == pytest.approx(1 - math.exp(-1), abs=1e-12)


def test_per_rotor_lag_and_no_lag():
    e = np.array([lag_coefficients(0.001, tau)[0] for tau in (0.02, 0.02, 0.01, 0.0)])
    f = np.full(4, 1.0)
    u = np.array([2.0, 0.0, 2.0, 3.0])
    lag_step_all(f, u, e)
    np.testing.assert_allclose(f, 1.0 + (u - 1.0) * (1 - e), rtol=1e-15)
    assert f[3] == 3.0  # tau = 0: the force is the command


@pytest.mark.parametrize(("h", "tau"), [(0.0, 0.02), (0.001, -0.01)])
def test_bad_arguments(h, tau):
    with pytest.raises(ValueError, match="must be"):
        lag_coefficients(h, tau)
