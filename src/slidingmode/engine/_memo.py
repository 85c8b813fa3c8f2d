"""What the engine keeps between simulations, in one place: every in-process cache and its key.

Nothing here changes a result; each entry is a pure function of its key, built on first use.

- **Compiled loops**, process-wide (:data:`LOOPS`), keyed by :class:`LoopKey`: the backend that built
  it, the plan's structure (:meth:`~slidingmode.engine.Plan.structure_key`), the discrete slots sampled
  at every step, the recorded columns, the bounded values and whether indices are checked. Diagrams of
  the same structure share one loop; the on-disk caches (:mod:`._cache`, :mod:`._cloop`) hold the
  machine code between processes.
- **Per diagram** (:func:`plans_of`): its plan per integrator (a diagram's structure never changes).
- **Per plan** (:class:`PlanMemo`, the plan's ``memo``): the loop for each way of running it, the
  recording and bounds of each ``SimConfig``, the sample periods of each step, the signal table and the
  results' structural metadata.
- **Per parameter set** (:func:`parts_of`): what follows from the parameters alone (packed kernel
  values, default states, events), per plan and grid.

Diagrams and parameter sets are held weakly: their entries go with them.
"""

from __future__ import annotations

import dataclasses
import weakref
from typing import Any, NamedTuple

__all__ = ["LoopKey", "LOOPS", "PlanMemo", "plans_of", "parts_of"]


class LoopKey(NamedTuple):
    """The key of a compiled loop: everything its code depends on."""

    backend: str                       # "c" or "numba"
    structure: tuple                   # Plan.structure_key()
    every: frozenset[int]              # discrete slots sampled at every step (their flag a constant)
    record: tuple[tuple[str, int], ...] | None  # recorded (array, index) columns, written as literals
    bounds: tuple[tuple[str, int], ...]         # bounded (array, index) values
    checked: bool                      # array indices checked (Numba only)


#: Every loop this process has built or loaded (a CompiledLoop or a CLoop), by :class:`LoopKey`.
LOOPS: dict[LoopKey, Any] = {}


@dataclasses.dataclass
class PlanMemo:
    """Per-plan caches (see the module docstring); keys named per field."""

    loops: dict[tuple, Any] = dataclasses.field(default_factory=dict)
    #: ^ (backend asked, every, id(recording), id(bounds), checked) -> loop (ids of the two memoised below)
    recordings: dict[Any, Any] = dataclasses.field(default_factory=dict)  # SimConfig.record -> recording
    bounds: dict[Any, Any] = dataclasses.field(default_factory=dict)      # SimConfig.bounds -> bounds
    periods: dict[float, Any] = dataclasses.field(default_factory=dict)   # dt -> (MS, TAU)
    signals: Any = None  # (outputs, states, internal states) of the signal table
    meta: dict | None = None  # the structural part of every result's metadata


_PLANS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_PARTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def plans_of(diagram: Any) -> dict[str, Any]:
    """The diagram's plans by integrator name (filled by the engine)."""
    return _PLANS.setdefault(diagram, {})


def parts_of(params: Any) -> dict[tuple, Any]:
    """The packed parameter parts of a parameter set, by ``(id(plan), dt, T)`` (filled by the engine)."""
    return _PARTS.setdefault(params, {})
