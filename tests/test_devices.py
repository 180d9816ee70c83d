"""Several devices per subnetwork (deployment.devices_per_subnet, docs/MODEL.md §2.1): the drop of M
pairs, the mini-slot blocklength and its BLER against the closed form, the sub-band split, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from netsim import radio
from netsim.cli import main
from netsim.radio import RadioParams
from netsim.rng import lane_streams
from netsim.world.deployment import DeploymentParams, drop


def _drop(M: int, episodes=(0, 1, 2), **kw):
    params = DeploymentParams(n_subnets=6, devices_per_subnet=M, **kw)
    return params, drop(params, lane_streams(7, list(episodes), "deployment"))


@pytest.mark.parametrize("separation", [0.0, 3.0])
def test_pair_zero_and_the_aps_are_those_of_one_device(separation):
    _, one = _drop(1, min_ap_distance_m=separation)
    _, four = _drop(4, min_ap_distance_m=separation)
    assert one.n_devices == 1 and four.n_devices == 4 and one.sensor_offsets is None
    np.testing.assert_array_equal(four.ap0, one.ap0)
    np.testing.assert_array_equal(four.sensor_offset, one.sensor_offset)
    np.testing.assert_array_equal(four.actuator_offset, one.actuator_offset)
    ap = one.ap0
    np.testing.assert_array_equal(one.sensors(ap)[:, :, 0], one.sensor(ap))
    np.testing.assert_array_equal(four.sensors(ap)[:, :, 0], one.sensor(ap))
    np.testing.assert_array_equal(four.actuators(ap)[:, :, 0], one.actuator(ap))


def test_every_pair_lies_in_the_device_range_and_moves_with_its_ap():
    params, dep = _drop(5, episodes=range(40))
    lo, hi = params.device_distance_m
    for where in (dep.sensors, dep.actuators):
        at = where(dep.ap0)
        assert at.shape == (40, 6, 5, 2)
        dist = np.linalg.norm(at - dep.ap0[:, :, None], axis=-1)
        assert dist.min() >= lo - 1e-12 and dist.max() <= hi + 1e-12
        moved = dep.ap0 + np.array([0.7, -1.3])
        np.testing.assert_allclose(where(moved) - at, np.broadcast_to([0.7, -1.3], at.shape), atol=1e-12)
    offsets = dep.sensors(dep.ap0) - dep.ap0[:, :, None]
    assert len(np.unique(offsets[..., 0])) == offsets[..., 0].size  # every pair its own draw


def test_a_lane_drops_the_same_pairs_in_any_batch():
    _, batch = _drop(3, episodes=(4, 9))
    _, alone = _drop(3, episodes=(9,))
    np.testing.assert_array_equal(batch.sensor_offsets[1], alone.sensor_offsets[0])
    np.testing.assert_array_equal(batch.actuator_offsets[1], alone.actuator_offsets[0])


def test_minislots_shorten_the_blocklength_and_the_bler_is_the_closed_form():
    rp = RadioParams()
    assert rp.symbols_per_slot == 44  # 0.1 ms at 480 kHz, 14 symbols per 15 symbol times
    assert rp.minislot_channel_uses(1) == rp.channel_uses == pytest.approx(1152.0)
    gamma = np.array([0.5, 2.0, 8.0, 40.0])
    bits = rp.bits_per_block(rp.ul_bits, 3)
    for M in (1, 2, 4, 8):
        n = rp.minislot_channel_uses(M)
        assert n == pytest.approx(1152.0 / M)
        capacity = 0.5 * np.log2(1 + gamma)
        dispersion = gamma * (gamma + 2) / (2 * (gamma + 1) ** 2) * math.log2(math.e) ** 2
        closed = norm.sf((n * capacity - bits + 0.5 * math.log2(n)) / np.sqrt(n * dispersion))
        np.testing.assert_allclose(radio.bler(gamma, bits, n), closed, rtol=1e-9, atol=1e-300)
    # the same packet over a quarter of the slot needs more SINR
    assert (radio.bler(gamma, bits, rp.minislot_channel_uses(4)) >= radio.bler(gamma, bits, rp.channel_uses)).all()
    assert radio.bler(8.0, bits, rp.minislot_channel_uses(4)) > 10 * radio.bler(8.0, bits, rp.channel_uses)


def test_the_subband_split_is_disjoint_covers_the_grant_and_is_balanced():
    rng = np.random.default_rng(3)
    grant = rng.random((200, 6)) < 0.6
    for M in (1, 2, 3):
        split = radio.split_subbands(grant, M)
        assert split.shape == (200, M, 6)
        assert (split.sum(axis=1) == grant).all()  # disjoint, and the union is the grant
        counts = split.sum(axis=2)
        assert (counts.max(axis=1) - counts.min(axis=1) <= 1).all()
        assert (counts[:, 0] >= counts[:, -1]).all()  # the first devices get the extra sub-bands
    np.testing.assert_array_equal(
        radio.split_subbands(np.array([True, False, True, True]), 2), [[1, 0, 0, 1], [0, 0, 1, 0]]
    )


def _write(tmp_path, text: str):
    p = tmp_path / "s.yaml"
    p.write_text("name: devices\ndeployment: {n_subnets: 3}\nframes: 2\n" + text)
    return p


@pytest.mark.parametrize(
    "sets, says",
    [
        (["deployment.devices_per_subnet=0"], "greater than or equal to 1"),
        (["deployment.devices_per_subnet=45"], "45 mini-slots are more than the 44 OFDM symbols of a slot"),
        (["deployment.devices_per_subnet=3", "radio.slot_s=5e-6"], "3 mini-slots are more than the 2 OFDM"),
        (["deployment.devices_per_subnet=4", "radio.device_scheduling=subband"], "cannot split radio.n_subbands"),
        (["deployment.devices_per_subnet=2", "protocols=[fp]"], "protocol 'fp' runs at most 1"),
    ],
)
def test_bad_device_counts_are_one_line_and_exit_2(sets, says, tmp_path, capsys):
    p = _write(tmp_path, "")
    args = [a for s in sets for a in ("--set", s)]
    for verb in (["validate", str(p)], ["run", str(p), "--out", str(tmp_path / "run"), "--quiet", "--no-figures"]):
        assert main([*verb, *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "deployment.devices_per_subnet" in err[0] and says in err[0], err
    assert not (tmp_path / "run").exists()
