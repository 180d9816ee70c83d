"""One registry convention for every family (issue #23 item 8): the name stated once, the built-ins
registered before any read whatever was imported first, the sub-sections of a registry-backed
section from one type, and registrations undone by one context manager."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import Field

from netsim.core.errors import UserError
from netsim.core.registry import Registry, restored
from netsim.core.schema import RegistrySection, Section
from netsim.scenario import config, plugins

ROOT = Path(__file__).resolve().parents[1]

# each snippet imports one built-in module directly, first; the orders it prints must not depend on it
ORDERS = """
import importlib, json, sys
for name in sys.argv[1:]:
    importlib.import_module(name)
from netsim.scenario import config
from netsim.engine.transport import TRANSPORTS
from netsim.protocols.base import PROTOCOLS
from netsim.physics.channel import SOURCES
print(json.dumps([PROTOCOLS.ordered(), TRANSPORTS.ordered(), SOURCES.ordered(), list(config.sections()),
                  list(config.Scenario().protocols)]))
"""


def _orders(*first: str) -> list:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", ORDERS, *first], capture_output=True, text=True, check=True, cwd=ROOT, env=env
    )
    return json.loads(out.stdout)


def test_the_schema_does_not_depend_on_import_order():
    plain = _orders()
    assert plain[1] == ["ideal", "backhaul", "air"] and plain[0][:3] == ["ideal", "fp", "random"]
    assert plain[2] == ["model", "sparse", "tensor"]
    # before: importing the air transport first put it before the backhaul in every order
    assert (
        _orders("netsim.engine.air", "netsim.protocols.pair_guard", "netsim.protocols.cadic", "netsim.physics.tensor")
        == plain
    )


def test_the_name_is_stated_once():
    reg = Registry("thing")

    @reg.register("alpha")
    class Alpha:
        pass

    class Beta(Alpha):  # inherits "alpha", registered as "beta": it becomes beta
        pass

    reg.add("beta", Beta)
    assert (Alpha.name, Beta.name, reg.ordered()) == ("alpha", "beta", ["alpha", "beta"])

    class Gamma:
        name = "delta"

    with pytest.raises(ValueError, match="'gamma': its class Gamma states name 'delta'"):
        reg.add("gamma", Gamma)
    with pytest.raises(ValueError, match="thing 'alpha' registered twice"):
        reg.add("alpha", Gamma)
    assert "gamma" not in reg


def test_builtins_come_first_and_in_their_modules_order():
    reg = Registry("test transport", builtins=("netsim.engine.air", "netsim.engine.backhaul"))
    from netsim.engine.air import AirTransport
    from netsim.engine.backhaul import Backhaul

    reg.add("late", object)  # a plugin, registered before the registry is first read
    reg.add("backhaul", Backhaul)  # as if netsim.engine.backhaul were imported first
    reg.add("air", AirTransport)
    assert reg.ordered() == ["air", "backhaul", "late"]


def test_restored_undoes_registrations_and_unregistrations_in_every_registry():
    from netsim.physics.channel import FADING
    from netsim.protocols.base import PROTOCOLS

    before = (PROTOCOLS.ordered(), FADING.ordered())
    with restored():
        FADING.add("flat_restored", object)
        PROTOCOLS.unregister("fp")
        assert "fp" not in PROTOCOLS and "flat_restored" in FADING
    assert (PROTOCOLS.ordered(), FADING.ordered()) == before
    with FADING.temporarily("flat_tmp", object):
        assert "flat_tmp" in FADING
    assert "flat_tmp" not in FADING


class _Colour(Section):
    hue: float = Field(0.5, ge=0, le=1, description="a test field")


class _Painter:
    Params = _Colour


class _Brush:  # no Params: no sub-section
    pass


PAINTERS = Registry("painter")
PAINTERS.add("painter", _Painter)
PAINTERS.add("brush", _Brush)


class _Studio(RegistrySection):
    unknown = "unknown studio key"
    size: int = Field(1, gt=0, description="a test field")

    @classmethod
    def registry(cls) -> Registry:
        return PAINTERS


def test_a_registry_section_validates_its_sub_sections_and_names_the_field():
    st = _Studio.model_validate({"painter": {"hue": 0.25}})
    assert st.section("painter").hue == 0.25 and st.size == 1 and _Studio().painter.hue == 0.5
    assert _Studio.model_validate(st) == st  # a model is its own input
    with pytest.raises(ValueError, match="painter.hue"):
        _Studio.model_validate({"painter": {"hue": 2}})
    with pytest.raises(ValueError, match=r"brush: unknown studio key \(known: size, painter\)"):
        _Studio.model_validate({"brush": {}})


def test_a_plugin_file_may_register_a_transport_only(tmp_path):
    plugin = tmp_path / "hop.py"
    plugin.write_text(
        "from netsim.engine.transport import TRANSPORTS, Ideal\n\n\n"
        '@TRANSPORTS.register("hop_test")\nclass Hop(Ideal):\n    """Ideal, under another name."""\n'
    )
    with plugins.restored():
        assert plugins.load([plugin], entry_points=False) == ["hop_test"]
        sc = config.build({"signalling": {"transport": "hop_test", "hop_test": {"delay_frames": 2}}})
        assert sc.signalling.section("hop_test").delay_frames == 2
    with pytest.raises(UserError, match="signalling.transport: unknown transport 'hop_test'"):
        config.build({"signalling": {"transport": "hop_test"}})
