"""The documentation (issue 22): no citation of the unpublished specification, citations that resolve, the guide's
code runs, the generated tables and gallery cover the code, and (once built) the pages render their maths offline.

The specification the code used to cite (``MODELS.md``) is not shipped; the docs pages replace it, and docstrings
cite them as ``docs: models/<page>#<section>``. Each model page declares its sections as MyST targets
``(<page>-<section>)=``, which is what a citation must name (the Sphinx build links them and fails on a missing one).
"""

from __future__ import annotations

import doctest
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "slidingmode"
DOCS = ROOT / "docs"
GUIDE = DOCS / "guide"
BUILT = DOCS / "_build" / "html"

#: Any mention of the specification file: ``MODELS.md``, ``MODELS.md's``, ``MODELS'`` (not ``PLANT_MODELS``).
SPEC = re.compile(r"\bMODELS\b")
CITATION = re.compile(r"docs: models/([a-z0-9-]+)(?:#([a-z0-9-]+))?")
TARGET = re.compile(r"^\(([a-z0-9-]+)\)=\s*$", re.M)


def _source_files():
    for path in sorted(SRC.rglob("*")):
        if path.is_file() and path.suffix in (".py", ".json", ".txt", ".md", ".html", ".j2") \
                and "__pycache__" not in path.parts:
            yield path


def _hits(path: Path) -> list[str]:
    return [f"{path.relative_to(ROOT)}:{i}: {line.strip()[:100]}"
            for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if SPEC.search(line)]


def test_src_never_cites_the_unpublished_specification():
    hits = [h for p in _source_files() for h in _hits(p)]
    assert not hits, "cite the docs pages (docs: models/<page>#<section>) instead of MODELS.md:\n" + "\n".join(hits)


def test_readme_never_cites_the_unpublished_specification():
    hits = _hits(ROOT / "README.md")
    assert not hits, "\n".join(hits)


def _targets() -> dict[str, set[str]]:
    """Model page -> the labels it declares."""
    return {p.stem: set(TARGET.findall(p.read_text(encoding="utf-8"))) for p in (DOCS / "models").glob("*.md")}


def test_every_citation_names_a_page_and_section_that_exist():
    targets = _targets()
    bad = []
    for path in _source_files():
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\bdocs:\s*$", line):
                bad.append(f"{path.relative_to(ROOT)}:{i}: a citation split across lines (keep 'docs: models/…' whole)")
            for m in CITATION.finditer(line):
                page, section = m.groups()
                if page not in targets or (section and f"{page}-{section}" not in targets[page]):
                    bad.append(f"{path.relative_to(ROOT)}:{i}: {m.group(0)}")
    assert not bad, "citations of missing model pages or sections:\n" + "\n".join(bad)
    assert sum(len(CITATION.findall(p.read_text(encoding="utf-8"))) for p in _source_files()) > 150


def test_model_pages_keep_the_chapter_equation_numbers_as_anchors():
    labels = set().union(*_targets().values())
    for eq in ("18-1", "18-3", "18-12", "18-16", "18-17", "18-18", "18-22", "18-24", "18-30", "18-36", "18-38"):
        assert f"eq-{eq}" in labels, eq


# -- the guide's code -------------------------------------------------------------------------------------------

FENCE = re.compile(r"^```pycon\n(.*?)^```", re.M | re.S)


def _guide_pages():
    return sorted(p for p in GUIDE.glob("*.md") if FENCE.search(p.read_text(encoding="utf-8")))


def test_every_guide_page_with_a_topic_has_examples():
    pages = {p.stem for p in _guide_pages()}
    assert {"install", "first-loop", "plants", "batches", "events", "power", "sweeps", "design", "results",
            "performance"} <= pages


@pytest.mark.parametrize("page", _guide_pages(), ids=lambda p: p.stem)
def test_guide_examples_run(page: Path, tmp_path, monkeypatch):
    """Every ``pycon`` block of a guide page, in order, in one namespace, as doctests (ELLIPSIS and
    NORMALIZE_WHITESPACE on), in a scratch working directory."""
    text = page.read_text(encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    parser = doctest.DocTestParser()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    # a real module, so kernels defined in the examples find their globals when the engine compiles them
    module = types.ModuleType(f"slidingmode_guide_{page.stem.replace('-', '_')}")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    globs = module.__dict__
    failures = []
    for m in FENCE.finditer(text):
        lineno = text[: m.start()].count("\n") + 1
        test = parser.get_doctest(m.group(1), globs, f"{page.name}:{lineno}", str(page), lineno)
        test.globs = globs  # DocTest copies its globals; the page's blocks share one namespace
        out: list[str] = []
        result = runner.run(test, out=out.append, clear_globs=False)
        if result.failed:
            failures.append("".join(out))
    assert not failures, "\n".join(failures)


# -- generated pages --------------------------------------------------------------------------------------------


def _smdocs():
    spec = importlib.util.spec_from_file_location("smdocs", DOCS / "_ext" / "smdocs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_parameter_tables_list_every_field_of_every_parameter_class(tmp_path):
    import dataclasses

    smdocs = _smdocs()
    path = tmp_path / "parameters.md"
    n = smdocs.write_parameters(path)
    text = path.read_text(encoding="utf-8")
    classes = smdocs.param_classes()
    assert n == len(classes) >= 30
    names = {c.__name__ for c, _ in classes}
    assert {"SMIB6Params", "MultiMachineParams", "TRASParams", "LevantParams", "SlaveImpedanceSMCParams"} <= names
    for cls, _ in classes:
        assert f"### {cls.__name__}\n" in text
        for f in dataclasses.fields(cls):
            row = next((r for r in text.splitlines() if r.startswith(f"| `{f.name}` |")), None)
            assert row is not None, (cls.__name__, f.name)
    # one row read back: unit, default and bounds as the metadata says
    assert "| `H` | s | 3.542 | > 0 | scalar | inertia constant |" in text


def test_gallery_has_a_page_per_scenario_with_its_defaults_and_command(tmp_path):
    from slidingmode.scenarios import list_scenarios

    smdocs = _smdocs()
    names = smdocs.write_gallery(tmp_path / "gallery", tmp_path / "no-quick-run")
    specs = list_scenarios()
    assert len(names) == len(specs) >= 10
    for spec in specs:
        page = (tmp_path / "gallery" / f"{spec.id.replace('@', '_')}.md").read_text(encoding="utf-8")
        assert f"slidingmode run {spec.id}" in page
        for case in spec.cases:
            assert f"| `{case}` |" in page
        for k in spec.defaults:
            assert f"| `{k}` |" in page, (spec.id, k)


# -- the built site (after `sphinx-build -W -b html docs docs/_build/html`) --------------------------------------

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _dom(page: Path) -> str:
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=10000",
           "--allow-file-access-from-files", "--dump-dom", page.as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True).stdout


@pytest.mark.skipif(not (BUILT / "index.html").exists(), reason="docs not built (sphinx-build -W -b html docs "
                                                                 "docs/_build/html)")
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium")
def test_built_pages_render_their_maths_offline():
    """The index and a model page open from disk in headless Chromium; MathJax (vendored, no network) typesets
    the model page's equations, and the scripts the pages load are all local."""
    index = _dom(BUILT / "index.html")
    assert "slidingmode" in index and "Models" in index
    page = BUILT / "models" / "smib.html"
    html = page.read_text(encoding="utf-8")
    assert "https://" not in "".join(re.findall(r"<script[^>]*src=\"([^\"]+)\"", html)), "a script from the network"
    dom = _dom(page)
    assert dom.count("<mjx-container") > 20, "MathJax did not typeset the equations"
    assert "math notranslate" in html


@pytest.mark.skipif(not (BUILT / "index.html").exists(), reason="docs not built")
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium")
def test_built_model_pages_have_no_maths_errors():
    """MathJax shows a formula it cannot typeset as a red error box (``mjx-merror``), which no build warning
    catches (e.g. ``\\tag`` inside Sphinx's ``split`` wrapper): every model page must have none."""
    bad = {}
    for page in sorted((BUILT / "models").glob("*.html")):
        dom = _dom(page)
        if "<mjx-merror" in dom:
            bad[page.name] = re.findall(r'data-mjx-error="([^"]*)"', dom)[:3]
    assert not bad, bad


@pytest.mark.skipif(not (BUILT / "index.html").exists(), reason="docs not built")
def test_built_gallery_figures_exist():
    """Every figure a gallery page shows is a file beside it (the quick run's PNGs, when they were there)."""
    pages = sorted((BUILT / "_generated" / "gallery").glob("*.html"))
    assert pages
    for page in pages:
        for src in re.findall(r"<img[^>]*src=\"([^\"]+)\"", page.read_text(encoding="utf-8")):
            assert (page.parent / src).is_file(), (page.name, src)


if __name__ == "__main__":  # pragma: no cover - run one guide page by hand: python tests/test_docs.py first-loop
    sys.exit(pytest.main([__file__, "-p", "no:xdist", "-q", "-k", " or ".join(sys.argv[1:]) or "guide",
                          "-o", "addopts="] + (["-x"] if os.environ.get("CI") else [])))
