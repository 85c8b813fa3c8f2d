"""Scenario outputs and the figure-reproduction report (``slidingmode run`` / ``slidingmode reproduce``).

:func:`save_outputs` writes what one :class:`~slidingmode.scenarios.ScenarioResult`
produced: its figure(s), its metrics (JSON: parameters, checks with their bands,
run times) and, when asked, the signals of every case. :func:`reproduce` runs
every registered scenario (or those named), saves each one's outputs and
renders an ``index.html`` report: per scenario the figure, the metrics beside
their expected bands (docs: models/scenarios, as coded in each scenario's checks) with
pass/fail, the parameters used and the run time. The page is rendered by
Jinja2 with autoescaping (the ``report`` extra), links its figures by relative
path and needs no server.

Quick results (``quick=True``) go to the ``quick/`` folder of the output
directory, so they never overwrite the full results of the same scenario.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import math
import os
import platform
import re
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._plain import plain
from slidingmode._version import __version__

__all__ = ["FIGURE_FORMATS", "SAVE_FORMATS", "output_dir", "output_paths", "output_stem", "run_changes", "save_outputs",
           "reproduce", "render_report",
           "ReportEntry", "require_jinja2"]

FIGURE_FORMATS = ("png", "svg", "pdf")
SAVE_FORMATS = ("npz", "nc", "csv")
QUICK_DIR = "quick"


def output_dir(out: str | Path, *, quick: bool) -> Path:
    """The folder results go to: ``out`` for full runs, ``out/quick`` for quick ones; created and probed.

    Raises
    ------
    OSError
        The folder cannot be created or written (the message names it and why).
    """
    path = Path(out) / QUICK_DIR if quick else Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError as err:
        raise OSError(f"cannot write to the output folder '{out}': {err.strerror or err}"
                      + (f" ('{err.filename}')" if err.filename and str(err.filename) != str(out) else "")) from None
    return path


def require_jinja2():
    """Import Jinja2 or raise an ``ImportError`` saying which extra installs it."""
    try:
        import jinja2
    except ImportError:
        raise ImportError("the report needs Jinja2: pip install 'slidingmode[report]' (or pip install jinja2)") \
            from None
    return jinja2


def check_save_formats(save: Iterable[str]) -> list[str]:
    """Validate ``--save`` formats (``npz``, ``nc``, ``csv``); NetCDF needs xarray (the ``io`` extra)."""
    save = list(dict.fromkeys(save or ()))
    for fmt in save:
        if fmt not in SAVE_FORMATS:
            raise ValueError(f"save format {fmt!r}; expected one of {list(SAVE_FORMATS)}")
    if "nc" in save:
        try:
            import xarray  # noqa: F401
        except ImportError:
            raise ImportError("--save nc writes NetCDF through xarray: pip install 'slidingmode[io]'") from None
    return save


def _figures(fig: Any) -> list[tuple[str, Any]]:
    """A scenario's ``draw`` result as (suffix, Figure) pairs: one Figure, a mapping or a sequence of them."""
    if isinstance(fig, Mapping):
        return [(f"_{k}", f) for k, f in fig.items()]
    if isinstance(fig, (list, tuple)):
        return [(f"_{i + 1}", f) for i, f in enumerate(fig)] if len(fig) > 1 else [("", fig[0])]
    return [("", fig)]


def run_changes(run) -> list[str]:
    """What makes this run other than the scenario's registered one: ``["cases=hosm", "alpha=8", "T=0.1"]``.

    ``run`` is a :class:`~slidingmode.scenarios.ScenarioResult` or, before it runs, the
    :class:`~slidingmode.scenarios.PreparedScenario` (the same answer). Cases left out, build and
    diagram parameters that differ from the case's own, a grid other than the scenario's (full or
    quick) and another seed; empty for the registered run.
    """
    spec = run.spec
    if hasattr(run, "results"):
        cases = tuple(run.results)
        first = next(iter(run.results.values()))
        dt, T, seeds = first.meta["dt"], first.meta["T"], first.meta.get("seeds") or []
    else:
        cases, dt, T = tuple(run.cases), run.grid.dt, run.grid.T
        seeds = [int(s) for s in np.atleast_1d(run.seed)]
    out = []
    if cases != tuple(spec.cases):
        out.append("cases=" + "+".join(cases))
    changed: dict[str, Any] = {}
    for c in cases:
        own = spec.case_params(c)
        for k, v in run.params[c].items():
            if k not in own or plain(own[k]) != plain(v):
                changed.setdefault(k, v)
        for k, v in run.overrides.get(c, {}).items():
            changed.setdefault(k, v)
    out += [f"{k}={_short(v)}" for k, v in sorted(changed.items())]
    grid = spec.quick_grid if run.quick else spec.grid
    if not math.isclose(dt, grid.dt, rel_tol=1e-12):
        out.append(f"dt={dt:g}")
    if not math.isclose(T, grid.T, rel_tol=1e-12):
        out.append(f"T={T:g}")
    if seeds and any(int(x) != int(spec.seed) for x in seeds):
        out.append(f"seed={seeds[0]}")
    return out


def output_paths(prep, out: Path, *, fmt: str = "png", save: Sequence[str] = ()) -> list[Path]:
    """The files :func:`save_outputs` will write for the prepared run ``prep`` (the figure, the JSON, signals).

    Raises
    ------
    OSError
        If one of them exists and cannot be replaced (a folder, a read-only file): found before any run.
    """
    stem = output_stem(prep)
    paths = [out / f"{stem}.{fmt}", out / f"{stem}.json"] + [out / f"{stem}_{c}.{k}" for c in prep.cases for k in save]
    for p in paths:
        if p.is_dir() or (p.exists() and not os.access(p, os.W_OK)):
            raise OSError(f"cannot write the output file '{p}': it is {'a folder' if p.is_dir() else 'read-only'}")
    return paths


def _short(v: Any) -> str:
    v = plain(v)
    text = ",".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) if isinstance(v, list) else (
        f"{v:g}" if isinstance(v, float) else str(v))
    return text


def output_stem(run) -> str:
    """File name stem of a scenario result: its id (``@`` as ``_``), then what makes the run other than the
    registered one (:func:`run_changes`), so that runs of different settings never share a file.

    >>> from slidingmode.scenarios import prepare_scenario  # built, not run
    >>> output_stem(prepare_scenario("smib3-cl", {"exc.ctrl.alpha": 8.0}, cases=["hosm"], quick=True))
    'smib3-cl_v1_cases=hosm_exc.ctrl.alpha=8'
    >>> output_stem(prepare_scenario("smib3-cl", quick=True))  # the registered run
    'smib3-cl_v1'
    """
    return _stem(run.spec, run_changes(run))


def _stem(spec, changes: list[str]) -> str:
    stem = spec.id.replace("@", "_")
    if not changes:
        return stem
    tail = re.sub(r"[^A-Za-z0-9._=+,-]", "-", "_".join(changes))
    if len(tail) > 80:  # keep names short; the hash keeps them apart
        tail = tail[:64] + "-" + hashlib.sha256("_".join(changes).encode()).hexdigest()[:10]
    return f"{stem}_{tail}"


def save_outputs(sres, out: Path, *, fmt: str = "png", save: Sequence[str] = (), dpi: int = 110,
                 extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Write the figure(s), the metrics JSON and (``save``) the signals of a scenario result into ``out``.

    Files are named by :func:`output_stem`: the scenario id with ``@`` as ``_`` for the registered
    run (``smib3-cl_v1.png``, ``smib3-cl_v1.json``, ``smib3-cl_v1_<case>.npz``), followed by what the
    run changed (cases, parameters, grid, seed: ``smib3-cl_v1_cases=hosm_exc.ctrl.alpha=8.json``), so a
    run never replaces the files of a run of other settings. The figure says what changed too.
    Returns the summary that was written to the JSON (``files`` lists every file, figures first).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"figure format {fmt!r}; expected one of {list(FIGURE_FORMATS)}")
    changes = run_changes(sres)
    stem = _stem(sres.spec, changes)
    figures = []
    t0 = time.perf_counter()
    for suffix, fig in _figures(sres.figure()):
        path = out / f"{stem}{suffix}.{fmt}"
        if changes:
            fig.text(0.005, 0.005, "changed: " + ", ".join(changes), fontsize=7, color="0.3", ha="left", va="bottom")
        try:
            fig.savefig(path, dpi=dpi)
        finally:
            plt.close(fig)
        figures.append(path)
    figure_time = time.perf_counter() - t0
    signals = []
    for case, res in sres.results.items():
        for kind in save:
            path = out / f"{stem}_{case}.{kind}"
            {"npz": res.to_npz, "nc": res.to_netcdf, "csv": res.to_csv}[kind](path)
            signals.append(path)
    first = next(iter(sres.results.values()))
    summary = sres.summary()
    summary["grid"] = {"dt": first.meta.get("dt"), "T": first.meta.get("T"),
                       "integrator": first.meta.get("integrator"), "decimation": first.meta.get("decimation")}
    summary["figure_time_s"] = round(figure_time, 3)
    summary["changes"] = changes
    summary.update(extra or {})
    json_path = out / f"{stem}.json"
    summary["figures"] = [p.name for p in figures]
    summary["files"] = [str(p) for p in figures + signals + [json_path]]
    json_path.write_text(json.dumps(summary, indent=1, default=_jsonable, ensure_ascii=False))
    return summary


def _jsonable(obj: Any) -> Any:
    """:func:`~slidingmode._plain.plain`, and the text of anything else (a path, say): a report never fails on it."""
    out = plain(obj)
    return str(obj) if out is obj else out


def metrics_rows(summary: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One row per (case, check) of a summary: case, check, value, band, unit, passed, note."""
    rows = []
    for case, c in summary["cases"].items():
        for name, chk in c["checks"].items():
            rows.append({"case": case, "check": name, "value": chk["value"], "band": chk["band"],
                         "unit": chk["unit"], "passed": chk["passed"], "note": chk["note"]})
    return rows


def skipped_rows(summary: Mapping[str, Any]) -> list[dict[str, str]]:
    """One row per (case, check left out): case, check, why."""
    return [{"case": case, "check": name, "why": why} for case, c in summary["cases"].items()
            for name, why in c.get("skipped", {}).items()]


def fmt_value(v: float | None) -> str:
    """A metric for tables: 4 significant digits, ``nan`` for a missing value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "nan"
    return f"{v:.4g}"


def metrics_table(summary: Mapping[str, Any]) -> str:
    """The metrics of a summary as a plain-text table (case, check, value, band, unit, pass/FAIL)."""
    head = ("case", "check", "value", "band", "unit", "result")
    rows = [(r["case"], r["check"], fmt_value(r["value"]), r["band"], r["unit"], "pass" if r["passed"] else "FAIL")
            for r in metrics_rows(summary)]
    for case, c in summary["cases"].items():
        bad = [s for s in c["status"] if s != "ok"]
        if bad:
            rows.append((case, "run status", bad[0], "ok", "", "FAIL"))
        elif not c["checks"]:
            rows.append((case, "(no check applies on this grid)", "", "", "", ""))
    rows += [(r["case"], r["check"], "", "", "", f"left out: {r['why']}") for r in skipped_rows(summary)]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    lines = ["  ".join(str(x).ljust(w) for x, w in zip(r, widths)).rstrip() for r in (head, *rows)]
    return "\n".join(lines)


# -- the report --------------------------------------------------------------------------------------------------

@dataclasses.dataclass
class ReportEntry:
    """One scenario in the report: its spec, its summary (None if it failed to run) and any error text."""

    spec: Any
    summary: dict[str, Any] | None
    error: str | None = None

    @property
    def passed(self) -> bool:
        return self.error is None and self.summary is not None and bool(self.summary["passed"])


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>slidingmode: reproduced figures{{ " (quick)" if quick }}</title>
<style>
 body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1100px; color: #222; padding: 0 1em; }
 h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
 table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.88em; }
 th, td { border: 1px solid #ddd; padding: 0.25em 0.55em; text-align: left; vertical-align: top; }
 th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
 td.case { white-space: nowrap; }
 .pass { color: #11772d; font-weight: 600; } .fail { color: #b00020; font-weight: 600; }
 .meta { color: #555; font-size: 0.9em; } figure { margin: 0.8em 0; } figure img { max-width: 100%; }
 code { background: #f5f5f5; padding: 0 0.2em; } .note { color: #555; }
</style>
</head>
<body>
<h1>slidingmode {{ version }}: reproduced figures of the chapter{{ " (quick grids)" if quick }}</h1>
<p class="meta">Generated {{ generated }} on {{ machine }} in {{ "%.1f"|format(total_time) }} s.
{% if quick %}Quick grids: short horizons for CI; checks whose horizon the run does not cover are left out.
{% else %}Full grids: the chapter's settings.{% endif %} Expected bands are those of docs: models/scenarios,
as each scenario's checks compute them from the parameters it ran with.</p>
<table id="summary">
<tr><th>scenario</th><th>figure</th><th>what it shows</th><th>checks passed</th><th>result</th><th>run time</th>
<th>drawing</th></tr>
{% for e in entries %}
<tr><td><a href="#{{ e.anchor }}">{{ e.id }}</a></td><td>{{ e.figure }}</td><td>{{ e.title }}</td>
<td class="num">{% if e.n_checks %}{{ e.n_passed }} / {{ e.n_checks }}{% else %}no check on this grid{% endif %}</td>
<td class="{{ 'pass' if e.passed else 'fail' }}">{% if e.error %}error{% elif not e.passed %}FAIL{%
elif e.n_checks %}pass{% else %}ran{% endif %}</td>
<td class="num">{{ "%.2f"|format(e.wall_time) }} s</td><td class="num">{{ "%.2f"|format(e.figure_time) }} s</td></tr>
{% endfor %}
</table>
{% for e in entries %}
<section class="scenario" id="{{ e.anchor }}" data-scenario="{{ e.id }}">
<h2>{{ e.id }}: {{ e.title }} (Fig. {{ e.figure }})</h2>
<p class="meta">Equations {{ e.equations|join(", ") }}. Cases: {{ e.cases|join(", ") }}.
{% if e.grid %}Grid dt = {{ e.grid.dt }} s, T = {{ e.grid.T }} s, {{ e.grid.integrator }},
recorded every {{ e.grid.decimation }} steps.{% endif %} Run time {{ "%.2f"|format(e.wall_time) }} s
(building, compiling where needed, simulating, checking), drawing {{ "%.2f"|format(e.figure_time) }} s.</p>
{% if e.error %}<p class="fail">The scenario did not run: {{ e.error }}</p>{% endif %}
{% for src in e.figures %}
<figure><img src="{{ src }}" alt="figure of {{ e.id }}"><figcaption class="meta">{{ src }}</figcaption></figure>
{% endfor %}
{% if e.rows or e.skipped %}
<table class="metrics">
<tr><th>case</th><th>metric</th><th>value</th><th>expected band</th><th>unit</th><th>result</th><th>band from</th></tr>
{% for r in e.rows %}
<tr><td class="case">{{ r.case }}</td><td>{{ r.check }}</td><td class="num">{{ r.value_text }}</td><td>{{ r.band }}</td>
<td>{{ r.unit }}</td><td class="{{ 'pass' if r.passed else 'fail' }}">{{ "pass" if r.passed else "FAIL" }}</td>
<td class="note">{{ r.note }}</td></tr>
{% endfor %}
{% for r in e.skipped %}
<tr><td class="case">{{ r.case }}</td><td>{{ r.check }}</td><td class="num"></td><td></td><td></td>
<td class="skipped">left out</td><td class="note">{{ r.why }}</td></tr>
{% endfor %}
</table>
{% endif %}
{% if e.cases_detail %}
<table class="params">
<tr><th>case</th><th>run status</th><th>parameters</th><th>run time</th></tr>
{% for c in e.cases_detail %}
<tr><td class="case">{{ c.name }}</td><td class="{{ 'pass' if c.ok else 'fail' }}">{{ c.status }}</td>
<td>{% for k, v in c.params %}<code>{{ k }}={{ v }}</code> {% endfor %}</td>
<td class="num">{{ "%.2f"|format(c.wall_time) }} s</td></tr>
{% endfor %}
</table>
{% endif %}
</section>
{% endfor %}
</body>
</html>
"""


def _entry_context(e: ReportEntry) -> dict[str, Any]:
    spec, s = e.spec, e.summary
    ctx = {"id": spec.id, "anchor": spec.id.replace("@", "_"), "title": spec.title, "figure": spec.figure,
           "equations": list(spec.equations), "cases": list(spec.cases), "error": e.error, "passed": e.passed,
           "figures": [], "rows": [], "cases_detail": [], "grid": None, "wall_time": 0.0, "figure_time": 0.0,
           "n_checks": 0, "n_passed": 0, "skipped": []}
    if s is None:
        return ctx
    rows = metrics_rows(s)
    for r in rows:
        r["value_text"] = fmt_value(r["value"])
    ctx.update(figures=list(s.get("figures", [])), rows=rows, skipped=skipped_rows(s), grid=s.get("grid"),
               wall_time=s["wall_time_s"],
               figure_time=s.get("figure_time_s", 0.0),
               n_checks=len(rows), n_passed=sum(bool(r["passed"]) for r in rows))
    for name, c in s["cases"].items():
        params = [(k, _short(v)) for k, v in c["params"].items()] + [(k, _short(v)) for k, v in
                                                                      c.get("overrides", {}).items()]
        status = sorted(set(c["status"]))
        ctx["cases_detail"].append({"name": name, "status": ", ".join(status), "ok": status == ["ok"],
                                    "params": params, "wall_time": c["wall_time_s"]})
    return ctx


def _short(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return str(v)


def render_report(entries: Sequence[ReportEntry], path: str | Path, *, quick: bool, total_time: float) -> Path:
    """Render ``index.html`` (Jinja2, autoescaped) for the scenarios in ``entries``; figures linked relatively."""
    jinja2 = require_jinja2()
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True)
    html = env.from_string(_TEMPLATE).render(
        entries=[_entry_context(e) for e in entries], quick=quick, total_time=total_time, version=__version__,
        generated=datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z"),
        machine=f"{platform.node() or 'this machine'} ({os.cpu_count()} cores, Python {platform.python_version()})")
    path = Path(path)
    path.write_text(html, encoding="utf-8")
    return path


def reproduce(names: Sequence[str] | None = None, *, quick: bool = False, out: str | Path = "out",
              progress: Callable[[str, str], None] | None = None,
              on_prepared: Callable[[list], None] | None = None,
              bars: bool = False, workers: int = 1, on_compiled: Callable[[object], None] | None = None,
              prepared: Sequence[Any] | None = None) -> tuple[Path, list[ReportEntry]]:
    """Run every registered scenario (or ``names``), save each figure and metrics, render ``index.html``.

    Every scenario is resolved and built before any runs (a bad name or an
    unwritable ``out`` raises first). A scenario that fails while running is
    reported as an error in the page; the others still run.

    Parameters
    ----------
    names : sequence of str, optional
        Scenario ids (``"smib3-cl"`` or ``"smib3-cl@v1"``); default every registered one.
    quick : bool
        The quick grids; outputs go to ``out/quick``.
    out : path
        Output folder (figures as PNG, one JSON per scenario, ``report.json``, ``index.html``).
    progress : callable, optional
        ``progress(scenario_id, case)`` before each case is simulated.
    on_prepared : callable, optional
        Called with the list of prepared scenarios once all are built.
    bars : bool
        Show each run's progress bar (``simulate(progress=True)``).
    workers : int
        With more than one, the distinct loops of every scenario are first
        compiled in that many processes (:func:`slidingmode.scenarios.warmup`),
        then the scenarios run one after another from the disk cache.
    on_compiled : callable, optional
        Called with each :class:`~slidingmode.scenarios.WarmEntry` of that phase.
    prepared : sequence of PreparedScenario, optional
        The scenarios already built by the caller (``prepare_scenario(..., quick=quick)``), instead of
        building ``names`` again.

    Returns
    -------
    (Path, list of ReportEntry)
        The page and one entry per scenario.
    """
    from slidingmode.scenarios import get_scenario, list_scenarios, prepare_scenario, warmup

    t0 = time.perf_counter()
    require_jinja2()
    folder = output_dir(out, quick=quick)
    if prepared is None:
        specs = [get_scenario(n) for n in names] if names else list_scenarios()
        prepared = [prepare_scenario(s, quick=quick) for s in {s.id: s for s in specs}.values()]
    if on_prepared is not None:
        on_prepared(prepared)
    if workers > 1:
        warmup(prepared=prepared, workers=workers, progress=on_compiled)
    entries = []
    for prep in prepared:
        try:
            sres = prep.run(None if progress is None else (lambda c, i=prep.spec.id: progress(i, c)), bars=bars)
            entries.append(ReportEntry(prep.spec, save_outputs(sres, folder)))
        except Exception as err:  # reported in the page; the other scenarios still run
            entries.append(ReportEntry(prep.spec, None, f"{type(err).__name__}: {err}"))
    total = time.perf_counter() - t0
    index = render_report(entries, folder / "index.html", quick=quick, total_time=total)
    (folder / "report.json").write_text(json.dumps(
        {"quick": quick, "total_time_s": round(total, 3), "passed": all(e.passed for e in entries),
         "scenarios": {e.spec.id: (e.summary if e.summary is not None else {"error": e.error}) for e in entries}},
        indent=1, default=_jsonable, ensure_ascii=False))
    return index, entries
