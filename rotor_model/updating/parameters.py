"""Parameter specifications for updating: names of the rig vocabulary, bounds, scaling.

Default bounds and scaling come from the parameter registry (:mod:`rotor_model.registry`): the study's Table 3
limits, searched in log10 space where the registry says so (bearing coefficients, shear moduli, retardation
times, unbalances: the parameters whose Table 3 bounds span two decades or more) and linearly otherwise. Bounds
given explicitly are searched in log10 space when they are positive and span two decades or more. The optimiser
works in the unit cube.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import registry
from ..errors import AnalysisError, RigError
from ..registry import TABLE3  # noqa: F401  (the 22 parameters the study identified, in its order)


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    lo: float
    hi: float
    log: bool

    def __post_init__(self):
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi):
            raise AnalysisError(f"bounds of {self.name}: expected finite lo < hi, got [{self.lo!r}, {self.hi!r}]")
        if self.log and self.lo <= 0:
            raise AnalysisError(f"bounds of {self.name}: log scaling needs lo > 0, got {self.lo!r}")

    def to_unit(self, v: float) -> float:
        if self.log:
            return (math.log10(v) - math.log10(self.lo)) / (math.log10(self.hi) - math.log10(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def from_unit(self, z: float) -> float:
        z = min(max(float(z), 0.0), 1.0)
        if self.log:
            return 10 ** (math.log10(self.lo) + z * (math.log10(self.hi) - math.log10(self.lo)))
        return self.lo + z * (self.hi - self.lo)

    def relative_std(self, z_std: float, value: float) -> float:
        """Relative standard deviation of the value from a std in unit-cube coordinates."""
        if self.log:
            return math.log(10) * (math.log10(self.hi) - math.log10(self.lo)) * z_std
        return (self.hi - self.lo) * z_std / max(abs(value), 1e-300)


def default_spec(name: str, bounds: tuple | None = None, rig=None) -> ParameterSpec:
    """Spec for parameter ``name`` of ``rig`` (default: the packaged rig): the registry's bounds and scaling
    unless ``bounds`` are given; then log scaling when lo > 0 and hi/lo >= 100."""
    if bounds is not None:
        lo, hi = (float(b) for b in bounds)
        return ParameterSpec(name, lo, hi, lo > 0 and hi / lo >= 100)
    if rig is None:
        from ..rig import default_rig
        rig = default_rig()
    try:
        p = registry.parameter(rig, name)
    except RigError:
        p = None
    if p is None or p.bounds is None:
        raise AnalysisError(f"bounds of {name}: expected a parameter with default bounds (Table 3 covers "
                            f"{list(TABLE3)}), got {name!r}; give bounds explicitly")
    lo, hi = (float(b) for b in p.bounds)
    return ParameterSpec(name, lo, hi, p.log)


class ParameterSet:
    """An ordered list of specs with vector <-> dict conversions."""

    def __init__(self, specs):
        self.specs = tuple(specs)
        names = [s.name for s in self.specs]
        if len(set(names)) != len(names):
            raise AnalysisError(f"parameters: duplicate names in {names}")
        self.names = tuple(names)

    @classmethod
    def from_names(cls, names, bounds: dict | None = None, rig=None):
        """Specs of ``names`` on ``rig`` (default: the packaged rig), with ``bounds`` overriding the registry's."""
        bounds = bounds or {}
        return cls([default_spec(n, bounds.get(n), rig) for n in names])

    def values(self, z) -> dict:
        return {s.name: s.from_unit(zi) for s, zi in zip(self.specs, z)}

    def unit(self, values: dict) -> np.ndarray:
        return np.array([s.to_unit(values[s.name]) for s in self.specs])

    def __len__(self):
        return len(self.specs)
