"""The project's default rig written in ROSS's own elements (ROSS 3.1, ``ross-rotordynamics``).

Run under the ROSS environment (Python >= 3.13)::

    cd <repo> && PYTHONPATH=$PWD /work/ross-venv/bin/python tools/ross_rig.py      # prints the validation table

What is mapped, and how:

* Shaft: 33 ROSS ``ShaftElement`` of the rig's tube (OD 18 mm, ID 12.8 mm) at the rig's node positions, in an
  equivalent isotropic ROSS ``Material``: ``E = EI / I`` and ``rho = rhoS / S`` from the project's laminate
  homogenization (so that EI, rho S and rho I per length are the project's), and ``G_s`` = the homogenised
  in-plane shear modulus G_eq. ROSS then derives Poisson = E / (2 G_s) - 1 and its own Cowper shear coefficient
  from it, which differs from the project's (Cowper with the UD ply's Poisson ratio): kappa G S is about 16 %
  higher in ROSS. ``match_shear=True`` instead solves G_s so that ROSS's kappa G S equals the project's.
* Disks: ``DiskElement`` with the project's rigid-disk m, Id, Ip.  Bearings: ``BearingElement`` with the
  rig's 2x2 stiffness and damping.  ROSS has no rotating internal (Kelvin-Voigt) damping.
* Axes: ROSS has z along the shaft, y up and the spin taking x toward y. The project has y along the shaft, z up
  and the spin taking z toward x. The proper rotation that keeps "up" and the spin sense is
  ``X_ross = -x``, ``Y_ross = z``, ``Z_ross = y``; rotations: ``alpha_ross = -theta``, ``beta_ross = psi``.
  A unit (u, w) vector of the project is (-u, w) in ROSS; a 2x2 bearing block [[kxx, kxz], [kzx, kzz]] becomes
  [[kxx, -kxz], [-kzx, kzz]]; an unbalance phase alpha (from +z toward +x) becomes alpha + 90 deg in ROSS
  (from +X toward +Y).
* Nodes: project node k (1-based) is ROSS node k - 1 (0-based); ROSS has 6 DOFs per node
  (x, y, z, alpha, beta, theta); the axial and torsional DOFs are free (rigid-body modes at 0 Hz) and uncoupled.
"""
from __future__ import annotations

import math
import os
import sys
import warnings

import numpy as np

warnings.filterwarnings("ignore")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

NDOF = 6           #: ROSS DOFs per node
SIGN = {"x": -1.0, "z": 1.0}     #: project direction -> sign of the ROSS lateral DOF
ROSS_DIR = {"x": 0, "z": 1}      #: project direction -> ROSS local DOF (x, y)


def _quiet_import():
    import contextlib
    import io
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        import ross
    return ross


def ross_cowper_kappa(r: float, nu: float) -> float:
    """ROSS's Cowper coefficient (shaft_element.py, shear_method_calc='cowper') for ID/OD ratio r."""
    r2 = r * r
    r12 = (1 + r2) ** 2
    return 6 * r12 * (1 + nu) / (r12 * (7 + 6 * nu) + r2 * (20 + 12 * nu))


def equivalent_material(rig, *, match_shear: bool = False):
    """ROSS Material with the project's homogenised EI, rho S, rho I (and optionally kappa G S)."""
    from scipy.optimize import brentq
    rs = _quiet_import()
    lam = rig.laminate_section()
    sec = rig.beam_section()
    ro, ri = rig.shaft.outer_diameter / 2, rig.shaft.inner_diameter / 2
    S = math.pi * (ro ** 2 - ri ** 2)
    I = math.pi * (ro ** 4 - ri ** 4) / 4
    E = sec.EI / I
    rho = sec.rhoS / S
    G = lam.G_eq
    if match_shear:
        r = ri / ro

        def gap(G):
            return ross_cowper_kappa(r, E / (2 * G) - 1) * G * S - sec.GS_shear
        G = brentq(gap, 0.05 * lam.G_eq, 0.999 * E / 2 * 2)
    return rs.Material(name="homogenised_cfrp" + ("_kgs" if match_shear else ""), rho=rho, E=E, G_s=G)


def bearing_blocks(b):
    """ROSS (kxx, kxy, kyx, kyy, cxx, cxy, cyx, cyy) of a project bearing (see the axis map above)."""
    return {"kxx": b.kxx, "kxy": -b.kxz, "kyx": -b.kzx, "kyy": b.kzz,
            "cxx": b.dxx, "cxy": -b.dxz, "cyx": -b.dzx, "cyy": b.dzz}


def build_rotor(rig=None, *, match_shear: bool = False, bearings=None, extra_disks=(), point_masses=(),
                extra_bearings=(), shaft_material=None):
    """ROSS Rotor of a project rig.

    bearings : optional list of dicts of ROSS bearing kwargs replacing the rig's (each with ``n``; ``n_link``
        allowed, e.g. a pedestal); extra_disks : (ross node, m, Id, Ip); point_masses : ROSS PointMass kwargs;
        extra_bearings : more ROSS BearingElement kwargs (e.g. pedestal to ground).
    """
    rs = _quiet_import()
    if rig is None:
        from rotor_model.rig import default_rig
        rig = default_rig()
    mat = shaft_material or equivalent_material(rig, match_shear=match_shear)
    y = np.asarray(rig.node_positions)
    od, idd = rig.shaft.outer_diameter, rig.shaft.inner_diameter
    shaft = [rs.ShaftElement(L=float(y[e + 1] - y[e]), idl=idd, odl=od, material=mat, n=e,
                             shear_effects=True, rotary_inertia=True, gyroscopic=True)
             for e in range(y.size - 1)]
    disks = []
    for d in rig.disks:
        m, Ip, Id = d.inertia
        disks.append(rs.DiskElement(n=d.node - 1, m=m, Id=Id, Ip=Ip, tag=d.key))
    for n, m, Id, Ip in extra_disks:
        disks.append(rs.DiskElement(n=n, m=m, Id=Id, Ip=Ip, tag=f"added_{n}"))
    if bearings is None:
        bearings = [dict(n=b.node - 1, tag=b.key, **bearing_blocks(b)) for b in rig.bearings]
    brg = [rs.BearingElement(**kw) for kw in list(bearings) + list(extra_bearings)]
    pms = [rs.PointMass(**kw) for kw in point_masses]
    return rs.Rotor(shaft, disks, brg, point_mass_elements=pms or None)


def lateral_dofs(rotor):
    """Global indices of the ROSS lateral DOFs (x, y, alpha, beta) of the shaft nodes and of point masses."""
    idx = []
    for n in range(len(rotor.nodes)):
        idx += [NDOF * n + k for k in (0, 1, 3, 4)]
    return np.asarray(idx)


def sensor_dof(rig_node: int, direction: str) -> tuple:
    """(global ROSS DOF, sign) of a project sensor at 1-based node ``rig_node`` along 'x' or 'z'."""
    return NDOF * (rig_node - 1) + ROSS_DIR[direction], SIGN[direction]


def lateral_modes(rotor, speed: float, n_modes: int = 10):
    """Damped frequencies [Hz] and damping ratios of the lateral modes of a ROSS rotor, at ``speed`` [rad/s].

    ROSS's own run_modal (dense eigen-solve); modes whose shape lives on the axial/torsional DOFs are dropped.
    """
    mr = rotor.run_modal(speed, num_modes=2 * rotor.ndof, sparse=False)
    lat = lateral_dofs(rotor)
    keep = []
    for k in range(len(mr.wd)):
        v = mr.evectors[:rotor.ndof, k]
        e_all = np.sum(np.abs(v) ** 2)
        if e_all > 0 and np.sum(np.abs(v[lat]) ** 2) / e_all > 0.5 and mr.wd[k] > 2 * np.pi * 1e-3:
            keep.append(k)
    wd = np.asarray(mr.wd)[keep] / (2 * np.pi)
    zeta = np.asarray(mr.damping_ratio)[keep]
    o = np.argsort(wd)
    return wd[o][:n_modes], zeta[o][:n_modes]


def project_modes(rig, speed: float, n_modes: int = 10, internal_damping: bool = True):
    from dataclasses import replace

    from rotor_model.assembly import build_model
    from rotor_model.solvers.frequency import modal
    if not internal_damping:
        rig = replace(rig, model=replace(rig.model, internal_damping=False))
    r = modal(build_model(rig, with_split=False), speed, n_modes=n_modes)
    return np.asarray(r.damped_frequency_hz), np.asarray(r.damping_ratio)


def validation_table(n_modes: int = 8) -> str:
    from rotor_model.rig import default_rig
    rig = default_rig()
    lam = rig.laminate_section()
    ross_own = build_rotor(rig)
    ross_kgs = build_rotor(rig, match_shear=True)
    sh = ross_own.shaft_elements[0]
    lines = [(f"equivalent ROSS material: E = {sh.material.E:.5g} Pa, G_s = {sh.material.G_s:.5g} Pa, "
             f"rho = {sh.material.rho:.5g} kg/m3, Poisson = {sh.material.Poisson:.4g}"),
             (f"kappa G S: project {rig.beam_section().GS_shear:.5g} N (kappa {lam.kappa:.4f}); ROSS own "
             f"{sh.kappa * sh.material.G_s * sh.A:.5g} N (kappa {sh.kappa:.4f}); ROSS matched "
             f"{ross_kgs.shaft_elements[0].kappa * ross_kgs.shaft_elements[0].material.G_s * sh.A:.5g} N"), ""]
    for rpm in (0.0, 992.0):
        w = rpm * math.pi / 30
        fp, zp = project_modes(rig, w, n_modes)
        fn, zn = project_modes(rig, w, n_modes, internal_damping=False)
        fo, zo = lateral_modes(ross_own, w, n_modes)
        fk, zk = lateral_modes(ross_kgs, w, n_modes)
        lines.append(f"{rpm:.0f} rpm: damped frequency [Hz] (damping ratio [%])")
        lines.append("mode | project | project, no internal damping | ROSS (own kappa) | ROSS (matched kGS) | "
                     "ROSS own / project - 1 | ROSS matched / project(no int.) - 1")
        for k in range(n_modes):
            lines.append(f"{k + 1} | {fp[k]:.4f} ({100 * zp[k]:.3f}) | {fn[k]:.4f} ({100 * zn[k]:.3f}) | "
                         f"{fo[k]:.4f} ({100 * zo[k]:.3f}) | {fk[k]:.4f} ({100 * zk[k]:.3f}) | "
                         f"{fo[k] / fp[k] - 1:+.2e} | {fk[k] / fn[k] - 1:+.2e}")
        lines.append("")
    return "\n".join(lines)


def response_check() -> str:
    """FRF (D2 x and z impacts, 5-250 Hz, at rest) and 1X unbalance response at 992 rpm of ROSS (matched kappa G S)
    against the project without internal damping: checks the axis, sign and phase map of the module docstring."""
    from dataclasses import replace

    from rotor_model.assembly import build_model
    from rotor_model.rig import default_rig
    from rotor_model.solvers.frequency import frf, unbalance_response
    rig = default_rig()
    rig0 = replace(rig, model=replace(rig.model, internal_damping=False))
    model = build_model(rig0, with_split=False)
    rotor = build_rotor(rig, match_shear=True)
    f = np.linspace(5.0, 250.0, 50)
    H = rotor.run_freq_response(speed_range=tuple(2 * np.pi * f), speed=0.0).freq_resp
    worst = 0.0
    for d_in in ("x", "z"):
        j, sj = sensor_dof(rig.disks[1].node, d_in)
        ours = frf(model, 0.0, f, ("D2", d_in))
        for s in rig.sensors:
            i, si = sensor_dof(model.stations[s.station], s.direction)
            h = ours.responses[s.name]
            worst = max(worst, float(np.max(np.abs(si * sj * H[i, j] - h)) / np.max(np.abs(h))))
    w = 992 * math.pi / 30
    nodes = [d.node - 1 for d in rig.disks]
    ur = rotor.run_unbalance_response(nodes, [d.unbalance for d in rig.disks],
                                      [math.radians(d.unbalance_phase_deg) + math.pi / 2 for d in rig.disks],
                                      speed_range=[w]).forced_resp[:, 0]
    ub = unbalance_response(model, w)
    worst_u = 0.0
    for s in rig.sensors:
        i, si = sensor_dof(model.stations[s.station], s.direction)
        x = ub.complex_amplitude[s.name]
        worst_u = max(worst_u, abs(si * ur[i] - x) / abs(x))
    return (f"FRF D2 x/z impacts on D1x..D2z, 5-250 Hz at rest, ROSS (matched kGS) vs project (no internal "
            f"damping): max |diff| / max |H| = {worst:.2e}\n1X unbalance response at 992 rpm, same pair: max "
            f"relative difference over the four probes = {worst_u:.2e}")


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    print(validation_table())
    print(response_check())
