"""The co-simulation interface table (pipeline: results -> **FMU**): every variable the FMU exposes, built from the
base-motion inputs, the rig's sensors and components, and the parameter registry.

The table is the single source of the FMU's variables (names, causality, variability, units, ranges): the slave
in ``fmu_src/`` registers exactly these, ``build_fmu.py`` renders its documentation from them, and
:class:`~rotor_model.cosim.CosimRotor` validates parameters against them.
"""
from __future__ import annotations

from dataclasses import dataclass

from . import registry
from .base_motion import INPUT_NAMES, INPUT_UNITS
from .rig import Rig, load_rig
from .units import rpm_to_rad_s


@dataclass(frozen=True)
class Variable:
    name: str
    causality: str      #: 'input' | 'output' | 'parameter'
    variability: str    #: 'continuous' | 'fixed' | 'tunable'
    type: str           #: 'Real' | 'Boolean'
    start: float
    unit: str
    description: str    #: ends with the unit in brackets
    min: float | None = None
    max: float | None = None


def _input_descriptions():
    axis = {"x": "translation of the base origin along X", "y": "translation of the base origin along Y",
            "z": "translation of the base origin along Z (vertical)",
            "rx": "base attitude angle theta_s (about x_s, pitch)", "ry": "base attitude angle phi_s (about y_s, "
            "roll about the shaft axis)", "rz": "base attitude angle psi_s (about the vertical, yaw)"}
    out = []
    for name, unit in zip(INPUT_NAMES, INPUT_UNITS):
        a = name[5:].replace("_ddot", "").replace("_dot", "")
        kind = "second derivative of " if name.endswith("_ddot") else "first derivative of " \
            if name.endswith("_dot") else ""
        out.append((name, unit, f"{kind}{axis[a]} [{unit}]"))
    return out


def _output_variables(rig: Rig):
    v = [Variable(s.name, "output", "continuous", "Real", 0.0, "m",
                  f"displacement of station {s.station} along {s.direction}_s relative to the base (probe) [m]")
         for s in rig.sensors]
    for b in rig.bearings:
        for d in ("x", "z"):
            v.append(Variable(f"{b.station}_F{d}", "output", "continuous", "Real", 0.0, "N",
                              f"force of the rotor on the base at bearing {b.station} along {d}_s [N]"))
    for d in rig.disks:
        for a in ("X", "Y", "Z"):
            v.append(Variable(f"{d.station}_{a}", "output", "continuous", "Real", 0.0, "m",
                              f"absolute position of the centre of disk {d.station} along inertial {a} [m]"))
    return v


def _parameter_variable(p: registry.Parameter) -> Variable:
    lo, hi = p.bounds if p.bounds is not None else (None, None)
    return Variable(p.name, "parameter", p.variability, "Real", p.value, p.unit,
                    f"{p.description} [{p.unit or '-'}]", lo, hi)


#: the spin inputs of a variable-speed FMU, after the 18 base inputs (docs/variable_speed.md)
SPEED_INPUTS = (("rotor_speed_in", "rad/s", "spin speed of the rotor relative to the base, imposed by the drive "
                 "(variable-speed FMU) [rad/s]"),
                ("rotor_accel_in", "rad/s2", "spin acceleration d(rotor_speed_in)/dt (variable-speed FMU) [rad/s2]"))


def interface_table(rig: Rig | None = None, *, variable_speed: bool = False) -> tuple:
    """All FMU variables: 18 inputs (20 with ``variable_speed``: then the spin speed and acceleration), outputs,
    parameters (names, causality, variability, units, ranges).

    The rig parameters exposed are those of the study's Table 3 the rig has (with Table 3's ranges), the effects'
    fields, and the bearings' cross terms (:mod:`rotor_model.registry`)."""
    rig = load_rig(None) if rig is None else rig
    out = [Variable(n, "input", "continuous", "Real", 0.0, u, d) for n, u, d in _input_descriptions()]
    if variable_speed:
        out += [Variable(n, "input", "continuous", "Real", rpm_to_rad_s(rig.speed_rpm) if u == "rad/s" else 0.0,
                         u, d) for n, u, d in SPEED_INPUTS]
    out += _output_variables(rig)
    out.append(Variable("rotor_speed", "parameter", "fixed", "Real", rpm_to_rad_s(rig.speed_rpm), "rad/s",
                        "reference spin speed of the discretisation; choose it inside the run's speed range "
                        "(the speed itself is the input rotor_speed_in) [rad/s]" if variable_speed else
                        "spin speed of the rotor relative to the base, held by the drive [rad/s]", 0.0, 5000.0))
    out.append(Variable("gravity_on", "parameter", "fixed", "Boolean", bool(rig.gravity_enabled), "",
                        "include gravity (re-projected into the moving base frame) [-]"))
    out.append(Variable("dt_internal", "parameter", "fixed", "Real", 1e-3, "s",
                        "largest internal integration step; communication steps are split into equal substeps "
                        "not longer than this [s]", 1e-6, 1e-2))
    out.append(Variable("reduction_f_max", "parameter", "fixed", "Real", 1000.0, "Hz",
                        "modal reduction: keep undamped modes below this frequency plus static corrections; 0 = "
                        "full order [Hz]", 0.0, 1e6))
    names = set(rig.parameter_names())
    out += [_parameter_variable(registry.parameter(rig, n)) for n in registry.TABLE3 if n in names]
    for e in rig.effects:     # model extensions selected in the rig file (rotor_model.effects)
        out += [_parameter_variable(registry.parameter(rig, n)) for n in _names_of(rig, e.key)]
    for b in rig.bearings:
        out += [_parameter_variable(registry.parameter(rig, f"{b.key}.{a}")) for a in ("kxz", "kzx", "dxz", "dzx")]
    return tuple(out)


def _names_of(rig: Rig, head: str) -> tuple:
    """The parameter names of one component (``head``) of ``rig``, in the vocabulary's order."""
    return tuple(n for n in rig.parameter_names() if n.rpartition(".")[0] == head)


def output_names(rig: Rig | None = None) -> tuple:
    """Names of the outputs for ``rig`` (default rig): sensors first (D1x, D1z, D2x, D2z), then the extras."""
    return tuple(v.name for v in interface_table(rig) if v.causality == "output")
