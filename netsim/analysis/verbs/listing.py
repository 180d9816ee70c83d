"""``netsim list protocols|models|kinds|keys``: what a scenario can name, generated from the
registries, the message kinds and the scenario schema (so nothing here is edited by hand when a
model, a protocol or a key is added)."""

from __future__ import annotations

import csv
import importlib
import io
import json
import sys
from typing import Any

from netsim.core.registry import Registry

# modules that register models by importing them; a registry in any other imported module of
# these packages is found too
REGISTRY_MODULES = (
    "netsim.protocols",
    "netsim.physics.deployment",
    "netsim.physics.channel",
    "netsim.physics.radio",
    "netsim.physics.control_library",
)
PACKAGES = ("netsim",)

KIND_DESCRIPTIONS = {
    "UL_DATA": "sensor -> own AP, a sensor sample in the UL slot (radio)",
    "DL_CONTROL": "AP -> own actuator, the control input in the DL slot (radio)",
    "GRANT": "AP -> own sensor, intra-subnetwork scheduling grant (not inter-subnetwork signalling)",
    "RSSI_SENSE": "a sensing operation: interference plus noise on one sub-band",
    "CHANNEL_SENSE": "a sensing operation: one interfering link on one sub-band",
    "REF_SIGNAL": "reference signal on a chosen sub-band (Seq Greedy)",
    "CHANNEL_REPORT": "measured link gains, AP -> parent controller: one per message, or an AP's L N packed",
    "ALLOCATION": "parent controller -> AP: sub-band and power",
    "PARAMS": "tuned policy parameters, parent -> AP: sent once, or resent until acknowledged",
    "PARAMS_ACK": "AP -> parent controller: the AP holds its PARAMS (CADIC's reliable configuration)",
    "ACK": "actuator -> own AP, the control it holds, after the UL data in the UL slot (radio, intra-subnetwork)",
}


def registries() -> dict[str, Registry]:
    """Every model registry, by what it registers (e.g. "mobility model")."""
    for name in REGISTRY_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a module moved: its registry is found where it went
            if exc.name != name:
                raise
    found: dict[str, Registry] = {}
    for mod_name, module in list(sys.modules.items()):
        if module is None or mod_name.split(".")[0] not in PACKAGES:
            continue
        for value in vars(module).values():
            if isinstance(value, Registry):
                found.setdefault(value.what, value)
    return dict(sorted(found.items()))


def protocol_rows() -> list[dict]:
    from netsim.protocols import PROTOCOLS

    rows = []
    for name in PROTOCOLS.names():
        cls = PROTOCOLS.get(name)
        rows.append(
            {
                "name": name,
                "display_name": getattr(cls, "display_name", "") or "",
                "description": _first_line(cls.__doc__),
            }
        )
    return rows


def model_rows() -> list[dict]:
    return [
        {"registry": what, "name": name, "description": _first_line(getattr(reg.get(name), "__doc__", ""))}
        for what, reg in registries().items()
        for name in reg.names()
    ]


def kind_rows() -> list[dict]:
    from netsim.engine.message import Kind

    return [
        {"kind": k.value, "description": getattr(k, "description", None) or KIND_DESCRIPTIONS.get(k.value, "")}
        for k in Kind
    ]


def _fields(model) -> dict:
    fields = getattr(model, "model_fields", None)
    if fields is None:
        fields = getattr(model, "__pydantic_fields__", None)
    return fields or {}


def _is_section(annotation) -> bool:
    return isinstance(annotation, type) and bool(_fields(annotation))


def key_rows(model=None, prefix: str = "") -> list[dict]:
    """Every scenario key, dotted, with default, unit and description, walking the schema."""
    if model is None:
        from netsim.scenario.config import Scenario

        model = Scenario
    from netsim.core.schema import RegistrySection

    rows: list[dict] = []
    for name, field in _fields(model).items():
        key = f"{prefix}{name}"
        if _is_section(field.annotation):
            rows.extend(key_rows(field.annotation, key + "."))
            if issubclass(field.annotation, RegistrySection):  # its sub-sections come from its registry
                for section, params in field.annotation.sub_sections().items():
                    rows.extend(key_rows(params, f"{key}.{section}."))
            continue
        default = field.get_default(call_default_factory=True)
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        rows.append(
            {
                "key": key,
                "default": _plain(default),
                "unit": extra.get("unit", ""),
                "description": " ".join(filter(None, (field.description, _range(field)))),
            }
        )
    return rows


def _range(field) -> str:
    """A field's numeric bounds as text, e.g. "(in (0, 10000])", or "" without bounds."""
    bound = {
        k: getattr(m, k) for m in field.metadata for k in ("gt", "ge", "lt", "le") if getattr(m, k, None) is not None
    }
    lo = f"({bound['gt']:g}" if "gt" in bound else f"[{bound['ge']:g}" if "ge" in bound else None
    hi = f"{bound['lt']:g})" if "lt" in bound else f"{bound['le']:g}]" if "le" in bound else None
    if lo and hi:
        return f"(in {lo}, {hi})"
    if lo:
        return f"({'>' if lo[0] == '(' else '>='} {lo[1:]})"
    if hi:
        return f"({'<' if hi[-1] == ')' else '<='} {hi[:-1]})"
    return ""


def _plain(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if hasattr(v, "model_dump"):
        return v.model_dump(mode="json")
    if hasattr(v, "value") and not isinstance(v, (int, float, str)):  # an Enum
        return v.value
    try:
        json.dumps(v)
    except (TypeError, ValueError):
        return str(v)
    return v


def _first_line(doc: str | None) -> str:
    """The first sentence of a docstring's first paragraph, on one line."""
    para = " ".join((doc or "").strip().split("\n\n")[0].split())
    end = para.find(". ")
    text = para if end < 0 else para[: end + 1]
    return text if len(text) <= 100 else text[:97].rstrip() + "..."


ROWS = {"protocols": protocol_rows, "models": model_rows, "kinds": kind_rows, "keys": key_rows}


def render(what: str, fmt: str = "table") -> str:
    """The rows of ``what`` as an aligned table, CSV or one JSON document (an array of row objects)."""
    rows = ROWS[what]()
    if fmt == "json":
        return json.dumps(rows, indent=1) + "\n"
    cells = [{k: v if isinstance(v, str) else json.dumps(v) for k, v in r.items()} for r in rows]
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else [], lineterminator="\n")
        w.writeheader()
        w.writerows(cells)
        return buf.getvalue()
    from netsim.analysis.tables import render as render_table

    return render_table(cells, None, "table")
