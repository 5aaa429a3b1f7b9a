"""Spin speed and rotor angle of a run estimated from its data (pipeline: measurements -> data reduction (noise,
**speed**, data) -> engine).

The format's ``time_s`` is keyphasor time: the keyphasor mark passes the probe at ``time_s = 0`` (rotor angle
0). ``speed_rpm`` is the drive's set point; the true speed may differ by a tachometer offset and drift slowly.
Model of the speed over the fitted window [t_a, t_b] (centre t_c)::

    Omega(t) = Omega_c + alpha (t - t_c),   phi(t) = Omega_c t + alpha (t^2 / 2 - t_c t)     (phi(0) = 0)

a constant offset (Omega_c - nominal) and a linear drift (alpha; ``drift_rpm`` = alpha (t_b - t_a) in rpm over
the window), both extrapolated back to the keyphasor origin. (Omega_c, alpha) are fitted by nonlinear least
squares of the probe signals' mean + 1X..nX harmonics at phi(t), jointly over every channel (each weighted by its
own residual level), with the harmonic amplitudes eliminated (variable projection). Start: the best of a scan of
Omega_c over +-2 spectral lobe widths (2 pi x 2 / T) about the nominal (the 1X frequency peak, refined), so an
offset larger than the Gauss-Newton capture range is found.

Amplitudes: :func:`harmonic_fit_phase` is the fit of :func:`data.harmonic_fit` at phi(t) instead of Omega t. The
covariance of (Omega_c, alpha) is propagated into the amplitudes' standard deviation (a speed error d Omega moves
the phase of nX at the window centre by n d Omega t_c: for a window far from the keyphasor origin that can exceed
the amplitude noise itself).

Used or not: the estimate replaces the nominal speed when it differs significantly from it (chi^2 with 2 degrees
of freedom of (Omega_c - nominal, alpha) in their covariance above the p = 1e-3 quantile, 13.8); otherwise the
nominal speed is kept and nothing changes (data written at exactly the nominal speed reduce as before).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError

RPM = np.pi / 30.0                  # rad/s per rpm
CHI2_2_P1E3 = -2.0 * np.log(1e-3)   # 13.8: chi^2 quantile, 2 degrees of freedom, p = 1e-3
CHI2_1_P1E3 = 10.828                # the same with 1 degree of freedom (no drift fitted)


def phase_angle(t, speed_c, alpha, t_c):
    """phi(t) = Omega_c t + alpha (t^2/2 - t_c t): rotor angle with phi(0) = 0, speed Omega_c at t_c."""
    t = np.asarray(t, float)
    return speed_c * t + alpha * (0.5 * t * t - t_c * t)


def _design(phi, n_fit, extra=None):
    """Columns 1, cos phi, sin phi, ..., cos n_fit phi, sin n_fit phi (powers of e^{i phi}), then the columns
    ``extra`` (n_t, k) if given (the tones' :func:`tone_columns`)."""
    e1 = np.exp(1j * np.asarray(phi, float))
    X = np.empty((e1.size, 2 * n_fit + 1))
    X[:, 0] = 1.0
    e = np.ones_like(e1)
    for n in range(1, n_fit + 1):
        e = e * e1
        X[:, 2 * n - 1], X[:, 2 * n] = e.real, e.imag
    return X if extra is None else np.column_stack([X, extra])


def tone_columns(t, omegas):
    """(n_t, 2 len(omegas)) columns cos w t, sin w t of non-synchronous tones at ``omegas`` [rad/s] (:mod:`tones`)."""
    t = np.asarray(t, float)
    cols = [f(w * t) for w in omegas for f in (np.cos, np.sin)]
    return np.column_stack(cols) if cols else np.empty((t.size, 0))


def harmonic_fit_phase(phi, Y, n_fit, *, t=None, tones=()):
    """Joint fit of mean + n = 1..n_fit harmonics of the rotor angle ``phi(t)`` per row of Y: (amplitudes
    (n_ch, n_fit) complex Y_n = a_n - i b_n, std of the real/imaginary parts (n_fit,) per unit noise, residual
    (n_ch, n_t)). With phi = speed t this is :func:`data.harmonic_fit`. ``tones`` [rad/s] at times ``t``:
    non-synchronous lines fitted with the harmonics (:mod:`tones`); the harmonics' std is then that of the
    joint design."""
    phi = np.asarray(phi, float)
    Y = np.atleast_2d(np.asarray(Y, float))
    X = _design(phi, n_fit, tone_columns(t, tones) if len(tones) else None)
    coef, *_ = np.linalg.lstsq(X, Y.T, rcond=None)
    resid = Y - (X @ coef).T
    cov = np.linalg.inv(X.T @ X)[:2 * n_fit + 1, :2 * n_fit + 1]
    coef = coef[:2 * n_fit + 1]
    a, b = coef[1::2], coef[2::2]
    amp = (a - 1j * b).T
    std = np.sqrt(0.5 * (np.diag(cov)[1::2] + np.diag(cov)[2::2]))
    return amp, std, resid


@dataclass(frozen=True)
class SpeedEstimate:
    """Speed of a run from its data. ``speed`` [rad/s] at the window centre ``t_c``, ``alpha`` [rad/s^2];
    ``cov`` their 2 x 2 covariance; ``nominal`` [rad/s]; ``used``: the estimate differs significantly from the
    nominal (chi^2 ``chi2`` > 13.8) and replaces it; ``window`` (t_a, t_b)."""
    speed: float
    alpha: float
    t_c: float
    cov: np.ndarray
    nominal: float
    chi2: float
    used: bool
    window: tuple

    @property
    def speed_rpm(self):
        return self.speed / RPM

    @property
    def offset_rpm(self):
        return (self.speed - self.nominal) / RPM

    @property
    def drift_rpm(self):
        """Speed change over the window, rpm."""
        return self.alpha * (self.window[1] - self.window[0]) / RPM

    def phi(self, t):
        """Rotor angle at ``t``: the estimate if ``used``, else nominal x t."""
        if self.used:
            return phase_angle(t, self.speed, self.alpha, self.t_c)
        return self.nominal * np.asarray(t, float)

    def as_dict(self):
        s = np.sqrt(np.maximum(np.diag(self.cov), 0.0)) / RPM
        T = self.window[1] - self.window[0]
        return {"nominal_rpm": self.nominal / RPM, "speed_rpm": self.speed_rpm, "std_rpm": float(s[0]),
                "offset_rpm": self.offset_rpm, "drift_rpm_over_window": self.drift_rpm,
                "drift_std_rpm": float(s[1] * T), "window_s": [float(self.window[0]), float(self.window[1])],
                "chi2_vs_nominal": self.chi2, "used": self.used}


def _weights(Y, phi, n_fit, t, tones):
    _, _, r = harmonic_fit_phase(phi, Y, n_fit, t=t, tones=tones)
    s = np.sqrt(np.mean(r * r, axis=1))
    return 1.0 / np.maximum(s, 1e-300 + 1e-12 * max(float(s.max()), 1e-300))


def _residual(theta, t, Yw, t_c, n_fit, tc=None):
    phi = phase_angle(t, theta[0], theta[1], t_c)
    X = _design(phi, n_fit, tc)
    coef = np.linalg.solve(X.T @ X, X.T @ Yw.T)        # normal equations: the columns are nearly orthogonal
    return (Yw - (X @ coef).T).ravel()


def estimate_speed(t, Y, nominal, *, n_fit: int = 6, drift: bool = True, tones=()) -> SpeedEstimate:
    """Speed offset and linear drift of a run from probe signals ``Y`` (n_ch, n_t) at keyphasor times ``t``;
    ``nominal`` [rad/s] > 0 is the set point. ``tones`` [rad/s]: non-synchronous lines fitted beside the
    harmonics (:mod:`tones`), so that a line near nX does not pull the speed. See the module docstring."""
    from scipy.optimize import least_squares
    t = np.asarray(t, float)
    Y = np.atleast_2d(np.asarray(Y, float))
    if not nominal > 0:
        raise AnalysisError(f"speed estimate: expected a nominal speed > 0 rad/s, got {nominal}")
    if Y.shape[1] != t.size or t.size < 4 * (2 * n_fit + 3):
        raise AnalysisError(f"speed estimate: expected >= {4 * (2 * n_fit + 3)} samples in t and in each "
                            f"channel, got t {t.size}, Y {Y.shape}")
    T = float(t[-1] - t[0])
    t_c = 0.5 * float(t[0] + t[-1])
    tc = tone_columns(t, tones) if len(tones) else None
    Yw = Y * _weights(Y, nominal * t, n_fit, t, tones)[:, None]
    # scan of the centre speed over +-2 lobe widths (lobe: 2 pi / T) about the nominal, 2 points per lobe
    # (Gauss-Newton captures within about half a lobe)
    grid = nominal + (2 * np.pi / T) * np.linspace(-2.0, 2.0, 9)
    cost = [np.sum(_residual((w, 0.0), t, Yw, t_c, n_fit, tc) ** 2) for w in grid]
    w0 = float(grid[int(np.argmin(cost))])
    x_scale = np.array([1.0 / T, 1.0 / T ** 2])
    if drift:
        sol = least_squares(_residual, np.array([w0, 0.0]), args=(t, Yw, t_c, n_fit, tc), x_scale=x_scale,
                            method="lm", xtol=1e-12, ftol=1e-12)
        theta, Jt = sol.x, sol.jac
    else:
        sol = least_squares(lambda th: _residual((th[0], 0.0), t, Yw, t_c, n_fit, tc), np.array([w0]),
                            x_scale=x_scale[:1], method="lm", xtol=1e-12, ftol=1e-12)
        theta, Jt = np.array([sol.x[0], 0.0]), np.column_stack([sol.jac[:, 0], np.zeros(sol.jac.shape[0])])
    # weighted residuals have unit variance per channel: cov = (J^T J)^-1 (the projected Jacobian of VarPro
    # is the full one with the linear parameters eliminated, so this is the marginal covariance)
    r = sol.fun
    dof = max(r.size - Y.shape[0] * (2 * n_fit + 1 + 2 * len(tones)) - (2 if drift else 1), 1)
    s2 = float(r @ r) / dof
    JTJ = Jt.T @ Jt
    if not drift:
        JTJ[1, 1] = 1.0
    cov = s2 * np.linalg.inv(JTJ)
    if not drift:
        cov[1, :] = cov[:, 1] = 0.0
    d = np.array([theta[0] - nominal, theta[1]])
    chi2 = float(d @ np.linalg.solve(cov, d)) if drift else float(d[0] ** 2 / cov[0, 0])
    used = chi2 > (CHI2_2_P1E3 if drift else CHI2_1_P1E3)
    return SpeedEstimate(float(theta[0]), float(theta[1]), t_c, cov, float(nominal), chi2, bool(used),
                         (float(t[0]), float(t[-1])))


def speed_phase_variance(est: SpeedEstimate):
    """Variance [rad^2] of the rotor angle over the window from the speed estimate (0 if it is not used): the
    harmonic amplitudes take the window's mean phase, phi(t_c) = Omega_c t_c - alpha t_c^2 / 2, so
    var = g^T cov g with g = (t_c, -t_c^2 / 2). A speed error moves the phase of nX by n times that."""
    if not est.used:
        return 0.0
    g = np.array([est.t_c, -0.5 * est.t_c ** 2])
    return float(g @ est.cov @ g)


def harmonic_std(std1, sigma_ch, amp, est: SpeedEstimate):
    """(n_ch, n_fit) std of the real/imaginary parts of the amplitudes ``amp``: the noise part (``std1`` per
    unit noise (n_fit,), ``sigma_ch`` (n_ch,)) and the speed part n^2 |Y_n|^2 var(phi) / 2 in quadrature."""
    n = np.arange(1, amp.shape[1] + 1)
    v = (np.asarray(std1)[None, :] * np.asarray(sigma_ch)[:, None]) ** 2
    v = v + 0.5 * n[None, :] ** 2 * np.abs(amp) ** 2 * speed_phase_variance(est)
    return np.sqrt(v)
