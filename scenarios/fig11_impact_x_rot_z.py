"""Fig. 11 of the study: impacts of 0.01 m along x0 with a rotation Lambda sin(2 pi N t / 60) about z_s.

Usage: ``python scenarios/fig11_impact_x_rot_z.py [--stop-time T] [--out DIR] [--fmu PATH]``.
Eq. (9) of the study is garbled; physics.md 6.3 reconstructs it as psi_s(t) = Lambda sin(2 pi N t / 60), Lambda =
0.1 rad, N = 992 rpm (the base oscillates at the spin frequency). An "impact" of base displacement is a smooth
1 - cos pulse of finite duration (its acceleration must exist); the study gives neither its duration nor its
instants.
"""
from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script (python scenarios/<name>.py): import the package beside it
    sys.path.append(str(Path(__file__).resolve().parents[1]))
from scenarios import common  # noqa: E402
from rotor_model.signals import cosine_pulse, sine, total  # noqa: E402

IMPACT = 0.01                  #: [m] the study's impact amplitude
IMPACT_TIMES = (0.5, 3.5, 6.5)  #: [s] pulse starts (our choice)
IMPACT_DURATION = 0.05         #: [s] pulse duration (our choice)


def scenario(impact: float = IMPACT, times=IMPACT_TIMES, duration: float = IMPACT_DURATION,
             lam: float = common.LAMBDA, frequency_hz: float = common.SPIN_HZ) -> common.Scenario:
    x = total(*(cosine_pulse(impact, t0, duration) for t0 in times))
    acc = impact * (2 * 3.141592653589793 / duration) ** 2 / 2
    return common.Scenario(
        name="fig11_impact_x_rot_z", figure="Fig. 11",
        title=f"impacts of {impact:g} m along x0 + {lam:g} sin(2 pi {frequency_hz:.4g} t) rad about z_s",
        axes={"x": x, "rz": sine(lam, frequency_hz)},
        assumptions=(
            f"psi_s(t) (about z_s) = {lam:g} sin(2 pi N t / 60) rad, N = {common.SPEED_RPM:g} rpm "
            f"({frequency_hz:.4f} Hz), from t = 0 (Eq. 9 as reconstructed in physics.md 6.3); peak angular "
            f"acceleration {lam * (2 * 3.141592653589793 * frequency_hz) ** 2:.4g} rad/s2",
            f"impacts: x0(t) = sum of 1 - cos pulses a (1 - cos(2 pi (t - t_i)/tau))/2, a = {impact:g} m, "
            f"tau = {duration * 1e3:g} ms, starting at t_i = {', '.join(f'{t:g}' for t in times)} s "
            f"(duration and instants not given by the study); peak base acceleration {acc:.4g} m/s2",
            "rotation centre O_s at the drive end of the shaft (node 1; assumed, docs/rig_assumptions.md)",
            "the run starts from the static equilibrium under the inputs at t = 0 (psi_s = 0 but its rate is "
            "Lambda * 2 pi N/60), so a start transient is part of the response",
            "unbalance of Table 3 acts throughout"))


def main(argv=None):
    return common.cli(scenario, __doc__, argv)


if __name__ == "__main__":
    main()
