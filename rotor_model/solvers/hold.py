"""The input hold of a co-simulation step: how the stepper continues the inputs received at a communication point
over the substeps that follow (:meth:`~rotor_model.solvers.stepper.Stepper.advance`).

This is the one definition of the hold: the stepper calls :func:`hold_weights` through this module, and the native
FMU exporter (:func:`rotor_model.native.export.hold_table`) tabulates the same function for the C runtime.
"""
from __future__ import annotations

import numpy as np


def hold_weights(hs: float, n_sub: int, dt_prev: float | None) -> np.ndarray:
    """The input hold over a communication step: weights (n_sub, 3, 6) such that, per axis, the inputs at the end
    of substep j are ``W[j] @ (p, v, a, p_prev, v_prev, a_prev)`` (value, rate, acceleration now and at the
    previous communication point, ``dt_prev`` before; None: no previous point, or inputs all zero).

    Taylor hold from the derivatives the master gives: values to third order, rates to second, accelerations to
    first, with the jerk estimated as (a - a_prev) / dt_prev (zero without a previous point)."""
    W = np.zeros((n_sub, 3, 6))
    for j in range(n_sub):
        tau = (j + 1) * hs
        W[j, 0, :3] = 1.0, tau, tau * tau / 2
        W[j, 1, 1:3] = 1.0, tau
        W[j, 2, 2] = 1.0
        if dt_prev is not None:
            for c, w in enumerate((tau ** 3 / 6 / dt_prev, tau * tau / 2 / dt_prev, tau / dt_prev)):
                W[j, c, 2] += w
                W[j, c, 5] = -w
    W.setflags(write=False)
    return W
