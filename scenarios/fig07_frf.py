"""Fig. 7 of the study: impact FRFs at disk D2 along x and along z, 0-250 Hz (fixed base, library).

Usage: ``python scenarios/fig07_frf.py [--out DIR]``. The study measured with an impact hammer on D2 and the
probes along the same direction; the model gives the receptance [m/N] from a force at D2 x (z) to every probe.
The test speed is not stated; the rotor is taken at rest (0 rpm), as for an impact test on a stopped machine.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script (python scenarios/<name>.py): import the package beside it
    sys.path.append(str(Path(__file__).resolve().parents[1]))
from scenarios import common  # noqa: E402

NAME = "fig07_frf"
F_MAX = 250.0    #: [Hz]
N_FREQ = 1001    #: 0.25 Hz spacing
ASSUMPTIONS = ("rotor at rest (0 rpm): the study does not state the speed of its impact tests",
               f"receptance from a unit force at D2 along x (z) to the probes, 0-{F_MAX:g} Hz, {N_FREQ} frequencies "
               "(0.25 Hz apart); resonance peaks located on that grid",
               "bearing damping and Kelvin-Voigt internal damping of Table 3 as in the rig file")


def compute(speed_rpm: float = 0.0, n: int = N_FREQ, f_max: float = F_MAX):
    """{'x': FRFResult, 'z': FRFResult}, force at D2 along x and z."""
    from rotor_model import build_model, default_rig
    from rotor_model.solvers.frequency import frf
    from rotor_model.units import rpm_to_rad_s

    model = build_model(default_rig())
    f = np.linspace(0.0, f_max, n)
    return {d: frf(model, rpm_to_rad_s(speed_rpm), f, ("D2", d)) for d in ("x", "z")}


def resonances(f, h, n: int = 4):
    """Local maxima of |h| (the n largest, sorted by frequency): [(frequency_hz, |h| m/N)]."""
    a = np.abs(h)
    i = [k for k in range(1, a.size - 1) if a[k] > a[k - 1] and a[k] >= a[k + 1]]
    i = sorted(sorted(i, key=lambda k: -a[k])[:n])
    return [(float(f[k]), float(a[k])) for k in i]


def key_numbers(res) -> dict:
    out = {}
    for d, r in res.items():
        h = r.responses[f"D2{d}"]
        out[f"D2{d}->D2{d}"] = {"resonances": [{"frequency_hz": f, "abs_m_per_N": a} for f, a in
                                             resonances(r.frequency_hz, h)],
                               "static_m_per_N": float(abs(h[0]))}
    return out


def run(out=common.DEFAULT_OUT, figures: bool = True, **_ignored) -> dict:
    from rotor_model import io_results as io

    out = Path(out)
    res = compute()
    files = [io.write_frf(r, out / f"{NAME}_D2{d}.csv") for d, r in res.items()]
    if figures:
        from rotor_model.plotting import frf_figure, save
        for d, r in res.items():
            files.append(save(frf_figure(r, title=f"Fig. 7{'ab'[d == 'z']}: receptance, force at D2 {d}, 0 rpm"),
                              out / f"{NAME}_D2{d}.png"))
    common.log.info(f"    {NAME}: FRFs at D2 x and z written")
    return {"name": NAME, "figure": "Fig. 7", "title": "FRFs at D2 along x and z, 0-250 Hz, at rest (library)",
            "path": "library (frequency domain)", "assumptions": list(ASSUMPTIONS), "frf": key_numbers(res),
            "files": [str(p) for p in files]}


def reference_table(res=None, every: int = 4):
    """Driving-point receptances D2x->D2x and D2z->D2z (re, im) every ``every``-th frequency (1 Hz)."""
    res = compute() if res is None else res
    f = res["x"].frequency_hz[::every]
    cols = {"frequency_hz": f}
    for d in ("x", "z"):
        h = res[d].responses[f"D2{d}"][::every]
        cols[f"D2{d}_re_m_per_N"], cols[f"D2{d}_im_m_per_N"] = h.real, h.imag
    return cols


def regenerate_reference(data=common.DATA) -> list[Path]:
    cols = reference_table()
    p = Path(data) / f"{NAME}_reference.csv"
    common._write(p, list(cols), list(cols.values()), common.REFERENCE_DIGITS)
    return [p]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().split("\n")[0])
    ap.add_argument("--out", type=Path, default=common.DEFAULT_OUT)
    ap.add_argument("--stop-time", type=float, default=None, help="ignored (frequency-domain case)")
    ap.add_argument("--no-figures", action="store_true")
    a = ap.parse_args(argv)
    common.log_to_stderr()
    res = run(a.out, figures=not a.no_figures)
    print(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
