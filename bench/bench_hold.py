"""Benchmark of the co-simulation input hold: error against the step, for the study's moving-base cases.

Run: ``OPENBLAS_NUM_THREADS=1 python bench/bench_hold.py [--t-end 0.3]`` (prints a table; exits 0).

Each case runs the FMU's in-process twin (:class:`rotor_model.cosim.CosimRotor`, reduced model, one internal step
per communication step h) with inputs sampled at the communication points, against the library's full-order
0.1 ms run with exact inputs (``simulate``, 2 corrections). Error: max deviation over the run relative to each
sensor channel's peak-to-peak, worst channel. Holds compared:

* ``taylor``: the hold in use (``solvers.hold.hold_weights``): Taylor from the given derivatives, jerk from the
  previous communication point;
* ``taylor, exact 1st step``: the same after a first step with the exact inputs at its end. The first step has no
  previous point (zero jerk); its error excites the lightly damped modes, which then ring for the whole run;
* ``hermite5``: a candidate, the quintic Hermite polynomial through (value, rate, acceleration) now and at the
  previous point, extrapolated over the step. Its inputs are far better on smooth motion, but it overshoots at an
  acceleration jump (the impact pulse's edges), so it is not used.
"""
import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # run from a checkout without installing

from rotor_model import signals  # noqa: E402
from rotor_model.assembly import build_model  # noqa: E402
from rotor_model.cosim import CosimRotor  # noqa: E402
from rotor_model.rig import default_rig  # noqa: E402
from rotor_model.solvers import hold  # noqa: E402
from rotor_model.solvers.time_response import simulate  # noqa: E402
from rotor_model.units import rpm_to_rad_s  # noqa: E402

TAYLOR = hold.hold_weights


def hermite5_weights(hs, n_sub, dt_prev):
    """Quintic Hermite hold (the candidate): weights in the layout of hold.hold_weights."""
    if dt_prev is None:
        return TAYLOR(hs, n_sub, None)
    d = dt_prev
    # P(s) = sum_k c_k s^k, s = tau / d; c as a linear map of z = (p, v, a, p_prev, v_prev, a_prev)
    C = np.zeros((6, 6))
    C[0, 0], C[1, 1], C[2, 2] = 1.0, d, d * d / 2
    A = np.array([[-1.0, 1.0, -1.0], [3.0, -4.0, 5.0], [-6.0, 12.0, -20.0]])   # P, P', P'' at s = -1 for c3..c5
    R = np.zeros((3, 6))
    R[0, 3], R[1, 4], R[2, 5] = 1.0, d, d * d
    R[0] -= C[0] - C[1] + C[2]
    R[1] -= C[1] - 2 * C[2]
    R[2] -= 2 * C[2]
    C[3:] = np.linalg.solve(A, R)
    k = np.arange(6)
    W = np.zeros((n_sub, 3, 6))
    for j in range(n_sub):
        s = (j + 1) * hs / d
        W[j, 0] = s ** k @ C
        W[j, 1] = (k[1:] * s ** (k[1:] - 1)) @ C[1:] / d
        W[j, 2] = (k[2:] * (k[2:] - 1) * s ** (k[2:] - 2)) @ C[2:] / (d * d)
    W.setflags(write=False)
    return W


def sine(axis, amp, f_hz):
    w = 2 * math.pi * f_hz

    def u(t):
        x = np.zeros(18)
        x[axis:axis + 3] = amp * math.sin(w * t), amp * w * math.cos(w * t), -amp * w * w * math.sin(w * t)
        return x
    return u


def cases():
    yaw, pitch, roll = sine(15, 0.1, 16.53), sine(9, 0.05, 10.0), sine(12, 0.05, 2.0)
    return {"pitch 0.05 rad, 10 Hz": pitch, "yaw 0.1 rad, 16.53 Hz (Fig. 11)": yaw, "roll 0.05 rad, 2 Hz": roll,
            "yaw + pitch + roll": lambda t: yaw(t) + pitch(t) + roll(t),
            "Fig. 11: yaw + x impact pulse": signals.base_motion(rz=signals.sine(0.1, 16.53),
                                                                 x=signals.cosine_pulse(0.01, 0.1, 0.05))}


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
    ap.add_argument("--t-end", type=float, default=0.3)
    a = ap.parse_args(argv)
    model = build_model(default_rig())
    W = rpm_to_rad_s(992)
    names = [n for n, _ in model.sensors]
    steps = (1e-3, 5e-4, 2e-4)
    holds = (("taylor", TAYLOR, False), ("taylor, exact 1st step", TAYLOR, True), ("hermite5", hermite5_weights, False))
    print(f"{'case':34s} {'hold':24s} " + " ".join(f"{'h = %g ms' % (h * 1e3):>12s}" for h in steps))
    for name, f in cases().items():
        ref = simulate(model, W, a.t_end, dt=1e-4, base=f, corrections=2)
        for label, weights, exact_first in holds:
            errs = []
            for h in steps:
                hold.hold_weights = weights
                try:
                    Y = run_cosim(f, h, a.t_end, exact_first)
                finally:
                    hold.hold_weights = TAYLOR
                every = int(round(h / 1e-4))
                errs.append(max(np.max(np.abs(Y[:, i] - ref.channels[c][every::every][:Y.shape[0]]))
                                / np.ptp(ref.channels[c]) for i, c in enumerate(names)))
            print(f"{name:34s} {label:24s} " + " ".join(f"{e:12.2e}" for e in errs), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
