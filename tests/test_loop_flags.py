"""The loop's group flags (quad_ctrl.sim.flags): each group's variant, bit-identity, refusal.

The drivers are compiled per flag set (rotors, free flight, control at the physics rate, a
floor) with the set a compile-time constant. Checked here: every shipped scenario's group
gets the set its file implies (derived from the file, not from the group); the specialised
variants give the general variant's results bit for bit (the general variant reads each flag
per vehicle, as the loop did before); a specialised variant does not read the vehicles' own
flag entries (a tampered row changes the general run, not the specialised one); and a group
whose vehicles disagree with its set is refused at set-up.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quad_ctrl.paths import scenarios_dir
from quad_ctrl.scenario import load_scenario
from quad_ctrl.sim import drivers
from quad_ctrl.sim import group as group_mod
from quad_ctrl.sim import layout as L
from quad_ctrl.sim.flags import (
    FL_FREE,
    FL_GENERAL,
    FL_GROUND,
    FL_ONE_SUB,
    FL_ROTORS,
    GENERAL,
    LoopFlags,
    check_flags,
    group_flags,
)
from quad_ctrl.sim.loop import _Group, member, run_loop

SHIPPED = sorted(p.stem for p in scenarios_dir().glob("*.toml"))


def _scenario(name: str, duration: float | None = None):
    over = [] if duration is None else [f"duration={duration}"]
    return load_scenario(scenarios_dir() / f"{name}.toml", overrides=over)


def _expected(sc) -> LoopFlags:
    """The flag set the scenario file implies, read from the file alone."""
    sf = sc.file
    return LoopFlags(
        rotors=sf.vehicle.actuation in ("rotors", "wrench"),
        free=sf.vehicle.mount == "free",
        one_sub=round(sf.control.period / sf.physics.timestep) == 1,
        ground=bool(getattr(sf.vehicle, "ground", False)),
    )


def test_the_bits_are_distinct_and_the_general_set_is_only_its_bit() -> None:
    bits = [FL_GENERAL, FL_ROTORS, FL_FREE, FL_ONE_SUB, FL_GROUND]
    assert sorted(bits) == [1 << j for j in range(len(bits))]
    assert GENERAL.bits == FL_GENERAL
    every = LoopFlags(rotors=True, free=True, one_sub=True, ground=True)
    assert every.bits == FL_ROTORS | FL_FREE | FL_ONE_SUB | FL_GROUND
    assert LoopFlags().bits == 0 and LoopFlags().describe() == "none"
    assert every.describe() == "rotors free one_sub ground"


@pytest.mark.parametrize("name", SHIPPED)
def test_each_shipped_scenarios_group_runs_the_variant_of_its_flags(name: str) -> None:
    sc = _scenario(name)
    label = sc.controllers[0].label
    g = _Group([member(sc, label, False)], False, 0, None)
    want = _expected(sc)
    assert group_flags(g) == want and g.flags == want
    a = g.loop_arrays(0)
    assert a.flags == want.bits  # what drive_single dispatches on (drivers.variant(a.flags))
    assert drivers.variant(a.flags) is drivers.variant(want.bits)  # one variant per set


def test_the_shipped_scenarios_cover_both_values_of_every_flag() -> None:
    # otherwise a specialised branch would never run in the golden outputs
    sets = [_expected(_scenario(name)) for name in SHIPPED]
    for f in ("rotors", "free", "one_sub", "ground"):
        assert {getattr(s, f) for s in sets} == {True, False}, f


def _outcome_bits(outs) -> list:
    """Everything an outcome holds, as exact values (floats by their bits)."""
    rows = []
    for o in outs:
        m = dataclasses.asdict(o.metrics)
        rows.append((
            o.termination, o.termination_time, o.message, repr(sorted(m.items())),
            np.asarray(o.quat_final_wxyz).tobytes(), o.log.tobytes(), o.log.shape,
        ))  # fmt: skip
    return rows


@pytest.fixture
def general(monkeypatch):
    """Groups built while active run the general variant (every flag read per vehicle)."""

    def use() -> None:
        monkeypatch.setattr(group_mod, "group_flags", lambda g: GENERAL)

    return use


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "runs"),
    [("paper", 1), ("gust", 1), ("gust", 3), ("takeoff_landing", 1), ("sensor_noise", 2)],
)
def test_specialised_and_general_variants_give_bit_identical_runs(name, runs, general) -> None:
    sc = _scenario(name, 0.3)
    label = sc.controllers[0].label
    pairs = [(sc, label)] * runs  # B = 1 or a batch of one group
    special = _outcome_bits(run_loop(pairs, record=True))
    general()
    reference = _outcome_bits(run_loop(pairs, record=True))
    assert special == reference
    assert all(r[0] == "completed" for r in special)


@pytest.mark.slow
def test_a_specialised_variant_does_not_read_the_vehicles_flag_entries(monkeypatch, general):
    # rotors flag off in vehicle 0's row after set-up (the check bypassed): the general
    # variant then commands the torque actuators (a different run), the specialised one
    # still flies the group's rotors (the same run as untouched)
    sc = _scenario("gust", 0.3)
    label = sc.controllers[0].label
    untouched = _outcome_bits(run_loop([(sc, label)], record=True))
    configure = group_mod.configure_vehicle

    def tamper(g, k, mem) -> None:
        configure(g, k, mem)
        g.vi[k, L.VI_ROTORS] = 0

    monkeypatch.setattr(group_mod, "configure_vehicle", tamper)
    monkeypatch.setattr(group_mod, "check_flags", lambda *a: None)
    assert _outcome_bits(run_loop([(sc, label)], record=True)) == untouched
    general()
    assert _outcome_bits(run_loop([(sc, label)], record=True)) != untouched


@pytest.mark.parametrize("column", [L.VI_ROTORS, L.VI_GROUND, L.VI_NSUB])
def test_a_vehicle_disagreeing_with_its_groups_flags_is_refused_at_set_up(
    monkeypatch, column
) -> None:
    sc = _scenario("gust")
    configure = group_mod.configure_vehicle

    def tamper(g, k, mem) -> None:
        configure(g, k, mem)
        if k == 1:  # the other value of the flag: on/off, or nsub 1 <-> 2
            v = int(g.vi[k, column])
            g.vi[k, column] = (2 if v == 1 else 1) if column == L.VI_NSUB else 1 - v

    monkeypatch.setattr(group_mod, "configure_vehicle", tamper)
    label = sc.controllers[0].label
    name = {L.VI_ROTORS: "rotors", L.VI_GROUND: "ground", L.VI_NSUB: "one_sub"}[column]
    with pytest.raises(ValueError, match=f"vehicle 1 has {name} = "):
        _Group([member(sc, label, False)] * 2, False, 0, None)


def test_check_flags_refuses_a_mount_the_set_does_not_say() -> None:
    vi = np.zeros((2, L.VI_LEN), dtype=np.int64)
    vi[:, L.VI_NSUB] = 1
    adr = np.zeros(L.AD_LEN, dtype=np.int64)
    check_flags(LoopFlags(one_sub=True), vi, adr, range(2))  # the stand, torque: agrees
    adr[L.AD_FREE] = 1
    with pytest.raises(ValueError, match="mount"):
        check_flags(LoopFlags(one_sub=True), vi, adr, range(2))
    check_flags(GENERAL, vi, adr, range(2))  # the general variant reads them: nothing to refuse
