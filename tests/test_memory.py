"""The peak-memory estimate: its arithmetic, the check, and its calibration against a real batch."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from netsim.core.errors import UserError
from netsim.scenario import config, memory


def test_estimate_grows_with_lanes_subnets_and_workers():
    base = config.build({"episodes": 8, "batch": 4, "deployment": {"n_subnets": 20}})
    e1 = memory.estimate(base, workers=1)
    assert (e1.lanes, e1.workers) == (4, 1)
    e2 = memory.estimate(base, workers=2)
    assert e2.workers == 2 and e2.bytes > 2 * e1.bytes
    assert memory.estimate(base, workers=8).workers == 2  # never more workers than batches
    bigger = config.build({"episodes": 8, "batch": 4, "deployment": {"n_subnets": 40}})
    assert memory.estimate(bigger, workers=1).bytes > e1.bytes
    one_lane = config.build({"episodes": 1, "batch": 64, "deployment": {"n_subnets": 20}})
    assert memory.estimate(one_lane, workers=4).lanes == 1


def test_check_refuses_unless_forced():
    sc = config.build({"deployment": {"n_subnets": 100000}})
    with pytest.raises(UserError, match="n_subnets = 100000.*TiB.*1.0 GiB available"):
        memory.check(sc, workers=1, available=2**30)
    assert memory.check(sc, workers=1, force=True, available=2**30).bytes > 2**40
    small = config.build({})
    assert memory.check(small, workers=1, available=2**34).bytes < 2**34


def test_each_protocol_declares_what_its_network_adds():
    """memory_per_element on the class (no table in netsim.scenario.memory): the calibrated values, and a
    plugin's declaration moves the estimate by exactly its bytes per element."""
    from netsim.protocols import PROTOCOLS
    from netsim.protocols.base import Protocol

    assert {p: memory.per_protocol(p) for p in ("sisa", "sisa_pc", "cgc", "wmmse", "cadic", "fp")} == {
        "sisa": 12.0, "sisa_pc": 12.0, "cgc": 12.0, "wmmse": 36.0, "cadic": 0.5, "fp": 0.5,
    }  # fmt: skip
    assert memory.per_protocol("not_registered") == Protocol.memory_per_element

    class Hungry(PROTOCOLS.get("fp")):  # type: ignore[misc, valid-type]
        name = "memory_hungry"
        memory_per_element = 100.5

    PROTOCOLS.register("memory_hungry")(Hungry)
    try:
        args = (10, 3, 3, 4)  # N, L, K, lanes
        grown = memory.batch_bytes(*args, ["memory_hungry"]) - memory.batch_bytes(*args, ["fp"])
        assert grown == 4 * 10 * 10 * 3 * 3 * 100  # R N^2 L K elements x (100.5 - 0.5) B
    finally:
        PROTOCOLS.unregister("memory_hungry")


def test_available_memory_is_known_here():
    avail = memory.available_bytes()
    assert avail is None or avail > 0


SMALL_BATCH = {"frames": 12, "episodes": 8, "batch": 8, "protocols": ["fp", "sisa"], "deployment": {"n_subnets": 160}}
# The estimate is of `netsim run`'s peak (its interpreter holds the CLI's imports: pyarrow, the result
# writers), so the calibration measures `netsim run` itself, on one worker, in a fresh process. VmHWM is
# the peak RSS of this process image: ru_maxrss would survive the exec and report the parent's (pytest's)
# peak when it is the larger.
PEAK = """
import sys
from netsim import cli
code = cli.main(["run", sys.argv[1], "--out", sys.argv[2], "--workers", "1", "--quiet", "--no-figures"])
assert code == 0, code
print([int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmHWM")][0])
"""


def test_estimate_is_within_a_quarter_of_the_measured_peak(tmp_path):
    scenario = tmp_path / "small.yaml"
    scenario.write_text(yaml.safe_dump(SMALL_BATCH))
    argv = [sys.executable, "-c", PEAK, str(scenario), str(tmp_path / "run")]
    measured = int(subprocess.run(argv, capture_output=True, text=True, check=True).stdout.split()[-1])
    sc = config.build(SMALL_BATCH)
    estimated = memory.estimate(sc, workers=1).bytes
    assert 0.75 < estimated / measured < 1.25, (estimated, measured)
