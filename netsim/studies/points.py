"""The point runs of a study: ordinary run directories ``OUT/<label>/`` (netsim/results.py), each
refused if it holds another run, reused when finished, resumed where its runner stopped."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from netsim.errors import UserError
from netsim.studies.identity import RUN, identity


def check_point(out: str | Path, label: str, sc: Any) -> None:
    """One-line UserError if ``OUT/label`` holds a run other than the validated scenario ``sc`` (its
    scenario.yaml has another :func:`~netsim.studies.identity.identity`); nothing if it holds none."""
    from netsim import config, results  # pyarrow: only when a study runs (netsim --help stays light)

    d = Path(out) / label
    if not (d / results.SCENARIO_YAML).exists():
        return
    old = config.build(results.read_scenario(d), str(d / results.SCENARIO_YAML))
    if identity(old, RUN) != identity(sc, RUN):
        raise UserError(f"--out {out}: {label} holds a different run (its scenario.yaml differs)")


def run_point(
    out: str | Path,
    label: str,
    sc: Any,
    *,
    reuse: bool = True,
    workers: int | None = None,
    executor: str = "local",
    progress: bool = True,
):
    """Run (or resume) the point ``OUT/label`` of scenario ``sc``: checked (:func:`check_point`), then
    None if ``reuse`` and it is finished, else the runner's :class:`~netsim.runner.RunInfo` (a finished
    run given to the runner is resumed with nothing left to simulate)."""
    from netsim import results, runner

    check_point(out, label, sc)
    d = Path(out) / label
    if reuse and results.is_finished(d, sc.episodes):
        return None
    return runner.run(sc, d, workers=workers, executor=executor, trace=False, progress=progress)
