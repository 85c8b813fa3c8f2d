"""A plant from plain functions: ``dx/dt = f(t, x, u, p)``, ``y = h(t, x, u, p)`` (the ``solve_ivp`` habit).

:class:`FunctionPlant` turns two functions that *return* their values into a
:class:`~slidingmode.blocks.ContinuousBlock` whose kernels write them into
``dx`` and ``y``: each plant gets its own class, a parameter class built from
``params`` and two kernels generated from source, ``r = f(t, x, u, p);
dx[0] = r[0]; dx[1] = r[1]``, that call ``f`` and ``h`` compiled with
``numba.njit(inline="always")``. The engine inlines the kernels into its fused
loop, and Numba inlines ``f`` and ``h`` into the kernels, so the loop is the
one a hand-written block gives.

Caching: the compiled loop of a diagram is keyed in the process by the
identity of its kernels (one pair per ``f``, ``h`` and layout, kept for the
process), and on disk by a fingerprint of everything the kernels reach, the
code, constants, closure values and globals of ``f`` and ``h`` included
(:mod:`slidingmode._jit`); a function whose globals hold an object without a
reproducible description is compiled in the process, never loaded.
"""

from __future__ import annotations

import copy
import dataclasses
import dis
import keyword
import linecache
import math
import numbers
import types
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import _NAME, ContinuousBlock
from slidingmode.blocks._contract import KernelError, compile_failure, python_of
from slidingmode.params import param, paramclass

__all__ = ["FunctionPlant"]

_KERNELS: dict[tuple, tuple[Callable, Callable]] = {}  # (f, h, layout) -> (output, deriv), kept for the process
_RETURNS = {"f": "dx/dt", "h": "the outputs"}
_VARARGS = 0x04  # CO_VARARGS: the function takes *args


def _fn_name(fn: Any) -> str:
    return getattr(python_of(fn), "__name__", "fn")


def _compiled(fn: Callable) -> Callable:
    """``fn`` compiled to be inlined (at Numba's IR level) into the kernel that calls it."""
    return njit(inline="always", error_model="numpy")(python_of(fn))


def _kernel_source(role: str, call: str | None, n: int, scalar: bool) -> list[str]:
    """Lines of a kernel that writes the ``n`` values ``call`` returns (``None``: the states) with literal indices."""
    out = "dx" if role == "deriv" else "y"
    lines = [f"def {role}(t, x, u, p, {out}):"]
    if call is None:
        lines += [f"    {out}[{j}] = x[{j}]" for j in range(n)]
    elif scalar:
        lines.append(f"    {out}[0] = {call}(t, x, u, p)")
    else:
        lines.append(f"    r = {call}(t, x, u, p)")
        lines += [f"    {out}[{j}] = r[{j}]" for j in range(n)]
    return lines


def _kernels(f: Callable, h: Callable | None, nx: int, ny: int, f_scalar: bool, h_scalar: bool
             ) -> tuple[Callable, Callable]:
    """The ``(output, deriv)`` kernels calling ``h`` and ``f`` (one pair per functions and layout)."""
    key = (python_of(f), None if h is None else python_of(h), nx, ny, f_scalar, h_scalar)
    if key not in _KERNELS:
        src = "\n".join(_kernel_source("output", None if h is None else "h", ny, h_scalar) + [""]
                        + _kernel_source("deriv", "f", nx, f_scalar)) + "\n"
        filename = f"<FunctionPlant kernels {len(_KERNELS)}: f={_fn_name(f)}, h={_fn_name(h) if h else 'x'}>"
        linecache.cache[filename] = (len(src), None, src.splitlines(keepends=True), filename)  # tracebacks show it
        ns: dict[str, Any] = {"__name__": __name__, "f": _compiled(f)}
        if h is not None:
            ns["h"] = _compiled(h)
        exec(compile(src, filename, "exec"), ns)  # noqa: S102 - our generated code
        _KERNELS[key] = tuple(njit(error_model="numpy")(ns[k]) for k in ("output", "deriv"))
    return _KERNELS[key]


def _ports(plant: str, what: str, spec: Any) -> dict[str, int]:
    """``{name: width}`` from a dict or a sequence of names (width 1 each), checked."""
    if isinstance(spec, str) or not isinstance(spec, (Mapping, list, tuple)):
        raise TypeError(f"FunctionPlant '{plant}': {what} must be a dict {{port: width}} or a tuple of port names, "
                        f"got {spec!r}")
    ports = dict(spec) if isinstance(spec, Mapping) else {n: 1 for n in spec}
    if not isinstance(spec, Mapping) and len(ports) != len(spec):
        raise ValueError(f"FunctionPlant '{plant}': {what} {list(spec)} repeats a name")
    for port, w in ports.items():
        if not isinstance(port, str) or not port.isidentifier():
            raise ValueError(f"FunctionPlant '{plant}': {what} port name {port!r} must be an identifier")
        if isinstance(w, bool) or not isinstance(w, numbers.Integral) or w < 1:
            raise ValueError(f"FunctionPlant '{plant}': {what} port {port!r} has width {w!r}; expected an "
                             "integer >= 1")
    return {port: int(w) for port, w in ports.items()}


def _params_class(plant: str, params: Any) -> tuple[type, Any]:
    """The parameter class and instance of ``params`` (a paramclass instance, or a dict built into one)."""
    if params is None:
        params = {}
    if dataclasses.is_dataclass(params) and not isinstance(params, type):
        if not all("unit" in f.metadata for f in dataclasses.fields(params)):
            raise TypeError(f"FunctionPlant '{plant}': params is a {type(params).__name__}, not a "
                            "slidingmode.params.paramclass (fields with units)")
        return type(params), params
    if not isinstance(params, Mapping):
        raise TypeError(f"FunctionPlant '{plant}': params must be a dict {{name: value or (value, unit)}} or a "
                        f"paramclass instance, got {type(params).__name__}")
    ns: dict[str, Any] = {"__annotations__": {}, "__module__": __name__}
    for key, spec in params.items():
        if not isinstance(key, str) or not key.isidentifier() or key.startswith("_") or keyword.iskeyword(key):
            raise ValueError(f"FunctionPlant '{plant}': parameter name {key!r} must be an identifier not starting "
                             "with '_' (the functions read it as p.<name>)")
        if isinstance(spec, dataclasses.Field):  # param(value, unit=..., doc=..., gt=...)
            if "unit" not in spec.metadata:
                raise TypeError(f"FunctionPlant '{plant}': params[{key!r}] is a dataclass field; declare it "
                                "with slidingmode.params.param(value, unit=..., doc=...)")
            field = copy.copy(spec)
        else:
            value, unit = spec if (isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[1], str)) \
                else (spec, "-")
            try:
                ndim = np.ndim(np.array(value, dtype=float))
            except (TypeError, ValueError):
                raise TypeError(f"FunctionPlant '{plant}': params[{key!r}] = {spec!r}; expected a number, an "
                                "array of numbers, (value, unit) or slidingmode.params.param(...)") from None
            field = param(value, unit=unit, doc=f"parameter {key} of FunctionPlant '{plant}'", ndim=ndim)
        ns["__annotations__"][key] = "float" if field.metadata["ndim"] == 0 else "np.ndarray"
        ns[key] = field
    name = plant[:1].upper() + plant[1:] + "Params"
    ns["__qualname__"] = name
    ns["__doc__"] = f"Parameters of FunctionPlant '{plant}' (built from its params dict)."
    cls = paramclass(type(name, (), ns))
    return cls, cls()


def _reads(fn: Callable, index: int) -> bool:
    """Whether ``fn``'s code reads its positional argument ``index`` (a closure that captures it counts)."""
    code = python_of(fn).__code__
    arg = code.co_varnames[index]
    if arg in code.co_cellvars:
        return True
    return any(ins.opname.startswith("LOAD_FAST") and (ins.argval == arg or (
        isinstance(ins.argval, tuple) and arg in ins.argval)) for ins in dis.get_instructions(code))


def _checked_function(plant: str, role: str, fn: Any) -> Callable:
    if not (isinstance(python_of(fn), types.FunctionType)):
        raise TypeError(f"FunctionPlant '{plant}': {role} must be a Python function {role}(t, x, u, p) "
                        f"(def or lambda; Numba compiles it), got {fn!r}")
    code = python_of(fn).__code__
    if code.co_flags & _VARARGS or code.co_argcount != 4 or code.co_kwonlyargcount:
        raise KernelError(f"FunctionPlant '{plant}': {role} takes ({', '.join(code.co_varnames[:code.co_argcount])})"
                          f"; it is called as {role}(t, x, u, p) (4 arguments: time [s], the state vector, the "
                          "input vector and the parameters)"
                          + ("; an autonomous plant still takes u (and ignores it)" if code.co_argcount == 2 else ""))
    return fn


def _values(plant: str, role: str, fn: Callable, args: tuple, want: int | None, what: str) -> tuple[int, bool]:
    """``fn`` called in Python on ``args``: ``(number of values, scalar returned)``, or an error saying why not."""
    t, x, u, p = args
    where = (f"FunctionPlant '{plant}': {role}(t, x, u, p) at t = 0, x = {tuple(float(v) for v in x)}, "
             f"u = {tuple(float(v) for v in u)}")
    try:
        with np.errstate(all="ignore"):  # a 1/0 at the initial state is reported below, without a warning
            r = python_of(fn)(*args)
    except Exception as err:  # noqa: BLE001 - reported with the plant, the function and the values
        hint = ""
        if isinstance(err, AttributeError):
            hint = f" (p has {', '.join(p._fields) or 'no parameters'})"
        elif isinstance(err, IndexError):
            hint = f" (x has {len(x)} entries, u {len(u)}; {what})"
        raise KernelError(f"{where} raised {type(err).__name__}: {err}{hint}") from err
    if r is None:
        raise KernelError(f"{where} returned None; {role} returns {_RETURNS[role]} as a tuple ({what}), it does "
                          "not write into an array (that is the kernel form of a ContinuousBlock subclass)")
    scalar = isinstance(r, (numbers.Number, np.generic)) or (isinstance(r, np.ndarray) and r.ndim == 0)
    if not scalar and not isinstance(r, (tuple, list, np.ndarray)):
        raise KernelError(f"{where} returned a {type(r).__name__}; {role} returns {_RETURNS[role]} as a tuple of "
                          f"numbers ({what})")
    items = [r] if scalar else list(r)
    if want is not None and len(items) != want:
        raise KernelError(f"{where} returned {len(items)} value{'s' if len(items) != 1 else ''}; {what}")
    if not items:
        raise KernelError(f"{where} returned no values; {what}")
    for j, v in enumerate(items):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.ndarray)) or np.ndim(v) != 0:
            raise KernelError(f"{where}: value {j} is {v!r} ({type(v).__name__}); {role} must return one real "
                              f"number per value ({what}), as a tuple")
        if not math.isfinite(float(v)):
            raise KernelError(f"{where}: value {j} is {float(v)!r}; {role} must give finite values at the "
                              "initial state (give x0 where the zero state is singular)")
    return len(items), scalar


class FunctionPlant(ContinuousBlock):
    """A plant from two plain functions, ``dx/dt = f(t, x, u, p)`` and ``y = h(t, x, u, p)``.

    A shortcut for a :class:`ContinuousBlock` subclass: the functions return
    their values (a tuple, one number per state or output; a number where
    there is one) instead of writing into arrays, and the parameter class is
    built from a dict. The block runs in :class:`~slidingmode.Diagram` and
    :func:`~slidingmode.simulate` like a hand-written plant, in the same
    compiled loop at the same speed, and works with
    :func:`~slidingmode.check_block` and
    :func:`~slidingmode.design.symbolic_model`.

    Parameters
    ----------
    name : str
        Block name (an identifier).
    f : function
        ``f(t, x, u, p)`` returns dx/dt, one value per state. ``t`` [s] is a
        float, ``x`` the state vector, ``u`` the inputs concatenated in port
        order, ``p`` the parameters (``p.g``). Compiled by Numba in nopython
        mode: numbers, ``math``/NumPy and the given arrays, no Python objects;
        globals are frozen when the loop compiles (put what changes into
        ``params``). Return a tuple: a list or array works, but allocates at
        every call (a loop several times slower).
    h : function, optional
        ``h(t, x, u, p)`` returns the outputs, their total width in port
        order. Default: the states, ``y = x``.
    states : tuple of str or int
        State names (an int ``n`` names them ``x0 ... x(n-1)``).
    inputs : dict or tuple of str, optional
        Input ports ``{name: width}`` (a tuple of names: width 1 each);
        default ``{"u": 1}``; ``{}`` for an autonomous plant.
    outputs : dict or tuple of str, optional
        Output ports. Default: one port per state, named after it, if ``h``
        is not given; else one port ``"y"`` as wide as ``h``'s result.
    params : dict or paramclass instance, optional
        ``{name: value}``, ``{name: (value, unit)}`` or ``{name:
        slidingmode.params.param(value, unit=..., doc=..., gt=...)}`` (a
        float or a float array each; unit ``"-"`` when none is given), or an
        instance of a :func:`~slidingmode.params.paramclass`. Batched like
        any block's: ``simulate(..., params=loop.params.with_values({"pend.l":
        [...]}))``.
    x0 : sequence of float, optional
        Default initial state (zeros otherwise); ``simulate``'s ``x0`` overrides it.
    feedthrough : bool, optional
        Whether the output reads ``u`` at the same instant. Default: found from
        ``h``'s code (``True`` if it reads its argument ``u``); ``False``
        where ``h`` reads ``u`` is refused (the engine would hand ``h`` a
        stale input and order the diagram wrongly).
    units : dict, optional
        Units of the signals, by port name and ``"x.<state>"`` (``{"theta":
        "rad", "x.omega": "rad/s"}``), as :attr:`Block.units`.

    Raises
    ------
    KernelError
        ``f`` or ``h`` does not take ``(t, x, u, p)``, raises when called once
        in Python at the initial state (t = 0, u = 0, the parameters' values),
        returns the wrong number of values, or a value that is not a finite
        number. A function that Numba cannot compile is reported when the
        loop is compiled, naming the plant, the function and its line.
    TypeError, ValueError
        Malformed ports, states, parameters, ``x0`` or ``feedthrough``.

    Notes
    -----
    Each plant is an instance of its own subclass (named ``FunctionPlant``),
    whose ``Params`` is the class built from ``params``
    (``<Name>Params``, e.g. ``PendParams``; not picklable). The kernels of a
    given ``f``/``h`` and layout are built once per process, so rebuilding a
    plant from the same functions reuses the compiled loop.

    Examples
    --------
    A pendulum driven by a torque, ``m l^2 θ'' = -m g l sin θ + τ``:

    >>> import math
    >>> from slidingmode import Diagram, Grid, check_block, simulate
    >>> from slidingmode.blocks import Constant, ConstantParams, FunctionPlant
    >>> pend = FunctionPlant(
    ...     "pend",
    ...     f=lambda t, x, u, p: (x[1], -p.g / p.l * math.sin(x[0]) + u[0] / (p.m * p.l**2)),
    ...     h=lambda t, x, u, p: x[0],
    ...     states=("theta", "omega"), inputs={"tau": 1}, outputs={"theta": 1},
    ...     params={"g": (9.81, "m/s^2"), "l": (1.0, "m"), "m": (1.0, "kg")}, x0=(0.1, 0.0),
    ...     units={"tau": "N m", "theta": "rad", "x.theta": "rad", "x.omega": "rad/s"})
    >>> pend.params
    PendParams(g=9.81, l=1.0, m=1.0)
    >>> loop = Diagram([pend, Constant("tau", ConstantParams(value=[0.0]))], connect={"pend.tau": "tau.y"})
    >>> res = simulate(loop, grid=Grid(dt=1e-3, T=2.0))
    >>> bool(abs(res["pend.theta"]).max() <= 0.1 + 1e-9)   # the energy stays put: |θ| <= θ0
    True
    >>> res = simulate(loop, grid=Grid(dt=1e-3, T=2.0), params=loop.params.with_values({"pend.l": [0.5, 2.0]}))
    >>> res["pend.theta"].shape
    (2, 2001)
    >>> check_block(pend)

    Mistakes are named:

    >>> FunctionPlant("pend", f=lambda t, x, u, p: (x[1], -x[0], 0.0), states=("theta", "omega"))
    Traceback (most recent call last):
    ...
    slidingmode.blocks._contract.KernelError: FunctionPlant 'pend': f(t, x, u, p) at t = 0, x = (0.0, 0.0), \
u = (0.0,) returned 3 values; plant 'pend' has 2 states ('theta', 'omega')
    """

    def __new__(cls, *args: Any, **kwargs: Any) -> FunctionPlant:
        if not cls.__dict__.get("_per_plant"):  # each plant gets its own class: its Params, its kernels, its flags
            cls = type(cls.__name__, (cls,), {"_per_plant": True, "__module__": cls.__module__, "__doc__": cls.__doc__})
        return super().__new__(cls)

    def __init__(self, name: str, f: Callable, h: Callable | None = None, *, states: Any,
                 inputs: Any = None, outputs: Any = None, params: Any = None, x0: Any = None,
                 feedthrough: bool | None = None, units: Mapping[str, str] | None = None) -> None:
        cls = type(self)
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"FunctionPlant: name={name!r} must be an identifier (letters, digits, underscore; "
                             "not starting with a digit)")
        if isinstance(states, numbers.Integral) and not isinstance(states, bool):
            states = tuple(f"x{j}" for j in range(int(states)))
        if isinstance(states, str) or not isinstance(states, (tuple, list)) or not states or not all(
                isinstance(s, str) and s.isidentifier() for s in states) or len(set(states)) != len(states):
            raise ValueError(f"FunctionPlant '{name}': states={states!r} must be a non-empty tuple of distinct "
                             "identifiers (or their number)")
        states = tuple(states)
        nx = len(states)
        inputs = _ports(name, "inputs", {"u": 1} if inputs is None else inputs)
        f = _checked_function(name, "f", f)
        h = None if h is None else _checked_function(name, "h", h)
        Params, prm = _params_class(name, params)
        if x0 is not None:
            try:
                x0 = np.array(x0, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise TypeError(f"FunctionPlant '{name}': x0={x0!r} must be {nx} numbers") from None
            if x0.shape != (nx,) or not np.all(np.isfinite(x0)):
                raise ValueError(f"FunctionPlant '{name}': x0={x0.tolist()} must be {nx} finite numbers, one per "
                                 f"state {states}")
            x0.setflags(write=False)
        cls.Params, cls.states = Params, states
        self.f, self.h, self.x0 = f, h, x0
        self.name, self.params = name, prm  # for the trial calls below (Block.__init__ sets them again)
        # the trial calls: the functions' shapes, checked in Python before anything compiles
        self._layout = tuple((k, np.shape(v)) for k, v in self.kernel_values(prm).items())
        args = (0.0, np.zeros(nx) if x0 is None else x0.copy(), np.zeros(sum(inputs.values())),
                self.kernel_params(prm))
        _, f_scalar = _values(name, "f", f, args, nx, f"plant '{name}' has {nx} state{'s' if nx != 1 else ''} "
                              f"{states}")
        if h is None:
            outputs = _ports(name, "outputs", {s: 1 for s in states} if outputs is None else outputs)
            if sum(outputs.values()) != nx:
                raise ValueError(f"FunctionPlant '{name}': outputs {outputs} have total width "
                                 f"{sum(outputs.values())}; without h the outputs are the {nx} states (give h)")
            ny, h_scalar = nx, False
        else:
            given = None if outputs is None else _ports(name, "outputs", outputs)
            want = None if given is None else sum(given.values())
            what = (f"plant '{name}' has outputs {given} (total width {want})" if given is not None
                    else f"plant '{name}' needs at least one output")
            ny, h_scalar = _values(name, "h", h, args, want, what)
            outputs = given if given is not None else {"y": ny}
        reads_u = h is not None and _reads(h, 2)
        if feedthrough is None:
            feedthrough = reads_u
        elif not isinstance(feedthrough, bool):
            raise TypeError(f"FunctionPlant '{name}': feedthrough={feedthrough!r} must be True, False or None")
        elif reads_u and not feedthrough:
            arg = python_of(h).__code__.co_varnames[2]
            raise ValueError(f"FunctionPlant '{name}': feedthrough=False, but h reads its input argument {arg!r}, "
                             "so the output depends on u at the same instant; the engine would order the diagram "
                             "as if it did not and hand h a stale input (leave feedthrough unset, or True)")
        cls.feedthrough = feedthrough
        cls.output, cls.deriv = (staticmethod(k) for k in _kernels(f, h, nx, ny, f_scalar, h_scalar))
        if x0 is not None:
            cls.initial_state = _initial_state
        self.inputs, self.outputs = inputs, outputs
        if units is not None:
            self.units = units  # checked by Block against the ports and states
        super().__init__(name, prm)

    def label(self) -> str:
        return f"FunctionPlant(f={_fn_name(self.f)}, h={_fn_name(self.h) if self.h is not None else 'x'})"

    def diagnose(self) -> KernelError | None:
        """Compile ``f`` and ``h`` on their own with the loop's argument types: the first failure, or None.

        Called by the engine's diagnosis when a loop holding this plant does
        not compile, so the error names the function the user wrote (not the
        generated kernel that calls it).
        """
        import numba

        x = self.initial_state(self.params)
        args = (0.0, np.asarray(x, dtype=float), np.zeros(sum(self.inputs.values())), self.kernel_params())
        types_ = tuple(numba.typeof(a) for a in args)
        for role, fn in (("f", self.f), ("h", self.h)):
            if fn is None:
                continue
            try:
                numba.njit(error_model="numpy")(python_of(fn)).compile(types_)
            except Exception as err:  # noqa: BLE001 - any failure is reported with the plant and the function
                return KernelError(f"FunctionPlant '{self.name}': {role}(t, x, u, p) does not compile"
                                   f"{compile_failure(python_of(fn), err)}\n{role} is compiled by Numba in nopython "
                                   "mode (numbers, NumPy arrays, math; no Python objects) and must return a tuple "
                                   f"of numbers ({'one per state' if role == 'f' else 'the outputs'})")
        return None


def _initial_state(self: FunctionPlant, params: Any) -> np.ndarray:
    return self.x0.copy()

