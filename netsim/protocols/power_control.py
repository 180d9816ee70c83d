"""SISA+PC power control: on one sub-band, the co-channel subnetworks' total powers maximise the sum
of their log rates (the log of the product of rates, a fairness metric; Paper: Benchmarks).

Problem of one (lane, sub-band), members n = 0..S-1 of the sub-band:

    maximise   F(p) = sum_n log(log2(1 + SINR_n)),   SINR_n = p_n g[n, n] / (sum_{m != n} p_m g[n, m] + s2)
    subject to p_min <= p_n <= P_max

with g[n, m] the reported sub-band gain of transmitter m into receiver n (rx-major, as the channel
reports carry it) and s2 the noise the total powers see (see ``netsim.protocols.sisa`` for s2 = K sigma^2).
The solvers work in normalised units: u = p / P_max and a = g P_max / s2, so that
SINR_n = u_n a[n, n] / (sum_{m != n} u_m a[n, m] + 1). The lower bound p_min = U_MIN P_max is only a
numerical guard (the log objective drives every member's rate away from zero, so the optimum is
interior or at P_max).

In log-power x = log u the problem is concave: log SINR_n is concave in x (minus a log-sum-exp) and
s -> log(softplus(s)) is concave and increasing (softplus is log-concave), so the composition
h(log SINR_n) is concave. Hence a box-constrained Newton method in x finds the global optimum, and
does so for every (lane, sub-band) problem at once: ``solve_batched``. ``solve_slsqp`` is the
reference (scipy SLSQP in u, one problem at a time, analytic gradient), as in the paper.

Arrays: a (B, S, S), member (B, S) bool (problems padded to S; non-members are ignored and returned
as 0), results u (B, S) in (0, 1].
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit

U_MIN = 1e-6  # lower bound on p / P_max (-60 dB), a numerical guard only
X_MIN = float(np.log(U_MIN))
_LN_LN2 = float(np.log(np.log(2.0)))


def _prep(a: np.ndarray, member: np.ndarray):
    """Own gains (B, S) (1 for non-members) and cross gains C (B, S, S) among members only."""
    a = np.asarray(a, float)
    member = np.asarray(member, bool)
    S = a.shape[-1]
    own = np.where(member, np.diagonal(a, axis1=-2, axis2=-1), 1.0)
    both = member[..., :, None] & member[..., None, :] & ~np.eye(S, dtype=bool)
    cross = np.where(both, a, 0.0)
    return own, cross, member


def _sinr_log(x: np.ndarray, own: np.ndarray, cross: np.ndarray, member: np.ndarray):
    """s = log SINR (..., S), the interference-plus-noise D (..., S) and powers u (..., S)."""
    u = np.where(member, np.exp(x), 0.0)
    D = (cross @ u[..., None])[..., 0] + 1.0
    s = np.log(own) + x - np.log(D)
    return s, D, u


def _f(x, own, cross, member) -> np.ndarray:
    """Sum over members of log(log2(1 + SINR)): (...,)."""
    s, _, _ = _sinr_log(x, own, cross, member)
    h = np.log(np.logaddexp(0.0, s)) - _LN_LN2
    return np.where(member, h, 0.0).sum(axis=-1)


def objective(u: np.ndarray, a: np.ndarray, member: np.ndarray) -> np.ndarray:
    """(B,) sum over the members of log(rate) at normalised powers u (B, S)."""
    own, cross, member = _prep(a, member)
    x = np.log(np.where(member, np.maximum(u, 1e-300), 1.0))
    return _f(x, own, cross, member)


def _fgh(x, own, cross, member):
    """Objective (B,), gradient (B, S) and Hessian (B, S, S) with respect to x = log u."""
    s, D, u = _sinr_log(x, own, cross, member)
    sp = np.logaddexp(0.0, s)
    sig = expit(s)
    w = member.astype(float)
    f = (w * (np.log(sp) - _LN_LN2)).sum(axis=-1)
    h1 = w * sig / sp  # d h / d s
    h2 = w * (sig * (1.0 - sig) * sp - sig * sig) / (sp * sp)  # d2 h / d s2 (<= 0)
    Q = cross * u[..., None, :] / D[..., :, None]  # Q[n, k] = d log D_n / d x_k
    S = x.shape[-1]
    J = np.eye(S) - Q  # J[n, k] = d s_n / d x_k
    grad = (h1[..., None, :] @ J)[..., 0, :]
    Jt, Qt = J.swapaxes(-1, -2), Q.swapaxes(-1, -2)
    H = Jt @ (h2[..., :, None] * J) + Qt @ (h1[..., :, None] * Q)
    H -= (h1[..., None, :] @ Q)[..., 0, :, None] * np.eye(S)
    return f, grad, H


_STEPS = 0.5 ** np.arange(0, 30)  # backtracking step sizes, tried all at once


def solve_batched(a: np.ndarray, member: np.ndarray, max_iter: int = 60, tol: float = 1e-10) -> np.ndarray:
    """Box-constrained (projected) Newton ascent in log-power for all problems at once.

    Each iteration: variables at a bound whose gradient points out of the box are held; the others take
    the Newton step of the concave objective on them (Hessian regularised to be negative definite); a
    vectorised Armijo backtracking picks, per problem, the largest step of 1, 1/2, 1/4, ... along the
    projected path. Starts from P_max. Returns u (B, S): members in [U_MIN, 1], non-members 0.
    """
    own, cross, member = _prep(a, member)
    B, S = member.shape
    x = np.zeros((B, S))
    eye = np.eye(S, dtype=bool)
    active = member.sum(axis=1) > 1  # a lone member takes P_max (its rate increases with power)
    for _ in range(max_iter):
        if not active.any():
            break
        idx = np.flatnonzero(active)
        xa, oa, ca, ma = x[idx], own[idx], cross[idx], member[idx]
        f, g, H = _fgh(xa, oa, ca, ma)
        held = ~ma | ((xa >= 0.0) & (g > 0)) | ((xa <= X_MIN) & (g < 0))
        free = ~held
        M = np.where(free[:, :, None] & free[:, None, :], -H, 0.0)
        diag = np.abs(np.diagonal(M, axis1=1, axis2=2)).max(axis=1)
        M = M + np.where(eye, (1e-10 * (1.0 + diag))[:, None, None] + held[:, :, None] * 1.0, 0.0)
        rhs = np.where(free, g, 0.0)
        d = np.linalg.solve(M, rhs[..., None])[..., 0]
        bad = ~np.isfinite(d).all(axis=1) | ((d * rhs).sum(axis=1) <= 0)
        d[bad] = rhs[bad]  # fall back to the gradient where the Newton step is unusable
        # Armijo along the projected path: the full step first, then the backtracking steps (all at
        # once) for the problems where it failed
        xn = np.where(ma, np.clip(xa + d, X_MIN, 0.0), 0.0)
        fn = _f(xn, oa, ca, ma)
        found = (fn >= f + 1e-4 * (g * (xn - xa)).sum(axis=-1)) & (fn >= f)
        retry = np.flatnonzero(~found)
        if len(retry):
            xr, dr, mr = xa[retry], d[retry], ma[retry]
            xt = np.where(mr, np.clip(xr + _STEPS[1:, None, None] * dr, X_MIN, 0.0), 0.0)  # (T, b, S)
            ft = _f(xt, oa[retry], ca[retry], mr)  # (T, b)
            ok = (ft >= f[retry] + 1e-4 * (g[retry] * (xt - xr)).sum(axis=-1)) & (ft >= f[retry])
            first = np.argmax(ok, axis=0)
            hit = ok[first, np.arange(len(retry))]
            xn[retry] = np.where(hit[:, None], xt[first, np.arange(len(retry))], xr)
            found[retry] = hit
        step = np.abs(xn - xa).max(axis=1)
        x[idx] = xn
        # converged: no step moves a variable by more than tol, or the projected gradient vanishes
        pg = np.where(free, g, 0.0)
        done = (step < tol) | ~found | (np.abs(pg).max(axis=1) < 1e-12)
        active[idx[done]] = False
    return np.where(member, np.exp(x), 0.0)


def solve_slsqp(a: np.ndarray, member: np.ndarray) -> np.ndarray:
    """Reference: scipy SLSQP on each problem separately, in u = p / P_max in [U_MIN, 1], from P_max."""
    own, cross, member = _prep(a, member)
    B, S = member.shape
    out = np.where(member, 1.0, 0.0)
    for b in range(B):
        m = np.flatnonzero(member[b])
        if len(m) <= 1:
            continue
        o, c, mm = own[b, m], cross[b][np.ix_(m, m)], np.ones(len(m), bool)

        def fun(u, o=o, c=c, mm=mm):
            f, g, _ = _fgh(np.log(u), o, c, mm)
            return -f, -g / u

        res = minimize(
            fun,
            np.ones(len(m)),
            jac=True,
            method="SLSQP",
            bounds=[(U_MIN, 1.0)] * len(m),
            options={"ftol": 1e-12, "maxiter": 500},
        )
        out[b, m] = np.clip(res.x, U_MIN, 1.0)
    return out


SOLVERS = {"batched": solve_batched, "slsqp": solve_slsqp}


def subband_powers(
    G: np.ndarray, subband: np.ndarray, noise_w: float, p_max_w: float, solver: str = "batched"
) -> np.ndarray:
    """Powers (R, N) W of a one-sub-band-each allocation.

    G: (R, N_rx, N_tx, L) reported linear gains; subband: (R, N) int; noise_w: the noise s2 the total
    powers see. Every (lane, sub-band) is one problem of its co-channel subnetworks; problems are packed
    to the largest co-channel set, solved together, and scattered back.
    """
    R, N, _, L = G.shape
    member = subband[:, None, :] == np.arange(L)[None, :, None]  # (R, L, N)
    S = int(member.sum(axis=2).max())
    power = np.full((R, N), p_max_w)
    if S <= 1:
        return power
    order = np.argsort(~member, axis=2, kind="stable")[:, :, :S]  # members first
    mem = np.take_along_axis(member, order, axis=2)  # (R, L, S)
    Gl = G.transpose(0, 3, 1, 2)  # (R, L, N, N)
    r = np.arange(R)[:, None, None, None]
    l = np.arange(L)[None, :, None, None]
    A = Gl[r, l, order[..., :, None], order[..., None, :]] * (p_max_w / noise_w)  # (R, L, S, S)
    u = SOLVERS[solver](A.reshape(R * L, S, S), mem.reshape(R * L, S)).reshape(R, L, S)
    rr = np.broadcast_to(np.arange(R)[:, None, None], order.shape)
    power[rr[mem], order[mem]] = u[mem] * p_max_w
    return power
