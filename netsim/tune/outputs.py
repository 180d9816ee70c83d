"""The files of a tuning directory: trials.csv, pareto.csv, pareto.png, best.yaml and tune.json,
rewritten (atomically) from the study after every invocation."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from analysis.tables import csv_rows
from netsim import files
from netsim.tune.lanes import STAT_KEYS
from netsim.tune.pareto import choose, pareto_mask
from netsim.tune.space import overrides_of, params_of
from netsim.tune.storage import _one_line


def trial_rows(trials, n_thresholds: int) -> list[dict]:
    rows = []
    for t in trials:
        p = params_of(t, n_thresholds)
        row = {"number": t.number, "k0": p["k0"], "k1": p["k1"]}
        row.update({f"z{i + 1}": z for i, z in enumerate(p["thresholds"])})
        row["objective_mean"], row["objective_max"] = (float(v) for v in t.values)
        row.update({k: t.user_attrs.get(k) for k in STAT_KEYS})
        rows.append(row)
    return rows


def draw_pareto(
    path: Path,
    numbers: np.ndarray,
    f: np.ndarray,
    mask: np.ndarray,
    chosen: int,
    objective: str,
    study: str,
    log: Callable[[str], None],
) -> None:
    """pareto.png: the trials ``numbers`` (T,) with objectives ``f`` (T, 2) (mean, max; log10 costs
    when ``objective`` is "log"), the Pareto ``mask`` (T,) and the ``chosen`` trial number (hollow
    star). A failure is a one-line warning through ``log``: a plot must not lose the tables."""
    try:
        from analysis.plots import plot_pareto

        # indexed by trial number (NaN for unfinished ones), so the legend names the trial
        xm, xM = np.full((2, numbers.max() + 1), np.nan)
        xm[numbers], xM[numbers] = f[:, 0], f[:, 1]
        pm = np.zeros(numbers.max() + 1, bool)
        pm[numbers] = mask
        if objective == "log":  # plot costs: 10**mean log10 is the geometric mean
            xm, xM = 10.0**xm, 10.0**xM
        title = f"{study}: {len(numbers)} trials, objective {objective}" + (
            " (x: geometric mean cost)" if objective == "log" else ""
        )
        with files.atomic_path(path) as tmp:  # plots.save writes PNG whatever the suffix
            plot_pareto(xm, xM, pm, chosen, tmp, title=title, log=True if objective == "log" else None)
    except Exception as exc:
        log(f"warning: {path.name} not written ({_one_line(exc)})")


def redraw_pareto(directory: Path, log: Callable[[str], None] = print) -> Path:
    """Redraw ``directory/pareto.png`` from the tuning directory's trials.csv and best.yaml (its
    header names the study, the objective and the chosen trial), e.g. for a published study."""
    import csv
    import re

    rows = list(csv.DictReader((directory / "trials.csv").open(encoding="utf-8")))
    head = (directory / "best.yaml").read_text(encoding="utf-8")
    study = re.search(r"# netsim tune: study (\S+)", head)
    chosen = re.search(r"# chosen trial (\d+)", head)
    if study is None or chosen is None:
        raise ValueError(f"{directory / 'best.yaml'}: no netsim tune header")
    objective = "log" if "objectives: mean and max log10 cost" in head else "raw"
    numbers = np.array([int(r["number"]) for r in rows])
    f = np.array([[float(r["objective_mean"]), float(r["objective_max"])] for r in rows])
    mask = np.array([r["pareto"] == "True" for r in rows])
    draw_pareto(directory / "pareto.png", numbers, f, mask, int(chosen.group(1)), objective, study.group(1), log)
    return directory / "pareto.png"


def write_outputs(
    out: Path, study, sc, n_thresholds: int, objective: str, protocol: str, meta: dict, log: Callable[[str], None]
) -> dict | None:
    """trials.csv, pareto.csv, pareto.png, best.yaml, tune.json. Returns the chosen row (or None)."""
    import yaml
    from optuna.trial import TrialState

    trials = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number)
    meta = {**meta, "complete_trials": len(trials)}
    if not trials:
        files.atomic_write(out / "tune.json", json.dumps(meta, indent=2))
        log("no finished trial yet: nothing to choose")
        return None
    rows = trial_rows(trials, n_thresholds)
    f = np.array([[r["objective_mean"], r["objective_max"]] for r in rows])
    mask = pareto_mask(f)
    ci, rule = choose(f, mask)
    for r, m in zip(rows, mask):
        r["pareto"] = bool(m)
    columns = list(rows[0].keys())
    files.atomic_write(out / "trials.csv", csv_rows(rows, columns))
    pareto_rows = sorted((r for r in rows if r["pareto"]), key=lambda r: (r["objective_mean"], r["number"]))
    files.atomic_write(out / "pareto.csv", csv_rows(pareto_rows, columns))

    chosen = rows[ci]
    params = params_of(trials[ci], n_thresholds)
    kind = "log10 cost" if objective == "log" else "cost"
    head = [
        f"# netsim tune: study {meta['study']} ({meta['storage']}), {len(rows)} finished trials,",
        f"# protocol {protocol}, {meta['episodes']} episodes of seed {sc.seed}, objectives: mean and max {kind}",
        f"# chosen trial {chosen['number']}: rule: {rule}",
        f"# trial {chosen['number']}: mean cost {chosen['mean_cost']:.6g}, max cost {chosen['max_cost']:.6g}, "
        f"mean log10 cost {chosen['mean_log10_cost']:.6g}, max log10 cost {chosen['max_log10_cost']:.6g}",
        f"# use: netsim run SCENARIO.yaml --set-file {out / 'best.yaml'}",
    ]
    body = yaml.safe_dump(overrides_of(params), sort_keys=False, default_flow_style=None)
    files.atomic_write(out / "best.yaml", "\n".join(head) + "\n" + body)

    numbers = np.array([r["number"] for r in rows])
    draw_pareto(out / "pareto.png", numbers, f, mask, int(chosen["number"]), objective, meta["study"], log)

    meta["chosen"] = {
        "trial": chosen["number"],
        "rule": rule,
        "params": params,
        **{k: chosen[k] for k in ("objective_mean", "objective_max", *STAT_KEYS)},
    }
    meta["pareto_trials"] = int(mask.sum())
    files.atomic_write(out / "tune.json", json.dumps(meta, indent=2))
    chosen["rule"] = rule
    chosen["pareto_rows"] = pareto_rows
    return chosen
