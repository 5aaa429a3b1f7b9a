"""Fig. 12 of the study: a rotation Lambda sin(2 pi N t / 60) about x_s with impacts of 0.01 m to 0.1 m along z0.

Usage: ``python scenarios/fig12_rot_x_impacts_z.py [--stop-time T] [--out DIR] [--fmu PATH]``.
Eq. (10) is garbled; physics.md 6.3 reconstructs it as theta_s(t) = Lambda sin(2 pi N t / 60), Lambda = 0.1 rad,
N = 992 rpm. The impacts are smooth 1 - cos pulses of base displacement along z0 whose amplitudes grow from
0.01 m to 0.1 m (the study: "impacts of 0.01 m to 0.1 m amplitude"); durations and instants are our choice.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script (python scenarios/<name>.py): import the package beside it
    sys.path.append(str(Path(__file__).resolve().parents[1]))
from scenarios import common  # noqa: E402
from rotor_model.signals import cosine_pulse, sine, total  # noqa: E402

IMPACTS = tuple(float(a) for a in np.linspace(0.01, 0.1, 5))  #: [m] amplitudes, 0.01 .. 0.1 m
IMPACT_TIMES = (0.5, 2.5, 4.5, 6.5, 8.5)                       #: [s] pulse starts (our choice)
IMPACT_DURATION = 0.05                                         #: [s] pulse duration (our choice)


def scenario(impacts=IMPACTS, times=IMPACT_TIMES, duration: float = IMPACT_DURATION, lam: float = common.LAMBDA,
             frequency_hz: float = common.SPIN_HZ) -> common.Scenario:
    z = total(*(cosine_pulse(a, t0, duration) for a, t0 in zip(impacts, times)))
    acc = max(impacts) * (2 * np.pi / duration) ** 2 / 2
    return common.Scenario(
        name="fig12_rot_x_impacts_z", figure="Fig. 12",
        title=f"{lam:g} sin(2 pi {frequency_hz:.4g} t) rad about x_s + impacts of {min(impacts):g}-{max(impacts):g} m "
              "along z0",
        axes={"z": z, "rx": sine(lam, frequency_hz)},
        assumptions=(
            f"theta_s(t) (about x_s) = {lam:g} sin(2 pi N t / 60) rad, N = {common.SPEED_RPM:g} rpm "
            f"({frequency_hz:.4f} Hz), from t = 0 (Eq. 10 as reconstructed in physics.md 6.3)",
            "impacts: z0(t) = sum of 1 - cos pulses a_i (1 - cos(2 pi (t - t_i)/tau))/2, a_i = "
            f"{', '.join(f'{a:g}' for a in impacts)} m, tau = {duration * 1e3:g} ms, t_i = "
            f"{', '.join(f'{t:g}' for t in times)} s (durations, instants and the growth of the amplitudes are "
            f"our choice); peak base acceleration {acc:.4g} m/s2",
            "rotation centre O_s at the drive end of the shaft (node 1; assumed, docs/rig_assumptions.md)",
            "the run starts from the static equilibrium under the inputs at t = 0, so a start transient is part of "
            "the response",
            "unbalance of Table 3 acts throughout"))


def main(argv=None):
    return common.cli(scenario, __doc__, argv)


if __name__ == "__main__":
    main()
