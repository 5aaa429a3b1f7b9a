"""Noise estimated from the measured data (pipeline: measurements -> data reduction (**noise**, speed, data) ->
engine): a noise model per FRF channel, and a noise level per channel of a run.

FRFs. The noise of an impact FRF grows with |H| (force and response gain noise, leakage) and has a floor (sensor
and quantisation noise; all that the cross channels of a symmetric rotor carry). Per record and channel::

    sigma(f)^2 = floor^2 + (p |H(f)|)^2

sigma is the standard deviation of the real and of the imaginary part of the measured H at one line (circular
complex noise). It is fitted from the local roughness of H. The q-th centred difference d_k = sum_j c_j H_{k+j}
(c: binomial taps with alternating signs; q = 4 by default: 1, -4, 6, -4, 1) of a smooth H is small (H^(q)
df^q), that of the noise has E|d_k|^2 = 2 sum_j c_j^2 sigma_{k+j}^2. So u_k = |d_k|^2 / (2 sum c_j^2) has the
mean

    m_k ~ floor^2 + p^2 a_k,    a_k = Re(H_{k-q/2-1} conj(H_{k+q/2+1})), clipped at 0,

a_k being |H_k|^2 up to the curvature and free of the noise inside the stencil (a_k from |H_k|^2 itself would
correlate with u_k: on a channel of pure noise the fit would then read the noise as proportional noise, p =
0.71). Given a_k, u_k has, the noise being Gaussian, an exponential distribution about m_k (chi^2 with 2
degrees of freedom). The fit is the maximum-likelihood one of that model (Fisher scoring = weighted
non-negative least squares with weights 1/m_k^2), made robust by trimming: lines with u_k > 6.91 m_k (the
exponential's 1e-3 tail: resonance peaks where the curvature is not small, spikes) are left out and the
estimate is corrected for the trimmed tail (factor 1 / (1 - c e^-c / (1 - e^-c)) = 1.0069 for c = 6.91). p is
dropped (set to 0, the floor refitted alone) when it is below 3 of its standard errors: where |H| is itself at
the noise level (cross channels) p is not identified.

Why q = 4: the second difference leaves H^(2) df^2 of a resonance, which near the peaks of an FRF sampled at a
few lines per half-power band is as large as the noise and reads as proportional noise (on the realistic
family's 0.5 Hz grid p came out about 2 x too high, 1.6 x with q = 4); the fourth difference leaves H^(4) df^4.
The price is a larger variance (below).

Standard errors: the inverse Fisher information sum_k a_k a_k^T / m_k^2 (a_k = (1, a_k)) times the variance
inflation of correlated terms: differences at adjacent lines share samples (correlations rho_j = sum c_i
c_{i+j} / sum c_i^2: -4/5, 2/5, -4/35, 1/70 for q = 4; -2/3, 1/6 for q = 2), so the |d_k|^2 are correlated
(|rho_j|^2) and the variance of their sums is 1 + 2 sum |rho_j|^2 = 2.627 (q = 4; 1.944 for q = 2) times that
of independent terms. For one level (p = 0) from N lines the relative standard error of the floor is
sqrt(2.627 / N) / 2: 1.8 % for N = 2000.

What the estimate does not see: a smooth systematic error of the model (it is not noise), and noise correlated
over adjacent lines (windowing), which the difference partly cancels.

Runs: the noise of each channel is the RMS of the residual after the harmonic fit, with the degrees of freedom of
the fit taken off (:func:`time_noise`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError

#: second-difference filter and the variance inflation of sums of its squared outputs (see the module docstring)
_D2 = np.array([1.0, -2.0, 1.0])
TRIM = -np.log(1e-3)                         # 6.91: exponential tail probability 1e-3
_TRIM_BIAS = 1.0 - TRIM * np.exp(-TRIM) / (1.0 - np.exp(-TRIM))


def _inflation(c):
    c = np.asarray(c, float)
    s = np.sum(c * c)
    rho = [np.sum(c[:-j] * c[j:]) / s for j in range(1, c.size)]
    return 1.0 + 2.0 * float(np.sum(np.square(rho)))


INFLATION = _inflation(_D2)                  # 1.944 (second differences)
DEFAULT_ORDER = 4


@dataclass(frozen=True, eq=False)
class FrfNoise:
    """Noise model of one FRF record: per channel ``floor`` [m/N], ``p`` [-] and their standard errors; ``n_used``
    lines used in the fit (after trimming) out of ``n_lines``."""
    floor: np.ndarray
    p: np.ndarray
    se_floor: np.ndarray
    se_p: np.ndarray
    n_used: np.ndarray
    n_lines: int

    def sigma(self, H):
        """(n_ch, n_f) noise std of the real and imaginary parts of ``H`` (n_ch, n_f) at each line."""
        H = np.atleast_2d(H)
        return np.sqrt(self.floor[:, None] ** 2 + (self.p[:, None] * np.abs(H)) ** 2)

    def as_dict(self, names):
        return {n: {"floor_m_per_N": float(self.floor[i]), "p": float(self.p[i]),
                    "se_floor_m_per_N": float(self.se_floor[i]), "se_p": float(self.se_p[i]),
                    "lines_used": int(self.n_used[i]), "lines": int(self.n_lines)} for i, n in enumerate(names)}


def difference_filter(order: int):
    """Taps of the ``order``-th difference (binomial coefficients with alternating signs)."""
    from math import comb
    return np.array([(-1.0) ** (order - j) * comb(order, j) for j in range(order + 1)])


def _roughness(h, order: int = 2):
    """u_k (mean floor^2 + p^2 a_k) and a_k of one channel at the lines k = h .. n-1-h (h = order / 2) where the
    centred difference of ``order`` (even) is defined; a_k = Re(H_{k-h-1} conj(H_{k+h+1})) (outside the stencil;
    at the two end lines from the nearest interior neighbours)."""
    c = difference_filter(order)
    hw = order // 2
    d = np.convolve(h, c[::-1], mode="valid")
    u = np.abs(d) ** 2 / (2.0 * np.sum(c * c))
    a = np.empty(u.size)
    a[1:-1] = np.maximum((h[:-order - 2] * np.conj(h[order + 2:])).real, 0.0)
    a[0], a[-1] = a[1], a[-2]
    assert u.size == h.size - 2 * hw
    return u, a


def fit_channel(h, *, order: int = 2, iterations: int = 30):
    """(floor, p, se_floor, se_p, n_used) of one complex FRF channel ``h`` (n_f,), n_f >= 8, from its
    ``order``-th differences (2 or 4). p is dropped (0) when it is not significant (below 3 of its standard
    errors): on a channel where |H| is itself at the noise level p is not identified."""
    h = np.asarray(h, complex)
    if h.ndim != 1 or h.size < 8:
        raise AnalysisError(f"FRF noise: expected a channel of at least 8 lines, got shape {h.shape}")
    if order not in (2, 4):
        raise AnalysisError(f"FRF noise: difference order must be 2 or 4, got {order}")
    u, a = _roughness(h, order)
    inflation = _inflation(difference_filter(order))
    scale_u = float(np.median(u)) or float(np.max(u)) or 1e-300
    scale_a = float(np.median(a)) or float(np.max(a)) or 1e-300
    A = np.column_stack([np.ones_like(a), a / scale_a])
    y = u / scale_u
    theta, keep, cov = _fit_exponential(A, y, iterations, inflation)
    if theta[1] < 3.0 * np.sqrt(max(cov[1, 1], 0.0)):          # p not significant: floor only
        th1, keep, cov1 = _fit_exponential(A[:, :1], y, iterations, inflation)
        theta, cov = np.array([th1[0], 0.0]), np.array([[cov1[0, 0], 0.0], [0.0, cov[1, 1]]])
    F, P = theta[0] * scale_u, theta[1] * scale_u / scale_a
    sF = np.sqrt(max(cov[0, 0], 0.0)) * scale_u
    sP = np.sqrt(max(cov[1, 1], 0.0)) * scale_u / scale_a
    floor, p = np.sqrt(F), np.sqrt(P)
    se_floor = sF / (2 * floor) if floor > 0.5 * np.sqrt(sF) else np.sqrt(sF)   # delta method away from 0
    se_p = sP / (2 * p) if p > 0.5 * np.sqrt(sP) else np.sqrt(sP)
    return float(floor), float(p), float(se_floor), float(se_p), int(keep.sum())


def _fit_exponential(A, y, iterations, inflation):
    """Trimmed maximum likelihood of y_k ~ exponential with mean A_k theta, theta >= 0: (theta, kept lines,
    covariance of theta)."""
    from scipy.optimize import nnls
    theta = np.zeros(A.shape[1])
    theta[0] = np.median(y) / np.log(2.0)                     # start: one level (the exponential's median)
    keep = np.ones(y.size, bool)
    for _ in range(iterations):
        m = np.maximum(A @ theta, 1e-12 * max(theta[0], 1e-300) + 1e-300)
        keep_new = y <= TRIM * m
        w = 1.0 / m[keep_new]
        th, _ = nnls(A[keep_new] * w[:, None], y[keep_new] * w)
        th = th / _TRIM_BIAS
        done = np.allclose(th, theta, rtol=1e-9, atol=1e-14 * max(th.max(), 1e-300)) and \
            np.array_equal(keep_new, keep)
        theta, keep = th, keep_new
        if done:
            break
    m = np.maximum(A @ theta, 1e-300)
    Ak = A[keep] / m[keep, None]
    try:
        cov = inflation * np.linalg.inv(Ak.T @ Ak)
    except np.linalg.LinAlgError:         # pragma: no cover - |H| constant over the record: p not separable
        cov = np.full((A.shape[1], A.shape[1]), np.inf)
    return theta, keep, cov


def estimate_frf_noise(H, *, order: int = DEFAULT_ORDER) -> FrfNoise:
    """Noise model of an FRF record, ``H`` (n_ch, n_f) complex (or (n_f,)), fitted per channel."""
    H = np.atleast_2d(np.asarray(H, complex))
    if H.ndim != 2:
        raise AnalysisError(f"FRF noise: expected H of shape (channels, lines), got {H.shape}")
    rows = [fit_channel(h, order=order) for h in H]
    col = [np.array([r[i] for r in rows]) for i in range(5)]
    return FrfNoise(col[0], col[1], col[2], col[3], col[4].astype(int), H.shape[1])


def uniform_frf_noise(sigma: float, n_ch: int, n_lines: int) -> FrfNoise:
    """A known white level (a record's ``noise_std``) as a noise model: floor = sigma, p = 0."""
    z = np.zeros(n_ch)
    return FrfNoise(np.full(n_ch, float(sigma)), z, z.copy(), z.copy(), np.full(n_ch, n_lines), n_lines)


def band_check(H, noise: FrfNoise, f, n_bands: int = 4, *, order: int = DEFAULT_ORDER):
    """Per channel and frequency band (``n_bands`` equal bands): the noise std seen in the roughness over the one
    the model predicts there (1 where the model holds; trimmed lines excluded as in the fit). Bands with fewer
    than 8 lines give NaN. Returns (band edges [Hz] (n_bands+1,), ratios (n_ch, n_bands))."""
    H = np.atleast_2d(np.asarray(H, complex))
    f = np.asarray(f, float)
    edges = np.linspace(f[0], f[-1], n_bands + 1)
    hw = order // 2
    fk = f[hw:f.size - hw]
    out = np.full((H.shape[0], n_bands), np.nan)
    for c, h in enumerate(H):
        u, a = _roughness(h, order)
        m = noise.floor[c] ** 2 + noise.p[c] ** 2 * a
        ok = u <= TRIM * m
        for b in range(n_bands):
            sel = ok & (fk >= edges[b]) & ((fk < edges[b + 1]) if b < n_bands - 1 else (fk <= edges[b + 1]))
            if sel.sum() >= 8:
                out[c, b] = np.sqrt(np.mean(u[sel]) / (np.mean(m[sel]) * _TRIM_BIAS))
    return edges, out


def time_noise(residual, n_params: int):
    """(n_ch,) noise std per channel of a run: RMS of the residual after a fit of ``n_params`` linear
    parameters per channel (sum r^2 / (n_t - n_params))."""
    r = np.atleast_2d(np.asarray(residual, float))
    dof = r.shape[1] - int(n_params)
    if dof < 1:
        raise AnalysisError(f"run noise: expected more samples than fitted parameters ({n_params}), got "
                            f"{r.shape[1]}")
    return np.sqrt(np.sum(r * r, axis=1) / dof)
