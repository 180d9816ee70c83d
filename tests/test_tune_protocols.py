"""netsim tune --protocol NAME for any protocol whose Params declare a search space (issue #22 item 2):
the declared spaces, trials grouped by the fields that cannot vary per lane, and best.yaml reproducing
the validated numbers with netsim run."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import optuna
import pyarrow.parquet as pq
import pytest
import yaml

from netsim.cli import main
from netsim.scenario import config
from netsim.studies import tune
from netsim.studies.tune.space import params_from, per_lane_fields, protocol_space, suggest, trial_values

TINY = """\
name: tiny
seed: 5
episodes: 64
frames: 60
deployment: {n_subnets: 5}
"""


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY)
    return p


def _rows(path: Path) -> list[dict]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_declared_spaces_and_what_varies_per_lane():
    sc = config.build({})
    expect = {
        "cadic": (["k0", "k1", "z1", "z2"], ("k0", "k1", "thresholds")),
        "cadic_m": (["k0", "k1", "z1", "z2"], ("k0", "k1", "thresholds")),
        "sisa": (["period_frames", "sweeps", "ratio"], ()),
        "sisa_pc": (["period_frames", "sweeps", "ratio"], ()),
        "seq_greedy": (["period_frames"], ()),
    }
    for name, (dims, lane) in expect.items():
        space = protocol_space(name, sc)
        assert [d.name for d in space] == dims, name
        assert per_lane_fields(name, space) == lane, name
    for name in ("fp", "random", "ideal", "wmmse"):
        assert protocol_space(name, sc) == ()


def test_generic_sampling_is_cadics_and_respects_every_space():
    """On CADIC's space the generic define-by-run sampler asks exactly what suggest_params asks (same
    names, bounds and order, so the same trials); on SISA's it stays within the declared bounds."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sc = config.build({})
    space = protocol_space("cadic", sc)
    a = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=3, n_startup_trials=4))
    b = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=3, n_startup_trials=4))
    for i in range(12):
        ta, tb = a.ask(), b.ask()
        pa, pb = tune.suggest_params(ta, 2), suggest(tb, space)
        assert pa == pb
        assert trial_values(pb, space) == tb.params and params_from(tb.params, space) == pb
        a.tell(ta, pa["k0"] + i), b.tell(tb, pb["k0"] + i)
    sisa = protocol_space("sisa", sc)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=1, n_startup_trials=5))
    for _ in range(20):
        t = study.ask()
        p = suggest(t, sisa)
        assert 1 <= p["period_frames"] <= 40 and 1 <= p["sweeps"] <= 20 and p["ratio"] in ("victim", "transmitter")
        assert isinstance(p["period_frames"], int)
        study.tell(t, p["period_frames"] / p["sweeps"])


def test_fixed_fields_group_trials_and_equal_one_network_per_trial(scenario):
    """SISA's period cannot vary per lane: each distinct trial is a network over the chunk's one world,
    a repeated trial is run once; the numbers are those of one network per trial and of netsim run."""
    data = config.load(scenario).model_dump(mode="json")
    params = [
        {"period_frames": 5, "sweeps": 10, "ratio": "victim"},
        {"period_frames": 1, "sweeps": 3, "ratio": "transmitter"},
        {"period_frames": 5, "sweeps": 10, "ratio": "victim"},
    ]
    _, c, f = tune.evaluate_chunk(data, "sisa", [0, 1], params, "lanes")
    _, cv, fv = tune.evaluate_chunk(data, "sisa", [0, 1], params, "variants")
    assert c.shape == (3, 2, 5)
    np.testing.assert_array_equal(c, cv)
    np.testing.assert_array_equal(f, fv)
    np.testing.assert_array_equal(c[0], c[2])
    assert not np.array_equal(c[0], c[1])  # the parameters matter
    from netsim.engine.simulation import Simulation

    sc1 = config.build(config.apply_overrides(data, {"protocol.sisa.period_frames": 1, "protocol.sisa.sweeps": 3,
                                                     "protocol.sisa.ratio": "transmitter"}))  # fmt: skip
    (res,) = Simulation(sc1, [0, 1], protocols=["sisa"]).run()
    np.testing.assert_array_equal(res.cost, c[1])


CADIC_KEYS = ("k0", "k1", "thresholds")


@pytest.mark.parametrize(
    "protocol, keys",
    [
        ("sisa", {"protocol.sisa.period_frames", "protocol.sisa.sweeps", "protocol.sisa.ratio"}),
        ("seq_greedy", {"protocol.seq_greedy.period_frames"}),
        ("cadic_dchi", {f"protocol.cadic_dchi.{k}" for k in CADIC_KEYS}),
        ("pair_guard", {f"protocol.pair_guard.{k}" for k in (*CADIC_KEYS, "guard_dbm", "leave_probability")}),
    ],
)
def test_a_tuned_protocols_best_yaml_reproduces_its_validation_numbers(scenario, tmp_path, capsys, protocol, keys):
    out = tmp_path / "tune"
    argv = ["tune", str(scenario), "--protocol", protocol, "--trials", "6", "--startup", "4", "--trial-batch", "3"]
    argv += ["--episodes", "2", "--workers", "1", "--quiet", "--out", str(out), "--objectives", "failed,mean"]
    argv += ["--validate", "2", "--validate-seed", "9"]
    assert main(argv) == 0
    assert "validated pick: trial" in capsys.readouterr().out
    best = yaml.safe_load((out / "best.yaml").read_text())
    assert set(best) == keys
    (pick,) = [r for r in _rows(out / "validation.csv") if r["validated_chosen"] == "True"]
    run = tmp_path / "run"
    assert main(["run", str(scenario), "--set-file", str(out / "best.yaml"), "--episodes", "2", "--seed", "9",
                 "--protocols", protocol, "--workers", "1", "--quiet", "--no-figures",
                 "--out", str(run)]) == 0  # fmt: skip
    t = pq.read_table(run / "plants.parquet")
    cost = np.array(t.column("cost").to_pylist())
    failed = np.array(t.column("failed").to_pylist())
    assert cost.mean() == pytest.approx(float(pick["validated_objective_mean"]), rel=1e-12)
    assert failed.mean() == float(pick["validated_objective_failed"])
    # and a training trial's objectives are netsim run's on the training episodes (seed 5)
    row = _rows(out / "trials.csv")[-1]
    space = protocol_space(protocol, config.load(scenario))
    p = params_from({d.name: row[d.name] for d in space}, space)
    pfile = tmp_path / "trial.yaml"
    pfile.write_text(yaml.safe_dump(tune.overrides(protocol, p)))
    run2 = tmp_path / "run2"
    assert main(["run", str(scenario), "--set-file", str(pfile), "--episodes", "2", "--protocols", protocol,
                 "--workers", "1", "--quiet", "--no-figures", "--out", str(run2)]) == 0  # fmt: skip
    cost = np.array(pq.read_table(run2 / "plants.parquet").column("cost").to_pylist())
    assert cost.mean() == pytest.approx(float(row["objective_mean"]), rel=1e-12)


def test_a_protocol_without_a_space_is_refused_in_one_line(scenario, tmp_path, capsys):
    assert main(["tune", str(scenario), "--protocol", "fp", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--protocol fp: nothing to tune" in err[0]
    assert not (tmp_path / "o").exists()


def test_a_study_made_before_a_protocol_was_registered_still_resumes():
    """Another protocol's section cannot move the tuned protocol's objectives: a study whose stored setup
    lacks the sections registered since is the same study; a change in the tuned section is not."""
    from netsim.studies.tune.storage import relevant_setup, setup_fingerprint

    new = setup_fingerprint(config.build({}), 20, "cadic", "raw")
    proto = new["scenario"]["protocol"]
    old = {**new, "scenario": {**new["scenario"], "protocol": {k: v for k, v in proto.items() if k != "pair_guard"}}}
    assert old != new and relevant_setup(old) == relevant_setup(new)
    other = {**proto, "cadic": {**proto["cadic"], "chi": "received"}}
    assert relevant_setup({**new, "scenario": {**new["scenario"], "protocol": other}}) != relevant_setup(new)
    assert "k0" not in proto["cadic"] and "guard_dbm" in proto["pair_guard"]


def test_a_study_made_before_a_key_was_added_still_resumes():
    """A scenario key added since a study was made takes its default when the stored setup is read, so
    the study is the same one; a stored value other than the default is another study."""
    from netsim.studies.tune.storage import relevant_setup, setup_fingerprint

    new = setup_fingerprint(config.build({}), 20, "sisa", "failed,mean,max")
    control = {k: v for k, v in new["scenario"]["control"].items() if k not in ("trigger", "trigger_threshold")}
    old = {**new, "scenario": {**new["scenario"], "control": control}}
    assert old != new and relevant_setup(old) == relevant_setup(new)
    moved = {**new, "scenario": {**new["scenario"], "control": {**control, "trigger": "event"}}}
    assert relevant_setup(moved) != relevant_setup(new)


def test_the_setup_fingerprint_is_the_one_stored_studies_hold():
    """Derived from the study roles, the fingerprint equals what studies made before stored (the scenario
    without name, episodes, batch, protocols, trace and the tuned fields), so they resume."""
    from netsim.studies.tune.storage import setup_fingerprint

    sc = config.build({"name": "x", "episodes": 3, "batch": 2, "protocols": ["sisa"], "trace": {"lanes": [1]}})
    data = sc.model_dump(mode="json")
    for key in ("name", "episodes", "batch", "protocols", "trace"):
        data.pop(key)
    for key in ("k0", "k1", "thresholds"):
        data["protocol"]["cadic"].pop(key)
    assert setup_fingerprint(sc, 20, "cadic", "raw") == {
        "scenario": data,
        "episodes": 20,
        "protocol": "cadic",
        "objective": "raw",
    }


def test_pareto_trials_of_equal_parameters_are_validated_once(scenario, tmp_path, capsys, monkeypatch):
    """A small search space repeats parameters across Pareto trials: each distinct set is re-run once on
    the validation episodes, and every trial of the set gets its numbers."""
    from netsim.studies.tune import command

    ranked = command._ranked_pareto
    monkeypatch.setattr(command, "_ranked_pareto", lambda rows, cols: [r for r in ranked(rows, cols) for _ in (0, 1)])
    asked: list[str] = []
    call = command.Evaluator.__call__

    def counted(self, params):
        asked.extend(json.dumps(p, sort_keys=True) for p in params)
        return call(self, params)

    monkeypatch.setattr(command.Evaluator, "__call__", counted)
    out = tmp_path / "tune"
    argv = ["tune", str(scenario), "--protocol", "seq_greedy", "--trials", "4", "--startup", "4", "--episodes", "2"]
    argv += ["--workers", "1", "--quiet", "--out", str(out), "--objectives", "failed,mean", "--validate", "2"]
    assert main(argv) == 0
    validated = _rows(out / "validation.csv")
    validation_asks = asked[4:]  # the first 4 asks are the 4 training trials
    assert len(validation_asks) == len(set(validation_asks)) >= 1
    assert len(validated) == 2 * len(set(validation_asks))
