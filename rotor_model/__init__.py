"""onboard-rotor: a composite hollow-shaft rotor on a moving base (SHBT laminate, Timoshenko FE, onboard terms).

The package is a one-way pipeline; each module's docstring says where it sits::

    materials  ->  laminate  ->  sections  ->  elements  ->  assembly  ->  base_motion  ->  solvers  ->  results
    (ply        (SHBT: EI,      (beam        (Timoshenko  (DOF map,     (D*, K*, F*    (static,      (frozen
     constants)  kGS, eta EI)    section)     shaft, disk,  M G K D       of a moving    modal,        objects,
                                              bearing)      by kind)      base)          campbell,     to_dict)
                                                                                         stability,
                                                                                         frf,
                                                                                         unbalance,
                                                                                         simulate)
        results  ->  {io_results (CSV/JSON), plotting (figures), report + cli (``onboard-rotor``),
                      cosim / FMU, scenarios, updating, diagnosis}

A rig file (:mod:`rotor_model.rig`, TOML) holds every physical value and modelling switch; everything is SI
inside, with rpm/deg/mm conversions only at the edges (:mod:`rotor_model.units`). The equations are those of
``docs/physics.md``; the docs pages in ``docs/`` name the reference of each layer.

Quick start::

    from rotor_model import default_rig, build_model, modal
    from rotor_model.units import rpm_to_rad_s

    model = build_model(default_rig())
    res = modal(model, rpm_to_rad_s(992.0))
    print(res.damped_frequency_hz[:6])

Importing the package computes nothing and does not import matplotlib; the re-exported names are imported on
first use (PEP 562), so that the FMU, which needs only :mod:`rotor_model.cosim`, does not pay for scipy.optimize.
"""
from .errors import AnalysisError, RigError

__version__ = "0.1.0"

_LAZY = {"build_model": ".assembly", "default_rig": ".rig", "load_rig": ".rig",
         "campbell": ".solvers.frequency", "frf": ".solvers.frequency", "modal": ".solvers.frequency",
         "stability_threshold": ".solvers.frequency", "static": ".solvers.frequency",
         "unbalance_response": ".solvers.frequency", "simulate": ".solvers.time_response"}


def __getattr__(name):
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'rotor_model' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_LAZY))

__all__ = ["load_rig", "default_rig", "build_model", "static", "modal", "campbell", "stability_threshold", "frf",
           "unbalance_response", "simulate", "RigError", "AnalysisError", "__version__"]
