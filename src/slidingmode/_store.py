"""Opening a resumable result store (a folder with ``index.json``): the rules sweeps and screenings share."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["existing_store"]


def existing_store(path: Path, *, fmt: str, plan: Mapping[str, Any], resume: bool, what: str,
                   error: type[Exception], resume_hint: str = "--resume") -> bool:
    """Whether ``path`` holds the store of this ``plan`` to resume (True) or none yet (False: create it there).

    Raises ``error`` naming the store when its ``index.json`` is unreadable, when it holds a store and
    ``resume`` is not set, when it holds another ``plan`` (naming the keys that differ), and when ``path`` is
    something else (a file, or a folder with other content).

    >>> import tempfile
    >>> existing_store(Path(tempfile.mkdtemp()), fmt="f1", plan={}, resume=False, what="sweep", error=ValueError)
    False
    """
    index = path / "index.json"
    if index.exists():
        try:
            old = json.loads(index.read_text())
        except (OSError, ValueError) as err:
            raise error(f"store {path}: unreadable index.json ({err})") from None
        if not resume:
            raise error(f"store {path} already holds a {what}; pass {resume_hint} to continue it or choose "
                        "another --out")
        if old.get("format") != fmt or old.get("plan") != plan:
            diff = sorted(k for k in set(plan) | set(old.get("plan", {})) if plan.get(k) != old.get("plan", {}).get(k))
            raise error(f"store {path} holds a different {what} (differs in {diff}); resume with the same "
                        "arguments or choose another --out")
        return True
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise error(f"--out {path} exists and is not a {what} store (no index.json); choose another --out")
    return False
