"""Measured records reduced to what the diagnosis compares: FRFs with their noise level, and runs reduced to
harmonics 1X..NX by a joint least-squares fit (pipeline: measurements -> **data reduction** -> engine).

Runs: y(t) = c + sum_{n=1..n_fit} (a_n cos n Omega t + b_n sin n Omega t) + e(t) fitted jointly (one fit per
channel: single-frequency fits leak when the window is not an integer number of revolutions), with the one-sided
complex amplitude Y_n = a_n - i b_n so that y = Re(Y_n e^{i n Omega t}). The mean c is a free probe offset (the
format says means carry no information unless ``dc_valid``), so it is never compared. The standard deviation of
a_n and b_n is sigma sqrt(diag((X^T X)^-1)) with sigma the record's ``noise_std`` or, if absent, the RMS of
e(t). Harmonics above N (``n_fit`` > N) are fitted only so that they do not leak into 1X..NX; what is left in
e(t) beyond the noise is reported as non-synchronous content.

Comparison scale: sqrt(sigma^2 + (rho |data|)^2) per number, with rho = ``model_tolerance`` (default 3e-4): the
diagnosis does not claim discrepancies below 0.03 % of the signal. What a different discretisation of the same
physics leaves is below that: 33 vs 66 elements change the 1X by 5e-9 and the FRFs by 2e-6 of their peak;
time integration with a first-order-hold step h attenuates a harmonic at w by (w h)^2 / 12, 5.6e-5 for 1X at
992 rpm and h = 0.25 ms (the battery's truths). Data simulated with coarser steps need a larger tolerance:
h = 1 ms gives 9e-4 at 1X and 3.6e-3 at 2X (``--model-tolerance 2e-3``). The harmonic estimates themselves are
far more precise (sigma sqrt(2/N) = 1.6 % of the sample noise for 8000 samples), so without this floor a
0.01 % model-form difference would read as new physics.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError
from ..measurements import MeasurementSet
from ..updating.objective import sigma_frf      # noise of an FRF without noise_std: the updating's estimator

DEFAULT_MODEL_TOLERANCE = 3e-4


def harmonic_fit(t, Y, speed, n_fit):
    """Joint fit of mean + n = 1..n_fit harmonics per row of Y: (amplitudes (n_ch, n_fit) complex, std of the
    real/imaginary parts (n_fit,) per unit noise, residual (n_ch, n_t))."""
    cols = [np.ones_like(t)]
    for n in range(1, n_fit + 1):
        cols += [np.cos(n * speed * t), np.sin(n * speed * t)]
    X = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(X, Y.T, rcond=None)
    resid = Y - (X @ coef).T
    cov = np.linalg.inv(X.T @ X)
    a, b = coef[1::2], coef[2::2]
    amp = (a - 1j * b).T                                        # (n_ch, n_fit)
    std = np.sqrt(0.5 * (np.diag(cov)[1::2] + np.diag(cov)[2::2]))
    return amp, std, resid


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
    sigma: float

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
    sigma_t: float
    residual: np.ndarray         #: (n_ch, n_t) after the harmonic fit
    harmonics: int               #: N compared

    @property
    def data(self):
        return self.amp[:, :self.harmonics]

    @property
    def n_data(self):
        return 2 * self.data.size


def reduce_set(mset: MeasurementSet, model, *, harmonics: int = 3, n_fit: int = 6):
    """(frf items, run items, skipped [(id, reason)]) of a measurement set against an assembled model."""
    frfs, runs, skipped = [], [], []
    for rec in mset.records:
        if hasattr(rec, "frequency_hz"):
            if rec.speed_rpm != 0:
                skipped.append((rec.id, f"FRF at {rec.speed_rpm} rpm: the diagnosis uses impact FRFs at rest"))
                continue
            names = tuple(rec.channels)
            out = tuple(model.station_dof(n[:-1], n[-1]) for n in names)
            data = np.array([rec.channels[n] for n in names])
            sig = float(rec.noise_std) if rec.noise_std else sigma_frf(data)
            frfs.append(FrfItem(rec.id, rec.station, rec.direction, model.station_dof(rec.station, rec.direction),
                                names, out, np.asarray(rec.frequency_hz, float), data, sig))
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
            amp, std1, resid = harmonic_fit(t, Y, w, n_fit)
            sig = float(rec.noise_std) if rec.noise_std else float(np.sqrt(np.mean(resid ** 2)))
            runs.append(RunItem(rec.id, w, float(rec.speed_rpm), names, out, t, Y, amp,
                                np.broadcast_to(std1 * sig, amp.shape).copy(), sig, resid, harmonics))
    if not frfs and not runs:
        raise AnalysisError("measurement set: no record the diagnosis can use (impact FRFs at rest, fixed-base "
                            "runs at constant speed); skipped: " + "; ".join(f"{i}: {r}" for i, r in skipped))
    return frfs, runs, skipped


def split_held_out(frfs, runs, held_out=None):
    """Training and held-out record ids. Default: the run at the median speed (when there are >= 2 runs) and the
    last FRF (when there are >= 2 FRFs): held-out data test interpolation in speed and a second impact
    direction. With fewer records nothing is held out of that kind."""
    ids = [it.id for it in frfs] + [it.id for it in runs]
    if held_out is not None:
        bad = [h for h in held_out if h not in ids]
        if bad:
            raise AnalysisError(f"held_out: unknown record ids {bad}; the set has {ids}")
        held = list(held_out)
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
