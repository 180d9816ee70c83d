"""Which settings make two runs different, derived from the schema.

A scenario field that says how a run is made rather than what it models carries a tag
``json_schema_extra={"study": ROLE}`` (:data:`TAG`), one of :data:`ROLES`:

=========  =============================================  ==========
role       what the field is to a study                   the field
=========  =============================================  ==========
split      how the work is split (never tells runs apart)  ``batch``
label      what the run is called                          ``name``
sample     which episodes are drawn                        ``seed``
size       how many episodes                               ``episodes``
selection  which protocols run                             ``protocols``
record     what is recorded beside the results             ``trace``
=========  =============================================  ==========

An untagged field is modelled. A study sets aside a set of roles: :data:`RUN` (a point run is the same
run whatever its batch: the runner, sweep, capacity), :data:`MODEL` (only what is modelled: ablate)
and :data:`SETUP` (what moves a tuning's objectives: the model and the seed). A new run setting is
one tagged field; no study lists keys."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pydantic when a schema is read (netsim --help stays light)
    from pydantic import BaseModel

TAG = "study"
ROLES = ("split", "label", "sample", "size", "selection", "record")
RUN = frozenset({"split"})
MODEL = frozenset(ROLES)
SETUP = MODEL - {"sample"}


def _model(model: type[BaseModel] | None) -> type[BaseModel]:
    if model is not None:
        return model
    from netsim.scenario.config import Scenario

    return Scenario


def roles(model: type[BaseModel] | None = None, prefix: str = "") -> dict[str, str]:
    """Dotted key -> role of every tagged field of ``model`` (default the scenario) and its sections,
    in schema order. ValueError for a tag that is not one of :data:`ROLES`."""
    from pydantic import BaseModel

    out: dict[str, str] = {}
    for name, f in _model(model).model_fields.items():
        extra = f.json_schema_extra if isinstance(f.json_schema_extra, dict) else {}
        role = extra.get(TAG)
        if role is not None:
            if role not in ROLES:
                raise ValueError(f"{prefix}{name}: study role {role!r} is not one of {', '.join(ROLES)}")
            out[f"{prefix}{name}"] = str(role)
        elif isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel):
            out.update(roles(f.annotation, f"{prefix}{name}."))
    return out


def keys(wanted: Collection[str], model: type[BaseModel] | None = None) -> tuple[str, ...]:
    """The dotted keys whose role is in ``wanted``, in schema order."""
    return tuple(k for k, r in roles(model).items() if r in wanted)


def _drop(data: dict, dotted: str) -> None:
    node: Any = data
    *parents, last = dotted.split(".")
    for p in parents:
        node = node.get(p) if isinstance(node, dict) else None
    if isinstance(node, dict):
        node.pop(last, None)


def identity(sc: BaseModel, ignore: Collection[str] = RUN) -> dict:
    """The resolved scenario ``sc`` as plain data without the fields whose role is in ``ignore``:
    two runs with equal identities are the same run (for the study that ignores those roles)."""
    data = sc.model_dump(mode="json")
    for key in keys(ignore, type(sc)):
        _drop(data, key)
    return data


def recorded(data: Any, ignore: Collection[str] = RUN) -> Any:
    """An identity recorded by an earlier invocation, read through today's schema: a field added since
    takes its default (as a point's scenario.yaml is read by the runner), so the directories made
    before it still resume. ``data`` unchanged if it is not a valid scenario any more (it then differs)."""
    from netsim.core.errors import UserError
    from netsim.scenario import config

    if not isinstance(data, dict):
        return data
    try:
        return identity(config.build(data), ignore)
    except UserError:
        return data


def differing(a: Any, b: Any, prefix: str = "") -> list[str]:
    """The dotted keys where the nested mappings ``a`` and ``b`` differ (sorted within each level)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out: list[str] = []
        for k in sorted(set(a) | set(b), key=str):
            out += differing(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]
