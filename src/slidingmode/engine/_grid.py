"""The fixed time grid and the engine settings."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

from slidingmode.engine._integrators import TABLEAUX
from slidingmode.params import check_interval

__all__ = ["Grid", "SimConfig", "multiple_of"]


def multiple_of(value: float, dt: float, *, what: str) -> int:
    """``round(value / dt)``, raising if ``value`` is not an integer multiple of ``dt``.

    >>> multiple_of(0.3, 0.1, what="T")
    3
    >>> multiple_of(0.35, 0.1, what="T")
    Traceback (most recent call last):
    ...
    ValueError: T=0.35 is not an integer multiple of dt=0.1
    """
    m = round(value / dt)
    if m < 0 or abs(m * dt - value) > 1e-9 * max(abs(value), dt):
        raise ValueError(f"{what}={value!r} is not an integer multiple of dt={dt!r}")
    return int(m)


@dataclasses.dataclass(frozen=True)
class Grid:
    """Fixed simulation grid ``t_k = k dt``, ``k = 0..n``, ``n = round(T / dt)``.

    Parameters
    ----------
    dt : float
        Engine (plant integration) step in s, > 0.
    T : float
        Duration in s; must be an integer multiple of ``dt``.

    Examples
    --------
    >>> Grid(dt=1e-4, T=5.0).n
    50000
    >>> Grid(dt=0.1, T=0.35)
    Traceback (most recent call last):
    ...
    ValueError: T=0.35 is not an integer multiple of dt=0.1
    """

    dt: float
    T: float

    def __post_init__(self) -> None:
        for name in ("dt", "T"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"Grid: {name}={v!r} [s] must be a finite number > 0")
        object.__setattr__(self, "dt", float(self.dt))
        object.__setattr__(self, "T", float(self.T))
        multiple_of(self.T, self.dt, what="T")

    @property
    def n(self) -> int:
        """Number of steps."""
        return round(self.T / self.dt)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Engine settings.

    Parameters
    ----------
    integrator : {"rk4", "heun", "euler"}
        Fixed-step explicit Runge–Kutta method for the continuous states.
    record : sequence of str, optional
        Signals to record: ``"block.port"`` outputs, ``"block.x.state"`` states,
        or a bare ``"block"`` for all its outputs and states. Default: every
        output and every state (delay buffers excepted).
    decimation : int
        Record every ``decimation``-th step (``k = 0, d, 2d, ...``) and the last
        step: if ``decimation`` does not divide the step count, t = T is
        recorded as a final, shorter-spaced sample.
    threads : int, optional
        Threads for batches (default: all cores Numba sees).
    bounds : mapping of str to (float, float), optional
        Admissible range ``(lo, hi)`` of recorded-signal names (``"plant.x.delta"``,
        ``"plant.y"``, a subsystem port); a run whose value leaves its range
        stops with status ``"out_of_bounds"`` and a message naming the signal,
        the value and the time (``"diverged"`` only means NaN/inf). Checked at
        every engine step; a port of width > 1 bounds every element.
    memory_limit : float, optional
        Largest recording (bytes) :func:`~slidingmode.simulate` allocates; a
        batch needing more is refused before any work with the figure and a
        hint (``record=``, ``decimation=``). Default: half the machine's memory.
    checked : bool
        Compile the loop with bounds checks on every array index (its own
        loop; slower): a kernel that reads or writes outside its arrays raises
        ``IndexError`` naming the block instead of reading garbage. Turn it on
        when a new plant misbehaves.

    Examples
    --------
    >>> SimConfig(integrator="rk5")
    Traceback (most recent call last):
    ...
    ValueError: SimConfig: integrator='rk5'; expected one of ['euler', 'heun', 'rk4']
    """

    integrator: str = "rk4"
    record: Sequence[str] | None = None
    decimation: int = 1
    threads: int | None = None
    bounds: Mapping[str, tuple[float, float]] | None = None
    memory_limit: float | None = None
    checked: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.checked, bool):
            raise TypeError(f"SimConfig: checked={self.checked!r} must be True or False")
        if self.bounds is not None:
            object.__setattr__(self, "bounds", _checked_bounds(self.bounds))
        if self.memory_limit is not None and (isinstance(self.memory_limit, bool) or not isinstance(
                self.memory_limit, (int, float)) or not self.memory_limit > 0):
            raise ValueError(f"SimConfig: memory_limit={self.memory_limit!r} must be a number of bytes > 0 or None")
        if self.integrator not in TABLEAUX:
            raise ValueError(f"SimConfig: integrator={self.integrator!r}; expected one of {sorted(TABLEAUX)}")
        if not isinstance(self.decimation, int) or isinstance(self.decimation, bool) or self.decimation < 1:
            raise ValueError(f"SimConfig: decimation={self.decimation!r} must be an integer >= 1")
        if self.threads is not None and (not isinstance(self.threads, int) or self.threads < 1):
            raise ValueError(f"SimConfig: threads={self.threads!r} must be an integer >= 1 or None")
        if self.record is not None:
            if isinstance(self.record, str):
                raise TypeError("SimConfig: record must be a sequence of names, not a single string")
            object.__setattr__(self, "record", tuple(self.record))


def _checked_bounds(bounds: object) -> tuple[tuple[str, float, float], ...]:
    """``bounds`` as sorted ``(name, lo, hi)`` triples (hashable, so the compiled loop is cached by it)."""
    if isinstance(bounds, tuple) and all(isinstance(b, tuple) and len(b) == 3 for b in bounds):
        bounds = {b[0]: b[1:] for b in bounds}  # already checked (dataclasses.replace)
    if not isinstance(bounds, Mapping):
        raise TypeError("SimConfig: bounds must be a mapping {signal name: (lo, hi)}, "
                        f"got {type(bounds).__name__}")
    out = []
    for name, rng in bounds.items():
        if not isinstance(name, str):
            raise TypeError(f"SimConfig: bounds key {name!r} must be a signal name such as 'plant.x.delta'")
        out.append((name, *check_interval(f"SimConfig: bounds[{name!r}]", rng, finite=False, strict=True)))
    return tuple(sorted(out))
