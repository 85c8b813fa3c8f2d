"""Registered scenarios: versioned, multi-case specs that reproduce the chapter's figures.

A scenario is a figure, not one run: a :class:`ScenarioSpec` names a family of
diagrams (its ``build`` function), the cases the figure compares (each a set of
``build`` keyword arguments), a figure function over the case results and the
checks the scenario claims. :func:`run_scenario` resolves and validates the
parameters of every case, builds every diagram before simulating any, runs them
and returns a :class:`ScenarioResult`.

The defaults are written once, in the signature of ``build``; a case lists only
what it changes, and the checks read the parameters they test from the result
(``SimResult.params``, ``SimResult.scenario.params``), so a changed
default moves the bands with it.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._paths import split_path
from slidingmode._plain import plain
from slidingmode.blocks import DiscreteBlock
from slidingmode.diagram import Diagram
from slidingmode.engine import BACKENDS, Grid, Prepared, SimConfig, compile_loop, prepare, simulate
from slidingmode.engine._grid import multiple_of
from slidingmode.params import is_boolean
from slidingmode.results import ScenarioInfo, SimResult

__all__ = ["Check", "ScenarioSpec", "ScenarioResult", "PreparedScenario", "register", "get_scenario",
           "list_scenarios", "run_scenario", "prepare_scenario", "split_overrides", "case_checks", "evaluate_checks",
           "build_defaults", "Skip", "horizon"]

_CASE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]*$")


@dataclasses.dataclass(frozen=True)
class Check:
    """One claim of a scenario: a measured value and the band it must lie in.

    Attributes
    ----------
    name : str
        What is measured, e.g. ``"peak-to-peak E_fd"``.
    value : float
        The measured value.
    lo, hi : float
        The band ``lo <= value <= hi`` (``-inf``/``inf``: unbounded side).
    unit : str
        Unit of ``value`` and of the band.
    note : str
        Where the band comes from (the law or the parameter it is computed from).

    A check is true when it passed, so ``all(checks.values())`` reads naturally.

    Examples
    --------
    >>> c = Check("peak-to-peak E_fd", 39.2, hi=40.0, unit="pu", note="2 alpha")
    >>> bool(c), c.band
    (True, '<= 40')
    >>> bool(Check("x", float("nan"), hi=1.0))
    False
    """

    name: str
    value: float
    lo: float = -math.inf
    hi: float = math.inf
    unit: str = ""
    note: str = ""

    def __post_init__(self) -> None:
        for f in ("value", "lo", "hi"):
            object.__setattr__(self, f, float(getattr(self, f)))
        if not self.lo <= self.hi:
            raise ValueError(f"Check {self.name!r}: band lo={self.lo!r} > hi={self.hi!r}")

    @property
    def passed(self) -> bool:
        """``lo <= value <= hi`` with a finite ``value``."""
        return bool(math.isfinite(self.value) and self.lo <= self.value <= self.hi)

    def __bool__(self) -> bool:
        return self.passed

    @property
    def band(self) -> str:
        """The band as text: ``"<= 40"``, ``">= 0.01"`` or ``"[a, b]"``."""
        lo, hi = math.isfinite(self.lo), math.isfinite(self.hi)
        if lo and hi:
            return f"[{self.lo:.4g}, {self.hi:.4g}]"
        if hi:
            return f"<= {self.hi:.4g}"
        if lo:
            return f">= {self.lo:.4g}"
        return "any"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (an unbounded side is ``None``)."""
        return {"value": self.value, "lo": self.lo if math.isfinite(self.lo) else None,
                "hi": self.hi if math.isfinite(self.hi) else None, "unit": self.unit,
                "band": self.band, "passed": self.passed, "note": self.note}


@dataclasses.dataclass(frozen=True)
class Skip:
    """A check of a scenario that does not apply to this run, and why (a short horizon, other parameters).

    A scenario's checks function yields it in place of the :class:`Check`, so that the run says which checks
    were left out instead of dropping them silently.

    >>> Skip("settling time", "needs T >= 4 s; this run has T = 2 s").why
    'needs T >= 4 s; this run has T = 2 s'
    """

    name: str
    why: str


def horizon(res: SimResult, name: str, T_min: float) -> Skip | None:
    """``None`` when the run reaches ``T_min`` [s], else the :class:`Skip` of check ``name`` saying so."""
    T = float(res.time[-1])
    return None if T >= T_min else Skip(name, f"needs T >= {T_min:g} s; this run ends at T = {T:g} s")


def build_defaults(build: Callable[..., Any]) -> dict[str, Any]:
    """The keyword parameters of ``build`` and their defaults, read from its signature.

    Every parameter must have a default (a scenario runs without arguments) and
    ``*args``/``**kwargs`` are refused (overrides are validated by name).

    Examples
    --------
    >>> def build(*, Ts: float = 1e-3, alpha: float = 20.0): ...
    >>> build_defaults(build)
    {'Ts': 0.001, 'alpha': 20.0}
    """
    out: dict[str, Any] = {}
    for name, p in inspect.signature(build).parameters.items():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            raise TypeError(f"scenario build function {build.__qualname__}: *{name} is not allowed; "
                            "name every parameter so overrides can be validated")
        if p.default is p.empty:
            raise TypeError(f"scenario build function {build.__qualname__}: parameter {name!r} needs a default")
        out[name] = p.default
    return out


@dataclasses.dataclass(frozen=True)
class ScenarioSpec:
    """A named, versioned set of simulations that reproduces one figure of the chapter.

    Attributes
    ----------
    id : str
        ``"name@vN"``; changed numerics get a new version beside the old one.
    title, figure : str
        What it shows and which figure (e.g. ``"18.2"``) it reproduces.
    equations : tuple of str
        The chapter's equations it exercises (``"18.15"``, ...).
    build : callable
        ``build(**params) -> (Diagram, x0)``, keyword parameters only, each with
        its default: the one place the scenario's defaults are written
        (:attr:`defaults`).
    cases : mapping of str to mapping
        The cases the figure compares, in drawing order: case name ->
        ``build`` parameters it changes from the defaults (``{}``: the defaults).
    draw : callable
        The figure function ``draw(results, spec) -> matplotlib.figure.Figure``
        over the mapping case name -> :class:`~slidingmode.SimResult` (any
        subset of :attr:`cases`, in the order they ran) and this spec (its
        title, figure and cases); a function of ``results`` alone, the
        earlier form, is called with them alone.
    checks : callable
        ``checks(result) -> iterable of Check`` for one case's result: the
        claims that apply to it (names unique; the result keys them by name).
        Bands are computed from the parameters recorded in the result
        (``result.params[0]``, ``result.scenario.params``), not written
        as constants; a check whose horizon the run does not cover (a quick
        grid) is left out.
    grid, quick_grid : Grid
        Full and quick (CI) grids.
    config : SimConfig
        Integrator, recording and decimation.
    seed : int
        Noise seed.
    reference_atol : dict of str to float
        For chattering loops, where one ulp at a sign switch moves the trace:
        the signals compared between the compiled and the reference backend and
        the absolute bound each must stay within (the documented bound). Empty:
        every recorded signal must agree to 1e-10 relative.
    bounds : dict of str to (float, float)
        The physically sensible range of signals or states every case has
        (``{"plant.x.delta": (-10.0, 10.0)}``): a run that leaves one stops
        with status ``"out_of_bounds"`` (naming the signal, value and time)
        and the scenario fails, instead of a runaway trace passing as ``"ok"``.
        Merged into :attr:`config` (``SimConfig.bounds``).
    references : callable, optional
        ``references(result) -> {signal: set point}`` of one case, stored in
        ``result.meta["references"]`` (``plot_signals`` draws them).
    """

    id: str
    title: str
    figure: str
    equations: tuple[str, ...]
    build: Callable[..., tuple[Diagram, dict[str, Any]]]
    cases: Mapping[str, Mapping[str, Any]]
    draw: Callable[[Mapping[str, SimResult], ScenarioSpec], Any]
    checks: Callable[[SimResult], Iterable[Check]]
    grid: Grid
    quick_grid: Grid
    config: SimConfig = SimConfig()
    seed: int = 0
    reference_atol: Mapping[str, float] = dataclasses.field(default_factory=dict)
    bounds: Mapping[str, tuple[float, float]] = dataclasses.field(default_factory=dict)
    references: Callable[[SimResult], Mapping[str, Any]] | None = None

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[a-z0-9][a-z0-9-]*@v[0-9]+", self.id):
            raise ValueError(f"ScenarioSpec: id={self.id!r} must look like 'name@v1'")
        defaults = build_defaults(self.build)
        if not self.cases:
            raise ValueError(f"ScenarioSpec {self.id}: cases must name at least one case")
        cases = {}
        for case, over in self.cases.items():
            if not isinstance(case, str) or not _CASE_NAME.match(case):
                raise ValueError(f"ScenarioSpec {self.id}: case name {case!r} must be letters, digits, '-' or '_'")
            unknown = sorted(set(over) - set(defaults))
            if unknown:
                raise ValueError(f"ScenarioSpec {self.id}: case {case!r} sets unknown parameters {unknown}; "
                                 f"{self.build.__name__} takes {sorted(defaults)}")
            cases[case] = dict(over)
        object.__setattr__(self, "cases", cases)
        object.__setattr__(self, "reference_atol", dict(self.reference_atol))
        if self.bounds:
            bounds = {**{n: (lo, hi) for n, lo, hi in self.config.bounds or ()}, **self.bounds}
            object.__setattr__(self, "config", dataclasses.replace(self.config, bounds=bounds))
            object.__setattr__(self, "bounds", {n: (lo, hi) for n, lo, hi in self.config.bounds})

    @property
    def name(self) -> str:
        """The id without its version."""
        return self.id.split("@")[0]

    @property
    def defaults(self) -> dict[str, Any]:
        """The build parameters and their defaults (from the signature of :attr:`build`)."""
        return build_defaults(self.build)

    def case_params(self, case: str, params: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The full build parameters of ``case``: defaults, then the case's own, then ``params``.

        Raises
        ------
        KeyError
            For an unknown case or an unknown parameter name (the message lists the known ones).
        """
        if case not in self.cases:
            raise KeyError(f"scenario {self.id} has no case {case!r}; cases: {list(self.cases)}")
        defaults = self.defaults
        params = dict(params or {})
        unknown = sorted(set(params) - set(defaults))
        if unknown:
            raise KeyError(f"scenario {self.id}: unknown parameter{'s' if len(unknown) > 1 else ''} "
                           f"{', '.join(map(repr, unknown))}; known: {', '.join(sorted(defaults))}")
        for k, v in params.items():  # True where a number is expected would run as 1 (a 1 s sample period)
            d = defaults[k]
            if is_boolean(v) and isinstance(d, (int, float)) and not isinstance(d, bool):
                raise TypeError(f"scenario {self.id}: parameter {k}={v!r} must be a number like its default {d!r}, "
                                "not a boolean")
        return {**defaults, **self.cases[case], **params}


@dataclasses.dataclass(frozen=True, eq=False)
class ScenarioResult:
    """What :func:`run_scenario` returns: one :class:`~slidingmode.SimResult` per case and their checks.

    Attributes
    ----------
    spec : ScenarioSpec
        The scenario that ran (``spec.id`` is its id).
    quick : bool
        Whether it ran on the quick grid.
    results : dict of str to SimResult
        Per case, in the order run.
    params : dict of str to dict
        Per case, the full build parameters used (defaults, case, overrides).
    checks : dict of str to dict of str to Check
        Per case, the checks that applied.
    wall_time : float
        Seconds for the whole call (building, compiling, simulating, checking).
    case_wall_times : dict of str to float
        Seconds per case (simulation and checks; compilation included where it happened).
    overrides : dict of str to dict
        Per case, the diagram parameters set by dotted path (empty: as built).
    skipped : dict of str to dict of str to str
        Per case, the checks left out of this run and why (:class:`Skip`).
    """

    spec: ScenarioSpec
    quick: bool
    results: Mapping[str, SimResult]
    params: Mapping[str, Mapping[str, Any]]
    checks: Mapping[str, Mapping[str, Check]]
    wall_time: float
    case_wall_times: Mapping[str, float]
    overrides: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    skipped: Mapping[str, Mapping[str, str]] = dataclasses.field(default_factory=dict)

    @property
    def id(self) -> str:
        return self.spec.id

    @property
    def cases(self) -> tuple[str, ...]:
        return tuple(self.results)

    def __getitem__(self, case: str) -> SimResult:
        try:
            return self.results[case]
        except KeyError:
            raise KeyError(f"{self.spec.id}: no case {case!r} in this result; ran: {list(self.results)}") from None

    def __repr__(self) -> str:
        return (f"ScenarioResult({self.spec.id}, cases {list(self.results)}, "
                f"{'quick, ' if self.quick else ''}{'passed' if self.passed else 'FAILED'}, {self.wall_time:.2f} s)")

    @property
    def ok(self) -> bool:
        """Every run of every case finished with status ``"ok"``."""
        return all(r.ok for r in self.results.values())

    @property
    def passed(self) -> bool:
        """:attr:`ok` and every check of every case passed."""
        return self.ok and all(all(c.values()) for c in self.checks.values())

    def figure(self):
        """The scenario's figure over the cases that ran (a ``matplotlib.figure.Figure``)."""
        draw = self.spec.draw
        try:  # a figure function written before draw took the spec: draw(results)
            inspect.signature(draw).bind(self.results, self.spec)
        except TypeError:
            return draw(self.results)
        except ValueError:  # no signature to read (a builtin): the current form
            pass
        return draw(self.results, self.spec)

    def save_figure(self, path: str | Path, *, dpi: int = 110) -> Path:
        """Draw :meth:`figure` into ``path`` (format from the suffix) and close it."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        path = Path(path)
        fig = self.figure()
        try:
            fig.savefig(path, dpi=dpi)
        finally:
            plt.close(fig)
        return path

    def summary(self) -> dict[str, Any]:
        """JSON-ready metrics: id, quick, per case the parameters, status and checks, and the times."""
        return {
            "scenario": self.spec.id, "title": self.spec.title, "figure": self.spec.figure, "quick": self.quick,
            "passed": self.passed, "wall_time_s": round(self.wall_time, 3),
            "cases": {c: {"params": {k: plain(v) for k, v in self.params[c].items()},
                          "overrides": {k: plain(v) for k, v in self.overrides.get(c, {}).items()},
                          "status": [str(s) for s in np.atleast_1d(r.status)],
                          "checks": {n: ch.to_dict() for n, ch in self.checks[c].items()},
                          "skipped": dict(self.skipped.get(c, {})),
                          "wall_time_s": round(self.case_wall_times[c], 3)}
                      for c, r in self.results.items()},
        }


_REGISTRY: dict[str, ScenarioSpec] = {}


def register(spec: ScenarioSpec) -> ScenarioSpec:
    """Add ``spec`` to the registry (ids are unique)."""
    if spec.id in _REGISTRY:
        raise ValueError(f"scenario {spec.id!r} is already registered")
    _REGISTRY[spec.id] = spec
    return spec


def family(**shared: Any) -> Callable[..., ScenarioSpec]:
    """A function that registers ``ScenarioSpec(**shared, **fields)``: the fields a family of scenarios shares
    (grids, engine settings, bounds, the figure function) written once; a field given replaces the shared one.

    >>> spec = family(figure="-", equations=())
    >>> callable(spec)
    True
    """
    def spec(**fields: Any) -> ScenarioSpec:
        return register(ScenarioSpec(**{**shared, **fields}))

    return spec


def list_scenarios() -> list[ScenarioSpec]:
    """Every registered scenario, sorted by id."""
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def get_scenario(name: str) -> ScenarioSpec:
    """Look up ``"name@vN"`` or ``"name"`` (the latest version)."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    versions = [s for s in _REGISTRY.values() if s.name == name]
    if not versions:
        raise KeyError(f"unknown scenario {name!r}; known: {sorted(_REGISTRY)}")
    return max(versions, key=lambda s: int(s.id.split("@v")[1]))


def split_overrides(params: Mapping[str, Any] | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split overrides into build parameters (plain names) and diagram parameters (dotted paths).

    A plain name (``"clear_after"``) is a keyword of the scenario's ``build``
    function; a dotted path (``"exc.ctrl.alpha"``, ``"g2.exc.diff.L"``,
    ``"fault.at"``) names a parameter of a block (or an event time) of the
    built diagram.

    Examples
    --------
    >>> split_overrides({"Ts": 1e-4, "exc.ctrl.alpha": 8.0})
    ({'Ts': 0.0001}, {'exc.ctrl.alpha': 8.0})
    """
    build, diagram = {}, {}
    for k, v in dict(params or {}).items():
        if not isinstance(k, str) or not k:
            raise KeyError(f"parameter name {k!r} must be a non-empty string")
        (diagram if "." in k else build)[k] = v
    return build, diagram


def _has_owner(diagram: Diagram, key: str) -> bool:
    """Whether ``key`` starts with the path of one of ``diagram``'s blocks or events."""
    for owners in (diagram.blocks, {e.name for e in diagram.events}):
        hit = split_path(key, owners)
        if hit is not None and hit[1]:
            return True
    return False


@dataclasses.dataclass(frozen=True, eq=False)
class PreparedScenario:
    """A scenario whose every case is built and validated, ready to :meth:`run` (from :func:`prepare_scenario`).

    Attributes
    ----------
    spec : ScenarioSpec
    quick : bool
    params : dict of str to dict
        Per case, the full build parameters.
    overrides : dict of str to dict
        Per case, the diagram-parameter overrides applied to it (dotted path -> value;
        a case without the block a path names is left as built).
    diagrams : dict of str to tuple
        Per case, ``(Diagram, x0, DiagramParams)``.
    grid : Grid
    seed : int
    backend : str
    prepare_time : float
        Seconds spent building and validating.
    """

    spec: ScenarioSpec
    quick: bool
    params: Mapping[str, Mapping[str, Any]]
    overrides: Mapping[str, Mapping[str, Any]]
    diagrams: Mapping[str, tuple[Diagram, dict[str, Any], Any]]
    grid: Grid
    seed: Any
    backend: str
    prepare_time: float

    @property
    def cases(self) -> tuple[str, ...]:
        return tuple(self.diagrams)

    def engine_prepared(self, case: str) -> Prepared:
        """The engine's packed arrays of one case (:func:`slidingmode.engine._simulate.prepare`; no run)."""
        diagram, x0, dparams = self.diagrams[case]
        return prepare(diagram, x0, grid=self.grid, params=dparams, config=self.spec.config, seed=self.seed,
                       backend=self.backend)

    def require_single(self) -> None:
        """Refuse overrides that make a batch of a case that is one run: its checks and figure are per run.

        (A case that is a batch by construction, a delay sweep in one call, is its own business.)

        Raises
        ------
        ValueError
            Naming the batched parameters and the way to sweep them.
        """
        for c, (diagram, _, dparams) in self.diagrams.items():
            if dparams.batch_size is not None and diagram.params.batch_size is None:  # the case's own batch is fine
                keys = sorted(k for k, v in self.overrides[c].items() if np.ndim(v) > 0)
                raise ValueError(f"scenario {self.spec.id}, case {c!r}: {', '.join(keys) or 'an override'} holds "
                                 f"{dparams.batch_size} values, a batch; a scenario run takes one value per "
                                 "parameter (its checks are per run): sweep several values with 'slidingmode sweep "
                                 f"{self.spec.name} --grid KEY=v1,v2' or slidingmode.sweep.sweep(...)")

    def compile_case(self, case: str) -> bool:
        """Compile (or load from the disk cache) the loop of one case without running it.

        Returns whether this process had to compile or load it (``False``: it had it already).
        """
        return compile_loop(self.engine_prepared(case))

    def run(self, progress: Callable[[str], None] | None = None, *, bars: bool = False) -> ScenarioResult:
        """Simulate every case and evaluate its checks.

        Parameters
        ----------
        progress : callable, optional
            Called with each case name right before that case is simulated
            (compilation, where it happens, is part of its first run).
        bars : bool
            Show each run's progress bar (``simulate(progress=True)``).
        """
        t_start = time.perf_counter()
        spec = self.spec
        results, checks, skipped, walls = {}, {}, {}, {}
        for c, (diagram, x0, dparams) in self.diagrams.items():
            if progress is not None:
                progress(c)
            t0 = time.perf_counter()
            res = simulate(diagram, x0, grid=self.grid, params=dparams, config=spec.config, seed=self.seed,
                           backend=self.backend, progress=bars)
            res.meta.update(ScenarioInfo(spec.id, c, dict(self.params[c]),
                                         {k: plain(v) for k, v in self.overrides[c].items()}).to_meta())
            if spec.references is not None:  # they may read the scenario's parameters, recorded above
                res.meta["references"] = {k: plain(v) for k, v in spec.references(res).items()}
            checks[c], skipped[c] = evaluate_checks(spec, res)
            results[c], walls[c] = res, time.perf_counter() - t0
        return ScenarioResult(spec, bool(self.quick), results, dict(self.params), checks,
                              self.prepare_time + time.perf_counter() - t_start, walls,
                              overrides={c: dict(v) for c, v in self.overrides.items()}, skipped=skipped)


def evaluate_checks(spec: ScenarioSpec, res: SimResult) -> tuple[dict[str, Check], dict[str, str]]:
    """The checks of ``spec`` on one (unbatched) case result by name, and the checks left out with why."""
    found: dict[str, Check] = {}
    skipped: dict[str, str] = {}
    for chk in spec.checks(res):
        if chk is None:  # horizon(...) of a run long enough
            continue
        if not isinstance(chk, (Check, Skip)):
            raise TypeError(f"scenario {spec.id}: checks must yield Check or Skip objects, got {chk!r}")
        if chk.name in found or chk.name in skipped:
            raise ValueError(f"scenario {spec.id}: two checks are named {chk.name!r}")
        if isinstance(chk, Skip):
            skipped[chk.name] = chk.why
        else:
            found[chk.name] = chk
    return found, skipped


def case_checks(spec: ScenarioSpec, res: SimResult) -> dict[str, Check]:
    """The checks of ``spec`` that apply to one (unbatched) case result, keyed by name (duplicates refused)."""
    return evaluate_checks(spec, res)[0]


def prepare_scenario(scenario: str | ScenarioSpec, params: Mapping[str, Any] | None = None, *,
                     cases: Sequence[str] | None = None, quick: bool = False, backend: str = "auto",
                     grid: Grid | None = None, seed: Any = None) -> PreparedScenario:
    """Resolve, build and validate the cases of a scenario without simulating any (see :func:`run_scenario`).

    Every user mistake (unknown scenario, case or parameter, a value the
    parameter metadata or the build function rejects, a sample period that is
    not a multiple of the grid's step) raises here, before the first run.
    Dotted-path overrides may carry a leading batch axis (a sweep); they are
    validated by :meth:`~slidingmode.diagram.DiagramParams.with_values`.
    """
    t_start = time.perf_counter()
    spec = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(spec, ScenarioSpec):
        raise TypeError(f"run_scenario: scenario={scenario!r} must be a scenario id or a ScenarioSpec")
    if backend not in BACKENDS:
        raise ValueError(f"run_scenario: backend={backend!r}; expected one of {list(BACKENDS)}")
    if cases is None:
        chosen = list(spec.cases)
    else:
        if isinstance(cases, str):
            cases = [cases]
        chosen = list(dict.fromkeys(cases))
        unknown = [c for c in chosen if c not in spec.cases]
        if unknown or not chosen:
            raise KeyError(f"scenario {spec.id} has no case {unknown[0] if unknown else '(none given)'!r}; "
                           f"cases: {list(spec.cases)}")
    build_over, diagram_over = split_overrides(params)
    case_params = {c: spec.case_params(c, build_over) for c in chosen}  # names first, for every case
    built = {}
    for c, p in case_params.items():
        try:
            built[c] = spec.build(**p)
        except (ValueError, TypeError) as err:
            msg = err.args[0] if err.args else str(err)
            raise type(err)(f"scenario {spec.id}, case {c!r}: {msg}") from err
    # diagram parameters by dotted path: each applies to the cases whose diagram has the block it names
    applied: dict[str, dict[str, Any]] = {c: {} for c in chosen}
    for key, value in diagram_over.items():
        holders = [c for c, (d, _) in built.items() if _has_owner(d, key)]
        if not holders:
            d = built[chosen[0]][0]
            try:
                d.params.split(key)
            except KeyError as err:
                msg = err.args[0] if err.args else str(err)
                raise KeyError(f"scenario {spec.id}: {msg}"
                               + (f" (no case of {chosen} has it)" if len(chosen) > 1 else "")) from None
        for c in holders:
            applied[c][key] = value
    diagrams = {}
    for c, (d, x0) in built.items():
        try:
            dparams = d.params.with_values(applied[c]) if applied[c] else d.params
        except (KeyError, ValueError, TypeError) as err:
            msg = err.args[0] if err.args else str(err)
            raise type(err)(f"scenario {spec.id}, case {c!r}: {msg}") from None
        diagrams[c] = (d, x0, dparams)
    run_grid = grid if grid is not None else (spec.quick_grid if quick else spec.grid)
    if not isinstance(run_grid, Grid):
        raise TypeError(f"run_scenario: grid must be a Grid, got {type(run_grid).__name__}")
    for c, (diagram, _, _) in diagrams.items():  # sample periods against the grid, also before any run
        for path, block in diagram.blocks.items():
            if isinstance(block, DiscreteBlock):
                try:
                    multiple_of(block.sample_period, run_grid.dt, what=f"sample_period of block '{path}'")
                except ValueError as err:
                    raise ValueError(f"scenario {spec.id}, case {c!r}: {err} (the grid's step)") from err
    run_seed = spec.seed if seed is None else seed
    prep = PreparedScenario(spec, bool(quick), case_params, applied, diagrams, run_grid, run_seed, backend,
                            time.perf_counter() - t_start)
    for c in diagrams:  # pack every case as its run will (event times on the grid, vector lengths, batch sizes,
        try:            # memory): a mistake found here is the user's, before any simulation starts
            prep.engine_prepared(c)
        except (KeyError, ValueError, TypeError, MemoryError) as err:
            msg = err.args[0] if err.args else str(err)
            raise (ValueError if isinstance(err, MemoryError) else type(err))(
                f"scenario {spec.id}, case {c!r}: {msg}") from None
    return prep


def run_scenario(scenario: str | ScenarioSpec, params: Mapping[str, Any] | None = None, *,
                 cases: Sequence[str] | None = None, quick: bool = False, backend: str = "auto",
                 grid: Grid | None = None, seed: int | None = None,
                 progress: Callable[[str], None] | None = None) -> ScenarioResult:
    """Build and simulate the cases of a scenario; evaluate each case's checks.

    Parameters
    ----------
    scenario : str or ScenarioSpec
        A registered id (``"smib3-cl"`` or ``"smib3-cl@v1"``) or a spec.
    params : mapping, optional
        Overrides applied to every case after the case's own settings.
        A plain name (``"Ts"``) is a build parameter, checked against the
        build signature before anything is built; a dotted path
        (``"exc.ctrl.alpha"``) is a diagram parameter, applied to every case
        whose diagram has that block (an error if none has it) and validated
        by the parameter metadata (``DiagramParams.with_values``). Values are
        validated for every case before the first simulation starts.
    cases : sequence of str, optional
        The cases to run, in this order (default: every case of the spec).
    quick : bool
        Run on the spec's quick grid.
    backend : str
        ``"auto"`` (the C loop where it can be built, else Numba's), ``"c"``, ``"numba"`` or ``"numpy"``
        (reference), as :func:`~slidingmode.simulate`.
    grid : Grid, optional
        Replaces the full or quick grid.
    seed : int, optional
        Replaces the spec's seed.
    progress : callable, optional
        Called with each case name right before it is simulated.

    Returns
    -------
    ScenarioResult
        Each case's result carries its :class:`~slidingmode.results.ScenarioInfo` as ``result.scenario``:
        the scenario id, the case, the full build parameters, the diagram parameters set on it and the
        reference values (kept in ``result.meta`` for result files).

    Raises
    ------
    KeyError
        Unknown scenario, case or parameter name (the message lists the known ones).
    ValueError, TypeError
        A parameter value the build function or a block rejects (the message
        names the case and the parameter).
    """
    prep = prepare_scenario(scenario, params, cases=cases, quick=quick, backend=backend, grid=grid, seed=seed)
    prep.require_single()
    return prep.run(progress)
