"""netsim tune: search space, batched evaluation against netsim run, choice rule, storage, resume, bad input."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import optuna
import pyarrow.parquet as pq
import pytest
import yaml

from netsim.cli import main
from netsim.scenario import config
from netsim.studies import tune

TINY = """\
name: tiny
seed: 5
episodes: 64
frames: 1000
protocols: [cadic]
deployment: {n_subnets: 6}
"""
FRAMES = ["--set", "frames=100"]


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY)
    return p


def _tune(scenario, out, *extra) -> int:
    return main(
        [
            "tune",
            str(scenario),
            *FRAMES,
            "--episodes",
            "4",
            "--startup",
            "6",
            "--trial-batch",
            "4",
            "--out",
            str(out),
            "--quiet",
            *extra,
        ]
    )


def _rows(path: Path) -> list[dict]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def _storage_states(out: Path, name: str = "tune-tiny") -> dict:
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    study = optuna.load_study(study_name=name, storage=JournalStorage(JournalFileBackend(str(out / "study.journal"))))
    states: dict = {}
    for t in study.trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1
    return states


def _run_costs(scenario, params_file: Path, out: Path, protocol: str = "cadic") -> np.ndarray:
    assert (
        main(
            [
                "run",
                str(scenario),
                *FRAMES,
                "--set-file",
                str(params_file),
                "--episodes",
                "4",
                "--protocols",
                protocol,
                "--workers",
                "1",
                "--quiet",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    t = pq.read_table(out / "plants.parquet").to_pydict()
    return np.array([c for c, p in zip(t["cost"], t["protocol"]) if p == protocol])


# ---- the whole command --------------------------------------------------------------------------
def test_short_study_writes_outputs_resumes_and_matches_netsim_run(scenario, tmp_path, capsys):
    out = tmp_path / "tune"
    assert _tune(scenario, out, "--trials", "12", "--workers", "2") == 0
    printed = capsys.readouterr().out
    assert "chosen: trial" in printed and "trial-episodes/s" in printed
    assert ("minimises both objectives" in printed) or ("min-max-normalised" in printed)
    for name in ("trials.csv", "pareto.csv", "pareto.png", "best.yaml", "tune.json", "scenario.yaml", "study.journal"):
        assert (out / name).is_file(), name
    rows = _rows(out / "trials.csv")
    assert len(rows) == 12 and _storage_states(out) == {"COMPLETE": 12}
    pareto = _rows(out / "pareto.csv")
    assert 1 <= len(pareto) <= 12 and all(r["pareto"] == "True" for r in pareto)
    f = np.array([[float(r["objective_mean"]), float(r["objective_max"])] for r in rows])
    for r in pareto:  # non-dominated
        p = np.array([float(r["objective_mean"]), float(r["objective_max"])])
        assert not np.any(np.all(f <= p, axis=1) & np.any(f < p, axis=1))

    # resume from the same storage to 16 trials: only 4 more are run
    assert _tune(scenario, out, "--trials", "16", "--workers", "1") == 0
    assert "(12 resumed, 4 run now)" in capsys.readouterr().out
    assert _storage_states(out) == {"COMPLETE": 16}
    rows = _rows(out / "trials.csv")
    assert sorted(int(r["number"]) for r in rows) == list(range(16))
    # a finished study only rewrites the outputs
    assert _tune(scenario, out, "--trials", "16") == 0
    assert "no trial run" in capsys.readouterr().out and _storage_states(out) == {"COMPLETE": 16}

    # best.yaml is a flat mapping of dotted keys that netsim run accepts, naming the rule it used
    text = (out / "best.yaml").read_text()
    assert "# chosen trial" in text and "rule:" in text
    best = yaml.safe_load(text)
    assert set(best) == {"protocol.cadic.k0", "protocol.cadic.k1", "protocol.cadic.thresholds"}
    chosen = next(r for r in rows if float(r["k0"]) == best["protocol.cadic.k0"])
    cost = _run_costs(scenario, out / "best.yaml", tmp_path / "run-best")
    assert cost.size == 4 * 6
    assert cost.mean() == pytest.approx(float(chosen["objective_mean"]), rel=1e-12)
    assert cost.max() == pytest.approx(float(chosen["objective_max"]), rel=1e-12)

    # and another trial, from the second (TPE) part of the study
    other = rows[14]
    params = {
        "protocol.cadic.k0": float(other["k0"]),
        "protocol.cadic.k1": float(other["k1"]),
        "protocol.cadic.thresholds": [float(other["z1"]), float(other["z2"])],
    }
    pfile = tmp_path / "other.yaml"
    pfile.write_text(yaml.safe_dump(params))
    cost = _run_costs(scenario, pfile, tmp_path / "run-other")
    assert cost.mean() == pytest.approx(float(other["objective_mean"]), rel=1e-12)
    assert cost.max() == pytest.approx(float(other["objective_max"]), rel=1e-12)
    assert float(other["mean_log10_cost"]) == pytest.approx(np.log10(cost).mean(), rel=1e-12)


def test_results_do_not_depend_on_workers_and_log_objective(scenario, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert _tune(scenario, a, "--trials", "8", "--workers", "1", "--objective", "log") == 0
    assert _tune(scenario, b, "--trials", "8", "--workers", "3", "--objective", "log") == 0
    assert (a / "trials.csv").read_text() == (b / "trials.csv").read_text()
    rows = _rows(a / "trials.csv")
    for r in rows:
        assert float(r["objective_log_mean"]) == float(r["mean_log10_cost"])
        assert float(r["objective_log_max"]) == float(r["max_log10_cost"])
        assert float(r["objective_log_max"]) == pytest.approx(np.log10(float(r["max_cost"])), rel=1e-12)


def test_interrupted_batch_is_failed_and_the_study_resumes(scenario, tmp_path, monkeypatch, capsys):
    out = tmp_path / "tune"
    real = tune.Evaluator.__call__
    calls = {"n": 0}

    def flaky(self, params):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(self, params)

    monkeypatch.setattr(tune.Evaluator, "__call__", flaky)
    assert _tune(scenario, out, "--trials", "14", "--workers", "1") == 130
    # batches: 6 start-up trials, then 4, then the interrupted 4
    assert _storage_states(out) == {"COMPLETE": 10, "FAIL": 4}
    assert len(_rows(out / "trials.csv")) == 10  # outputs written for the finished trials
    monkeypatch.setattr(tune.Evaluator, "__call__", real)
    assert _tune(scenario, out, "--trials", "14", "--workers", "1") == 0
    assert _storage_states(out) == {"COMPLETE": 14, "FAIL": 4}


def test_other_settings_on_the_same_study_are_refused(scenario, tmp_path, capsys):
    out = tmp_path / "tune"
    assert _tune(scenario, out, "--trials", "4", "--startup", "4", "--workers", "1") == 0
    capsys.readouterr()
    assert (
        main(
            [
                "tune",
                str(scenario),
                *FRAMES,
                "--episodes",
                "5",
                "--trials",
                "8",
                "--out",
                str(out),
                "--quiet",
                "--workers",
                "1",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "episodes" in err[0]


@pytest.mark.parametrize("trials", ["0", "-3", "x"])
def test_bad_trial_count_is_one_line_and_exit_2(scenario, tmp_path, capsys, trials):
    with pytest.raises(SystemExit) as info:  # argparse
        main(["tune", str(scenario), "--trials", trials, "--out", str(tmp_path / "o")])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--trials" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "url", ["postgresql://nobody@127.0.0.1:1/x", "sqlite:////nonexistent-dir-for-netsim/x/tune.db"]
)
def test_unreachable_storage_is_one_line_and_exit_2(scenario, tmp_path, capsys, url):
    assert (
        main(["tune", str(scenario), "--trials", "4", "--storage", url, "--out", str(tmp_path / "o"), "--quiet"]) == 2
    )
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("netsim: error: --storage") and captured.out == ""
    assert not (tmp_path / "o").exists()  # the --out made for the study is removed again


# ---- the parts ------------------------------------------------------------------------------------
def test_sampled_parameters_respect_the_tree_structured_space():
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    for n_thr in (2, 3):
        study = optuna.create_study(
            directions=["minimize", "minimize"],
            sampler=optuna.samplers.TPESampler(seed=1, n_startup_trials=10, multivariate=False),
        )
        rng = np.random.default_rng(0)
        for _ in range(60):
            t = study.ask()
            p = tune.suggest_params(t, n_thr)
            k0, k1, z = p["k0"], p["k1"], p["thresholds"]
            assert 0 <= k0 <= 1 and 0 < k1 <= 100 and len(z) == n_thr
            assert z[0] > k1 and z[0] <= 200
            for i in range(1, n_thr):
                assert z[i] > z[i - 1] and z[i] <= 100 * (i + 2)
            # push TPE towards the edges (z1 close to k1) to exercise the open lower bounds
            study.tell(t, [z[0] - k1 + rng.random(), abs(k0 - 0.5)])
    assert tune.open_low(5.0) > 5.0 and tune.open_low(0.0) > 0.0


def test_lane_policies_equal_cadic_per_lane():
    from netsim.protocols.cadic import n_subbands_policy, power_policy

    rng = np.random.default_rng(3)
    R = 64
    chi = rng.exponential(80, R)
    chi[:5] = [np.inf, np.nan, 0.0, 16.0, 1e9]
    k0 = rng.random(R)
    k0[::7] = 0.0
    k1 = rng.uniform(0, 100, R)
    thr = np.sort(rng.uniform(0, 300, (R, 2)), axis=1)
    p = power_policy(chi, 1e-3, k0, k1)  # per-lane parameters
    nb = n_subbands_policy(chi, thr)
    for r in range(R):
        assert p[r] == power_policy(chi[r : r + 1], 1e-3, float(k0[r]), float(k1[r]))[0]
        assert nb[r] == n_subbands_policy(chi[r : r + 1], thr[r])[0]


@pytest.mark.parametrize("protocol", ["cadic", "cadic_m"])
def test_lane_engine_equals_one_network_per_trial(scenario, protocol):
    sc = config.load(scenario, {"frames": 60})
    data = sc.model_dump(mode="json")
    params = [
        {"k0": 0.49, "k1": 16.0, "thresholds": [100.0, 186.0]},
        {"k0": 0.0, "k1": 50.0, "thresholds": [60.0, 70.0]},
        {"k0": 1.0, "k1": 1e-3, "thresholds": [0.01, 250.0]},
    ]
    _, c_lanes, f_lanes = tune.evaluate_chunk(data, protocol, [0, 1, 2], params, "lanes")
    _, c_var, f_var = tune.evaluate_chunk(data, protocol, [0, 1, 2], params, "variants")
    assert c_lanes.shape == (3, 3, 6)
    np.testing.assert_array_equal(c_lanes, c_var)
    np.testing.assert_array_equal(f_lanes, f_var)
    assert not np.array_equal(c_lanes[0], c_lanes[1])  # the parameters matter
    # the chunking of episodes does not matter
    _, a, _ = tune.evaluate_chunk(data, protocol, [0], params, "lanes")
    _, b, _ = tune.evaluate_chunk(data, protocol, [1, 2], params[::-1], "lanes")
    np.testing.assert_array_equal(np.concatenate([a, b[::-1]], axis=1), c_lanes)


def test_pareto_and_the_choice_rule():
    f = np.array([[1.0, 5.0], [2.0, 2.0], [3.0, 1.0], [3.0, 3.0], [2.0, 2.0]])
    mask = tune.pareto_mask(f)
    assert mask.tolist() == [True, True, True, False, True]
    i, rule = tune.choose(f, mask)
    assert i == 1 and "min-max-normalised" in rule  # normalised sums 0+1, 0.5+0.25, 1+0 -> trial 1
    g = np.array([[1.0, 1.0], [2.0, 0.5 + 0.5], [0.5 + 0.5, 3.0]])
    i, rule = tune.choose(g, tune.pareto_mask(g))
    assert i == 0 and rule == "minimises both objectives"


def test_episode_chunks_cover_the_episodes():
    for E, B, W in ((20, 16, 2), (3, 5, 8), (20, 400, 1), (1, 1, 4)):
        chunks = tune.episode_chunks(E, B, W)
        assert [e for c in chunks for e in c] == list(range(E))
        assert all(len(c) * B <= max(tune.MAX_LANES_PER_TASK, B) for c in chunks)


# ---- objectives by name, held-out validation ---------------------------------------------------
def test_objectives_by_name_are_the_trial_statistics(scenario, tmp_path):
    out = tmp_path / "t"
    assert _tune(scenario, out, "--trials", "6", "--workers", "1", "--objectives", "failed,p99,log_mean") == 0
    rows = _rows(out / "trials.csv")
    for r in rows:
        assert float(r["objective_failed"]) == float(r["failed_fraction"])
        assert float(r["objective_p99"]) == float(r["p99_cost"])
        assert float(r["objective_log_mean"]) == float(r["mean_log10_cost"])
    stats = tune.trial_statistics(np.array([[1.0, 2.0, np.nan, 4.0]]), np.array([[0, 0, 1, 0]], bool))
    assert stats["failed_fraction"] == 0.25 and stats["max_cost"] == np.inf
    assert stats["p99_cost"] > 1e307  # a diverged plant in the top 1%: huge, yet finite and ordered


def test_validated_pick_is_reproducible_and_both_picks_are_written(scenario, tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    args = ("--trials", "8", "--workers", "1", "--validate", "3", "--validate-seed", "9")
    assert _tune(scenario, a, *args) == 0
    printed = capsys.readouterr().out
    assert "validated pick: trial" in printed
    for name in ("validation.csv", "best.yaml", "best_train.yaml", "validation-cache.json"):
        assert (a / name).is_file(), name
    val = _rows(a / "validation.csv")
    pareto = _rows(a / "pareto.csv")
    assert {r["number"] for r in val} == {r["number"] for r in pareto}
    # the validated objectives are a netsim run of the trial's parameters on episodes 0..2 of seed 9
    (pick,) = [r for r in val if r["validated_chosen"] == "True"]
    best = yaml.safe_load((a / "best.yaml").read_text())
    assert best["protocol.cadic.k0"] == float(pick["k0"])
    run = tmp_path / "run"
    assert main(["run", str(scenario), *FRAMES, "--set-file", str(a / "best.yaml"), "--episodes", "3", "--seed", "9",
                 "--protocols", "cadic", "--workers", "1", "--quiet", "--no-figures",
                 "--out", str(run)]) == 0  # fmt: skip
    cost = np.array(pq.read_table(run / "plants.parquet").column("cost").to_pylist())
    assert cost.mean() == pytest.approx(float(pick["validated_objective_mean"]), rel=1e-12)
    assert cost.max() == pytest.approx(float(pick["validated_objective_max"]), rel=1e-12)
    # the same command elsewhere gives the same pick; a re-run resumes from the cache
    assert _tune(scenario, b, *args) == 0
    assert (a / "validation.csv").read_text() == (b / "validation.csv").read_text()
    capsys.readouterr()
    assert _tune(scenario, b, *args, "--validate-top", "1") == 0
    assert len(_rows(b / "validation.csv")) == 1


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--validate", "0"], "--validate"),
        (["--objectives", "mean,median"], "--objectives"),
        (["--objectives", "mean,mean"], "--objectives"),
        (["--objectives", "mean", "--objective", "log"], "--objectives and --objective"),
        (["--validate", "2", "--validate-seed", "5"], "--validate-seed"),
        (["--validate-top", "2"], "--validate-top"),
    ],
)
def test_bad_tuning_options_are_one_line_and_exit_2(scenario, tmp_path, capsys, extra, words):
    try:
        code = _tune(scenario, tmp_path / "o", "--trials", "4", *extra)
    except SystemExit as exc:  # argparse
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_a_study_with_several_devices_tunes_on_every_plant_and_matches_netsim_run(tmp_path, capsys, scheduling):
    """M = 2 pairs per subnetwork: the objectives are over the N M plants, and the chosen trial's are
    those of netsim run with its parameters; the lane engine equals one network per trial."""
    p = tmp_path / "m2.yaml"
    p.write_text(
        TINY.replace("{n_subnets: 6}", "{n_subnets: 6, devices_per_subnet: 2}")
        + f"radio: {{device_scheduling: {scheduling}}}\n"
    )
    out = tmp_path / "tune"
    assert _tune(p, out, "--trials", "6", "--workers", "1") == 0
    rows = _rows(out / "trials.csv")
    best = yaml.safe_load((out / "best.yaml").read_text())
    chosen = next(r for r in rows if float(r["k0"]) == best["protocol.cadic.k0"])
    cost = _run_costs(p, out / "best.yaml", tmp_path / "run-best")
    assert cost.size == 4 * 6 * 2
    assert cost.mean() == pytest.approx(float(chosen["objective_mean"]), rel=1e-12)
    assert cost.max() == pytest.approx(float(chosen["objective_max"]), rel=1e-12)
    data = config.load(p, {"frames": 40}).model_dump(mode="json")
    params = [
        {"k0": 0.49, "k1": 16.0, "thresholds": [100.0, 186.0]},
        {"k0": 0.0, "k1": 50.0, "thresholds": [60.0, 70.0]},
    ]
    _, c_lanes, f_lanes = tune.evaluate_chunk(data, "cadic", [0, 1], params, "lanes")
    _, c_var, f_var = tune.evaluate_chunk(data, "cadic", [0, 1], params, "variants")
    assert c_lanes.shape == (2, 2, 12)
    np.testing.assert_array_equal(c_lanes, c_var)
    np.testing.assert_array_equal(f_lanes, f_var)
