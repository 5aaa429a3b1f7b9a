"""Benchmark: OnboardRotor FMU through fmpy versus a trivial pythonfmu slave with the same interface size.

Runs 10 s at a 1 ms communication step (10,000 doStep calls) through ``fmpy.simulate_fmu`` with all 18
inputs driven by a structured input array, for

* the OnboardRotor FMU (``dist/OnboardRotor.fmu``, or built into a temporary directory with
  ``--build``), and
* a trivial pythonfmu slave with the same 18 inputs and 4 outputs (outputs = first four inputs), built
  in this run into a temporary directory: the FMI/pythonfmu/fmpy overhead floor,

and prints the wall times and their ratio (target: at most 2). The FMU carries the project's own FMI
layer (fmu_src/export/pyslave_fmi2.c) instead of pythonfmu's binary, so the trivial slave is timed twice: with
pythonfmu's binary (the floor the target was set against) and with the project's binary (same FMI layer as the
FMU, so that ratio isolates the rotor: stepper plus the slave's Python adapter). The in-process cost of
``CosimRotor.do_step`` + ``outputs`` is timed as well, so that the adapter's share can be read off.
With ``--soak N`` it also runs N instantiate/step/free cycles mixed with every error path in one fresh process
(tests/fmu_soak.py) and prints the resident memory at start and end. With a reference hook
(``accuracy_reference``: a function ``(time, inputs) -> outputs`` on the same grid, e.g. the full-order
0.1 ms solution), it also prints the maximum error of the FMU outputs relative to the reference range.

Usage::

    python bench/bench_fmu.py [--fmu PATH | --build] [--repeat 3] [--stop-time 10] [--soak 500]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
AXES = ("x", "y", "z", "rx", "ry", "rz")
INPUT_NAMES = tuple(n for a in AXES for n in (f"base_{a}", f"base_{a}_dot", f"base_{a}_ddot"))
TRIVIAL_OUTPUTS = ("D1x", "D1z", "D2x", "D2z")

TRIVIAL_SLAVE = '''
"""Trivial pythonfmu slave for bench_fmu.py: 18 inputs, 4 outputs = the first four inputs."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, DefaultExperiment

INPUTS = {inputs!r}
OUTPUTS = {outputs!r}


class BenchTrivial(Fmi2Slave):
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous, description=name + " [-]"))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, description=name + " [-]"))

    def to_xml(self, model_options=dict()):
        from xml.etree.ElementTree import SubElement
        root = super().to_xml(model_options)
        node = SubElement(root.find("ModelStructure"), "InitialUnknowns")
        for i, sv in enumerate(root.find("ModelVariables"), start=1):
            if sv.get("causality") == "output":
                SubElement(node, "Unknown", attrib=dict(index=str(i)))
        return root

    def do_step(self, current_time, step_size):
        self.D1x, self.D1z, self.D2x, self.D2z = self.base_x, self.base_x_dot, self.base_x_ddot, self.base_y
        return True
'''


def build_trivial(dest: Path) -> Path:
    """Build the trivial slave (module name ``onboard_rotor_bench_trivial``) into ``dest``."""
    from pythonfmu import FmuBuilder

    dest.mkdir(parents=True, exist_ok=True)
    script = dest / "onboard_rotor_bench_trivial.py"
    script.write_text(textwrap.dedent(TRIVIAL_SLAVE.format(inputs=INPUT_NAMES, outputs=TRIVIAL_OUTPUTS)))
    return Path(FmuBuilder.build_FMU(script, dest=dest / "BenchTrivial.fmu", needsExecutionTool=False))


def with_project_binary(fmu: Path, dest: Path) -> Path:
    """A copy of ``fmu`` whose binary is the project's FMI layer (compiled as build_fmu.py does)."""
    import zipfile

    sys.path.insert(0, str(REPO))
    import build_fmu

    so = build_fmu.compile_export(dest.parent / "pyslave_fmi2.so")
    with zipfile.ZipFile(fmu) as z:
        items = [(i.filename, z.read(i.filename)) for i in z.infolist() if not i.is_dir()]
    model_id = Path(next(n for n, _ in items if n.startswith("binaries/linux64/"))).stem
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in items:
            if not name.startswith("binaries/"):
                z.writestr(name, data)
        z.writestr(f"binaries/linux64/{model_id}.so", so.read_bytes())
    return dest


def _repo_cosim():
    """rotor_model.cosim, re-imported if the FMU runs left one from a (now deleted) extraction directory."""
    import importlib

    stale = sys.modules.get("rotor_model.cosim")
    if stale is not None and not os.path.exists(stale.__file__):
        for m in [m for m in sys.modules if m == "rotor_model" or m.startswith("rotor_model.")]:
            del sys.modules[m]
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    return importlib.import_module("rotor_model.cosim")


def in_process_step_cost(n: int = 5000, repeat: int = 3) -> float:
    """Best-of-``repeat`` cost [s] of CosimRotor.do_step + outputs() in this process (1 ms steps, moving base)."""
    cosim = _repo_cosim()
    sig = input_signal(n * 1e-3, 1e-3)
    u = np.column_stack([sig[name] for name in INPUT_NAMES]).tolist()
    best = float("inf")
    for _ in range(repeat):
        rotor = cosim.CosimRotor()
        rotor.initialize(0.0, u[0])
        t0 = time.perf_counter()
        for k in range(n):
            rotor.do_step(k * 1e-3, 1e-3, u[k])
            rotor.outputs().tolist()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def soak_report(fmu: Path, cycles: int) -> dict:
    """tests/fmu_soak.py in a fresh process: statuses and resident memory over ``cycles`` cycles."""
    import json

    p = subprocess.run([sys.executable, str(REPO / "tests" / "fmu_soak.py"), str(fmu), "--cycles", str(cycles),
                        "--direct-blocks", "4"], capture_output=True, text=True, timeout=3600)
    if p.returncode != 0:
        print(f"  soak: the host process DIED (exit code {p.returncode}):\n{p.stderr[-2000:]}")
        return {"died": p.returncode}
    r = json.loads(p.stdout.strip().splitlines()[-1])
    print(f"  soak: {r['cycles']} instantiate/step/free cycles with every error path in one process: alive, "
          f"{r['n_unexpected']} unexpected statuses; RSS {r['rss_start'] / 2**20:.1f} MB at start, "
          f"{r['rss_end'] / 2**20:.1f} MB at end (growth {r['rss_growth'] / 2**20:.2f} MB, "
          f"{r['rss_growth'] / r['cycles'] / 1024:.1f} kB per cycle, fmpy's per-load objects included)")
    print("  soak straight through ctypes (no fmpy), RSS after 0, 250, ..., 1000 cycles [MB]: "
          + ", ".join(f"{x / 2**20:.2f}" for x in r["direct_rss"]))
    return r


def input_signal(stop_time: float, h: float) -> np.ndarray:
    """Structured input array (field 'time' + the 18 inputs): smooth base motion of 0.1 mm / 1 mrad."""
    t = np.arange(int(round(stop_time / h)) + 1) * h
    sig = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    sig["time"] = t
    for i, axis in enumerate(AXES):
        amp = 1e-4 if len(axis) == 1 else 1e-3
        w = 2 * np.pi * (2.0 + i)
        sig[f"base_{axis}"] = amp * np.sin(w * t)
        sig[f"base_{axis}_dot"] = amp * w * np.cos(w * t)
        sig[f"base_{axis}_ddot"] = -amp * w * w * np.sin(w * t)
    return sig


def stepper_reference(stop_time: float, h_ref: float = 1e-4, params: Optional[dict] = None) -> Callable:
    """A reference hook: rotor_model.cosim.CosimRotor stepped in process every ``h_ref`` [s] with the
    exact (analytic) base motion of :func:`input_signal`, sampled at the FMU's output times.

    params : parameter values for the reference; default ``dt_internal = h_ref`` and, if the interface
        table has it, ``reduction_f_max = 0`` (full order). Names absent from the table are ignored.
    """
    def reference(t_out: np.ndarray, sig: np.ndarray) -> np.ndarray:
        cosim = _repo_cosim()

        names = {v.name for v in cosim.interface_table()}
        p = {"dt_internal": h_ref, "reduction_f_max": 0.0} if params is None else dict(params)
        rotor = cosim.CosimRotor()
        for name, value in p.items():
            if name in names:
                rotor.set_parameter(name, value)
        fine = input_signal(stop_time, h_ref)
        u = np.column_stack([fine[n] for n in INPUT_NAMES])
        ratio = int(round((t_out[1] - t_out[0]) / h_ref))
        rotor.initialize(0.0, u[0].tolist())
        out = [np.asarray(rotor.outputs(), dtype=float)]
        for k in range(len(u) - 1):
            rotor.do_step(k * h_ref, h_ref, u[k].tolist())
            if (k + 1) % ratio == 0:
                out.append(np.asarray(rotor.outputs(), dtype=float))
        return np.array(out[:len(t_out)])

    return reference


def time_simulation(fmu: Path, sig: np.ndarray, stop_time: float, h: float, outputs, repeat: int):
    """Best-of-``repeat`` wall time of fmpy.simulate_fmu, and the result of the last run."""
    import fmpy

    best, result = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fmpy.simulate_fmu(str(fmu), stop_time=stop_time, output_interval=h, input=sig,
                                   output=list(outputs), validate=False)
        best = min(best, time.perf_counter() - t0)
    return best, result


def accuracy(result: np.ndarray, sig: np.ndarray, outputs, reference: Callable) -> dict:
    """Max |FMU - reference| per output, absolute and relative to the reference's range."""
    ref = reference(result["time"], sig)
    out = {}
    for j, name in enumerate(outputs):
        r = np.asarray(ref[name] if getattr(ref, "dtype", None) is not None and ref.dtype.names else ref[:, j])
        err = float(np.max(np.abs(result[name] - r)))
        rng = float(np.max(np.abs(r))) or 1.0
        out[name] = (err, err / rng)
    return out


def run(fmu: Optional[Path] = None, stop_time: float = 10.0, h: float = 1e-3, repeat: int = 3,
        accuracy_reference: Optional[Callable] = None, build: bool = False, soak: int = 0) -> dict:
    """Run the benchmark and print its report; returns the numbers.

    accuracy_reference : callable (time [s] array, structured input array) -> outputs, either a
        structured array with the output names as fields or a 2-D array in OUTPUT_NAMES order.
    """
    from fmpy import read_model_description

    with tempfile.TemporaryDirectory(prefix="bench_fmu_") as tmp:
        tmp = Path(tmp)
        if build or fmu is None and not (REPO / "dist" / "OnboardRotor.fmu").is_file():
            subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--dest", str(tmp), "--no-simulate"],
                           check=True)
            fmu = tmp / "OnboardRotor.fmu"
        fmu = Path(fmu or REPO / "dist" / "OnboardRotor.fmu")
        trivial = build_trivial(tmp / "trivial")
        trivial_own = with_project_binary(trivial, tmp / "BenchTrivialOwnBinary.fmu")
        sig = input_signal(stop_time, h)
        outputs = [v.name for v in read_model_description(str(fmu)).modelVariables if v.causality == "output"]
        # interleaved, best of `repeat` each, so that a change of machine load hits all alike
        t_triv = t_own = t_fmu = s_triv = s_own = s_fmu = per_rotor = float("inf")
        for _ in range(repeat):
            t_triv = min(t_triv, time_simulation(trivial, sig, stop_time, h, TRIVIAL_OUTPUTS, 1)[0])
            t_own = min(t_own, time_simulation(trivial_own, sig, stop_time, h, TRIVIAL_OUTPUTS, 1)[0])
            t, res = time_simulation(fmu, sig, stop_time, h, outputs, 1)
            t_fmu = min(t_fmu, t)
            # start-up (load, instantiate, initialize, one step) alone, to split the per-step cost off
            s_triv = min(s_triv, time_simulation(trivial, sig[:2], h, h, TRIVIAL_OUTPUTS, 1)[0])
            s_own = min(s_own, time_simulation(trivial_own, sig[:2], h, h, TRIVIAL_OUTPUTS, 1)[0])
            s_fmu = min(s_fmu, time_simulation(fmu, sig[:2], h, h, outputs, 1)[0])
            per_rotor = min(per_rotor, in_process_step_cost(n=3000, repeat=1))
        n = int(round(stop_time / h))
        per_triv, per_own, per_fmu = ((t - s) / (n - 1) for t, s in ((t_triv, s_triv), (t_own, s_own),
                                                                       (t_fmu, s_fmu)))
        adapter = per_fmu - per_own - per_rotor
        report = {"steps": n, "trivial_s": t_triv, "trivial_own_binary_s": t_own, "fmu_s": t_fmu,
                  "ratio": t_fmu / t_triv, "ratio_own_binary": t_fmu / t_own, "startup_trivial_s": s_triv,
                  "startup_fmu_s": s_fmu, "per_step_trivial_s": per_triv, "per_step_trivial_own_s": per_own,
                  "per_step_fmu_s": per_fmu, "per_step_in_process_s": per_rotor, "per_step_adapter_s": adapter}
        print(f"fmpy.simulate_fmu, {stop_time:g} s at {h:g} s ({n} steps), 18 inputs driven, "
              f"best of {repeat} (interleaved), load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs:")
        print(f"  trivial slave, pythonfmu's binary (18 in / 4 out): {t_triv:8.3f} s  ({1e6 * t_triv / n:6.1f} us/step)")
        print(f"  trivial slave, project's binary:                   {t_own:8.3f} s  ({1e6 * t_own / n:6.1f} us/step)")
        print(f"  OnboardRotor ({fmu.name}, {len(outputs)} outputs):        {t_fmu:8.3f} s  "
              f"({1e6 * t_fmu / n:6.1f} us/step)")
        print(f"  ratio OnboardRotor / trivial (pythonfmu's binary): {t_fmu / t_triv:.2f}  (target <= 2)")
        print(f"  ratio OnboardRotor / trivial (project's binary):   {t_fmu / t_own:.2f}")
        print(f"  start-up alone (load, instantiate, initialize, 1 step): trivial {s_triv:.3f} s, "
              f"OnboardRotor {s_fmu:.3f} s")
        print(f"  per step after start-up: trivial {1e6 * per_triv:.1f} us (project's binary {1e6 * per_own:.1f} us), "
              f"OnboardRotor {1e6 * per_fmu:.1f} us (ratio {per_fmu / per_triv:.2f})")
        print(f"  of which CosimRotor.do_step + outputs in process: {1e6 * per_rotor:.1f} us; OnboardRotor - trivial "
              f"(same binary) - in-process step: {1e6 * adapter:.1f} us (the slave adapter's cost beyond the "
              f"trivial slave's own Python work)")
        if soak:
            report["soak"] = soak_report(fmu, soak)
        if accuracy_reference is not None:
            acc = accuracy(res, sig, outputs, accuracy_reference)
            report["accuracy"] = acc
            for name, (err, rel) in acc.items():
                print(f"  accuracy {name}: max |FMU - reference| = {err:.3e}  ({rel:.2e} of the reference range)")
        else:
            print("  accuracy: no reference given (pass accuracy_reference=...)")
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", type=Path, default=None)
    ap.add_argument("--build", action="store_true", help="build the FMU into a temporary directory first")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--accuracy", action="store_true",
                    help="also compare with stepper_reference() (in-process stepper at 0.1 ms, full order)")
    ap.add_argument("--soak", type=int, default=0, metavar="N",
                    help="also run N lifecycle cycles with every error path and report RSS (tests/fmu_soak.py)")
    args = ap.parse_args(argv)
    ref = stepper_reference(args.stop_time) if args.accuracy else None
    run(args.fmu, stop_time=args.stop_time, repeat=args.repeat, build=args.build, accuracy_reference=ref,
        soak=args.soak)
    return 0


if __name__ == "__main__":
    sys.exit(main())
