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
