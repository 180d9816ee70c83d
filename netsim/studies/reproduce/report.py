"""DIR/report.md of ``netsim reproduce``: the sizes, every item's section (``section.md`` of its
directory, written by :mod:`netsim.analysis.paper`), the ablation, and the run details (steps and wall
time, scenarios and seeds of every run and tuning directory, package versions, the commands)."""

from __future__ import annotations

import json
import platform
import shlex
import subprocess
from pathlib import Path

from netsim.core import files
from netsim.studies.reproduce.plan import Reproduction
from netsim.studies.reproduce.steps import STATE_FILE, now

ITEM_DIRS = (
    "item1-interarrival",
    "item2-n15",
    "item3-cadic",
    "item4-density",
    "item5-sensitivity",
    "item6-execution-cost",
    "item7-usage",
)

ESTIMATORS_DIR = "estimators"
ESTIMATORS_TITLE = "Summary: the plant-cost estimate apart from the physics (issue #14)"


def _versions() -> dict:
    from netsim.studies.runner import versions

    out = {**versions(), "platform": platform.platform()}
    try:
        repo = Path(__file__).resolve().parents[3]
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        if commit:
            out["netsim git commit"] = commit + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def _scenario_rows(out: Path) -> list[dict]:
    """One row per run and tuning directory under ``out``: what was simulated."""
    from netsim.core import results  # pyarrow: not at import (netsim --help stays light)

    rows = []
    for run_json in sorted(out.rglob(results.RUN_JSON)):
        d = run_json.parent
        if (out / "ablation") in d.parents:
            continue
        info = results.read_info(d)
        sc = results.read_scenario(d)
        ctrl, cadic = sc.get("control", {}), sc.get("protocol", {}).get("cadic", {})
        settings = f"periods {ctrl.get('sample_periods_frames')}, P(plant 1) {ctrl.get('plant1_probability')}"
        if any(p.startswith("cadic") for p in info["protocols"]):
            settings += f"; CADIC k0 {cadic.get('k0'):.3g}, k1 {cadic.get('k1'):.3g}, z " + ", ".join(
                f"{z:.3g}" for z in cadic.get("thresholds", [])
            )
        rows.append(
            {
                "directory": d.relative_to(out).as_posix(),
                "kind": "run",
                "scenario": info["scenario"],
                "seed": info["seed"],
                "episodes": info["episodes"],
                "frames": info["frames"],
                "N": info["n_subnets"],
                "protocols": ", ".join(info["protocols"]),
                "settings": settings,
                "seconds": info.get("seconds_last_invocation"),
            }
        )
    for tune_json in sorted(out.rglob("tune.json")):
        info = json.loads(tune_json.read_text())
        d = tune_json.parent
        rows.append(
            {
                "directory": d.relative_to(out).as_posix(),
                "kind": "tune",
                "scenario": info["scenario_name"],
                "seed": info["seed"],
                "episodes": f"{info['episodes']} per trial, {info['trials_target']} trials "
                f"({info['sampler']['n_startup_trials']} start-up, "
                f"{info['sampler']['n_ei_candidates']} candidates)",
                "frames": info["frames"],
                "N": info["n_subnets"],
                "protocols": info["protocol"],
                "seconds": info.get("seconds_last_invocation"),
            }
        )
    return rows


def write_report(repro: Reproduction, statuses: list[dict], argv: list[str], wall: float) -> Path:
    from netsim.analysis import paper, tables
    from netsim.analysis.paper.common import _fig

    out, s = repro.out, repro.sizes
    state = json.loads((out / STATE_FILE).read_text())
    lines = [
        f"# netsim reproduction of the paper's Main Results ({s.name})",
        "",
        f"Command: `{shlex.join(['netsim'] + argv)}`  ",
        f"Report written {now()}; started "
        f"{state.get('started')}, {state.get('invocations', 1)} invocation(s); this invocation "
        f"{wall:.1f} s; steps in total {sum(st['seconds'] for st in statuses):.1f} s.",
        "",
        "Paper: *Goal-Oriented Interference Coordination in 6G In-Factory Subnetworks*, "
        'sections "Simulation Settings" and "Main Results And Discussion". Every number below was '
        "simulated for this report; the paper's own numbers appear only in columns or lines marked "
        '"paper".',
        "",
        "Contents: "
        + f"[summary](#{_anchor(ESTIMATORS_TITLE)}), "
        + ", ".join(f"[item {i}](#{_anchor(t)})" for i, t in enumerate(_ITEM_TITLES, 1))
        + ", [ablation](#ablation), [run details](#run-details).",
        "",
    ]
    # sizes
    size_rows = [
        {"what": "N = 15, both profiles (item 2; N = 15 of items 4, 6, 7)", "value": f"{s.n15_episodes} episodes"},
        {"what": "N = 10 and 20, both profiles (items 4, 6, 7)", "value": f"{s.density_episodes} episodes"},
        {"what": "train x execution cell (item 5)", "value": f"{s.sensitivity_episodes} episodes"},
        {"what": "inter-arrival point (item 1)", "value": f"{s.interarrival_episodes} episodes x 15 plants"},
        {
            "what": "tuning (items 2, 5)",
            "value": f"{s.tune_trials} trials, {s.tune_startup} start-up, "
            f"{s.tune_candidates} candidates, {s.tune_episodes} episodes",
        },
        {"what": "ablation", "value": f"{s.ablation_episodes} episodes"},
        {
            "what": "frames per episode",
            "value": (
                f"{s.frames} (reduced from 1000: the finite-horizon cost is the mean over {s.frames} ms)"
                if s.frames
                else "1000 (the paper's)"
            )
            + f"; item 3 trace {s.trace_frames}; ablation "
            + (f"{s.ablation_frames} (reduced)" if s.ablation_frames else "1000"),
        },
        {"what": "bootstrap resamples", "value": str(s.resamples)},
    ]
    lines += ["## Sizes", "", tables.render(size_rows, [("what", "What"), ("value", s.name)], "markdown")]
    if s.name != "full":
        lines += [
            f"This is the scaled-down `--{s.name}` reproduction: the shapes of the results, not the "
            "paper's precision (99.9% of a few hundred plants is nearly their maximum); run `netsim "
            "reproduce --full` for the paper's sizes.",
            "",
        ]
    # the summary, then the items
    lines += [f"## {ESTIMATORS_TITLE}", ""]
    f = out / ESTIMATORS_DIR / "section.md"
    if f.exists():
        lines += [
            "CADIC at N = 15 on the authors' profile and on the paper-text physics with the paper's χ (the true "
            "cost) and with each deployable estimate of it (χ̂ `predicted`, `predicted_ack`), with the paper's "
            "parameters and re-tuned (validated picks of `tune/paper-n15*`), against SISA on the same episodes: "
            "one run per profile with the CADIC variants of `netsim/protocols/variants/cadic_variants.py` (sections in "
            "`runs/{authors,paper}-n15.variants.yaml`). Files in `estimators/` (summary.csv, failures.png, "
            "cost_ccdf_{authors,paper}.png).",
            "",
            f.read_text(),
            "",
            _fig("estimators/failures.png", "Failure fraction per cell with its 95% interval; SISA's band."),
            _fig("estimators/cost_ccdf_authors.png", "CCDF of the finite-horizon cost, authors' profile."),
            _fig("estimators/cost_ccdf_paper.png", "CCDF of the finite-horizon cost, paper-text physics."),
        ]
    else:
        lines += ["(not built)", ""]
    for d in ITEM_DIRS:
        f = out / d / "section.md"
        lines += [f.read_text() if f.exists() else f"## {d}\n\n(not built)\n", ""]
    lines += ["## Ablation", ""]
    if (out / "ablation" / "ablation.md").exists():
        lines += [
            "`netsim ablate` of the authors' profile (A) against the paper profile (B) at N = 15; "
            "files in `ablation/` (ablation.csv, ablation_ranking.csv, ablation.md).",
            "",
            paper.ablation_section(out / "ablation"),
        ]
    else:
        lines += ["(not run)", ""]
    # run details
    lines += ["## Run details", "", "### Steps and wall time", ""]
    step_rows = [
        {
            "step": st["step"],
            "title": st["title"],
            "items": st.get("items", ""),
            "seconds": st["seconds"],
            "invocations": st.get("invocations", 1),
            "status": st["status"],
            "commands": len(st.get("commands", [])),
        }
        for st in statuses
    ]
    lines += [
        tables.render(
            step_rows,
            [
                ("step", "Step (directory)"),
                ("title", "What"),
                ("items", "Items"),
                ("seconds", "Wall time (s)"),
                ("invocations", "Invocations"),
                ("status", "This invocation"),
                ("commands", "Commands"),
            ],
            "markdown",
        )
    ]
    lines += [
        "### Scenarios, seeds and episodes",
        "",
        "Scenario files: `scenarios/paper-n{10,15,20}.yaml` (the paper's text) and "
        "`scenarios/authors-n{10,15,20}.yaml` (the authors'-code profile); every episode e uses the "
        "random streams `SeedSequence(seed, spawn_key=(e, purpose))`, so all runs of one scenario "
        "seed share their worlds (paired comparisons).",
        "",
    ]
    lines += [
        tables.render(
            _scenario_rows(out),
            [
                ("directory", "Directory"),
                ("kind", "Kind"),
                ("scenario", "Scenario"),
                ("seed", "Seed"),
                ("episodes", "Episodes"),
                ("frames", "Frames"),
                ("N", "N"),
                ("protocols", "Protocols"),
                ("settings", "Settings"),
                ("seconds", "Seconds (last)"),
            ],
            "markdown",
        )
    ]
    lines += [
        "### Package versions",
        "",
        tables.render([{"package": k, "version": v} for k, v in _versions().items()], None, "markdown"),
    ]
    lines += ["### Commands", "", "<details><summary>every netsim command of the steps</summary>", "", "```"]
    for st in statuses:
        lines += [f"# {st['step']}"] + list(st.get("commands", []))
    lines += ["```", "", "</details>", ""]
    path = out / "report.md"
    files.atomic_write(path, "\n".join(lines))
    return path


_ITEM_TITLES = (
    "Item 1: plant response to the sensor inter-arrival time (perfect channel)",
    "Item 2: CCDF of the finite-horizon cost and of the BLER at N = 15",
    "Item 3: CADIC policy and one plant's trace",
    "Item 4: 99% and 99.9% finite-horizon cost for N = 10, 15, 20",
    "Item 5: sensitivity of the tuned parameters to the density (train N × execution N)",
    "Item 6: execution cost counted from the message trace",
    "Item 7: sub-band usage balance and transmissions relative to SISA",
)


def _anchor(title: str) -> str:
    """GitHub's heading anchor."""
    keep = "".join(c for c in title.lower() if c.isalnum() or c in " -_")
    return keep.replace(" ", "-")
