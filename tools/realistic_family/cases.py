"""What each set of the realistic family hides: effect forms, locations and sizes, drift, artefacts, speeds and
noise, drawn from one random stream per set (``numpy.random.default_rng([seed, index])``).

The plan (:data:`PLAN`) fixes which effects a set number gets; the set names are shuffled so that a name says
nothing about its effect. Ranges are in :data:`RANGES` (SI units; node/element numbers of the 33-element
default rig). ``EFFECT_ID`` maps each form to the project's nearest effect id (what a diagnosis should name).
"""
from __future__ import annotations

import math

import numpy as np

EFFECT_ID = {"collar": "added_mass", "couple": "misalignment", "crack": "breathing_crack",
             "cubic": "bearing_nonlinearity", "pedestal": "base_flexibility", "cross": "bearing_cross_coupling",
             "drift": "parameter_drift"}

SINGLE = ["collar"] * 5 + ["couple"] * 5 + ["crack"] * 5 + ["cubic"] * 4 + ["pedestal"] * 4 + ["cross"] * 4 + \
    ["drift"] * 4
PAIRS = [("collar", "crack"), ("couple", "pedestal"), ("cubic", "collar"), ("cross", "couple"), ("crack", "drift"),
         ("pedestal", "collar"), ("couple", "crack")]
#: one entry per set: a tuple of forms (empty: clean)
PLAN = [()] * 6 + [(f,) for f in SINGLE] + PAIRS

RANGES = {
    "collar": {"y_m": (0.08, 0.87), "mass_kg": (0.05, 0.25), "outer_radius_m": (0.02, 0.045),
               "width_m": (0.01, 0.03), "inner_radius_m": 0.009},
    "couple": {"force_N": (1.0, 6.0), "kappa": (0.5, 0.9), "node_a": 1, "node_b": (2, 3)},
    "crack": {"element": (8, 30), "length_fraction": (0.3, 0.6), "delta": (0.4, 0.8)},
    "cubic": {"log10_k3z_B1": (15.5, 17.5), "log10_k3z_B2": (9.5, 10.5), "k3x_over_k3z": (0.05, 0.5)},
    "pedestal": {"mass_kg": (0.5, 3.0), "mz_over_mx": (0.7, 1.4), "f_support_hz": (45.0, 180.0),
                 "angle_deg": (-30.0, 30.0), "eta": (0.03, 0.1)},
    "cross": {"rho_abs": (0.15, 0.5), "rho_damping": (-0.15, 0.15)},
    "drift": {"log_factor": (-0.45, 0.45), "unbalance_factor": (0.85, 1.2), "phase_deg": (-15.0, 15.0)},
    "rebalance": {"unbalance_factor": (0.95, 1.05), "phase_deg": (-5.0, 5.0)},
    "speed": {"set_points_rpm": (400, 700, 992), "spread_rpm": 40.0, "fourth_rpm": 850, "offset_rpm": (-0.4, 0.4),
              "drift_rpm": (0.1, 0.3), "drift_period_s": (3.0, 12.0)},
    "record": {"run_in_s": (3.0, 3.5), "length_s": (1.2, 3.0), "sample_rate_hz": (500, 625, 500)},
    "noise": {"time_rel": (0.005, 0.015), "time_floor_m": (0.3e-6, 1.0e-6), "frf_rel": (0.005, 0.02),
              "frf_floor_rel": (2e-4, 1e-3), "probe_offset_m": 5e-4},
    "runout": {"first_m": (2e-6, 12e-6), "second_rel": (0.2, 0.5), "third_rel": (0.1, 0.3)},
    "ball_pass": {"bpfo_order": (2.9, 3.7), "bpfi_order": (4.3, 5.4), "force_N": (0.5, 3.0)},
    "frf_grids": ((200.0, 0.5), (250.0, 0.5), (256.0, 0.4), (300.0, 0.625)),
}

BEARING_FIELDS = ("kxx", "kzz", "dxx", "dzz", "kxz", "kzx", "dxz", "dzx")


def _u(rng, lo_hi):
    return float(rng.uniform(*lo_hi))


def _ph(rng):
    return float(rng.uniform(0.0, 360.0))


def _element_of(rig, y):
    yn = np.asarray(rig.node_positions)
    return int(min(max(np.searchsorted(yn, y) , 1), len(yn) - 1))


def _nearest_node(rig, y):
    return int(np.argmin(np.abs(np.asarray(rig.node_positions) - y))) + 1


def draw_effect(form, rng, rig, bearings):
    """(effect dict for the truth model, truth entry for the truth file). May change ``bearings`` in place."""
    R = RANGES[form]
    yn = np.asarray(rig.node_positions)
    bkeys = [b.key for b in rig.bearings]
    if form == "collar":
        while True:            # inside an element, away from its nodes (the collar is between baseline nodes)
            y = _u(rng, R["y_m"])
            e = _element_of(rig, y)
            s = (y - yn[e - 1]) / (yn[e] - yn[e - 1])
            if 0.2 < s < 0.8:
                break
        m, ro, w, ri = _u(rng, R["mass_kg"]), _u(rng, R["outer_radius_m"]), _u(rng, R["width_m"]), R["inner_radius_m"]
        Ip = 0.5 * m * (ri * ri + ro * ro)
        Id = 0.5 * Ip + m * w * w / 12.0
        eff = {"form": "collar", "y_m": y, "mass": m, "Ip": Ip, "Id": Id}
        loc = {"node": _nearest_node(rig, y), "element": e, "y_m": y}
        size = {"mass_kg": m, "Id_kg_m2": Id, "Ip_kg_m2": Ip, "outer_radius_m": ro, "width_m": w}
    elif form == "couple":
        nb = int(rng.integers(R["node_b"][0], R["node_b"][1] + 1))
        while True:
            Ax, Az = _u(rng, R["force_N"]), _u(rng, R["force_N"])
            if max(Ax, Az) > 1.25 * min(Ax, Az):
                break
        eff = {"form": "couple", "node_a": R["node_a"], "node_b": nb, "Ax": Ax, "Az": Az, "ax_deg": _ph(rng),
               "az_deg": _ph(rng), "kappa": _u(rng, R["kappa"])}
        loc = {"node": R["node_a"], "node_b": nb, "y_m": float(yn[0])}
        size = {"force_x_N": Ax, "force_z_N": Az, "phase_x_deg": eff["ax_deg"], "phase_z_deg": eff["az_deg"],
                "kappa_node_b": eff["kappa"], "order": 2}
    elif form == "crack":
        e = int(rng.integers(R["element"][0], R["element"][1] + 1))
        lam = _u(rng, R["length_fraction"])
        xi = float(rng.uniform(lam / 2 + 0.1, 1 - lam / 2 - 0.1))
        Le = yn[e] - yn[e - 1]
        ya, yb = yn[e - 1] + (xi - lam / 2) * Le, yn[e - 1] + (xi + lam / 2) * Le
        eff = {"form": "crack", "y_a": float(ya), "y_b": float(yb), "delta": _u(rng, R["delta"]),
               "gamma_deg": _ph(rng)}
        loc = {"element": e, "y_m": float(0.5 * (ya + yb)), "y_start_m": float(ya), "y_end_m": float(yb)}
        size = {"length_m": float(yb - ya), "length_over_element": lam, "position_in_element": xi,
                "bending_stiffness_loss_open": eff["delta"], "angle_deg": eff["gamma_deg"],
                "law": "switching: open when the crack-direction curvature is negative"}
    elif form == "cubic":
        key = bkeys[0] if rng.uniform() < 0.75 else bkeys[1]
        lo_hi = R["log10_k3z_B1"] if key == bkeys[0] else R["log10_k3z_B2"]
        k3z = 10.0 ** _u(rng, lo_hi)
        k3x = k3z * _u(rng, R["k3x_over_k3z"])
        eff = {"form": "cubic", "bearing": key, "k3x": k3x, "k3z": k3z}
        b = {x.key: x for x in rig.bearings}[key]
        loc = {"bearing": key, "station": b.station, "node": b.node}
        size = {"k3z_N_m3": k3z, "k3x_N_m3": k3x, "law": "F_x = -k3x u^3, F_z = -k3z w^3"}
    elif form == "pedestal":
        key = bkeys[int(rng.integers(2))]
        mx = _u(rng, R["mass_kg"])
        mz = mx * _u(rng, R["mz_over_mx"])
        f1, f2 = _u(rng, R["f_support_hz"]), _u(rng, R["f_support_hz"])
        k1, k2 = mx * (2 * math.pi * f1) ** 2, mz * (2 * math.pi * f2) ** 2
        eff = {"form": "pedestal", "bearing": key, "mx": mx, "mz": mz, "k1": k1, "k2": k2,
               "angle_deg": _u(rng, R["angle_deg"]), "eta": _u(rng, R["eta"])}
        b = {x.key: x for x in rig.bearings}[key]
        loc = {"bearing": key, "station": b.station, "node": b.node}
        size = {"mass_x_kg": mx, "mass_z_kg": mz, "k1_N_m": k1, "k2_N_m": k2, "f1_hz": f1, "f2_hz": f2,
                "axes_angle_deg": eff["angle_deg"], "eta": eff["eta"]}
    elif form == "cross":
        key = bkeys[int(rng.integers(2))]
        v = bearings[key]
        kk, dd = math.sqrt(v["kxx"] * v["kzz"]), math.sqrt(v["dxx"] * v["dzz"])
        r1 = _u(rng, R["rho_abs"]) * (1 if rng.uniform() < 0.5 else -1)
        r2 = _u(rng, R["rho_abs"]) * (1 if rng.uniform() < 0.5 else -1)
        rd = _u(rng, R["rho_damping"])
        v.update({"kxz": r1 * kk, "kzx": r2 * kk, "dxz": rd * dd, "dzx": rd * dd})
        eff = None
        b = {x.key: x for x in rig.bearings}[key]
        loc = {"bearing": key, "station": b.station, "node": b.node}
        size = {"kxz_N_m": v["kxz"], "kzx_N_m": v["kzx"], "dxz_N_s_m": v["dxz"], "dzx_N_s_m": v["dzx"]}
    elif form == "drift":
        keys = bkeys if rng.uniform() < 0.5 else [bkeys[int(rng.integers(2))]]
        while True:
            logs = {(k, f): _u(rng, R["log_factor"]) for k in keys for f in ("kxx", "kzz", "dxx", "dzz")}
            if sum(abs(math.expm1(lg)) > 0.2 for (k, f), lg in logs.items() if f[0] == "k") >= 1:
                break
        factors = {}
        for (k, f), lg in logs.items():
            bearings[k][f] *= math.exp(lg)
            factors[f"{k}.{f}"] = math.exp(lg)
        eff = None
        loc = {"bearings": keys}
        size = {"factors": factors, "values": {f"{k}.{f}": bearings[k][f] for k, f in logs}}
    else:
        raise ValueError(f"effect form: expected one of {sorted(EFFECT_ID)}, got {form!r}")
    truth = {"effect_id": EFFECT_ID[form], "form": form, "location": loc, "size": size}
    return eff, truth


def draw_case(index, seed, rig):
    """Everything of set ``index``: the truth model's case, records to make, artefacts, noise, truth entries."""
    rng = np.random.default_rng([int(seed), int(index)])
    forms = PLAN[index]
    bearings = {b.key: {f: float(getattr(b, f)) for f in BEARING_FIELDS} for b in rig.bearings}
    unb = {d.key: [float(d.unbalance), float(d.unbalance_phase_deg)] for d in rig.disks}
    effects, causes = [], []
    for form in forms:
        eff, truth = draw_effect(form, rng, rig, bearings)
        if eff is not None:
            effects.append(eff)
        causes.append(truth)
    if "drift" in forms:
        R = RANGES["drift"]
        k = rig.disks[0].key
        unb[k] = [unb[k][0] * _u(rng, R["unbalance_factor"]), (unb[k][1] + _u(rng, R["phase_deg"])) % 360.0]
    elif rng.uniform() < 0.5:           # reassembly: unbalances a little off the rig file's values
        R = RANGES["rebalance"]
        for k in unb:
            unb[k] = [unb[k][0] * _u(rng, R["unbalance_factor"]), (unb[k][1] + _u(rng, R["phase_deg"])) % 360.0]
    # artefacts
    art = {}
    if rng.uniform() < 0.4:
        R = RANGES["runout"]
        art["runout"] = {}
        for st in ("D1", "D2"):
            a1 = _u(rng, R["first_m"])
            art["runout"][st] = [[1, a1, _ph(rng)], [2, a1 * _u(rng, R["second_rel"]), _ph(rng)],
                                 [3, a1 * _u(rng, R["third_rel"]), _ph(rng)]]
    if rng.uniform() < 0.4:
        R = RANGES["ball_pass"]
        tones = []
        for kind in (["bpfo"] + (["bpfi"] if rng.uniform() < 0.5 else [])):
            tones.append({"bearing": rig.bearings[int(rng.integers(2))].key, "kind": kind,
                          "order": _u(rng, R[f"{kind}_order"]), "force": _u(rng, R["force_N"]),
                          "direction_deg": _ph(rng), "phase_deg": _ph(rng)})
        art["ball_pass"] = tones
    channels = ["D1x", "D1z", "D2x", "D2z"]
    order = [channels[i] for i in rng.permutation(4)]
    missing = None
    r = rng.uniform()
    if r < 0.2:
        missing = {"channel": order[int(rng.integers(4))], "records": "all"}
    elif r < 0.3:
        missing = {"channel": order[int(rng.integers(4))], "records": "first_frf"}
    art["missing_channel"] = missing
    # records
    S = RANGES["speed"]
    set_points = [round(S["set_points_rpm"][0] + rng.uniform(-1, 1) * S["spread_rpm"]),
                  round(S["set_points_rpm"][1] + rng.uniform(-1, 1) * S["spread_rpm"]), S["set_points_rpm"][2]]
    if rng.uniform() < 0.25:
        set_points.insert(2, round(S["fourth_rpm"] + rng.uniform(-1, 1) * S["spread_rpm"]))
    Rr = RANGES["record"]
    runs = []
    for sp in set_points:
        steady = bool(rng.uniform() < 0.7)
        runs.append({"set_point_rpm": sp, "offset_rpm": _u(rng, S["offset_rpm"]),
                     "drift_rpm": _u(rng, S["drift_rpm"]), "drift_period_s": _u(rng, S["drift_period_s"]),
                     "drift_phase_deg": _ph(rng), "run_in_s": _u(rng, Rr["run_in_s"]),
                     "length_s": _u(rng, Rr["length_s"]) + (0.0 if steady else 1.0),
                     "sample_rate_hz": int(Rr["sample_rate_hz"][int(rng.integers(3))]), "steady": steady})
    grid = RANGES["frf_grids"][int(rng.integers(len(RANGES["frf_grids"])))]
    frfs = [("D2", "x"), ("D2", "z")] + ([("D1", "z")] if rng.uniform() < 0.25 else [])
    N = RANGES["noise"]
    noise = {"time_rel": _u(rng, N["time_rel"]), "time_floor_m": _u(rng, N["time_floor_m"]),
             "frf_rel": _u(rng, N["frf_rel"]), "frf_floor_rel": _u(rng, N["frf_floor_rel"])}
    case = {"effects": effects, "bearings": bearings, "unbalance": unb, "artefacts": art}
    return {"index": index, "forms": list(forms), "case": case, "causes": causes, "channels": order,
            "runs": runs, "frfs": frfs, "frf_grid": {"f_max_hz": grid[0], "df_hz": grid[1]}, "noise": noise}
