"""Measurement sets of the default rig made by ROSS 3.1, with ROSS's own fault and effect models as truths.

Run under the ROSS environment (Python >= 3.13, ``requirements.txt`` beside this file), from the repository root::

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD nice -n 10 /work/ross-venv/bin/python tools/ross_battery/generate.py \
        --out tests/data/ross_battery

It writes ``<out>/sets/<set>/`` (``measurement.json`` + CSVs, format "rotor-measurements/1", rig null = the
project's default rig) and the truth of each set to ``<out>/truth/<set>.json``, outside the set folder. Set
names (``ross_000`` ...) are shuffled, so a name says nothing about the cause. Deterministic in ``--seed``.

The truth rotor is ``tools/ross_rig.py``'s ROSS model of the default rig (ROSS's own Cowper shear coefficient,
no rotating internal damping: the model-form difference is deliberate), changed by one ROSS effect:

* ``clean``: nothing;
* ``crack_gasch`` / ``crack_mayes``: ``ross.faults.Crack`` (breathing crack, Gasch or Mayes law) on one element,
  with two corrections of ROSS 3.1's implementation (:func:`crack_class`; ``--ross-crack as_shipped`` keeps ROSS's
  own): the coupling term of the rotated crack stiffness, which ROSS drops, is kept, and the crack compliance
  takes the Poisson ratio :data:`CRACK_POISSON` instead of the equivalent material's E / (2 G) - 1 = 3.28;
* ``misalignment_flex``: ``MisalignmentFlex`` (parallel, angular or combined) at the drive-end element;
* ``misalignment_rigid``: ``MisalignmentRigid`` at the drive-end element (on this rig it changes mainly the 1X,
  by 1-20 %, most at 400 rpm, and gives no measurable 2X);
* ``rubbing``: ``ross.faults.Rubbing`` at disk D1 (outside the project's effect list), the stator clearance a
  fraction 0.90-0.98 of the largest radius of D1's gravity-sagged 1X orbit at the top speed (so it rubs on part
  of each turn at 992 rpm only);
* ``added_disk`` / ``point_mass``: an extra ``DiskElement`` (collar with Id, Ip) or a point mass on a node;
* ``cross_coupling``: cross-coupled stiffness kxy/kyx in one ``BearingElement`` (symmetric or skew);
* ``pedestal``: one bearing linked (``n_link``) to a ``PointMass`` on springs to the ground;
* ``drift``: the eight coefficients of both bearings drifted.

Records of every set: ``frf_d2x``, ``frf_d2z`` (impact FRFs at rest, 400 lines 0.625-250 Hz, all four probes:
``Rotor.run_freq_response`` at speed 0 of the effect's linear rotor; the time-domain faults have none at rest) and
``run_400``, ``run_700``, ``run_992``: constant-speed runs, 1 s at 1 kHz, at a true speed drawn around the
nominal one (nominal x (1 + U(-1e-3, 1e-3))): the record says the nominal ``speed_rpm``; ``time_s`` is keyphasor
time counted from the last keyphasor pulse before the window, so the phase drifts by (true - nominal) speed x
time over the record, as with a real drive.

Time integration (ROSS's): the linear part of every run is started on its own steady state (gravity sag + 1X
unbalance response from ROSS's static solve and ``run_unbalance_response``) so that no start-up transient needs
10 s to decay: linear rotors go through ``run_time_response`` (lsim, dt 0.5 ms) from that initial state over
3 s (the flexible-misalignment forces, prescribed in time, added to the unbalance); the state-dependent faults
(crack, rigid misalignment, rubbing) integrate the deviation z = y - y_lin with ROSS's Newmark scheme (``method=
'newmark'``, dt 0.5 ms at 992 rpm, 1 ms below, 3 s) with the fault's own force law evaluated at y_lin + z (``add_to_RHS``). A fault's
force is faded in over the first second (1 - cos ramp) so that its onset leaves little free vibration; the
window is the last second (1 s of settling, > 1 time constant of the slowest mode, 0.9 s).

Noise (1 %, no ``noise_std`` in the files): runs: white, std 1 % of the RMS of the channels' AC part (one level
for the four probes), plus a probe gap offset U(-0.5, 0.5) mm per channel (``dc_valid`` false). FRFs: complex,
std 1 % of |H| per line plus a floor of 0.1 % of the record's RMS |H| (the cross channels of a symmetric rotor
are pure floor). Values are written with 6 significant digits.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

import ross_rig

from rotor_model.rig import default_rig

NOMINAL_RPM = (400, 700, 992)
SENSORS = (("D1x", "D1", "x"), ("D1z", "D1", "z"), ("D2x", "D2", "x"), ("D2z", "D2", "z"))
N_FREQ, F_MAX = 400, 250.0
DT, FS_OUT, WINDOW = 5e-4, 1000.0, 1.0
T_LSIM, T_NEWMARK, T_RAMP = 3.0, 3.0, 1.0
NOISE, FRF_FLOOR, PROBE_OFFSET = 0.01, 0.001, 0.5e-3

#: Poisson ratio in the crack compliance (1 - nu^2) / (E R^3) of the Papadopoulos-Dimarogonas coefficients. The
#: equivalent isotropic material of tools/ross_rig.py has nu = E / (2 G_s) - 1 = 3.28 (a laminate's E and G are not
#: those of an isotropic solid), which makes 1 - nu^2 = -9.7: a negative compliance ten times too large.
CRACK_POISSON = 0.3

#: cause -> number of sets (>= 40 in all)
PLAN = {"clean": 6, "crack_gasch": 4, "crack_mayes": 4, "misalignment_flex": 4, "misalignment_rigid": 2,
        "rubbing": 4, "added_disk": 4, "point_mass": 3, "cross_coupling": 5, "pedestal": 5, "drift": 5}
#: ROSS effect -> the project's effect id that names it ("rubbing" is outside the project's list)
EXPECTED = {"clean": "none", "crack_gasch": "breathing_crack", "crack_mayes": "breathing_crack",
            "misalignment_flex": "misalignment", "misalignment_rigid": "misalignment", "rubbing": "rubbing",
            "added_disk": "added_mass", "point_mass": "added_mass", "cross_coupling": "bearing_cross_coupling",
            "pedestal": "base_flexibility", "drift": "parameter_drift"}


# ------------------------------------------------------------------------------------------------------------
# cases
# ------------------------------------------------------------------------------------------------------------
def _u(rng, a, b):
    return float(rng.uniform(a, b))


def draw_case(kind: str, rng, rig) -> dict:
    """Parameters of one set: ROSS inputs (``ross``) and the truth in the project's terms (``truth``)."""
    brg = {b.key: b for b in rig.bearings}
    case = {"kind": kind, "expected_cause": EXPECTED[kind], "ross": {}, "truth": {}}
    R, T = case["ross"], case["truth"]
    if kind in ("crack_gasch", "crack_mayes"):
        el = int(rng.integers(8, 31))                 # project element 8..30 (1-based) = ROSS element el - 1
        R.update(n=el - 1, depth_ratio=_u(rng, 0.25, 0.5), model="Gasch" if kind == "crack_gasch" else "Mayes")
        T.update(location={"element": el, "nodes": [el, el + 1]}, size={"depth_ratio": R["depth_ratio"]})
    elif kind == "misalignment_flex":
        mtype = ["parallel", "angular", "combined"][int(rng.integers(3))]
        ang = math.radians(_u(rng, 0.5, 2.0))
        R.update(n=0, mis_type=mtype, mis_distance_x=_u(rng, -1, 1) * 2e-4, mis_distance_y=_u(rng, -1, 1) * 2e-4,
                 mis_angle=ang, radial_stiffness=_u(rng, 10e3, 40e3), bending_stiffness=_u(rng, 10e3, 40e3))
        T.update(location={"element": 1, "nodes": [1, 2], "node": 1}, size={k: R[k] for k in R if k != "n"})
    elif kind == "misalignment_rigid":
        R.update(n=0, mis_distance=_u(rng, 0.5e-6, 2e-6))
        T.update(location={"element": 1, "nodes": [1, 2], "node": 1}, size={"mis_distance": R["mis_distance"]},
                 note="ROSS's rigid-coupling model; on this rig it changes mainly the 1X (by 1-20 %, most at "
                      "400 rpm) and gives no measurable 2X")
    elif kind == "rubbing":
        R.update(n=rig.disks[0].node - 1, clearance_frac=_u(rng, 0.90, 0.98),
                 contact_stiffness=_u(rng, 2e5, 1e6), contact_damping=_u(rng, 10, 50),
                 friction_coeff=_u(rng, 0.1, 0.3))
        T.update(location={"node": rig.disks[0].node, "station": "D1"},
                 size={k: R[k] for k in R if k != "n"})
    elif kind in ("added_disk", "point_mass"):
        node = int(rng.integers(2, 34))
        m = _u(rng, 0.04, 0.15)
        if kind == "added_disk":
            r = _u(rng, 0.02, 0.05)                  # a collar of radius r: Ip = m r^2 / 2, Id = Ip / 2
            Ip, Id = m * r * r / 2, m * r * r / 4
        else:
            Ip = Id = 0.0
        R.update(n=node - 1, m=m, Id=Id, Ip=Ip)
        T.update(location={"node": node}, size={"mass": m, "Id": Id, "Ip": Ip})
    elif kind == "cross_coupling":
        key = ["bearing1", "bearing2"][int(rng.integers(2))]
        b = brg[key]
        rho = _u(rng, 0.2, 0.5) * (1 if rng.random() < 0.5 else -1)
        k = rho * math.sqrt(b.kxx * b.kzz)
        skew = bool(rng.random() < 0.5)
        kxz, kzx = k, (-k if skew else k)
        R.update(bearing=key, kxz=kxz, kzx=kzx)
        T.update(location={"bearing": key, "station": b.station, "node": b.node},
                 size={"kxz": kxz, "kzx": kzx, "rho": rho, "form": "skew" if skew else "symmetric"})
    elif kind == "pedestal":
        key = ["bearing1", "bearing2"][int(rng.integers(2))]
        b = brg[key]
        m = _u(rng, 0.5, 3.0)
        out = {"mass": m}
        for d in ("x", "z"):
            f = _u(rng, 40.0, 150.0)
            k = m * (2 * math.pi * f) ** 2
            out[f"k{d}{d}"] = k
            out[f"d{d}{d}"] = 2 * _u(rng, 0.02, 0.05) * math.sqrt(k * m)
            out[f"f_{d}_hz"] = f
        R.update(bearing=key, **out)
        T.update(location={"bearing": key, "station": b.station, "node": b.node}, size=out)
    elif kind == "drift":
        while True:
            lf = {f"{key}.{f}": _u(rng, -0.35, 0.35) for key in brg for f in ("kxx", "kzz", "dxx", "dzz")}
            if sum(abs(v) > math.log(1.15) for v in lf.values()) >= 2:
                break
        fac = {k: math.exp(v) for k, v in lf.items()}
        R.update(factors=fac)
        T.update(location={"bearings": sorted(brg)}, size={"factors": fac,
                 "values": {k: getattr(brg[k.split(".")[0]], k.split(".")[1]) * v for k, v in fac.items()}})
    elif kind != "clean":
        raise ValueError(f"kind: expected one of {sorted(PLAN)}, got {kind!r}")
    return case


def truth_rotor(rig, case):
    """The ROSS rotor of a case (time-domain faults are added in :func:`run_record`)."""
    R, kind = case["ross"], case["kind"]
    bearings = [dict(n=b.node - 1, tag=b.key, **ross_rig.bearing_blocks(b)) for b in rig.bearings]
    extra_disks, pms, extra_brg = [], [], []
    if kind in ("added_disk", "point_mass"):
        extra_disks.append((R["n"], R["m"], max(R["Id"], 1e-12), max(R["Ip"], 1e-12)))
    elif kind == "cross_coupling":
        kw = next(k for k in bearings if k["tag"] == R["bearing"])
        kw["kxy"], kw["kyx"] = -R["kxz"], -R["kzx"]        # project (x, z) -> ROSS (-x, z): off-diagonals flip
    elif kind == "pedestal":
        n_pm = len(rig.node_positions)                      # first free ROSS node number after the shaft
        kw = next(k for k in bearings if k["tag"] == R["bearing"])
        kw["n_link"] = n_pm
        pms.append({"n": n_pm, "m": R["mass"], "tag": "pedestal"})
        extra_brg.append({"n": n_pm, "kxx": R["kxx"], "kyy": R["kzz"], "cxx": R["dxx"], "cyy": R["dzz"],
                          "tag": "pedestal_support"})
    elif kind == "drift":
        for kw in bearings:
            for f, rf in (("kxx", "kxx"), ("kzz", "kyy"), ("dxx", "cxx"), ("dzz", "cyy")):
                kw[rf] *= R["factors"][f"{kw['tag']}.{f}"]
    return ross_rig.build_rotor(rig, bearings=bearings, extra_disks=extra_disks, point_masses=pms,
                                extra_bearings=extra_brg)


# ------------------------------------------------------------------------------------------------------------
# records
# ------------------------------------------------------------------------------------------------------------
def _sensor_rows():
    rig = default_rig()
    st = {c.station: c.node for c in rig.disks + rig.bearings}
    return [(name, *ross_rig.sensor_dof(st[s], d)) for name, s, d in SENSORS], st


def frf_records(rotor, rng):
    rows, st = _sensor_rows()
    f = np.linspace(F_MAX / N_FREQ, F_MAX, N_FREQ)
    with contextlib.redirect_stdout(io.StringIO()):
        H = rotor.run_freq_response(speed_range=tuple(2 * np.pi * f), speed=0.0).freq_resp
    out = []
    for d in ("x", "z"):
        j, sj = ross_rig.sensor_dof(st["D2"], d)
        chans = {name: si * sj * H[i, j, :] for name, i, si in rows}
        rms = math.sqrt(np.mean([np.mean(np.abs(h) ** 2) for h in chans.values()]))
        noisy = {}
        for name, h in chans.items():
            s = NOISE * np.abs(h) + FRF_FLOOR * rms
            noisy[name] = h + s * (rng.standard_normal(h.size) + 1j * rng.standard_normal(h.size)) / math.sqrt(2)
        out.append({"id": f"frf_d2{d}", "kind": "frf", "speed_rpm": 0, "station": "D2", "direction": d,
                    "frequency_hz": f, "channels": noisy})
    return out


def _linear_steady(rotor, rig, W, t):
    """y_lin(t), its velocity (ndof x n_t) and ROSS's unbalance + gravity force (n_t x ndof)."""
    n = rotor.ndof
    lat = np.array([k for k in range(n) if k % ross_rig.NDOF in (0, 1, 3, 4)])
    K, M = rotor.K(W), rotor.M(W)
    grav = rotor.gravitational_force()
    q_s = np.zeros(n)
    q_s[lat] = np.linalg.solve(K[np.ix_(lat, lat)], grav[lat])
    nodes = [d.node - 1 for d in rig.disks]
    mags = [d.unbalance for d in rig.disks]
    phs = [math.radians(d.unbalance_phase_deg) + math.pi / 2 for d in rig.disks]
    with contextlib.redirect_stdout(io.StringIO()):
        X = rotor.run_unbalance_response(nodes, mags, phs, speed_range=[W]).forced_resp[:, 0]
    e = np.exp(1j * W * t)
    y = q_s[:, None] + np.real(X[:, None] * e[None, :])
    v = np.real(1j * W * X[:, None] * e[None, :])
    F = rotor.unbalance_force_over_time(nodes, mags, phs, W, t).T + grav[None, :]
    del M
    return y, v, F


def crack_class(rs, variant: str = "coupled"):
    """The crack law of the crack sets: ROSS 3.1's ``Crack`` (``as_shipped``), or the same with two corrections
    (``coupled``, the default of the committed sets).

    ROSS's Gasch and Mayes cracks rotate the crack's two stiffnesses (ke along the crack's axis e at the rotor angle
    ap, kn across it) into the inertial frame, K = T^T diag(ke, kn) T, and then build the element from K[0, 0] and
    K[1, 1] only: the coupling K[0, 1] = (ke - kn) cos ap sin ap is dropped. What is left is not a rotating crack
    but two stiffnesses that pulsate along the fixed x and y axes, whose load on the gravity sag is a vertical
    force fixed in the base frame: a misalignment's signature, not a crack's. ``coupled`` adds the coupling on the
    same two deflection measures ROSS uses for the diagonal (its cantilever transformations: the tip deflection
    of each plane relative to the tangent at the element's first node), so the cracked element is the frozen crack
    rotated with the rotor. It also rescales ROSS's compliance coefficients from the material's Poisson ratio to
    :data:`CRACK_POISSON`. Checked by ``check_crack.py`` (rotation invariance, and equality with ROSS's own where
    the coupling vanishes)."""
    if variant == "as_shipped":
        return rs.Crack
    if variant != "coupled":
        raise ValueError(f"ross crack variant: expected 'coupled' or 'as_shipped', got {variant!r}")

    class CoupledCrack(rs.Crack):
        def _get_coefficient(self, coeff):
            nu = self.shaft_elem.material.Poisson
            return super()._get_coefficient(coeff) * (1 - CRACK_POISSON ** 2) / (1 - nu ** 2)

        def _compute_crack_stiffness_gasch_mayes(self, Kmodel):
            K = np.array(super()._compute_crack_stiffness_gasch_mayes(Kmodel), dtype=float)
            L = self.shaft_elem.L
            tx = np.array([-1.0, -L, 1.0, 0.0])      # ROSS's Toxy[:, 0] on (x1, beta1, x2, beta2)
            ty = np.array([-1.0, L, 1.0, 0.0])       # ROSS's Toyz[:, 0] on (y1, alpha1, y2, alpha2)
            ix, iy = [0, 4, 6, 10], [1, 3, 7, 9]
            K[np.ix_(ix, iy)] += Kmodel[0, 1] * np.outer(tx, ty)
            K[np.ix_(iy, ix)] += Kmodel[0, 1] * np.outer(ty, tx)
            return K
    return CoupledCrack


def _ramp(t):
    """Smooth onset 0 -> 1 over T_RAMP of a fault's force, so that it excites little free vibration."""
    return np.where(t < T_RAMP, 0.5 - 0.5 * np.cos(np.pi * np.minimum(t, T_RAMP) / T_RAMP), 1.0)


def run_record(rotor, rig, case, nominal_rpm, true_rpm, rng, crack_variant="coupled"):
    """One constant-speed run: ROSS time integration, last second, noise, keyphasor time."""
    import ross as rs
    W = true_rpm * math.pi / 30
    kind, R = case["kind"], case["ross"]
    newmark = kind in ("crack_gasch", "crack_mayes", "misalignment_rigid", "rubbing")
    # Newmark at 1 ms below 992 rpm: there 2X (13, 23 Hz) lies well below the 30 Hz modes, and the scheme's
    # frequency error (w dt)^2 / 12 = 0.2 % changes its response by < 0.1 %; at 992 rpm 2X (33 Hz) sits beside
    # them, hence 0.5 ms (0.08 %, against half-power bandwidths of 1.2 %)
    dt = 1e-3 if newmark and nominal_rpm < 900 else DT
    t = np.arange(round((T_NEWMARK if newmark else T_LSIM) / dt) + 1) * dt
    y_lin, v_lin, F = _linear_steady(rotor, rig, W, t)
    if kind == "rubbing":
        i = ross_rig.NDOF * R["n"]
        if np.max(np.hypot(y_lin[i], y_lin[i + 1])) < case["truth"]["size"]["clearance"]:
            newmark = False      # no contact at this speed: the rotor is linear, y = y_lin exactly
    n = rotor.ndof
    with contextlib.redirect_stdout(io.StringIO()):
        if not newmark:
            if kind == "misalignment_flex":
                fault = rs.MisalignmentFlex(rotor, n=R["n"], mis_type=R["mis_type"],
                                            mis_distance_x=R["mis_distance_x"], mis_distance_y=R["mis_distance_y"],
                                            mis_angle=R["mis_angle"], radial_stiffness=R["radial_stiffness"],
                                            bending_stiffness=R["bending_stiffness"])
                F = F + (fault.compute_reaction_force(W * t) * _ramp(t)[None, :]).T
            if kind == "rubbing":
                Y = y_lin
            else:
                ic = np.concatenate([y_lin[:, 0], v_lin[:, 0]])
                res = rotor.run_time_response(W, F, t, ic=ic)
                Y = res.yout.T
        else:
            ang = W * t
            ramp = _ramp(t)
            if kind.startswith("crack"):
                fault = crack_class(rs, crack_variant)(rotor, n=R["n"], depth_ratio=R["depth_ratio"],
                                                       crack_model=R["model"])
                fault.forces = np.zeros((n, t.size))

                def extra(step, **st):
                    return ramp[step] * fault._get_force_in_time(step, y_lin[:, step] + st["disp_resp"], ang[step])
            elif kind == "misalignment_rigid":
                fault = rs.MisalignmentRigid(rotor, n=R["n"], mis_distance=R["mis_distance"])
                fault._initialize_params(W)
                fault.forces = np.zeros((n, t.size))

                def extra(step, **st):
                    return ramp[step] * fault._get_force_over_time(step, y_lin[:, step] + st["disp_resp"], ang[step])
            else:
                fault = rs.Rubbing(rotor, R["n"], case["truth"]["size"]["clearance"], R["contact_stiffness"],
                                   R["contact_damping"], R["friction_coeff"])
                fault.forces = np.zeros((n, t.size))

                def extra(step, **st):
                    return ramp[step] * fault._get_force_over_time(step, y_lin[:, step] + st["disp_resp"],
                                                                   v_lin[:, step] + st["velc_resp"], W)
            kw = {}
            if kind == "rubbing":
                # the contact law is not in ROSS's Newton Jacobian: iterate to 1e-4 N (3e-6 of the 1X unbalance
                # force at 992 rpm) instead of 1e-6 N, which the friction switch can keep from converging
                kw["tol"] = 1e-4
            try:
                res = rotor.run_time_response(W, np.zeros((t.size, n)), t, method="newmark", add_to_RHS=extra, **kw)
            except RuntimeError:          # Newton diverged: ROSS's robust Newmark variant
                fault.forces[:] = 0.0
                res = rotor.run_time_response(W, np.zeros((t.size, n)), t, method="newmark", add_to_RHS=extra,
                                              newmark_type="robust", **kw)
            Y = y_lin + res.yout.T
    rows, _ = _sensor_rows()
    step = round(1.0 / (FS_OUT * dt))
    n_out = round(WINDOW * FS_OUT)
    i0 = t.size - 1 - (n_out - 1) * step
    idx = i0 + step * np.arange(n_out)
    t_kp = 2 * math.pi * math.floor(W * t[i0] / (2 * math.pi)) / W      # last keyphasor pulse before the window
    chans = {name: si * Y[i, idx] for name, i, si in rows}
    rms = math.sqrt(np.mean([np.var(c) for c in chans.values()]))
    noisy = {k: c + NOISE * rms * rng.standard_normal(c.size) + rng.uniform(-PROBE_OFFSET, PROBE_OFFSET)
             for k, c in chans.items()}
    return {"id": f"run_{nominal_rpm}", "kind": "time", "speed_rpm": nominal_rpm, "time_s": t[idx] - t_kp,
            "channels": noisy}


# ------------------------------------------------------------------------------------------------------------
# files
# ------------------------------------------------------------------------------------------------------------
def _fmt(a):
    return [f"{v:.6g}" for v in a]


def write_set(folder: Path, records, description: str):
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for r in records:
        fname = f"{r['id']}.csv"
        if r["kind"] == "frf":
            header = ["frequency_hz"] + [f"{c}_{p}" for c in r["channels"] for p in ("re", "im")]
            cols = [_fmt(r["frequency_hz"])]
            for h in r["channels"].values():
                cols += [_fmt(h.real), _fmt(h.imag)]
            entries.append({"id": r["id"], "kind": "frf", "file": fname, "speed_rpm": 0,
                            "excitation": {"station": r["station"], "direction": r["direction"]},
                            "channels": list(r["channels"])})
        else:
            header = ["time_s"] + list(r["channels"])
            cols = [[f"{v:.9f}" for v in r["time_s"]]] + [_fmt(c) for c in r["channels"].values()]
            entries.append({"id": r["id"], "kind": "time", "file": fname, "speed_rpm": r["speed_rpm"],
                            "base_motion": None, "channels": list(r["channels"]), "dc_valid": False,
                            "steady": True, "sample_rate_hz": FS_OUT})
        lines = [",".join(header)] + [",".join(row) for row in zip(*cols)]
        (folder / fname).write_text("\n".join(lines) + "\n")
    doc = {"format": "rotor-measurements/1", "description": description, "rig": None, "records": entries}
    (folder / "measurement.json").write_text(json.dumps(doc, indent=2) + "\n")


def make_set(rig, case, folder: Path, truth_path: Path, seed: int, crack_variant: str = "coupled"):
    import ross
    if folder.resolve() in truth_path.resolve().parents:
        raise ValueError(f"truth_path: expected a path outside the set folder {folder}, got {truth_path}")
    rng = np.random.default_rng(seed)
    rotor = truth_rotor(rig, case)
    records = frf_records(rotor, rng)
    true_rpm = {str(rpm): rpm * (1 + float(rng.uniform(-1e-3, 1e-3))) for rpm in NOMINAL_RPM}
    if case["kind"] == "rubbing":     # one stator clearance for all runs: a fraction of the top-speed orbit radius
        W = true_rpm[str(max(NOMINAL_RPM))] * math.pi / 30
        y, _, _ = _linear_steady(rotor, rig, W, np.linspace(0, 2 * math.pi / W, 64))
        i = ross_rig.NDOF * case["ross"]["n"]
        case["truth"]["size"]["clearance"] = case["ross"]["clearance_frac"] * float(np.max(np.hypot(y[i], y[i + 1])))
    for rpm in NOMINAL_RPM:
        records.append(run_record(rotor, rig, case, rpm, true_rpm[str(rpm)], rng, crack_variant))
    write_set(folder, records, "default rig measured on a ROSS model (tools/ross_battery); 1 % noise")
    truth_path.parent.mkdir(parents=True, exist_ok=True)
    truth = {"set": folder.name, "cause": case["expected_cause"], "ross_effect": case["kind"],
             "location": case["truth"].get("location", {}), "size": case["truth"].get("size", {}),
             "note": case["truth"].get("note", ""), "ross_inputs": case["ross"], "true_speed_rpm": true_rpm,
             "seed": seed, "ross_version": ross.__version__,
             **({"ross_crack": {"variant": crack_variant, "poisson": CRACK_POISSON if crack_variant == "coupled"
                                else None}} if case["kind"].startswith("crack") else {}),
             "noise": {"runs": "white, 1 % of the channels' AC RMS, probe offset U(-0.5, 0.5) mm",
                       "frf": "complex, 1 % of |H| plus 0.1 % of the record's RMS |H|"}}
    truth_path.write_text(json.dumps(truth, indent=2, default=float) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "tests" / "data" / "ross_battery"))
    ap.add_argument("--seed", type=int, default=20261216)
    ap.add_argument("--only", nargs="*", help="set names to (re)make, e.g. ross_003")
    ap.add_argument("--part", default="1/1", help="i/n: make every n-th set from the i-th (parallel runs)")
    ap.add_argument("--skip-existing", action="store_true", help="keep sets whose truth file exists")
    ap.add_argument("--kinds", nargs="*", help="make only the first set of each of these kinds (a quick check)")
    ap.add_argument("--ross-crack", default="coupled", choices=("coupled", "as_shipped"),
                    help="crack law of the crack sets (see crack_class; the committed sets: coupled)")
    a = ap.parse_args(argv)
    rig = default_rig()
    kinds = [k for k, m in PLAN.items() for _ in range(m)]
    order = np.random.default_rng(a.seed).permutation(len(kinds))
    out = Path(a.out)
    part, n_parts = (int(v) for v in a.part.split("/"))
    for j, k in enumerate(order):
        name = f"ross_{int(k):03d}"
        if int(k) % n_parts != part - 1:
            continue
        if a.only and name not in a.only:
            continue
        if a.skip_existing and (out / "truth" / f"{name}.json").is_file():
            continue
        if a.kinds is not None:
            if kinds[j] not in a.kinds:
                continue
            a.kinds.remove(kinds[j])
        rng = np.random.default_rng([a.seed, j])
        case = draw_case(kinds[j], rng, rig)
        t0 = time.perf_counter()
        make_set(rig, case, out / "sets" / name, out / "truth" / f"{name}.json", int(rng.integers(2 ** 31)),
                 a.ross_crack)
        print(f"{name}: {kinds[j]} ({time.perf_counter() - t0:.1f} s)", flush=True)
    return 0


if __name__ == "__main__":
    import warnings
    warnings.filterwarnings("ignore")
    sys.exit(main())
