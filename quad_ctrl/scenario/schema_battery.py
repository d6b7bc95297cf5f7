"""``[battery]``: the flight pack whose loaded voltage sets each rotor's thrust ceiling.

Equations and sources: :mod:`quad_ctrl.sim.battery`.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from quad_ctrl.scenario.schema_common import _Strict


class Battery(_Strict):
    """``[battery]``: a LiPo pack (cells in series), its capacity, resistance and charge."""

    cells: Annotated[int, Field(ge=1, le=14)] = Field(description="LiPo cells in series [-]")
    capacity: Annotated[float, Field(gt=0, le=1e6)] = Field(description="capacity [mAh]")
    internal_resistance: Annotated[float, Field(ge=0, le=10)] = Field(
        description="pack internal resistance R (all cells) [ohm]"
    )
    initial_charge: Annotated[float, Field(ge=0, le=1)] = Field(
        default=1.0, description="state of charge at t = 0 [-] (1: full)"
    )
    efficiency: Annotated[float, Field(gt=0, le=1)] = Field(
        default=0.5,
        description="ideal (momentum-theory) rotor power over the electrical power drawn [-] "
        "(propeller figure of merit x motor and ESC efficiency; 0.5 typical of small multirotors)",
    )
