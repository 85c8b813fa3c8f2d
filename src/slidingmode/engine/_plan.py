"""The structural layout of a diagram: where each block's state, parameters and signals live.

A :class:`Plan` is what both backends execute. It depends only on the
diagram's structure (block kinds, sizes, wiring, kernels, integrator), never
on parameter values, initial states, seeds or the grid, so one compiled loop
serves every run of the same structure.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from numba import njit
from numba.extending import is_jitted

from slidingmode.blocks._base import Block, BlockKind
from slidingmode.blocks._contract import check_kernels
from slidingmode.diagram import Diagram
from slidingmode.engine._integrators import TABLEAUX, Tableau
from slidingmode.engine._memo import PlanMemo

__all__ = ["Slot", "Plan", "make_plan"]


@dataclasses.dataclass(frozen=True)
class Slot:
    """One block's place in the flat engine arrays (half-open index ranges)."""

    index: int
    name: str
    kind: BlockKind
    feedthrough: bool
    x: tuple[int, int]        # into xc (continuous) or xd (discrete)
    p: tuple[int, int]        # into the packed parameter vector
    y: tuple[int, int]        # into the signal vector
    u: tuple[int, ...]        # signal indices gathered into the block's input vector
    live: bool                # re-evaluated in Runge-Kutta stages (feeds a plant input, varies in a step)
    kernels: tuple[Callable, ...]  # (output, deriv) | (update,) | (output, update) | (output,)
    when: tuple[int, ...] | None = None  # evaluation pass: every step (None), else only at recording
    #                                      steps and the sample instants of these discrete readers
    fields: tuple[tuple[str, int, tuple[int, ...]], ...] = ()  # kernel values: (name, offset into p, shape)
    ktype: type | None = None  # the named tuple the kernels receive as ``p``
    watched: bool = True      # states recorded and checked for divergence (Block.record_states)

    def kernel_args(self, p) -> list:
        """The values of :attr:`ktype` read from the packed vector ``p`` (floats and array views)."""
        out = []
        for _, at, shape in self.fields:
            size = 1
            for d in shape:
                size *= d
            out.append(float(p[at]) if not shape else p[at:at + size].reshape(shape))
        return out


@dataclasses.dataclass(frozen=True)
class Plan:
    slots: tuple[Slot, ...]
    nxc: int
    nxd: int
    nsig: int
    npar: int
    tableau: Tableau
    blocks: tuple[Block, ...]
    event_slots: tuple[int, ...] = ()  # slots whose parameters an event switches
    memo: PlanMemo = dataclasses.field(default_factory=PlanMemo, compare=False, repr=False)  # engine caches

    def structure_key(self) -> tuple:
        """Hashable key of everything the compiled loop depends on."""
        return (self.tableau.name, self.nxc, self.nxd, self.nsig, self.npar, self.event_slots,
                tuple((s.kind, s.feedthrough, s.x, s.p, s.y, s.u, s.live, s.when, s.fields, id(s.ktype), s.watched,
                       tuple(id(k) for k in s.kernels)) for s in self.slots))


_JITTED: dict[Callable, Callable] = {}


def _jit(fn: Callable) -> Callable:
    """A user kernel written in plain Python is compiled here (once per function)."""
    if is_jitted(fn):
        return fn
    if fn not in _JITTED:
        _JITTED[fn] = njit(error_model="numpy")(fn)
    return _JITTED[fn]


def _kind(block: Block) -> BlockKind:
    """The block's kind as the enum (a user block may spell it as a string), or the error naming it."""
    try:
        return BlockKind(block.kind)
    except ValueError:
        raise ValueError(f"block '{block.name}' ({type(block).__name__}): kind={block.kind!r}; expected one of "
                         f"{sorted(k.value for k in BlockKind)} (derive from ContinuousBlock, DiscreteBlock or "
                         "StaticBlock)") from None


def _kernels(block: Block) -> tuple[Callable, ...]:
    if block.kind == BlockKind.CONTINUOUS:
        ks = (block.output, block.deriv)
    elif block.kind == BlockKind.STATIC:
        ks = (block.output,)
    elif block.feedthrough:
        ks = (block.update,)
    else:
        ks = (block.output_kernel, block.update)
    check_kernels(block)  # kernels set after construction are checked here (KernelError names block and kernel)
    return tuple(_jit(k) for k in ks)


def _stage_blocks(diagram: Diagram, blocks: list[Block]) -> dict[str, bool]:
    """Blocks the Runge–Kutta stages must re-evaluate.

    A block's output changes inside a step if it is a plant's, or a static
    block's fed (transitively) by a plant or by time; discrete outputs are held.
    Of those, only the ones that reach a plant input through static blocks
    (or a feedthrough plant) matter to the derivatives; the rest are refreshed
    by the next step's evaluation pass before anything reads them.
    """
    varies: dict[str, bool] = {}
    for b in blocks:  # evaluation order: sources before consumers
        if b.kind == BlockKind.CONTINUOUS:
            varies[b.name] = True
        elif b.kind == BlockKind.STATIC:
            varies[b.name] = b.time_dependent or any(
                varies[diagram.connections[(b.name, port)].block] for port in b.inputs)
        else:
            varies[b.name] = False
    needed: set[str] = set()

    def feed(name: str) -> None:
        for port in diagram.blocks[name].inputs:
            src = diagram.blocks[diagram.connections[(name, port)].block]
            if varies[src.name] and src.name not in needed:
                needed.add(src.name)
                if src.kind == BlockKind.STATIC or src.feedthrough:
                    feed(src.name)

    for b in blocks:
        if b.kind == BlockKind.CONTINUOUS:
            feed(b.name)
    return {b.name: b.name in needed for b in blocks}


def _readers(diagram: Diagram, blocks: list[Block], index: dict[str, int]) -> dict[str, tuple[int, ...] | None]:
    """When the evaluation pass must refresh each plant or static output.

    ``None``: every step (a plant reads it, directly or through static blocks,
    for its derivative). Otherwise the discrete blocks whose sample instants
    read it (directly or through static blocks); between those instants nobody
    reads it, so it is refreshed only then and at the recording steps.
    """
    consumers: dict[str, list[str]] = {b.name: [] for b in blocks}
    for (dest, _), src in diagram.connections.items():
        consumers[src.block].append(dest)
    when: dict[str, tuple[int, ...] | None] = {}
    for b in reversed(blocks):  # consumers of a static block come after it in evaluation order
        if b.kind == BlockKind.DISCRETE:
            continue
        need: set[int] = set()
        for c in consumers[b.name]:
            kind = diagram.blocks[c].kind
            if kind == BlockKind.CONTINUOUS or (kind == BlockKind.STATIC and when[c] is None):
                need = None
                break
            need |= {index[c]} if kind == BlockKind.DISCRETE else set(when[c])
        when[b.name] = None if need is None else tuple(sorted(need))
    return when


def make_plan(diagram: Diagram, integrator: str) -> Plan:
    """Lay out ``diagram`` in the engine's flat arrays, in evaluation order."""
    if not diagram.checked:
        raise ValueError("simulate: the diagram was built with check=False and cannot be simulated")
    blocks = [diagram.blocks[n] for n in diagram.order]
    kinds = [_kind(b) for b in blocks]
    # signal offsets, in evaluation order
    sig_at: dict[str, int] = {}
    nsig = 0
    for b in blocks:
        for port, w in b.outputs.items():
            sig_at[f"{b.name}.{port}"] = nsig
            nsig += w
    live = _stage_blocks(diagram, blocks)
    when = _readers(diagram, blocks, {b.name: i for i, b in enumerate(blocks)})
    slots = []
    nxc = nxd = npar = 0
    for i, b in enumerate(blocks):
        nx = len(b.states)
        if kinds[i] == BlockKind.CONTINUOUS:
            xr = (nxc, nxc + nx)
            nxc += nx
        else:
            xr = (nxd, nxd + nx)
            nxd += nx
        npk = b.packed_size()
        fields, at = [], npar
        for fname, shape in b.layout:
            fields.append((fname, at, tuple(shape)))
            at += int(math.prod(shape))
        u: list[int] = []
        for port in b.inputs:
            ref = diagram.connections[(b.name, port)]
            base = sig_at[f"{ref.block}.{ref.port}"]
            u.extend(range(base + ref.start, base + ref.stop))
        yw = sum(b.outputs.values())
        y0 = sig_at[f"{b.name}.{next(iter(b.outputs))}"] if b.outputs else nsig
        slots.append(Slot(i, b.name, kinds[i], b.feedthrough, xr, (npar, npar + npk), (y0, y0 + yw),
                          tuple(u), live[b.name], _kernels(b), when.get(b.name), tuple(fields), b.kernel_type,
                          kinds[i] == BlockKind.CONTINUOUS or b.record_states))
        npar += npk
    switched = {key.rsplit(".", 1)[0] for ev in diagram.events for key in ev.set}
    event_slots = tuple(s.index for s in slots if s.name in switched)
    return Plan(tuple(slots), nxc, nxd, nsig, npar, TABLEAUX[integrator], tuple(blocks), event_slots)
