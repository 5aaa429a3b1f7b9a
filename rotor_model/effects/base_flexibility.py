"""``base_flexibility``: the bearing housing is a mass on springs and dampers to the base: two support DOFs
(station ``S_<bearing station>``) after the shaft DOFs, a support mode under the bearing, moving with the base.

Table: ``bearing`` (key), ``mass`` [kg], ``kxx, kzz`` [N/m], ``dxx, dzz`` [N s/m] (default 0) of the support, and
``angle_deg`` (default 0): the support's principal axes turned by that angle from x toward z, the stiffness and the
damping alike, K_s = R diag(kxx, kzz) R^T with R the rotation by the angle (a pedestal whose stiff direction is
inclined; 0 gives the axis-aligned support).
Verified: static series-spring equivalence (round-off); 1/lambda rigid-body limit on a moving base; the rotated
support's static compliance against the closed form R diag(1/kxx, 1/kzz) R^T.

Diagnosis: per bearing, the housing mass, both support stiffnesses and dampings fitted (log scale), and the axes'
angle (linear, -60..60 deg, start 0: the axis-aligned support is inside the form, and a support with kxx != kzz
has a non-zero gradient in the angle there); the stiffnesses start from the best point of a grid of support
frequencies (x and z independently, 1 kg housing), the damping at 3 % of critical. Signature: a support mode, an extra FRF peak at a speed-independent frequency.

Battery: one bearing; housing mass [0.5, 3] kg, support frequency sqrt(k/m)/2pi in [40, 150] Hz (x, z
independent; inside the 250 Hz FRF band), damping ratio [0.02, 0.05]. Even the stiffest case is 23-80 sigma RMS
in the FRFs (1 % noise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import check_positive, check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, Param

#: support frequencies [Hz] of the diagnosis' start grid
SUPPORT_FREQS_HZ = (35.0, 50.0, 70.0, 100.0, 140.0, 200.0)
#: bound of the fitted axes' angle [deg]: beyond +-45 deg an angle is the complementary one with kxx, kzz swapped;
#: the slack keeps a truth near 45 deg away from the bound
ANGLE_BOUND_DEG = 60.0
RANGES = {"mass": (0.5, 3.0), "f_support_hz": (40.0, 150.0), "zeta": (0.02, 0.05)}


@dataclass(frozen=True)
class BaseFlexibility:
    key: str
    bearing: str                #: key of the bearing whose housing is flexible (e.g. 'bearing2')
    mass: float                 #: housing/support mass [kg]
    kxx: float                  #: support stiffness to the base [N/m]
    kzz: float
    dxx: float = 0.0            #: support damping [N s/m]
    dzz: float = 0.0
    angle_deg: float = 0.0      #: principal axes of the support turned from x toward z [deg]
    type: str = "base_flexibility"

    def __post_init__(self):
        p = f"effects.{self.key}"
        check_positive(f"{p}.mass", self.mass, "kg")
        check_positive(f"{p}.kxx", self.kxx, "N/m")
        check_positive(f"{p}.kzz", self.kzz, "N/m")
        check_range(f"{p}.dxx", self.dxx, 0.0, 1e9, "N s/m")
        check_range(f"{p}.dzz", self.dzz, 0.0, 1e9, "N s/m")
        check_range(f"{p}.angle_deg", self.angle_deg, -90.0, 90.0, "deg")


def principal_axes(a, b, angle_deg):
    """R diag(a, b) R^T: a 2x2 (x, z) matrix whose principal axes are turned by ``angle_deg`` from x toward z."""
    t = math.radians(angle_deg)
    R = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    return R @ np.diag([a, b]) @ R.T


def model_parts(e, rig):
    station = {b.key: b for b in rig.bearings}[e.bearing].station
    return {"supports": [(station, e.mass, principal_axes(e.kxx, e.kzz, e.angle_deg),
                          principal_axes(e.dxx, e.dzz, e.angle_deg))]}


def candidates(rig, support_freqs_hz=SUPPORT_FREQS_HZ):
    m = 1.0
    kk = [m * (2 * math.pi * f) ** 2 for f in support_freqs_hz]
    k0 = kk[len(kk) // 2]
    d0 = 2 * 0.03 * math.sqrt(k0 * m)
    return [Candidate("base_flexibility", {"bearing": b.key},
                      {KEY: {"type": "base_flexibility", "bearing": b.key, "mass": m, "kxx": k0, "kzz": k0,
                             "dxx": d0, "dzz": d0}},
                      (Param(f"{KEY}.mass", m, 0.05, 20.0, null=0.05),
                       Param(f"{KEY}.kxx", k0, k0 / 100, k0 * 100, grid=tuple(kk), null=k0 * 100),
                       Param(f"{KEY}.kzz", k0, k0 / 100, k0 * 100, grid=tuple(kk), null=k0 * 100),
                       Param(f"{KEY}.dxx", d0, d0 / 100, d0 * 100),
                       Param(f"{KEY}.dzz", d0, d0 / 100, d0 * 100),
                       Param(f"{KEY}.angle_deg", 0.0, -ANGLE_BOUND_DEG, ANGLE_BOUND_DEG, log=False)))
            for b in rig.bearings]


def report(fit):
    v = fit.values
    m, kx, kz = v[f"{KEY}.mass"], v[f"{KEY}.kxx"], v[f"{KEY}.kzz"]
    return {"mass_kg": m, "kxx_N_per_m": kx, "kzz_N_per_m": kz, "dxx_N_s_per_m": v[f"{KEY}.dxx"],
            "dzz_N_s_per_m": v[f"{KEY}.dzz"], "support_frequency_x_hz": math.sqrt(kx / m) / (2 * math.pi),
            "support_frequency_z_hz": math.sqrt(kz / m) / (2 * math.pi),
            "axes_angle_deg": v.get(f"{KEY}.angle_deg", 0.0)}


def _draw(ctx):
    key = ctx.choice(b.key for b in ctx.baseline.bearings)
    m = ctx.uniform("mass")
    zeta = ctx.uniform("zeta")
    kx = m * (2 * math.pi * ctx.uniform("f_support_hz")) ** 2
    kz = m * (2 * math.pi * ctx.uniform("f_support_hz")) ** 2
    return {}, {"type": "base_flexibility", "bearing": key, "mass": m, "kxx": kx, "kzz": kz,
                "dxx": 2 * zeta * math.sqrt(kx * m), "dzz": 2 * zeta * math.sqrt(kz * m)}


EFFECT = EffectType(id="base_flexibility", rank=40, summary="a flexible bearing housing (support mass and springs)",
                    spec=BaseFlexibility, model_parts=model_parts, candidates=candidates, report=report,
                    signature="a support mode: an extra FRF peak at a speed-independent frequency",
                    evidence=("frf_peaks",), ranges=RANGES, draw=_draw)
