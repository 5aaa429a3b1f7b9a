"""Frozen result objects returned by the analyses (pipeline stage 8: solvers -> **results** -> tools).

They hold arrays and SI floats, know nothing about files or figures (see :mod:`rotor_model.io_results` and
:mod:`rotor_model.plotting`), and offer ``to_dict()`` for JSON output.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .units import rad_s_to_rpm


@dataclass(frozen=True, eq=False)
class StaticResult:
    speed: float                 #: [rad/s]
    displacement: np.ndarray     #: full DOF vector [m, rad]
    at_sensors: dict             #: sensor name -> displacement [m]

    def to_dict(self):
        return {"speed_rad_s": self.speed, "sensors_m": {k: float(v) for k, v in self.at_sensors.items()}}


@dataclass(frozen=True, eq=False)
class ModalResult:
    speed: float                 #: [rad/s]
    eigenvalues: np.ndarray      #: complex, oscillatory modes (Im > 0), sorted by damped frequency [1/s]
    modes: np.ndarray            #: (n_dof, n_modes) complex displacement shapes
    whirl_ratio: np.ndarray      #: +1 circular forward ... -1 circular backward (physics.md 1 sign)
    real_poles: np.ndarray       #: overdamped (real) eigenvalues [1/s], sorted by |lambda|

    @property
    def damped_frequency_hz(self) -> np.ndarray:
        return self.eigenvalues.imag / (2 * np.pi)

    @property
    def natural_frequency_hz(self) -> np.ndarray:
        return np.abs(self.eigenvalues) / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        return -self.eigenvalues.real / np.abs(self.eigenvalues)

    @property
    def whirl(self) -> tuple:
        return tuple("forward" if r > 0.01 else "backward" if r < -0.01 else "planar" for r in self.whirl_ratio)

    def to_dict(self, n=None):
        k = slice(None, n)
        return {"speed_rad_s": self.speed,
                "damped_frequency_hz": self.damped_frequency_hz[k].tolist(),
                "natural_frequency_hz": self.natural_frequency_hz[k].tolist(),
                "damping_ratio": self.damping_ratio[k].tolist(),
                "whirl": list(self.whirl[k]), "whirl_ratio": self.whirl_ratio[k].tolist(),
                "real_poles_1_s": self.real_poles.tolist()}


@dataclass(frozen=True, eq=False)
class CampbellResult:
    speeds: np.ndarray           #: [rad/s]
    frequency_hz: np.ndarray     #: (n_speeds, n_modes) damped frequencies
    damping_ratio: np.ndarray    #: (n_speeds, n_modes)
    whirl_ratio: np.ndarray      #: (n_speeds, n_modes)
    critical_speeds: tuple       #: dicts: speed_rad_s, mode index, frequency_hz, whirl, order

    def to_dict(self):
        return {"speeds_rad_s": self.speeds.tolist(), "frequency_hz": self.frequency_hz.tolist(),
                "damping_ratio": self.damping_ratio.tolist(), "critical_speeds": list(self.critical_speeds)}


@dataclass(frozen=True, eq=False)
class StabilityResult:
    threshold_speed: float       #: lowest speed with a mode of positive real part [rad/s]; inf if none found
    frequency_hz: float          #: damped frequency of the destabilised mode at the threshold
    whirl: str
    searched_up_to: float        #: [rad/s]

    def to_dict(self):
        """JSON-safe: no threshold found up to ``searched_up_to`` gives nulls (JSON has no infinity)."""
        found = bool(np.isfinite(self.threshold_speed))
        return {"threshold_speed_rad_s": self.threshold_speed if found else None,
                "threshold_speed_rpm": rad_s_to_rpm(self.threshold_speed) if found else None,
                "frequency_hz": self.frequency_hz if found else None, "whirl": self.whirl,
                "searched_up_to_rad_s": self.searched_up_to}


@dataclass(frozen=True, eq=False)
class FRFResult:
    speed: float                 #: [rad/s]
    frequency_hz: np.ndarray
    excitation: tuple            #: (station, direction)
    responses: dict              #: channel name -> complex receptance [m/N]

    def to_dict(self):
        return {"speed_rad_s": self.speed, "excitation": list(self.excitation),
                "frequency_hz": self.frequency_hz.tolist(),
                "peaks": {k: _peak(self.frequency_hz, v) for k, v in self.responses.items()}}


def _peak(f, h):
    a = np.abs(h)
    i = int(np.argmax(a))
    return {"frequency_hz": float(f[i]), "amplitude_m_per_N": float(a[i])}


@dataclass(frozen=True, eq=False)
class UnbalanceResult:
    speed: float                 #: [rad/s]
    complex_amplitude: dict      #: channel -> complex X with x(t) = Re(X e^{i speed t}) [m]
    static: dict                 #: channel -> static (gravity) displacement [m]

    @property
    def amplitude(self) -> dict:
        return {k: float(abs(v)) for k, v in self.complex_amplitude.items()}

    @property
    def phase_deg(self) -> dict:
        return {k: float(np.degrees(np.angle(v))) for k, v in self.complex_amplitude.items()}

    def to_dict(self):
        return {"speed_rad_s": self.speed, "amplitude_m": self.amplitude, "phase_deg": self.phase_deg,
                "static_m": {k: float(v) for k, v in self.static.items()}}


@dataclass(frozen=True, eq=False)
class TimeResponse:
    time: np.ndarray             #: [s]
    channels: dict               #: name -> displacement relative to the base [m]
    states: np.ndarray | None    #: optional (n_t, n_dof) displacements
    inputs: np.ndarray | None    #: (n_t, 18) base inputs used
    speed: float
    info: dict

    def to_dict(self):
        out = {"speed_rad_s": self.speed, "t_end_s": float(self.time[-1]), "n_samples": int(self.time.size)}
        out["peak_to_peak_m"] = {k: float(np.ptp(v)) for k, v in self.channels.items()}
        out["max_abs_m"] = {k: float(np.max(np.abs(v))) for k, v in self.channels.items()}
        out.update(self.info)
        return out
