"""C99 code for the rig: every discrete controller, differentiator and observer, bit-exact on the host.

:func:`export` translates the Python source of a block's kernels (the same source the engine's Numba
loop runs) into C99 (:mod:`slidingmode._c99` documents the subset and the semantics kept),
and writes ``NAME.h``, ``NAME.c``, a golden-vector test ``NAME_test.c``, a ``Makefile`` with the
mandatory flags and ``report.json``. With a C compiler on the machine it also builds the code, runs
it against the simulation and records the result ("bit-exact on host" for ``double``, the measured
error for ``float``). :class:`SILBlock` puts the exported C kernel back into a simulation (software in
the loop).

Examples
--------
>>> import tempfile
>>> from slidingmode.blocks import SuperTwistingController, SuperTwistingControllerParams
>>> st = SuperTwistingController("st", SuperTwistingControllerParams.standard(1.0), sample_period=1e-3,
...                              discretization="implicit")
>>> out = export(st, tempfile.mkdtemp(), steps=2000)
>>> sorted(out.files)
['Makefile', 'report.json', 'st.c', 'st.h', 'st_test.c']
>>> out.report["verification"]["result"]
'bit-exact on host'
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._c99 import MATH, TranslationError
from slidingmode.codegen._export import (
    MANDATORY_FLAGS,
    WARNING_FLAGS,
    Model,
    dumps,
    model_of,
    report_of,
    write_files,
    write_sources,
)
from slidingmode.codegen._host import HostBuild, SILBlock, compiler, golden_inputs, measure, one_step_errors, reference

__all__ = ["export", "Export", "Model", "HostBuild", "SILBlock", "TranslationError", "model_of", "write_sources",
           "golden_inputs", "reference", "compiler", "MATH", "MANDATORY_FLAGS", "WARNING_FLAGS"]


@dataclass(frozen=True)
class Export:
    """What :func:`export` wrote: the files by name and the report (also in ``report.json``)."""

    name: str
    files: dict[str, Path]
    report: dict[str, Any]


def _ulps(a: np.ndarray, b: np.ndarray) -> int:
    """The largest distance in units in the last place between float64 arrays (0: identical bits)."""
    ia = a.view(np.int64).astype(object)
    ib = b.view(np.int64).astype(object)
    fix = [(x if x >= 0 else -(2**63) - x) for x in np.ravel(ia)], [(x if x >= 0 else -(2**63) - x)
                                                                    for x in np.ravel(ib)]
    return int(max((abs(x - y) for x, y in zip(*fix)), default=0))


def export(item: Any, outdir: str | Path, *, real: str = "double", name: str | None = None,
           steps: int = 2000, check: bool | None = None, x0: dict[str, float] | None = None) -> Export:
    """Write C99 code for a discrete block or a subsystem of discrete and static blocks.

    Parameters
    ----------
    item : DiscreteBlock or Subsystem
        What to export: a controller, differentiator or observer, or a subsystem (a differentiator
        feeding a controller, a reference and a saturation) that becomes one step function.
    outdir : path
        Folder for ``NAME.h``, ``NAME.c``, ``NAME_test.c``, ``Makefile`` and ``report.json``.
    real : {"double", "float"}
        The C type of every real. ``double`` is bit-exact with the simulation; ``float`` is for
        single-precision FPUs (``sqrtf``, ``fabsf``, ``powf``, ``f`` literals) and its error is measured.
    name : str, optional
        C prefix (default: the block's or subsystem's name).
    steps : int
        Golden-vector steps in ``NAME_test.c`` (>= 1).
    check : bool, optional
        Build the code with the system C compiler, run it on the golden inputs against the simulation's
        kernels and record the result in the report. Default: when a compiler is found.
    x0 : dict, optional
        Initial states by ``"<block>.x.<state>"``, or whole states by ``"<block>"`` (paths relative to a
        subsystem; for a single block ``"x.<state>"``). Default: the blocks' own.

    Returns
    -------
    Export
    """
    if real not in ("double", "float"):
        raise ValueError(f"export: real={real!r} must be 'double' or 'float'")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"export: steps={steps!r} must be an integer >= 1")
    model = model_of(item, name, x0=x0)
    U = golden_inputs(model.nu, int(steps))
    Y, X = reference(model, U)
    texts, unit = write_sources(model, real)
    report = report_of(model, unit, real)
    have_cc = compiler() is not None
    if check and not have_cc:
        raise RuntimeError("export(check=True): no C compiler found (set CC or install gcc)")
    tolerance = None
    if check is None:
        check = have_cc
    if check:
        host = HostBuild(model, real)
        Yc, _ = host.run(U)
        if real == "double":
            same = np.array_equal(Yc.view(np.int64), Y.view(np.int64))
            result = "bit-exact on host" if same else f"differs on host: {_ulps(Yc, Y)} ulp at most"
            report["verification"] = {"result": result, "steps": int(steps), "compiler": host.compiler,
                                      "flags": list(MANDATORY_FLAGS)}
        else:
            err = float(np.max(np.abs(Yc - Y) / (1.0 + np.abs(Y)), initial=0.0))
            tolerance = 2.0 * err + 1e-30
            report["verification"] = {"result": f"float: free run, worst |out - y|/(1 + |y|) = {err:.3g}",
                                      "free_run_error": err, "steps": int(steps)}
            if len(model.parts) == 1 and model.parts[0].block.feedthrough:
                one = one_step_errors(host, U, Y, X)
                report["verification"]["one_step"] = one
                report["verification"]["result"] += (f"; one step from the double state: {one['scaled']:.3g} of "
                                                      "the signal's range")
        report["size"] = measure(model, real)
    else:
        report["verification"] = {"result": "not checked (no C compiler)"}
    out = Path(outdir)
    files = write_files(model, out, texts, real, (U, Y), tolerance)
    (out / "report.json").write_text(dumps(report))
    files["report.json"] = out / "report.json"
    return Export(model.name, files, report)
