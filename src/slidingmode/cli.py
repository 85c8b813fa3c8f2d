"""Command-line interface: ``slidingmode list | show | run | reproduce | sweep | screen | warmup | export``.

Exit codes: 0 everything ran and every check passed; 1 it ran and a check
failed (or a run diverged); 2 a user mistake (unknown scenario or case, bad
``--set`` key or value, bad grid syntax, an output folder that cannot be
written), reported as one line on stderr before any simulation starts; 3 an
unexpected internal error, one line (``--debug`` prints the traceback).
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import math
import os
import sys
import traceback
from collections.abc import Iterator, Sequence
from typing import Any

from slidingmode._version import __version__

__all__ = ["main", "parse_value", "parse_assignments", "parse_grid", "parse_perturb", "EXIT_OK", "EXIT_FAILED",
           "EXIT_USAGE", "EXIT_INTERNAL"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3


class UsageError(Exception):
    """A user mistake: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2 via :class:`UsageError`, not a usage dump)."""

    def error(self, message: str):  # noqa: D401 - argparse hook
        raise UsageError(f"{message} (see '{self.prog} --help')")


# -- values ------------------------------------------------------------------------------------------------------

def parse_value(text: str) -> Any:
    """A ``--set`` value: a number, a list (``[1, 2]`` or ``1,2``), ``true``/``false``, or else a word.

    Examples
    --------
    >>> parse_value("8"), parse_value("1e-4"), parse_value("2,1.5,1.1"), parse_value("[1, 2]")
    (8, 0.0001, [2, 1.5, 1.1], [1, 2])
    >>> parse_value("taylor"), parse_value("true"), parse_value("inf")
    ('taylor', True, inf)
    """
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    with contextlib.suppress(ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        v = ast.literal_eval(t)
        if isinstance(v, (bool, int, float, str)):
            return v
        if isinstance(v, (list, tuple)) and all(isinstance(x, (bool, int, float, list, tuple)) for x in v):
            return [list(x) if isinstance(x, tuple) else x for x in v]
    with contextlib.suppress(ValueError):
        return float(t)  # inf, nan
    if "," in t:
        return [parse_value(p) for p in t.split(",")]
    return t


def parse_assignments(items: Sequence[str] | None, what: str = "--set") -> dict[str, Any]:
    """``["a=1", "g.k=2,3"]`` -> ``{"a": 1, "g.k": [2, 3]}``; a malformed item raises :class:`UsageError`."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key or not value.strip():
            raise UsageError(f"{what} expects KEY=VALUE, got {item!r}")
        if key in out:
            raise UsageError(f"{what} sets {key!r} twice")
        out[key] = parse_value(value)
    return out


def _msg(err: BaseException) -> str:
    text = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
    return str(text).splitlines()[0] if str(text) else type(err).__name__


# -- progress ----------------------------------------------------------------------------------------------------

def _interactive() -> bool:
    return sys.stdout.isatty() and sys.stderr.isatty()


@contextlib.contextmanager
def progress_bar(total: int, desc: str, unit: str = "case") -> Iterator[Any]:
    """A tqdm bar on stderr, disabled when stdout is not a terminal (``bar.set_postfix_str``, ``bar.update``)."""
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, disable=not _interactive(), leave=False, file=sys.stderr,
               dynamic_ncols=True)
    try:
        yield bar
    finally:
        bar.close()


class _Steps:
    """Advance a bar by one step each time a new step starts; the label says what runs now."""

    def __init__(self, bar: Any) -> None:
        self.bar, self.started = bar, 0

    def __call__(self, label: str) -> None:
        if self.started:
            self.bar.update(1)
        self.started += 1
        self.bar.set_postfix_str(label + (" (compiles on first use)" if self.started == 1 else ""))

    def done(self) -> None:
        if self.started:
            self.bar.update(1)


# -- sweep syntax ------------------------------------------------------------------------------------------------

#: Most values one --grid axis may take.
MAX_GRID_POINTS = 1_000_000


def parse_grid(items: Sequence[str]) -> dict[str, list]:
    """``["KEY=START:STOP:NUM", "KEY=v1,v2"]`` -> ``{KEY: values}`` (linspace, or the listed values).

    Raises :class:`~slidingmode.sweep.SweepError` (a ``ValueError``) naming the item.

    Examples
    --------
    >>> parse_grid(["exc.ctrl.alpha=10:40:4", "discretization=euler,taylor"])
    {'exc.ctrl.alpha': [10.0, 20.0, 30.0, 40.0], 'discretization': ['euler', 'taylor']}
    """
    import numpy as np

    from slidingmode.sweep import SweepError

    out: dict[str, list] = {}
    for item in items:
        key, sep, spec = item.partition("=")
        key, spec = key.strip(), spec.strip()
        if not sep or not key or not spec:
            raise SweepError(f"--grid expects KEY=START:STOP:NUM or KEY=v1,v2,..., got {item!r}")
        if key in out:
            raise SweepError(f"--grid names {key!r} twice")
        if ":" in spec:
            parts = spec.split(":")
            try:
                if len(parts) != 3:
                    raise ValueError
                start, stop, num = float(parts[0]), float(parts[1]), int(parts[2])
            except ValueError:
                raise SweepError(f"--grid {key}: expected START:STOP:NUM (two numbers and a count), "
                                 f"got {spec!r}") from None
            if not 1 <= num <= MAX_GRID_POINTS or not (math.isfinite(start) and math.isfinite(stop)):
                raise SweepError(f"--grid {key}: NUM={num} must be in 1..{MAX_GRID_POINTS:,} and START, STOP finite "
                                 f"(got {spec!r})")
            out[key] = np.linspace(start, stop, num).tolist()
        else:
            out[key] = [parse_value(v) for v in spec.split(",")] if "," in spec else [parse_value(spec)]
    return out


def parse_perturb(items: Sequence[str]) -> dict[str, tuple[str, float]]:
    """``["KEY=10%", "KEY2=0.05"]`` -> ``{KEY: ("rel", 0.1), KEY2: ("abs", 0.05)}`` (uniform half-widths).

    Examples
    --------
    >>> parse_perturb(["exc.diff.L=10%", "kick=0.05"])
    {'exc.diff.L': ('rel', 0.1), 'kick': ('abs', 0.05)}
    """
    from slidingmode.sweep import SweepError, half_width

    out: dict[str, tuple[str, float]] = {}
    for item in items:
        key, sep, spec = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SweepError(f"--perturb expects KEY=P% or KEY=HALF_WIDTH with a number >= 0, got {item!r}")
        if key in out:  # the second would silently replace the first
            raise SweepError(f"--perturb names {key!r} twice")
        out[key] = half_width(key, spec)
    return out


# -- list --------------------------------------------------------------------------------------------------------

def _cmd_list(args: argparse.Namespace) -> int:
    from slidingmode.scenarios import list_scenarios

    specs = list_scenarios()
    rows = [(s.id, f"Fig. {s.figure}", ", ".join(s.cases), s.title) for s in specs]
    widths = [max((len(r[i]) for r in rows), default=0) for i in range(3)]
    for r in rows:
        print("  ".join(x.ljust(w) for x, w in zip(r[:3], widths)) + "  " + r[3])
    if any("*" in s.figure for s in specs):
        print(VARIANT_NOTE)
    return EXIT_OK


#: What the ``*`` after a figure number means, printed wherever one appears.
VARIANT_NOTE = ("* a variant of the chapter's figure: the figure's experiment on another model or parameter set "
                "(the title says which)")


# -- show --------------------------------------------------------------------------------------------------------

def _cmd_show(args: argparse.Namespace) -> int:
    """What ``--set`` can change in a scenario: build parameters, cases, grids and diagram parameters."""
    import numpy as np

    from slidingmode.params import field_info, fields_of, unit_text
    from slidingmode.scenarios import get_scenario

    try:
        spec = get_scenario(args.scenario)
        d, _ = spec.build(**spec.case_params(next(iter(spec.cases))))
    except (KeyError, ValueError, TypeError) as err:
        raise UsageError(_msg(err)) from None
    print(f"{spec.id}: {spec.title} (Fig. {spec.figure}; eqs. {', '.join(spec.equations)})")
    if "*" in spec.figure:
        print(VARIANT_NOTE)
    print(f"grids: full dt = {spec.grid.dt:g} s, T = {spec.grid.T:g} s; quick (--quick) dt = {spec.quick_grid.dt:g} s, "
          f"T = {spec.quick_grid.T:g} s; seed {spec.seed}")
    print("cases (each sets build parameters over the defaults):")
    for c, over in spec.cases.items():
        print(f"  {c}: {', '.join(f'{k}={v!r}' for k, v in over.items()) or '(the defaults)'}")
    print("build parameters (--set NAME=VALUE):")
    for k, v in spec.defaults.items():
        print(f"  {k} = {v!r}")
    print(f"diagram parameters of case {next(iter(spec.cases))!r} (--set PATH=VALUE; other cases may differ):")
    for path in sorted(d.blocks):
        p = d.params.block(path)
        for f, row in zip(fields_of(type(p)), field_info(type(p))):
            value = getattr(p, f.name)
            shown = f"{value:g}" if isinstance(value, float) else str(np.asarray(value).tolist())
            rng = f"  ({row['range']})" if f.metadata["bounds"] else ""
            print(f"  {path}.{f.name} = {shown:.60} {unit_text(f.metadata)}{rng}  {row['doc']}")
    for e in d.events:
        print(f"  {e.name}.at = {e.at!r} [s]  the time of the event that sets {', '.join(e.set)}")
    return EXIT_OK


# -- run ---------------------------------------------------------------------------------------------------------

def _grid(spec, *, quick: bool, duration: float | None, dt: float | None):
    from slidingmode.engine import Grid

    base = spec.quick_grid if quick else spec.grid
    if duration is None and dt is None:
        return None
    try:
        return Grid(dt=base.dt if dt is None else dt, T=base.T if duration is None else duration)
    except ValueError as err:
        raise UsageError(f"--duration/--dt: {_msg(err)}") from None


def _cmd_run(args: argparse.Namespace) -> int:
    from slidingmode.report import check_save_formats, metrics_table, output_dir, output_paths, save_outputs
    from slidingmode.scenarios import get_scenario, prepare_scenario

    overrides = parse_assignments(args.set)
    try:
        save = check_save_formats(args.save or ())
        spec = get_scenario(args.scenario)
        grid = _grid(spec, quick=args.quick, duration=args.duration, dt=args.dt)
        prep = prepare_scenario(spec, overrides, cases=args.case, quick=args.quick, grid=grid, seed=args.seed)
        prep.require_single()
        out = output_dir(args.out, quick=args.quick)
        output_paths(prep, out, fmt=args.format, save=save)  # a file that cannot be replaced: before any run
    except (KeyError, ValueError, TypeError, ImportError, OSError) as err:
        raise UsageError(_msg(err)) from None
    # from here on the inputs are valid: an exception is an internal error
    with progress_bar(len(prep.cases), spec.id) as bar:
        steps = _Steps(bar)
        sres = prep.run(steps, bars=_interactive())
        steps.done()
        summary = save_outputs(sres, out, fmt=args.format, save=save)
    grid_text = f"dt = {summary['grid']['dt']:g} s, T = {summary['grid']['T']:g} s"
    verdict = "passed" if sres.passed else "FAILED"
    print(f"{spec.id}{' (quick)' if args.quick else ''}, {grid_text}: {verdict} in {sres.wall_time:.2f} s")
    if summary.get("changes"):
        print("changed from the registered run: " + ", ".join(summary["changes"]))
    print(metrics_table(summary))
    print("wrote " + ", ".join(summary["files"]))
    return EXIT_OK if sres.passed else EXIT_FAILED


# -- reproduce ---------------------------------------------------------------------------------------------------

def _cmd_reproduce(args: argparse.Namespace) -> int:
    from slidingmode.report import output_dir, reproduce, require_jinja2
    from slidingmode.scenarios import default_workers, get_scenario, list_scenarios, prepare_scenario

    try:
        require_jinja2()
        specs = [get_scenario(n) for n in args.names] if args.names else list_scenarios()
        output_dir(args.out, quick=args.quick)
        # every scenario resolves and builds before the first one runs
        prepared = [prepare_scenario(s, quick=args.quick) for s in {s.id: s for s in specs}.values()]
    except (KeyError, ValueError, TypeError, ImportError, OSError) as err:
        raise UsageError(_msg(err)) from None
    n_cases = sum(len(p.cases) for p in prepared)
    workers = args.workers if args.workers is not None else default_workers()
    compiled = _CompileReport(workers)
    with progress_bar(n_cases, "reproduce") as bar:
        steps = _Steps(bar)
        index, entries = reproduce(quick=args.quick, out=args.out, prepared=prepared,
                                   progress=lambda scenario, case: steps(f"{scenario}: {case}"), bars=_interactive(),
                                   workers=workers, on_compiled=compiled)
        steps.done()
    compiled.summary()
    width = max(len(e.spec.id) for e in entries)
    for e in entries:
        if e.error:
            print(f"{e.spec.id.ljust(width)}  ERROR  {e.error}")
            continue
        s = e.summary
        n = sum(len(c["checks"]) for c in s["cases"].values())
        ok = sum(ch["passed"] for c in s["cases"].values() for ch in c["checks"].values())
        checks = f"{ok}/{n} checks" if n else "no check on this grid"
        print(f"{e.spec.id.ljust(width)}  {'pass' if e.passed else 'FAIL'}  {checks}  {s['wall_time_s']:.2f} s")
    print(f"report: {index}")
    if args.open:
        import webbrowser

        webbrowser.open(index.resolve().as_uri())
    if any(e.error for e in entries):
        return EXIT_INTERNAL
    return EXIT_OK if all(e.passed for e in entries) else EXIT_FAILED


class _CompileReport:
    """Prints each loop compiled in the warm-up phase (``compiled in 8.1 s: smib-cl: hosm, ...``) and a total."""

    def __init__(self, workers: int) -> None:
        self.workers, self.entries = workers, []

    def __call__(self, entry: Any) -> None:
        from slidingmode.engine import cache_dir

        if not self.entries:
            where = cache_dir()
            print(f"loops of the scenarios, compiled on first use by {self.workers} workers "
                  f"({'cache: ' + str(where) if where else 'the cache is off'}):", flush=True)
        self.entries.append(entry)
        names = ", ".join(f"{s}: {c}" for s, c in entry.cases)
        by = "the C compiler" if entry.backend == "c" else "Numba"
        print(f"  {f'compiled in {entry.seconds:.1f} s by {by}' if entry.compiled else 'from the cache'}"
              f"  {names}", flush=True)

    def summary(self) -> None:
        if self.entries:
            n = sum(e.compiled for e in self.entries)
            print(f"{len(self.entries)} distinct loops, {n} compiled ({sum(e.seconds for e in self.entries):.1f} s "
                  f"of compilation by {self.workers} workers), {len(self.entries) - n} from the cache")


# -- warmup ------------------------------------------------------------------------------------------------------

def _cmd_export(args: argparse.Namespace) -> int:
    """C99 code of one sampled block or subsystem of a scenario's case (slidingmode.codegen)."""
    from slidingmode.codegen import export
    from slidingmode.scenarios import get_scenario, prepare_scenario
    from slidingmode.scenarios._registry import split_overrides

    overrides = parse_assignments(args.set)
    try:
        spec = get_scenario(args.scenario)
        case = args.case or next(iter(spec.cases))
        _, on_paths = split_overrides(overrides)
        if on_paths:
            raise ValueError(f"export takes build parameters only (--set NAME=VALUE); {sorted(on_paths)} set block "
                             "parameters by path: change them in the build or export through the Python API")
        prep = prepare_scenario(spec, overrides, cases=[case])
        d, x0, _ = prep.diagrams[case]
        path = args.block
        if path in d.subsystems:
            item, single = d.subsystems[path], False
        elif path in d.blocks:
            item, single = d.blocks[path], True
        else:
            sampled = sorted({p.rsplit(".", 1)[0] for p, b in d.blocks.items() if "." in p} | {
                p for p, b in d.blocks.items() if b.kind.value == "discrete"})
            raise KeyError(f"scenario {spec.id}, case {case!r} has no block or subsystem {path!r}; "
                           f"sampled blocks and subsystems: {sampled}")
        prefix = f"{path}."
        given = {(f"x.{k[len(prefix) + 2:]}" if single and k.startswith(prefix + "x.") else k[len(prefix):]): v
                 for k, v in (x0 or {}).items() if k.startswith(prefix) or k == path}
        if single and path in (x0 or {}):
            given = {f"x.{st}": v for st, v in zip(item.states, x0[path])}
        name = args.name or path.replace(".", "_")
        result = export(item, args.out, real="float" if args.float else "double", name=name, x0=given)
    except (KeyError, ValueError, TypeError, RuntimeError, OSError) as err:
        raise UsageError(_msg(err)) from None
    rep = result.report
    print(f"{spec.id}, case {case!r}: {path} -> {', '.join(str(p) for p in result.files.values())}")
    print(f"  {rep['verification']['result']}; state {rep['state_bytes']} B, parameters {rep['params_bytes']} B"
          + (f", code {rep['size']['code_bytes']} B, stack {rep['size']['stack_bytes_step']} B ({rep['size']['host']})"
             if "size" in rep else ""))
    print(f"  build and run the golden-vector test: make -C {args.out} test")
    return 0


def _cmd_warmup(args: argparse.Namespace) -> int:
    from slidingmode.scenarios import default_workers, get_scenario, list_scenarios, prepare_scenario, warmup

    workers = args.workers if args.workers is not None else default_workers()
    try:
        specs = [get_scenario(n) for n in args.names] if args.names else list_scenarios()
        prepared = [prepare_scenario(s, quick=args.quick) for s in specs]
    except (KeyError, ValueError, TypeError, ImportError, OSError) as err:
        raise UsageError(_msg(err)) from None
    report = _CompileReport(workers)
    entries = warmup(prepared=prepared, workers=workers, progress=report)
    if not entries:
        print("nothing to compile")
    report.summary()
    return EXIT_OK


# -- sweep -------------------------------------------------------------------------------------------------------

def _cmd_sweep(args: argparse.Namespace) -> int:
    from slidingmode import sweep as sw

    try:
        grid = parse_grid(args.grid or [])
        perturb = parse_perturb(args.perturb or [])
        overrides = parse_assignments(args.set)
        metrics = [m.strip() for m in args.metrics.split(",") if m.strip()] if args.metrics else None
        if args.scheduler and args.workers:
            raise UsageError("give either --scheduler or --workers, not both")
        plan = sw.plan_sweep(args.scenario, grid=grid, monte_carlo=args.monte_carlo, perturb=perturb,
                             params=overrides, case=args.case, metrics=metrics, seed=args.seed, quick=args.quick,
                             duration=args.duration, dt=args.dt, chunk=args.chunk)
        store = sw.SweepStore.open(args.out, plan, resume=args.resume)
        client, cluster = sw.connect(scheduler=args.scheduler, workers=args.workers)
    except (KeyError, ValueError, TypeError, ImportError, OSError, sw.SweepError) as err:
        raise UsageError(_msg(err)) from None
    try:
        todo = store.missing()
        with progress_bar(len(plan.chunks), f"sweep {plan.spec.id}", unit="chunk") as bar:
            bar.update(len(plan.chunks) - len(todo))
            try:
                sw.run_chunks(plan, store, todo, client=client, on_chunk=lambda i: bar.update(1))
            except sw.SweepError as err:  # a --metrics name that is no check (known once a chunk has run)
                store.discard_if_empty()
                raise UsageError(_msg(err)) from None
        ds = store.load()
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    n_ok = int((ds["status"].values == 0).sum())
    chunks = f"{len(plan.chunks)} chunk{'s' if len(plan.chunks) != 1 else ''}"
    print(f"{plan.spec.id}: {plan.n_runs} runs in {chunks} ({len(todo)} computed now), {n_ok} ok; "
          f"store {store.path}")
    print(sw.describe(ds))
    # as for run: 1 when a run diverged or a check failed (the store holds every run either way)
    return EXIT_OK if n_ok == plan.n_runs and bool(ds["passed"].values.all()) else EXIT_FAILED


# -- screen ------------------------------------------------------------------------------------------------------

def _cmd_screen(args: argparse.Namespace) -> int:
    from slidingmode import analysis as scr
    from slidingmode import sweep as sw

    try:
        overrides = parse_assignments(args.set)
        if args.scheduler and args.workers:
            raise UsageError("give either --scheduler or --workers, not both")
        conts = "lines" if not args.contingencies else [c.strip() for c in args.contingencies.split(",") if c.strip()]
        spec = scr.screening_scenario(args.name)
        controls = args.control or None
        if controls:
            for c in controls:
                if c not in spec.cases:
                    raise UsageError(f"--control {c!r} is no case of {spec.id}; its cases are {list(spec.cases)}")
        client, cluster = sw.connect(scheduler=args.scheduler, workers=args.workers)
    except (KeyError, ValueError, TypeError, ImportError, OSError) as err:
        raise UsageError(_msg(err)) from None
    try:
        with progress_bar(None, f"screen {spec.id}", unit="round") as bar:
            def progress(control, k, runs):
                bar.update(1)
                bar.set_postfix_str(f"{control}: round {k}, {runs} runs")
            try:
                ds = scr.screen(args.name, conts, control=controls if controls and len(controls) > 1 else
                                (controls[0] if controls else None), tol=args.tol, horizon=args.horizon,
                                params=overrides, client=client, store=args.out, resume=args.resume,
                                coarse_dt=args.coarse_dt, scan=args.scan, per_round=args.per_round,
                                progress=progress)
            except (KeyError, ValueError, TypeError) as err:
                raise UsageError(_msg(err)) from None
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    import matplotlib

    matplotlib.use("Agg")
    fig = scr.screening_figure(ds)
    fig.savefig(os.path.join(args.out, "screen.png"), dpi=120)
    print(scr.describe_screening(ds))
    print(f"store {args.out}: result.nc, screen.png ({ds.attrs['runs_now']} runs computed now, "
          f"{ds.attrs['wall_s']:.1f} s)")
    return EXIT_OK


# -- main --------------------------------------------------------------------------------------------------------

def _number(kind: type, lo: float, *, strict: bool = False, what: str):
    """An argparse type: ``kind(text)``, finite and ``>= lo`` (``> lo`` when ``strict``)."""
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not math.isfinite(v) or v < lo or (strict and v == lo):
            raise argparse.ArgumentTypeError(f"must be {'a finite number' if kind is float else what} "
                                             f"{'>' if strict else '>='} {lo:g}, got {text!r}")
        return v

    return parse


_positive_float = _number(float, 0.0, strict=True, what="a number of seconds")
_nonneg_int = _number(int, 0, what="an integer")
_positive_int = _number(int, 1, what="an integer")


def _time_options(p: argparse.ArgumentParser) -> None:
    """``--duration`` and ``--dt``: the run's grid instead of the scenario's."""
    p.add_argument("--duration", type=_positive_float, metavar="S", help="simulated time [s]")
    p.add_argument("--dt", type=_positive_float, metavar="S", help="engine step [s]")


def _dask_options(p: argparse.ArgumentParser, *, resume: str) -> None:
    """``--scheduler``, ``--workers`` and ``--resume`` of a command that runs into a store."""
    p.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--workers", type=_positive_int, metavar="K", help="start a local Dask cluster of K processes")
    p.add_argument("--resume", action="store_true", help=resume)


def _add_list_show(sub, common: argparse.ArgumentParser) -> None:
    """``slidingmode list`` and ``slidingmode show``."""
    sub.add_parser("list", parents=[common], help="the registered scenarios: id, figure, cases, what it shows") \
        .set_defaults(func=_cmd_list)
    show = sub.add_parser("show", parents=[common],
                          help="one scenario: its cases, grids, build parameters and diagram parameters (for --set)")
    show.add_argument("scenario", help="scenario id (see 'slidingmode list')")
    show.set_defaults(func=_cmd_show)


def _add_run(sub, common: argparse.ArgumentParser) -> None:
    """``slidingmode run``."""
    run = sub.add_parser("run", parents=[common],
                         help="simulate a scenario's cases; save its figure, metrics (.json) and, if asked, signals")
    run.add_argument("scenario", help="scenario id, e.g. smib3-cl or smib3-cl@v1 (see 'slidingmode list')")
    run.add_argument("--case", action="append", metavar="C",
                     help="run only case C (repeatable; default: every case of the scenario)")
    run.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a build parameter (Ts=1e-4) or a diagram parameter by dotted path "
                          "(exc.ctrl.alpha=8); values are numbers, lists (1,2 or [1,2]) or words; repeatable")
    _time_options(run)
    run.add_argument("--seed", type=_nonneg_int, metavar="N", help="noise seed (default: the scenario's)")
    run.add_argument("--quick", action="store_true",
                     help="short grid (CI); results go to OUT/quick; checks the short run does not cover are left out")
    run.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out)")
    run.add_argument("--format", default="png", choices=["png", "svg", "pdf"], help="figure format (default: png)")
    run.add_argument("--save", action="append", choices=["npz", "nc", "csv"],
                     help="also write every case's signals (repeatable; nc needs the io extra)")
    run.set_defaults(func=_cmd_run)


def _add_reproduce(sub, common: argparse.ArgumentParser) -> None:
    """``slidingmode reproduce``."""
    rep = sub.add_parser("reproduce", parents=[common],
                         help="run every scenario (or those named): figures and an index.html report")
    rep.add_argument("names", nargs="*", metavar="NAME", help="scenario ids (default: every registered one)")
    rep.add_argument("--quick", action="store_true", help="quick grids (about a minute); results go to OUT/quick")
    rep.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out)")
    rep.add_argument("--open", action="store_true", help="open the report in a web browser")
    rep.add_argument("--workers", type=_positive_int, metavar="K",
                     help="compile the distinct loops first, K at a time (C loops on threads, Numba loops on "
                          "processes; default: one per CPU, at most 8); 1 compiles each loop where it first runs")
    rep.set_defaults(func=_cmd_reproduce)


def _add_warmup(sub, common: argparse.ArgumentParser) -> None:
    """``slidingmode warmup``."""
    warm = sub.add_parser("warmup", parents=[common],
                          help="compile the loops of every scenario (or those named) into the cache, in parallel")
    warm.add_argument("names", nargs="*", metavar="NAME", help="scenario ids (default: every registered one)")
    warm.add_argument("--quick", action="store_true", help="the loops of the quick grids")
    warm.add_argument("--workers", type=_positive_int, metavar="K",
                      help="loops built at a time (C loops on threads, Numba loops on processes; default: one per "
                           "CPU, at most 8)")
    warm.set_defaults(func=_cmd_warmup)


def _add_export(sub, common: argparse.ArgumentParser) -> None:
    """``slidingmode export``."""
    exp = sub.add_parser("export", parents=[common],
                         help="C99 code of a scenario's sampled controller, differentiator or observer (for the rig)")
    exp.add_argument("scenario", help="scenario id (see 'slidingmode list')")
    exp.add_argument("--case", metavar="C", help="the case whose block to export (default: the scenario's first)")
    exp.add_argument("--block", required=True, metavar="PATH",
                     help="a discrete block or subsystem by its path, e.g. exc (the SMIB excitation controller)")
    exp.add_argument("--out", required=True, metavar="DIR", help="folder for NAME.h/.c, the test, Makefile, report")
    exp.add_argument("--float", action="store_true", help="single precision (sqrtf, fabsf, powf; error measured)")
    exp.add_argument("--name", metavar="NAME", help="C prefix (default: the path with _ for .)")
    exp.add_argument("--set", action="append", metavar="KEY=VALUE", help="build parameters, as for run")
    exp.set_defaults(func=_cmd_export)


def _add_sweep(sub, common: argparse.ArgumentParser) -> None:
    """``slidingmode sweep``."""
    sw = sub.add_parser("sweep", parents=[common],
                        help="a parameter grid and/or Monte-Carlo sweep of one scenario case, into a store")
    sw.add_argument("scenario", help="scenario id")
    sw.add_argument("--case", metavar="C", help="the case to sweep (default: the scenario's first)")
    sw.add_argument("--grid", action="append", metavar="KEY=START:STOP:NUM",
                    help="a swept parameter: NUM values from START to STOP, or KEY=v1,v2,...; repeatable")
    sw.add_argument("--monte-carlo", type=_positive_int, metavar="N", help="N random samples per grid point")
    sw.add_argument("--perturb", action="append", metavar="KEY=10%",
                    help="perturb KEY uniformly by +-10%% of its value (or +-an absolute amount: KEY=0.05)")
    sw.add_argument("--set", action="append", metavar="KEY=VALUE", help="fixed overrides, as for run")
    sw.add_argument("--seed", type=_nonneg_int, default=0, metavar="N",
                    help="seed of the perturbations and noise (default 0)")
    sw.add_argument("--metrics", metavar="a,b",
                    help="metrics to keep: check keys (see the store) and FUNC:SIGNAL with FUNC in "
                         "max, min, maxabs, rms, mean, final, ptp (default: every check)")
    sw.add_argument("--quick", action="store_true", help="the scenario's quick grid")
    _time_options(sw)
    sw.add_argument("--chunk", type=_positive_int, metavar="K", help="runs per chunk (default: 64)")
    sw.add_argument("--out", required=True, metavar="STORE", help="the store folder (index.json + one file per chunk)")
    _dask_options(sw, resume="continue an interrupted sweep: run only missing chunks")
    sw.set_defaults(func=_cmd_sweep)


def _add_screen(sub, common: argparse.ArgumentParser) -> None:
    """``slidingmode screen``."""
    sc = sub.add_parser("screen", parents=[common],
                        help="critical clearing time of every line fault of a network scenario, into a store")
    sc.add_argument("name", help="a network fault scenario (ieee39-fault, ieee39-classical, wscc9-classical, ...) "
                                 "or a shipped case (ieee39, wscc9)")
    sc.add_argument("--control", action="append", metavar="C",
                    help="the case (controller) to screen: open-loop, hosm, avr-pss, ... (repeatable: side by "
                         "side; default: the scenario's first)")
    sc.add_argument("--contingencies", metavar="LIST",
                    help="comma-separated LINE@BUS or LINE (both ends); default: every line, both ends")
    sc.add_argument("--tol", type=_positive_float, default=1e-4, metavar="S", help="bracket width [s] (1e-4)")
    sc.add_argument("--horizon", type=_positive_float, default=5.0, metavar="S",
                    help="seconds after the fault within which instability must show (5)")
    sc.add_argument("--coarse-dt", type=_positive_float, metavar="S",
                    help="bracket every CCT on this coarser grid first (e.g. 1e-3); the answer's ends are always "
                         "simulated on the scenario's grid")
    sc.add_argument("--scan", type=_nonneg_int, default=0, metavar="K",
                    help="after each bisection probe K durations below the CCT (denser near it) for instability "
                         "windows, and search on below any (default 0)")
    sc.add_argument("--per-round", type=_positive_int, default=1, metavar="K",
                    help="durations per contingency per round (1: bisection, the fewest runs)")
    sc.add_argument("--set", action="append", metavar="KEY=VALUE", help="build-parameter overrides, as for run")
    sc.add_argument("--out", required=True, metavar="DIR", help="the store folder (index.json + one file per round)")
    _dask_options(sc, resume="continue an interrupted screening from its store")
    sc.set_defaults(func=_cmd_screen)


def build_parser() -> argparse.ArgumentParser:
    """The ``slidingmode`` argument parser."""
    common = _Parser(add_help=False)
    common.add_argument("--debug", action="store_true", help="print the full traceback of an internal error")
    parser = _Parser(prog="slidingmode", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                     parents=[common])
    parser.add_argument("--version", action="version", version=f"slidingmode {__version__}")
    sub = parser.add_subparsers(dest="command", required=True,
                                metavar="{list,show,run,reproduce,sweep,screen,warmup,export}")
    for add in (_add_list_show, _add_run, _add_reproduce, _add_warmup, _add_export, _add_sweep, _add_screen):
        add(sub, common)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``slidingmode`` console script; returns the exit code (see the module docstring)."""
    parser = build_parser()
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except UsageError as err:
        print(f"slidingmode: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("slidingmode: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `slidingmode run ... | head`: the reader left; stay quiet as other tools do
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception as err:  # an internal error: one line, or the traceback with --debug
        if debug:
            traceback.print_exc()
        else:
            print(f"slidingmode: internal error: {type(err).__name__}: {_msg(err)} (run with --debug for the "
                  "traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
