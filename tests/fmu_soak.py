"""Lifecycle soak of an FMU in one host process (fmpy's FMU2Slave): many instantiate/step/free cycles, each mixed
with one of the error paths a master can take, then a report of the statuses seen and the resident memory.

Used by tests/test_fmu_soak.py (in a subprocess, so that a host crash shows as an exit code) and by
bench/bench_fmu.py (RSS report). Every cycle must end with the expected status class (OK, or the refusal the
error path asks for: Error or Discard, never Fatal), and the process must stay alive.

usage: python tests/fmu_soak.py FMU [--cycles 500] [--warmup 20] [--direct-blocks 4]
prints one JSON line: {"cycles", "rss_start", "rss_end", "rss_growth", "statuses", "unexpected"[, "direct_rss"]}
"""
from __future__ import annotations

import argparse
import ctypes
import gc
import json
import math
import shutil
import sys
import tempfile
from pathlib import Path

H = 1e-3


def rss_bytes() -> int:
    """Resident set size [bytes] after returning glibc's free heap pages to the OS (malloc_trim)."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


class Host:
    """One unzipped FMU and its variables, driven through fmpy.fmi2.FMU2Slave."""

    def __init__(self, fmu: str):
        from fmpy import extract, read_model_description

        self.md = read_model_description(fmu)
        self.dir = tempfile.mkdtemp(prefix="fmu_soak_")
        extract(fmu, self.dir)
        mv = self.md.modelVariables
        self.ins = [v.valueReference for v in mv if v.causality == "input"]
        self.outs = [v.valueReference for v in mv if v.causality == "output"]
        self.fixed = [v.valueReference for v in mv if v.causality == "parameter" and v.variability == "fixed"
                      and v.type == "Real"]

    def new(self, name: str, guid: str | None = None):
        from fmpy.fmi2 import FMU2Slave

        s = FMU2Slave(guid=guid or self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate(loggingOn=False)
        return s

    def start(self, s):
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        return s

    def close(self):
        shutil.rmtree(self.dir, ignore_errors=True)


def _steps(h: Host, s, n: int, t0: float = 0.0) -> float:
    t = t0
    for k in range(n):
        s.setReal(h.ins, [1e-5 * math.sin(0.3 * k + j) for j in range(len(h.ins))])
        s.doStep(t, H)
        s.getReal(h.outs)
        t += H
    return t


#: error paths: name -> (action on a started instance, expected status: 0 ok, 2 discard, 3 error)
def _paths(h: Host):
    nan = [math.nan] * len(h.ins)
    return {
        "clean": (lambda s: _steps(h, s, 5), 0),
        "nan input": (lambda s: s.setReal(h.ins, nan), 3),
        "unknown vr get": (lambda s: s.getReal([99999]), 3),
        "unknown vr set": (lambda s: s.setReal([99999], [1.0]), 3),
        "set output": (lambda s: s.setReal(h.outs[:1], [1.0]), 3),
        "fixed parameter after init": (lambda s: s.setReal(h.fixed[:1], [1.0]), 3),
        "negative step": (lambda s: s.doStep(0.0, -H), 3),
        "nan step": (lambda s: s.doStep(0.0, math.nan), 3),
        "wrong time": (lambda s: s.doStep(5.0, H), 3),
        "diverging inputs": (lambda s: (s.setReal(h.ins, [1e300] * len(h.ins)), s.doStep(0.0, H)), 2),
        "garbage state": (lambda s: s.deSerializeFMUstate(b"garbage" * 10), 3),
        "truncated state": (lambda s: s.deSerializeFMUstate(
            s.serializeFMUstate(s.getFMUstate())[:-5]), 3),
        "state round trip": (lambda s: (_steps(h, s, 2), s.setFMUstate(s.deSerializeFMUstate(
            s.serializeFMUstate(s.getFMUstate()))), _steps(h, s, 2, 2 * H)), 0),
        "reset": (lambda s: (_steps(h, s, 2), s.reset(), h.start(s), _steps(h, s, 2)), 0),
        "get integer": (lambda s: s.getInteger([0]), 3),
    }


def soak(fmu: str, cycles: int = 500, warmup: int = 20) -> dict:
    from fmpy.fmi1 import FMICallException

    h = Host(fmu)
    paths = list(_paths(h).items())
    statuses: dict = {}
    unexpected = []

    def cycle(i: int):
        name, (action, expected) = paths[i % len(paths)]
        if i % 50 == 7:                    # a wrong GUID: instantiate must fail cleanly (NULL), nothing leaks
            from fmpy.fmi2 import FMU2Slave

            bad = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=h.dir,
                            modelIdentifier=h.md.coSimulation.modelIdentifier, instanceName=f"bad{i}")
            try:
                bad.instantiate(loggingOn=False)
                unexpected.append((i, "wrong GUID", "instantiated"))
            except Exception:
                statuses["wrong GUID"] = "refused"
            finally:
                bad.freeLibrary()
        s = h.start(h.new(f"soak{i}"))
        try:
            try:
                action(s)
                got = 0
            except FMICallException as exc:
                got = exc.status
            statuses.setdefault(name, set()).add(got)
            if got != expected:
                unexpected.append((i, name, got))
        finally:
            try:
                s.terminate()
            except FMICallException:
                pass
            s.freeInstance()

    try:
        for i in range(warmup):
            cycle(i)
        gc.collect()
        start = rss_bytes()
        for i in range(cycles):
            cycle(warmup + i)
        gc.collect()
        end = rss_bytes()
    finally:
        h.close()
    return {"cycles": cycles, "warmup": warmup, "rss_start": start, "rss_end": end, "rss_growth": end - start,
            "statuses": {k: sorted(v) if isinstance(v, set) else v for k, v in statuses.items()},
            "unexpected": unexpected[:20], "n_unexpected": len(unexpected)}


def direct_soak(fmu: str, blocks: int = 4, per_block: int = 250) -> list:
    """RSS [bytes] after each block of cycles driven straight through ctypes (one loaded library, no fmpy):
    instantiate, initialize, 3 steps, an unknown value reference, a wrong communication point, free. Without
    fmpy's per-load objects the series shows the FMU's own memory: it must level off."""
    import ctypes as C

    h = Host(fmu)
    try:
        lib = C.CDLL(str(Path(h.dir) / "binaries" / "linux64" / f"{h.md.coSimulation.modelIdentifier}.so"))
        log = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)

        class Callbacks(C.Structure):
            _fields_ = [("logger", log), ("allocateMemory", C.c_void_p), ("freeMemory", C.c_void_p),
                        ("stepFinished", C.c_void_p), ("componentEnvironment", C.c_void_p)]

        cb = Callbacks(log(lambda *a: None), None, None, None, None)
        lib.fmi2Instantiate.restype = C.c_void_p
        lib.fmi2Instantiate.argtypes = [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.POINTER(Callbacks),
                                        C.c_int, C.c_int]
        lib.fmi2DoStep.argtypes = [C.c_void_p, C.c_double, C.c_double, C.c_int]
        lib.fmi2SetupExperiment.argtypes = [C.c_void_p, C.c_int, C.c_double, C.c_double, C.c_int, C.c_double]
        uri = Path(h.dir, "resources").as_uri().encode()
        bad, y = (C.c_uint * 1)(99999), (C.c_double * 1)()

        def cycle():
            c = C.c_void_p(lib.fmi2Instantiate(b"direct", 1, h.md.guid.encode(), uri, C.byref(cb), 0, 1))
            lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
            lib.fmi2EnterInitializationMode(c)
            lib.fmi2ExitInitializationMode(c)
            for k in range(3):
                lib.fmi2DoStep(c, k * H, H, 0)
            lib.fmi2GetReal(c, bad, 1, y)
            lib.fmi2DoStep(c, 9.0, H, 0)
            lib.fmi2FreeInstance(c)

        for _ in range(20):
            cycle()
        gc.collect()
        series = [rss_bytes()]
        for _ in range(blocks):
            for _ in range(per_block):
                cycle()
            gc.collect()
            series.append(rss_bytes())
        return series
    finally:
        h.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fmu")
    ap.add_argument("--cycles", type=int, default=500)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--direct-blocks", type=int, default=0,
                    help="also run this many blocks of 250 cycles straight through ctypes (RSS series)")
    args = ap.parse_args(argv)
    report = soak(args.fmu, args.cycles, args.warmup)
    if args.direct_blocks:
        report["direct_rss"] = direct_soak(args.fmu, args.direct_blocks)
    print(json.dumps(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
