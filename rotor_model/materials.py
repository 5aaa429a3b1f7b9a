"""Ply material constants (first stage of the pipeline: materials -> sections -> elements -> assembly).

A :class:`PlyMaterial` holds the orthotropic in-plane constants of a unidirectional or woven ply and its
Kelvin-Voigt retardation times (seconds; physics.md 3.4: the study's eta_1..3 are times, not loss factors).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import RigError, check_positive, check_range


@dataclass(frozen=True)
class PlyMaterial:
    """Orthotropic ply constants, SI.

    Parameters
    ----------
    name : str
        Key used by the rig file (``ud``, ``woven``...).
    E_l, E_t : float
        Young's moduli along and across the fibres [Pa].
    G_lt : float
        In-plane shear modulus [Pa].
    nu_lt : float
        Major Poisson ratio [-], 0 <= nu_lt < 0.5 is not enforced for orthotropic plies; range checked [0, 1).

    The density is a property of the shaft (homogeneous, Table 1) and the Kelvin-Voigt retardation times are
    laminate-level constants (Table 3's eta_1..3), so neither lives here.
    """

    name: str
    E_l: float
    E_t: float
    G_lt: float
    nu_lt: float

    def __post_init__(self):
        p = f"materials.{self.name}"
        check_positive(f"{p}.E_l", self.E_l, "Pa")
        check_positive(f"{p}.E_t", self.E_t, "Pa")
        check_positive(f"{p}.G_lt", self.G_lt, "Pa")
        check_range(f"{p}.nu_lt", self.nu_lt, 0.0, 1.0, "", hi_open=True)

    # --- off-axis properties -------------------------------------------------------------------------------
    def axial_modulus(self, angle_rad: float, poisson_form: str = "seed") -> float:
        """Off-axis modulus E_y along the shaft axis for fibres at ``angle_rad`` from it [Pa].

        Study Eq. (4): 1/E_y = c^4/E_l + s^4/E_t + c^2 s^2 (1/G_lt - 2 nu_lt/E_t) (``poisson_form="seed"``);
        the textbook form has 2 nu_lt/E_l (``"textbook"``). physics.md 3.1.
        """
        c, s = math.cos(angle_rad), math.sin(angle_rad)
        nu_term = 2.0 * self.nu_lt / (self.E_t if poisson_form == "seed" else self.E_l)
        if poisson_form not in ("seed", "textbook"):
            raise RigError(f"model.poisson_form: expected 'seed' or 'textbook', got {poisson_form!r}")
        return 1.0 / (c ** 4 / self.E_l + s ** 4 / self.E_t + c * c * s * s * (1.0 / self.G_lt - nu_term))

    def inplane_shear_modulus(self, angle_rad: float) -> float:
        """In-plane (axial-circumferential) shear modulus G_x-theta of the rotated ply [Pa] (physics.md 2.4).

        1/G = 4 c^2 s^2 (1/E_l + 1/E_t + 2 nu_lt/E_l) + (c^2 - s^2)^2 / G_lt.
        """
        c, s = math.cos(angle_rad), math.sin(angle_rad)
        inv = 4.0 * c * c * s * s * (1.0 / self.E_l + 1.0 / self.E_t + 2.0 * self.nu_lt / self.E_l) \
            + (c * c - s * s) ** 2 / self.G_lt
        return 1.0 / inv

    def axial_retardation(self, angle_rad: float, eta_l: float, eta_t: float, eta_lt: float,
                          poisson_form: str = "seed") -> float:
        """Effective axial Kelvin-Voigt retardation time eta_y of the rotated ply [s] (physics.md 3.4 b).

        eta_y = E_y [c^4 eta_l/E_l + s^4 eta_t/E_t + c^2 s^2 (eta_lt/G_lt - 2 nu_lt eta_t/E_t)]: the first-order
        (in omega*eta) expansion of Eq. (4) with each compliance term carrying its own retardation time.
        """
        c, s = math.cos(angle_rad), math.sin(angle_rad)
        Ey = self.axial_modulus(angle_rad, poisson_form)
        nu_den = self.E_t if poisson_form == "seed" else self.E_l
        return Ey * (c ** 4 * eta_l / self.E_l + s ** 4 * eta_t / self.E_t
                     + c * c * s * s * (eta_lt / self.G_lt - 2.0 * self.nu_lt * eta_t / nu_den))
