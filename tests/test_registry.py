"""The parameter registry is the one source of a parameter's unit, bounds, variability and scaling.

References: the study's Table 3 (bounds of the 22 identified parameters, and its rule that bounds spanning two
decades or more are searched in log space); the rig file's own field names for the loader's messages. Every
check is exact (the registry's values are copied, never recomputed).
"""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from rotor_model import registry
from rotor_model.errors import RigError, describe_range
from rotor_model.interface import interface_table
from rotor_model.rig import rig_from_dict, rig_to_dict
from rotor_model.updating.parameters import ParameterSet


def test_every_vocabulary_name_resolves(rig):
    """Every name of the default rig's vocabulary has an entry whose value is the rig's own (exact)."""
    for name in rig.parameter_names():
        p = registry.parameter(rig, name)
        assert p.value == rig.get(name)
        assert p.variability in ("fixed", "tunable")


def test_interface_parameters_come_from_the_registry(rig):
    """The FMU's rig parameters carry exactly the registry's unit, bounds and variability."""
    rig_params = [v for v in interface_table(rig) if v.causality == "parameter" and "." in v.name]
    assert {v.name for v in rig_params} >= set(registry.TABLE3)
    for v in rig_params:
        p = registry.parameter(rig, v.name)
        assert (v.unit, v.variability, v.start) == (p.unit, p.variability, p.value)
        assert (v.min, v.max) == (p.bounds if p.bounds else (None, None))


def test_log_scaling_follows_the_studys_two_decade_rule(rig):
    """Table 3's rule: bounds spanning two decades or more (positive) are searched in log space. The registry's
    ``log`` flag of each Table 3 parameter agrees with it, and updating uses the registry's bounds and flag."""
    specs = ParameterSet.from_names(registry.TABLE3, rig=rig).specs
    for s in specs:
        lo, hi = registry.TABLE3_BOUNDS[s.name]
        assert registry.parameter(rig, s.name).log == (lo > 0 and hi / lo >= 100), s.name
        assert (s.lo, s.hi, s.log) == (lo, hi, registry.parameter(rig, s.name).log)


def test_drift_subset(rig):
    """The diagnosis's drift subset: each bearing's kxx, kzz, dxx, dzz within a factor 3 of the baseline, log
    scaled (exact)."""
    drift = registry.drift_parameters(rig)
    want = [f"{b.key}.{a}" for b in rig.bearings for a in ("kxx", "kzz", "dxx", "dzz") if getattr(b, a) > 0]
    assert [p.name for p in drift] == want
    for p in drift:
        assert p.log and p.bounds == (p.value / 3.0, p.value * 3.0)


def test_loader_checks_the_registrys_valid_range(rig):
    """A value outside a kind's ``valid`` range is refused by the loader with the one message form: the field as
    the file spells it, the range with its unit, the value received."""
    d = rig_to_dict(rig)
    d["bearings"]["bearing1"]["dxz"] = -2e15
    with pytest.raises(RigError) as e:
        rig_from_dict(d)
    assert str(e.value) == "bearings.bearing1.dxz: expected a finite number in [-1e+15, 1e+15] N.s/m, got -2000000000000000.0"
    k = registry.kind("bearing", "dxz")
    assert (k.valid.lo, k.valid.hi) == (-registry.MAX_BEARING, registry.MAX_BEARING)
    with pytest.raises(RigError, match=r"bearing2.kzz: expected a finite number in \(0, 1e\+15\] N/m, got nan"):
        rig.with_params({"bearing2.kzz": math.nan})


def test_unknown_name_is_refused(rig):
    with pytest.raises(RigError, match=r"parameter name: expected one of \[.*'bearing1.kzz'.*\], got 'bearing9.kzz'"):
        registry.parameter(rig, "bearing9.kzz")


def test_updating_does_not_import_the_fmu_adapter():
    """Dependencies point one way: updating reads the registry, not the co-simulation adapter."""
    code = ("import sys, rotor_model.updating.parameters, rotor_model.updating.driver; "
            "sys.exit(int('rotor_model.cosim' in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def registry_rows() -> list:
    """The parameter tables of docs/rig_file.md, rendered from the registry."""
    out = ["| parameter | unit | accepted on loading | scale | variability | drift | default bounds |",
           "|---|---|---|---|---|---|---|"]
    for (g, a), k in registry.KINDS.items():
        head = {"material": "<material>", "bearing": "<bearing>", "disk": "<disk>"}.get(g, g)
        v = k.valid
        b = f"[{k.bounds[0]:g}, {k.bounds[1]:g}]" if k.bounds else ""
        out.append(f"| `{head}.{a}` | {k.unit} | {describe_range(v.lo, v.hi, lo_open=v.lo_open, hi_open=v.hi_open)} "
                   f"| {'log' if k.log else 'linear'} | {k.variability} | {'yes' if k.drift else ''} | {b} |")
    out += ["", "| Table 3 parameter | bounds |", "|---|---|"]
    out += [f"| `{n}` | [{lo:g}, {hi:g}] |" for n, (lo, hi) in registry.TABLE3_BOUNDS.items()]
    return out


def test_rig_file_doc_lists_the_registry():
    """docs/rig_file.md's parameter tables are the registry's, row for row (regenerate them with
    ``python tests/test_registry.py``)."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "rig_file.md").read_text(encoding="utf-8")
    assert "\n".join(registry_rows()) in doc, "\n".join(registry_rows())


if __name__ == "__main__":
    print("\n".join(registry_rows()))
