"""``netsim run --export-gains DIR``: write a run's subnetwork gains in the netsim tensor layout
(netsim/physics/tensor.py; docs/MODEL.md §4.6), so that ``channel.source: tensor`` with
``channel.tensor.path: DIR`` replays them and gives the run's own results.

DIR gets ``manifest.json`` (written once, before the first batch) and one ``episode-{e:07d}.npy`` per
episode, (F, 2, N, N, L, K) in ``channel.dtype``: each batch writes its lanes frame by frame into
memory-mapped temporary files (no (F, ...) array in memory) and renames them into place when the
batch ends, so a file exists only complete. A resumed run writes the episodes it simulates (the
batches committed before are not simulated again). Each worker process writes its own batches'
files, so with ``--executor dask://`` DIR must be a directory every Dask worker can write.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from netsim.core import files
from netsim.core.errors import UserError
from netsim.physics.tensor import FORMAT, MANIFEST, NETSIM_AXES, episode_file

__all__ = ["manifest", "prepare", "GainWriter"]

FLAG = "--export-gains"


def manifest(sc) -> dict:
    """The manifest of scenario ``sc``'s export: sizes, axes, dtype and where the gains come from."""
    return {
        "format": FORMAT,
        "layout": "netsim",
        "axes": list(NETSIM_AXES),
        "directions": ["ul", "dl"],
        "gain": "linear power gain rx <- tx: path loss x shadowing x fading, without transmit power",
        "n_subnets": sc.deployment.n_subnets,
        "n_subbands": sc.radio.n_subbands,
        "blocks_per_subband": sc.radio.blocks_per_subband,
        "frames": sc.frames,
        "episodes": sc.episodes,
        "dtype": sc.channel.dtype,
        "files": "episode-{episode:07d}.npy",
        "scenario": sc.name,
        "seed": sc.seed,
        "source": sc.channel.source,
    }


def prepare(directory: str | Path, sc) -> None:
    """Create ``directory`` (UserError naming --export-gains if it cannot be) and write its manifest;
    a directory holding another run's export (a different manifest) is refused; the temporary files a
    killed batch left are removed."""
    directory = Path(directory)
    files.prepare_dir(directory, FLAG)
    want = manifest(sc)
    p = directory / MANIFEST
    if p.exists():
        try:
            old = json.loads(p.read_text())
        except (OSError, ValueError):
            old = None
        if old != want:
            raise UserError(f"{FLAG} {directory}: holds other gains (its {MANIFEST} differs); choose another directory")
    else:
        files.atomic_write(p, json.dumps(want, indent=2))
    for stale in directory.glob(f"episode-*{files.TMP_MARK}*"):  # a killed batch's (its episodes run again)
        stale.unlink(missing_ok=True)


class GainWriter:
    """A :class:`netsim.engine.simulation.Simulation` observer writing each lane's gains.

    ``directory``: the export directory (prepared); ``sc``: the scenario; ``episodes`` (R,): the
    batch's episodes. Called at the end of every frame with the simulation: copies the world's
    ``gain_ul``, ``gain_dl`` (R, N, N, L, K) into row ``world.frame`` of each lane's file.
    :meth:`close` renames the files into place; :meth:`abort` removes them.
    """

    def __init__(self, directory: str | Path, sc, episodes: Sequence[int]):
        n, L, K = sc.deployment.n_subnets, sc.radio.n_subbands, sc.radio.blocks_per_subband
        shape = (sc.frames, 2, n, n, L, K)
        self.final = [episode_file(directory, e) for e in episodes]
        self.tmp = [files.temporary_name(p) for p in self.final]
        self.maps = [
            np.lib.format.open_memmap(t, mode="w+", dtype=np.dtype(sc.channel.dtype), shape=shape) for t in self.tmp
        ]

    def __call__(self, sim) -> None:
        w = sim.world
        for r, m in enumerate(self.maps):
            m[w.frame, 0] = w.gain_ul[r]
            m[w.frame, 1] = w.gain_dl[r]

    def close(self) -> None:
        """Flush and rename every lane's file into place."""
        for m in self.maps:
            m.flush()
        self.maps = []
        for t, p in zip(self.tmp, self.final):
            os.replace(t, p)

    def abort(self) -> None:
        """Remove the temporary files (a batch that failed)."""
        self.maps = []
        for t in self.tmp:
            with contextlib.suppress(FileNotFoundError):
                t.unlink()
