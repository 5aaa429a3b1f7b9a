"""Static, modal, Campbell, stability, FRF and steady unbalance analyses of the fixed-base model.

Equation (physics.md 0 with D*, K*, F* = 0)::

    M q'' + (D_b + Omega G + D_i) q' + (K_s + K_b + Omega K_i) q = W + F_u

All functions are pure: ``analysis(model, speed, ...) -> result``; speeds in rad/s, frequencies in Hz at the edges.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq
from scipy.sparse.linalg import ArpackError

from ..errors import AnalysisError
from . import state_space
from ..results import CampbellResult, FRFResult, ModalResult, StabilityResult, StaticResult, UnbalanceResult
from ..units import rad_s_to_rpm


def _check_speed(speed):
    s = float(speed)
    if not math.isfinite(s) or s < 0:
        raise AnalysisError(f"speed: expected a finite value >= 0 rad/s, got {speed!r}")
    return s


def _sensor_values(model, vec):
    return {name: vec[i] for name, i in model.sensors}


def static(model, speed: float = 0.0) -> StaticResult:
    """Static deflection under gravity, (K_s + K_b + Omega K_i) q = W (physics.md 5.4); shaft DOFs."""
    speed = _check_speed(speed)
    q = np.linalg.solve(model.K0(speed), model.gravity_force())[:model.n_shaft_dof]
    return StaticResult(speed, q, {k: float(v) for k, v in _sensor_values(model, q).items()})


def state_matrix(model, speed: float) -> np.ndarray:
    """First-order matrix A of x' = A x, x = [q; q'] (fixed base; :mod:`.state_space`)."""
    return state_space.state_matrix(model.M, model.K0(speed), model.C0(speed))


def whirl_ratio(model, shapes: np.ndarray) -> np.ndarray:
    """Signed whirl measure of complex mode shapes: sum_n 2 Im(conj(U_n) W_n) / sum_n (|U_n|^2 + |W_n|^2).

    +1 is a circular forward orbit (u/w = -i for e^{i w t}, i.e. the sense of spin; physics.md 1), -1 backward.
    """
    U = shapes[0::4]
    W = shapes[1::4]
    num = 2.0 * np.sum(np.imag(np.conj(U) * W), axis=0)
    den = np.sum(np.abs(U) ** 2 + np.abs(W) ** 2, axis=0)
    return num / np.where(den > 0, den, 1.0)


#: the ARPACK path of :func:`modal` widens its search until a mode it did not find could only lie below the
#: n-th damped frequency if it were damped more than this (see :func:`_lowest_oscillatory`)
ARPACK_DAMPING_GUARD = 0.5


def _lowest_oscillatory(M, K, C, n_modes, w_min):
    """Eigenpairs of A containing the ``n_modes`` oscillatory modes of lowest damped frequency (ARPACK), or None
    when ARPACK cannot be used (K singular, no convergence, or the search would cover most of the spectrum).

    ARPACK in shift-invert mode about 0 returns the k eigenvalues of smallest modulus; every other one has
    |lambda| >= R, the largest modulus found. A mode it missed with a damped frequency below F, the n-th found,
    would have Im(lambda) < F <= |lambda| and thus a damping ratio above sqrt(1 - (F / R)^2): k grows until that
    bound exceeds :data:`ARPACK_DAMPING_GUARD`."""
    N = 2 * M.shape[0]
    k = 2 * n_modes + 8
    guard = math.sqrt(1.0 - ARPACK_DAMPING_GUARD ** 2)
    while 4 * k <= N:
        try:
            lam, vec = state_space.lowest_modes(M, K, C, k)
        except (ValueError, ArpackError):
            return None
        w = np.sort(lam.imag[lam.imag > w_min])
        if w.size >= n_modes and w[n_modes - 1] <= guard * np.max(np.abs(lam)):
            return lam, vec
        k = int(1.5 * k) + 2
    return None


def modal(model, speed: float = 0.0, *, n_modes: int | None = None, min_frequency_hz: float = 1e-3,
          method: str = "auto") -> ModalResult:
    """Complex modes of the fixed-base model at ``speed`` [rad/s]: damped frequency, damping ratio, whirl.

    Oscillatory modes are eigenvalues with Im(lambda) > 2 pi min_frequency_hz; real (overdamped) poles are
    returned separately. Modes are sorted by damped frequency.

    ``method``: "dense" solves for every mode (LAPACK dgeev on the state matrix); "arpack" computes only the
    ``n_modes`` lowest (:func:`_lowest_oscillatory`: ARPACK shift-invert about 0, the same modes, frequencies,
    damping, whirl and shapes as the dense path to round-off; ``real_poles`` then holds only the real poles found,
    those of smallest modulus); "auto" (default) takes ARPACK when ``n_modes`` is given and the model is large
    enough for it to pay (state size >= 4 (2 n_modes + 8)), else the dense path, which is also the fallback.
    """
    speed = _check_speed(speed)
    if method not in ("auto", "dense", "arpack"):
        raise AnalysisError(f"method: expected 'auto', 'dense' or 'arpack', got {method!r}")
    if n_modes is not None and (not isinstance(n_modes, (int, np.integer)) or n_modes < 1):
        raise AnalysisError(f"n_modes: expected an integer >= 1 or None, got {n_modes!r}")
    if method == "arpack" and n_modes is None:
        raise AnalysisError("n_modes: the 'arpack' method computes the n lowest modes, got n_modes=None")
    n = model.n_shaft_dof      # shapes are reported on the shaft DOFs (support DOFs, if any, are left out)
    M, K, C = model.M, model.K0(speed), model.C0(speed)
    found = None
    if n_modes is not None and method != "dense":
        found = _lowest_oscillatory(M, K, C, int(n_modes), 2 * np.pi * min_frequency_hz)
        if found is None and method == "arpack":
            raise AnalysisError(f"n_modes: ARPACK could not isolate the {n_modes} lowest modes of this model "
                                "(singular stiffness, no convergence, or too large a part of the spectrum); use "
                                "method='dense'")
    lam, vec = found if found is not None else state_space.modes(M, K, C)
    osc = lam.imag > 2 * np.pi * min_frequency_hz
    real = np.abs(lam.imag) <= 1e-9 * np.maximum(np.abs(lam), 1.0)
    order = np.argsort(lam[osc].imag)
    ev = lam[osc][order]
    shapes = vec[:n, osc][:, order]
    if n_modes is not None:
        ev, shapes = ev[:n_modes], shapes[:, :n_modes]
    # normalise each shape to unit max displacement (translational dofs)
    trans = np.abs(shapes[np.r_[0:n:4, 1:n:4]])
    k = np.argmax(trans, axis=0)
    idx = np.where(k < n // 4, 4 * k, 4 * (k - n // 4) + 1)
    shapes = shapes / shapes[idx, np.arange(shapes.shape[1])]
    rp = np.sort(lam[real].real)[::-1]
    return ModalResult(speed, ev, shapes, whirl_ratio(model, shapes), rp)


def campbell(model, speeds, *, n_modes: int = 8, orders=(1.0,)) -> CampbellResult:
    """Damped frequencies over ``speeds`` [rad/s] and the critical speeds where a mode crosses ``order`` x speed."""
    sp = np.asarray([_check_speed(s) for s in speeds])
    if sp.size < 2 or np.any(np.diff(sp) <= 0):
        raise AnalysisError("speeds: expected at least 2 strictly increasing speeds [rad/s]")
    F = np.full((sp.size, n_modes), np.nan); Z = F.copy(); W = F.copy()
    for i, s in enumerate(sp):
        r = modal(model, s, n_modes=n_modes)
        k = r.eigenvalues.size
        F[i, :k] = r.damped_frequency_hz
        Z[i, :k] = r.damping_ratio
        W[i, :k] = r.whirl_ratio
    crit = []
    for order in orders:
        for m in range(n_modes):
            g = F[:, m] - order * sp / (2 * np.pi)
            for i in np.nonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)[0]:
                def h(s, m=m):
                    r = modal(model, s, n_modes=m + 1)
                    return r.damped_frequency_hz[m] - order * s / (2 * np.pi)
                try:
                    s0 = brentq(h, sp[i], sp[i + 1], xtol=1e-6)
                except ValueError:
                    s0 = sp[i] - g[i] * (sp[i + 1] - sp[i]) / (g[i + 1] - g[i])
                r = modal(model, s0, n_modes=m + 1)
                crit.append({"speed_rad_s": float(s0), "speed_rpm": rad_s_to_rpm(s0), "mode": m,
                             "frequency_hz": float(r.damped_frequency_hz[m]), "whirl": r.whirl[m],
                             "order": float(order)})
    crit.sort(key=lambda c: c["speed_rad_s"])
    return CampbellResult(sp, F, Z, W, tuple(crit))


def _max_growth(model, speed):
    lam = state_space.eigenvalues(model.M, model.K0(speed), model.C0(speed))
    osc = lam[lam.imag > 1e-6]
    i = int(np.argmax(osc.real))
    return osc[i]


def stability_threshold(model, *, max_speed: float = 6000.0, n_grid: int = 60) -> StabilityResult:
    """Lowest speed [rad/s] at which a mode's real part becomes positive (internal-damping instability, 4.3).

    A grid of ``n_grid`` speeds up to ``max_speed`` brackets the first sign change, Brent's method refines it.
    """
    grid = np.linspace(0.0, float(max_speed), n_grid + 1)
    if _max_growth(model, grid[0]).real > 0:
        lam = _max_growth(model, 0.0)
        return StabilityResult(0.0, lam.imag / (2 * np.pi), "n/a (unstable at rest)", float(max_speed))
    for a, b in zip(grid[:-1], grid[1:]):
        cur = _max_growth(model, b).real
        if cur > 0:
            s = brentq(lambda x: _max_growth(model, x).real, a, b, xtol=1e-6 * max(b, 1.0))
            r = modal(model, s * (1 + 1e-6))
            i = int(np.argmax(r.eigenvalues.real))
            return StabilityResult(float(s), float(r.damped_frequency_hz[i]), r.whirl[i], float(max_speed))
    return StabilityResult(math.inf, math.nan, "none", float(max_speed))


def _frozen(model, speed):
    """Stiffness of the rig's state-dependent effects frozen at rest (effect_ops.frozen_stiffness), 0 if none.

    At speed a time-varying or nonlinear effect makes the system non-LTI: no FRF exists, hence the error."""
    from ..effect_ops import frozen_stiffness
    dK = frozen_stiffness(model)
    if dK is None:
        return 0.0
    if speed != 0.0:
        kinds = sorted({type(op).__name__ for op in model.extra["effects"] if hasattr(op, "tangent_stiffness")})
        raise AnalysisError(f"speed: an FRF with the time-varying/nonlinear effects {kinds} exists only at rest "
                            f"(speed 0), got {speed!r} rad/s; use time integration or harmonic balance at speed")
    return dK


def frf(model, speed: float, frequency_hz, excitation, response=None) -> FRFResult:
    """Receptance [m/N] from a unit force at ``excitation = (station, 'x'|'z')`` to each response channel.

    ``response``: list of (name, station, direction); default the model's sensors. Direct solve per frequency of
    [-w^2 M + i w C0 + K0] h = e (physics.md 7.2). Effects that change the stiffness (stiffness asymmetry,
    breathing crack, cubic bearing) are frozen at rest: the stiffness at the rest angle, the cubic bearing
    linearised about the static sag (effect_ops.frozen_stiffness); such FRFs exist only at speed 0.
    """
    speed = _check_speed(speed)
    f = np.asarray(frequency_hz, dtype=float)
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise AnalysisError("frequency_hz: expected a 1-D array of finite frequencies >= 0 Hz")
    station, direction = excitation
    j = model.station_dof(station, direction)
    if response is None:
        chans = list(model.sensors)
    else:
        chans = [(name, model.station_dof(s, d)) for name, s, d in response]
    K, C, M = model.K0(speed) + _frozen(model, speed), model.C0(speed), model.M
    rhs = np.zeros(model.n_dof, dtype=complex)
    rhs[j] = 1.0
    out = {name: np.empty(f.size, dtype=complex) for name, _ in chans}
    for k, fk in enumerate(f):
        w = 2 * np.pi * fk
        h = np.linalg.solve(K - w * w * M + 1j * w * C, rhs)
        for name, i in chans:
            out[name][k] = h[i]
    return FRFResult(speed, f, (station, direction), out)


def unbalance_load(model, speed: float) -> np.ndarray:
    """Complex 1X load F of the model's unbalances: forcing Re(F e^{i speed t}) (physics.md 5.3) [N]."""
    F = np.zeros(model.n_dof, dtype=complex)
    for ub in model.unbalances:
        a = ub.md * speed ** 2 * np.exp(1j * ub.phase)
        F[model.dof(ub.node, "u")] += -1j * a
        F[model.dof(ub.node, "w")] += a
    return F


def unbalance_response(model, speed: float) -> UnbalanceResult:
    """Steady 1X response to the model's unbalances at ``speed`` [rad/s] (physics.md 5.3), plus the static sag.

    Forcing on (u, w) of an unbalance m_u d at phase alpha: m_u d Omega^2 [sin(Omega t + alpha), cos(Omega t +
    alpha)] = Re(F e^{i Omega t}) with F = m_u d Omega^2 e^{i alpha} [-i, 1].
    """
    speed = _check_speed(speed)
    F = unbalance_load(model, speed)
    Z = model.K0(speed) - speed ** 2 * model.M + 1j * speed * model.C0(speed)
    X = np.linalg.solve(Z, F)
    st = static(model, speed)
    return UnbalanceResult(speed, {n: complex(X[i]) for n, i in model.sensors}, st.at_sensors)
