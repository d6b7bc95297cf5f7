"""``Scenario.replace``: validated variants of a scenario from Python (issue 24 item 7).

The variant must equal the same scenario parsed with ``--set`` (the one key-path mechanism),
record the changes under ``overrides``, and refuse a bad key or value naming it.
"""

from __future__ import annotations

import pytest

from quad_ctrl import ConfigError, load_scenario
from quad_ctrl.paths import scenarios_dir
from quad_ctrl.scenario import parse_scenario


def test_replace_equals_the_same_set_overrides_and_records_them():
    sc = load_scenario("paper")
    changes = {"plant.inertia_scale[2]": 1.2, "controllers.hinf.a": 3.0, "seed": 4}
    var = sc.replace(changes)
    text = (scenarios_dir() / "paper.toml").read_text()
    via_set = parse_scenario(text, sc.source, overrides=[f"{k}={v}" for k, v in changes.items()])
    assert var.file == via_set.file
    assert var.controller("hinf").params == via_set.controller("hinf").params
    assert var.file.plant.inertia_scale == (1.4, 1.4, 1.2)
    assert var.controller("hinf").params.a == 3.0 and var.file.seed == 4
    assert var.overrides == ("plant.inertia_scale[2]=1.2", "controllers.hinf.a=3.0", "seed=4")
    assert sc.file.plant.inertia_scale == 1.4 and sc.overrides == ()  # the original is unchanged
    again = var.replace({"plant.inertia_scale": [1.3, 1.35, 1.2]})  # chained: overrides add up
    assert again.file.plant.inertia_scale == (1.3, 1.35, 1.2)
    assert again.overrides[-1] == "plant.inertia_scale=[1.3, 1.35, 1.2]"
    assert again.controller("hinf").params.a == 3.0


@pytest.mark.parametrize(
    ("changes", "fragments"),
    [
        ({"plant.no_such_key": 1.0}, ["plant.no_such_key"]),
        ({"plant.inertia_scale": -1.0}, ["plant.inertia_scale", "-1"]),
        ({"control.period": "fast"}, ["control.period", "fast"]),
        ({"plant..x": 1.0}, ["plant..x", "not a dotted scenario key"]),
        ({"seed.x": 1}, ["seed.x", "not inside a table"]),
    ],
)
def test_a_bad_key_or_value_is_refused_naming_it(changes, fragments):
    with pytest.raises(ConfigError) as info:
        load_scenario("paper").replace(changes)
    text = str(info.value)
    assert all(f in text for f in fragments), text


def test_replace_takes_a_mapping_only():
    with pytest.raises(ConfigError, match="mapping"):
        load_scenario("paper").replace([("seed", 1)])  # type: ignore[arg-type]


def test_run_many_is_public_and_equals_single_runs_of_replaced_variants():
    import quad_ctrl

    assert "run_many" in quad_ctrl.__all__
    base = load_scenario("paper").replace({"duration": 0.2})
    variants = [base.replace({"plant.inertia_scale": s}) for s in (1.0, 1.4, 1.8)]
    rows = quad_ctrl.run_many(variants, "hinf")  # one batch of three
    for var, row in zip(variants, rows, strict=True):
        single = quad_ctrl.run(var, "hinf")  # the single-run path
        assert row["iae"] == single.metrics.iae  # batched runs are bit-identical to single ones
        assert row["termination"] == single.termination == "completed"
    assert len({row["iae"] for row in rows}) == 3  # the variants differ
