"""The paper's plan: every result of its Main Results section as the steps of a
:class:`~netsim.studies.reproduce.steps.StepRunner`, in the layout described in :mod:`netsim.studies.reproduce`.
``--quick`` and ``--full`` differ only in :class:`Sizes`. The figures and tables are built by
:mod:`netsim.analysis.paper` from the directories the ``netsim run``, ``tune`` and ``ablate`` steps write."""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from netsim.core import files
from netsim.core.errors import UserError
from netsim.studies.reproduce.steps import Step, StepRunner

PROFILES = ("authors", "paper")
DENSITIES = (10, 15, 20)
MAX_BATCH = 64
MIN_BATCH = 8
#: the tunings on paper-n15, one per cost estimate χ of CADIC (None: the scenario's, the paper's true cost)
PAPER_TUNINGS: dict[str, str | None] = {
    "tune/paper-n15": None,
    "tune/paper-n15-predicted": "predicted",
    "tune/paper-n15-predicted-ack": "predicted_ack",
}
#: the CADIC variants (netsim/protocols/variants/cadic_variants.py) of the N = 15 runs: profile -> {protocol: (chi,
#: the tuning whose best.yaml gives k0, k1 and the thresholds, or None for the paper's parameters)}
VARIANTS: dict[str, dict[str, tuple[str, str | None]]] = {
    "authors": {"cadic_rt": ("true", "tune/authors-n15")},
    "paper": {
        "cadic_rt": ("true", "tune/paper-n15"),
        "cadic_pred": ("predicted", None),
        "cadic_pred_rt": ("predicted", "tune/paper-n15-predicted"),
        "cadic_ack": ("predicted_ack", None),
        "cadic_ack_rt": ("predicted_ack", "tune/paper-n15-predicted-ack"),
    },
}


def paper_protocols() -> list[str]:
    """The paper's eight protocols (``Protocol.in_paper``), in registration order."""
    from netsim.scenario.config import registered_protocols

    return list(registered_protocols())


def variants_file() -> Path:
    """The plugin registering the CADIC variants: the repository's netsim/protocols/variants/cadic_variants.py."""
    import netsim

    return Path(netsim.__file__).resolve().parent / "protocols" / "variants" / "cadic_variants.py"


def write_overlay(f: Path, scenario: str, sections: dict[str, dict], header: list[str]) -> Path:
    """The ``--set-file`` ``f`` giving each CADIC variant ``name`` of ``sections`` the section
    ``protocol.<name>``: ``scenario``'s ``protocol.cadic`` updated by ``sections[name]``, so that the
    variant runs as ``cadic`` would with that section. ``header``: its comment lines (without ``#``)."""
    import yaml

    from netsim.scenario import config

    base = dict((config.load_mapping(scenario).get("protocol") or {}).get("cadic") or {})
    flat: dict[str, object] = {}
    for name, changes in sections.items():
        section = dict(copy.deepcopy(base), **changes)  # a copy: no YAML aliases between sections
        flat.update({f"protocol.{name}.{k}": v for k, v in section.items()})
    f.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(f"{h}\n" if h.startswith("#") else f"# {h}\n" for h in header)
    files.atomic_write(f, text + yaml.safe_dump(flat, sort_keys=False, default_flow_style=None))
    return f


def default_scenarios() -> Path:
    """The built-in scenarios (package data; the repository's scenarios/ links to them)."""
    from netsim.scenario import BUILTIN

    return BUILTIN


@dataclass(frozen=True)
class Sizes:
    """How much to run. ``None`` frames: the scenarios' own (1000 frames of 1 ms)."""

    name: str
    n15_episodes: int  # item 2 (and the N = 15 column of items 4, 6, 7)
    density_episodes: int  # items 4, 6, 7 at N = 10 and 20
    sensitivity_episodes: int  # item 5, per train x execution cell
    interarrival_episodes: int  # item 1, per (plant, inter-arrival) point (x 15 plants)
    frames: int | None  # every run and tuning except the trace and the ablation
    tune_trials: int
    tune_startup: int
    tune_candidates: int
    tune_episodes: int
    ablation_episodes: int
    ablation_frames: int | None
    tune_validate: int = 4  # episodes (another seed) re-running the Pareto set of the paper-n15 tunings
    trace_frames: int = 200  # item 3: the paper's first 200 ms
    resamples: int = 2000  # bootstrap resamples of every interval
    interarrival_ms: tuple[int, ...] = tuple(range(1, 11))


FULL = Sizes(
    "full",
    n15_episodes=9000,
    density_episodes=2000,
    sensitivity_episodes=2000,
    interarrival_episodes=200,
    frames=None,
    tune_trials=400,
    tune_startup=100,
    tune_candidates=24,
    tune_episodes=20,
    ablation_episodes=500,
    ablation_frames=None,
    tune_validate=200,
)
QUICK = Sizes(
    "quick",
    n15_episodes=32,
    density_episodes=16,
    sensitivity_episodes=12,
    interarrival_episodes=4,
    frames=400,
    tune_trials=12,
    tune_startup=6,
    tune_candidates=24,
    tune_episodes=4,
    ablation_episodes=8,
    ablation_frames=200,
    resamples=500,
)
# Hidden --sizes tiny: the whole pipeline in about 25 s, a smoke test while editing netsim/analysis/.
TINY = Sizes(
    "tiny",
    n15_episodes=4,
    density_episodes=3,
    sensitivity_episodes=3,
    interarrival_episodes=2,
    frames=60,
    tune_trials=3,
    tune_startup=2,
    tune_candidates=4,
    tune_episodes=2,
    ablation_episodes=2,
    ablation_frames=60,  # the runs' frames: the ablation takes its baseline and "all" from runs/*-n15
    tune_validate=2,
    trace_frames=60,
    resamples=50,
    interarrival_ms=(1, 10),  # the two ends: 4 point runs, not 20
)
SIZES = {s.name: s for s in (QUICK, FULL, TINY)}


@dataclass
class Reproduction(StepRunner):
    """The paper's Main Results in ``out`` with the sizes ``sizes``."""

    sizes: Sizes
    workers: int | None = None
    scenarios: Path = Path("scenarios")

    IDENTITY_KEY = "sizes"

    # ---- the plan's identity and inputs -------------------------------------------------------
    def identity(self) -> dict:
        mine = dataclasses.asdict(self.sizes)
        mine["interarrival_ms"] = list(mine["interarrival_ms"])
        return mine

    def refusal(self, old: dict) -> str:
        return (
            f"--out {self.out}: holds a --{old.get('name', '?')} reproduction; choose another --out "
            f"for --{self.sizes.name}"
        )

    def step_info(self) -> dict:
        return {"sizes": self.sizes.name}

    def check_inputs(self) -> None:
        """Every scenario file the steps use exists."""
        for p in PROFILES:
            for n in DENSITIES:
                self.scenario(p, n)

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
            from netsim.scenario import config

            cap = int(config.load_mapping(scenario).get("batch", MAX_BATCH))
        per_worker = math.ceil(episodes / self.n_workers())
        return max(1, min(cap, max(MIN_BATCH, per_worker)))

    def frames_set(self, frames: int | None) -> list[str]:
        return [] if frames is None else ["--set", f"frames={frames}"]

    def common(self) -> list[str]:
        return [] if self.workers is None else ["--workers", str(self.workers)]

    def shown(self, argv: list[str]) -> str:
        """A command as the report shows it: DIR and scenarios/ instead of absolute paths."""
        return super().shown([a.replace(str(self.scenarios), "scenarios") for a in argv])

    def run(self, step: str, scenario: str, out: Path, episodes: int, *extra: str, frames: int | None = None) -> None:
        argv = [
            "run",
            scenario,
            "--out",
            str(out),
            "--episodes",
            str(episodes),
            "--batch",
            str(self.batch(episodes, scenario)),
            *self.quiet_flag(),
            "--no-figures",  # the report links only the items' figures, none of a point run's own
            *self.frames_set(frames),
            *extra,
            *self.common(),
        ]
        self.netsim(step, argv, out)

    def tune(self, step: str, scenario: str, out: Path, *extra: str) -> None:
        s = self.sizes
        argv = [
            "tune",
            scenario,
            "--out",
            str(out),
            "--trials",
            str(s.tune_trials),
            "--startup",
            str(s.tune_startup),
            "--candidates",
            str(s.tune_candidates),
            "--episodes",
            str(s.tune_episodes),
            *self.quiet_flag(),
            *self.frames_set(s.frames),
            *extra,
            *self.common(),
        ]
        self.netsim(step, argv, out)

    # ---- layout -----------------------------------------------------------------------------
    def run_dir(self, profile: str, n: int) -> Path:
        return self.out / "runs" / f"{profile}-n{n}"

    def interarrival_dir(self, plant: int, k: int) -> Path:
        return self.out / "item1-interarrival" / "runs" / f"plant{plant}-{k:02d}ms"

    def sensitivity_dir(self, test: int) -> Path:
        """The run of every train N's parameters (CADIC variants ``cadic_t{N}``) at execution N ``test``."""
        return self.out / "item5-sensitivity" / "runs" / f"test-n{test}"

    def density_runs(self) -> dict:
        return {(p, n): self.run_dir(p, n) for p in PROFILES for n in DENSITIES}

    def variants_overlay(self, profile: str) -> Path:
        """The ``--set-file`` of the CADIC variants of runs/{profile}-n15."""
        return self.out / "runs" / f"{profile}-n15.variants.yaml"

    # ---- the steps --------------------------------------------------------------------------
    def build_steps(self) -> list[Step]:
        s = self.sizes
        steps = [
            Step(
                "item1-interarrival",
                "Plant response to the inter-arrival time (Ideal, 2 plants x "
                f"{len(s.interarrival_ms)} inter-arrival times)",
                self.step_interarrival,
                "1",
            )
        ]
        steps.append(
            Step(
                "tune/authors-n15",
                "Tune CADIC on authors-n15",
                self._tune_step("tune/authors-n15", "authors", 15),
                "2, 5",
            )
        )
        for key, chi in PAPER_TUNINGS.items():
            steps.append(
                Step(
                    key,
                    f"Tune CADIC on paper-n15 (χ {chi or 'true'}), validated on {s.tune_validate} episodes",
                    self._paper_tune_step(key, chi),
                    "2",
                )
            )
        for p in PROFILES:
            steps.append(
                Step(
                    f"runs/{p}-n15",
                    f"All protocols and the CADIC variants ({', '.join(VARIANTS[p])}), {p} profile, N = 15",
                    self._n15_step(p),
                    "2, 4, 6, 7",
                )
            )
        steps += [
            Step("item2-n15", "Item 2: cost and BLER CCDFs at N = 15", self.step_item2, "2"),
            Step(
                "estimators",
                "Summary: CADIC per profile and cost estimate, paper's and re-tuned parameters, against SISA",
                self.step_estimators,
                "2",
            ),
            Step("runs/trace-cadic", "One traced episode of CADIC, authors profile", self.step_trace, "3"),
            Step("item3-cadic", "Item 3: CADIC policy and one plant's trace", self.step_item3, "3"),
        ]
        for p in PROFILES:
            for n in (10, 20):
                steps.append(
                    Step(
                        f"runs/{p}-n{n}",
                        f"All protocols, {p} profile, N = {n}",
                        self._run_step(p, n, s.density_episodes),
                        "4, 6, 7",
                    )
                )
        steps.append(Step("item4-density", "Item 4: 99% and 99.9% cost vs N", self.step_item4, "4"))
        for n in (10, 20):
            key = f"tune/authors-n{n}"
            steps.append(
                Step(
                    key,
                    f"Tune CADIC on authors-n{n}",
                    self._tune_step(key, "authors", n),
                    "5",
                )
            )
        steps += [
            Step("item5-sensitivity", "Item 5: train N x execution N", self.step_item5, "5"),
            Step("item6-execution-cost", "Item 6: execution cost from the trace counters", self.step_item6, "6"),
            Step("item7-usage", "Item 7: sub-band balance, transmissions relative to SISA", self.step_item7, "7"),
            Step("ablation", "Ablation authors-n15 -> paper-n15", self.step_ablation, "ablation"),
        ]
        self.steps = steps
        return steps

    def _run_step(self, profile: str, n: int, episodes: int) -> Callable[[], None]:
        key = f"runs/{profile}-n{n}"
        return lambda: self.run(key, self.scenario(profile, n), self.out / key, episodes, frames=self.sizes.frames)

    def _tune_step(self, key: str, profile: str, n: int) -> Callable[[], None]:
        return lambda: self.tune(key, self.scenario(profile, n), self.out / key)

    def _paper_tune_step(self, key: str, chi: str | None) -> Callable[[], None]:
        """A paper-n15 tuning with χ ``chi`` (None: the scenario's), its best.yaml the validated pick."""
        extra = ["--validate", str(self.sizes.tune_validate)]
        if chi is not None:
            extra += ["--set", f"protocol.cadic.chi={chi}"]
        return lambda: self.tune(key, self.scenario("paper", 15), self.out / key, *extra)

    def _n15_step(self, profile: str) -> Callable[[], None]:
        key = f"runs/{profile}-n15"

        def step() -> None:
            self.run(
                key,
                self.scenario(profile, 15),
                self.out / key,
                self.sizes.n15_episodes,
                "--plugin",
                str(variants_file()),
                "--protocols",
                ",".join(paper_protocols() + list(VARIANTS[profile])),
                "--set-file",
                str(self.write_variants(profile)),
                frames=self.sizes.frames,
            )

        return step

    def write_variants(self, profile: str) -> Path:
        """OUT/runs/{profile}-n15.variants.yaml: every variant's section ``protocol.<name>``, the
        scenario's ``protocol.cadic`` with the variant's χ and, for a re-tuned one, k0, k1 and the
        thresholds of its tuning's best.yaml. Fixed once written (the run depends on it)."""
        from netsim.analysis import paper

        f = self.variants_overlay(profile)
        if f.exists():
            return f
        scenario = self.scenario(profile, 15)
        lines = [
            f"# CADIC variants of runs/{profile}-n15 (netsim/protocols/variants/cadic_variants.py): "
            f"{Path(scenario).name}'s"
        ]
        lines.append("# protocol.cadic with each variant's chi and, re-tuned, its tuning's best.yaml")
        sections: dict[str, dict] = {}
        for name, (chi, tuning) in VARIANTS[profile].items():
            sections[name] = {"chi": chi}
            if tuning is not None:
                sections[name].update(paper.read_params(self.out / tuning / "best.yaml"))
                lines.append(f"# {name}: chi {chi}, {tuning}/best.yaml")
            else:
                lines.append(f"# {name}: chi {chi}, the scenario's parameters")
        return write_overlay(f, scenario, sections, lines)

    def step_interarrival(self) -> None:
        from netsim.analysis import paper

        s = self.sizes
        runs = {}
        for plant in (1, 2):
            for k in s.interarrival_ms:
                d = self.interarrival_dir(plant, k)
                self.run(
                    "item1-interarrival",
                    self.scenario("paper", 15),
                    d,
                    s.interarrival_episodes,
                    "--protocols",
                    "ideal",
                    "--set",
                    f"control.sample_periods_frames=[{k}, {k}]",
                    "--set",
                    f"control.plant1_probability={1 if plant == 1 else 0}",
                    frames=s.frames,
                )
                runs[(plant, k)] = d
        paper.item1_interarrival(runs, self.out / "item1-interarrival", s.resamples, rel="item1-interarrival/")

    def step_item2(self) -> None:
        from netsim.analysis import paper

        eight = paper_protocols()
        profiles: dict[str, dict[str, object]] = {
            "authors": {"run": self.run_dir("authors", 15), "protocols": eight},
            "paper": {
                "run": self.run_dir("paper", 15),
                "protocols": eight,
                "extra": [(self.run_dir("paper", 15), {"cadic_rt": "cadic (re-tuned)"})],
            },
        }
        retuned = paper.read_params(self.out / "tune/paper-n15/best.yaml")
        pareto = "tune/paper-n15/pareto.png" if (self.out / "tune/paper-n15/pareto.png").exists() else None
        paper.item2_n15(
            profiles, self.out / "item2-n15", self.sizes.resamples, rel="item2-n15/", retuned=retuned, pareto=pareto
        )

    def step_estimators(self) -> None:
        from netsim.analysis.paper import estimators

        runs = {p: self.run_dir(p, 15) for p in PROFILES}
        estimators.build(runs, self.out / "estimators", self.sizes.resamples)

    def step_trace(self) -> None:
        key = "runs/trace-cadic"
        self.run(
            key,
            self.scenario("authors", 15),
            self.out / key,
            1,
            "--protocols",
            "cadic",
            "--trace",
            "--set",
            "trace.lanes=[0]",
            frames=self.sizes.trace_frames,
        )

    def step_item3(self) -> None:
        from netsim.analysis import paper
        from netsim.core import results  # pyarrow: not at import (netsim --help stays light)

        sc = results.read_scenario(self.out / "runs/trace-cadic")
        c = sc["protocol"]["cadic"]
        params = {"k0": c["k0"], "k1": c["k1"], "thresholds": c["thresholds"]}
        paper.item3_cadic(
            self.out / "runs/trace-cadic",
            self.out / "item3-cadic",
            params,
            p_max_dbm=sc["radio"]["p_max_dbm"],
            min_power_dbm=c["min_power_dbm"],
            rel="item3-cadic/",
        )

    def step_item4(self) -> None:
        from netsim.analysis import paper

        paper.item4_density(
            self.density_runs(),
            self.out / "item4-density",
            self.sizes.resamples,
            rel="item4-density/",
            protocols=paper_protocols(),
        )

    def step_item5(self) -> None:
        import yaml

        from netsim.analysis import paper
        from netsim.studies.tune import overrides_of

        s = self.sizes
        params, chosen = {}, {}
        for tr in DENSITIES:
            number, p = paper.params_min_mean(self.out / f"tune/authors-n{tr}/trials.csv")
            params[tr] = p
            chosen[tr] = f"trial {number} of {s.tune_trials}"
            f = self.out / "item5-sensitivity" / f"params-train-n{tr}.yaml"
            f.parent.mkdir(parents=True, exist_ok=True)
            if not f.exists():  # fixed once written: the cell runs depend on it
                files.atomic_write(
                    f,
                    f"# lowest mean cost of tune/authors-n{tr} (trial {number})\n"
                    + yaml.safe_dump(overrides_of(p), sort_keys=False, default_flow_style=None),
                )
            params[tr] = paper.read_params(f)
        cells: dict[tuple[int, int], tuple[Path, str]] = {}
        for te in DENSITIES:  # one world per execution N: every train N's parameters as a CADIC variant
            d = self.sensitivity_dir(te)
            scenario = self.scenario("authors", te)
            variants = {f"cadic_t{tr}": params[tr] for tr in DENSITIES}
            overlay = d.parent / f"test-n{te}.variants.yaml"
            if not overlay.exists():  # fixed once written: the run depends on it
                header = [f"item 5 at N = {te}: {Path(scenario).name}'s protocol.cadic with the parameters of"]
                header += [f"cadic_t{tr}: item5-sensitivity/params-train-n{tr}.yaml" for tr in DENSITIES]
                write_overlay(overlay, scenario, variants, header)
            self.run(
                "item5-sensitivity",
                scenario,
                d,
                s.sensitivity_episodes,
                "--plugin",
                str(variants_file()),
                "--protocols",
                ",".join(variants),
                "--set-file",
                str(overlay),
                frames=s.frames,
            )
            cells.update({(tr, te): (d, f"cadic_t{tr}") for tr in DENSITIES})
        reference = {n: self.run_dir("authors", n) for n in DENSITIES}
        paper.item5_sensitivity(
            cells,
            params,
            self.out / "item5-sensitivity",
            s.resamples,
            rel="item5-sensitivity/",
            reference=reference,
            chosen=chosen,
            pareto={
                n: f"tune/authors-n{n}/pareto.png"
                for n in DENSITIES
                if (self.out / f"tune/authors-n{n}/pareto.png").exists()
            },
        )

    def step_item6(self) -> None:
        from netsim.analysis import paper

        paper.item6_execution_cost(
            self.density_runs(),
            self.out / "item6-execution-cost",
            rel="item6-execution-cost/",
            protocols=paper_protocols(),
        )

    def step_item7(self) -> None:
        from netsim.analysis import paper

        paper.item7_usage(
            {p: self.run_dir(p, 20) for p in PROFILES},
            self.density_runs(),
            self.out / "item7-usage",
            self.sizes.resamples,
            rel="item7-usage/",
        )

    def step_ablation(self) -> None:
        s = self.sizes
        out = self.out / "ablation"
        argv = [
            "ablate",
            self.scenario("authors", 15),
            self.scenario("paper", 15),
            "--episodes",
            str(s.ablation_episodes),
            "--out",
            str(out),
            *self.quiet_flag(),
            "--resamples",
            str(s.resamples),
            "--set",
            f"batch={self.batch(s.ablation_episodes, self.scenario('authors', 15))}",
            *self.frames_set(s.ablation_frames),
            *self.common(),
        ]
        # the baseline is A's model and "all" B's: episodes 0..E-1 of the N = 15 runs hold them when
        # the frames agree (at --full), so they are not simulated again
        for p in PROFILES:
            argv += ["--reuse", str(self.run_dir(p, 15))]
        self.netsim("ablation", argv, out)
