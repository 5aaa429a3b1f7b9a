"""Benchmark of the core stepper: speed against real time, and accuracy at 1 ms against 0.1 ms.

Run: ``OPENBLAS_NUM_THREADS=1 python bench/bench_core.py`` (prints a table; exits 0). Cases on the default rig at
992 rpm, 10 s at 1 ms output:
  * fixed base, unbalance + gravity (the study's Fig. 8 run);
  * the study's Fig. 11 base motion: psi_s = 0.1 sin(Omega t) about z_s plus a 0.01 m base "impact" along x0
    (cosine pulse of 50 ms at t = 2 s; the duration is an assumption, the study gives none).
Speed: wall time of ``simulate`` (setup included) for the reduced model (modes < 1 kHz + static corrections, the
FMU's default) and the full 272-state model; ratio = simulated time / wall time (targets: >= 20; >= 100 for
the moving base, reduced, the FMU's model).
Accuracy: max deviation of the 1 ms run from a full-order 0.1 ms run, relative to each channel's
peak-to-peak, worst channel. The Fig. 11 case's impact pulse has a jump of acceleration (79 m/s^2) at its
edges; the loads integrated as the cubic through four interpolated nodes per step take it (6e-5 at 1 ms), where
the first-order hold the stepper had before read it as a ramp (5.5e-3; physics.md 7.3 item 1).
"""
import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # run from a checkout without installing

from rotor_model import signals
from rotor_model.assembly import build_model
from rotor_model.rig import default_rig
from rotor_model.cosim import CosimRotor
from rotor_model.solvers.frequency import modal
from rotor_model.solvers.time_response import simulate
from rotor_model.units import rpm_to_rad_s


def fig11_base(speed):
    return signals.base_motion(rz=signals.sine(0.1, speed / (2 * np.pi)),
                               x=signals.cosine_pulse(0.01, 2.0, 0.05))


def err(a, ref, every):
    return max(np.max(np.abs(a.channels[k][::every][:ref.channels[k].size] - ref.channels[k]))
               / np.ptp(ref.channels[k]) for k in ref.channels)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--skip-reference", action="store_true", help="skip the 0.1 ms reference runs")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    model = build_model(default_rig())
    W = rpm_to_rad_s(992)
    rows = []
    for name, base in (("fixed base (Fig. 8)", None), ("Fig. 11 base motion", fig11_base(W))):
        ref = None
        if not a.skip_reference:
            t0 = time.perf_counter()
            ref = simulate(model, W, a.t_end, dt=1e-4, base=base, output_every=10, corrections=2)
            t_ref = time.perf_counter() - t0
        for label, red in (("reduced 1 kHz", 1000.0), ("full order", None)):
            t0 = time.perf_counter()
            r = simulate(model, W, a.t_end, dt=1e-3, base=base, reduction=red)
            wall = time.perf_counter() - t0
            e = err(r, ref, 1) if ref is not None else float("nan")
            rows.append((name, label, r.info["n_states"], wall, a.t_end / wall, e))
        if ref is not None:
            rows.append((name, "reference 0.1 ms full", ref.info["n_states"], t_ref, a.t_end / t_ref, 0.0))
    print(f"bench_core, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {load0:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} after the runs, on {os.cpu_count()} CPUs (wall times scale with the load; "
          "the ratios to real time are absolute)")
    print(f"{'case':24s} {'model':24s} {'states':>6s} {'wall [s]':>9s} {'x real time':>11s} {'err vs 0.1 ms':>14s}")
    for row in rows:
        print(f"{row[0]:24s} {row[1]:24s} {row[2]:6d} {row[3]:9.3f} {row[4]:11.1f} {row[5]:14.2e}")
    moving = [row for row in rows if row[0] == "Fig. 11 base motion" and row[1] == "reduced 1 kHz"]
    for row in moving:
        print(f"target: in-process moving-base {a.t_end:g} s at 1 ms >= 100x real time: "
              f"{row[4]:.1f}x, {'met' if row[4] >= 100 else 'NOT met'}")
    print()
    print(f"{'analysis':52s} {'wall [s] (min of 5)':>20s}")
    t_modal = _best(lambda: modal(model, W), 5)
    print(f"{'modal at 992 rpm, all modes (272 states)':52s} {t_modal:20.4f}")
    for label, kern in (("compiled kernel", True), ("numpy path", False)):
        t_step = _best(lambda kern=kern: _cosim_steps(fig11_base(W), kern), 3) / 2000
        print(f"{'CosimRotor.do_step + outputs, 1 ms, Fig. 11 base, ' + label:52s} {t_step * 1e6:17.1f} us")
    return 0


def _best(fn, n):
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _cosim_steps(base, kernel_on, n=2000):
    """n communication steps of 1 ms of the FMU's in-process twin (setup excluded from nothing: it is cached)."""
    rotor = CosimRotor()
    rotor.initialize(0.0, base(0.0))
    rotor.stepper.set_kernel(kernel_on)
    for k in range(n):
        rotor.do_step(k * 1e-3, 1e-3, base(k * 1e-3))
        rotor.outputs()


if __name__ == "__main__":
    raise SystemExit(main())
