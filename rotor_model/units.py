"""Unit conversions at the edges. Everything inside the package is SI; speeds in rpm appear only in fields whose
name says so, and every rpm <-> rad/s conversion goes through the two helpers below."""
import math

RPM = 2.0 * math.pi / 60.0  #: 1 rpm in rad/s


def rpm_to_rad_s(rpm):
    """Rotation speed [rpm] -> [rad/s]; a number gives a float, a numpy array an array."""
    return rpm * RPM if hasattr(rpm, "shape") else float(rpm) * RPM


def rad_s_to_rpm(omega):
    """Rotation speed [rad/s] -> [rpm]; a number gives a float, a numpy array an array."""
    return omega / RPM if hasattr(omega, "shape") else float(omega) / RPM
