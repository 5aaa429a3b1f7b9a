"""Fig. 9 of the study: two simultaneous base translations along x0 and z0, up to 0.5 m, at 992 rpm.

Usage: ``python scenarios/fig09_translations.py [--stop-time T] [--out DIR] [--fmu PATH]``.
The study shows the base motion (its Fig. 9c) but gives neither its time history nor the ramp durations; the
signals below are our choice (raised-cosine ramps: value and velocity continuous, acceleration bounded).
"""
from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script (python scenarios/<name>.py): import the package beside it
    sys.path.append(str(Path(__file__).resolve().parents[1]))
from scenarios import common  # noqa: E402
from rotor_model.signals import smooth_step, total  # noqa: E402

AMPLITUDE = 0.5  #: [m] the study's maximum base displacement
RAMP = 1.0       #: [s] duration of each raised-cosine ramp (our choice)


def scenario(amplitude: float = AMPLITUDE, ramp: float = RAMP) -> common.Scenario:
    x = total(smooth_step(amplitude, 0.2, ramp), smooth_step(-amplitude, 5.0, ramp))
    z = total(smooth_step(amplitude, 0.5, ramp), smooth_step(-amplitude, 6.5, ramp))
    acc = amplitude * (3.141592653589793 / ramp) ** 2 / 2
    return common.Scenario(
        name="fig09_translations", figure="Fig. 9",
        title=f"base translations along x0 and z0 up to {amplitude:g} m, {common.SPEED_RPM:g} rpm",
        axes={"x": x, "z": z},
        assumptions=(
            f"x0(t): raised-cosine ramp 0 -> {amplitude:g} m on [0.2, {0.2 + ramp:g}] s, held, back to 0 on "
            f"[5, {5 + ramp:g}] s",
            f"z0(t): raised-cosine ramp 0 -> {amplitude:g} m on [0.5, {0.5 + ramp:g}] s, held, back to 0 on "
            f"[6.5, {6.5 + ramp:g}] s",
            f"ramp duration {ramp:g} s (not given by the study); peak base acceleration {acc:.3g} m/s2; the "
            "acceleration jumps at the ends of each ramp (value and velocity are continuous)",
            "the base does not rotate; gravity stays vertical in the base frame",
            "unbalance of Table 3 acts throughout (the study's rotor runs at 992 rpm with its unbalance)"))


def main(argv=None):
    return common.cli(scenario, __doc__, argv)


if __name__ == "__main__":
    main()
