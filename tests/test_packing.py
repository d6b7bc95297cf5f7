"""The compiled laws' rows: declared slot by slot, packed from the declaration, refused if ill-made.

The built-in laws' rows are checked against their layouts written out by hand here (the layout
the kernels read since 0.3: a change of offsets would have to change this file too), and the
row of every built-in covers exactly what its ``compiled()`` hands the loop.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
import pytest
from pydantic import Field

from quad_ctrl import CONTROLLERS
from quad_ctrl.controllers.base import ControllerParams
from quad_ctrl.controllers.laws import geometric, hinf, lqr, pid
from quad_ctrl.controllers.packing import Row, Slot, param_row

DT = 0.002  # control period [s]
HINF = {"a": 2.1708, "b": 3.0, "inertia_nominal": (0.004, 0.0045, 0.0084)}
PID = {"kp": (0.8, 0.9, 1.0), "ki": (0.1, 0.0, 0.2), "kd": (0.1, 0.11, 0.12), "i_limit": 0.3}
GEO = {"k_R": 1.5, "k_Omega": 0.2, "inertia_nominal": (0.005, 0.006, 0.007)}
LQR = {"q_att": (1.0, 2.0, 3.0), "q_rate": (0.1, 0.2, 0.3), "r": (10.0, 20.0, 30.0)}


def _law(name: str, params: dict):
    cls = CONTROLLERS.get(name)
    return cls(cls.Params.model_validate(params), dt=DT, batch_size=2)


def test_hinf_and_composite_rows_are_the_kernels_layout() -> None:
    # a, b, lambda, J (3), observer flag, dt; state z (3), omega_prev (3), init, dhat (3)
    j = HINF["inertia_nominal"]
    law = _law("hinf", HINF).compiled()
    np.testing.assert_array_equal(law.params, [2.1708, 3.0, 0.0, *j, 0.0, DT])
    comp = _law("composite", {**HINF, "lambda": 20.0}).compiled()
    np.testing.assert_array_equal(comp.params, [2.1708, 3.0, 20.0, *j, 1.0, DT])
    assert law.state_size == comp.state_size == 10
    assert (hinf.P_A, hinf.P_B, hinf.P_LAM, hinf.P_J, hinf.P_OBS, hinf.P_DT) == (0, 1, 2, 3, 6, 7)
    assert (hinf.S_Z, hinf.S_WPREV, hinf.S_INIT, hinf.S_DHAT) == (0, 3, 6, 7)


def test_the_baselines_rows_are_the_kernels_layout() -> None:
    law = _law("pid", PID).compiled()
    np.testing.assert_array_equal(law.params, [*PID["kp"], *PID["ki"], *PID["kd"], 0.3])
    assert law.state_size == 3  # the integral per axis
    law = _law("geometric", GEO).compiled()
    np.testing.assert_array_equal(law.params, [1.5, 0.2, *GEO["inertia_nominal"]])
    assert law.state_size == 0
    ctrl = _law("lqr", LQR)
    law = ctrl.compiled()
    assert ctrl.K.shape == (3, 6)
    np.testing.assert_array_equal(law.params, [ctrl.K[r, c] for r in range(3) for c in range(6)])
    assert law.state_size == 0


@pytest.mark.parametrize(
    ("name", "params", "row", "state"),
    [
        ("hinf", HINF, hinf.HINF_PARAMS, hinf.HINF_STATE),
        ("composite", {**HINF, "lambda": 20.0}, hinf.HINF_PARAMS, hinf.HINF_STATE),
        ("pid", PID, pid.PID_PARAMS, pid.PID_STATE),
        ("geometric", GEO, geometric.GEOMETRIC_PARAMS, geometric.GEOMETRIC_STATE),
        ("lqr", LQR, lqr.LQR_PARAMS, lqr.LQR_STATE),
    ],
)
def test_every_field_with_a_slot_lands_in_it(name, params, row, state) -> None:
    ctrl = _law(name, params)
    law = ctrl.compiled()
    assert law.params.shape == (row.size,)
    assert law.state_size == state.size
    for key, info in type(ctrl.params).model_fields.items():
        slots = [m for m in info.metadata if isinstance(m, Slot)]
        if slots:
            s = slots[0]
            want = np.ravel(getattr(ctrl.params, key))
            np.testing.assert_array_equal(law.params[s.at : s.at + s.width], want, err_msg=key)


class _P(ControllerParams):
    k: Annotated[float, Slot(0)] = Field(default=1.5, description="a gain [-]")
    j: Annotated[tuple[float, float], Slot(1, 2)] = Field(default=(2.0, 3.0), description="[-]")


def test_a_row_packs_fields_and_extra_values_in_their_slots() -> None:
    row = param_row(_P, "test params", dt=Slot(3))
    assert row.size == 4
    assert row.offsets("dt", "k", "j") == (3, 0, 1)
    np.testing.assert_array_equal(row.pack(_P(), dt=0.01), [1.5, 2.0, 3.0, 0.01])


@pytest.mark.parametrize(
    ("slots", "match"),
    [
        ({"a": Slot(0, 2), "b": Slot(1)}, "'b' at 1 overlaps the slot before it"),
        ({"a": Slot(0), "b": Slot(2)}, "'b' at 2 leaves a gap before it"),
        ({"a": Slot(1)}, "'a' at 1 leaves a gap"),
    ],
)
def test_a_row_with_an_overlap_or_a_gap_is_refused(slots, match) -> None:
    with pytest.raises(ValueError, match=match):
        Row("bad state", slots)


def test_a_slot_is_refused_unless_offset_and_width_are_sane() -> None:
    with pytest.raises(ValueError, match="at must be an int >= 0"):
        Slot(-1)
    with pytest.raises(ValueError, match="width must be an int >= 1"):
        Slot(0, 0)
    with pytest.raises(ValueError, match="'k' is a field slot and an extra slot"):
        param_row(_P, "test params", k=Slot(3))


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({}, "nothing fills slot 'dt'"),
        ({"dt": 0.01, "k": 2.0}, "slot 'k' is given and also a field"),
        ({"dt": (0.01, 0.02)}, "slot 'dt' takes 1 values, got 2"),
        ({"dt": 0.01, "tau": 1.0}, "no slot 'tau'"),
    ],
)
def test_packing_refuses_a_slot_filled_never_twice_or_with_the_wrong_width(values, match) -> None:
    row = param_row(_P, "test params", dt=Slot(3))
    with pytest.raises(ValueError, match=match):
        row.pack(_P(), **values)
    with pytest.raises(KeyError, match="no slot 'tau'"):
        row.offsets("tau")
