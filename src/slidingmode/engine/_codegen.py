"""Compile a :class:`Plan` into one fused Numba loop (single runs and parallel batches).

The generated Python source is specialised to the plan's structure: every
offset and input index is a literal, every kernel a direct call, so Numba
compiles the whole closed loop into one function. Values that vary between
runs (parameters, initial states, seeds, event times, grid, sample periods,
decimation) are arguments, so the compiled loop is reused across runs
(in-process: :data:`._memo.LOOPS`, keyed by :class:`._memo.LoopKey`).

Order of one engine step ``k`` (``t = k dt``), shared with the reference
interpreter (:mod:`slidingmode.engine._reference`):

1. apply the parameter events scheduled at step ``k``;
2. evaluate the blocks in topological order: plant outputs from the state,
   static blocks, and the discrete blocks whose sample instant is ``t``
   (``k`` divisible by their period multiple); the others hold their outputs;
   blocks without feedthrough (delays) emit first and store their input
   after the pass. A plant or static output read only by discrete blocks is
   refreshed only at their sample instants and at recording steps (nothing
   reads it in between), see :attr:`Slot.when`;
3. check every state and signal for non-finite values (the run stops as
   ``diverged``, naming the block; an output refreshed only at sample
   instants is checked when it is refreshed);
3b. check the values ``SimConfig.bounds`` declares (the run stops as
   ``out_of_bounds``, naming the value; no code when none are declared);
4. record, if ``k`` is a multiple of the decimation or the last step;
5. advance the continuous states over ``[t, t + dt]`` with the explicit
   Runge–Kutta tableau; inside the stages only the plant outputs and static
   blocks that vary within the step and reach a plant input ("live") are
   re-evaluated; discrete outputs are held (zero-order hold).
"""

from __future__ import annotations

import copy
import math
import threading

import numpy as np
from numba import typeof
from numba.core.errors import NumbaError

from slidingmode._jit import njit
from slidingmode.blocks._base import BlockKind
from slidingmode.blocks._contract import diagnose
from slidingmode.engine._cache import load_loop
from slidingmode.engine._memo import LOOPS, LoopKey
from slidingmode.engine._plan import Plan, Slot
from slidingmode.engine._prepare import RUN_ARGS
from slidingmode.engine._stack import STACK_BUDGET, stack_array

__all__ = ["compiled_runner", "generate_source", "on_threads", "value_at"]


@njit(cache=True, error_model="numpy")
def _finite(a, lo, hi):
    for j in range(lo, hi):
        if not math.isfinite(a[j]):
            return False
    return True


def _gather(s: Slot, ind: str) -> list[str]:
    return [f"{ind}u{s.index}[{j}] = sig[{q}]" for j, q in enumerate(s.u)]


def _alloc(size: int, *, big: bool = False) -> str:
    """A zeroed work array: on the stack if small (see :mod:`._stack`), else on the heap."""
    limit = STACK_BUDGET // 4 if big else 256
    return f"stack_array({size})" if size <= limit else f"np.zeros({size})"


def _kernel_tuple(s: Slot, ind: str) -> str:
    """``p<i> = KT<i>(...)``: the block's named parameters read from the packed vector (scalars into locals)."""
    args = []
    for _, at, shape in s.fields:
        size = math.prod(shape)
        if not shape:
            args.append(f"p[{at}]")
        elif len(shape) == 1:
            args.append(f"p[{at}:{at + size}]")
        else:
            args.append(f"p[{at}:{at + size}].reshape({shape!r})")
    return f"{ind}p{s.index} = KT{s.index}({', '.join(args)})"


def _views(s: Slot, nstages: int) -> list[str]:
    i = s.index
    lines = [_kernel_tuple(s, "    "), f"    y{i} = sig[{s.y[0]}:{s.y[1]}]",
             f"    u{i} = {_alloc(len(s.u))}"]
    if s.kind == BlockKind.CONTINUOUS:
        lines.append(f"    x{i} = xc[{s.x[0]}:{s.x[1]}]")
    else:  # each discrete block owns its state array: a delay line's run-time indexing touches only its own
        nx = s.x[1] - s.x[0]
        lines += [f"    x{i} = {_alloc(nx)}", f"    for q in range({nx}):", f"        x{i}[q] = X0D[i, {s.x[0]} + q]"]
    if s.kind == BlockKind.CONTINUOUS:
        lines.append(f"    xs{i} = xs[{s.x[0]}:{s.x[1]}]")
        lines += [f"    k{st}_{i} = k{st}[{s.x[0]}:{s.x[1]}]" for st in range(nstages if nstages < 3 else 1)]
    if s.kind == BlockKind.DISCRETE:
        lines += [f"    m{i} = MS[{i}]", f"    tau{i} = TAU[{i}]", f"    c{i} = 0"]
    return lines


def _algebraic(s: Slot, tname: str, xname: str, ind: str) -> list[str]:
    """Output call of a plant (at state ``xname``) or a static block, with its input gather."""
    i = s.index
    out = _gather(s, ind) if (s.kind == BlockKind.STATIC or s.feedthrough) else []
    if s.kind == BlockKind.CONTINUOUS:
        return out + [f"{ind}K{i}_0({tname}, {xname}{i}, u{i}, p{i}, y{i})"]
    return out + [f"{ind}K{i}_0({tname}, u{i}, p{i}, y{i})"]


def _sample_pass(plan: Plan, every: frozenset[int]) -> list[str]:
    ind = "        "
    out: list[str] = []
    for s in plan.slots:  # sample-instant flags from countdown counters (no integer division)
        if s.kind == BlockKind.DISCRETE:
            i = s.index
            if i in every:  # sampled at every step: a constant the compiler folds
                out.append(f"{ind}s{i} = True")
            else:
                out += [f"{ind}s{i} = c{i} == 0", f"{ind}c{i} += 1", f"{ind}if c{i} == m{i}:", f"{ind}    c{i} = 0"]
    for s in plan.slots:
        i = s.index
        if s.kind != BlockKind.DISCRETE and (s.when is None or every.intersection(s.when)):
            out += _algebraic(s, "t", "x", ind)
        elif s.kind != BlockKind.DISCRETE:  # read only by discrete blocks: refresh at their instants and when recording
            out.append(f"{ind}if {' or '.join(['rec'] + [f's{j}' for j in s.when])}:")
            out += _algebraic(s, "t", "x", ind + "    ")
        elif s.feedthrough:
            out.append(f"{ind}if s{i}:")
            out += _gather(s, ind + "    ")
            out.append(f"{ind}    K{i}_0(x{i}, u{i}, p{i}, tau{i}, y{i})")
        else:
            out.append(f"{ind}if s{i}:")
            out.append(f"{ind}    K{i}_0(x{i}, p{i}, y{i})")
    for s in plan.slots:  # discrete blocks without feedthrough store their input last
        if s.kind == BlockKind.DISCRETE and not s.feedthrough:
            i = s.index
            out.append(f"{ind}if s{i}:")
            out += _gather(s, ind + "    ")
            out.append(f"{ind}    K{i}_1(x{i}, u{i}, p{i}, tau{i})")
    return out


def _checked_ranges(plan: Plan) -> list[tuple[int, str, tuple[int, int]]]:
    """(block index, array, range) of every value the divergence check watches (not delay buffers)."""
    out = []
    for s in plan.slots:
        if s.x[1] > s.x[0] and s.watched:
            out.append((s.index, "xc", s.x) if s.kind == BlockKind.CONTINUOUS else
                       (s.index, f"x{s.index}", (0, s.x[1] - s.x[0])))
        if s.y[1] > s.y[0]:
            out.append((s.index, "sig", s.y))
    return out


def _checks(plan: Plan) -> list[str]:
    """One cheap test per step (a sum of x * 0.0 is NaN iff some x is not finite); then find the block."""
    ind = "        "
    out = [f"{ind}bad = -1", f"{ind}acc = 0.0"]
    for arr, (lo, hi) in _merged([(a, r) for _, a, r in _checked_ranges(plan)]):
        out += [f"{ind}for q in range({lo}, {hi}):", f"{ind}    acc += {arr}[q] * 0.0"]
    out.append(f"{ind}if acc != 0.0:")
    for i, arr, (lo, hi) in _checked_ranges(plan):
        out += [f"{ind}    if bad < 0 and not _finite({arr}, {lo}, {hi}):", f"{ind}        bad = {i}"]
    return out


def _bound_checks(plan: Plan, bounds: tuple[tuple[str, int], ...]) -> list[str]:
    """``oob = j`` for the first value outside its declared range ``[blo<j>, bhi<j>]`` (none: no code at all)."""
    if not bounds:
        return []
    ind = "        "
    out = [f"{ind}oob = -1"]
    for j, (arr, q) in enumerate(bounds):
        v = value_at(plan, arr, q)
        out += [f"{ind}if oob < 0 and not ({v} >= blo{j} and {v} <= bhi{j}):",
                f"{ind}    oob = {j}", f"{ind}    oobv = {v}"]
    return out


def _merged(ranges: list[tuple[str, tuple[int, int]]]) -> list[tuple[str, tuple[int, int]]]:
    merged: list[tuple[str, tuple[int, int]]] = []
    for arr, (lo, hi) in sorted(ranges):
        if merged and merged[-1][0] == arr and merged[-1][1][1] >= lo:
            merged[-1] = (arr, (merged[-1][1][0], max(hi, merged[-1][1][1])))
        else:
            merged.append((arr, (lo, hi)))
    return merged


def _stage_state(plan: Plan, st: int, ind: str) -> list[str]:
    """``ts`` and the stage state ``xs = xc + dt (a_st0 k0 + ...)`` of stage ``st`` (its nonzero terms, in order)."""
    tab = plan.tableau
    terms = " + ".join(f"{a!r} * k{j}[q]" for j, a in enumerate(tab.a[st]) if a != 0.0)
    return [f"{ind}ts = t + {tab.c[st]!r} * dt",
            f"{ind}for q in range({plan.nxc}):",
            f"{ind}    xs[q] = xc[q] + dt * ({terms})" if terms else f"{ind}    xs[q] = xc[q]"]


def _stages(plan: Plan) -> list[str]:
    """Stages 1..s-1: outputs at each stage state, then derivatives into k<st>.

    With three stages or more they run in one loop over the stages (the
    stage's own state expression selected by its number), so each plant and
    live block appears once in the generated code instead of once per stage:
    the compiler types, inlines and lowers it once. Same operations, same bits.
    """
    ns = plan.tableau.stages
    ind = "        "
    if ns < 3:
        out = []
        for st in range(1, ns):
            out += _stage_state(plan, st, ind)
            out += _stage_outputs(plan, ind)
            out += _derivs(plan, f"{st}", "ts", "xs", ind)
        return out
    out = [f"{ind}for st in range(1, {ns}):"]
    for st in range(1, ns):
        out.append(f"{ind}    {'if' if st == 1 else 'elif' if st < ns - 1 else 'else'}"
                   f"{f' st == {st}' if st < ns - 1 else ''}:")
        out += _stage_state(plan, st, ind + "        ")
        out.append(f"{ind}        kst = k{st}")
    for s in plan.slots:
        if s.kind == BlockKind.CONTINUOUS:
            out.append(f"{ind}    kst_{s.index} = kst[{s.x[0]}:{s.x[1]}]")
    out += _stage_outputs(plan, ind + "    ")
    out += _derivs(plan, "st", "ts", "xs", ind + "    ")
    return out


def _stage_outputs(plan: Plan, ind: str) -> list[str]:
    out = []
    for s in plan.slots:
        if s.live:
            out += _algebraic(s, "ts", "xs", ind)
    return out


def _derivs(plan: Plan, st: str, tname: str, xname: str, ind: str = "        ") -> list[str]:
    out = []
    for s in plan.slots:
        if s.kind == BlockKind.CONTINUOUS:
            i = s.index
            out += _gather(s, ind)
            out.append(f"{ind}K{i}_1({tname}, {xname}{i}, u{i}, p{i}, k{st}_{i})")
    return out


def value_at(plan: Plan, arr: str, q: int) -> str:
    """The expression of value ``q`` of ``arr`` (``sig``, ``xc``, or ``xd``: a discrete state, an index into the
    packed ``X0D``, read from its block's own array), the same text in the Python and the C loop."""
    if arr != "xd":
        return f"{arr}[{q}]"
    s = next(s for s in plan.slots if s.kind == BlockKind.DISCRETE and s.x[0] <= q < s.x[1])
    return f"x{s.index}[{q - s.x[0]}]"


def _record_lines(plan: Plan, record: tuple[tuple[str, int], ...] | None) -> list[str]:
    """Copy the recorded values into ``REC[i, r]``: literal indices if the selection is known, else the index arrays.

    Literal indices keep the work arrays free of run-time indexing, so the
    compiler can hold them in registers.
    """
    ind = "            "
    if record is not None:
        return [f"{ind}REC[i, r, {j}] = {value_at(plan, arr, q)}"
                for j, (arr, q) in enumerate(record)]
    gather = [f"{ind}xd = np.zeros({plan.nxd})"] + [  # the discrete states side by side, as X0D packs them
        f"{ind}xd[{s.x[0]}:{s.x[1]}] = x{s.index}" for s in plan.slots
        if s.kind == BlockKind.DISCRETE and s.x[1] > s.x[0]]
    return gather + [f"{ind}for j in range(nrs):", f"{ind}    REC[i, r, j] = sig[RSIG[j]]",
                     f"{ind}for j in range(nrc):", f"{ind}    REC[i, r, nrs + j] = xc[RXC[j]]",
                     f"{ind}for j in range(nrd):", f"{ind}    REC[i, r, nrs + nrc + j] = xd[RXD[j]]"]


def generate_source(plan: Plan, *, every: frozenset[int] = frozenset(),
                    record: tuple[tuple[str, int], ...] | None = None,
                    bounds: tuple[tuple[str, int], ...] = ()) -> str:
    """Python source of the loop function :data:`ENTRY` for ``plan`` (readable, for inspection).

    ``every``: the discrete slots sampled at every engine step (their sample
    flag becomes a constant). ``record``: the recorded values as
    ``(array, index)`` in column order, written with literal indices
    (``None``: read the index arrays ``RSIG``, ``RXC``, ``RXD`` at run time).
    ``bounds``: the bounded values as ``(array, index)``, in the order of
    ``BLO``/``BHI`` (SimConfig.bounds; none: the loop has no bound test).
    """
    tab = plan.tableau
    ns = tab.stages if plan.nxc else 0
    L = [f"    p = {_alloc(plan.npar, big=True)}",
         f"    for q in range({plan.npar}):", "        p[q] = P[i, q]"]
    L += [f"    xc = {_alloc(plan.nxc, big=True)}", f"    for q in range({plan.nxc}):", "        xc[q] = X0C[i, q]"]
    L += [f"    sig = {_alloc(plan.nsig, big=True)}", f"    xs = {_alloc(plan.nxc)}"]
    L += [f"    k{st} = {_alloc(plan.nxc)}" for st in range(ns)]
    for s in plan.slots:
        L += _views(s, ns)
    L += ["    nev = EVSTEP.shape[1]", "    nrs = RSIG.shape[0]", "    nrc = RXC.shape[0]",
          "    nrd = RXD.shape[0]", "    nlog = REC.shape[1]", "    rc = 0", "    r = -1", "    ended = False"]
    for j in range(len(bounds)):
        L += [f"    blo{j} = BLO[{j}]", f"    bhi{j} = BHI[{j}]"]
    L += ["    for k in range(n + 1):",
          "        t = k * dt"]
    if plan.event_slots:
        L += ["        fired = False",
              "        for j in range(nev):",
              "            if EVSTEP[i, j] == k:",
              "                fired = True",
              "                for q in range(EVLEN[j]):",
              "                    p[EVOFF[j] + q] = EVV[i, EVVOFF[j] + q]",
              "        if fired:"]
        L += [_kernel_tuple(plan.slots[j], "            ") for j in plan.event_slots]
    L += ["        rec = rc == 0 or k == n",  # t = T is recorded whatever the decimation
          "        rc += 1",
          "        if rc == dec:",
          "            rc = 0"]
    L += _sample_pass(plan, every)
    L += _checks(plan)
    L += _bound_checks(plan, bounds)
    L += ["        if rec:",
          "            r += 1",
          "            STAT[i, 1] = k"]  # progress: the last recorded step (read by simulate(progress=True))
    L += _record_lines(plan, record)
    stops = [("bad", "1.0", "bad", None)] + ([("oob", "2.0", "oob", "oobv")] if bounds else [])
    for flag, code, what, value in stops:  # stop the run: status, step, culprit; NaN in the rest of its record
        L += [f"        if {flag} >= 0:",
              f"            STAT[i, 0] = {code}",
              "            STAT[i, 1] = k",
              f"            STAT[i, 2] = {what}"]
        L += [f"            STAT[i, 3] = {value}"] if value else []
        L += ["            for r2 in range(r + 1, nlog):",
              "                for j in range(REC.shape[2]):",
              "                    REC[i, r2, j] = np.nan",
              "            ended = True",
              "            break"]
    L += ["        if k == n:",
          "            break"]
    if plan.nxc:
        L += _derivs(plan, "0", "t", "x")
        L += _stages(plan)
        upd = " + ".join(f"{b!r} * k{j}[q]" for j, b in enumerate(tab.b) if b != 0.0)
        L += [f"        for q in range({plan.nxc}):", f"            xc[q] += dt * ({upd})"]
    L += ["    if not ended:", "        STAT[i, 0] = 0.0"]
    return "\n".join([f"def {ENTRY}(start, stop, step, {', '.join(RUN_ARGS)}):",
                      "    for i in range(start, stop, step):"] + ["    " + line for line in L]) + "\n"


#: The one compiled function of a loop: runs ``range(start, stop, step)`` of the batch, one run after another.
ENTRY = "run_runs"


class CompiledLoop:
    """The compiled loop of one plan structure: one function for a single run and for a batch.

    A batch on several threads calls the same compiled function on
    interleaved runs (thread ``j`` of ``T`` runs ``j, j + T, ...``; the loop
    releases the GIL), so a run gives the same bits whichever thread and
    batch position runs it, and a batch never compiles anything the single
    run has not.
    """

    backend = "numba"
    note = ""  # why backend="auto" runs this loop and not the C one (empty: Numba was asked for)

    def __init__(self, ns: dict, source: str, cached: bool = False, checked: bool = False) -> None:
        self.source = source
        self.fn = njit(nogil=True, error_model="numpy", cache=cached, boundscheck=checked)(ns[ENTRY])
        self.checked = checked
        self.cached = cached
        self.blocks: tuple = ()  # the plan's blocks, to name a kernel that does not compile

    @property
    def ready(self) -> bool:
        """Whether the loop is compiled (or loaded) in this process: a call starts running at once."""
        return bool(self.fn.signatures)

    def with_note(self, note: str) -> CompiledLoop:
        """The same loop (one compiled function) carrying ``note``."""
        other = copy.copy(self)
        other.note = note
        return other

    def load(self, *args) -> bool:
        """Load the machine code for the argument types of ``args`` from the disk cache, if it is there.

        Never compiles; returns whether the loop is ready now.
        """
        if not self.ready and self.cached:
            sig = tuple(typeof(a) for a in (0, 0, 1, *args))
            cres = self.fn._cache.load_overload(sig, self.fn.targetctx)
            if cres is not None:  # what Numba's Dispatcher.compile does with a cache hit
                self.fn.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
                self.fn.add_overload(cres)
        return self.ready

    def compile(self, *args) -> None:
        """Compile (or load from the disk cache) for the argument types of ``args``, running no run."""
        if not self.ready:
            self._guarded(lambda: self.fn(0, 0, 1, *args))

    def __call__(self, *args, threads: int = 1) -> None:
        """Run every run of the batch ``args`` (:data:`RUN_ARGS` order) on up to ``threads`` threads."""
        B = args[0].shape[0]
        if threads <= 1 or B <= 1:
            self._guarded(lambda: self.fn(0, B, 1, *args))
            return
        self.compile(*args)  # once, before the threads start
        self._guarded(lambda: on_threads(lambda *r: self.fn(*r, *args), B, min(threads, B)))

    def _guarded(self, run) -> None:
        """``run()``, with a kernel that does not compile or (checked) indexes out of range named."""
        try:
            run()
        except NumbaError as err:  # a user kernel that does not compile: find it (only after a failure)
            found = diagnose(self.blocks)
            if found is not None:
                raise found from None
            raise err
        except IndexError as err:  # SimConfig(checked=True): a kernel indexed outside its arrays
            raise IndexError(f"simulate (checked): {err} in the loop of blocks {[b.name for b in self.blocks]}; "
                             "slidingmode.check_block(block) runs each block alone on the NumPy reference and "
                             "names the kernel") from None


def on_threads(run, B: int, T: int) -> None:
    """``run(j, B, T)`` on ``T`` threads ``j = 0 .. T-1`` (thread ``j`` runs ``j, j + T, ...`` of ``B`` runs)."""
    errors: list[BaseException] = []

    def work(j: int) -> None:
        try:
            run(j, B, T)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the calling thread
            errors.append(exc)

    pool = [threading.Thread(target=work, args=(j,), daemon=True) for j in range(1, T)]
    for th in pool:
        th.start()
    work(0)
    for th in pool:
        th.join()
    if errors:
        raise errors[0]


def _inline(kernel):
    """The kernel as a Numba function inlined into the loop at the IR level (same operations, same bits).

    Inlined, the compiler sees through the kernel calls: it keeps the work
    arrays in registers and shares what an output and a derivative both
    compute at the same state (the currents of a plant, say).
    """
    fn = _INLINE.get(kernel)
    if fn is None:
        fn = _INLINE[kernel] = njit(inline="always", error_model="numpy")(getattr(kernel, "py_func", kernel))
    return fn


_INLINE: dict = {}


def compiled_runner(plan: Plan, *, every: frozenset[int] = frozenset(),
                    record: tuple[tuple[str, int], ...] | None = None,
                    bounds: tuple[tuple[str, int], ...] = (), checked: bool = False) -> CompiledLoop:
    """The compiled loop for ``plan`` (compiled lazily, once per structure and machine: :mod:`._cache`).

    ``every``, ``record`` and ``bounds`` as in :func:`generate_source`; ``checked``: array indices checked
    (``SimConfig.checked``); each combination is its own loop.
    """
    key = LoopKey("numba", plan.structure_key(), every, record, bounds, checked)
    fn = LOOPS.get(key)
    if fn is None:
        src = generate_source(plan, every=every, record=record, bounds=bounds)
        ns: dict = {"np": np, "_finite": _finite, "stack_array": stack_array}
        for s in plan.slots:
            ns[f"KT{s.index}"] = s.ktype
            for j, kern in enumerate(s.kernels):
                ns[f"K{s.index}_{j}"] = _inline(kern)
        ns, cached = load_loop(src, ns)
        fn = LOOPS[key] = CompiledLoop(ns, src, cached, checked)
        fn.blocks = plan.blocks
    return fn
