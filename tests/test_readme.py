"""The README's Python examples run as written (the front door stays true)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 3
    ns: dict = {}
    for code in blocks:  # later blocks build on earlier ones, as a reader would run them
        exec(compile(code, str(README), "exec"), ns)
    out = capsys.readouterr().out.split()
    assert float(out[0]) < 0.2  # the noisy-differentiation error (README says ≈ 0.09)
    assert out[1] == "ok" and float(out[2]) < 1e-4  # the SMIB loop settles
    assert ns["sweep"]["plant.delta"].shape == (64, 10001) and ns["sweep"].ok
