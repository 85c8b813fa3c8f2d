"""`slidingmode reproduce`: the figures and the index.html report, parsed and opened in headless Chromium."""

from __future__ import annotations

import html.parser
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from slidingmode.scenarios import get_scenario

SCENARIOS = ["smib3-cl"]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report")
    proc = subprocess.run([sys.executable, "-m", "slidingmode.cli", "reproduce", *SCENARIOS, "--quick", "--out",
                           str(out)], capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"},
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.splitlines()[-1] == f"report: {out / 'quick' / 'index.html'}"
    return out / "quick"


class _Page(html.parser.HTMLParser):
    """Sections (data-scenario), images (src) and the metric rows (cell texts) of the report."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: list[str] = []
        self.images: list[str] = []
        self.rows: dict[str, list[list[str]]] = {}
        self._table: str | None = None
        self._row: list[str] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a["data-scenario"])
        elif tag == "img":
            self.images.append(a["src"])
        elif tag == "table" and a.get("class") == "metrics":
            self._table = self.sections[-1]
            self.rows.setdefault(self._table, [])
        elif tag == "tr" and self._table:
            self._row = []
        elif tag == "td" and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            if self._row:
                self.rows[self._table].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def test_report_holds_every_figure_and_each_metric_beside_its_band(report):
    page = _Page()
    raw = (report / "index.html").read_text()
    page.feed(raw)
    ids = [get_scenario(n).id for n in SCENARIOS]
    assert page.sections == ids
    for src in page.images:  # relative links to files beside the page: readable without a server
        assert "/" not in src and (report / src).stat().st_size > 10_000
    data = json.loads((report / "report.json").read_text())
    assert data["passed"] and list(data["scenarios"]) == ids
    for sid in ids:
        s = data["scenarios"][sid]
        assert s["figures"] and all(f in page.images for f in s["figures"])
        expected = [[case, name, c["band"], c["unit"], "pass" if c["passed"] else "FAIL"]
                    for case, cs in s["cases"].items() for name, c in cs["checks"].items()]
        expected += [[case, name, "", "", "left out"]  # the checks the quick grid cannot make, with why
                     for case, cs in s["cases"].items() for name in cs["skipped"]]
        got = [[r[0], r[1], r[3], r[4], r[5]] for r in page.rows[sid]]
        assert got == expected and expected
        assert s["wall_time_s"] > 0 and all(cs["params"] for cs in s["cases"].values())
    # autoescaped: the '>=' of a check name reaches the page as an entity, not as markup
    assert "t &gt;= 1.5 s" in raw and "t >= 1.5 s" not in raw


_PROBE = """<!DOCTYPE html><html><body>
<iframe id="f" src="index.html" style="width:1200px;height:900px"></iframe><pre id="out">pending</pre>
<script>
document.getElementById('f').addEventListener('load', () => {
  const d = document.getElementById('f').contentDocument;
  const imgs = [...d.images];
  const done = () => {
    if (imgs.some(i => !i.complete)) { setTimeout(done, 50); return; }
    document.getElementById('out').textContent = 'RESULT' + JSON.stringify({
      images: imgs.map(i => ({src: i.getAttribute('src'), width: i.naturalWidth})),
      sections: [...d.querySelectorAll('section.scenario')].map(s => s.dataset.scenario)}) + 'END';
  };
  done();
});
</script></body></html>
"""


def _open_in_chromium(folder: Path) -> dict:
    """Load ``folder/index.html`` in headless Chromium through a probe page; what the browser saw."""
    probe = folder / "_probe.html"
    probe.write_text(_PROBE)
    try:
        proc = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                               "--allow-file-access-from-files", "--virtual-time-budget=15000", "--dump-dom",
                               probe.as_uri()],
                              capture_output=True, text=True, timeout=120)
    finally:
        probe.unlink()
    dom = proc.stdout
    assert "RESULT" in dom, (proc.returncode, proc.stderr[-2000:])
    return json.loads(dom[dom.index("RESULT") + 6:dom.index("END")])


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (.ci/run installs it)")
def test_report_renders_in_headless_chromium_with_every_image_loaded(report, tmp_path):
    seen = _open_in_chromium(report)
    assert seen["sections"] == [get_scenario(n).id for n in SCENARIOS]
    assert seen["images"] and all(img["width"] > 300 for img in seen["images"]), seen
    # the probe sees a broken link: a copy of the page without its figure reports width 0
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(report / "index.html", copy / "index.html")
    assert all(img["width"] == 0 for img in _open_in_chromium(copy)["images"])


def test_a_scenario_without_checks_on_its_grid_reads_as_such(tmp_path):
    """Not '0 / 0' and 'pass': the quick open-loop run of smib3-cl has no check (its horizon is too short)."""
    from slidingmode.report import ReportEntry, render_report
    from slidingmode.scenarios import run_scenario

    sres = run_scenario("smib3-cl", cases=["open-loop"], quick=True)
    assert not sres.summary()["cases"]["open-loop"]["checks"]
    page = render_report([ReportEntry(get_scenario("smib3-cl"), sres.summary())], tmp_path / "index.html",
                         quick=True, total_time=1.0).read_text()
    row = page.split('<table id="summary">')[1].split("</table>")[0]
    assert "no check on this grid" in row and "0 / 0" not in row and ">ran<" in row
