"""Cold-start benchmark (not a test): CPU seconds from a fresh process to the first result.

Each step runs in a fresh interpreter through the public API only, with its own cache directories
(``NUMBA_CACHE_DIR`` and ``SLIDINGMODE_CACHE_DIR`` in a temporary folder):

  readme-loop     the README's SMIB3 output-feedback loop (SMIB3 + order-2 RED + QC r = 3, RK4 at
                  0.1 ms, 10 s), first ``simulate``, empty caches;
  readme-batch8   the same loop as an 8-run batch (``exc.ctrl.alpha`` swept), in the same process
                  after the single run: CPU beyond running the runs (the batch's CPU minus the CPU of
                  the same batch run again, when nothing is left to compile);
  warm-loop       the README loop again in a new process with the caches of ``readme-loop`` (the
                  loop and its kernels come from disk);
  new-structure   the README loop with a ``Saturation`` block between controller and plant, in a new
                  process with the caches of ``readme-loop`` (every block already compiled once, the
                  structure never seen);
  wscc9-cold      ``run_scenario("wscc9-fault", cases=["hosm"], quick=True)``, empty caches;
  wscc9-warm      the same in a new process with the caches of ``wscc9-cold``;
  reproduce       ``slidingmode reproduce --quick`` (``--full``: the full grids), empty caches, wall
                  seconds of the whole command, and the number of distinct loops it compiled.

CPU seconds include the processes a step waits for (the C compiler that builds a C loop).
``--backend`` chooses simulate's backend (default ``auto``: the C loop; ``numba`` for the Numba loop).

For every step the compile time is split with Numba's own instrumentation: ``typing`` (type
inference of the loops, including the kernels typed inside them), ``inlining`` (IR-level inlining of
the kernels into the loop), ``lowering`` (Numba IR to LLVM IR, including LLVM), ``llvm`` (time under
Numba's LLVM lock: optimisation and machine code), per loop.

Targets (issue 17, CPU s on this machine class): readme-loop <= 2, readme-batch8 <= 0.5 beyond the runs,
new-structure <= 1, wscc9-cold <= 5, wscc9-warm <= 2, reproduce (full) <= 180 s wall on 2 cores.

``--baseline SRC`` compares with another source tree (e.g. a worktree of an earlier commit:
``git worktree add /tmp/base <rev>`` and ``--baseline /tmp/base/src``): the CPU steps run for both trees
alternately (A B A B, ``--rounds`` times, medians), each in a fresh process with ``PYTHONPATH`` set to the
tree.

Run: python benchmarks/cold_start.py [--full] [--skip-reproduce] [--backend B] [--baseline SRC [--rounds N]]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

PRELUDE = r"""
import json, os, time
from numba.core import event

def cpu():
    # this process and the processes it waited for (the C compiler of the C loop)
    t = os.times()
    return time.process_time() + t.children_user + t.children_system

class _Timer(event.Listener):
    def __init__(self): self.total = 0.0; self.depth = 0; self.t0 = 0.0
    def on_start(self, ev):
        if self.depth == 0: self.t0 = time.process_time()
        self.depth += 1
    def on_end(self, ev):
        self.depth -= 1
        if self.depth == 0: self.total += time.process_time() - self.t0

LLVM, COMPILE = _Timer(), _Timer()
event.register("numba:llvm_lock", LLVM)
event.register("numba:compile", COMPILE)

def loops_report():
    try:
        from slidingmode.engine._memo import LOOPS
        numba_loops = [v for k, v in LOOPS.items() if k.backend == "numba"]
    except ImportError:  # a tree from before the engine's one registry of loops
        from slidingmode.engine import _codegen
        numba_loops = list(_codegen._CACHE.values())
    out = []
    for loop in numba_loops:
        fns = [getattr(loop, "fn", None)] if hasattr(loop, "fn") else [  # before issue 17: three functions
            f for f in (loop.run_one, loop._serial, loop._parallel) if f is not None]
        for fn, sig in [(fn, sig) for fn in fns for sig in fn.signatures]:
            md = fn.get_metadata(sig)
            if not md:  # loaded from the disk cache
                out.append({"loaded": True})
                continue
            pt = md["pipeline_times"]["nopython"]
            pick = lambda word: sum(v.run for k, v in pt.items() if word in k)
            out.append({"typing": pick("type_inference"), "inlining": pick("inline_inlinables"),
                        "lowering": pick("native_lowering"), "total": sum(v.run for v in pt.values())})
    return out

def report(**extra):
    from slidingmode.engine import _cache
    t = os.times()
    print("RESULT " + json.dumps({"compile": COMPILE.total, "llvm": LLVM.total, "loops": loops_report(),
                                  "c_built": _cache.STATS["c_built"], "c_reused": _cache.STATS["c_reused"],
                                  "cc": t.children_user + t.children_system, "process": cpu(), **extra}))
"""

README_LOOP = r"""
import numpy as np
from slidingmode import Diagram, Grid, simulate
from slidingmode.blocks import Constant, ConstantParams, Saturation, SaturationParams, Sum, output_feedback
from slidingmode.plants import SMIB3, smib3_equilibrium

def build(saturate):
    plant = SMIB3("plant")
    x_eq, efd = smib3_equilibrium(plant.params, delta=0.744)
    exc = output_feedback("exc", 3, alpha=20.0, L=200.0, sample_period=1e-3, direction=-1.0, u_ff=efd)
    blocks = [plant, Constant("ref", ConstantParams(value=[0.744])), Sum("sigma", signs="+-"), exc]
    connect = {"sigma.u0": "plant.delta", "sigma.u1": "ref.y", "exc.sigma": "sigma.y", "plant.Efd": "exc.u"}
    if saturate:
        blocks.append(Saturation("sat", SaturationParams(limit=10.0)))
        connect.update({"sat.u": "exc.u", "plant.Efd": "sat.y"})
    return Diagram(blocks, connect=connect), {"plant": x_eq + [0.2, 0, 0], **exc.x0(0.2)}

loop, x0 = build(SATURATE)
grid = Grid(dt=1e-4, T=10.0)
t0 = cpu()
res = simulate(loop, x0, grid=grid, backend=BACKEND)
first = cpu() - t0
assert res.status == "ok", res.message
extra = {"first": first}
if BATCH:
    P = loop.params.with_values({"exc.ctrl.alpha": np.linspace(5.0, 40.0, 8)})
    times = []
    for _ in range(2):
        t0 = cpu()
        r = simulate(loop, x0, grid=grid, params=P, backend=BACKEND)  # on every thread, as the README's batch
        times.append(cpu() - t0)
    assert r.ok
    extra.update(batch_first=times[0], batch_again=times[1])
report(**extra)
"""

WSCC9 = r"""
from slidingmode.scenarios import run_scenario
t0 = cpu()
sres = run_scenario("wscc9-fault", cases=["hosm"], quick=True, backend=BACKEND)
first = cpu() - t0
assert sres.ok
report(first=first)
"""


BACKEND = "auto"


def child(code: str, root: str, **consts) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(root, "numba"),
               SLIDINGMODE_CACHE_DIR=os.path.join(root, "slidingmode"), MPLBACKEND="Agg")
    env.pop("SLIDINGMODE_NO_CACHE", None)
    head = "".join(f"{k} = {v!r}\n" for k, v in {"BACKEND": BACKEND, **consts}.items())
    out = subprocess.run([sys.executable, "-c", head + PRELUDE + code], env=env, capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(f"benchmark child failed:\n{out.stderr[-3000:]}")
    line = next(x for x in reversed(out.stdout.splitlines()) if x.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


def reproduce(root: str, full: bool) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(root, "numba"),
               SLIDINGMODE_CACHE_DIR=os.path.join(root, "slidingmode"), MPLBACKEND="Agg")
    script = os.path.join(os.path.dirname(sys.executable), "slidingmode")  # the console script, as a user runs it
    cmd = [script, "reproduce", "--out", os.path.join(root, "out")] + ([] if full else ["--quick"])
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    loops = len([f for f in os.listdir(os.path.join(root, "slidingmode", "loops")) if f.endswith((".py", ".so"))])
    return {"wall": wall, "loops": loops, "exit": proc.returncode}


def _split(r: dict) -> str:
    compiled = [x for x in r["loops"] if not x.get("loaded")]
    loaded = len(r["loops"]) - len(compiled)
    parts = [f"whole process {r['process']:.2f} (imports too)", f"numba {r['compile']:.2f}", f"llvm {r['llvm']:.2f}"]
    if r["c_built"] or r["c_reused"]:
        parts.append(f"C loops built {r['c_built']} (cc {r['cc']:.2f}), from cache {r['c_reused']}")
    for j, x in enumerate(compiled):
        parts.append(f"loop{j}: typing {x['typing']:.2f} inlining {x['inlining']:.2f} lowering {x['lowering']:.2f}")
    if loaded:
        parts.append(f"{loaded} loop(s) loaded from disk")
    return "; ".join(parts)


def compare(baseline: str, rounds: int) -> None:
    """The CPU steps for ``baseline`` and this tree, alternated, as a before/after table of medians."""
    import statistics

    trees = {"before": baseline, "after": os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")}
    steps = ("readme-loop", "batch8 beyond running", "new-structure", "wscc9 cold", "wscc9 warm")
    got: dict[str, dict[str, list[float]]] = {t: {k: [] for k in steps} for t in trees}
    global BACKEND
    chosen = BACKEND
    for _ in range(rounds):
        for tree, src in trees.items():
            os.environ["PYTHONPATH"] = src
            BACKEND = "numba" if tree == "before" else chosen  # a tree before the C loop knows only Numba
            with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
                r = child(README_LOOP, a, SATURATE=False, BATCH=True)
                got[tree]["readme-loop"].append(r["first"])
                got[tree]["batch8 beyond running"].append(r["batch_first"] - r["batch_again"])
                got[tree]["new-structure"].append(child(README_LOOP, a, SATURATE=True, BATCH=False)["first"])
                got[tree]["wscc9 cold"].append(child(WSCC9, b)["first"])
                got[tree]["wscc9 warm"].append(child(WSCC9, b)["first"])
    os.environ.pop("PYTHONPATH", None)
    print(f"{'step (CPU s, medians of ' + str(rounds) + ')':34s} {'before':>8s} {'after':>8s}")
    for k in steps:
        print(f"{k:34s} {statistics.median(got['before'][k]):8.2f} {statistics.median(got['after'][k]):8.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="reproduce on the full grids (the README's main job)")
    ap.add_argument("--skip-reproduce", action="store_true", help="leave out the reproduce step")
    ap.add_argument("--baseline", metavar="SRC", help="another tree's src folder: a before/after table")
    ap.add_argument("--rounds", type=int, default=2, help="rounds of the before/after comparison (default 2)")
    ap.add_argument("--backend", default="auto", help="simulate's backend (default auto: the C loop; 'numba')")
    args = ap.parse_args()
    global BACKEND
    BACKEND = args.backend
    if args.baseline:
        compare(args.baseline, args.rounds)
        return
    rows = []
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        r = child(README_LOOP, a, SATURATE=False, BATCH=True)
        rows.append(("readme-loop, empty caches", r["first"], 2.0, _split(r)))
        rows.append(("readme-batch8 beyond running", r["batch_first"] - r["batch_again"], 0.5,
                     f"batch {r['batch_first']:.2f}, again {r['batch_again']:.2f}"))
        r = child(README_LOOP, a, SATURATE=False, BATCH=False)
        rows.append(("warm-loop (same caches)", r["first"], None, _split(r)))
        r = child(README_LOOP, a, SATURATE=True, BATCH=False)
        rows.append(("new-structure (+ Saturation)", r["first"], 1.0, _split(r)))
        r = child(WSCC9, b)
        rows.append(("wscc9-fault hosm quick, empty", r["first"], 5.0, _split(r)))
        r = child(WSCC9, b)
        rows.append(("wscc9-fault hosm quick, warm", r["first"], 2.0, _split(r)))
    print(f"{'step':34s} {'CPU s':>7s} {'target':>7s}  split")
    for name, value, target, split in rows:
        print(f"{name:34s} {value:7.2f} {'' if target is None else f'{target:7.1f}':>7s}  {split}")
    if not args.skip_reproduce:
        with tempfile.TemporaryDirectory() as c:
            r = reproduce(c, args.full)
        label = "reproduce (full grids)" if args.full else "reproduce --quick"
        print(f"{label + ', empty caches':34s} {r['wall']:7.1f} {'180.0' if args.full else '':>7s}  wall s; "
              f"{r['loops']} distinct loops compiled; exit {r['exit']}")


if __name__ == "__main__":
    main()
