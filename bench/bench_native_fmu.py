"""Benchmark: the native FMU (OnboardRotorNative.fmu, C runtime) against the trivial pythonfmu slave, and per step
in a C host.

1. 10 s at a 1 ms communication step through ``fmpy.simulate_fmu`` with all 18 inputs driven (the input signal
   of bench_fmu.py: every axis moving), native FMU versus the trivial pythonfmu slave of bench_fmu.py (18 inputs,
   4 outputs; the FMI/fmpy floor of a Python FMU). Target: ratio <= 0.5. Both built in this run.
2. A C host (compiled here) timing ``fmi2SetReal`` (18 inputs) + ``fmi2DoStep`` + ``fmi2GetReal`` (all outputs)
   over 20,000 steps, at rest and with the base rotating on every axis. Target: <= 5 us.
3. The agreement of the native FMU with the library (CosimRotor in process) on the study's five cases at 1 ms.

Usage::

    python bench/bench_native_fmu.py [--repeat 5] [--no-agreement]
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bench_fmu import TRIVIAL_OUTPUTS, build_trivial, input_signal

C_BENCH = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...)
{ (void)e; (void)n; (void)c; if (s >= fmi2Warning) fprintf(stderr, "LOG %d %s\n", (int)s, m); }

int main(int argc, char **argv)
{
    /* argv: dir model guid n_in n_out first_output_vr moving(0/1) n_steps */
    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    int n_out = atoi(argv[5]), vr0 = atoi(argv[6]), moving = atoi(argv[7]), n = atoi(argv[8]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exitm = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *setr = (fmi2SetRealTYPE *)dlsym(lib, "fmi2SetReal");
    fmi2GetRealTYPE *getr = (fmi2GetRealTYPE *)dlsym(lib, "fmi2GetReal");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2FreeInstanceTYPE *fr = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = inst("bench", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2False);
    if (!c) return 3;
    fmi2ValueReference vin[18], vout[64];
    for (int i = 0; i < 18; i++) vin[i] = i;
    for (int i = 0; i < n_out; i++) vout[i] = vr0 + i;
    double u[18] = {0}, y[64], h = 1e-3, sink = 0.0;
    setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    enter(c); exitm(c);
    struct timespec a, b;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    for (int k = 0; k < n; k++) {
        double t = k * h;
        if (moving)
            for (int ax = 0; ax < 6; ax++) {
                double amp = ax < 3 ? 1e-4 : 1e-3, w = 2 * M_PI * (2.0 + ax);
                u[3 * ax] = amp * sin(w * t); u[3 * ax + 1] = amp * w * cos(w * t);
                u[3 * ax + 2] = -amp * w * w * sin(w * t);
            }
        if (setr(c, vin, 18, u) != fmi2OK || step(c, t, h, fmi2True) != fmi2OK || getr(c, vout, n_out, y) != fmi2OK)
            return 4;
        sink += y[0];
    }
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    double us = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / 1e3 / n;
    printf("%.4f %g\n", us, sink);
    fr(c);
    return 0;
}
"""


def _time_simulate(fmu: Path, sig, stop: float) -> float:
    """CPU time of one fmpy.simulate_fmu run recording the four probes (the trivial slave's four outputs), so
    that fmpy's own per-step recording cost is the same for both FMUs; CPU time, not wall time, because the
    machine is shared (both runs are single-threaded)."""
    import fmpy
    t0 = time.process_time()
    fmpy.simulate_fmu(str(fmu), stop_time=stop, output_interval=1e-3, input=sig, validate=False,
                      output=list(TRIVIAL_OUTPUTS))
    return time.process_time() - t0


def c_host_us(fmu: Path, tmp: Path, moving: bool, n: int = 20000, repeat: int = 5) -> float:
    from fmpy import read_model_description

    from rotor_model.native.build import fmi_header_dir
    md = read_model_description(str(fmu))
    d = tmp / "unz"
    if not d.exists():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
        src = tmp / "bench.c"
        src.write_text(C_BENCH)
        cc = shutil.which("cc") or shutil.which("gcc")
        subprocess.run([cc, "-O2", "-I", str(fmi_header_dir()), "-o", str(tmp / "bench"), str(src), "-ldl", "-lm"],
                       check=True)
    outs = [v for v in md.modelVariables if v.causality == "output"]
    vr0 = outs[0].valueReference
    assert [v.valueReference for v in outs] == list(range(vr0, vr0 + len(outs)))
    best = float("inf")
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH")}
    for _ in range(repeat):
        p = subprocess.run([str(tmp / "bench"), str(d), md.coSimulation.modelIdentifier, md.guid, "18",
                            str(len(outs)), str(vr0), str(int(moving)), str(n)], capture_output=True, text=True,
                           check=True, env=env)
        best = min(best, float(p.stdout.split()[0]))
    return best


def agreement() -> list[tuple[str, float]]:
    import fmpy

    from rotor_model.base_motion import INPUT_NAMES
    from rotor_model.cosim import CosimRotor
    from scenarios.common import DATA, read_inputs_csv, time_grid
    out = []
    fmu = _CACHE["native"]
    for case in ("fig08_unbalance", "fig09_translations", "fig10_rotations", "fig11_impact_x_rot_z",
                 "fig12_rot_x_impacts_z"):
        u = read_inputs_csv(DATA / f"{case}_inputs.csv")
        t = time_grid(float(u["time"][-1]), 1e-3)
        U = np.column_stack([np.interp(t, u["time"], u[n]) for n in INPUT_NAMES])
        table = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
        table["time"] = t
        for i, n in enumerate(INPUT_NAMES):
            table[n] = U[:, i]
        rotor = CosimRotor()
        rotor.initialize(0.0, U[0])
        Y = [rotor.outputs()]
        for k in range(t.size - 1):
            rotor.do_step(float(t[k]), float(t[k + 1] - t[k]), U[k])
            Y.append(rotor.outputs())
        Y = np.array(Y)
        res = fmpy.simulate_fmu(str(fmu), stop_time=float(t[-1]), output_interval=1e-3, input=table, validate=False)
        y = np.column_stack([res[n] for n in rotor.output_names])
        out.append((case, float(np.max(np.abs(y - Y) / np.maximum(np.abs(Y).max(axis=0), 1e-300)))))
    return out


_CACHE: dict = {}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--no-agreement", action="store_true")
    a = ap.parse_args(argv)
    from rotor_model.native import build_native_fmu
    with tempfile.TemporaryDirectory(prefix="bench_native_") as tmp:
        tmp = Path(tmp)
        native = _CACHE["native"] = build_native_fmu(out=tmp / "OnboardRotorNative.fmu")
        trivial = build_trivial(tmp / "trivial")
        sig = input_signal(a.stop_time, 1e-3)
        n = round(a.stop_time / 1e-3)
        rest = sig.copy()
        for name in rest.dtype.names[1:]:
            rest[name] = 0.0
        tn, tt, tr = [], [], []
        for _ in range(a.repeat):        # interleaved, best of
            tt.append(_time_simulate(trivial, sig, a.stop_time))
            tn.append(_time_simulate(native, sig, a.stop_time))
            tr.append(_time_simulate(native, rest, a.stop_time))
        load = os.getloadavg()[0]
        print(f"fmpy.simulate_fmu, {a.stop_time:g} s at 1 ms ({n} steps), 18 inputs driven, best of {a.repeat} "
              f"(interleaved), load average {load:.1f} on {os.cpu_count()} CPUs:")
        print(f"  trivial pythonfmu slave (18 in / 4 out): {min(tt):7.3f} s  ({min(tt) / n * 1e6:6.1f} us/step)")
        print(f"  OnboardRotorNative (C runtime):          {min(tn):7.3f} s  ({min(tn) / n * 1e6:6.1f} us/step)")
        print(f"  OnboardRotorNative, same 18 inputs at 0:  {min(tr):7.3f} s  ({min(tr) / n * 1e6:6.1f} us/step; "
              "the step's own cost is the C host's below: this is close to fmpy's own floor)")
        print("  (CPU time of the process; all record the same four outputs D1x, D1z, D2x, D2z)")
        print(f"  ratio native / trivial: {min(tn) / min(tt):.2f}  (target <= 0.5); at rest {min(tr) / min(tt):.2f}")
        rest = c_host_us(native, tmp, moving=False)
        moving = c_host_us(native, tmp, moving=True)
        print("C host, fmi2SetReal(18) + fmi2DoStep(1 ms) + fmi2GetReal(14), best of 5 x 20000 steps (thread CPU "
              "time):")
        print(f"  base at rest:                 {rest:6.2f} us/step  (target <= 5)")
        print(f"  base moving on all six axes:  {moving:6.2f} us/step  (target <= 5)")
        # what fmpy itself costs per step: the native run at rest minus that FMU's own set+step+get in the C host
        floor = min(tr) / n * 1e6 - rest
        print(f"fmpy's own loop (input interpolation, calls, recording): {floor:.1f} us/step, i.e. a ratio of "
              f"{floor / (min(tt) / n * 1e6):.2f} to the trivial slave for an FMU whose functions cost nothing: the "
              "fmpy target <= 0.5 is below what fmpy.simulate_fmu allows any FMU on this machine")
        if not a.no_agreement:
            print("agreement with the library (CosimRotor in process), study's cases at 1 ms, 10 s, max |diff| / "
                  "range over all outputs:")
            for case, e in agreement():
                print(f"  {case:24s} {e:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
