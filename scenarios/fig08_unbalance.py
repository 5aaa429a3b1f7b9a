"""Fig. 8 of the study: unbalance response at 992 rpm at D1 and D2, horizontal (x) and vertical (z).

Usage: ``python scenarios/fig08_unbalance.py [--stop-time T] [--out DIR] [--fmu PATH]``.
Two paths: the steady 1X amplitudes from the frequency-domain solver (library), and time traces from the FMU with
a fixed base (zero inputs), started from the static equilibrium; the 1X amplitude fitted on the second half of
the FMU run is compared with the steady one. The fixed-base run is also the baseline the base-excitation cases
subtract to isolate their base-induced response.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script (python scenarios/<name>.py): import the package beside it
    sys.path.append(str(Path(__file__).resolve().parents[1]))
from scenarios import common  # noqa: E402

NAME = "fig08_unbalance"


def scenario() -> common.Scenario:
    s = common.fixed_base()
    from dataclasses import replace
    return replace(s, name=NAME, title=f"unbalance response at {common.SPEED_RPM:g} rpm, fixed base",
                   assumptions=s.assumptions + (
                       "unbalance of Table 3 (D1 3.44e-3 kg m at 340.51 deg, D2 8.08e-5 kg m at 300.95 deg), phase "
                       "from +z_s toward +x_s (assumed convention, docs/rig_assumptions.md)",
                       "steady 1X amplitude of the FMU run: least-squares fit of c + a cos(W t) + b sin(W t) over the "
                       "second half of the run"))


def steady():
    """UnbalanceResult at the spin speed (frequency-domain solver)."""
    from rotor_model import build_model, default_rig
    from rotor_model.solvers.frequency import unbalance_response
    from rotor_model.units import rpm_to_rad_s

    return unbalance_response(build_model(default_rig()), rpm_to_rad_s(common.SPEED_RPM))


def fit_1x(t, y, speed_rad_s: float):
    """Amplitude [m] and mean of the best fit c + a cos(W t) + b sin(W t)."""
    A = np.column_stack([np.ones_like(t), np.cos(speed_rad_s * t), np.sin(speed_rad_s * t)])
    c, a, b = np.linalg.lstsq(A, y, rcond=None)[0]
    return float(np.hypot(a, b)), float(c)


def run(out=common.DEFAULT_OUT, fmu_path=common.DEFAULT_FMU, stop_time=None, figures: bool = True,
        result=None) -> dict:
    """Steady amplitudes, FMU time traces (or ``result``, a fixed-base FMU run already made), CSVs and figure."""
    import time as _t

    from rotor_model.units import rpm_to_rad_s

    out = Path(out)
    scn = scenario()
    stop_time = scn.stop_time if stop_time is None else float(stop_time)
    u = common.input_table(scn, stop_time)
    files = [common.write_inputs_csv(u, out / f"{NAME}_inputs.csv")]
    t0 = _t.perf_counter()
    res = common.run_fmu(scn, fmu_path, stop_time, inputs=u) if result is None else result[:u.size]
    wall = _t.perf_counter() - t0
    files.append(common.write_results_csv(res, out / f"{NAME}_results.csv"))
    st = steady()
    W = rpm_to_rad_s(common.SPEED_RPM)
    t = res["time"]
    half = t >= t[-1] / 2
    probes = common.key_numbers(res)
    for c in common.PROBES:
        a, m = fit_1x(t[half], res[c][half], W)
        X = st.complex_amplitude[c]
        probes[c].update({"steady_1x_amplitude_m": abs(X), "steady_1x_phase_deg": float(np.degrees(np.angle(X))),
                          "static_sag_m": float(st.static[c]), "fmu_1x_amplitude_m": a, "fmu_mean_m": m,
                          "fmu_over_steady": a / abs(X)})
    if figures:
        from rotor_model.plotting import save, unbalance_time_figure
        tt = np.linspace(t[-1] - 0.25, t[-1], 501) if t[-1] > 0.25 else t
        steady_tr = {c: st.static[c] + np.real(st.complex_amplitude[c] * np.exp(1j * W * tt)) for c in common.PROBES}
        files.append(save(unbalance_time_figure(t, {c: res[c] for c in common.PROBES}, tt, steady_tr,
                                                title=f"Fig. 8 (reconstructed): unbalance response at "
                                                      f"{common.SPEED_RPM:g} rpm, fixed base"),
                          out / f"{NAME}.png"))
    common.log.info(f"    {NAME}: steady 1X and {stop_time:g} s fixed-base FMU traces written")
    return {"name": NAME, "figure": "Fig. 8", "title": scn.title, "path": "library (1X steady) + FMU (time)",
            "stop_time_s": stop_time, "step_s": scn.step, "assumptions": list(scn.assumptions), "probes": probes,
            "wall_time_s": wall if result is None else None, "files": [str(p) for p in files]}


def main(argv=None):
    return common.cli(scenario, __doc__, argv,
                      runner=lambda scn, out, fmu_path, stop_time, figures: run(out, fmu_path, stop_time, figures))


if __name__ == "__main__":
    main()
