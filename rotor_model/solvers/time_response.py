"""Time response for a fixed or moving base (uses :class:`~rotor_model.solvers.stepper.Stepper`)."""
from __future__ import annotations

import math

import numpy as np

from ..base_motion import INPUT_NAMES
from ..errors import AnalysisError
from ..results import TimeResponse
from .stepper import Stepper


def base_inputs_array(base, t: np.ndarray) -> np.ndarray:
    """Evaluate a base motion at times t as an (n_t, 18) array (columns :data:`INPUT_NAMES`).

    ``base`` may be None (fixed base), a callable ``t -> 18 values``, a dict name -> callable, or an array of
    shape (n_t, 18) already sampled at t. A callable that also takes the whole array t and returns (n_t, 18) is
    called once with it.
    """
    n = t.size
    if base is None:
        return np.zeros((n, 18))
    if isinstance(base, np.ndarray):
        if base.shape != (n, 18):
            raise AnalysisError(f"base: expected an array of shape ({n}, 18), got {base.shape}")
        return base.astype(float)
    if isinstance(base, dict):
        unknown = set(base) - set(INPUT_NAMES)
        if unknown:
            raise AnalysisError(f"base: unknown input names {sorted(unknown)}; expected names from {INPUT_NAMES}")
        U = np.zeros((n, 18))
        for k, fn in base.items():
            U[:, INPUT_NAMES.index(k)] = np.vectorize(fn, otypes=[float])(t) if callable(fn) else fn
        return U
    if callable(base):
        # a callable that takes the array of times and returns (n_t, 18) (signals.base_motion does) is evaluated
        # once; any other is called per time
        try:
            with np.errstate(all="ignore"):
                U = base(t)
        except Exception:
            U = None
        if isinstance(U, np.ndarray) and U.shape == (n, 18) and U.dtype.kind == "f":
            return U.astype(float)
        return np.array([np.asarray(base(tk), dtype=float) for tk in t])
    raise AnalysisError(f"base: expected None, a callable, a dict of callables or an (n, 18) array, got "
                        f"{type(base).__name__}")


def simulate(model, speed: float, t_end: float, *, dt: float = 1e-3, base=None, reduction: float | None = None,
             corrections: int = 1, unbalance: bool = True, output_every: int = 1, keep_states: bool = False,
             x0=None) -> TimeResponse:
    """Time response from static equilibrium at t = 0 to ``t_end`` [s] with internal step ``dt`` [s].

    Outputs at every ``output_every`` steps: the model's sensor channels (relative to the base, m).
    """
    if not (math.isfinite(t_end) and t_end > 0):
        raise AnalysisError(f"t_end: expected a finite time > 0 s, got {t_end!r}")
    n = int(round(t_end / dt))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * t_end:
        raise AnalysisError(f"t_end: expected a multiple of dt = {dt:g} s, got {t_end!r}")
    t = np.arange(n + 1) * dt
    U = base_inputs_array(base, t)
    st = Stepper(model, speed, dt=dt, reduction=reduction, corrections=corrections, unbalance=unbalance)
    st.initialize(0.0, U[0], x0)
    rows = [i for _, i in model.sensors]
    C = st.output_matrix(rows)
    keep = np.arange(0, n + 1, output_every)
    Y = np.empty((keep.size, len(rows)))
    Q = np.empty((keep.size, model.n_dof)) if keep_states else None
    r = st.r
    # the states of a chunk of steps at a time (bounded memory for long runs); equal chunks, so that none is a
    # single step, which Stepper.run would take as an ordinary step with its own (far larger) discretisation
    n_chunks = -(-n // 2000)
    edges = [1 + (n * i) // n_chunks for i in range(n_chunks + 1)]
    parts = [(0, 1, st.state.x.copy()[None, :])]
    for a, b in zip(edges[:-1], edges[1:]):
        parts.append((a, b, None))
    for a, b, X in parts:
        if X is None:
            X = st.run(U[a:b])
        sel = keep[(keep >= a) & (keep < b)]
        Z = X[sel - a, :r]
        Y[np.searchsorted(keep, sel)] = Z @ C.T
        if keep_states:
            Q[np.searchsorted(keep, sel)] = Z if st.T is None else Z @ st.T.T
    ch = {name: Y[:, i] for i, (name, _) in enumerate(model.sensors)}
    info = {"dt_s": dt, "reduction_f_max_hz": reduction, "n_states": 2 * st.r, "corrections": corrections}
    return TimeResponse(t[keep], ch, Q, U[keep], float(speed), info)
