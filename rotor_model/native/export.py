"""Model data of the native FMU (pipeline: cosim -> **native export** -> C runtime): everything the C runtime
needs to reproduce :class:`rotor_model.cosim.CosimRotor` for one rig and speed, in one versioned binary file.

The numbers are taken from the very objects the Python FMU steps with (the ``CosimRotor``'s stepper, its load
basis and its output rows), never recomputed here, so the two FMUs share one model.

File layout (``resources/model.bin``; little-endian; read by ``runtime/fmu_runtime.c`` at ``fmi2Instantiate``)::

    char[8]  magic "ORNMODEL"
    u32      format version (FORMAT_VERSION)
    u32      header size in bytes (HEADER.size)
    u64      total file size in bytes (including the trailing checksum)
    char[40] GUID of the FMU (NUL padded; must equal the GUID the master passes)
    i32 x 14 r, n_lin, nd, nu, nv, n_trans, corrections, gravity default, names size, message size, n_nodes,
             nh (hold table terms), ni (interpolation table terms), 0
    f64 x 8  speed [rad/s], g [m/s2], dt_internal [s], reduction_f_max [Hz], displacement limit [m],
             tilt limit [rad], 0, 0
    f64      Phi (2r x 2r), G1 - G2 (2r x r), G2 (2r x r)   exact FOH discretisation at dt_internal
             A (2r x 2r), Minv (r x r)                      continuous system, for other substeps
             Kr (r x r), F0 (6 x r), SX (nu x r), SZ (nu x r), md (nu) [kg m], phase (nu) [deg],
             KA (10 r x 2 r), O ((n_lin + 2 nd) x 2r), disk_y (nd) [m], V (nv x r),
             bounds (nu x 4): md min, md max [kg m], phase min, phase max [deg],
             hold table (see hold_table): exponents p (nh), q (nh), coefficients (2 x 3 x 6 x nh: without,
             with a previous communication point),
             Q (4 x 2r x r): the loads' curvature term at dt_internal for the input matrix [0; Minv]
             (rotor_model.solvers.state_space.load_curvature; the runtime forms [Q_i F^T] for its load basis),
             interpolation table (see interpolation_table): p (ni), q (ni), coefficients (3 x 6 x ni)
    char     names: every output name, then the unbalance parameter names (md, phase per disk), NUL-terminated
    char     stability message (empty when the speed is stable)
    u64      FNV-1a 64 checksum of every byte before it

A binary file rather than generated C arrays: the C sources stay the same for every rig (``sources/`` compiles
once, any host), the data are checked (magic, version, sizes, checksum, GUID) when an instance is created, and a
rig of a few hundred degrees of freedom does not become a multi-megabyte C file.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

MAGIC = b"ORNMODEL"
FORMAT_VERSION = 2
HEADER = struct.Struct("<8sIIQ40s14i8d")
#: the rotor_model.cosim parameters that the C runtime applies exactly (the rest are fixed at build time)
RUNTIME_PARAMETERS = ("gravity_on", "unbalance", "unbalance_phase_deg")
#: exposed as constants: their value is part of the exported discretisation
BUILD_CONSTANTS = ("rotor_speed", "dt_internal", "reduction_f_max")


class ExportError(ValueError):
    """The rig or the options cannot be exported to the native FMU; the message says which and why."""


@dataclass(frozen=True)
class NativeModel:
    """What the exporter wrote, for the builder (modelDescription, documentation) and the tests."""

    data: bytes
    guid: str
    output_names: tuple
    unbalance_params: tuple      #: ((md name, phase name, md, phase_deg, md bounds, phase bounds), ...)
    gravity_on: bool
    constants: dict              #: build constant name -> value
    fixed_parameters: dict       #: every other rotor_model.cosim parameter -> value it is fixed at
    table: tuple                 #: the Python FMU's interface table (units, descriptions)
    stability_message: str
    r: int


def fnv1a64(data: bytes) -> int:
    """FNV-1a 64-bit hash (the checksum of the model file and of serialized FMU states)."""
    h = 0xCBF29CE484222325
    for b in data:   # pure Python: a model file is exported once per build
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def _mat(a, shape) -> bytes:
    a = np.ascontiguousarray(a, dtype="<f8")
    if a.shape != shape:
        raise ExportError(f"internal: array of shape {a.shape}, expected {shape}")
    return a.tobytes()


def export_model(rig=None, *, speed: float | None = None, dt: float | None = None,
                 reduction_f_max: float | None = None, guid: str | None = None) -> NativeModel:
    """Export ``rig`` (a :class:`~rotor_model.rig.Rig`, a rig file path, or None for the packaged rig) at spin
    ``speed`` [rad/s] (default: the rig's operating speed), internal step ``dt`` [s] and modal reduction
    ``reduction_f_max`` [Hz] (defaults: the Python FMU's)."""
    import uuid

    from ..cosim import CosimRotor
    from ..solvers import state_space

    rotor = CosimRotor(rig)
    if rotor.rig0.effects:
        raise ExportError(f"rig effects {[e.key for e in rotor.rig0.effects]}: the native FMU has no time-domain "
                          "effects (their operators run in Python); use the pythonfmu FMU for this rig")
    for name, value in (("rotor_speed", speed), ("dt_internal", dt), ("reduction_f_max", reduction_f_max)):
        if value is not None:
            try:
                rotor.set_parameter(name, value)
            except ValueError as exc:
                raise ExportError(str(exc)) from None
    warnings = rotor.initialize(0.0, np.zeros(18))
    st = rotor.stepper
    r = st.r
    dtv = float(rotor.params["dt_internal"])
    d = st.discretization(dtv)
    A = state_space.state_matrix(st.Mr, st.Kr, st.Cr, st._Minv)
    Q = state_space.load_curvature(A, state_space.input_matrix(st._Minv), dtv)
    op = st.op
    model = rotor.model
    nu = op.unb_sel.shape[1] // 2
    SX = op.unb_sel[:, 0::2].T
    SZ = op.unb_sel[:, 1::2].T
    unb_disks = [dk for dk in rotor.rig0.disks if dk.unbalance > 0]
    if len(unb_disks) != nu:
        raise ExportError(f"internal: {nu} unbalances in the model, {len(unb_disks)} disks with unbalance")
    unb = []
    for dk in unb_disks:
        mdn, phn = f"{dk.key}.unbalance", f"{dk.key}.unbalance_phase_deg"
        if mdn not in rotor.vars or phn not in rotor.vars:
            raise ExportError(f"disk {dk.key}: its unbalance parameters {mdn}, {phn} are not in the interface "
                              "table (rotor_model.interface)")
        unb.append((mdn, phn, float(rotor.params[mdn]), float(rotor.params[phn]),
                    (rotor.vars[mdn].min, rotor.vars[mdn].max), (rotor.vars[phn].min, rotor.vars[phn].max)))
    O, n_lin, disk_y = _output_rows(rotor)
    nd = disk_y.size
    V = rotor._valid_scaled_all
    corrections = int(getattr(st, "_n_corr", st.corrections))
    hold = hold_table(dtv)
    interp = interpolation_table(dtv)
    out_names = tuple(rotor.output_names)
    if len(out_names) != n_lin + 3 * nd:
        raise ExportError(f"internal: {len(out_names)} outputs, expected {n_lin + 3 * nd}")
    guid = guid or "{" + str(uuid.uuid4()) + "}"
    names = b"".join(n.encode() + b"\0" for n in out_names + tuple(x for u in unb for x in u[:2]))
    msg = " ".join(warnings).encode()
    speed_v = float(rotor.params["rotor_speed"])
    head = HEADER.pack(MAGIC, FORMAT_VERSION, HEADER.size, 0, guid.encode().ljust(40, b"\0")[:40],
                       r, n_lin, nd, nu, V.shape[0], rotor._n_trans, corrections, int(bool(st._grav)),
                       len(names), len(msg), model.n_nodes, len(hold[0]), len(interp[0]), 0,
                       speed_v, float(st._g), dtv, float(rotor.params["reduction_f_max"]), float(rotor._lim_disp),
                       _tilt_limit(), 0.0, 0.0)
    n2 = 2 * r
    body = b"".join([
        _mat(d.Phi, (n2, n2)), _mat(d.G1mG2, (n2, r)), _mat(d.G2, (n2, r)), _mat(A, (n2, n2)),
        _mat(st._Minv, (r, r)), _mat(st.Kr, (r, r)), _mat(st.fast.F[:6], (6, r)), _mat(SX, (nu, r)),
        _mat(SZ, (nu, r)), _mat([u[2] for u in unb], (nu,)), _mat([u[3] for u in unb], (nu,)),
        _mat(st.fast.KA, (10 * r, n2)), _mat(O, (n_lin + 2 * nd, n2)), _mat(disk_y, (nd,)),
        _mat(V, (V.shape[0], r)), _mat([u[4] + u[5] for u in unb], (nu, 4)),
        _mat(hold[0], (len(hold[0]),)), _mat(hold[1], (len(hold[0]),)), _mat(hold[2], (2, 3, 6, len(hold[0]))),
        _mat(Q, (4, n2, r)),
        _mat(interp[0], (len(interp[0]),)), _mat(interp[1], (len(interp[0]),)),
        _mat(interp[2], (1, 3, 6, len(interp[0]))),
        names, msg])
    total = len(head) + len(body) + 8
    head = head[:16] + struct.pack("<Q", total) + head[24:]
    data = head + body
    data += struct.pack("<Q", fnv1a64(data))
    runtime = set(BUILD_CONSTANTS) | {"gravity_on"} | {x for u in unb for x in u[:2]}
    fixed = {k: v for k, v in rotor.params.items() if k not in runtime}
    return NativeModel(data=data, guid=guid, output_names=out_names, unbalance_params=tuple(unb),
                       gravity_on=bool(rotor.params["gravity_on"]),
                       constants={k: float(rotor.params[k]) for k in BUILD_CONSTANTS}, fixed_parameters=fixed,
                       table=rotor.table, stability_message=msg.decode(), r=r)


def _output_rows(rotor):
    """(O, n_lin, disk_y) of a CosimRotor: the rows its stepper evaluates after every step."""
    outmap = getattr(rotor.stepper, "_outmap", None)
    if outmap is not None:
        O, n_lin, disk_y = outmap[:3]
    else:
        O, n_lin, disk_y = rotor._O, rotor._n_lin, rotor._disk_y
    return np.asarray(O, dtype=float), int(n_lin), np.asarray(disk_y, dtype=float).reshape(-1)


#: candidate monomials a^p b^-q of the hold table, tried in growing sets until the hold is represented
_HOLD_BASES = (tuple((p, q) for q in (0, 1) for p in range(4)),
               tuple((p, q) for q in (0, 1, 2) for p in range(6)),
               tuple((p, q) for q in (-1, 0, 1, 2, 3) for p in range(8)))
#: ... and of the interpolation table: a^p b^-(p + m), i.e. (tau / d)^p d^-m, polynomials of the fraction of the
#: step times the powers of d that the dimensions of value, rate and acceleration weights can carry
_INTERP_BASES = (tuple((p, p + m) for p in range(6) for m in range(-2, 3)),
                 tuple((p, p + m) for p in range(8) for m in range(-2, 3)))
#: derivative order of the six columns z = (value, rate, acceleration now, then at the other point)
_COLUMN_ORDER = np.array([0, 1, 2, 0, 1, 2])


def _fit_table(weights, variants, bases, fit_pts, chk_pts, h_ref, what):
    """Fit weights(a, b, v) (3 x 6, SI) as sum_t C[v, c, k, t] a^p_t b^-q_t for each variant v; returns (p, q, C)
    with C in SI units, or None when no basis represents the weights to 1e-10.

    The fit is made on dimensionless weights (W[c, k] h_ref^(c - order_k): a rate weight on a value is 1/s, an
    acceleration weight on a value 1/s^2), with equilibrated columns; coefficients below 1e-8 of their entry's
    largest are then dropped and the rest fitted again (a weight polynomial has a few exact terms: the dropped
    ones are fit noise, which would grow with a^p far from the fitting points), kept if the check still passes."""
    scale = float(h_ref) ** (np.arange(3)[:, None] - _COLUMN_ORDER[None, :])     # SI -> dimensionless

    def check(C, p, q, v):
        for a, b in chk_pts(v):
            W = weights(a, b, v) * scale
            fit = np.tensordot(C, a ** p * (1.0 if b is None else b ** -q), axes=1)
            if np.max(np.abs(fit - W)) > 1e-10 * max(1.0, np.max(np.abs(W))):
                return False
        return True
    for basis in bases:
        p = np.array([t[0] for t in basis], dtype=float)
        q = np.array([t[1] for t in basis], dtype=float)
        C = np.zeros((len(variants), 3, 6, len(basis)))
        ok = True
        for iv, v in enumerate(variants):
            pts = fit_pts(v)
            use = np.ones(len(basis), bool) if pts[0][1] is not None else (q == 0)
            X = np.array([[a ** pp * (1.0 if b is None else b ** -qq) for pp, qq in zip(p[use], q[use])]
                          for a, b in pts])
            Y = np.array([(weights(a, b, v) * scale).ravel() for a, b in pts])
            nrm = np.linalg.norm(X, axis=0)          # equilibrated columns: a^7 and b^-3 differ by 1e5
            sol = (np.linalg.lstsq(X / nrm, Y, rcond=None)[0] / nrm[:, None]).T
            pruned = np.zeros_like(sol)
            for e in range(sol.shape[0]):
                keep = np.abs(sol[e]) > 1e-8 * np.max(np.abs(sol[e]))
                if keep.any():
                    pruned[e, keep] = np.linalg.lstsq(X[:, keep] / nrm[keep], Y[:, e], rcond=None)[0] / nrm[keep]
            for cand in (pruned, sol):
                Cv = np.zeros((3, 6, len(basis)))
                Cv[..., use] = cand.reshape(3, 6, -1)
                if check(Cv, p, q, v):
                    C[iv] = Cv
                    break
            else:
                ok = False
        if ok:
            return p, q, C / scale[None, :, :, None]
    raise ExportError(f"{what} is not a polynomial in the time into the step and 1/(the other length) of the "
                      "degrees the native runtime tabulates")


def hold_table(h_ref: float):
    """The library's input hold as data for the C runtime: ``(p, q, C)`` with the weights of
    :func:`rotor_model.solvers.hold.hold_weights` at time tau into the step and previous step dt_prev

        W[v, c, k](tau, dt_prev) = sum_t C[v, c, k, t] a^p_t b^-q_t,   a = tau / h_ref, b = dt_prev / h_ref

    (v = 0: no previous point, v = 1: with one). The hold stays defined once, in Python: this fits its weights
    on sample points and checks the fit on others (to 1e-10 of the dimensionless weights, 10x below the FMU's
    1e-9 agreement with the library; a Taylor hold fits to round-off, a cubic Hermite extrapolation to ~1e-12); a
    hold that depends on more than tau and dt_prev, or is not such a polynomial, is refused."""
    from ..solvers import hold
    hw = hold.hold_weights

    def weights(a, b, v):
        bb = None if v == 0 else b * h_ref
        W = np.asarray(hw(a * h_ref, 1, bb), dtype=float)[0]
        W2 = np.asarray(hw(a * h_ref / 2, 2, bb), dtype=float)[1]
        if not np.allclose(W, W2, rtol=1e-13, atol=1e-13):
            raise ExportError("the input hold (rotor_model.solvers.hold.hold_weights) depends on more than the "
                              "time into the step and the previous step; the native runtime cannot tabulate it")
        return W
    rng = np.random.default_rng(0)
    fit_a, fit_b = np.linspace(0.1, 4.0, 17), np.array([0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0])
    chk = [(rng.uniform(0.05, 5.0), rng.uniform(0.3, 5.0)) for _ in range(40)]
    return _fit_table(weights, (0, 1), _HOLD_BASES,
                      lambda v: [(a, b if v else None) for a in fit_a for b in (fit_b if v else fit_b[:1])],
                      lambda v: [(a, b if v else None) for a, b in chk], h_ref,
                      "the input hold (rotor_model.solvers.hold.hold_weights)")


def interpolation_table(h_ref: float):
    """The library's interpolation inside a step whose both ends are known (the correction of a communication
    step and the interior load nodes, :func:`rotor_model.solvers.hold.interpolation_weights`) as data for the C
    runtime: ``(p, q, C)`` with, at time tau into a step of length d,

        W[c, k](tau, d) = sum_t C[0, c, k, t] a^p_t b^-q_t,   a = tau / h_ref, b = d / h_ref

    in the layout of :func:`hold_table` (z: the end's value, rate, acceleration, then the start's). Fitted on
    sample points 0 < tau <= d and checked on others, to 1e-10 of the dimensionless weights; refused (like the
    hold) when the interpolation depends on more than tau and d or is not such a polynomial."""
    from ..solvers import hold
    iw = hold.interpolation_weights

    def weights(a, b, v):
        W = np.asarray(iw(a * h_ref, 1, b * h_ref), dtype=float)[0]
        W2 = np.asarray(iw(a * h_ref / 2, 2, b * h_ref), dtype=float)[1]
        if not np.allclose(W, W2, rtol=1e-12, atol=1e-12 * max(1.0, np.max(np.abs(W)))):
            raise ExportError("the interpolation (rotor_model.solvers.hold.interpolation_weights) depends on more "
                              "than the time into the step and the step; the native runtime cannot tabulate it")
        return W
    rng = np.random.default_rng(1)
    fit = [(f * b, b) for b in (0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0) for f in np.linspace(0.05, 1.0, 11)]
    chk = [(f * b, b) for f, b in zip(rng.uniform(0.02, 1.0, 40), rng.uniform(0.2, 10.0, 40))]
    return _fit_table(weights, (0,), _INTERP_BASES, lambda v: fit, lambda v: chk, h_ref,
                      "the interpolation (rotor_model.solvers.hold.interpolation_weights)")


def _tilt_limit() -> float:
    from ..cosim import TILT_LIMIT
    return float(TILT_LIMIT)


def check_file(data: bytes) -> dict:
    """Parse the header of a model file and verify size and checksum (the runtime's checks, for tests)."""
    if len(data) < HEADER.size + 8:
        raise ExportError(f"model file: {len(data)} bytes, shorter than the {HEADER.size + 8}-byte minimum")
    h = HEADER.unpack_from(data)
    if h[0] != MAGIC or h[1] != FORMAT_VERSION or h[3] != len(data):
        raise ExportError(f"model file: magic {h[0]!r}, version {h[1]}, size {h[3]} (expected {MAGIC!r}, "
                          f"{FORMAT_VERSION}, {len(data)})")
    if struct.unpack_from("<Q", data, len(data) - 8)[0] != fnv1a64(data[:-8]):
        raise ExportError("model file: checksum mismatch")
    keys = ("r", "n_lin", "nd", "nu", "nv", "n_trans", "corrections", "gravity", "names", "message", "n_nodes",
            "hold_terms", "interp_terms")
    return {"guid": h[4].rstrip(b"\0").decode(), **dict(zip(keys, h[5:18])), "speed": h[19], "dt": h[21]}
