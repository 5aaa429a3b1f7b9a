"""The updating objective: FRF and time-response residuals normalised by the noise level.

For every record the residual vector is normalised so that its mean square is ~1 when the model explains the
data down to the noise, and records are weighted equally::

    J = (1 / n_records) * sum_records mean_i |r_i|^2,     r_i = (model_i - measured_i) / sigma

* FRF record (impact test, m/N): real and imaginary parts of the complex residual per frequency line and channel,
  each carrying noise sigma. sigma = the record's ``noise_std``, else estimated from the data by the
  median absolute second difference along frequency (robust to resonances).
* Time record at constant speed, fixed base: the model is the steady 1X unbalance response plus a free constant
  per channel (probe offsets: means carry no information unless ``dc_valid``); the constant is eliminated by
  removing the mean of (measured - model). Records not marked ``steady`` use only their second half (start-up
  transient). sigma = ``noise_std``, else the std of what a mean + 1X fit of the measured data leaves.
* Time record with base motion: only with ``moving_base=True``; the model response is a time integration of the
  onboard model over the record (reduced model, the record's sampling step), started from static equilibrium at
  the record's first sample; the first half is discarded as transient.
"""
from __future__ import annotations

import numpy as np

from ..errors import AnalysisError
from ..measurements import MeasurementSet
from .fast import FastFixedBase
from .parameters import ParameterSet


#: the objective in one sentence (written into update reports)
OBJECTIVE_DEFINITION = (
    "J = (1/n_records) sum_records mean_i r_i^2 with r_i = (model_i - measured_i)/sigma_record: FRF records use the "
    "real and imaginary parts of the receptance per frequency line and channel; time records at constant speed "
    "use the steady 1X unbalance response with a free constant per channel (means removed: probe offsets carry "
    "no information unless dc_valid), the second half only unless steady; sigma = the record's noise_std, else "
    "estimated from the data. J = 1 when the model explains the data down to the noise.")


def sigma_frf(H: np.ndarray) -> float:
    """Noise std of an FRF (complex, last axis = frequency) from the median absolute second difference along
    frequency (robust to resonance peaks): the second difference of white noise has variance 6 sigma^2."""
    d2 = H[..., 2:] - 2 * H[..., 1:-1] + H[..., :-2]
    mad = np.median(np.abs(np.concatenate([d2.real.ravel(), d2.imag.ravel()])))
    return max(1.4826 * mad / np.sqrt(6.0), 1e-30)


def _fit_1x(t, y, w):
    X = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    return coef, y - X @ coef


class UpdateObjective:
    """Picklable objective over the unit cube of a :class:`ParameterSet` (for parallel evaluation)."""

    def __init__(self, rig, mset: MeasurementSet, params: ParameterSet, *, moving_base: bool = False,
                 f_max_hz: float = 1000.0, records=None):
        self.rig0, self.params, self.f_max = rig, params, f_max_hz
        self.moving_base = moving_base
        from ..assembly import build_model
        m = build_model(rig, with_split=False)
        self.items = []
        dofs = set()
        for rec in mset.records:
            if records is not None and rec.id not in records:
                continue
            if hasattr(rec, "frequency_hz"):
                in_dof = m.station_dof(rec.station, rec.direction)
                names = list(rec.channels)
                out = [m.station_dof(_station(n), n[-1]) for n in names]
                data = np.array([rec.channels[n] for n in names])
                sig = rec.noise_std if rec.noise_std else sigma_frf(data.ravel())
                self.items.append(dict(kind="frf", id=rec.id, speed=rec.speed_rad_s, f=np.asarray(rec.frequency_hz),
                                       in_dof=in_dof, out=out, data=data, sigma=float(sig), names=names))
                dofs.update([in_dof, *out])
            else:
                if rec.base_motion is not None and not rec.base_motion.is_zero:
                    if not moving_base:
                        continue
                names = list(rec.channels)
                out = [m.station_dof(_station(n), n[-1]) for n in names]
                t = np.asarray(rec.time_s, dtype=float)
                keep = np.ones(t.size, bool) if rec.steady else t >= t[0] + 0.5 * (t[-1] - t[0])
                Y = np.array([np.asarray(rec.channels[n])[keep] for n in names])
                w = rec.speed_rad_s
                if rec.noise_std:
                    sig = float(rec.noise_std)
                else:
                    sig = float(np.sqrt(np.mean([np.var(_fit_1x(t[keep], y, w)[1]) for y in Y])))
                item = dict(kind="time", id=rec.id, speed=w, t=t[keep], out=out, data=Y, sigma=max(sig, 1e-30),
                            names=names, dc_valid=bool(rec.dc_valid))
                if rec.base_motion is not None and not rec.base_motion.is_zero:
                    cols = rec.base_motion.columns()
                    from ..base_motion import INPUT_NAMES
                    item["kind"] = "time_moving"
                    item["t_all"] = t
                    item["keep"] = keep
                    item["U"] = np.column_stack([cols[n] for n in INPUT_NAMES])
                self.items.append(item)
                dofs.update(out)
        if not self.items:
            raise AnalysisError("measurement set: no usable records (FRF or fixed-base time records; pass "
                                "moving_base=True to use records with base motion)")
        self.dofs = sorted(dofs)

    # ---- evaluation --------------------------------------------------------------------------------------
    def rig_for(self, z):
        return self.rig0.with_params(self.params.values(z))

    def model_responses(self, rig) -> dict:
        """Model counterpart of every record, on the record's own grid (per record id).

        FRF records: complex receptances (n_channels, n_freq) [m/N]. Time records: displacements
        (n_channels, n_kept_samples) [m] on the samples the objective uses, with the probe-offset rule applied
        (unless ``dc_valid``, each channel is shifted by the mean of measured - model, so that measured - model
        has zero mean: the offset is a free constant per channel).
        """
        fb = None
        out = {}
        for it in self.items:
            if it["kind"] == "time_moving":
                model = self._moving_response(rig, it)
            else:
                if fb is None:
                    fb = FastFixedBase(rig, self.dofs, self.f_max)
                if it["kind"] == "frf":
                    out[it["id"]] = fb.frf(it["speed"], it["f"], it["in_dof"], it["out"])
                    continue
                X = fb.unbalance(it["speed"], it["out"])
                ph = it["speed"] * it["t"]
                model = X.real[:, None] * np.cos(ph)[None, :] - X.imag[:, None] * np.sin(ph)[None, :]
            if not it["dc_valid"]:
                model = model + (it["data"] - model).mean(axis=1, keepdims=True)
            out[it["id"]] = model
        return out

    def record_residuals(self, rig) -> dict:
        """Normalised residual vectors per record id (real arrays): (model - measured) / sigma for FRFs (real
        and imaginary parts), (measured - model) / sigma for time records after the offset rule."""
        out = {}
        for it, (rid, model) in zip(self.items, self.model_responses(rig).items()):
            if it["kind"] == "frf":
                r = (model - it["data"]) / it["sigma"]
                out[rid] = np.concatenate([r.real.ravel(), r.imag.ravel()])
            else:
                out[rid] = ((it["data"] - model) / it["sigma"]).ravel()
        return out

    def _moving_response(self, rig, it):
        """Onboard-model response on the kept samples of a moving-base record (time integration) [m]."""
        from ..assembly import build_model
        from ..solvers.stepper import Stepper
        m = build_model(rig)
        t = it["t_all"]
        dt = float(np.median(np.diff(t)))
        st = Stepper(m, it["speed"], dt=dt, reduction=1000.0)
        st.initialize(float(t[0]), it["U"][0])
        C = st.output_matrix(it["out"])
        Y = np.empty((len(it["out"]), t.size))
        Y[:, 0] = C @ st.state.x[:st.r]
        for k in range(1, t.size):
            st.step(it["U"][k], float(t[k] - t[k - 1]))
            Y[:, k] = C @ st.state.x[:st.r]
        return Y[:, it["keep"]]

    def residual_vector(self, z) -> np.ndarray:
        """Concatenated residuals, each record scaled by 1/sqrt(size * n_records), so that r @ r = J."""
        res = self.record_residuals(self.rig_for(z))
        n = len(res)
        return np.concatenate([v / np.sqrt(v.size * n) for v in res.values()])

    def value_of(self, rig) -> float:
        """J for a rig (not necessarily inside the bounds): the mean over records of :meth:`scores`."""
        sc = self.scores(rig)
        return float(np.mean(list(sc.values())))

    def scores(self, rig) -> dict:
        """Mean-square normalised residual per record (1 = at the noise level)."""
        return {k: float(np.mean(v ** 2)) for k, v in self.record_residuals(rig).items()}

    def __call__(self, z) -> float:
        try:
            r = self.residual_vector(z)
        except (ValueError, np.linalg.LinAlgError):
            return 1e30
        return float(r @ r)


def _station(channel: str) -> str:
    return channel[:-1]
