"""Sources: static blocks without inputs whose output is a function of time."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba.extending import is_jitted

from slidingmode._jit import njit
from slidingmode.blocks._base import StaticBlock
from slidingmode.params import param, paramclass

__all__ = ["Constant", "Step", "Sine", "Square", "FunctionSource"]


class _Source(StaticBlock):
    time_dependent = True

    def __init__(self, name: str, params=None) -> None:
        self.inputs, self.outputs = {}, {"y": 1}
        super().__init__(name, params)


@paramclass
class ConstantParams:
    value: np.ndarray = param([0.0], unit="signal unit", doc="constant output (one entry per component)",
                              ndim=1)


@njit(cache=True, error_model="numpy")
def constant_output(t, u, p, y):
    value = p.value
    for j in range(y.shape[0]):
        y[j] = value[j]


class Constant(StaticBlock):
    """Constant output; its width is the length of ``value``.

    Ports: no input; out ``y`` (width ``len(value)``, the unit of ``value``).

    Examples
    --------
    >>> Constant("ref", ConstantParams(value=[0.744])).outputs
    {'y': 1}
    """

    Params = ConstantParams
    output = staticmethod(constant_output)

    def __init__(self, name: str, params: ConstantParams | None = None) -> None:
        params = params if params is not None else ConstantParams()
        self.inputs, self.outputs = {}, {"y": len(np.atleast_1d(params.value))}
        super().__init__(name, params)

    def check_params(self, params: ConstantParams) -> None:
        if len(params.value) != self.outputs["y"]:
            raise ValueError(f"Constant '{self.name}': value has {len(params.value)} entries, "
                             f"the block was built with width {self.outputs['y']}")

    @classmethod
    def example(cls) -> Constant:
        return cls("const", ConstantParams(value=[1.0, -2.0]))


@paramclass
class StepParams:
    t0: float = param(0.0, unit="s", doc="step time", ge=0)
    before: float = param(0.0, unit="signal unit", doc="value for t < t0")
    after: float = param(1.0, unit="signal unit", doc="value for t >= t0")


@njit(cache=True, error_model="numpy")
def step_output(t, u, p, y):
    y[0] = p.after if t >= p.t0 else p.before


class Step(_Source):
    """Step from ``before`` to ``after`` at ``t0`` (value ``after`` at ``t = t0``).

    Ports: no input; out ``y`` (width 1).

    Examples
    --------
    >>> Step("r", StepParams(t0=1.0)).params.after
    1.0
    """

    Params = StepParams
    output = staticmethod(step_output)

    @classmethod
    def example(cls) -> Step:
        return cls("step", StepParams(t0=0.05, before=0.0, after=2.0))


@paramclass
class SineParams:
    amplitude: float = param(1.0, unit="signal unit", doc="amplitude")
    frequency: float = param(1.0, unit="Hz", doc="frequency", ge=0)
    phase: float = param(0.0, unit="rad", doc="phase at t = 0")
    offset: float = param(0.0, unit="signal unit", doc="constant offset")


@njit(cache=True, error_model="numpy")
def sine_output(t, u, p, y):
    y[0] = p.offset + p.amplitude * math.sin(2.0 * math.pi * p.frequency * t + p.phase)


class Sine(_Source):
    """``y = offset + amplitude sin(2π f t + phase)``.

    Ports: no input; out ``y`` (width 1).

    Examples
    --------
    >>> Sine("d", SineParams(amplitude=0.5, frequency=1 / (2 * 3.141592653589793))).params.amplitude
    0.5
    """

    Params = SineParams
    output = staticmethod(sine_output)

    @classmethod
    def example(cls) -> Sine:
        return cls("sine", SineParams(amplitude=2.0, frequency=3.0, phase=0.1))


@njit(cache=True, error_model="numpy")
def square_output(t, u, p, y):
    s = math.sin(2.0 * math.pi * p.frequency * t + p.phase)
    y[0] = p.offset + (p.amplitude if s >= 0.0 else -p.amplitude)


class Square(_Source):
    """``y = offset + amplitude sq(2π f t + phase)``, ``sq(φ) = +1`` if ``sin φ >= 0`` else ``-1``.

    This is the chapter's azimuth reference shape (docs: models/twin-rotor#references). Ports: no input; out ``y``
    (width 1).

    Examples
    --------
    >>> import numpy as np
    >>> sq = Square("ref", SineParams(amplitude=0.4, frequency=1.0))
    >>> y = np.zeros(1)
    >>> square_output(0.75, np.zeros(0), sq.kernel_params(), y); float(y[0])
    -0.4
    """

    Params = SineParams
    output = staticmethod(square_output)

    @classmethod
    def example(cls) -> Square:
        return cls("square", SineParams(amplitude=0.4, frequency=2.0))


_FN_KERNELS: dict[Callable, Callable] = {}


def _function_kernel(fn: Callable) -> Callable:
    if fn not in _FN_KERNELS:
        jfn = fn if is_jitted(fn) else njit(error_model="numpy")(fn)

        @njit(error_model="numpy")
        def function_output(t, u, p, y):
            y[0] = jfn(t)

        _FN_KERNELS[fn] = function_output
    return _FN_KERNELS[fn]


class FunctionSource(StaticBlock):
    """``y = fn(t)`` for a user function of time written in Numba-compatible Python.

    ``fn`` takes a float and returns a float; it is compiled with ``numba.njit``
    (restrictions: scalar math, no Python objects). The same compiled function
    serves every run and every backend. Ports: no input; out ``y`` (width 1).

    Examples
    --------
    >>> import math
    >>> src = FunctionSource("ref", lambda t: 0.1 * math.sin(2 * math.pi * t / 60))
    >>> src.outputs
    {'y': 1}
    """

    time_dependent = True

    def __init__(self, name: str, fn: Callable[[float], float]) -> None:
        if not callable(fn):
            raise TypeError(f"FunctionSource '{name}': fn must be callable, got {fn!r}")
        self.fn = fn
        self.output = _function_kernel(fn)
        self.inputs, self.outputs = {}, {"y": 1}
        super().__init__(name)

    def label(self) -> str:
        return f"FunctionSource({getattr(self.fn, '__name__', 'fn')})"

    @classmethod
    def example(cls) -> FunctionSource:
        return cls("fsrc", _example_fn)


def _example_fn(t: float) -> float:
    return math.cos(3.0 * t) - 0.5
