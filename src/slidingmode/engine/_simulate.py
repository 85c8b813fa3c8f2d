"""``simulate``: the engine's front door."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numba
import numpy as np

from slidingmode._version import __version__
from slidingmode.diagram import Diagram, DiagramParams
from slidingmode.engine._codegen import compiled_runner
from slidingmode.engine._grid import Grid, SimConfig, multiple_of
from slidingmode.engine._plan import Plan, make_plan
from slidingmode.engine._reference import run_reference
from slidingmode.params import fields_of
from slidingmode.results import STATUS_MESSAGES, SimResult

__all__ = ["simulate", "BACKENDS"]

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
    params = diagram.params if params is None else params
    if not isinstance(params, DiagramParams):
        raise TypeError(f"simulate: params must be DiagramParams (diagram.params.with_values(...)), "
                        f"got {type(params).__name__}")
    plan = make_plan(diagram, config.integrator)
    x0 = dict(x0 or {})
    seeds = np.asarray(seed)
    if seeds.ndim > 1 or not np.issubdtype(seeds.dtype, np.integer) or np.any(seeds < 0):
        raise ValueError(f"simulate: seed={seed!r} must be a non-negative integer or a 1-D array of them")
    B, batched = _batch_size(plan, params, x0, seeds)
    dt, n = grid.dt, grid.n

    MS = np.ones(len(plan.slots), dtype=np.int64)
    TAU = np.zeros(len(plan.slots))
    for s, b in zip(plan.slots, plan.blocks):
        if s.kind == "discrete":
            MS[s.index] = multiple_of(b.sample_period, dt, what=f"sample_period of block '{b.name}'")
            TAU[s.index] = b.sample_period

    run_seeds = np.broadcast_to(seeds, (B,)).astype(np.int64)
    P = np.zeros((B, plan.npar))
    X0C = np.zeros((B, plan.nxc))
    X0D = np.zeros((B, plan.nxd))
    apps = [(ev, name) for ev in diagram.events for name in dict.fromkeys(k.split(".")[0] for k in ev.set)]
    slot_of = {s.name: s for s in plan.slots}
    EVOFF = np.array([slot_of[b].p[0] for _, b in apps], dtype=np.int64)
    EVLEN = np.array([slot_of[b].p[1] - slot_of[b].p[0] for _, b in apps], dtype=np.int64)
    EVVOFF = np.concatenate([[0], np.cumsum(EVLEN)[:-1]]).astype(np.int64) if apps else np.zeros(0, np.int64)
    EVSTEP = np.zeros((B, len(apps)), dtype=np.int64)
    EVV = np.zeros((B, int(EVLEN.sum())))
    used: list[dict] = []
    for i in range(B):
        blocks_i, times_i, sets_i = params.run(i if batched else None)
        for s, b in zip(plan.slots, plan.blocks):
            P[i, s.p[0]:s.p[1]] = _packed(b, blocks_i[b.name], s.p[1] - s.p[0])
            x = _initial_state(b, blocks_i[b.name], x0, i if batched else None, int(run_seeds[i]))
            (X0C if s.kind == "continuous" else X0D)[i, s.x[0]:s.x[1]] = x
        _event_data(diagram, plan, slot_of, blocks_i, times_i, sets_i, apps, i, grid, EVSTEP, EVV, EVVOFF)
        used.append(_params_record(blocks_i, times_i, sets_i))
    unknown = set(x0) - {b.name for b in plan.blocks} - {
        f"{b.name}.x.{st}" for b in plan.blocks for st in b.states}
    if unknown:
        raise KeyError(f"simulate: x0 names unknown blocks or states {sorted(unknown)}")

    names, RSIG, RXC, RXD, widths = _recording(plan, config.record)
    nlog = n // config.decimation + 1
    REC = np.zeros((B, nlog, len(RSIG) + len(RXC) + len(RXD)))
    STAT = np.zeros((B, 3))
    STAT[:, 0] = -1.0
    args = (P, X0C, X0D, EVSTEP, EVOFF, EVLEN, EVVOFF, EVV, n, dt, MS, TAU, config.decimation,
            RSIG, RXC, RXD, REC, STAT)
    if backend == "numba":
        runner = compiled_runner(plan)
        threads = min(config.threads or numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS)
        if B == 1 or threads == 1:
            runner(*args, parallel=False)
        else:
            old = numba.get_num_threads()
            numba.set_num_threads(threads)
            try:
                runner(*args, parallel=True)
            finally:
                numba.set_num_threads(old)
    else:
        run_reference(plan, *args)
    return _result(plan, diagram, grid, config, backend, batched, names, widths, REC, STAT, used,
                   run_seeds, nlog)


def _batch_size(plan: Plan, params: DiagramParams, x0: Mapping[str, Any], seeds: np.ndarray):
    sizes: dict[str, int] = {}
    pb = params.batch_size
    if pb is not None:
        sizes["params"] = pb
    for key, v in x0.items():
        name = key.split(".")[0]
        block = next((b for b in plan.blocks if b.name == name), None)
        if block is None:
            continue
        nd = np.ndim(v)
        if "." not in key and nd == 2:
            sizes[f"x0[{key!r}]"] = np.shape(v)[0]
        elif "." in key and nd == 1:
            sizes[f"x0[{key!r}]"] = np.shape(v)[0]
    if seeds.ndim == 1:
        sizes["seed"] = len(seeds)
    if len(set(sizes.values())) > 1:
        raise ValueError("simulate: batch lengths differ: " + ", ".join(f"{k} has {n}" for k, n in sizes.items()))
    if not sizes:
        return 1, False
    return next(iter(sizes.values())), True


def _packed(block, params, size: int) -> np.ndarray:
    block.check_params(params)
    v = np.asarray(block.pack(params), dtype=float)
    if v.shape != (size,):
        raise ValueError(f"block '{block.name}': packed parameters have {v.size} values, the diagram's "
                         f"structure has {size} (array parameters must keep their shape across runs)")
    return v


def _initial_state(block, params, x0: Mapping[str, Any], i: int | None, seed: int) -> np.ndarray:
    nx = len(block.states)
    x = np.array(block.initial_state(params), dtype=float).reshape(nx) if nx else np.zeros(0)
    if block.name in x0:
        v = np.asarray(x0[block.name], dtype=float)
        v = v[i] if (i is not None and v.ndim == 2) else v
        if v.shape != (nx,):
            raise ValueError(f"simulate: x0[{block.name!r}] has shape {np.shape(x0[block.name])}; "
                             f"block '{block.name}' has {nx} states {block.states[:8]}")
        x = v.copy()
    for j, st in enumerate(block.states):
        key = f"{block.name}.x.{st}"
        if key in x0:
            v = np.asarray(x0[key], dtype=float)
            x[j] = v[i] if (i is not None and v.ndim == 1) else v
    if getattr(block, "uses_seed", False):
        given = [k for k in x0 if k == block.name or k.startswith(f"{block.name}.x.")]
        if given:
            raise ValueError(f"simulate: x0 sets {given} but block '{block.name}' ({type(block).__name__}) "
                             "starts from the run's seed; pass seed=... instead")
        x = block.seeded_state(seed)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"simulate: initial state of block '{block.name}' is not finite: {x}")
    return x


def _event_data(diagram, plan, slot_of, blocks_i, times_i, sets_i, apps, i, grid, EVSTEP, EVV, EVVOFF) -> None:
    """Per run: step of every event and the packed parameters each event leaves behind."""
    current = dict(blocks_i)
    order = sorted(range(len(diagram.events)), key=lambda e: (times_i[diagram.events[e].name], e))
    after: dict[tuple[str, str], np.ndarray] = {}
    steps: dict[str, int] = {}
    for e in order:
        ev = diagram.events[e]
        t = times_i[ev.name]
        if t > grid.T:
            raise ValueError(f"Event '{ev.name}': at={t!r} s is after the end of the grid T={grid.T!r} s")
        steps[ev.name] = multiple_of(t, grid.dt, what=f"Event '{ev.name}' time at")
        per_block: dict[str, dict[str, Any]] = {}
        for key, v in sets_i.get(ev.name, {}).items():
            bname, fname = key.split(".")
            per_block.setdefault(bname, {})[fname] = v
        for bname, fields in per_block.items():
            try:
                current[bname] = dataclasses.replace(current[bname], **fields)
            except (ValueError, TypeError) as err:
                raise type(err)(f"Event '{ev.name}': {err}") from None
            slot = slot_of[bname]
            after[(ev.name, bname)] = _packed(plan.blocks[slot.index], current[bname], slot.p[1] - slot.p[0])
    for j, (ev, bname) in enumerate(apps):
        EVSTEP[i, j] = steps[ev.name]
        v = after[(ev.name, bname)]
        EVV[i, EVVOFF[j]:EVVOFF[j] + v.size] = v


def _params_record(blocks_i, times_i, sets_i) -> dict:
    """Field values of run i: ``block.field`` at t = 0, ``event.at`` and ``event.set.block.field``."""
    rec = {f"{b}.{f.name}": _plain(getattr(p, f.name)) for b, p in blocks_i.items() for f in fields_of(type(p))}
    rec.update({f"{e}.at": t for e, t in times_i.items()})
    rec.update({f"{e}.set.{k}": _plain(v) for e, values in sets_i.items() for k, v in values.items()})
    return rec


def _plain(v: Any) -> Any:
    return v.tolist() if isinstance(v, np.ndarray) else v


def _recording(plan: Plan, record):
    """Names and flat indices of the recorded outputs and states."""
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
            elif any(b.name == name for b in plan.blocks):
                wanted += [k for k in list(outputs) + list(states) if k.split(".")[0] == name]
            else:
                raise KeyError(f"SimConfig.record: unknown signal {name!r}; outputs are {sorted(outputs)}, "
                               f"states are named 'block.x.state'")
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


def _result(plan, diagram, grid, config, backend, batched, names, widths, REC, STAT, used, seeds, nlog):
    signals = {}
    col = 0
    for (_, name), w in zip(names, widths):
        v = REC[:, :, col:col + w]
        signals[name] = v[..., 0] if w == 1 else v
        col += w
    status = np.array([STATUS_MESSAGES[int(c)] for c in STAT[:, 0]])
    messages = []
    for c, k, b in STAT:
        if int(c) == 1:
            messages.append(f"diverged: non-finite value in block '{plan.blocks[int(b)].name}' at "
                            f"t = {int(k) * grid.dt:.10g} s (step {int(k)})")
        else:
            messages.append("ok")
    messages = np.array(messages)
    if not batched:
        signals = {k: v[0] for k, v in signals.items()}
        status, messages = status[0], messages[0]
    meta = {
        "dt": grid.dt, "T": grid.T, "n": grid.n, "decimation": config.decimation,
        "integrator": config.integrator, "backend": backend,
        "sample_periods": {b.name: b.sample_period for b in plan.blocks if b.kind == "discrete"},
        "discretizations": {b.name: b.discretization for b in plan.blocks if b.kind == "discrete"},
        "label_offsets": {b.name: b.label_offset for b in plan.blocks if b.kind == "discrete" and b.label_offset},
        "blocks": {b.name: b.label() for b in plan.blocks},
        "connections": {f"{d}.{p}": str(s) for (d, p), s in diagram.connections.items()},
        "seeds": seeds.tolist(),
        "versions": {"slidingmode": __version__, "numpy": np.__version__, "numba": numba.__version__},
    }
    time = np.arange(nlog) * config.decimation * grid.dt
    return SimResult(time, signals, status, messages, used, meta)
