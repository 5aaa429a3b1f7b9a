"""The admission's practical test (``selection.worth_naming``) beside the likelihood-ratio test.

Reference: the rule's closed form (docs/diagnosis.md, step 9): a reference whose mean held-out J is at most
``J_CLEAN_MAX`` is extended only by a model that removes at least ``SHARE_OF_EXCESS`` of its excess over the noise
(held-out score minus one per record). The numbers of the first case are those of the ROSS battery's clean set
ross_029 (ROSS 3.1 records, another code): baseline held-out score 2.844 on 2 records, drift fit 2.582. The
comparisons are exact (the rule is arithmetic on the given scores), so the tolerances are those of the floats.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from rotor_model.diagnosis.selection import (J_CLEAN_MAX, SHARE_OF_EXCESS, accepted, alike, alike_threshold,
                                             choose_place, excess_over_noise, removed_share, worth_naming)


def test_the_share_of_the_excess_in_closed_form():
    assert excess_over_noise(2.844, 2) == pytest.approx(0.844, abs=1e-12)
    assert excess_over_noise(1.7, 2) == 0.0
    assert removed_share(2.844, 2.582, 2) == pytest.approx(0.262 / 0.844, abs=1e-12)
    assert removed_share(1.9, 1.5, 2) is None           # a reference at or below the noise has no excess


@pytest.mark.parametrize("ref, ext, n, expected", [
    (2.844, 2.582, 2, False),     # ross_029 (clean): drift removes 31 % of a within-band baseline's excess
    (2.844, 2.30, 2, True),       # 64 % of it: named
    (3.0, 3.0 - SHARE_OF_EXCESS, 2, True),   # excess 1, exactly the share asked (binary fractions: exact)
    (6.0, 5.9, 2, True),          # the reference is above the clean band (mean 3): any better model may extend it
    (1.8, 1.75, 2, True),         # no excess over the noise: the likelihood-ratio test alone decides
])
def test_worth_naming(ref, ext, n, expected):
    assert J_CLEAN_MAX == 2.0
    assert worth_naming(ref, ext, n) is expected


# ---- accepted() on fits whose numbers are given (no forward model) --------------------------------------------
@dataclass
class _Fit:
    chi2_train: float                  # chi^2 on the single fold's training records
    cv: dict                           # held-out record -> chi^2 (each predicted by the fold that left it out)
    n_params: int
    folds: tuple = field(default=())

    def total(self, ids):
        return self.chi2_train


@dataclass
class _Problem:
    held: tuple = ("frf_a", "run_b")
    train: tuple = ("frf_c",)
    n_data: dict = field(default_factory=lambda: {"frf_a": 1000, "run_b": 24, "frf_c": 1000})

    @property
    def folds(self):
        return ((self.train, ()),)


def _fit(train, held_means, n_params):
    P = _Problem()
    cv = {k: m * P.n_data[k] for k, m in zip(P.held, held_means)}
    f = _Fit(train, cv, n_params)
    f.folds = (f,)
    return f


def test_accepted_applies_the_practical_test_after_the_likelihood_ratio():
    P = _Problem()
    base = _fit(1500.0, (1.60, 1.244), 4)           # held-out score 2.844: within the clean band
    # drift: significant on the training records (chi^2 drop 300 against ~33 for 8 parameters), held-out 2.582
    weak = _fit(1200.0, (1.45, 1.132), 12)
    assert set(accepted(P, base, weak, {})) == {"none"}
    strong = _fit(1200.0, (1.10, 1.10), 12)         # removes 76 % of the excess
    assert set(accepted(P, base, strong, {})) == {"none", "parameter_drift"}
    # an effect is held to the better of its two references; the likelihood-ratio test still gates first
    eff_weak = _fit(1100.0, (1.06, 1.06), 14)       # 2.12 against the drift's 2.20: 40 % of its 0.20
    eff_ok = _fit(1100.0, (1.0, 1.05), 14)          # 2.05: 75 %
    eff_not_significant = _fit(1199.0, (1.0, 1.0), 14)
    acc = accepted(P, base, strong, {"a": eff_weak, "b": eff_ok, "c": eff_not_significant})
    assert set(acc) == {"none", "parameter_drift", "b"}
    # a reference above the band: a better, significant model is admitted whatever share it removes
    bad = _fit(1500.0, (3.0, 3.0), 4)
    assert set(accepted(P, bad, _fit(1200.0, (2.9, 2.9), 12), {})) == {"none", "parameter_drift"}


def test_places_that_fit_alike_are_the_likelihood_ratio_set():
    """``alike``: the candidates within the 95 % quantile of chi^2 with one degree of freedom of the best one.
    Reference: the quantile's closed form, 1.959964^2 = 3.841459 (the square of the normal 97.5 % point), and
    the definition, on made-up chi^2 values shaped like a misalignment screening along the shaft (two places far
    apart fit alike, a third does not; 1-3 sits 3.86 above the best, just outside)."""
    assert alike_threshold() == pytest.approx(1.959963984540054 ** 2, rel=1e-12)
    got = alike({"19-21": 52967.2, "19-20": 52970.1, "1-2": 52970.8, "14-15": 53014.0, "1-3": 52971.06})
    assert [k for k, _ in got] == ["19-21", "19-20", "1-2"]
    assert got[0][1] == 0.0 and got[2][1] == pytest.approx(3.6, abs=1e-9)
    assert alike({}) == [] and alike({"only": 5.0}) == [("only", 0.0)]


def test_the_place_named_is_the_lowest_rank_that_fits_alike():
    """``choose_place``: among the candidates that fit alike (within 3.84 of the best chi^2, the test above), the
    lowest rank, the lower chi^2 among equal ranks; a candidate outside that set is never named whatever its rank.
    Reference: the definition (docs/diagnosis.md, step 4), on made-up chi^2 values shaped like rf_022's
    misalignment screening (bearing B1 0.31 below the coupling)."""
    chi2 = {"B1 3-4": 4000.0, "C1 1-3": 4000.32, "C1 1-2": 4000.31, "B2 28-29": 4003.9}
    rank = {"B1 3-4": 1, "C1 1-2": 0, "C1 1-3": 0, "B2 28-29": 1}
    assert choose_place(chi2, rank) == "C1 1-2"
    assert choose_place(chi2, {}) == "B1 3-4"             # every rank equal: the best chi^2
    far = {"B1 3-4": 4000.0, "C1 1-2": 4003.9}
    assert choose_place(far, {"B1 3-4": 1, "C1 1-2": 0}) == "B1 3-4"     # 3.9 > 3.84: not alike
    assert choose_place({"only": 1.0}, {"only": 5}) == "only"
