"""The base of every scenario section: a frozen pydantic model that rejects unknown keys.

A section is at the same time the physics' parameter class (``DeploymentParams``, ``ChannelParams``,
``RadioParams``, ``ControlParams``, each protocol's ``Params``): one definition per field, written as
``Field(default, <constraints>, description="...", json_schema_extra={"unit": "m"})`` (``unit``
omitted for dimensionless fields). Frozen models are hashable (``control``'s LQR cache relies on it).
"""

from __future__ import annotations

from typing import TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError
from pydantic_core import PydanticCustomError


class Section(BaseModel):
    """A frozen, strict scenario section (unknown keys rejected; every float finite: NaN and ±inf are
    refused, in tuples too; a field that means something by ±inf says so with ``allow_inf_nan=True``)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


_T = TypeVar("_T", bound=tuple[float, ...])


def increasing(v: _T, what: str = "interval") -> _T:
    """``v`` if strictly increasing, else ValueError naming ``what``."""
    if any(b <= a for a, b in zip(v, v[1:])):
        raise ValueError(f"{what} must be strictly increasing, got {list(v)}")
    return v


def field_error(field: str, message: str) -> PydanticCustomError:
    """An error for a model validator that belongs to a field below the validated model
    (``field``, dotted, relative to it); ``config`` appends the field to the error's location."""
    return PydanticCustomError("field_error", "{field}: {message}", {"field": field, "message": message})


def first_error(err: ValidationError) -> tuple[str, str]:
    """(dotted location, one-line message) of a validation error's first entry."""
    first = err.errors()[0]
    loc = [str(p) for p in first["loc"]]
    msg = first["msg"]
    if first["type"] == "field_error":
        loc.append(first["ctx"]["field"])
        msg = first["ctx"]["message"]
    elif first["type"] == "extra_forbidden":
        msg = "unknown key"
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    return ".".join(loc), msg
