"""Fixed-interval smoothing of a pose sequence: Kalman filter forward, Rauch–Tung–Striebel back.

Each of the D pose coordinates moves with nearly constant velocity (white-noise acceleration of
spectral density ``q``); every measured frame gives the coordinates with a known covariance. The
forward filter and the backward RTS pass together give, at every frame, the estimate from *all*
frames — before and after — so the smoothed path has no lag (unlike a causal filter) and frames
without a measurement are bridged.

The process noise of each group of coordinates (e.g. translation, rotation) and a common factor on
the measurement covariances are chosen by maximum likelihood (the innovations' likelihood of the
forward filter, coordinate search on log grids). Outliers: a measurement whose residual against
the smoothed path is improbable (χ² beyond the ``gate`` quantile) *and* a spike (four times its
neighbours' χ²: a glitch, not the smoother lagging behind a sudden start, which spreads over
several frames), or grossly off, is dropped and the whole clip smoothed again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2 as chi2_dist


@dataclass
class Smoothed:
    """The result of :func:`smooth`.

    Attributes:
        x: (F, D) smoothed coordinates; v: (F, D) their rates (per second).
        cov: (F, D, D) covariance of ``x``.
        q: (D,) process-noise spectral densities used (units²/s³).
        r_scale: the factor the measurement covariances were multiplied by.
        outliers: (F,) bool, measurements rejected by the gate.
        log_likelihood: of the kept measurements under the chosen noise.
    """

    x: np.ndarray
    v: np.ndarray
    cov: np.ndarray
    q: np.ndarray
    r_scale: float
    outliers: np.ndarray
    log_likelihood: float


def _transition(dt: float, d: int) -> np.ndarray:
    f = np.eye(2 * d)
    f[:d, d:] = dt * np.eye(d)
    return f


def _process(dt: float, q: np.ndarray) -> np.ndarray:
    """(..., 2D, 2D) process noise over ``dt`` for spectral densities ``q`` (..., D)."""
    d = q.shape[-1]
    out = np.zeros(q.shape[:-1] + (2 * d, 2 * d))
    idx = np.arange(d)
    out[..., idx, idx] = q * dt**3 / 3.0
    out[..., idx, idx + d] = q * dt**2 / 2.0
    out[..., idx + d, idx] = q * dt**2 / 2.0
    out[..., idx + d, idx + d] = q * dt
    return out


def kalman(
    times: np.ndarray,
    z: np.ndarray,
    r: np.ndarray,
    valid: np.ndarray,
    q: np.ndarray,
    r_scale: np.ndarray | float = 1.0,
    v0_std: float = 1.0,
    smooth_back: bool = True,
):
    """Constant-velocity Kalman filter (and RTS smoother) over a batch of noise settings.

    Args:
        times: (F,) seconds, increasing.
        z: (F, D) measurements (anything where not ``valid``); r: (F, D, D) their covariances.
        valid: (F,) bool.
        q: (G, D) process-noise densities for G settings (or (D,) for one).
        r_scale: (G,) or scalar factor on ``r``.
        v0_std: prior standard deviation of the initial rates (units per second).
        smooth_back: also run the RTS pass.

    Returns:
        ``(xs, ps, loglik)``: smoothed (or filtered) states (G, F, 2D), covariances (G, F, 2D, 2D),
        log-likelihoods (G,). A single setting drops the leading G axis.
    """
    single = np.ndim(q) == 1
    q = np.atleast_2d(np.asarray(q, dtype=float))
    g, d = q.shape
    rs = np.broadcast_to(np.asarray(r_scale, dtype=float), (g,))
    n = len(times)
    first = int(np.argmax(valid))
    x = np.zeros((g, 2 * d))
    x[:, :d] = z[first]
    p = np.zeros((g, 2 * d, 2 * d))
    p[:, :d, :d] = 1e4 * r[first] + 1e-12 * np.eye(d)  # diffuse: the first measurement decides
    p[:, d:, d:] = v0_std**2 * np.eye(d)
    xf = np.zeros((g, n, 2 * d))
    pf = np.zeros((g, n, 2 * d, 2 * d))
    xp = np.zeros((g, n, 2 * d))
    pp = np.zeros((g, n, 2 * d, 2 * d))
    loglik = np.zeros(g)
    h_idx = np.arange(d)
    for i in range(n):
        if i > 0:
            dt = float(times[i] - times[i - 1])
            f = _transition(dt, d)
            x = x @ f.T
            p = f @ p @ f.T + _process(dt, q)
        xp[:, i], pp[:, i] = x, p
        if valid[i]:
            s = p[:, :d, :d] + r[i] * rs[:, None, None]
            nu = z[i] - x[:, :d]
            s_inv = np.linalg.inv(s)
            gain = p[:, :, :d] @ s_inv  # (G, 2D, D)
            x = x + np.einsum("gij,gj->gi", gain, nu)
            p = p - gain @ p[:, h_idx, :]
            p = 0.5 * (p + np.swapaxes(p, 1, 2))
            _, logdet = np.linalg.slogdet(s)
            loglik -= 0.5 * (np.einsum("gi,gij,gj->g", nu, s_inv, nu) + logdet + d * np.log(2 * np.pi))
        xf[:, i], pf[:, i] = x, p
    if not smooth_back:
        return (xf[0], pf[0], loglik[0]) if single else (xf, pf, loglik)
    xs, ps = xf.copy(), pf.copy()
    for i in range(n - 2, -1, -1):
        dt = float(times[i + 1] - times[i])
        f = _transition(dt, d)
        c = pf[:, i] @ f.T @ np.linalg.inv(pp[:, i + 1])
        xs[:, i] = xf[:, i] + np.einsum("gij,gj->gi", c, xs[:, i + 1] - xp[:, i + 1])
        ps[:, i] = pf[:, i] + c @ (ps[:, i + 1] - pp[:, i + 1]) @ np.swapaxes(c, 1, 2)
    return (xs[0], ps[0], loglik[0]) if single else (xs, ps, loglik)


def fit_noise(
    times: np.ndarray,
    z: np.ndarray,
    r: np.ndarray,
    valid: np.ndarray,
    groups: list[list[int]],
    q_grids: list[np.ndarray],
    r_grid: np.ndarray,
    rounds: int = 3,
) -> tuple[np.ndarray, float, float]:
    """Maximum-likelihood process noise per group of coordinates and measurement factor.

    ``groups``: coordinate indices sharing one ``q``; ``q_grids``: candidate values per group;
    ``r_grid``: candidate factors on ``r``. Coordinate search, ``rounds`` sweeps. Returns
    ``(q (D,), r_scale, log_likelihood)``.
    """
    d = z.shape[1]
    qg = [float(np.sqrt(grid[0] * grid[-1])) for grid in q_grids]  # start mid-grid (log)
    rs = 1.0 if np.any(np.isclose(r_grid, 1.0)) else float(np.sqrt(r_grid[0] * r_grid[-1]))

    def vector(values):
        out = np.zeros(d)
        for idx, v in zip(groups, values):
            out[idx] = v
        return out

    best = -np.inf
    for _ in range(rounds):
        for gi, grid in enumerate(q_grids):
            cands = np.array([vector([v if k == gi else qg[k] for k in range(len(groups))]) for v in grid])
            _, _, ll = kalman(times, z, r, valid, cands, rs, smooth_back=False)
            k = int(np.argmax(ll))
            qg[gi], best = float(grid[k]), float(ll[k])
        _, _, ll = kalman(times, z, r, valid, np.tile(vector(qg), (len(r_grid), 1)), r_grid, smooth_back=False)
        k = int(np.argmax(ll))
        rs, best = float(r_grid[k]), float(ll[k])
    return vector(qg), rs, best


def spikes(z: np.ndarray, r: np.ndarray, valid: np.ndarray, window: int = 5, threshold: float = 12.0) -> np.ndarray:
    """Frames far off the running median of their neighbours (``window`` measured frames), in
    units of the robust spread of those deviations over the clip: ``threshold`` spreads in any
    coordinate. A smooth motion stays close to its running median; a glitch does not."""
    idx = np.flatnonzero(valid)
    out = np.zeros(len(valid), dtype=bool)
    if idx.size < window + 2:
        return out
    zz = z[idx]
    sd = np.sqrt(np.einsum("fii->fi", r[idx]))
    half = window // 2
    padded = np.pad(zz, ((half, half), (0, 0)), mode="reflect", reflect_type="odd")  # keeps a trend at the ends
    med = np.stack([np.median(padded[k : k + window], axis=0) for k in range(len(zz))])
    dev = np.abs(zz - med) / np.maximum(sd, 1e-15)
    spread = 1.4826 * np.median(dev, axis=0) + 1e-9
    out[idx] = np.any(dev > threshold * np.maximum(spread, 1.0), axis=1)
    return out


def smooth(
    times: np.ndarray,
    z: np.ndarray,
    r: np.ndarray,
    valid: np.ndarray,
    groups: list[list[int]],
    q_grids: list[np.ndarray],
    r_grid: np.ndarray = np.geomspace(0.01, 16.0, 17),
    gate: float = 0.9999,
    max_rounds: int = 4,
) -> Smoothed:
    """Smooth measured coordinates ``z`` (F, D) with covariances ``r`` (F, D, D) at ``times``.

    Noise by maximum likelihood (:func:`fit_noise`); measurements whose χ² against the smoothed
    path exceeds the ``gate`` quantile are dropped and everything repeated (at most
    ``max_rounds`` times).
    """
    valid = np.asarray(valid, dtype=bool).copy()
    z = np.where(valid[:, None], z, 0.0)
    r = np.where(valid[:, None, None], r, np.eye(z.shape[1]))
    d = z.shape[1]
    # Gross glitches first, so that they cannot pass for motion when the noise is fitted.
    outliers = spikes(z, r, valid)
    limit = float(chi2_dist.ppf(gate, d))
    for _ in range(max_rounds):
        keep = valid & ~outliers
        q, rs, ll = fit_noise(times, z, r, keep, groups, q_grids, r_grid)
        xs, ps, _ = kalman(times, z, r, keep, q, rs)
        # Residual of each measurement against the smoothed path, against the measurement noise
        # (conservative: the smoothed path's own uncertainty is not taken out of it).
        res = z - xs[:, :d]
        chi = np.where(valid, np.einsum("fi,fij,fj->f", res, np.linalg.inv(r * rs), res), 0.0)
        # An outlier is a spike (far above its neighbours: a glitch, not the smoother lagging
        # behind a sudden start or stop, which spreads over several frames) or gross.
        neighbours = np.maximum(np.concatenate([[0.0], chi[:-1]]), np.concatenate([chi[1:], [0.0]]))
        spike = (chi > limit) & (chi > 4.0 * neighbours)
        gross = chi > max(10.0 * limit, 50.0 * float(np.median(chi[valid])))
        new = valid & (spike | gross)
        if np.array_equal(new, outliers):
            break
        outliers = new
    return Smoothed(x=xs[:, :d], v=xs[:, d:], cov=ps[:, :d, :d], q=q, r_scale=rs, outliers=outliers,
                    log_likelihood=ll)
