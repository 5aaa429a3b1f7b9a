"""The co-simulation step of the stepper (physics.md 7.3 item 7): :meth:`CommunicationStep.advance` over a
communication step from the inputs received at its start. The step just finished is integrated again once the
inputs at its end are known, then the new one is predicted. A part of :class:`~.stepper.Stepper` (which inherits
it), kept apart for size; the compiled kernel runs the same algorithm (``RK_HOLD``, ``RK_CORRECT``).
"""
from __future__ import annotations

import numpy as np

from .. import kernel
from ..base_motion import fast_coefficients, variable_speed_coefficients
from . import hold


class CommunicationStep:
    """Mixin of :class:`~.stepper.Stepper`: the communication step and its numpy path."""

    def advance(self, u, h: float, n_sub: int = 1, *, t: float | None = None) -> None:
        """Advance over a communication step ``h`` [s] in ``n_sub`` equal substeps, from the inputs ``u`` (18, or 20
        with a variable speed) received at its start: the current time, or ``t``, where the counter then restarts
        (a master's time). physics.md 7.3 item 7:

        1. The state at the start. When the previous call predicted the step that ends here, that step is
           integrated again from its start, now with its inputs interpolated between both ends
           (:func:`~.hold.interpolation_weights`; its last node takes ``u`` itself), so that the extrapolation
           error of a prediction never accumulates. Otherwise g is re-evaluated with ``u``.
        2. The prediction to the step's end (what the outputs show until the next call): inputs extrapolated by
           :func:`~.hold.hold_weights`, the base-motion operator frozen at the start, one pass.

        Inside every substep the loads are integrated as the cubic through their values at the load nodes
        (:data:`~.state_space.LOAD_NODES`), the inputs there coming from the same hold or interpolation.
        """
        s = self.state
        n_sub = int(n_sub)
        hs = h / n_sub
        prev = None if s.t_prev is None else (s.t_prev, s.u_prev)      # the hold's memory (not copied)
        pending = (s.x_s is not None and prev is not None
                   and abs(s.t0 + s.k * s.h - (prev[0] + s.n_s * s.h_s)) <= 1e-6 * s.h_s)
        if t is not None:
            pending = pending and abs(float(t) - (prev[0] + s.n_s * s.h_s)) <= 1e-6 * s.h_s
            s.t0, s.k, s.h = float(t), 0, hs
        elif abs(hs - s.h) > 1e-12 * s.h:
            s.t0, s.k, s.h = s.t0 + s.k * s.h, 0, hs
        t0 = s.t0 + s.k * s.h
        u = self._check_inputs(u)
        dtp = t0 - prev[0] if prev is not None and t0 - prev[0] > 0 and np.count_nonzero(u) else None
        W, W_addr = self._weights("hold", s.h / 3, 3 * n_sub, dtp)
        u_prev = prev[1] if prev is not None else np.zeros(self.n_inputs)
        if pending:
            Wi, Wi_addr = self._weights("interp", s.h_s / 3, 3 * s.n_s, s.n_s * s.h_s)
        if self._use_kernel:
            kb = self._kernel(s.h)
            kb.u[:] = u
            kb.u_prev[:] = u_prev
            same = pending and abs(s.h_s - s.h) <= 1e-12 * s.h
            if pending and not same:          # the step just finished had another substep: its own call
                self._kernel(s.h_s)
                kb.run(kernel.CORRECT, t0, s.h_s, s.n_s, interp_address=Wi_addr, n_prev=s.n_s, pending=True)
                self._kernel(s.h)
            kb.run(kernel.HOLD, t0, s.h, n_sub, W_addr, interp_address=Wi_addr if same else None,
                   n_prev=s.n_s if same else 0, pending=same)
            s.u, s.k = kb.u_last.copy(), s.k + n_sub
            s.x_s, s.g_s, s.base_s = kb.x_s, kb.g_s, kb.base_s
            self._kernel_fresh = True
        else:
            if pending:
                self._correct(u, u_prev, t0, Wi)
            else:
                s.g = self.rhs(t0, u, s.x)
            s.u = u
            self._predict(u, u_prev, t0, n_sub, W)
        s.n_s, s.h_s = n_sub, s.h
        s.t_prev, s.u_prev = t0, u

    def _weights(self, kind, hs, n, d):
        """Hold (``kind`` "hold", previous point ``d`` before or None) or interpolation ("interp", over ``d``)
        weights at n nodes hs apart, cached with their address for the kernel."""
        key = (kind, hs, n, d)
        cached = self._holds.get(key)
        if cached is None:
            if len(self._holds) > 64:
                self._holds.clear()
            W = hold.hold_weights(hs, n, d) if kind == "hold" else hold.interpolation_weights(hs, n, d)
            cached = self._holds[key] = (np.ascontiguousarray(W, dtype=float), None)
        if cached[1] is None and self._use_kernel:
            cached = self._holds[key] = (cached[0], kernel.weights_address(cached[0], n))
        return cached

    def _axis_data(self, u, u_prev, dphi_span=None):
        """Per axis (rows) value, rate, acceleration now and at the previous point (6 columns); with a variable
        speed a seventh row for the rotor angle (minus speed t; relative to the previous point when interpolating,
        to now when extrapolating), so that the angle is the integral of the held speed."""
        Z = np.hstack([u[:18].reshape(6, 3), u_prev[:18].reshape(6, 3)])
        if self.variable_speed:
            p = 0.0 if dphi_span is None else dphi_span
            Z = np.vstack([Z, [p, u[18] - self.speed, u[19], 0.0, u_prev[18] - self.speed, u_prev[19]]])
        return Z

    def _angle_span(self, u0, u1, d):
        """Variable speed: the rotor angle (minus speed t) gained over d from inputs u0 to u1, the cubic Hermite
        integral of Omega (exact for a speed cubic in time)."""
        return d * (u0[18] + u1[18] - 2 * self.speed) / 2 + d * d * (u0[19] - u1[19]) / 12

    def _terms(self, u1, t1, dphi1):
        if self.variable_speed:
            return self._variable_terms(u1, t1, dphi1)
        cf, ck = fast_coefficients(tuple(u1.tolist()), t1, self.speed, self._g, self._grav)
        return cf, self._operator(ck)

    def _cf(self, u1, t1, dphi1):
        """Load coefficients (10) at t1."""
        if self.variable_speed:
            return variable_speed_coefficients(tuple(u1[:18].tolist()), t1, float(u1[18]), self.speed,
                                               float(u1[19]), dphi1, self._g, self._grav)[0]
        return fast_coefficients(tuple(u1.tolist()), t1, self.speed, self._g, self._grav)[0]

    def _held(self, v, dphi0):
        """Inputs (and angle) from held axis values v (rows of _axis_data)."""
        if self.variable_speed:
            return np.concatenate([v[:6].ravel(), [self.speed + v[6, 1], v[6, 2]]]), dphi0 + v[6, 0]
        return v.ravel(), None

    def _node_coefficients(self, Z, Wt, j, t1, hs, dphi_ref, cf_start, cf_end):
        """The 40 load coefficients at the nodes 0, 1/3, 2/3, 1 of substep j (0-based) ending at t1: the start's and
        the end's as given (the callers have them: the end of one substep is the start of the next), the two
        interior ones from axis data Z and the weight table Wt (rows 3 j, 3 j + 1), held angles relative to
        dphi_ref. The kernel's ``substep`` does the same."""
        c = np.empty(40)
        c[:10] = cf_start
        for m in (0, 1):
            u_m, dphi_m = self._held(Z @ Wt[3 * j + m].T, dphi_ref)
            c[10 * (m + 1):10 * (m + 2)] = self._cf(u_m, t1 - (2 - m) * hs / 3.0, dphi_m)
        c[30:] = cf_end
        return c

    def _correct(self, u, u_prev, t0, Wi):
        """numpy path of advance's first part: the step just finished, integrated again (kernel: ``correct``)."""
        s = self.state
        n, hs = s.n_s, s.h_s
        pred, h_now = s.x, s.h
        s.x, s.g, s.h, s.dphi = s.x_s, s.g_s, hs, s.dphi_s
        span = self._angle_span(u_prev, u, n * hs) if self.variable_speed else None
        Z = self._axis_data(u, u_prev, span)
        k0 = s.k
        cf_start = self._cf(u_prev, t0 - n * hs, s.dphi_s)
        for j in range(1, n + 1):
            t1 = t0 - (n - j) * hs
            last = j == n
            if last:
                u1, dphi1 = u, (s.dphi_s + span if self.variable_speed else None)
            else:
                u1, dphi1 = self._held(Z @ Wi[3 * (j - 1) + 2].T, s.dphi_s)
            cf, B = self._terms(u1, t1, dphi1)
            c = self._node_coefficients(Z, Wi, j - 1, t1, hs, s.dphi_s, cf_start, cf)
            self._numpy_step(u1, cf, B, t1, dphi1, base=s.base_s if j == 1 else None,
                             start=pred if last else None, passes=max(self.corrections, 1) if last else None, c=c)
            cf_start = cf
        s.k, s.h = k0, h_now

    def _split_terms(self, u1, t1, dphi1):
        """(cf, B, d) at t1: load coefficients, the onboard operator of the base motion (None when the base does not
        rotate) and, with a variable speed, Omega - speed, whose term d [K_i, G] x is kept apart (0.0 otherwise)."""
        if self.variable_speed:
            cf, ck = variable_speed_coefficients(tuple(u1[:18].tolist()), t1, float(u1[18]), self.speed,
                                                 float(u1[19]), dphi1, self._g, self._grav)
            return cf, self._operator(ck), float(u1[18]) - self.speed
        cf, ck = fast_coefficients(tuple(u1.tolist()), t1, self.speed, self._g, self._grav)
        return cf, self._operator(ck), 0.0

    def _predict(self, u, u_prev, t0, n, W):
        """numpy path of advance's second part: the prediction (kernel: the RK_HOLD loop). The base-motion operator
        is frozen at t0; a variable speed's term (Omega - speed) [K_i, G] x follows the held speed."""
        s = self.state
        d = self.discretization(s.h)
        cf0, B0, d0 = self._split_terms(u, t0, s.dphi)
        f0 = np.asarray(cf0) @ self.fast.F
        effects = bool(self._eff_force or self._eff_state)
        s.x_s, s.g_s, s.dphi_s = s.x, s.g, s.dphi
        Z = self._axis_data(u, u_prev)
        x, g = s.x, s.g
        r = self.r
        QF = self._curvature(s.h)
        cf_start = cf0
        for j in range(1, n + 1):
            t1 = s.t0 + (s.k + 1) * s.h
            u1, dphi1 = self._held(Z @ W[3 * (j - 1) + 2].T, s.dphi_s)
            cf, _, dj = self._split_terms(u1, t1, dphi1)
            c = self._node_coefficients(Z, W, j - 1, t1, s.h, s.dphi_s, cf_start, cf)
            cf_start = cf
            f1 = np.asarray(cf) @ self.fast.F
            base = d.Phi @ x + d.G1mG2 @ g
            if j == 1:
                s.base_s = base
            base = base + QF @ c
            if effects:
                g1 = f1 if B0 is None else f1 - B0 @ x
                for fn in self._eff_force:
                    g1 = g1 + fn(t1)
                for fn in self._eff_state:
                    g1 = g1 + fn(t1, x[:r], x[r:])
            elif B0 is None and d0 == 0.0 and dj == 0.0:
                g1 = f1
            elif d0 != 0.0 or dj != 0.0:
                # a variable speed off the reference: its term is large, iterated as in a substep
                xt = x
                for _ in range(1 + self._n_corr):
                    g1 = f1 - dj * (self._KG @ xt)
                    if B0 is not None:
                        g1 = g1 - B0 @ xt
                    xt = base + d.G2 @ g1
                x, g = xt, g1
                s.u, s.k, s.dphi = u1, s.k + 1, dphi1
                continue
            elif j == 1:       # g at t0 holds -B0 x of this very state
                g1 = g + (f1 - f0)
            else:
                g1 = f1 - B0 @ x
            x = base + d.G2 @ g1
            g = g1
            s.u, s.k = u1, s.k + 1
            if dphi1 is not None:
                s.dphi = dphi1
        s.x, s.g = x, g
        self._kernel_fresh = False

