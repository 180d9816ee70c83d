"""The files of a tuning directory: trials.csv, pareto.csv, pareto.png, best.yaml and tune.json,
rewritten (atomically) from the study after every invocation."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from analysis.tables import csv_rows
from netsim import files
from netsim.tune.lanes import STAT_KEYS
from netsim.tune.pareto import choose, pareto_mask
from netsim.tune.space import overrides_of, params_of
from netsim.tune.storage import _one_line


def objective_columns(objectives: Sequence[str]) -> list[str]:
    """The trials.csv columns of the objectives: ``objective_<name>``."""
    return [f"objective_{name}" for name in objectives]


def trial_rows(trials, n_thresholds: int, objectives: Sequence[str]) -> list[dict]:
    rows = []
    for t in trials:
        p = params_of(t, n_thresholds)
        row = {"number": t.number, "k0": p["k0"], "k1": p["k1"]}
        row.update({f"z{i + 1}": z for i, z in enumerate(p["thresholds"])})
        row.update({c: float(v) for c, v in zip(objective_columns(objectives), t.values)})
        row.update({k: t.user_attrs.get(k) for k in STAT_KEYS})
        rows.append(row)
    return rows


def best_yaml(params: dict, head: Sequence[str]) -> str:
    """best.yaml's text: comment lines ``head`` and the flat dotted keys of ``params``."""
    import yaml

    body = yaml.safe_dump(overrides_of(params), sort_keys=False, default_flow_style=None)
    return "\n".join(head) + "\n" + body


def write_outputs(
    out: Path,
    study,
    sc,
    n_thresholds: int,
    objectives: Sequence[str],
    protocol: str,
    meta: dict,
    log: Callable[[str], None],
) -> dict | None:
    """trials.csv, pareto.csv, pareto.png, best.yaml, tune.json. Returns the chosen row (or None), with
    ``rule``, ``pareto_rows`` and ``score`` (each Pareto row's normalised sum, by trial number)."""
    from optuna.trial import TrialState

    trials = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number)
    meta = {**meta, "complete_trials": len(trials)}
    if not trials:
        files.atomic_write(out / "tune.json", json.dumps(meta, indent=2))
        log("no finished trial yet: nothing to choose")
        return None
    rows = trial_rows(trials, n_thresholds, objectives)
    cols = objective_columns(objectives)
    f = np.array([[r[c] for c in cols] for r in rows])
    mask = pareto_mask(f)
    ci, rule = choose(f, mask)
    for r, m in zip(rows, mask):
        r["pareto"] = bool(m)
    columns = list(rows[0].keys())
    files.atomic_write(out / "trials.csv", csv_rows(rows, columns))
    pareto_rows = sorted((r for r in rows if r["pareto"]), key=lambda r: (r[cols[0]], r["number"]))
    files.atomic_write(out / "pareto.csv", csv_rows(pareto_rows, columns))

    chosen = rows[ci]
    params = params_of(trials[ci], n_thresholds)
    head = [
        f"# netsim tune: study {meta['study']} ({meta['storage']}), {len(rows)} finished trials,",
        f"# protocol {protocol}, {meta['episodes']} episodes of seed {sc.seed}, objectives: {', '.join(objectives)}",
        f"# chosen trial {chosen['number']}: rule: {rule}",
        f"# trial {chosen['number']}: mean cost {chosen['mean_cost']:.6g}, max cost {chosen['max_cost']:.6g}, "
        f"mean log10 cost {chosen['mean_log10_cost']:.6g}, max log10 cost {chosen['max_log10_cost']:.6g}",
        f"# use: netsim run SCENARIO.yaml --set-file {out / 'best.yaml'}",
    ]
    files.atomic_write(out / "best.yaml", best_yaml(params, head))

    try:
        from analysis.plots import plot_pareto

        # indexed by trial number (NaN for unfinished ones), so the legend names the trial; the plot shows
        # the mean and max cost over the trials' episodes whatever the objectives
        numbers = np.array([r["number"] for r in rows])
        xm, xM = np.full((2, numbers.max() + 1), np.nan)
        xm[numbers] = [r["mean_cost"] for r in rows]
        xM[numbers] = [r["max_cost"] for r in rows]
        pm = np.zeros(numbers.max() + 1, bool)
        pm[numbers] = mask
        log_scale = objectives == ("log_mean", "log_max")
        if log_scale:  # plot costs: 10**mean log10 is the geometric mean
            xm[numbers] = 10.0 ** f[:, 0]
        title = f"{meta['study']}: {len(rows)} trials, objectives {', '.join(objectives)}" + (
            " (x: geometric mean cost)" if log_scale else ""
        )
        with files.atomic_path(out / "pareto.png") as tmp:  # plots.save writes PNG whatever the suffix
            plot_pareto(xm, xM, pm, int(chosen["number"]), tmp, title=title, log=True if log_scale else None)
    except Exception as exc:  # a plot must not lose the tables
        log(f"warning: pareto.png not written ({_one_line(exc)})")

    meta["chosen"] = {
        "trial": chosen["number"],
        "rule": rule,
        "params": params,
        **{k: chosen[k] for k in (*cols, *STAT_KEYS)},
    }
    meta["pareto_trials"] = int(mask.sum())
    files.atomic_write(out / "tune.json", json.dumps(meta, indent=2))
    chosen["rule"] = rule
    chosen["pareto_rows"] = pareto_rows
    return chosen


VALIDATION_COLUMNS = ("validated_pareto", "validated_chosen")


def write_validation(
    out: Path,
    rows: Sequence[dict],
    validated: Sequence[dict],
    objectives: Sequence[str],
    chosen_train: dict,
    meta: dict,
    validation: dict,
) -> dict:
    """validation.csv, best.yaml (the pick on the validated objectives), best_train.yaml (the pick on the
    training episodes) and tune.json's ``validation``. ``rows``: the candidates' trials.csv rows;
    ``validated``: their statistics on the validation episodes (same order); ``validation``: its
    settings (episodes, seed, candidates). Returns the validated pick's row."""
    cols = objective_columns(objectives)
    table = []
    for r, v in zip(rows, validated):
        row = {k: r[k] for k in r if k in ("number", "k0", "k1") or k.startswith("z")}
        row.update({f"train_{c}": r[c] for c in cols})
        row.update({f"validated_{c}": v[c] for c in cols})
        row.update({f"validated_{k}": v[k] for k in STAT_KEYS})
        table.append(row)
    f = np.array([[row[f"validated_{c}"] for c in cols] for row in table])
    mask = pareto_mask(f)
    k, rule = choose(f, mask)
    for i, row in enumerate(table):
        row["validated_pareto"], row["validated_chosen"] = bool(mask[i]), i == k
    files.atomic_write(out / "validation.csv", csv_rows(table, list(table[0])))
    pick = table[k]
    params, train_params = _params_of_row(pick), _params_of_row(chosen_train)
    seed, E = validation["seed"], validation["episodes"]
    use = "# use: netsim run SCENARIO.yaml --set-file {}"
    files.atomic_write(
        out / "best_train.yaml",
        best_yaml(
            train_params,
            [
                f"# netsim tune: study {meta['study']}: the pick on the {meta['episodes']} training episodes",
                f"# chosen trial {chosen_train['number']}: rule: {chosen_train['rule']}",
                use.format(out / "best_train.yaml"),
            ],
        ),
    )
    files.atomic_write(
        out / "best.yaml",
        best_yaml(
            params,
            [
                f"# netsim tune: study {meta['study']}: the pick on the validated objectives ({', '.join(objectives)})",
                f"# of {len(table)} Pareto trials re-run on {E} episodes of seed {seed} (validation.csv)",
                f"# chosen trial {pick['number']}: rule: {rule}",
                f"# the pick on the training episodes alone (trial {chosen_train['number']}) is in best_train.yaml",
                use.format(out / "best.yaml"),
            ],
        ),
    )
    info = json.loads((out / "tune.json").read_text())  # as write_outputs wrote it
    info["validation"] = {**validation, "chosen": {"trial": pick["number"], "rule": rule, "params": params}}
    files.atomic_write(out / "tune.json", json.dumps(info, indent=2))
    return {**pick, "rule": rule, "rows": table}


def _params_of_row(row: dict) -> dict:
    """CADIC's parameters of a trials.csv or validation.csv row (k0, k1, z1, z2, ...)."""
    z = sorted((k for k in row if k[:1] == "z" and k[1:].isdigit()), key=lambda k: int(k[1:]))
    return {"k0": row["k0"], "k1": row["k1"], "thresholds": [row[k] for k in z]}
