"""The files of a tuning directory: trials.csv, pareto.csv, pareto.png, best.yaml and tune.json,
rewritten (atomically) from the study after every invocation."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from netsim.analysis.tables import csv_rows
from netsim.core import files
from netsim.studies.tune.objectives import STAT_KEYS
from netsim.studies.tune.pareto import choose, pareto_mask
from netsim.studies.tune.space import overrides, params_from, trial_values
from netsim.studies.tune.storage import one_line


def objective_columns(objectives: Sequence[str]) -> list[str]:
    """The trials.csv columns of the objectives: ``objective_<name>``."""
    return [f"objective_{name}" for name in objectives]


def trial_rows(trials, dims: tuple, objectives: Sequence[str]) -> list[dict]:
    """trials.csv rows: the number, each dimension's value (by name), the objectives, the statistics."""
    rows = []
    for t in trials:
        row = {"number": t.number, **trial_values(params_from(t.params, dims), dims)}
        row.update({c: float(v) for c, v in zip(objective_columns(objectives), t.values)})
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
        from netsim.analysis.figures.plots import plot_pareto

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
        log(f"warning: {path.name} not written ({one_line(exc)})")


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
    log_pair = ("objectives: mean and max log10 cost" in head) or ("objectives: log_mean, log_max" in head)
    objective = "log" if log_pair else "raw"
    keys = ("mean_log10_cost", "max_log10_cost") if log_pair else ("mean_cost", "max_cost")
    numbers = np.array([int(r["number"]) for r in rows])
    f = np.array([[float(r[k]) for k in keys] for r in rows])
    mask = np.array([r["pareto"] == "True" for r in rows])
    draw_pareto(directory / "pareto.png", numbers, f, mask, int(chosen.group(1)), objective, study.group(1), log)
    return directory / "pareto.png"


def best_yaml(params: dict, head: Sequence[str], section: str = "cadic") -> str:
    """best.yaml's text: comment lines ``head`` and the flat dotted keys of ``params`` in
    ``protocol.<section>``."""
    import yaml

    body = yaml.safe_dump(overrides(section, params), sort_keys=False, default_flow_style=None)
    return "\n".join(head) + "\n" + body


def write_outputs(
    out: Path,
    study,
    sc,
    dims: tuple,
    objectives: Sequence[str],
    protocol: str,
    meta: dict,
    log: Callable[[str], None],
) -> dict | None:
    """trials.csv, pareto.csv, pareto.png, best.yaml, tune.json for the study of ``protocol`` over the
    search space ``dims``. Returns the chosen row (or None), with ``rule``, ``pareto_rows`` and
    ``score`` (each Pareto row's normalised sum, by trial number)."""
    from optuna.trial import TrialState

    from netsim.protocols import PROTOCOLS

    section = PROTOCOLS.get(protocol).section

    trials = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number)
    meta = {**meta, "complete_trials": len(trials)}
    if not trials:
        files.atomic_write(out / "tune.json", json.dumps(meta, indent=2))
        log("no finished trial yet: nothing to choose")
        return None
    rows = trial_rows(trials, dims, objectives)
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
    params = params_from(trials[ci].params, dims)
    head = [
        f"# netsim tune: study {meta['study']} ({meta['storage']}), {len(rows)} finished trials,",
        f"# protocol {protocol}, {meta['episodes']} episodes of seed {sc.seed}, objectives: {', '.join(objectives)}",
        f"# chosen trial {chosen['number']}: rule: {rule}",
        f"# trial {chosen['number']}: mean cost {chosen['mean_cost']:.6g}, max cost {chosen['max_cost']:.6g}, "
        f"mean log10 cost {chosen['mean_log10_cost']:.6g}, max log10 cost {chosen['max_log10_cost']:.6g}",
        f"# use: netsim run SCENARIO.yaml --set-file {out / 'best.yaml'}",
    ]
    files.atomic_write(out / "best.yaml", best_yaml(params, head, section))

    numbers = np.array([r["number"] for r in rows])
    log_scale = tuple(objectives) == ("log_mean", "log_max")
    # drawn on the mean and max cost (log10 for the log pair) whatever the objectives; the mask is theirs
    keys = ("mean_log10_cost", "max_log10_cost") if log_scale else ("mean_cost", "max_cost")
    shown = np.array([[r[k] for k in keys] for r in rows], float)
    label = "log" if log_scale else ",".join(objectives)
    draw_pareto(out / "pareto.png", numbers, shown, mask, int(chosen["number"]), label, meta["study"], log)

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
    dims: tuple | None = None,
    section: str = "cadic",
) -> dict:
    """validation.csv, best.yaml (the pick on the validated objectives), best_train.yaml (the pick on the
    training episodes) and tune.json's ``validation``. ``rows``: the candidates' trials.csv rows;
    ``validated``: their statistics on the validation episodes (same order); ``validation``: its
    settings (episodes, seed, candidates); ``dims``: the search space (None: CADIC's, from the z columns),
    its keys in ``protocol.<section>``. Returns the validated pick's row."""
    names = {"number", *(d.name for d in dims)} if dims is not None else None
    cols = objective_columns(objectives)
    table = []
    for r, v in zip(rows, validated):
        row = {k: r[k] for k in r if (k in names if names else k in ("number", "k0", "k1") or k.startswith("z"))}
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
    params, train_params = params_of_row(pick, dims), params_of_row(chosen_train, dims)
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
            section,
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
            section,
        ),
    )
    info = json.loads((out / "tune.json").read_text())  # as write_outputs wrote it
    info["validation"] = {**validation, "chosen": {"trial": pick["number"], "rule": rule, "params": params}}
    files.atomic_write(out / "tune.json", json.dumps(info, indent=2))
    return {**pick, "rule": rule, "rows": table}


def params_of_row(row: dict, dims: tuple | None = None) -> dict:
    """The parameters (section field -> value) of a trials.csv or validation.csv row, for the search
    space ``dims``; None: CADIC's (k0, k1, z1, z2, ...)."""
    if dims is not None:
        return params_from(row, dims)
    z = sorted((k for k in row if k[:1] == "z" and k[1:].isdigit()), key=lambda k: int(k[1:]))
    return {"k0": row["k0"], "k1": row["k1"], "thresholds": [row[k] for k in z]}
