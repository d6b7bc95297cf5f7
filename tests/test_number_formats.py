"""Printed numbers keep their information: significant digits, not a fixed number of decimals."""

import types

from quad_ctrl.outputs.table import format_table
from quad_ctrl.studies.margins.summary import margin_lines


def _metrics(**kw):
    base = dict(iae=4e-12, peak_error=3.2e-9, settling_time=None, final_error=1e-12,
                peak_torque=0.5, settling_band=0.02, settling_band_kind="absolute",
                settling_band_fraction=None, settling_event=None, settling_event_time=None,
                position_settling_band=None)  # fmt: skip
    base.update(kw)
    return types.SimpleNamespace(**base)


def test_a_tiny_iae_is_printed_with_its_digits_not_as_zero():
    r = types.SimpleNamespace(termination="completed", metrics=_metrics())
    line = format_table({"hinf": r}).splitlines()[-1].split()
    assert line[:4] == ["hinf", "completed", "4e-12", "3.2e-09"]  # not 0.0000
    r = types.SimpleNamespace(termination="completed", metrics=_metrics(iae=0.58104))
    assert format_table({"hinf": r}).splitlines()[-1].split()[2] == "0.581"


def test_a_complementary_sensitivity_peak_just_above_one_keeps_its_excess():
    axis = dict(gain_margin_db=14.7, phase_margin_deg=60.0, crossover_hz=3.0,
                delay_margin_s=0.05, sensitivity_peak=1.3, complementary_sensitivity_peak=1.005,
                bandwidth_hz=4.0)  # fmt: skip
    m = {"linearised": True, "time_domain": "discrete", "axes": dict.fromkeys("xyz", axis)}
    line = margin_lines(m)[1]
    assert "Mt 1.005," in line and "Ms 1.3," in line


def test_the_error_panel_draws_every_runs_settling_band():
    import numpy as np

    from quad_ctrl.outputs.plots import _settling_bands

    series = {
        "a/hinf": {"settling_band": np.array([0.02])},
        "a/pd": {"settling_band": np.array([0.02])},
        "b/hinf": {"settling_band": np.array([0.3])},
        "c/hinf": {"settling_band": np.array([np.nan])},  # none recorded: not drawn
    }
    assert _settling_bands(series) == [0.02, 0.3]
