"""Fast fixed-base frequency-domain evaluation for updating (no time integration).

Per parameter set: assemble the fixed-base matrices (no onboard plane-split matrices), build a Ritz basis (modes
of (K_s + K_b, M) below ``f_max`` plus static corrections for unit loads at every DOF the records excite or
observe, at the bearings and at the unbalances), then

Effects that change the stiffness are frozen at rest in speed-0 FRFs (effect_ops.frozen_stiffness), as in
``solvers.frequency.frf``; the 1X solve at speed ignores time-varying and nonlinear effects (the diagnosis uses
harmonic balance for those).

* FRFs by modal superposition of the reduced first-order system, vectorised over frequency:
  H(w) = C V diag(1 / (i w - lambda)) V^-1 B;
* the steady 1X unbalance response by one reduced complex solve.

Accuracy against the full-order direct solve is checked in the tests (~1e-10 relative below 250 Hz).
"""
from __future__ import annotations

import numpy as np

from ..assembly import build_model
from ..solvers.frequency import unbalance_load
from ..solvers.reduction import ritz_basis, unit_loads
from ..solvers.state_space import modal_decomposition


class FastFixedBase:
    def __init__(self, rig, dofs_of_interest, f_max_hz: float = 1000.0):
        m = build_model(rig, with_split=False)
        self.model = m
        from ..effect_ops import frozen_stiffness
        self.dK_rest = frozen_stiffness(m)          # effects frozen at rest (None: no stiffness effect)
        Ksym = m.Ks + m.Kb + (0.0 if self.dK_rest is None else self.dK_rest)
        dofs = set(int(i) for i in dofs_of_interest)
        for b in m.bearings:
            dofs.update((m.dof(b.node, "u"), m.dof(b.node, "w")))
        for ub in m.unbalances:
            dofs.update((m.dof(ub.node, "u"), m.dof(ub.node, "w")))
        dofs.update(i for _, i in m.sensors)
        loads = [unit_loads(m.n_dof, dofs), m.gravity_force((0.0, 0.0, -1.0)), m.gravity_force((-1.0, 0.0, 0.0))]
        self.T = ritz_basis(m.M, Ksym, loads, f_max_hz)
        self.Mr = self.T.T @ m.M @ self.T
        self._modal = {}

    def _reduced(self, speed):
        key = round(float(speed), 9)
        if key not in self._modal:
            m, T = self.model, self.T
            K = T.T @ m.K0(speed) @ T
            if self.dK_rest is not None and speed == 0.0:
                K = K + T.T @ self.dK_rest @ T
            C = T.T @ m.C0(speed) @ T
            lam, V, Vi, Minv = modal_decomposition(self.Mr, K, C)
            self._modal[key] = (lam, V, Vi, Minv, K, C)
        return self._modal[key]

    def frf(self, speed: float, frequency_hz, in_dof: int, out_dofs) -> np.ndarray:
        """Receptance [m/N] from a unit force at ``in_dof`` to ``out_dofs``: (len(out_dofs), n_freq) complex."""
        lam, V, Vi, Minv, _, _ = self._reduced(speed)
        r = self.T.shape[1]
        B = np.concatenate([np.zeros(r), Minv @ self.T[in_dof]])
        C = np.hstack([self.T[list(out_dofs)], np.zeros((len(out_dofs), r))])
        w = 2 * np.pi * np.asarray(frequency_hz, dtype=float)
        return (C @ V) @ ((Vi @ B)[:, None] / (1j * w[None, :] - lam[:, None]))

    def unbalance(self, speed: float, out_dofs) -> np.ndarray:
        """Complex 1X amplitudes X (x = Re(X e^{i speed t})) at ``out_dofs`` [m] (solvers.frequency convention)."""
        m, T = self.model, self.T
        F = unbalance_load(m, speed)
        _, _, _, _, K, C = self._reduced(speed)
        Z = K - speed ** 2 * self.Mr + 1j * speed * C
        return T[list(out_dofs)] @ np.linalg.solve(Z, T.T @ F)
