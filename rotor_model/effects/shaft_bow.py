"""``shaft_bow``: a residual bow q_b rotating with the shaft, amplitude a [m] at mid-shaft with the shape
sin(pi y/L), phase beta. The elastic and internal-damping forces act on q - q_b:
F = (K_s + Omega K_i) q_b + D_i q_b' (the probes see q, which includes the bow: slow-roll runout).

Table: ``amplitude`` [m], ``phase_deg``. Verified: slow-roll runout = static bowed equilibrium.

Diagnosis: one candidate; amplitude and phase are one complex linear coefficient (unit :data:`BOW_UNIT`).
Signature: a 1X that does not scale as Omega^2 (runout at low speed).

Battery: amplitude [20, 100] um at mid-span, phase U(0, 360). 20 um: 1X 14 sigma at 400 rpm (1 % noise; 1X/2X/3X
amplitudes of a joint harmonic fit over 8000 samples, whose own uncertainty is sigma sqrt(2/8000) = 0.016).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..effect_ops import project, rotating
from ..errors import check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, phase_deg

BOW_UNIT = 1e-5              #: [m] bow amplitude of a unit linear coefficient
RANGES = {"amplitude": (20e-6, 100e-6), "phase_deg": (0.0, 360.0)}


@dataclass(frozen=True)
class ShaftBow:
    key: str
    amplitude: float            #: bow at mid-shaft [m]
    phase_deg: float = 0.0
    type: str = "shaft_bow"

    def __post_init__(self):
        check_range(f"effects.{self.key}.amplitude", self.amplitude, 0.0, 0.1, "m")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")


class ShaftBowOp:
    def __init__(self, model, effect, length):
        n = model.n_dof
        P = np.zeros(n); Q = np.zeros(n)
        a = effect.amplitude
        y = model.y
        b = np.sin(np.pi * y / length)
        db = np.pi / length * np.cos(np.pi * y / length)
        P[0:model.n_shaft_dof:4] = a * b           # u = a b sin(phi)
        P[3:model.n_shaft_dof:4] = -a * db         # psi = -du/dy
        Q[1:model.n_shaft_dof:4] = a * b           # w = a b cos(phi)
        Q[2:model.n_shaft_dof:4] = a * db          # theta = dw/dy
        self.model, self.P, self.Q = model, P, Q
        self.beta = math.radians(effect.phase_deg)

    def bow(self, t, speed):
        """The bow shape q_b(t) [m, rad] (physical)."""
        ph = speed * t + self.beta
        return math.sin(ph) * self.P + math.cos(ph) * self.Q

    def _vectors(self, speed):
        m = self.model
        K = m.Ks + speed * m.Ki
        return K @ self.P - speed * (m.Di @ self.Q), K @ self.Q + speed * (m.Di @ self.P)

    def prepare(self, T, speed):
        As, Bc = self._vectors(speed)
        return "forcing", rotating(project(T, As), project(T, Bc), speed, self.beta)

    def basis_loads(self, model):
        """Load vectors whose static deflections a reduced basis needs to represent this effect."""
        m = self.model
        return [m.Ks @ self.P, m.Ks @ self.Q, m.Ki @ self.P, m.Ki @ self.Q, m.Di @ self.P, m.Di @ self.Q]

    def harmonic_load(self, speed):
        """(order, V): the forcing is Re(V e^{i order speed t}) (physical DOFs, complex)."""
        As, Bc = self._vectors(speed)
        return 1, (Bc - 1j * As) * np.exp(1j * self.beta)


def operator(model, e, rig, section):
    return ShaftBowOp(model, e, rig.shaft.length)


def candidates(rig):
    return [Candidate("shaft_bow", {}, {KEY: {"type": "shaft_bow", "amplitude": BOW_UNIT, "phase_deg": 0.0}},
                      linear_effects=True, n_linear=2)]


def report(fit):
    z = fit.coefficients.get(KEY, 0j) * BOW_UNIT
    return {"amplitude_m": float(abs(z)), "phase_deg": phase_deg(z)}


def fitted_table(p):
    return {"amplitude": p["amplitude_m"], "phase_deg": p["phase_deg"]}


def _draw(ctx):
    return {}, {"type": "shaft_bow", "amplitude": ctx.uniform("amplitude"), "phase_deg": ctx.phase()}


EFFECT = EffectType(id="shaft_bow", rank=50, summary="a residual shaft bow rotating with the shaft", spec=ShaftBow,
                    operator=operator, candidates=candidates, report=report, fitted_table=fitted_table,
                    signature="a 1X that does not scale as Omega^2 (runout at low speed)",
                    evidence=("departure_1x",), ranges=RANGES, draw=_draw)
