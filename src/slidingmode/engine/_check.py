"""``check_block``: the conformance harness every library block passes, for a user's block.

Numba compiles kernels without bounds checks, so a kernel that writes past
the end of ``dx`` or ``y`` runs silently in the fused loop. The NumPy
reference backend runs the same kernels as Python on array views, where such
a write raises; :func:`check_block` runs a block through both and compares.
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode.blocks._base import Block, BlockKind, StaticBlock
from slidingmode.blocks._contract import SIGNATURES, check_kernels, diagnose, kernel_roles, python_of
from slidingmode.diagram import Diagram
from slidingmode.engine._grid import Grid, SimConfig
from slidingmode.engine._simulate import simulate

__all__ = ["check_block"]


def _harness_output(t, u, p, y):
    for j in range(y.shape[0]):
        y[j] = 0.3 * math.sin((j + 1) * 7.0 * t + 0.2) + 0.05 * (j + 1)


class _Harness(StaticBlock):
    """Smooth test signal of any width (the inputs of the block under test)."""

    time_dependent = True
    output = staticmethod(_harness_output)

    def __init__(self, name: str, width: int) -> None:
        self.inputs, self.outputs = {}, {"y": width}
        super().__init__(name)


def check_block(block: Block, *, duration: float = 0.02, dt: float = 1e-4, seed: int = 3) -> None:
    """Check a block against the kernel contract; raise naming the block and what is wrong, else return None.

    The checks: the kernels follow the contract (callable, static, the
    contract's arguments, nothing returned); called twice on the same
    arguments they give the same results and leave their inputs and
    parameters untouched; they compile in the fused loop (a kernel that does
    not is named, with its line); the block
    runs for ``duration`` seconds on smooth inputs under the NumPy reference
    backend (which raises on a write past the end of an array) and under the
    compiled loop, with finite values that agree to round-off; and a run of a
    batch of two (another seed beside it) gives exactly the run alone.

    Parameters
    ----------
    block : Block
        The block under test (its own parameters and initial state).
    duration, dt : float
        Length and step [s] of the harness run (a discrete block's sample
        period must be a multiple of ``dt``).
    seed : int
        Seed of the run (noise blocks).

    Raises
    ------
    KernelError
        A kernel breaks the contract or does not compile.
    AssertionError
        A kernel writes outside its arrays, is not deterministic, changes its
        inputs, produces non-finite values, the two backends disagree, or a
        run depends on the other runs of its batch.

    Examples
    --------
    >>> from slidingmode import check_block
    >>> from slidingmode.blocks import Gain, GainParams
    >>> check_block(Gain("k", GainParams(k=2.0)))
    """
    if not isinstance(block, Block):
        raise TypeError(f"check_block: expected a Block, got {type(block).__name__}")
    who = f"check_block: {type(block).__name__} '{block.name}'"
    check_kernels(block)
    _check_calls(block, who)  # as Python first (a write past an array's end raises there), then compiled in the loop
    blocks, connect = [block], {}
    for port, w in block.inputs.items():
        blocks.append(_Harness(f"src_{port}", w))
        connect[f"{block.name}.{port}"] = f"src_{port}.y"
    loop = Diagram(blocks, connect=connect)
    grid = Grid(dt=dt, T=duration)
    try:
        ref = simulate(loop, grid=grid, seed=seed, backend="numpy")
    except IndexError as err:
        raise AssertionError(f"{who}: a kernel indexes outside its arrays ({err}); kernels may write only "
                             f"y[0:{sum(block.outputs.values())}] (the outputs' total width) and "
                             f"dx/x[0:{len(block.states)}] (the states)") from None
    serial = SimConfig(threads=1)  # the batch runs the same compiled loop as the single run: nothing more to compile
    one = simulate(loop, grid=grid, seed=seed, config=serial)
    batch = simulate(loop, grid=grid, seed=[seed + 1, seed], config=serial)
    if not ref.ok:
        raise AssertionError(f"{who}: {ref.messages} on smooth inputs")
    for key in ref.signals:
        if not np.all(np.isfinite(ref[key])):
            raise AssertionError(f"{who}: signal {key!r} takes non-finite values on smooth inputs")
        if not np.allclose(ref[key], one[key], rtol=1e-9, atol=1e-11, equal_nan=True):
            err = float(np.nanmax(np.abs(ref[key] - one[key])))
            raise AssertionError(f"{who}: signal {key!r} differs between the compiled loop and the NumPy reference "
                                 f"by {err:.3g} (a write past the end of an array, or state kept outside x?)")
        if not np.array_equal(batch[key][1], one[key], equal_nan=True):
            raise AssertionError(f"{who}: signal {key!r} of a run inside a batch differs from the same run alone "
                                 "(state or randomness kept outside x and the run's seed?)")


def _check_calls(block: Block, who: str) -> None:
    """Each kernel twice on the same arguments, as Python: same results, inputs and parameters untouched, finite.

    The compiled kernels are compared with these at the level of the loop (the NumPy reference against the
    compiled run); compiling each kernel on its own as well would double the compile time of a check.
    """
    rng = np.random.default_rng(1)
    x = np.array(block.initial_state(block.params), dtype=float).reshape(len(block.states))
    if block.uses_seed:
        x = np.asarray(block.seeded_state(1), dtype=float)
    u = 0.1 + 0.3 * rng.standard_normal(sum(block.inputs.values()))
    p = block.kernel_params()
    y = np.zeros(sum(block.outputs.values()))
    tau = float(getattr(block, "sample_period", 0.0))
    calls = {"output": ((0.1, x, u, p, y), (4,)) if block.kind == BlockKind.CONTINUOUS else ((0.1, u, p, y), (3,)),
             "deriv": ((0.1, x, u, p, np.zeros(x.size)), (4,)), "update": ((x, u, p, tau, y), (0, 4)),
             "output_kernel": ((x, p, y), (2,)), "update_nofeed": ((x, u, p, tau), (0,))}
    for attr, role, kernel in kernel_roles(block):
        args, outs = calls[role]
        a1, a2 = [_copy(a) for a in args], [_copy(a) for a in args]
        try:
            python_of(kernel)(*a1)
            python_of(kernel)(*a2)
        except IndexError as err:
            raise AssertionError(f"{who}: kernel {attr} indexes outside its arrays ({err})") from None
        except Exception as err:  # e.g. an undefined name, or a function it calls that does not compile
            found = diagnose([block])
            if found is not None:
                raise found from None
            raise AssertionError(f"{who}: kernel {attr} raises {type(err).__name__} ({err}) on ordinary arguments; "
                                 "kernels must not raise") from err
        for j, (v1, v2, v0) in enumerate(zip(a1, a2, args)):
            f1, f2, f0 = _flat(v1), _flat(v2), _flat(v0)
            if f0 is None:
                continue
            if not np.allclose(f1, f2, rtol=1e-12, atol=0.0, equal_nan=True):
                raise AssertionError(f"{who}: kernel {attr} gives different results on the same arguments "
                                     "(state kept outside x?)")
            if j not in outs and not np.array_equal(f1, f0):
                names = SIGNATURES[(str(block.kind), role)][1].strip("()").split(", ")
                raise AssertionError(f"{who}: kernel {attr} changes its argument {names[j]!r}; it may write only "
                                     f"{[names[k] for k in outs]}")
            if not np.all(np.isfinite(f1)):
                raise AssertionError(f"{who}: kernel {attr} produces non-finite values on ordinary arguments")


def _copy(a):
    if isinstance(a, np.ndarray):
        return np.copy(a)
    if isinstance(a, tuple):
        return type(a)(*[_copy(v) for v in a])
    return a


def _flat(a):
    if isinstance(a, np.ndarray):
        return a
    if isinstance(a, tuple):
        return np.concatenate([np.ravel(v) for v in a]) if a else np.zeros(0)
    return None

