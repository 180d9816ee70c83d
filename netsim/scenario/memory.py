"""Peak memory of a run, estimated from the scenario before anything is allocated, and the check
that refuses a run that cannot fit (``netsim validate`` and ``netsim run``; ``--force`` overrides).

The dominant arrays are per lane and per link, block by block: the world's gains (R, N, N, L, K)
float32 for UL and DL, their block-major copies (R, L, K, N, N) and the two fading states (a few
(R, N·N·L·K) float32 buffers each), plus the SISA power-control work arrays; a large hall or a
fine shadowing grid adds the shadowing fields (R, n²) float64 on the n × n grid and their circulant
embedding (m × m, m ≈ 2 n). With E = R·N²·L·K link-block elements of one batch of R lanes, one
worker's peak is

    INTERPRETER + FIXED + E · (PER_ELEMENT + Σ_protocols p.memory_per_element) + N²·L·K · SHARED
                + R · n² · 8 + m² · EMBEDDING

where each protocol class declares its ``memory_per_element`` (``netsim.protocols.base.Protocol``: 0.5 B by
default; SISA, SISA+PC and CGC 12, WMMSE 36).

Calibration: peak RSS (``resource.getrusage(RUSAGE_SELF).ru_maxrss``) of a subprocess running one
12-frame batch (Rayleigh fading, the paper's L = K = 3), at N = 10…200, R = 4…64, with all eight
protocols and with single ones (2026-12-16, this project's 2-core machine). Above 100 MB of
simulation arrays the estimate is within 12 % of the measured peak (typically 2 %); below, it
overestimates by up to 60 % (a few MB: allocator and SimPy overheads). The authors' dB-domain
fading needs about 15 % less than estimated. The shadowing terms were measured on a 300 m hall
with a 0.5 m grid (n = 601) at R = 4 and 32: within 15 %.

The sparse interference (``channel.source: sparse``, docs/MODEL.md §5.7) keeps the dense gains
(R, N, N, L, K) that the medium and the protocols read, and the fading state only of the kept links:
how many are kept is known only once the shadowing is drawn, so the estimate takes all of them (at the
paper's density and -20 dB nearly every link is kept up to N = 200) and adds SPARSE_REFRESH per element
for a refresh (the kept states copied while the new list is built, the N x N selection arrays).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from netsim.core.errors import UserError

INTERPRETER = 205 * 2**20  # bytes: Python with numpy, scipy, simpy, pydantic and the protocols imported
FIXED = 20 * 2**20  # bytes per batch, independent of N and R
PER_ELEMENT = 88  # bytes per link-block element of the world (gains, copies, fading state, temporaries)
SHARED = 137  # bytes per N²·L·K element, not per lane
EMBEDDING = 48  # bytes per element of the m x m circulant embedding of the shadowing grid
SPARSE_REFRESH = 8  # bytes per element a refresh of the sparse interference adds at its peak


def per_protocol(name: str) -> float:
    """Bytes per link-block element the network of protocol ``name`` adds: its class's
    ``memory_per_element`` (the base class's for a name not registered)."""
    from netsim.protocols import PROTOCOLS
    from netsim.protocols.base import Protocol

    return float((PROTOCOLS.get(name) if name in PROTOCOLS else Protocol).memory_per_element)


@dataclass(frozen=True)
class Estimate:
    """Peak resident memory of a run, in bytes; ``lanes`` per batch, ``workers`` processes."""

    bytes: int
    per_worker: int
    lanes: int
    workers: int


def batch_bytes(
    n_subnets: int,
    n_subbands: int,
    blocks: int,
    lanes: int,
    protocols,
    grid_points: int = 31,
    sparse: bool = False,
    devices: int = 1,
) -> int:
    """Simulation arrays of one batch of ``lanes`` lanes, in bytes (without the interpreter);
    ``grid_points``: n of the n x n shadowing grid; ``sparse``: the sparse interference is on;
    ``devices``: M pairs per subnetwork (M gain tensors and mini-slots: counted M times over)."""
    nn = n_subnets * n_subnets * n_subbands * blocks * devices
    per_element = PER_ELEMENT + sum(per_protocol(p) for p in protocols)
    per_element += SPARSE_REFRESH if sparse else 0
    m = 2 * max(grid_points - 1, 1)
    shadowing = lanes * grid_points * grid_points * 8 + m * m * EMBEDDING
    return int(FIXED + lanes * nn * per_element + nn * SHARED + shadowing)


def grid_points(sc) -> int:
    """n of the n x n shadowing grid covering the hall (as netsim.physics.channel.grid_points)."""
    return math.ceil(sc.deployment.factory_size_m / sc.channel.grid_step_m - 1e-9) + 1


def estimate(sc, workers: int | None = None, lanes: int | None = None, protocols=None) -> Estimate:
    """Peak memory of ``netsim run`` of scenario ``sc`` on ``workers`` local processes (default: all
    cores, as the runner). ``lanes``: lanes per batch (default min(batch, episodes));
    ``protocols``: the networks of a batch (default the scenario's)."""
    lanes = lanes or min(sc.batch, sc.episodes)
    n_batches = max(1, -(-sc.episodes // lanes))
    workers = max(1, min(workers or os.cpu_count() or 1, n_batches))
    per_worker = INTERPRETER + batch_bytes(
        sc.deployment.n_subnets,
        sc.radio.n_subbands,
        sc.radio.blocks_per_subband,
        lanes,
        sc.protocols if protocols is None else protocols,
        grid_points(sc),
        sc.channel.source == "sparse",
        sc.deployment.devices_per_subnet,
    )
    main = INTERPRETER if workers > 1 else 0  # the parent process that commits the batches
    return Estimate(main + workers * per_worker, per_worker, lanes, workers)


def available_bytes() -> int | None:
    """Memory available to a new process: MemAvailable of /proc/meminfo, else free physical pages."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def human(n: float) -> str:
    """Bytes in binary units, e.g. '1.5 GiB'."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def check(
    sc,
    workers: int | None = None,
    force: bool = False,
    available: int | None = None,
    lanes: int | None = None,
    protocols=None,
) -> Estimate:
    """Raise :class:`UserError` if the run's estimated peak memory (:func:`estimate`) exceeds the
    memory available (``available`` bytes, default :func:`available_bytes`), unless ``force``."""
    est = estimate(sc, workers, lanes, protocols)
    avail = available_bytes() if available is None else available
    if force or avail is None or est.bytes <= avail:
        return est
    raise UserError(
        f"deployment.n_subnets = {sc.deployment.n_subnets}, batch = {est.lanes} lanes x {est.workers} "
        f"worker(s): the run needs about {human(est.bytes)} of memory, {human(avail)} available; "
        f"lower batch, --workers or n_subnets, or pass --force"
    )
