"""``simulate``: the engine's front door."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numba
import numpy as np

from slidingmode._paths import split_path
from slidingmode._version import __version__
from slidingmode.diagram import Diagram, DiagramParams
from slidingmode.engine._codegen import compiled_runner
from slidingmode.engine._grid import Grid, SimConfig, multiple_of
from slidingmode.engine._plan import Plan, make_plan
from slidingmode.engine._prepare import RunArrays, prepare_arrays
from slidingmode.engine._reference import run_reference
from slidingmode.results import STATUS_MESSAGES, RunParams, SimResult

__all__ = ["simulate", "prepare", "execute", "assemble", "Prepared", "BACKENDS"]

BACKENDS = ("numba", "numpy")


def simulate(diagram: Diagram, x0: Mapping[str, Any] | None = None, *, grid: Grid,
             params: DiagramParams | None = None, config: SimConfig = SimConfig(),
             seed: int | Any = 0, backend: str = "numba") -> SimResult:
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
    backend : {"numba", "numpy"}
        ``"numba"``: the fused compiled loop (parallel over the batch);
        ``"numpy"``: the reference Python interpreter (slow; for checking).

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
    prepared = prepare(diagram, x0, grid=grid, params=params, config=config, seed=seed, backend=backend)
    execute(prepared)
    return assemble(prepared)


@dataclasses.dataclass
class Prepared:
    """Everything one ``execute`` needs and ``assemble`` reads back: the plan, the run arrays, the record."""

    diagram: Diagram
    plan: Plan
    grid: Grid
    config: SimConfig
    backend: str
    batched: bool
    arrays: RunArrays
    record: _Recording
    params: RunParams
    seeds: np.ndarray


def prepare(diagram: Diagram, x0: Mapping[str, Any] | None = None, *, grid: Grid,
            params: DiagramParams | None = None, config: SimConfig = SimConfig(),
            seed: int | Any = 0, backend: str = "numba") -> Prepared:
    """Step 1 of :func:`simulate`: validate and pack a batch into the compiled loop's arrays (no run)."""
    params = diagram.params if params is None else params
    if not isinstance(params, DiagramParams):
        raise TypeError(f"simulate: params must be DiagramParams (diagram.params.with_values(...)), "
                        f"got {type(params).__name__}")
    plan = _cached_plan(diagram, config.integrator)
    x0 = dict(x0 or {})
    seeds = np.asarray(seed)
    if not (type(seed) is int and seed >= 0) and (  # noqa: E721 - the common case, checked without NumPy
            seeds.ndim > 1 or not np.issubdtype(seeds.dtype, np.integer) or np.any(seeds < 0)):
        raise ValueError(f"simulate: seed={seed!r} must be a non-negative integer or a 1-D array of them")
    B, batched = _batch_size(plan, params, x0, seeds)
    MS, TAU = _sample_periods(plan, grid.dt)
    P, X0C, X0D, (EVSTEP, EVOFF, EVLEN, EVVOFF, EVV), used = prepare_arrays(
        diagram, plan, params, x0, seeds, B, grid)
    rec = _cached_recording(plan, config.record, diagram)
    nlog = grid.n // config.decimation + 1
    STAT = np.zeros((B, 3))
    STAT[:, 0] = -1.0
    arrays = RunArrays(P, X0C, X0D, EVSTEP, EVOFF, EVLEN, EVVOFF, EVV, grid.n, grid.dt, MS, TAU,
                       config.decimation, rec.rsig, rec.rxc, rec.rxd, np.zeros((B, nlog, rec.ncol)), STAT)
    run_seeds = np.full(B, int(seeds), dtype=np.int64) if seeds.ndim == 0 else seeds.astype(np.int64)
    return Prepared(diagram, plan, grid, config, backend, batched, arrays, rec, used, run_seeds)


def execute(prepared: Prepared) -> None:
    """Step 2 of :func:`simulate`: run the compiled loop (or the reference interpreter) in place."""
    args = prepared.arrays.args()
    if prepared.backend == "numpy":
        run_reference(prepared.plan, *args)
        return
    a, rec = prepared.arrays, prepared.record
    every = frozenset(int(j) for j in np.flatnonzero(a.MS == 1) if prepared.plan.slots[j].kind == "discrete")
    runners = prepared.plan.__dict__.setdefault("_runners", {})
    key = (every, id(rec))
    runner = runners.get(key)
    if runner is None:  # looked up once per plan, sampling and recording (the structure key is costly to hash)
        runner = runners[key] = compiled_runner(prepared.plan, every=every, record=rec.columns)
    B = prepared.arrays.P.shape[0]
    threads = min(prepared.config.threads or numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS)
    if B == 1 or threads == 1:
        runner(*args, parallel=False)
        return
    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        runner(*args, parallel=True)
    finally:
        numba.set_num_threads(old)


def _cached_plan(diagram: Diagram, integrator: str) -> Plan:
    """The diagram's plan, built once per diagram and integrator (a diagram's structure never changes)."""
    plans = diagram.__dict__.setdefault("_plans", {})
    if integrator not in plans:
        plans[integrator] = make_plan(diagram, integrator)
    return plans[integrator]


def _sample_periods(plan: Plan, dt: float) -> tuple[np.ndarray, np.ndarray]:
    key = ("_sample_periods", dt)
    cache = plan.__dict__.setdefault("_memo", {})
    if key not in cache:
        MS = np.ones(len(plan.slots), dtype=np.int64)
        TAU = np.zeros(len(plan.slots))
        for s, b in zip(plan.slots, plan.blocks):
            if s.kind == "discrete":
                MS[s.index] = multiple_of(b.sample_period, dt, what=f"sample_period of block '{b.name}'")
                TAU[s.index] = b.sample_period
        cache[key] = (MS, TAU)
    return cache[key]


def _cached_recording(plan: Plan, record, diagram: Diagram | None = None) -> _Recording:
    cache = plan.__dict__.setdefault("_memo", {})
    key = ("_recording", record)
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


def _recording(plan: Plan, record, diagram: Diagram | None = None):
    """Names and flat indices of the recorded outputs and states.

    ``record`` names outputs ``"path.port"``, states ``"path.x.state"``, block or
    subsystem paths (everything under them) and subsystem output ports (the
    leaf output they select is recorded; :class:`SimResult` resolves the port).
    """
    aliases = diagram.aliases if diagram is not None else {}
    groups = diagram.subsystems if diagram is not None else {}
    outputs = {}
    states = {}
    for s, b in zip(plan.slots, plan.blocks):
        at = s.y[0]
        for port, w in b.outputs.items():
            outputs[f"{b.name}.{port}"] = list(range(at, at + w))
            at += w
        if s.kind == "continuous" or getattr(b, "record_states", True):
            for j, st in enumerate(b.states):
                states[f"{b.name}.x.{st}"] = (s.kind, s.x[0] + j)
    if record is None:
        wanted = list(outputs) + list(states)
    else:
        wanted = []
        for name in record:
            if name in outputs or name in states:
                wanted.append(name)
            elif name in aliases:
                wanted.append(f"{aliases[name].block}.{aliases[name].port}")
            elif name in groups or any(b.name == name for b in plan.blocks):
                # everything under the path (a leaf block has no children, so this is its own signals)
                wanted += [k for k in list(outputs) + list(states) if k.startswith(f"{name}.")]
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
    p, a = prepared, prepared.arrays
    return _result(p.plan, p.diagram, p.grid, p.config, p.backend, p.batched, p.record.names, p.record.widths,
                   a.REC, a.STAT, p.params, p.seeds, a.REC.shape[1])


def _structure_meta(plan: Plan, diagram: Diagram) -> dict:
    """The result metadata that depends only on the diagram (built once per plan; copied per result)."""
    memo = plan.__dict__.setdefault("_memo", {})
    if "meta" not in memo:
        discrete = [b for b in plan.blocks if b.kind == "discrete"]
        memo["meta"] = {
            "sample_periods": {b.name: b.sample_period for b in discrete},
            "discretizations": {b.name: b.discretization for b in discrete if b.discretization is not None},
            "laws": {b.name: b.law for b in discrete if b.law is not None},
            "label_offsets": {b.name: b.label_offset for b in discrete if b.label_offset},
            "blocks": {b.name: b.label() for b in plan.blocks},
            "connections": {f"{d}.{p}": str(s) for (d, p), s in diagram.connections.items()},
            "aliases": {k: str(s) for k, s in diagram.aliases.items()},
            "versions": {"slidingmode": __version__, "numpy": np.__version__, "numba": numba.__version__},
        }
    return {k: dict(v) for k, v in memo["meta"].items()}  # each result owns its dicts


def _result(plan, diagram, grid, config, backend, batched, names, widths, REC, STAT, used, seeds, nlog):
    signals = {}
    col = 0
    for (_, name), w in zip(names, widths):
        v = REC[:, :, col:col + w]
        signals[name] = v[..., 0] if w == 1 else v
        col += w
    codes = STAT[:, 0].astype(np.int64)
    status = np.array([STATUS_MESSAGES[c] for c in range(len(STATUS_MESSAGES))])[codes]
    messages = status.astype(object)
    for i in np.flatnonzero(codes == 1):
        k, b = int(STAT[i, 1]), int(STAT[i, 2])
        messages[i] = (f"diverged: non-finite value in block '{plan.blocks[b].name}' at "
                       f"t = {k * grid.dt:.10g} s (step {k})")
    messages = messages.astype(str)
    if not batched:
        signals = {k: v[0] for k, v in signals.items()}
        status, messages = status[0], messages[0]
    meta = {"dt": grid.dt, "T": grid.T, "n": grid.n, "decimation": config.decimation,
            "integrator": config.integrator, "backend": backend, **_structure_meta(plan, diagram),
            "seeds": seeds.tolist()}
    time = np.arange(nlog) * config.decimation * grid.dt
    return SimResult(time, signals, status, messages, used, meta)
