"""Shared fixtures. The default test run is offline and deselects the tests marked ``slow``; CI runs both tiers
(``.ci/run``)."""
import pytest

from rotor_model.assembly import build_model
from rotor_model.rig import default_rig


@pytest.fixture(scope="session")
def rig():
    return default_rig()


@pytest.fixture(scope="session")
def model(rig):
    return build_model(rig)
