"""Analysis jobs that write tables, figures and a report (pipeline: solvers -> results -> **report** -> CLI).

Each ``run_*`` function takes a :class:`~rotor_model.rig.Rig` and its assembled model, runs one analysis from
:mod:`rotor_model.solvers`, writes ``<out>/<stem>.csv`` (plus sometimes a second table) and ``<out>/<stem>.png``
through :mod:`rotor_model.io_results` and :mod:`rotor_model.plotting`, and returns a frozen :class:`JobOutput`
holding the main results as a JSON-ready document (frequencies in Hz, damping ratios, whirl directions,
amplitudes in m, speeds in rpm, station and channel names as in the rig file) and the list of files written.
:func:`run_main` is the README's main job: every analysis of the default rig, ``summary.json`` and ``report.md``;
:func:`add_scenarios` links the scenario report (the package ``scenarios``) from it. Progress goes to the
``rotor_model.report`` logger.

Speeds enter here in rpm (the rig file's ``operation.speed_rpm``) and are converted to rad/s by
:func:`rotor_model.units.rpm_to_rad_s` before reaching the solvers.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import io_results as io
from .assembly import build_model
from .base_motion import AXES, INPUT_NAMES
from .errors import AnalysisError, check_real
from .solvers.frequency import campbell, frf, modal, stability_threshold, static, unbalance_response
from .solvers.time_response import simulate
from .units import rad_s_to_rpm, rpm_to_rad_s

log = logging.getLogger(__name__)

__all__ = ["JobOutput", "undamped_rig", "run_ply_table", "run_static", "run_modal", "run_campbell",
           "run_stability", "run_frf", "run_unbalance", "run_simulate", "run_main", "sinusoidal_base",
           "orbit_pairs", "named_stations", "add_scenarios"]


@dataclass(frozen=True)
class JobOutput:
    """What a job produced: its main results (JSON-ready dict) and the files it wrote."""

    doc: dict
    files: tuple = field(default_factory=tuple)


def _tag(rpm: float) -> str:
    return f"{rpm:g}rpm".replace(".", "p")


def _rig_info(rig) -> dict:
    return {"name": rig.name, "source": rig.source}


def named_stations(rig) -> dict:
    """Station name -> 1-based node for the rig's disks and bearings (in file order)."""
    return {c.station: c.node for c in rig.bearings + rig.disks}


def _channels(rig) -> dict:
    return {s.name: {"station": s.station, "direction": s.direction} for s in rig.sensors}


def orbit_pairs(rig) -> dict:
    """Station -> (x channel, z channel) for every station that has sensors in both directions."""
    by = {}
    for s in rig.sensors:
        by.setdefault(s.station, {})[s.direction] = s.name
    return {st: (d["x"], d["z"]) for st, d in by.items() if "x" in d and "z" in d}


def undamped_rig(rig):
    """The rig with every bearing dashpot and the internal damping removed (for undamped reference modes)."""
    return dataclasses.replace(
        rig, model=dataclasses.replace(rig.model, internal_damping=False),
        bearings=tuple(dataclasses.replace(b, dxx=0.0, dzz=0.0, dxz=0.0, dzx=0.0) for b in rig.bearings))


def _save(fig, path):
    from . import plotting
    return plotting.save(fig, path)


# ----- jobs -------------------------------------------------------------------------------------------------------
def run_ply_table(rig, out, *, stem: str = "ply_table", figures: bool = True) -> JobOutput:
    """SHBT ply table and homogenised section of the rig's laminate (physics.md 3; Sino 2007)."""
    from . import plotting
    out = Path(out)
    sec = rig.laminate_section()
    files = [io.write_ply_table(sec, out / f"{stem}.csv")]
    if figures:
        files.append(_save(plotting.ply_table_figure(sec), out / f"{stem}.png"))
    doc = {"analysis": "ply-table", "rig": _rig_info(rig),
           "section": {"EI_N_m2": sec.EI, "kappa_GS_N": sec.GS_shear, "kappa": sec.kappa, "G_eq_pa": sec.G_eq,
                       "etaEI_N_m2_s": sec.etaEI, "beta_eff_s": sec.beta_eff, "E_eq_pa": sec.E_eq,
                       "S_m2": sec.S, "I_m4": sec.I},
           "plies": [{"ply": r.index, "angle_deg": r.angle_deg, "material": r.material, "r_in_m": r.r_in,
                      "r_out_m": r.r_out, "E_y_pa": r.E_y, "G_xtheta_pa": r.G_xtheta, "eta_y_s": r.eta_y}
                     for r in sec.rows]}
    return JobOutput(doc, tuple(files))


def run_static(rig, model, out, *, speed_rpm: float = 0.0, stem: str = "static", figures: bool = True) -> JobOutput:
    """Static deflection under gravity (physics.md 5.4) at every named station and sensor [m]."""
    from . import plotting
    out = Path(out)
    rpm = check_real("speed", speed_rpm, 0.0, unit="rpm", error=AnalysisError)
    r = static(model, rpm_to_rad_s(rpm))
    st = named_stations(rig)
    stations = {s: {"x_m": float(r.displacement[model.station_dof(s, "x")]),
                    "z_m": float(r.displacement[model.station_dof(s, "z")])} for s in st}
    files = [io.write_static(r, model, out / f"{stem}.csv")]
    if figures:
        files.append(_save(plotting.static_figure(r, model, stations=st,
                                                  title=f"Static deflection under gravity, {rpm:g} rpm"),
                           out / f"{stem}.png"))
    doc = {"analysis": "static", "rig": _rig_info(rig), "speed_rpm": rpm, "gravity_enabled": model.gravity_enabled,
           "stations": stations, "sensors_m": dict(r.at_sensors), "channels": _channels(rig),
           "max_sag_m": float(-np.min(r.displacement[1::4]))}
    return JobOutput(doc, tuple(files))


def _modal_doc(r, n):
    k = slice(0, n)
    return {"speed_rpm": rad_s_to_rpm(r.speed),
            "frequencies_hz": r.damped_frequency_hz[k].tolist(),
            "natural_frequencies_hz": r.natural_frequency_hz[k].tolist(),
            "damping_ratios": r.damping_ratio[k].tolist(),
            "whirl": list(r.whirl[k]),
            "whirl_ratio": r.whirl_ratio[k].tolist(),
            "real_poles_1_s": r.real_poles.tolist()}


def run_modal(rig, model, out, *, speed_rpm: float, n_modes: int = 8, undamped: bool = False, stem: str = "modal",
              figures: bool = True) -> JobOutput:
    """Complex modes at ``speed_rpm``: damped frequency [Hz], damping ratio, whirl (physics.md 1, 4)."""
    from . import plotting
    out = Path(out)
    rpm = check_real("speed", speed_rpm, 0.0, unit="rpm", error=AnalysisError)
    if not (isinstance(n_modes, int) and n_modes >= 1):
        raise AnalysisError(f"n_modes: expected an integer >= 1, got {n_modes!r}")
    m = build_model(undamped_rig(rig)) if undamped else model
    r = modal(m, rpm_to_rad_s(rpm))
    files = [io.write_modal(r, out / f"{stem}.csv")]
    if figures:
        title = f"Mode shapes at {rpm:g} rpm" + (" (undamped)" if undamped else "")
        files.append(_save(plotting.modal_figure(r, m, n_modes=min(n_modes, 6), stations=named_stations(rig),
                                                 title=title), out / f"{stem}.png"))
    doc = {"analysis": "modal", "rig": _rig_info(rig), "undamped": undamped, **_modal_doc(r, n_modes)}
    return JobOutput(doc, tuple(files))


def run_campbell(rig, model, out, *, max_speed_rpm: float = 3000.0, n_speeds: int = 31, n_modes: int = 6,
                 stem: str = "campbell", figures: bool = True) -> JobOutput:
    """Campbell diagram 0..``max_speed_rpm`` and the 1X critical speeds."""
    from . import plotting
    out = Path(out)
    top = check_real("max_speed", max_speed_rpm, 0.0, unit="rpm", lo_open=True, error=AnalysisError)
    if not (isinstance(n_speeds, int) and n_speeds >= 2):
        raise AnalysisError(f"n_speeds: expected an integer >= 2, got {n_speeds!r}")
    r = campbell(model, rpm_to_rad_s(np.linspace(0.0, top, n_speeds)), n_modes=n_modes)
    files = io.write_campbell(r, out / f"{stem}.csv", out / f"{stem}_critical.csv")
    if figures:
        files.append(_save(plotting.campbell_figure(r), out / f"{stem}.png"))
    doc = {"analysis": "campbell", "rig": _rig_info(rig), "speeds_rpm": rad_s_to_rpm(r.speeds).tolist(),
           "frequencies_hz": r.frequency_hz.tolist(), "damping_ratios": r.damping_ratio.tolist(),
           "whirl_ratio": r.whirl_ratio.tolist(),
           "critical_speeds": [{"speed_rpm": c["speed_rpm"], "mode": c["mode"] + 1,
                                "frequency_hz": c["frequency_hz"], "whirl": c["whirl"], "order": c["order"]}
                               for c in r.critical_speeds]}
    return JobOutput(doc, tuple(files))


def _least_damping(model, speeds):
    z = []
    for s in speeds:
        r = modal(model, s)
        z.append(float(np.min(r.damping_ratio)) if r.eigenvalues.size else math.nan)
    return np.array(z)


def run_stability(rig, model, out, *, max_speed_rpm: float = 30000.0, n_grid: int = 40, n_curve: int = 16,
                  stem: str = "stability", figures: bool = True) -> JobOutput:
    """Internal-damping stability threshold (physics.md 4.3) searched up to ``max_speed_rpm``."""
    from . import plotting
    out = Path(out)
    top = check_real("max_speed", max_speed_rpm, 0.0, unit="rpm", lo_open=True, error=AnalysisError)
    if not (isinstance(n_grid, int) and n_grid >= 2):
        raise AnalysisError(f"n_grid: expected an integer >= 2, got {n_grid!r}")
    r = stability_threshold(model, max_speed=rpm_to_rad_s(top), n_grid=n_grid)
    sp = rpm_to_rad_s(np.linspace(0.0, top, max(n_curve, 2)))
    z = _least_damping(model, sp)
    files = [io.write_stability(r, out / f"{stem}.csv"),
             io.write_stability(r, out / f"{stem}_curve.csv", curve=(sp, z))]
    if figures:
        files.append(_save(plotting.stability_figure(r, sp, z), out / f"{stem}.png"))
    doc = {"analysis": "stability", "rig": _rig_info(rig),
           "threshold_speed_rpm": rad_s_to_rpm(r.threshold_speed), "frequency_hz": r.frequency_hz, "whirl": r.whirl,
           "searched_up_to_rpm": rad_s_to_rpm(r.searched_up_to), "stable_in_searched_range": not math.isfinite(
               r.threshold_speed)}
    return JobOutput(doc, tuple(files))


def run_frf(rig, model, out, *, station: str = "D2", direction: str = "x", speed_rpm: float = 0.0,
            fmax_hz: float = 250.0, n: int = 1000, stem: str | None = None, figures: bool = True) -> JobOutput:
    """Receptance [m/N] from a force at ``station``/``direction`` to every sensor (and the driving point)."""
    from . import plotting
    out = Path(out)
    rpm = check_real("speed", speed_rpm, 0.0, unit="rpm", error=AnalysisError)
    if direction not in ("x", "z"):
        raise AnalysisError(f"direction: expected 'x' or 'z', got {direction!r}")
    fmax_hz = check_real("fmax", fmax_hz, 0.0, unit="Hz", lo_open=True, error=AnalysisError)
    if not (isinstance(n, int) and n >= 2):
        raise AnalysisError(f"n: expected an integer number of frequencies >= 2, got {n!r}")
    j = model.station_dof(station, direction)      # raises AnalysisError naming the station
    resp = [(s.name, s.station, s.direction) for s in rig.sensors]
    if j not in {model.station_dof(s, d) for _, s, d in resp}:
        resp.append((f"{station}{direction}", station, direction))
    r = frf(model, rpm_to_rad_s(rpm), np.linspace(0.0, fmax_hz, n), (station, direction), resp)
    stem = stem or f"frf_{station}{direction}"
    files = [io.write_frf(r, out / f"{stem}.csv")]
    if figures:
        files.append(_save(plotting.frf_figure(r), out / f"{stem}.png"))
    peaks = {}
    for k, h in r.responses.items():
        a = np.abs(h)
        i = int(np.argmax(a))
        peaks[k] = {"frequency_hz": float(r.frequency_hz[i]), "amplitude_m_per_N": float(a[i])}
    doc = {"analysis": "frf", "rig": _rig_info(rig), "speed_rpm": rpm,
           "excitation": {"station": station, "direction": direction},
           "frequency_range_hz": [0.0, float(fmax_hz)], "n_frequencies": n,
           "channels": {k: {"station": s, "direction": d} for k, s, d in resp}, "peaks": peaks}
    return JobOutput(doc, tuple(files))


def run_unbalance(rig, model, out, *, speed_rpm: float, stem: str = "unbalance", figures: bool = True) -> JobOutput:
    """Steady 1X unbalance response (physics.md 5.3) at ``speed_rpm``: amplitudes [m], phases, orbits."""
    from . import plotting
    out = Path(out)
    rpm = check_real("speed", speed_rpm, 0.0, unit="rpm", error=AnalysisError)
    r = unbalance_response(model, rpm_to_rad_s(rpm))
    pairs = orbit_pairs(rig)
    orbits = {st: io.orbit_ellipse(r.complex_amplitude[cx], r.complex_amplitude[cz])
              for st, (cx, cz) in pairs.items()}
    files = io.write_unbalance(r, out / f"{stem}.csv", orbits, out / f"{stem}_orbits.csv")
    if figures:
        files.append(_save(plotting.orbit_figure(r, pairs), out / f"{stem}.png"))
    doc = {"analysis": "unbalance", "rig": _rig_info(rig), "speed_rpm": rpm,
           "amplitude_m": r.amplitude, "phase_deg": r.phase_deg, "static_m": dict(r.static),
           "channels": _channels(rig), "orbits": orbits}
    return JobOutput(doc, tuple(files))


def sinusoidal_base(amplitudes: dict, frequency_hz: float) -> dict | None:
    """Base motion ``a_k sin(2 pi f t)`` on each axis k of :data:`~rotor_model.base_motion.AXES` [m or rad].

    Returns the ``{input name: callable}`` dict :func:`~rotor_model.solvers.time_response.simulate` accepts
    (displacement, exact first and second derivatives), or None when every amplitude is zero.
    """
    amps = {k: float(v) for k, v in amplitudes.items() if v}
    if not amps:
        return None
    for k, v in amps.items():
        if k not in AXES:
            raise AnalysisError(f"base axis: expected one of {AXES}, got {k!r}")
        check_real(f"base_{k} amplitude", v, error=AnalysisError)
    frequency_hz = check_real("base frequency", frequency_hz, 0.0, unit="Hz", lo_open=True, error=AnalysisError)
    w = 2 * math.pi * float(frequency_hz)
    base = {}
    for k, a in amps.items():
        base[f"base_{k}"] = lambda t, a=a: a * math.sin(w * t)
        base[f"base_{k}_dot"] = lambda t, a=a: a * w * math.cos(w * t)
        base[f"base_{k}_ddot"] = lambda t, a=a: -a * w * w * math.sin(w * t)
    assert set(base) <= set(INPUT_NAMES)
    return base


def run_simulate(rig, model, out, *, speed_rpm: float, t_end: float = 1.0, dt: float = 1e-3,
                 base_amplitudes: dict | None = None, base_frequency_hz: float = 1.0,
                 reduction_hz: float | None = None, stem: str = "simulate", figures: bool = True) -> JobOutput:
    """Time response from static equilibrium, fixed base or sinusoidal base motion (physics.md 6, 7.3)."""
    from . import plotting
    out = Path(out)
    rpm = check_real("speed", speed_rpm, 0.0, unit="rpm", error=AnalysisError)
    dt = check_real("dt", dt, 0.0, unit="s", lo_open=True, error=AnalysisError)
    if reduction_hz is not None:
        reduction_hz = check_real("reduction", reduction_hz, 0.0, unit="Hz", lo_open=True, error=AnalysisError)
    base = sinusoidal_base(base_amplitudes or {}, base_frequency_hz)
    t0 = time.perf_counter()
    r = simulate(model, rpm_to_rad_s(rpm), float(t_end), dt=float(dt), base=base, reduction=reduction_hz)
    wall = time.perf_counter() - t0
    files = [io.write_time_response(r, out / f"{stem}.csv")]
    if figures:
        files.append(_save(plotting.time_figure(r), out / f"{stem}.png"))
    doc = {"analysis": "simulate", "rig": _rig_info(rig), "speed_rpm": rpm, "t_end_s": float(t_end), "dt_s": dt,
           "base": {"amplitudes": {f"base_{k}": v for k, v in (base_amplitudes or {}).items() if v},
                    "frequency_hz": base_frequency_hz if base else None},
           "reduction_hz": reduction_hz, "n_samples": int(r.time.size), "n_states": r.info.get("n_states"),
           "wall_time_s": wall, "real_time_ratio": float(t_end) / wall if wall > 0 else None,
           "peak_to_peak_m": {k: float(np.ptp(v)) for k, v in r.channels.items()},
           "max_abs_m": {k: float(np.max(np.abs(v))) for k, v in r.channels.items()},
           "final_m": {k: float(v[-1]) for k, v in r.channels.items()}, "channels": _channels(rig)}
    return JobOutput(doc, tuple(files))


# ----- the main job -----------------------------------------------------------------------------------------------
def run_main(rig, out, *, campbell_max_rpm: float = 3000.0, campbell_n: int = 31,
             stability_max_rpm: float = 30000.0, stability_n_grid: int = 40, stability_n_curve: int = 16,
             frf_n: int = 1000, figures: bool = True) -> JobOutput:
    """Every analysis of ``rig`` with tables, figures, ``summary.json`` and ``report.md`` in ``out``.

    Ply table, static sag (0 rpm), modes at 0 rpm (undamped and damped) and at the rig's operating speed,
    Campbell diagram 0..``campbell_max_rpm``, stability threshold, FRFs at D2 x and z at rest 0-250 Hz (as the
    study's Fig. 7; the first disk-carrying overhung station if the rig has no D2), unbalance response at the
    operating speed.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    model = build_model(rig)
    op = rig.speed_rpm
    disks = [d.station for d in rig.disks]
    frf_station = "D2" if "D2" in disks else (disks[-1] if disks else rig.bearings[-1].station)
    steps = [
        ("ply_table", "ply table (SHBT)", lambda: run_ply_table(rig, out, figures=figures)),
        ("static", "static sag at 0 rpm", lambda: run_static(rig, model, out, speed_rpm=0.0, figures=figures)),
        ("modal_0rpm_undamped", "undamped modes at 0 rpm",
         lambda: run_modal(rig, model, out, speed_rpm=0.0, undamped=True, stem="modal_0rpm_undamped",
                           figures=figures)),
        ("modal_0rpm", "modes at 0 rpm",
         lambda: run_modal(rig, model, out, speed_rpm=0.0, stem="modal_0rpm", figures=figures)),
        (f"modal_{_tag(op)}", f"modes at {op:g} rpm",
         lambda: run_modal(rig, model, out, speed_rpm=op, stem=f"modal_{_tag(op)}", figures=figures)),
        ("campbell", f"Campbell diagram 0..{campbell_max_rpm:g} rpm",
         lambda: run_campbell(rig, model, out, max_speed_rpm=campbell_max_rpm, n_speeds=campbell_n,
                              figures=figures)),
        ("stability", "internal-damping stability threshold",
         lambda: run_stability(rig, model, out, max_speed_rpm=stability_max_rpm, n_grid=stability_n_grid,
                               n_curve=stability_n_curve, figures=figures)),
        (f"frf_{frf_station}x", f"FRF at {frf_station} x (0-250 Hz, at rest)",
         lambda: run_frf(rig, model, out, station=frf_station, direction="x", speed_rpm=0.0, n=frf_n,
                         figures=figures)),
        (f"frf_{frf_station}z", f"FRF at {frf_station} z (0-250 Hz, at rest)",
         lambda: run_frf(rig, model, out, station=frf_station, direction="z", speed_rpm=0.0, n=frf_n,
                         figures=figures)),
        (f"unbalance_{_tag(op)}", f"unbalance response at {op:g} rpm",
         lambda: run_unbalance(rig, model, out, speed_rpm=op, stem=f"unbalance_{_tag(op)}", figures=figures)),
    ]
    summary = {"rig": _rig_info(rig), "operating_speed_rpm": op, "assumptions": list(rig.assumptions),
               "analyses": {}}
    files = []
    timings = {}
    for i, (key, label, job) in enumerate(steps, start=1):
        log.info(f"[{i}/{len(steps)}] {label} ...")
        t0 = time.perf_counter()
        res = job()
        timings[key] = time.perf_counter() - t0
        d = dict(res.doc)
        d.pop("rig", None)
        d["files"] = [p.name for p in res.files]
        summary["analyses"][key] = d
        files += list(res.files)
        log.info(f"      done in {timings[key]:.1f} s")
    summary["runtime_s"] = time.perf_counter() - t_start
    summary["timings_s"] = timings
    files.append(io.write_json(summary, out / "summary.json"))
    files.append(write_report_md(summary, out / "report.md"))
    return JobOutput(summary, tuple(files))


def _fmt_list(v, fmt="{:.2f}"):
    return ", ".join("n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)
                     for x in v)


def write_report_md(summary: dict, path) -> Path:
    """A short Markdown report: each figure with its key numbers, then the rig's assumptions."""
    A = summary["analyses"]
    L = [f"# Results: {summary['rig']['name']}", "",
         f"Rig file: `{summary['rig']['source']}`; operating speed {summary['operating_speed_rpm']:g} rpm. "
         "Generated by `onboard-rotor main`; all numbers are also in `summary.json` (SI, frequencies in Hz, "
         "speeds in rpm).", ""]
    for key, d in A.items():
        pngs = [f for f in d["files"] if f.endswith(".png")]
        csvs = [f for f in d["files"] if f.endswith(".csv")]
        kind = d["analysis"]
        if kind == "ply-table":
            s = d["section"]
            head = "SHBT ply table"
            text = (f"EI = {s['EI_N_m2']:.2f} N m^2, kappa GS = {s['kappa_GS_N']:.4g} N (kappa = {s['kappa']:.3f}), "
                    f"(eta EI) = {s['etaEI_N_m2_s']:.4g} N m^2 s, beta_eff = {s['beta_eff_s']:.4g} s; "
                    f"{len(d['plies'])} plies.")
        elif kind == "static":
            head = f"Static sag under gravity ({d['speed_rpm']:g} rpm)"
            text = "; ".join(f"{k}: z = {1e3 * v['z_m']:.3f} mm" for k, v in d["stations"].items()) + "."
        elif kind == "modal":
            head = f"Modes at {d['speed_rpm']:g} rpm" + (" (undamped: no bearing dashpots, no internal damping)"
                                                         if d["undamped"] else "")
            n = 6
            text = (f"first {n} frequencies [Hz]: {_fmt_list(d['frequencies_hz'][:n])}; damping ratios [%]: "
                    f"{_fmt_list([100 * z if abs(z) >= 5e-5 else 0.0 for z in d['damping_ratios'][:n]])}; whirl: {', '.join(d['whirl'][:n])}.")
            if d["real_poles_1_s"]:
                text += f" Overdamped poles [1/s]: {_fmt_list(d['real_poles_1_s'][:4], '{:.4g}')}."
        elif kind == "campbell":
            head = f"Campbell diagram 0..{d['speeds_rpm'][-1]:g} rpm"
            cs = d["critical_speeds"]
            text = ("1X critical speeds: " + "; ".join(f"{c['speed_rpm']:.0f} rpm ({c['frequency_hz']:.2f} Hz, "
                                                       f"mode {c['mode']}, {c['whirl']})" for c in cs) + "."
                    if cs else "no 1X crossing in the range.")
        elif kind == "stability":
            head = "Internal-damping stability threshold"
            text = ("stable up to the searched limit " f"{d['searched_up_to_rpm']:.0f} rpm."
                    if d["stable_in_searched_range"] else
                    f"{d['threshold_speed_rpm']:.0f} rpm (mode at {d['frequency_hz']:.2f} Hz, {d['whirl']} whirl).")
        elif kind == "frf":
            e = d["excitation"]
            head = f"FRF, force at {e['station']} {e['direction']}, {d['speed_rpm']:g} rpm, 0-{d['frequency_range_hz'][1]:g} Hz"
            text = "peaks: " + "; ".join(f"{k}: {p['amplitude_m_per_N']:.3g} m/N at {p['frequency_hz']:.2f} Hz"
                                         for k, p in d["peaks"].items() if p["amplitude_m_per_N"] > 0) + "."
        elif kind == "unbalance":
            head = f"Unbalance response at {d['speed_rpm']:g} rpm"
            text = ("1X amplitudes: " + ", ".join(f"{k} {1e3 * v:.3f} mm" for k, v in d["amplitude_m"].items())
                    + "; orbits: " + "; ".join(f"{s} {1e3 * o['semi_major_m']:.3f} x {1e3 * o['semi_minor_m']:.3f}"
                                               f" mm, {o['whirl']}" for s, o in d["orbits"].items()) + ".")
        else:
            head, text = key, ""
        L.append(f"## {head}")
        L.append("")
        for p in pngs:
            L.append(f"![{head}]({p})")
            L.append("")
        L.append(text)
        L.append("")
        if csvs:
            L.append("Tables: " + ", ".join(f"`{c}`" for c in csvs))
            L.append("")
    L.append("## Assumptions of the rig")
    L.append("")
    if summary["assumptions"]:
        L += [f"- {a}" for a in summary["assumptions"]]
    else:
        L.append("- (the rig file lists none)")
    L.append("")
    L.append(f"Runtime: {summary['runtime_s']:.1f} s.")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(L) + "\n", encoding="utf-8")
    return p


# ----- the study's scenarios ---------------------------------------------------------------------------------------
def add_scenarios(main_output: JobOutput, out, summary: dict) -> JobOutput:
    """Link the scenario report (``scenarios.run_all.run_all`` wrote it into ``<out>/scenarios``) from
    ``<out>/report.md``; return ``main_output`` extended with the scenario files and ``doc["scenarios"]``."""
    sdir = Path(out) / "scenarios"
    files = tuple(main_output.files) + tuple(sorted(p for p in sdir.iterdir() if p.is_file()))
    rep = Path(out) / "report.md"
    if rep.is_file():
        held = sum(1 for f in summary.get("findings", []) if f["holds"])
        with open(rep, "a", encoding="utf-8") as f:
            f.write(f"\n## The study's cases (Figs. 7-12)\n\nSee [scenarios/report.md](scenarios/report.md): every case "
                    f"through the FMU ({summary['runtime_s']:.1f} s); {held} of the {len(summary.get('findings', []))} "
                    "checks of the study's findings hold in this model (why the others do not is explained there).\n")
    doc = dict(main_output.doc)
    doc["scenarios"] = {"report": str(sdir / "report.md"), "runtime_s": summary["runtime_s"],
                        "findings": summary.get("findings", [])}
    return JobOutput(doc, files)
