"""``prepare``: a whole batch packed into the compiled loop's arrays, vectorized over the run axis.

The three steps of a simulation are

1. :func:`prepare` (this module): parameters, initial states, seeds and
   events of every run, packed into one :class:`RunArrays`;
2. ``execute``: the compiled loop (or the reference interpreter) fills the
   recording and status arrays;
3. ``assemble``: a :class:`~slidingmode.results.SimResult`.

Per-run Python work is avoided wherever the values allow it: a batched field
of a block whose kernels read its fields directly is written into its packed
columns in one assignment; only blocks that derive their kernel values
(coefficients from gains), check fields against each other or compute their
initial state from their parameters are visited run by run, and then only
when something of theirs varies across the batch.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from slidingmode._paths import split_path
from slidingmode._plain import plain
from slidingmode.blocks._base import Block, BlockKind
from slidingmode.diagram import BatchView, Diagram, DiagramParams
from slidingmode.engine._grid import Grid, multiple_of
from slidingmode.engine._memo import parts_of
from slidingmode.engine._plan import Plan, Slot
from slidingmode.params import check_shapes, fields_of
from slidingmode.results import RunParams

__all__ = ["RunArrays", "RUN_ARGS", "prepare_arrays"]


@dataclasses.dataclass
class RunArrays:
    """The compiled loop's arguments, in its signature's order (:data:`RUN_ARGS` is made from these fields).

    ``B`` runs, ``A`` event applications (an event times the blocks it sets).
    """

    P: np.ndarray       # (B, npar) packed kernel values at t = 0
    X0C: np.ndarray     # (B, nxc) initial continuous states
    X0D: np.ndarray     # (B, nxd) initial discrete states
    EVSTEP: np.ndarray  # (B, A) step at which application j fires
    EVOFF: np.ndarray   # (A,) offset in P of the block application j rewrites
    EVLEN: np.ndarray   # (A,) its packed length
    EVVOFF: np.ndarray  # (A,) offset of its values in EVV
    EVV: np.ndarray     # (B, sum EVLEN) the block's packed values after application j
    n: int              # steps
    dt: float           # step [s]
    MS: np.ndarray      # (slots,) sample period in steps (1 for non-discrete slots)
    TAU: np.ndarray     # (slots,) sample period [s]
    dec: int            # recording decimation
    RSIG: np.ndarray    # recorded signal indices
    RXC: np.ndarray     # recorded continuous-state indices
    RXD: np.ndarray     # recorded discrete-state indices
    BLO: np.ndarray     # (nb,) lower bound of each bounded value (SimConfig.bounds)
    BHI: np.ndarray     # (nb,) upper bound
    BARR: np.ndarray    # (nb,) its array: 0 sig, 1 xc, 2 xd (the compiled loop has them as literals)
    BIDX: np.ndarray    # (nb,) its index in that array
    REC: np.ndarray     # (B, n_log, n_rec) recording (output); n_log = n // dec + 1 (+ 1 for t = T)
    STAT: np.ndarray    # (B, 4) status code, step, block or bound index, value out of bounds (output)

    def args(self) -> tuple:
        return tuple(getattr(self, name) for name in RUN_ARGS)


RUN_ARGS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(RunArrays))


def _direct(block: Block) -> bool:
    """Do the kernels read the parameter fields as they are (so a batched field is a packed column)?"""
    return type(block).kernel_values is Block.kernel_values and not hasattr(block.Params, "_check")


def _with_fields(obj: Any, fields: Mapping[str, Any]) -> Any:
    """``obj`` with already-validated field values replaced; cross-field and shape checks rerun."""
    new = copy.copy(obj)
    for f, v in fields.items():
        object.__setattr__(new, f, float(v) if np.ndim(v) == 0 else v)
    check_shapes(new)
    check = getattr(type(new), "_check", None)
    if check is not None:
        check(new)
    return new


def _packed(block: Block, params: Any) -> np.ndarray:
    block.check_params(params)
    return block.pack(params)


class _Runs:
    """The batch's per-block parameter objects, built only where a run differs from the base."""

    def __init__(self, view: BatchView, B: int) -> None:
        self.B = B
        self.base: dict[str, Any] = dict(view.base)
        self.varying: dict[str, dict[str, np.ndarray]] = {}  # block -> batched fields
        fixed: dict[str, dict[str, Any]] = {}
        for s in view.settings:
            (self.varying if s.batched else fixed).setdefault(s.block, {})[s.field] = s.value
        for bname, fields in fixed.items():
            self.base[bname] = dataclasses.replace(self.base[bname], **fields)
        self._cache: dict[str, list[Any]] = {}

    def of(self, bname: str, i: int) -> Any:
        """Parameter object of block ``bname`` in run ``i``."""
        if bname not in self.varying:
            return self.base[bname]
        if bname not in self._cache:
            base, fields = self.base[bname], self.varying[bname]
            self._cache[bname] = [_with_fields(base, {f: v[j] for f, v in fields.items()}) for j in range(self.B)]
        return self._cache[bname][i]


def _pack(plan: Plan, runs: _Runs) -> np.ndarray:
    P = np.empty((runs.B, plan.npar))
    for s, b in zip(plan.slots, plan.blocks):
        lo, hi = s.p
        varying = runs.varying.get(b.name)
        if not varying:
            P[:, lo:hi] = _packed(b, runs.base[b.name])
        elif _direct(b):
            base = runs.base[b.name]
            first = _with_fields(base, {f: v[0] for f, v in varying.items()})
            P[:, lo:hi] = _packed(b, first)
            at = {name: (off, shape) for name, off, shape in s.fields}
            for f, v in varying.items():
                off, shape = at[f]
                if v.shape[1:] != shape:
                    raise ValueError(f"block '{b.name}': parameter {f!r} has shape {v.shape[1:]} per run; the "
                                     f"block's structure has {shape} (array parameters keep their shape)")
                P[:, off:off + int(np.prod(shape))] = v.reshape(runs.B, -1)
        else:
            for i in range(runs.B):
                P[i, lo:hi] = _packed(b, runs.of(b.name, i))
    return P


def _state_keys(plan: Plan, x0: Mapping[str, Any]) -> tuple[dict[str, Any], dict[tuple[int, int], Any]]:
    """Split ``x0`` into whole-block entries and single states ``(slot, state index)``; unknown keys raise."""
    by_name = {b.name: (s, b) for s, b in zip(plan.slots, plan.blocks)}
    whole: dict[str, Any] = {}
    single: dict[tuple[int, int], Any] = {}
    unknown = []
    for key, v in x0.items():
        if key in by_name:
            whole[key] = v
            continue
        hit = split_path(key, by_name)  # (block path, "x.<state>"), cut at the longest block path
        bname, st = hit if hit and hit[1].startswith("x.") else (None, "")
        if bname is not None and st[2:] in by_name[bname][1].states:
            single[(by_name[bname][0].index, by_name[bname][1].states.index(st[2:]))] = v
        else:
            unknown.append(key)
    if unknown:
        raise KeyError(f"simulate: x0 names unknown blocks or states {sorted(unknown)}; keys are block paths "
                       "('plant', 'g2.exc.diff') or states ('g2.exc.diff.x.z0')")
    return whole, single


def _default_states(plan: Plan, runs: _Runs) -> tuple[np.ndarray, np.ndarray]:
    """Every block's ``initial_state`` for each parameter set of the batch (seeded blocks filled per call)."""
    X0C, X0D = np.zeros((runs.B, plan.nxc)), np.zeros((runs.B, plan.nxd))
    for s, b in zip(plan.slots, plan.blocks):
        nx = len(b.states)
        if not nx or b.uses_seed:
            continue
        out = (X0C if s.kind == BlockKind.CONTINUOUS else X0D)[:, s.x[0]:s.x[1]]
        if b.name in runs.varying and type(b).initial_state is not Block.initial_state:
            out[:] = [np.reshape(b.initial_state(runs.of(b.name, i)), nx) for i in range(runs.B)]
        else:
            out[:] = np.reshape(np.asarray(b.initial_state(runs.base[b.name]), dtype=float), nx)
        _check_finite(b, out)
    return X0C, X0D


def _check_finite(block: Block, x: np.ndarray) -> None:
    if not np.isfinite(x).all():
        row = x[np.argmax(~np.all(np.isfinite(x), axis=1))]
        raise ValueError(f"simulate: initial state of block '{block.name}' is not finite: {row}")


def _initial_states(plan: Plan, X0C: np.ndarray, X0D: np.ndarray, x0: Mapping[str, Any], seeds: np.ndarray) -> None:
    """Write the run's seeds and the states ``x0`` names over the defaults (in place)."""
    B = len(X0C)
    whole, single = _state_keys(plan, x0)
    touched = {s for s, _ in single}
    for s, b in zip(plan.slots, plan.blocks):
        nx = len(b.states)
        if not nx:
            continue
        out = (X0C if s.kind == BlockKind.CONTINUOUS else X0D)[:, s.x[0]:s.x[1]]
        if b.uses_seed:
            if b.name in whole or s.index in touched:
                given = [k for k in x0 if k == b.name or k.startswith(f"{b.name}.x.")]
                raise ValueError(f"simulate: x0 sets {given} but block '{b.name}' ({type(b).__name__}) "
                                 "starts from the run's seed; pass seed=... instead")
            out[:] = b.seeded_state(int(seeds)) if seeds.ndim == 0 else [b.seeded_state(int(q)) for q in seeds]
            continue
        if b.name not in whole and s.index not in touched:
            continue
        fixed = [b.states.index(name) for name in b.fixed_states]
        default = out[:, fixed].copy()
        if b.name in whole:
            v = np.asarray(whole[b.name], dtype=float)
            if v.shape[-1:] != (nx,) or v.ndim > 2 or (v.ndim == 2 and len(v) != B):
                raise ValueError(f"simulate: x0[{b.name!r}] has shape {np.shape(whole[b.name])}; "
                                 f"block '{b.name}' has {nx} states {b.states[:8]}")
            out[:] = v
        for j in range(nx):
            if (s.index, j) in single:
                out[:, j] = np.asarray(single[(s.index, j)], dtype=float)
        for col, j in enumerate(fixed):  # engine-owned: an index the kernels use to address their own arrays
            if not np.array_equal(out[:, j], default[:, col]):
                free = [x for x in b.states if x not in b.fixed_states]
                raise ValueError(f"simulate: x0 sets '{b.name}.x.{b.states[j]}' of {type(b).__name__} '{b.name}', a "
                                 f"state the engine owns (it indexes the block's own arrays); the states x0 may set "
                                 f"are {free[:6]}{' ...' if len(free) > 6 else ''}")
        _check_finite(b, out)


def _events(diagram: Diagram, plan: Plan, params: DiagramParams, runs: _Runs, grid: Grid):
    """Event applications: structure (offsets) once, steps vectorized, packed values per distinct case."""
    B = runs.B
    slot_of = {s.name: s for s in plan.slots}
    events = diagram.events
    apps = [(e, name) for e, ev in enumerate(events)
            for name in dict.fromkeys(params.field_meta(k)[0] for k in ev.set)]
    EVOFF = np.array([slot_of[b].p[0] for _, b in apps], dtype=np.int64)
    EVLEN = np.array([slot_of[b].p[1] - slot_of[b].p[0] for _, b in apps], dtype=np.int64)
    EVVOFF = (np.concatenate([[0], np.cumsum(EVLEN)[:-1]]) if apps else np.zeros(0)).astype(np.int64)
    times = np.zeros((B, len(events)))
    for e, ev in enumerate(events):
        t = np.asarray(params[f"{ev.name}.at"], dtype=float)
        times[:, e] = t
        late = t > grid.T
        if np.any(late):
            raise ValueError(f"Event '{ev.name}': at={float(t[late].flat[0]) if t.ndim else float(t)!r} s is after "
                             f"the end of the grid T={grid.T!r} s")
        steps = np.rint(t / grid.dt)
        off = np.abs(steps * grid.dt - t) > 1e-9 * np.maximum(np.abs(t), grid.dt)
        if np.any(off):
            multiple_of(float(np.ravel(t)[np.argmax(np.ravel(off))]), grid.dt, what=f"Event '{ev.name}' time at")
    steps = np.rint(times / grid.dt).astype(np.int64)
    EVSTEP = steps[:, [e for e, _ in apps]] if apps else np.zeros((B, 0), dtype=np.int64)
    EVV = np.zeros((B, int(EVLEN.sum())))
    if not apps:
        return EVSTEP, EVOFF, EVLEN, EVVOFF, EVV
    sets = params.batch_view().event_sets
    per_run = any(s.batched for settings in sets.values() for s in settings) or any(
        b in runs.varying for _, b in apps)
    order = np.lexsort((np.broadcast_to(np.arange(len(events)), times.shape), times))  # per run: time, then index
    cases: dict[tuple, np.ndarray] = {}
    for i in range(B):
        key = (i,) if per_run else tuple(order[i])
        if key not in cases:
            cases[key] = _event_values(events, apps, order[i], sets, runs, i, plan, slot_of, EVVOFF, EVLEN)
        EVV[i] = cases[key]
    return EVSTEP, EVOFF, EVLEN, EVVOFF, EVV


def _event_values(events, apps, order, sets, runs, i, plan, slot_of, EVVOFF, EVLEN) -> np.ndarray:
    """Run ``i``: the packed parameters each application leaves behind, events applied in time order."""
    out = np.zeros(int(EVLEN.sum()))
    current: dict[str, Any] = {}
    for e in order:
        ev = events[e]
        per_block: dict[str, dict[str, Any]] = {}
        for s in sets.get(ev.name, ()):
            per_block.setdefault(s.block, {})[s.field] = s.value[i] if s.batched else s.value
        for bname, fields in per_block.items():
            try:
                current[bname] = dataclasses.replace(current.get(bname, runs.of(bname, i)), **fields)
            except (ValueError, TypeError) as err:
                raise type(err)(f"Event '{ev.name}': {err}") from None
            j = apps.index((e, bname))
            slot: Slot = slot_of[bname]
            out[EVVOFF[j]:EVVOFF[j] + EVLEN[j]] = _packed(plan.blocks[slot.index], current[bname])
    return out


def _record(diagram: Diagram, params: DiagramParams, runs: _Runs) -> RunParams:
    """``block.field`` at t = 0, ``event.at`` and ``event.set.block.field``: shared values plus batched columns."""
    base = {f"{b}.{f.name}": plain(getattr(p, f.name), tuples=False)
            for b, p in runs.base.items() for f in fields_of(type(p))}
    columns: dict[str, np.ndarray] = {f"{b}.{f}": v for b, fields in runs.varying.items() for f, v in fields.items()}
    for ev in diagram.events:
        t = params[f"{ev.name}.at"]
        if np.ndim(t):
            columns[f"{ev.name}.at"] = np.asarray(t, dtype=float)
        else:
            base[f"{ev.name}.at"] = float(t)
        for s in params.batch_view().event_sets.get(ev.name, ()):
            if s.batched:
                columns[f"{ev.name}.set.{s.key}"] = s.value
            else:
                base[f"{ev.name}.set.{s.key}"] = plain(s.value, tuples=False)
    return RunParams(base, columns, runs.B)


@dataclasses.dataclass(frozen=True)
class _ParameterPart:
    """What follows from the parameters alone (cached on the immutable DiagramParams per plan and grid)."""

    plan: Plan
    P: np.ndarray
    X0C: np.ndarray
    X0D: np.ndarray
    events: tuple
    record: RunParams


def _parameter_part(diagram: Diagram, plan: Plan, params: DiagramParams, grid: Grid) -> _ParameterPart:
    cache = parts_of(params)
    key = (id(plan), grid.dt, grid.T)
    part = cache.get(key)
    if part is None or part.plan is not plan:
        runs = _Runs(params.batch_view(), params.batch_size or 1)
        X0C, X0D = _default_states(plan, runs)
        part = _ParameterPart(plan, _pack(plan, runs), X0C, X0D, _events(diagram, plan, params, runs, grid),
                              _record(diagram, params, runs))
        cache[key] = part
    return part


def prepare_arrays(diagram: Diagram, plan: Plan, params: DiagramParams, x0: Mapping[str, Any], seeds: np.ndarray,
                   B: int, grid: Grid):
    """Packed parameters, initial states, events and the parameter record of a batch of ``B`` runs."""
    part = _parameter_part(diagram, plan, params, grid)
    EVSTEP, EVOFF, EVLEN, EVVOFF, EVV = part.events
    P, X0C, X0D, record = part.P, part.X0C.copy(), part.X0D.copy(), part.record
    if len(P) != B:  # one parameter set shared by a batch over x0 or seeds
        P, X0C, X0D = (np.repeat(a, B, axis=0) for a in (P, X0C, X0D))
        EVSTEP, EVV = np.repeat(EVSTEP, B, axis=0), np.repeat(EVV, B, axis=0)
        record = RunParams(record.base, None, B)
    _initial_states(plan, X0C, X0D, x0, seeds)
    return P, X0C, X0D, (EVSTEP, EVOFF, EVLEN, EVVOFF, EVV), record
