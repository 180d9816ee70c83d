"""Radio layer: noise, SINR, finite-blocklength BLER and packet-success draws.

Paper: Preliminaries / Communication Model (eqs. errormodel, errorindicatorblock,
errorindicatorsubbands), In-Factory Subnetwork Control System Model / The SINR Model (eq. SINR),
Simulation Settings (Table "Simulation parameters"); docs/MODEL.md §5 and §11.

Conventions
-----------
* Every array carries a leading replication axis ``R`` ("lanes").
* Gains are rx-major: ``gain[r, i, j, l, k]`` is the linear power gain from transmitter ``j`` to
  receiver ``i`` on sub-band ``l``, channel block ``k``; the own link is ``i == j``.
* Powers are in watts (linear), SINR is linear (not dB).

Pure numpy / scipy: no simpy here.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, overload

import numpy as np
from pydantic import Field
from scipy.special import ndtr

from netsim.core.registry import Registry
from netsim.core.schema import Section

_LOG2E = 1.0 / math.log(2.0)
SUCCESS = Registry("packet success model", builtins=("netsim.physics.radio",))  # per_block, per_packet (below)


# --------------------------------------------------------------------------------------------
# Parameters and unit helpers
# --------------------------------------------------------------------------------------------
def dbm_to_w(dbm: np.ndarray | float) -> np.ndarray | float:
    """Power in dBm -> watts: ``10 ** ((dBm - 30) / 10)``. Scalars in, float out."""
    out = 10.0 ** ((np.asarray(dbm, dtype=float) - 30.0) / 10.0)
    return float(out) if out.ndim == 0 else out


def w_to_dbm(w: np.ndarray | float) -> np.ndarray | float:
    """Power in watts -> dBm: ``10 log10(W) + 30`` (``-inf`` for 0 W). Scalars in, float out."""
    with np.errstate(divide="ignore"):
        out = 10.0 * np.log10(np.asarray(w, dtype=float)) + 30.0
    return float(out) if out.ndim == 0 else out


class RadioParams(Section):
    """Scenario section ``radio`` (paper's Table "Simulation parameters"; docs/MODEL.md §5).

    ``success`` names a model in ``SUCCESS``. Packet sizes are stated in bytes; ``ul_bits`` and
    ``dl_bits`` give them in bits.
    """

    n_subbands: int = Field(3, gt=0, description="number of sub-bands L")
    blocks_per_subband: int = Field(3, gt=0, description="channel blocks per sub-band K")
    subcarriers_per_block: int = Field(12, gt=0, description="subcarriers in one channel block")
    scs_hz: float = Field(480e3, ge=1, le=1e9, description="subcarrier spacing", json_schema_extra={"unit": "Hz"})
    noise_figure_db: float = Field(
        10.0, ge=0, le=50, description="receiver noise figure", json_schema_extra={"unit": "dB"}
    )
    noise_psd_dbm_hz: float = Field(
        -174.0,
        ge=-200,
        le=-100,
        description="thermal noise power spectral density",
        json_schema_extra={"unit": "dBm/Hz"},
    )
    p_max_dbm: float = Field(
        0.0,
        ge=-100,
        le=60,
        description="maximum transmit power per device, before the split over blocks",
        json_schema_extra={"unit": "dBm"},
    )
    code_rate: float = Field(0.5, gt=0, le=1, description="code rate R_c")
    slot_s: float = Field(1e-4, gt=0, description="UL / DL air time tau", json_schema_extra={"unit": "s"})
    ul_bytes: int = Field(64, gt=0, description="UL (sensor) packet size D", json_schema_extra={"unit": "B"})
    dl_bytes: int = Field(32, gt=0, description="DL (control) packet size D", json_schema_extra={"unit": "B"})
    success: Annotated[str, SUCCESS.known] = Field("per_block", description="packet success model (a name in SUCCESS)")
    retransmission: bool = Field(
        False, description="an undelivered UL sample is sent again in the following frames until delivered or replaced"
    )
    dl_interference: Literal["delivered_ul", "ul_active"] = Field(
        "delivered_ul", description="DL transmitters: the APs whose UL was delivered, or every UL-active subnetwork"
    )
    ack: bool = Field(
        False,
        description="actuators acknowledge each delivered DL with an ACK in the next UL slot (on automatically for a "
        "protocol that needs it, e.g. chi: predicted_ack)",
    )
    ack_nack: bool = Field(
        False,
        description="with ACKs: the actuator also answers a DL it detected but could not decode (a NACK naming the "
        "control it still holds), so a missing answer means the answer was lost",
    )
    ack_slot_s: float = Field(
        3.125e-5,
        gt=0,
        description="air time of the ACK, after the UL data in the UL slot (default: one 14-symbol slot at 480 kHz)",
        json_schema_extra={"unit": "s"},
    )
    arithmetic: Literal["float64", "float32"] = Field(
        "float64",
        description="precision of the medium's BLER (its Q-function argument and the success decision), after an "
        "interference sum and SINR in the gains' dtype: float64 (every reference number) or float32 (opt-in, "
        "docs/MODEL.md §4.5.1; needs channel.dtype: float32)",
    )
    device_scheduling: Literal["minislot", "subband"] = Field(
        "minislot",
        description="with several devices per subnetwork (deployment.devices_per_subnet > 1): the AP gives each "
        "device a mini-slot of the slot in time (minislot) or a share of the granted sub-bands (subband)",
    )

    @property
    def ul_bits(self) -> int:
        """UL packet size in bits (512)."""
        return 8 * self.ul_bytes

    @property
    def dl_bits(self) -> int:
        """DL packet size in bits (256)."""
        return 8 * self.dl_bytes

    @property
    def block_bandwidth_hz(self) -> float:
        """B_block = subcarriers_per_block * scs (5.76 MHz)."""
        return self.subcarriers_per_block * self.scs_hz

    @property
    def noise_per_block_dbm(self) -> float:
        """Thermal noise per channel block in dBm: -174 + 10 log10(B_block) + NF = -96.4 dBm."""
        return self.noise_psd_dbm_hz + 10.0 * math.log10(self.block_bandwidth_hz) + self.noise_figure_db

    @property
    def noise_per_block_w(self) -> float:
        """Thermal noise per channel block in watts (about 2.29e-13 W)."""
        return float(dbm_to_w(self.noise_per_block_dbm))

    @property
    def p_max_w(self) -> float:
        """Maximum transmit power in watts (1 mW)."""
        return float(dbm_to_w(self.p_max_dbm))

    @property
    def channel_uses(self) -> float:
        """Pi = 2 B_block tau channel uses per block and slot (1152)."""
        return 2.0 * self.block_bandwidth_hz * self.slot_s

    @property
    def ack_channel_uses(self) -> float:
        """Pi_ack = 2 B_block tau_ack channel uses per block of the ACK (360)."""
        return 2.0 * self.block_bandwidth_hz * self.ack_slot_s

    @property
    def symbols_per_slot(self) -> int:
        """OFDM symbols in one UL / DL slot: tau scs 14 / 15 (14 symbols per 15 useful-symbol durations,
        the normal cyclic prefix; 44 for 0.1 ms at 480 kHz), rounded down."""
        return self._symbols(self.slot_s)

    @property
    def ack_symbols(self) -> int:
        """OFDM symbols in the ACK part: tau_ack scs 14 / 15, rounded down (14 for 31.25 us at 480 kHz)."""
        return self._symbols(self.ack_slot_s)

    def _symbols(self, duration_s: float) -> int:
        """OFDM symbols (normal cyclic prefix) in ``duration_s`` s at ``scs_hz``, rounded down."""
        return int(math.floor(duration_s * self.scs_hz * 14.0 / 15.0 + 1e-9))

    def ack_minislots_error(self, M: int) -> str | None:
        """With ACKs and M > 1 mini-slots: why the ACK part cannot be cut into M (one symbol each), or None."""
        if self.device_scheduling == "minislot" and M > self.ack_symbols:
            return (
                f"{M} mini-slots are more than the {self.ack_symbols} OFDM symbols of the ACK part (radio.ack_slot_s)"
            )
        return None

    def minislot_channel_uses(self, n_minislots: int) -> float:
        """Pi / M: channel uses per block of one of M equal mini-slots of the slot (tau / M each)."""
        return self.channel_uses / n_minislots

    def bits_per_block(self, packet_bits: float, n_used_subbands: np.ndarray | int) -> np.ndarray | float:
        """b = D / (R_c * L_bar * K): coded bits carried by each used block.

        ``n_used_subbands`` (L_bar) may be an int or an array (e.g. (R, N)); the result has its
        shape. L_bar = 0 gives ``inf`` (no transmission; BLER 1).
        """
        lbar = np.asarray(n_used_subbands, dtype=float)
        with np.errstate(divide="ignore"):
            b = packet_bits / (self.code_rate * lbar * self.blocks_per_subband)
        return float(b) if b.ndim == 0 else b


def bits_per_block(
    packet_bits: float, n_used_subbands: np.ndarray | int, params: RadioParams = RadioParams()
) -> np.ndarray | float:
    """Module-level alias of :meth:`RadioParams.bits_per_block`."""
    return params.bits_per_block(packet_bits, n_used_subbands)


def subband_power(
    power_w: np.ndarray, subbands: np.ndarray, blocks_per_subband: int, dtype: np.dtype | type = np.float64
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`split_power` in the block-major layout the engine runs.

    power_w : (R, N) W per transmitter; subbands : (R, N, L) bool, the used sub-bands (every block
    of a used sub-band is used). Returns ``(p_sub, n_used)``: p_sub (R, L, N) W per block on each
    sub-band (0 where unused), computed in float64 and cast to ``dtype``; n_used (R, N) int, L_bar.
    """
    n_used = subbands.sum(axis=2)
    per_block = power_w / np.maximum(n_used * blocks_per_subband, 1)
    p_sub = (per_block[:, :, None] * subbands).transpose(0, 2, 1).astype(dtype)
    return p_sub, n_used


def split_subbands(subbands: np.ndarray, n_devices: int, offset: int = 0) -> np.ndarray:
    """The sub-band split of M devices (``radio.device_scheduling: subband``): the j-th granted
    sub-band (in index order) goes to device (j + offset) mod M (the engine's offset is the frame, so
    the devices take turns). subbands: (..., L) bool, the grant; returns (..., M, L) bool, disjoint
    per device, their union the grant (a device gets none where fewer than M sub-bands are granted)."""
    subbands = np.asarray(subbands, bool)
    rank = np.cumsum(subbands, axis=-1) - 1 + offset  # (..., L): the granted sub-band's index among the granted
    owner = np.where(subbands, rank % n_devices, -1)
    return owner[..., None, :] == np.arange(n_devices)[:, None]


def split_power(p_total_w: np.ndarray, used: np.ndarray) -> np.ndarray:
    """Split each transmitter's total power evenly over its used blocks: p_block = p / (L_bar K).

    p_total_w : (R, N) watts; used : (R, N, L, K) bool. Returns (R, N, L, K) watts, 0 on unused
    blocks and for transmitters with no used block.
    """
    used = np.asarray(used, dtype=bool)
    n_used = used.sum(axis=(-2, -1))
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.where(n_used > 0, np.asarray(p_total_w, dtype=float) / np.maximum(n_used, 1), 0.0)
    return per[..., None, None] * used


# --------------------------------------------------------------------------------------------
# SINR
# --------------------------------------------------------------------------------------------
_OFFDIAG_CACHE: dict[tuple[int, np.dtype], np.ndarray] = {}


def _offdiag(n: int, dtype: np.dtype) -> np.ndarray:
    key = (n, np.dtype(dtype))
    m = _OFFDIAG_CACHE.get(key)
    if m is None:
        m = 1.0 - np.eye(n, dtype=dtype)
        m.flags.writeable = False
        _OFFDIAG_CACHE[key] = m
    return m


def interference_plus_noise(gain: np.ndarray, p_block: np.ndarray, noise_w: float | np.ndarray) -> np.ndarray:
    """Interference plus noise at each receiver, own link excluded (what an AP senses as RSSI).

    Parameters
    ----------
    gain : (R, N, N, L, K) linear power gain, rx-major (``gain[r, i, j]`` from tx j to rx i).
    p_block : (R, N, L, K) watts transmitted by transmitter j on each block (0 if silent/unused).
    noise_w : noise power per block in watts (scalar or broadcastable to (R, N, L, K)).

    Returns
    -------
    (R, N, L, K) watts: ``sum_{j != i} p_block[j] gain[i, j] + noise``. The sum runs over the
    other transmitters only (an einsum with a zeroed diagonal), never total minus own, so it does
    not cancel in float32.
    """
    gain = np.asarray(gain)
    p_block = np.asarray(p_block)
    dt = np.result_type(gain.dtype, p_block.dtype, np.float32)
    n = gain.shape[1]
    interf = np.einsum("rijlk,ij,rjlk->rilk", gain, _offdiag(n, dt), p_block, optimize=False)
    interf += noise_w
    return interf


def interference_layout(gain: np.ndarray) -> np.ndarray:
    """(R, N, N, L, K) rx-major gains -> (R, L, K, N_rx, N_tx) with a zero diagonal: the block-major
    layout of :func:`interference_plus_noise_fast`. Built once per frame, reused by every network."""
    out = np.asarray(gain).transpose(0, 3, 4, 1, 2).copy()  # a copy even when already contiguous
    n = out.shape[-1]
    out.reshape(*out.shape[:-2], n * n)[..., :: n + 1] = 0.0  # the diagonal, as a strided view
    return out


def interference_plus_noise_fast(gain_t: np.ndarray, p_sub: np.ndarray, noise_w: float) -> np.ndarray:
    """As :func:`interference_plus_noise`, in the block-major layout the engine runs.

    gain_t : (R, L, K, N_rx, N_tx) from :func:`interference_layout` (zero diagonal); p_sub : (R, L, N)
    W per block on each sub-band (:func:`subband_power`, in the gains' dtype: a mixed-precision
    einsum would cast the gains). Returns (R, L, K, N) W. One matrix-vector product per (lane,
    block) over the other transmitters (the diagonal is zero, so it is still a sum over the others,
    never total minus own). einsum's own loops, not BLAS: BLAS results depend on its thread count,
    and a run must give the same numbers in any process or on any machine.
    """
    ipn = np.einsum("rlkij,rlj->rlki", gain_t, p_sub, optimize=False)
    ipn += noise_w
    return ipn


def sequential_sum(p_sub: np.ndarray) -> bool:
    """True where :func:`interference_plus_noise_fast` sums each block over the transmitters one after the
    other (numpy's strided einsum loop: no SIMD, no fused multiply-add), so that
    :func:`interference_plus_noise_at` gives the same numbers: p_sub (R, L, N) not contiguous over N (as
    :func:`subband_power` makes it for L > 1)."""
    return p_sub.ndim == 3 and p_sub.shape[1] > 1 and p_sub.strides[2] != p_sub.itemsize


def block_matrices(gain_t: np.ndarray) -> bool:
    """True where the (N_rx, N_tx) matrix of every block of ``gain_t`` (R, L, K, N, N) is one contiguous
    piece of memory, the blocks in C order: C-contiguous gains, or their transpose per block (the ACKs'
    ``gain_dl_t.swapaxes(3, 4)``), as :func:`interference_plus_noise_at` needs."""
    R, L, K, N, _ = gain_t.shape
    item = gain_t.itemsize
    return gain_t.strides[:3] == (L * K * N * N * item, K * N * N * item, N * N * item) and gain_t.strides[3:] in (
        (N * item, item),
        (item, N * item),
    )


def interference_plus_noise_at(gain_t: np.ndarray, p_sub: np.ndarray, noise_w: float, index: np.ndarray) -> np.ndarray:
    """:func:`interference_plus_noise_fast` at the flat block indices ``index`` (into (R, L, K, N)) only,
    1-D, bit for bit (needs :func:`block_matrices` gains and :func:`sequential_sum`): the gains' rows of
    those blocks and the powers of their (lane, sub-band) go through the same einsum loop (the powers
    strided, as in the full call). For a slot that needs the used blocks only (a protocol using one
    sub-band of L needs about 1/L of them)."""
    R, L, K, N = gain_t.shape[:4]
    if gain_t.flags.c_contiguous:
        rows = np.take(gain_t.reshape(R * L * K * N, N), index, axis=0)  # (U, N_tx): the rows (r, l, k, i)
    else:  # each block's matrix transposed: its rows gathered by (block, row)
        rows = gain_t.reshape(R * L * K, N, N)[index // N, index % N]
    powers = np.empty((len(index), 2 * N), p_sub.dtype)
    powers[:, ::2] = np.take(np.ascontiguousarray(p_sub).reshape(R * L, N), index // (K * N), axis=0)
    ipn = np.einsum("uj,uj->u", rows, powers[:, ::2], optimize=False)  # strided powers: the sequential loop
    ipn += noise_w
    return ipn


def sinr_fast(own_t: np.ndarray, p_sub: np.ndarray, ipn_t: np.ndarray, index: np.ndarray | None = None) -> np.ndarray:
    """As :func:`sinr`, block-major: ``own_t * p_sub / ipn_t``.

    own_t : (R, L, K, N) own-link gains; p_sub : (R, L, N) W per block; ipn_t : (R, L, K, N) W from
    :func:`interference_plus_noise_fast`. Returns (R, L, K, N) linear SINR (0 where the own
    transmitter is silent), or with ``index`` (flat indices into (R, L, K, N)) only those entries,
    1-D.
    """
    signal = own_t * p_sub[:, :, None, :]
    if index is None:
        return signal / ipn_t
    return signal.ravel()[index] / ipn_t.ravel()[index]


def bler_fast(
    own_t: np.ndarray,
    p_sub: np.ndarray,
    ipn_t: np.ndarray,
    used_t: np.ndarray,
    bits: np.ndarray,
    channel_uses: float,
    precision: np.dtype | type = np.float64,
) -> np.ndarray:
    """Block error probabilities of the used blocks, block-major; :func:`bler` of :func:`sinr_fast`.

    own_t, ipn_t, used_t (bool) : (R, L, K, N); p_sub : (R, L, N) W; bits : (R, N) coded bits per
    block (:func:`bits_per_block`). Returns (R, L, K, N) eps in ``precision`` (``radio.arithmetic``),
    evaluated only where a block is used (most protocols use one sub-band of L) and 0 elsewhere.
    """
    idx = np.flatnonzero(used_t)
    sinr_used = sinr_fast(own_t, p_sub, ipn_t, idx)
    bits_used = np.broadcast_to(bits[:, None, None, :], used_t.shape).ravel()[idx]
    eps = np.zeros(used_t.shape, precision)
    eps.ravel()[idx] = bler(sinr_used, bits_used, channel_uses, precision)
    return eps


def sinr(gain: np.ndarray, p_block: np.ndarray, noise_w: float | np.ndarray) -> np.ndarray:
    """SINR of each receiver's own link per block (Paper eq. SINR).

    gain : (R, N, N, L, K) linear, rx-major; p_block : (R, N, L, K) watts; noise_w : watts per
    block. Returns (R, N, L, K) linear SINR ``p_block[i] g[i, i] / (sum_{j!=i} p_block[j] g[i, j]
    + noise)``; 0 where receiver i's own transmitter is silent on the block.
    """
    gain = np.asarray(gain)
    ipn = interference_plus_noise(gain, p_block, noise_w)
    own = np.diagonal(gain, axis1=1, axis2=2)  # (R, L, K, N)
    own = np.moveaxis(own, -1, 1)  # (R, N, L, K)
    return (own * p_block) / ipn


# --------------------------------------------------------------------------------------------
# Finite-blocklength BLER
# --------------------------------------------------------------------------------------------
@overload
def bler(
    sinr_lin: float, bits_per_block: float, channel_uses: float = ..., precision: np.dtype | type = ...
) -> float: ...
@overload
def bler(
    sinr_lin: np.ndarray,
    bits_per_block: np.ndarray | float,
    channel_uses: float = ...,
    precision: np.dtype | type = ...,
) -> np.ndarray: ...
def bler(
    sinr_lin: np.ndarray | float,
    bits_per_block: np.ndarray | float,
    channel_uses: float = 1152.0,
    precision: np.dtype | type = np.float64,
) -> np.ndarray | float:
    """Finite-blocklength block error probability (Paper eq. errormodel; docs/MODEL.md §5.2).

    eps = Q((Pi C - b + 0.5 log2 Pi) / sqrt(Pi V)), C = 0.5 log2(1 + gamma),
    V = gamma (gamma + 2) / (2 (gamma + 1)^2) (log2 e)^2.

    Parameters
    ----------
    sinr_lin : linear SINR gamma >= 0, any shape (typically (R, N, L, K)).
    bits_per_block : b, broadcastable to ``sinr_lin`` (e.g. (R, N, 1, 1) or a scalar); ``inf``
        means nothing can be delivered (eps = 1).
    channel_uses : Pi (1152 for the paper's numerology).

    precision : the arithmetic's dtype, float64 (the reference) or float32 (``radio.arithmetic: float32``).

    Returns
    -------
    eps in [0, 1], ``precision`` array with the broadcast shape (a float for scalar inputs).
    eps = 1 where gamma <= 0 (or NaN).
    Numerically safe: C via log1p, V via -expm1(-2 log1p(gamma)) / 2 (no overflow at large gamma,
    no cancellation at small gamma), Q(z) = ndtr(-z).
    """
    g = np.asarray(sinr_lin, dtype=precision)
    b = np.asarray(bits_per_block, dtype=precision)
    if g.ndim == 0 and b.ndim == 0:  # scalars: in-place numpy ops need arrays
        return float(bler(g.reshape(1), b.reshape(1), channel_uses, precision)[0])
    z = _q_argument(g, b, channel_uses)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return ndtr(z, out=z)  # Q(z) = Phi(-z)


# Where eps = ndtr(x) with x <= _SURE_X, eps <= ndtr(-9) = 1.1e-19 < 2^-54, so 1 - eps is 1.0 in float64
_SURE_X = -9.0


def block_lost(
    sinr_lin: np.ndarray,
    bits_per_block: np.ndarray,
    channel_uses: float,
    u: np.ndarray,
    precision: np.dtype | type = np.float64,
) -> np.ndarray:
    """``~(u < 1 - bler(sinr_lin, bits_per_block, channel_uses, precision))`` (a block's loss by its draw ``u``,
    :func:`success_per_block`'s rule), bit for bit, all 1-D of one length, without the normal tail
    where it cannot decide: where the argument of eps = Phi(x) is at most -9, 1 - eps is exactly 1.0
    (in float32 too) and the rule is ``u < 1`` (most used blocks; ``scipy.special.ndtr`` is bler's
    dearest part)."""
    x = _q_argument(np.asarray(sinr_lin, dtype=precision), np.asarray(bits_per_block, dtype=precision), channel_uses)
    keep = np.ones(x.shape, x.dtype)  # 1 - eps
    doubt = np.flatnonzero(~(x <= _SURE_X))  # NaN included
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        keep[doubt] = 1.0 - ndtr(x[doubt])
    return ~(u < keep)


def _q_argument(g: np.ndarray, b: np.ndarray, channel_uses: float) -> np.ndarray:
    """x of eps = Phi(x) in :func:`bler` (arrays ``g``, ``b`` of one float dtype, the arithmetic; a new
    array of it): -z, +inf where gamma <= 0 or NaN."""
    n = float(channel_uses)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        l1p = np.log1p(np.maximum(g, 0.0))  # ln(1 + gamma)
        # sqrt(Pi V) with V = (1 - (1 + gamma)^-2) / 2 (log2 e)^2
        den = np.expm1(-2.0 * l1p)
        den *= -0.5 * _LOG2E * _LOG2E * n
        np.sqrt(den, out=den)
        # Pi C - b + 0.5 log2 Pi with C = 0.5 log2(1 + gamma)
        z = l1p * (0.5 * _LOG2E * n)
        z = z - b
        z += 0.5 * math.log2(n)
        z /= den
        np.copyto(z, -np.inf, where=~(g > 0.0))  # gamma <= 0 or NaN: eps = 1
        np.negative(z, out=z)
    return z


# --------------------------------------------------------------------------------------------
# Packet success draws
# --------------------------------------------------------------------------------------------


@SUCCESS.register("per_block")
def success_per_block(eps: np.ndarray, used: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Paper's model (eqs. errorindicatorblock, errorindicatorsubbands).

    eps, used (bool), u (U(0,1) draws): (R, N, L, K). Each used block is received iff
    ``u < 1 - eps``; the packet is received iff every used block is. A packet with no used block
    is not a transmission and returns False. Returns (R, N) bool. P(ok) = prod_k (1 - eps_k).
    """
    used = np.asarray(used, dtype=bool)
    block_ok = np.asarray(u) < (1.0 - np.asarray(eps))
    return np.all(block_ok | ~used, axis=(-2, -1)) & np.any(used, axis=(-2, -1))


@SUCCESS.register("per_packet")
def success_per_packet(eps: np.ndarray, used: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Authors'-code model (docs/MODEL.md §11): one uniform per packet, ``u[..., 0, 0]``.

    eps, used (bool), u: (R, N, L, K). The packet is received iff ``u0 > eps_k`` for every used
    block, i.e. P(ok) = 1 - max_k eps_k. No used block -> False. Returns (R, N) bool.
    """
    used = np.asarray(used, dtype=bool)
    eps_max = np.max(np.where(used, eps, 0.0), axis=(-2, -1))
    u0 = np.asarray(u)[..., 0, 0]
    return (u0 > eps_max) & np.any(used, axis=(-2, -1))


def success_probability(eps: np.ndarray, used: np.ndarray, model: str = "per_block") -> np.ndarray:
    """Exact packet success probability of a success model, (R, N) from (R, N, L, K) inputs.

    ``per_block``: prod over used blocks of (1 - eps); ``per_packet``: 1 - max over used blocks of
    eps. 0 where no block is used.
    """
    used = np.asarray(used, dtype=bool)
    any_used = np.any(used, axis=(-2, -1))
    if model == "per_block":
        p = np.prod(np.where(used, 1.0 - np.asarray(eps), 1.0), axis=(-2, -1))
    elif model == "per_packet":
        p = 1.0 - np.max(np.where(used, eps, 0.0), axis=(-2, -1))
    else:
        raise KeyError(f"unknown packet success model {model!r}")
    return np.where(any_used, p, 0.0)
