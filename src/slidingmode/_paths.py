"""Dotted paths: how the blocks inside subsystems are named and how a name is resolved.

A block at the top of a diagram is named by its identifier (``"plant"``); a
block inside subsystems by the dotted path of the subsystems that hold it
(``"g2.exc.diff"``). Everything addressable hangs off such a path:
parameters ``"g2.exc.diff.L"``, outputs ``"g2.exc.ctrl.u"``, states
``"g2.exc.diff.x.z0"``, subsystem ports ``"g2.exc.sigma"``.

A name is never split at its first dot: :func:`split_path` cuts it at the
longest prefix that is a known path. Since the members of one subsystem have
distinct identifiers, at most one reading of a name exists. Diagrams,
parameter sets, ``simulate`` and :class:`~slidingmode.results.SimResult` all
resolve names with this one function.

Examples
--------
>>> split_path("g2.exc.diff.x.z0", {"g2.exc.diff", "g2.exc.ctrl", "plant"})
('g2.exc.diff', 'x.z0')
>>> split_path("plant", {"plant"})
('plant', '')
>>> split_path("plantx.y", {"plant"}) is None
True
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Container

__all__ = ["SignalRef", "split_path", "split_selection", "is_path"]

_IDENT = r"[A-Za-z_]\w*"
_PATH = re.compile(rf"^{_IDENT}(?:\.{_IDENT})*$")
_SELECTED = re.compile(rf"^({_IDENT}(?:\.{_IDENT})+)(?:\[(-?\d+)\]|\[(\d*):(\d*)\])?$")


def is_path(text: object) -> bool:
    """True for a dotted path of identifiers (``"a"``, ``"g2.exc.diff"``)."""
    return isinstance(text, str) and bool(_PATH.match(text))


def split_path(key: str, owners: Container[str]) -> tuple[str, str] | None:
    """Cut ``key`` at the longest prefix that is one of ``owners``.

    Parameters
    ----------
    key : str
        A dotted name.
    owners : container of str
        The known paths (a set or a dict's keys).

    Returns
    -------
    (owner, rest) or None
        ``rest`` is what follows ``owner.`` (``""`` when ``key`` is itself an
        owner); None when no prefix of ``key`` ending at a dot is an owner.
    """
    if key in owners:
        return key, ""
    i = len(key)
    while (i := key.rfind(".", 0, i)) > 0:
        if key[:i] in owners:
            return key[:i], key[i + 1:]
    return None


def split_selection(text: str) -> tuple[str, int | None, tuple[int | None, int | None] | None] | None:
    """``"a.b.port[i]"`` -> ``("a.b.port", i, None)``, ``"a.port[1:3]"`` -> ``("a.port", None, (1, 3))``.

    Returns None when ``text`` is not a dotted name with an optional index or
    slice; an open slice end is None.
    """
    m = _SELECTED.match(text.strip())
    if not m:
        return None
    name, idx, a, b = m.groups()
    if idx is not None:
        return name, int(idx), None
    if a is not None:
        return name, None, (int(a) if a else None, int(b) if b else None)
    return name, None, None


@dataclasses.dataclass(frozen=True)
class SignalRef:
    """A reference ``block.port`` (``block`` a dotted path) with the component selection ``start:stop``."""

    block: str
    port: str
    start: int
    stop: int

    @property
    def width(self) -> int:
        return self.stop - self.start

    def select(self, start: int, stop: int) -> SignalRef:
        """Components ``start:stop`` of this selection (relative to it)."""
        return SignalRef(self.block, self.port, self.start + start, self.start + stop)

    def under(self, prefix: str) -> SignalRef:
        """The same reference seen from ``prefix``'s parent (block path ``prefix.block``)."""
        return SignalRef(f"{prefix}.{self.block}", self.port, self.start, self.stop)

    def __str__(self) -> str:
        return f"{self.block}.{self.port}[{self.start}:{self.stop}]"
