"""The base of every scenario section: a frozen pydantic model that rejects unknown keys, and
:class:`RegistrySection`, a section with one sub-section per entry of a registry.

A section is at the same time the physics' parameter class (``DeploymentParams``, ``ChannelParams``,
``RadioParams``, ``ControlParams``, each protocol's ``Params``): one definition per field, written as
``Field(default, <constraints>, description="...", json_schema_extra={"unit": "m"})`` (``unit``
omitted for dimensionless fields). Frozen models are hashable (``control``'s LQR cache relies on it).
"""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError, model_validator
from pydantic_core import PydanticCustomError

from netsim.core.registry import Registry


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


def section_input(data: Any) -> Any:
    """A section given as a model (its fields and its registry-built sub-sections) as a mapping;
    anything else as it is (pydantic reports a wrong type)."""
    if isinstance(data, BaseModel):
        return {**data.model_dump(), **(data.__pydantic_extra__ or {})}
    return data


class RegistrySection(Section):
    """A section with its own fields plus one sub-section per entry of a registry that declares a
    ``Params`` model (``protocol.cadic``, ``signalling.backhaul``, ``channel.tensor``), each validated
    by that model (absent ones: its defaults; an error names ``<sub-section>.<field>``) and read as
    an attribute or with :meth:`section`. The sub-sections are the registry's at validation time
    (:meth:`Registry.sections`), so an entry registered later gets its sub-section.

    A subclass names its registry (:meth:`registry`), what an unknown key is called (``unknown``),
    and may rewrite the raw mapping before it is split (:meth:`prepare`: old keys, cross-key
    checks)."""

    model_config = ConfigDict(extra="allow")
    unknown: ClassVar[str] = "unknown key"

    @classmethod
    def registry(cls) -> Registry:
        """The registry whose entries give the sub-sections."""
        raise NotImplementedError

    @classmethod
    def sub_sections(cls) -> dict[str, type[BaseModel]]:
        """Sub-section name -> its model, in the registry's order."""
        return cls.registry().sections()

    @classmethod
    def prepare(cls, data: dict, sections: dict[str, type[BaseModel]]) -> dict:
        """The raw mapping, rewritten before it is split into fields and sub-sections (default: as is)."""
        return data

    @model_validator(mode="before")
    @classmethod
    def _split(cls, data: Any) -> Any:
        data = section_input(data)
        if not isinstance(data, dict):
            return data  # pydantic reports the wrong type
        sections = cls.sub_sections()
        data = cls.prepare(data, sections)
        out = {}
        for key, value in data.items():
            if key in cls.model_fields:
                out[key] = value
            elif key not in sections:
                raise field_error(str(key), f"{cls.unknown} (known: {', '.join([*cls.model_fields, *sections])})")
        for name, model in sections.items():
            value = data.get(name)
            if isinstance(value, model):
                out[name] = value
                continue
            try:
                out[name] = model.model_validate({} if value is None else value)
            except ValidationError as err:
                loc, msg = first_error(err)
                raise field_error(f"{name}.{loc}" if loc else name, msg) from None
        return out

    def section(self, name: str) -> BaseModel:
        """The validated sub-section ``name``."""
        return getattr(self, name)
