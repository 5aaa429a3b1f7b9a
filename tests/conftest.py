"""Shared fixtures. The default test run is offline; slow tests are marked ``slow`` and still run in CI."""
import pytest

from rotor_model.assembly import build_model
from rotor_model.rig import default_rig


@pytest.fixture(scope="session")
def rig():
    return default_rig()


@pytest.fixture(scope="session")
def model(rig):
    return build_model(rig)


# ----------------------------------------------------------------------------------------------------------
# Process exit. The FMU tests load pythonfmu binaries into this process (fmpy, libcosimpy). In a full run the
# interpreter's shutdown then sometimes segfaults inside native static destructors (seen once in a fresh-venv CI
# run: all tests passed, exit code 139), a known pythonfmu weakness at process exit (shared/design/fmi-notes.md
# reports the C-host variant). Once pytest has reported, leave with pytest's own exit status and skip them.
import os
import sys


def pytest_sessionfinish(session, exitstatus):
    session.config._onboard_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    code = getattr(config, "_onboard_exitstatus", None)
    if code is not None and os.environ.get("ONBOARD_ROTOR_NORMAL_EXIT") != "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
