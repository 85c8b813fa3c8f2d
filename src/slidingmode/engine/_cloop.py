"""The fused loop as C99, compiled by the system C compiler (the ``"c"`` backend).

The same loop as :mod:`slidingmode.engine._codegen` writes for Numba, step
for step (its module docstring gives the order of one engine step), written
as one C function: every block kernel is translated from its Python source by
:mod:`slidingmode._c99`, which keeps the floating-point operations, their
order and Numba's semantics, so the trajectory is the Numba loop's to the last
bit (the tests compare the two on every scenario's structures). The C
compiler builds such a loop in a fraction of a second where Numba's front end
takes seconds, which is the whole point: a first result without the wait.

Built with ``-std=c99 -ffp-contract=off`` (no fused multiply-add, which would
change bits) and ``-O3 -fno-math-errno``, every kernel inlined, as a shared
library named by a hash of the C text, the compiler (its version and target),
the machine and the flags, in the loop cache directory
(``loops/``, :func:`~slidingmode.engine.cache_dir`). The text holds every
kernel it runs, so an edited kernel is another file: the disk cache never
serves stale code. It is called through :mod:`ctypes`, which releases the GIL,
so a batch runs on threads as the Numba loop does.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._c99 import MANDATORY_FLAGS, REAL, Array, Record, Unit, c_command, cid
from slidingmode._jit import CacheWarning
from slidingmode.blocks._base import BlockKind
from slidingmode.engine._cache import STATS, cache_dir
from slidingmode.engine._codegen import ENTRY, _checked_ranges, _merged, on_threads, value_at
from slidingmode.engine._memo import LOOPS, LoopKey
from slidingmode.engine._plan import Plan, Slot
from slidingmode.engine._prepare import RUN_ARGS
from slidingmode.engine._stack import STACK_BUDGET

__all__ = ["CLoop", "c_runner", "generate_c", "CompilerError"]


class CompilerError(RuntimeError):
    """The C compiler is missing or failed on a generated loop (the message holds its output)."""


#: The C type of each run argument (``real *`` arrays, ``int64_t *`` index arrays, scalars), :data:`RUN_ARGS` order.
_ARG_TYPES = {"P": "const real *", "X0C": "const real *", "X0D": "const real *", "EVSTEP": "const int64_t *",
              "EVOFF": "const int64_t *", "EVLEN": "const int64_t *", "EVVOFF": "const int64_t *",
              "EVV": "const real *", "n": "int64_t ", "dt": "real ", "MS": "const int64_t *", "TAU": "const real *",
              "dec": "int64_t ", "RSIG": "const int64_t *", "RXC": "const int64_t *", "RXD": "const int64_t *",
              "BLO": "const real *", "BHI": "const real *", "BARR": "const int64_t *", "BIDX": "const int64_t *",
              "REC": "real *", "STAT": "real *"}
#: Sizes the C loop needs that the Numba loop reads from array shapes (appended after RUN_ARGS).
_SHAPES = ("nev", "nevv", "nlog", "nrs", "nrc", "nrd", "ncol")


def _n(size: int) -> int:
    return max(size, 1)  # C has no zero-length arrays


class _Emitter:
    """The C text of one loop: structs and kernels (through a :class:`~slidingmode._c99.Unit`), then the loop."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.unit = Unit("smk", linkage="SM_INLINE")  # kernels smk_*, apart from the helpers' sm_* names
        self.records: dict[tuple, Record] = {}  # one struct per field layout
        self.calls: dict[tuple[int, int], str] = {}  # (slot, kernel) -> C function name
        self.heap: list[tuple[str, int]] = []
        self.stack = 0  # values on the stack so far
        for s in plan.slots:
            self._translate(s)

    def record(self, s: Slot) -> Record:
        layout = tuple((name, shape) for name, _, shape in s.fields)
        if layout not in self.records:
            fields = tuple((name, REAL if not shape else Array(tuple(shape), False)) for name, shape in layout)
            self.records[layout] = Record(f"sm_kt{len(self.records)}", fields)
        return self.records[layout]

    def _translate(self, s: Slot) -> None:
        b = self.plan.blocks[s.index]
        where = f" [kernel of {type(b).__name__} '{b.name}']"
        rec = self.record(s)
        nu, ny, nx = len(s.u), s.y[1] - s.y[0], s.x[1] - s.x[0]
        U, Y = Array((nu,), False), Array((ny,), True)
        if s.kind == BlockKind.CONTINUOUS:
            sigs = [(REAL, Array((nx,), False), U, rec, Y), (REAL, Array((nx,), False), U, rec, Array((nx,), True))]
        elif s.kind == BlockKind.STATIC:
            sigs = [(REAL, U, rec, Y)]
        elif s.feedthrough:
            sigs = [(Array((nx,), True), U, rec, REAL, Y)]
        else:
            sigs = [(Array((nx,), True), rec, Y), (Array((nx,), True), U, rec, REAL)]
        for j, (kern, args) in enumerate(zip(s.kernels, sigs)):
            self.calls[s.index, j] = self.unit.translate(kern, args, where=where)[0]

    # -- pieces of the loop -----------------------------------------------------------------------------
    def array(self, name: str, size: int, ind: str) -> str:
        """Declare a zeroed work array (on the stack within the budget, else a buffer allocated once per call)."""
        if self.stack + size <= STACK_BUDGET:  # the Numba loop's budget; a thread's stack may be 512 KiB
            self.stack += _n(size)
            return f"{ind}real {name}[{_n(size)}] = {{0}};"
        self.heap.append((name, size))
        return f"{ind}memset({name}, 0, sizeof(real) * {size});"

    def struct_fill(self, s: Slot, ind: str) -> list[str]:
        out = []
        for name, at, shape in s.fields:
            f = f"{ind}p{s.index}.{cid(name)}"
            if not shape:
                out.append(f"{f} = p[{at}];")
            elif len(shape) == 1:
                out.append(f"{f} = p + {at};")
            else:
                rows = "".join(f"[{d}]" for d in shape[1:])
                out.append(f"{f} = (const real (*){rows})(p + {at});")
        return out

    def gather(self, s: Slot, ind: str) -> list[str]:
        return [f"{ind}u{s.index}[{j}] = sig[{q}];" for j, q in enumerate(s.u)]

    def algebraic(self, s: Slot, tname: str, xname: str, ind: str) -> list[str]:
        i = s.index
        out = self.gather(s, ind) if (s.kind == BlockKind.STATIC or s.feedthrough) else []
        if s.kind == BlockKind.CONTINUOUS:
            return out + [f"{ind}{self.calls[i, 0]}({tname}, {xname} + {s.x[0]}, u{i}, &p{i}, sig + {s.y[0]});"]
        return out + [f"{ind}{self.calls[i, 0]}({tname}, u{i}, &p{i}, sig + {s.y[0]});"]

    def sample_pass(self, every: frozenset[int], ind: str) -> list[str]:
        plan, out = self.plan, []
        for s in plan.slots:
            if s.kind == BlockKind.DISCRETE:
                i = s.index
                if i in every:
                    out.append(f"{ind}s{i} = 1;")
                else:
                    out += [f"{ind}s{i} = c{i} == 0;", f"{ind}c{i} += 1;", f"{ind}if (c{i} == m{i}) c{i} = 0;"]
        for s in plan.slots:
            i = s.index
            if s.kind != BlockKind.DISCRETE and (s.when is None or every.intersection(s.when)):
                out += self.algebraic(s, "t", "xc", ind)
            elif s.kind != BlockKind.DISCRETE:
                out.append(f"{ind}if ({' || '.join(['rec'] + [f's{j}' for j in s.when])}) {{")
                out += self.algebraic(s, "t", "xc", ind + "    ") + [f"{ind}}}"]
            elif s.feedthrough:
                out += [f"{ind}if (s{i}) {{", *self.gather(s, ind + "    "),
                        f"{ind}    {self.calls[i, 0]}(x{i}, u{i}, &p{i}, tau{i}, sig + {s.y[0]});", f"{ind}}}"]
            else:
                out.append(f"{ind}if (s{i}) {self.calls[i, 0]}(x{i}, &p{i}, sig + {s.y[0]});")
        for s in plan.slots:
            if s.kind == BlockKind.DISCRETE and not s.feedthrough:
                i = s.index
                out += [f"{ind}if (s{i}) {{", *self.gather(s, ind + "    "),
                        f"{ind}    {self.calls[i, 1]}(x{i}, u{i}, &p{i}, tau{i});", f"{ind}}}"]
        return out

    def checks(self, ind: str) -> list[str]:
        ranges = _checked_ranges(self.plan)
        out = [f"{ind}bad = -1;", f"{ind}acc = 0.0;"]
        for arr, (lo, hi) in _merged([(a, r) for _, a, r in ranges]):
            out.append(f"{ind}for (q = {lo}; q < {hi}; q++) acc += {arr}[q] * 0.0;")
        out.append(f"{ind}if (acc != 0.0) {{")
        for i, arr, (lo, hi) in ranges:
            out.append(f"{ind}    if (bad < 0 && !sm_finite({arr}, {lo}, {hi})) bad = {i};")
        return out + [f"{ind}}}"]

    def derivs(self, st: str, tname: str, xname: str, ind: str) -> list[str]:
        out = []
        for s in self.plan.slots:
            if s.kind == BlockKind.CONTINUOUS:
                i = s.index
                out += self.gather(s, ind)
                out.append(f"{ind}{self.calls[i, 1]}({tname}, {xname} + {s.x[0]}, u{i}, &p{i}, k{st} + {s.x[0]});")
        return out

    def stages(self, ind: str) -> list[str]:
        plan, tab, out = self.plan, self.plan.tableau, []
        lit = self.unit.literal
        for st in range(1, tab.stages):
            terms = " + ".join(f"({lit(a)} * k{j}[q])" for j, a in enumerate(tab.a[st]) if a != 0.0)
            out += [f"{ind}ts = t + ({lit(tab.c[st])} * dt);",
                    f"{ind}for (q = 0; q < {plan.nxc}; q++) xs[q] = " + (f"xc[q] + (dt * ({terms}));" if terms
                                                                         else "xc[q];")]
            out += [line for s in plan.slots if s.live for line in self.algebraic(s, "ts", "xs", ind)]
            out += self.derivs(f"{st}", "ts", "xs", ind)
        return out

    def record_lines(self, record: tuple[tuple[str, int], ...] | None, ind: str) -> list[str]:
        at = "REC[(i * nlog + r) * ncol + {}]"
        if record is not None:
            return [f"{ind}{at.format(j)} = {value_at(self.plan, arr, q)};"
                    for j, (arr, q) in enumerate(record)]
        out = []
        for s in self.plan.slots:
            if s.kind == BlockKind.DISCRETE and s.x[1] > s.x[0]:
                out.append(f"{ind}for (q = 0; q < {s.x[1] - s.x[0]}; q++) xd[{s.x[0]} + q] = x{s.index}[q];")
        return out + [f"{ind}for (j = 0; j < nrs; j++) {at.format('j')} = sig[RSIG[j]];",
                      f"{ind}for (j = 0; j < nrc; j++) {at.format('nrs + j')} = xc[RXC[j]];",
                      f"{ind}for (j = 0; j < nrd; j++) {at.format('nrs + nrc + j')} = xd[RXD[j]];"]

    def bound_checks(self, bounds: tuple[tuple[str, int], ...], ind: str) -> list[str]:
        if not bounds:
            return []
        out = [f"{ind}oob = -1;"]
        for j, (arr, q) in enumerate(bounds):
            v = value_at(self.plan, arr, q)
            out += [f"{ind}if (oob < 0 && !({v} >= BLO[{j}] && {v} <= BHI[{j}])) {{",
                    f"{ind}    oob = {j};", f"{ind}    oobv = {v};", f"{ind}}}"]
        return out

    # -- the whole function -----------------------------------------------------------------------------
    def source(self, every: frozenset[int], record, bounds) -> str:
        plan = self.plan
        ns = plan.tableau.stages if plan.nxc else 0
        I1, I2, I3 = "    " * 2, "    " * 3, "    " * 4
        body = [self.array("p", plan.npar, I1), f"{I1}for (q = 0; q < {plan.npar}; q++) p[q] = P[i * {plan.npar} + q];",
                self.array("xc", plan.nxc, I1),
                f"{I1}for (q = 0; q < {plan.nxc}; q++) xc[q] = X0C[i * {plan.nxc} + q];",
                self.array("sig", plan.nsig, I1), self.array("xs", plan.nxc, I1)]
        body += [self.array(f"k{st}", plan.nxc, I1) for st in range(ns)]
        if record is None:
            body.append(self.array("xd", plan.nxd, I1))
        for s in plan.slots:
            i = s.index
            body.append(f"{I1}{self.record(s).ctype} p{i};")
            body += self.struct_fill(s, I1)
            body.append(self.array(f"u{i}", len(s.u), I1))
            if s.kind == BlockKind.DISCRETE:
                nx = s.x[1] - s.x[0]
                body += [self.array(f"x{i}", nx, I1),
                         f"{I1}for (q = 0; q < {nx}; q++) x{i}[q] = X0D[i * {plan.nxd} + {s.x[0]} + q];",
                         f"{I1}int64_t m{i} = MS[{i}], c{i} = 0;", f"{I1}real tau{i} = TAU[{i}];", f"{I1}int s{i} = 0;"]
        body += [f"{I1}int64_t rc = 0, r = -1, bad = -1, oob = -1;", f"{I1}int ended = 0, rec = 0, fired = 0;",
                 f"{I1}real acc = 0.0, oobv = 0.0, t = 0.0, ts = 0.0;",
                 f"{I1}(void)ts; (void)oob; (void)oobv; (void)fired; (void)j;",
                 f"{I1}for (k = 0; k < n + 1; k++) {{", f"{I2}t = k * dt;"]
        if plan.event_slots:
            body += [f"{I2}fired = 0;", f"{I2}for (j = 0; j < nev; j++) {{",
                     f"{I3}if (EVSTEP[i * nev + j] == k) {{", f"{I3}    fired = 1;",
                     f"{I3}    for (q = 0; q < EVLEN[j]; q++) p[EVOFF[j] + q] = EVV[i * nevv + EVVOFF[j] + q];",
                     f"{I3}}}", f"{I2}}}", f"{I2}if (fired) {{"]
            body += [line for j in plan.event_slots for line in self.struct_fill(plan.slots[j], I3)]
            body.append(f"{I2}}}")
        body += [f"{I2}rec = rc == 0 || k == n;", f"{I2}rc += 1;", f"{I2}if (rc == dec) rc = 0;"]
        body += self.sample_pass(every, I2)
        body += self.checks(I2)
        body += self.bound_checks(bounds, I2)
        body += [f"{I2}if (rec) {{", f"{I3}r += 1;", f"{I3}STAT[i * 4 + 1] = (real)k;"]
        body += self.record_lines(record, I3)
        body.append(f"{I2}}}")
        stops = [("bad", "1.0", "bad", None)] + ([("oob", "2.0", "oob", "oobv")] if bounds else [])
        for flag, code, what, value in stops:
            body += [f"{I2}if ({flag} >= 0) {{", f"{I3}STAT[i * 4 + 0] = {code};", f"{I3}STAT[i * 4 + 1] = (real)k;",
                     f"{I3}STAT[i * 4 + 2] = (real){what};"]
            body += [f"{I3}STAT[i * 4 + 3] = {value};"] if value else []
            body += [f"{I3}for (q = (r + 1) * ncol; q < nlog * ncol; q++) REC[i * nlog * ncol + q] = NAN;",
                     f"{I3}ended = 1;", f"{I3}break;", f"{I2}}}"]
        body.append(f"{I2}if (k == n) break;")
        if plan.nxc:
            body += self.derivs("0", "t", "xc", I2)
            body += self.stages(I2)
            upd = " + ".join(f"({self.unit.literal(b)} * k{j}[q])" for j, b in enumerate(self.plan.tableau.b)
                             if b != 0.0)
            body.append(f"{I2}for (q = 0; q < {plan.nxc}; q++) xc[q] += dt * ({upd});")
        body += [f"{I1}}}", f"{I1}if (!ended) STAT[i * 4 + 0] = 0.0;"]
        args = ", ".join(f"{_ARG_TYPES[a]}{a}" for a in RUN_ARGS) + ", " + ", ".join(f"int64_t {a}" for a in _SHAPES)
        heap = [f"    real *{name} = malloc(sizeof(real) * {_n(size)});" for name, size in self.heap]
        check = ["    if (" + " || ".join(f"!{name}" for name, _ in self.heap) + ") return -1;"] if self.heap else []
        free = [f"    free({name});" for name, _ in self.heap]
        fn = [f"int {ENTRY}(int64_t start, int64_t stop, int64_t step, {args})", "{",
              "    int64_t i, k, q, j = 0;", "    (void)nrs; (void)nrc; (void)nrd; (void)BARR; (void)BIDX;",
              *heap, *check,
              "    for (i = start; i < stop; i += step) {", *body, "    }", *free, "    return 0;", "}"]
        structs = []
        for rec in self.records.values():
            fields = []
            for name, t in rec.fields:
                fields.append(f"    {self.unit.declaration(cid(name), t)};")
            structs.append("typedef struct {\n" + "\n".join(fields or ["    int empty_;"]) + f"\n}} {rec.ctype};")
        head = ["/* slidingmode fused loop (C backend), generated from the kernels' Python source. */",
                "#include <math.h>", "#include <stdint.h>", "#include <stdlib.h>", "#include <string.h>", "",
                "typedef double real;", "",
                "/* every kernel inlined into the loop, as Numba inlines them (inlining changes no value) */",
                "#if defined(__GNUC__) || defined(__clang__)",
                "#define SM_INLINE static inline __attribute__((always_inline))", "#else",
                "#define SM_INLINE static inline", "#endif", "", *structs, "",
                "static int sm_finite(const real *a, int64_t lo, int64_t hi)\n{\n    int64_t q;\n"
                "    for (q = lo; q < hi; q++) {\n        if (!isfinite(a[q])) return 0;\n    }\n    return 1;\n}", "",
                self.unit.code(), ""]
        return "\n".join(head + fn) + "\n"


def generate_c(plan: Plan, *, every: frozenset[int] = frozenset(),
               record: tuple[tuple[str, int], ...] | None = None,
               bounds: tuple[tuple[str, int], ...] = ()) -> str:
    """C99 source of the loop function ``run_runs`` for ``plan`` (arguments as :func:`._codegen.generate_source`).

    Raises
    ------
    slidingmode._c99.TranslationError
        A kernel is outside the translatable subset (the message names the block, the function and the line).
    """
    return _Emitter(plan).source(every, record, bounds)


def _compiler_id(cmd: tuple[str, ...]) -> str:
    """The compiler's version line and target triple, the words ``$CC`` adds to the program, and this machine's
    architecture (the library's key)."""
    try:
        version = subprocess.run([*cmd, "--version"], capture_output=True, text=True, timeout=30).stdout
        target = subprocess.run([*cmd, "-dumpmachine"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError) as err:
        raise CompilerError(f"the C compiler {shlex.join(cmd)} does not run: {err}") from None
    return " | ".join([version.splitlines()[0] if version else cmd[0], target.strip(), *cmd[1:], platform.machine()])


_COMPILER: dict[tuple[str, ...], tuple[tuple[str, ...], str]] = {}


def _compiler() -> tuple[tuple[str, ...], str]:
    """(the command that runs the C compiler, its identity), or :class:`CompilerError`."""
    cmd = c_command()
    if cmd is None:
        raise CompilerError("no C compiler found (set CC, or install gcc); the 'c' backend needs one")
    cmd = tuple(cmd)
    if cmd not in _COMPILER:
        _COMPILER[cmd] = (cmd, _compiler_id(cmd))
    return _COMPILER[cmd]


#: -O3, not the export's -O2: complete unrolling of the kernels' short constant loops lets the compiler keep the
#: work arrays in registers, as Numba's LLVM does (the SMIB3 loop of benchmarks/engine.py: 212 ns/step at -O2,
#: 123 at -O3), and every kernel is ``always_inline`` (``SM_INLINE``), as Numba inlines them (the 9-bus HOSM
#: loop: 374 ns/step without, 325 with, Numba 298). No flag changes a value: no -ffast-math, no FMA
#: contraction, no -march (a cached library also runs on another CPU model).
FLAGS = (*MANDATORY_FLAGS, "-O3", "-fno-math-errno", "-fPIC", "-shared")


def _library(source: str) -> tuple[Path | None, str]:
    """(the cache's file for ``source``, or None with the cache off; its key)."""
    _, ident = _compiler()
    key = hashlib.sha256("\0".join([ident, " ".join(FLAGS), source]).encode()).hexdigest()[:32]
    root = cache_dir()
    return (None if root is None else root / "loops" / f"cloop_{key}.so"), key


def cached_library(source: str) -> Path | None:
    """The cached library of ``source`` if an earlier build left it in the cache directory, else None."""
    lib, _ = _library(source)
    return lib if lib is not None and lib.exists() else None


def _compile(source: str, folder: Path, key: str, keep_source: bool) -> Path:
    """Compile ``source`` into ``folder/cloop_<key>.so`` (written under a temporary name, then renamed)."""
    cmd, _ = _compiler()
    cc = shlex.join(cmd)
    lib = folder / f"cloop_{key}.so"
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f"cloop_{key}", suffix=".c")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(source)
    out = tmp[:-2] + ".so.tmp"
    try:
        try:
            proc = subprocess.run([*cmd, *FLAGS, "-o", out, tmp, "-lm"], capture_output=True, text=True)
        except OSError as err:
            raise CompilerError(f"the C compiler {cc} does not run: {err}") from None
        if proc.returncode != 0:
            raise CompilerError(f"{cc} failed on the generated loop {tmp} (kept):\n{proc.stderr[-4000:]}")
        os.replace(out, lib)
        if keep_source:
            os.replace(tmp, lib.with_suffix(".c"))  # the source beside its library, for reading
        else:
            os.unlink(tmp)
    finally:
        if os.path.exists(out):
            os.unlink(out)
    return lib


def build(source: str) -> tuple[Path, bool]:
    """The shared library of ``source`` and whether it is a private temporary file (delete it once loaded).

    From the cache directory when an earlier build is there, else compiled into it; with the cache off
    (or unusable, with a :class:`~slidingmode._jit.CacheWarning`) into a fresh temporary directory.
    """
    lib, key = _library(source)
    if lib is not None:
        if lib.exists():
            STATS["c_reused"] += 1
            return lib, False
        try:
            lib.parent.mkdir(parents=True, exist_ok=True)
            usable = os.access(lib.parent, os.W_OK)
        except OSError:
            usable = False
        if usable:
            lib = _compile(source, lib.parent, key, keep_source=True)
            STATS["c_built"] += 1
            return lib, False
        warnings.warn(f"slidingmode: the loop cache in {lib.parent.parent} is unusable (not a writable directory);"
                      " building the C loop in a temporary directory", CacheWarning, stacklevel=3)
    STATS["c_built"] += 1
    return _compile(source, Path(tempfile.mkdtemp(prefix="slidingmode-cloop-")), key, keep_source=False), True


def _ctype_of(decl: str):
    if decl.endswith("*"):
        return ctypes.c_void_p
    if decl.startswith("int64_t "):
        return ctypes.c_int64
    if decl.startswith("real "):
        return ctypes.c_double
    raise ValueError(decl)


_DTYPES = {"const real *": np.float64, "real *": np.float64, "const int64_t *": np.int64}


class CLoop:
    """The C loop of one plan structure; the same interface as :class:`._codegen.CompiledLoop`."""

    backend = "c"
    checked = False
    note = ""

    def __init__(self, source: str) -> None:
        self.source = source
        self.fn = None
        self.blocks: tuple = ()
        self.library: Path | None = None

    @property
    def ready(self) -> bool:
        """Whether the library is loaded in this process."""
        return self.fn is not None

    def load(self, *args) -> bool:
        """Load the library if it is already built (never compiles); returns whether the loop is ready."""
        if self.fn is None and cached_library(self.source) is not None:
            self.compile()
        return self.ready

    def compile(self, *args) -> None:
        """Build (or load from the cache) the library, running no run."""
        if self.fn is None:
            lib, temporary = build(self.source)
            fn = getattr(ctypes.CDLL(str(lib)), ENTRY)
            if temporary:  # the mapping stays valid: nothing to leave behind
                shutil.rmtree(lib.parent, ignore_errors=True)
            fn.restype = ctypes.c_int
            fn.argtypes = [ctypes.c_int64] * 3 + [_ctype_of(_ARG_TYPES[a]) for a in RUN_ARGS] + [ctypes.c_int64] * 7
            self.fn, self.library = fn, (None if temporary else lib)

    def _pointers(self, args: tuple) -> tuple[list, list]:
        out, keep = [], []
        for name, a in zip(RUN_ARGS, args):
            decl = _ARG_TYPES[name]
            if decl in _DTYPES:
                arr = a
                if not (isinstance(a, np.ndarray) and a.dtype == _DTYPES[decl] and a.flags.c_contiguous):
                    if not decl.startswith("const"):
                        raise TypeError(f"the C loop writes {name}: it must be a C-contiguous float64 array")
                    arr = np.ascontiguousarray(a, dtype=_DTYPES[decl])
                keep.append(arr)
                out.append(arr.ctypes.data)
            else:
                out.append(a)
        a = dict(zip(RUN_ARGS, args))
        nlog, ncol = a["REC"].shape[1], a["REC"].shape[2]
        out += [a["EVSTEP"].shape[1], a["EVV"].shape[1], nlog, len(a["RSIG"]), len(a["RXC"]), len(a["RXD"]), ncol]
        return out, keep

    def __call__(self, *args, threads: int = 1) -> None:
        """Run every run of the batch ``args`` (:data:`RUN_ARGS` order) on up to ``threads`` threads."""
        self.compile()
        ptrs, keep = self._pointers(args)
        B = args[0].shape[0]

        def run(start: int, stop: int, step: int) -> None:
            if self.fn(start, stop, step, *ptrs) != 0:
                raise MemoryError("the C loop could not allocate its work arrays")

        if threads <= 1 or B <= 1:
            run(0, B, 1)
        else:
            on_threads(run, B, min(threads, B))
        del keep


class AutoLoop:
    """``backend="auto"``: the C loop, or Numba's where the C loop does not build or load here.

    The choice is made when the loop is first built (the C compiler fails, a library does not load); the
    Numba loop then carries the reason as :attr:`note`, and :attr:`backend` says which runs.
    """

    def __init__(self, c: CLoop, numba: Callable[[], Any]) -> None:
        self.c, self._numba, self.current = c, numba, c
        self.blocks, self.source = c.blocks, c.source

    @property
    def backend(self) -> str:
        return self.current.backend

    @property
    def note(self) -> str:
        return self.current.note

    @property
    def ready(self) -> bool:
        return self.current.ready

    def _fall_back(self, err: BaseException) -> None:
        self.current = self._numba().with_note(f"the C loop did not build or load: {type(err).__name__}: {err}")

    def load(self, *args) -> bool:
        """Load what an earlier process built (never compiles)."""
        if self.current is self.c:
            try:
                return self.c.load(*args)
            except (CompilerError, OSError) as err:
                self._fall_back(err)
        return self.current.load(*args)

    def compile(self, *args) -> None:
        if self.current is self.c:
            try:
                self.c.compile(*args)
                return
            except (CompilerError, OSError) as err:
                self._fall_back(err)
        self.current.compile(*args)

    def __call__(self, *args, threads: int = 1) -> None:
        self.compile(*args)
        self.current(*args, threads=threads)


def auto_loop(c: CLoop, numba: Callable[[], Any]) -> AutoLoop:
    """The one :class:`AutoLoop` around ``c`` in this process (diagrams of one structure share it)."""
    key = LoopKey("auto", *c.key[1:])
    if key not in LOOPS:
        LOOPS[key] = AutoLoop(c, numba)
    return LOOPS[key]


def c_runner(plan: Plan, *, every: frozenset[int] = frozenset(),
             record: tuple[tuple[str, int], ...] | None = None,
             bounds: tuple[tuple[str, int], ...] = ()) -> CLoop:
    """The C loop for ``plan`` (built lazily, once per structure: on disk, shared by processes).

    Raises
    ------
    slidingmode._c99.TranslationError
        A kernel is outside the translatable subset.
    CompilerError
        No C compiler.
    """
    key = LoopKey("c", plan.structure_key(), every, record, bounds, False)
    loop = LOOPS.get(key)
    if loop is None:
        _compiler()
        loop = LOOPS[key] = CLoop(generate_c(plan, every=every, record=record, bounds=bounds))
        loop.blocks, loop.key = plan.blocks, key
    return loop

