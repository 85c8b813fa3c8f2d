"""C99 export of a discrete block or a subsystem of them: ``<name>.h``/``<name>.c``, a golden-vector test,
a Makefile and ``report.json``.

The generated code has no ``malloc``, no recursion and no globals (a few ``static const`` tables of loop
constants only): the state and the parameters are structs passed by pointer, so one program can hold
any number of instances. The interface, at the block's sample period:

.. code-block:: c

    void NAME_init(NAME_state *s, const NAME_params *p);
    void NAME_step(NAME_state *s, const NAME_params *p, const NAME_real in[], NAME_real out[]);

``NAME_PARAMS_DEFAULT`` initialises a ``NAME_params`` with the exported values. A subsystem becomes one
step function that calls its blocks in the engine's order (static blocks, then the sampled ones, as
:class:`~slidingmode.Diagram` orders them), copying each block's inputs from the step's inputs or from
the outputs written before it. A time-dependent source inside a subsystem (a reference) becomes an
input of the step function: on a rig the reference comes from the target's scheduler.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._c99 import MANDATORY_FLAGS, OPT_FLAGS, REAL, Array, Const, Record, TranslationError, Unit, cid
from slidingmode.blocks import Constant, ConstantParams
from slidingmode.blocks._base import Block, BlockKind
from slidingmode.diagram import Diagram
from slidingmode.subsystem import Subsystem

__all__ = ["Part", "Model", "model_of", "write_sources", "MANDATORY_FLAGS", "OPT_FLAGS", "WARNING_FLAGS"]

#: the warning set every export compiles cleanly under (the tests add -Werror)
WARNING_FLAGS = ("-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion", "-pedantic")


@dataclass
class Part:
    """One leaf block of an export: its C prefix, structs, and where its inputs come from."""

    path: str
    block: Block
    cname: str
    sources: list[tuple[str, int]]  # per input component: ("in", index) or (part cname, output index)
    x0: np.ndarray

    @property
    def kind(self) -> str:
        return str(self.block.kind.value)

    @property
    def nx(self) -> int:
        return len(self.block.states)

    @property
    def nu(self) -> int:
        return sum(self.block.inputs.values())

    @property
    def ny(self) -> int:
        return sum(self.block.outputs.values())


@dataclass
class Model:
    """What an export writes: the parts in step order, the step's ports and the sample period."""

    name: str
    parts: list[Part]
    inputs: list[tuple[str, int]]  # (port, width), in the order of in[]
    outputs: list[tuple[str, list[tuple[str, int]]]]  # (port, components as (part cname, output index))
    sample_period: float

    @property
    def nu(self) -> int:
        return sum(w for _, w in self.inputs)

    @property
    def ny(self) -> int:
        return sum(len(c) for _, c in self.outputs)

    @property
    def nx(self) -> int:
        return sum(p.nx for p in self.parts)


def _check_name(name: str) -> str:
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        raise ValueError(f"export: name={name!r} must be a C identifier (a letter, then letters, digits, _)")
    return name


def model_of(item: Block | Subsystem, name: str | None = None, *, x0: dict[str, Any] | None = None) -> Model:
    """The export model of a discrete block or a subsystem of discrete and static blocks.

    Raises
    ------
    TypeError
        ``item`` is a continuous block, or a subsystem holds one (a plant is simulated, not exported).
    ValueError
        The sampled blocks of a subsystem have different sample periods, or ``x0`` names an unknown state.
    """
    name = _check_name(item.name if name is None else name)
    x0 = dict(x0 or {})
    if isinstance(item, Block):
        if item.kind != BlockKind.DISCRETE:
            raise TypeError(f"export: {type(item).__name__} '{item.name}' is a {item.kind.value} block; only "
                            "sampled (discrete) blocks and subsystems of discrete and static blocks export")
        item = Subsystem(item.name, [item], {}, inputs={p: f"{item.name}.{p}" for p in item.inputs},
                         outputs={p: f"{item.name}.{p}" for p in item.outputs})
    if not isinstance(item, Subsystem):
        raise TypeError(f"export: expected a discrete block or a Subsystem, got {type(item).__name__}")
    leaves = {p: item.block(p) for p in item.paths}
    for p, b in leaves.items():
        if b.kind == BlockKind.CONTINUOUS:
            raise TypeError(f"export: subsystem '{item.name}' holds the continuous block {p!r} "
                            f"({type(b).__name__}); export the sampled controller part only")
    sources = [p for p, b in leaves.items() if b.kind == BlockKind.STATIC and b.time_dependent]
    # a diagram of the subsystem fed by placeholders orders the blocks as the engine does
    feeds = {port: Constant(f"sm_in_{port}", ConstantParams(value=np.zeros(w))) for port, w in item.inputs.items()}
    connect = {f"{item.name}.{port}": f"sm_in_{port}.y" for port in item.inputs}
    d = Diagram([item, *feeds.values()], connect=connect)
    periods = {float(b.sample_period) for b in leaves.values() if b.kind == BlockKind.DISCRETE}
    if not periods:
        raise TypeError(f"export: subsystem '{item.name}' has no sampled block; nothing sets a sample period")
    if len(periods) > 1:
        raise ValueError(f"export: the sampled blocks of '{item.name}' run at different periods "
                         f"{sorted(periods)} s; export one rate at a time")
    cnames = {f"{item.name}.{p}": cid(f"{name}_{p.replace('.', '_')}") for p in leaves}
    inputs = [(port, w) for port, w in item.inputs.items()] + [(f"{s.replace('.', '_')}", leaves[s].outputs[
        next(iter(leaves[s].outputs))]) for s in sources]
    offsets, at = {}, 0
    for port, w in inputs:
        offsets[port] = at
        at += w
    feeder_of = {f"sm_in_{port}": port for port in item.inputs}
    parts: list[Part] = []
    states_given = set()
    for path in d.order:
        if path in feeder_of or path[len(item.name) + 1:] in sources:
            continue
        b = d.blocks[path]
        rel = path[len(item.name) + 1:]
        srcs: list[tuple[str, int]] = []
        for port, w in b.inputs.items():
            ref = d.connections[(path, port)]
            ystart = _out_offset(d.blocks[ref.block], ref.port) + ref.start
            for c in range(w):
                if ref.block in feeder_of:
                    srcs.append(("in", offsets[feeder_of[ref.block]] + ref.start + c))
                elif ref.block[len(item.name) + 1:] in sources:
                    srcs.append(("in", offsets[ref.block[len(item.name) + 1:].replace(".", "_")] + ref.start + c))
                else:
                    srcs.append((cnames[ref.block], ystart + c))
        xs = np.array(b.initial_state(b.params), dtype=float).reshape(-1)
        if rel in x0:  # the whole state of a block, as a diagram's x0 gives it
            given = np.asarray(x0[rel], dtype=float).reshape(-1)
            if given.shape != xs.shape:
                raise ValueError(f"export: x0[{rel!r}] has {given.size} values; '{rel}' has {xs.size} states "
                                 f"{list(b.states)}")
            xs = given.copy()
            states_given.add(rel)
        for k, st in enumerate(b.states):
            key = f"{rel}.x.{st}" if len(leaves) > 1 or rel != item.name else f"x.{st}"
            for cand in (key, f"{rel}.x.{st}", f"{path}.x.{st}"):
                if cand in x0:
                    xs[k] = float(x0[cand])
                    states_given.add(cand)
        parts.append(Part(rel, b, cnames[path], srcs, xs))
    unknown = set(x0) - states_given
    if unknown:
        raise ValueError(f"export: x0 names {sorted(unknown)}, which are not states of '{item.name}' "
                         f"(states: {[f'{p.path}.x.{s}' for p in parts for s in p.block.states]})")
    outputs = []
    for port in item.outputs:
        ref = d.source(f"{item.name}.{port}")
        base = _out_offset(d.blocks[ref.block], ref.port)
        outputs.append((port, [(cnames[ref.block], base + c) for c in range(ref.start, ref.stop)]))
    return Model(name, parts, inputs, outputs, periods.pop())


def _out_offset(block: Block, port: str) -> int:
    at = 0
    for p, w in block.outputs.items():
        if p == port:
            return at
        at += w
    raise KeyError(port)


# --------------------------------------------------------------------------- C text
def _record(part: Part, model: Model) -> Record:
    fields = []
    for fname, shape in part.block.layout:
        fields.append((fname, REAL if shape == () else Array(tuple(int(n) for n in shape), False)))
    return Record(f"{part.cname}_params", tuple(fields))


def _kernels(part: Part, unit: Unit, rec: Record) -> list[tuple[str, str]]:
    """``(role, C name)`` of the part's translated kernels."""
    b, where = part.block, f" [kernel of {type(part.block).__name__} '{part.path}']"
    u, y, xk = Array((part.nu,), False), Array((part.ny,), True), Array((part.nx,), True)
    if b.kind == BlockKind.STATIC:
        name, _ = unit.translate(b.output, (Const(0.0), u, rec, y), cname=f"{part.cname}_output", where=where)
        return [("output", name)]
    if b.feedthrough:
        name, _ = unit.translate(b.update, (xk, u, rec, REAL, y), cname=f"{part.cname}_update", where=where)
        return [("update", name)]
    out, _ = unit.translate(b.output_kernel, (xk, rec, y), cname=f"{part.cname}_output", where=where)
    upd, _ = unit.translate(b.update, (xk, u, rec, REAL), cname=f"{part.cname}_update", where=where)
    return [("output_kernel", out), ("update_nofeed", upd)]


def _struct_fields(rec: Record, real: str) -> list[str]:
    out = []
    for fname, t in rec.fields:
        dims = "" if t == REAL else "".join(f"[{max(n, 1)}]" for n in t.shape)
        empty = "  /* empty (C has no zero-size arrays) */" if t != REAL and 0 in t.shape else ""
        out.append(f"    {real} {cid(fname)}{dims};{empty}")
    return out


def _init_values(values: Any, unit: Unit) -> str:
    a = np.asarray(values, dtype=float)
    if a.ndim == 0:
        return unit.literal(float(a))
    if a.size == 0:
        return "{" + unit.literal(0.0) + "}"
    return "{" + ", ".join(_init_values(v, unit) for v in a) + "}"


def write_sources(model: Model, real: str = "double") -> tuple[dict[str, str], Unit]:
    """The text of ``NAME.h`` and ``NAME.c``, and the translation unit (operation counts)."""
    if real not in ("double", "float"):
        raise ValueError(f"export: real={real!r} must be 'double' or 'float'")
    n = model.name
    unit = Unit(n, real)
    recs = {p.cname: _record(p, model) for p in model.parts}
    kernels = {p.cname: _kernels(p, unit, recs[p.cname]) for p in model.parts}
    return {f"{n}.h": _header(model, unit, recs, kernels), f"{n}.c": _source(model, unit, kernels)}, unit


def _header(model: Model, unit: Unit, recs: dict, kernels: dict) -> str:
    """``NAME.h``: sizes, the parameter and state structs, the default parameters and the prototypes."""
    N = model.name.upper()
    n = model.name
    rt = f"{n}_real"
    single = len(model.parts) == 1
    stateful = [p for p in model.parts if p.nx]
    h = [f"/* {n}.h: generated by slidingmode.codegen from {_describe(model)}.",
         " * C99; build with -std=c99 -ffp-contract=off (never -ffast-math): the double build then gives the",
         " * simulation's results to the last bit. Reentrant: no globals, no malloc, no recursion. */",
         f"#ifndef {N}_H", f"#define {N}_H", "", "#include <stdint.h>", "",
         f"typedef {unit.real} {rt};", "",
         f"#define {N}_NU {model.nu}  /* inputs: " + ", ".join(f"{p}[{w}]" for p, w in model.inputs) + " */",
         f"#define {N}_NY {model.ny}  /* outputs: " + ", ".join(f"{p}[{len(c)}]" for p, c in model.outputs) + " */",
         f"#define {N}_NX {model.nx}  /* state values */",
         f"#define {N}_SAMPLE_PERIOD {unit.literal(model.sample_period)}  /* [s]: call {n}_step at this period */",
         ""]
    for p in model.parts:
        h += [f"/* parameters of {type(p.block).__name__} '{p.path}' ({p.block.label()}) */",
              "typedef struct {", *_struct_fields(recs[p.cname], rt), f"}} {p.cname}_params;", ""]
    h += ["typedef struct {"]
    h += [f"    {p.cname}_params {cid(_member(p, single))};" for p in model.parts]
    h += [f"    {rt} sample_period;  /* [s] */", f"}} {n}_params;", "", "typedef struct {"]
    h += [f"    {rt} {cid(_member(p, single))}[{p.nx}];  /* {', '.join(p.block.states)} */" for p in stateful]
    if not stateful:
        h.append("    unsigned char unused;  /* the law is stateless */")
    h += [f"}} {n}_state;", ""]
    init = []
    for p in model.parts:
        vals = [f".{cid(f)} = {_init_values(v, unit)}" for (f, _), v in
                zip(p.block.layout, p.block.kernel_arrays(p.block.params))]
        init.append(f".{cid(_member(p, single))} = {{{', '.join(vals)}}}")
    init.append(f".sample_period = {unit.literal(model.sample_period)}")
    h += [f"/* the exported parameter values: {n}_params p = {N}_PARAMS_DEFAULT; */",
          f"#define {N}_PARAMS_DEFAULT {{{', '.join(init)}}}", "",
          "/* the initial state (the exported x0); p is not read */",
          f"void {n}_init({n}_state *s, const {n}_params *p);",
          f"/* one sample: reads in[{N}_NU], writes out[{N}_NY], advances the state */",
          f"void {n}_step({n}_state *s, const {n}_params *p, const {rt} in[], {rt} out[]);", ""]
    if single:
        p = model.parts[0]
        h += [f"/* the block's kernel with the engine's arguments (software in the loop): x[{N}_NX], u[{N}_NU],",
              " * the block's parameters, the sample period tau, y[NY] */"]
        h += [_public_sig(p, rt, role) + ";" for role, _ in kernels[p.cname]]
        h.append("")
    h += [f"#endif /* {N}_H */", ""]
    return "\n".join(h)


def _source(model: Model, unit: Unit, kernels: dict) -> str:
    """``NAME.c``: the translated kernels, ``NAME_init``, ``NAME_step`` and the single block's kernel wrappers."""
    n = model.name
    rt = f"{n}_real"
    single = len(model.parts) == 1
    stateful = [p for p in model.parts if p.nx]
    c = [f"/* {n}.c: generated by slidingmode.codegen; see {n}.h. */", f'#include "{n}.h"', "",
         "#include <math.h>", "", f"typedef {rt} real;", "", unit.code(), ""]
    c += [f"void {n}_init({n}_state *s, const {n}_params *p)", "{", "    (void)p;"]
    for p in stateful:
        for k, v in enumerate(p.x0):
            c.append(f"    s->{cid(_member(p, single))}[{k}] = {unit.literal(float(v))};")
    if not stateful:
        c.append("    s->unused = 0;")
    c += ["}", "", f"void {n}_step({n}_state *s, const {n}_params *p, const real in[], real out[])", "{"]
    c += _step_body(model, kernels) + ["}", ""]
    if single:
        p = model.parts[0]
        for role, kname in kernels[p.cname]:
            args = {"update": "x, u, p, tau, y", "output_kernel": "x, p, y", "update_nofeed": "x, u, p, tau"}[role]
            c += [_public_sig(p, "real", role), "{", f"    {kname}({args});", "}", ""]
    return "\n".join(c)


def _step_body(model: Model, kernels: dict) -> list[str]:
    """The statements of ``NAME_step``: every part's kernels in the engine's order, then the outputs."""
    single = len(model.parts) == 1
    stateful = [p for p in model.parts if p.nx]
    body, late = [], []
    for p in model.parts:
        m = cid(_member(p, single))
        body += [f"    real y_{m}[{p.ny}];"] if p.ny else []
        if p.nu:
            body.append(f"    real u_{m}[{p.nu}];")
    for p in model.parts:
        m = cid(_member(p, single))
        x = f"s->{m}" if p.nx else "(real *)0"
        gather = [f"    u_{m}[{k}] = {_src(src, single, model)};" for k, src in enumerate(p.sources)]
        u = f"u_{m}" if p.nu else "(const real *)0"
        y = f"y_{m}" if p.ny else "(real *)0"
        for role, kname in kernels[p.cname]:
            if role == "output":
                body += gather + [f"    {kname}({u}, &p->{m}, {y});"]
            elif role == "update":
                body += gather + [f"    {kname}({x}, {u}, &p->{m}, p->sample_period, {y});"]
            elif role == "output_kernel":
                body.append(f"    {kname}({x}, &p->{m}, {y});")
            else:  # a block without feedthrough stores its input last, as the engine does
                late += gather + [f"    {kname}({x}, {u}, &p->{m}, p->sample_period);"]
    body += late
    k = 0
    for _, comps in model.outputs:
        for part, idx in comps:
            mp = next(q for q in model.parts if q.cname == part)
            body.append(f"    out[{k}] = y_{cid(_member(mp, single))}[{idx}];")
            k += 1
    if not model.nu:
        body.append("    (void)in;")
    if not stateful:
        body.append("    (void)s;")
    return body


def _member(p: Part, single: bool) -> str:
    """The part's member name in the params and state structs."""
    return p.path.replace(".", "_")


def _public_sig(p: Part, rt: str, role: str) -> str:
    pt = f"const {p.cname}_params *p"
    return {"update": f"void {p.cname}_kernel({rt} x[], const {rt} u[], {pt}, {rt} tau, {rt} y[])",
            "output_kernel": f"void {p.cname}_output_kernel({rt} x[], {pt}, {rt} y[])",
            "update_nofeed": f"void {p.cname}_kernel({rt} x[], const {rt} u[], {pt}, {rt} tau)"}[role]


def _src(src: tuple[str, int], single: bool, model: Model) -> str:
    kind, idx = src
    if kind == "in":
        return f"in[{idx}]"
    mp = next(q for q in model.parts if q.cname == kind)
    return f"y_{cid(_member(mp, single))}[{idx}]"


def _describe(model: Model) -> str:
    if len(model.parts) == 1:
        p = model.parts[0]
        return f"{type(p.block).__name__} '{p.path}' ({p.block.label()}, sample period {model.sample_period:g} s)"
    return (f"subsystem '{model.name}' (" + ", ".join(f"{q.path}: {type(q.block).__name__}" for q in model.parts)
            + f"; sample period {model.sample_period:g} s)")


def report_of(model: Model, unit: Unit, real: str) -> dict[str, Any]:
    """The structural part of ``report.json`` (sizes and operation counts of the written code)."""
    size = 8 if real == "double" else 4
    nparams = sum(int(np.prod(s)) if s else 1 for p in model.parts for _, s in p.block.layout) + 1
    return {"name": model.name, "real": real, "sample_period_s": model.sample_period,
            "blocks": [{"path": p.path, "class": type(p.block).__name__, "label": p.block.label(),
                        "states": list(p.block.states)} for p in model.parts],
            "inputs": dict(model.inputs), "outputs": {k: len(v) for k, v in model.outputs},
            "state_bytes": model.nx * size, "params_bytes": nparams * size,
            "operations_written": dict(sorted(unit.ops.items())),
            "operations_note": "operations as written in the C source (a loop body counts once)"}


def write_files(model: Model, outdir: Path, texts: dict[str, str], real: str,
                golden: tuple[np.ndarray, np.ndarray], tolerance: float | None) -> dict[str, Path]:
    """Write ``texts`` (of :func:`write_sources`), ``NAME_test.c`` (golden vectors) and the ``Makefile``."""
    texts = dict(texts)
    n = model.name
    texts[f"{n}_test.c"] = _test_harness(model, real, *golden, tolerance)
    texts["Makefile"] = _makefile(n)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for fname, text in texts.items():
        path = outdir / fname
        path.write_text(text)
        paths[fname] = path
    return paths


def _hex(v: float, real: str) -> str:
    if not np.isfinite(v):
        raise TranslationError(f"export: a golden value is not finite ({v}); the reference run diverged")
    return float(v).hex() + ("f" if real == "float" else "")


def _test_harness(model: Model, real: str, U: np.ndarray, Y: np.ndarray, tolerance: float | None) -> str:
    n, N = model.name, model.name.upper()
    steps = U.shape[0]
    if real == "float":
        Uf = U.astype(np.float32).astype(float)
        tables = [f"static const {n}_real U[{steps}][{max(model.nu, 1)}] = {{"]
        tables += ["    {" + ", ".join(_hex(v, real) for v in row) + "}," for row in (Uf if model.nu else
                                                                                      np.zeros((steps, 1)))]
    else:
        tables = [f"static const {n}_real U[{steps}][{max(model.nu, 1)}] = {{"]
        tables += ["    {" + ", ".join(_hex(v, real) for v in row) + "}," for row in (U if model.nu else
                                                                                     np.zeros((steps, 1)))]
    tables += ["};", f"static const double Y[{steps}][{model.ny}] = {{"]
    tables += ["    {" + ", ".join(float(v).hex() for v in row) + "}," for row in Y]
    tables.append("};")
    if real == "double":
        check = ["            if (out[j] != Y[k][j]) {",
                 '                printf("step %d, output %d: %a, expected %a\\n", k, j, out[j], Y[k][j]);',
                 "                return 1;", "            }"]
        verdict = f'    printf("{n}: %d steps bit-exact\\n", {steps});'
    else:
        check = ["            double e = fabs((double)out[j] - Y[k][j]) / (1.0 + fabs(Y[k][j]));",
                 "            if (e > worst) {", "                worst = e;", "            }"]
        verdict = (f'    printf("{n} (float): worst error |out - y|/(1 + |y|) = %.3g over %d steps\\n", worst, '
                   f'{steps});\n    if (worst > {float(tolerance or 0.0)!r}) {{\n'
                   f'        printf("above the bound {float(tolerance or 0.0):.3g} measured at export\\n");\n'
                   "        return 1;\n    }")
    return "\n".join([
        f"/* {n}_test.c: golden vectors recorded from the simulation ({steps} steps); generated by",
        " * slidingmode.codegen. Build and run: make test */",
        f'#include "{n}.h"', "", "#include <math.h>", "#include <stdio.h>", "", *tables, "",
        "int main(void)", "{", f"    {n}_state s;", f"    {n}_params p = {N}_PARAMS_DEFAULT;",
        f"    {n}_real out[{max(model.ny, 1)}];", "    double worst = 0.0;", "    int k, j;",
        f"    {n}_init(&s, &p);", f"    for (k = 0; k < {steps}; k++) {{",
        f"        {n}_step(&s, &p, U[k], out);", f"        for (j = 0; j < {model.ny}; j++) {{", *check,
        "        }", "    }", "    (void)worst;", verdict, "    return 0;", "}", ""])


def _makefile(n: str) -> str:
    flags = " ".join(MANDATORY_FLAGS)
    warn = " ".join(WARNING_FLAGS)
    return f"""# Makefile generated by slidingmode.codegen for {n}.
# The flags in MANDATORY are required: without -ffp-contract=off a compiler may fuse a*b + c into one
# rounding (FMA, e.g. with -march=native) and the results differ from the simulation. Never build with
# -ffast-math or -Ofast: they reorder the arithmetic and assume no NaN/inf, which breaks the sign and
# zero tests the sliding-mode laws are made of.
CC ?= cc
MANDATORY = {flags}
CFLAGS ?= {" ".join(OPT_FLAGS)} {warn}
override CFLAGS += $(MANDATORY)

all: {n}_test

{n}.o: {n}.c {n}.h
\t@case "$(CFLAGS)" in *fast-math*|*Ofast*) echo "error: -ffast-math/-Ofast break the exported laws"; exit 1;; esac
\t$(CC) $(CFLAGS) -c -o $@ {n}.c

{n}_test: {n}_test.c {n}.o
\t$(CC) $(CFLAGS) -o $@ {n}_test.c {n}.o -lm

test: {n}_test
\t./{n}_test

clean:
\trm -f {n}.o {n}_test

.PHONY: all test clean
"""


def dumps(report: dict) -> str:
    return json.dumps(report, indent=2, sort_keys=False) + "\n"
