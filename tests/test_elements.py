"""Element matrices: identities of physics.md 6.3 / 8.7 and the Euler-Bernoulli closed forms.

Reference: physics.md 2.2 closed forms (K, M_t, M_r, G) against the plane-split matrices computed by Gauss
quadrature of the shape functions of 2.1 - two independent routes to the same integrals. Tolerance 1e-12
relative: both are exact in floating point up to round-off of O(10) operations.
"""
import numpy as np
import pytest

from rotor_model.elements import R_NODE, disk_element, shaft_element
from rotor_model.sections import BeamSection

R8 = np.kron(np.eye(2), R_NODE)
TOL = 1e-12


def rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.fixture(params=[(6.59e5, True), (6.59e5, False), (1.0e4, True), (np.inf, True)],
                ids=["shbt-full", "shbt-LF", "soft-shear-Phi~80", "euler-bernoulli"])
def element(request):
    gs, full = request.param
    sec = BeamSection(EI=309.67, GS_shear=gs, rhoS=0.2097, rhoI=6.39e-6, beta=2.4e-6)
    return shaft_element(sec, 0.0275, full_timoshenko_mass=full)


def test_plane_split_identities(element):
    """physics.md 6.3: M_uu+M_ww = M_t; M_uw-M_wu = M_t R; D_tt+D_pp = M_r; D_tp-D_pt = M_r R;
    G = P_pt - P_tp; G R = P_tt + P_pp (quadrature vs closed form)."""
    s = element.split
    assert rel(s["Muu"] + s["Mww"], element.Mt) < TOL
    assert rel(s["Muw"] - s["Mwu"], element.Mt @ R8) < TOL
    assert rel(s["Dtt"] + s["Dpp"], element.Mr) < TOL
    assert rel(s["Dtp"] - s["Dpt"], element.Mr @ R8) < TOL
    assert rel(s["Ppt"] - s["Ptp"], element.G) < TOL
    assert rel(element.G @ R8, s["Ptt"] + s["Ppp"]) < TOL


def test_symmetry_and_commutation(element):
    """physics.md 4.2 / 8.7: M, K symmetric; G skew; every axisymmetric matrix commutes with R; K_i skew."""
    for X in (element.K, element.Mt, element.Mr):
        assert rel(X, X.T) < TOL
    assert rel(element.G, -element.G.T) < TOL
    for X in (element.K, element.Mt, element.Mr, element.G):
        assert np.max(np.abs(X @ R8 - R8 @ X)) <= TOL * np.max(np.abs(X))
    Ki = 2.4e-6 * element.K @ R8.T
    assert rel(Ki, -Ki.T) < TOL


def test_euler_bernoulli_limits():
    """Phi = 0 gives Lalanne & Ferraris' M1 = rhoSL/420 [156, 22L, 54, -13L ...] and physics.md 6.3's EB M_uw
    closed form; and Phi -> 0 of K is the classical EB stiffness 12EI/L^3, 6EI/L^2, 4EI/L, 2EI/L."""
    L, rs, EI = 0.3, 2.0, 5.0
    el = shaft_element(BeamSection(EI=EI, GS_shear=np.inf, rhoS=rs, rhoI=0.01), L)
    c = rs * L / 420
    # u-row of M_t: [156, 0, 0, -22L, 54, 0, 0, 13L]
    assert rel(el.Mt[0], c * np.array([156, 0, 0, -22 * L, 54, 0, 0, 13 * L])) < TOL
    rows, cols = [0, 3, 4, 7], [1, 2, 5, 6]
    ref = c * np.array([[156, 22 * L, 54, -13 * L], [-22 * L, -4 * L * L, -13 * L, 3 * L * L],
                        [54, 13 * L, 156, -22 * L], [13 * L, 3 * L * L, 22 * L, -4 * L * L]])
    assert rel(el.split["Muw"][np.ix_(rows, cols)], ref) < TOL
    others = np.ones((8, 8), bool)
    others[np.ix_(rows, cols)] = False
    assert np.all(el.split["Muw"][others] == 0)
    k = EI / L ** 3
    assert el.K[1, 1] == pytest.approx(12 * k, rel=TOL) and el.K[1, 2] == pytest.approx(6 * k * L, rel=TOL)
    assert el.K[2, 2] == pytest.approx(4 * k * L * L, rel=TOL) and el.K[2, 6] == pytest.approx(2 * k * L * L, rel=TOL)


def test_shape_functions_satisfy_static_timoshenko():
    """physics.md 2.1: the interdependent interpolation makes K exact for a tip load on a cantilever:
    deflection F L^3/(3EI) + F L/(kGS) (Timoshenko closed form) with a single element."""
    EI, GS, L, F = 309.67, 6.59e5, 0.5, 10.0
    el = shaft_element(BeamSection(EI=EI, GS_shear=GS, rhoS=1.0, rhoI=1e-6), L)
    free = [5, 6]  # w2, theta2 of the w-plane; node 1 clamped
    w = np.linalg.solve(el.K[np.ix_(free, free)], [F, 0.0])
    assert w[0] == pytest.approx(F * L ** 3 / (3 * EI) + F * L / GS, rel=1e-12)


def test_disk_blocks():
    """physics.md 5.1 and 6.3: disk M = diag(m, m, Id, Id), G from P: G = P_pt - P_tp, skew."""
    d = disk_element(0.75, 1.09e-3, 2.15e-3)
    assert np.allclose(d.M, np.diag([0.75, 0.75, 1.09e-3, 1.09e-3]))
    assert np.allclose(d.G, d.split["Ppt"] - d.split["Ptp"])
    assert d.G[2, 3] == -2.15e-3 and d.G[3, 2] == 2.15e-3
