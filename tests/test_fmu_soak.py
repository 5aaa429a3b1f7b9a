"""Lifecycle soak: 500 instantiate/step/free cycles of the FMU in one host process, each mixed with one of the
error paths a master can take (tests/fmu_soak.py lists them: non-finite inputs, unknown value references, writes
to outputs and fixed parameters, bad step sizes and times, diverging inputs, garbage and truncated states, state
round trips, reset, a wrong GUID, a type without variables).

Run in a subprocess, so that a host crash (what pythonfmu 0.7.0's binary did within ~15 such cycles) shows as
an exit code instead of killing the test session. Reference for the statuses: FMI 2.0 (Error for the caller's
mistakes, Discard for numerical trouble, OK otherwise, never Fatal). Reference for the memory: the resident set
size after 20 warm-up cycles (caches filled, allocator pools grown); measured growth over 500 cycles through fmpy
is about 2 MB and levels off (1.8 MB after 200 cycles, 3.3 MB after 1000: fmpy's per-load ctypes objects and
allocator noise); the bound of 16 MB is a leak of more than 32 kB per cycle, which one leaked rotor instance
(~0.3 MB of matrices) would exceed at once. The same cycles straight through ctypes (one loaded library, no fmpy)
show the FMU's own memory: measured 70.91, 71.77, 71.82, 71.82, 71.82 MB after 0, 400, ..., 1600 cycles; the
last two of four blocks of 250 cycles may add at most 1 MB (2 kB per cycle)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from test_fmu_common import REPO, fmu_path

pytestmark = pytest.mark.slow

CYCLES, WARMUP = 500, 20
RSS_BOUND = 16 * 2**20


def test_soak_500_cycles_with_every_error_path():
    p = subprocess.run([sys.executable, str(REPO / "tests" / "fmu_soak.py"), str(fmu_path()), "--cycles",
                        str(CYCLES), "--warmup", str(WARMUP), "--direct-blocks", "4"], capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, f"host process died with exit code {p.returncode}:\n{p.stderr[-3000:]}"
    r = json.loads(p.stdout.strip().splitlines()[-1])
    print(f"soak: {r['cycles']} cycles, RSS {r['rss_start'] / 2**20:.1f} -> {r['rss_end'] / 2**20:.1f} MB "
          f"(growth {r['rss_growth'] / 2**20:.2f} MB); statuses {r['statuses']}")
    assert r["n_unexpected"] == 0, r["unexpected"]
    assert r["statuses"]["wrong GUID"] == "refused"
    assert all(4 not in v for v in r["statuses"].values() if isinstance(v, list))
    assert r["rss_growth"] < RSS_BOUND, f"RSS grew {r['rss_growth'] / 2**20:.1f} MB over {CYCLES} cycles"
    direct = r["direct_rss"]
    print("direct ctypes cycles, RSS per block of 250 [MB]:", [round(x / 2**20, 2) for x in direct])
    assert direct[-1] - direct[-3] < 2**20, direct
