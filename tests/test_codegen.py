"""C99 export (slidingmode.codegen): the C code of every shipped discrete block is bit-exact with the engine.

Tiers (issue 23): every block compiles in double and float under -Wall -Wextra -Wconversion
-Wdouble-promotion -pedantic -Werror; the double build equals the Numba kernels bit for bit over 20k
steps of zeros, sign changes and decades of amplitude; subsystems become one step function in the
engine's order; the exported kernel inside the engine's compiled loop (software in the loop) gives the
same trajectory to the last bit; the translator keeps Numba's semantics and refuses what it cannot keep.
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from slidingmode import Diagram, Grid, simulate
from slidingmode import blocks as B
from slidingmode.blocks import Constant, ConstantParams, DiscreteBlock, GainParams, Sum, output_feedback
from slidingmode.codegen import SILBlock, TranslationError, export, golden_inputs, model_of, reference
from slidingmode.codegen._host import HostBuild, one_step_errors
from slidingmode.plants import SMIB3, IntegratorChain, smib3_equilibrium
from slidingmode.subsystem import Subsystem

pytestmark = pytest.mark.skipif(__import__("shutil").which("cc") is None, reason="needs the system C compiler")

STEPS = 20_000


def _variants(cls) -> list:
    ex = cls.example()
    out = []
    for law, disc in ex.variants:
        kw = {k: v for k, v in (("law", law), ("discretization", disc)) if v is not None}
        out.append(type(ex)(ex.name, ex.params, sample_period=ex.sample_period, **kw) if kw else ex)
    return out


def shipped_blocks() -> list:
    """Every shipped discrete block, in every discretization (differentiators of orders 1-5, both forms)."""
    out = [B.Levant("red", n, sample_period=1e-3, discretization=d, form=f)
           for n in range(1, 6) for f in ("recursive", "nonrecursive") for d in ("taylor", "euler", "implicit")]
    out += [B.SuperTwistingDifferentiator("std", sample_period=1e-3, discretization=d) for d in ("euler", "implicit")]
    out += [B.QuasiContinuous("qc", r, sample_period=1e-3) for r in range(1, 6)]
    for cls in (B.SuperTwistingController, B.Twisting, B.NestedTwoSliding, B.FirstOrderSMC, B.SuperTwistingObserver,
                B.StepByStepObserver, B.PID, B.MasterImpedance, B.SlaveImpedanceSMC, B.SlavePD, B.Delay):
        out += _variants(cls)
    return out


BLOCKS = shipped_blocks()


def _id(b) -> str:
    extra = getattr(b, "order", getattr(b, "r", ""))
    form = getattr(b, "form", "")
    return "-".join(str(v) for v in (type(b).__name__, extra, form, b.law, b.discretization) if v not in ("", None))


@pytest.mark.parametrize("block", BLOCKS, ids=[_id(b) for b in BLOCKS])
def test_double_build_is_bit_exact_and_float_build_compiles(block):
    model = model_of(block)
    U = golden_inputs(model.nu, STEPS)
    Y, X = reference(model, U)
    host = HostBuild(model, "double")  # -Werror under the full warning set
    Yc, Xc = host.run(U)
    assert np.array_equal(Yc.view(np.int64), Y.view(np.int64)), "outputs differ from the Numba kernels"
    assert np.array_equal(Xc.view(np.int64), X[-1].view(np.int64)), "final state differs"
    assert np.count_nonzero(U == 0.0) > STEPS // 100 and np.ptp(np.log10(np.abs(U[U != 0]))) > 8
    HostBuild(model, "float")  # sqrtf/fabsf/powf and f literals: no double promotion anywhere (-Werror)


def test_float_one_step_error_of_the_implicit_sta_is_rounding_level():
    """The implicit STA's w = (e+ - sigma)/tau is computed without the cancellation (the rewritten form)."""
    st = B.SuperTwistingController("st", B.SuperTwistingControllerParams.standard(1.0), sample_period=1e-3,
                                   discretization="implicit")
    model = model_of(st)
    U = golden_inputs(1, STEPS)
    Y, X = reference(model, U)
    err = one_step_errors(HostBuild(model, "float"), U, Y, X)["scaled"]
    assert err < 20 * np.finfo(np.float32).eps  # the subtraction form gave ~2e-3 on these inputs


def _channel(kind):
    from slidingmode.scenarios._tras import tras_channel

    return tras_channel("pitch", kind, Ts=1e-3, alpha=18.02)


SUBSYSTEMS = [output_feedback("exc", 3, alpha=20.0, L=50.0, sample_period=1e-3, direction=-1.0, u_ff=1.2),
              output_feedback("of2", 2, alpha=5.0, L=10.0, sample_period=1e-3, discretization="implicit")]


@pytest.mark.parametrize("item", SUBSYSTEMS + ["qc2", "nested", "qc3", "pid"],
                         ids=["smib-exc", "of2-implicit", "tras-qc2", "tras-nested", "tras-qc3", "tras-pid"])
def test_subsystem_is_one_bit_exact_step_function(item, tmp_path):
    sub = _channel(item) if isinstance(item, str) else item
    out = export(sub, tmp_path, steps=STEPS)
    assert out.report["verification"]["result"] == "bit-exact on host"
    if isinstance(item, str):  # the channel's reference source became an input of the step
        assert "ref" in out.report["inputs"]


def test_generated_harness_and_makefile(tmp_path):
    exc = output_feedback("exc", 3, alpha=20.0, L=50.0, sample_period=1e-3, direction=-1.0, u_ff=1.2)
    out = export(exc, tmp_path / "d", steps=500)
    run = subprocess.run(["make", "-C", str(tmp_path / "d"), "test"], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "500 steps bit-exact" in run.stdout
    fast = subprocess.run(["make", "-C", str(tmp_path / "d"), "clean", "all", "CFLAGS=-O2 -ffast-math"],
                          capture_output=True, text=True)
    assert fast.returncode != 0 and "fast-math" in fast.stdout + fast.stderr
    h = out.files["exc.h"].read_text()
    assert "void exc_step(exc_state *s, const exc_params *p, const exc_real in[], exc_real out[]);" in h
    c = out.files["exc.c"].read_text()
    assert "malloc" not in c and "static real" not in c.split("void exc_init")[1]
    fl = export(exc, tmp_path / "f", real="float", steps=500)
    text = fl.files["exc.c"].read_text()
    assert "double" not in text.replace("(double)", "") and "sqrtf" in text or "powf" in text
    run = subprocess.run(["make", "-C", str(tmp_path / "f"), "test"], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


@pytest.mark.filterwarnings("error::numba.NumbaWarning")  # compiled in memory: Numba is never asked to cache it
def test_software_in_the_loop_gives_the_engines_trajectory_bit_for_bit():
    """The SMIB HOSM loop with the exported C differentiator and controller in the compiled loop."""
    plant = SMIB3("plant")
    x_eq, efd = smib3_equilibrium(plant.params, delta=0.744)
    exc = output_feedback("exc", 3, alpha=20.0, L=200.0, sample_period=1e-3, direction=-1.0, u_ff=efd)
    sil = Subsystem("exc", [SILBlock(exc.block("diff")), SILBlock(exc.block("ctrl"))],
                    connect={"ctrl.sigma": "diff.z"}, inputs={"sigma": "diff.f"}, outputs={"u": "ctrl.u"})
    x0 = {"plant": x_eq + [0.2, 0, 0], **exc.x0(0.2)}
    runs = []
    for e in (exc, sil):
        loop = Diagram([plant, Constant("ref", ConstantParams(value=[0.744])), Sum("sigma", signs="+-"), e],
                       connect={"sigma.u0": "plant.delta", "sigma.u1": "ref.y", "exc.sigma": "sigma.y",
                                "plant.Efd": "exc.u"})
        runs.append(simulate(loop, x0, grid=Grid(dt=1e-4, T=2.0)))
    a, b = runs
    assert a.status == b.status == "ok"
    for name in ("plant.delta", "plant.omega", "exc.u", "exc.diff.z"):
        assert np.array_equal(np.asarray(a[name]).view(np.int64), np.asarray(b[name]).view(np.int64)), name


# --------------------------------------------------------------------------- semantics kept from Numba
def _semantics(x, u, p, tau, y):
    a = u[0]
    n = int(abs(u[1])) % 7 - 3  # -3..3
    y[0] = a ** n if a != 0.0 else 0.0  # float ** int: repeated squaring, 1/r when negative
    y[1] = a ** 3 + a ** 0.5 if a > 0.0 else -a ** 2
    k = int(u[1] * 10.0)
    y[2] = k // 3 + (k % 3) * 0.25 + (-k) // 4 + (-k) % 5  # Python floor semantics on integers
    acc = 0.0
    for j in range(5):
        if j == 3:
            break
        acc += math.sqrt(abs(a) * j) * p.k  # libm transcendentals: see the closing note
    for s in (-1.0, 0.5):
        acc += min(s, a) - max(a, s)
    i = 0
    while acc > 1.0 and i < 10:
        acc = acc / 2.0
        i += 1
    y[3] = acc + i + j  # j keeps its last value after the loop, as in Python
    y[4] = (a if a > 0 else -a) / 3 + 7 / 2 + (1 if a < 0.5 < u[1] else 0)
    x[0] = x[0] + tau * y[4]


class _Semantics(DiscreteBlock):
    """Test block exercising the subset: powers, integer division, loops, min/max, chained comparisons."""

    Params = GainParams
    kernels = {None: _semantics}
    states = ("s",)

    def __init__(self, name="sem"):
        self.inputs, self.outputs = {"u": 2}, {"y": 5}
        super().__init__(name, sample_period=1e-2)


def test_translated_arithmetic_matches_numba_bit_for_bit():
    from numba import njit

    blk = _Semantics()
    jitted = njit(error_model="numpy")(_semantics)
    model = model_of(blk)
    U = golden_inputs(2, 4000, seed=3)
    U[:, 1] = np.round(U[:, 1] * 100) / 37.0  # varied integer parts, both signs
    x, y = np.zeros(1), np.zeros(5)
    p = blk.kernel_params()
    Y = np.empty((U.shape[0], 5))
    for k in range(U.shape[0]):
        jitted(x, U[k], p, 1e-2, y)
        Y[k] = y
    Yc, Xc = HostBuild(model, "double").run(U)
    assert np.array_equal(Yc.view(np.int64), Y.view(np.int64))
    assert np.array_equal(Xc.view(np.int64), x.view(np.int64))


def _raises(x, u, p, tau, y):
    if u[0] > 1.0:
        raise ValueError("no")
    y[0] = u[0]


def _numpy_call(x, u, p, tau, y):
    y[0] = np.sin(u[0])


@pytest.mark.parametrize("kernel, what", [(_raises, "Raise statements"), (_numpy_call, "calls into numpy")])
def test_outside_the_subset_is_refused_with_the_function_and_line(kernel, what):
    class Bad(DiscreteBlock):
        Params = GainParams
        kernels = {None: kernel}

        def __init__(self):
            self.inputs, self.outputs = {"u": 1}, {"y": 1}
            super().__init__("bad", sample_period=1e-3)

    with pytest.raises(TranslationError, match=rf"{kernel.__name__}.*line \d+ of .*test_codegen.py.*{what}"):
        model_of(Bad()) and HostBuild(model_of(Bad()))


def test_export_refuses_what_cannot_run_on_a_rig(tmp_path):
    with pytest.raises(TypeError, match="continuous block"):
        export(IntegratorChain("m", 2), tmp_path)
    mixed = Subsystem("mix", [B.Levant("d", 1, sample_period=1e-3), B.QuasiContinuous("c", 2, sample_period=2e-3)],
                      connect={"c.sigma": "d.z"}, inputs={"f": "d.f"}, outputs={"u": "c.u"})
    with pytest.raises(ValueError, match="different periods"):
        export(mixed, tmp_path)
    with pytest.raises(ValueError, match="real='long double'"):
        export(B.PID.example(), tmp_path, real="long double")
    with pytest.raises(ValueError, match="x0 names"):
        export(B.PID.example(), tmp_path, x0={"x.nope": 1.0})
