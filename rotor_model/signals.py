"""Base-motion signals with analytic first and second derivatives (used by the scenarios and benchmarks).

Each signal is a callable ``t -> (value, first derivative, second derivative)`` accepting scalars or arrays.
:func:`base_motion` combines signals per axis into the 18-input callable the solvers and the FMU take.
The study gives amplitudes only; shapes and durations are parameters, documented by each scenario.

Where a derivative jumps (the ends of a pulse or a ramp), the value at the instant itself is the one that follows it
(right-continuous): a master that samples a signal at a communication point gets what holds over the step that
starts there, which is what a co-simulation slave extrapolates from. An instant within :data:`SNAP` (relative)
of such an end counts as after it, so that the rounding of ``start + duration`` does not decide on which side a
sample at the end falls (0.1 + 0.05 is 0.15000000000000002 in floating point, above 150 * 1e-3).
"""
from __future__ import annotations

import numpy as np

from .base_motion import AXES
from .errors import AnalysisError

#: relative tolerance on the instant where a signal's derivative jumps (see the module docstring)
SNAP = 1e-12


def _within(t, start, end):
    """start <= t < end, with the ends snapped by SNAP (relative to max(1, |t|))."""
    tol = SNAP * np.maximum(1.0, np.abs(t))
    return (t >= start - tol) & (t < end - tol)


def sine(amplitude: float, frequency_hz: float, phase: float = 0.0):
    """a sin(2 pi f t + phase) [unit of a]."""
    w = 2 * np.pi * frequency_hz

    def s(t):
        t = np.asarray(t, dtype=float)
        ph = w * t + phase
        return amplitude * np.sin(ph), amplitude * w * np.cos(ph), -amplitude * w * w * np.sin(ph)
    return s


def cosine_pulse(amplitude: float, start: float, duration: float):
    """Smooth bump a (1 - cos(2 pi (t - t0)/tau))/2 on [t0, t0 + tau), zero elsewhere (value and slope continuous;
    the acceleration jumps at both ends).

    A base "impact" of displacement amplitude ``a`` [m]: the base moves out and back within ``tau`` [s].
    """
    if not duration > 0:
        raise AnalysisError(f"pulse duration: expected a value > 0 s, got {duration!r}")
    w = 2 * np.pi / duration

    def s(t):
        t = np.asarray(t, dtype=float)
        on = _within(t, start, start + duration)
        ph = w * (t - start)
        return (np.where(on, amplitude * (1 - np.cos(ph)) / 2, 0.0),
                np.where(on, amplitude * w * np.sin(ph) / 2, 0.0),
                np.where(on, amplitude * w * w * np.cos(ph) / 2, 0.0))
    return s


def smooth_step(amplitude: float, start: float, duration: float):
    """Smooth ramp from 0 to a over [t0, t0 + tau) (raised cosine), then held."""
    if not duration > 0:
        raise AnalysisError(f"ramp duration: expected a value > 0 s, got {duration!r}")
    w = np.pi / duration

    def s(t):
        t = np.asarray(t, dtype=float)
        on = _within(t, start, start + duration)
        ph = np.where(t >= start + duration - SNAP * np.maximum(1.0, np.abs(t)), np.pi,
                      np.clip(w * (t - start), 0.0, np.pi))
        return (amplitude * (1 - np.cos(ph)) / 2, np.where(on, amplitude * w * np.sin(ph) / 2, 0.0),
                np.where(on, amplitude * w * w * np.cos(ph) / 2, 0.0))
    return s


def total(*signals):
    """Sum of signals."""
    def s(t):
        parts = [g(t) for g in signals]
        return tuple(sum(p[i] for p in parts) for i in range(3))
    return s


def base_motion(**axes):
    """18-input callable from per-axis signals, e.g. ``base_motion(x=cosine_pulse(...), rz=sine(...))``.

    Axis names: x, y, z (translations of O_s [m]), rx, ry, rz (theta_s, phi_s, psi_s [rad]).
    Returns ``f(t) -> ndarray (18,)`` for a scalar t, or (n, 18) for an array.
    """
    unknown = set(axes) - set(AXES)
    if unknown:
        raise AnalysisError(f"base_motion axes: expected names among {AXES}, got {sorted(unknown)}")

    def f(t):
        t_arr = np.asarray(t, dtype=float)
        out = np.zeros(t_arr.shape + (18,))
        for name, sig in axes.items():
            i = 3 * AXES.index(name)
            v, d, dd = sig(t_arr)
            out[..., i], out[..., i + 1], out[..., i + 2] = v, d, dd
        return out
    return f
