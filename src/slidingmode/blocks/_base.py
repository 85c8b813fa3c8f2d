"""Block base classes: the contract between a kernel and the engine.

A block *declares*; it never computes or remembers. It names its parameter
dataclass, its state layout, its input and output ports (with widths) and the
pure kernels the engine calls. Everything that evolves is state owned by the
engine and handed to the kernels as arrays.

Kernel signatures (all arrays 1-D float64; the kernels write into ``y``, ``dx``
and ``x`` and return nothing; they must not allocate in the hot path, raise,
or keep global state):

========================  ===========================================  ==========================
block kind                kernel                                        called
========================  ===========================================  ==========================
:class:`ContinuousBlock`  ``output(t, x, u, p, y)``                     every step and RK stage
                          ``deriv(t, x, u, p, dx)``                     every RK stage
:class:`DiscreteBlock`    ``update(x, u, p, tau, y)`` (feedthrough)     at its sample instants
                          ``output(x, p, y)`` + ``update(x, u, p, tau)``
                          (no feedthrough, e.g. a delay)                at its sample instants
:class:`StaticBlock`      ``output(t, u, p, y)``                        every step (and RK stage
                                                                        if fed by a plant/source)
========================  ===========================================  ==========================

``p`` is the block's packed parameter vector (:meth:`Block.pack`, fields in
declaration order), ``u`` the concatenation of the input ports in declared
order, ``tau`` the block's sample period in seconds. A discrete ``update``
receives x_k in ``x`` and must leave x_(k+1) there (reading every old value it
needs before overwriting it).

Restrictions for user kernels: they are compiled by Numba in nopython mode
(``numba.njit``), so use scalar arithmetic, ``math``/NumPy functions and loops
over the given arrays; no Python objects, no exceptions, no ``print``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from slidingmode.params import pack_params, paramclass

__all__ = ["Block", "ContinuousBlock", "DiscreteBlock", "StaticBlock", "NoParams"]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@paramclass
class NoParams:
    """Parameter class of blocks without parameters."""


class Block:
    """Common part of every block: name, parameters, ports and state layout.

    Subclasses set ``Params`` (a :func:`~slidingmode.params.paramclass`) and, in
    ``__init__``, the ordered dicts ``inputs`` and ``outputs`` (port name →
    width) and the tuple ``states`` of state names.
    """

    kind: ClassVar[str] = ""
    Params: ClassVar[type] = NoParams
    feedthrough: ClassVar[bool] = True
    time_dependent: ClassVar[bool] = False

    def __init__(self, name: str, params: Any = None) -> None:
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"{type(self).__name__}: name={name!r} must be an identifier "
                             "(letters, digits, underscore; not starting with a digit)")
        self.name = name
        if params is None:
            params = self.Params()
        if not isinstance(params, self.Params):
            raise TypeError(f"{type(self).__name__} '{name}': params must be a "
                            f"{self.Params.__name__}, got {type(params).__name__}")
        self.inputs: dict[str, int] = getattr(self, "inputs", {})
        self.outputs: dict[str, int] = getattr(self, "outputs", {})
        self.states: tuple[str, ...] = getattr(self, "states", ())
        self.params = params
        self.check_params(params)

    # -- hooks a block may override -------------------------------------------------
    def check_params(self, params: Any) -> None:
        """Check parameters against the block's structure (e.g. gain vector length)."""

    def pack(self, params: Any) -> np.ndarray:
        """Packed parameter vector handed to the kernels (default: fields in order)."""
        return pack_params(params)

    def initial_state(self, params: Any) -> np.ndarray:
        """Default initial state (zeros unless the block overrides it)."""
        return np.zeros(len(self.states))

    def label(self) -> str:
        """Short description used in results metadata."""
        return type(self).__name__

    # -- helpers -------------------------------------------------------------------
    def packed_size(self) -> int:
        return len(self.pack(self.params))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class ContinuousBlock(Block):
    """A plant: ``dx/dt = deriv(t, x, u, p)``, ``y = output(t, x, u, p)``.

    Set ``feedthrough = True`` if ``output`` reads ``u``. The engine integrates
    the state with the fixed-step method of :class:`~slidingmode.SimConfig`.
    """

    kind = "continuous"
    feedthrough = False
    deriv: ClassVar[Callable]
    output: ClassVar[Callable]


class DiscreteBlock(Block):
    """A sampled block with an explicit sample period (an integer multiple of ``dt``).

    ``kernels`` maps a discretization name to its update kernel; the block's
    ``discretization`` selects one and is recorded in the result. Between
    sample instants the outputs are held (zero-order hold).
    """

    kind = "discrete"
    kernels: ClassVar[dict[str, Callable]] = {}
    output_kernel: ClassVar[Callable | None] = None  # only for feedthrough = False
    #: discretizations whose outputs at t_k are predictions for t_(k+1) (MODELS.md §1)
    predicting: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, name: str, params: Any = None, *, sample_period: float,
                 discretization: str | None = None) -> None:
        try:
            sample_period = float(sample_period)
        except (TypeError, ValueError):
            raise TypeError(f"{type(self).__name__} '{name}': sample_period must be a number "
                            f"[s], got {sample_period!r}") from None
        if not (np.isfinite(sample_period) and sample_period > 0):
            raise ValueError(f"{type(self).__name__} '{name}': sample_period={sample_period!r} "
                             "[s] must be > 0 and finite")
        if discretization is None:
            discretization = next(iter(self.kernels))
        if discretization not in self.kernels:
            raise ValueError(f"{type(self).__name__} '{name}': discretization={discretization!r}; "
                             f"expected one of {sorted(self.kernels)}")
        self.sample_period = sample_period
        self.discretization = discretization
        super().__init__(name, params)

    @property
    def update(self) -> Callable:
        return self.kernels[self.discretization]

    @property
    def label_offset(self) -> float:
        """Seconds to add to t_k to get the time the outputs estimate: τ for explicit estimators, else 0."""
        return self.sample_period if self.discretization in self.predicting else 0.0


class StaticBlock(Block):
    """A memoryless block ``y = output(t, u, p)`` (gain, sum, saturation, source)."""

    kind = "static"
    output: ClassVar[Callable]
