"""The tail metrics: failure-fraction intervals that cover the true rate, failures per failing episode,
percentiles over the plants that did not fail, and the mark of a percentile measured on too few plants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netsim.analysis import tables, tails


def _clustered(rng, episodes: int, n: int, q: float, extra: float) -> tuple[np.ndarray, np.ndarray]:
    """Synthetic cascades: an episode fails with probability q and then loses 1 + Poisson(extra)
    plants (at most n). Returns failed (E * n,) bool and episode (E * n,)."""
    lost = np.where(rng.random(episodes) < q, np.minimum(1 + rng.poisson(extra, episodes), n), 0)
    failed = np.arange(n)[None, :] < lost[:, None]
    return failed.ravel(), np.repeat(np.arange(episodes), n)


@pytest.mark.parametrize(
    "q, extra, episodes",
    [(0.05, 2.0, 300), (0.02, 0.5, 400), (0.02, 3.0, 300)],  # the last: ~6 failing episodes, cascades of 4
)
def test_failure_interval_covers_the_true_rate_at_its_nominal_level(q, extra, episodes):
    n, reps = 15, 200
    truth = q * np.mean(np.minimum(1 + np.random.default_rng(0).poisson(extra, 200_000), n)) / n
    rng = np.random.default_rng(int(q * 1e4))
    covered = 0
    for rep in range(reps):
        failed, ep = _clustered(rng, episodes, n, q, extra)
        ff = tails.failure_fraction(failed, ep, n_resamples=400, seed=rep)
        covered += ff.lo <= truth <= ff.hi
    # 95% nominal; 200 repetitions: a binomial standard error of 1.5%
    assert 0.90 <= covered / reps <= 0.995


def test_without_failures_the_bound_is_the_plant_level_one_and_grows_with_a_failure():
    """Without failing episodes a bootstrap gives [0, 0], yet the bound must still allow a failure rate:
    the Clopper-Pearson bound of zero failing episodes, one plant each; one failure seen raises it."""
    failed, ep = np.zeros(200 * 15, bool), np.repeat(np.arange(200), 15)
    ff = tails.failure_fraction(failed, ep)
    assert ff.frac == 0 and ff.lo == 0 and ff.failing_episodes == 0 and math.isnan(ff.per_failing_episode)
    assert ff.hi == pytest.approx((1 - 0.025 ** (1 / 200)) / 15)
    failed[7] = True
    assert tails.failure_fraction(failed, ep).hi > ff.hi


def test_failures_per_failing_episode_and_unequal_episodes():
    failed = np.array([1, 1, 1, 0, 0, 0, 1, 0, 0, 0], bool)  # episode 0: 3 of 4; episode 2: 1 of 3
    ep = np.array([0, 0, 0, 0, 1, 1, 2, 2, 2, 3])
    ff = tails.failure_fraction(failed, ep, n_resamples=200)
    assert ff.frac == pytest.approx(0.4) and ff.episodes == 4 and ff.failing_episodes == 2
    assert ff.per_failing_episode == pytest.approx(2.0) and ff.lo <= 0.4 <= ff.hi


def test_tail_stats_split_failed_plants_and_mark_thin_percentiles():
    rng = np.random.default_rng(1)
    cost = rng.exponential(10.0, 3000)
    failed = np.zeros(3000, bool)
    failed[:30] = True
    cost[:30] = 1e7  # diverged plants: their size is the guard rails'
    row = tails.tail_stats(cost, failed, np.repeat(np.arange(200), 15), n_resamples=200)
    assert row["failed_frac"] == pytest.approx(0.01) and row["failing_episodes"] == 2
    assert row["failed_per_failing_episode"] == 15.0
    assert row["p99.9"] == 1e7 and row["p99.9_ok"] == pytest.approx(np.percentile(cost[30:], 99.9))
    assert row["p99_above"] == 30 and row["p99.9_above"] == 0  # ties at the guard rail are not above
    assert row["p99_ok_above"] == np.count_nonzero(cost[30:] > row["p99_ok"])
    assert tails.thin_mark(row, "p99.9") == "*" and tails.thin_mark(row, "p99") == ""


def test_headline_cells_put_the_failure_fraction_first():
    rng = np.random.default_rng(2)
    plants = {
        "protocol": np.array(["a"] * 150),
        "episode": np.repeat(np.arange(10), 15),
        "cost": rng.exponential(10.0, 150),
        "failed": np.arange(150) < 3,
        "ul_failures": np.zeros(150),
        "ul_attempts": np.ones(150),
        "dl_failures": np.zeros(150),
        "dl_attempts": np.ones(150),
        "tx_frames": np.ones(150),
    }
    (row,) = tables.headline_cells(tables.control_table(plants, frames=10, n_resamples=200))
    assert row["failed_cell"].startswith("2.00% [") and row["failing_cell"] == "1 of 10"
    assert row["per_failing_cell"] == "3.000" and row["p99_cell"].endswith("*")
    text = tables.render([row], tables.CONTROL_COLUMNS, "table")
    assert text.splitlines()[0].split()[2] == "Failed"  # the headline comes before any percentile
