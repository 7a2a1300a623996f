"""The building blocks of the config models: strict numbers (a string or a boolean is an error, not
coerced; every number finite) and the frozen, closed base model."""

from __future__ import annotations

from typing import Annotated

from pydantic import AliasChoices, BaseModel, ConfigDict, Field
from pydantic import Strict as PydanticStrict

# Numbers from files must be numbers: a string ("0.05") or a boolean is an error, not coerced; and
# every number must be finite (the base model's allow_inf_nan=False).
Num = Annotated[float, PydanticStrict()]
Int = Annotated[int, PydanticStrict()]
Vec3 = tuple[Num, Num, Num]


class Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


def renamed(name: str, old: str, default, **bounds):
    """A field `name` that was once `old` (a rate in 1/s was named *_hz): files that use the old name
    still load, and are written back with the new one."""
    return Field(default, validation_alias=AliasChoices(name, old), **bounds)
