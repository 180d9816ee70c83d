"""``netsim ablate A.yaml B.yaml``: which modelling choice moves the results between two profiles.

The two scenarios (typically ``paper-n15.yaml`` and ``authors-n15.yaml``) are compared leaf by leaf on
their resolved settings (``Scenario.model_dump``), ignoring what only says how or how much to run
(``name, seed, episodes, protocols, batch, trace``: the fields with a study role,
netsim/studies/identity.py). The differing keys are grouped into named model components
(:data:`COMPONENTS`: ``los``, ``shadowing``, ``fading``, ...; any other differing key is a component
of its own). Starting from A, each component is switched to B's values on its own, then all
of them at once (which is B's model), and A itself is the baseline. Every variant runs the same
protocols on the same episodes (A's seed, episode indices 0..E-1: common random numbers wherever the
variant leaves the world unchanged) with :func:`netsim.studies.runner.run` into ``OUT/<variant>/``, so an
interrupted ablation resumes where it stopped. ``OUT/ablation.yaml`` records the plan (A, B, the seed,
the components, the variants); an OUT holding another ablation, or a variant directory holding another
run, is refused in one line (netsim/studies/).

Two tables come out (built by :mod:`netsim.analysis.verbs.ablate`; printed, and written to ``OUT/ablation.csv``,
``OUT/ablation_ranking.csv`` and ``OUT/ablation.md``):

* variant x protocol: median, 99% and 99.9% finite-horizon cost with cluster-bootstrap confidence
  intervals (whole episodes resampled), mean cost, UL and DL packet error rate;
* per variant, CADIC (and CADIC (Modified), when run) against SISA at the 99% and 99.9% cost: the
  paired bootstrap interval of the difference on the common episodes
  (:func:`netsim.analysis.stats.paired_difference_ci`), the resulting order, whether it is significant, and
  whether it changed relative to the baseline A.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from netsim import studies
from netsim.core import files
from netsim.core.errors import UserError
from netsim.studies.identity import identity
from netsim.studies.manifest import Refusal

__all__ = [
    "ignored",
    "COMPONENTS",
    "Component",
    "Variant",
    "flatten",
    "diff",
    "components",
    "variants",
    "run",
    "print_tables",
]

DEFAULT_EPISODES = 200
MANIFEST = "ablation.yaml"

# Named model components: a differing key belongs to the first component listing it.
COMPONENTS: dict[str, tuple[str, ...]] = {
    "los": ("channel.los", "channel.clutter_density", "channel.clutter_size_m", "channel.pl_floor_los_1m"),
    "shadowing": (
        "channel.shadowing",
        "channel.sigma_shared_db",
        "channel.sigma_los_db",
        "channel.sigma_nlos_db",
        "channel.decorrelation_m",
        "channel.grid_step_m",
    ),
    "fading": ("channel.fading",),
    "mobility": ("deployment.mobility",),
    "success": ("radio.success",),
    "retransmission": ("radio.retransmission",),
    "dl_interference": ("radio.dl_interference",),
    "chi": ("protocol.cadic.chi",),
    "sisa_ratio": ("protocol.sisa.ratio",),
    "sisa_pc_frames": ("protocol.sisa.power_control_frames",),
    "sisa_pc_noise": ("protocol.sisa.pc_noise",),
    "seq_greedy_interference": ("protocol.seq_greedy.interference",),
}

BASELINE = "baseline"
ALL = "all"


def ignored() -> tuple[str, ...]:
    """The keys that say how (or how much) to run, not what is modelled: every key with a study role
    (netsim/studies/identity.py), in schema order (read when asked: importing the verb stays light)."""
    return studies.keys(studies.MODEL)


# ---------------------------------------------------------------------------------------------
# Comparing two scenarios
# ---------------------------------------------------------------------------------------------


def flatten(data: Mapping, prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> ``{dotted.key: leaf}``; lists and tuples are leaves (compared whole)."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _resolved(sc) -> dict[str, Any]:
    """The modelled leaves of ``sc`` (its :data:`~netsim.studies.MODEL` identity), flattened."""
    return flatten(identity(sc, studies.MODEL))


def diff(a, b) -> dict[str, tuple[Any, Any]]:
    """``{dotted key: (value in A, value in B)}`` for every modelled leaf where the scenarios differ."""
    fa, fb = _resolved(a), _resolved(b)
    keys = [*fa, *(k for k in fb if k not in fa)]
    return {k: (fa.get(k), fb.get(k)) for k in keys if fa.get(k) != fb.get(k)}


@dataclass(frozen=True)
class Component:
    """A named model component and the differing keys it switches: ``changes[key] = (A, B)``."""

    name: str
    changes: dict[str, tuple[Any, Any]]

    def describe(self, side: int = 1) -> str:
        """``key=value, ...`` with the values of A (side 0) or B (side 1)."""
        from netsim.analysis.verbs.ablate import fmt_value

        return ", ".join(f"{k}={fmt_value(v[side])}" for k, v in self.changes.items())


def components(a, b) -> list[Component]:
    """The differing keys of A and B grouped into named components, in :data:`COMPONENTS` order, then
    any other differing key as a component named by the key itself."""
    d = diff(a, b)
    out: list[Component] = []
    taken: set[str] = set()
    for name, keys in COMPONENTS.items():
        changes = {k: d[k] for k in keys if k in d}
        if changes:
            out.append(Component(name, changes))
            taken.update(changes)
    for k in d:
        if k not in taken:
            out.append(Component(k, {k: d[k]}))
    return out


@dataclass
class Variant:
    """One row group of the ablation: A with ``switched`` components set to B's values."""

    name: str  # also the run directory name under OUT
    switched: list[Component] = field(default_factory=list)
    scenario: Any = None

    @property
    def description(self) -> str:
        if not self.switched:
            return "A as given"
        if self.name == ALL:
            return "every component switched (= B's model)"
        return "; ".join(c.describe(1) for c in self.switched)


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    node = data
    parts = dotted.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def variants(
    a,
    b,
    episodes: int = DEFAULT_EPISODES,
    protocols: Sequence[str] | None = None,
    comps: Sequence[Component] | None = None,
) -> list[Variant]:
    """Baseline A, each component switched to B on its own, and all switched at once (omitted when
    there is only one component: it would repeat the single switch). Every variant scenario has A's
    seed, ``episodes`` episodes and the protocols (default A's)."""
    from netsim.protocols import PROTOCOLS
    from netsim.scenario import config

    comps = components(a, b) if comps is None else list(comps)
    protos = list(protocols) if protocols else list(a.protocols)
    for p in protos:
        if p not in PROTOCOLS:
            raise UserError(f"--protocols: unknown protocol {p!r} (known: {', '.join(PROTOCOLS.names())})")
    if len(set(protos)) != len(protos):
        raise UserError("--protocols: a protocol is listed twice")
    base = a.model_dump(mode="json")
    plan: list[tuple[str, list[Component]]] = [(BASELINE, [])] + [(c.name, [c]) for c in comps]
    if len(comps) > 1:
        plan.append((ALL, comps))
    out = []
    for name, switched in plan:
        data = files.load_yaml(files.dump_yaml(base))  # deep copy of plain data
        for c in switched:
            for key, (_, vb) in c.changes.items():
                _set_dotted(data, key, vb)
        data["name"] = f"{a.name}-ablate-{name}"
        data["episodes"] = int(episodes)
        data["protocols"] = protos
        label = "A" if name == BASELINE else f"variant {name}"
        try:
            sc = config.Scenario.model_validate(data)
        except Exception as exc:  # pydantic ValidationError: the combination is not a valid scenario
            errors = exc.errors() if hasattr(exc, "errors") else [{"loc": (), "msg": str(exc)}]
            first = errors[0]
            where = ".".join(str(p) for p in first.get("loc", ())) or "(top level)"
            raise UserError(
                f"{label}: switching to B's values gives an invalid scenario ({where}: {first.get('msg')})"
            ) from None
        out.append(Variant(name, list(switched), sc))
    return out


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------


@dataclass
class AblationResult:
    out: Path
    a: Any
    b: Any
    components: list[Component]
    variants: list[Variant]
    protocols: list[str]
    cost_rows: list[dict]
    ranking_rows: list[dict]


def run(
    a,
    b,
    out: str | Path,
    episodes: int = DEFAULT_EPISODES,
    protocols: Sequence[str] | None = None,
    workers: int | None = None,
    executor: str = "local",
    progress: bool = True,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    log=None,
    reuse: Sequence[str | Path] = (),
) -> AblationResult:
    """Run (or resume) every variant of A vs B into ``out/<variant>/`` and build both tables.

    ``a``, ``b``: validated scenarios. ``log``: where the per-variant progress lines go (default
    stderr; None output when ``progress`` is False). ``reuse``: finished runs whose rows a variant
    takes instead of simulating them when one holds its model, seed, episodes and protocols
    (:func:`netsim.studies.seed_point`: e.g. the baseline from a longer run of A); the tables are
    the same either way."""
    from netsim.analysis.verbs.ablate import cost_rows, ranking_rows, write_tables

    comps = components(a, b)
    if not comps:
        raise UserError(
            f"the two scenarios model the same thing (they differ at most in {', '.join(ignored())}); nothing to ablate"
        )
    vs = variants(a, b, episodes, protocols, comps)
    from netsim.core import results

    for source in reuse:
        if not results.is_finished(source):
            raise UserError(f"--reuse {source}: not a finished run directory")
    out = Path(out)
    manifest = studies.Manifest(out / MANIFEST)
    doc = _manifest(a, b, comps, vs)
    # stopped before a variant ran: nothing made here is left
    with studies.open_study(out, "ablate", manifest, doc, _refusal(out)) as made:
        for v in vs:
            studies.check_point(out, v.name, v.scenario)
        say = (log or sys.stderr).write if progress else (lambda s: None)
        for i, v in enumerate(vs, 1):
            say(f"[{i}/{len(vs)}] {v.name}: {v.description}\n")
            taken = next((src for src in reuse if studies.seed_point(out, v.name, v.scenario, src)), None)
            if taken is not None:
                say(f"[{i}/{len(vs)}] {v.name}: its {v.scenario.episodes} episodes taken from {taken}\n")
            elif v.name != BASELINE:
                shared = _from_baseline(out, v, workers, executor, progress)
                if shared:
                    say(f"[{i}/{len(vs)}] {v.name}: {', '.join(shared)} as in the baseline (taken from it)\n")
            info = studies.run_point(
                out, v.name, v.scenario, reuse=False, workers=workers, executor=executor, progress=progress
            )
            say(
                f"[{i}/{len(vs)}] {v.name}: {info.episodes_run} episodes run, {info.episodes_resumed} "
                f"resumed, {info.seconds:.1f} s\n"
            )
            made.keep()
        protos = list(vs[0].scenario.protocols)
        crows = cost_rows(out, vs, protos, confidence=confidence, n_resamples=n_resamples)
        rrows = ranking_rows(out, vs, protos, confidence=confidence, n_resamples=n_resamples, baseline=BASELINE)
        result = AblationResult(out, a, b, comps, vs, protos, crows, rrows)
        write_tables(result, confidence)
    return result


def _from_baseline(out: Path, v: Variant, workers: int | None, executor: str, progress: bool) -> list[str]:
    """Fill the new variant ``OUT/<v>`` from the baseline where they agree: the protocols whose rows
    the baseline holds (the variant switches only sections they do not read) are taken from it, the
    others simulated alone (in ``OUT/.<v>.rest``, removed after). Returns the protocols taken (none:
    nothing done, the variant runs whole)."""
    import shutil

    base, protos = out / BASELINE, list(v.scenario.protocols)
    shared = [p for p in protos if studies.holds(base, v.scenario, [p])]
    d = out / v.name
    if not shared or (d.exists() and any(d.iterdir())):
        return []
    rest = [p for p in protos if p not in shared]
    sources: list[tuple[Path, list[str]]] = [(base, shared)]
    label = f".{v.name}.rest"
    if rest:
        sub = type(v.scenario).model_validate(dict(v.scenario.model_dump(mode="json"), protocols=rest))
        studies.run_point(out, label, sub, workers=workers, executor=executor, progress=progress)
        sources.append((out / label, rest))
    if not studies.seed_point(out, v.name, v.scenario, *sources):  # pragma: no cover - holds() said they do
        return []
    shutil.rmtree(out / label, ignore_errors=True)
    return shared


def _manifest(a, b, comps: Sequence[Component], vs: Sequence[Variant]) -> dict:
    """ablation.yaml: the ablation's plan (what two invocations must share to continue one ablation;
    the variants' episodes and protocols are checked on their run directories)."""
    return {
        "a": a.name,
        "b": b.name,
        "seed": a.seed,
        "components": {c.name: {k: {"a": va, "b": vb} for k, (va, vb) in c.changes.items()} for c in comps},
        "variants": [v.name for v in vs],
    }


def _refusal(out: Path) -> Refusal:
    def refusal(old: dict, key: str) -> str:
        return f"--out {out}: holds another ablation (its {MANIFEST} differs in {key}); choose another --out"

    return refusal


def print_tables(result: AblationResult, fmt: str, confidence: float = 0.95) -> None:
    """The tables of ``result`` on stdout (``fmt``: table, csv or markdown)."""
    from netsim.analysis.verbs.ablate import fmt_value, render_costs, render_ranking

    if fmt == "table":
        print("\nComponents switched from A to B")
        for c in result.components:
            print(
                f"  {c.name}: "
                + ", ".join(f"{k} {fmt_value(va)} -> {fmt_value(vb)}" for k, (va, vb) in c.changes.items())
            )
        print("\nFinite-horizon control cost and packet error rates, per variant")
        print(render_costs(result.cost_rows, fmt, confidence))
        if result.ranking_rows:
            print("CADIC against SISA (paired, common episodes)")
            print(render_ranking(result.ranking_rows, fmt, confidence))
    else:
        print(render_costs(result.cost_rows, fmt, confidence))
        if result.ranking_rows:
            print()
            print(render_ranking(result.ranking_rows, fmt, confidence))
    print(f"-> {result.out}/ablation.csv, ablation.md")
