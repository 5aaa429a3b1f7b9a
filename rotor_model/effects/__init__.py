"""Effect registry: the model extensions the linear baseline omits, one module per effect id.

Each module of this package describes one effect id completely, in one :class:`EffectType` named ``EFFECT``:

* its **spec**: a frozen, validated dataclass of SI parameters, read from ``[effects.<key>]`` with
  ``type = "<effect id>"``; its numeric fields join the rig vocabulary as ``<key>.<field>`` (the fields ``node``,
  ``bearing``, ``disk`` and ``element`` are locations: parsed against the rig, not parameters);
* its **model**: model-level parts the assembly adds to the matrices (a point mass, a support) and/or a
  time-domain **operator** (protocol in :mod:`rotor_model.effect_ops`) for the stepper, the harmonic balance and
  the diagnosis' forward model;
* its **diagnosis forms**: the candidates (location x parameters x starting values) the diagnosis fits, the
  report fields of a fitted candidate, the signature the report quotes and the evidence it measures;
* its **battery ranges**: how the hidden-effect battery draws a truth of this effect, and the documented ranges.

Pseudo-effects are ids without a rig-file table: ``none`` and ``parameter_drift`` (the diagnosis' verdicts, not
searched as extensions) and ``bearing_cross_coupling`` (it moves the bearings' own ``kxz, kzx``).

Adding an effect
----------------
Write one file ``rotor_model/effects/<id>.py`` that defines ``EFFECT = EffectType(id="<id>", ...)``, and its
test. Nothing else changes: on first import this package imports every module in its folder (except names
starting with ``_``) and registers its ``EFFECT``; the rig loader, the assembly, the stepper, the diagnosis
(screening, report) and the battery all look effects up here. ``rank`` orders the listings (report findings,
confusion matrices, screening order). A new *form* of an existing effect (a wider model, e.g. an added mass with
rotary inertia) is another candidate generator in the same module, with spec fields whose defaults give back
the narrow form. :func:`register` adds an effect from outside the package (the tests use it).

Rotor angle convention as the unbalance: phi = Omega t + beta, measured from +z_s toward +x_s.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import MISSING, dataclass, field, fields

from ..errors import RigError

#: fields of a spec that name a place in the rig (parsed against it), not parameters; ``node_b`` is an optional
#: second node (default None; given as ``node_b`` or ``station_b``)
LOCATION_FIELDS = ("node", "bearing", "disk", "element", "node_b")
#: key of a diagnosis candidate's effect table in the extended rig ([effects.diag])
CANDIDATE_KEY = "diag"


@dataclass(frozen=True)
class EffectType:
    """Everything about one effect id (see the module docstring). Hooks that an effect does not have are None."""

    id: str
    rank: int                       #: position in listings (lower first)
    summary: str                    #: one line: what the effect is
    spec: type | None = None        #: frozen dataclass of its [effects.<key>] table (None: no table)
    #: model-level parts: (effect, rig) -> {"disks": [(node, m, Ip, Id)], "supports": [(station, m, Ks, Ds)]}
    model_parts: Callable | None = None
    #: time-domain operator: (model, effect, rig, section) -> operator (protocol: rotor_model.effect_ops)
    operator: Callable | None = None
    searched: bool = True           #: the diagnosis screens it as an extension (False: the verdicts)
    #: diagnosis forms: rig -> list of Candidate
    candidates: Callable | None = None
    #: report fields (SI sizes) of a fitted candidate: fit -> dict
    report: Callable | None = None
    #: fitted sizes written back into the extended rig's table: report fields -> dict (linear coefficients)
    fitted_table: Callable | None = None
    signature: str = ""             #: what the diagnosis looks for in the data (quoted in the report)
    #: measured quantities behind the signature, tags of rotor_model.diagnosis.job.EVIDENCE
    evidence: tuple = ()
    ranges: dict = field(default_factory=dict)    #: battery: documented ranges of the drawn truths
    #: battery: DrawContext -> (rig-vocabulary value changes, [effects.hidden] table or None)
    draw: Callable | None = None
    small_drift: bool = True        #: battery: a small drift is added with probability 0.5

    def __post_init__(self):
        if not isinstance(self.id, str) or not self.id.isidentifier():
            raise ValueError(f"effect id: expected an identifier such as 'added_mass', got {self.id!r}")
        if self.spec is not None:
            typ = self.spec.__dataclass_fields__.get("type")
            if typ is None or typ.default != self.id or "key" not in self.spec.__dataclass_fields__:
                raise ValueError(f"{self.id}.spec: expected a dataclass with fields 'key' and "
                                 f"type = {self.id!r}, got {self.spec.__name__}")
        if self.searched and (self.candidates is None or self.report is None):
            raise ValueError(f"{self.id}: a searched effect needs 'candidates' and 'report'")


@dataclass(frozen=True)
class DrawContext:
    """What a battery draw sees: the random generator, the baseline rig, the baseline with the small drift
    already drawn (``current``), the effect's ranges and ``static_w(rig, node)``, the static sag [m] at a node."""

    rng: object
    baseline: object
    current: object
    ranges: dict
    static_w: Callable

    def uniform(self, name: str) -> float:
        lo, hi = self.ranges[name]
        return float(self.rng.uniform(lo, hi))

    def phase(self) -> float:
        return float(self.rng.uniform(0.0, 360.0))

    def choice(self, items):
        items = list(items)
        return items[int(self.rng.integers(len(items)))]


# ---- diagnosis forms ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Param:
    """A fitted nonlinear parameter: rig vocabulary name, start, bounds, log or linear scaling, start grid."""

    name: str
    start: float
    lo: float
    hi: float
    log: bool = True
    grid: tuple = ()         #: values tried before the local fit (the best combination starts it)
    #: the value at which the effect vanishes or is weakest inside the bounds (None: none such): a second effect
    #: fitted beside a first one starts there too, so the pair ends no worse than the first effect alone
    null: float | None = None
    #: a shift of the parameter that leads from one local minimum to a twin of it (the crack's phase + 180 deg:
    #: the same 2X, the 1X and 3X of the opposite sign); a fit started from the grid runs again from the
    #: mirror of its end point and keeps the better end (None: no twin)
    mirror: float | None = None

    def mirrored(self, v):
        """``v`` shifted by ``mirror`` (or back by it when the shift leaves the bounds), clipped to them."""
        w = v + self.mirror if v + self.mirror <= self.hi else v - self.mirror
        return min(max(w, self.lo), self.hi)

    def to_x(self, v):
        return math.log(v / self.start) if self.log else (v - self.start) / self.scale

    def from_x(self, x):
        return self.start * math.exp(x) if self.log else self.start + x * self.scale

    @property
    def scale(self):
        return max(self.hi - self.lo, 1e-300)

    @property
    def x_bounds(self):
        return (math.log(self.lo / self.start), math.log(self.hi / self.start)) if self.log else \
            ((self.lo - self.start) / self.scale, (self.hi - self.start) / self.scale)


@dataclass(frozen=True)
class Candidate:
    """One effect at one location, as the diagnosis fits it.

    Parameter counts (used by the selection penalty) count every fitted real number: a complex coefficient is 2.
    """

    effect: str
    location: dict                           #: e.g. {"node": 12}, {"bearing": "bearing2"}, {}
    tables: dict = field(default_factory=dict)   #: [effects.<key>] tables of the extension
    params: tuple = ()                       #: nonlinear Params of the effect
    linear_effects: bool = False             #: the tables' forcing amplitudes are linear coefficients
    n_linear: int = 0                        #: real linear coefficients beyond the unbalances
    nonlinear_unbalance: bool = False        #: the unbalances are nonlinear parameters (a nonlinear model)
    #: a second effect fitted at once (its own Candidate, as screened; see ``diagnosis.candidates.pair``)
    partner: object = None
    #: where the effect is expected first: among the places that fit alike on the screening records (the 95 %
    #: likelihood-ratio set, ``diagnosis.selection.choose_place``) the lowest rank is named; 0 unless an effect
    #: orders its places (a misalignment: the rig's couplings 0, its bearings 1)
    rank: int = 0

    @property
    def label(self):
        loc = ", ".join(f"{k} {v}" for k, v in self.location.items())
        own = f"{self.effect}" + (f" ({loc})" if loc else "")
        return own if self.partner is None else f"{own} + {self.partner.label}"

    @property
    def n_params(self):
        return len(self.params) + self.n_linear


def phase_deg(z: complex) -> float:
    """Phase of a complex amplitude in [0, 360) deg (report fields of linear coefficients)."""
    return float(math.degrees(math.atan2(z.imag, z.real)) % 360.0)


# ---- the registry ----------------------------------------------------------------------------------------------
_REGISTRY: dict = {}


def register(kind: EffectType, *, replace: bool = False) -> EffectType:
    """Add an effect id (``replace``: overwrite one of the same id)."""
    if not isinstance(kind, EffectType):
        raise TypeError(f"register: expected an EffectType, got {type(kind).__name__}")
    if kind.id in _REGISTRY and not replace:
        raise ValueError(f"effect id: expected a new id, got {kind.id!r} (already registered)")
    _REGISTRY[kind.id] = kind
    return kind


def unregister(effect_id: str) -> None:
    """Remove an effect id added with :func:`register`."""
    _REGISTRY.pop(effect_id, None)


def effect_types() -> tuple:
    """Every registered :class:`EffectType`, by rank."""
    return tuple(sorted(_REGISTRY.values(), key=lambda k: (k.rank, k.id)))


def effect_ids() -> tuple:
    """Every effect id, by rank (the verdicts ``none`` and ``parameter_drift`` first)."""
    return tuple(k.id for k in effect_types())


def searched_ids() -> tuple:
    """The ids the diagnosis screens as extensions (every id but the verdicts), by rank."""
    return tuple(k.id for k in effect_types() if k.searched)


def effect_type(effect_id: str) -> EffectType:
    if effect_id not in _REGISTRY:
        raise RigError(f"effect id: expected one of {list(effect_ids())}, got {effect_id!r}")
    return _REGISTRY[effect_id]


def __getattr__(name):
    if name == "EFFECT_IDS":            # always the current registry (effects may be registered later)
        return effect_ids()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---- rig file ----------------------------------------------------------------------------------------------------
def effect_fields(effect) -> tuple:
    """Numeric parameter names of an effect (its part of the rig vocabulary)."""
    return tuple(f.name for f in fields(effect) if f.name not in ("key", "type") + LOCATION_FIELDS)


def effect_to_dict(e) -> dict:
    """The rig-file table of an effect (an optional location left unset is omitted)."""
    return {f.name: getattr(e, f.name) for f in fields(e) if f.name != "key" and getattr(e, f.name) is not None}


def parse_effects(table: dict, rig_parts: dict) -> tuple:
    """Effects from the ``[effects]`` TOML table; ``rig_parts`` gives stations, disks, bearings, nodes, elements."""
    specs = {k.id: k.spec for k in effect_types() if k.spec is not None}
    out = []
    for key, d in table.items():
        w = f"effects.{key}"
        if not isinstance(d, dict):
            raise RigError(f"{w}: expected a table with a 'type', got {d!r}")
        typ = d.get("type")
        if typ not in specs:
            raise RigError(f"{w}.type: expected one of {sorted(specs)}, got {typ!r}")
        cls = specs[typ]
        allowed = {f.name for f in fields(cls)} - {"key"} | ({"station"} if "node" in cls.__dataclass_fields__
                                                            else set()) \
            | ({"station_b"} if "node_b" in cls.__dataclass_fields__ else set())
        for k in d:
            if k not in allowed:
                raise RigError(f"{w}.{k}: unknown key for type {typ!r}; expected one of {sorted(allowed)}")
        kw = {}
        for f in fields(cls):
            if f.name in ("key", "type"):
                continue
            if f.name in LOCATION_FIELDS:
                kw[f.name] = _location(f.name, d, w, rig_parts)
            elif f.name in d:
                v = d[f.name]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise RigError(f"{w}.{f.name}: expected a finite number, got {v!r}")
                kw[f.name] = float(v)
            elif f.default is MISSING:
                raise RigError(f"{w}.{f.name}: required number is missing")
        out.append(cls(key=key, **kw))
    return tuple(out)


def _location(name, d, w, parts):
    if name == "node":
        return _node(d, w, parts)
    if name == "node_b":
        if "node_b" not in d and "station_b" not in d:
            return None
        return _node(d, w, parts, "node_b", "station_b")
    if name in ("bearing", "disk"):
        v = d.get(name)
        pool = parts["bearings" if name == "bearing" else "disks"]
        if v not in pool:
            raise RigError(f"{w}.{name}: expected one of {sorted(pool)}, got {v!r}")
        return v
    v = d.get("element")
    ne = parts["n_elements"]
    if isinstance(v, bool) or not isinstance(v, int) or not (1 <= v <= ne):
        raise RigError(f"{w}.element: expected an integer in [1, {ne}], got {v!r}")
    return v


def _node(d, w, parts, node="node", station="station"):
    if station in d and node in d:
        raise RigError(f"{w}: give either '{node}' or '{station}', not both")
    if station in d:
        st = d[station]
        if st not in parts["stations"]:
            raise RigError(f"{w}.{station}: expected one of "
                           f"{sorted(k for k in parts['stations'] if k[0] != 'N')}, got {st!r}")
        return parts["stations"][st]
    n = d.get(node)
    nn = parts["n_nodes"]
    if isinstance(n, bool) or not isinstance(n, int) or not (1 <= n <= nn):
        raise RigError(f"{w}.{node}: expected an integer in [1, {nn}] (or a '{station}'), got {n!r}")
    return n


# ---- model -------------------------------------------------------------------------------------------------------
def model_parts(rig) -> dict:
    """The model-level parts of the rig's effects, in effect order: {"disks": [...], "supports": [...]}."""
    out = {"disks": [], "supports": []}
    for e in rig.effects:
        k = effect_type(e.type)
        if k.model_parts is None:
            continue
        for name, items in k.model_parts(e, rig).items():
            if name not in out:
                raise ValueError(f"{k.id}.model_parts: expected parts among {sorted(out)}, got {name!r}")
            out[name] += list(items)
    return out


def operators(model, rig, section) -> tuple:
    """The time-domain operators of the rig's effects, in effect order; each carries its rig-file ``key``."""
    ops = []
    for e in rig.effects:
        k = effect_type(e.type)
        if k.operator is None:
            continue
        op = k.operator(model, e, rig, section)
        op.key = e.key          # the rig-file key of the effect (names its loads in harmonic solves)
        ops.append(op)
    return tuple(ops)


def _discover():
    import importlib
    import pkgutil
    for m in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if m.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{__name__}.{m.name}")
        kind = getattr(mod, "EFFECT", None)
        if not isinstance(kind, EffectType):
            raise TypeError(f"{mod.__name__}: expected a module-level EFFECT = EffectType(...), got "
                            f"{type(kind).__name__}")
        register(kind)


_discover()
