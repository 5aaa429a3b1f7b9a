"""``breathing_crack``: a crack in one element with weight-dominated breathing: EI_1 = EI (1 - kappa f(phi)),
EI_2 = EI with the open fraction f = (1 - b)(1 - s cos phi)/2 + b (1 - s sgn(cos phi))/2 (s the sign of the static
curvature; b = ``switching``: 0 the cosine law of Mayes & Davies, 1 Gasch's switch, open over the half turn the
crack is in tension), i.e.
Delta K(t) = -kappa f/2 EI [(B_tt + B_pp) + cos 2phi (B_tt - B_pp) - sin 2phi (B_tp + B_pt)] on the cracked element:
1X, 2X and 3X with gravity.

Table: ``element`` (1-based), ``depth`` kappa (relative loss of EI across the crack when fully open),
``phase_deg`` (crack direction at t = 0, from +z_s toward +x_s), ``position`` and ``length`` (centre and length
of the cracked part as fractions of the element, default 0.5 and 1: the whole element). A crack shorter than an
element changes EI over [position - length/2, position + length/2] (clipped to the element) only: the curvature
matrices are integrated over that part (3-point Gauss on the part: exact, the integrands are quadratic), with
the loss over the part set so that the element's constant-curvature flexibility is that of a beam whose part
has EI (1 - kappa) (series springs; see :func:`crack_op`). Verified: fully-open identity Delta K = -kappa EI
B_tt; 1X/2X/3X vs first-order perturbation; harmonic balance vs time integration; the law's closed-form Fourier
series (:func:`open_fraction_series`, which the harmonic balance uses: a sampled DFT of the switch would alias) vs
the DFT (cosine law, exact) and vs quadrature (switch); the switch's harmonic balance converging to the time
integration (its 3X slowly: docs/effects.md).

Diagnosis: in every element, depth (log, start grid 0.05/0.2/0.5) and phase (grid 22.5 + 45 k deg: off the rest
state's switch at cos(phase) = 0; mirror 180 deg: the fit also runs from its end + 180 deg, the twin minimum of
the same 2X, docs/effects.md) fitted, and
the cracked part: position (linear, 0..1, start 0.5) and length (linear, :data:`MIN_LENGTH`..1, start
:data:`LENGTH_START`, near the whole element), and the law (switching, linear, 0..1, start
:data:`SWITCHING_START`). For a short crack only depth x length is well determined (first order in the stiffness loss);
the report's ``depth`` is the equivalent whole-element loss (series springs: r = l kappa / (1 - kappa), loss r /
(1 + r)), with the fitted part alongside. Signature:
1X, 2X and 3X with gravity, phase tied to the crack.

Battery: element 8..30, depth [0.3, 0.6], phase U(0, 360). Narrowed from 2..31: the static bending moment vanishes
at the free drive end and over B1 (elements 1..4 give < 0.01 sigma in every harmonic), and grows to 0.1 sigma 2X
at element 7 (depth 0.3, refined mesh: the crack spans half a 33-element); element 31 gives 0.08 sigma 2X (plus
FRF evidence only if open at rest). Elements 9..30: 0.2-1 sigma in 2X or 3X (1 % noise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..effect_ops import StiffnessVariationOp, curvature_matrices
from ..errors import check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, Param

RANGES = {"element": (8, 30), "depth": (0.3, 0.6), "phase_deg": (0.0, 360.0)}
MIN_LENGTH = 0.05            #: shortest cracked part fitted [fraction of the element]
#: start of the fitted length: inside its bounds (a start on the bound 1 stalled the trust-region fit there)
LENGTH_START = 0.95
#: start of the fitted breathing law: halfway between the cosine law and the switch (both inside the bounds)
SWITCHING_START = 0.5


@dataclass(frozen=True)
class BreathingCrack:
    key: str
    element: int                #: 1-based element number
    depth: float                #: kappa: relative loss of EI across the crack when fully open
    phase_deg: float = 0.0      #: direction of the crack at t = 0 (from +z_s toward +x_s)
    position: float = 0.5       #: centre of the cracked part [fraction of the element from its first node]
    length: float = 1.0         #: length of the cracked part [fraction of the element]
    switching: float = 0.0      #: b: breathing law, 0 the cosine (Mayes), 1 the switch (Gasch), between: the blend
    type: str = "breathing_crack"

    def __post_init__(self):
        check_range(f"effects.{self.key}.depth", self.depth, 0.0, 0.9, "")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")
        check_range(f"effects.{self.key}.position", self.position, 0.0, 1.0, "(fraction of the element)")
        check_range(f"effects.{self.key}.length", self.length, 1e-3, 1.0, "(fraction of the element)")
        check_range(f"effects.{self.key}.switching", self.switching, 0.0, 1.0, "(0 cosine law, 1 switch)")

    @property
    def span(self):
        """The cracked part (xi_start, xi_end) in element coordinates, clipped to [0, 1]."""
        return max(0.0, self.position - 0.5 * self.length), min(1.0, self.position + 0.5 * self.length)


class PartCrackOp(StiffnessVariationOp):
    """The crack's variation on the cracked part of its element only."""

    def __init__(self, model, section, effect, coeffs, series=None):
        e = effect.element - 1
        n = model.n_dof
        L = model.y[e + 1] - model.y[e]
        Btt, Bpp, Btp = curvature_matrices(L, section.shear_parameter(L), *effect.span)
        idx = np.ix_(np.arange(4 * e, 4 * e + 8), np.arange(4 * e, 4 * e + 8))
        self.S, self.A, self.B = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        self.S[idx] = section.EI * (Btt + Bpp)
        self.A[idx] = section.EI * (Btt - Bpp)
        self.B[idx] = section.EI * (Btp + Btp.T)
        self.coeffs = coeffs
        self.series = series
        self.beta = math.radians(effect.phase_deg)


def open_fraction(phi, s, b):
    """The crack's open fraction at rotor angle phi (s the sign of the static curvature, b the switching share):
    f = (1 - b) (1 - s cos phi)/2 + b (1 - s sgn(cos phi))/2, the cosine law (Mayes & Davies) blended with the
    switch (Gasch: fully open over the half turn the crack is in tension; 1/2 at the instants of switching)."""
    c = np.cos(phi)
    return (1.0 - b) * 0.5 * (1.0 - s * c) + b * 0.5 * (1.0 - s * np.sign(c))


def open_fraction_series(s, b, k_max):
    """Exponential Fourier coefficients F_k (k = -k_max..k_max) of :func:`open_fraction`, closed form:
    F_0 = 1/2, F_{+-1} = -(s/4) (1 - b + 4 b / pi), F_{+-k} = -(s b / pi) (-1)^m / k for odd k = 2m + 1 >= 3,
    0 for even k != 0 (the switch's part is the square wave sgn(cos phi) = (4/pi) sum (-1)^m cos(k phi) / k)."""
    F = {k: 0.0 for k in range(-k_max, k_max + 1)}
    F[0] = 0.5
    for k in range(1, k_max + 1, 2):
        v = -s * b / math.pi * (-1) ** ((k - 1) // 2) / k
        if k == 1:
            v += -0.25 * s * (1.0 - b)
        F[k] = F[-k] = v
    return F


def crack_op(model, section, effect, sag_sign):
    """Breathing with the open fraction of :func:`open_fraction`, s the sign of the static curvature (s = +1:
    sagging, bottom fibres in tension, the crack opens when it is at the bottom, phi = 180 deg); the cosine law
    (b = 0) is Mayes & Davies', the switch (b = 1) Gasch's."""
    lo, hi = effect.span
    # a part of the element: the loss spread over the part is the series-spring (flexibility) equivalent, so
    # that the element's constant-curvature stiffness is EI / (1 + r), r = l kappa / (1 - kappa), as for a beam
    # whose part l has EI (1 - kappa); a stiffness average (kappa over the part) would give EI (1 - l kappa),
    # too stiff for a deep crack. The whole element (l = 1) is kappa itself.
    ln = hi - lo
    kap = effect.depth if ln >= 1.0 else equivalent_depth(effect.depth, ln) / ln

    s, b = sag_sign, effect.switching

    def coeffs(ph):
        c = -0.5 * kap * float(open_fraction(ph, s, b))
        return c, c * math.cos(2 * ph), -c * math.sin(2 * ph)

    def series(n_max):
        """c0 = -(kappa/2) f, cc = c0 cos 2phi, cs = -c0 sin 2phi, from the closed-form F_k of f."""
        F = open_fraction_series(s, b, n_max + 2)
        h = -0.5 * kap
        return {k: (h * F[k], h * (F[k - 2] + F[k + 2]) / 2, -h * (F[k - 2] - F[k + 2]) / 2j)
                for k in range(-n_max, n_max + 1)}
    if effect.span == (0.0, 1.0):
        return StiffnessVariationOp(model, section, [effect.element - 1], coeffs, effect.phase_deg, series)
    return PartCrackOp(model, section, effect, coeffs, series)


def operator(model, e, rig, section):
    q = np.linalg.solve(model.K0(0.0), model.gravity_force((0.0, 0.0, -1.0)))
    k = e.element - 1
    curv = q[4 * (k + 1) + 2] - q[4 * k + 2]       # d theta over the element ~ w'' L (the element's mean)
    return crack_op(model, section, e, 1.0 if curv >= 0 else -1.0)


def candidates(rig):
    return [Candidate("breathing_crack", {"element": e},
                      {KEY: {"type": "breathing_crack", "element": e, "depth": 0.1, "phase_deg": 0.0,
                             "position": 0.5, "length": LENGTH_START,
                             "switching": SWITCHING_START}},
                      (Param(f"{KEY}.depth", 0.1, 1e-3, 0.85, grid=(0.05, 0.2, 0.5), null=1e-3),
                       Param(f"{KEY}.phase_deg", 0.0, -360.0, 360.0, log=False,
                             grid=tuple(np.arange(22.5, 360.0, 45.0)), mirror=180.0),
                       Param(f"{KEY}.position", 0.5, 0.0, 1.0, log=False),
                       Param(f"{KEY}.length", LENGTH_START, MIN_LENGTH, 1.0, log=False),
                       Param(f"{KEY}.switching", SWITCHING_START, 0.0, 1.0, log=False)))
            for e in range(1, rig.n_nodes)]


def equivalent_depth(depth, length):
    """The whole-element loss of EI equivalent to ``depth`` over a part ``length`` (series springs)."""
    r = length * depth / (1.0 - depth)
    return r / (1.0 + r)


def report(fit):
    v = fit.values
    kap, pos, ln = v[f"{KEY}.depth"], v.get(f"{KEY}.position", 0.5), v.get(f"{KEY}.length", 1.0)
    return {"depth": equivalent_depth(kap, ln), "depth_local": kap, "position_in_element": pos,
            "length_over_element": ln, "phase_deg": v[f"{KEY}.phase_deg"] % 360.0,
            "switching": v.get(f"{KEY}.switching", 0.0)}


def _draw(ctx):
    lo, hi = ctx.ranges["element"]
    return {}, {"type": "breathing_crack", "element": int(ctx.rng.integers(lo, hi + 1)),
                "depth": ctx.uniform("depth"), "phase_deg": ctx.phase()}


EFFECT = EffectType(id="breathing_crack", rank=80, summary="a breathing crack in one element", spec=BreathingCrack,
                    operator=operator, candidates=candidates, report=report,
                    signature="1X, 2X and 3X with gravity, phase tied to the crack",
                    evidence=("harmonics_2x3x", "departure_1x"), ranges=RANGES, draw=_draw)
