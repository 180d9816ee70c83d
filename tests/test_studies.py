"""netsim/studies/: the roles read from the schema, a point's identity, the manifest's refusal."""

from __future__ import annotations

import pytest
from pydantic import BaseModel, Field

from netsim import studies
from netsim.core.errors import UserError
from netsim.scenario import config
from netsim.studies.identity import identity, recorded


def test_the_roles_come_from_the_schema_tags():
    assert studies.roles() == {
        "name": "label",
        "seed": "sample",
        "episodes": "size",
        "protocols": "selection",
        "batch": "split",
        "trace": "record",
    }

    class Inner(BaseModel):
        lanes: int = Field(1, json_schema_extra={"study": "record"})
        power: float = 1.0

    class Outer(BaseModel):
        inner: Inner = Inner()
        batch: int = Field(8, json_schema_extra={"study": "split", "unit": "lanes"})
        bad: int = 0

    assert studies.roles(Outer) == {"inner.lanes": "record", "batch": "split"}
    assert studies.keys(studies.RUN, Outer) == ("batch",)

    class Wrong(BaseModel):
        x: int = Field(0, json_schema_extra={"study": "speed"})

    with pytest.raises(ValueError, match="x: study role 'speed'"):
        studies.roles(Wrong)


def test_identity_sets_aside_the_roles_a_study_ignores():
    a = config.build({"batch": 4, "episodes": 4})
    assert identity(a) == identity(config.build({"batch": 2, "episodes": 4}))
    assert identity(a) != identity(config.build({"batch": 4, "episodes": 5}))
    other = config.build({"name": "x", "seed": 9, "episodes": 3, "protocols": ["sisa"], "trace": {"lanes": [1]}})
    assert identity(a, studies.MODEL) == identity(other, studies.MODEL)
    assert identity(a, studies.SETUP) != identity(other, studies.SETUP)  # the seed
    assert identity(a, studies.SETUP) == identity(config.build({**other.model_dump(), "seed": 1}), studies.SETUP)
    assert set(identity(a, studies.MODEL)) == set(identity(a)) - {"name", "seed", "episodes", "protocols", "trace"}


def test_differing_names_the_dotted_keys():
    assert studies.differing({"a": {"b": 1, "c": 2}, "d": 3}, {"a": {"b": 1, "c": 5}, "e": 3}) == ["a.c", "d", "e"]


def test_a_manifest_refuses_another_plan_in_one_line(tmp_path):
    m = studies.Manifest(tmp_path / "plan.yaml", key="search")
    refusal = lambda old, key: f"differs in {key} (was {old[key]})"  # noqa: E731
    assert m.settle({"a": 1}, refusal) is None
    m.write({"search": {"a": 1, "b": 2}, "points": []})
    assert m.settle({"a": 1, "b": 2}, refusal) == {"search": {"a": 1, "b": 2}, "points": []}
    assert m.settle({"a": 1, "b": 3}, refusal, compare=("a",)) is not None
    with pytest.raises(UserError, match=r"^differs in b \(was 2\)$"):
        m.settle({"a": 1, "b": 3}, refusal)
    (tmp_path / "plan.yaml").write_text("search: [1, 2\n")
    with pytest.raises(UserError, match=r"plan.yaml is unreadable; choose another --out$"):
        m.settle({"a": 1}, refusal)
    j = studies.Manifest(tmp_path / "plan.json")
    j.write({"a": [1, 2]})
    assert j.read() == {"a": [1, 2]}


def test_open_study_leaves_nothing_after_a_refusal_of_a_new_directory_and_keeps_an_old_one(tmp_path):
    out = tmp_path / "new"

    def refusal(old, key):
        return f"--out {out}: another plan ({key})"

    with studies.open_study(out, "sweep", studies.Manifest(out / "m.yaml"), {"a": 1}, refusal):
        pass
    assert (out / "m.yaml").exists()
    with pytest.raises(UserError, match="another plan"):
        with studies.open_study(out, "sweep", studies.Manifest(out / "m.yaml"), {"a": 2}, refusal):
            pass
    assert studies.Manifest(out / "m.yaml").read() == {"a": 1}
    with pytest.raises(UserError, match="does not write into it"):  # another verb made it
        with studies.open_study(out, "capacity", studies.Manifest(out / "m.yaml"), {"a": 1}, refusal):
            pass
    fresh = tmp_path / "fresh"
    with pytest.raises(RuntimeError):
        with studies.open_study(fresh, "sweep", studies.Manifest(fresh / "m.yaml"), {"a": 1}, refusal):
            raise RuntimeError("before any result")
    assert not fresh.exists()


def test_a_recorded_identity_is_read_through_todays_schema():
    sc = config.build({"episodes": 4})
    old = identity(sc)
    del old["signalling"]["ref_missed"]  # recorded before the field existed
    assert old != identity(sc) and recorded(old) == identity(sc)
    assert recorded({**old, "gone": 1}) == {**old, "gone": 1}  # no longer a scenario: kept, so it differs
    assert recorded(None) is None
