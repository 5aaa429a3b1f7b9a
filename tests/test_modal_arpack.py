"""The ARPACK path of ``modal`` (the n lowest modes) against the dense path (LAPACK dgeev on the state matrix, an
independent algorithm) on the default rig.

Tolerances: ARPACK is asked for machine precision (tol=0) on the eigenvalues of A^-1, applied through one LU of
the diagonally scaled stiffness S K S; those products are exact to eps cond(S K S) = 2.2e-16 * 1.5e5 = 3e-11
relative, the floor of its backward error. Relative to |lambda| that floor grows with |lambda| / |lambda_min|
(up to ~35 for the 12th mode), so eigenvalues (hence frequencies and damping ratios) are compared at 5e-9 (measured:
at most 1.1e-9 over 0-3000 rpm and 1-16 modes). Shapes, normalised to unit largest translation, carry in addition
the mode's condition 1/gap: 2e-6 for modes separated from their neighbours (measured: at most 1.2e-7 for the 12
lowest); whirl ratios are smooth functions of the shapes (measured at most 2.2e-8). The near-degenerate pair above
the 12th mode (shapes of a nearly double eigenvalue are not well defined, 6e-5 apart) is outside the 12 compared.
"""
import numpy as np
import pytest

from rotor_model.errors import AnalysisError
from rotor_model.solvers.frequency import modal
from rotor_model.units import rpm_to_rad_s


@pytest.mark.parametrize("rpm", [0.0, 992.0, 3000.0])
def test_lowest_modes_equal_dense_path(model, rpm):
    W = rpm_to_rad_s(rpm)
    d = modal(model, W, method="dense")
    for n in (1, 6, 12):
        a = modal(model, W, n_modes=n, method="arpack")
        assert a.eigenvalues.size == n
        np.testing.assert_allclose(a.eigenvalues, d.eigenvalues[:n], rtol=5e-9, atol=0)
        np.testing.assert_allclose(a.damping_ratio, d.damping_ratio[:n], rtol=0, atol=5e-9)
        assert np.max(np.abs(a.modes - d.modes[:, :n])) <= 2e-6
        np.testing.assert_allclose(a.whirl_ratio, d.whirl_ratio[:n], rtol=0, atol=1e-6)
        assert a.whirl == d.whirl[:n]
        # the real poles it reports are the dense path's of smallest modulus
        k = a.real_poles.size
        np.testing.assert_allclose(a.real_poles, d.real_poles[:k], rtol=5e-9)


def test_auto_uses_dense_without_n_modes_and_small_models(model):
    W = rpm_to_rad_s(992.0)
    np.testing.assert_array_equal(modal(model, W).eigenvalues, modal(model, W, method="dense").eigenvalues)
    with pytest.raises(AnalysisError, match="n_modes"):
        modal(model, W, method="arpack")
    with pytest.raises(AnalysisError, match="method: expected"):
        modal(model, W, n_modes=3, method="eig")
    with pytest.raises(AnalysisError, match="n_modes: expected an integer >= 1"):
        modal(model, W, n_modes=0)
