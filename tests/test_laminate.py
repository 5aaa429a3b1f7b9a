"""SHBT homogenisation (study Eqs. 3-4; physics.md 3 and 8.4 regression values)."""
import math

import pytest

from rotor_model.laminate import cowper_kappa_hollow, homogenize, plies_from_sequence
from rotor_model.materials import PlyMaterial

UD = PlyMaterial("ud", 103.67e9, 127.05e9, 0.898e9, 0.305)
WOVEN = PlyMaterial("woven", 47.49e9, 47.49e9, 3.04e9, 0.2802)
MATS = {"ud": UD, "woven": WOVEN}
SEQ = [0, 0, 0, 0, 90, 90, 45, -45, 0, 0, 0, 45, -45, 90, 90, 0, 0, 0, "0/90"]
ETA = (2.67e-7, 7.11e-6, 6.58e-6)


def section(order="inner_first", factor=2.0, **kw):
    plies = plies_from_sequence(SEQ, 6.4e-3, 9e-3, woven_thickness_factor=factor, ply_order=order)
    return homogenize(plies, MATS, 6.4e-3, 9e-3, eta=ETA, **kw)


def test_off_axis_modulus_closed_form():
    """Eq. (4) by hand at 45 deg: 1/E = (1/E_l + 1/E_t + 1/G_lt - 2 nu/E_t)/4 -> 3.5514 GPa (physics.md 3.1);
    0 and 90 deg give E_l and E_t exactly."""
    hand = 4.0 / (1 / UD.E_l + 1 / UD.E_t + 1 / UD.G_lt - 2 * UD.nu_lt / UD.E_t)
    assert UD.axial_modulus(math.pi / 4) == pytest.approx(hand, rel=1e-14)
    assert hand == pytest.approx(3.5514e9, rel=5e-5)  # 5 digits quoted
    assert UD.axial_modulus(0.0) == pytest.approx(UD.E_l, rel=1e-14)
    assert UD.axial_modulus(math.pi / 2) == pytest.approx(UD.E_t, rel=1e-12)
    assert UD.axial_modulus(math.pi / 4, "textbook") == pytest.approx(3.5549e9, rel=5e-5)


@pytest.mark.parametrize("order,factor,EI", [("inner_first", 2.0, 309.67), ("outer_first", 2.0, 326.02),
                                             ("inner_first", 1.0, 320.02), ("outer_first", 1.0, 330.69)])
def test_EI_regression(order, factor, EI):
    """physics.md 3.3 / 8.4 layup sensitivity (computed by an independent implementation, quoted to 5 digits:
    tolerance 2e-5 relative)."""
    assert section(order, factor).EI == pytest.approx(EI, rel=2e-5)


def test_default_section_regression():
    """physics.md 8.4: (eta EI) = 7.424e-4 N m^2 s, beta_eff = 2.397e-6 s, G_eq = 9.441 GPa, GS = 1.1876e6 N,
    kappa = 0.555, E_eq = 80.74 GPa, S = 1.25789e-4 m^2, I = 3.83532e-9 m^4 (quoted digits set the tolerance)."""
    s = section()
    assert s.etaEI == pytest.approx(7.424e-4, rel=1e-4)
    assert s.beta_eff == pytest.approx(2.397e-6, rel=2e-4)
    assert s.G_eq == pytest.approx(9.441e9, rel=1e-4)
    assert s.G_eq * s.S == pytest.approx(1.1876e6, rel=1e-4)
    assert s.kappa == pytest.approx(0.555, abs=5e-4)
    assert s.E_eq == pytest.approx(80.74e9, rel=1e-4)
    assert s.S == pytest.approx(1.25789e-4, rel=1e-5) and s.I == pytest.approx(3.83532e-9, rel=1e-5)
    # ply table rows (physics.md 3.3): 45-deg ply retardation 6.527e-6 s, 90-deg 7.110e-6, G_xtheta(45) 42.73 GPa
    r45 = [r for r in s.rows if r.angle_deg == 45][0]
    assert r45.eta_y == pytest.approx(6.527e-6, rel=2e-4) and r45.G_xtheta == pytest.approx(42.73e9, rel=2e-4)
    assert [r for r in s.rows if r.angle_deg == 90][0].eta_y == pytest.approx(7.11e-6, rel=1e-12)
    shares = sum(r.E_y * r.I for r in s.rows if r.angle_deg == 0 and r.material == "ud") / s.EI
    assert shares == pytest.approx(0.601, abs=5e-4)


def test_eta_family_interpretation():
    """physics.md 3.4 (a): eta per ply family with +-45 -> eta3 gives beta_eff = 2.950e-6 s."""
    assert section(eta_model="family").beta_eff == pytest.approx(2.950e-6, rel=2e-4)


def test_shear_models():
    """G_lt switch: kappa G_lt S; 'none' gives infinite shear stiffness (Euler-Bernoulli)."""
    s = section(shear_model="G_lt")
    assert s.GS_shear == pytest.approx(s.kappa * 0.898e9 * s.S, rel=1e-14)
    assert math.isinf(section(shear_model="none").GS_shear)


def test_cowper_solid_limit():
    """Cowper (1966): m = 0 reduces to the solid-circle 6(1+nu)/(7+6nu)."""
    nu = 0.3
    assert cowper_kappa_hollow(0.0, 1.0, nu) == pytest.approx(6 * (1 + nu) / (7 + 6 * nu), rel=1e-15)


def test_zinberg_symonds_regression():
    """physics.md 8.5 boron/epoxy shaft (regression values of the spec, not literature): SHBT EI = 1.4460e5 N m^2,
    E_eq = 136.4 GPa, G_eq = 9.53 GPa, kappa = 0.536. Those values use the textbook Poisson term 2 nu_lt/E_l of
    Eq. (4); the seed's printed 2 nu_lt/E_t gives 1.4533e5 (+0.5 %) because E_t << E_l for boron/epoxy, so the
    switch matters here although it is negligible for the study's shaft (< 0.01 %)."""
    mat = {"ud": PlyMaterial("ud", 211e9, 24.1e9, 6.9e9, 0.36)}
    rm, t = 0.1269 / 2, 1.321e-3
    ri, ro = rm - t / 2, rm + t / 2
    plies = plies_from_sequence([90, 45, -45, 0, 0, 0, 0, 0, 0, 90], ri, ro, woven_thickness_factor=1.0)
    s = homogenize(plies, mat, ri, ro, poisson_form="textbook")
    assert homogenize(plies, mat, ri, ro).EI == pytest.approx(1.4533e5, rel=1e-4)
    assert s.EI == pytest.approx(1.4460e5, rel=1e-4)
    assert s.E_eq == pytest.approx(136.4e9, rel=5e-4)
    assert s.G_eq == pytest.approx(9.53e9, rel=1e-3)
    assert s.kappa == pytest.approx(0.536, abs=5e-4)


def test_wall_fill_rejected():
    """A stacking sequence whose thicknesses do not fill the wall is rejected with both numbers named."""
    from rotor_model.errors import RigError
    from rotor_model.laminate import Ply
    with pytest.raises(RigError, match=r"sum to .* wall"):
        homogenize([Ply(0, 1e-3, "ud")], MATS, 6.4e-3, 9e-3)
