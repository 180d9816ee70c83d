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
from netsim.scenario.config import Scenario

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
            "nan",
            "inf",
            "-inf",
            1e308,
            -1e308,
            5e-324,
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


def _float_keys() -> list[tuple[str, object]]:
    """(dotted key, default) of every float key of the schema (tuples of floats included)."""
    from netsim.scenario import config

    out = []
    for section, model in config.sections().items():
        for name, f in model.model_fields.items():
            if "float" in str(f.annotation) and "Literal['float32'" not in str(f.annotation):
                out.append((f"{section}.{name}", f.default))
    return out


FLOAT_KEYS = _float_keys()
MEANT_INF = {"signalling.ref_detection_db"}  # -inf: always heard, inf: never


@pytest.mark.parametrize("special", [math.nan, math.inf, -math.inf, "nan", "inf", "-inf"], ids=str)
def test_no_float_key_takes_nan_or_infinity(special):
    """Every float key (in a tuple: its last entry) refuses NaN and ±inf, as a number or as YAML
    reads an unquoted `nan`, in one line naming the key."""
    from netsim.core.errors import UserError
    from netsim.scenario import config

    assert len(FLOAT_KEYS) > 40  # the survey covers the schema, not a hand-written list
    for key, default in FLOAT_KEYS:
        value = (*default[:-1], special) if isinstance(default, tuple) else special
        if default is None:  # an optional tuple (signalling.air.position_m)
            value = [1.0, special]
        data = config.apply_overrides(BASE, {key: value})
        if key in MEANT_INF and str(special) != "nan":
            config.build(data)
            continue
        with pytest.raises(UserError) as err:
            config.build(data)
        line = str(err.value)
        assert "\n" not in line and key in line, (key, line)


@pytest.mark.parametrize(
    "key, value",
    [
        ("deployment.factory_size_m", "1e308"),
        ("radio.p_max_dbm", "1e308"),
        ("radio.p_max_dbm", "nan"),
        ("radio.noise_figure_db", ".nan"),
        ("deployment.speed_mps", ".inf"),
        ("deployment.min_ap_distance_m", "1e308"),
        ("channel.fc_ghz", "1e308"),
        ("channel.sigma_los_db", "1e308"),
        ("channel.grid_step_m", "1e-300"),
        ("channel.decorrelation_m", "100"),
        ("control.q_diag", "[1, 1, 1, 1e308]"),
        ("control.init_range", "1e308"),
        ("protocol.cadic.min_power_dbm", "1e308"),
        ("signalling.ref_detection_db", "1e308"),
        ("signalling.ref_detection_db", ".nan"),
    ],
)
def test_non_finite_or_overflowing_values_are_one_line(key, value, tmp_path, capsys):
    """NaN, ±inf and values whose derived quantities overflow (10^(p/10), grid sizes, an LQR, a
    circulant embedding): refused by validate and run alike, naming the key (they used to run with
    numpy warnings or end in an internal error)."""
    _refused(tmp_path, capsys, [f"{key}={value}"], key)


def test_the_bounds_run_without_a_numeric_warning():
    """The radio at its documented extremes (strongest signal over the weakest noise, and the reverse)
    and the widest shadowing: runs with every numpy warning turned into an error."""
    import warnings

    import numpy as np

    from netsim.engine.simulation import Simulation
    from netsim.scenario import config

    base = {"episodes": 1, "batch": 1, "frames": 3, "deployment": {"n_subnets": 3}}
    strong = {"radio.p_max_dbm": 60, "radio.noise_psd_dbm_hz": -200, "radio.noise_figure_db": 0, "radio.scs_hz": 1}
    weak = {"radio.p_max_dbm": -100, "radio.noise_psd_dbm_hz": -100, "radio.noise_figure_db": 50, "radio.scs_hz": 1e9}
    wide = {"channel.sigma_los_db": 30, "channel.sigma_nlos_db": 30, **strong}
    for over in (strong, weak, wide):
        sc = config.build(config.apply_overrides(base, over))
        with warnings.catch_warnings(), np.errstate(all="warn"):
            warnings.simplefilter("error")
            Simulation(sc, [0]).run()


def test_a_nan_sweep_value_is_one_line(tmp_path, capsys):
    """Sweep values go through the scenario's validation: a NaN point is one line naming it, nothing made."""
    p = _written({"name": "bad", "deployment": {"n_subnets": 3}, "frames": 2}, str(tmp_path))
    out = tmp_path / "sweep"
    grid = ["--grid", "radio.noise_figure_db=10,.nan"]
    code, err = _verb(["sweep", str(p), *grid, "--episodes", "1", "--out", str(out)], capsys)
    assert code == 2 and len(err) == 1 and "radio.noise_figure_db" in err[0] and "point 2/2" in err[0], err
    assert not out.exists()


# every numeric flag of the verbs, with a valid context for the rest of the command line
NUMERIC_FLAGS = [
    (["compare", "A", "B"], "--confidence"),
    (["compare", "A", "B"], "--resamples"),
    (["map", "RUN"], "--threshold-db"),
    (["report", "RUN"], "--confidence"),
    (["report", "RUN"], "--resamples"),
    (["run", "S.yaml"], "--episodes"),
    (["run", "S.yaml"], "--batch"),
    (["run", "S.yaml"], "--seed"),
    (["run", "S.yaml"], "--workers"),
    (["trace", "RUN"], "--lane"),
    (["sweep", "S.yaml", "--grid", "seed=1"], "--episodes"),
    (["tune", "S.yaml"], "--trials"),
]
FLAG_VALUES = st.one_of(
    st.sampled_from("nan NaN inf -inf +inf 1e308 -1e308 1e-320 0 -0 1 -1 0.5 1e999 x".split() + ["", "10" * 20]),
    st.floats().map(repr),
    st.integers(min_value=-(10**6), max_value=10**6).map(str),
)


@settings(CHECKS, max_examples=80)
@given(st.sampled_from(NUMERIC_FLAGS), FLAG_VALUES)
def test_numeric_flags_refuse_specials_in_one_line(capsys, verb_flag, value):
    """Every numeric flag (parsed as the verb would) takes a finite in-range number or refuses with one
    line naming the flag, exit 2: NaN, ±inf and overflowing values never get through."""
    from netsim.cli import build_parser

    verb, flag = verb_flag
    try:
        args = build_parser().parse_args([*verb, f"{flag}={value}"])
    except SystemExit as exc:
        err = capsys.readouterr().err.strip().splitlines()
        assert exc.code == 2 and len(err) == 1 and flag in err[0], err
        return
    got = getattr(args, flag.lstrip("-").replace("-", "_"))
    assert isinstance(got, int) or (math.isfinite(got) and abs(got) <= 300), (flag, value, got)


def test_a_small_hall_runs_with_rrwp_and_the_clamp_blocks_only_centre_drift(tmp_path, capsys):
    """Halls under 26 m: the default drift_clamp_m (2, 26) is a centre-drift setting, so rrwp runs and
    only centre_drift is refused, naming the clamp."""
    small = ["deployment.factory_size_m=20", "deployment.waypoint_range_m=[2, 18]"]
    p = _written({"name": "small", "deployment": {"n_subnets": 3}, "frames": 2}, str(tmp_path))
    code, err = _verb(["validate", str(p), *[a for s in small for a in ("--set", s)]], capsys)
    assert code == 0, err
    line = _refused(tmp_path, capsys, [*small, "deployment.mobility=centre_drift"], "deployment.drift_clamp_m")
    assert "not inside the hall" in line


def test_a_protocol_section_is_checked_against_l_only_when_it_runs(tmp_path, capsys, isolated):
    """With 4 sub-bands CADIC's 2 default thresholds block only a run of CADIC (or of a loaded plugin's
    variant with its own section), not one of FP."""
    variants = str(ROOT / "netsim" / "protocols" / "variants" / "cadic_variants.py")
    p = _written({"name": "l4", "deployment": {"n_subnets": 3}, "frames": 2}, str(tmp_path))
    four = ["--set", "radio.n_subbands=4", "--plugin", variants]
    code, err = _verb(["validate", str(p), *four, "--protocols", "fp"], capsys)
    assert code == 0, err
    for protocol in ("cadic", "cadic_m", "cadic_ack"):
        code, err = _verb(["validate", str(p), *four, "--protocols", f"fp,{protocol}"], capsys)
        section = "cadic" if protocol == "cadic_m" else protocol
        assert code == 2 and len(err) == 1 and f"protocol.{section}.thresholds" in err[0], err
    ok = ["--set", "protocol.cadic_ack.thresholds=[1, 2, 3]"]
    code, err = _verb(["validate", str(p), *four, *ok, "--protocols", "fp,cadic_ack"], capsys)
    assert code == 0, err


def test_tune_checks_the_section_of_the_protocol_it_tunes(tmp_path, capsys):
    """`netsim tune` runs CADIC whatever the scenario's protocols: its section is checked against L."""
    p = _written({"name": "l4", "protocols": ["fp"], "radio": {"n_subbands": 4}}, str(tmp_path))
    out = tmp_path / "tune"
    code, err = _verb(["tune", str(p), "--trials", "1", "--out", str(out)], capsys)
    assert code == 2 and len(err) == 1 and "protocol.cadic.thresholds" in err[0], err
    assert not out.exists()
