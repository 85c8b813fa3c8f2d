"""Parameter sweeps of a scenario case: grids and Monte Carlo, in chunks, locally or on Dask, into a store.

A sweep runs one case of a registered scenario over a grid of parameter
values (``grid={"exc.ctrl.alpha": np.linspace(5, 40, 8)}``) and/or ``N``
Monte-Carlo samples per grid point with perturbed parameters
(``perturb={"exc.diff.L": ("rel", 0.1)}``: uniform within ±10 %). Keys are the
scenario's build parameters (``"Ts"``) or diagram parameters by dotted path
(``"exc.ctrl.alpha"``), validated like ``slidingmode run --set``.

The runs are cut into chunks; each chunk is one engine batch (one
:func:`~slidingmode.engine.simulate` call, parallel over its runs): diagram
parameters vary within a batch, build parameters split the runs into groups
that never share a chunk. Per run, the scenario's checks are evaluated (their
values are the metrics, keyed by :func:`metric_key` of the check name) plus
any ``FUNC:SIGNAL`` metrics. Locally the chunks run one after the other
across the cores; with a ``dask.distributed.Client`` they are Dask tasks
(the ``dist`` extra). Each finished chunk is written to the store at once
(one NetCDF file per chunk, atomically renamed into place), so a killed
worker loses nothing (Dask reruns its chunk, the store keeps one file per
chunk) and an interrupted sweep resumes with only the missing chunks.

Seeds: the perturbations are drawn from ``numpy.random.default_rng(seed)``;
the noise seed of a run is ``seed + sample`` (every grid point sees the same
noise for the same sample: common random numbers across the grid).

The result is an ``xarray.Dataset`` (the ``io`` extra) with one dimension per
grid key (coordinates: its values) and ``sample`` for Monte Carlo; variables:
each metric, ``status`` (0 ok, 1 not: diverged or out of bounds), ``passed`` (every check in its
band), ``seed``, ``run`` (flat run index) and ``perturbed:KEY`` (the drawn
values).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import re
import time
import unicodedata
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._plain import json_default, plain
from slidingmode._store import existing_store
from slidingmode._version import __version__
from slidingmode.engine import Grid, simulate
from slidingmode.results import ScenarioInfo
from slidingmode.scenarios import ScenarioSpec, case_checks, get_scenario, prepare_scenario, split_overrides

__all__ = ["sweep", "plan_sweep", "SweepPlan", "SweepStore", "SweepError", "SweepWarning", "ChunkTask", "run_chunk",
           "run_chunks", "half_width", "metric_key", "connect", "describe", "SIGNAL_METRICS"]

STORE_FORMAT = "slidingmode-sweep/1"
DEFAULT_CHUNK = 64

#: Signal metrics ``FUNC:SIGNAL`` (optionally ``FUNC:SIGNAL@T0``: over t >= T0 only).
SIGNAL_METRICS: dict[str, Callable[[np.ndarray], float]] = {
    "max": np.max, "min": np.min, "maxabs": lambda v: np.max(np.abs(v)), "mean": np.mean,
    "rms": lambda v: np.sqrt(np.mean(np.square(v))), "final": lambda v: v[-1], "ptp": np.ptp,
}


class SweepWarning(UserWarning):
    """Something in a sweep store was set aside and redone (a damaged or foreign chunk file)."""


class SweepError(ValueError):
    """A sweep set up wrongly (bad grid syntax, unknown metric, a store of another sweep)."""


#: Most runs in one sweep (split larger sweeps into several stores).
MAX_RUNS = 10_000_000


# -- values -------------------------------------------------------------------------------------------------------

def half_width(key: str, text: str) -> tuple[str, float]:
    """A perturbation amount as text: ``"10%"`` -> ``("rel", 0.1)``, ``"0.05"`` -> ``("abs", 0.05)``.

    >>> half_width("kick", "10%"), half_width("kick", "0.05")
    (('rel', 0.1), ('abs', 0.05))
    """
    spec = text.strip()
    rel = spec.endswith("%")
    try:
        amount = float(spec[:-1] if rel else spec)
    except ValueError:
        amount = math.nan
    if not math.isfinite(amount) or amount < 0:
        raise SweepError(f"--perturb expects KEY=P% or KEY=HALF_WIDTH with a number >= 0, got {key}={text!r}")
    return ("rel", amount / 100.0) if rel else ("abs", amount)


@functools.lru_cache(maxsize=4096)
def metric_key(name: str) -> str:
    """A check name as a variable name: ASCII letters, digits and ``_`` (Greek letters spelled out).

    Examples
    --------
    >>> metric_key("max |δ − δ*| for t >= 1.5 s")
    'max_delta_delta_for_t_1_5_s'
    >>> metric_key("peak-to-peak E_fd")
    'peak_to_peak_e_fd'
    """
    out = []
    for ch in name:
        if ch.isascii() and ch.isalnum():
            out.append(ch.lower())
        elif unicodedata.category(ch).startswith("L"):
            out.append("_" + unicodedata.name(ch, "x").split()[-1].lower() + "_")
        else:
            out.append("_")
    return re.sub(r"_+", "_", "".join(out)).strip("_") or "metric"


# -- the plan ----------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class ChunkTask:
    """What a worker needs to run one chunk (picklable; the scenario is looked up by id in the worker)."""

    index: int
    scenario: str
    case: str
    build: dict[str, Any]  # build parameters of this chunk (fixed + swept/perturbed build values)
    columns: dict[str, np.ndarray]  # diagram parameters by dotted path, one row per run
    fixed: dict[str, Any]  # diagram parameters shared by every run
    runs: np.ndarray  # flat run indices
    seeds: np.ndarray
    grid: Grid
    metrics: tuple[str, ...] | None
    signals: tuple[str, ...]
    threads: int | None = None
    record: tuple[str, ...] | None = None


@dataclasses.dataclass(frozen=True, eq=False)
class SweepPlan:
    """A sweep resolved into runs and chunks (from :func:`plan_sweep`); the same inputs give the same plan."""

    spec: Any
    case: str
    axes: dict[str, list]
    monte_carlo: int | None
    perturb: dict[str, tuple[str, float]]
    params: dict[str, Any]
    metrics: tuple[str, ...] | None
    signals: tuple[str, ...]
    seed: int
    grid: Grid
    quick: bool
    chunk: int
    values: dict[str, list]  # per swept/perturbed key, the value of every run (flat order)
    seeds: np.ndarray
    chunks: list[np.ndarray]  # flat run indices per chunk
    record: tuple[str, ...] | None = None  # recorded signals (None: the scenario's own choice)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.axes.values()) + ((self.monte_carlo,) if self.monte_carlo else ())

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(self.axes) + (("sample",) if self.monte_carlo else ())

    @property
    def n_runs(self) -> int:
        return int(np.prod(self.shape))

    def fingerprint(self) -> dict[str, Any]:
        """JSON-ready description: a store holds one sweep, resumed only with an equal fingerprint."""
        return json.loads(json.dumps({
            "scenario": self.spec.id, "case": self.case, "grid": self.axes, "monte_carlo": self.monte_carlo,
            "perturb": {k: list(v) for k, v in self.perturb.items()}, "params": self.params,
            "metrics": list(self.metrics) if self.metrics is not None else None, "signals": list(self.signals),
            "seed": self.seed, "dt": self.grid.dt, "T": self.grid.T, "quick": self.quick, "chunk": self.chunk,
            "record": list(self.record) if self.record is not None else None,
            "n_chunks": len(self.chunks), "slidingmode": __version__}, default=json_default))

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.fingerprint(), sort_keys=True).encode()).hexdigest()[:16]

    def task(self, i: int, *, threads: int | None = None) -> ChunkTask:
        """The task of chunk ``i``."""
        runs = self.chunks[i]
        build_keys, diagram_keys = split_overrides(self.values)
        fixed_build, fixed_diagram = split_overrides(self.params)
        build = {**fixed_build, **{k: plain(self.values[k][runs[0]]) for k in build_keys}}
        columns = {k: np.asarray([self.values[k][r] for r in runs], dtype=float) for k in diagram_keys}
        return ChunkTask(i, self.spec.id, self.case, build, columns, fixed_diagram, np.asarray(runs),
                         self.seeds[runs], self.grid, self.metrics, self.signals, threads, self.record)


def plan_sweep(scenario: str, grid: Mapping[str, Sequence] | None = None, *, monte_carlo: int | None = None,
               perturb: Mapping[str, tuple[str, float]] | None = None, params: Mapping[str, Any] | None = None,
               case: str | None = None, metrics: Sequence[str] | None = None, signals: Sequence[str] = (),
               seed: int = 0, quick: bool = False, duration: float | None = None, dt: float | None = None,
               chunk: int | None = None, record: Sequence[str] | None = None) -> SweepPlan:
    """Resolve and validate a sweep (see :func:`sweep` for the parameters) without running it.

    The case is built once with the first grid point and with every grid value
    of each key, so an unknown key, a value the parameter metadata rejects or
    a sample period off the grid raises here, before any run.
    """
    spec = get_scenario(scenario)
    case = case or next(iter(spec.cases))
    if case not in spec.cases:
        raise KeyError(f"scenario {spec.id} has no case {case!r}; cases: {list(spec.cases)}")
    axes = {k: list(v) for k, v in (grid or {}).items()}
    for k, v in axes.items():
        if not v:
            raise SweepError(f"grid key {k!r} has no values")
    perturb = {k: _perturbation(k, v) for k, v in (perturb or {}).items()}
    params = dict(params or {})
    if monte_carlo is not None and (not isinstance(monte_carlo, int) or monte_carlo < 1):
        raise SweepError(f"monte_carlo={monte_carlo!r} must be an integer >= 1")
    if perturb and not monte_carlo:
        raise SweepError("--perturb needs --monte-carlo N (the number of random samples per grid point)")
    if not axes and not monte_carlo:
        raise SweepError("a sweep needs at least one --grid KEY=START:STOP:NUM or --monte-carlo N")
    both = sorted(set(axes) & set(params))
    if both:
        raise SweepError(f"{both} are both swept (--grid) and fixed (--set)")
    chunk = DEFAULT_CHUNK if chunk is None else chunk
    if not isinstance(chunk, int) or chunk < 1:
        raise SweepError(f"chunk={chunk!r} must be an integer >= 1")
    base = spec.quick_grid if quick else spec.grid
    run_grid = Grid(dt=base.dt if dt is None else dt, T=base.T if duration is None else duration)

    # the case with the first value of every key: names checked before anything else is built
    first = {**params, **{k: v[0] for k, v in axes.items()}}
    prep = prepare_scenario(spec, first, cases=[case], grid=run_grid)
    diagram, _, dparams = prep.diagrams[case]
    if dparams.batch_size is not None:  # a list in a fixed value would be paired off with the grid's runs
        listed = sorted(k for k, v in params.items() if "." in k and np.ndim(v) > np.ndim(dparams[k][0]))
        raise SweepError(f"fixed values {listed or list(params)} hold {dparams.batch_size} values; a fixed value "
                         "(--set) is one value for every run: sweep several values with --grid KEY=v1,v2")
    _check_names(spec, case, diagram, dparams, perturb, metrics, run_grid)
    values, sample = _run_values(axes, monte_carlo, perturb, seed, lambda k: dparams[k] if "." in k
                                 else prep.params[case][k])
    seeds = (int(seed) + sample).astype(np.int64)
    n = len(seeds)

    # chunks: runs grouped by their build parameters (one build per group), at most `chunk` runs each;
    # every group is built and its diagram values checked (batched) before any run
    build_keys, diagram_keys = split_overrides({k: None for k in values})
    groups: dict[str, list[int]] = {}
    for r in range(n):
        key = json.dumps({k: values[k][r] for k in build_keys}, sort_keys=True, default=json_default)
        groups.setdefault(key, []).append(r)
    for key, runs in groups.items():
        g = prepare_scenario(spec, {**params, **json.loads(key)}, cases=[case], grid=run_grid) if build_keys \
            else prep
        if diagram_keys:
            try:
                g.diagrams[case][2].with_values({k: np.asarray([values[k][r] for r in runs], dtype=float)
                                                 for k in diagram_keys})
            except (KeyError, ValueError, TypeError) as err:
                msg = err.args[0] if err.args else str(err)
                raise type(err)(f"scenario {spec.id}, case {case!r}: {msg}") from None
    chunks = [np.asarray(g[i:i + chunk]) for g in groups.values() for i in range(0, len(g), chunk)]
    return SweepPlan(spec, case, axes, monte_carlo, perturb, params, tuple(metrics) if metrics else None,
                     tuple(signals), int(seed), run_grid, bool(quick), chunk, values, seeds, chunks,
                     None if record is None else tuple(dict.fromkeys([*record, *signals])))


def _check_names(spec: ScenarioSpec, case: str, diagram, dparams, perturb: dict, metrics, run_grid: Grid) -> None:
    """The perturbed parameters and the signal metrics name what the built case has."""
    for k in perturb:
        if "." in k:
            dparams.split(k)  # raises naming the blocks
        elif k not in spec.defaults:
            raise KeyError(f"scenario {spec.id}: unknown parameter {k!r} in --perturb; known: "
                           f"{', '.join(sorted(spec.defaults))}")
    for m in metrics or ():
        if ":" in m:
            _, sig, start = _signal_metric(m)
            if start >= run_grid.T:
                raise SweepError(f"metric {m!r}: its window starts at {start:g} s, at or after the end of the run "
                                 f"(T = {run_grid.T:g} s): every run would store NaN")
            if sig not in diagram.signal_names():
                raise SweepError(f"metric {m!r}: no signal {sig!r} in case {case!r}; signals: "
                                 f"{sorted(diagram.signal_names())[:12]} ...")


def _run_values(axes: dict[str, list], monte_carlo: int | None, perturb: dict, seed: int,
                nominal_of) -> tuple[dict[str, list], np.ndarray]:
    """Every run's swept and perturbed values, in C order over (axes..., sample), and its sample number;
    ``nominal_of(key)`` is the case's value of a perturbed key that is not swept."""
    shape = tuple(len(v) for v in axes.values()) + ((monte_carlo,) if monte_carlo else ())
    n = math.prod(shape)
    if n > MAX_RUNS:
        raise SweepError(f"the sweep has {n:,} runs ({' x '.join(map(str, shape))}); at most {MAX_RUNS:,} in one "
                         "sweep: split it into several stores")
    index = np.indices(shape).reshape(len(shape), n)
    values: dict[str, list] = {}
    for j, (k, vals) in enumerate(axes.items()):
        values[k] = [vals[i] for i in index[j]]
    sample = index[-1] if monte_carlo else np.zeros(n, dtype=int)
    rng = np.random.default_rng(seed)
    for k, (kind, amount) in sorted(perturb.items()):
        if k in values:
            nominal = [np.asarray(v, dtype=float) for v in values[k]]
        else:
            v0 = nominal_of(k)
            try:
                v0 = np.asarray(v0, dtype=float)
            except (TypeError, ValueError):
                raise SweepError(f"--perturb {k}: its value {v0!r} is not numeric") from None
            nominal = [v0] * n
        u = rng.uniform(-1.0, 1.0, size=(n, *np.shape(nominal[0])))
        drawn = [nom * (1.0 + amount * u[i]) if kind == "rel" else nom + amount * u[i]
                 for i, nom in enumerate(nominal)]
        values[k] = [float(d) if np.ndim(d) == 0 else d.tolist() for d in drawn]
    return values, sample


def _perturbation(key: str, v: Any) -> tuple[str, float]:
    """``"10%"``, ``"0.05"`` or ``("rel" | "abs", amount)`` as ``(kind, amount)``."""
    if isinstance(v, str):
        return half_width(key, v)
    try:
        kind, amount = v
        amount = float(amount)
    except (TypeError, ValueError):
        kind, amount = None, math.nan
    if kind not in ("rel", "abs") or not amount >= 0:
        raise SweepError(f"perturb[{key!r}]={v!r}: expected 'P%', 'HALF_WIDTH' or ('rel' or 'abs', amount >= 0)")
    return kind, amount


def _signal_metric(m: str) -> tuple[str, str, float]:
    func, _, rest = m.partition(":")
    sig, _, t0 = rest.partition("@")
    if func not in SIGNAL_METRICS or not sig:
        raise SweepError(f"metric {m!r}: expected FUNC:SIGNAL[@T0] with FUNC in {sorted(SIGNAL_METRICS)}, "
                         "or a check key")
    try:
        start = float(t0) if t0 else -math.inf
    except ValueError:
        raise SweepError(f"metric {m!r}: T0 after '@' must be a number of seconds") from None
    return func, sig, start


# -- running a chunk ---------------------------------------------------------------------------------------------

_BUILT: dict[str, tuple] = {}  # per process: (scenario, case, build, grid) -> prepared case (plan cache reuse)


def _prepared(task: ChunkTask):
    key = json.dumps([task.scenario, task.case, task.build, task.grid.dt, task.grid.T], sort_keys=True,
                     default=json_default)
    hit = _BUILT.get(key)
    if hit is None:
        prep = prepare_scenario(task.scenario, {**task.build, **task.fixed}, cases=[task.case], grid=task.grid)
        hit = (prep.spec, *prep.diagrams[task.case], prep.params[task.case])
        if len(_BUILT) >= 8:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = hit
    return hit


def run_chunk(task: ChunkTask) -> dict[str, Any]:
    """Simulate one chunk as one batch and evaluate the metrics of each run.

    Returns a mapping of flat arrays over the chunk's runs: ``run``, ``seed``,
    ``status`` (0 ok, 1 not ok), ``passed``, one array per metric (a check's
    value) with ``passed:<metric>`` beside each check (1 passed, 0 failed, NaN
    where it did not apply), one per requested signal, plus ``_checks`` (metric
    key -> check name, unit, note).
    """
    import dataclasses as dc

    spec, diagram, x0, dparams, build = _prepared(task)
    if task.columns:
        dparams = dparams.with_values(task.columns)
    config = spec.config if task.threads is None else dc.replace(spec.config, threads=task.threads)
    if task.record is not None:
        config = dc.replace(config, record=task.record)
    res = simulate(diagram, x0, grid=task.grid, params=dparams, config=config, seed=task.seeds)
    res.meta.update(ScenarioInfo(spec.id, task.case, dict(build)).to_meta())
    b = len(task.runs)
    out: dict[str, Any] = {"run": np.asarray(task.runs, dtype=np.int64), "seed": np.asarray(task.seeds),
                           "status": (np.asarray(res.status) != "ok").astype(np.int8)}
    values: dict[str, np.ndarray] = {}
    info: dict[str, list[str]] = {}
    passed = np.ones(b, dtype=np.int8)
    wanted = task.metrics
    available: set[str] = set()
    for i in range(b):
        run = res.run(i)
        for chk in case_checks(spec, run).values():
            key = metric_key(chk.name)
            available.add(key)
            if not chk.passed:
                passed[i] = 0
            if wanted is not None and key not in wanted:
                continue
            values.setdefault(key, np.full(b, np.nan))[i] = chk.value
            values.setdefault(f"passed:{key}", np.full(b, np.nan))[i] = float(chk.passed)  # NaN: did not apply
            info.setdefault(key, [chk.name, chk.unit, chk.note])
        for m in wanted or ():
            if ":" not in m:
                continue
            func, sig, start = _signal_metric(m)
            v = np.asarray(run[sig], dtype=float)
            sel = run.time >= start
            values.setdefault(m, np.full(b, np.nan))[i] = float(SIGNAL_METRICS[func](v[sel])) if sel.any() \
                else math.nan
            info.setdefault(m, [m, "", f"{func} of {sig} over t >= {start:g} s"])
    passed[out["status"] != 0] = 0
    out["passed"] = passed
    out.update(values)
    for s in task.signals:
        out[f"signal:{s}"] = np.asarray(res[s], dtype=float)
    unknown = [m for m in wanted or () if ":" not in m and m not in available]
    if unknown:
        raise SweepError(f"metric {unknown[0]!r} is not a check of {spec.id} case {task.case!r} on this grid; its "
                         f"checks: {sorted(available)}; or use FUNC:SIGNAL with FUNC in {sorted(SIGNAL_METRICS)}")
    out["_checks"] = info
    out["_time"] = np.asarray(res.time)
    return out


# -- the store ---------------------------------------------------------------------------------------------------

def _xarray():
    try:
        import xarray as xr
    except ImportError:
        raise ImportError("sweep results are xarray Datasets: pip install 'slidingmode[io]' "
                          "(or 'slidingmode[dist]' for Dask)") from None
    return xr


class SweepStore:
    """A folder holding one sweep: ``index.json`` (the plan's fingerprint) and ``chunks/chunk-NNNNNN.nc``.

    Each chunk is written to a temporary name and renamed into place, so a chunk
    file is either complete or absent; :meth:`missing` lists the chunks still
    to run. ``path=None`` keeps the chunks in memory.
    """

    def __init__(self, path: str | Path | None, plan: SweepPlan) -> None:
        self.path = None if path is None else Path(path)
        self.plan = plan
        self._memory: dict[int, dict[str, Any]] = {}
        self._checked: dict[int, tuple[int, int]] = {}  # chunk -> (mtime_ns, size) of the file found valid

    @classmethod
    def open(cls, path: str | Path | None, plan: SweepPlan, *, resume: bool = False) -> SweepStore:
        """Create the store for ``plan`` at ``path``, or reopen it with ``resume`` (the same sweep only)."""
        _xarray()
        store = cls(path, plan)
        if path is None:
            return store
        path = Path(path)
        index = path / "index.json"
        fp = plan.fingerprint()
        if existing_store(path, fmt=STORE_FORMAT, plan=fp, resume=resume, what="sweep", error=SweepError):
            for tmp in (path / "chunks").glob(".chunk-*.tmp"):  # a write cut short by the interruption
                tmp.unlink(missing_ok=True)
            return store
        try:
            (path / "chunks").mkdir(parents=True, exist_ok=True)
            tmp = index.with_suffix(".tmp")
            tmp.write_text(json.dumps({"format": STORE_FORMAT, "plan": fp, "digest": plan.digest(),
                                       "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}, indent=1))
            os.replace(tmp, index)
        except OSError as err:
            raise OSError(f"cannot write the sweep store '{path}': {err.strerror or err}") from None
        return store

    def discard_if_empty(self) -> None:
        """Remove a store that holds no chunk yet (a sweep refused at its first chunk leaves no trace)."""
        if self.path is None or self.done():
            return
        for f in (self.path / "chunks").glob(".chunk-*.tmp"):
            f.unlink(missing_ok=True)
        (self.path / "index.json").unlink(missing_ok=True)
        for d in (self.path / "chunks", self.path):
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()

    def chunk_path(self, i: int) -> Path:
        return self.path / "chunks" / f"chunk-{i:06d}.nc"

    def done(self) -> set[int]:
        """The chunks in the store; a chunk file that is unreadable, truncated or written by another sweep
        (its fingerprint differs) is set aside as ``<name>.bad`` with a warning naming it, and run again."""
        if self.path is None:
            return set(self._memory)
        out = set()
        for i in range(len(self.plan.chunks)):
            path = self.chunk_path(i)
            if not path.exists():
                continue
            st = path.stat()
            if self._checked.get(i) == (st.st_mtime_ns, st.st_size):  # read once, unless the file changed
                out.add(i)
                continue
            why = self._invalid(i)
            if why is None:
                self._checked[i] = (st.st_mtime_ns, st.st_size)
                out.add(i)
                continue
            bad = path.with_name(path.name + ".bad")
            os.replace(path, bad)
            warnings.warn(f"sweep store {self.path}: chunk {i} ({path.name}) {why}; kept as {bad.name}, "
                          "running it again", SweepWarning, stacklevel=2)
        return out

    def _invalid(self, i: int) -> str | None:
        """Why chunk file ``i`` cannot be used, or ``None``."""
        xr = _xarray()
        try:
            with xr.open_dataset(self.chunk_path(i), engine="scipy") as ds:
                digest, chunk, runs = ds.attrs.get("sweep"), ds.attrs.get("chunk"), ds["run"].values
        except Exception as err:  # noqa: BLE001 - any reason a file does not read is a reason to redo it
            return f"cannot be read ({type(err).__name__}: {err})"
        if digest != self.plan.digest() or chunk is None or int(chunk) != i:
            return "belongs to another sweep (its fingerprint differs)"
        if not np.array_equal(runs, self.plan.chunks[i]):
            return "holds other runs than planned"
        return None

    def missing(self) -> list[int]:
        """The chunks not yet in the store, in order."""
        done = self.done()
        return [i for i in range(len(self.plan.chunks)) if i not in done]

    def write(self, i: int, data: Mapping[str, Any]) -> None:
        """Store chunk ``i`` (from :func:`run_chunk`); written once, a second copy of it is ignored."""
        runs = np.asarray(data["run"])
        if not np.array_equal(runs, self.plan.chunks[i]):
            raise RuntimeError(f"chunk {i}: its runs {runs[:4]}... are not the planned ones")
        if self.path is None:
            self._memory.setdefault(i, dict(data))
            return
        final = self.chunk_path(i)
        if final.exists():
            return
        ds = _chunk_dataset(data)
        ds.attrs.update(sweep=self.plan.digest(), chunk=int(i))  # checked on --resume (done())
        tmp = final.with_name(f".{final.name}.{os.getpid()}.tmp")
        ds.to_netcdf(tmp, engine="scipy")
        os.replace(tmp, final)

    def _chunk(self, i: int) -> dict[str, Any]:
        if self.path is None:
            return self._memory[i]
        xr = _xarray()
        with xr.open_dataset(self.chunk_path(i), engine="scipy") as ds:
            ds = ds.load()
        out = {k: ds[k].values for k in ds.data_vars}
        out["run"] = ds["run"].values
        out["_checks"] = json.loads(ds.attrs.get("checks", "{}"))
        if "time" in ds.coords:
            out["_time"] = ds["time"].values
        return out

    def load(self):
        """Every chunk joined into the sweep's ``xarray.Dataset`` (raises if chunks are missing).

        A complete store on disk also gets ``result.nc``, the joined Dataset as one NetCDF file.
        """
        missing = self.missing()
        if missing:
            raise SweepError(f"store {self.path}: {len(missing)} of {len(self.plan.chunks)} chunks missing "
                             f"(first: {missing[0]}); run again with --resume")
        ds = assemble(self.plan, [self._chunk(i) for i in range(len(self.plan.chunks))])
        if self.path is not None and not (self.path / "result.nc").exists():
            tmp = self.path / f".result.nc.{os.getpid()}.tmp"
            ds.to_netcdf(tmp, engine="scipy")
            os.replace(tmp, self.path / "result.nc")
        return ds


def _chunk_dataset(data: Mapping[str, Any]):
    xr = _xarray()
    arrays, coords = {}, {"run": np.asarray(data["run"])}
    if "_time" in data and any(k.startswith("signal:") for k in data):
        coords["time"] = np.asarray(data["_time"])
    for k, v in data.items():
        if k.startswith("_") or k == "run":
            continue
        v = np.asarray(v)
        dims = ("run",) + (("time",) if k.startswith("signal:") else ()) + tuple(
            f"{k}:component" for _ in range(v.ndim - (2 if k.startswith("signal:") else 1)))
        arrays[k] = (dims, v)
    return xr.Dataset(arrays, coords=coords, attrs={"checks": json.dumps(data.get("_checks", {}))})


def assemble(plan: SweepPlan, parts: Sequence[Mapping[str, Any]]):
    """Join chunk results into a Dataset indexed by the swept parameters (and ``sample``)."""
    xr = _xarray()
    n = plan.n_runs
    runs = np.concatenate([np.asarray(p["run"]) for p in parts])
    if runs.size != n or not np.array_equal(np.sort(runs), np.arange(n)):
        raise RuntimeError(f"sweep chunks hold runs {runs.size} (unique {np.unique(runs).size}), expected "
                           f"each of the {n} runs once")
    order = np.argsort(runs)
    info: dict[str, list[str]] = {}
    for p in parts:
        for k, v in p.get("_checks", {}).items():
            info.setdefault(k, list(v))
    keys = list(dict.fromkeys(k for p in parts for k in p if not k.startswith("_") and k != "run"))
    shape, dims = plan.shape, plan.dims
    data = {}
    for k in keys:
        cols = []
        for p in parts:
            if k in p:
                cols.append(np.asarray(p[k]))
            else:  # a check that did not apply to any run of this chunk
                cols.append(np.full(len(p["run"]), np.nan))
        v = np.concatenate(cols)[order]
        extra = v.shape[1:]
        vdims = dims + (("time",) if k.startswith("signal:") else ()) + tuple(
            f"{k}:component" for _ in range(len(extra) - (1 if k.startswith("signal:") else 0)))
        data[k] = (vdims, v.reshape(shape + extra))
        if k in info:
            data[k] += ({"long_name": info[k][0], "units": info[k][1], "note": info[k][2]},)
    data["run"] = (dims, np.arange(n).reshape(shape))
    for k, (kind, amount) in plan.perturb.items():
        v = np.asarray(plan.values[k], dtype=float)
        extra = v.shape[1:]
        data[f"perturbed:{k}"] = (dims + tuple(f"{k}:component" for _ in extra), v.reshape(shape + extra),
                                  {"distribution": f"uniform, {'relative' if kind == 'rel' else 'absolute'} "
                                                   f"half-width {amount:g}"})
    coords: dict[str, Any] = {k: np.asarray(v) for k, v in plan.axes.items()}
    if plan.monte_carlo:
        coords["sample"] = np.arange(plan.monte_carlo)
    times = [p["_time"] for p in parts if "_time" in p]
    if any(k.startswith("signal:") for k in keys) and times:
        coords["time"] = np.asarray(times[0])
    attrs = {"scenario": plan.spec.id, "case": plan.case, "seed": plan.seed, "dt": plan.grid.dt, "T": plan.grid.T,
             "params": json.dumps(plan.params, default=json_default), "slidingmode": __version__,
             "n_chunks": len(plan.chunks)}
    return xr.Dataset(data, coords=coords, attrs=attrs)


# -- running -----------------------------------------------------------------------------------------------------

def connect(scheduler: str | None = None, workers: int | None = None):
    """``(client, cluster)``: a Client of ``scheduler``, or of a new LocalCluster of ``workers`` processes.

    ``(None, None)`` when neither is given (the local path, no Dask). Needs the
    ``dist`` extra.
    """
    if scheduler is None and workers is None:
        return None, None
    cpus = os.cpu_count() or 1
    if workers is not None and not 1 <= workers <= 4 * cpus:  # more processes than cores only queue and leak
        raise ValueError(f"--workers {workers}: must be in 1..{4 * cpus} on this machine of {cpus} CPUs "
                         "(one worker per core is the fastest)")
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ImportError("sweeps on Dask need dask.distributed: pip install 'slidingmode[dist]'") from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as err:
            raise OSError(f"cannot reach the Dask scheduler at {scheduler!r}: {err}") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster


def _worker_threads(client) -> int | None:
    """Numba threads per chunk on a cluster: the cores of this machine shared by the workers of a local one."""
    try:
        info = client.scheduler_info()["workers"]
    except Exception:  # noqa: BLE001 - an unusual client: let the engine decide
        return None
    hosts = [w.get("host") for w in info.values()]
    if hosts and all(h in ("127.0.0.1", "localhost") for h in hosts):
        return max(1, (os.cpu_count() or 1) // max(1, len(hosts)))
    return None


def run_chunks(plan: SweepPlan, store: SweepStore, todo: Sequence[int] | None = None, *, client=None,
               on_chunk: Callable[[int], None] | None = None) -> list[int]:
    """Run chunks ``todo`` (default: the missing ones) and write each to ``store`` as it finishes.

    Locally one after the other (each a parallel batch); with a Dask ``client``
    as tasks (a task lost with its worker is rerun by Dask; the store keeps
    the first copy of a chunk). Returns the chunks computed.
    """
    todo = store.missing() if todo is None else list(todo)
    if client is None:
        for i in todo:
            store.write(i, run_chunk(plan.task(i)))
            if on_chunk is not None:
                on_chunk(i)
        return todo
    from dask.distributed import as_completed

    threads = _worker_threads(client)
    digest = plan.digest()
    futures = {client.submit(run_chunk, plan.task(i, threads=threads), key=f"slidingmode-sweep-{digest}-{i}",
                             pure=False): i for i in todo}
    for fut in as_completed(list(futures)):
        i = futures[fut]
        store.write(i, fut.result())
        fut.release()
        if on_chunk is not None:
            on_chunk(i)
    return todo


def sweep(scenario: str, grid: Mapping[str, Sequence] | None = None, *, monte_carlo: int | None = None,
          perturb: Mapping[str, Any] | None = None, params: Mapping[str, Any] | None = None,
          case: str | None = None, metrics: Sequence[str] | None = None, signals: Sequence[str] = (),
          seed: int = 0, quick: bool = False, duration: float | None = None, dt: float | None = None,
          chunk: int | None = None, record: Sequence[str] | None = None, client=None,
          store: str | Path | None = None, resume: bool = False, on_chunk: Callable[[int], None] | None = None):
    """Sweep one case of a scenario over a parameter grid and/or Monte-Carlo samples.

    Parameters
    ----------
    scenario : str
        A registered scenario id.
    grid : mapping of str to sequence, optional
        Swept keys (build parameter names or dotted diagram-parameter paths) and their values.
    monte_carlo : int, optional
        Random samples per grid point (dimension ``sample``).
    perturb : mapping, optional
        Key -> ``("rel", 0.1)`` (uniform within ±10 % of its value), ``("abs", h)`` (± h) or the
        strings ``"10%"`` / ``"0.05"``. Needs ``monte_carlo``.
    params : mapping, optional
        Fixed overrides (as ``run_scenario``'s ``params``).
    case : str, optional
        The case swept (default: the scenario's first).
    metrics : sequence of str, optional
        Check keys (:func:`metric_key` of the check names) and ``FUNC:SIGNAL[@T0]`` metrics to keep
        (default: every check).
    signals : sequence of str
        Recorded signals to keep per run (dimension ``time`` added).
    seed : int
        Seed of the perturbations; run noise seeds are ``seed + sample``.
    quick, duration, dt
        The scenario's quick grid; a duration and engine step replacing the grid's.
    chunk : int, optional
        Runs per chunk (one engine batch; default 64).
    record : sequence of str, optional
        The signals the engine records (default: the scenario's choice); fewer signals, less memory
        per chunk. The checks read what they need: record at least that.
    client : dask.distributed.Client, optional
        Run the chunks as Dask tasks on this client's cluster.
    store : path, optional
        Write each chunk to this store folder as it finishes (default: in memory).
    resume : bool
        Reopen an existing store of the same sweep and run only its missing chunks.
    on_chunk : callable, optional
        Called with each chunk index once it is stored.

    Returns
    -------
    xarray.Dataset
        Metrics (and signals) per run over the dimensions of the swept keys (and ``sample``).

    Examples
    --------
    E_fd chatters between E_fd* ± alpha once the loop slides, so its peak-to-peak over 2 s is 2 alpha:

    >>> ds = sweep("smib3-cl", {"exc.ctrl.alpha": [10.0, 20.0]}, duration=2.0, chunk=2)
    >>> ds["peak_to_peak_e_fd"].values.round(6).tolist(), ds["status"].values.tolist()
    ([20.0, 40.0], [0, 0])
    """
    plan = plan_sweep(scenario, grid, monte_carlo=monte_carlo, perturb=perturb, params=params, case=case,
                      metrics=metrics, signals=signals, seed=seed, quick=quick, duration=duration, dt=dt,
                      chunk=chunk, record=record)
    st = SweepStore.open(store, plan, resume=resume)
    run_chunks(plan, st, client=client, on_chunk=on_chunk)
    return st.load()


def describe(ds) -> str:
    """A short text summary of a sweep Dataset: per metric min / median / max over the runs, and pass rate."""
    lines = [f"dims: {dict(ds.sizes)}"]
    for k, v in ds.data_vars.items():
        if k in ("run", "seed", "status", "passed") or k.startswith(("signal:", "perturbed:", "passed:")):
            continue
        vals = np.asarray(v.values, dtype=float).ravel()
        fin = vals[np.isfinite(vals)]
        if fin.size:
            lines.append(f"{k}: min {fin.min():.4g}, median {np.median(fin):.4g}, max {fin.max():.4g} "
                         f"{v.attrs.get('units', '')} ({fin.size} runs)".rstrip())
    lines.append(f"passed: {int(ds['passed'].values.sum())} of {ds['passed'].size} runs")
    for k, v in ds.data_vars.items():  # which checks failed, and in how many runs
        if k.startswith("passed:"):
            flags = np.asarray(v.values, dtype=float).ravel()
            failed = int(np.sum(flags == 0.0))
            if failed:
                lines.append(f"failed: {k[len('passed:'):]} in {failed} of {int(np.sum(np.isfinite(flags)))} runs")
    return "\n".join(lines)
