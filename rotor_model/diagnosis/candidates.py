"""Candidate model extensions of the diagnosis: for every effect id, where it can sit and which parameters are fitted
(pipeline: effects -> **candidates** -> engine).

A candidate is one effect at one location (node, element, bearing or disk, as named in the rig file), with

* nonlinear parameters (rig vocabulary names ``<key>.<field>``, fitted by nonlinear least squares), and
* linear coefficients: the complex unbalance of each disk and, for the forcing effects (bow, skew, 2X load), the
  complex amplitude of the load, fitted in closed form (variable projection; see ``forward``).

The forms themselves live in each effect's module (``EffectType.candidates``, :mod:`rotor_model.effects`); the
drift subset in :mod:`rotor_model.effects.parameter_drift`. Bounds and starting values are physical: start values
are never the answer of a test set (the test generator draws its truths at random, see ``battery``).

Two effects at once (:func:`pair`): the first candidate as it is, the second's table under :data:`PAIR_KEY` and
its ``diag.<field>`` parameters renamed ``second.<field>`` (parameters of the rig's own components, such as a
bearing's ``kxz``, keep their names); :func:`views` gives back each effect's own fit for its report fields.
"""
from __future__ import annotations

from dataclasses import replace

from ..effects import CANDIDATE_KEY as KEY
from ..effects import Candidate, Param, effect_type
from ..effects.parameter_drift import drift_params

__all__ = ["KEY", "PAIR_KEY", "Candidate", "Param", "candidates", "drift_params", "pair", "pair_name", "views"]

#: key of the second effect's table when two effects are fitted at once ([effects.second] in the extended rig)
PAIR_KEY = "second"


def candidates(rig, effect: str) -> list:
    """Every (location, start) candidate of ``effect`` on ``rig`` (a list; the engine screens them)."""
    kind = effect_type(effect)
    if kind.candidates is None:
        raise ValueError(f"effect: no candidates for {effect!r}")
    return list(kind.candidates(rig))


def pair_name(name: str) -> str:
    """A second effect's name: ``diag`` -> ``second``, ``diag.<x>`` -> ``second.<x>``; others unchanged."""
    if name == KEY:
        return PAIR_KEY
    return PAIR_KEY + name[len(KEY):] if name.startswith(KEY + ".") else name


def _from_pair(name: str) -> str:
    if name == PAIR_KEY:
        return KEY
    return KEY + name[len(PAIR_KEY):] if name.startswith(PAIR_KEY + ".") else name


def pair(first: Candidate, second: Candidate) -> Candidate | None:
    """``first`` and ``second`` fitted at once (one structure, one parameter vector), or None when they cannot
    be: the same effect id, a parameter of the rig that both would fit (two candidates of one bearing's
    cross coupling), or loads fitted as linear coefficients (bow, skew, misalignment) beside a nonlinearity that
    makes the unbalances nonlinear parameters (a cubic bearing): with a local nonlinearity the response is not
    a sum of load responses, and the forward model has no columns for those loads there."""
    if first.effect == second.effect or first.partner is not None or second.partner is not None:
        return None
    if (first.linear_effects or second.linear_effects) and (first.nonlinear_unbalance or second.nonlinear_unbalance):
        return None
    p2 = tuple(replace(p, name=pair_name(p.name)) for p in second.params)
    if {p.name for p in first.params} & {p.name for p in p2}:
        return None
    tables = dict(first.tables)
    if KEY in second.tables:
        tables[PAIR_KEY] = dict(second.tables[KEY])
    return Candidate(first.effect, dict(first.location), tables, first.params + p2,
                     first.linear_effects or second.linear_effects, first.n_linear + second.n_linear,
                     first.nonlinear_unbalance or second.nonlinear_unbalance, partner=second)


def views(fit) -> tuple:
    """The fit of a pair seen as each of its effects: (first, second) fits with that effect's candidate, its own
    ``diag.*`` values and coefficients and the shared rest (drift values, unbalances, chi^2, predictions), so that
    each effect's report fields read as for a single effect. A fit of one effect: ``(fit,)``."""
    c = fit.candidate
    if c is None or c.partner is None:
        return (fit,)
    second = c.partner
    own2 = {pair_name(p.name) for p in second.params}
    first_c = replace(c, tables={k: v for k, v in c.tables.items() if k != PAIR_KEY},
                      params=tuple(p for p in c.params if p.name not in own2), partner=None,
                      n_linear=c.n_linear - second.n_linear)

    def is2(k):
        return k == PAIR_KEY or k.startswith(PAIR_KEY + ".") or k in own2

    def is1(k):
        return k == KEY or k.startswith(KEY + ".") or k in {p.name for p in first_c.params}

    v1 = {k: v for k, v in fit.values.items() if not is2(k)}
    c1 = {k: v for k, v in fit.coefficients.items() if not is2(k)}
    v2 = {_from_pair(k): v for k, v in fit.values.items() if not is1(k)}
    c2 = {_from_pair(k): v for k, v in fit.coefficients.items() if not is1(k)}
    f1 = replace(fit, label=first_c.label, candidate=first_c, values=v1, coefficients=c1, folds=())
    f2 = replace(fit, label=second.label, effect=second.effect, candidate=second, values=v2, coefficients=c2,
                 folds=())
    return f1, f2
