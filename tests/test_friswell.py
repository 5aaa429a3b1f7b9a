"""Friswell et al. (2010) Examples 5.9.1, 5.9.2, 5.9.5, 5.9.9 (book values as in physics.md 8.1).

Tolerance 0.05 % (physics.md 8.7): the book quotes 4-5 significant digits and the spec's independent
implementation of the same matrices reproduced them to <= 0.03 %.
"""
import numpy as np
import pytest

from friswell import example
from rotor_model.solvers.frequency import modal
from rotor_model.units import rpm_to_rad_s

TOL = 5e-4


def wn(model, rpm, n):
    return modal(model, rpm_to_rad_s(rpm), n_modes=n).eigenvalues.imag[:n]


@pytest.mark.parametrize("rpm,book", [(0, [86.66, 86.66, 274.31, 274.31, 716.78]),
                                      (4000, [85.39, 87.80, 251.78, 294.71, 600.18])])
def test_example_5_9_1(rpm, book):
    np.testing.assert_allclose(wn(example(), rpm, 5), book, rtol=TOL)


@pytest.mark.parametrize("rpm,book", [(0, [82.65, 86.66, 254.52, 274.31, 679.49]),
                                      (4000, [82.33, 86.86, 239.64, 287.25, 583.49])])
def test_example_5_9_2(rpm, book):
    """48 elements, anisotropic bearings k_xx = 1 MN/m, k_zz = 0.8 MN/m."""
    np.testing.assert_allclose(wn(example(n_el=48, kzz=8e5), rpm, 5), book, rtol=TOL)


@pytest.mark.parametrize("rpm,fn,fd", [
    (0, [13.91, 48.18, 137.06], [13.89, 46.54, 103.22]),
    (4000, [13.70, 14.09, 43.61, 52.18, 122.37], [13.68, 14.07, 41.98, 50.65, 104.25])])
def test_example_5_9_5_damped(rpm, fn, fd):
    """c = 3 kN s/m isotropic: natural (|lambda|/2pi) and damped frequencies in Hz, quoted to 0.01 Hz -> 0.006 Hz
    absolute tolerance (half the last digit, plus round-off)."""
    r = modal(example(c=3e3), rpm_to_rad_s(rpm))
    f_d, f_n = r.damped_frequency_hz, r.natural_frequency_hz
    if rpm == 0:   # isotropic at rest: modes come in identical pairs
        f_d, f_n = f_d[0::2], f_n[0::2]
    np.testing.assert_allclose(f_d[:len(fd)], fd, atol=6e-3)
    np.testing.assert_allclose(f_n[:len(fn)], fn, atol=6e-3)


@pytest.mark.parametrize("rpm,book", [(0, [90.14, 90.14, 630.73, 630.73, 830.43, 830.43]),
                                      (4000, [76.19, 103.91, 565.99, 634.23, 647.75, 1174.2])])
def test_example_5_9_9_overhung(rpm, book):
    """Overhung disk 2 at 1.5 m, bearings at 0 and 1.0 m with k = 10 MN/m."""
    m = example(disks=((1.5, 0.350),), bearings=((0.0,), (1.0,)), kxx=1e7, kzz=1e7)
    np.testing.assert_allclose(wn(m, rpm, 6), book, rtol=TOL)


def test_forward_whirl_sign():
    """physics.md 1: at 4000 rpm in Example 5.9.1 the branch whose frequency rises with speed (87.80 rad/s) is
    forward: eigenvector u/w = -i, whirl ratio +1; the falling one (85.39) is backward."""
    r = modal(example(), rpm_to_rad_s(4000), n_modes=2)
    lo, hi = r.modes[:, 0], r.modes[:, 1]
    node = 4 * 2  # disk 1 at node 3, u dof
    assert hi[node] / hi[node + 1] == pytest.approx(-1j, abs=1e-6)
    assert lo[node] / lo[node + 1] == pytest.approx(1j, abs=1e-6)
    assert r.whirl == ("backward", "forward")
    assert r.whirl_ratio[1] == pytest.approx(1.0, abs=1e-9)
