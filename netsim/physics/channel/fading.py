"""Time-correlated fast fading, registered in ``FADING``: "rayleigh_ar1" (paper) and "db_ar1"
(authors' dB-domain term)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from netsim.physics.channel.closed_forms import LN10_OVER_10
from netsim.physics.channel.params import ChannelParams, ChannelSetting, setting
from netsim.physics.channel.registries import FADING


class _Fading:
    """Time-correlated small-scale fading per (link, sub-band, block), AR(1) across frames.

    Interface: ``Model(params, shape (R, Nrx, Ntx, L, K), rngs)`` (one direction's streams, e.g.
    "fading_ul"); ``step(out=None) -> factor (R, Nrx, Ntx, L, K)`` linear power factor, advancing
    one frame (the first call returns the initial draw). ``out`` (same shape, ``params.dtype``,
    C-contiguous) receives the result if given.

    Speed: each frame lane r draws 2 M uniforms (M = Nrx Ntx L K) from ``rngs[r]`` into
    preallocated buffers and they are turned into the Gaussian quantities by the polar
    (Box-Muller) transform, vectorised over all lanes in ``params.dtype``. This is exactly the
    distribution of standard_normal draws, at about 40% of the cost of
    ``Generator.standard_normal`` (float64; its float32 path is slower still). float32
    uniforms have 24-bit resolution, which caps an innovation's E = -ln(1 - u) at 24 ln 2 = 16.6
    (a probability of 6e-8); the AR(1) sum smooths this out. The state is
    kept as real and imaginary parts, ``self._h`` (2, R, M), so every pass is contiguous.

    Flat form (``lane_sizes`` given, the sparse channel): ``shape`` = (M, L, K) links of all lanes in
    lane order, lane r owning ``lane_sizes[r]`` consecutive links and drawing their uniforms from
    ``rngs[r]``; ``self._h`` is (2, M L K). ``init=False`` leaves the state for the caller to set.
    """

    def __init__(
        self,
        params: ChannelParams | ChannelSetting,
        shape,
        rngs: Sequence[np.random.Generator],
        lane_sizes: Sequence[int] | None = None,
        init: bool = True,
    ):
        self.params = params = setting(params)
        self.shape = tuple(int(s) for s in shape)
        self.dtype = np.dtype(params.dtype)
        self.rho = params.rho
        self.innovation = math.sqrt(1.0 - self.rho**2)
        if lane_sizes is None:
            if len(rngs) != self.shape[0]:
                raise ValueError(f"{len(rngs)} generators for {self.shape[0]} lanes")
            n_lanes, m = self.shape[0], math.prod(self.shape[1:])
            self._u = np.empty((2, n_lanes, m), self.dtype)
            self._lane_draws = [(g.random, self._u[0, r], self._u[1, r]) for r, g in enumerate(rngs)]
            self._h = np.empty((2, n_lanes, m), self.dtype)
            self._tmp = np.empty((n_lanes, m), self.dtype)
        else:  # flat: shape (M, ...) links of all lanes in lane order, lane r owning lane_sizes[r] of them
            if len(rngs) != len(lane_sizes) or sum(lane_sizes) != self.shape[0]:
                raise ValueError(f"lane_sizes {list(lane_sizes)} do not match {len(rngs)} lanes of {self.shape[0]}")
            per_link, total = math.prod(self.shape[1:]), math.prod(self.shape)
            self._u = np.empty((2, total), self.dtype)
            ends = np.cumsum([0, *lane_sizes]) * per_link
            self._lane_draws = [
                (g.random, self._u[0, a:b], self._u[1, a:b]) for g, a, b in zip(rngs, ends[:-1], ends[1:], strict=True)
            ]
            self._h = np.empty((2, total), self.dtype)
            self._tmp = np.empty(total, self.dtype)
        self._fresh = True
        self._buffers()
        if init:
            self._init_state()
        else:
            self._fresh = False  # the caller sets the state (self._h); the next step advances it

    def _buffers(self) -> None:
        """Allocate a model's extra work buffers (before the first state)."""

    @property
    def h(self) -> np.ndarray:
        """Current complex fading state (R, Nrx, Ntx, L, K) (a complex128 copy)."""
        h = self._h[0].astype(np.complex128)
        h.imag = self._h[1]
        return h.reshape(self.shape)

    def _exp_and_angle(self) -> tuple[np.ndarray, np.ndarray]:
        """Draw 2 M uniforms per lane and transform them in place.

        Returns (a, theta), each (R, M): a = ln(1 - u1) = -E with E ~ Exp(1) (finite, since
        1 - u1 is in (0, 1]) and theta = 2 pi u2 ~ U[0, 2 pi)."""
        dtype = self.dtype
        for draw, u1, u2 in self._lane_draws:
            draw(out=u1, dtype=dtype)
            draw(out=u2, dtype=dtype)
        a, theta = self._u
        np.subtract(dtype.type(1.0), a, out=a)
        np.log(a, out=a)
        np.multiply(theta, dtype.type(2.0 * np.pi), out=theta)
        return a, theta

    def _init_state(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _advance(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _factor(self, out: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, out: np.ndarray | None = None) -> np.ndarray:
        """Advance one frame; returns the linear power factor (R, Nrx, Ntx, L, K)."""
        if self._fresh:
            self._fresh = False
        else:
            self._advance()
        if out is None:
            out = np.empty(self.shape, self.dtype)
        elif out.shape != self.shape or out.dtype != self.dtype or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous {self.dtype} array of shape {self.shape}")
        self._factor(out.reshape(self._tmp.shape))
        return out


@FADING.register("rayleigh_ar1")
class RayleighAR1(_Fading):
    """Paper: h ~ CN(0, 1), h' = rho h + sqrt(1 - rho^2) w, w ~ CN(0, 1); factor = |h|^2.

    w = sqrt(E) e^{j theta} with E ~ Exp(1), theta ~ U[0, 2 pi) (polar form of CN(0, 1))."""

    def _innovation(self, scale: float, out: np.ndarray) -> None:
        """out (2, R, M) <- scale * w (real, imaginary parts)."""
        a, theta = self._exp_and_angle()
        np.multiply(a, self.dtype.type(-scale * scale), out=a)
        np.sqrt(a, out=a)  # scale |w|
        np.cos(theta, out=out[0])
        np.sin(theta, out=out[1])
        out[0] *= a
        out[1] *= a

    def _buffers(self) -> None:
        self._w = np.empty_like(self._h)

    def _init_state(self) -> None:
        self._innovation(1.0, self._h)

    def _advance(self) -> None:
        self._innovation(self.innovation, self._w)
        self._h *= self.dtype.type(self.rho)
        self._h += self._w

    def _factor(self, out: np.ndarray) -> None:
        re, im = self._h
        np.multiply(re, re, out=out)
        np.multiply(im, im, out=self._tmp)
        out += self._tmp


@FADING.register("db_ar1")
class DbAR1(_Fading):
    """Authors' code (docs/MODEL.md §11): with x, y ~ N(0, 1) fresh each frame and
    v = 0.5 (x^2 + j y^2): h0 = sqrt(v0) (principal complex square root), then
    h <- rho h + sqrt(1 - rho^2) v; extra loss 2 |h| dB, factor = 10^(-2 |h| / 10).
    Stationary extra loss about 6.4 dB, std about 1.5 dB, no deep fades.

    v is drawn in polar form: x^2 + y^2 = 2 E with E ~ Exp(1) and x^2 = 2 E cos^2 theta, so
    v = E (1 + cos 2 theta) / 2 + j E (1 - cos 2 theta) / 2 with 2 theta ~ U[0, 2 pi) mod 2 pi
    (exactly the distribution of the x, y form, with one cosine and no sine)."""

    def _v(self, scale: float) -> tuple[np.ndarray, np.ndarray]:
        """(scale Re v, scale Im v), each (R, M), views of scratch buffers."""
        t = self.dtype.type
        a, theta = self._exp_and_angle()  # a = -E
        np.cos(theta, out=theta)
        theta += t(1.0)
        theta *= a  # -E (1 + cos)
        theta *= t(-0.5 * scale)  # scale Re v
        a *= t(-scale)  # scale E
        a -= theta  # scale Im v
        return theta, a

    def _init_state(self) -> None:
        v_re, v_im = self._v(1.0)
        h0 = np.sqrt(v_re.astype(np.complex128) + 1j * v_im)
        self._h[0] = h0.real
        self._h[1] = h0.imag

    def _advance(self) -> None:
        v_re, v_im = self._v(self.innovation)
        self._h *= self.dtype.type(self.rho)
        self._h[0] += v_re
        self._h[1] += v_im

    def _factor(self, out: np.ndarray) -> None:
        re, im = self._h
        np.multiply(re, re, out=out)
        np.multiply(im, im, out=self._tmp)
        out += self._tmp
        np.sqrt(out, out=out)  # |h|
        out *= self.dtype.type(-2.0 * LN10_OVER_10)
        np.exp(out, out=out)

    @property
    def extra_loss_db(self) -> np.ndarray:
        """Current extra loss 2 |h| (R, Nrx, Ntx, L, K) dB."""
        return 2.0 * np.abs(self.h)
