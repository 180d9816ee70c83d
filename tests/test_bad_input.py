"""Property-based: a mutated scenario is either accepted by ``validate`` or refused with exactly one
line on stderr and exit code 2, never a traceback; and what ``validate`` accepts, ``run`` runs for
one short episode (same overrides), while what it refuses, ``run`` refuses with the same line."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from netsim.cli import main
from netsim.config import Scenario

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--episodes", "1", "--batch", "1", "--set", "frames=2"]  # one short episode, for both verbs
BASE = Scenario.model_validate(
    {
        "name": "prop",
        "episodes": 1,
        "frames": 2,
        "batch": 1,
        "protocols": ["fp", "cadic"],
        "deployment": {"n_subnets": 3},
    }
).model_dump(mode="json")
NAMES = (
    "deployment.mobility",
    "channel.los",
    "channel.shadowing",
    "channel.fading",
    "radio.success",
    "radio.dl_interference",
    "protocol.cadic.chi",
    "protocol.sisa.ratio",
    "protocols",
)
CHECKS = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _paths(d: dict, prefix: str = "") -> tuple[list[str], list[str]]:
    """(leaf paths, section paths) of a nested mapping, dotted."""
    leaves, sections = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            sections.append(prefix + k)
            sub_leaves, sub_sections = _paths(v, f"{prefix}{k}.")
            leaves += sub_leaves
            sections += sub_sections
        else:
            leaves.append(prefix + k)
    return leaves, sections


LEAVES, SECTIONS = _paths(BASE)
# small, odd and out-of-range values (bounded, so that an accepted scenario stays cheap to run)
VALUES = st.one_of(
    st.sampled_from(
        [
            -1,
            0,
            1,
            2,
            3,
            7,
            -1.5,
            0.25,
            0.5,
            2.5,
            28.0,
            1e9,
            math.nan,
            math.inf,
            -math.inf,
            True,
            False,
            None,
            "",
            "x",
            [],
            {},
            [1],
            [28, 2],
            [2, 28],
            [0, 0],
            [1, 2, 3],
            {"a": 1},
        ]
    ),
    st.text(max_size=6),
)


def _set(d: dict, dotted: str, value) -> None:
    *parents, last = dotted.split(".")
    for p in parents:
        d = d[p]
    d[last] = value


def _get(d: dict, dotted: str):
    for p in dotted.split("."):
        d = d[p]
    return d


@st.composite
def mutated(draw) -> dict:
    data = yaml.safe_load(yaml.safe_dump(BASE))  # a deep copy
    how = draw(st.sampled_from(["value", "unknown key", "section as value", "value as section", "name"]))
    if how == "value":
        _set(data, draw(st.sampled_from(LEAVES)), draw(VALUES))
    elif how == "unknown key":
        where = draw(st.sampled_from([""] + SECTIONS))
        node = _get(data, where) if where else data
        node[draw(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8))] = draw(VALUES)
    elif how == "section as value":
        _set(data, draw(st.sampled_from(SECTIONS)), draw(VALUES))
    elif how == "value as section":
        path = draw(st.sampled_from(LEAVES))
        _set(data, path, {"value": _get(data, path)})
    else:
        path = draw(st.sampled_from(NAMES))
        name = draw(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=10))
        _set(data, path, [name] if path == "protocols" else name)
    return data


def _verb(argv, capsys) -> tuple[int, list[str]]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def _accepts_or_one_line(code: int, err: list[str]) -> None:
    assert code in (0, 2), (code, err)
    assert not any("Traceback" in line for line in err), err
    if code == 2:
        assert len(err) == 1 and err[0].startswith("netsim"), err


def _validate(path: Path, capsys) -> tuple[int, list[str]]:
    """validate (as given, then with the short-run overrides): accepted or one line, exit 2."""
    code, err = _verb(["validate", str(path)], capsys)
    _accepts_or_one_line(code, err)
    code, err = _verb(["validate", str(path), *SHORT], capsys)
    _accepts_or_one_line(code, err)
    return code, err


def _check_file(path: Path, capsys) -> None:
    code, err = _validate(path, capsys)
    out = path.parent / "run"
    run_code, run_err = _verb(
        ["run", str(path), *SHORT, "--out", str(out), "--workers", "1", "--quiet", "--no-figures"], capsys
    )
    if code == 0:
        assert run_code == 0, run_err
        assert (out / "plants.parquet").is_file()
    else:
        assert (run_code, run_err) == (code, err)
        assert not out.exists()


def _written(data: dict, d: str) -> Path:
    p = Path(d) / "s.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


@settings(CHECKS, max_examples=60)
@given(mutated())
def test_validate_accepts_or_says_one_line(capsys, data):
    with tempfile.TemporaryDirectory() as d:
        _validate(_written(data, d), capsys)


@CHECKS
@given(mutated())
def test_what_validate_accepts_run_runs(capsys, data):
    with tempfile.TemporaryDirectory() as d:
        _check_file(_written(data, d), capsys)


@settings(CHECKS, max_examples=15)
@given(st.binary(max_size=200))
def test_random_bytes(capsys, content):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.yaml"
        p.write_bytes(content)
        _check_file(p, capsys)


@pytest.mark.parametrize("path", LEAVES)
def test_every_key_unknown_as_a_nested_key_is_one_line(path, tmp_path, capsys):
    """Every leaf given as a section with an unknown key: refused, and the message names it."""
    data = yaml.safe_load(yaml.safe_dump(BASE))
    _set(data, path, {"surprise": 1})
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data))
    code, err = _verb(["validate", str(p)], capsys)
    assert code == 2 and len(err) == 1 and path.split(".")[0] in err[0], err


# One process: a first `validate` of the paper's scenario (it imports what the verb needs: imports are
# not validation), then per transport the timed `validate` of N = 10^8 (its exit code, stderr lines and
# seconds); last the peak RSS of the whole (VmHWM: this image's, not pytest's).
HUGE = """
import contextlib, io, json, sys, time
from netsim.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    assert main(["validate", "scenarios/paper-n15.yaml"]) == 0
out = []
for transport, topology in json.loads(sys.argv[1]):
    edges = ["--set", "signalling.backhaul.edges=[{a: parent, b: ap0}]"] if topology == "edges" else []
    err = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err):
        code = main(["validate", "scenarios/paper-n15.yaml", "--set", "deployment.n_subnets=100000000",
                     "--set", "signalling.transport=" + transport, "--set", "signalling.backhaul.topology=" + topology,
                     *edges])
    out.append([code, err.getvalue().strip().splitlines(), time.perf_counter() - t0])
peak = [int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmHWM")][0]
print(json.dumps([out, peak]))
"""
CASES = [("ideal", "star"), ("backhaul", "star"), ("backhaul", "tree"), ("backhaul", "edges"), ("air", "star")]


def test_a_huge_n_is_refused_before_anything_is_built():
    """Validation is O(1) in N until the memory estimate has passed: N = 10^8 is refused in one line
    within 2 s (generous: it takes milliseconds) and 300 MB peak (the interpreter is about 230 MB),
    for every transport (an `edges` list is checked in O(its length): here its ap1 is missing)."""
    import json
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", HUGE, json.dumps(CASES)], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr
    out, peak = json.loads(done.stdout.strip().splitlines()[-1])
    for (transport, topology), (code, err, seconds) in zip(CASES, out):
        assert code == 2 and len(err) == 1, (transport, topology, err)
        assert ("ap1 is not connected" if topology == "edges" else "of memory") in err[0], err
        assert seconds < 2.0, (transport, topology, seconds)
    assert peak < 300 * 2**20, peak / 2**20


def _refused(tmp_path, capsys, sets: list[str], names: str) -> str:
    """``validate`` and ``run`` of the paper's N = 3 scenario with ``--set`` items ``sets``: both exit 2
    with the same one line, naming ``names``; ``run`` leaves no directory. Returns the line."""
    p = _written({"name": "bad", "deployment": {"n_subnets": 3}, "frames": 2}, str(tmp_path))
    sets = [a for s in sets for a in ("--set", s)]
    code, err = _verb(["validate", str(p), *sets], capsys)
    assert code == 2 and len(err) == 1 and names in err[0], err
    out = tmp_path / "run"
    run = _verb(["run", str(p), *sets, *SHORT, "--out", str(out), "--workers", "1", "--quiet", "--no-figures"], capsys)
    assert run == (code, err) and not out.exists(), run
    return err[0]


@pytest.mark.parametrize(
    "edges, says",
    [
        ("[{a: parent, b: ap0}, {a: parent, b: ap1}, {a: parent, b: ap2}, {a: ap2, b: sw9}]", "sw9 is on one link"),
        ("[{a: parent, b: ap0}, {a: parent, b: ap1}, {a: parent, b: AP2}]", "'AP2' is not a node name"),
        ("[{a: parent, b: ap0}, {a: parent, b: ap1}, {a: Parent, b: ap2}]", "'Parent' is not a node name"),
        ("[{a: parent, b: ap0}, {a: parent, b: ap1}, {a: parent, b: ap02}]", "'ap02' is not a node name"),
        ("[{a: parent, b: ap0}, {a: parent, b: ap1}, {a: parent, b: ap3}]", "ap3 is not an AP"),
    ],
)
def test_backhaul_edges_name_known_nodes(edges, says, tmp_path, capsys):
    line = _refused(tmp_path, capsys, ["signalling.backhaul.topology=edges", f"signalling.backhaul.edges={edges}"],
                    "signalling.backhaul.edges")  # fmt: skip
    assert says in line, line
