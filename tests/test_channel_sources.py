"""The channel's sources (``channel.source``, a name in ``SOURCES``; issue #23 item 7): the key picks
the class, the sparse source's settings are its sub-section ``channel.sparse`` and the old key
``radio.interference_floor_db`` still selects it with the same numbers, and a new source (a measured or
ray-traced one) is one registered class with its own sub-section ``channel.<name>``."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import Field

from netsim.analysis.verbs import listing
from netsim.core.errors import UserError
from netsim.core.schema import Section, field_error
from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.physics.channel import SOURCES, Channel, ChannelSetting, make_channel
from netsim.physics.sparse import SparseChannel
from netsim.physics.tensor import TensorChannel
from netsim.scenario import config

SMALL = {"frames": 6, "episodes": 2, "batch": 2, "deployment": {"n_subnets": 4}}
STREAMS = ("shadowing", "los", "fading_ul", "fading_dl")


def _channel(sc):
    from netsim.core.rng import lane_streams

    rngs = {p: lane_streams(sc.seed, [0, 1], p) for p in STREAMS}
    return make_channel(ChannelSetting(sc.channel, sc.deployment, sc.radio), sc.deployment.n_subnets, rngs, [0, 1])


def test_the_sparse_source_reads_its_sub_section_and_the_old_keys(tmp_path, capsys):
    from netsim.cli import main

    sc = config.build({**SMALL, "channel": {"source": "sparse", "sparse": {"floor_db": -30, "refresh_frames": 4}}})
    ch = _channel(sc)
    assert (ch.floor_db, ch.refresh_frames) == (-30.0, 4)
    assert "interference_floor_db" not in sc.model_dump()["radio"]
    assert sc.model_dump()["channel"]["sparse"] == {"floor_db": -30.0, "refresh_frames": 4}
    old = config.build({**SMALL, "radio": {"interference_floor_db": -30, "neighbour_refresh_frames": 4}})
    assert old == sc
    assert config.build({**SMALL, "channel": {"source": "sparse"}}).channel.sparse.floor_db == -20.0  # its default
    assert config.build({**SMALL, "radio": {"interference_floor_db": "off"}}).channel.source == "model"
    with pytest.raises(UserError, match=r"channel.sparse.floor_db: -30 differs from radio.interference_floor_db -20"):
        config.build({**SMALL, "channel": {"sparse": {"floor_db": -30}}, "radio": {"interference_floor_db": -20}})
    # a wrong key or value: one line naming it, from validate exactly as from run
    for bad, name in [
        ("channel: {source: sparse, sparse: {floor: -20}}", "channel.sparse.floor"),
        ("channel: {source: sparse, sparse: {floor_db: 3}}", "channel.sparse.floor_db"),
        ("channel: {sparse: {refresh_frames: 0}}", "channel.sparse.refresh_frames"),
        ("radio: {neighbour_refresh_frames: 0}", "channel.sparse.refresh_frames"),
    ]:
        p = tmp_path / "s.yaml"
        p.write_text(f"name: s\nepisodes: 1\nframes: 2\ndeployment: {{n_subnets: 3}}\n{bad}\n")
        for verb in ("validate", "run"):
            out = tmp_path / "out"
            extra = ["--out", str(out)] if verb == "run" else []
            assert main([verb, str(p), *extra]) == 2, (bad, verb)
            err = capsys.readouterr().err.strip()
            assert len(err.splitlines()) == 1 and name in err, (bad, verb, err)
            assert not out.exists()


def test_the_key_picks_the_source_and_the_old_key_still_selects_sparse():
    assert SOURCES.ordered()[:3] == ["model", "sparse", "tensor"]
    assert (SOURCES.get("model"), SOURCES.get("sparse"), SOURCES.get("tensor")) == (
        Channel,
        SparseChannel,
        TensorChannel,
    )
    assert type(_channel(config.build(SMALL))) is Channel
    floor = {**SMALL, "radio": {"interference_floor_db": -20}}
    old = config.build(floor)  # the old way: the floor alone
    new = config.build({**SMALL, "channel": {"source": "sparse", "sparse": {"floor_db": -20}}})
    assert old.channel.source == new.channel.source == "sparse" and old == new
    a, b = _channel(old), _channel(new)
    assert type(a) is type(b) is SparseChannel
    ap = np.zeros((2, 4, 2)) + np.arange(4)[None, :, None] * 7.0
    for _ in range(3):  # the same gains, frame after frame
        for x, y in zip(a.step(ap, ap + 1.0, ap - 1.0), b.step(ap, ap + 1.0, ap - 1.0)):
            np.testing.assert_array_equal(x, y)
    with pytest.raises(UserError, match="radio.interference_floor_db: is off, but channel.source is sparse"):
        config.build({**SMALL, "channel": {"source": "sparse"}, "radio": {"interference_floor_db": "off"}})
    with pytest.raises(UserError, match=r"channel.source: unknown channel source 'ray' \(known: model, sparse, tensor"):
        config.build({**SMALL, "channel": {"source": "ray"}})


class Flat:
    """A toy measured source: every link has the gain of its kind, the same in every lane and frame."""

    class Params(Section):  # channel.flat
        own_db: float = Field(
            -60.0, le=0, description="gain of a subnetwork's own links", json_schema_extra={"unit": "dB"}
        )
        cross_db: float = Field(
            -150.0, le=0, description="gain of every link between subnetworks", json_schema_extra={"unit": "dB"}
        )

    def __init__(self, section: Params, n: int, lanes: int, shape: tuple[int, int]):
        gain = np.full((lanes, n, n, *shape), 10 ** (section.cross_db / 10), np.float32)
        gain[:, np.arange(n), np.arange(n)] = 10 ** (section.own_db / 10)
        self.gain = gain
        self.frames = 0

    @classmethod
    def build(cls, params, n_subnets, rngs, episodes):
        return cls(params.channel.section("flat"), n_subnets, len(episodes), params.subband_shape)

    @classmethod
    def check_scenario(cls, channel, scenario, where):
        if channel.section("flat").own_db <= channel.section("flat").cross_db:
            raise field_error(f"{where}.flat.own_db", "must be above cross_db")

    def step(self, ap, sensor, actuator):
        self.frames += 1
        return self.gain.copy(), self.gain.copy()


def test_a_new_source_is_one_registered_class_with_its_own_sub_section(capsys):
    with SOURCES.temporarily("flat", Flat):
        sc = config.build({**SMALL, "protocols": ["fp"], "channel": {"source": "flat", "flat": {"own_db": -50}}})
        assert (sc.channel.flat.own_db, sc.channel.section("flat").cross_db) == (-50.0, -150.0)
        assert config.build(SMALL).channel.flat.own_db == -60.0  # absent: its defaults
        assert "channel.flat" in config.sections()
        assert {"channel.flat.own_db", "channel.flat.cross_db"} <= {r["key"] for r in listing.key_rows()}
        with pytest.raises(UserError, match="channel.flat.cross_db: Input should be less than or equal to 0"):
            config.build({"channel": {"flat": {"cross_db": 3}}})
        with pytest.raises(UserError, match="channel.flat.own_db: must be above cross_db"):
            config.build({"channel": {"source": "flat", "flat": {"own_db": -160}}})
        assert config.build(config.build(sc.model_dump(mode="json")).model_dump(mode="json")) == sc  # round trip

        sim = Simulation(sc, [0, 1])
        assert isinstance(sim.world.channel, Flat)
        res = sim.run()[0]
        assert sim.world.channel.frames == SMALL["frames"]
        np.testing.assert_array_equal(sim.world.gain_ul, sim.world.channel.gain)
        # at -50 dB on the own link and -150 dB across, every UL and DL packet of FP gets through
        assert res.fail[Kind.UL_DATA].sum() == 0 and res.fail[Kind.DL_CONTROL].sum() == 0
    with pytest.raises(UserError, match="channel.flat: unknown key"):
        config.build({"channel": {"flat": {}}})


FLAT_PLUGIN = '''
import numpy as np
from pydantic import Field

from netsim.core.schema import Section
from netsim.physics.channel import SOURCES


@SOURCES.register("flat_plugin")
class FlatPlugin:
    """Every link at one gain (a plugin's source)."""

    class Params(Section):
        gain_db: float = Field(-80.0, le=0, description="gain of every link")

    def __init__(self, gain):
        self.gain = gain

    @classmethod
    def build(cls, params, n_subnets, rngs, episodes):
        g = 10 ** (params.channel.section("flat_plugin").gain_db / 10)
        return cls(np.full((len(episodes), n_subnets, n_subnets, *params.subband_shape), g, np.float32))

    @classmethod
    def check_scenario(cls, channel, scenario, where):
        pass

    def step(self, ap, sensor, actuator):
        return self.gain.copy(), self.gain.copy()
'''


def test_a_source_from_a_plugin_file_runs_in_the_workers(tmp_path, capsys):
    import pyarrow.parquet as pq

    from netsim.cli import main
    from netsim.scenario import plugins

    plugin = tmp_path / "flat_plugin.py"
    plugin.write_text(FLAT_PLUGIN)
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\nprotocols: [fp]\nchannel: {source: flat_plugin, flat_plugin: {gain_db: -200}}\n")
    flags = ["--episodes", "4", "--batch", "2", "--set", "frames=8", "--set", "deployment.n_subnets=3", "--quiet"]
    flags += ["--no-figures"]
    out = tmp_path / "run"
    with plugins.restored():
        assert main(["run", str(scenario), "--plugin", str(plugin), "--out", str(out), "--workers", "2", *flags]) == 0
    plants = pq.read_table(out / "plants.parquet").to_pylist()
    # at -200 dB no UL packet gets through in any lane (the models would deliver most of them)
    assert len(plants) == 4 * 3 and all(r["ul_failures"] == r["ul_attempts"] > 0 for r in plants), plants
    assert main(["validate", str(scenario)]) == 2  # without the plugin the source is unknown, in one line
    assert "s.yaml: channel.flat_plugin: unknown key" in capsys.readouterr().err


OLD_TENSOR = {"tensor_path": "gains", "tensor_layout": "itu", "tensor_hold_frames": 4}  # flat, before channel.tensor
NEW_TENSOR = {"tensor": {"path": "gains", "layout": "itu", "hold_frames": 4}}


def test_the_tensor_keys_are_the_sources_sub_section_and_the_old_flat_keys_mean_them():
    from netsim.studies.identity import identity

    old, new = (config.build({**SMALL, "channel": c}) for c in (OLD_TENSOR, NEW_TENSOR))
    assert old == new and (new.channel.tensor.path, new.channel.section("tensor").hold_frames) == ("gains", 4)
    dumped = new.model_dump(mode="json")["channel"]
    assert dumped["tensor"] == NEW_TENSOR["tensor"] and not set(OLD_TENSOR) & set(dumped)  # written the new way
    assert "channel.tensor" in config.sections()
    assert {"channel.tensor.path", "channel.tensor.layout", "channel.tensor.hold_frames"} <= {
        r["key"] for r in listing.key_rows()
    }
    # a run directory's scenario.yaml written before the sub-section is the same run today
    stored = {**SMALL, "channel": {"tensor_path": None, "tensor_layout": "netsim", "tensor_hold_frames": 1}}
    assert identity(config.build(stored)) == identity(config.build(SMALL))
    # an override under either name replaces the value under the other
    renamed = ((new.model_dump(mode="json"), "channel.tensor_hold_frames"), (stored, "channel.tensor.hold_frames"))
    for data, key in renamed:
        assert config.build(config.apply_overrides(data, {key: 7})).channel.tensor.hold_frames == 7
    with pytest.raises(UserError, match=r"channel.tensor.layout: 'netsim' differs from channel.tensor_layout 'itu'"):
        config.build({"channel": {**OLD_TENSOR, "tensor": {"layout": "netsim"}}})
    with pytest.raises(UserError, match="channel.tensor.hold_frames: Input should be greater than 0"):
        config.build({"channel": {"tensor_hold_frames": 0}})
    with pytest.raises(UserError, match="channel.tensor.tensor_path: unknown key"):
        config.build({"channel": {"tensor": {"tensor_path": "gains"}}})
