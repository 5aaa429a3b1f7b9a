"""Stacking sequence -> SHBT homogenised section properties (pipeline stage 2: materials -> **laminate** -> sections).

Simplified Homogenized Beam Theory (Sino 2007; Sino et al. 2008; the study's Eqs. 3-4):

* bending stiffness ``EI = sum_p E_y^p I^p`` with ``I^p = pi (R_p^4 - R_{p-1}^4)/4`` and the off-axis modulus
  ``E_y^p`` of Eq. (4);
* shear stiffness (physics.md 2.4, an ASSUMPTION: SHBT gives only EI): ``kappa * sum_p G_xtheta^p S^p``
  (``shear_model="shbt_inplane"``), or ``kappa * G_lt * S`` (``"G_lt"``), or rigid in shear (``"none"``);
  kappa from Cowper (1966) for a hollow circle;
* damping-weighted bending stiffness ``(eta EI) = sum_p eta_y^p E_y^p I^p`` (physics.md 3.5) for Kelvin-Voigt
  internal damping, with ``eta_model="directional"`` (eta1, eta2, eta3 = fibre, transverse, shear retardation
  times of every ply, physics.md 3.4 b) or ``"family"`` (eta1 for 0 deg, eta2 for 90 deg, eta3 for the woven and
  every other ply, physics.md 3.4 a).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import RigError, check_positive, check_range
from .materials import PlyMaterial


@dataclass(frozen=True)
class Ply:
    """One ply: fibre angle from the shaft axis [deg], thickness [m], material key."""

    angle_deg: float
    thickness: float
    material: str

    def __post_init__(self):
        check_range("ply.angle_deg", self.angle_deg, -180.0, 180.0, "deg")
        check_positive("ply.thickness", self.thickness, "m")


@dataclass(frozen=True)
class PlyRow:
    """One row of the ply table (inner radius to outer radius), SI."""

    index: int
    angle_deg: float
    material: str
    r_in: float
    r_out: float
    E_y: float
    G_xtheta: float
    eta_y: float
    I: float
    S: float


@dataclass(frozen=True)
class LaminateSection:
    """Homogenised properties of a laminated tube (SI).

    Attributes
    ----------
    EI : bending stiffness [N m^2]
    GS_shear : kappa * G * S used for the Timoshenko shear parameter [N] (``inf`` for ``shear_model="none"``)
    kappa : shear coefficient [-]
    etaEI : damping-weighted bending stiffness [N m^2 s]
    S, I : geometric area [m^2] and second moment [m^4]
    rows : ply table, inner to outer
    """

    EI: float
    GS_shear: float
    kappa: float
    etaEI: float
    S: float
    I: float
    G_eq: float
    rows: tuple[PlyRow, ...]

    @property
    def beta_eff(self) -> float:
        """Effective Kelvin-Voigt retardation time (eta EI)/EI [s]."""
        return self.etaEI / self.EI

    @property
    def E_eq(self) -> float:
        """Equivalent axial modulus EI / I [Pa]."""
        return self.EI / self.I


def cowper_kappa_hollow(r_in: float, r_out: float, nu: float) -> float:
    """Cowper (1966) shear coefficient of a hollow circular section (physics.md 2.4)."""
    m = r_in / r_out
    m2 = m * m
    return 6.0 * (1.0 + nu) * (1.0 + m2) ** 2 / ((7.0 + 6.0 * nu) * (1.0 + m2) ** 2 + (20.0 + 12.0 * nu) * m2)


def homogenize(plies: tuple[Ply, ...] | list[Ply], materials: dict[str, PlyMaterial], r_in: float, r_out: float, *,
               eta: tuple[float, float, float] = (0.0, 0.0, 0.0), eta_model: str = "directional",
               shear_model: str = "shbt_inplane", poisson_form: str = "seed",
               kappa_material: str | None = None, wall_tolerance: float = 1e-6) -> LaminateSection:
    """SHBT homogenisation of ``plies`` (listed inner -> outer) on the tube ``r_in .. r_out`` [m].

    Raises :class:`RigError` if the ply thicknesses do not fill the wall to ``wall_tolerance`` (relative), a ply
    names an unknown material, or a switch has an unknown value.
    """
    if not plies:
        raise RigError("laminate.plies: expected at least one ply, got none")
    if eta_model not in ("directional", "family"):
        raise RigError(f"laminate.eta_model: expected 'directional' or 'family', got {eta_model!r}")
    if shear_model not in ("shbt_inplane", "G_lt", "none"):
        raise RigError(f"model.shear_model: expected 'shbt_inplane', 'G_lt' or 'none', got {shear_model!r}")
    wall = r_out - r_in
    total = sum(p.thickness for p in plies)
    if abs(total - wall) > wall_tolerance * wall:
        raise RigError(f"laminate.plies: ply thicknesses sum to {total:.6g} m but the wall (R_o - R_i) is "
                       f"{wall:.6g} m; expected equal within {wall_tolerance:g} relative")
    eta1, eta2, eta3 = eta
    rows = []
    r = r_in
    EI = GS = etaEI = 0.0
    for i, p in enumerate(plies, start=1):
        if p.material not in materials:
            raise RigError(f"laminate.plies[{i}].material: expected one of {sorted(materials)}, got {p.material!r}")
        mat = materials[p.material]
        r_o = r_in + wall * (sum(q.thickness for q in plies[:i]) / total)  # exact fill, no drift
        a = math.radians(p.angle_deg)
        Ey = mat.axial_modulus(a, poisson_form)
        Gx = mat.inplane_shear_modulus(a)
        if eta_model == "directional":
            ey = mat.axial_retardation(a, eta1, eta2, eta3, poisson_form)
        else:
            ang = abs(p.angle_deg) % 180.0
            if p.material != "woven" and ang == 0.0:
                ey = eta1
            elif p.material != "woven" and ang == 90.0:
                ey = eta2
            else:
                ey = eta3
        Ip = math.pi * (r_o ** 4 - r ** 4) / 4.0
        Sp = math.pi * (r_o ** 2 - r ** 2)
        EI += Ey * Ip
        GS += Gx * Sp
        etaEI += ey * Ey * Ip
        rows.append(PlyRow(i, p.angle_deg, p.material, r, r_o, Ey, Gx, ey, Ip, Sp))
        r = r_o
    S = math.pi * (r_out ** 2 - r_in ** 2)
    I = math.pi * (r_out ** 4 - r_in ** 4) / 4.0
    kmat = kappa_material if kappa_material is not None else plies[0].material
    if kmat not in materials:
        raise RigError(f"model.kappa_material: expected one of {sorted(materials)}, got {kmat!r}")
    kappa = cowper_kappa_hollow(r_in, r_out, materials[kmat].nu_lt)
    G_eq = GS / S
    if shear_model == "shbt_inplane":
        GS_shear = kappa * GS
    elif shear_model == "G_lt":
        GS_shear = kappa * materials[kmat].G_lt * S
    else:
        GS_shear = math.inf
    return LaminateSection(EI=EI, GS_shear=GS_shear, kappa=kappa, etaEI=etaEI, S=S, I=I, G_eq=G_eq,
                           rows=tuple(rows))


def plies_from_sequence(sequence, r_in: float, r_out: float, *, woven_thickness_factor: float = 2.0,
                        ply_order: str = "inner_first", ud_material: str = "ud",
                        woven_material: str = "woven") -> tuple[Ply, ...]:
    """Expand a printed stacking sequence such as ``[0, 0, 90, 45, -45, "0/90"]`` into plies inner -> outer.

    Every numeric entry is a UD ply of thickness t, every ``"0/90"`` entry a woven ply of thickness
    ``woven_thickness_factor * t``; t is chosen so the plies fill the wall (docs/rig_assumptions.md: factor 2
    gives 20 thicknesses of 0.13 mm for the study's 19 entries). ``ply_order`` says whether the first entry is
    innermost.
    """
    if ply_order not in ("inner_first", "outer_first"):
        raise RigError(f"laminate.ply_order: expected 'inner_first' or 'outer_first', got {ply_order!r}")
    check_positive("laminate.woven_thickness_factor", woven_thickness_factor)
    entries = []
    for i, e in enumerate(sequence, start=1):
        if isinstance(e, str):
            if e.replace(" ", "") != "0/90":
                raise RigError(f"laminate.sequence[{i}]: expected an angle in degrees or '0/90', got {e!r}")
            entries.append((0.0, woven_thickness_factor, woven_material))
        elif isinstance(e, (int, float)) and not isinstance(e, bool):
            entries.append((float(e), 1.0, ud_material))
        else:
            raise RigError(f"laminate.sequence[{i}]: expected an angle in degrees or '0/90', got {e!r}")
    if not entries:
        raise RigError("laminate.sequence: expected at least one entry, got none")
    if ply_order == "outer_first":
        entries.reverse()
    t = (r_out - r_in) / sum(f for _, f, _ in entries)
    plies = []
    for i, (a, f, m) in enumerate(entries, start=1):
        try:
            plies.append(Ply(a, f * t, m))
        except RigError as exc:      # e.g. a thickness factor so small that the ply's thickness underflows to 0
            raise RigError(f"laminate.sequence: ply {i} of {len(entries)} (counted from the inside): {exc}") from None
    return tuple(plies)
