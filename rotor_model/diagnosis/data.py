"""Measured records reduced to what the diagnosis compares: FRFs with their noise model, and runs reduced to
harmonics 1X..NX by a joint least-squares fit (pipeline: measurements -> **data reduction** -> engine).

Runs: y(t) = c + sum_{n=1..n_fit} (a_n cos n phi(t) + b_n sin n phi(t)) + e(t) fitted jointly (one fit per
channel: single-frequency fits leak when the window is not an integer number of revolutions), with the one-sided
complex amplitude Y_n = a_n - i b_n so that y = Re(Y_n e^{i n phi}). phi(t) is the rotor angle: speed_rpm x t
unless the speed estimated from the probe signals (offset and linear drift, :mod:`speed`) differs significantly
from it. The mean c is a free probe offset (the format says means carry no information unless ``dc_valid``), so
it is never compared. The standard deviation of a_n and b_n is sigma_ch sqrt(diag((X^T X)^-1)) with sigma_ch the
record's ``noise_std`` or, if absent, the residual RMS of e(t) per channel (:func:`noise.time_noise`), plus the
phase uncertainty of an estimated speed in quadrature. Harmonics above N (``n_fit`` > N) are fitted only so that they do not leak into 1X..NX; so are the run's
non-synchronous tones (ball-pass lines; :mod:`tones`), found by a search over frequency and fitted jointly with
the harmonics (the harmonics' std then from the joint design). What is left in e(t) beyond the noise is reported
as non-synchronous content.

FRFs: noise std per line sigma = sqrt(floor^2 + (p |H|)^2) per channel, estimated from the data
(:mod:`noise`), or the record's ``noise_std`` (white) when the file gives it.

Comparison scale: sqrt(sigma^2 + (rho |data|)^2) per number, with rho the model-form tolerance, calibrated on the
records per record kind (:func:`selection.calibrate_tolerance`) above a floor of 3e-4: the diagnosis does not
claim discrepancies below 0.03 % of the signal. What a different discretisation of the same
physics leaves is below that: 33 vs 66 elements change the 1X by 5e-9 and the FRFs by 2e-6 of their peak;
time integration with a first-order-hold step h attenuates a harmonic at w by (w h)^2 / 12, 5.6e-5 for 1X at
992 rpm and h = 0.25 ms (the battery's truths). Data simulated with coarser steps need a larger tolerance:
h = 1 ms gives 9e-4 at 1X and 3.6e-3 at 2X (``--model-tolerance 2e-3``). The harmonic estimates themselves are
far more precise (sigma sqrt(2/N) = 1.6 % of the sample noise for 8000 samples), so without this floor a
0.01 % model-form difference would read as new physics.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import AnalysisError
from ..measurements import MeasurementSet
from .noise import FrfNoise, band_check, estimate_frf_noise, time_noise, uniform_frf_noise
from .speed import SpeedEstimate, estimate_speed, harmonic_fit_phase, harmonic_std
from .tones import find_tones

DEFAULT_MODEL_TOLERANCE = 3e-4


def harmonic_fit(t, Y, speed, n_fit):
    """Joint fit of mean + n = 1..n_fit harmonics per row of Y at the rotor angle speed x t: (amplitudes
    (n_ch, n_fit) complex, std of the real/imaginary parts (n_fit,) per unit noise, residual (n_ch, n_t)).
    :func:`speed.harmonic_fit_phase` takes the rotor angle phi(t) itself."""
    return harmonic_fit_phase(speed * np.asarray(t, float), Y, n_fit)


@dataclass(frozen=True, eq=False)
class FrfItem:
    id: str
    station: str
    direction: str
    in_dof: int
    names: tuple
    out_dofs: tuple
    f: np.ndarray
    data: np.ndarray             #: (n_ch, n_f) complex
    sigma: np.ndarray            #: (n_ch, n_f) noise std of the real/imaginary part at each line
    noise: FrfNoise = None       #: the noise model sigma^2 = floor^2 + (p |H|)^2 per channel
    noise_source: str = ""       #: "noise_std" (the file's) or "estimated" (from the data's roughness)
    noise_bands: tuple = ()      #: (band edges Hz, (n_ch, n_bands) roughness / model noise): the model's check

    @property
    def sigma_level(self):
        """One number for the record: RMS of sigma over channels and lines."""
        return float(np.sqrt(np.mean(self.sigma ** 2)))

    def noise_summary(self):
        """The noise model for the report: source, per-channel floor and p with standard errors, band check."""
        out = {"source": self.noise_source, "rms_sigma": self.sigma_level,
               "channels": self.noise.as_dict(self.names) if self.noise is not None else {}}
        if self.noise_bands:
            edges, r = self.noise_bands
            out["band_edges_hz"] = [float(e) for e in edges]
            out["band_ratio"] = {n: [None if not np.isfinite(v) else float(v) for v in r[i]]
                                 for i, n in enumerate(self.names)}
        return out

    @property
    def n_data(self):
        return 2 * self.data.size


@dataclass(frozen=True, eq=False)
class RunItem:
    id: str
    speed: float                 #: rad/s
    speed_rpm: float
    names: tuple
    out_dofs: tuple
    t: np.ndarray
    y: np.ndarray                #: (n_ch, n_t) measured, window used
    amp: np.ndarray              #: (n_ch, n_fit) complex harmonic amplitudes
    std: np.ndarray              #: (n_ch, n_fit) std of their real/imaginary parts [m]
    sigma_t: float               #: RMS over channels of the per-channel noise
    residual: np.ndarray         #: (n_ch, n_t) after the harmonic fit
    harmonics: int               #: N compared
    sigma_ch: np.ndarray = None  #: (n_ch,) noise std per channel (the file's noise_std, else residual RMS)
    noise_source: str = ""       #: "noise_std" or "residual"
    speed_estimate: SpeedEstimate = None   #: speed from the data (used for the fit when ``.used``)
    phi: np.ndarray = None       #: (n_t,) rotor angle the harmonics were fitted at [rad]
    std_noise: np.ndarray = None  #: (n_ch, n_fit) the noise part of ``std`` alone (without the speed's phase part)
    tones: tuple = ()            #: non-synchronous lines fitted beside the harmonics (:class:`tones.Tone`)

    @property
    def phase_free(self) -> bool:
        """The run's rotor-angle origin is uncertain: its speed differs significantly from the nominal
        (``speed_estimate.used``), so the angle at the window, extrapolated back to the keyphasor mark, depends on
        a speed history the record does not hold. The engine then fits a rotor-angle offset for the run
        (:meth:`engine.Problem.predict`) and compares with ``std_noise``."""
        return self.speed_estimate is not None and self.speed_estimate.used

    @property
    def std_compared(self):
        """(n_ch, harmonics) std of the compared amplitudes: the noise part alone where the engine fits the
        rotor-angle offset (the speed's phase part is then a fitted parameter, not noise), else ``std``."""
        return (self.std_noise if self.phase_free else self.std)[:, :self.harmonics]

    def speed_summary(self):
        """Speed and drift for the report (nominal, estimated, offset, drift over the window, used or not)."""
        return None if self.speed_estimate is None else self.speed_estimate.as_dict()

    @property
    def data(self):
        return self.amp[:, :self.harmonics]

    @property
    def n_data(self):
        return 2 * self.data.size


def reduce_set(mset: MeasurementSet, model, *, harmonics: int = 3, n_fit: int = 6, estimate_speeds: bool = True):
    """(frf items, run items, skipped [(id, reason)]) of a measurement set against an assembled model.

    FRF noise: the record's ``noise_std`` (white) if given, else the model floor^2 + (p |H|)^2 per channel fitted
    from the data (:mod:`noise`). Runs: the speed and its drift estimated from the probe signals
    (:mod:`speed`; used when it differs significantly from ``speed_rpm``), the harmonics fitted at that rotor
    angle, ``RunItem.speed`` the estimated speed at the window centre (the forward model's speed); the noise per
    channel from ``noise_std`` or the residual."""
    frfs, runs, skipped = [], [], []
    for rec in mset.records:
        if hasattr(rec, "frequency_hz"):
            if rec.speed_rpm != 0:
                skipped.append((rec.id, f"FRF at {rec.speed_rpm} rpm: the diagnosis uses impact FRFs at rest"))
                continue
            names = tuple(rec.channels)
            out = tuple(model.station_dof(n[:-1], n[-1]) for n in names)
            data = np.array([rec.channels[n] for n in names])
            f = np.asarray(rec.frequency_hz, float)
            nm, src, bands, sig = _frf_noise(data, f, rec.noise_std)
            frfs.append(FrfItem(rec.id, rec.station, rec.direction, model.station_dof(rec.station, rec.direction),
                                names, out, f, data, sig, nm, src, bands))
        else:
            if rec.base_motion is not None and not rec.base_motion.is_zero:
                skipped.append((rec.id, "base motion: the diagnosis uses fixed-base constant-speed runs"))
                continue
            if not rec.speed_rpm > 0:
                skipped.append((rec.id, "speed 0: no synchronous content"))
                continue
            names = tuple(rec.channels)
            out = tuple(model.station_dof(n[:-1], n[-1]) for n in names)
            t = np.asarray(rec.time_s, float)
            keep = np.ones(t.size, bool) if rec.steady else t >= t[0] + 0.5 * (t[-1] - t[0])
            t = t[keep]
            Y = np.array([np.asarray(rec.channels[n], float)[keep] for n in names])
            w = rec.speed_rad_s
            revs = w * (t[-1] - t[0]) / (2 * np.pi)
            if revs < 4 or t.size < 4 * (2 * n_fit + 1):
                skipped.append((rec.id, f"window of {revs:.1f} revolutions / {t.size} samples: too short for a "
                                        f"harmonic fit (>= 4 revolutions)"))
                continue
            est = estimate_speed(t, Y, w, n_fit=min(n_fit, 3)) if estimate_speeds else None
            phi = est.phi(t) if est is not None else w * t
            # non-synchronous lines (ball-pass tones...), fitted beside the harmonics so that they do not leak
            # into them (:mod:`tones`); the speed is estimated again with them when there are any
            tones = find_tones(t, phi, Y, n_fit, harmonics,
                               np.full(len(names), float(rec.noise_std)) if rec.noise_std else None)
            omegas = [2 * np.pi * tn.hz for tn in tones]
            if omegas and est is not None:
                est = estimate_speed(t, Y, w, n_fit=min(n_fit, 3), tones=omegas)
                phi = est.phi(t)
            amp, std1, resid = harmonic_fit_phase(phi, Y, n_fit, t=t, tones=omegas)
            if rec.noise_std:
                sig_ch, src = np.full(len(names), float(rec.noise_std)), "noise_std"
            else:
                sig_ch, src = time_noise(resid, 2 * n_fit + 1 + 2 * len(omegas)), "residual"
            std_noise = np.broadcast_to(std1, amp.shape) * sig_ch[:, None]
            std = harmonic_std(std1, sig_ch, amp, est) if est is not None else std_noise
            w_fit = est.speed if (est is not None and est.used) else w
            runs.append(RunItem(rec.id, w_fit, float(rec.speed_rpm), names, out, t, Y, amp, std,
                                float(np.sqrt(np.mean(sig_ch ** 2))), resid, harmonics, sig_ch, src, est, phi,
                                std_noise, tuple(tones)))
    if not frfs and not runs:
        raise AnalysisError("measurement set: no record the diagnosis can use (impact FRFs at rest, fixed-base "
                            "runs at constant speed); skipped: " + "; ".join(f"{i}: {r}" for i, r in skipped))
    return frfs, runs, skipped


HALVES = ("a", "b")


def split_lines(frfs) -> list:
    """Each FRF as two records of alternate frequency lines, ``<id>.a`` (lines 0, 2, 4, ...) and ``<id>.b`` (lines
    1, 3, 5, ...), in the order of ``frfs``. The diagnosis holds out halves, not whole FRFs: an effect whose
    signature sits in one impact record (a cross coupling with kxz != kzx: kxz in the cross FRF of the z impact,
    kzx in the x impact's) keeps it in every fold's training records, where a held-out whole record would leave
    a fold with nothing to learn that parameter from. An estimated noise model is estimated again on each half
    (from its own lines only), so that a held-out half does not set its training half's weights; adjacent
    lines' noise is independent, so the halves' residuals are too."""
    out = []
    for it in frfs:
        for k, h in enumerate(HALVES):
            f, data = it.f[k::2], it.data[:, k::2]
            if it.noise_source == "estimated":      # each half's noise from its own lines: no half sees the other
                nm, _, bands, sig = _frf_noise(data, f)
                out.append(replace(it, id=f"{it.id}.{h}", f=f, data=data, sigma=sig, noise=nm, noise_bands=bands))
            else:
                out.append(replace(it, id=f"{it.id}.{h}", f=f, data=data, sigma=it.sigma[:, k::2]))
    return out


def _frf_noise(data, f, noise_std=None):
    """(noise model, source, band check, sigma per line) of FRF lines ``data`` (n_ch, n_f) at ``f``: white at
    ``noise_std`` when the record gives it, else floor^2 + (p |H|)^2 per channel fitted from the lines themselves."""
    if noise_std:
        nm, src, bands = uniform_frf_noise(float(noise_std), *data.shape), "noise_std", ()
    else:
        nm, src = estimate_frf_noise(data), "estimated"
        bands = band_check(data, nm, f)
    return nm, src, bands, np.maximum(nm.sigma(data), 1e-30)


def split_held_out(frfs, runs, held_out=None):
    """Training and held-out record ids. Default: the run at the median speed (when there are >= 2 runs) and the
    last FRF record (when there is more than one: with :func:`split_lines`, the odd lines of the last impact
    record): held-out data test interpolation in speed and in frequency. With fewer records nothing is held out
    of that kind. ``held_out`` names records as the set does: an FRF named whole holds out both its halves."""
    ids = [it.id for it in frfs] + [it.id for it in runs]
    if held_out is not None:
        halves = {h: [f"{h}.{x}" for x in HALVES] for h in held_out if h not in ids}
        bad = [h for h, v in halves.items() if not all(x in ids for x in v)]
        if bad:
            whole = {i[:-2] for i in ids if i[-2:] == ".a" and i[:-2] + ".b" in ids}
            named = list(dict.fromkeys(i[:-2] if i[:-2] in whole else i for i in ids))
            raise AnalysisError(f"held_out: unknown record ids {bad}; the set has {named}")
        held = [x for h in held_out for x in halves.get(h, [h])]
    else:
        held = []
        if len(runs) >= 2:
            sp = sorted(runs, key=lambda it: it.speed)
            held.append(sp[len(sp) // 2].id if len(sp) >= 3 else sp[0].id)
        if len(frfs) >= 2:
            held.append(frfs[-1].id)
    train = [i for i in ids if i not in held]
    if not train:
        raise AnalysisError("held_out: every record is held out; nothing left to fit on")
    return train, held
