"""`netsim list`: generated from the registries, the message kinds and the scenario schema."""

from __future__ import annotations

import json

import pytest

from netsim.cli import main


def _json_rows(what: str, capsys) -> list[dict]:
    capsys.readouterr()
    assert main(["list", what, "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)  # one document
    assert isinstance(rows, list) and all(isinstance(r, dict) for r in rows)
    return rows


def test_protocols_are_the_registry(capsys):
    from netsim.protocols import PROTOCOLS

    rows = _json_rows("protocols", capsys)
    assert [r["name"] for r in rows] == PROTOCOLS.names()


def test_models_list_every_registry_and_a_late_registration(capsys):
    from netsim.physics.channel import FADING, LOS, SHADOWING
    from netsim.physics.deployment import MOBILITY
    from netsim.physics.radio import SUCCESS

    class Standstill:
        """Nobody moves. A test model."""

    with MOBILITY.temporarily("test_standstill", Standstill):
        rows = _json_rows("models", capsys)
    for reg in (MOBILITY, LOS, SHADOWING, FADING, SUCCESS):
        assert {r["name"] for r in rows if r["registry"] == reg.what} >= set(reg.names())
    late = [r for r in rows if r["name"] == "test_standstill"]
    assert late == [{"registry": MOBILITY.what, "name": "test_standstill", "description": "Nobody moves."}]
    assert "protocol" in {r["registry"] for r in rows}


def test_kinds_have_descriptions(capsys):
    from netsim.engine.message import Kind

    rows = _json_rows("kinds", capsys)
    assert [r["kind"] for r in rows] == [k.value for k in Kind]
    assert all(r["description"] for r in rows)


def _leaves(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_keys_are_every_leaf_of_the_schema_with_its_default(capsys):
    from netsim.scenario.config import Scenario

    rows = _json_rows("keys", capsys)
    expected = _leaves(Scenario().model_dump(mode="json"))
    assert {r["key"]: r["default"] for r in rows} == expected
    assert all(set(r) == {"key", "default", "unit", "description"} for r in rows)


def test_keys_read_units_and_descriptions_from_the_fields():
    from pydantic import BaseModel, Field

    from netsim.analysis.verbs.listing import key_rows

    class Inner(BaseModel):
        speed: float = Field(3.0, description="AP speed", json_schema_extra={"unit": "m/s"})

    class Outer(BaseModel):
        inner: Inner = Inner()
        n: int = 2

    assert key_rows(Outer) == [
        {"key": "inner.speed", "default": 3.0, "unit": "m/s", "description": "AP speed"},
        {"key": "n", "default": 2, "unit": "", "description": ""},
    ]


@pytest.mark.parametrize("what", ["protocols", "models", "kinds", "keys"])
def test_json_is_one_document_of_the_csv_rows(what, capsys):
    """``--format json`` is one JSON array (not one object per line) with the rows and columns of the CSV."""
    import csv
    import io

    assert main(["list", what, "--format", "csv"]) == 0
    table = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    rows = _json_rows(what, capsys)
    assert len(rows) == len(table) > 1 and [list(r) for r in rows] == [list(t) for t in table]
    assert [{k: v if isinstance(v, str) else json.dumps(v) for k, v in r.items()} for r in rows] == table


@pytest.mark.parametrize("what", ["protocols", "models", "kinds", "keys"])
@pytest.mark.parametrize("fmt", ["table", "csv"])
def test_text_formats(what, fmt, capsys):
    assert main(["list", what, "--format", fmt]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) > 2


def test_unknown_list_is_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["list", "colours"])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_keys_state_their_bounds():
    """The documented bounds of a key (its pydantic constraints) are part of its description."""
    from netsim.analysis.verbs.listing import key_rows

    rows = {r["key"]: r["description"] for r in key_rows()}
    assert rows["radio.p_max_dbm"].endswith("(in [-100, 60])")
    assert rows["deployment.factory_size_m"].endswith("(in (0, 10000])")
    assert rows["deployment.n_subnets"].endswith("(> 0)")
