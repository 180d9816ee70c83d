"""``netsim plot RUN [RUN ...] [--out DIR]``: the figures of finished runs (netsim.analysis.figures.run_figures).

One run: its four figures, by default into ``RUN/figures/`` (what ``netsim run`` writes after a run).
Several runs, or the directory of a ``netsim sweep`` (its points, ``OUT/<key=value,...>/``, in grid
order, labelled by their directory names): the same four figures overlaid, by default into
``SWEEP/figures/`` for one sweep and ``figures-compare/`` in the current directory otherwise. Runs
are labelled by their directory names, or by their scenario names when the directory names repeat.
A directory that is not a finished run, or an unwritable ``--out``, is one line and exit code 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from netsim.commands.plot import COMPARE_DIR  # the verb states its default once
from netsim.core import files, results
from netsim.core.errors import UserError


def _warn(message: str) -> None:
    print(f"netsim: {message}", file=sys.stderr)


def check_run(directory: Path) -> None:
    """Refuse (UserError) a directory that is not a finished run, naming what is missing."""
    results.require(directory)


def sweep_points(directory: Path) -> list[Path] | None:
    """The point directories of the sweep in ``directory`` (its sweep.yaml), or None if it is not one."""
    from netsim.studies.sweep import MANIFEST

    manifest = directory / MANIFEST
    if not manifest.is_file() or (directory / results.PLANTS).exists():
        return None
    try:
        doc = yaml.safe_load(manifest.read_text(encoding="utf-8")) or {}
        return [directory / str(p["dir"]) for p in doc["points"]]
    except (OSError, yaml.YAMLError, UnicodeDecodeError, KeyError, TypeError):
        raise UserError(f"{manifest}: unreadable sweep manifest") from None


def expand(directories: list[Path]) -> tuple[list[Path], bool]:
    """The run directories named (a sweep's directory standing for its points), each checked;
    and whether the list was one sweep."""
    runs: list[Path] = []
    for d in directories:
        points = sweep_points(d)
        runs.extend(points if points is not None else [d])
    for d in runs:
        check_run(d)
    one_sweep = len(directories) == 1 and runs != directories
    return runs, one_sweep


def load_runs(directories: list[Path]):
    """The runs (netsim.analysis.figures.run_figures.Run), labelled for an overlay."""
    from netsim.analysis.figures import run_figures

    runs = []
    for d in directories:
        try:
            runs.append(run_figures.load(d))
        except Exception as exc:  # unreadable files of a run that looked finished
            raise UserError(f"{d}: cannot read the run ({type(exc).__name__}: {' '.join(str(exc).split())})") from None
    if len(runs) > 1:
        labels = run_figures.labels_for(directories, [str(r.info.get("scenario", "")) for r in runs])
        for r, label in zip(runs, labels):
            r.label = label
    return runs


def draw(directories: list[Path], out: Path | None = None) -> list[Path]:
    """Figures of the runs in ``directories`` into ``out`` (defaults: see the module docstring)."""
    from netsim.analysis.figures import run_figures

    dirs, one_sweep = expand(directories)
    if out is None:
        if len(dirs) == 1:
            out = dirs[0] / results.FIGURES_DIR
        elif one_sweep:
            out = directories[0] / results.FIGURES_DIR
        else:
            out = Path(COMPARE_DIR)
    runs = load_runs(dirs)
    with files.output_dir(out):
        return run_figures.write_figures(runs, out, _warn, progress=None)  # a bar on a terminal


def after_run(directory: Path) -> None:
    """What ``netsim run`` calls after its tables: the run's figures into RUN/figures/. Any failure
    is one warning line; the run has succeeded whatever happens here."""
    try:
        from netsim.analysis.figures import run_figures

        run_figures.write_figures(load_runs([directory]), directory / results.FIGURES_DIR, _warn)
    except Exception as exc:
        _warn(f"warning: figures not written ({type(exc).__name__}: {' '.join(str(exc).split())})")
