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


# ----------------------------------------------------------------------------------------------------------
# Process exit. The FMU tests load pythonfmu binaries into this process (fmpy, libcosimpy). After such a run the
# interpreter's shutdown sometimes crashes inside native static destructors (seen in a fresh-venv CI run: all
# tests passed, exit code 139; C hosts that load the binary can crash the same way). Only when an FMU binary
# was loaded into this process, and once pytest has reported, leave with pytest's own exit status without the
# interpreter's shutdown, and say so on stderr. Runs that load no FMU exit normally, so a native crash at exit
# shows as such. ONBOARD_ROTOR_NORMAL_EXIT=1 turns the workaround off (to reproduce the crash).
import os
import sys

_FMU_LIBRARY_MARKERS = ("/binaries/linux64/", "/binaries/linux32/", "libcosim")


def _loaded_fmu_libraries() -> list:
    """Shared objects of FMUs (and of libcosim) mapped into this process (Linux: /proc/self/maps)."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
            paths = {line.split(None, 5)[-1].strip() for line in f if "/" in line}
    except OSError:   # no /proc: fall back to the FMU hosts having been imported
        return [m for m in ("fmpy", "libcosimpy") if m in sys.modules]
    return sorted(p for p in paths if p.endswith(".so") and any(k in p for k in _FMU_LIBRARY_MARKERS))


def pytest_sessionfinish(session, exitstatus):
    session.config._onboard_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    code = getattr(config, "_onboard_exitstatus", None)
    if code is None or os.environ.get("ONBOARD_ROTOR_NORMAL_EXIT") == "1":
        return
    libs = _loaded_fmu_libraries()
    if libs:
        sys.stdout.flush()
        print(f"conftest: FMU binaries were loaded into this process ({', '.join(libs[:3])}"
              f"{' ...' if len(libs) > 3 else ''}); skipping the interpreter's shutdown (os._exit({code}), "
              "pytest's exit status) because native destructors of pythonfmu FMUs can crash at exit; set "
              "ONBOARD_ROTOR_NORMAL_EXIT=1 to exit normally", file=sys.stderr, flush=True)
        os._exit(code)
