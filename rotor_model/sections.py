"""Beam cross-section properties (pipeline stage 3: laminate -> **section** -> elements).

The elements see a composite shaft only through this object: they know nothing of plies or materials.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import RigError, check_positive


@dataclass(frozen=True)
class BeamSection:
    """Homogenised beam section, SI.

    Attributes
    ----------
    EI : bending stiffness [N m^2]
    GS_shear : effective shear stiffness kappa G S [N]; ``math.inf`` means rigid in shear (Euler-Bernoulli K)
    rhoS : mass per length [kg/m]
    rhoI : diametral mass moment of inertia per length [kg m] (polar is 2 rhoI)
    beta : Kelvin-Voigt retardation time (eta EI)/EI used for D_i = beta K_s, K_i = beta K_s R^T [s]
    """

    EI: float
    GS_shear: float
    rhoS: float
    rhoI: float
    beta: float = 0.0

    def __post_init__(self):
        check_positive("section.EI", self.EI, "N m^2")
        if not (self.GS_shear > 0):
            raise RigError(f"section.GS_shear: expected a value > 0 N (inf for rigid shear), got {self.GS_shear!r}")
        check_positive("section.rhoS", self.rhoS, "kg/m")
        if not (self.rhoI >= 0 and math.isfinite(self.rhoI)):
            raise RigError(f"section.rhoI: expected a finite value >= 0 kg m, got {self.rhoI!r}")
        if not (self.beta >= 0 and math.isfinite(self.beta)):
            raise RigError(f"section.beta: expected a finite value >= 0 s, got {self.beta!r}")

    def shear_parameter(self, length: float) -> float:
        """Timoshenko shear parameter Phi = 12 EI / (kappa G S L^2) [-] (physics.md 2.1)."""
        if math.isinf(self.GS_shear):
            return 0.0
        return 12.0 * self.EI / (self.GS_shear * length * length)


def tube_section(r_in: float, r_out: float, density: float, EI: float, GS_shear: float, beta: float = 0.0
                 ) -> BeamSection:
    """Section of a tube [m] of homogeneous ``density`` [kg/m^3] with given stiffnesses."""
    check_positive("shaft.outer_radius", r_out, "m")
    if not (0.0 <= r_in < r_out):
        raise RigError(f"shaft.inner_diameter: expected 0 <= inner < outer = {2 * r_out:g} m, got {2 * r_in:g} m")
    S = math.pi * (r_out ** 2 - r_in ** 2)
    I = math.pi * (r_out ** 4 - r_in ** 4) / 4.0
    return BeamSection(EI=EI, GS_shear=GS_shear, rhoS=density * S, rhoI=density * I, beta=beta)


def isotropic_tube(r_in: float, r_out: float, E: float, G: float, density: float, kappa: float | None = None,
                   beta: float = 0.0) -> BeamSection:
    """Isotropic tube (e.g. the steel shafts of Friswell et al. 2010); kappa defaults to Cowper's hollow form."""
    from .laminate import cowper_kappa_hollow
    nu = E / (2.0 * G) - 1.0
    k = cowper_kappa_hollow(r_in, r_out, nu) if kappa is None else kappa
    S = math.pi * (r_out ** 2 - r_in ** 2)
    I = math.pi * (r_out ** 4 - r_in ** 4) / 4.0
    return BeamSection(EI=E * I, GS_shear=k * G * S, rhoS=density * S, rhoI=density * I, beta=beta)
