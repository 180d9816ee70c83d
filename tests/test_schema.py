"""The scenario schema is the only place a physics default is stated (issue #12, item 1).

Walks every section of the schema (deployment, channel, radio, control and every protocol's section)
and parses (ast) every module under netsim/ and netsim/protocols/: outside the schema classes, no class
attribute, function keyword default, keyword argument or assignment may state a literal for a
schema field name (a keyword argument or an assignment only when the literal equals the schema
default: ``x = 15`` is a restatement, ``n_subnets=4`` in a helper is not a default).
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

from pydantic import BaseModel

from netsim.scenario import config

ROOT = Path(__file__).resolve().parent.parent
PHYSICS_SECTIONS = ("deployment", "channel", "radio", "control")


def schema_sections() -> dict[str, type[BaseModel]]:
    """Dotted section name -> its pydantic model class."""
    out = {s: config.Scenario.model_fields[s].annotation for s in PHYSICS_SECTIONS}
    sections = getattr(config, "protocol_sections", None)
    if sections is not None:
        out.update({f"protocol.{k}": v for k, v in sections().items()})
    else:  # the schema before issue #12: sections were fields of ProtocolsConfig
        for k, f in config.ProtocolsConfig.model_fields.items():
            if isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel):
                out[f"protocol.{k}"] = f.annotation
    return out


def _plain(v):
    return list(v) if isinstance(v, tuple) else v


def schema_defaults() -> dict[str, list]:
    """Field name -> the defaults it has in the schema (a name may be in several sections)."""
    out: dict[str, list] = {}
    for cls in schema_sections().values():
        for name, f in cls.model_fields.items():
            out.setdefault(name, []).append(_plain(f.get_default(call_default_factory=True)))
    return out


def schema_class_names() -> set[tuple[str, str]]:
    """(file, class name) of every schema class and its bases up to pydantic's BaseModel."""
    out = set()
    for cls in schema_sections().values():
        for c in cls.__mro__:
            if c is BaseModel or not issubclass(c, BaseModel):
                continue
            out.add((str(Path(inspect.getfile(c)).resolve()), c.__qualname__.split(".")[0]))
    return out


def _literal(node: ast.AST):
    """The value of a literal expression (numbers, strings, booleans, tuples/lists of them), else a
    sentinel."""
    try:
        v = ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return _NOT
    if v is None:
        return _NOT
    return _plain(v)


_NOT = object()


def _same(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


class _Finder(ast.NodeVisitor):
    def __init__(self, path: Path, defaults: dict[str, list], skip: set[str], with_lookups: bool = False):
        self.path, self.defaults, self.skip, self.with_lookups = path, defaults, skip, with_lookups
        self.hits: list[str] = []
        self._class: list[str] = []
        self._seen: set[int] = set()  # class-body assignments, already checked as class attributes

    def _hit(self, node: ast.AST, what: str) -> None:
        self.hits.append(f"{self.path.relative_to(ROOT)}:{node.lineno}: {what}")

    def _equal_default(self, name: str, value) -> bool:
        return any(_same(value, d) for d in self.defaults[name])

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        if not self._class and node.name in self.skip:
            return  # a schema class: the one place defaults are stated
        self._class.append(node.name)
        for stmt in node.body:
            target = value = None
            if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                target, value = stmt.target.id, stmt.value
            elif isinstance(stmt, ast.Assign) and len(stmt.targets) == 1 and isinstance(stmt.targets[0], ast.Name):
                target, value = stmt.targets[0].id, stmt.value
            if target in self.defaults and value is not None and _literal(value) is not _NOT:
                self._hit(stmt, f"class attribute {node.name}.{target} = {ast.unparse(value)}")
                self._seen.add(id(stmt))
        self.generic_visit(node)
        self._class.pop()

    def _function(self, node) -> None:
        a = node.args
        positional = a.posonlyargs + a.args
        pairs = list(zip(positional[len(positional) - len(a.defaults) :], a.defaults))
        pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
        for arg, default in pairs:
            if arg.arg in self.defaults and _literal(default) is not _NOT:
                self._hit(node, f"keyword default {node.name}({arg.arg}={ast.unparse(default)})")
        self.generic_visit(node)

    visit_FunctionDef = visit_AsyncFunctionDef = _function

    def visit_Call(self, node: ast.Call) -> None:
        if self.with_lookups:
            self.lookups(node)
        for kw in node.keywords:
            if kw.arg in self.defaults:
                v = _literal(kw.value)
                if v is not _NOT and self._equal_default(kw.arg, v):
                    self._hit(node, f"keyword argument {kw.arg}={ast.unparse(kw.value)} (the schema default)")
        self.generic_visit(node)

    def lookups(self, node: ast.Call) -> None:
        """``mapping.get("field", literal)`` with the schema default: a resolved scenario read with the
        default restated as the fallback."""
        f = node.func
        if isinstance(f, ast.Attribute) and f.attr == "get" and len(node.args) == 2:
            key = node.args[0]
            if isinstance(key, ast.Constant) and isinstance(key.value, str) and key.value in self.defaults:
                v = _literal(node.args[1])
                if v is not _NOT and self._equal_default(key.value, v):
                    self._hit(node, f"lookup {ast.unparse(node)} (the schema default as fallback)")

    def visit_Assign(self, node: ast.Assign) -> None:
        if id(node) not in self._seen:
            for t in node.targets:
                name = t.id if isinstance(t, ast.Name) else t.attr if isinstance(t, ast.Attribute) else None
                if name in self.defaults:
                    v = _literal(node.value)
                    if v is not _NOT and self._equal_default(name, v):
                        self._hit(node, f"assignment {ast.unparse(t)} = {ast.unparse(node.value)} (the schema default)")
        self.generic_visit(node)


def restatements(paths, with_lookups: bool = False) -> list[str]:
    defaults = schema_defaults()
    skip_by_file: dict[str, set[str]] = {}
    for f, c in schema_class_names():
        skip_by_file.setdefault(f, set()).add(c)
    hits: list[str] = []
    for path in paths:
        finder = _Finder(path, defaults, skip_by_file.get(str(path.resolve()), set()), with_lookups)
        finder.visit(ast.parse(path.read_text(), str(path)))
        hits += finder.hits
    return hits


def source_files() -> list[Path]:
    return sorted(p for d in ("netsim", "protocols") for p in (ROOT / d).rglob("*.py"))


def test_schema_sections_are_found():
    sections = schema_sections()
    assert {"deployment", "channel", "radio", "control"} <= set(sections)
    assert any(k.startswith("protocol.") for k in sections)
    assert len(schema_defaults()) > 40


def test_no_physics_default_outside_the_schema():
    hits = restatements(source_files())
    assert not hits, "physics defaults stated outside the schema:\n" + "\n".join(hits)


def test_no_lookup_restates_a_default():
    hits = restatements(source_files(), with_lookups=True)
    assert not hits, "physics defaults restated as lookup fallbacks:\n" + "\n".join(hits)


def test_the_walk_finds_a_restated_default(tmp_path):
    """The check can fail: a module restating defaults in each of the five ways is flagged."""
    bad = ROOT / "netsim" / "_restated_for_test.py"
    src = (
        "class P:\n    fc_ghz = 10.0\n"
        "def f(x, subnet_radius_m=2.0):\n    return x\n"
        "def g():\n    return f(1, clutter_density=0.35)\n"
        "speed_mps = 3.0\n"
        "def h(sc):\n    return sc.get('n_subnets', 15)\n"
    )
    bad.write_text(src)
    try:
        hits = restatements([bad])
        with_lookups = restatements([bad], with_lookups=True)
    finally:
        bad.unlink()
    assert len(hits) == 4, hits
    assert len(with_lookups) == 5, with_lookups
