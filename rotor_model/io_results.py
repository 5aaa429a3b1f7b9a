"""CSV and JSON writers of result objects (pipeline: solvers -> results -> **io_results** -> tools).

The solvers know no file formats; the command-line tool and the report write their tables through the functions
here. Every CSV has one header row whose column names carry the unit (``frequency_hz``, ``amplitude_m``,
``speed_rpm``...). Values are written in SI except where the column name says otherwise (rpm, Hz, deg, mm never
appear implicitly). JSON documents are written with non-finite floats replaced by ``null`` so that they are valid
JSON (RFC 8259).
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .units import rad_s_to_rpm

__all__ = ["jsonable", "dumps", "write_json", "write_table", "write_modal", "write_campbell", "write_frf",
           "write_unbalance", "write_static", "write_time_response", "write_stability", "write_ply_table",
           "orbit_ellipse", "write_update_report_md"]


# ----- JSON -------------------------------------------------------------------------------------------------------
def jsonable(obj):
    """Recursively convert numpy scalars/arrays, tuples and complex numbers to JSON-ready values.

    Non-finite floats become ``None``; complex numbers become ``{"re": ..., "im": ...}``.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": jsonable(obj.real), "im": jsonable(obj.imag)}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj, indent: int | None = 2) -> str:
    """One JSON document (valid JSON: no NaN/Infinity)."""
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False)


def write_json(obj, path) -> Path:
    """Write ``obj`` as a JSON document to ``path`` (parent directories created)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(dumps(obj) + "\n", encoding="utf-8")
    return p


# ----- CSV --------------------------------------------------------------------------------------------------------
def _fmt(v):
    if isinstance(v, (str, bool)):
        return v
    if isinstance(v, (int, np.integer)):
        return int(v)
    if v is None:
        return ""
    f = float(v)
    return repr(f) if math.isfinite(f) else ("nan" if f != f else ("inf" if f > 0 else "-inf"))


def write_table(path, header, rows) -> Path:
    """Write a CSV file with one header row; ``rows`` is an iterable of sequences."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(list(header))
        for r in rows:
            w.writerow([_fmt(v) for v in r])
    return p


def write_modal(result, path) -> Path:
    """Modes of a :class:`~rotor_model.results.ModalResult`: damped/natural frequency [Hz], damping ratio, whirl."""
    rows = [(i + 1, fd, fn, z, wh, wr) for i, (fd, fn, z, wh, wr) in enumerate(zip(
        result.damped_frequency_hz, result.natural_frequency_hz, result.damping_ratio, result.whirl,
        result.whirl_ratio))]
    return write_table(path, ["mode", "damped_frequency_hz", "natural_frequency_hz", "damping_ratio", "whirl",
                              "whirl_ratio"], rows)


def write_campbell(result, path, critical_path=None) -> list[Path]:
    """Campbell table (one row per speed; columns f_k [Hz], zeta_k, whirl_ratio_k) and optionally critical speeds."""
    n = result.frequency_hz.shape[1]
    header = ["speed_rpm"] + [f"f{k + 1}_hz" for k in range(n)] + [f"zeta{k + 1}" for k in range(n)] + \
        [f"whirl_ratio{k + 1}" for k in range(n)]
    rows = [[rad_s_to_rpm(s), *result.frequency_hz[i], *result.damping_ratio[i], *result.whirl_ratio[i]]
            for i, s in enumerate(result.speeds)]
    out = [write_table(path, header, rows)]
    if critical_path is not None:
        out.append(write_table(critical_path, ["speed_rpm", "mode", "frequency_hz", "whirl", "order"],
                               [(c["speed_rpm"], c["mode"] + 1, c["frequency_hz"], c["whirl"], c["order"])
                                for c in result.critical_speeds]))
    return out


def write_frf(result, path) -> Path:
    """Receptances [m/N] of an :class:`~rotor_model.results.FRFResult`: magnitude and phase [deg] per channel."""
    names = list(result.responses)
    header = ["frequency_hz"]
    for k in names:
        header += [f"{k}_re_m_per_N", f"{k}_im_m_per_N", f"{k}_abs_m_per_N", f"{k}_phase_deg"]
    rows = []
    for i, f in enumerate(result.frequency_hz):
        r = [f]
        for k in names:
            h = complex(result.responses[k][i])
            r += [h.real, h.imag, abs(h), math.degrees(math.atan2(h.imag, h.real))]
        rows.append(r)
    return write_table(path, header, rows)


def orbit_ellipse(X: complex, Z: complex) -> dict:
    """Ellipse of the orbit x = Re(X e^{i W t}), z = Re(Z e^{i W t}) [m].

    Returns semi-major and semi-minor axes [m], the major-axis angle from +x toward +z [deg] and the whirl
    direction (forward = sense of spin, ``2 Im(conj(X) Z) > 0``, physics.md 1).
    """
    X, Z = complex(X), complex(Z)
    S = abs(X) ** 2 + abs(Z) ** 2
    P = 2.0 * (np.conj(X) * Z).imag
    disc = math.sqrt(max(S * S - P * P, 0.0))
    a = math.sqrt(max((S + disc) / 2.0, 0.0))
    b = math.sqrt(max((S - disc) / 2.0, 0.0))
    # major axis direction: maximise |Re(V e^{i t})|^2 -> angle of the principal eigenvector of Re(V V^H)
    V = np.array([X, Z])
    Mre = np.real(np.outer(V, np.conj(V))) / 2.0
    w, vec = np.linalg.eigh(Mre)
    ax = vec[:, int(np.argmax(w))]
    ang = math.degrees(math.atan2(ax[1], ax[0]))
    ang = (ang + 90.0) % 180.0 - 90.0
    ratio = P / S if S > 0 else 0.0
    whirl = "forward" if ratio > 0.01 else "backward" if ratio < -0.01 else "planar"
    return {"semi_major_m": a, "semi_minor_m": b, "angle_deg": ang, "whirl": whirl, "whirl_ratio": ratio}


def write_unbalance(result, path, orbits: dict | None = None, orbit_path=None) -> list[Path]:
    """Steady 1X response per channel: amplitude [m], phase [deg], static sag [m]; optionally orbit ellipses."""
    rows = [(k, abs(v), result.phase_deg[k], complex(v).real, complex(v).imag, result.static.get(k, float("nan")))
            for k, v in result.complex_amplitude.items()]
    out = [write_table(path, ["channel", "amplitude_m", "phase_deg", "re_m", "im_m", "static_m"], rows)]
    if orbits and orbit_path is not None:
        out.append(write_table(orbit_path, ["station", "semi_major_m", "semi_minor_m", "angle_deg", "whirl"],
                               [(s, o["semi_major_m"], o["semi_minor_m"], o["angle_deg"], o["whirl"])
                                for s, o in orbits.items()]))
    return out


def write_static(result, model, path) -> Path:
    """Static deflection per node: y [m], u (x) and w (z) [m], theta and psi [rad]."""
    q = result.displacement
    rows = [(k + 1, model.y[k], q[4 * k], q[4 * k + 1], q[4 * k + 2], q[4 * k + 3]) for k in range(model.n_nodes)]
    return write_table(path, ["node", "y_m", "x_m", "z_m", "theta_rad", "psi_rad"], rows)


def write_time_response(result, path) -> Path:
    """Time traces of a :class:`~rotor_model.results.TimeResponse`: time [s] and each channel [m]."""
    names = list(result.channels)
    rows = ([t, *(result.channels[k][i] for k in names)] for i, t in enumerate(result.time))
    return write_table(path, ["time_s"] + [f"{k}_m" for k in names], rows)


def write_stability(result, path, curve=None) -> Path:
    """Threshold speed [rpm] (and, if given, the least damping ratio over speed: ``(speeds_rad_s, zeta)``)."""
    if curve is None:
        rows = [(rad_s_to_rpm(result.threshold_speed), result.frequency_hz, result.whirl)]
        return write_table(path, ["threshold_speed_rpm", "frequency_hz", "whirl"], rows)
    sp, z = curve
    return write_table(path, ["speed_rpm", "least_damping_ratio"], [(rad_s_to_rpm(s), zz) for s, zz in zip(sp, z)])


def write_ply_table(section, path) -> Path:
    """SHBT ply table of a :class:`~rotor_model.laminate.LaminateSection` (SI: m, Pa, s, m^4, m^2)."""
    rows = [(r.index, r.angle_deg, r.material, r.r_in, r.r_out, r.E_y, r.G_xtheta, r.eta_y, r.I, r.S)
            for r in section.rows]
    return write_table(path, ["ply", "angle_deg", "material", "r_in_m", "r_out_m", "E_y_pa", "G_xtheta_pa",
                              "eta_y_s", "I_m4", "S_m2"], rows)


# ----- model updating ---------------------------------------------------------------------------------------------
def _g(v, fmt="{:.6g}"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    f = float(v)
    return fmt.format(f) if math.isfinite(f) else ("inf" if f > 0 else "nan")


def write_update_report_md(doc: dict, path) -> Path:
    """Markdown report of a model update (``onboard-rotor update``): the parameter table (initial, updated,
    relative std, identifiable) and the residual per record before and after, from the JSON report ``doc``."""
    st = doc.get("stats", {})
    ob = doc["objective"]
    lines = ["# Model update report", "",
             f"- measurement set: `{doc.get('set', '-')}`",
             f"- baseline rig: `{doc.get('baseline_rig', '-')}`",
             f"- command: `{doc.get('command', '-')}`",
             f"- objective: {ob['definition']}",
             f"- J: {_g(ob['initial'])} (initial) -> {_g(ob['final'])} (updated)",
             f"- differential evolution: {st.get('generations', '-')} generations, popsize {st.get('popsize', '-')}, "
             f"seed {st.get('seed', '-')}, {st.get('nfev', '-')} evaluations, {_g(st.get('wall_s'), '{:.1f}')} s "
             f"({st.get('de_message', '')})", ""]
    for n in st.get("notes", []) or []:
        lines.append(f"- note: {n}")
    lim = st.get("rel_std_limit", 0.25)
    lines += ["## Parameters", "",
              f"Relative std from the sensitivities at the optimum (1 sigma); identifiable = relative std <= {lim:g}.",
              "", "| parameter | initial | updated | change | relative std | identifiable | max. correlation |",
              "|---|---:|---:|---:|---:|:---:|---:|"]
    for name, p in doc["parameters"].items():
        ch = (p["updated"] - p["initial"]) / p["initial"] if p["initial"] else float("nan")
        lines.append(f"| `{name}` | {_g(p['initial'])} | {_g(p['updated'])} | {_g(100 * ch, '{:+.1f}')} % | "
                     f"{_g(p['relative_std'], '{:.3g}')} | {_g(p['identifiable'])} | "
                     f"{_g(p['max_correlation'], '{:.2f}')} |")
    rp = doc["residuals_per_record"]
    lines += ["", "## Residual per record", "", "Mean-square residual in noise units (1 = at the noise level).", "",
              "| record | before | after |", "|---|---:|---:|"]
    for rid in rp["initial"]:
        lines.append(f"| `{rid}` | {_g(rp['initial'][rid])} | {_g(rp['final'].get(rid))} |")
    figs = doc.get("figures", [])
    if figs:
        lines += ["", "## Figures", ""]
        lines += [f"![{Path(f).stem}]({Path(f).name})" for f in figs]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p
