"""``netsim capacity SCENARIO --n LO:HI:STEP --target 'failed<=0.001' [...]``: the density capacity of
each protocol, the largest N (subnetworks) at which it meets every target.

The search: every grid N (LO, LO+STEP, ... <= HI) runs with every protocol; then, for each
protocol, bisection between its last passing and its first failing grid N until the two are adjacent.
Each evaluated N is an ordinary run directory ``OUT/n=N/`` holding every protocol still searched at
that N and the targets' reference protocols (``K*PROTO`` bounds), all on the scenario's seed: every
protocol at one N sees the same episodes (common random numbers), and a protocol's results do not
depend on which others run beside it. A later N that needs a protocol not yet run there gets
``OUT/n=N-2/`` (same seed, same episodes). The pass rule (the upper end of each interval) and the
targets: :mod:`netsim.analysis.verbs.capacity`.

Capacity is monotone in N by assumption. The capacity reported is the largest passing N below the
FIRST failing grid N (bisected); a grid N above that failure that passes again is named in a warning
and in capacity.csv's ``non_monotone`` column, and does not raise the capacity. A protocol that passes
at HI has capacity "at least HI"; one that fails at LO has none ("below grid": lower LO).

Resumable: ``OUT/capacity.yaml`` records the search (scenario, targets, grid, protocols, episodes,
seed, interval settings). Re-running the same command replays the search, reusing every finished N
and resuming an unfinished one where its runner stopped; a different search in the same OUT is
refused in one line. Outputs (:func:`netsim.analysis.verbs.capacity.write`): capacity.csv, capacity.md, points.csv,
capacity.png.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from netsim import studies
from netsim.core import results
from netsim.core.errors import UserError
from netsim.scenario import config
from netsim.studies.identity import identity, recorded
from netsim.studies.manifest import Refusal

__all__ = ["parse_range", "parse_ratio", "ProtocolSearch", "CapacityResult", "search", "PointRunner", "run"]

MANIFEST = "capacity.yaml"
# evaluate(N, protocols) -> (directory label, the plants columns of those protocols at N)
Evaluate = Callable[[int, Sequence[str]], tuple[str, Mapping[str, np.ndarray]]]


def parse_range(text: str) -> list[int]:
    """``--n LO:HI:STEP`` -> [LO, LO+STEP, ..., <= HI] (HI included when on the step; ``LO:HI`` has step 1;
    ``N`` alone is one point).
    One-line :class:`UserError` for anything but whole numbers with 1 <= LO <= HI and STEP >= 1."""
    parts = [s.strip() for s in str(text).split(":")]
    if not 1 <= len(parts) <= 3:
        raise UserError(f"--n {text}: expected LO:HI:STEP, e.g. 10:40:5")
    try:
        values = [int(s) for s in parts]
    except ValueError:
        raise UserError(f"--n {text}: expected whole numbers LO:HI:STEP, e.g. 10:40:5") from None
    if len(values) == 3:
        lo, hi, step = values
    else:
        lo, hi, step = values[0], values[-1], 1
    if lo < 1:
        raise UserError(f"--n {text}: N must be at least 1")
    if hi < lo:
        raise UserError(f"--n {text}: the range is empty or decreasing (HI {hi} < LO {lo})")
    if step < 1:
        raise UserError(f"--n {text}: STEP must be at least 1")
    return list(range(lo, hi + 1, step))


def parse_ratio(text: str, protocols: Sequence[str]) -> tuple[str, str]:
    """``--ratio A/B`` -> (A, B), both among the searched ``protocols``."""
    a, sep, b = (s.strip() for s in str(text).partition("/"))
    if not sep or not a or not b:
        raise UserError(f"--ratio {text}: expected A/B, e.g. cadic/sisa")
    for p in (a, b):
        if p not in protocols:
            raise UserError(f"--ratio {text}: {p} is not a searched protocol (--protocols {','.join(protocols)})")
    return a, b


@dataclass
class ProtocolSearch:
    """The search of one protocol: ``trail`` (every (N, passed) in the order evaluated), the bounds
    ``last_pass`` and ``first_fail`` (None when missing), ``non_monotone`` (grid N above the first
    failure that passed)."""

    trail: list[tuple[int, bool]] = field(default_factory=list)
    last_pass: int | None = None
    first_fail: int | None = None
    non_monotone: list[int] = field(default_factory=list)

    @property
    def status(self) -> str:
        if self.first_fail is None:
            return "at least"
        return "below grid" if self.last_pass is None else "bracketed"

    @property
    def open(self) -> bool:
        """Still to bisect: both bounds known and not adjacent."""
        return self.last_pass is not None and self.first_fail is not None and self.first_fail - self.last_pass > 1


@dataclass
class CapacityResult:
    """A finished search: ``metrics`` (N -> protocol -> :func:`netsim.analysis.verbs.capacity.point_metrics` row),
    ``dirs`` (N -> protocol -> the run directory label it came from), ``searches`` (protocol ->
    :class:`ProtocolSearch`), ``calls`` (every (N, protocols) evaluated, in order), ``warnings``."""

    grid: list[int]
    protocols: list[str]
    targets: list
    references: list[str]
    metrics: dict[int, dict[str, dict]] = field(default_factory=dict)
    dirs: dict[int, dict[str, str]] = field(default_factory=dict)
    searches: dict[str, ProtocolSearch] = field(default_factory=dict)
    calls: list[tuple[int, list[str]]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    confidence: float = 0.95
    name: str = ""
    episodes: int = 0
    seed: int = 0
    out: Path = Path(".")


def search(
    grid: Sequence[int],
    protocols: Sequence[str],
    targets: Sequence,
    evaluate: Evaluate,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    say: Callable[[str], Any] | None = None,
    stop_at_failure: bool = False,
) -> CapacityResult:
    """Grid, then bisection (module docstring) of every protocol in ``protocols`` against ``targets``
    (:class:`netsim.analysis.verbs.capacity.Target`), calling ``evaluate`` once per new (N, protocols) and never for
    a protocol already known at N. ``say``: where the per-point lines and warnings go.
    ``stop_at_failure``: a protocol is not run at grid N above its first failing one, and the grid stops
    once every protocol has failed (fewer runs; a protocol passing again up there is not seen)."""
    from netsim.analysis.verbs import capacity as cap

    say = say or (lambda s: None)
    refs = list(dict.fromkeys(t.ref for t in targets if t.ref is not None))
    metric_names = list(dict.fromkeys(t.metric for t in targets))
    res = CapacityResult(list(grid), list(protocols), list(targets), refs, confidence=confidence)
    res.searches = {p: ProtocolSearch() for p in protocols}

    def ensure(n: int, protos: Sequence[str], phase: str) -> dict[str, bool]:
        at = res.metrics.setdefault(n, {})
        need = [p for p in dict.fromkeys([*protos, *refs]) if p not in at]
        label = ""
        if need:
            label, plants = evaluate(n, need)
            at.update(cap.point_metrics(plants, need, metric_names, confidence, n_resamples))
            res.dirs.setdefault(n, {}).update({p: label for p in need})
            res.calls.append((n, need))
        verdicts = {p: all(v["pass"] for v in cap.verdict(at, p, targets)) for p in protos}
        for p, ok in verdicts.items():
            res.searches[p].trail.append((n, ok))
        shown = ", ".join(f"{p} {'pass' if ok else 'FAIL'}" for p, ok in verdicts.items())
        say(f"{phase} N={n}{f' ({label})' if label else ''}: {shown}\n")
        return verdicts

    for i, n in enumerate(grid, 1):
        active = [p for p in protocols if not (stop_at_failure and not all(ok for _, ok in res.searches[p].trail))]
        if not active:
            say(f"grid: every protocol failed below N={n}; the grid stops (--stop-at-failure)\n")
            break
        ensure(n, active, f"grid {i}/{len(grid)}")
    for p in protocols:
        s = res.searches[p]
        passed = dict(s.trail)
        fails = [n for n in grid if n in passed and not passed[n]]
        if not fails:
            s.last_pass = grid[-1]
            continue
        s.first_fail = fails[0]
        below = [n for n in grid if n < fails[0]]
        s.last_pass = below[-1] if below else None
        s.non_monotone = [n for n in grid if n > fails[0] and passed.get(n, False)]
        if s.non_monotone:
            w = (
                f"warning: {p} passes at N={','.join(map(str, s.non_monotone))} after failing at N={fails[0]}; "
                f"capacity is taken below the first failure (monotone assumed)"
            )
            res.warnings.append(w)
            say(w + "\n")
    step = 0
    while True:
        mids = {p: (s.last_pass + s.first_fail) // 2 for p, s in res.searches.items() if s.open}  # type: ignore[operator]
        if not mids:
            break
        step += 1
        for n in sorted(set(mids.values())):
            for p, ok in ensure(n, [p for p in protocols if mids.get(p) == n], f"bisect {step}").items():
                s = res.searches[p]
                if ok:
                    s.last_pass = n
                else:
                    s.first_fail = n
    return res


# ---------------------------------------------------------------------------------------------
# Running the points
# ---------------------------------------------------------------------------------------------


class PointRunner:
    """The :data:`Evaluate` of a real search: each call runs (or reuses, or resumes) ``OUT/n=N/`` with
    the given protocols and returns its plants. ``points``: (N, label, protocols) of every call."""

    def __init__(self, base_data: dict, name: str, out: Path, workers=None, executor="local", progress=True, say=None):
        self.base_data, self.name, self.out = base_data, name, Path(out)
        self.workers, self.executor, self.progress = workers, executor, progress
        self.say = say or (lambda s: None)
        self.points: list[tuple[int, str, list[str]]] = []

    def scenario(self, n: int, protocols: Sequence[str], label: str = ""):
        """The validated scenario of one point (``label`` names it: NAME-LABEL)."""
        data = config.apply_overrides(self.base_data, {"deployment.n_subnets": n, "protocols": list(protocols)})
        data = dict(data, name=f"{self.name}-{label or f'n={n}'}")
        return config.build(data, f"N={n}")

    def __call__(self, n: int, protocols: Sequence[str]) -> tuple[str, Mapping[str, np.ndarray]]:
        k = 1 + sum(1 for m, _, _ in self.points if m == n)
        label = f"n={n}" if k == 1 else f"n={n}-{k}"
        self.points.append((n, label, list(protocols)))
        sc = self.scenario(n, protocols, label)
        d = self.out / label
        head = f"N={n} ({label}: {','.join(protocols)})"
        studies.check_point(self.out, label, sc)
        if results.is_finished(d, sc.episodes):
            self.say(f"{head}: finished, reused\n")
        else:
            self.say(f"{head}: running {sc.episodes} episodes\n")
            info = studies.run_point(
                self.out, label, sc, reuse=False, workers=self.workers, executor=self.executor, progress=self.progress
            )
            self.say(
                f"{head}: {info.episodes_run} episodes run, {info.episodes_resumed} resumed, {info.seconds:.1f} s\n"
            )
        return label, results.read_columns(d / results.PLANTS)


def _manifest(
    base, name: str, grid, protocols, targets, confidence: float, n_resamples: int, stop_at_failure: bool
) -> dict:
    return {
        "scenario": name,
        "stop_at_failure": stop_at_failure,
        "targets": [t.text for t in targets],
        "episodes": base.episodes,
        "protocols": list(protocols),
        "grid": list(grid),
        "seed": base.seed,
        "confidence": confidence,
        "resamples": n_resamples,
        "base": identity(base),
    }


def _refusal(out: Path) -> Refusal:
    def refusal(old: dict, key: str) -> str:
        what = "the scenario's settings" if key == "base" else key
        return f"--out {out}: holds another capacity search (its {MANIFEST} differs in {what}); choose another --out"

    return refusal


def run(
    base,
    grid: Sequence[int],
    targets: Sequence,
    out: str | Path,
    base_data: dict | None = None,
    protocols: Sequence[str] | None = None,
    ratios: Sequence[tuple[str, str]] = (),
    workers: int | None = None,
    executor: str = "local",
    progress: bool = True,
    force: bool = False,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    stop_at_failure: bool = False,
    log=None,
) -> CapacityResult:
    """Search (or resume the search of) the capacity of ``protocols`` (default: the scenario's) over the
    validated scenario ``base`` into ``out`` and write capacity.yaml, capacity.csv, capacity.md,
    points.csv and capacity.png. Every grid point is validated (schema, memory at the largest N) before
    anything runs."""
    from netsim.analysis.verbs import capacity as cap
    from netsim.scenario import memory

    protocols = list(protocols or base.protocols)
    if base.episodes < 2:
        raise UserError("--episodes: the intervals need at least 2 episodes per N")
    refs = list(dict.fromkeys(t.ref for t in targets if t.ref is not None))
    everyone = list(dict.fromkeys([*protocols, *refs]))
    data = base.model_dump(mode="json") if base_data is None else base_data
    say = (log or sys.stderr).write if progress else (lambda s: None)
    out = Path(out)
    runner_ = PointRunner(data, base.name, out, workers, executor, progress, say)
    for n in grid:  # schema errors name N; memory grows with N: the largest is the check
        sc = runner_.scenario(n, everyone)
    memory.check(sc, workers=workers, force=force)
    for t in targets:
        if t.metric != "failed" or t.ref is not None:
            continue
        zero = {n: cap.zero_failure_bound(base.episodes, n, confidence) for n in grid}
        blind = [n for n in grid if not t.meets(zero[n], float(t.value))]
        if blind:
            which = "even at N = " + str(max(grid)) if blind[-1] == max(grid) else f"at N <= {blind[-1]}"
            say(
                f"warning: --target {t.text}: with {base.episodes} episodes and no failure the upper bound is "
                f"{zero[blind[-1]]:.3g} {which} (netsim/analysis/tails.py), so no such point can pass; more episodes "
                "lower it\n"
            )
    doc = _manifest(base, base.name, grid, protocols, targets, confidence, n_resamples, stop_at_failure)
    manifest = studies.Manifest(out / MANIFEST, key="search", read_as={"base": recorded})
    # kept from the first committed batch of a point on
    with studies.open_study(out, "capacity", manifest, doc, _refusal(out), record=lambda old: {"search": doc}):
        res = search(grid, protocols, targets, runner_, confidence, n_resamples, say, stop_at_failure)
        res.name, res.episodes, res.seed, res.out = base.name, base.episodes, base.seed, out
        points = [{"n": n, "dir": label, "protocols": ps} for n, label, ps in runner_.points]
        manifest.write({"search": doc, "points": points})
        cap.write(res, ratios)
    return res
