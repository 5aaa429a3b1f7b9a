"""Calls a careless master may make, straight through ctypes (no fmpy checks in between): NULL components and
arrays, wrong FMU type, missing resources, calls out of order, foreign or freed FMU states, undersized buffers,
unsupported functions, and two instances stepped from two threads at once. Reference: FMI 2.0 (such calls
return fmi2Error or a NULL instance; nothing may crash the host). Run in a subprocess, so that a crash shows
as an exit code and the status of every call can be checked afterwards."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from test_fmu_common import model_description, unzip_dir

pytestmark = pytest.mark.slow

SCRIPT = r'''
import ctypes as C, json, sys, threading
so, resources, guid = sys.argv[1], sys.argv[2], sys.argv[3].encode()
lib = C.CDLL(so)
LOG = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)
class CB(C.Structure):
    _fields_ = [("logger", LOG), ("allocateMemory", C.c_void_p), ("freeMemory", C.c_void_p),
                ("stepFinished", C.c_void_p), ("componentEnvironment", C.c_void_p)]
msgs = []
cb = CB(LOG(lambda e, n, s, c, m: msgs.append((s, m.decode()))), None, None, None, None)
lib.fmi2Instantiate.restype = C.c_void_p
lib.fmi2Instantiate.argtypes = [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.POINTER(CB), C.c_int, C.c_int]
for f in ("fmi2DoStep",):
    getattr(lib, f).argtypes = [C.c_void_p, C.c_double, C.c_double, C.c_int]
lib.fmi2SetupExperiment.argtypes = [C.c_void_p, C.c_int, C.c_double, C.c_double, C.c_int, C.c_double]
uri = ("file://" + resources).encode()
def inst(name=b"m", kind=1, res=uri, g=guid):
    return lib.fmi2Instantiate(name, kind, g, res, C.byref(cb), 0, 1)
out = {}
out["model exchange"] = inst(kind=0) is None
out["no resources"] = inst(res=None) is None
out["bad resources"] = inst(res=b"file:///nonexistent/dir") is None
out["wrong guid"] = inst(g=b"{x}") is None
v = C.c_void_p
out["null doStep"] = lib.fmi2DoStep(None, 0.0, 1e-3, 0)
out["null setReal"] = lib.fmi2SetReal(None, None, 1, None)
out["null terminate"] = lib.fmi2Terminate(v(None))
lib.fmi2FreeInstance(None)
c = inst()
out["instantiated"] = c is not None
out["step before init"] = lib.fmi2DoStep(c, 0.0, 1e-3, 0)
out["setReal NULL arrays"] = lib.fmi2SetReal(v(c), None, 3, None)
out["getReal NULL arrays"] = lib.fmi2GetReal(v(c), None, 3, None)
out["setReal zero values"] = lib.fmi2SetReal(v(c), None, 0, None)
out["setDebugLogging categories"] = lib.fmi2SetDebugLogging(v(c), 1, 1, (C.c_char_p * 1)(b"logAll"))
out["setup"] = lib.fmi2SetupExperiment(v(c), 0, 0.0, 0.0, 0, 0.0)
out["enter"] = lib.fmi2EnterInitializationMode(v(c))
out["exit"] = lib.fmi2ExitInitializationMode(v(c))
out["step"] = lib.fmi2DoStep(c, 0.0, 1e-3, 0)
s = C.c_void_p(None)
out["getState NULL pointer"] = lib.fmi2GetFMUstate(v(c), None)
out["setState NULL"] = lib.fmi2SetFMUstate(v(c), None)
out["setState foreign"] = lib.fmi2SetFMUstate(v(c), C.cast(C.create_string_buffer(64), C.c_void_p))
out["getState"] = lib.fmi2GetFMUstate(v(c), C.byref(s))
n = C.c_size_t(0)
out["size"] = lib.fmi2SerializedFMUstateSize(v(c), s, C.byref(n))
small = C.create_string_buffer(8)
out["serialize small buffer"] = lib.fmi2SerializeFMUstate(v(c), s, small, C.c_size_t(8))
buf = C.create_string_buffer(n.value)
out["serialize"] = lib.fmi2SerializeFMUstate(v(c), s, buf, n)
s2 = C.c_void_p(None)
out["deserialize NULL buffer"] = lib.fmi2DeSerializeFMUstate(v(c), None, C.c_size_t(10), C.byref(s2))
out["deserialize"] = lib.fmi2DeSerializeFMUstate(v(c), buf, n, C.byref(s2))
out["setState deserialized"] = lib.fmi2SetFMUstate(v(c), s2)
out["free state"] = lib.fmi2FreeFMUstate(v(c), C.byref(s))
out["free state twice (NULL now)"] = lib.fmi2FreeFMUstate(v(c), C.byref(s))
out["free state 2"] = lib.fmi2FreeFMUstate(v(c), C.byref(s2))
out["cancelStep"] = lib.fmi2CancelStep(v(c))
d = C.c_double(0)
out["lastSuccessfulTime"] = (lib.fmi2GetRealStatus(v(c), 2, C.byref(d)), d.value)
out["directional derivative"] = lib.fmi2GetDirectionalDerivative(v(c), None, 0, None, 0, None, None)
out["input derivatives"] = lib.fmi2SetRealInputDerivatives(v(c), None, 0, None, None)
out["getString"] = lib.fmi2GetString(v(c), (C.c_uint * 1)(0), 1, (C.c_char_p * 1)())
out["reset"] = lib.fmi2Reset(v(c))
out["step after reset, before init"] = lib.fmi2DoStep(c, 0.0, 1e-3, 0)
out["terminate"] = lib.fmi2Terminate(v(c))
lib.fmi2FreeInstance(v(c))
# two instances stepped concurrently from two threads (each call takes the GIL itself)
lib.fmi2GetReal.argtypes = [C.c_void_p, C.POINTER(C.c_uint), C.c_size_t, C.POINTER(C.c_double)]
def run(name, res):
    c = inst(name=name)
    lib.fmi2SetupExperiment(v(c), 0, 0.0, 0.0, 0, 0.0)
    lib.fmi2EnterInitializationMode(v(c)); lib.fmi2ExitInitializationMode(v(c))
    y, vr = C.c_double(), (C.c_uint * 1)(int(sys.argv[4]))
    st = []
    for k in range(300):
        st.append(lib.fmi2DoStep(c, k * 1e-3, 1e-3, 0))
        lib.fmi2GetReal(v(c), vr, 1, C.byref(y))
    res[name] = (max(st), y.value)
    lib.fmi2FreeInstance(v(c))
res = {}
th = [threading.Thread(target=run, args=(n, res)) for n in (b"t1", b"t2")]
[t.start() for t in th]; [t.join() for t in th]
seq = {}
run(b"t3", seq)
out["threads"] = [res[b"t1"], res[b"t2"], seq[b"t3"]]
lib.finalizePythonInterpreter()
print(json.dumps(out))
'''


def test_misuse_returns_statuses_and_never_crashes(tmp_path):
    md = model_description()
    d = unzip_dir()
    out_vr = next(v.valueReference for v in md.modelVariables if v.causality == "output")
    so = d / "binaries" / "linux64" / "OnboardRotor.so"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(so), str(d / "resources"), md.guid, str(out_vr)],
                       capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path)
    assert p.returncode == 0, f"host died with exit code {p.returncode}:\n{p.stderr[-3000:]}"
    r = json.loads(p.stdout.strip().splitlines()[-1])
    ERROR, OK = 3, 0
    for key in ("model exchange", "no resources", "bad resources", "wrong guid"):
        assert r[key] is True, key                       # NULL instance
    assert r["instantiated"]
    for key in ("null doStep", "null setReal", "null terminate", "step before init", "setReal NULL arrays",
                "getReal NULL arrays", "getState NULL pointer", "setState NULL", "setState foreign",
                "serialize small buffer", "deserialize NULL buffer", "cancelStep", "directional derivative",
                "input derivatives", "getString", "step after reset, before init"):
        assert r[key] == ERROR, (key, r[key])
    for key in ("setReal zero values", "setDebugLogging categories", "setup", "enter", "exit", "step", "getState",
                "size", "serialize", "deserialize", "setState deserialized", "free state",
                "free state twice (NULL now)", "free state 2", "reset", "terminate"):
        assert r[key] == OK, (key, r[key])
    assert r["lastSuccessfulTime"] == [OK, 1e-3]
    (s1, y1), (s2, y2), (s3, y3) = r["threads"]
    assert s1 == s2 == s3 == OK
    assert y1 == y2 == y3          # same run in two threads at once and alone: bit-identical
