"""Native FMU (pipeline: cosim -> **native** -> FMU archive): the rotor of :mod:`rotor_model.cosim` as an FMI 2.0
co-simulation FMU with a hand-written C runtime and no Python at run time.

* :mod:`.export` writes the model's data for one rig and speed (discretisation, load basis, onboard matrices,
  output rows) into a versioned, checksummed binary file;
* :mod:`.build` writes the modelDescription, compiles ``runtime/fmu_runtime.c`` (which includes the library's
  compiled step ``rotor_model/_kernel.c``) and zips the FMU;
* ``python -m rotor_model.native [--rig FILE] [--speed RAD_S] [--out PATH]`` (also ``python build_fmu.py
  --native ...``) builds, validates and smoke-simulates it.

See docs/native_fmu.md.
"""
from __future__ import annotations


def build_native_fmu(*args, **kwargs):
    """See :func:`rotor_model.native.build.build_native_fmu`."""
    from .build import build_native_fmu as f
    return f(*args, **kwargs)


def main(argv=None) -> int:
    """Command line: build, validate with fmpy, print the result; exit status = number of problems."""
    import argparse
    import sys
    from pathlib import Path

    ap = argparse.ArgumentParser(prog="python -m rotor_model.native",
                                 description="Build the native FMU OnboardRotorNative.fmu (no Python at run time)")
    ap.add_argument("--rig", type=Path, default=None, help="rig file (TOML; default: the packaged rig)")
    ap.add_argument("--speed", type=float, default=None, help="spin speed [rad/s] (default: the rig's)")
    ap.add_argument("--dt", type=float, default=None, help="internal step dt_internal [s] (default 1e-3)")
    ap.add_argument("--reduction", type=float, default=None,
                    help="modal reduction f_max [Hz], 0 = full order (default 1000)")
    ap.add_argument("--dest", type=Path, default=Path("dist"), help="output directory (default dist/)")
    ap.add_argument("--out", type=Path, default=None, help="output file (default DEST/OnboardRotorNative.fmu)")
    ap.add_argument("--no-simulate", action="store_true", help="skip the 50-step fmpy smoke simulation")
    ap.add_argument("--no-write-docs", action="store_true",
                    help="accepted for build_fmu.py's sake: the native build writes no repository documents")
    a = ap.parse_args(argv)
    try:
        fmu = build_native_fmu(a.dest, a.rig, speed=a.speed, dt=a.dt, reduction_f_max=a.reduction, out=a.out)
    except Exception as exc:  # noqa: BLE001 - reported with its type; the exit status says it failed
        print(f"native FMU build failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(f"built {fmu}")
    from fmpy.validation import validate_fmu
    problems = list(validate_fmu(str(fmu)))
    print("validate_fmu: " + ("no problems" if not problems else f"{len(problems)} problem(s)"))
    if not a.no_simulate and not problems:
        problems += _smoke(fmu)
    for p in problems:
        print(f"  - {p}", file=sys.stderr)
    return min(len(problems), 100)


def _smoke(fmu) -> list:
    """50 steps of 1 ms through fmpy (validated): problems found."""
    import fmpy
    import numpy as np
    try:
        res = fmpy.simulate_fmu(str(fmu), stop_time=0.05, output_interval=1e-3, validate=True)
    except Exception as exc:  # noqa: BLE001 - reported as a problem of the build
        return [f"fmpy simulate failed: {type(exc).__name__}: {exc}"]
    names = [n for n in res.dtype.names if n != "time"]
    problems = [] if len(res) == 51 else [f"fmpy simulate returned {len(res)} rows, expected 51"]
    if not all(np.isfinite(res[n]).all() for n in names):
        problems.append("fmpy simulate returned non-finite outputs")
    print(f"fmpy simulate (0-0.05 s, 1 ms): {len(res)} rows, outputs {names}")
    return problems
