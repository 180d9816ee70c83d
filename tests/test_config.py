"""The scenario schema: paper defaults, every name and range checked when the scenario is read,
protocol sections from the protocol registry, per-lane protocol parameters."""

from __future__ import annotations

import pickle
import string
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import Field, ValidationError

from netsim.core import files
from netsim.core.errors import UserError
from netsim.engine.clock import FRAME_S, FRAME_US
from netsim.engine.message import Kind
from netsim.physics import control
from netsim.physics.channel import FADING, LOS, SHADOWING, ChannelSetting
from netsim.physics.deployment import MOBILITY, DeploymentParams
from netsim.physics.radio import SUCCESS, RadioParams
from netsim.protocols import PROTOCOLS, Protocol, ProtocolParams, info, names
from netsim.protocols.cadic import Cadic
from netsim.protocols.seq_greedy import SeqGreedy
from netsim.scenario import config

ROOT = Path(__file__).parents[1]


def build(data: dict) -> config.Scenario:
    return config.build(data, "case.yaml")


def rejected(data: dict) -> str:
    with pytest.raises(UserError) as exc:
        build(data)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


# --------------------------------------------------------------------------- defaults
def test_defaults_are_the_papers_table():
    sc = build({})
    d, c, r, k = sc.deployment, sc.channel, sc.radio, sc.control
    assert (d.n_subnets, d.factory_size_m, d.subnet_radius_m, d.speed_mps) == (15, 30.0, 2.0, 3.0)
    assert d.device_distance_m == (1.0, 2.0) and d.waypoint_range_m == (2.0, 28.0) and d.mobility == "rrwp"
    assert d.step_m == pytest.approx(3e-3)
    assert (c.fc_ghz, c.clutter_density, c.clutter_size_m) == (10.0, 0.35, 10.0)
    assert (c.sigma_los_db, c.sigma_nlos_db, c.decorrelation_m) == (4.0, 5.7, 10.0)
    setting = ChannelSetting(c, d, r)
    assert setting.doppler_hz == pytest.approx(100.07, abs=0.01)
    assert setting.rho == pytest.approx(0.9036, abs=1e-4)
    assert (r.n_subbands, r.blocks_per_subband, r.subcarriers_per_block, r.scs_hz) == (3, 3, 12, 480e3)
    assert (r.p_max_dbm, r.noise_figure_db, r.noise_psd_dbm_hz, r.code_rate) == (0.0, 10.0, -174.0, 0.5)
    assert r.noise_per_block_dbm == pytest.approx(-96.4, abs=0.01)
    assert r.channel_uses == pytest.approx(1152.0)
    assert (r.ul_bytes, r.dl_bytes, r.ul_bits, r.dl_bits) == (64, 32, 512, 256)
    assert k.half_lengths_m == (0.05, 0.1) and k.sample_periods_frames == (1, 3)
    assert k.q_diag == (1.0, 10.0, 10.0, 100.0) and k.r == 0.1
    np.testing.assert_array_equal(k.Q, np.diag([1.0, 10.0, 10.0, 100.0]))
    assert (k.m_cart, k.m_pole, k.gravity, k.max_force, k.fail_angle_deg, k.fail_x_m) == (
        0.5,
        0.1,
        9.8,
        1000.0,
        20.0,
        3.0,
    )
    cadic = sc.protocol.cadic
    assert (cadic.k0, cadic.k1, cadic.thresholds) == (0.49, 16.0, (100.0, 186.0))
    assert sc.protocol.sisa.period_frames == 10 and sc.protocol.seq_greedy.period_frames == 10
    assert sc.protocol.signalling_delay_frames == 1
    assert sc.protocols == ("ideal", "fp", "random", "seq_greedy", "sisa", "sisa_pc", "cadic", "cadic_m")


def test_one_frame_length():
    assert FRAME_US == 1000 and FRAME_S == 1e-3
    sc = build({})
    assert sc.deployment.frame_s == sc.control.frame_s == ChannelSetting().frame_s == FRAME_S


def test_packet_sizes_have_one_unit():
    assert "ul_bits" not in RadioParams.model_fields and "dl_bits" not in RadioParams.model_fields
    r = RadioParams(ul_bytes=10, dl_bytes=3)
    assert (r.ul_bits, r.dl_bits) == (80, 24)


def test_every_field_has_a_description_and_a_string_unit():
    sections = [
        DeploymentParams,
        config.ChannelParams,
        RadioParams,
        control.ControlParams,
        *config.protocol_sections().values(),
        config.TraceConfig,
    ]
    for cls in sections:
        for name, f in cls.model_fields.items():
            assert f.description, f"{cls.__name__}.{name} has no description"
            unit = (f.json_schema_extra or {}).get("unit", "")
            assert isinstance(unit, str), f"{cls.__name__}.{name}"
    assert DeploymentParams.model_fields["factory_size_m"].json_schema_extra == {"unit": "m"}


def test_sections_are_hashable_and_picklable():
    sc = build({"control": {"r": 0.2}})
    assert hash(sc.control) == hash(control.ControlParams(r=0.2))
    k1 = control.lqr_gain(0.05, sc.control)
    assert control.lqr_gain(0.05, control.ControlParams(r=0.2)) is k1  # the lru_cache hits
    assert not np.array_equal(k1, control.lqr_gain(0.05, control.ControlParams()))
    again = pickle.loads(pickle.dumps(sc))
    assert again == sc and again.protocol.cadic.k0 == sc.protocol.cadic.k0
    s = pickle.loads(pickle.dumps(ChannelSetting(sc.channel, sc.deployment, sc.radio)))
    assert s.rho == ChannelSetting(sc.channel, sc.deployment, sc.radio).rho


def test_resolved_scenario_round_trips():
    sc = build({"deployment": {"n_subnets": 4}, "protocol": {"cadic": {"k0": 0.3}}, "trace": {"kinds": ["ul_data"]}})
    import yaml

    again = build(yaml.safe_load(sc.to_yaml()))
    assert again == sc
    assert "noise_psd_dbm_hz" in sc.to_yaml() and "fail_x_m" in sc.to_yaml()


@pytest.mark.parametrize("path", sorted(ROOT.glob("scenarios/*.yaml")), ids=lambda p: p.stem)
def test_scenario_yaml_is_what_pyyamls_python_dumper_and_loader_give(path):
    """to_yaml (libyaml's emitter where it writes the same text) is yaml.safe_dump's text, and
    files.load_yaml reads it back to what yaml.safe_load gives."""
    import yaml

    sc = config.load(path)
    text = sc.to_yaml()
    assert text == yaml.safe_dump(config._plain(sc.model_dump(mode="json")), sort_keys=False)
    assert files.load_yaml(text) == yaml.safe_load(text)


_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(),
    st.text(max_size=100),
    st.text(alphabet=string.printable, max_size=200),
    st.sampled_from(["", "yes", "on", "1e3", "~", "- a", "a: b", "#c", "'q'", " lead", "010", "\x85", "x " * 60]),
)
_KEYS = st.one_of(st.text(max_size=30), st.text(alphabet=string.printable, max_size=100), st.integers())
_DATA = st.recursive(_SCALARS, lambda c: st.lists(c, max_size=5) | st.dictionaries(_KEYS, c, max_size=5), max_leaves=30)


@settings(max_examples=300, deadline=None)
@given(_DATA, st.sampled_from([{"sort_keys": False}, {"sort_keys": False, "default_flow_style": None}, {}]))
def test_dump_yaml_is_safe_dump_and_load_yaml_is_safe_load(data, kwargs):
    """Any data (escaped, empty and long strings, lone scalars): the same text as yaml.safe_dump, and
    the same values read back as yaml.safe_load."""
    import yaml

    text = yaml.safe_dump(data, **kwargs)
    assert files.dump_yaml(data, **kwargs) == text
    assert repr(files.load_yaml(text)) == repr(yaml.safe_load(text))  # repr: NaN equals NaN


def test_channel_setting_reads_other_sections_once():
    sc = build(
        {
            "deployment": {"speed_mps": 6.0, "factory_size_m": 40.0, "waypoint_range_m": [2, 38]},
            "radio": {"n_subbands": 4, "blocks_per_subband": 2},
            "protocol": {"cadic": {"thresholds": [1, 2, 3]}},
        }
    )
    s = ChannelSetting(sc.channel, sc.deployment, sc.radio)
    assert (s.speed_mps, s.factory_size_m, s.subband_shape) == (6.0, 40.0, (4, 2))
    assert s.doppler_hz == pytest.approx(2 * ChannelSetting().doppler_hz)
    assert s.fc_ghz == sc.channel.fc_ghz  # the channel section's own fields read through
    with pytest.raises(AttributeError):
        s.no_such_field  # noqa: B018


# --------------------------------------------------------------------------- names from the registries
@pytest.mark.parametrize(
    "field, registry, data",
    [
        ("deployment.mobility", MOBILITY, {"deployment": {"mobility": "levy"}}),
        ("channel.los", LOS, {"channel": {"los": "levy"}}),
        ("channel.shadowing", SHADOWING, {"channel": {"shadowing": "levy"}}),
        ("channel.fading", FADING, {"channel": {"fading": "levy"}}),
        ("radio.success", SUCCESS, {"radio": {"success": "levy"}}),
        ("protocols", PROTOCOLS, {"protocols": ["levy"]}),
    ],
)
def test_unknown_model_name_lists_the_known_ones(field, registry, data):
    msg = rejected(data)
    assert msg.startswith(f"case.yaml: {field}: unknown {registry.what} 'levy' (known: ")
    assert msg.endswith(f"(known: {', '.join(registry.names())})")


def test_exact_message_for_an_unknown_mobility_model():
    assert rejected({"deployment": {"mobility": "levy"}}) == (
        "case.yaml: deployment.mobility: unknown mobility model 'levy' (known: centre_drift, rrwp)"
    )


def test_a_model_registered_later_is_known():
    assert "flat_test" not in FADING
    with FADING.temporarily("flat_test", object):
        assert build({"channel": {"fading": "flat_test"}}).channel.fading == "flat_test"
    rejected({"channel": {"fading": "flat_test"}})


def test_trace_kinds_against_the_message_kinds():
    assert "UL_DAT" in rejected({"trace": {"kinds": ["UL_DAT"]}})
    assert "trace.kinds" in rejected({"trace": {"kinds": ["UL_DAT"]}})
    sc = build({"trace": {"kinds": ["ul_data", "Params"]}})
    assert sc.trace.kinds == ("UL_DATA", "PARAMS")
    assert set(sc.trace.kinds) <= {k.value for k in Kind}


@pytest.mark.parametrize(
    "data, field",
    [
        ({"protocols": []}, "protocols"),
        ({"protocols": ["cadic", "fp", "cadic"]}, "protocols"),
        ({"deployment": {"waypoint_range_m": [28, 2]}}, "deployment.waypoint_range_m"),
        ({"deployment": {"waypoint_range_m": [5, 5]}}, "deployment.waypoint_range_m"),
        ({"deployment": {"waypoint_range_m": [2, 31]}}, "deployment.waypoint_range_m"),
        ({"deployment": {"waypoint_range_m": [-1, 20]}}, "deployment.waypoint_range_m"),
        ({"deployment": {"device_distance_m": [2, 1]}}, "deployment.device_distance_m"),
        ({"deployment": {"device_distance_m": [1, 3]}}, "deployment.device_distance_m"),
        ({"deployment": {"drift_clamp_m": [26, 2]}}, "deployment.drift_clamp_m"),
        ({"deployment": {"drift_clamp_m": [2, 31], "mobility": "centre_drift"}}, "deployment.drift_clamp_m"),
        ({"deployment": {"drift_clamp_m": [-1, 20]}}, "deployment.drift_clamp_m"),
        ({"deployment": {"n_subnets": 0}}, "deployment.n_subnets"),
        ({"seed": -1}, "seed"),
        ({"trace": {"lanes": [-1]}}, "trace.lanes"),
        ({"trace": {"lanes": [64]}}, "trace.lanes"),
        ({"episodes": 4, "trace": {"lanes": [0, 4]}}, "trace.lanes"),
        ({"channel": {"clutter_density": 1.0}}, "channel.clutter_density"),
        ({"channel": {"dtype": "float16"}}, "channel.dtype"),
        ({"radio": {"arithmetic": "float16"}}, "radio.arithmetic"),
        ({"radio": {"arithmetic": "float32"}, "channel": {"dtype": "float64"}}, "radio.arithmetic"),
        ({"radio": {"code_rate": 1.5}}, "radio.code_rate"),
        ({"control": {"sample_periods_frames": [0, 3]}}, "control.sample_periods_frames"),
        ({"control": {"half_lengths_m": [0.0, 0.1]}}, "control.half_lengths_m"),
        ({"control": {"plant1_probability": 1.5}}, "control.plant1_probability"),
        ({"radio": {"ul_bits": 512}}, "radio.ul_bits"),
        ({"protocol": {"cadic": {"thresholds": [186, 100]}}}, "protocol.cadic.thresholds"),
        ({"protocol": {"cadic": {"thresholds": [1, 2, 3]}}}, "protocol.cadic.thresholds"),
        ({"radio": {"n_subbands": 4}}, "protocol.cadic.thresholds"),
        ({"protocol": {"cadic": {"k0": -1}}}, "protocol.cadic.k0"),
        ({"protocol": {"cadic": {"chi": "guessed"}}}, "protocol.cadic.chi"),
        ({"protocol": {"cadic": {"kk": 1}}}, "protocol.cadic.kk"),
        ({"protocol": {"sisa": {"period_frames": 0}}}, "protocol.sisa.period_frames"),
        ({"protocol": {"seq_greedy": {"interference": "x"}}}, "protocol.seq_greedy.interference"),
        ({"protocol": {"signalling_delay_frames": -1}}, "protocol.signalling_delay_frames"),
        ({"protocol": {"cadic": 3}}, "protocol.cadic"),
        ({"protocol": {"levy": {}}}, "protocol.levy"),
        ({"deployment": {"levy": 1}}, "deployment.levy"),
    ],
)
def test_bad_values_are_rejected_naming_the_field(data, field):
    assert rejected(data).startswith(f"case.yaml: {field}: ")


def test_unknown_protocol_section_lists_the_known_ones():
    msg = rejected({"protocol": {"levy": {}}})
    assert msg.endswith(
        "(known: signalling_delay_frames, seq_greedy, sisa, cadic, cgc, greedy, nnca, wmmse, cadic_dchi, pair_guard)"
    )


def test_good_intervals_and_lanes_pass():
    sc = build(
        {
            "episodes": 4,
            "trace": {"lanes": [0, 3]},
            "deployment": {"waypoint_range_m": [0, 30], "device_distance_m": [2, 2]},
        }
    )
    assert sc.trace.lanes == (0, 3)
    assert build({"radio": {"n_subbands": 2}, "protocol": {"cadic": {"thresholds": [50]}}}).radio.n_subbands == 2
    assert build({"protocol": {"cadic": {"chi": True}}}).protocol.cadic.chi == "true"


def test_physics_classes_validate_when_built_directly():
    with pytest.raises(ValidationError):
        DeploymentParams(waypoint_range_m=(2.0, 31.0))
    with pytest.raises(ValidationError):
        DeploymentParams(mobility="levy")
    with pytest.raises(ValidationError):
        config.ChannelParams(fading="levy")
    with pytest.raises(ValidationError):
        RadioParams(n_subbands=0)


# --------------------------------------------------------------------------- protocols
def test_protocol_declarations():
    sc = build({"protocol": {"sisa": {"period_frames": 5}, "seq_greedy": {"period_frames": 7}}})
    want = {
        "ideal": ("Ideal", "Ideal", False, 1, (0, 0), "black"),
        "fp": ("FP", "FP", False, 1, (0, 0), "tab:red"),
        "random": ("Random", "Random", False, 1, (0, 0), "tab:orange"),
        "seq_greedy": ("Seq Greedy", "Seq G.", True, 7, (3, 10), "tab:brown"),
        "sisa": ("SISA", "SISA", True, 5, (27, 310), "tab:blue"),
        "sisa_pc": ("SISA+PC", "SISA+PC", True, 5, (27, 310), "tab:cyan"),
        "cadic": ("CADIC (Proposed)", "CADIC-P", True, 1, (3, 0), "tab:green"),
        "cadic_m": ("CADIC (Modified)", "CADIC-M", True, 1, (3, 0), "tab:purple"),
        "cgc": ("CGC", "CGC", True, 10, (27, 310), "tab:olive"),
        "greedy": ("Greedy", "Greedy", True, 1, (3, 0), "tab:gray"),
        "nnca": ("NNCA", "NNCA", True, 1, (27, 0), "teal"),
        "wmmse": ("WMMSE", "WMMSE", True, 10, (27, 310), "tab:pink"),
        "cadic_dchi": ("CADIC (device χ)", "CADIC-D", True, 1, (3, 0), "darkgreen"),
        "pair_guard": ("CADIC + pair guard", "CADIC-G", True, 1, (3, 0), "goldenrod"),
    }
    assert names() == list(want)
    for name, (display, short, coord, period, cost, colour) in want.items():
        cls = info(name)
        assert cls.name == name
        assert (cls.display_name, cls.short_name, cls.coordinates) == (display, short, coord)
        assert cls.period_frames(sc) == period
        assert tuple(cls.paper_cost(10, 3)) == cost, name
        assert cls.colour == colour
    assert info("cadic").section == info("cadic_m").section == "cadic"
    assert info("sisa").section == info("sisa_pc").section == "sisa"
    with pytest.raises(KeyError):
        info("levy")


@pytest.fixture
def toy_protocol():
    """A protocol registered by the test, with its own section ``protocol.toy``."""

    class ToyParams(ProtocolParams):
        gain: float = Field(2.0, gt=0, description="a toy gain")
        every: int = Field(4, gt=0, description="a toy period", json_schema_extra={"unit": "frames"})

        def period(self) -> int:
            return self.every

    class Toy(Protocol):
        name = "toy"
        display_name = "Toy"
        short_name = "Toy"
        section = "toy"
        Params = ToyParams

    with PROTOCOLS.temporarily("toy", Toy):
        yield Toy


def test_a_protocol_registered_later_gets_its_section(toy_protocol):
    sc = build({})
    assert "toy" not in sc.protocols and len(sc.protocols) == 8  # not one of the paper's: runs only when named
    assert sc.protocol.toy.gain == 2.0 and toy_protocol.period_frames(sc) == 4
    sc = build({"protocols": ["toy"], "protocol": {"toy": {"gain": 3.5, "every": 2}}})
    assert sc.protocol.section("toy").gain == 3.5 and toy_protocol.period_frames(sc) == 2
    assert rejected({"protocol": {"toy": {"gain": -1}}}).startswith("case.yaml: protocol.toy.gain: ")
    assert rejected({"protocol": {"toy": {"x": 1}}}).startswith("case.yaml: protocol.toy.x: unknown key")
    assert "toy" in config.protocol_sections()
    assert "protocol:\n  signalling_delay_frames: 1" in sc.to_yaml() and "  toy:\n    gain: 3.5" in sc.to_yaml()


def test_without_the_toy_its_section_is_unknown():
    assert "protocol.toy: unknown protocol section" in rejected({"protocol": {"toy": {}}})


# --------------------------------------------------------------------------- per-lane parameters
def test_cadic_lane_params_replace_the_scenarios():
    sc = build({})
    k0, k1, thr = np.linspace(0.1, 0.4, 4), np.full(4, 12.0), np.tile([50.0, 90.0], (4, 1))
    p = Cadic(sc, lane_params={"k0": k0, "k1": k1, "thresholds": thr})
    np.testing.assert_array_equal(p.payload["k0"], k0)
    np.testing.assert_array_equal(p.payload["thresholds"], thr)
    assert p.setup([np.random.default_rng(r) for r in range(4)], 4, 3, 3, 5)["initial_subband"].shape == (4, 3)
    partial = Cadic(sc, lane_params={"k0": k0})  # the others stay the scenario's scalars
    assert partial.payload["k1"] == 16.0 and partial.payload["thresholds"] == (100.0, 186.0)
    assert Cadic(sc).payload == {"k0": 0.49, "k1": 16.0, "thresholds": (100.0, 186.0)}


@pytest.mark.parametrize(
    "lane_params, words",
    [
        ({"k0": np.zeros((4, 1))}, "shape"),
        ({"thresholds": np.zeros((4, 3))}, "shape"),
        ({"thresholds": np.zeros(4)}, "shape"),
        ({"k0": np.zeros(4), "k1": np.zeros(3)}, "lanes"),
        ({"chi": np.zeros(4)}, "no per-lane parameter 'chi'"),
    ],
)
def test_cadic_lane_params_shape_checks(lane_params, words):
    with pytest.raises(ValueError, match=words):
        Cadic(build({}), lane_params=lane_params)


def test_lane_params_checked_against_the_runs_lanes():
    p = Cadic(build({}), lane_params={"k0": np.zeros(4)})
    with pytest.raises(ValueError, match="the run has 5"):
        p.setup([np.random.default_rng(r) for r in range(5)], 5, 3, 3, 5)


def test_a_protocol_without_lane_params_refuses_them():
    with pytest.raises(ValueError, match="known: none"):
        SeqGreedy(build({}), lane_params={"period_frames": np.ones(4)})


def test_cadic_lane_params_reach_the_aps_through_params():
    """A short run: per-lane k0 = 0 gives P_max / 2 in those lanes (the policy's k0 = 0 limit)."""
    from netsim.engine.simulation import Simulation

    sc = build(
        {
            "episodes": 2,
            "frames": 3,
            "deployment": {"n_subnets": 3},
            "protocols": ["cadic"],
            "protocol": {"cadic": {"chi": "true"}},
        }
    )
    proto = Cadic(
        sc,
        lane_params={
            "k0": np.array([0.0, 0.49]),
            "k1": np.array([16.0, 16.0]),
            "thresholds": np.array([[1e9, 2e9], [100.0, 186.0]]),
        },
    )
    sim = Simulation(sc, [0, 1], protocols=[], variants=[("cadic", proto, sc)])
    sim.run()
    ctx = sim.networks[0].aps[0].ctx
    assert ctx.state["params"]["k0"] is proto.payload["k0"]  # the PARAMS payload carries the arrays
    assert ctx.power_w[0] == pytest.approx(0.5e-3)  # k0 = 0: P_max / 2
    assert ctx.power_w[1] != pytest.approx(0.5e-3)
    assert ctx.subbands[0].sum() == 1  # thresholds above any cost: one sub-band


def test_sections_lists_every_section_with_its_model():
    got = config.sections()
    want = ["deployment", "channel", "channel.sparse", "channel.tensor", "radio", "control", "protocol"]
    assert list(got)[:7] == want
    assert got["protocol.cadic"] is info("cadic").Params and got["protocol.sisa"] is info("sisa_pc").Params
    assert got["deployment"] is DeploymentParams and got["trace"] is config.TraceConfig
    f = got["deployment"].model_fields["factory_size_m"]
    assert (f.default, f.description, f.json_schema_extra) == (30.0, "side of the square factory hall", {"unit": "m"})


def test_lane_params_run_as_the_tuners_overwritten_params():
    """``lane_params`` gives the same run as building CADIC and overwriting ``protocol.payload`` (what
    PARAMS carries) with (R,) arrays, the way netsim/tune.py did before the constructor argument existed."""
    from netsim.engine.simulation import Simulation

    sc = build({"episodes": 3, "frames": 12, "deployment": {"n_subnets": 4}, "protocols": ["cadic_m"]})
    k0, k1 = np.array([0.1, 0.49, 2.0]), np.array([5.0, 16.0, 40.0])
    thr = np.array([[10.0, 20.0], [100.0, 186.0], [1.0, 500.0]])
    by_arg = info("cadic_m")(sc, lane_params={"k0": k0, "k1": k1, "thresholds": thr})
    overwritten = info("cadic_m")(sc)
    overwritten.payload = {"k0": k0, "k1": k1, "thresholds": thr}
    scalar = info("cadic_m")(sc)
    runs = [
        Simulation(sc, [0, 1, 2], protocols=[], variants=[("cadic_m", p, sc)]).run()[0]
        for p in (by_arg, overwritten, scalar)
    ]
    np.testing.assert_array_equal(runs[0].cost, runs[1].cost)
    np.testing.assert_array_equal(runs[0].tx_frames, runs[1].tx_frames)
    assert not np.array_equal(runs[0].cost, runs[2].cost)  # the per-lane values did change the run


def test_the_analysis_reads_a_new_protocol_from_its_class(toy_protocol):
    """Names, colour, coordination, period and cost of a protocol come from its class alone."""
    from netsim.analysis import protocol_info
    from netsim.analysis.figures import plots

    toy_protocol.colour = "tab:olive"
    toy_protocol.paper_cost = staticmethod(lambda n, L: (L, n))
    assert protocol_info.display_name("toy") == "Toy"
    assert plots.protocol_color("Toy") == plots.protocol_color("toy") == "tab:olive"
    assert protocol_info.coordinating(["fp", "toy", "cadic"]) == ["toy", "cadic"]
    assert protocol_info.period_frames("toy", {"protocol": {"toy": {"every": 6}}}) == 6
    assert protocol_info.period_frames("sisa", {"protocol": {"sisa": {"period_frames": 8}}}) == 8
    assert protocol_info.paper_cost("toy", 10, 3) == (3, 10)
    # a label that is no registered protocol: itself, period 1, no formula, a cycled colour
    assert protocol_info.display_name("trial3") == "trial3" and protocol_info.period_frames("trial3", {}) == 1
    assert protocol_info.paper_cost("trial3", 10, 3) == (0, 0)
    assert plots.protocol_color("trial3", 0) != plots.protocol_color("trial3", 1)
