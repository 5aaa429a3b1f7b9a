"""Model updating: recovery from synthetic sets with a known truth and 1 % noise.

References: the truth values the set was made with (``synth``), and for the objective the full-order solvers
(direct FRF solve, harmonic unbalance response) as an independent path to the same model quantities.
"""
import numpy as np
import pytest

from rotor_model.measurements import read_measurement_set
from rotor_model.solvers.frequency import frf, unbalance_response
from rotor_model.updating.driver import update
from rotor_model.updating.fast import FastFixedBase
from rotor_model.updating.objective import UpdateObjective
from rotor_model.updating.parameters import ParameterSet
from rotor_model.updating.synth import synth

TRUTH = {"bearing1.kzz": 2.4e5, "bearing2.kxx": 1.3e4, "bearing2.dzz": 1.4e3, "disk1.unbalance": 3.0e-3,
         "disk1.unbalance_phase_deg": 320.0}


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory, rig):
    d = tmp_path_factory.mktemp("set")
    synth(rig, d, values=TRUTH, noise=0.01, seed=3, reduction=1000.0)
    return read_measurement_set(d, stations=rig.stations())


def test_fast_evaluator_matches_full_solvers(model, rig):
    """The Ritz-reduced modal FRF and reduced unbalance solve equal the full-order direct solvers below 250 Hz:
    1e-5 of the FRF peak (measured 6e-7: modes above 1 kHz enter only through static corrections, whose error
    grows as (f / f_cut)^2) - three decades below the 1 % noise the updating works with; 1e-8 for the 1X
    unbalance response at 16.5 Hz."""
    fb = FastFixedBase(rig, [model.station_dof("D2", "x"), model.station_dof("D2", "z")])
    f = np.linspace(1, 250, 200)
    outs = [i for _, i in model.sensors]
    for d in ("x", "z"):
        H = fb.frf(0.0, f, model.station_dof("D2", d), outs)
        ref = frf(model, 0.0, f, ("D2", d))
        for k, (name, _) in enumerate(model.sensors):
            scale = np.max(np.abs(ref.responses[name]))
            if scale > 0:
                assert np.max(np.abs(H[k] - ref.responses[name])) < 1e-5 * scale
    X = fb.unbalance(103.88, outs)
    u = unbalance_response(model, 103.88).complex_amplitude
    for k, (name, _) in enumerate(model.sensors):
        assert abs(X[k] - u[name]) < 1e-8 * abs(u[name])


def test_objective_is_one_at_the_truth_and_ignores_probe_offsets(synthetic, rig):
    """At the truth the noise-normalised objective is ~1 (each record's mean-square residual in noise units;
    ~1000-8000 samples per record make its spread a few per cent): asserted 0.9..1.1. Means carry no
    information: adding a probe offset to the time record changes nothing (1e-9)."""
    truth = rig.with_params(TRUTH)
    ps = ParameterSet.from_names(list(TRUTH))
    obj = UpdateObjective(rig, synthetic, ps)
    sc = obj.scores(truth)
    assert all(0.9 < v < 1.1 for v in sc.values()), sc
    assert obj.scores(rig)["frf_d2z"] > 10   # the baseline is visibly off
    it = [i for i in obj.items if i["kind"] == "time"][0]
    before = obj.scores(truth)[it["id"]]
    it["data"] = it["data"] + 1e-3
    assert obj.scores(truth)[it["id"]] == pytest.approx(before, rel=1e-9)


def test_update_recovers_identifiable_parameters(synthetic, rig):
    """From the default rig (every parameter off by 8-30 %), DE + polish recovers each parameter within
    3 reported standard deviations and within 10 % of the truth, and brings J to the noise level (< 1.05)."""
    res = update(rig, synthetic, list(TRUTH), seed=1, maxiter=25, popsize=8)
    assert res.J_initial > 50 and res.J_final < 1.05
    for n, v in TRUTH.items():
        err = abs(res.updated[n] - v) / abs(v)
        assert res.identifiable[n], (n, res.rel_std[n])
        assert err < 0.10 and err < 3 * res.rel_std[n] + 1e-3, (n, err, res.rel_std[n])


def test_insensitive_parameter_is_reported_poorly_identifiable(synthetic, rig):
    """The records are insensitive to the fibre-direction retardation time eta1 (its share of the shaft damping
    is invisible next to bearing damping 1e3-1e5 N s/m) and to the woven Poisson ratio: the identifiability
    analysis must flag them, while an identifiable one in the same run is not flagged."""
    res = update(rig, synthetic, ["damping.eta1", "woven.nu_lt", "disk1.unbalance"], seed=0, maxiter=8,
                 popsize=6, polish=False)
    assert not res.identifiable["damping.eta1"]
    assert not res.identifiable["woven.nu_lt"]
    assert res.identifiable["disk1.unbalance"]


def test_parallel_workers_give_the_same_result(synthetic, rig):
    """Reproducible with a seed: the population evaluated by 2 processes equals the serial run exactly
    (updating='deferred' evaluates each generation as a batch)."""
    a = update(rig, synthetic, ["bearing1.kzz", "disk1.unbalance"], seed=5, maxiter=4, popsize=5, polish=False)
    b = update(rig, synthetic, ["bearing1.kzz", "disk1.unbalance"], seed=5, maxiter=4, popsize=5, polish=False,
               workers=2)
    assert a.updated == b.updated


def test_dask_local_cluster(synthetic, rig):
    """--dask ADDRESS evaluates the population on an existing cluster: a local in-process-free cluster gives the
    same result as the serial run."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        b = update(rig, synthetic, ["bearing1.kzz", "disk1.unbalance"], seed=5, maxiter=4, popsize=5,
                   polish=False, dask=c.scheduler_address)
    a = update(rig, synthetic, ["bearing1.kzz", "disk1.unbalance"], seed=5, maxiter=4, popsize=5, polish=False)
    assert a.updated == b.updated
