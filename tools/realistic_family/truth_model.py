"""Truth model of the realistic family: the default rig's shaft, disks and bearings (the project's Timoshenko
elements and assembly, the *baseline* FE model) plus effects written here, in forms the diagnosis does not
have as candidates.

Nothing here calls ``rotor_model.effect_ops``, ``rotor_model.effects`` or ``rotor_model.diagnosis``: the
effects are matrices and forces built in this file.

DOF order: node-major ``[u, w, theta, psi]`` per node (physics.md 1; theta = dw/dy, psi = -du/dy), then two
DOFs (x, z) per pedestal. The truth mesh is the baseline's 34 nodes plus a node at a collar's position and two
nodes at a crack's ends (so a collar sits between baseline nodes and a crack is one short element).

Effect forms (``case["effects"]``, each a dict with ``form``):

* ``collar``: rigid ring at axial position ``y_m`` with mass ``mass``, diametral inertia ``Id`` and polar
  inertia ``Ip`` (mass matrix diag(m, m, Id, Id), gyroscopic Ip on (theta, psi)).
* ``couple``: 2X forces across the drive-end coupling: at node ``node_a`` ``F_x = Ax cos(2 phi + ax)``,
  ``F_z = Az cos(2 phi + az)`` (an elliptic 2X orbit of the load), at ``node_b`` minus ``kappa`` times the same.
  phi is the true (drifting) rotor angle.
* ``crack``: a crack over ``[y_a, y_b]`` (shorter than one baseline element, inside it) whose open state
  removes a fraction ``delta`` of the bending stiffness in the rotating crack direction
  ``n(phi) = (sin(phi + gamma), cos(phi + gamma))`` (x, z). Switching law: open when the mean curvature of the
  crack segment in direction n is negative (the +n face in tension), closed otherwise; no cosine law.
* ``cubic``: anisotropic cubic bearing spring ``F_x = -k3x u^3``, ``F_z = -k3z w^3`` at a bearing node (the
  absolute deflection relative to the housing), on top of the linear bearing.
* ``pedestal``: the bearing's housing is a body with effective masses ``mx``, ``mz`` (x, z differ) on a
  support stiffness with inclined principal axes (``k1``, ``k2`` at angle ``angle_deg`` from x) and damping
  proportional to it (``eta``/omega_1 times the stiffness matrix).
* bearing coefficients (cross-coupling, drift) come in through ``case["bearings"]``: the truth's 8 coefficients
  per bearing.
"""
from __future__ import annotations

import math

import numpy as np

from rotor_model.assembly import assemble
from rotor_model.elements import shaft_element

SENSOR_STATIONS = (("D1x", "D1", "x"), ("D1z", "D1", "z"), ("D2x", "D2", "x"), ("D2z", "D2", "z"))
_TOL = 1e-9


def _insert(y, extra):
    y = list(y)
    for e in extra:
        if min(abs(e - v) for v in y) > 1e-6:
            y.append(float(e))
    return np.array(sorted(y))


class TruthModel:
    """Matrices, forces and nonlinear/time-varying effect forces of one case (see the module docstring).

    Attributes: ``M, G, Kl, Ki, Dl`` (fixed parts; ``Kl`` holds shaft + bearings + pedestal + the cubic springs
    linearised about the static sag once :meth:`static` has run), ``W`` (gravity), ``sensor_dofs``.
    """

    def __init__(self, rig, case):
        self.rig = rig
        self.case = case
        effects = case.get("effects", [])
        extra = []
        for e in effects:
            if e["form"] == "collar":
                extra.append(e["y_m"])
            elif e["form"] == "crack":
                extra += [e["y_a"], e["y_b"]]
        y = _insert(rig.node_positions, extra)
        self.y = y
        self.node_of_y = lambda yy: int(np.argmin(np.abs(y - yy))) + 1
        base_y = np.asarray(rig.node_positions)
        node = {}                                  # baseline station -> truth node
        for c in list(rig.disks) + list(rig.bearings):
            node[c.station] = self.node_of_y(base_y[c.node - 1])
        self.node = node
        sec = rig.beam_section()
        self.section = sec
        disks = []
        for d in rig.disks:
            m, Ip, Id = d.inertia
            disks.append((node[d.station], m, Ip, Id))
        bvals = case["bearings"]
        ped = {e["bearing"]: e for e in effects if e["form"] == "pedestal"}
        brg = []
        for b in rig.bearings:
            v = bvals[b.key]
            if b.key in ped:
                continue                            # coupled to its pedestal below
            brg.append((b.station, node[b.station], [[v["kxx"], v["kxz"]], [v["kzx"], v["kzz"]]],
                        [[v["dxx"], v["dxz"]], [v["dzx"], v["dzz"]]]))
        mod = assemble(y, sec, disks=disks, bearings=brg, stations={k: n for k, n in node.items()},
                       with_split=False, g=rig.g, gravity_enabled=rig.gravity_enabled,
                       full_timoshenko_mass=rig.model.full_timoshenko_mass)
        ns = 4 * y.size
        na = 2 * len(ped)
        n = ns + na
        self.ns, self.n = ns, n

        def grow(A):
            B = np.zeros((n, n))
            B[:ns, :ns] = A[:ns, :ns]
            return B
        self.M, self.G = grow(mod.M), grow(mod.G)
        self.Kl = grow(mod.Ks + mod.Kb)
        self.Dl = grow(mod.Db + mod.Di)
        self.Ki = grow(mod.Ki)
        self.dof = lambda nd, d: 4 * (nd - 1) + "uwtp".index(d)
        # collars: rigid rings (own blocks)
        for e in effects:
            if e["form"] == "collar":
                k = self.node_of_y(e["y_m"])
                iu = self.dof(k, "u")
                self.M[iu, iu] += e["mass"]
                self.M[iu + 1, iu + 1] += e["mass"]
                self.M[iu + 2, iu + 2] += e["Id"]
                self.M[iu + 3, iu + 3] += e["Id"]
                self.G[iu + 2, iu + 3] -= e["Ip"]
                self.G[iu + 3, iu + 2] += e["Ip"]
        # pedestals: housing DOFs after the shaft, bearing between shaft node and housing
        self.pedestal_dofs = {}
        for j, (bkey, e) in enumerate(sorted(ped.items())):
            b = {x.key: x for x in rig.bearings}[bkey]
            v = bvals[bkey]
            iu = np.array([self.dof(node[b.station], "u"), self.dof(node[b.station], "w")])
            ia = ns + 2 * j + np.arange(2)
            Kb = np.array([[v["kxx"], v["kxz"]], [v["kzx"], v["kzz"]]])
            Db = np.array([[v["dxx"], v["dxz"]], [v["dzx"], v["dzz"]]])
            for A, X in ((self.Kl, Kb), (self.Dl, Db)):
                A[np.ix_(iu, iu)] += X
                A[np.ix_(iu, ia)] -= X
                A[np.ix_(ia, iu)] -= X
                A[np.ix_(ia, ia)] += X
            c, s = math.cos(math.radians(e["angle_deg"])), math.sin(math.radians(e["angle_deg"]))
            Rm = np.array([[c, -s], [s, c]])
            Kp = Rm @ np.diag([e["k1"], e["k2"]]) @ Rm.T
            w1 = math.sqrt(min(e["k1"] / e["mx"], e["k2"] / e["mz"]))
            self.Kl[np.ix_(ia, ia)] += Kp
            self.Dl[np.ix_(ia, ia)] += (e["eta"] / w1) * Kp
            self.M[ia[0], ia[0]] += e["mx"]
            self.M[ia[1], ia[1]] += e["mz"]
            self.pedestal_dofs[bkey] = (int(ia[0]), int(ia[1]))
        # gravity: consistent load -g M e_w (shaft w DOFs and pedestal z DOFs)
        ew = np.zeros(n)
        ew[1:ns:4] = 1.0
        for _, iz in self.pedestal_dofs.values():
            ew[iz] = 1.0
        self.W = -(rig.g if rig.gravity_enabled else 0.0) * (self.M @ ew)
        self.sensor_dofs = {name: self.dof(node[st], d.replace("x", "u").replace("z", "w"))
                            for name, st, d in SENSOR_STATIONS}
        # unbalance vectors: F = Om^2 (sin phi P + cos phi Q) + Om_dot (sin phi Q - cos phi P)
        P, Q = np.zeros(n), np.zeros(n)
        for d in rig.disks:
            md, al = case["unbalance"][d.key]
            al = math.radians(al)
            iu, iw = self.dof(node[d.station], "u"), self.dof(node[d.station], "w")
            P[iu] += md * math.cos(al)
            P[iw] -= md * math.sin(al)
            Q[iu] += md * math.sin(al)
            Q[iw] += md * math.cos(al)
        self.P, self.Q = P, Q
        # 2X couple: F = cos(2 phi) Vc + sin(2 phi) Vs
        Vc, Vs = np.zeros(n), np.zeros(n)
        for e in effects:
            if e["form"] == "couple":
                ax, az = math.radians(e["ax_deg"]), math.radians(e["az_deg"])
                for nd, f in ((e["node_a"], 1.0), (e["node_b"], -e["kappa"])):
                    k = self.node_of_y(base_y[nd - 1])
                    iu, iw = self.dof(k, "u"), self.dof(k, "w")
                    Vc[iu] += f * e["Ax"] * math.cos(ax)
                    Vc[iw] += f * e["Az"] * math.cos(az)
                    Vs[iu] -= f * e["Ax"] * math.sin(ax)
                    Vs[iw] -= f * e["Az"] * math.sin(az)
        self.Vc, self.Vs = Vc, Vs
        # ball-pass tones: list of (order c, phase0, vector)
        self.tones = []
        for t in case.get("artefacts", {}).get("ball_pass") or []:
            b = {x.key: x for x in rig.bearings}[t["bearing"]]
            k = node[b.station]
            v = np.zeros(n)
            z = math.radians(t["direction_deg"])
            v[self.dof(k, "u")] = t["force"] * math.sin(z)
            v[self.dof(k, "w")] = t["force"] * math.cos(z)
            self.tones.append((t["order"], math.radians(t["phase_deg"]), v))
        # crack (at most one)
        self.crack = None
        for e in effects:
            if e["form"] == "crack":
                ka, kb = self.node_of_y(e["y_a"]), self.node_of_y(e["y_b"])
                assert kb == ka + 1, "crack must be one truth element"
                L = y[kb - 1] - y[ka - 1]
                Ke = shaft_element(sec, L, full_timoshenko_mass=rig.model.full_timoshenko_mass,
                                   with_split=False).K
                Kp = Ke[np.ix_([1, 2, 5, 6], [1, 2, 5, 6])]     # planar bending block on [v1, v1', v2, v2']
                self.crack = {"dofs": np.arange(4 * (ka - 1), 4 * (ka - 1) + 8), "Kp": e["delta"] * Kp,
                              "gamma": math.radians(e["gamma_deg"]), "L": L}
        # cubic springs
        self.cubic = []
        for e in effects:
            if e["form"] == "cubic":
                b = {x.key: x for x in rig.bearings}[e["bearing"]]
                k = node[b.station]
                self.cubic.append((self.dof(k, "u"), self.dof(k, "w"), e["k3x"], e["k3z"]))
        self.k_tangent = np.zeros(n)          # linearisation of the cubic springs, set by static()
        self.x_static = None

    # ---- crack -----------------------------------------------------------------------------------------------
    def _crack_plane(self, phi):
        c = self.crack
        g = phi + c["gamma"]
        nx, nz = math.sin(g), math.cos(g)
        # [v1, v1', v2, v2'] = T q_e with v = nx u + nz w, v' = -nx psi + nz theta
        T = np.zeros((4, 8))
        for j, o in ((0, 0), (2, 4)):
            T[j, o + 0], T[j, o + 1] = nx, nz
            T[j + 1, o + 2], T[j + 1, o + 3] = nz, -nx
        return T

    def crack_open(self, x, phi) -> bool:
        c = self.crack
        T = self._crack_plane(phi)
        v = T @ x[c["dofs"]]
        return (v[3] - v[1]) / c["L"] < 0.0

    def crack_force(self, x, phi):
        """(dofs, force) of the open crack's stiffness loss (+ delta K_n x: the loss *adds* back force), or None."""
        c = self.crack
        T = self._crack_plane(phi)
        qe = x[c["dofs"]]
        v = T @ qe
        if (v[3] - v[1]) / c["L"] >= 0.0:
            return None
        return c["dofs"], T.T @ (c["Kp"] @ v)

    def crack_stiffness(self, phi) -> np.ndarray:
        c = self.crack
        T = self._crack_plane(phi)
        K = np.zeros((self.n, self.n))
        K[np.ix_(c["dofs"], c["dofs"])] = -T.T @ c["Kp"] @ T
        return K

    # ---- nonlinear force beyond the linear(ised) model: g(x) = true - linear part --------------------------
    def cubic_force(self, x):
        """Force of the cubic springs minus their linearisation (k_tangent x) on the bearing DOFs."""
        out = []
        for iu, iw, k3x, k3z in self.cubic:
            u, w = x[iu], x[iw]
            out.append((iu, -k3x * u ** 3 + self.k_tangent[iu] * u))
            out.append((iw, -k3z * w ** 3 + self.k_tangent[iw] * w))
        return out

    def static(self):
        """Static equilibrium at rest (rotor angle 0): Newton on K x = W + cubic + crack (switching at rest)."""
        K = self.Kl.copy()
        x = np.linalg.solve(K, self.W)
        for _ in range(200):
            Kt = K.copy()
            r = self.W - K @ x
            for iu, iw, k3x, k3z in self.cubic:
                r[iu] -= k3x * x[iu] ** 3
                r[iw] -= k3z * x[iw] ** 3
                Kt[iu, iu] += 3 * k3x * x[iu] ** 2
                Kt[iw, iw] += 3 * k3z * x[iw] ** 2
            if self.crack is not None and self.crack_open(x, 0.0):
                Kc = self.crack_stiffness(0.0)
                r -= Kc @ x
                Kt += Kc
            dx = np.linalg.solve(Kt, r)
            x = x + dx
            if np.max(np.abs(dx)) < 1e-15 + 1e-12 * np.max(np.abs(x)):
                break
        else:
            raise RuntimeError("static equilibrium: Newton did not converge")
        for iu, iw, k3x, k3z in self.cubic:
            self.k_tangent[iu] = 3 * k3x * x[iu] ** 2
            self.k_tangent[iw] = 3 * k3z * x[iw] ** 2
        self.x_static = x
        return x

    def K_lin(self):
        """Linear(ised) stiffness at rest without the speed terms: shaft + bearings + pedestal + cubic tangent."""
        return self.Kl + np.diag(self.k_tangent)

    def frf(self, f_hz, station, direction):
        """Receptance at rest (rotor angle 0: the crack open or closed as gravity leaves it, the cubic springs
        linearised about the static sag) from a unit force at ``station``/``direction`` to the four probes."""
        if self.x_static is None:
            self.static()
        K = self.K_lin()
        if self.crack is not None and self.crack_open(self.x_static, 0.0):
            K = K + self.crack_stiffness(0.0)
        j = self.dof(self.node[station], "u" if direction == "x" else "w")
        e = np.zeros(self.n)
        e[j] = 1.0
        rows = list(self.sensor_dofs.values())
        H = np.empty((len(rows), len(f_hz)), complex)
        for k, f in enumerate(f_hz):
            w = 2 * math.pi * f
            H[:, k] = np.linalg.solve(K - w * w * self.M + 1j * w * self.Dl, e)[rows]
        return {name: H[i] for i, name in enumerate(self.sensor_dofs)}
