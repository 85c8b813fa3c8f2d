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

``p`` is the block's parameters as a named tuple (:meth:`Block.kernel_params`):
a kernel reads ``p.X_q`` (a float) or ``p.Y[i, j]`` (a float64 array of the
declared shape), so the code reads like the equation it implements. The
names are the block's *kernel values* (:meth:`Block.kernel_values`; by default
the fields of its parameter class; a block may derive others, e.g. a
differentiator's coefficients from L and its gains). ``u`` is the concatenation of the input ports in declared
order, ``tau`` the block's sample period in seconds. A discrete ``update``
receives x_k in ``x`` and must leave x_(k+1) there (reading every old value it
needs before overwriting it).

Restrictions for user kernels: they are compiled by Numba in nopython mode
(``numba.njit``), so use scalar arithmetic, ``math``/NumPy functions and loops
over the given arrays; no Python objects, no exceptions, no ``print``.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from slidingmode._jit import is_field_name, kernel_tuple_type, kernel_type_of
from slidingmode.blocks._contract import check_kernels
from slidingmode.params import fields_of, paramclass

__all__ = ["Block", "BlockKind", "ContinuousBlock", "DiscreteBlock", "StaticBlock", "NoParams", "kernel_tuple_type"]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def __getattr__(name: str) -> type:
    """A kernel tuple class by the name caches written before it moved to :mod:`slidingmode._jit` use."""
    return kernel_type_of(name)


@paramclass
class NoParams:
    """Parameter class of blocks without parameters."""


class BlockKind(str, enum.Enum):
    """What the engine does with a block: integrate it, sample it, or evaluate it."""

    CONTINUOUS = "continuous"  # a plant: deriv + output, integrated by the Runge–Kutta method
    DISCRETE = "discrete"      # sampled at its instants, outputs held between them
    STATIC = "static"          # memoryless, evaluated every step

    def __str__(self) -> str:
        return self.value


class Block:
    """Common part of every block: name, parameters, ports and state layout.

    Subclasses set ``Params`` (a :func:`~slidingmode.params.paramclass`) and, in
    ``__init__``, the ordered dicts ``inputs`` and ``outputs`` (port name →
    width) and the tuple ``states`` of state names. Optionally, ``units``
    (a class attribute, or set in ``__init__`` before ``super().__init__``
    when the names depend on the structure) maps port names and
    ``"x.<state>"`` to the unit of that signal (``{"delta": "rad",
    "x.omega": "rad/s"}``); a unit applies to every component of the port.
    Leave out signals whose unit depends on what is wired (a gain, a sum).
    :meth:`Diagram.signal_units <slidingmode.Diagram.signal_units>` collects
    the units of a diagram's outputs and states.
    """

    kind: ClassVar[BlockKind]
    Params: ClassVar[type] = NoParams
    # -- the contract flags: every flag a block may set, with its default; the plan reads them once per slot --
    feedthrough: ClassVar[bool] = True
    """The outputs at t_k depend on the inputs at t_k (False: a plant whose output reads only x, a delay)."""
    time_dependent: ClassVar[bool] = False
    """A static block whose output depends on t itself (a source), so Runge–Kutta stages re-evaluate it."""
    record_states: ClassVar[bool] = True
    """States are recorded and checked for divergence (False for internal buffers, e.g. a delay line)."""
    internal_states: ClassVar[bool] = False
    """States are engine bookkeeping (a noise generator's key and counter): checked for divergence and
    recordable by name, but not recorded by default."""
    uses_seed: ClassVar[bool] = False
    """The initial state comes from the run's seed through :meth:`seeded_state`, never from ``x0``."""
    fixed_states: ClassVar[tuple[str, ...]] = ()
    """States the engine owns and ``x0`` may not set (a delay line's position): kernels index arrays with them."""
    dims: Mapping[str, str] = MappingProxyType({})
    """Named axes of multi-component outputs by port name (``{"delta": "machine"}``): results and their xarray
    form share one dimension across every signal with that name and length (default: none, each port its own)."""
    units: Mapping[str, str] = MappingProxyType({})
    """Units of the block's signals by port name and ``"x.<state>"`` (default: none declared)."""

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
        self.units: dict[str, str] = self._checked_units(self.units)
        self.params = params
        self.check_params(params)
        self._layout = tuple((k, a.shape) for k, a in zip(self.kernel_values(params), self.kernel_arrays(params)))
        check_kernels(self)  # callable, static, the contract's arguments, no returned value (KernelError)

    def _checked_units(self, units: Any) -> dict[str, str]:
        """``units`` as a dict, or the error naming the block, the key and the valid keys."""
        who = f"{type(self).__name__} '{self.name}'"
        if not isinstance(units, Mapping):
            raise TypeError(f"{who}: units must be a mapping {{port or 'x.<state>': unit}}, got "
                            f"{type(units).__name__}")
        valid = list(dict.fromkeys([*self.inputs, *self.outputs, *(f"x.{s}" for s in self.states)]))
        for key, unit in units.items():
            if key not in valid:
                raise ValueError(f"{who}: units key {key!r} is not a port or state of the block; valid keys are "
                                 f"{valid}")
            if not isinstance(unit, str) or not unit:
                raise TypeError(f"{who}: units[{key!r}]={unit!r} must be a non-empty string (e.g. 'rad/s')")
        return dict(units)

    # -- hooks a block may override -------------------------------------------------
    def check_params(self, params: Any) -> None:
        """Check parameters against the block's structure (e.g. gain vector length)."""

    def kernel_values(self, params: Any) -> dict[str, Any]:
        """The named values the kernels read as ``p.<name>`` (default: every field of ``params``).

        Override to hand the kernels derived quantities (coefficients computed
        from gains, a structural choice applied to a field). Names and shapes
        must not depend on the parameter values: they are the block's
        structure (:attr:`layout`), fixed when the block is built.
        """
        return {f.name: getattr(params, f.name) for f in fields_of(type(params))}

    def initial_state(self, params: Any) -> np.ndarray:
        """Default initial state (zeros unless the block overrides it)."""
        return np.zeros(len(self.states))

    def seeded_state(self, seed: int) -> np.ndarray:
        """Initial state of a run with ``seed`` (blocks with ``uses_seed = True`` override this)."""
        raise NotImplementedError(f"{type(self).__name__} '{self.name}' does not use the run's seed")

    def label(self) -> str:
        """Short description used in results metadata."""
        return type(self).__name__

    # -- kernel parameters -----------------------------------------------------------
    @property
    def layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """``((name, shape), ...)`` of the kernel values, in packing order (shape ``()`` for a scalar)."""
        return self._layout

    @property
    def kernel_type(self) -> type:
        """The named-tuple class of :meth:`kernel_params` (one per block class and layout)."""
        return kernel_tuple_type(type(self).__name__, tuple(n for n, _ in self._layout))

    def kernel_arrays(self, params: Any) -> list[np.ndarray]:
        values = self.kernel_values(params)
        names = tuple(values)
        if hasattr(self, "_layout") and names != tuple(n for n, _ in self._layout):
            raise ValueError(f"{type(self).__name__} '{self.name}': kernel_values names {list(names)} differ "
                             f"from the block's layout {[n for n, _ in self._layout]}")
        out = []
        for key, v in values.items():
            if not is_field_name(key):
                raise ValueError(f"{type(self).__name__} '{self.name}': kernel value name {key!r} must be an "
                                 "identifier not starting with '_'")
            a = np.asarray(v, dtype=float)
            if hasattr(self, "_layout"):
                shape = dict(self._layout)[key]
                if a.shape != shape:
                    raise ValueError(f"{type(self).__name__} '{self.name}': parameter {key!r} has shape "
                                     f"{a.shape}; the block's structure has {shape} (array parameters keep "
                                     "their shape; build a new block to change it)")
            out.append(a)
        return out

    def pack(self, params: Any) -> np.ndarray:
        """The kernel values of ``params`` flattened into one float64 vector (layout order, C order)."""
        parts = [np.ravel(a) for a in self.kernel_arrays(params)]
        return np.concatenate(parts) if parts else np.zeros(0)

    def kernel_params(self, params: Any = None) -> tuple:
        """``p`` as the kernels receive it: a named tuple of floats and float64 arrays.

        ``params`` defaults to the block's own. Use it to call a kernel directly:
        ``block.update(x, u, block.kernel_params(), tau, y)``.
        """
        arrays = self.kernel_arrays(self.params if params is None else params)
        return self.kernel_type(*[float(a) if a.ndim == 0 else a.copy() for a in arrays])

    # -- helpers -------------------------------------------------------------------
    def packed_size(self) -> int:
        return sum(int(np.prod(shape)) for _, shape in self._layout)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class ContinuousBlock(Block):
    """A plant: ``dx/dt = deriv(t, x, u, p)``, ``y = output(t, x, u, p)``.

    The contract: a subclass declares ``Params`` (a
    :func:`~slidingmode.params.paramclass`, read in the kernels as ``p.name``),
    ``states`` (names), and in ``__init__`` the ports ``self.inputs`` /
    ``self.outputs`` (name -> width; ``u`` is the inputs concatenated in order,
    ``y`` the outputs), then calls ``super().__init__(name, params)``;
    optionally ``units`` (port name or ``"x.<state>"`` -> unit, see
    :class:`Block`), and the docstring names every port and state. Two
    static kernels, compiled by Numba (numbers, NumPy arrays and ``math``; no
    Python objects):

    ``output(t, x, u, p, y)``
        writes the outputs into ``y`` (every step and Runge–Kutta stage);
    ``deriv(t, x, u, p, dx)``
        writes dx/dt into ``dx``.

    Kernels write into their last argument and return nothing (a returned
    value is refused when the block is built: :class:`~slidingmode.KernelError`).
    Set ``feedthrough = True`` if ``output`` reads ``u``. The engine integrates
    the state with the fixed-step method of :class:`~slidingmode.SimConfig`.
    :func:`slidingmode.check_block` runs a new block through both backends (the
    NumPy one catches writes past the end of ``y`` or ``dx``).

    Examples
    --------
    A mass on a spring, ``m x'' = -k x + F``:

    >>> from slidingmode import Diagram, Grid, check_block, simulate
    >>> from slidingmode.blocks import Constant, ConstantParams, ContinuousBlock
    >>> from slidingmode.params import paramclass, param
    >>> @paramclass
    ... class SpringParams:
    ...     m: float = param(1.0, unit="kg", doc="mass", gt=0)
    ...     k: float = param(4.0, unit="N/m", doc="stiffness", gt=0)
    >>> class Spring(ContinuousBlock):
    ...     "Mass on a spring. Ports: in ``F`` [N]; out ``pos`` [m]. States ``x`` [m], ``v`` [m/s]."
    ...     Params = SpringParams
    ...     states = ("x", "v")
    ...     units = {"F": "N", "pos": "m", "x.x": "m", "x.v": "m/s"}
    ...     def __init__(self, name, params=None):
    ...         self.inputs, self.outputs = {"F": 1}, {"pos": 1}
    ...         super().__init__(name, params)
    ...     @staticmethod
    ...     def output(t, x, u, p, y):
    ...         y[0] = x[0]
    ...     @staticmethod
    ...     def deriv(t, x, u, p, dx):
    ...         dx[0] = x[1]
    ...         dx[1] = (-p.k * x[0] + u[0]) / p.m
    >>> loop = Diagram([Spring("spring"), Constant("F", ConstantParams(value=[4.0]))],
    ...                connect={"spring.F": "F.y"})
    >>> res = simulate(loop, grid=Grid(dt=1e-3, T=1.0))
    >>> round(float(res["spring.pos"][-1]), 6)   # 1 - cos(2 t) at t = 1
    1.416147
    >>> loop.signal_units()
    {'spring.pos': 'm', 'spring.x.x': 'm', 'spring.x.v': 'm/s'}
    >>> check_block(Spring("spring"))
    """

    kind = BlockKind.CONTINUOUS
    feedthrough = False
    deriv: ClassVar[Callable]
    output: ClassVar[Callable]


def _variant(key: Any, owner: str = "DiscreteBlock") -> tuple[str | None, str | None]:
    """The ``(law, discretization)`` pair a key of :attr:`DiscreteBlock.kernels` stands for."""
    if key is None:
        return (None, None)
    if isinstance(key, str):
        return (None, key)
    if (isinstance(key, tuple) and len(key) == 2
            and all(v is None or isinstance(v, str) for v in key)):
        return key
    raise TypeError(f"{owner}.kernels key {key!r}: expected a discretization name, None, or a pair "
                    "(law, discretization) of names or None")


def _pair(law: str | None, discretization: str | None) -> str:
    return f"(law={law!r}, discretization={discretization!r})"


class DiscreteBlock(Block):
    """A sampled block with an explicit sample period (an integer multiple of ``dt``).

    ``kernels`` maps a *variant* to its update kernel. A variant has two parts,
    kept apart because they answer different questions:

    ``law``
        which law the block computes, where it offers several: a first-order
        SMC's ``"sign"`` or ``"boundary_layer"``, a noise's ``"uniform"`` or
        ``"gaussian"`` distribution; ``None`` for a block with one law;
    ``discretization``
        how the sampled update approximates the continuous law (``"euler"``,
        ``"taylor"``, ``"implicit"``, docs: models/discretizations); ``None`` where the notion
        does not apply (a noise, a delay).

    A key is a discretization name (``"euler"`` stands for ``(None, "euler")``:
    one law, several discretizations), a pair ``(law, discretization)``, or
    ``None`` (one kernel, no variants). The constructor's ``law`` and
    ``discretization`` select the kernel: an argument left ``None`` takes the
    first declared variant that matches the other. Results record
    ``meta["discretizations"]`` for blocks that have one and ``meta["laws"]``
    for blocks with law variants. Between sample instants the outputs are held
    (zero-order hold).

    The contract: like :class:`ContinuousBlock` (``Params``, ``states``,
    ports in ``__init__``, then ``super().__init__(name, params,
    sample_period=...)``), with the kernels in ``kernels``, as plain
    functions (no ``staticmethod`` needed in a dict). A block with
    feedthrough (the default) has one kernel per variant,

    ``update(x, u, p, tau, y)``
        reads x_k in ``x`` and the inputs ``u``, leaves x_(k+1) in ``x`` and
        writes the outputs into ``y``;

    a block without feedthrough (``feedthrough = False``, e.g. a delay) has
    ``output_kernel(x, p, y)`` (outputs from the state alone) and
    ``update(x, u, p, tau)``. ``tau`` is the sample period [s]. Kernels
    return nothing; :func:`slidingmode.check_block` checks a new block.
    Units of the signals (optional) and the docstring's ports and states as
    for :class:`ContinuousBlock`.

    Examples
    --------
    A sampled integrator (forward Euler), ``x_(k+1) = x_k + tau g u_k``:

    >>> from slidingmode import check_block
    >>> from slidingmode.blocks import DiscreteBlock, GainParams
    >>> def accumulate(x, u, p, tau, y):
    ...     y[0] = x[0]
    ...     x[0] += tau * p.k * u[0]
    >>> class Accumulator(DiscreteBlock):
    ...     "Sampled integrator. Ports: in ``u``; out ``y`` (the state before the update). State ``s``."
    ...     Params = GainParams
    ...     kernels = {None: accumulate}
    ...     states = ("s",)
    ...     def __init__(self, name, params=None, *, sample_period):
    ...         self.inputs, self.outputs = {"u": 1}, {"y": 1}
    ...         super().__init__(name, params, sample_period=sample_period)
    >>> check_block(Accumulator("acc", sample_period=1e-3))

    Variants:

    >>> from slidingmode.blocks import FirstOrderSMC
    >>> FirstOrderSMC("smc", sample_period=1e-3).variants
    (('sign', 'euler'), ('boundary_layer', 'euler'), ('sign', 'implicit'))
    >>> smc = FirstOrderSMC("smc", sample_period=1e-3, discretization="implicit")
    >>> smc.law, smc.discretization
    ('sign', 'implicit')
    """

    kind = BlockKind.DISCRETE
    kernels: ClassVar[dict[str | tuple[str | None, str | None] | None, Callable]] = {}
    output_kernel: ClassVar[Callable | None] = None  # only for feedthrough = False
    #: discretizations whose outputs at t_k are predictions for t_(k+1) (docs: models/conventions#time-alignment)
    predicting: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, name: str, params: Any = None, *, sample_period: float,
                 discretization: str | None = None, law: str | None = None) -> None:
        sample_period = self._checked_period(name, sample_period)
        self._kernel_key = self._select(name, law, discretization)
        self.law, self.discretization = _variant(self._kernel_key)
        self.sample_period = sample_period
        super().__init__(name, params)

    @classmethod
    def _checked_period(cls, name: str, sample_period: Any) -> float:
        """``sample_period`` as a float, or the error naming the block (for constructors that need it early)."""
        try:
            sample_period = float(sample_period)
        except (TypeError, ValueError):
            raise TypeError(f"{cls.__name__} '{name}': sample_period must be a number "
                            f"[s], got {sample_period!r}") from None
        if not (np.isfinite(sample_period) and sample_period > 0):
            raise ValueError(f"{cls.__name__} '{name}': sample_period={sample_period!r} "
                             "[s] must be > 0 and finite")
        return sample_period

    def _select(self, name: str, law: str | None, discretization: str | None) -> Any:
        """The key of :attr:`kernels` that ``law`` and ``discretization`` select (``None``: any)."""
        if not self.kernels:
            raise TypeError(f"{type(self).__name__} '{name}': the class declares no update kernels "
                            "(set kernels = {None: update} or {discretization: update, ...})")
        for key, (lw, d) in zip(self.kernels, self.variants):
            if (law is None or lw == law) and (discretization is None or d == discretization):
                return key
        cls = type(self).__name__
        laws = list(dict.fromkeys(lw for lw, _ in self.variants))
        discs = list(dict.fromkeys(d for _, d in self.variants))
        if laws == [None] and law is None:
            if discs == [None]:
                raise ValueError(f"{cls} '{name}': discretization={discretization!r}; the block has no "
                                 "discretization (leave it None)")
            raise ValueError(f"{cls} '{name}': discretization={discretization!r}; expected one of "
                             f"{sorted(d for d in discs if d is not None)}")
        if laws == [None]:
            raise ValueError(f"{cls} '{name}': law={law!r}; the block has no law variants (leave it None)")
        raise ValueError(f"{cls} '{name}': {_pair(law, discretization)} is not a variant of the block; valid "
                         "(law, discretization) pairs: " + ", ".join(_pair(*v) for v in self.variants))

    @property
    def variants(self) -> tuple[tuple[str | None, str | None], ...]:
        """The ``(law, discretization)`` pairs of :attr:`kernels`, in declaration order (the first is the default)."""
        return tuple(_variant(k, type(self).__name__) for k in self.kernels)

    @property
    def update(self) -> Callable:
        """The update kernel of the block's ``(law, discretization)``."""
        return self.kernels[self._kernel_key]

    @property
    def label_offset(self) -> float:
        """Seconds to add to t_k to get the time the outputs estimate: τ for explicit estimators, else 0."""
        return self.sample_period if self.discretization in self.predicting else 0.0


class StaticBlock(Block):
    """A memoryless block ``y = output(t, u, p)`` (gain, sum, saturation, source).

    The contract: ports in ``__init__`` and one static kernel
    ``output(t, u, p, y)`` that writes the outputs into ``y`` and returns
    nothing; set ``time_dependent = True`` if it reads ``t`` (a source);
    optionally ``units`` (see :class:`Block`). See :class:`ContinuousBlock`
    for a complete example.
    """

    kind = BlockKind.STATIC
    output: ClassVar[Callable]
