"""Compile-cache benchmark (not a test): how soon a fresh process runs an already-compiled structure.

Each measurement is a fresh interpreter that imports slidingmode, builds the ``smib3-cl`` closed loop
(SMIB3 + order-2 RED + QC r = 3, RK4 at 0.1 ms) and simulates 10 engine steps, so the time is
start-up, not simulation. Times, import excluded:

  numba init   Numba's one-time set-up in a process (its typing and lowering registries, done on
               the first compile *or* cache load of any jitted function; slidingmode cannot skip it),
  loop         everything slidingmode does from building the diagram to the first result:
               plan, generated source, cache key, and compiling or loading the fused loop,
  ready        numba init + loop: from ``import`` done to the first result.

"cold" starts from empty cache directories (``NUMBA_CACHE_DIR`` and ``SLIDINGMODE_CACHE_DIR`` in a
temporary folder, so it compiles everything); "warm" repeats in the same directories (the loop
and its kernels come from the disk cache); "no-loop" is the behaviour before the loop cache
(``SLIDINGMODE_NO_CACHE=1``: kernels from Numba's cache, the fused loop compiled in every process).

Run: python benchmarks/cache.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

CHILD = r"""
import json, time
t0 = time.perf_counter()
import slidingmode
from slidingmode import Grid, simulate
from slidingmode.engine import _cache
from slidingmode.scenarios import build_smib3_cl
t1 = time.perf_counter()
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()  # what the first compile or cache load would do first
t2 = time.perf_counter()
diagram, x0 = build_smib3_cl()
res = simulate(diagram, x0, grid=Grid(dt=1e-4, T=1e-3))
t3 = time.perf_counter()
assert res.status == "ok", res.status
print(json.dumps({"import": t1 - t0, "numba init": t2 - t1, "loop": t3 - t2, "ready": t3 - t1,
                  "cache": dict(_cache.STATS)}))
"""

KEYS = ("import", "numba init", "loop", "ready")


def measure(cache_root: str, loop_cache: bool = True) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(cache_root, "numba"),
               SLIDINGMODE_CACHE_DIR=os.path.join(cache_root, "slidingmode"))
    env.pop("SLIDINGMODE_NO_CACHE", None)
    if not loop_cache:
        env["SLIDINGMODE_NO_CACHE"] = "1"
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="cold and warm processes each (median reported)")
    args = ap.parse_args()
    cold, warm, noloop = [], [], []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory(prefix="slidingmode-bench-cache-") as root:
            cold.append(measure(root))
            warm.append(measure(root))
            warm.append(measure(root))
            noloop.append(measure(root, loop_cache=False))
    assert all(r["cache"]["written"] == 1 for r in cold) and all(r["cache"]["reused"] == 1 for r in warm)
    print(f"smib3-cl, fresh process, median of {len(cold)} cold and {len(warm)} warm runs [s]")
    print(f"{'':8s}" + "".join(f"{k:>12s}" for k in KEYS))
    for name, runs in (("cold", cold), ("warm", warm), ("no-loop", noloop)):
        print(f"{name:8s}" + "".join(f"{statistics.median(r[k] for r in runs):12.3f}" for k in KEYS))
    w = statistics.median(r["ready"] for r in warm)
    c = statistics.median(r["ready"] for r in cold)
    print(f"warm start {c / w:.0f}x faster than cold; warm ready {w:.3f} s "
          f"({'within' if w <= 0.5 else 'over'} the 0.5 s target)")


if __name__ == "__main__":
    main()
