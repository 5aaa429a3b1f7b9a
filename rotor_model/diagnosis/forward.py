"""Fast forward model of the diagnosis: impact FRFs at rest and the periodic steady state 1X..NX of constant-speed
runs, for a rig with any effect of :mod:`rotor_model.effects` (pipeline: assembly -> effect operators -> **this**
-> diagnosis engine). No time integration.

Reduced coordinates q = T z with a Ritz basis T: the modes of (K_s + K_b + Delta K_rest, M) below ``f_max_hz``
plus static corrections for unit loads at every DOF the records touch (sensors, FRF inputs, bearings, unbalance
nodes, support DOFs, the DOFs an effect acts on), gravity, and the effects' own load vectors (the stiffness
variation applied to the static sag and to the unbalance static deflections; the bow loads). A basis can be kept
fixed while parameters change (``basis=``): the static corrections make it exact for changes at those DOFs and
accurate to second order elsewhere (the tests compare with full-order solves).

Runs (fixed base, constant speed Omega, keyphasor time t, rotor angle phi = Omega t + beta of each effect):

    q(t) = sum_{n=-Ns..Ns} Q_n e^{i n Omega t},  Q_{-n} = conj(Q_n),  one-sided amplitudes Y_n = 2 Q_n (n >= 1)

* linear time-invariant model: one complex solve per harmonic, Z_n = K0 - (n Omega)^2 M + i n Omega C0 (n >= 0:
  Q_{-n} = conj(Q_n), :class:`HarmonicSolver`);
* stiffness variation (asymmetry, crack): Delta K(t) = sum_k e^{i k (Omega t + beta)} (a_k S + b_k A + c_k B)
  couples the harmonics: Z_n Q_n + sum_k D_k Q_{n-k} = F_n, one solve of size (2 Ns + 1) r (exact for the
  truncated harmonic set; Ns = harmonics + 1 so that the reported harmonics are converged), written as a real
  system in the real and imaginary parts of Q_0..Q_Ns and split into the groups of harmonics the D_k couple
  (:class:`HarmonicSolver`);
* local nonlinearity (the cubic bearing): harmonic balance condensed on its DOFs (alternating frequency-time,
  Newton; :data:`LOCAL_HARMONICS` harmonics), the rest by the linear receptances.

Forcing terms that are linear in a complex coefficient (the unbalance m_u d e^{i alpha} of each disk, and the
bow, skew and misalignment loads when asked with ``linear_effects=True``) are returned as *columns* (responses to
unit real and unit imaginary coefficients; an operator with ``harmonic_loads`` - the elliptic 2X load - gives one
complex coefficient per component, named ``<key>.<suffix>``), so the engine fits them by linear least squares (variable
projection) - valid whenever the model is linear in q (every effect except the cubic bearing, for which the
unbalance stays in the fixed forcing).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..assembly import build_model
from ..effect_ops import effect_basis_loads, frozen_stiffness, local_layout
from ..errors import AnalysisError
from ..solvers import reduction
from ..solvers.reduction import unit_loads
from ..solvers.state_space import modal_decomposition

#: scale of a unit unbalance column [kg m] (keeps the linear coefficients of order 1)
UNBALANCE_UNIT = 1e-4
#: harmonics kept in the condensed harmonic balance of a local nonlinearity (at least the reported ones + 1)
LOCAL_HARMONICS = 8


@dataclass(frozen=True)
class FrfSpec:
    id: str
    in_dof: int
    out_dofs: tuple
    frequency_hz: np.ndarray


@dataclass(frozen=True)
class RunSpec:
    id: str
    speed: float                 #: rad/s
    out_dofs: tuple


@dataclass(frozen=True, eq=False)
class RunPrediction:
    fixed: np.ndarray            #: (n_out, harmonics) complex one-sided amplitudes of the fixed forcing
    columns: np.ndarray          #: (n_col, n_out, harmonics) responses to unit linear coefficients
    names: tuple                 #: column names: (source, 're'|'im')


@dataclass(frozen=True, eq=False)
class Prediction:
    frf: dict                    #: id -> (n_out, n_freq) complex receptance [m/N]
    runs: dict                   #: id -> RunPrediction
    basis: np.ndarray


def ritz_basis(model, dofs, extra_loads=(), f_max_hz: float = 1000.0) -> np.ndarray:
    """The Ritz basis (solvers.reduction) of (K_s + K_b + Delta K_rest, M) for unit loads at ``dofs``, gravity and
    ``extra_loads`` (vectors)."""
    dK = frozen_stiffness(model)
    K = model.Ks + model.Kb + (0.0 if dK is None else dK)
    loads = [unit_loads(model.n_dof, dofs), model.gravity_force((0.0, 0.0, -1.0))] + list(extra_loads)
    return reduction.ritz_basis(model.M, K, loads, f_max_hz)


def _project_sparse(T, mats):
    """T^T X T for each X of ``mats`` (n x n, zero outside a common set of rows and columns), on those rows only."""
    rows = np.flatnonzero(sum(np.abs(X).sum(axis=1) + np.abs(X).sum(axis=0) for X in mats))
    Tr = T[rows]
    return [Tr.T @ X[np.ix_(rows, rows)] @ Tr for X in mats]


class HarmonicSolver:
    """Solves the harmonic-space system of a real periodic operator: for two-sided harmonics Q_n, n = -Ns..Ns,

        Z_n Q_n + sum_k D_k Q_{n-k} = F_n,     Z_{-n} = conj(Z_n),  D_{-k} = conj(D_k)

    (``Z``: Z_0..Z_Ns; ``D``: {k: D_k}, any sign of k, absent = 0). A real operator maps real loads
    (F_{-n} = conj(F_n)) to real responses, so such a load needs the harmonics n >= 0 only: written in the real
    and imaginary parts of Q_0..Q_Ns the system is real and of the size of the complex one, a quarter of its
    factorization cost. It splits further into the groups of harmonics the D_k connect (a variation with even
    orders only, the asymmetry, keeps the even and the odd harmonics apart); a harmonic nothing connects is a
    complex solve of Z_n alone (the time-invariant model: Ns + 1 solves instead of 2 Ns + 1). Any other load is
    the sum F = S1 + i S2 of two real ones. Exact: the same system, factorized differently (round-off)."""

    def __init__(self, Z, D):
        self.Ns, self.r = len(Z) - 1, Z[0].shape[0]
        Ns = self.Ns
        D = {k: v for k, v in D.items() if -2 * Ns <= k <= 2 * Ns}
        for k in list(D):                       # both signs present (D_{-k} = conj(D_k))
            D.setdefault(-k, np.conj(D[k]))
        self.D0 = D.get(0, 0)
        parent = list(range(Ns + 1))

        def root(i):
            while parent[i] != i:
                i = parent[i]
            return i
        for k in D:
            for n in range(Ns + 1):
                for m in (n - k, k - n):        # Q_m (m = n - k >= 0) or conj(Q_{-m}) (n - k < 0)
                    if 0 <= m <= Ns and m != n:
                        parent[root(m)] = root(n)
        groups = {}
        for n in range(Ns + 1):
            groups.setdefault(root(n), []).append(n)
        # each part is factorized the first time a load reaches it: a time-invariant model loaded at 0X and 1X
        # (gravity, unbalance) needs two of its Ns + 1 factorizations; a part no load reaches has Q = 0
        self.Z, self.D = Z, D
        self.parts = []
        for g in groups.values():
            if len(g) == 1 and (g[0] == 0 or 2 * g[0] not in D):
                self.parts.append(["one", g[0], None])
            else:
                self.parts.append(["real", g, None])

    def _lu(self, part):
        if part[2] is None:
            kind, g = part[0], part[1]
            if kind == "one":
                A = self.Z[g] + self.D0
                part[2] = sla.lu_factor(A.real if g == 0 else A)
            else:
                part[2] = sla.lu_factor(self._real_form(self.Z, self.D, g))
        return part[2]

    def _real_form(self, Z, D, g):
        """The rows n of ``g`` (real parts; imaginary parts for n > 0) in the unknowns Re Q_m, Im Q_m (m in g):
        with L[n, m] = delta_nm Z_n + D_{n-m}, the unknown Q_m (m > 0) enters row n as
        (L[n, m] + L[n, -m]) Re Q_m + i (L[n, m] - L[n, -m]) Im Q_m (Q_{-m} = conj(Q_m)); Q_0 is real."""
        zero = np.zeros((self.r, self.r))
        Lp = [[(Z[n] if n == m else zero) + D.get(n - m, zero) for m in g] for n in g]     # L[n, m]
        blocks = []
        for i, n in enumerate(g):
            row = []
            for j, m in enumerate(g):
                if m == 0:
                    row.append(Lp[i][j])
                else:
                    Lm = D.get(n + m, zero)                                   # L[n, -m] (n = -m only at 0)
                    row += [Lp[i][j] + Lm, 1j * (Lp[i][j] - Lm)]
            X = np.hstack(row)
            blocks.append(X.real)
            if n:
                blocks.append(X.imag)
        return np.vstack(blocks)

    def _solve_real(self, S):
        """Q (nh, r, m) for a real load S (nh, r, m): S_{-n} = conj(S_n)."""
        Ns, r = self.Ns, self.r
        Q = np.zeros_like(S)
        for part in self.parts:
            kind, g = part[0], part[1]
            if kind == "one":
                b = S[Ns].real if g == 0 else S[Ns + g]
                if np.any(b):
                    Q[Ns + g] = sla.lu_solve(self._lu(part), b)
                continue
            rows = []
            for n in g:
                rows.append(S[Ns + n].real)
                if n:
                    rows.append(S[Ns + n].imag)
            b = np.concatenate(rows, axis=0)
            if not np.any(b):
                continue
            y = sla.lu_solve(self._lu(part), b)
            o = 0
            for n in g:
                if n == 0:
                    Q[Ns] = y[o:o + r]
                    o += r
                else:
                    Q[Ns + n] = y[o:o + r] + 1j * y[o + r:o + 2 * r]
                    o += 2 * r
        for n in range(1, Ns + 1):
            Q[Ns - n] = np.conj(Q[Ns + n])
        return Q

    def __call__(self, F):
        """X with (nh r, ...) rows like ``F``: the two-sided harmonics -Ns..Ns stacked."""
        Ns, r = self.Ns, self.r
        nh = 2 * Ns + 1
        F = np.asarray(F, dtype=complex)
        Fh = F.reshape(nh, r, -1)
        Fc = np.conj(Fh[::-1])                                  # conj(F_{-n}) at n
        S1, S2 = (Fh + Fc) / 2, (Fh - Fc) / 2j
        X = self._solve_real(S1)
        if np.any(S2):
            X = X + 1j * self._solve_real(S2)
        return X.reshape(F.shape)


class Forward:
    """Predictions of a list of FRF and run records for rigs of the same DOF layout."""

    def __init__(self, frfs, runs, *, harmonics: int = 3, f_max_hz: float = 1000.0):
        self.frfs, self.runs = tuple(frfs), tuple(runs)
        self.N = int(harmonics)
        self.Ns = self.N + 1
        self.f_max = float(f_max_hz)
        d = set()
        for s in self.frfs:
            d.update([s.in_dof, *s.out_dofs])
        for s in self.runs:
            d.update(s.out_dofs)
        self.dofs = d

    # ---- basis ---------------------------------------------------------------------------------------------
    def basis(self, model) -> np.ndarray:
        dofs = set(self.dofs)
        for b in model.bearings:
            dofs.update((model.dof(b.node, "u"), model.dof(b.node, "w")))
        for ub in model.unbalances:
            dofs.update(model.dof(ub.node, d) for d in ("u", "w", "theta", "psi"))
        dofs.update(range(model.n_shaft_dof, model.n_dof))          # support DOFs
        loads = effect_basis_loads(model)
        return ritz_basis(model, dofs, loads, self.f_max)

    # ---- evaluation ------------------------------------------------------------------------------------------
    def evaluate(self, rig, *, basis=None, linear_unbalance: bool = True, linear_effects: bool = False,
                 model=None, records=None) -> Prediction:
        """Predictions of the records (all, or the ids in ``records``)."""
        m = model if model is not None else build_model(rig, with_split=False)
        T = self.basis(m) if basis is None else basis
        if T.shape[0] != m.n_dof:
            raise AnalysisError(f"basis: expected {m.n_dof} rows for this rig, got {T.shape[0]}")
        ops = m.extra.get("effects", ())
        # harmonic-space forms of the operators (protocol: rotor_model.effect_ops)
        local = [op for op in ops if hasattr(op, "local_force")]
        # the variations projected once per evaluation (not per run), on the DOFs they touch (a crack: one element)
        var = [(op, *_project_sparse(T, (op.S, op.A, op.B))) for op in ops if hasattr(op, "fourier")]
        forcing = [op for op in ops if hasattr(op, "harmonic_load")]
        Mr = T.T @ m.M @ T
        dK = frozen_stiffness(m)
        frf = {}
        frfs = [s for s in self.frfs if records is None or s.id in records]
        if frfs:
            K = T.T @ m.K0(0.0) @ T + (0.0 if dK is None else T.T @ dK @ T)
            C = T.T @ m.C0(0.0) @ T
            lam, V, Vi, Minv = modal_decomposition(Mr, K, C)
            r = Mr.shape[0]
            for s in frfs:
                B = np.concatenate([np.zeros(r), Minv @ T[s.in_dof]])
                Cm = np.hstack([T[list(s.out_dofs)], np.zeros((len(s.out_dofs), r))])
                w = 2 * np.pi * np.asarray(s.frequency_hz, dtype=float)
                frf[s.id] = (Cm @ V) @ ((Vi @ B)[:, None] / (1j * w[None, :] - lam[:, None]))
        runs = {}
        lin_unb = linear_unbalance and not local
        for s in self.runs:
            if records is not None and s.id not in records:
                continue
            runs[s.id] = self._run(m, T, Mr, s, var, local, forcing, lin_unb, linear_effects,
                                   [(d.key, d.node) for d in rig.disks])
        return Prediction(frf, runs, T)

    def _run(self, m, T, Mr, spec, var, local, forcing, lin_unb, lin_eff, disks):
        W = spec.speed
        # a local nonlinearity (a stiff cubic bearing) needs more harmonics than the reported ones + 1: with
        # Ns = 4, a cubic B1 of k3z 2.9e16 N/m^3 had its 2X 6 % off (vs 12 harmonics); with 8, 0.3 %
        Ns, N = (max(self.Ns, LOCAL_HARMONICS) if local else self.Ns), self.N
        r = T.shape[1]
        Kr, Cr = T.T @ m.K0(W) @ T, T.T @ m.C0(W) @ T
        nh = 2 * Ns + 1
        # right-hand sides: list of (name, {n: V_n physical complex}) with forcing Re(V e^{i n W t})
        fixed = {0: m.gravity_force().astype(complex)}
        cols = []

        def add_fixed(n, V):
            fixed[n] = fixed.get(n, 0) + V

        def unit_unbalance(node):
            V = np.zeros(m.n_dof, complex)
            V[m.dof(node, "u")] = -1j * W * W
            V[m.dof(node, "w")] = W * W
            return V

        if lin_unb:
            for key, node in disks:
                V = unit_unbalance(node) * UNBALANCE_UNIT
                cols.append(((key, "re"), 1, V))
                cols.append(((key, "im"), 1, 1j * V))
        else:
            for ub in m.unbalances:
                add_fixed(1, unit_unbalance(ub.node) * ub.md * np.exp(1j * ub.phase))
        for op in forcing:
            # an operator with several components (of one order or several) gives them one by one: fitted, one
            # complex coefficient each (<key>.<suffix>); fixed, each at its own order
            comps = op.harmonic_loads(W) if hasattr(op, "harmonic_loads") else [("", *op.harmonic_load(W))]
            if lin_eff:
                key = getattr(op, "key", type(op).__name__)
                for sfx, n, V in comps:
                    name = f"{key}.{sfx}" if sfx else key
                    cols.append(((name, "re"), n, V))
                    cols.append(((name, "im"), n, 1j * V))
            else:
                for _, n, V in comps:
                    add_fixed(n, V)
        # operator in harmonic space: Z_n on the diagonal, the variation's Fourier terms D_k off it
        Z = [Kr - (n * W) ** 2 * Mr + 1j * n * W * Cr for n in range(Ns + 1)]
        D = {}
        for op, Sr, Ar, Br in var:
            for k, (a, b, c) in op.fourier(2 * Ns).items():
                if abs(a) + abs(b) + abs(c) < 1e-15:
                    continue
                D[k] = D.get(k, 0) + np.exp(1j * k * op.beta) * (a * Sr + b * Ar + c * Br)
        solve = HarmonicSolver(Z, D)

        def rhs(loads):
            """Stack two-sided harmonic loads {n: V} (n >= 0) as columns of the harmonic-space system."""
            F = np.zeros((nh * r,), complex)
            for n, V in loads.items():
                Vr = T.T @ V
                if n == 0:
                    F[Ns * r:(Ns + 1) * r] += Vr.real
                else:
                    F[(Ns + n) * r:(Ns + n + 1) * r] += Vr / 2
                    F[(Ns - n) * r:(Ns - n + 1) * r] += np.conj(Vr) / 2
            return F

        Fs = [rhs(fixed)] + [rhs({n: V}) for _, n, V in cols]
        X = solve(np.column_stack(Fs))
        C = T[list(spec.out_dofs)]

        def one_sided(x):
            Q = x.reshape(nh, r)
            return 2 * (C @ Q[Ns + 1:Ns + 1 + N].T)          # (n_out, N)

        if local:
            if cols:
                # the harmonic balance solves the fixed loads only: linear columns would be dropped silently
                raise AnalysisError("forward: loads fitted as linear coefficients (unbalances, bow, skew, "
                                    "misalignment) cannot be combined with a local nonlinearity (cubic bearing); "
                                    f"got {len(cols) // 2} complex columns with it")
            return RunPrediction(self._local_balance(m, T, spec, local, solve, rhs, X[:, 0], C, Ns), np.zeros((0,)),
                                 ())
        return RunPrediction(one_sided(X[:, 0]), np.array([one_sided(X[:, j + 1]) for j in range(len(cols))]),
                             tuple(c[0] for c in cols))

    def _local_balance(self, m, T, spec, local, solve, rhs_of, x_lin, C, Ns):
        """Harmonic balance condensed on the DOFs of the local nonlinearities (AFT, Newton with a
        finite-difference Jacobian of the small condensed system), ``Ns`` harmonics."""
        N, W = self.N, spec.speed
        r = T.shape[1]
        nh = 2 * Ns + 1
        idx, rows = local_layout(local)
        nb = len(idx)
        # receptances from unit harmonic loads at the nonlinear DOFs (two-sided columns)
        cols = []
        for j in range(nb):
            for n in range(nh):
                F = np.zeros(nh * r, complex)
                F[n * r:(n + 1) * r] = T[idx[j]]
                cols.append(F)
        H = solve(np.column_stack(cols))                                   # (nh r, nb nh)
        Tb = T[idx]                                                        # (nb, r)

        def at(x, rows):                                                   # two-sided harmonics at rows
            return np.einsum("br,hr->bh", rows, x.reshape(nh, r))
        Ub_lin = at(x_lin, Tb)                                             # (nb, nh)
        Hb = np.array([[at(H[:, j * nh + n], Tb) for n in range(nh)] for j in range(nb)])  # (nb_in, nh_in, nb, nh)
        Hb2 = Hb.reshape(nb * nh, nb * nh)                     # the same, as one matrix: a product, not an einsum
        ns = 8 * Ns + 8
        tt = np.arange(ns) / ns * 2 * np.pi
        E = np.exp(1j * np.outer(np.arange(-Ns, Ns + 1), tt))              # (nh, ns)

        # every function below takes a batch of states (leading axis): the finite-difference Jacobian's 2 n_v
        # perturbed states are evaluated at once (local_force is instantaneous: the batch is laid out along the
        # samples)
        def nl_force(Ub):                                                  # Ub (batch, nb, nh) two-sided
            nbat = Ub.shape[0]
            u = np.real(Ub @ E)                                            # (batch, nb, ns)
            u = u.transpose(1, 0, 2).reshape(nb, nbat * ns)
            f = np.zeros_like(u)
            for op, rw in zip(local, rows):
                f[rw] = op.local_force(u[rw])
            f = f.reshape(nb, nbat, ns).transpose(1, 0, 2)
            return (f @ np.conj(E).T) / ns                                 # (batch, nb, nh) two-sided coefficients

        def to_real(Ub):                                                   # n >= 0 part, real vectors
            P = Ub[:, :, Ns:]
            m = P.shape[0]
            return np.concatenate([P[:, :, 0].real, P[:, :, 1:].real.reshape(m, -1),
                                   P[:, :, 1:].imag.reshape(m, -1)], axis=1)

        def from_real(v):
            m = v.shape[0]
            P = np.zeros((m, nb, Ns + 1), complex)
            P[:, :, 0] = v[:, :nb]
            P[:, :, 1:] = (v[:, nb:nb + nb * Ns] + 1j * v[:, nb + nb * Ns:]).reshape(m, nb, Ns)
            return np.concatenate([np.conj(P[:, :, :0:-1]), P], axis=2)

        def resid(v):                                                      # v (batch, n_v)
            Ub = from_real(v)
            G = nl_force(Ub)
            return to_real(Ub - Ub_lin - (G.reshape(G.shape[0], -1) @ Hb2).reshape(G.shape))

        v = to_real(Ub_lin[None])[0]
        scale = max(np.max(np.abs(v)), 1e-12)
        # the Jacobian: analytical where every nonlinearity gives its tangent (local_stiffness, -df/du per sample):
        # dG/dv_k = AFT of -K_t(t) du_k(t), du_k the (state-independent) samples of the unit direction k; else
        # central differences
        exact = all(hasattr(op, "local_stiffness") for op in local)
        if exact:
            dU = from_real(np.eye(v.size))                                 # (n_v, nb, nh)
            du = np.real(dU @ E)                                           # (n_v, nb, ns)

        def jacobian(v):
            if not exact:
                h = 1e-6 * scale
                E_h = h * np.eye(v.size)
                Rp = resid(np.vstack([v + E_h, v - E_h]))                  # (2 n_v, n_v)
                return (Rp[:v.size] - Rp[v.size:]).T / (2 * h)
            u = np.real(from_real(v[None])[0] @ E)                         # (nb, ns)
            Kt = np.zeros((nb, nb, ns))
            for op, rw in zip(local, rows):
                Kt[rw, rw] = op.local_stiffness(u[rw])
            df = -np.einsum("bct,kct->kbt", Kt, du)                        # (n_v, nb, ns)
            dG = (df @ np.conj(E).T) / ns                                  # (n_v, nb, nh)
            return to_real(dU - (dG.reshape(v.size, -1) @ Hb2).reshape(dG.shape)).T

        for _ in range(40):
            R0 = resid(v[None])[0]
            if np.max(np.abs(R0)) <= 1e-10 * scale:
                break
            v = v - np.linalg.solve(jacobian(v), R0)
        else:
            raise AnalysisError(f"local nonlinearity harmonic balance at {W:.4g} rad/s: Newton did not converge "
                                f"(residual {np.max(np.abs(R0)) / scale:.2e})")
        G = nl_force(from_real(v[None]))[0]                                # (nb, nh)
        x = x_lin + H @ G.ravel()                                          # column order j*nh + n
        Q = x.reshape(nh, r)
        return 2 * (C @ Q[Ns + 1:Ns + 1 + N].T)

