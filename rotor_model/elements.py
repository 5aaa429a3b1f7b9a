"""Finite elements (pipeline stage 4: sections -> **elements** -> assembly).

Pure functions of a section and a length (or of disk/bearing constants) returning local matrices; they know no
node numbers. Local DOF order of a shaft element (physics.md 1, Lalanne & Ferraris):
``q = [u1, w1, theta1, psi1, u2, w2, theta2, psi2]``; EOM convention ``M q'' + Omega G q' + K q = f``.

* :func:`shaft_element` - Timoshenko beam (Nelson 1980 / Friedman-Kosmatka interdependent interpolation),
  closed forms of physics.md 2.2 for K, M_t, M_r, G; with ``full_timoshenko_mass=False`` the mass and gyroscopic
  matrices use Phi = 0 (the "Timoshenko as in Lalanne & Ferraris" variant, physics.md 2.3).
* plane-split matrices M_uu, M_ww, M_uw, D_tt, D_pp, D_tp, D_pt, P_* needed by the onboard terms (physics.md 6.3),
  computed by 5-point Gauss quadrature of the shape functions of physics.md 2.1 (exact for these polynomials);
  the closed forms and the quadrature are two independent routes, checked against each other in the tests.
* :func:`disk_element` - rigid disk, :func:`bearing_element` - linear bearing (translational only).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .sections import BeamSection

#: node-wise 90-degree rotation about +y: (R d)_n = [w, -u, psi, -theta]  (physics.md 4.2)
R_NODE = np.array([[0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class ShaftElementMatrices:
    """Local 8x8 matrices of one shaft element (SI)."""

    K: np.ndarray       #: bending + shear stiffness [N/m ...]
    Mt: np.ndarray      #: translational mass
    Mr: np.ndarray      #: rotary (diametral) inertia
    G: np.ndarray       #: gyroscopic, per unit spin (skew)
    split: dict         #: plane-split matrices "Muu","Mww","Muw","Dtt","Dpp","Dtp","Ptt","Ppp","Ptp" (+ transposes)

    @property
    def M(self) -> np.ndarray:
        return self.Mt + self.Mr


def _stiffness(EI: float, L: float, phi: float) -> np.ndarray:
    c = EI / ((1.0 + phi) * L ** 3)
    a, b, d, e = 12.0, 6.0 * L, (4.0 + phi) * L * L, (2.0 - phi) * L * L
    return c * np.array([
        [a, 0, 0, -b, -a, 0, 0, -b],
        [0, a, b, 0, 0, -a, b, 0],
        [0, b, d, 0, 0, -b, e, 0],
        [-b, 0, 0, d, b, 0, 0, e],
        [-a, 0, 0, b, a, 0, 0, b],
        [0, -a, -b, 0, 0, a, -b, 0],
        [0, b, e, 0, 0, -b, d, 0],
        [-b, 0, 0, e, b, 0, 0, d]])


def _translational_mass(rhoS: float, L: float, phi: float) -> np.ndarray:
    c = rhoS * L / (840.0 * (1.0 + phi) ** 2)
    m1 = 312 + 588 * phi + 280 * phi ** 2
    m2 = (44 + 77 * phi + 35 * phi ** 2) * L
    m3 = 108 + 252 * phi + 140 * phi ** 2
    m4 = (26 + 63 * phi + 35 * phi ** 2) * L
    m5 = (8 + 14 * phi + 7 * phi ** 2) * L * L
    m6 = (6 + 14 * phi + 7 * phi ** 2) * L * L
    return c * np.array([
        [m1, 0, 0, -m2, m3, 0, 0, m4],
        [0, m1, m2, 0, 0, m3, -m4, 0],
        [0, m2, m5, 0, 0, m4, -m6, 0],
        [-m2, 0, 0, m5, -m4, 0, 0, -m6],
        [m3, 0, 0, -m4, m1, 0, 0, m2],
        [0, m3, m4, 0, 0, m1, -m2, 0],
        [0, -m4, -m6, 0, 0, -m2, m5, 0],
        [m4, 0, 0, -m6, m2, 0, 0, m5]])


def _rotary_r(L: float, phi: float):
    return 36.0, (3.0 - 15.0 * phi) * L, (4.0 + 5.0 * phi + 10.0 * phi ** 2) * L * L, \
        (-1.0 - 5.0 * phi + 5.0 * phi ** 2) * L * L


def _rotary_mass(rhoI: float, L: float, phi: float) -> np.ndarray:
    c = rhoI / (30.0 * (1.0 + phi) ** 2 * L)
    r1, r2, r3, r4 = _rotary_r(L, phi)
    return c * np.array([
        [r1, 0, 0, -r2, -r1, 0, 0, -r2],
        [0, r1, r2, 0, 0, -r1, r2, 0],
        [0, r2, r3, 0, 0, -r2, r4, 0],
        [-r2, 0, 0, r3, r2, 0, 0, r4],
        [-r1, 0, 0, r2, r1, 0, 0, r2],
        [0, -r1, -r2, 0, 0, r1, -r2, 0],
        [0, r2, r4, 0, 0, -r2, r3, 0],
        [-r2, 0, 0, r4, r2, 0, 0, r3]])


def _gyroscopic(rhoI: float, L: float, phi: float) -> np.ndarray:
    c = rhoI / (15.0 * (1.0 + phi) ** 2 * L)
    r1, r2, r3, r4 = _rotary_r(L, phi)
    return c * np.array([
        [0, -r1, -r2, 0, 0, r1, -r2, 0],
        [r1, 0, 0, -r2, -r1, 0, 0, -r2],
        [r2, 0, 0, -r3, -r2, 0, 0, -r4],
        [0, r2, r3, 0, 0, -r2, r4, 0],
        [0, r1, r2, 0, 0, -r1, r2, 0],
        [-r1, 0, 0, r2, r1, 0, 0, r2],
        [r2, 0, 0, -r4, -r2, 0, 0, -r3],
        [0, r2, r4, 0, 0, -r2, r3, 0]])


def shape_functions(xi: float, L: float, phi: float):
    """Interdependent Timoshenko shape functions (physics.md 2.1) mapped to the 8 L&F dofs.

    Returns ``(N_u, N_w, N_theta, N_psi)``, each of shape (8,), at ``xi = y/L``.
    """
    f = 1.0 / (1.0 + phi)
    Nv = f * np.array([1 - 3 * xi ** 2 + 2 * xi ** 3 + phi * (1 - xi),
                       L * (xi - 2 * xi ** 2 + xi ** 3 + phi * (xi - xi ** 2) / 2),
                       3 * xi ** 2 - 2 * xi ** 3 + phi * xi,
                       L * (-xi ** 2 + xi ** 3 + phi * (-xi + xi ** 2) / 2)])
    Nb = f * np.array([6 * (-xi + xi ** 2) / L, 1 - 4 * xi + 3 * xi ** 2 + phi * (1 - xi),
                       6 * (xi - xi ** 2) / L, -2 * xi + 3 * xi ** 2 + phi * xi])
    Nu = np.zeros(8)
    Nw = np.zeros(8)
    Nt = np.zeros(8)
    Np = np.zeros(8)
    # plane (w, theta): [v1, b1, v2, b2] = [w1, theta1, w2, theta2] = q[1], q[2], q[5], q[6]
    Nw[[1, 2, 5, 6]] = Nv
    Nt[[1, 2, 5, 6]] = Nb
    # plane (u, psi): [v1, b1, v2, b2] = [u1, -psi1, u2, -psi2];  psi = -beta
    Nu[[0, 3, 4, 7]] = Nv * np.array([1.0, -1.0, 1.0, -1.0])
    Np[[0, 3, 4, 7]] = -Nb * np.array([1.0, -1.0, 1.0, -1.0])
    return Nu, Nw, Nt, Np


_GX, _GW = np.polynomial.legendre.leggauss(5)


def _split_matrices(rhoS: float, rhoI: float, L: float, phi: float) -> dict:
    """Plane-split matrices of physics.md 6.3 by 5-point Gauss quadrature (exact: degree <= 6 integrands)."""
    Muu = np.zeros((8, 8)); Mww = np.zeros((8, 8)); Muw = np.zeros((8, 8))
    Dtt = np.zeros((8, 8)); Dpp = np.zeros((8, 8)); Dtp = np.zeros((8, 8))
    for x, wgt in zip(_GX, _GW):
        xi = 0.5 * (x + 1.0)
        Nu, Nw, Nt, Np = shape_functions(xi, L, phi)
        w = 0.5 * wgt * L
        Muu += w * rhoS * np.outer(Nu, Nu)
        Mww += w * rhoS * np.outer(Nw, Nw)
        Muw += w * rhoS * np.outer(Nu, Nw)
        Dtt += w * rhoI * np.outer(Nt, Nt)
        Dpp += w * rhoI * np.outer(Np, Np)
        Dtp += w * rhoI * np.outer(Nt, Np)
    return dict(Muu=Muu, Mww=Mww, Muw=Muw, Mwu=Muw.T.copy(), Dtt=Dtt, Dpp=Dpp, Dtp=Dtp, Dpt=Dtp.T.copy(),
                Ptt=2.0 * Dtt, Ppp=2.0 * Dpp, Ptp=2.0 * Dtp, Ppt=2.0 * Dtp.T)


def shaft_element(section: BeamSection, length: float, *, full_timoshenko_mass: bool = True,
                  with_split: bool = True) -> ShaftElementMatrices:
    """Matrices of a Timoshenko shaft element of ``length`` [m] (physics.md 2.2, 2.3, 6.3)."""
    phi = section.shear_parameter(length)
    phi_m = phi if full_timoshenko_mass else 0.0
    return ShaftElementMatrices(
        K=_stiffness(section.EI, length, phi),
        Mt=_translational_mass(section.rhoS, length, phi_m),
        Mr=_rotary_mass(section.rhoI, length, phi_m),
        G=_gyroscopic(section.rhoI, length, phi_m),
        split=_split_matrices(section.rhoS, section.rhoI, length, phi_m) if with_split else {})


@dataclass(frozen=True)
class DiskMatrices:
    """4x4 blocks of a rigid disk on [u, w, theta, psi] (physics.md 5.1, 6.3)."""

    M: np.ndarray
    G: np.ndarray
    split: dict


def disk_element(mass: float, Id: float, Ip: float) -> DiskMatrices:
    """Rigid disk of mass [kg], diametral and polar inertia [kg m^2]."""
    M = np.diag([mass, mass, Id, Id])
    G = np.zeros((4, 4))
    G[2, 3] = -Ip
    G[3, 2] = Ip

    def one(i, j, v):
        a = np.zeros((4, 4)); a[i, j] = v
        return a
    split = dict(Muu=one(0, 0, mass), Mww=one(1, 1, mass), Muw=one(0, 1, mass), Mwu=one(1, 0, mass),
                 Dtt=one(2, 2, Id), Dpp=one(3, 3, Id), Dtp=one(2, 3, Id), Dpt=one(3, 2, Id),
                 Ptt=one(2, 2, Ip), Ppp=one(3, 3, Ip), Ptp=one(2, 3, Ip), Ppt=one(3, 2, Ip))
    return DiskMatrices(M=M, G=G, split=split)


def disk_inertia(thickness: float, outer_diameter: float, inner_diameter: float, density: float):
    """Mass [kg], polar and diametral inertia [kg m^2] of a flat annular disk (physics.md 5.1)."""
    m = density * math.pi * thickness * (outer_diameter ** 2 - inner_diameter ** 2) / 4.0
    Ip = m * (outer_diameter ** 2 + inner_diameter ** 2) / 8.0
    Id = Ip / 2.0 + m * thickness ** 2 / 12.0
    return m, Ip, Id


def bearing_element(kxx, kxz, kzx, kzz, dxx, dxz, dzx, dzz):
    """4x4 stiffness and damping blocks of a translational bearing on [u, w, theta, psi] (physics.md 5.2).

    Force on the rotor: ``-[[kxx, kxz], [kzx, kzz]] [u, w] - [[dxx, dxz], [dzx, dzz]] [u', w']``.
    """
    K = np.zeros((4, 4)); D = np.zeros((4, 4))
    K[:2, :2] = [[kxx, kxz], [kzx, kzz]]
    D[:2, :2] = [[dxx, dxz], [dzx, dzz]]
    return K, D
