"""Host checks of an export: the reference run, golden inputs, the host build through the system C compiler,
and the software-in-the-loop block that calls the exported C kernel from the engine's compiled loop."""

from __future__ import annotations

import ctypes
import os
import shlex
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._c99 import c_command, c_compiler
from slidingmode._jit import njit
from slidingmode.blocks._base import BlockKind, DiscreteBlock
from slidingmode.codegen._export import MANDATORY_FLAGS, OPT_FLAGS, WARNING_FLAGS, Model, write_sources

__all__ = ["golden_inputs", "reference", "compiler", "HostBuild", "build", "SILBlock"]


def golden_inputs(nu: int, steps: int, seed: int = 0) -> np.ndarray:
    """Test inputs, shape ``(steps, nu)``: exact zeros, sign changes, decades of amplitude (1e-6 .. 1e3).

    The first half is smooth (sines whose amplitude steps through the decades, so differentiators and
    observers reach their sliding sets), the second half random with 5 % exact zeros and repeated samples.
    """
    rng = np.random.default_rng(seed)
    half = steps // 2
    t = np.arange(half) / max(half, 1)
    U = np.empty((steps, nu))
    for j in range(nu):
        amp = 10.0 ** (-6.0 + np.floor(10 * t) * 1.0)
        U[:half, j] = amp * np.sin(2 * np.pi * (3 + j) * t + 0.3 * j)
        rnd = rng.standard_normal(steps - half) * 10.0 ** rng.uniform(-6, 3, steps - half)
        rnd[rng.random(steps - half) < 0.05] = 0.0
        rep = rng.random(steps - half) < 0.02
        rnd[1:][rep[1:]] = rnd[:-1][rep[1:]]
        U[half:, j] = rnd
    U[:: max(steps // 97, 1)] = 0.0  # whole rows of exact zeros
    return U


def reference(model: Model, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outputs ``(steps, ny)`` and states ``(steps + 1, nx)`` of the blocks' compiled (Numba) kernels run in the
    step order.

    The same kernels, arguments and order as the engine's sampled pass (its closed loop is checked
    against the C code with :class:`SILBlock`).
    """
    steps = U.shape[0]
    ys = {p.cname: np.zeros(p.ny) for p in model.parts}
    xs = {p.cname: p.x0.astype(float).copy() for p in model.parts}
    us = {p.cname: np.zeros(p.nu) for p in model.parts}
    ps = {p.cname: p.block.kernel_params() for p in model.parts}
    tau = model.sample_period
    Y = np.empty((steps, model.ny))
    X = np.empty((steps + 1, model.nx))
    X[0] = np.concatenate([xs[p.cname] for p in model.parts]) if model.parts else []
    for k in range(steps):
        row = U[k]
        late = []
        for p in model.parts:
            u = us[p.cname]
            for c, (kind, idx) in enumerate(p.sources):
                u[c] = row[idx] if kind == "in" else ys[kind][idx]
            b = p.block
            if b.kind == BlockKind.STATIC:
                b.output(0.0, u, ps[p.cname], ys[p.cname])
            elif b.feedthrough:
                b.update(xs[p.cname], u, ps[p.cname], tau, ys[p.cname])
            else:
                b.output_kernel(xs[p.cname], ps[p.cname], ys[p.cname])
                late.append(p)
        for p in late:
            u = us[p.cname]
            for c, (kind, idx) in enumerate(p.sources):
                u[c] = row[idx] if kind == "in" else ys[kind][idx]
            p.block.update(xs[p.cname], u, ps[p.cname], tau)
        j = 0
        for _, comps in model.outputs:
            for part, idx in comps:
                Y[k, j] = ys[part][idx]
                j += 1
        X[k + 1] = np.concatenate([xs[p.cname] for p in model.parts]) if model.parts else []
    return Y, X


def one_step_errors(host: HostBuild, U: np.ndarray, Y: np.ndarray, X: np.ndarray) -> dict[str, float]:
    """Teacher-forced errors of a float build: each step starts from the double reference state.

    Returns the largest error of the outputs and next states relative to each signal's largest
    magnitude over the run (``scaled``; units in the last place would be meaningless near the zeros
    the laws drive their signals to).
    """
    m = host.model
    f = host.kernel()
    p = m.parts[0]
    rec = np.ascontiguousarray(p.block.pack(p.block.params), dtype=np.float32)
    tau = np.float32(m.sample_period)
    ref = np.concatenate([Y, X[1:]], axis=1)
    got = np.empty_like(ref)
    x = np.zeros(max(m.nx, 1), dtype=np.float32)
    y = np.zeros(max(m.ny, 1), dtype=np.float32)
    for k in range(U.shape[0]):
        x[:m.nx] = X[k]
        u = np.ascontiguousarray(U[k], dtype=np.float32)
        f(x.ctypes.data, u.ctypes.data, rec.ctypes.data, tau, y.ctypes.data)
        got[k, :m.ny] = y[:m.ny]
        got[k, m.ny:] = x[:m.nx]
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    return {"scaled": float(np.max(np.abs(got - ref) / scale, initial=0.0))}


compiler = c_compiler


def _need_compiler() -> list[str]:
    """The command that runs the C compiler (``$CC`` with its words, split as a shell splits them)."""
    cc = c_command()
    if cc is None:
        raise RuntimeError("slidingmode.codegen: no C compiler found (set CC, or install gcc: "
                           "`apt install gcc`); the export itself needs none, its host checks do")
    return cc


_SHIM = """/* the host loop and the code in one translation unit, so that the compiler may inline the step into
 * the loop as Numba inlines a kernel into the engine's */
#include "{n}.c"

void {n}_host_run(long steps, const {n}_real *U, {n}_real *Y, {n}_real *X)
{{
    {n}_state s;
    {n}_params p = {N}_PARAMS_DEFAULT;
    long k;
    unsigned long j;
    {n}_init(&s, &p);
    for (k = 0; k < steps; k++) {{
        {n}_step(&s, &p, U + k * {N}_NU, Y + k * {N}_NY);
    }}
#if {N}_NX > 0
    for (j = 0; j < {N}_NX; j++) {{
        X[j] = ((const {n}_real *)&s)[j];
    }}
#else
    (void)j;
    (void)X;
#endif
}}
"""


class HostBuild:
    """A shared library of an export built by the system C compiler, callable from Python and Numba.

    Parameters
    ----------
    model : Model
    real : {"double", "float"}
    flags : sequence of str
        Optimisation flags (default :data:`OPT_FLAGS`); :data:`MANDATORY_FLAGS` and the warnings, as errors,
        are always added.
    """

    def __init__(self, model: Model, real: str = "double", flags: tuple[str, ...] = OPT_FLAGS,
                 workdir: Path | None = None) -> None:
        self.model, self.real = model, real
        texts, self.unit = write_sources(model, real)
        self.dir = Path(workdir or tempfile.mkdtemp(prefix=f"slidingmode-{model.name}-"))
        self.dir.mkdir(parents=True, exist_ok=True)
        n = model.name
        for fname, text in texts.items():
            (self.dir / fname).write_text(text)
        (self.dir / f"{n}_host.c").write_text(_SHIM.format(n=n, N=n.upper()))
        lib = self.dir / f"lib{n}.so"
        # -fno-semantic-interposition: in a shared library the exported step may still be inlined into the loop
        cc = _need_compiler()
        cmd = [*cc, *flags, *MANDATORY_FLAGS, *WARNING_FLAGS, "-Werror", "-fPIC",
               "-fno-semantic-interposition", "-shared",
               "-o", str(lib), str(self.dir / f"{n}_host.c"), "-lm"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode:
            raise RuntimeError(f"slidingmode.codegen: the C compiler refused the export of {n!r}:\n"
                               f"{shlex.join(cmd)}\n{done.stderr[-4000:]}")
        self.command = cmd
        self.compiler = shlex.join(cc)  # the compiler's program and the words $CC adds
        self.lib = ctypes.CDLL(str(lib))
        self.ctype = ctypes.c_double if real == "double" else ctypes.c_float
        self.dtype = np.float64 if real == "double" else np.float32
        self._run = getattr(self.lib, f"{n}_host_run")
        self._run.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * 3
        self._run.restype = None

    def run(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Outputs ``(steps, ny)`` and the final state of the C step function over inputs ``U``."""
        m = self.model
        Uc = np.ascontiguousarray(U, dtype=self.dtype).reshape(U.shape[0], m.nu)
        Y = np.zeros((U.shape[0], max(m.ny, 1)), dtype=self.dtype)
        X = np.zeros(max(m.nx, 1), dtype=self.dtype)
        self._run(U.shape[0], Uc.ctypes.data, Y.ctypes.data, X.ctypes.data)
        return Y[:, :m.ny].astype(float), X[:m.nx].astype(float)

    def run_into(self, U: np.ndarray, Y: np.ndarray, X: np.ndarray) -> None:
        """:meth:`run` into preallocated C-contiguous arrays of the build's dtype (no copies; for timing)."""
        self._run(U.shape[0], U.ctypes.data, Y.ctypes.data, X.ctypes.data)

    def kernel(self) -> Any:
        """The block's exported kernel as a ctypes function (single-block exports with feedthrough)."""
        p = self.model.parts[0]
        f = getattr(self.lib, f"{p.cname}_kernel")
        f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, self.ctype, ctypes.c_void_p]
        f.restype = None
        return f


def build(model: Model, real: str = "double", flags: tuple[str, ...] = OPT_FLAGS) -> HostBuild:
    """:class:`HostBuild` of ``model`` (compiled with ``-Werror`` under the export's warning set)."""
    return HostBuild(model, real, flags)


def measure(model: Model, real: str) -> dict[str, Any]:
    """Code size (``.text`` + ``.rodata`` of ``NAME.o``, bytes) and the largest stack frame (``-fstack-usage``)."""
    with tempfile.TemporaryDirectory() as tmp:
        texts, _ = write_sources(model, real)
        for fname, text in texts.items():
            Path(tmp, fname).write_text(text)
        n = model.name
        obj = Path(tmp, f"{n}.o")
        cc = _need_compiler()
        cmd = [*cc, *OPT_FLAGS, *MANDATORY_FLAGS, "-fstack-usage", "-c", "-o", str(obj),
               str(Path(tmp, f"{n}.c"))]
        subprocess.run(cmd, check=True, capture_output=True)
        sizes = subprocess.run(["size", "-A", str(obj)], capture_output=True, text=True).stdout
        code = sum(int(line.split()[1]) for line in sizes.splitlines()
                   if line.startswith((".text", ".rodata")) and len(line.split()) >= 2)
        frames = {}
        su = Path(tmp, f"{n}.su")
        for line in su.read_text().splitlines():
            where, nbytes, _ = line.rsplit("\t", 2)
            frames[where.rsplit(":", 1)[-1]] = int(nbytes)
    step = frames.get(f"{n}_step", max(frames.values(), default=0))
    host = f"{os.uname().machine}, {shlex.join([Path(cc[0]).name, *cc[1:]])} {' '.join(OPT_FLAGS)}"
    return {"host": host, "code_bytes": code,
            "stack_bytes_step": step, "stack_bytes_max_frame": max(frames.values(), default=0),
            "stack_note": "the step function's frame with its static callees inlined at -O2 (gcc -fstack-usage)"}


# --------------------------------------------------------------------------- software in the loop
def _sil_kernel(cfunc: Any) -> Any:
    @njit(error_model="numpy")
    def sil_update(x, u, p, tau, y):
        cfunc(x.ctypes.data, u.ctypes.data, p.packed.ctypes.data, tau, y.ctypes.data)

    return sil_update


class SILBlock(DiscreteBlock):
    """A discrete block whose update is the exported C kernel, called from the engine's compiled loop.

    Same ports, states, parameters and sample period as ``block``; the kernel receives the block's
    packed parameters (the block's C parameter struct has the same layout: its fields in the block's
    order, arrays in C order). The loop holding it is compiled in the process (a C function's address
    cannot be cached on disk).

    Parameters
    ----------
    block : DiscreteBlock
        The exported block (feedthrough, double precision).
    build : HostBuild, optional
        Its host build (made here when not given).
    """

    def __init__(self, block: DiscreteBlock, build: HostBuild | None = None) -> None:
        if block.kind != BlockKind.DISCRETE or not block.feedthrough:
            raise TypeError(f"SILBlock: {type(block).__name__} '{block.name}' must be a discrete block with "
                            "feedthrough")
        from slidingmode.codegen._export import model_of

        self.build = build or HostBuild(model_of(block), "double")
        if self.build.real != "double":
            raise ValueError("SILBlock: the engine runs in double; export with real='double'")
        self.original = block
        self.Params = type(block.params)
        self.inputs, self.outputs, self.states = dict(block.inputs), dict(block.outputs), tuple(block.states)
        self.units = dict(block.units)
        self.kernels = {None: _sil_kernel(self.build.kernel())}
        super().__init__(block.name, block.params, sample_period=block.sample_period)

    def kernel_values(self, params: Any) -> dict[str, Any]:
        return {"packed": self.original.pack(params)}

    def check_params(self, params: Any) -> None:
        self.original.check_params(params)

    def initial_state(self, params: Any) -> np.ndarray:
        return self.original.initial_state(params)

    def label(self) -> str:
        return f"C:{self.original.label()}"
