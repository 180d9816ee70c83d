"""netsim.analysis.contrast: run A minus run B per protocol, paired on episodes, against direct sums."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.analysis import contrast, stats


def _plants(protocols, episodes, n, rng, fail_p, per):
    """A plants column table: every protocol x episode x subnet, failures with probability fail_p[proto]."""
    rows = [(p, e, s) for p in protocols for e in episodes for s in range(n)]
    proto = np.array([r[0] for r in rows])
    m = len(rows)
    att = rng.integers(900, 1000, m)
    failed = rng.random(m) < np.array([fail_p[p] for p in proto])
    return {
        "protocol": proto,
        "episode": np.array([r[1] for r in rows]),
        "subnet": np.array([r[2] for r in rows]),
        "cost": rng.gamma(2.0, 1.0, m) + 1e3 * failed,
        "failed": failed,
        "ul_attempts": att,
        "ul_failures": rng.binomial(att, per),
        "dl_attempts": att,
        "dl_failures": rng.binomial(att, per / 2),
    }


def test_ratio_difference_is_the_difference_of_pooled_ratios():
    rng = np.random.default_rng(1)
    den = rng.integers(50, 100, (40, 3)).astype(float)
    na, nb = rng.binomial(den.astype(int), 0.2), rng.binomial(den.astype(int), 0.1)
    d, lo, hi = stats.paired_ratio_difference_ci(na, den, nb, den, n_resamples=300)
    assert d == pytest.approx(na.sum() / den.sum() - nb.sum() / den.sum())
    assert lo < d < hi and lo > 0  # 0.2 against 0.1 on 40 x 3 x ~75 attempts is resolved
    assert stats.paired_ratio_difference_ci(na, den, na, den, n_resamples=100) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="differ in shape"):
        stats.paired_ratio_difference_ci(na, den, nb[:-1], den[:-1])


def test_rows_pair_common_episodes_in_a_order():
    rng = np.random.default_rng(2)
    a = _plants(["sisa", "cadic"], range(0, 60), 4, rng, {"sisa": 0.3, "cadic": 0.0}, 0.05)
    b = _plants(["cadic", "sisa", "ideal"], range(10, 70), 4, rng, {"sisa": 0.0, "cadic": 0.0, "ideal": 0.0}, 0.01)
    out = contrast.rows(a, b, n_resamples=300)
    assert [r["protocol"] for r in out] == ["sisa", "cadic"]  # ideal is only in B
    sisa = out[0]
    assert sisa["episodes"] == 50  # episodes 10..59
    keep_a = (a["protocol"] == "sisa") & (a["episode"] >= 10)
    keep_b = (b["protocol"] == "sisa") & (b["episode"] < 60)
    assert sisa["failed_a"] == pytest.approx(a["failed"][keep_a].mean())
    assert sisa["d_failed_pts"] == pytest.approx(100 * (a["failed"][keep_a].mean() - b["failed"][keep_b].mean()))
    assert sisa["d_failed_pts_lo"] > 0  # 30 % against 0 %
    per_a = a["ul_failures"][keep_a].sum() / a["ul_attempts"][keep_a].sum()
    assert sisa["ul_per_a"] == pytest.approx(per_a) and sisa["d_ul_per_lo"] > 0
    assert out[1]["d_failed_pts"] == out[1]["d_failed_pts_lo"] == out[1]["d_failed_pts_hi"] == 0.0
    text = contrast.markdown(out, "A", "B", 0.95)
    assert "| sisa | 50 |" in text and "95%" in text


def test_compare_verb_errors_are_one_line_and_exit_2(tmp_path, capsys):
    from netsim import cli

    assert cli.main(["compare", str(tmp_path / "nope"), str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such run directory" in err
    for flag, value in (("--confidence", "1.5"), ("--resamples", "0")):
        with pytest.raises(SystemExit) as exc:  # refused by the parser, before any file is read
            cli.main(["compare", str(tmp_path), str(tmp_path), flag, value])
        err = capsys.readouterr().err
        assert exc.value.code == 2 and err.count("\n") == 1 and flag in err
