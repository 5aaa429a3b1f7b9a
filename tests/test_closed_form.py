"""Closed forms: pinned-pinned slender tube, convergence rate, and the Jeffcott internal-damping threshold."""
import math

import numpy as np
import pytest
import scipy.linalg as sla

from rotor_model.assembly import assemble
from rotor_model.sections import BeamSection
from rotor_model.solvers.frequency import modal, stability_threshold

EI, RHOS, L = 309.67, 0.2097, 0.907


def pinned_frequencies(n_el, n_modes=4, rhoI=0.0, GS=np.inf):
    """Planar (w, theta) pinned-pinned beam: w = 0 at both ends (Dirichlet, dofs removed)."""
    sec = BeamSection(EI=EI, GS_shear=GS, rhoS=RHOS, rhoI=rhoI)
    m = assemble(np.linspace(0, L, n_el + 1), sec)
    dofs = [m.dof(n, d) for n in range(1, n_el + 2) for d in ("w", "theta")]
    dofs = [i for i in dofs if i not in (m.dof(1, "w"), m.dof(n_el + 1, "w"))]
    K = m.Ks[np.ix_(dofs, dofs)]
    M = m.M[np.ix_(dofs, dofs)]
    w2 = sla.eigh(K, M, eigvals_only=True)
    return np.sqrt(w2[:n_modes]) / (2 * np.pi)


def exact(n):
    """Euler-Bernoulli pinned-pinned: f_n = (n pi / L)^2 sqrt(EI / rho S) / (2 pi)."""
    return (n * math.pi / L) ** 2 * math.sqrt(EI / RHOS) / (2 * math.pi)


def test_pinned_pinned_frequencies():
    """33 elements, no shear, no rotary inertia vs the EB closed form. Consistent-mass Hermite elements are a
    Rayleigh-Ritz method, so every FE frequency lies above the exact one, by the leading error term
    (k h)^4 / 1440 (k = n pi / L): the test asserts 0 < error < 1.2 x that bound for the first 4 modes."""
    f = pinned_frequencies(33)
    h = L / 33
    for n, fn in enumerate(f, start=1):
        err = fn / exact(n) - 1
        assert 0 < err < 1.2 * (n * math.pi * h / L) ** 4 / 1440, (n, err)


def test_convergence_rate_is_fourth_order():
    """Cubic Hermite elements with consistent mass converge as h^4 in frequency (Strang & Fix); the fitted slope
    of log(error) vs log(h) for the 3rd mode over 4..16 elements must lie in [3.8, 4.2]."""
    ns = np.array([4, 6, 8, 12, 16])
    err = [abs(pinned_frequencies(n, 3)[2] - exact(3)) / exact(3) for n in ns]
    slope = np.polyfit(np.log(1.0 / ns), np.log(err), 1)[0]
    assert 3.8 < slope < 4.2, slope


def _ss_timoshenko_errors(n_el, Ls=0.12, GS=2.0e5):
    rhoI = RHOS * 3.83532e-9 / 1.25789e-4
    m = assemble(np.linspace(0, Ls, n_el + 1), BeamSection(EI=EI, GS_shear=GS, rhoS=RHOS, rhoI=rhoI))
    dofs = [m.dof(n, d) for n in range(1, n_el + 2) for d in ("w", "theta")]
    dofs = [i for i in dofs if i not in (m.dof(1, "w"), m.dof(n_el + 1, "w"))]
    w2 = sla.eigh(m.Ks[np.ix_(dofs, dofs)], m.M[np.ix_(dofs, dofs)], eigvals_only=True)
    err = []
    for n in range(1, 5):
        k = n * math.pi / Ls
        a = RHOS * rhoI
        b = -(RHOS * (EI * k * k + GS) + rhoI * GS * k * k)
        c = GS * k * k * (EI * k * k + GS) - (GS * k) ** 2
        exact_w2 = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
        err.append(math.sqrt(w2[n - 1] / exact_w2) - 1)
    return np.array(err), math.sqrt(w2[3]) / ((4 * math.pi / Ls) ** 2 * math.sqrt(EI / RHOS))


def test_timoshenko_simply_supported_exact():
    """Exact simply-supported Timoshenko beam (Timoshenko 1921): with w = W sin(ky), theta = T cos(ky),
    k = n pi / L, the frequencies solve (kGS k^2 - rhoS w^2)(EI k^2 + kGS - rhoI w^2) = (kGS k)^2 (lower root).
    A short thick span (0.12 m, low kGS) lowers mode 4 by > 20 % against Euler-Bernoulli, so the check is not
    a no-op. The FE frequencies converge from above (Rayleigh-Ritz) at second order when shear dominates
    (measured: error ratio 4.0 per mesh halving; fourth order in the EB limit, see the convergence test):
    asserted as positive errors, observed order >= 1.9, and error < 5e-4 at 120 elements."""
    e60, _ = _ss_timoshenko_errors(60)
    e120, ratio_eb = _ss_timoshenko_errors(120)
    assert np.all(e60 > 0) and np.all(e120 > 0)
    assert np.all(np.log2(e60 / e120) > 1.9)
    assert np.all(e120 < 5e-4)
    assert ratio_eb < 0.8


def test_jeffcott_internal_damping_threshold():
    """physics.md 8.2 / 4.3: simply supported span 0.6 m (k_b = 1e10), 12 elements, negligible shaft mass, central
    5 kg mass, external damper 2 N s/m, beta = 2.4e-4 s. Jeffcott formula Omega_th = w_n (1 + c_e/c_i) =
    131.578 rad/s; the FE value 131.568 rad/s (independent implementation) -> 0.1 % tolerance vs the formula."""
    Ls, EIj, beta = 0.6, 310.0, 2.4e-4
    sec = BeamSection(EI=EIj, GS_shear=np.inf, rhoS=1e-6, rhoI=1e-12, beta=beta)
    y = np.linspace(0, Ls, 13)
    m = assemble(y, sec, disks=[(7, 5.0, 1e-9, 1e-9)],
                 bearings=[("B1", 1, np.eye(2) * 1e10, np.zeros((2, 2))),
                           ("B2", 13, np.eye(2) * 1e10, np.zeros((2, 2))),
                           ("CE", 7, np.zeros((2, 2)), np.eye(2) * 2.0)])
    k = 48 * EIj / Ls ** 3
    wn = math.sqrt(k / 5.0)
    formula = wn * (1 + 2.0 / (beta * k))
    r = stability_threshold(m, max_speed=400.0, n_grid=40)
    assert formula == pytest.approx(131.578, abs=1e-3)
    assert r.threshold_speed == pytest.approx(formula, rel=1e-3)
    assert r.whirl == "forward"
    # below the threshold every mode decays; above it the forward mode grows
    assert np.all(modal(m, 0.99 * r.threshold_speed).eigenvalues.real < 0)
    assert np.any(modal(m, 1.01 * r.threshold_speed).eigenvalues.real > 0)


def test_jeffcott_threshold_collapses_to_critical_speed_without_external_damping():
    """physics.md 4.3: with c_e = 0 the threshold is the forward critical speed w_n (within 0.1 %)."""
    Ls, EIj = 0.6, 310.0
    sec = BeamSection(EI=EIj, GS_shear=np.inf, rhoS=1e-6, rhoI=1e-12, beta=2.4e-4)
    m = assemble(np.linspace(0, Ls, 13), sec, disks=[(7, 5.0, 1e-9, 1e-9)],
                 bearings=[("B1", 1, np.eye(2) * 1e10, np.zeros((2, 2))),
                           ("B2", 13, np.eye(2) * 1e10, np.zeros((2, 2)))])
    wn = math.sqrt(48 * EIj / Ls ** 3 / 5.0)
    assert stability_threshold(m, max_speed=400.0, n_grid=40).threshold_speed == pytest.approx(wn, rel=1e-3)
