"""Builder of the native FMU ``OnboardRotorNative.fmu`` (pipeline: native export -> **FMU archive**).

The archive holds

* ``modelDescription.xml`` (written here: the Python FMU's inputs and outputs with units, the parameters the C
  runtime applies exactly, the build constants, ``UnitDefinitions``, ``<SourceFiles>``);
* ``binaries/linux64/OnboardRotorNative.so`` compiled from ``sources/`` with the system C compiler;
* ``sources/``: ``fmu_runtime.c`` (the FMI functions), the library's ``_kernel.c`` and ``linalg.c`` (both
  included by it: one translation unit) and the FMI 2.0 headers of the installed fmpy package (the standard's
  headers, not a copy kept in this repository);
* ``resources/model.bin`` (:mod:`rotor_model.native.export`);
* ``documentation/index.html`` (the interface, the parameters fixed at build time, the rig file).
"""
from __future__ import annotations

import datetime
import html
import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from .export import FORMAT_VERSION, NativeModel, export_model

MODEL_NAME = "OnboardRotorNative"
HERE = Path(__file__).resolve().parent
RUNTIME = HERE / "runtime"
KERNEL = HERE.parent / "_kernel.c"
RUNTIME_SOURCES = ("fmu_runtime.c", "linalg.c")
KERNEL_HEADERS = ("_kernel.h", "_kernel_coeffs.h")
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: SI base-unit exponents (and factor) of every unit the interface uses
UNITS = {"m": {"m": "1"}, "m/s": {"m": "1", "s": "-1"}, "m/s2": {"m": "1", "s": "-2"}, "rad": {"rad": "1"},
         "rad/s": {"rad": "1", "s": "-1"}, "rad/s2": {"rad": "1", "s": "-2"}, "N": {"kg": "1", "m": "1", "s": "-2"},
         "kg.m": {"kg": "1", "m": "1"}, "deg": {"rad": "1", "factor": repr(3.141592653589793 / 180.0)},
         "s": {"s": "1"}, "Hz": {"s": "-1"}}
CFLAGS = ("-O3", "-funroll-loops", "-fPIC", "-shared", "-fvisibility=hidden", "-std=c99", "-D_DEFAULT_SOURCE")


class BuildError(RuntimeError):
    """The native FMU could not be built; the message says which step failed and why."""


def fmi_header_dir() -> Path:
    """Directory of the FMI 2.0 headers shipped with the installed fmpy (``fmpy/c-code``)."""
    import fmpy

    d = Path(fmpy.__file__).resolve().parent / "c-code"
    missing = [h for h in FMI_HEADERS if not (d / h).is_file()]
    if missing:
        raise BuildError(f"FMI 2.0 headers {missing} not found in {d} (fmpy installation)")
    return d


def compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise BuildError("no C compiler (cc/gcc) on PATH: the native FMU's binary cannot be built")
    return cc


def compile_sources(sources: Path, out: Path, cc: str | None = None) -> Path:
    """Compile the FMU's ``sources/`` directory (``fmu_runtime.c``, the only file listed) into ``out``."""
    cmd = [cc or compiler(), *CFLAGS, "-I", str(sources), "-o", str(out), str(sources / "fmu_runtime.c"), "-lm"]
    p = subprocess.run(cmd, check=False, capture_output=True, text=True)
    if p.returncode != 0:
        raise BuildError(f"compiling {sources} failed ({' '.join(cmd)}):\n{p.stderr[-4000:]}")
    return out


# ------------------------------------------------------------------------------------------ interface
def variables(nm: NativeModel) -> list[dict]:
    """The FMU's variables in value-reference order (the runtime's numbering, fmu_runtime.c)."""
    by_name = {v.name: v for v in nm.table}
    out = []
    for v in nm.table:
        if v.causality == "input":
            out.append({"name": v.name, "causality": "input", "variability": "continuous", "type": "Real", "start": 0.0,
                            "unit": v.unit, "description": v.description})
    for name in nm.output_names:
        v = by_name[name]
        out.append({"name": name, "causality": "output", "variability": "continuous", "type": "Real", "unit": v.unit,
                        "description": v.description})
    for mdn, phn, md, ph, mdb, phb in nm.unbalance_params:
        for name, val, (lo, hi) in ((mdn, md, mdb), (phn, ph, phb)):
            v = by_name.get(name)
            unit = "kg.m" if name == mdn else "deg"
            out.append({"name": name, "causality": "parameter", "variability": "tunable", "type": "Real", "start": val,
                            "unit": unit, "min": lo, "max": hi, "description": v.description if v else name})
    for name, val in nm.constants.items():
        v = by_name[name]
        out.append({"name": name, "causality": "local", "variability": "constant", "type": "Real", "start": val,
                        "unit": v.unit, "description": f"{v.description.rsplit(' [', 1)[0]}; fixed when the native FMU "
                        f"was built (rebuild to change) [{v.unit}]"})
    g = by_name["gravity_on"]
    out.append({"name": "gravity_on", "causality": "parameter", "variability": "fixed", "type": "Boolean",
                    "start": nm.gravity_on, "description": g.description})
    for i, v in enumerate(out):
        v["vr"] = i
    return out


def model_description(nm: NativeModel) -> bytes:
    vs = variables(nm)
    root = Element("fmiModelDescription", fmiVersion="2.0", modelName=MODEL_NAME, guid=nm.guid,
                   description="Onboard composite hollow-shaft rotor on a moving base (native C runtime, no Python "
                   "at run time; same inputs, outputs and method as OnboardRotor)",
                   author="onboard-rotor developers", version="0.1.0",
                   generationTool=f"rotor_model.native (model file format {FORMAT_VERSION})",
                   generationDateAndTime=datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
                   variableNamingConvention="flat", numberOfEventIndicators="0")
    cs = SubElement(root, "CoSimulation", modelIdentifier=MODEL_NAME, needsExecutionTool="false",
                    canHandleVariableCommunicationStepSize="true", canInterpolateInputs="false",
                    maxOutputDerivativeOrder="0", canRunAsynchronuously="false",
                    canBeInstantiatedOnlyOncePerProcess="false", canNotUseMemoryManagementFunctions="false",
                    canGetAndSetFMUstate="true", canSerializeFMUstate="true", providesDirectionalDerivative="false")
    src = SubElement(cs, "SourceFiles")
    SubElement(src, "File", name="fmu_runtime.c")
    ud = SubElement(root, "UnitDefinitions")
    used = sorted({v["unit"] for v in vs if v.get("unit")})
    for u in used:
        if u not in UNITS:
            raise BuildError(f"unit {u!r}: no base-unit definition (rotor_model.native.build.UNITS)")
        SubElement(SubElement(ud, "Unit", name=u), "BaseUnit", **UNITS[u])
    cats = SubElement(root, "LogCategories")
    for c, d in (("logStatusError", "errors (always reported)"), ("logStatusWarning", "warnings (always reported)"),
                 ("logEvents", "information, with logging on")):
        SubElement(cats, "Category", name=c, description=d)
    SubElement(root, "DefaultExperiment", startTime="0", stopTime="10", stepSize=repr(nm.constants["dt_internal"]))
    mv = SubElement(root, "ModelVariables")
    for v in vs:
        attrs = {"name": v["name"], "valueReference": str(v["vr"]), "causality": v["causality"],
                     "variability": v["variability"], "description": v["description"]}
        if v["causality"] in ("parameter",) or v["variability"] == "constant":
            attrs["initial"] = "exact"
        sv = SubElement(mv, "ScalarVariable", **attrs)
        if v["type"] == "Boolean":
            SubElement(sv, "Boolean", start="true" if v["start"] else "false")
            continue
        ra = {"unit": v["unit"]}
        if "start" in v:
            ra["start"] = repr(float(v["start"]))
        for k in ("min", "max"):
            if v.get(k) is not None:
                ra[k] = repr(float(v[k]))
        SubElement(sv, "Real", **ra)
    ms = SubElement(root, "ModelStructure")
    outs, init = SubElement(ms, "Outputs"), SubElement(ms, "InitialUnknowns")
    for i, v in enumerate(vs, start=1):
        if v["causality"] == "output":
            SubElement(outs, "Unknown", index=str(i))
            SubElement(init, "Unknown", index=str(i))
    indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8") + b"\n"


def documentation(nm: NativeModel, rig_toml: str) -> str:
    """documentation/index.html: interface, what is fixed at build time and why, the rig file."""
    def table(head, rows):
        h = "".join(f"<th>{html.escape(x)}</th>" for x in head)
        b = "\n".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
        return f"<table>\n<tr>{h}</tr>\n{b}\n</table>"
    vs = variables(nm)
    iface = table(["vr", "name", "causality", "variability", "type", "start", "unit", "min", "max", "description"],
                  [[v["vr"], v["name"], v["causality"], v["variability"], v["type"],
                    "" if "start" not in v else (str(v["start"]).lower() if isinstance(v["start"], bool)
                                                 else repr(v["start"])),
                    v.get("unit", ""), v.get("min", ""), v.get("max", ""), v["description"]] for v in vs])
    fixed = table(["parameter", "value fixed at build"], [[k, repr(v)] for k, v in nm.fixed_parameters.items()])
    stab = html.escape(nm.stability_message) or "stable at this speed"
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{MODEL_NAME}</title>\n"
            "<style>body{font-family:sans-serif;max-width:70em;margin:auto}table{border-collapse:collapse}"
            "td,th{border:1px solid #999;padding:2px 6px;font-size:90%}</style></head><body>\n"
            f"<h1>{MODEL_NAME}: FMI 2.0 co-simulation, native C runtime</h1>\n"
            "<p>The onboard rotor of the OnboardRotor FMU (the same inputs, outputs and numerical method: each "
            "communication step predicted under a Taylor input hold (jerk from the last two communication "
            "points) and integrated again once the inputs at its end arrive (quintic interpolation between both "
            "ends), loads integrated as the cubic through four nodes per substep, exact first-order-hold "
            "discretisation with a predictor-corrector for the onboard terms, equal substeps not longer than "
            "dt_internal, static equilibrium at the start) stepped by a small C runtime; no Python at run "
            "time. The model's matrices for one rig and one speed are in resources/model.bin. The C sources "
            "are in sources/ (compile sources/fmu_runtime.c with the headers beside it, e.g. "
            "<code>cc -O2 -shared -fPIC -Isources -o OnboardRotorNative.so sources/fmu_runtime.c -lm</code>).</p>\n"
            f"<p>Model: {nm.r} generalised coordinates (modal reduction below "
            f"{nm.constants['reduction_f_max']:g} Hz plus static corrections); stability at the built speed: "
            f"{stab}.</p>\n<h2>Interface</h2>\n{iface}\n"
            "<h2>Fixed at build time</h2>\n<p>rotor_speed, dt_internal and reduction_f_max are constants: the "
            "discretisation and the reduced matrices depend on them. Every rig parameter below is fixed too: "
            "the material, damping and bearing coefficients enter the modal basis, the reduced stiffness and "
            "damping matrices and hence the discretisation, which the Python FMU recomputes (eigenproblem, "
            "Ritz basis, matrix exponential) when they change; the runtime could not reproduce that exactly. The "
            "unbalances (they only scale load vectors) and gravity_on are applied by the runtime exactly. "
            "Rebuild with <code>python -m rotor_model.native --rig FILE</code> to change the others.</p>\n"
            f"{fixed}\n<h2>Rig file</h2>\n<pre>{html.escape(rig_toml)}</pre>\n</body></html>\n")


# ------------------------------------------------------------------------------------------ build
def build_native_fmu(dest=None, rig=None, *, speed: float | None = None, dt: float | None = None,
                     reduction_f_max: float | None = None, out: Path | None = None) -> Path:
    """Build the native FMU for ``rig`` (None: the packaged rig; a path or a Rig) into ``out`` (default
    ``dest/OnboardRotorNative.fmu``, ``dest`` default ``dist/``). Returns the FMU's path."""
    import tomli_w

    from ..rig import Rig, load_rig, rig_to_dict

    rig_obj = rig if isinstance(rig, Rig) else load_rig(rig)
    nm = export_model(rig_obj, speed=speed, dt=dt, reduction_f_max=reduction_f_max)
    if out is None:
        dest = Path("dist") if dest is None else Path(dest)
        out = dest / f"{MODEL_NAME}.fmu"
    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    hdr = fmi_header_dir()
    with tempfile.TemporaryDirectory(prefix="onboard_rotor_native_") as tmp:
        root = Path(tmp) / "fmu"
        src = root / "sources"
        src.mkdir(parents=True)
        for f in RUNTIME_SOURCES:
            shutil.copy2(RUNTIME / f, src / f)
        shutil.copy2(KERNEL, src / "_kernel.c")
        for extra in KERNEL_HEADERS:          # the one-struct kernel's header and its generated coefficients
            if (KERNEL.parent / extra).is_file():
                shutil.copy2(KERNEL.parent / extra, src / extra)
        for h in FMI_HEADERS:
            shutil.copy2(hdr / h, src / h)
        (root / "resources").mkdir()
        (root / "resources" / "model.bin").write_bytes(nm.data)
        (root / "documentation").mkdir()
        rig_toml = tomli_w.dumps(rig_to_dict(rig_obj))
        (root / "documentation" / "rig.toml").write_text(rig_toml)
        (root / "documentation" / "index.html").write_text(documentation(nm, rig_toml))
        (root / "modelDescription.xml").write_bytes(model_description(nm))
        (root / "binaries" / "linux64").mkdir(parents=True)
        compile_sources(src, root / "binaries" / "linux64" / f"{MODEL_NAME}.so")
        tmp_fmu = Path(tmp) / "out.fmu"
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(root.rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(root).as_posix())
        shutil.move(str(tmp_fmu), out)
    return out
