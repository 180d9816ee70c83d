"""``netsim reproduce``: every result of the paper's Main Results section, from scratch, into one
directory, with a report.

The simulator is driven only through the ``netsim`` command itself (``netsim.cli.main`` called in
this process with ``run``, ``tune`` and ``ablate`` argument lists); the figures and tables are built
by :mod:`analysis.paper` from the directories those commands write. Nothing is cached between
invocations except those directories.

Layout of ``--out DIR`` (every step has its own subdirectory; a finished step holds
``reproduce-step.json`` and is skipped when the command is run again, an unfinished one is resumed:
``netsim run``, ``tune`` and ``ablate`` resume on the same ``--out``)::

    item1-interarrival/          item 1: runs/plant{1,2}-{k}ms (Ideal), interarrival.png/.csv/.md
    runs/{authors,paper}-n15/    items 2, 4, 6, 7: all eight protocols at N = 15
    tune/paper-n15/              item 2: CADIC re-tuned on the paper profile
    runs/paper-n15-retuned/      item 2: cadic, cadic_m with tune/paper-n15/best.yaml
    item2-n15/                   item 2: cost and BLER CCDFs, control and paired tables
    runs/trace-cadic/            item 3: one traced episode of CADIC, authors profile
    item3-cadic/                 item 3: policy curves, one plant's trace
    runs/{authors,paper}-n{10,20}/  items 4, 6, 7
    item4-density/               item 4: 99% and 99.9% cost vs N
    tune/authors-n{10,15,20}/    item 5: tuning at each density
    item5-sensitivity/           item 5: runs/train-nA-test-nB (cadic), the train x test table
    item6-execution-cost/        item 6: sensing / signalling counters beside the paper's formulas
    item7-usage/                 item 7: sub-band balance at N = 20, transmissions relative to SISA
    ablation/                    netsim ablate authors-n15 paper-n15
    report.md                    everything stitched together (rewritten on every invocation)

``--quick`` and ``--full`` differ only in :class:`Sizes`.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import platform
import shlex
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from netsim.argtypes import positive_int as _positive_int
from netsim.errors import UserError

STEP_FILE = "reproduce-step.json"
PARTIAL_FILE = "reproduce-step.partial.json"
CMD_FILE = ".reproduce-cmd.json"
STATE_FILE = "reproduce.json"
LOG_FILE = "reproduce.log"
PROFILES = ("authors", "paper")
DENSITIES = (10, 15, 20)
MAX_BATCH = 64
MIN_BATCH = 8


@dataclass(frozen=True)
class Sizes:
    """How much to run. ``None`` frames: the scenarios' own (1000 frames of 1 ms)."""

    name: str
    n15_episodes: int            # item 2 (and the N = 15 column of items 4, 6, 7)
    density_episodes: int        # items 4, 6, 7 at N = 10 and 20
    sensitivity_episodes: int    # item 5, per train x execution cell
    interarrival_episodes: int   # item 1, per (plant, inter-arrival) point (x 15 plants)
    frames: int | None           # every run and tuning except the trace and the ablation
    tune_trials: int
    tune_startup: int
    tune_candidates: int
    tune_episodes: int
    ablation_episodes: int
    ablation_frames: int | None
    trace_frames: int = 200      # item 3: the paper's first 200 ms
    resamples: int = 2000        # bootstrap resamples of every interval
    interarrival_ms: tuple[int, ...] = tuple(range(1, 11))


FULL = Sizes("full", n15_episodes=9000, density_episodes=2000, sensitivity_episodes=2000,
             interarrival_episodes=200, frames=None, tune_trials=400, tune_startup=100,
             tune_candidates=24, tune_episodes=20, ablation_episodes=500, ablation_frames=None)
QUICK = Sizes("quick", n15_episodes=32, density_episodes=16, sensitivity_episodes=12,
              interarrival_episodes=4, frames=400, tune_trials=12, tune_startup=6,
              tune_candidates=24, tune_episodes=4, ablation_episodes=8, ablation_frames=200,
              resamples=500)
# Hidden --sizes tiny: the whole pipeline in about 25 s, a smoke test while editing analysis/.
TINY = Sizes("tiny", n15_episodes=4, density_episodes=3, sensitivity_episodes=3,
             interarrival_episodes=2, frames=60, tune_trials=3, tune_startup=2, tune_candidates=4,
             tune_episodes=2, ablation_episodes=2, ablation_frames=40, trace_frames=60, resamples=50,
             interarrival_ms=(1, 2, 3, 4, 5, 6, 7, 8, 9, 10))
SIZES = {s.name: s for s in (QUICK, FULL, TINY)}


@dataclass
class Step:
    key: str                      # subdirectory of DIR
    title: str
    fn: Callable[[], None]
    items: str = ""               # which paper items use it


@dataclass
class Reproduction:
    out: Path
    sizes: Sizes
    workers: int | None = None
    scenarios: Path = Path("scenarios")
    say: Callable[[str], None] = print
    steps: list[Step] = field(default_factory=list)
    _commands: dict = field(default_factory=dict)

    # ---- plumbing ---------------------------------------------------------------------------
    def scenario(self, profile: str, n: int) -> str:
        path = self.scenarios / f"{profile}-n{n}.yaml"
        if not path.is_file():
            raise UserError(f"{path}: scenario not found (use --scenarios DIR)")
        return str(path)

    def n_workers(self) -> int:
        return self.workers or os.cpu_count() or 1

    def batch(self, episodes: int, scenario: str | None = None) -> int:
        """Lanes per batch: one batch per worker, but at least MIN_BATCH lanes (a worker pool costs
        more than it saves on a few short episodes) and at most the scenario's own ``batch``
        (MAX_BATCH without a scenario)."""
        cap = MAX_BATCH
        if scenario is not None:
            from netsim import config

            cap = int(config.load_mapping(scenario).get("batch", MAX_BATCH))
        per_worker = math.ceil(episodes / self.n_workers())
        return max(1, min(cap, max(MIN_BATCH, per_worker)))

    def frames_set(self, frames: int | None) -> list[str]:
        return [] if frames is None else ["--set", f"frames={frames}"]

    def common(self) -> list[str]:
        return [] if self.workers is None else ["--workers", str(self.workers)]

    def shown(self, argv: list[str]) -> str:
        """A command as the report shows it: DIR and scenarios/ instead of absolute paths."""
        out = []
        for a in argv:
            a = a.replace(str(self.out), "DIR").replace(str(self.scenarios), "scenarios")
            out.append(a)
        return shlex.join(["netsim"] + out)

    def netsim(self, step: str, argv: list[str], out_dir: Path) -> None:
        """Run one netsim command in this process, its stdout into the step's log; skipped when its
        output directory holds the marker of an earlier successful run of it."""
        from netsim.cli import main

        out_dir = Path(out_dir)
        marker = out_dir / CMD_FILE
        self._commands.setdefault(step, []).append(self.shown(argv))
        if marker.exists():
            return
        step_dir = self.out / step
        step_dir.mkdir(parents=True, exist_ok=True)
        self.say(f"      {self.shown(argv)}")
        with open(step_dir / LOG_FILE, "a") as log, contextlib.redirect_stdout(log):
            print(f"$ {self.shown(argv)}", flush=True)
            rc = main(argv)
        if rc == 130:
            raise KeyboardInterrupt
        if rc != 0:
            raise UserError(f"step {step}: `{self.shown(argv)}` failed (exit {rc}); see {step_dir / LOG_FILE}")
        out_dir.mkdir(parents=True, exist_ok=True)
        _atomic_write(marker, json.dumps({"argv": argv, "finished": _now()}, indent=2))

    def run(self, step: str, scenario: str, out: Path, episodes: int, *extra: str,
            frames: int | None = None) -> None:
        argv = ["run", scenario, "--out", str(out), "--episodes", str(episodes),
                "--batch", str(self.batch(episodes, scenario)), "--quiet", *self.frames_set(frames), *extra,
                *self.common()]
        self.netsim(step, argv, out)

    def tune(self, step: str, scenario: str, out: Path) -> None:
        s = self.sizes
        argv = ["tune", scenario, "--out", str(out), "--trials", str(s.tune_trials), "--startup",
                str(s.tune_startup), "--candidates", str(s.tune_candidates), "--episodes",
                str(s.tune_episodes), "--quiet", *self.frames_set(s.frames), *self.common()]
        self.netsim(step, argv, out)

    # ---- layout -----------------------------------------------------------------------------
    def run_dir(self, profile: str, n: int) -> Path:
        return self.out / "runs" / f"{profile}-n{n}"

    def interarrival_dir(self, plant: int, k: int) -> Path:
        return self.out / "item1-interarrival" / "runs" / f"plant{plant}-{k:02d}ms"

    def sensitivity_dir(self, train: int, test: int) -> Path:
        return self.out / "item5-sensitivity" / "runs" / f"train-n{train}-test-n{test}"

    def density_runs(self) -> dict:
        return {(p, n): self.run_dir(p, n) for p in PROFILES for n in DENSITIES}

    # ---- the steps --------------------------------------------------------------------------
    def build_steps(self) -> list[Step]:
        s = self.sizes
        steps = [Step("item1-interarrival", "Plant response to the inter-arrival time (Ideal, 2 plants x "
                      f"{len(s.interarrival_ms)} inter-arrival times)", self.step_interarrival, "1")]
        for p in PROFILES:
            steps.append(Step(f"runs/{p}-n15", f"All protocols, {p} profile, N = 15",
                              self._run_step(p, 15, s.n15_episodes), "2, 4, 6, 7"))
        steps += [Step("tune/paper-n15", "Tune CADIC on paper-n15", lambda: self.tune(
                           "tune/paper-n15", self.scenario("paper", 15), self.out / "tune/paper-n15"), "2"),
                  Step("runs/paper-n15-retuned", "CADIC, CADIC (Modified) re-tuned, paper profile, N = 15",
                       self.step_retuned, "2"),
                  Step("item2-n15", "Item 2: cost and BLER CCDFs at N = 15", self.step_item2, "2"),
                  Step("runs/trace-cadic", "One traced episode of CADIC, authors profile", self.step_trace, "3"),
                  Step("item3-cadic", "Item 3: CADIC policy and one plant's trace", self.step_item3, "3")]
        for p in PROFILES:
            for n in (10, 20):
                steps.append(Step(f"runs/{p}-n{n}", f"All protocols, {p} profile, N = {n}",
                                  self._run_step(p, n, s.density_episodes), "4, 6, 7"))
        steps.append(Step("item4-density", "Item 4: 99% and 99.9% cost vs N", self.step_item4, "4"))
        for n in DENSITIES:
            key = f"tune/authors-n{n}"
            steps.append(Step(key, f"Tune CADIC on authors-n{n}",
                              (lambda k=key, n=n: self.tune(k, self.scenario("authors", n), self.out / k)), "5"))
        steps += [Step("item5-sensitivity", "Item 5: train N x execution N", self.step_item5, "5"),
                  Step("item6-execution-cost", "Item 6: execution cost from the trace counters",
                       self.step_item6, "6"),
                  Step("item7-usage", "Item 7: sub-band balance, transmissions relative to SISA",
                       self.step_item7, "7"),
                  Step("ablation", "Ablation authors-n15 -> paper-n15", self.step_ablation, "ablation")]
        self.steps = steps
        return steps

    def _run_step(self, profile: str, n: int, episodes: int) -> Callable[[], None]:
        key = f"runs/{profile}-n{n}"
        return lambda: self.run(key, self.scenario(profile, n), self.out / key, episodes,
                                frames=self.sizes.frames)

    def step_interarrival(self) -> None:
        from analysis import paper

        s = self.sizes
        runs = {}
        for plant in (1, 2):
            for k in s.interarrival_ms:
                d = self.interarrival_dir(plant, k)
                self.run("item1-interarrival", self.scenario("paper", 15), d, s.interarrival_episodes,
                         "--protocols", "ideal", "--set", f"control.sample_periods_frames=[{k}, {k}]",
                         "--set", f"control.plant1_probability={1 if plant == 1 else 0}", frames=s.frames)
                runs[(plant, k)] = d
        paper.item1_interarrival(runs, self.out / "item1-interarrival", s.resamples, rel="item1-interarrival/")

    def step_retuned(self) -> None:
        key = "runs/paper-n15-retuned"
        best = self.out / "tune/paper-n15/best.yaml"
        self.run(key, self.scenario("paper", 15), self.out / key, self.sizes.n15_episodes,
                 "--protocols", "cadic,cadic_m", "--set-file", str(best), frames=self.sizes.frames)

    def step_item2(self) -> None:
        from analysis import paper

        profiles = {"authors": {"run": self.run_dir("authors", 15)},
                    "paper": {"run": self.run_dir("paper", 15),
                              "extra": [(self.out / "runs/paper-n15-retuned",
                                         {"cadic": "cadic (re-tuned)", "cadic_m": "cadic_m (re-tuned)"})]}}
        retuned = paper.read_params(self.out / "tune/paper-n15/best.yaml")
        pareto = "tune/paper-n15/pareto.png" if (self.out / "tune/paper-n15/pareto.png").exists() else None
        paper.item2_n15(profiles, self.out / "item2-n15", self.sizes.resamples, rel="item2-n15/",
                        retuned=retuned, pareto=pareto)

    def step_trace(self) -> None:
        key = "runs/trace-cadic"
        self.run(key, self.scenario("authors", 15), self.out / key, 1, "--protocols", "cadic", "--trace",
                 "--set", "trace.lanes=[0]", frames=self.sizes.trace_frames)

    def step_item3(self) -> None:
        import yaml

        from analysis import paper

        sc = yaml.safe_load((self.out / "runs/trace-cadic/scenario.yaml").read_text())
        c = sc["protocol"]["cadic"]
        params = {"k0": c["k0"], "k1": c["k1"], "thresholds": c["thresholds"]}
        paper.item3_cadic(self.out / "runs/trace-cadic", self.out / "item3-cadic", params,
                          p_max_dbm=sc["radio"]["p_max_dbm"], min_power_dbm=c["min_power_dbm"],
                          rel="item3-cadic/")

    def step_item4(self) -> None:
        from analysis import paper

        paper.item4_density(self.density_runs(), self.out / "item4-density", self.sizes.resamples,
                            rel="item4-density/")

    def step_item5(self) -> None:
        import yaml

        from analysis import paper
        from netsim.tune import overrides_of

        s = self.sizes
        params, chosen = {}, {}
        for tr in DENSITIES:
            number, p = paper.params_min_mean(self.out / f"tune/authors-n{tr}/trials.csv")
            params[tr] = p
            chosen[tr] = f"trial {number} of {s.tune_trials}"
            f = self.out / "item5-sensitivity" / f"params-train-n{tr}.yaml"
            f.parent.mkdir(parents=True, exist_ok=True)
            if not f.exists():  # fixed once written: the cell runs depend on it
                _atomic_write(f, f"# lowest mean cost of tune/authors-n{tr} (trial {number})\n"
                                 + yaml.safe_dump(overrides_of(p), sort_keys=False, default_flow_style=None))
            params[tr] = paper.read_params(f)
        cells = {}
        for tr in DENSITIES:
            for te in DENSITIES:
                d = self.sensitivity_dir(tr, te)
                self.run("item5-sensitivity", self.scenario("authors", te), d, s.sensitivity_episodes,
                         "--protocols", "cadic", "--set-file",
                         str(self.out / "item5-sensitivity" / f"params-train-n{tr}.yaml"), frames=s.frames)
                cells[(tr, te)] = d
        reference = {n: self.run_dir("authors", n) for n in DENSITIES}
        paper.item5_sensitivity(cells, params, self.out / "item5-sensitivity", s.resamples,
                                rel="item5-sensitivity/", reference=reference, chosen=chosen,
                                pareto={n: f"tune/authors-n{n}/pareto.png" for n in DENSITIES
                                        if (self.out / f"tune/authors-n{n}/pareto.png").exists()})

    def step_item6(self) -> None:
        from analysis import paper

        paper.item6_execution_cost(self.density_runs(), self.out / "item6-execution-cost",
                                   rel="item6-execution-cost/")

    def step_item7(self) -> None:
        from analysis import paper

        paper.item7_usage({p: self.run_dir(p, 20) for p in PROFILES}, self.density_runs(),
                          self.out / "item7-usage", self.sizes.resamples, rel="item7-usage/")

    def step_ablation(self) -> None:
        s = self.sizes
        out = self.out / "ablation"
        argv = ["ablate", self.scenario("authors", 15), self.scenario("paper", 15), "--episodes",
                str(s.ablation_episodes), "--out", str(out), "--quiet", "--resamples", str(s.resamples),
                "--set", f"batch={self.batch(s.ablation_episodes, self.scenario('authors', 15))}", *self.frames_set(s.ablation_frames),
                *self.common()]
        self.netsim("ablation", argv, out)

    # ---- driving ----------------------------------------------------------------------------
    def check_dir(self) -> None:
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--out {self.out}: cannot create the directory ({exc.strerror})") from None
        if not os.access(self.out, os.W_OK):
            raise UserError(f"--out {self.out}: the directory is not writable")
        state = self.out / STATE_FILE
        mine = dataclasses.asdict(self.sizes)
        mine["interarrival_ms"] = list(mine["interarrival_ms"])
        if state.exists():
            old = json.loads(state.read_text())
            if old.get("sizes") != mine:
                raise UserError(f"--out {self.out}: holds a --{old.get('sizes', {}).get('name', '?')} "
                                f"reproduction; choose another --out for --{self.sizes.name}")
            old["invocations"] = old.get("invocations", 0) + 1
            _atomic_write(state, json.dumps(old, indent=2))
        else:
            _atomic_write(state, json.dumps({"sizes": mine, "started": _now(), "invocations": 1}, indent=2))

    def execute(self) -> list[dict]:
        """Run every step not finished before; returns one status dict per step."""
        self.check_dir()
        steps = self.build_steps()
        width = len(str(len(steps)))
        statuses = []
        t_all = time.perf_counter()
        for i, st in enumerate(steps, 1):
            d = self.out / st.key
            marker = d / STEP_FILE
            head = f"[{i:>{width}}/{len(steps)}] {st.key}: {st.title}"
            if marker.exists():
                info = json.loads(marker.read_text())
                self.say(f"{head}: done before ({info['seconds']:.1f} s), skipped")
                statuses.append(dict(info, status="done before"))
                continue
            self.say(head)
            d.mkdir(parents=True, exist_ok=True)
            partial = d / PARTIAL_FILE
            before = json.loads(partial.read_text()) if partial.exists() else {"seconds": 0.0, "invocations": 0}
            self._commands[st.key] = []
            t0 = time.perf_counter()
            try:
                st.fn()
            except BaseException:
                before["seconds"] += time.perf_counter() - t0
                before["invocations"] += 1
                _atomic_write(partial, json.dumps(before))
                raise
            seconds = before["seconds"] + time.perf_counter() - t0
            info = {"step": st.key, "title": st.title, "items": st.items, "seconds": round(seconds, 3),
                    "invocations": before["invocations"] + 1, "commands": self._commands.get(st.key, []),
                    "finished": _now(), "sizes": self.sizes.name}
            _atomic_write(marker, json.dumps(info, indent=2))
            if partial.exists():
                partial.unlink()
            self.say(f"{' ' * (width * 2 + 3)}done in {seconds:.1f} s")
            statuses.append(dict(info, status="run now"))
        self.say(f"all {len(steps)} steps finished ({time.perf_counter() - t_all:.1f} s in this invocation)")
        return statuses


# ---------------------------------------------------------------------------------------------
# report.md
# ---------------------------------------------------------------------------------------------

ITEM_DIRS = ("item1-interarrival", "item2-n15", "item3-cadic", "item4-density", "item5-sensitivity",
             "item6-execution-cost", "item7-usage")


def _versions() -> dict:
    from netsim.runner import versions

    out = {**versions(), "platform": platform.platform()}
    try:
        repo = Path(__file__).resolve().parents[1]
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        if commit:
            out["netsim git commit"] = commit + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def _scenario_rows(out: Path) -> list[dict]:
    """One row per run and tuning directory under ``out``: what was simulated."""
    import yaml

    rows = []
    for run_json in sorted(out.rglob("run.json")):
        d = run_json.parent
        if (out / "ablation") in d.parents:
            continue
        info = json.loads(run_json.read_text())
        sc = yaml.safe_load((d / "scenario.yaml").read_text()) or {}
        ctrl, cadic = sc.get("control", {}), sc.get("protocol", {}).get("cadic", {})
        settings = (f"periods {ctrl.get('sample_periods_frames')}, P(plant 1) {ctrl.get('plant1_probability')}")
        if any(p.startswith("cadic") for p in info["protocols"]):
            settings += (f"; CADIC k0 {cadic.get('k0'):.3g}, k1 {cadic.get('k1'):.3g}, z "
                         + ", ".join(f"{z:.3g}" for z in cadic.get("thresholds", [])))
        rows.append({"directory": d.relative_to(out).as_posix(), "kind": "run", "scenario": info["scenario"],
                     "seed": info["seed"], "episodes": info["episodes"], "frames": info["frames"],
                     "N": info["n_subnets"], "protocols": ", ".join(info["protocols"]), "settings": settings,
                     "seconds": info.get("seconds_last_invocation")})
    for tune_json in sorted(out.rglob("tune.json")):
        info = json.loads(tune_json.read_text())
        d = tune_json.parent
        rows.append({"directory": d.relative_to(out).as_posix(), "kind": "tune",
                     "scenario": info["scenario_name"], "seed": info["seed"],
                     "episodes": f"{info['episodes']} per trial, {info['trials_target']} trials "
                                 f"({info['sampler']['n_startup_trials']} start-up, "
                                 f"{info['sampler']['n_ei_candidates']} candidates)",
                     "frames": info["frames"], "N": info["n_subnets"], "protocols": info["protocol"],
                     "seconds": info.get("seconds_last_invocation")})
    return rows


def write_report(repro: Reproduction, statuses: list[dict], argv: list[str], wall: float) -> Path:
    from analysis import paper, tables

    out, s = repro.out, repro.sizes
    state = json.loads((out / STATE_FILE).read_text())
    lines = [f"# netsim reproduction of the paper's Main Results ({s.name})", "",
             f"Command: `{shlex.join(['netsim'] + argv)}`  ", f"Report written {_now()}; started "
             f"{state.get('started')}, {state.get('invocations', 1)} invocation(s); this invocation "
             f"{wall:.1f} s; steps in total {sum(st['seconds'] for st in statuses):.1f} s.", "",
             "Paper: *goal-oriented-interference-coordination.tex*, sections \"Simulation Settings\" and "
             "\"Main Results And Discussion\". Every number below was simulated for this report; the "
             "paper's own numbers appear only in columns or lines marked \"paper\".", "",
             "Contents: " + ", ".join(f"[item {i}](#{_anchor(t)})" for i, t in enumerate(_ITEM_TITLES, 1))
             + ", [ablation](#ablation), [run details](#run-details).", ""]
    # sizes
    size_rows = [
        {"what": "N = 15, both profiles (item 2; N = 15 of items 4, 6, 7)", "value": f"{s.n15_episodes} episodes"},
        {"what": "N = 10 and 20, both profiles (items 4, 6, 7)", "value": f"{s.density_episodes} episodes"},
        {"what": "train x execution cell (item 5)", "value": f"{s.sensitivity_episodes} episodes"},
        {"what": "inter-arrival point (item 1)", "value": f"{s.interarrival_episodes} episodes x 15 plants"},
        {"what": "tuning (items 2, 5)", "value": f"{s.tune_trials} trials, {s.tune_startup} start-up, "
                                               f"{s.tune_candidates} candidates, {s.tune_episodes} episodes"},
        {"what": "ablation", "value": f"{s.ablation_episodes} episodes"},
        {"what": "frames per episode", "value": (f"{s.frames} (reduced from 1000: the finite-horizon cost is "
                                                 f"the mean over {s.frames} ms)" if s.frames else "1000 (the paper's)")
                                                + f"; item 3 trace {s.trace_frames}; ablation "
                                                + (f"{s.ablation_frames} (reduced)" if s.ablation_frames else "1000")},
        {"what": "bootstrap resamples", "value": str(s.resamples)},
    ]
    lines += ["## Sizes", "", tables.render(size_rows, [("what", "What"), ("value", s.name)], "markdown")]
    if s.name != "full":
        lines += [f"This is the scaled-down `--{s.name}` reproduction: the shapes of the results, not the "
                  "paper's precision (99.9% of a few hundred plants is nearly their maximum); run `netsim "
                  "reproduce --full` for the paper's sizes.", ""]
    # items
    for d in ITEM_DIRS:
        f = out / d / "section.md"
        lines += [f.read_text() if f.exists() else f"## {d}\n\n(not built)\n", ""]
    lines += ["## Ablation", ""]
    if (out / "ablation" / "ablation.md").exists():
        lines += ["`netsim ablate` of the authors' profile (A) against the paper profile (B) at N = 15; "
                  "files in `ablation/` (ablation.csv, ablation_ranking.csv, ablation.md).", "",
                  paper.ablation_section(out / "ablation")]
    else:
        lines += ["(not run)", ""]
    # run details
    lines += ["## Run details", "", "### Steps and wall time", ""]
    step_rows = [{"step": st["step"], "title": st["title"], "items": st.get("items", ""),
                  "seconds": st["seconds"], "invocations": st.get("invocations", 1), "status": st["status"],
                  "commands": len(st.get("commands", []))} for st in statuses]
    lines += [tables.render(step_rows, [("step", "Step (directory)"), ("title", "What"), ("items", "Items"),
                                        ("seconds", "Wall time (s)"), ("invocations", "Invocations"),
                                        ("status", "This invocation"), ("commands", "Commands")], "markdown")]
    lines += ["### Scenarios, seeds and episodes", "",
              "Scenario files: `scenarios/paper-n{10,15,20}.yaml` (the paper's text) and "
              "`scenarios/authors-n{10,15,20}.yaml` (the authors'-code profile); every episode e uses the "
              "random streams `SeedSequence(seed, spawn_key=(e, purpose))`, so all runs of one scenario "
              "seed share their worlds (paired comparisons).", ""]
    lines += [tables.render(_scenario_rows(out), [("directory", "Directory"), ("kind", "Kind"),
                                                   ("scenario", "Scenario"), ("seed", "Seed"),
                                                   ("episodes", "Episodes"), ("frames", "Frames"), ("N", "N"),
                                                   ("protocols", "Protocols"), ("settings", "Settings"),
                                                   ("seconds", "Seconds (last)")],
                            "markdown")]
    lines += ["### Package versions", "",
              tables.render([{"package": k, "version": v} for k, v in _versions().items()], None, "markdown")]
    lines += ["### Commands", "", "<details><summary>every netsim command of the steps</summary>", "", "```"]
    for st in statuses:
        lines += [f"# {st['step']}"] + list(st.get("commands", []))
    lines += ["```", "", "</details>", ""]
    path = out / "report.md"
    _atomic_write(path, "\n".join(lines))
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


def _now() -> str:
    return datetime.now(timezone.utc).astimezone().isoformat(timespec="seconds")


def _atomic_write(path: Path, text: str) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------------------------

DESCRIPTION = """\
Run and render every result of the paper's Main Results section from scratch: the plants' response
to the inter-arrival time, the cost and BLER CCDFs at N = 15 (both profiles, plus CADIC re-tuned),
CADIC's policy and one plant's trace, the 99%/99.9% cost for N = 10, 15, 20, the train-N x
execution-N sensitivity table, the execution-cost table, the sub-band balance and CADIC (Modified)'s
transmissions relative to SISA, and the ablation between the two profiles; then DIR/report.md.
Every step writes into its own subdirectory of DIR; re-running the command skips finished steps and
resumes an interrupted one."""

def describe(s: Sizes) -> str:
    """One line of what ``s`` runs (the --help text)."""
    frames = f"{s.frames} frames per episode" if s.frames else "1000 frames per episode"
    abl = f"{s.ablation_episodes} episodes" + (f" x {s.ablation_frames} frames" if s.ablation_frames else "")
    return (f"{s.n15_episodes} episodes at N = 15, {s.density_episodes} per density cell, "
            f"{s.sensitivity_episodes} per sensitivity cell, {s.interarrival_episodes} per inter-arrival point, "
            f"tuning {s.tune_trials} trials x {s.tune_episodes} episodes ({s.tune_startup} start-up, "
            f"{s.tune_candidates} candidates), {frames}, ablation {abl}, {s.resamples} bootstrap resamples")


def _epilog() -> str:
    import textwrap

    def block(flag: str, s: Sizes, extra: str) -> str:
        return textwrap.fill(describe(s) + extra, width=100, initial_indent=f"  {flag:<8} ",
                             subsequent_indent=" " * 11, break_on_hyphens=False)

    return ("sizes:\n" + block("--quick", QUICK, ": a few minutes on 2 cores (the default)") + "\n"
            + block("--full", FULL, ": the paper's") + "\n\nexample:\n"
            "  netsim reproduce --quick --out runs/reproduce-quick\n"
            "  netsim reproduce --full --out runs/reproduce-full --workers 2")


def add_parser(sub, scenario_args=None) -> None:
    sp = sub.add_parser("reproduce", help="run and render every result of the paper's Main Results section",
                        description=DESCRIPTION, epilog=_epilog(),
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--quick", dest="sizes", action="store_const", const="quick",
                   help="scaled-down sizes, a few minutes on 2 cores (default)")
    g.add_argument("--full", dest="sizes", action="store_const", const="full", help="the paper's sizes")
    g.add_argument("--sizes", dest="sizes", choices=sorted(SIZES), help=argparse.SUPPRESS)
    sp.add_argument("--out", metavar="DIR", help="output directory (default runs/reproduce-quick or "
                                                 "runs/reproduce-full); re-running resumes")
    sp.add_argument("--workers", type=_positive_int, help="local worker processes (default: all cores)")
    sp.add_argument("--scenarios", metavar="DIR", help="directory of the paper-n*.yaml and authors-n*.yaml "
                                                       "scenarios (default: the repository's scenarios/)")
    sp.set_defaults(fn=cmd_reproduce, sizes=None)


def _default_scenarios() -> Path:
    here = Path(__file__).resolve().parents[1] / "scenarios"
    return here if here.is_dir() else Path("scenarios")


def cmd_reproduce(args) -> int:
    sizes = SIZES[args.sizes or "quick"]
    out = Path(args.out or f"runs/reproduce-{sizes.name}")
    scenarios = Path(args.scenarios) if args.scenarios else _default_scenarios()
    if not scenarios.is_dir():  # before anything is written
        raise UserError(f"--scenarios {scenarios}: no such directory")
    argv = ["reproduce", f"--{sizes.name}" if sizes.name != "tiny" else "--sizes=tiny", "--out", str(out)]
    if args.workers:
        argv += ["--workers", str(args.workers)]

    def say(text: str) -> None:
        print(text, flush=True)

    out = out.resolve()
    repro = Reproduction(out=out, sizes=sizes, workers=args.workers, scenarios=scenarios.resolve(), say=say)
    say(f"netsim reproduce --{sizes.name} -> {out}")
    t0 = time.perf_counter()
    statuses = repro.execute()
    path = write_report(repro, statuses, argv, time.perf_counter() - t0)
    say(f"report: {path} ({time.perf_counter() - t0:.1f} s)")
    return 0
