"""Figures from result objects (pipeline: solvers -> results -> **plotting**; optional dependency).

Every function takes result objects (and, where geometry is needed, the assembled model), returns a
:class:`matplotlib.figure.Figure` and never shows or saves it; :func:`save` writes a PNG. matplotlib is imported
lazily with the non-interactive Agg backend, so importing :mod:`rotor_model` never imports matplotlib.
Results are SI; figures convert to readable units at this edge (rpm, mm, Hz), and every axis
label says which.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .units import rad_s_to_rpm

__all__ = ["campbell_figure", "modal_figure", "frf_figure", "orbit_figure", "time_figure", "static_figure",
           "ply_table_figure", "stability_figure", "scenario_figure", "unbalance_time_figure",
           "update_frf_figure", "update_orbit_figure", "update_time_figure", "residual_spectrum_figure",
           "frf_residual_figure", "save"]

#: line styles of the model-updating overlays: measured, initial model, updated model
_UPDATE_STYLES = (("measured", dict(color="0.55", lw=1.6)), ("initial model", dict(color="tab:blue", lw=0.9, ls="--")),
                  ("updated model", dict(color="tab:red", lw=0.9)))

_WHIRL_COLOURS = {"forward": "tab:red", "backward": "tab:blue", "planar": "tab:gray"}


def _figure(figsize, **adjust):
    """A pyplot-free Figure (rendered by the Agg canvas when saved); selects Agg if pyplot is not in use.

    Margins are fixed with ``subplots_adjust`` (a layout engine doubles the drawing time of these figures).
    """
    import sys

    from .errors import require
    matplotlib = require("matplotlib", "plots")
    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize)
    fig.subplots_adjust(**{"left": 0.1, "right": 0.95, "bottom": 0.11, "top": 0.9, **adjust})
    return fig


def _pct(z: float) -> str:
    """Damping ratio as a percentage with 2 decimals, without a '-0.00' for round-off."""
    v = 100.0 * float(z)
    return f"{v if abs(v) >= 5e-3 else 0.0:.2f}"


def save(fig, path, dpi: int = 120) -> Path:
    """Save ``fig`` as PNG to ``path`` (parent directories created) and return the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    return p


def _station_marks(ax, model, stations):
    for name, node in stations.items():
        y = model.y[node - 1]
        ax.axvline(y, color="0.8", lw=0.8, zorder=0)
        ax.annotate(name, (y, 1.0), xycoords=("data", "axes fraction"), ha="center", va="bottom", fontsize=8)


def campbell_figure(result, *, title: str = "Campbell diagram"):
    """Damped frequencies [Hz] vs speed [rpm], markers coloured by whirl, the 1X line and critical speeds."""
    fig = _figure((7.5, 5.0))
    ax = fig.add_subplot()
    rpm = rad_s_to_rpm(result.speeds)
    F, W = result.frequency_hz, result.whirl_ratio
    for m in range(F.shape[1]):
        ax.plot(rpm, F[:, m], color="0.55", lw=0.8)
        fw = W[:, m] > 0.01
        bw = W[:, m] < -0.01
        ax.plot(rpm[fw], F[fw, m], "^", ms=3.5, color=_WHIRL_COLOURS["forward"],
                label="forward" if m == 0 else None)
        ax.plot(rpm[bw], F[bw, m], "v", ms=3.5, color=_WHIRL_COLOURS["backward"],
                label="backward" if m == 0 else None)
    orders = sorted({c["order"] for c in result.critical_speeds} | {1.0})
    for o in orders:
        ax.plot(rpm, o * result.speeds / (2 * np.pi), "k--", lw=1.0, label=f"{o:g}X")
    for c in result.critical_speeds:
        ax.plot(c["speed_rpm"], c["frequency_hz"], "o", mfc="none", mec="k", ms=8)
        ax.annotate(f"{c['speed_rpm']:.0f} rpm\n({c['whirl'][0].upper()})", (c["speed_rpm"], c["frequency_hz"]),
                    textcoords="offset points", xytext=(6, -18), fontsize=7)
    top = np.nanmax(F) if np.isfinite(F).any() else 1.0
    ax.set_ylim(0, 1.05 * top)
    ax.set_xlim(rpm[0], rpm[-1])
    ax.set_xlabel("rotor speed [rpm]")
    ax.set_ylabel("damped natural frequency [Hz]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def modal_figure(result, model, *, n_modes: int = 6, stations: dict | None = None, title: str | None = None):
    """Mode shapes (real part of u and w along the shaft, normalised to unit peak) of the first ``n_modes``."""
    n = min(n_modes, result.eigenvalues.size)
    cols = 3 if n > 4 else max(n, 1)
    rows = max(1, int(np.ceil(n / cols)))
    fig = _figure((3.6 * cols, 2.7 * rows + 0.4), left=0.06, right=0.98, bottom=0.1, top=0.84,
                  hspace=0.75, wspace=0.25)
    y = model.y
    for k in range(n):
        ax = fig.add_subplot(rows, cols, k + 1)
        s = result.modes[:, k]
        ax.plot(y, s[0::4].real, "-", color="tab:green", label="x (Re)")
        ax.plot(y, s[1::4].real, "-", color="tab:purple", label="z (Re)")
        ax.plot(y, s[0::4].imag, ":", color="tab:green", lw=0.8, label="x (Im)")
        ax.plot(y, s[1::4].imag, ":", color="tab:purple", lw=0.8, label="z (Im)")
        ax.axhline(0, color="k", lw=0.5)
        if stations:
            _station_marks(ax, model, stations)
        ax.set_title(f"mode {k + 1}: {result.damped_frequency_hz[k]:.2f} Hz, zeta {_pct(result.damping_ratio[k])} %,"
                     f" {result.whirl[k]}", fontsize=8, pad=12)
        ax.set_xlabel("y [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=6)
    fig.suptitle(title or f"Mode shapes at {rad_s_to_rpm(result.speed):.0f} rpm", fontsize=10)
    return fig


def frf_figure(result, *, channels=None, title: str | None = None):
    """FRF magnitude (log scale, m/N) and phase [deg] vs frequency [Hz] for each response channel."""
    fig = _figure((7.5, 6.0), left=0.12, top=0.93, hspace=0.15)
    a1 = fig.add_subplot(2, 1, 1)
    a2 = fig.add_subplot(2, 1, 2, sharex=a1)
    f = result.frequency_hz
    for k in channels or result.responses:
        h = np.asarray(result.responses[k])
        mag = np.abs(h)
        if not np.any(mag > 0):
            continue
        a1.semilogy(f, np.where(mag > 0, mag, np.nan), label=k)
        a2.plot(f, np.degrees(np.angle(h)), label=k)
    st, d = result.excitation
    a1.tick_params(labelbottom=False)
    a1.set_ylabel("|H| [m/N]")
    a1.set_title(title or f"Receptance, force at {st} {d}, {rad_s_to_rpm(result.speed):.0f} rpm")
    a1.grid(alpha=0.3, which="both")
    a1.legend(fontsize=8)
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [Hz]")
    a2.set_yticks([-180, -90, 0, 90, 180])
    a2.grid(alpha=0.3)
    return fig


def orbit_figure(result, pairs: dict, *, title: str | None = None):
    """Steady 1X unbalance orbits (ellipses, mm) about the static position at each station.

    ``pairs``: station -> (x channel name, z channel name) of ``result``.
    """
    n = max(len(pairs), 1)
    fig = _figure((3.8 * n, 4.0), left=0.1, right=0.97, top=0.84, wspace=0.35)
    t = np.linspace(0.0, 2 * np.pi, 181)
    for i, (station, (cx, cz)) in enumerate(pairs.items()):
        ax = fig.add_subplot(1, n, i + 1)
        X, Z = result.complex_amplitude[cx], result.complex_amplitude[cz]
        x0, z0 = result.static.get(cx, 0.0), result.static.get(cz, 0.0)
        x = 1e3 * (x0 + np.real(X * np.exp(1j * t)))
        z = 1e3 * (z0 + np.real(Z * np.exp(1j * t)))
        ax.plot(x, z, "-", color="tab:red")
        ax.plot(x[0], z[0], "o", color="tab:red", ms=4)          # t = 0 (key-phasor)
        ax.plot(x[8], z[8], ">", color="tab:red", ms=4)          # shows the sense of whirl
        ax.plot(1e3 * x0, 1e3 * z0, "k+")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("z [mm]")
        ax.set_title(f"{station}: |x| {1e3 * abs(X):.3f} mm, |z| {1e3 * abs(Z):.3f} mm", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"1X unbalance orbits at {rad_s_to_rpm(result.speed):.0f} rpm (+ static sag)", fontsize=10)
    return fig


def time_figure(result, *, title: str | None = None):
    """Time traces of every channel of a :class:`~rotor_model.results.TimeResponse` (mm vs s)."""
    names = list(result.channels)
    fig = _figure((8.0, 1.8 * max(len(names), 1) + 0.6), left=0.12, top=0.93, hspace=0.25)
    ax0 = None
    for i, k in enumerate(names):
        ax = fig.add_subplot(len(names), 1, i + 1, sharex=ax0)
        ax0 = ax0 or ax
        ax.plot(result.time, 1e3 * np.asarray(result.channels[k]), lw=0.8)
        ax.set_ylabel(f"{k} [mm]", fontsize=8)
        ax.tick_params(labelbottom=(i == len(names) - 1))
        ax.grid(alpha=0.3)
    if ax0 is not None:
        fig.axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or f"Time response at {rad_s_to_rpm(result.speed):.0f} rpm (relative to the base)", fontsize=10)
    return fig


def static_figure(result, model, *, stations: dict | None = None, title: str | None = None):
    """Static deflection along the shaft: z (sag) and x [mm] vs y [m]."""
    fig = _figure((7.5, 4.0), top=0.86)
    ax = fig.add_subplot()
    q = result.displacement
    ax.plot(model.y, 1e3 * q[1::4], "o-", ms=3, label="z (vertical)")
    ax.plot(model.y, 1e3 * q[0::4], "s-", ms=2, label="x (horizontal)")
    if stations:
        _station_marks(ax, model, stations)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("y [m]")
    ax.set_ylabel("static deflection [mm]")
    ax.set_title(title or "Static deflection under gravity", pad=14)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def ply_table_figure(section, *, title: str = "SHBT ply table"):
    """Axial modulus E_y per ply [GPa] (bars, annotated with the ply angle) and its share of EI."""
    fig = _figure((8.0, 4.0), right=0.9)
    ax = fig.add_subplot()
    rows = section.rows
    idx = [r.index for r in rows]
    ax.bar(idx, [r.E_y / 1e9 for r in rows], color=["tab:orange" if r.material != "ud" else "tab:blue"
                                                     for r in rows])
    for r in rows:
        lab = "0/90" if r.material != "ud" else f"{r.angle_deg:g}"
        ax.annotate(lab, (r.index, r.E_y / 1e9), ha="center", va="bottom", fontsize=7)
    ax2 = ax.twinx()
    ax2.plot(idx, [100 * r.E_y * r.I / section.EI for r in rows], "k.-", lw=0.8)
    ax2.set_ylabel("share of EI [%]")
    ax.set_xlabel("ply (1 = innermost)")
    ax.set_ylabel("E_y [GPa]")
    ax.set_title(f"{title}: EI = {section.EI:.2f} N m^2, kappa GS = {section.GS_shear:.4g} N, "
                 f"beta = {section.beta_eff:.3g} s", fontsize=9)
    return fig


def stability_figure(result, speeds, least_damping, *, title: str = "Internal-damping stability"):
    """Least modal damping ratio vs speed [rpm] with the threshold speed marked."""
    fig = _figure((7.0, 4.0), left=0.12)
    ax = fig.add_subplot()
    rpm = rad_s_to_rpm(np.asarray(speeds))
    ax.plot(rpm, 100 * np.asarray(least_damping), "o-", ms=3)
    ax.axhline(0, color="k", lw=0.6)
    if np.isfinite(result.threshold_speed):
        ax.axvline(rad_s_to_rpm(result.threshold_speed), color="tab:red", ls="--",
                   label=f"threshold {rad_s_to_rpm(result.threshold_speed):.0f} rpm ({result.frequency_hz:.1f} Hz, "
                         f"{result.whirl})")
        ax.legend(fontsize=8)
    ax.set_xlabel("rotor speed [rpm]")
    ax.set_ylabel("least damping ratio [%]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return fig


_BASE_LABELS = {"x": "x0 [m]", "y": "y0 [m]", "z": "z0 [m]", "rx": "about x_s [rad]", "ry": "about y_s [rad]",
                "rz": "about z_s [rad]"}


def scenario_figure(time, disks: dict, base_time, base: dict, *, induced: dict | None = None,
                    title: str | None = None):
    """A base-excitation case laid out as the study's Figs. 9-12: one panel per disk with the x_s and z_s traces
    [mm], then the base motion (translations [m] on the left axis, rotations [rad] on a right axis).

    ``disks``: station -> (x trace, z trace) [m] sampled at ``time`` [s]; ``base``: axis name (``x``, ``z``, ``rx``,
    ``rz`` ...) -> base displacement or angle sampled at ``base_time``; ``induced`` (optional, like ``disks``): the
    base-induced part of the response, drawn darker on top.
    """
    n = len(disks) + 1
    fig = _figure((8.0, 2.2 * n + 0.6), left=0.11, right=0.88, top=0.93, bottom=0.08, hspace=0.3)
    letters = "abcdefgh"
    ax0 = None
    for i, (st, (x, z)) in enumerate(disks.items()):
        ax = fig.add_subplot(n, 1, i + 1, sharex=ax0)
        ax0 = ax0 or ax
        ax.plot(time, 1e3 * np.asarray(x), lw=0.6, color="tab:blue", label="x_s")
        ax.plot(time, 1e3 * np.asarray(z), lw=0.6, color="tab:red", label="z_s", alpha=0.8)
        if induced is not None and st in induced:
            xi, zi = induced[st]
            ax.plot(time, 1e3 * np.asarray(xi), lw=0.8, color="navy", label="x_s base-induced")
            ax.plot(time, 1e3 * np.asarray(zi), lw=0.8, color="darkred", label="z_s base-induced")
        ax.set_ylabel(f"{st} [mm]")
        ax.set_title(f"({letters[i]}) disk {st}: displacement relative to the base, minus the equilibrium at t = 0",
                     fontsize=8)
        ax.tick_params(labelbottom=False)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    ax = fig.add_subplot(n, 1, n, sharex=ax0)
    trans = {k: v for k, v in base.items() if len(k) == 1}
    rots = {k: v for k, v in base.items() if len(k) == 2}
    colours = {"x": "tab:blue", "y": "tab:green", "z": "tab:red", "rx": "tab:cyan", "ry": "tab:olive",
               "rz": "tab:purple"}
    lines = []
    for k, v in trans.items():
        lines += ax.plot(base_time, v, lw=0.8, color=colours[k], label=_BASE_LABELS[k])
    ax.set_ylabel("translation [m]" if trans else "")
    if rots:
        axr = ax.twinx() if trans else ax
        for k, v in rots.items():
            lines += axr.plot(base_time, v, lw=0.8, color=colours[k], label=_BASE_LABELS[k],
                              ls="--" if trans else "-")
        axr.set_ylabel("rotation [rad]")
        if axr is not ax:  # translations (short impacts) drawn on top of the dense rotation trace
            ax.set_zorder(axr.get_zorder() + 1)
            ax.patch.set_visible(False)
    ax.legend(lines, [ln.get_label() for ln in lines], fontsize=7, loc="upper right")
    ax.set_title(f"({letters[n - 1]}) base motion", fontsize=8)
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


# ----- model updating ---------------------------------------------------------------------------------------------
def _styles(labels):
    if labels is None:
        return _UPDATE_STYLES
    return tuple((lab, st) for lab, (_, st) in zip(labels, _UPDATE_STYLES))


def update_frf_figure(frequency_hz, measured: dict, initial: dict, updated: dict, *, title: str = "FRF",
                      labels=None):
    """Measured, initial-model and updated-model receptances: magnitude (log, m/N) and phase [deg] vs frequency
    [Hz], one column per channel. Each argument maps channel name -> complex array on ``frequency_hz``."""
    names = list(measured)
    n = max(len(names), 1)
    fig = _figure((3.2 * n + 0.8, 5.6), left=0.07, right=0.98, top=0.88, bottom=0.1, hspace=0.12, wspace=0.3)
    f = np.asarray(frequency_hz)
    for j, ch in enumerate(names):
        a1 = fig.add_subplot(2, n, j + 1)
        a2 = fig.add_subplot(2, n, n + j + 1, sharex=a1)
        for (label, style), src in zip(_styles(labels), (measured, initial, updated)):
            h = np.asarray(src[ch])
            mag = np.abs(h)
            a1.semilogy(f, np.where(mag > 0, mag, np.nan), label=label, **style)
            a2.plot(f, np.degrees(np.angle(h)), **style)
        a1.set_title(ch, fontsize=9)
        a1.tick_params(labelbottom=False, labelsize=7)
        a2.tick_params(labelsize=7)
        a1.grid(alpha=0.3, which="both")
        a2.grid(alpha=0.3)
        a2.set_yticks([-180, -90, 0, 90, 180])
        a2.set_xlabel("frequency [Hz]", fontsize=8)
        if j == 0:
            a1.set_ylabel("|H| [m/N]", fontsize=8)
            a2.set_ylabel("phase [deg]", fontsize=8)
            a1.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def update_orbit_figure(measured: dict, initial: dict, updated: dict, pairs: dict, *, title: str = "Orbits",
                        labels=None):
    """Measured vs initial vs updated orbits (x vs z, mm, means removed) per station.

    ``pairs``: station -> (x channel, z channel); the dicts map channel name -> displacement array [m].
    """
    n = max(len(pairs), 1)
    fig = _figure((3.8 * n, 4.2), left=0.1, right=0.97, top=0.84, wspace=0.35)
    for i, (station, (cx, cz)) in enumerate(pairs.items()):
        ax = fig.add_subplot(1, n, i + 1)
        for (label, style), src in zip(_styles(labels), (measured, initial, updated)):
            x = np.asarray(src[cx], dtype=float)
            z = np.asarray(src[cz], dtype=float)
            ax.plot(1e3 * (x - x.mean()), 1e3 * (z - z.mean()), label=label, **style)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{cx} [mm]")
        ax.set_ylabel(f"{cz} [mm]")
        ax.set_title(station, fontsize=9)
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def update_time_figure(time_s, measured: dict, initial: dict, updated: dict, *, title: str = "Time traces"):
    """Measured vs initial vs updated time traces (mm, means removed) per channel over ``time_s`` [s]."""
    names = list(measured)
    fig = _figure((8.0, 1.7 * max(len(names), 1) + 0.7), left=0.12, top=0.92, hspace=0.25)
    t = np.asarray(time_s)
    ax0 = None
    for i, k in enumerate(names):
        ax = fig.add_subplot(len(names), 1, i + 1, sharex=ax0)
        ax0 = ax0 or ax
        for (label, style), src in zip(_UPDATE_STYLES, (measured, initial, updated)):
            y = np.asarray(src[k], dtype=float)
            ax.plot(t, 1e3 * (y - y.mean()), label=label, **style)
        ax.set_ylabel(f"{k} [mm]", fontsize=8)
        ax.tick_params(labelbottom=(i == len(names) - 1))
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7, ncol=3, loc="upper right")
    if ax0 is not None:
        fig.axes[-1].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    return fig


def unbalance_time_figure(time, traces: dict, steady_time, steady: dict, *, title: str | None = None):
    """Unbalance response as the study's Fig. 8: per probe, the time trace [mm] (left) and its last 0.25 s with
    the steady 1X solution (+ static sag) overlaid (right). ``traces``/``steady``: channel -> values [m]."""
    names = list(traces)
    fig = _figure((9.0, 1.7 * max(len(names), 1) + 0.7), left=0.09, right=0.97, top=0.92, hspace=0.35,
                  wspace=0.25)
    t = np.asarray(time)
    tail = t >= (t[-1] - 0.25)
    for i, k in enumerate(names):
        a = fig.add_subplot(len(names), 2, 2 * i + 1)
        a.plot(t, 1e3 * np.asarray(traces[k]), lw=0.5)
        a.set_ylabel(f"{k} [mm]", fontsize=8)
        a.grid(alpha=0.3)
        b = fig.add_subplot(len(names), 2, 2 * i + 2)
        b.plot(t[tail], 1e3 * np.asarray(traces[k])[tail], lw=1.5, label="FMU (time)")
        b.plot(steady_time, 1e3 * np.asarray(steady[k]), "k--", lw=0.8, label="steady 1X (frequency domain)")
        b.grid(alpha=0.3)
        if i == 0:
            b.legend(fontsize=7, loc="upper right")
        if i == len(names) - 1:
            a.set_xlabel("time [s]")
            b.set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def _residual_panels(frequency_hz, curves: dict, *, floor: float, ylabel: str, title: str, height: float,
                     decorate=None, title_pad: float = 4.0):
    """One log-scale panel per channel of residual curves in noise units. ``curves``: label -> {channel ->
    array}; ``decorate(ax, f)`` adds marks to each panel."""
    labels = list(curves)
    chans = list(next(iter(curves.values())))
    n = max(len(chans), 1)
    fig = _figure((3.2 * n + 0.8, height), left=0.07, right=0.98, top=0.82, bottom=0.16, wspace=0.3)
    f = np.asarray(frequency_hz)
    for j, ch in enumerate(chans):
        ax = fig.add_subplot(1, n, j + 1)
        for lab, c in zip(labels, ("tab:blue", "tab:red", "tab:green")):
            ax.semilogy(f, np.maximum(np.asarray(curves[lab][ch]), floor), color=c, lw=0.8, label=lab)
        if decorate is not None:
            decorate(ax, f)
        ax.set_xlabel("frequency [Hz]", fontsize=8)
        ax.set_title(ch, fontsize=9, pad=title_pad)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3, which="both")
        if j == 0:
            ax.set_ylabel(ylabel, fontsize=8)
            ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def residual_spectrum_figure(frequency_hz, spectra: dict, rotation_hz: float, *, n_harmonics: int = 6,
                             title: str = "Residual spectrum"):
    """Amplitude spectra of residuals (measured - model) in noise units, one panel per channel, with the
    harmonics 1X..nX of the rotation frequency marked. ``spectra``: label -> {channel -> amplitude array}."""
    def marks(ax, f):
        for k in range(1, n_harmonics + 1):
            if k * rotation_hz <= f[-1]:
                ax.axvline(k * rotation_hz, color="0.6", lw=0.6, ls=":")
                ax.text(k * rotation_hz, 1.0, f"{k}X", fontsize=6, transform=ax.get_xaxis_transform(),
                        ha="center", va="bottom")
        ax.set_xlim(0, min(f[-1], (n_harmonics + 1) * rotation_hz))
    return _residual_panels(frequency_hz, spectra, floor=1e-6, ylabel="residual amplitude [noise sigma]",
                            title=title, height=3.4, decorate=marks, title_pad=12.0)


def frf_residual_figure(frequency_hz, residuals: dict, *, title: str = "FRF residual"):
    """|measured - model| / sigma per frequency line, one panel per channel, with the noise level (1) marked.
    ``residuals``: label -> {channel -> array}."""
    return _residual_panels(frequency_hz, residuals, floor=1e-3, ylabel="|residual| [noise sigma]", title=title,
                            height=3.2, decorate=lambda ax, f: ax.axhline(1.0, color="0.3", lw=0.8, ls="--"))
