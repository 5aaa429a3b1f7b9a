"""Candidate model extensions of the diagnosis: for every effect id, where it can sit and which parameters are fitted
(pipeline: effects -> **candidates** -> engine).

A candidate is one effect at one location (node, element, bearing or disk, as named in the rig file), with

* nonlinear parameters (rig vocabulary names ``<key>.<field>``, fitted by nonlinear least squares), and
* linear coefficients: the complex unbalance of each disk and, for the forcing effects (bow, skew, 2X load), the
  complex amplitude of the load, fitted in closed form (variable projection; see ``forward``).

The forms themselves live in each effect's module (``EffectType.candidates``, :mod:`rotor_model.effects`); the
drift subset in :mod:`rotor_model.effects.parameter_drift`. Bounds and starting values are physical: start values
are never the answer of a test set (the test generator draws its truths at random, see ``battery``).
"""
from __future__ import annotations

from ..effects import CANDIDATE_KEY as KEY
from ..effects import Candidate, Param, effect_type
from ..effects.parameter_drift import drift_params

__all__ = ["KEY", "Candidate", "Param", "candidates", "drift_params"]


def candidates(rig, effect: str) -> list:
    """Every (location, start) candidate of ``effect`` on ``rig`` (a list; the engine screens them)."""
    kind = effect_type(effect)
    if kind.candidates is None:
        raise ValueError(f"effect: no candidates for {effect!r}")
    return list(kind.candidates(rig))
