"""The layers import downwards only (docs/ARCHITECTURE.md): physics < engine < protocols <
analysis < orchestration, with one allowed import back up (the engine looks protocols up by name).

Every import statement is read with ast, lazy imports inside functions included; imports under
``if TYPE_CHECKING:`` (annotations only) do not count."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[1]
# the physics and the foundations everything may use (schema base, registries, errors, files, time,
# the run directory's contract)
PHYSICS = (
    "netsim.physics",
    "netsim.physics.radio",
    "netsim.physics.control",
    "netsim.core.rng",
    "netsim.core.registry",
    "netsim.core.errors",
    "netsim.core.schema",
    "netsim.core.files",
    "netsim.core.ownership",
    "netsim.core.timing",
    "netsim.core.results",
)
LEVEL = {"physics": 0, "engine": 1, "protocols": 2, "analysis": 3, "orchestration": 4}
ALLOWED_UP = {("netsim.engine.simulation", "protocols")}  # the protocol registry, by name
# Known upward imports that are to go (empty: none is left).
PENDING_UP: set[tuple[str, str]] = set()


def layer(module: str) -> str | None:
    if module.startswith(PHYSICS):
        return "physics"
    if module.startswith("netsim.engine"):
        return "engine"
    if module.split(".")[0] in ("protocols", "analysis"):
        return module.split(".")[0]
    if module.split(".")[0] == "netsim":
        return "orchestration"
    return None


def _type_only(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (imports for annotations only; they never run)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            out.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return out


def imports(path: Path) -> set[str]:
    out = set()
    tree = ast.parse(path.read_text())
    skip = _type_only(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module in ("netsim", "analysis"):  # from netsim import radio
                out.update(f"{node.module}.{a.name}" for a in node.names)
            else:
                out.add(node.module)
    return out


def upward_imports() -> set[tuple[str, str]]:
    found = set()
    for package in ("netsim", "protocols", "analysis"):
        for path in (ROOT / package).rglob("*.py"):
            module = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
            src = layer(module)
            for target in imports(path):
                dst = layer(target)
                if src and dst and LEVEL[dst] > LEVEL[src]:
                    found.add((module, target))
    return found


def test_imports_run_down_the_layers():
    up = upward_imports()
    assert up - ALLOWED_UP - PENDING_UP == set(), "imports back up the layers"
    assert len(ALLOWED_UP) <= 1


def test_pending_upward_imports_still_exist():
    """A pending entry that is gone must leave PENDING_UP (so the set only shrinks)."""
    assert PENDING_UP <= upward_imports()
