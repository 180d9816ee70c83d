"""The layers import downwards only (docs/ARCHITECTURE.md): foundations < physics < engine < protocols <
scenario < analysis < studies and commands, each a package of ``netsim``, with one allowed import back up
(the engine looks protocols up by name). Every module of netsim is in exactly one layer.

Every import statement is read with ast, lazy imports inside functions included; imports under
``if TYPE_CHECKING:`` (annotations only) do not count."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[1]
# lowest first: a module imports only from its own layer and the layers before it
LAYERS = (
    ("foundations", ("netsim.core",)),
    ("physics", ("netsim.physics",)),
    ("engine", ("netsim.engine",)),
    ("protocols", ("netsim.protocols",)),
    ("scenario", ("netsim.scenario",)),
    ("analysis", ("netsim.analysis",)),
    (
        "studies and commands",
        ("netsim.studies", "netsim.commands", "netsim.rl", "netsim.api", "netsim.cli", "netsim.testing", "netsim"),
    ),
)
LEVEL = {name: i for i, (name, _) in enumerate(LAYERS)}
ALLOWED_UP = {("netsim.engine.simulation", "netsim.protocols")}  # the protocol registry, by name
# Known upward imports that are to go: `netsim plot` reads the verb's default directory name and the
# sweep's manifest name from the modules that state them.
PENDING_UP: set[tuple[str, str]] = {
    ("netsim.analysis.verbs.plot", "netsim.commands.plot"),
    ("netsim.analysis.verbs.plot", "netsim.studies.sweep"),
}


def modules() -> dict[str, Path]:
    out = {}
    for path in (ROOT / "netsim").rglob("*.py"):
        out[".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")] = path
    return out


def layer(module: str) -> str | None:
    best = None
    for name, packages in LAYERS:
        for p in packages:
            if (module == p or module.startswith(p + ".")) and (best is None or len(p) > len(best[1])):
                best = (name, p)
    return best[0] if best else None


def _type_only(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (imports for annotations only; they never run)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            out.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return out


def imports(path: Path, known: set[str]) -> set[str]:
    out = set()
    tree = ast.parse(path.read_text())
    skip = _type_only(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:  # from netsim.physics import radio: the module netsim.physics.radio
                full = f"{node.module}.{a.name}"
                out.add(full if full in known else node.module)
    return out


def upward_imports() -> set[tuple[str, str]]:
    found = set()
    mods = modules()
    for module, path in mods.items():
        src = layer(module)
        for target in imports(path, set(mods)):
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


def test_every_module_is_in_a_layer_and_netsim_is_the_one_import_name():
    """No module outside the layers; the top of netsim holds only its public surface (the API, the CLI's
    main, the plugin authors' contract suite); no other top-level package ships beside it."""
    mods = modules()
    assert all(layer(m) for m in mods)
    top = {m for m in mods if m.count(".") == 1 and not (ROOT / Path(*m.split("."))).is_dir()}
    assert top == {"netsim.api", "netsim.cli", "netsim.testing"}
    assert not list(ROOT.glob("protocols/**/*.py")) and not list(ROOT.glob("analysis/**/*.py"))
