"""What the analysis knows of a protocol, read from its class (``protocols.info``): the paper's
names, its colour, whether it coordinates, its allocation period and the paper's cost formula.

Labels that are not registered protocol names (a tuning variant, "cadic (re-tuned)", a protocol of
a plugin that is not loaded) fall back to the label itself, no coordination, period 1, no formula,
and a cycled colour.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from netsim import protocols
from netsim.protocols.base import Protocol

_CYCLE = ["tab:olive", "tab:pink", "tab:gray", "gold", "navy", "teal", "maroon"]


def protocol_class(name: str) -> type[Protocol] | None:
    """The registered class of protocol ``name``, or None."""
    try:
        return protocols.info(name)
    except KeyError:
        return None


def by_label(label: str) -> type[Protocol] | None:
    """The registered class whose name, display name or short name is ``label`` (any case)."""
    key = str(label).strip().lower()
    for name in protocols.names():
        cls = protocols.info(name)
        if key in (name, cls.display_name.lower(), cls.short_name.lower()):
            return cls
    return None


def display_name(name: str) -> str:
    """The paper's figure name of protocol ``name`` ("CADIC (Proposed)"), else ``name``."""
    cls = protocol_class(name)
    return cls.display_name or name if cls else name


def short_name(name: str) -> str:
    """The short axis label of protocol ``name`` ("Seq G."), else ``name``."""
    cls = protocol_class(name)
    return cls.short_name or name if cls else name


def coordinating(names: Sequence[str]) -> list[str]:
    """The protocols among ``names`` that coordinate (sense or signal to allocate), in order."""
    return [n for n in names if (cls := protocol_class(n)) is not None and cls.coordinates]


def colour(label: str, index: int = 0) -> str:
    """Plot colour of a protocol given by name, display name or short name: the class's ``colour``,
    else one from a cycle by ``index``."""
    cls = by_label(label)
    if cls is not None and cls.colour:
        return cls.colour
    return _CYCLE[index % len(_CYCLE)]


def period_frames(name: str, scenario: Mapping) -> int:
    """Allocation period (frames) of protocol ``name`` under the resolved scenario mapping
    (``scenario.yaml`` of a run): its section validated by the class's own Params."""
    cls = protocol_class(name)
    if cls is None or cls.section is None:
        return 1
    assert cls.Params is not None  # a protocol with a section declares its Params
    section = (scenario.get("protocol") or {}).get(cls.section) or {}
    return cls.Params.model_validate(section).period()


def paper_cost(name: str, n: int, L: int) -> tuple[float, float]:
    """The paper's execution cost per period of ``name``: (sensing per subnetwork, signalling)."""
    cls = protocol_class(name)
    return (0, 0) if cls is None else cls.paper_cost(n, L)
