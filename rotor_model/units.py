"""Unit conversions at the edges (style.md habit 5). Everything inside the package is SI."""
import math

RPM = 2.0 * math.pi / 60.0  #: 1 rpm in rad/s


def rpm_to_rad_s(rpm: float) -> float:
    """Rotation speed [rpm] -> [rad/s]."""
    return float(rpm) * RPM


def rad_s_to_rpm(omega: float) -> float:
    """Rotation speed [rad/s] -> [rpm]."""
    return float(omega) / RPM


def rad_s_to_hz(omega: float) -> float:
    """Angular frequency [rad/s] -> [Hz]."""
    return float(omega) / (2.0 * math.pi)


def deg_to_rad(deg: float) -> float:
    """Angle [deg] -> [rad]."""
    return math.radians(float(deg))
