"""Benchmark: wall time of each study scenario (10 s at 1 ms) through fmpy, and of the whole main command.

For every base-excitation case (Figs. 9-12) and the fixed-base run (Fig. 8) it times ``fmpy.simulate_fmu`` on the
FMU (best of ``--repeat``) and, for comparison, the in-process stepper (:func:`scenarios.common.run_library`,
same inputs and communication points), and prints the real-time factor (simulated s per wall s) and the ratio
FMU / in-process (the FMI + fmpy overhead). With ``--main`` it also times ``onboard-rotor main`` (every analysis
and every scenario, through the same FMU, ``--stop-time`` long) in a subprocess, as the README runs it; the main job
does not build the FMU, so that time excludes the build (``--build`` builds ``dist/OnboardRotor.fmu`` first).

Usage::

    python bench/bench_scenarios.py [--fmu PATH | --build] [--repeat 2] [--stop-time 10] [--main]

The machine may be shared: timings fluctuate; the best of the repeats is reported.
"""
from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.append(str(REPO / "scenarios"))
sys.path.append(str(REPO))

import common  # noqa: E402
import fig08_unbalance  # noqa: E402
import run_all  # noqa: E402


def _best(fn, repeat):
    best = float("inf")
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench(fmu, stop_time: float = 10.0, repeat: int = 2, library: bool = True) -> dict:
    rows = {}
    for scn in [fig08_unbalance.scenario()] + [m.scenario() for m in run_all.TIME_CASES]:
        u = common.input_table(scn, stop_time)
        t_fmu = _best(lambda: common.run_fmu(scn, fmu, stop_time, inputs=u), repeat)
        t_lib = _best(lambda: common.run_library(scn, stop_time, inputs=u), repeat) if library else None
        rows[scn.name] = (t_fmu, t_lib)
        lib = f"{t_lib:7.2f} s" if t_lib else "    n/a"
        ratio = f"{t_fmu / t_lib:5.2f}" if t_lib else "  n/a"
        print(f"  {scn.name:24s} FMU {t_fmu:7.2f} s ({stop_time / t_fmu:5.2f} x real time)   in-process {lib}   "
              f"FMU / in-process {ratio}", flush=True)
    return rows


def bench_main(fmu: Path, stop_time: float = 10.0, out=None) -> float:
    """Wall time of ``python -m rotor_model.cli main --out DIR --fmu FMU`` (every analysis + the scenarios through
    the given, already built FMU)."""
    with tempfile.TemporaryDirectory(prefix="bench_main_") as tmp:
        out = out or Path(tmp) / "results"
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "rotor_model.cli", "main", "--out", str(out), "--fmu",
                            str(Path(fmu).resolve()), "--scenario-stop-time", repr(stop_time)], cwd=REPO,
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"onboard-rotor main failed ({p.returncode}):\n{p.stderr[-3000:]}")
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", type=Path, default=common.DEFAULT_FMU)
    ap.add_argument("--build", action="store_true", help="build dist/OnboardRotor.fmu first")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--no-library", action="store_true", help="skip the in-process comparison")
    ap.add_argument("--main", action="store_true", help="also time the whole main command")
    a = ap.parse_args(argv)
    if a.build:
        logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
        fmu = run_all.build_fmu()
    else:
        fmu = a.fmu
    if not Path(fmu).is_file():
        print(f"--fmu: expected a built FMU (run `python build_fmu.py`, or pass --build), got {str(fmu)!r}: "
              "no such file", file=sys.stderr)
        return 2
    print(f"scenarios, {a.stop_time:g} s at 1 ms through fmpy.simulate_fmu ({fmu}), best of {a.repeat}:")
    rows = bench(fmu, a.stop_time, a.repeat, library=not a.no_library)
    print(f"  total of the {len(rows)} FMU runs: {sum(r[0] for r in rows.values()):.1f} s")
    if a.main:
        print(f"onboard-rotor main (every analysis + every scenario, {a.stop_time:g} s, FMU built beforehand): "
              f"{bench_main(fmu, a.stop_time):.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
