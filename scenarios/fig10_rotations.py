"""Fig. 10 of the study: two base rotations, about x_s and about z_s, up to 0.2 rad, at 992 rpm.

Usage: ``python scenarios/fig10_rotations.py [--stop-time T] [--out DIR] [--fmu PATH]``.
The study gives the maximum angle only; the time histories below are our choice (raised-cosine ramps).
Rotation about x_s is the base attitude angle theta_s (pitch), about z_s is psi_s (yaw about the vertical);
the base frame origin O_s is at the drive end of the shaft (docs/rig_assumptions.md), so the overhung disk D2 is
farthest from it.
"""
from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script (python scenarios/<name>.py): import the package beside it
    sys.path.append(str(Path(__file__).resolve().parents[1]))
from scenarios import common  # noqa: E402
from rotor_model.signals import smooth_step, total  # noqa: E402

AMPLITUDE = 0.2  #: [rad] the study's maximum base angle
RAMP = 1.0       #: [s] duration of each raised-cosine ramp (our choice)


def scenario(amplitude: float = AMPLITUDE, ramp: float = RAMP) -> common.Scenario:
    rx = total(smooth_step(amplitude, 0.2, ramp), smooth_step(-amplitude, 5.0, ramp))
    rz = total(smooth_step(amplitude, 0.5, ramp), smooth_step(-amplitude, 6.5, ramp))
    acc = amplitude * (3.141592653589793 / ramp) ** 2 / 2
    return common.Scenario(
        name="fig10_rotations", figure="Fig. 10",
        title=f"base rotations about x_s and z_s up to {amplitude:g} rad, {common.SPEED_RPM:g} rpm",
        axes={"rx": rx, "rz": rz},
        assumptions=(
            f"theta_s(t) (about x_s): raised-cosine ramp 0 -> {amplitude:g} rad on [0.2, {0.2 + ramp:g}] s, held, "
            f"back to 0 on [5, {5 + ramp:g}] s",
            f"psi_s(t) (about z_s, the vertical): raised-cosine ramp 0 -> {amplitude:g} rad on [0.5, {0.5 + ramp:g}]"
            f" s, held, back to 0 on [6.5, {6.5 + ramp:g}] s",
            f"ramp duration {ramp:g} s (not given by the study); peak angular acceleration {acc:.3g} rad/s2",
            "rotation centre O_s at the drive end of the shaft (node 1; assumed, docs/rig_assumptions.md)",
            "gravity is re-projected into the tilted base frame (its axial part has no effect: no axial dof)",
            "unbalance of Table 3 acts throughout"))


def main(argv=None):
    return common.cli(scenario, __doc__, argv)


if __name__ == "__main__":
    main()
