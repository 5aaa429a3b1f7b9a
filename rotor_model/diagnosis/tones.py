"""Non-synchronous tones of a run, found and fitted beside the harmonics (pipeline: measurements -> data
reduction (noise, speed, **tones**, data) -> engine).

A run's probe signals hold, besides the rotor's harmonics nX, lines that are not locked to the rotor angle: a
rolling bearing's ball-pass frequencies (outer race about 0.4 Z n_rev, often near 3X for a few rolling
elements), a gear mesh, the mains, a mode rung by an impact. On a record of T seconds a line at f leaks into the
harmonic nX of frequency f_n with the weight of the window's spectrum at (f - f_n) T lobes (rectangular
window: |sinc|, 0.21 at 1.5 lobes, 0.07 at 4.5), so a ball-pass tone of a few newtons puts tens of noise units
into a 3X estimated on 2 s, and the diagnosis then reads the tone as the rotor's own 3X (a crack, a
misalignment).

Model of a run's channel c::

    y_c(t) = mean + sum_{n=1..n_fit} Re(Y_nc e^{i n phi(t)}) + sum_k (a_kc cos w_k t + b_kc sin w_k t) + e_c(t)

one frequency w_k per tone shared by every channel (a force line excites every probe at its own frequency),
amplitudes per channel. The tones are found one at a time (a greedy search, the usual way of extracting
sinusoids from a short record):

1. residual of the current fit (harmonics and the tones found so far), each channel weighted by its noise
   (the residual RMS, or the file's ``noise_std``);
2. for each frequency of a grid over [f_lo, f_hi] = [0.5, harmonics + 1] x the rotation frequency (8 points per
   lobe 1 / T), the drop in the weighted sum of squares when a cos / sin pair at that frequency is added to the
   fit (the pair projected onto the complement of the current columns, so what the harmonics already explain
   does not count); frequencies within ``EXCLUDE_LOBES`` = 0.25 lobe of a harmonic n phi'(t) / 2 pi are not
   searched (a line that close cannot be told from the harmonic's own amplitude on this record);
3. the best grid point refined by a bounded scalar search within one grid step;
4. accepted when the drop exceeds the chi^2 quantile with 2 n_ch degrees of freedom at p / M (a Bonferroni
   bound over the search; p = 1e-3 per run, ``P_FALSE``). M = ``TRIALS_PER_LOBE`` (f_hi - f_lo) T: the maximum
   over a continuous frequency exceeds a level more often than the (f_hi - f_lo) T independent lobes alone would
   (measured on 300 runs of harmonics and white noise, 4 channels: the drop's tail at 25 and 30 was 2.2 and 3.1
   times that count's), so each lobe counts as 3 trials.

The harmonics are then fitted jointly with the tones (:func:`speed.harmonic_fit_phase` with ``tones``): their
estimates are free of the tones' leakage, and their standard deviations come from the joint design, so a
harmonic with a tone within a lobe gets the larger uncertainty it really has on that record.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.stats import chi2 as _chi2

from .speed import _design, tone_columns

P_FALSE = 1e-3          #: probability per run of a tone accepted in noise alone (Bonferroni over the search)
EXCLUDE_LOBES = 0.25    #: no tone searched within this many lobes (1 / T) of a harmonic
OVERSAMPLE = 8          #: grid points per lobe
MAX_TONES = 4
BLOCK_NUMBERS = 2_000_000   #: numbers per (frequencies x samples) array of the search (memory, not results)
TRIALS_PER_LOBE = 3.0   #: independent trials per lobe of the search (calibrated on noise, module docstring)


@dataclass(frozen=True)
class Tone:
    """A non-synchronous line of a run: ``hz``; ``order`` = hz / rotation frequency at the window centre;
    ``lobes`` its distance to the nearest harmonic in lobes 1 / T; ``amplitude`` (n_ch,) [m] per channel;
    ``drop`` the chi^2 drop that accepted it, ``threshold`` the level it had to exceed."""
    hz: float
    order: float
    lobes: float
    amplitude: tuple
    drop: float
    threshold: float

    def as_dict(self, names):
        return {"hz": self.hz, "order": self.order, "lobes_from_harmonic": self.lobes,
                "amplitude_m": {n: float(a) for n, a in zip(names, self.amplitude)},
                "chi2_drop": self.drop, "threshold": self.threshold}


def _pair_drop(Q, R, C, S):
    """Drop of sum |R|^2 (rows: weighted channels, already orthogonal to Q's columns) when the pairs (C_j, S_j)
    (rows of C, S: one frequency each) are added to the columns Q (orthonormal): (n_f,)."""
    Cp = C - (C @ Q) @ Q.T
    Sp = S - (S @ Q) @ Q.T
    a = np.einsum("ij,ij->i", Cp, Cp)
    b = np.einsum("ij,ij->i", Cp, Sp)
    c = np.einsum("ij,ij->i", Sp, Sp)
    rc, rs = R @ Cp.T, R @ Sp.T
    det = np.maximum(a * c - b * b, 1e-300)
    return ((c * rc ** 2 - 2 * b * rc * rs + a * rs ** 2) / det).sum(axis=0)


def find_tones(t, phi, Y, n_fit, harmonics, sigma=None, *, p_false: float = P_FALSE,
               max_tones: int = MAX_TONES) -> list:
    """Non-synchronous tones of the run ``Y`` (n_ch, n_t) at times ``t`` with rotor angle ``phi`` (see the module
    docstring): a list of :class:`Tone`, strongest first. ``sigma`` (n_ch,): the channels' noise std (default:
    the residual RMS of the harmonic fit, updated as tones are found)."""
    t = np.asarray(t, float)
    Y = np.atleast_2d(np.asarray(Y, float))
    n_ch, n_t = Y.shape
    T = float(t[-1] - t[0])
    dphi = np.gradient(np.asarray(phi, float), t)
    fr = float(np.mean(dphi)) / (2 * np.pi)            # rotation frequency over the window [Hz]
    fr_lo, fr_hi = float(dphi.min()) / (2 * np.pi), float(dphi.max()) / (2 * np.pi)
    f_lo, f_hi = 0.5 * fr, (harmonics + 1.0) * fr
    step = 1.0 / (OVERSAMPLE * T)
    grid = np.arange(f_lo, f_hi, step)
    n = np.arange(1, n_fit + 1)

    def allowed(f):
        # distance to the band each harmonic sweeps over the window (a drifting speed widens it)
        lo, hi = n[:, None] * fr_lo, n[:, None] * fr_hi
        d = np.maximum(np.maximum(lo - f[None, :], f[None, :] - hi), 0.0).min(axis=0)
        return d * T >= EXCLUDE_LOBES, d * T

    ok, _ = allowed(grid)
    grid = grid[ok]
    M = max(TRIALS_PER_LOBE * (f_hi - f_lo) * T, 1.0)
    thr = float(_chi2.isf(p_false / M, 2 * n_ch))
    tones, omegas = [], []
    fixed_sigma = sigma is not None
    while len(tones) < max_tones and grid.size:
        X = _design(phi, n_fit, tone_columns(t, omegas))
        Q, _ = np.linalg.qr(X)
        R = Y - (Y @ Q) @ Q.T
        dof = max(n_t - X.shape[1], 1)
        s = np.asarray(sigma, float) if fixed_sigma else np.sqrt(np.sum(R * R, axis=1) / dof)
        Rw = R / np.maximum(s, 1e-300)[:, None]
        drop = np.empty(grid.size)
        nb = max(1, min(256, BLOCK_NUMBERS // n_t))        # frequencies per block: (nb, n_t) arrays of ~16 MB
        for j in range(0, grid.size, nb):
            g = grid[j:j + nb]
            drop[j:j + nb] = _pair_drop(Q, Rw, np.cos(2 * np.pi * np.outer(g, t)),
                                        np.sin(2 * np.pi * np.outer(g, t)))
        k = int(np.argmax(drop))

        def neg(f):
            return -float(_pair_drop(Q, Rw, np.cos(2 * np.pi * f * t)[None], np.sin(2 * np.pi * f * t)[None])[0])

        res = minimize_scalar(neg, bounds=(grid[k] - step, grid[k] + step), method="bounded",
                              options={"xatol": 1e-4 * step})
        f_best, d_best = (float(res.x), -float(res.fun)) if -res.fun > drop[k] else (float(grid[k]), drop[k])
        good, dist = allowed(np.array([f_best]))
        if not good[0]:
            f_best, d_best = float(grid[k]), float(drop[k])
            dist = allowed(np.array([f_best]))[1]
        if d_best <= thr:
            break
        omegas.append(2 * np.pi * f_best)
        coef, *_ = np.linalg.lstsq(_design(phi, n_fit, tone_columns(t, omegas)), Y.T, rcond=None)
        ab = coef[-2:]
        tones.append(Tone(f_best, f_best / fr, float(dist[0]), tuple(float(v) for v in np.hypot(ab[0], ab[1])),
                          float(d_best), thr))
        grid = grid[np.abs(grid - f_best) > 0.5 / T]          # not the same line again
    return tones
