"""The loop's layout spec: its tables make today's offsets, slot by slot, and every map beside them.

The numbers below are the offsets ``quad_ctrl/sim/layout.py`` and ``controllers/kernel_api.py``
wrote by hand up to 0.7.0 (copied from them, not computed): the tables that replaced them must
give the same ones, or every kernel and golden output would change.
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import pytest

from quad_ctrl.controllers import Observation, jit
from quad_ctrl.controllers import kernel_api as KA
from quad_ctrl.sim import layout as L
from quad_ctrl.slots import Slot, fields, offsets

#: the layout's offsets and lengths as 0.7.0 wrote them by hand
HAND_WRITTEN = {
    "AD_QPOS_QUAT": 0, "AD_QVEL_ROT": 1, "AD_BODY": 2, "AD_FREE": 3, "AD_ROTOR": 4,
    "AD_TORQUE": 8, "AD_LEN": 11, "VI_NSUB": 0, "VI_NSTEPS": 1, "VI_ROTORS": 2, "VI_MIXER": 3,
    "VI_ALT": 4, "VI_EST": 5, "VI_SDELAY": 6, "VI_RDELAY": 7, "VI_NFAULT": 8, "VI_EXTERNAL": 9,
    "VI_NOISE": 10, "VI_POSREF": 11, "VI_DRAG": 12, "VI_STEP": 13, "VI_TRACK": 14, "VI_REF": 15,
    "VI_REF_STEP": 16, "VI_IMU": 17, "VI_I0": 18, "VI_GROUND": 19, "VI_BATTERY": 20, "VI_LEN": 21,
    "VF_H": 0, "VF_DT": 1, "VF_OMEGA_MAX": 2, "VF_THRUST": 3, "VF_MASS_NOMINAL": 4,
    "VF_MASS_PLANT": 5, "VF_G": 6, "VF_Z_REF": 7, "VF_KP_Z": 8, "VF_KD_Z": 9, "VF_KI_Z": 10,
    "VF_K_ACC": 11, "VF_K_ATT": 12, "VF_LAG_E": 13, "VF_GYRO_STD": 14, "VF_ATT_STD": 15,
    "VF_ACCEL_STD": 16, "VF_GYRO_BIAS": 17, "VF_K_RATE": 20, "VF_J_RATE": 23, "VF_BAND": 26,
    "VF_T_AFTER": 27, "VF_TORQUE_LIM": 28, "VF_ROTOR_LO": 29, "VF_ROTOR_HI": 33,
    "VF_ROTOR_GAIN": 37, "VF_SITE_POS": 41, "VF_SITE_QUAT": 44, "VF_STAND_POS": 48,
    "VF_OUTER_GAINS": 51, "VF_POS_STD": 59, "VF_VEL_STD": 60, "VF_DRAG": 61, "VF_STEP_T": 64,
    "VF_STEP_Q_BEFORE": 65, "VF_STEP_AXIS": 69, "VF_STEP_ANGLE": 72, "VF_STEP_P0": 73,
    "VF_STEP_P1": 76, "VF_COM_BODY": 79, "VF_SITE_R": 82, "VF_SETTLE_T0": 91, "VF_POS_BAND": 92,
    "VF_K_FLAP": 93, "VF_K_BIAS": 94, "VF_GYRO_RW": 95, "VF_ACCEL_RW": 96, "VF_ACCEL_BIAS": 97,
    "VF_GYRO_M": 100, "VF_ACCEL_M": 109, "VF_MEKF_NV2": 118, "VF_MEKF_NU2": 119,
    "VF_MEKF_RA": 120, "VF_MEKF_RQ": 121, "VF_MEKF_P0Q": 122, "VF_MEKF_P0B": 123,
    "VF_ROTOR_RADIUS": 124, "VF_ROTOR_POS": 125, "VF_GEAR_POS": 137, "VF_GEAR_R": 149,
    "VF_BATT_K": 150, "VF_BATT_CELLS": 151, "VF_BATT_R": 152, "VF_BATT_Q": 153,
    "VF_BATT_EFF": 154, "VF_BATT_VFULL": 155, "VF_LEN": 156, "VS_TAU_PREV": 0, "VS_Z_INT": 3,
    "VS_F_CMD": 4, "VS_F_ACT": 8, "VS_EFF": 12, "VS_THRUST": 16, "VS_SAT": 17,
    "VS_FAULT_NEXT": 18, "VS_OUTER_INT": 19, "VS_OUTER_THRUST": 22, "VS_VEL_PREV": 23,
    "VS_OMEGA_PREV": 26, "VS_FLAP_WORLD": 29, "VS_GYRO_BIAS": 32, "VS_ACCEL_BIAS": 35,
    "VS_MEKF_P": 38, "VS_GE": 74, "VS_BATT_V": 78, "VS_BATT_I": 79, "VS_BATT_SOC": 80,
    "VS_LEN": 81, "MS_GYRO": 0, "MS_QUAT": 3, "MS_ACCEL": 7, "MS_QMEAS": 10, "MS_QEST": 14,
    "MS_POS": 18, "MS_VEL": 21, "MS_BIAS": 24, "MS_LEN": 27, "SR_GYRO": 0, "SR_QUAT": 3,
    "SR_ACCEL": 7, "SR_POS": 10, "SR_VEL": 13, "SR_LEN": 16, "TR_TORQUE_BODY": 0,
    "TR_TORQUE_WORLD": 3, "TR_FORCE_BODY": 6, "TR_FORCE_WORLD": 9, "TR_WIND": 12, "TR_LEN": 15,
    "RF_QUAT": 0, "RF_OMEGA": 4, "RF_ALPHA": 7, "RF_POS": 10, "RF_VEL": 13, "RF_ACC": 16,
    "RF_JERK": 19, "RF_SNAP": 22, "RF_YAW": 25, "RF_YAW_RATE": 26, "RF_YAW_ACC": 27, "RF_LEN": 28,
    "AC_IAE": 0, "AC_ISE": 1, "AC_ITAE": 2, "AC_PEAK": 3, "AC_LAST_OUT": 4, "AC_PEAK_U2": 5,
    "AC_ENERGY": 6, "AC_OBS2": 7, "AC_Z2": 8, "AC_D2": 9, "AC_FINAL": 10, "AC_ROWS": 11,
    "AC_SAT_ROWS": 12, "AC_SAT_COUNT": 13, "AC_PEAK_AFTER": 17, "AC_ALT_PEAK": 18,
    "AC_QUAT_FINAL": 19, "AC_ALT_MIN": 23, "AC_POS2": 24, "AC_POS_PEAK": 25, "AC_PROG_PREV": 26,
    "AC_T_PREV": 27, "AC_T10": 28, "AC_T90": 29, "AC_PROG_MAX": 30, "AC_POS_LAST_OUT": 31,
    "AC_ISE_NOM": 32, "AC_AIRBORNE": 33, "AC_TOUCHDOWN": 34, "AC_LEN": 35, "LG_T": 0,
    "LG_QUAT": 1, "LG_OMEGA": 5, "LG_POS": 8, "LG_VEL": 11, "LG_TAU_CMD": 14, "LG_TAU": 17,
    "LG_D": 20, "LG_DHAT": 23, "LG_F_CMD": 26, "LG_F_ACT": 30, "LG_THRUST": 34, "LG_SAT": 35,
    "LG_QMEAS": 36, "LG_QEST": 40, "LG_GYRO": 44, "LG_QREF": 47, "LG_POS_REF": 51,
    "LG_VEL_REF": 54, "LG_QNOM": 57, "LG_BATT_V": 61, "LG_BATT_Q": 62, "LG_LEN": 63, "ST_CODE": 0,
    "ST_STEP": 1, "ST_DETAIL": 2, "ST_LEN": 3,
    "LG_EXTRA": 63,
}  # fmt: skip

#: the compiled-law contract's documented offsets (kernel_api's docstring and README)
CONTRACT = {
    "OBS_GYRO": 0, "OBS_QUAT": 3, "OBS_ACCEL": 7, "OBS_TAU_PREV": 10, "OBS_QUAT_REF": 13,
    "OBS_OMEGA_REF": 17, "OBS_ALPHA_REF": 20, "OBS_T": 23, "OBS_DT": 24, "OBS_LEN": 25,
    "OUT_TORQUE": 0, "OUT_DHAT": 3, "OUT_RATE": 6, "OUT_THRUST": 9, "OUT_KIND": 10,
    "OUT_HAS_THRUST": 11, "OUT_LEN": 12, "OUT_EXTRA": 12,
}  # fmt: skip


def test_the_generated_offsets_are_the_hand_written_ones_slot_by_slot() -> None:
    got = {name: getattr(L, name) for name in HAND_WRITTEN}
    assert got == HAND_WRITTEN
    assert {name: getattr(KA, name) for name in CONTRACT} == CONTRACT
    # and nothing more (a new slot is appended to its table and added here with its number)
    assert set(L.OFFSETS) | {"LG_EXTRA"} == set(HAND_WRITTEN)
    assert set(KA.OFFSETS) | {"OUT_EXTRA"} == set(CONTRACT)
    assert all(type(getattr(L, n)) is int for n in HAND_WRITTEN)  # numba freezes plain ints
    assert set(KA.__all__) >= set(CONTRACT)


@pytest.mark.parametrize("module", [L, KA], ids=["layout", "kernel_api"])
def test_each_tables_slots_tile_its_length_without_gap_or_overlap(module) -> None:
    # from the module constants alone: sorted by offset, each slot ends where the next begins
    for prefix, table in {**getattr(module, "TABLES", {}), "OBS": KA.OBS, "OUT": KA.OUT}.items():
        if not hasattr(module, f"{prefix}_LEN"):
            continue
        starts = sorted((getattr(module, s.name), s.width, s.name) for s in table)
        at = 0
        for start, width, name in starts:
            assert start == at, (prefix, name)
            at += width
        assert at == getattr(module, f"{prefix}_LEN"), prefix
        cover = np.zeros(at, dtype=int)
        for start, width, _ in starts:
            cover[start : start + width] += 1
        assert (cover == 1).all(), prefix


def test_a_named_view_is_the_slot_of_the_last_axis_and_writes_through() -> None:
    vs = np.arange(2 * L.VS_LEN, dtype=float).reshape(2, L.VS_LEN)
    f_cmd = L.view(vs, "VS_F_CMD")
    assert f_cmd.shape == (2, 4)
    np.testing.assert_array_equal(f_cmd, vs[:, 4:8])  # VS_F_CMD = 4, width 4 (0.7.0's numbers)
    f_cmd[1, 2] = -1.0
    assert vs[1, 6] == -1.0
    assert L.view(vs, "VS_THRUST").shape == (2,)  # a scalar slot: one value per vehicle
    log = np.zeros((3, 5, L.LG_LEN + 2))
    assert L.view(log, "LG_QUAT").shape == (3, 5, 4)
    with pytest.raises(KeyError, match="VS_F_ACT"):  # the message lists the table's slots
        L.view(vs, "VS_NOPE")
    with pytest.raises(KeyError, match="tables"):
        L.view(vs, "XX_NOPE")


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ((Slot("VS_A", 1, "a"), Slot("VX_B", 1, "b")), "not named VS_"),
        ((Slot("VS_A", 1, "a"), Slot("VS_A", 2, "a again")), "named twice"),
        ((Slot("VS_A", 0, "empty"),), "width 0"),
        ((Slot("VS_LEN", 1, "the length's name"),), "not named VS_"),
    ],
)
def test_a_malformed_table_is_refused_naming_the_slot(table, match) -> None:
    with pytest.raises(ValueError, match=match):
        offsets("VS", table)


def test_the_observation_is_built_from_the_obs_table() -> None:
    names = {f.name for f in dataclasses.fields(Observation)}
    arrays = {n for n in names if n not in ("dt", "t")}
    assert {name for name, _, _ in fields(KA.OBS)} == arrays
    widths = {name: width for name, _, width in fields(KA.OBS)}
    assert widths["quat_wxyz"] == widths["quat_ref_wxyz"] == 4
    assert widths["gyro_body"] == widths["torque_applied_body"] == 3


def test_the_track_and_log_column_maps_name_real_fields() -> None:
    from quad_ctrl.disturbances import WrenchTracks
    from quad_ctrl.sim.runner import RunResult

    wrench = {f.name for f in dataclasses.fields(WrenchTracks)}
    assert {name for name, _, _ in fields(L.TR)} == wrench  # every column of the track
    assert all(width == 3 for _, _, width in fields(L.TR))
    result = {f.name for f in dataclasses.fields(RunResult)}
    logged = [name for name, _, _ in fields(L.LG)]
    assert set(logged) <= result and len(logged) == len(set(logged))
    assert len(logged) == len(L.LG)  # every fixed log column fills a RunResult field


def test_the_reference_columns_are_the_keys_reference_tracks_gives(tmp_path) -> None:
    from quad_ctrl.paths import scenarios_dir
    from quad_ctrl.references import reference_tracks
    from quad_ctrl.scenario import load_scenario

    sc = load_scenario(scenarios_dir() / "figure_eight.toml")
    t = np.arange(3) * sc.file.control.period
    tr = reference_tracks(sc, t, pos0_world=np.zeros(3), g=9.81)
    cols = {name: width for name, _, width in fields(L.RF)}
    assert set(cols) == set(tr)
    for name, width in cols.items():
        assert np.asarray(tr[name]).reshape(len(t), -1).shape[1] == width, name


def test_the_drivers_cache_is_keyed_on_the_package_source_with_the_spec_in_it() -> None:
    # a change of a table changes the constants the drivers froze: their disk cache must miss
    from pathlib import Path

    from quad_ctrl import slots
    from quad_ctrl.sim import drivers

    root = Path(jit.__file__).resolve().parent.parent
    for mod in (L, slots, KA):
        assert Path(mod.__file__).resolve().is_relative_to(root)  # hashed by package_stamp
    jit.package_stamp.cache_clear()
    v = drivers.variant(0)  # a flag set's drivers (quad_ctrl.sim.flags), closures of the module
    for disp in (drivers.advance, drivers._drive_single, drivers._drive_batch, *v):
        assert disp._cache._impl.locator.get_source_stamp() == jit.package_stamp()


def test_the_drivers_arrays_are_a_module_level_named_tuple() -> None:
    # module level: numba pickles the type of a cached driver's argument by reference
    from quad_ctrl.sim.arrays import LoopArrays

    assert LoopArrays.__qualname__ == "LoopArrays" and issubclass(LoopArrays, tuple)
    hints = typing.get_type_hints(LoopArrays)
    assert list(hints) == list(LoopArrays._fields)
    assert len(LoopArrays._fields) == 31 and LoopArrays._fields[-1] == "flags"


@pytest.mark.parametrize("n", [1, 2])
def test_a_group_sets_every_declared_field_and_takes_no_other(n) -> None:
    from quad_ctrl.paths import scenarios_dir
    from quad_ctrl.scenario import load_scenario
    from quad_ctrl.sim.arrays import LoopArrays
    from quad_ctrl.sim.group import Group
    from quad_ctrl.sim.loop import _Group, member

    sc = load_scenario(scenarios_dir() / "paper.toml", overrides=["duration=0.1"])
    g = _Group([member(sc, "composite", False)] * n, False, 0, None)
    declared = [f.name for f in dataclasses.fields(Group)]
    missing = [name for name in declared if not hasattr(g, name)]
    assert missing == []  # the builder set every field
    assert not hasattr(g, "__dict__")  # slots: nothing else can be set
    with pytest.raises(AttributeError):
        g.not_a_field = 1
    if n == 1:  # the MjData's own memory, and the drivers' arrays are views of the group's
        assert g.data is not None and np.shares_memory(g.qpos, g.data.qpos)
        a = g.loop_arrays(0)
        assert isinstance(a, LoopArrays) and np.shares_memory(a.status, g.status)
        assert a.i0 == 0 and a.row0 == 0 and a.observer == g.has_observer
        assert a.flags == g.flags.bits
    else:  # a batch: the staged state was committed to the shards and dropped
        assert g.data is None and g.qpos is None and g.shards is not None
    assert g.vs.shape == (n, L.VS_LEN) and g.log.shape == (n, 0, L.LG_LEN)
