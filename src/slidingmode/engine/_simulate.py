"""``simulate``: the engine's front door."""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Mapping
from typing import Any

import numba
import numpy as np

from slidingmode._c99 import TranslationError
from slidingmode._paths import split_path
from slidingmode._version import __version__
from slidingmode.blocks._base import BlockKind
from slidingmode.diagram import Diagram, DiagramParams, block_signals
from slidingmode.engine._cache import cache_dir
from slidingmode.engine._cloop import AutoLoop, CLoop, CompilerError, auto_loop, c_runner
from slidingmode.engine._codegen import CompiledLoop, compiled_runner
from slidingmode.engine._grid import Grid, SimConfig, multiple_of
from slidingmode.engine._memo import plans_of
from slidingmode.engine._plan import Plan, make_plan
from slidingmode.engine._prepare import RunArrays, prepare_arrays
from slidingmode.engine._progress import Compiling, Progress
from slidingmode.engine._reference import run_reference
from slidingmode.params import is_boolean
from slidingmode.results import STATUS_MESSAGES, RunParams, SimResult

__all__ = ["simulate", "prepare", "execute", "assemble", "compile_loop", "loop_of", "Prepared", "BACKENDS"]

#: ``auto``: the C loop where it can be built (a C compiler, every kernel translatable, unchecked), else Numba's.
BACKENDS = ("auto", "c", "numba", "numpy")


def simulate(diagram: Diagram, x0: Mapping[str, Any] | None = None, *, grid: Grid,
             params: DiagramParams | None = None, config: SimConfig = SimConfig(),
             seed: int | Any = 0, backend: str = "auto", progress: bool = False) -> SimResult:
    """Simulate a diagram on a fixed grid; a batch when any input carries a leading run axis.

    Parameters
    ----------
    diagram : Diagram
        The closed loop.
    x0 : mapping, optional
        Initial states: ``{"block": vector}`` (the block's whole state) or
        ``{"block.x.state": value}`` (the name the state is recorded under); a leading axis of length B makes a batch.
        Blocks not named start from their ``initial_state``.
    grid : Grid
        Engine step and duration.
    params : DiagramParams, optional
        Parameters (default ``diagram.params``); batched values give a batch.
    config : SimConfig
        Integrator, recording, decimation, threads.
    seed : int or array_like of int
        Seed of the noise blocks; an array gives one seed per run, a scalar is
        shared by every run of a batch (common random numbers).
    backend : {"auto", "c", "numba", "numpy"}
        Who runs the fused loop (parallel over the batch). ``"c"``: C99
        translated from the kernels' source and built by the system C
        compiler (a fraction of a second to build; raises when there is no
        compiler or a kernel is outside the translatable subset); ``"numba"``:
        compiled by Numba (seconds to build; any kernel Numba compiles);
        ``"auto"``: ``"c"`` where it can be built, else ``"numba"``. The two
        give the same trajectory to the last bit; ``result.meta["backend"]``
        says which ran, and ``meta["backend_note"]`` why ``auto`` chose Numba.
        ``"numpy"``: the reference Python interpreter (slow; for checking).
    progress : bool
        Show a progress bar (tqdm, on stderr) over the steps of every run
        while the loop runs; it costs the loop nothing (the loop records its
        step anyway; a watcher thread reads it).

    Returns
    -------
    SimResult
        Signals of shape ``(n_t,)`` (single run) or ``(B, n_t)``; a run that
        produces a non-finite value stops with status ``"diverged"`` and a
        message naming the block and the time, while the other runs complete.

    Examples
    --------
    >>> from slidingmode import Diagram, Grid, simulate
    >>> from slidingmode.blocks import Gain, GainParams, Integrator
    >>> loop = Diagram([Integrator("x"), Gain("k", GainParams(k=-1.0))],
    ...                connect={"k.u": "x.y", "x.u": "k.y"})
    >>> res = simulate(loop, {"x": [1.0]}, grid=Grid(dt=0.01, T=1.0))
    >>> round(float(res["x.y"][-1]), 6)   # exp(-1) = 0.367879
    0.367879
    """
    if not isinstance(diagram, Diagram):
        raise TypeError(f"simulate: diagram must be a Diagram, got {type(diagram).__name__}")
    if not isinstance(grid, Grid):
        raise TypeError(f"simulate: grid must be a Grid, got {type(grid).__name__}")
    if not isinstance(config, SimConfig):
        raise TypeError(f"simulate: config must be a SimConfig, got {type(config).__name__}")
    if backend not in BACKENDS:
        raise ValueError(f"simulate: backend={backend!r}; expected one of {list(BACKENDS)}")
    if not isinstance(progress, bool):
        raise TypeError(f"simulate: progress={progress!r} must be True or False")
    prepared = prepare(diagram, x0, grid=grid, params=params, config=config, seed=seed, backend=backend)
    execute(prepared, progress=progress)
    return assemble(prepared)


@dataclasses.dataclass
class Prepared:
    """Everything one ``execute`` needs and ``assemble`` reads back: the plan, the run arrays, the record."""

    diagram: Diagram
    plan: Plan
    grid: Grid
    config: SimConfig
    backend: str  # as asked ("auto" stays "auto"; what runs it: loop.backend)
    batched: bool
    arrays: RunArrays
    record: _Recording
    params: RunParams
    seeds: np.ndarray
    loop: CompiledLoop | CLoop | AutoLoop | None = None  # the loop that runs it (None: the NumPy reference)


def prepare(diagram: Diagram, x0: Mapping[str, Any] | None = None, *, grid: Grid,
            params: DiagramParams | None = None, config: SimConfig = SimConfig(),
            seed: int | Any = 0, backend: str = "auto") -> Prepared:
    """Step 1 of :func:`simulate`: validate and pack a batch into the compiled loop's arrays (no run)."""
    if backend not in BACKENDS:
        raise ValueError(f"prepare: backend={backend!r}; expected one of {list(BACKENDS)}")
    params = diagram.params if params is None else params
    if not isinstance(params, DiagramParams):
        raise TypeError(f"simulate: params must be DiagramParams (diagram.params.with_values(...)), "
                        f"got {type(params).__name__}")
    try:
        params.check_fits(diagram)
    except ValueError as err:
        raise ValueError(f"simulate: {err}") from None
    if x0 is not None and not isinstance(x0, Mapping):
        raise TypeError(f"simulate: x0 must be a mapping {{'block': state vector}} or {{'block.x.state': value}}, "
                        f"got {type(x0).__name__} {x0!r:.60}")
    plan = _cached_plan(diagram, config.integrator)
    x0 = dict(x0 or {})
    seeds = _check_seeds(seed)
    B, batched = _batch_size(plan, params, x0, seeds)
    rec = _cached_recording(plan, config.record, diagram)
    nlog = _n_log(grid.n, config.decimation)
    _check_memory(B, nlog, rec, config)  # before any per-run work
    bnd = _cached_bounds(plan, config.bounds, diagram)
    MS, TAU = _sample_periods(plan, grid.dt)
    P, X0C, X0D, (EVSTEP, EVOFF, EVLEN, EVVOFF, EVV), used = prepare_arrays(
        diagram, plan, params, x0, seeds, B, grid)
    STAT = np.zeros((B, 4))
    STAT[:, 0] = -1.0
    arrays = RunArrays(P=P, X0C=X0C, X0D=X0D, EVSTEP=EVSTEP, EVOFF=EVOFF, EVLEN=EVLEN, EVVOFF=EVVOFF, EVV=EVV,
                       n=grid.n, dt=grid.dt, MS=MS, TAU=TAU, dec=config.decimation, RSIG=rec.rsig, RXC=rec.rxc,
                       RXD=rec.rxd, BLO=bnd.lo, BHI=bnd.hi, BARR=bnd.arr, BIDX=bnd.idx,
                       REC=np.zeros((B, nlog, rec.ncol)), STAT=STAT)
    run_seeds = np.full(B, int(seeds), dtype=np.int64) if seeds.ndim == 0 else seeds.astype(np.int64)
    prepared = Prepared(diagram, plan, grid, config, backend, batched, arrays, rec, used, run_seeds)
    if backend != "numpy":
        prepared.loop = loop_of(prepared)  # which backend runs it: prepared.loop.backend (auto decides on build)
    return prepared


def execute(prepared: Prepared, *, progress: bool = False) -> None:
    """Step 2 of :func:`simulate`: run the compiled loop (or the reference interpreter) in place.

    ``progress=True`` shows ``compiling the loop of <blocks> (first use; cached in <dir>)`` with the elapsed
    seconds while a loop this process has not run yet compiles (or loads from the disk cache), then a
    bar over the steps of every run while it runs (:class:`._progress.Progress`).
    """
    args = prepared.arrays.args()
    if prepared.backend == "numpy":
        run_reference(prepared.plan, prepared.arrays)
        return
    runner = loop_of(prepared)
    if not runner.ready and progress:
        blocks = prepared.plan.blocks
        what = (f"the loop of {len(blocks)} blocks ({', '.join(b.name for b in blocks[:4])}"
                f"{', ...' if len(blocks) > 4 else ''}) with {'the C compiler' if runner.backend == 'c' else 'Numba'}")
        where = cache_dir()
        with Compiling(what, None if where is None else str(where)):
            runner.compile(*args)
    threads = min(prepared.config.threads or numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS)
    if progress:
        with Progress(prepared.arrays.STAT, prepared.grid.n):
            runner(*args, threads=threads)
    else:
        runner(*args, threads=threads)


def loop_of(prepared: Prepared) -> CompiledLoop | CLoop | AutoLoop:
    """The loop that runs ``prepared`` (looked up once per plan, backend, sampling, recording and bounds).

    ``auto`` takes the C loop unless ``SimConfig.checked`` asks for Numba's bounds checks, there is no C
    compiler, or a kernel is outside the translatable subset; the Numba loop it takes instead carries the
    reason as ``backend_note``.
    """
    if prepared.loop is not None:
        return prepared.loop
    a, rec = prepared.arrays, prepared.record
    every = frozenset(int(j) for j in np.flatnonzero(a.MS == 1) if prepared.plan.slots[j].kind == BlockKind.DISCRETE)
    runners = prepared.plan.memo.loops
    bnd = _cached_bounds(prepared.plan, prepared.config.bounds, prepared.diagram)
    want, checked = prepared.backend, prepared.config.checked
    key = (want, every, id(rec), id(bnd), checked)
    runner = runners.get(key)
    if runner is None:  # the structure key is costly to hash
        note = ""
        if want in ("auto", "c"):
            if checked:
                if want == "c":
                    raise ValueError("simulate: SimConfig(checked=True) checks array indices in the Numba loop; "
                                     "backend='c' has no such checks (use backend='numba' or 'auto')")
                note = "SimConfig(checked=True): index checks are Numba's"
            else:
                try:
                    runner = c_runner(prepared.plan, every=every, record=rec.columns, bounds=bnd.columns)
                except (TranslationError, CompilerError) as err:
                    if want == "c":
                        raise type(err)(f"simulate(backend='c'): {err}") from None
                    note = f"not the C loop: {err}"

        def numba() -> CompiledLoop:
            return compiled_runner(prepared.plan, every=every, record=rec.columns, bounds=bnd.columns,
                                   checked=checked)

        if runner is None:
            runner = numba().with_note(note) if note else numba()
        elif want == "auto":  # built later: where the build or the load fails, Numba's loop runs
            runner = auto_loop(runner, numba)
        runners[key] = runner
    return runner


def compile_loop(prepared: Prepared) -> bool:
    """Compile (or load from the disk cache) the loop of ``prepared`` without running it.

    Returns whether anything had to be done (``False``: this process had it already).
    """
    if prepared.backend == "numpy":
        return False
    runner = loop_of(prepared)
    if runner.ready:
        return False
    runner.compile(*prepared.arrays.args())
    return True


def _cached_plan(diagram: Diagram, integrator: str) -> Plan:
    """The diagram's plan, built once per diagram and integrator (a diagram's structure never changes)."""
    plans = plans_of(diagram)
    if integrator not in plans:
        plans[integrator] = make_plan(diagram, integrator)
    return plans[integrator]


#: Seeds are 63-bit: the engine stores them as int64, and a larger one would wrap to a negative number.
SEED_RANGE = (0, 2**63 - 1)


def _check_seeds(seed: Any) -> np.ndarray:
    """``seed`` as an int64 array (0-d or 1-d), or the error naming the allowed range."""
    lo, hi = SEED_RANGE
    if type(seed) is int and lo <= seed <= hi:  # the common case, checked without NumPy
        return np.asarray(seed, dtype=np.int64)
    try:
        seeds = np.asarray(seed)
    except ValueError:  # a ragged list
        seeds = np.asarray(None)
    values = seeds.ravel().tolist()  # Python ints (any size), floats, ... as given
    if is_boolean(seed) or seeds.ndim > 1 or not all(type(v) is int and lo <= v <= hi for v in values):
        raise ValueError(f"simulate: seed={seed!r} must be an integer in [{lo}, 2**63 - 1] or a 1-D array of them "
                         "(one per run)")
    return np.array(values, dtype=np.int64).reshape(seeds.shape)


def _sample_periods(plan: Plan, dt: float) -> tuple[np.ndarray, np.ndarray]:
    key, cache = dt, plan.memo.periods
    if key not in cache:
        MS = np.ones(len(plan.slots), dtype=np.int64)
        TAU = np.zeros(len(plan.slots))
        for s, b in zip(plan.slots, plan.blocks):
            if s.kind == BlockKind.DISCRETE:
                MS[s.index] = multiple_of(b.sample_period, dt, what=f"sample_period of block '{b.name}'")
                TAU[s.index] = b.sample_period
        cache[key] = (MS, TAU)
    return cache[key]


def _cached_recording(plan: Plan, record, diagram: Diagram | None = None) -> _Recording:
    key, cache = record, plan.memo.recordings
    if key not in cache:
        cache[key] = _Recording(*_recording(plan, record, diagram))
    return cache[key]


def _batch_size(plan: Plan, params: DiagramParams, x0: Mapping[str, Any], seeds: np.ndarray):
    sizes: dict[str, int] = {}
    pb = params.batch_size
    if pb is not None:
        sizes["params"] = pb
    paths = {b.name for b in plan.blocks}
    for key, v in x0.items():
        hit = split_path(key, paths)  # (block path, "" or "x.state"); unknown keys are reported by prepare
        if hit is None:
            continue
        nd = np.ndim(v)
        if not hit[1] and nd == 2:
            sizes[f"x0[{key!r}]"] = np.shape(v)[0]
        elif hit[1] and nd == 1:
            sizes[f"x0[{key!r}]"] = np.shape(v)[0]
    if seeds.ndim == 1:
        sizes["seed"] = len(seeds)
    if len(set(sizes.values())) > 1:
        raise ValueError("simulate: batch lengths differ: " + ", ".join(f"{k} has {n}" for k, n in sizes.items()))
    if not sizes:
        return 1, False
    return next(iter(sizes.values())), True


def _n_log(n: int, dec: int) -> int:
    """Recorded samples: k = 0, d, 2d, ... and k = n (t = T), also when d does not divide n."""
    return n // dec + 1 + (n % dec != 0)


def _memory_limit(config: SimConfig) -> float:
    return float(config.memory_limit) if config.memory_limit is not None else _half_the_machine()


@functools.cache
def _half_the_machine() -> float:
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: no estimate of the machine
        return math.inf


def _gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB" if nbytes >= 2**27 else f"{nbytes / 2**20:.3g} MiB"


def _check_memory(B: int, nlog: int, rec: _Recording, config: SimConfig) -> None:
    """Refuse a recording larger than the limit, with the figure and what to change."""
    need = 8.0 * B * nlog * rec.ncol
    limit = _memory_limit(config)
    if need <= limit:
        return
    widest = sorted(zip(rec.widths, (n for _, n in rec.names)), reverse=True)[:3]
    raise MemoryError(
        f"simulate: recording {B} runs x {nlog} samples x {rec.ncol} values needs {_gib(need)}, more than the "
        f"limit of {_gib(limit)} ({'SimConfig.memory_limit' if config.memory_limit else 'half of this machine'}'s "
        f"memory); record fewer signals (SimConfig(record=[...]); recorded now: {', '.join(n for _, n in widest)}"
        f"{', ...' if len(rec.names) > 3 else ''}), fewer "
        f"samples (SimConfig(decimation={max(2, math.ceil(config.decimation * need / limit))})), or split the batch")


def _signal_table(plan: Plan, diagram: Diagram | None):
    """Every recordable output ``{name: sig indices}`` and state ``{name: (kind, index)}``; internal states."""
    memo = plan.memo
    if memo.signals is None:
        outputs, states, internal = {}, {}, set()
        for s, b in zip(plan.slots, plan.blocks):
            outs, names = block_signals(b.name, b)
            at = s.y[0]
            for name, w in outs.items():
                outputs[name] = list(range(at, at + w))
                at += w
            if s.watched:
                states.update({name: (s.kind, s.x[0] + j) for j, name in enumerate(names)})
                if getattr(b, "internal_states", False):
                    internal.update(names)
        memo.signals = (outputs, states, internal)
    return memo.signals


@dataclasses.dataclass(frozen=True)
class _Bounds:
    """The values SimConfig.bounds names, flattened: name, array, index and range per checked value."""

    names: tuple[str, ...]
    lo: np.ndarray
    hi: np.ndarray
    arr: np.ndarray
    idx: np.ndarray

    @property
    def columns(self) -> tuple[tuple[str, int], ...]:
        return tuple((("sig", "xc", "xd")[int(a)], int(q)) for a, q in zip(self.arr, self.idx))


def _cached_bounds(plan: Plan, bounds, diagram: Diagram) -> _Bounds:
    key, cache = bounds, plan.memo.bounds
    if key not in cache:
        outputs, states, _ = _signal_table(plan, diagram)
        aliases = diagram.aliases
        names, lo, hi, arr, idx = [], [], [], [], []
        for name, a, b in bounds or ():
            target = f"{aliases[name].block}.{aliases[name].port}" if name in aliases else name
            if target in outputs:
                where = [(0, q) for q in outputs[target]]
                if name in aliases:  # a subsystem port selects components of the leaf output
                    where = where[aliases[name].start:aliases[name].stop]
            elif target in states:
                kind, q = states[target]
                where = [(1 if kind == "continuous" else 2, q)]
            else:
                raise KeyError(f"SimConfig.bounds: unknown signal {name!r}; bounds name outputs 'block.port' "
                               f"({sorted(outputs)[:6]}...), states 'block.x.state' or subsystem ports")
            for j, (ar, q) in enumerate(where):
                names.append(name if len(where) == 1 else f"{name}[{j}]")
                lo.append(a)
                hi.append(b)
                arr.append(ar)
                idx.append(q)
        i64 = lambda v: np.array(v, dtype=np.int64)  # noqa: E731
        cache[key] = _Bounds(tuple(names), np.array(lo, dtype=float), np.array(hi, dtype=float), i64(arr), i64(idx))
    return cache[key]


def _recording(plan: Plan, record, diagram: Diagram | None = None):
    """Names and flat indices of the recorded outputs and states.

    ``record`` names outputs ``"path.port"``, states ``"path.x.state"``, block or
    subsystem paths (everything under them) and subsystem output ports (the
    leaf output they select is recorded; :class:`SimResult` resolves the port).
    By default every output and state is recorded except engine-internal
    states (a noise generator's key and counter, ``Block.internal_states``),
    which are recorded only when named.
    """
    aliases = diagram.aliases if diagram is not None else {}
    groups = diagram.subsystems if diagram is not None else {}
    outputs, states, internal = _signal_table(plan, diagram)
    if record is None:
        wanted = list(outputs) + [k for k in states if k not in internal]
    else:
        wanted = []
        for name in record:
            if name in outputs or name in states:
                wanted.append(name)
            elif name in aliases:
                wanted.append(f"{aliases[name].block}.{aliases[name].port}")
            elif name in groups or any(b.name == name for b in plan.blocks):
                # everything under the path (a leaf block has no children, so this is its own signals)
                wanted += [k for k in list(outputs) + list(states) if k.startswith(f"{name}.") and k not in internal]
            else:
                raise KeyError(f"SimConfig.record: unknown signal {name!r}; outputs are {sorted(outputs)}, "
                               f"states are named 'block.x.state', subsystem ports {sorted(aliases)}")
        wanted = list(dict.fromkeys(wanted))
    rsig, rxc, rxd, names, widths = [], [], [], [], []
    for name in wanted:
        if name in outputs:
            rsig += outputs[name]
            names.append(("sig", name))
            widths.append(len(outputs[name]))
    for name in wanted:
        if name in states:
            kind, idx = states[name]
            (rxc if kind == "continuous" else rxd).append(idx)
    for name in wanted:
        if name in states and states[name][0] == "continuous":
            names.append(("xc", name))
            widths.append(1)
    for name in wanted:
        if name in states and states[name][0] != "continuous":
            names.append(("xd", name))
            widths.append(1)
    as_idx = lambda v: np.array(v, dtype=np.int64)  # noqa: E731
    return names, as_idx(rsig), as_idx(rxc), as_idx(rxd), widths


@dataclasses.dataclass(frozen=True)
class _Recording:
    """What the loop records: (kind, name) per signal, widths, and the flat indices it copies."""

    names: list
    rsig: np.ndarray
    rxc: np.ndarray
    rxd: np.ndarray
    widths: list

    @property
    def ncol(self) -> int:
        return len(self.rsig) + len(self.rxc) + len(self.rxd)

    @property
    def columns(self) -> tuple[tuple[str, int], ...]:
        """``(array, index)`` of every recorded column, in order (the loop writes them with literal indices)."""
        return tuple([("sig", int(q)) for q in self.rsig] + [("xc", int(q)) for q in self.rxc]
                     + [("xd", int(q)) for q in self.rxd])


def assemble(prepared: Prepared) -> SimResult:
    """Step 3 of :func:`simulate`: the :class:`SimResult` of an executed batch."""
    p = prepared
    plan, grid, config, REC, STAT = p.plan, p.grid, p.config, p.arrays.REC, p.arrays.STAT
    bnd = _cached_bounds(plan, config.bounds, p.diagram)
    signals = {}
    col = 0
    for (_, name), w in zip(p.record.names, p.record.widths):
        v = REC[:, :, col:col + w]
        signals[name] = v[..., 0] if w == 1 else v
        col += w
    codes = STAT[:, 0].astype(np.int64)
    status = np.array([STATUS_MESSAGES[c] for c in range(len(STATUS_MESSAGES))])[codes]
    messages = status.astype(object)
    for i in np.flatnonzero(codes == 1):
        k, b = int(STAT[i, 1]), int(STAT[i, 2])
        messages[i] = (f"diverged: non-finite value in block '{plan.blocks[b].name}' at "
                       f"t = {k * grid.dt:.10g} s (step {k})"
                       + ("" if config.checked else "; if the block is new, SimConfig(checked=True) checks every "
                                                    "array index its kernels use"))
    for i in np.flatnonzero(codes == 2):
        k, j, v = int(STAT[i, 1]), int(STAT[i, 2]), STAT[i, 3]
        messages[i] = (f"out_of_bounds: {bnd.names[j]} = {v:.6g} left [{bnd.lo[j]:g}, {bnd.hi[j]:g}] at "
                       f"t = {k * grid.dt:.10g} s (step {k})")
    messages = messages.astype(str)
    if not p.batched:
        signals = {k: v[0] for k, v in signals.items()}
        status, messages = status[0], messages[0]
    meta = {"dt": grid.dt, "T": grid.T, "n": grid.n, "decimation": config.decimation,
            "integrator": config.integrator, "backend": p.loop.backend if p.loop is not None else p.backend,
            **_structure_meta(plan, p.diagram),
            "seeds": p.seeds.tolist()}
    note = p.loop.note if p.loop is not None else ""
    if note:
        meta["backend_note"] = note
    time = np.arange(REC.shape[1]) * config.decimation * grid.dt
    if grid.n % config.decimation:
        time[-1] = grid.T  # the last sample is t = T, closer to its predecessor than the decimation
    return SimResult(time, signals, status, messages, p.params, meta)


def _structure_meta(plan: Plan, diagram: Diagram) -> dict:
    """The result metadata that depends only on the diagram (built once per plan; copied per result)."""
    memo = plan.memo
    if memo.meta is None:
        discrete = [b for b in plan.blocks if b.kind == BlockKind.DISCRETE]
        memo.meta = {
            "sample_periods": {b.name: b.sample_period for b in discrete},
            "discretizations": {b.name: b.discretization for b in discrete if b.discretization is not None},
            "laws": {b.name: b.law for b in discrete if b.law is not None},
            "label_offsets": {b.name: b.label_offset for b in discrete if b.label_offset},
            "blocks": {b.name: b.label() for b in plan.blocks},
            "connections": {f"{d}.{p}": str(s) for (d, p), s in diagram.connections.items()},
            "aliases": {k: str(s) for k, s in diagram.aliases.items()},
            "units": diagram.signal_units(),
            "dims": diagram.signal_dims(),
            "versions": {"slidingmode": __version__, "numpy": np.__version__, "numba": numba.__version__},
        }
    return {k: dict(v) for k, v in memo.meta.items()}  # each result owns its dicts
