"""Benchmark of the time integration at the study's step: error against the step, for the study's moving-base
cases, in the library and on the co-simulation path of both FMUs.

Run: ``OPENBLAS_NUM_THREADS=1 python bench/bench_hold.py [--t-end 0.3]`` (prints a table; exits 0; ~2 min).

Reference: the library's full-order model at 0.1 ms with exact inputs and 2 corrections (``simulate``; itself
within 3.5e-7 of a 25 us run on the Fig. 11 case, tests/test_load_nodes.py). Error: max deviation over the run
relative to each sensor channel's peak-to-peak, worst channel. Rows:

* ``library``: ``simulate`` at step h with the exact inputs (reduced model), the loads integrated as the cubic
  through four nodes per step (physics.md 7.3 item 1);
* ``co-simulation``: the FMU's in-process twin (:class:`rotor_model.cosim.CosimRotor`, one internal step per
  communication step h) with the inputs sampled at the communication points only: each step predicted, then
  integrated again once its end is known (physics.md 7.3 item 7). Both FMUs run this path (the pythonfmu FMU
  calls CosimRotor; the native FMU's C runtime agrees with it to 1e-9, tests/test_native_fmu.py);
* ``co-simulation, exact 1st step``: the same after a first step with the exact inputs at its end. The first
  prediction has no previous point (no jerk estimate); it is the largest error of the smooth cases.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # run from a checkout without installing

from rotor_model import signals  # noqa: E402
from rotor_model.assembly import build_model  # noqa: E402
from rotor_model.cosim import CosimRotor  # noqa: E402
from rotor_model.rig import default_rig  # noqa: E402
from rotor_model.solvers.time_response import simulate  # noqa: E402
from rotor_model.units import rpm_to_rad_s  # noqa: E402


def cases(t_short):
    """(name, inputs, run length): the synthetic cases over t_short, then the study's Figs. 9-12 as the scenarios
    define them, over their first events (ramps from 0.2 s and 0.5 s; yaw from 0 with an impact at 0.5 s)."""
    from scenarios import fig09_translations, fig10_rotations, fig11_impact_x_rot_z, fig12_rot_x_impacts_z
    yaw, pitch, roll = signals.sine(0.1, 16.53), signals.sine(0.05, 10.0), signals.sine(0.05, 2.0)
    out = [("pitch 0.05 rad, 10 Hz", signals.base_motion(ry=pitch), t_short),
           ("yaw 0.1 rad, 16.53 Hz", signals.base_motion(rz=yaw), t_short),
           ("roll 0.05 rad, 2 Hz", signals.base_motion(rx=roll), t_short),
           ("yaw + pitch + roll", signals.base_motion(rz=yaw, ry=pitch, rx=roll), t_short),
           ("yaw + x impact at 0.1 s", signals.base_motion(rz=yaw, x=signals.cosine_pulse(0.01, 0.1, 0.05)),
            t_short)]
    for mod, t_end in ((fig09_translations, 1.6), (fig10_rotations, 1.6), (fig11_impact_x_rot_z, 0.8),
                       (fig12_rot_x_impacts_z, 0.8)):
        scn = mod.scenario()
        out.append((f"{scn.figure} scenario, 0-{t_end:g} s", scn.motion(), t_end))
    return out


def run_cosim(f, h, t_end, exact_first=False):
    rotor = CosimRotor()
    rotor.set_parameter("dt_internal", h)
    rotor.initialize(0.0, f(0.0))
    n = int(round(t_end / h))
    Y = np.empty((n, 4))
    for k in range(n):
        if k == 0 and exact_first:
            rotor.stepper.step(f(h))
            rotor.stepper.hold_memory = (0.0, f(0.0))
            rotor._t = h
        else:
            rotor.do_step(k * h, h, f(k * h))
        Y[k] = rotor.outputs()[:4]
    return Y


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=0.3, help="run length of the synthetic cases [s]")
    a = ap.parse_args(argv)
    model = build_model(default_rig())
    W = rpm_to_rad_s(992)
    names = [n for n, _ in model.sensors]
    steps = (1e-3, 5e-4, 2e-4)
    print("error against a 0.1 ms full-order reference, worst channel / its peak-to-peak over the run")
    print(f"{'case':34s} {'path':30s} " + " ".join(f"{'h = %g ms' % (h * 1e3):>12s}" for h in steps))
    for name, f, t_end in cases(a.t_end):
        ref = simulate(model, W, t_end, dt=1e-4, base=f, corrections=2)
        rows = {"library": [], "co-simulation": [], "co-simulation, exact 1st step": []}
        for h in steps:
            every = int(round(h / 1e-4))
            lib = simulate(model, W, t_end, dt=h, base=f, reduction=1000.0)
            for label, Y in (("library", np.column_stack([lib.channels[c][1:] for c in names])),
                             ("co-simulation", run_cosim(f, h, t_end)),
                             ("co-simulation, exact 1st step", run_cosim(f, h, t_end, True))):
                err = max(np.max(np.abs(Y[:, i] - ref.channels[c][every::every][:Y.shape[0]]))
                          / np.ptp(ref.channels[c]) for i, c in enumerate(names))
                rows[label].append(err)
        for label, errs in rows.items():
            print(f"{name:34s} {label:30s} " + " ".join(f"{e:12.2e}" for e in errs), flush=True)
    print("target (issue): <= 2e-3 at 1 ms for every case, both FMUs and the library")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
