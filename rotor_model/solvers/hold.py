"""The input hold of a co-simulation step: how the stepper continues the inputs received at a communication point
over the substeps that follow (:meth:`~rotor_model.solvers.stepper.Stepper.advance`), and how it fills in the
step just finished once the inputs at its end are known.

This is the one definition of both: the stepper calls :func:`hold_weights` and :func:`interpolation_weights`
through this module, and the native FMU exporter (:func:`rotor_model.native.export.hold_table`) tabulates the same
functions for the C runtime.
"""
from __future__ import annotations

import numpy as np

#: P, P', P'' at sigma = 0 and 1 of the quintic sum_k c_k sigma^k (rows), for the interpolation's coefficients
_QUINTIC = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                     [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
                     [0.0, 0.0, 2.0, 0.0, 0.0, 0.0],
                     [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
                     [0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
                     [0.0, 0.0, 2.0, 6.0, 12.0, 20.0]])
_QUINTIC_INV = np.linalg.inv(_QUINTIC)


def hold_weights(hs: float, n_sub: int, dt_prev: float | None) -> np.ndarray:
    """The input hold over a communication step: weights (n_sub, 3, 6) such that, per axis, the inputs at the end
    of substep j are ``W[j] @ (p, v, a, p_prev, v_prev, a_prev)`` (value, rate, acceleration now and at the
    previous communication point, ``dt_prev`` before; None: no previous point, or inputs all zero).

    Taylor hold from the derivatives the master gives: values to third order, rates to second, accelerations to
    first, with the jerk estimated from the rates and the previous acceleration, 2 (v - v_prev - a_prev dt) /
    dt^2: the constant jerk that takes (v_prev, a_prev) to v over dt (zero without a previous point). Unlike the
    difference (a - a_prev) / dt of the accelerations (as accurate on smooth inputs: both are off by O(snap dt)),
    it stays zero where the acceleration jumps at a communication point, where the rates show no jump; the
    difference of accelerations would extrapolate such a jump a whole step further."""
    W = np.zeros((n_sub, 3, 6))
    for j in range(n_sub):
        tau = (j + 1) * hs
        W[j, 0, :3] = 1.0, tau, tau * tau / 2
        W[j, 1, 1:3] = 1.0, tau
        W[j, 2, 2] = 1.0
        if dt_prev is not None:
            jerk = np.array([0.0, 2 / dt_prev ** 2, 0.0, 0.0, -2 / dt_prev ** 2, -2 / dt_prev])
            for c, w in enumerate((tau ** 3 / 6, tau * tau / 2, tau)):
                W[j, c] += w * jerk
    W.setflags(write=False)
    return W


def interpolation_weights(hs: float, n_sub: int, d: float) -> np.ndarray:
    """The inputs inside a communication step once both its ends are known: weights (n_sub, 3, 6) in the layout
    of :func:`hold_weights` (z = value, rate, acceleration at the step's end, then at its start, ``d`` = n_sub hs
    before), giving the inputs at the end of substep j = 1..n_sub.

    The quintic Hermite interpolant through (value, rate, acceleration) at both ends: exact for inputs that are
    polynomials of degree <= 5 in time; unlike an extrapolation it stays between the data at an acceleration jump.
    The last substep ends at the step's end, where the stepper uses the inputs themselves."""
    W = np.zeros((n_sub, 3, 6))
    # coefficients c (in sigma = tau / d) as a linear map of z: data vector (p0, d v0, d^2 a0, p1, d v1, d^2 a1)
    scale_start = np.array([1.0, d, d * d])
    for j in range(n_sub):
        s = (j + 1) * hs / d
        k = np.arange(6)
        rows = (s ** k,                                                      # P
                np.concatenate([[0.0], k[1:] * s ** (k[1:] - 1)]) / d,      # P' / d
                np.concatenate([[0.0, 0.0], k[2:] * (k[2:] - 1) * s ** (k[2:] - 2)]) / (d * d))
        for c, row in enumerate(rows):
            w = row @ _QUINTIC_INV               # weights on (p0, d v0, d^2 a0, p1, d v1, d^2 a1)
            W[j, c, 3:] = w[:3] * scale_start    # start (the previous communication point)
            W[j, c, :3] = w[3:] * scale_start    # end (now)
    W.setflags(write=False)
    return W
