"""The building blocks of the scenario tables: strict models and constrained numbers."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

Positive = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
Vec3 = tuple[float, float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(
        strict=True, extra="forbid", frozen=True, allow_inf_nan=False, defer_build=True
    )


def omit_defaults(data: dict[str, Any], model: BaseModel, keys: tuple[str, ...]) -> dict[str, Any]:
    """``data`` (a dump of ``model``) without those of ``keys`` that hold their default.

    Keys added to a table after a release are dumped (``summary.json``'s parsed scenario) only
    when a scenario sets them: the dump of every earlier scenario stays byte-identical.
    """
    fields = type(model).model_fields
    return {
        k: v for k, v in data.items() if not (k in keys and getattr(model, k) == fields[k].default)
    }


#: a name that is also an output folder's (scenario, sweep, tune): letters, digits, ``_.-``,
#: not only dots (``.`` and ``..`` would name the folder above, or the working one)
FOLDER_NAME = r"^[A-Za-z0-9_.-]*[A-Za-z0-9_-][A-Za-z0-9_.-]*$"
