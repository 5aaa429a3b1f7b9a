"""Run every study case (Figs. 7-12) and write ``results/scenarios/``: CSVs, figures, ``summary.json``, ``report.md``.

Usage::

    python scenarios/run_all.py [--out DIR] [--fmu PATH] [--stop-time T] [--build] [--no-figures]
    python scenarios/run_all.py --regenerate-references     # rewrite scenarios/data/*_reference.csv

Order: Fig. 7 (FRFs, library), Fig. 8 (unbalance: steady 1X from the library, time traces from the FMU with a
fixed base -- also the baseline the base-excitation cases subtract), Figs. 9-12 through the FMU, then the checks
of the study's qualitative findings (extra short FMU runs: single-axis base rotations at 0 and 992 rpm; Fig. 9
without gravity). Progress goes to stderr.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script (python scenarios/<name>.py): import the package beside it
    sys.path.append(str(Path(__file__).resolve().parents[1]))
from scenarios import common  # noqa: E402
from scenarios import fig07_frf  # noqa: E402
from scenarios import fig08_unbalance  # noqa: E402
from scenarios import fig09_translations  # noqa: E402
from scenarios import fig10_rotations  # noqa: E402
from scenarios import fig11_impact_x_rot_z  # noqa: E402
from scenarios import fig12_rot_x_impacts_z  # noqa: E402
from rotor_model.signals import smooth_step  # noqa: E402
from rotor_model.units import rpm_to_rad_s  # noqa: E402

TIME_CASES = (fig09_translations, fig10_rotations, fig11_impact_x_rot_z, fig12_rot_x_impacts_z)
#: length of the extra runs that check the study's findings [s] (the single-axis ramp is over by 1.2 s)
CHECK_STOP_TIME = 2.0


def build_fmu() -> Path:
    """``python build_fmu.py --no-write-docs`` in the repository (builds, validates and smoke-simulates
    dist/OnboardRotor.fmu; leaves the repository's FMU documentation alone). A tool of the checkout: the
    installed package has no build_fmu.py."""
    script = common.REPO / "build_fmu.py"
    if not script.is_file():
        raise RuntimeError(f"build_fmu.py: expected the repository's FMU builder at {script}, got no such file "
                           "(build the FMU in a checkout and pass its path with --fmu)")
    common.log.info("building the FMU (python build_fmu.py --no-write-docs) ...")
    p = subprocess.run([sys.executable, str(script), "--no-write-docs"], capture_output=True,
                       text=True)
    if p.returncode != 0:
        raise RuntimeError(f"build_fmu.py failed with exit status {p.returncode}:\n{p.stdout}{p.stderr}")
    common.log.info("    " + p.stdout.strip().splitlines()[0] if p.stdout.strip() else "    built")
    return common.DEFAULT_FMU


def single_axis(axis: str, rpm: float, amplitude: float = 0.2) -> common.Scenario:
    """A pure base rotation about one axis (the Fig. 10 ramp 0 -> amplitude on [0.2, 1.2] s) at ``rpm``."""
    return common.Scenario(name=f"check_{axis}_{rpm:g}rpm", figure="check", title=f"pure {axis} ramp at {rpm:g} rpm",
                           axes={axis: smooth_step(amplitude, 0.2, 1.0)},
                           parameters={"rotor_speed": rpm_to_rad_s(rpm)})


def _induced_peaks(scn, fmu, stop):
    res = common.run_fmu(scn, fmu, stop)
    base = common.run_fmu(common.fixed_base(scn), fmu, stop)
    return {c: float(np.max(np.abs(res[c] - base[c]))) for c in common.PROBES}


def gyroscopic_check(fmu_path, stop_time: float = CHECK_STOP_TIME) -> dict:
    """Base-induced peaks [m] of each probe under a pure rotation about x_s (rx) and about z_s (rz), at 0 and at
    the operating speed."""
    out = {}
    for axis in ("rx", "rz"):
        for rpm in (0.0, common.SPEED_RPM):
            common.log.info(f"    check: pure {axis} rotation at {rpm:g} rpm")
            out[f"{axis}@{rpm:g}rpm"] = _induced_peaks(single_axis(axis, rpm), fmu_path, stop_time)
    return out


def gravity_check(fmu_path, stop_time: float = CHECK_STOP_TIME) -> dict:
    """Fig. 9's base-induced response with and without gravity (linear model: gravity only shifts the
    equilibrium, so the two agree to round-off)."""
    common.log.info("    check: Fig. 9 without gravity")
    s = fig09_translations.scenario()
    on = _induced_peaks(s, fmu_path, stop_time)
    off = _induced_peaks(s.with_parameters(gravity_on=False), fmu_path, stop_time)
    res_on = common.run_fmu(s, fmu_path, stop_time)
    res_off = common.run_fmu(s.with_parameters(gravity_on=False), fmu_path, stop_time)
    static = {c: float(res_on[c][0] - res_off[c][0]) for c in common.PROBES}
    return {"induced_peak_gravity_on_m": on, "induced_peak_gravity_off_m": off, "static_shift_m": static,
            "max_relative_difference": max(abs(on[c] - off[c]) / on[c] for c in common.PROBES)}


def findings(cases: dict, gyro: dict, grav: dict) -> list[dict]:
    """The study's qualitative findings, each with whether it holds in our model and why."""
    F = []

    def pk(name, c):
        return cases[name]["probes"][c]["induced_peak_m"]
    for name, fig in (("fig09_translations", "Fig. 9"), ("fig12_rot_x_impacts_z", "Fig. 12")):
        r = cases[name]["ratios"]
        holds = r["D1_z_over_x"] > 1 and r["D2_z_over_x"] > 1
        why = ("bearing B1 is softer and much less damped vertically (kzz = kxx/4.75, dzz = dxx/9.4, Table 3); B2 is "
               "isotropic in stiffness but dzz = dxx/8.9") if name.startswith("fig09") else (
            "the rotation about x_s (Euler inertia of the pitch, proportional to y) and the z0 impacts both drive the "
            "vertical plane directly; x_s is excited only through the gyroscopic coupling")
        F.append({"finding": f"{fig}: z_s response larger than x_s", "holds": bool(holds),
                  "evidence": f"base-induced peak z/x: D1 {r['D1_z_over_x']:.2f}, D2 {r['D2_z_over_x']:.2f}",
                  "reason": why})
    r = cases["fig10_rotations"]["ratios"]
    F.append({"finding": "Fig. 10: disk D2 (overhung) responds more than D1 to base rotations",
              "holds": bool(r["x_D2_over_D1"] > 1 and r["z_D2_over_D1"] > 1),
              "evidence": f"base-induced peak D2/D1: x {r['x_D2_over_D1']:.2f}, z {r['z_D2_over_D1']:.2f}",
              "reason": "D2 is farthest from the rotation centre O_s (Euler forces grow with y) and overhung beyond "
                        "the soft bearing B2 (10 kN/m)"})
    r = cases["fig11_impact_x_rot_z"]["ratios"]
    F.append({"finding": "Conclusions: in all base excitations z_s is more affected than x_s",
              "holds": bool(r["D1_z_over_x"] > 1 and r["D2_z_over_x"] > 1),
              "evidence": f"Fig. 11 base-induced peak z/x: D1 {r['D1_z_over_x']:.2f}, D2 {r['D2_z_over_x']:.2f}",
              "reason": "not in Fig. 11: the impacts along x0 and the rotation about the vertical z_s (whose Euler "
                        "inertia acts along x_s) both drive the horizontal plane; z_s only follows through the "
                        "gyroscopic coupling"})
    big11 = max(pk("fig11_impact_x_rot_z", c) for c in common.PROBES)
    big910 = max(pk(k, c) for k in ("fig09_translations", "fig10_rotations") for c in common.PROBES)
    F.append({"finding": "Fig. 11: despite its small amplitudes, larger vibrations than in Figs. 9 and 10",
              "holds": bool(big11 > big910),
              "evidence": f"largest base-induced peak: Fig. 11 {1e3 * big11:.3g} mm, Figs. 9-10 {1e3 * big910:.3g} mm",
              "reason": "the rotation at the spin frequency (Lambda = 0.1 rad at 16.5 Hz: 1.08e3 rad/s2) and the "
                        "short impacts carry far larger accelerations than the slow 0.5 m / 0.2 rad ramps (2.5 m/s2, "
                        "1 rad/s2); the 16.5 Hz forcing also sits between the overdamped 13 Hz and the lightly damped "
                        "30-31 Hz modes"})
    n = common.SPEED_RPM

    def g(axis, rpm, c):
        return gyro[f"{axis}@{rpm:g}rpm"][c]
    cross0 = max(g("rz", 0.0, "D1z"), g("rz", 0.0, "D2z"))
    crossN = max(g("rz", n, "D1z"), g("rz", n, "D2z"))
    F.append({"finding": "x_s-z_s coupling is gyroscopic: the z_s response to a pure rotation about z_s vanishes "
                         "without spin", "holds": bool(cross0 < 1e-3 * crossN),
              "evidence": f"peak z_s (D1, D2) under a 0.2 rad ramp about z_s: {1e3 * cross0:.3g} mm at 0 rpm, "
                          f"{1e3 * crossN:.3g} mm at {n:g} rpm",
              "reason": "the gyroscopic moment I_p Omega omega_z of the spinning disks/shaft drives the tilt theta, "
                        "i.e. the vertical plane; without spin only O(omega^2) parametric terms remain"})
    cross0 = max(g("rx", 0.0, "D1x"), g("rx", 0.0, "D2x"))
    crossN = max(g("rx", n, "D1x"), g("rx", n, "D2x"))
    F.append({"finding": "the x_s response to a pure rotation about x_s vanishes without spin", "holds":
              bool(cross0 < 1e-3 * crossN),
              "evidence": f"peak x_s (D1, D2) under a 0.2 rad ramp about x_s: {1e3 * cross0:.3g} mm at 0 rpm, "
                          f"{1e3 * crossN:.3g} mm at {n:g} rpm", "reason": "same gyroscopic coupling, other plane"})
    direct0 = max(g("rz", 0.0, "D1x"), g("rz", 0.0, "D2x"))
    directN = max(g("rz", n, "D1x"), g("rz", n, "D2x"))
    F.append({"finding": "the x_s response to a pure rotation about z_s vanishes without spin (a "
                         "gyroscopic-coupling check)", "holds": bool(direct0 < 1e-3 * directN),
              "evidence": f"peak x_s (D1, D2): {1e3 * direct0:.3g} mm at 0 rpm, {1e3 * directN:.3g} mm at {n:g} rpm",
              "reason": "does not hold, and should not: a rotation about the vertical z_s moves the shaft points "
                        "along x_s (Euler inertia -rho S y d(omega_z)/dt in the u-equation), with or without spin; "
                        "the gyroscopic (spin-dependent) part is the cross-plane z_s response checked above"})
    F.append({"finding": "Fig. 9: z_s larger than x_s 'due to the gravity load'",
              "holds": False,
              "evidence": f"base-induced peaks with and without gravity differ by at most "
                          f"{grav['max_relative_difference']:.1e} (relative); gravity only shifts the static "
                          f"equilibrium (D1z {1e3 * grav['static_shift_m']['D1z']:.3f} mm, D2z "
                          f"{1e3 * grav['static_shift_m']['D2z']:.3f} mm)",
              "reason": "in a linear model gravity adds a constant load (the base does not rotate in Fig. 9), so it "
                        "cannot change dynamic amplitudes; the z > x difference comes from B1's lower vertical "
                        "stiffness and damping. The study's conclusions name bearing #2 with kzz about kxx/5, but its "
                        "own Table 3 gives that ratio for bearing #1 (B2 is isotropic in stiffness)"})
    return F


def run_all(out=common.DEFAULT_OUT, fmu_path=common.DEFAULT_FMU, stop_time=None, figures: bool = True,
            checks: bool = True) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    steps = 2 + len(TIME_CASES) + (1 if checks else 0)
    cases = {}
    common.log.info(f"[1/{steps}] Fig. 7: FRFs at D2 (library)")
    cases["fig07_frf"] = fig07_frf.run(out, figures=figures)
    common.log.info(f"[2/{steps}] Fig. 8: unbalance response (library + FMU, fixed base)")
    t0 = time.perf_counter()
    scn8 = fig08_unbalance.scenario()
    baseline = common.run_fmu(scn8, fmu_path, stop_time)
    wall8 = time.perf_counter() - t0
    cases["fig08_unbalance"] = fig08_unbalance.run(out, fmu_path, stop_time, figures=figures,
                                                   result=baseline)
    cases["fig08_unbalance"]["wall_time_s"] = wall8
    for i, mod in enumerate(TIME_CASES, start=3):
        scn = mod.scenario()
        common.log.info(f"[{i}/{steps}] {scn.figure}: {scn.title}")
        cases[scn.name] = common.run_case(scn, out, fmu_path, stop_time, figures=figures,
                                          baseline=baseline)
    summary = {"speed_rpm": common.SPEED_RPM, "step_s": common.STEP,
               "stop_time_s": common.STOP_TIME if stop_time is None else float(stop_time),
               "fmu": str(fmu_path), "cases": cases}
    if checks:
        common.log.info(f"[{steps}/{steps}] checks of the study's findings ({CHECK_STOP_TIME:g} s FMU runs)")
        gyro = gyroscopic_check(fmu_path)
        grav = gravity_check(fmu_path)
        summary.update({"gyroscopic_check_m": gyro, "gravity_check": grav,
                        "findings": findings(cases, gyro, grav)})
    summary["runtime_s"] = time.perf_counter() - t_start
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    write_report(summary, out / "report.md")
    common.log.info(f"scenarios done in {summary['runtime_s']:.1f} s: {out / 'report.md'}")
    return summary


def _mm(v):
    return "n/a" if v is None else f"{1e3 * v:.3f}"


def _hz(v):
    return "n/a" if v is None else f"{v:.2f}"


def write_report(summary: dict, path) -> Path:
    """Markdown: each case's figure with its key numbers and assumptions, then the study's findings."""
    C = summary["cases"]
    L = ["# The study's cases (Figs. 7-12)", "",
         f"Rotor speed {summary['speed_rpm']:g} rpm; time cases run {summary['stop_time_s']:g} s through the FMU "
         f"(`{Path(summary['fmu']).name}`, fmpy, communication step = output interval = {1e3 * summary['step_s']:g} "
         "ms). Displacements are the disk probes (relative to the base) in mm. *total*: deviation from the static "
         "equilibrium the run starts from (what a probe shows, sag removed); *base-induced*: the run minus the "
         "fixed-base run at the same speed (the unbalance response and its start transient removed). Dominant "
         "frequency: largest peak of the Hann-windowed spectrum above 0.2 Hz. All numbers are in `summary.json`.",
         ""]
    d = C["fig07_frf"]
    L += [f"## {d['figure']}: {d['title']}", ""]
    L += [f"![{d['figure']} {Path(p).stem}]({Path(p).name})" for p in d["files"] if p.endswith(".png")] + [""]
    L += ["| FRF | static [m/N] | resonances [Hz] (|H| [m/N]) |", "|---|---|---|"]
    for k, v in d["frf"].items():
        L.append(f"| {k} | {v['static_m_per_N']:.3g} | " + ", ".join(
            f"{r['frequency_hz']:.2f} ({r['abs_m_per_N']:.3g})" for r in v["resonances"]) + " |")
    L += ["", "Assumptions: " + "; ".join(d["assumptions"]) + ".", ""]
    d = C["fig08_unbalance"]
    L += [f"## {d['figure']}: {d['title']}", ""]
    L += [f"![{d['figure']}]({Path(p).name})" for p in d["files"] if p.endswith(".png")] + [""]
    L += ["| probe | static sag [mm] | steady 1X [mm] | phase [deg] | FMU 1X fit [mm] | FMU/steady | peak-to-peak "
          "[mm] | dominant [Hz] |", "|---|---|---|---|---|---|---|---|"]
    for c, v in d["probes"].items():
        L.append(f"| {c} | {_mm(v['static_sag_m'])} | {_mm(v['steady_1x_amplitude_m'])} | "
                 f"{v['steady_1x_phase_deg']:.1f} | {_mm(v['fmu_1x_amplitude_m'])} | {v['fmu_over_steady']:.4f} | "
                 f"{_mm(v['peak_to_peak_m'])} | {_hz(v['dominant_frequency_hz'])} |")
    L += ["", "Assumptions: " + "; ".join(d["assumptions"]) + ".", ""]
    for mod in TIME_CASES:
        name = mod.scenario().name
        if name not in C:
            continue
        d = C[name]
        L += [f"## {d['figure']}: {d['title']}", ""]
        L += [f"![{d['figure']}]({Path(p).name})" for p in d["files"] if p.endswith(".png")] + [""]
        L += ["| probe | total peak [mm] | total p-p [mm] | total dominant [Hz] | base-induced peak [mm] | "
              "base-induced p-p [mm] | base-induced dominant [Hz] |", "|---|---|---|---|---|---|---|"]
        for c, v in d["probes"].items():
            L.append(f"| {c} | {_mm(v['peak_m'])} | {_mm(v['peak_to_peak_m'])} | {_hz(v['dominant_frequency_hz'])} "
                     f"| {_mm(v['induced_peak_m'])} | {_mm(v['induced_peak_to_peak_m'])} | "
                     f"{_hz(v['induced_dominant_frequency_hz'])} |")
        r = d["ratios"]
        L += ["", f"Base-induced peak ratios: z/x D1 {r['D1_z_over_x']:.2f}, D2 {r['D2_z_over_x']:.2f}; D2/D1 x "
                  f"{r['x_D2_over_D1']:.2f}, z {r['z_D2_over_D1']:.2f}. Base motion peaks: " + "; ".join(
                      f"{a}: {b['peak']:.3g}, rate {b['peak_dot']:.3g}, acceleration {b['peak_ddot']:.3g}"
                      for a, b in d["base"].items()) + " (m or rad, per s, per s2). FMU run "
                  f"{d['wall_time_s']:.1f} s.", ""]
        L.append("Assumptions:")
        L += [f"- {a}" for a in d["assumptions"]]
        if d.get("fmu_warnings"):
            L += ["", "The FMU reported that the response leaves the linear model's range (the study's amplitudes "
                      "are deliberately exaggerated; the numbers are those of the linear model):"]
            L += [f"- {w}" for w in d["fmu_warnings"]]
        L.append("")
    if "findings" in summary:
        L += ["## The study's qualitative findings in this model", "",
              "| finding | holds | evidence | why |", "|---|---|---|---|"]
        for f in summary["findings"]:
            L.append(f"| {f['finding']} | {'yes' if f['holds'] else '**no**'} | {f['evidence']} | {f['reason']} |")
        L.append("")
    L += ["## General assumptions", "",
          "- the rig's ASSUMED layout and conventions (docs/rig_assumptions.md; the rig file lists them): node "
          "positions of the "
          "bearings and disks, base frame origin O_s at the drive end, unbalance phase convention",
          "- Eqs. (9)-(10) of the study are garbled; reconstructed as Lambda sin(2 pi N t/60), Lambda = 0.1 rad, "
          "N = 992 rpm (physics.md 6.3)",
          "- base 'impacts' are smooth 1 - cos pulses of base displacement (their acceleration must exist); the study "
          "gives amplitudes only, so durations, instants and the ramp shapes of Figs. 9-10 are ours (per case above)",
          "- every run starts from the static equilibrium under the inputs at t = 0; the FMU holds inputs between "
          "communication points with a Taylor hold (docs/fmu.md)", "",
          f"Runtime of the scenarios: {summary['runtime_s']:.1f} s.", ""]
    p = Path(path)
    p.write_text("\n".join(L), encoding="utf-8")
    return p


def regenerate_references(fmu_path=common.DEFAULT_FMU) -> list[Path]:
    """Rewrite every ``scenarios/data/*_reference.csv`` (and the decimated input files) from fresh runs."""
    files = fig07_frf.regenerate_reference()
    for mod in (fig08_unbalance,) + TIME_CASES:
        scn = mod.scenario()
        common.log.info(f"reference: {scn.name}")
        files += common.regenerate_reference(scn, fmu_path)
    for f in files:
        common.log.info(f"wrote {f}")
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split("\n")[0])
    ap.add_argument("--out", type=Path, default=common.DEFAULT_OUT, help=f"default {common.DEFAULT_OUT}")
    ap.add_argument("--fmu", type=Path, default=common.DEFAULT_FMU, help=f"default {common.DEFAULT_FMU}")
    ap.add_argument("--stop-time", type=float, default=None, help=f"end time [s] (default {common.STOP_TIME:g})")
    ap.add_argument("--build", action="store_true", help="build the FMU first (python build_fmu.py)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--no-checks", action="store_true", help="skip the extra runs that check the study's findings")
    ap.add_argument("--regenerate-references", action="store_true",
                    help="rewrite scenarios/data/*_reference.csv from full runs, then exit")
    a = ap.parse_args(argv)

    common.log_to_stderr()
    fmu = build_fmu() if a.build else a.fmu
    if a.regenerate_references:
        regenerate_references(fmu)
        return 0
    run_all(a.out, fmu, a.stop_time, figures=not a.no_figures, checks=not a.no_checks)
    return 0


if __name__ == "__main__":
    sys.exit(main())
