"""The README's Python examples run as written, each on its own (the front door stays true)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def _run_alone(code: str) -> dict:
    ns: dict = {"__name__": "__main__"}  # a fresh namespace: a block may not lean on the one before it
    exec(compile(code, str(README), "exec", dont_inherit=True), ns)  # as a script: no __future__ of this file
    return ns


def test_readme_python_blocks_each_run_on_their_own(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the figures the tour writes land here
    blocks = _blocks()
    found = set()
    for code in blocks:
        ns = _run_alone(code)
        out = capsys.readouterr().out.split()
        if "differentiate(" in code:
            assert float(out[0]) < 0.2  # the noisy-differentiation error (README says ≈ 0.09)
            found.add("differentiate")
        elif "sweep = simulate(" in code:
            assert ns["sweep"]["plant.delta"].shape == (64, 10001) and ns["sweep"].ok
            assert (tmp_path / "smib3_alpha.png").stat().st_size > 0
            found.add("batch")
        elif "output_feedback(" in code:
            assert ns["res"].status == "ok" and abs(ns["res"]["plant.delta"][-1] - 0.744) < 1e-4
            assert (tmp_path / "smib3.png").stat().st_size > 0
            found.add("smib")
        elif "FunctionPlant(" in code:
            theta = ns["res"]["pend.theta"]
            assert theta.shape == (3, 2001)
            # small swings: the first return to θ0 (a full period) scales as sqrt(l)
            t = ns["res"].time
            periods = [t[np.flatnonzero((th[1:] >= th[:-1]) & (t[1:] > 0.3) & (th[1:] > 0.0999))[0]]
                       for th in theta[:2]]
            np.testing.assert_allclose(periods[0], 2 * np.pi * np.sqrt(0.5 / 9.81), rtol=0.02)
            found.add("function plant")
        elif "class Pendulum" in code:
            assert ns["Pendulum"]("p").units["x.omega"] == "rad/s"
            found.add("block class")
        elif "verify(" in code:
            assert ns["check"].fraction == 1.0 and ns["dyn"].r == 3
            found.add("design")
    assert found == {"differentiate", "smib", "batch", "function plant", "block class", "design"}, found
