"""Compile the loops of scenarios ahead of their runs, in parallel processes (``slidingmode warmup``).

A loop is compiled once per structure and machine and then served by the
on-disk cache (:mod:`slidingmode.engine._cache`), so a lab that sets up many
machines or a Dask cluster, or a ``reproduce`` on a machine with several
cores, can pay the compilation up front and in parallel: every distinct loop
of the named scenarios is compiled once, each in one worker process (a C loop
on a thread of this process: its compiler runs as a process of its own).
Cases of the same structure share one loop and are compiled once.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

from slidingmode.engine import loop_of
from slidingmode.scenarios._registry import PreparedScenario, get_scenario, list_scenarios, prepare_scenario

__all__ = ["WarmEntry", "warmup", "default_workers"]


@dataclasses.dataclass(frozen=True)
class WarmEntry:
    """One distinct loop: the scenario cases it runs, whether it was compiled here, and the seconds it took.

    ``compiled`` is ``False`` when the loop came from the disk cache (an earlier process compiled it).
    """

    cases: tuple[tuple[str, str], ...]  # (scenario id, case)
    compiled: bool
    seconds: float
    backend: str = "numba"  # who built it: "c" (the system C compiler) or "numba"


def default_workers() -> int:
    """Worker processes for compiling: one per CPU this process may use, at most 8."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    return max(1, min(n, 8))


def _compile_task(scenario: str, case: str, quick: bool) -> tuple[bool, float]:
    """In a worker: build one case and compile (or load) its loop; no run."""
    t0 = time.perf_counter()
    compiled = prepare_scenario(scenario, cases=[case], quick=quick).compile_case(case)
    return compiled, time.perf_counter() - t0


def warmup(names: Sequence[str] | None = None, *, quick: bool = False, workers: int | None = None,
           progress: Callable[[WarmEntry], None] | None = None,
           prepared: Sequence[PreparedScenario] | None = None) -> list[WarmEntry]:
    """Compile every distinct loop of the named scenarios (default: all), ``workers`` at a time.

    Parameters
    ----------
    names : sequence of str, optional
        Scenario ids; default every registered scenario.
    quick : bool
        The loops of the quick grids (a sample period equal to the grid's step
        is a loop of its own, so the quick and full grids may differ).
    workers : int, optional
        Worker processes (default :func:`default_workers`); ``1`` compiles in this process.
    progress : callable, optional
        Called with each :class:`WarmEntry` as it completes.
    prepared : sequence of PreparedScenario, optional
        Scenarios already built by the caller (instead of ``names`` and ``quick``). Worker processes
        rebuild each case from its scenario id and grid kind (the registered case), so parallel warm-up
        serves registered runs; ``workers=1`` compiles the given scenarios as they are.

    Returns
    -------
    list of WarmEntry
        One per distinct loop, in completion order.

    Raises
    ------
    KeyError, ValueError, TypeError
        An unknown scenario or a case that cannot be built (before any compilation).
    """
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"warmup: workers={workers!r} must be an integer >= 1")
    if prepared is None:
        specs = [get_scenario(n) for n in names] if names else list_scenarios()
        prepared = [prepare_scenario(spec, quick=quick) for spec in specs]
    groups: dict[int, list[tuple[str, str]]] = {}  # one entry per distinct loop (same structure, same loop)
    first: dict[int, tuple[PreparedScenario, str, Any]] = {}  # the case that compiles it, its loop (any backend)
    for prep in prepared:
        for case in prep.cases:
            engine_prep = prep.engine_prepared(case)
            loop = loop_of(engine_prep)
            if id(loop) not in first:
                first[id(loop)] = (prep, case, loop)
                loop.load(*engine_prep.arrays.args())  # from the disk cache, if an earlier process compiled it
            groups.setdefault(id(loop), []).append((prep.spec.id, case))
    out: list[WarmEntry] = []

    def done(entry: WarmEntry) -> None:
        out.append(entry)
        if progress is not None:
            progress(entry)

    todo, c_todo = [], []
    for key, cases in groups.items():
        if first[key][2].ready:
            done(WarmEntry(tuple(cases), False, 0.0, first[key][2].backend))
        else:
            (c_todo if first[key][2].backend == "c" else todo).append(key)
    if c_todo:  # C loops: the compiler is a process of its own, so threads of this process build them in parallel

        def build(key: int) -> WarmEntry:
            t0 = time.perf_counter()
            first[key][2].compile()  # auto: Numba's loop where the C one does not build
            return WarmEntry(tuple(groups[key]), True, time.perf_counter() - t0, first[key][2].backend)

        with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
            for fut in concurrent.futures.as_completed([pool.submit(build, key) for key in c_todo]):
                done(fut.result())
    if workers == 1 or len(todo) <= 1:  # here, from the scenarios as the caller built them
        for key in todo:
            prep, case, _ = first[key]
            t0 = time.perf_counter()
            done(WarmEntry(tuple(groups[key]), prep.compile_case(case), time.perf_counter() - t0))
        return out
    # a worker rebuilds its case from the scenario id and grid kind: the registered case, as reproduce runs it
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: no threads or Numba state inherited
    with concurrent.futures.ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx) as pool:
        futures = {pool.submit(_compile_task, first[key][0].spec.id, first[key][1], first[key][0].quick): key
                   for key in todo}
        for fut in concurrent.futures.as_completed(futures):
            done(WarmEntry(tuple(groups[futures[fut]]), *fut.result()))
    return out
