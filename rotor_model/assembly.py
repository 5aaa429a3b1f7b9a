"""Global matrices with an explicit DOF map (pipeline stage 5: elements -> **assembly** -> base motion -> solvers).

Node-major DOF order (physics.md 1): ``[u_1, w_1, theta_1, psi_1, u_2, ...]``; ``dof(node, direction)`` maps a
1-based node and a direction in ``('u', 'w', 'theta', 'psi')`` to a 0-based index and back.
Speed- and time-dependent parts are kept as separate matrices, so that forming them at a new speed or time is a
weighted sum::

    M q'' + (D_b + Omega G + D_i) q' + (K_s + K_b + Omega K_i) q = f          (fixed base)

with ``D_i = beta K_s``, ``K_i = beta K_s R^T`` (physics.md 4.2). The plane-split matrices and rigid-body base
vectors needed by :mod:`rotor_model.base_motion` are assembled here too.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .elements import R_NODE, bearing_element, disk_element, shaft_element
from .errors import AnalysisError, RigError

DIRS = ("u", "w", "theta", "psi")
SPLIT_KEYS = ("Muu", "Mww", "Muw", "Mwu", "Dtt", "Dpp", "Dtp", "Dpt", "Ptt", "Ppp", "Ptp", "Ppt")


@dataclass(frozen=True)
class Unbalance:
    node: int           #: 1-based
    md: float           #: m_u d [kg m]
    phase: float        #: [rad], from +z_s toward +x_s


@dataclass(frozen=True)
class BearingBlock:
    station: str
    node: int
    K: np.ndarray       #: 2x2 on (u, w) [N/m]
    D: np.ndarray       #: 2x2 [N s/m]
    support: tuple | None = None   #: (ix, iz) auxiliary DOFs of a flexible housing, or None (rigid to the base)
    Ks: np.ndarray | None = None   #: 2x2 housing-to-base stiffness [N/m]
    Ds: np.ndarray | None = None   #: 2x2 housing-to-base damping [N s/m]


@dataclass(frozen=True, eq=False)
class Model:
    """Assembled linear rotor model (arrays are not to be mutated)."""

    y: np.ndarray                 #: node axial positions from the drive end [m]
    y_origin: float               #: base-frame origin O_s [m]
    M: np.ndarray
    G: np.ndarray                 #: per unit spin
    Ks: np.ndarray                #: shaft stiffness (bending + shear)
    Kb: np.ndarray
    Db: np.ndarray
    Di: np.ndarray                #: beta K_s
    Ki: np.ndarray                #: beta K_s R^T (multiplies Omega)
    R: np.ndarray
    split: dict
    unbalances: tuple
    bearings: tuple
    stations: dict                #: name -> 1-based node
    sensors: tuple                #: (name, dof index)
    g: float = 9.81
    gravity_enabled: bool = True
    disk_nodes: tuple = ()
    extra: dict = field(default_factory=dict)   #: model extensions: 'effects' (time-domain effect operators)
    aux: dict = field(default_factory=dict)     #: support name -> (ix, iz, y): housing DOFs after the shaft DOFs

    @property
    def n_nodes(self) -> int:
        return len(self.y)

    @property
    def n_shaft_dof(self) -> int:
        """4 per node; auxiliary (support) DOFs, if any, follow them."""
        return 4 * len(self.y)

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def dof(self, node: int, direction: str) -> int:
        """0-based global index of ``direction`` ('u', 'w', 'theta', 'psi' or 'x'/'z') at 1-based ``node``."""
        d = {"x": "u", "z": "w"}.get(direction, direction)
        if d not in DIRS:
            raise AnalysisError(f"direction: expected one of {DIRS} or 'x'/'z', got {direction!r}")
        if not (1 <= node <= self.n_nodes):
            raise AnalysisError(f"node: expected an integer in [1, {self.n_nodes}], got {node!r}")
        return 4 * (node - 1) + DIRS.index(d)

    def dof_label(self, index: int) -> tuple:
        """(1-based node, direction) of a 0-based global index."""
        if not (0 <= index < self.n_dof):
            raise AnalysisError(f"dof index: expected an integer in [0, {self.n_dof - 1}], got {index!r}")
        return index // 4 + 1, DIRS[index % 4]

    def station_dof(self, station, direction: str) -> int:
        """Global index at a station name ('D2', 'B1', 'N12', a support 'S_B2') or 1-based node number."""
        if isinstance(station, str) and station in self.aux and direction in ("x", "z", "u", "w"):
            ix, iz, _ = self.aux[station]
            return ix if direction in ("x", "u") else iz
        if isinstance(station, str):
            if station not in self.stations:
                raise AnalysisError(f"station: expected one of {sorted(k for k in self.stations if k[0] != 'N')} "
                                    f"or N1..N{self.n_nodes}, got {station!r}")
            station = self.stations[station]
        return self.dof(int(station), direction)

    def K0(self, speed: float) -> np.ndarray:
        """Fixed-base stiffness K_s + K_b + Omega K_i at spin ``speed`` [rad/s]."""
        return self.Ks + self.Kb + speed * self.Ki

    def C0(self, speed: float) -> np.ndarray:
        """Fixed-base damping D_b + Omega G + D_i at spin ``speed`` [rad/s]."""
        return self.Db + speed * self.G + self.Di

    def rigid_vectors(self) -> dict:
        """Rigid-body base-mode vectors e_u, e_w, e_theta, e_psi (physics.md 6.3; y from O_s)."""
        n, ns = self.n_dof, self.n_shaft_dof
        yr = self.y - self.y_origin
        e = {k: np.zeros(n) for k in ("u", "w", "theta", "psi")}
        e["u"][0:ns:4] = 1.0
        e["w"][1:ns:4] = 1.0
        e["theta"][1:ns:4] = yr
        e["theta"][2:ns:4] = 1.0
        e["psi"][0:ns:4] = -yr
        e["psi"][3:ns:4] = 1.0
        for ix, iz, ya in self.aux.values():   # support masses move with the base as points at y
            e["u"][ix] = 1.0
            e["w"][iz] = 1.0
            e["theta"][iz] = ya - self.y_origin
            e["psi"][ix] = -(ya - self.y_origin)
        return e

    def gravity_force(self, g_s=None) -> np.ndarray:
        """Weight vector M (g_x e_u + g_z e_w) for gravity ``g_s`` in R_s [m/s^2]; default fixed base (0, 0, -g)."""
        if g_s is None:
            g_s = (0.0, 0.0, -self.g if self.gravity_enabled else 0.0)
        e = self.rigid_vectors()
        return self.M @ (g_s[0] * e["u"] + g_s[2] * e["w"])


def _scatter(A, a, idx):
    A[np.ix_(idx, idx)] += a


#: the shaft matrices of the last few meshes and sections (see :func:`_shaft_matrices`)
_SHAFT_CACHE: dict = {}
_SHAFT_CACHE_SIZE = 8


def _shaft_matrices(y, secs, full_timoshenko_mass, with_split):
    """The shaft's assembled M, G, K_s, D_i, K_i = D_i R^T, split matrices and R (shaft DOFs only; disks, bearings
    and housings not included). They depend on the mesh and the sections only, so they are kept for the last
    :data:`_SHAFT_CACHE_SIZE` of them: a fit assembles the same shaft with other bearings, disks or effects at
    every evaluation. The arrays are shared: callers copy what they change."""
    key = (y.tobytes(), tuple(secs), bool(full_timoshenko_mass), bool(with_split))
    hit = _SHAFT_CACHE.get(key)
    if hit is not None:
        return hit
    ne, n = y.size - 1, 4 * y.size
    # element matrices, stacked (ne, 8, 8); uniform meshes reuse one element
    cache = {}
    els = []
    for e in range(ne):
        key_e = (secs[e], round(y[e + 1] - y[e], 15))
        if key_e not in cache:
            cache[key_e] = shaft_element(secs[e], y[e + 1] - y[e], full_timoshenko_mass=full_timoshenko_mass,
                                         with_split=with_split)
        els.append(cache[key_e])
    rows = (4 * np.arange(ne)[:, None] + np.arange(8)[None, :])            # (ne, 8) global dofs
    flat = (rows[:, :, None] * n + rows[:, None, :]).ravel()              # (ne*64,) flattened (i, j)

    def add(mats):
        return np.bincount(flat, weights=np.asarray(mats).ravel(), minlength=n * n).reshape(n, n)
    M = add([el.M for el in els])
    G = add([el.G for el in els])
    Ks = add([el.K for el in els])
    Di = add([secs[e].beta * els[e].K for e in range(ne)])
    split = {k: add([el.split[k] for el in els]) for k in SPLIT_KEYS} if with_split else {}
    R = np.kron(np.eye(y.size), R_NODE)
    hit = (M, G, Ks, Di, Di @ R.T, split, R)
    if len(_SHAFT_CACHE) >= _SHAFT_CACHE_SIZE:
        _SHAFT_CACHE.pop(next(iter(_SHAFT_CACHE)))
    _SHAFT_CACHE[key] = hit
    return hit


def assemble(node_positions, element_sections, *, disks=(), bearings=(), unbalances=(), stations=None,
             sensors=(), y_origin=0.0, g=9.81, gravity_enabled=True, full_timoshenko_mass=True,
             with_split=True, supports=()) -> Model:
    """Assemble a model from raw parts (used by :func:`build_model` and by textbook-example tests).

    Parameters
    ----------
    node_positions : increasing axial coordinates [m]
    element_sections : one :class:`~rotor_model.sections.BeamSection` per element (or one for all)
    disks : iterable of (node, mass [kg], Ip, Id [kg m^2])
    bearings : iterable of (station, node, K 2x2 [N/m], D 2x2 [N s/m])
    unbalances : iterable of :class:`Unbalance`
    with_split : also assemble the plane-split matrices the onboard terms need (skip for fixed-base work)
    supports : iterable of (bearing station, mass [kg], Ks 2x2 [N/m], Ds 2x2 [N s/m]): the bearing's housing is a
        mass on springs to the base; its (x, z) DOFs are appended after the shaft DOFs
    """
    y = np.asarray(node_positions, dtype=float)
    if y.ndim != 1 or y.size < 2 or np.any(np.diff(y) <= 0):
        raise RigError("node_positions: expected at least 2 strictly increasing positions [m]")
    ne = y.size - 1
    secs = list(element_sections) if isinstance(element_sections, (list, tuple)) else [element_sections] * ne
    if len(secs) != ne:
        raise RigError(f"element_sections: expected {ne} sections (one per element), got {len(secs)}")
    n = 4 * y.size
    shaft = _shaft_matrices(y, secs, full_timoshenko_mass, with_split)
    M, G, Ks, Di, Ki_s = (A.copy() for A in shaft[:5])
    split = {k: v.copy() for k, v in shaft[5].items()}
    disk_nodes = []
    for node, m, Ip, Id in disks:
        dm = disk_element(m, Id, Ip)
        idx = np.arange(4 * (node - 1), 4 * node)
        _scatter(M, dm.M, idx)
        _scatter(G, dm.G, idx)
        for k in split:
            _scatter(split[k], dm.split[k], idx)
        disk_nodes.append(node)
    sup = {st: (m_s, np.asarray(k2, float), np.asarray(d2, float)) for st, m_s, k2, d2 in supports}
    unknown = set(sup) - {b[0] for b in bearings}
    if unknown:
        raise RigError(f"supports: expected bearing stations {[b[0] for b in bearings]}, got {sorted(unknown)}")
    ns, na = n, 2 * len(sup)
    if na:   # grow every matrix by the auxiliary DOFs
        def grow(A):
            B = np.zeros((ns + na, ns + na)); B[:ns, :ns] = A
            return B
        M, G, Ks, Di = grow(M), grow(G), grow(Ks), grow(Di)
        split = {k: grow(v) for k, v in split.items()}
        n = ns + na
    Kb = np.zeros((n, n)); Db = np.zeros((n, n))
    blocks = []
    aux = {}
    for station, node, K2, D2 in bearings:
        K2 = np.asarray(K2, float); D2 = np.asarray(D2, float)
        kb, db = bearing_element(K2[0, 0], K2[0, 1], K2[1, 0], K2[1, 1], D2[0, 0], D2[0, 1], D2[1, 0], D2[1, 1])
        idx = np.arange(4 * (node - 1), 4 * node)
        _scatter(Kb, kb, idx)
        _scatter(Db, db, idx)
        if station in sup:
            m_s, k2s, d2s = sup[station]
            ia = ns + 2 * len(aux) + np.arange(2)
            iu = idx[:2]
            for A, X in ((Kb, K2), (Db, D2)):      # bearing between shaft node and housing
                A[np.ix_(iu, ia)] -= X
                A[np.ix_(ia, iu)] -= X
                A[np.ix_(ia, ia)] += X
            Kb[np.ix_(ia, ia)] += k2s               # housing to base
            Db[np.ix_(ia, ia)] += d2s
            M[ia, ia] += m_s
            if split:
                split["Muu"][ia[0], ia[0]] += m_s
                split["Mww"][ia[1], ia[1]] += m_s
                split["Muw"][ia[0], ia[1]] += m_s
                split["Mwu"][ia[1], ia[0]] += m_s
            aux[f"S_{station}"] = (int(ia[0]), int(ia[1]), float(y[node - 1]))
            blocks.append(BearingBlock(station, node, K2, D2, (int(ia[0]), int(ia[1])), k2s, d2s))
        else:
            blocks.append(BearingBlock(station, node, K2, D2))
    R = np.zeros((n, n))
    R[:ns, :ns] = shaft[6]
    for ix, iz, _ in aux.values():
        R[ix, iz], R[iz, ix] = 1.0, -1.0
    Ki = Ki_s if not na else grow(Ki_s)     # = Di R^T (the housings have no internal damping)
    st = {f"N{k}": k for k in range(1, y.size + 1)}
    st.update(stations or {})
    model = Model(y=y, y_origin=float(y_origin), M=M, G=G, Ks=Ks, Kb=Kb, Db=Db, Di=Di, Ki=Ki, R=R, split=split,
                  unbalances=tuple(unbalances), bearings=tuple(blocks), stations=st, sensors=(), g=g,
                  gravity_enabled=gravity_enabled, disk_nodes=tuple(disk_nodes), aux=aux)
    sens = tuple((name, model.station_dof(stn, d)) for name, stn, d in sensors)
    object.__setattr__(model, "sensors", sens)
    return model


def build_model(rig, *, with_split: bool = True) -> Model:
    """Assemble the :class:`Model` of a :class:`~rotor_model.rig.Rig` (``with_split=False``: fixed-base only).

    Model-level effects of the rig (added masses, flexible bearing housings) change the matrices; the other
    effects become time-domain operators in ``model.extra['effects']`` (both from the effect registry,
    :mod:`rotor_model.effects`).
    """
    from .effects import model_parts, operators
    sec = rig.beam_section()
    disks = []
    unb = []
    for d in rig.disks:
        m, Ip, Id = d.inertia
        disks.append((d.node, m, Ip, Id))
        if d.unbalance > 0:
            unb.append(Unbalance(d.node, d.unbalance, math.radians(d.unbalance_phase_deg)))
    parts = model_parts(rig)
    disks += parts["disks"]
    brg = [(b.station, b.node, [[b.kxx, b.kxz], [b.kzx, b.kzz]], [[b.dxx, b.dxz], [b.dzx, b.dzz]])
           for b in rig.bearings]
    stations = {c.station: c.node for c in rig.disks + rig.bearings}
    model = assemble(rig.node_positions, sec, disks=disks, bearings=brg, unbalances=unb, stations=stations,
                     sensors=[(s.name, s.station, s.direction) for s in rig.sensors], y_origin=rig.base_origin_y,
                     g=rig.g, gravity_enabled=rig.gravity_enabled,
                     full_timoshenko_mass=rig.model.full_timoshenko_mass, with_split=with_split,
                     supports=parts["supports"])
    effects = operators(model, rig, sec)
    if effects:
        model.extra["effects"] = effects
    return model
