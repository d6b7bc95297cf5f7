"""``bench --scaling``: the table's shape and its physics-free invariants (no timing asserted)."""

import pytest

from quad_ctrl.studies.scaling import DURATION_S, scaling_table

pytestmark = pytest.mark.slow  # compiles the batch drivers (about a minute cold)


def test_scaling_table_counts_what_it_ran():
    t = scaling_table(scenarios=("paper",), sizes=(1, 3), repeats=1)
    assert t["duration_s"] == DURATION_S == 0.5
    block = t["scenarios"]["paper"]
    assert [r["vehicles"] for r in block["rows"]] == [1, 3]
    for r in block["rows"]:
        # a ratio is the quotient of the two rates it is printed beside
        assert r["ratio"] == round(r["vehicle_steps_per_s"] / r["bare_batch_steps_per_s"], 4) or (
            abs(r["ratio"] - r["vehicle_steps_per_s"] / r["bare_batch_steps_per_s"]) < 1e-3
        )
        assert r["vehicle_steps_per_s"] > 0 and r["setup_s_per_run"] > 0
        assert r["peak_traced_mib"] >= 0
    mem = block["memory_vs_duration"]
    assert mem["vehicles"] == 3 and mem["peak_traced_mib_at_4x_duration"] >= 0
    assert block["mjdata_allocated_bytes_per_vehicle"] > 0
