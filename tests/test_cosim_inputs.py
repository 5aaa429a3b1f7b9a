"""CosimRotor's input check: a list of 18 floats takes a fast path (one sum), which must refuse exactly what the
full element-wise check refuses, with the same message naming the input and the value."""
import math

import numpy as np
import pytest

from rotor_model.base_motion import INPUT_NAMES
from rotor_model.cosim import CosimRotor
from rotor_model.errors import CosimError

ROTOR = CosimRotor()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("i", [0, 5, 17])
@pytest.mark.parametrize("kind", [list, tuple, np.array])
def test_non_finite_input_named(bad, i, kind):
    u = [0.0] * 18
    u[i] = bad
    with pytest.raises(CosimError, match=rf"^input {INPUT_NAMES[i]}: expected a finite value, got {bad!r}$"):
        ROTOR._inputs(kind(u))


def test_finite_inputs_pass_even_when_their_sum_overflows():
    u = [1e308] * 9 + [-1e308] * 9            # sum(u) overflows to inf on the way: the full check decides
    np.testing.assert_array_equal(ROTOR._inputs(u), np.array(u))
    np.testing.assert_array_equal(ROTOR._inputs([0.5] * 18), np.full(18, 0.5))
    with pytest.raises(CosimError, match="expected 18 values"):
        ROTOR._inputs([0.0] * 17)


def test_variable_speed_inputs_named():
    rotor = CosimRotor(variable_speed=True)
    names = [v.name for v in rotor.table if v.causality == "input"]
    assert len(names) == rotor.n_inputs == 20
    for i in (0, 18, 19):
        u = [0.0] * 20
        u[i] = math.nan
        with pytest.raises(CosimError, match=rf"^input {names[i]}: expected a finite value, got nan$"):
            rotor._inputs(u)
    np.testing.assert_array_equal(rotor._inputs([1.0] * 20), np.ones(20))
