"""Sphinx extension of the slidingmode docs: pages generated from the code, and citation links.

:func:`generate` (called by ``conf.py``, before Sphinx looks for sources) writes, under ``docs/_generated/`` and
``docs/api/`` (neither tracked by git):

* ``parameters.md``: one table per parameter class (every ``@paramclass`` class of the package), with each
  field's unit, default, bounds and doc read from its ``param(...)`` metadata, and the blocks that use it;
* ``gallery/<name>.md`` and ``gallery/index.md``: one page per registered scenario (purpose, figure and
  equations, cases, build parameters with defaults and docs, grids, the claims its checks make and, where a
  quick run left them in ``out/quick/``, its figure and the measured checks with their bands and sources);
* ``api/<module>.rst``: per public module an autosummary of its ``__all__``.

It also turns the plain citations of the docstrings, ``docs: models/<page>#<section>`` (what ``help()`` shows),
into links in the API pages: the target is the label ``<page>-<section>`` that the model page declares, so a
citation of a section that does not exist is an undefined label, i.e. a warning, i.e. a failed ``-W`` build.

Nothing here runs a simulation.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import json
import math
import pkgutil
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np

#: A citation of the model docs in the code: ``docs: models/smib#sixth-order`` or ``docs: models/observers``.
CITATION = re.compile(r"docs: models/([a-z0-9-]+)(?:#([a-z0-9-]+))?")

DOCS = Path(__file__).resolve().parents[1]
GENERATED = DOCS / "_generated"
ROOT = DOCS.parent


def citation_target(page: str, section: str | None) -> tuple[str, str]:
    """``("ref", "<page>-<section>")`` or ``("doc", "/models/<page>")`` for one citation."""
    return ("ref", f"{page}-{section}") if section else ("doc", f"/models/{page}")


def _rst_link(m: re.Match) -> str:
    role, target = citation_target(m.group(1), m.group(2))
    return f":{role}:`{m.group(0)} <{target}>`"


def _md_link(text: str) -> str:
    """Citations in generated Markdown as MyST roles."""
    def repl(m: re.Match) -> str:
        role, target = citation_target(m.group(1), m.group(2))
        return f"{{{role}}}`{m.group(0)} <{target}>`"
    return CITATION.sub(repl, text)


_INLINE = re.compile(r"(``.*?``|:[a-z:]+:`[^`]*`|`[^`]*`_{0,2})")
_EMPHASIS = re.compile(r"(?<![\w*\\])(\*{1,2})[^\s*][^*]*?(?<=\S)\1(?![\w*])")


def _escape_plain(text: str) -> str:
    """Escape ``|`` and stray ``*`` of plain-text maths (``|f^(n+1)|``, ``δ*``, ``(*batch, n)``)."""
    keep: list[str] = []

    def hold(m: re.Match) -> str:
        keep.append(m.group(0))
        return f"\x00{len(keep) - 1}\x00"

    text = _EMPHASIS.sub(hold, text)
    text = re.sub(r"(?<!\\)([|*])", r"\\\1", text)
    return re.sub("\x00(\\d+)\x00", lambda m: keep[int(m.group(1))], text)


def _prose_lines(lines: list[str]):
    """Indices of the lines of a docstring that are running text: not doctests, directive bodies, literal
    blocks, tables or section underlines."""
    skip_indent = None  # inside a block that must stay verbatim: the indentation of the line that opened it
    in_doctest = False
    for i, line in enumerate(lines):
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        if in_doctest:
            if not stripped:
                in_doctest = False
            continue
        if skip_indent is not None:
            if not stripped or indent > skip_indent:
                continue
            skip_indent = None
        if stripped.startswith(">>>"):
            in_doctest = True
            continue
        if stripped.startswith("..") or stripped.endswith("::"):
            skip_indent = indent
            if stripped.startswith(".."):
                continue
        grid_table = stripped.startswith(("+-", "+=")) or (stripped.startswith("| ") and stripped.endswith(" |"))
        if not stripped or grid_table or set(stripped) <= set("=-~^ "):
            continue
        yield i


def _escape_docstring(app, what, name, obj, options, lines: list[str]) -> None:
    """autodoc-process-docstring, before numpydoc: docstrings are written to read well in ``help()``, with
    plain-text maths such as ``|z_i − f^(i)| <= μ_i L τ^(n−i+1)``; RST would take ``|...|`` for a substitution
    and a lone ``*`` for emphasis. Escape them in running text (outside inline literals and roles), so the
    rendered page shows what ``help()`` shows."""
    for i in _prose_lines(lines):
        parts = _INLINE.split(lines[i])
        lines[i] = "".join(p if j % 2 else _escape_plain(p) for j, p in enumerate(parts))


def _link_citations(app, what, name, obj, options, lines: list[str]) -> None:
    """autodoc-process-docstring: link every citation that is not inside inline literals or maths."""
    for i in list(_prose_lines(lines)):
        line = lines[i]
        if "docs: models/" not in line:
            continue
        parts = re.split(r"(``.*?``|:math:`[^`]*`|`[^`]*`)", line)
        lines[i] = "".join(p if j % 2 else CITATION.sub(_rst_link, p) for j, p in enumerate(parts))


# -- parameter tables ---------------------------------------------------------------------------------------------


def _walk_modules():
    import slidingmode

    yield slidingmode
    for m in pkgutil.walk_packages(slidingmode.__path__, "slidingmode."):
        yield importlib.import_module(m.name)


def _is_paramclass(obj: Any) -> bool:
    post = getattr(obj, "__post_init__", None)
    return (inspect.isclass(obj) and dataclasses.is_dataclass(obj)
            and "paramclass" in getattr(post, "__qualname__", ""))


def _public_home(cls: type, modules: list) -> str:
    """The public module that exports ``cls`` (``slidingmode.blocks``), else its own module."""
    best = None
    for mod in modules:
        if cls.__name__ in getattr(mod, "__all__", ()) and getattr(mod, cls.__name__, None) is cls:
            if best is None or len(mod.__name__) < len(best):
                best = mod.__name__
    return best or cls.__module__


def _fmt_value(v: Any) -> str:
    if isinstance(v, np.ndarray):
        if v.size <= 6:
            return "(" + ", ".join(_fmt_value(float(x)) for x in v.ravel()) + ")" + \
                (f" shape {v.shape}" if v.ndim > 1 else "")
        return f"array, shape {v.shape}"
    if isinstance(v, float):
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        return f"{v:.6g}"
    if isinstance(v, (tuple, list)):
        return "(" + ", ".join(_fmt_value(x) for x in v) + ")"
    return repr(v)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _code(text: str) -> str:
    return f"`{text}`" if text else ""


def _first_paragraph(doc: str | None) -> str:
    doc = inspect.cleandoc(doc or "")
    return doc.split("\n\n")[0].replace("\n", " ").strip()


def param_classes() -> list[tuple[type, str]]:
    """Every parameter class of the package with its public home module, sorted by home and name."""
    modules = list(_walk_modules())
    found: dict[type, str] = {}
    for mod in modules:
        for obj in vars(mod).values():
            if _is_paramclass(obj) and obj.__module__.startswith("slidingmode"):
                found.setdefault(obj, _public_home(obj, modules))
    return sorted(found.items(), key=lambda kv: (kv[1], kv[0].__name__))


def block_users(modules: list) -> dict[type, list[str]]:
    """Parameter class -> the public block classes whose ``Params`` it is."""
    from slidingmode.blocks import Block

    out: dict[type, set[str]] = {}
    for mod in modules:
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name, None)
            if inspect.isclass(obj) and issubclass(obj, Block) and getattr(obj, "Params", None) is not None:
                out.setdefault(obj.Params, set()).add(f"{obj.__module__.rsplit('._', 1)[0]}.{obj.__name__}")
    return {k: sorted(v) for k, v in out.items()}


def write_parameters(path: Path) -> int:
    from slidingmode.params import field_info

    modules = list(_walk_modules())
    users = block_users(modules)
    lines = []
    classes = param_classes()
    groups: dict[str, list[type]] = {}
    for cls, home in classes:
        groups.setdefault(home, []).append(cls)
    for home, members in groups.items():
        lines += [f"## `{home}`", ""]
        for cls in members:
            qual = f"{home}.{cls.__name__}"
            lines += [f"(param-{cls.__name__.lower()})=", f"### {cls.__name__}", ""]
            summary = _first_paragraph(cls.__doc__)
            if summary and not summary.startswith(f"{cls.__name__}("):  # not dataclass's generated signature
                lines += [_md_link(_md_escape_roles(summary)), ""]
            ref = f"{{class}}`~{qual}`" if home != cls.__module__ else f"`{qual}`"
            used = users.get(cls, [])
            lines += [f"Class {ref}" + (f"; parameters of {', '.join(f'{{class}}`~{u}`' for u in used)}." if used
                                           else "."), ""]
            rows = field_info(cls)
            if not rows:
                lines += ["No parameters.", ""]
                continue
            lines += ["| field | unit | default | allowed | shape | meaning |", "|---|---|---|---|---|---|"]
            for r in rows:
                shape = "scalar" if not r["shape"] else "(" + ", ".join(map(str, r["shape"])) + ")"
                lines.append(f"| `{r['name']}` | {_cell(r['unit'])} | {_cell(_fmt_value(r['default']))} | "
                             f"{_cell(r['range'])} | {shape} | {_cell(_md_link(r['doc']))} |")
            lines.append("")
    head = [
        "(parameters)=",
        "# Parameter tables",
        "",
        f"Every parameter class of the package ({len(classes)} classes), generated at build time from the "
        "`param(...)` metadata of its fields (unit, default, bounds, doc), so a table cannot drift from the "
        "code. *Allowed* is what the class checks on construction; an error names the class, field, value and "
        "unit (`SMIB6Params.H=-1.0 [s] must be > 0`). Named dimensions in *shape* (`n`: machines) must agree "
        "between the fields that use them. Structural integers (a differentiator's order, the number of "
        "machines) are constructor arguments of the blocks, not parameters.",
        "",
        "Diagram parameters nest by block name: `loop.params.with_values({\"ctrl.alpha\": 8.0})` sets field "
        "`alpha` of the block named `ctrl` (see {doc}`/guide/first-loop`).",
        "",
    ]
    path.write_text("\n".join(head + lines), encoding="utf-8")
    return len(classes)


# -- scenario gallery ---------------------------------------------------------------------------------------------


def _param_docs(func) -> dict[str, str]:
    """Parameter name -> description from a numpydoc docstring (``Parameters`` section)."""
    from numpydoc.docscrape import FunctionDoc

    try:
        doc = FunctionDoc(func)
    except Exception:  # pragma: no cover - a docstring numpydoc cannot parse
        return {}
    out = {}
    for p in doc["Parameters"]:
        for name in p.name.split(","):
            out[name.strip()] = " ".join(p.desc).strip()
    return out


def _stem(spec) -> str:
    return spec.id.replace("@", "_")


def _md_escape_roles(text: str) -> str:
    """RST inline markup of docstrings to MyST: ``x`` -> `x`, :class:`~a.B` -> {class}`~a.B`."""
    text = re.sub(r":([a-z]+):`([^`]+)`", r"{\1}`\2`", text)
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    return text


def _grid_text(g) -> str:
    return f"dt = {g.dt:g} s, T = {g.T:g} s ({g.n:,} steps)"


def write_gallery(folder: Path, quick_dir: Path) -> list[str]:
    from slidingmode.scenarios import list_scenarios

    if folder.exists():
        shutil.rmtree(folder)
    (folder / "figures").mkdir(parents=True)
    specs = list_scenarios()
    names = []
    index = [
        "(gallery)=",
        "# Scenario gallery",
        "",
        "Every registered scenario, generated from the registry (`slidingmode.scenarios.list_scenarios()`): what "
        "it shows, its cases, the build parameters with their defaults, the grids and the claims its checks "
        "make. Figures and measured checks come from the quick run, `slidingmode reproduce --quick --out out`, "
        "when its output (`out/quick/`) exists at build time; the docs build itself never simulates. The "
        "reference values the checks encode are explained in {doc}`/models/scenarios`.",
        "",
        "| scenario | figure | what it shows | cases |",
        "|---|---|---|---|",
    ]
    for spec in specs:
        stem = _stem(spec)
        names.append(stem)
        index.append(f"| {{doc}}`{spec.id} <{stem}>` | {_cell(spec.figure)} | {_cell(spec.title)} | "
                     f"{', '.join(f'`{c}`' for c in spec.cases)} |")
        (folder / f"{stem}.md").write_text(_scenario_page(spec, folder, quick_dir), encoding="utf-8")
    index += ["", "```{toctree}", ":hidden:", "", *names, "```", ""]
    (folder / "index.md").write_text("\n".join(index), encoding="utf-8")
    return names


def _scenario_page(spec, folder: Path, quick_dir: Path) -> str:
    stem = _stem(spec)
    build = spec.build
    pdocs = _param_docs(build)
    defaults = spec.defaults
    lines = [f"(scenario-{spec.name})=", f"# {spec.id}", "", f"**{spec.title}**", ""]
    lines += [f"- Figure: {spec.figure}", f"- Equations: {', '.join(spec.equations) or '—'}",
              f"- Build function: {{func}}`{build.__module__.rsplit('._', 1)[0]}.{build.__name__}`",
              f"- Full grid: {_grid_text(spec.grid)}; quick grid: {_grid_text(spec.quick_grid)}",
              f"- Seed: {spec.seed}", ""]
    purpose = inspect.cleandoc(build.__doc__ or "").split("\nParameters\n")[0].strip()
    if purpose:
        lines += ["## Purpose", "", _md_link(_md_escape_roles(purpose)), ""]
    lines += ["## Reproduce", "", "```bash",
              "# every case on the full grid: the figure and the metrics (JSON) in out/",
              f"slidingmode run {spec.id}",
              "# the quick grid (as CI runs it): results in out/quick/",
              f"slidingmode run {spec.id} --quick",
              "# the cases, grids and every parameter that --set accepts",
              f"slidingmode show {spec.id}",
              "```", ""]
    fig = quick_dir / f"{stem}.png"
    if fig.exists():
        shutil.copy2(fig, folder / "figures" / fig.name)
        lines += ["## Figure (quick grid)", "", f"```{{figure}} figures/{fig.name}", f":alt: {spec.id}, quick grid",
                  ":width: 100%", "",
                  "Made by `slidingmode reproduce --quick`: the quick grid is shorter than the chapter's, so the "
                  "figure shows the start of the full run.", "```", ""]
    lines += ["## Cases", "", "| case | changes from the defaults |", "|---|---|"]
    for case, over in spec.cases.items():
        txt = ", ".join(f"`{k} = {_fmt_value(v)}`" for k, v in over.items()) or "the defaults"
        lines.append(f"| `{case}` | {_cell(txt)} |")
    lines += ["", "## Build parameters", "",
              "Defaults from the signature of the build function (the one place they are written); override "
              f"with `--set NAME=VALUE` or `run_scenario(\"{spec.id}\", params={{...}})`.", "",
              "| parameter | default | meaning |", "|---|---|---|"]
    for k, v in defaults.items():
        lines.append(f"| `{k}` | {_cell(_fmt_value(v))} | {_cell(_md_link(_md_escape_roles(pdocs.get(k, ''))))} |")
    lines += ["", "## Checks", ""]
    chk_doc = inspect.cleandoc(spec.checks.__doc__ or "")
    if chk_doc:
        lines += ["What the checks claim (their bands are computed from the parameters each run records):", "",
                  _md_link(_md_escape_roles(chk_doc)), ""]
    summary = quick_dir / f"{stem}.json"
    if summary.exists():
        data = json.loads(summary.read_text(encoding="utf-8"))
        lines += ["Measured on the quick grid (`out/quick/`, "
                  f"{'passed' if data.get('passed') else 'FAILED'}); checks whose horizon the quick run does not "
                  "cover are left out:", ""]
        for case, c in data.get("cases", {}).items():
            checks = c.get("checks", {})
            if not checks:
                continue
            lines += [f"**Case `{case}`**", "", "| check | value | band | unit | passed | source |",
                      "|---|---|---|---|---|---|"]
            for name, ch in checks.items():
                val = ch.get("value")
                val_txt = "NaN" if val is None or (isinstance(val, float) and math.isnan(val)) else f"{val:.4g}"
                lines.append(f"| {_cell(name)} | {val_txt} | {_cell(ch.get('band', ''))} | {_cell(ch.get('unit', ''))}"
                             f" | {'yes' if ch.get('passed') else '**no**'} | {_cell(_md_link(ch.get('note', '')))} |")
            lines.append("")
    else:
        lines += ["No quick-run output was found at build time (`out/quick/`), so no measured checks are shown; "
                  "run `slidingmode reproduce --quick --out out` before building to include them.", ""]
    return "\n".join(lines)


# -- hooks ---------------------------------------------------------------------------------------------------------


def generate(quick_dir: str | Path = "out/quick") -> None:
    """Write every generated page; ``conf.py`` calls it, so the files exist before Sphinx looks for sources."""
    GENERATED.mkdir(exist_ok=True)
    n = write_parameters(GENERATED / "parameters.md")
    quick = Path(quick_dir)
    quick = quick if quick.is_absolute() else ROOT / quick
    pages = write_gallery(GENERATED / "gallery", quick)
    write_api(DOCS / "api")
    print(f"smdocs: {n} parameter classes, {len(pages)} scenario pages (figures from {quick})")


API_MODULES = ("slidingmode", "slidingmode.diagram", "slidingmode.subsystem", "slidingmode.engine",
               "slidingmode.results", "slidingmode.params", "slidingmode.blocks", "slidingmode.plants",
               "slidingmode.algorithms", "slidingmode.metrics", "slidingmode.power", "slidingmode.design",
               "slidingmode.analysis", "slidingmode.scenarios", "slidingmode.sweep", "slidingmode.plotting",
               "slidingmode.report", "slidingmode.codegen")  # metrics before analysis: its page owns the metrics


def write_api(folder: Path) -> list[str]:
    """One page per public module: its docstring and an autosummary of its ``__all__`` (one page per name)."""
    if folder.exists():
        shutil.rmtree(folder)  # names removed from an __all__ must not leave stale pages
    folder.mkdir(parents=True)
    pages = []
    home: dict[int, str] = {}  # id(obj) -> the first module page that documents it (the front door first)
    for name in API_MODULES:
        mod = importlib.import_module(name)
        public = list(getattr(mod, "__all__", ()))
        funcs = [n for n in public if inspect.isroutine(getattr(mod, n))]
        classes = [n for n in public if inspect.isclass(getattr(mod, n))]
        data = [n for n in public if n not in funcs and n not in classes]
        out = [name, "=" * len(name), "", f".. automodule:: {name}", "   :no-members:", "",
               f".. currentmodule:: {name}", ""]
        again = []
        for title, names in (("Classes", classes), ("Functions", funcs)):
            own = [n for n in names if home.setdefault(id(getattr(mod, n)), f"{name}.{n}") == f"{name}.{n}"]
            again += [home[id(getattr(mod, n))] for n in names if n not in own]
            if own:
                out += [title, "-" * len(title), "", ".. autosummary::", "   :toctree: generated", "",
                        *[f"   {n}" for n in own], ""]
        if again:
            out += ["Also exported here", "------------------", "",
                    "Documented under the name they are first exported as.", "", ".. autosummary::", "",
                    *[f"   {full}" for full in again], ""]
        if data:
            out += ["Constants", "---------", ""]
            for n in data:
                out += [f".. autodata:: {n}", "   :no-value:", ""]
        (folder / f"{name}.rst").write_text("\n".join(out), encoding="utf-8")
        pages.append(name)
    return pages


def setup(app):
    app.connect("autodoc-process-docstring", _escape_docstring, priority=100)  # before numpydoc (500)
    app.connect("autodoc-process-docstring", _link_citations)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}


__all__ = ["CITATION", "citation_target", "param_classes", "write_parameters", "write_gallery", "write_api", "generate",
           "setup"]
