"""``quad-ctrl list`` and ``quad-ctrl validate``: what is shipped, what a file holds."""

from __future__ import annotations

import argparse
from typing import Any

from quad_ctrl.cli.exits import EXIT_OK
from quad_ctrl.errors import escape_text


def _cmd_list(args: argparse.Namespace) -> int:
    from quad_ctrl.controllers import CONTROLLERS
    from quad_ctrl.disturbances import DISTURBANCES
    from quad_ctrl.outputs import strictjson  # lazily: numpy is heavy at start-up
    from quad_ctrl.paths import shipped_scenarios
    from quad_ctrl.vehicle.resolve import shipped_vehicles

    data = {
        "controllers": CONTROLLERS.names(),
        "disturbances": DISTURBANCES.names(),
        "scenarios": list(shipped_scenarios()),
        "vehicles": list(shipped_vehicles()),
        # model edits a scenario can make (MjSpec), besides the torque disturbances above
        "model_effects": ["payload", "inertia", "rotor_loss", "motor_lag", "rotor_delay"],
    }
    # plugins whose import raised: skipped (and reported once on stderr), the rest works
    plugin_errors = CONTROLLERS.errors + DISTURBANCES.errors
    if args.json:
        from quad_ctrl.metric_docs import METRIC_DEFINITIONS

        doc = {
            **data,
            "plugin_errors": plugin_errors,
            "metrics": METRIC_DEFINITIONS,
            "extra_signals": _extra_signals(CONTROLLERS),
        }
        print(strictjson.dumps(doc))
        return EXIT_OK
    for key, names in data.items():
        print(f"{key}:")
        for n in names:
            origin = ""
            if key == "controllers" and CONTROLLERS.origin(n) != "quad_ctrl":
                origin = f"  ({CONTROLLERS.origin(n)})"
            print(f"  {n}{origin}")
    if plugin_errors:  # skipped entry points: a failed import or a name already taken
        print("plugin_errors (skipped):")
        for e in plugin_errors:
            print(f"  {escape_text(e['name'])}  (entry point {escape_text(e['entry_point'])}, "
                  f"{escape_text(e['distribution'])}): {e['error']}")  # fmt: skip
    return EXIT_OK


def _extra_signals(registry: Any) -> dict[str, list[dict[str, Any]]]:
    """Controller name -> its declared extra signals (name, unit, CSV column), if it has any."""
    from quad_ctrl.controllers.base import EXTRA_PREFIX, check_extra_signals

    out: dict[str, list[dict[str, Any]]] = {}
    for name in registry.names():
        try:
            names, units = check_extra_signals(registry.get(name))
        except ValueError:  # changed after its definition: refused when a run is set up
            continue
        if names:
            out[name] = [
                {"name": n, "unit": u, "csv_column": EXTRA_PREFIX + n}
                for n, u in zip(names, units, strict=True)
            ]
    return out


def _cmd_validate(args: argparse.Namespace) -> int:
    from quad_ctrl.cli.run import print_vehicle_notes
    from quad_ctrl.resources import check_run
    from quad_ctrl.scenario import load_scenario
    from quad_ctrl.sim.dryrun import preflight

    sc = load_scenario(args.scenario, overrides=args.overrides)
    print_vehicle_notes(sc)
    # the run's own memory check (quad-ctrl run refuses the same scenario the same way)
    est = check_run(sc, len(sc.controllers), max_memory=args.max_memory)
    # what the run computes before its first step: compile, authority, each run set up
    preflight(sc, [c.label for c in sc.controllers], set_up=True)
    labels = ", ".join(f"{c.label} ({c.name})" for c in sc.controllers)
    print(
        f"ok: {escape_text(sc.source)}: scenario {sc.name}, {sc.n_steps} physics steps of "
        f"{sc.file.physics.timestep} s, controllers: {labels}, "
        f"{len(sc.disturbances)} disturbance(s); a run needs about "
        f"{est['memory_bytes'] / 2**20:.0f} MiB"
    )
    return EXIT_OK
