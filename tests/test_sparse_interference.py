"""Sparse interference (channel.source: sparse, its floor channel.sparse.floor_db or the old key
radio.interference_floor_db, docs/MODEL.md §5.7): the SINR error against the exact
computation at N = 50, the refresh margin, determinism per lane, the all-kept case equal to the exact
path bit for bit, and the refusal of a floor above 0 dB."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netsim.cli import main
from netsim.core.errors import UserError
from netsim.physics.channel import Channel
from netsim.physics.sparse import SparseChannel
from netsim.physics.world import World
from netsim.scenario import config, memory

N = 50


def factory(n: int = N, lanes: int = 2, floor: float | str = -20.0, **radio) -> config.Scenario:
    """N subnetworks at the paper's density (side sqrt(N 900 / 15) m), as scenarios/factory-n*.yaml."""
    side = math.sqrt(n * 900 / 15)
    return config.build(
        {
            "episodes": lanes,
            "batch": lanes,
            "frames": 30,
            "deployment": {"n_subnets": n, "factory_size_m": side, "waypoint_range_m": [2.0, side - 2.0]},
            "radio": {"interference_floor_db": floor, **radio},
        }
    )


def worlds(sc, frames: int, episodes=(0, 1)):
    """(exact, sparse) worlds of the same episodes advanced ``frames`` frames."""
    off = sc.model_copy(update={"channel": sc.channel.model_copy(update={"source": "model"})})
    exact = World(off, episodes)
    sparse = World(sc, episodes)
    for _ in range(frames):
        exact.advance()
        sparse.advance()
    return exact, sparse


def sinr_db_error(gain: np.ndarray, kept: np.ndarray, p_block_w: float, noise_w: float) -> np.ndarray:
    """Per block, the dB by which leaving out the links not in ``kept`` (R, N, N) overstates the SINR when
    every transmitter sends p_block_w on every block. gain (R, N, N, L, K) exact."""
    n = gain.shape[1]
    other = ~np.eye(n, dtype=bool)
    i_all = np.einsum("rijlk,ij->rilk", gain, other) * p_block_w
    i_kept = np.einsum("rijlk,rij->rilk", gain, kept & other) * p_block_w
    return 10 * np.log10((i_all + noise_w) / (i_kept + noise_w))


@pytest.mark.parametrize("floor", [-20.0, -10.0, 0.0])
def test_sinr_error_at_n50_is_within_the_stated_bound(floor):
    """The kept links of the sparse channel applied to the exact gains (same large scale: the LOS,
    shadowing and mobility streams are shared): the error of every block against the exact SINR."""
    sc = factory(floor=floor)
    exact, sparse = worlds(sc, 12)  # frame 11: one refresh (frame 10) behind
    ch = sparse.channel
    assert isinstance(ch, SparseChannel) and isinstance(exact.channel, Channel)
    np.testing.assert_array_equal(ch.loss_ul_db, exact.channel.loss_ul_db)  # the same large scale
    radio = sc.radio
    p_block = radio.p_max_w / radio.blocks_per_subband  # the most a transmitter puts on one block
    err = sinr_db_error(exact.gain_ul, ch.kept_ul, p_block, radio.noise_per_block_w)
    left_out = (N - 1) - (ch.kept_ul.sum(axis=2) - 1)  # (R, N) interferers left out per receiver
    # the mean left-out power per block is at most (N - 1 - k) noise 10^(floor / 10) (P_max >= p_block)
    bound_mean = 10 * np.log10(1 + left_out.max() * 10 ** (floor / 10))
    assert np.percentile(err, 99.9) <= 10 * np.log10(1 + math.log(1000) * left_out.max() * 10 ** (floor / 10))
    assert 10 * np.log10(np.mean(10 ** (err / 10))) <= bound_mean + 1e-9
    if floor == -20.0:
        assert np.percentile(err, 99.9) < 0.1  # issue #16's target
    else:
        assert left_out.sum() > 0 and err.max() > 0  # something is left out: the test can see an error


def test_left_out_links_stay_below_the_floor_between_refreshes():
    """The margin X: a link left out at a refresh keeps its mean received power (any LOS state it is in)
    at least the floor below the noise in every frame until the next refresh."""
    sc = factory(floor=0.0, lanes=2)
    w = World(sc, [0, 1])
    ch = w.channel
    threshold = sc.radio.p_max_dbm - sc.radio.noise_per_block_dbm - 0.0
    worst = np.inf
    for frame in range(25):
        w.advance()
        for kept, loss in ((ch.kept_ul, ch.loss_ul_db), (ch.kept_dl, ch.loss_dl_db)):
            assert (loss[~kept] >= threshold).all(), frame
            worst = min(worst, float(loss[~kept].min()) - threshold)
        assert (w.gain_ul[~ch.kept_ul] == 0).all() and (w.gain_ul[ch.kept_ul] > 0).all()
    assert 0 <= worst < 3  # the closest left-out link is near the floor: the check is not vacuous
    assert (ch.margin_ul_db > 0).all() and (ch.margin_ul_db < 2).all()


def test_every_link_kept_is_the_exact_path_bit_for_bit():
    """A floor so low that no link is left out (-1000 dB: -inf is refused as a number) gives exactly the
    exact path's gains: the kept links of a lane draw from its fading stream in the exact path's order."""
    exact, sparse = worlds(factory(n=15, floor=-1000.0), 23)
    assert sparse.channel.kept_ul.all()
    np.testing.assert_array_equal(sparse.gain_ul, exact.gain_ul)
    np.testing.assert_array_equal(sparse.gain_dl, exact.gain_dl)


def test_a_lane_gives_the_same_gains_alone_or_in_a_batch():
    sc = factory(floor=0.0, lanes=3)
    batch, alone = World(sc, [0, 1, 2]), World(sc, [1])
    for _ in range(22):  # across two refreshes, with links entering and leaving
        batch.advance()
        alone.advance()
        np.testing.assert_array_equal(batch.gain_ul[1], alone.gain_ul[0])
        np.testing.assert_array_equal(batch.gain_dl[1], alone.gain_dl[0])


def test_kept_fading_is_unit_mean_rayleigh():
    """|h|^2 of the kept links (gain over the large scale) has mean 1 and the Exp(1) tail."""
    sc = factory(floor=0.0, lanes=2)
    w = World(sc, [0, 1])
    ratios = []
    for _ in range(21):
        w.advance()
        ch = w.channel
        g = w.gain_ul[ch.kept_ul]  # (M, L, K)
        ratios.append((g / 10 ** (-ch.loss_ul_db[ch.kept_ul] / 10)[:, None, None]).ravel())
    x = np.concatenate(ratios)
    assert abs(x.mean() - 1) < 0.02
    assert abs(np.mean(x > 3) - math.exp(-3)) < 0.01


def test_a_floor_above_0_db_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(UserError, match="radio.interference_floor_db"):
        factory(floor=3.0)
    p = tmp_path / "s.yaml"
    p.write_text("name: s\nepisodes: 1\nframes: 2\ndeployment: {n_subnets: 3}\nradio: {interference_floor_db: 0.5}\n")
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "radio.interference_floor_db" in err


def test_memory_estimate_of_the_sparse_path():
    """The sparse path's estimate is the exact one's plus the refresh, under 4 GB at N = 200 with 64 lanes
    (measured peak: docs/MODEL.md §5.7), and an N that cannot fit is refused before anything is allocated."""
    sc = factory(n=200, lanes=64)
    exact = sc.model_copy(update={"channel": sc.channel.model_copy(update={"source": "model"})})
    e_sparse, e_exact = memory.estimate(sc, workers=1).bytes, memory.estimate(exact, workers=1).bytes
    assert e_sparse - e_exact == 64 * 200 * 200 * 9 * memory.SPARSE_REFRESH
    assert e_sparse < 4 * 2**30
    huge = factory(n=100_000, lanes=1)
    with pytest.raises(UserError, match="n_subnets = 100000"):
        memory.check(huge, workers=1, available=16 * 2**30)


def test_a_bare_yaml_off_is_off_not_0_db(tmp_path):
    """YAML 1.1 reads ``off`` as false: the floor must then be off (the exact path), not 0 dB."""
    p = tmp_path / "s.yaml"
    p.write_text("name: s\nepisodes: 1\nframes: 2\ndeployment: {n_subnets: 3}\nradio: {interference_floor_db: off}\n")
    sc = config.load(p)
    assert sc.channel.source == "model"
    assert config.load(p, {"radio.interference_floor_db": -20}).channel.source == "sparse"


def test_margin_is_the_closed_form():
    """X = 25.5 log10(d / (d - dd)) + sigma_max (sqrt 2 G s + 2 F_max (0.5 / dc) dd), s = v T T_frame, dd = 2 s."""
    sc = factory(n=15, floor=-20.0)
    ch = World(sc, [0, 1]).channel
    assert isinstance(ch, SparseChannel)
    s = 3.0 * 10 * 1e-3
    d = np.array([20.0, np.inf])
    shadow = 5.7 * (math.sqrt(2) * ch.field_gradient * s + 2 * ch.field_max * 0.5 / 10.0 * 2 * s)
    want = np.array([25.5 * math.log10(20.0 / (20.0 - 2 * s)), 0.0]) + shadow
    np.testing.assert_allclose(ch.margin_db(d), want, rtol=1e-12)
    grid = ch.shadowing_model.field[0].reshape(ch.shadowing_model.n, -1)
    assert ch.field_gradient[0] == pytest.approx(
        np.hypot(np.abs(np.diff(grid, axis=0)).max(), np.abs(np.diff(grid, axis=1)).max())
    )


def test_block_copies_and_row_scatter_give_the_same_gains(monkeypatch):
    """A lane's kept links go into the dense gains by block copies of their runs (few gaps) or by a row
    scatter (many): both give the same arrays."""
    from netsim.physics import sparse

    sc = factory(floor=0.0, lanes=2)
    out = []
    for max_runs in (10**9, 0):
        monkeypatch.setattr(sparse, "MAX_RUNS", max_runs)
        w = World(sc, [0, 1])
        for _ in range(12):
            w.advance()
        out.append((w.gain_ul, w.gain_dl))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_several_devices_per_subnetwork_keep_each_pairs_links_exactly():
    """M = 2: each pair's channel is sparse on its own links; all kept, every pair's slot layouts are the
    exact path's bit for bit; a lane gives the same pairs' gains alone or in a batch, across refreshes."""

    def two(sc: config.Scenario) -> config.Scenario:
        return config.build(config.apply_overrides(sc.model_dump(mode="json"), {"deployment.devices_per_subnet": 2}))

    exact, sparse = worlds(two(factory(n=15, floor=-1000.0)), 23)
    for (ge, oe, _), (gs, os_, _) in zip(exact.pair_ul + exact.pair_dl, sparse.pair_ul + sparse.pair_dl, strict=True):
        np.testing.assert_array_equal(gs, ge)
        np.testing.assert_array_equal(os_, oe)
    sc = two(factory(floor=0.0, lanes=3))
    batch, alone = World(sc, [0, 1, 2]), World(sc, [1])
    for _ in range(22):
        batch.advance()
        alone.advance()
        assert not batch.device_channels[1].kept_ul.all()  # links left out
        for (gb, _, _), (ga, _, _) in zip(batch.pair_ul + batch.pair_dl, alone.pair_ul + alone.pair_dl, strict=True):
            np.testing.assert_array_equal(gb[1], ga[0])
