"""Static (memoryless) blocks: gain, sum, saturation, quantizer.

They make actuator and sensor effects visible in the diagram (every effect is a block): a
saturation is a block between controller and plant, never a clip in a plant.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import StaticBlock
from slidingmode.params import param, paramclass

__all__ = ["Gain", "Sum", "Mux", "Demux", "Selector", "LinearSurface", "LinearSurfaceParams", "Saturation", "Quantizer"]


def _check_width(cls_name: str, name: str, width: int) -> int:
    if not isinstance(width, int) or isinstance(width, bool) or width < 1:
        raise ValueError(f"{cls_name} '{name}': width={width!r} must be an integer >= 1")
    return width


class _ElementWise(StaticBlock):
    """A static block applied component by component: in ``u``, out ``y``, both of width ``width``."""

    def __init__(self, name: str, params: Any = None, *, width: int = 1) -> None:
        w = _check_width(type(self).__name__, name, width)
        self.inputs, self.outputs = {"u": w}, {"y": w}
        super().__init__(name, params)


@paramclass
class GainParams:
    k: float = param(1.0, unit="-", doc="gain multiplying every component")


@njit(cache=True, error_model="numpy")
def gain_output(t, u, p, y):
    for j in range(y.shape[0]):
        y[j] = p.k * u[j]


class Gain(_ElementWise):
    """``y = k u`` element-wise.

    Ports: in ``u``; out ``y`` (both of width ``width``).

    Examples
    --------
    >>> Gain("g", GainParams(k=2.0), width=3).outputs
    {'y': 3}
    """

    Params = GainParams
    output = staticmethod(gain_output)

    @classmethod
    def example(cls) -> Gain:
        return cls("gain", GainParams(k=-2.0), width=2)


@njit(cache=True, error_model="numpy")
def sum_output(t, u, p, y):
    signs = p.signs
    w = y.shape[0]
    m = signs.shape[0]
    for j in range(w):
        acc = 0.0
        for i in range(m):
            acc += signs[i] * u[i * w + j]
        y[j] = acc


class Sum(StaticBlock):
    """``y = Σ_i s_i u_i`` with signs given as a string such as ``"+-"``.

    Ports: in ``u<i>`` (``u0``, ``u1``, … in sign order, each of width ``width``); out ``y``. The
    kernel reads the signs as the array ``p.signs`` (:meth:`kernel_values`).

    Examples
    --------
    >>> s = Sum("err", signs="+-")
    >>> list(s.inputs), s.kernel_params().signs.tolist()
    (['u0', 'u1'], [1.0, -1.0])
    """

    output = staticmethod(sum_output)

    def __init__(self, name: str, *, signs: str = "++", width: int = 1) -> None:
        if not isinstance(signs, str) or not signs or set(signs) - {"+", "-"}:
            raise ValueError(f"Sum '{name}': signs={signs!r} must be a non-empty string of '+' and '-'")
        w = _check_width("Sum", name, width)
        self.signs = signs
        self.inputs = {f"u{i}": w for i in range(len(signs))}
        self.outputs = {"y": w}
        super().__init__(name)

    def kernel_values(self, params) -> dict[str, np.ndarray]:
        """``{"signs": (±1, …)}`` from the block's sign string."""
        return {"signs": np.array([1.0 if s == "+" else -1.0 for s in self.signs])}

    @classmethod
    def example(cls) -> Sum:
        return cls("sum", signs="+-+")


@paramclass
class SaturationParams:
    limit: float = param(1.0, unit="input unit", doc="symmetric limit |y| <= limit", gt=0)


@njit(cache=True, error_model="numpy")
def saturation_output(t, u, p, y):
    lim = p.limit
    for j in range(y.shape[0]):
        y[j] = min(lim, max(-lim, u[j]))


class Saturation(_ElementWise):
    """``y = max(-limit, min(limit, u))`` element-wise.

    Ports: in ``u``; out ``y`` (both of width ``width``).

    Examples
    --------
    >>> Saturation("amp", SaturationParams(limit=-2.0))
    Traceback (most recent call last):
    ...
    ValueError: SaturationParams.limit=-2.0 [input unit] must be > 0
    """

    Params = SaturationParams
    output = staticmethod(saturation_output)

    @classmethod
    def example(cls) -> Saturation:
        return cls("amp", SaturationParams(limit=0.5))


@paramclass
class QuantizerParams:
    resolution: float = param(1e-3, unit="input unit", doc="quantization step", gt=0)


@njit(cache=True, error_model="numpy")
def quantizer_output(t, u, p, y):
    q = p.resolution
    for j in range(y.shape[0]):
        y[j] = q * math.floor(u[j] / q + 0.5)


class Quantizer(_ElementWise):
    """Uniform quantizer ``y = q ⌊u/q + 1/2⌋`` (round half up), e.g. an encoder.

    Ports: in ``u``; out ``y`` (both of width ``width``).

    Examples
    --------
    >>> import numpy as np
    >>> enc = Quantizer("enc", QuantizerParams(resolution=1e-3))
    >>> y = np.zeros(1)
    >>> quantizer_output(0.0, np.array([0.01234]), enc.kernel_params(), y); round(float(y[0]), 6)
    0.012
    """

    Params = QuantizerParams
    output = staticmethod(quantizer_output)

    @classmethod
    def example(cls) -> Quantizer:
        return cls("enc", QuantizerParams(resolution=0.01))


@njit(cache=True, error_model="numpy")
def mux_output(t, u, p, y):
    for j in range(y.shape[0]):
        y[j] = u[j]


class Mux(StaticBlock):
    """Stack several inputs into one vector: inputs ``u<i>`` (``u0``, ``u1``, …) of the given widths, output ``y``.

    Examples
    --------
    >>> m = Mux("m", widths=(1, 2))
    >>> m.inputs, m.outputs
    ({'u0': 1, 'u1': 2}, {'y': 3})
    """

    output = staticmethod(mux_output)

    def __init__(self, name: str, *, widths: tuple[int, ...] = (1, 1)) -> None:
        widths = tuple(widths)
        if not widths:
            raise ValueError(f"Mux '{name}': widths must name at least one input")
        ws = [_check_width("Mux", name, w) for w in widths]
        self.inputs = {f"u{i}": w for i, w in enumerate(ws)}
        self.outputs = {"y": sum(ws)}
        super().__init__(name)

    @classmethod
    def example(cls) -> Mux:
        return cls("mux", widths=(2, 1))


class Demux(StaticBlock):
    """Split one vector into consecutive parts: input ``u`` (width ``sum(widths)``), outputs ``y0``, ``y1``, ….

    The inverse of :class:`Mux`. Ports: in ``u``; out ``y<i>`` of width ``widths[i]``.

    Examples
    --------
    >>> d = Demux("d", widths=(1, 2))
    >>> d.inputs, d.outputs
    ({'u': 3}, {'y0': 1, 'y1': 2})
    """

    output = staticmethod(mux_output)  # the outputs are laid out consecutively: a copy of u

    def __init__(self, name: str, *, widths: tuple[int, ...] = (1, 1)) -> None:
        widths = tuple(widths)
        if not widths:
            raise ValueError(f"Demux '{name}': widths must name at least one output")
        ws = [_check_width("Demux", name, w) for w in widths]
        self.inputs = {"u": sum(ws)}
        self.outputs = {f"y{i}": w for i, w in enumerate(ws)}
        super().__init__(name)

    @classmethod
    def example(cls) -> Demux:
        return cls("demux", widths=(2, 1))


@njit(cache=True, error_model="numpy")
def selector_output(t, u, p, y):
    for j in range(y.shape[0]):
        y[j] = u[int(p.indices[j])]


class Selector(StaticBlock):
    """``y = u[indices]``: components of a vector, in any order, repeats allowed.

    Ports: in ``u`` (width ``width``); out ``y`` (width ``len(indices)``).
    (A connection ``"plant.y[1:3]"`` selects a contiguous slice without a block.)

    Examples
    --------
    >>> s = Selector("s", width=4, indices=(3, 0))
    >>> y = np.zeros(2); s.output(0.0, np.array([1.0, 2.0, 3.0, 4.0]), s.kernel_params(), y); y
    array([4., 1.])
    """

    output = staticmethod(selector_output)

    def __init__(self, name: str, *, width: int, indices: tuple[int, ...]) -> None:
        w = _check_width("Selector", name, width)
        idx = tuple(indices)
        if not idx or any(isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < w for i in idx):
            raise ValueError(f"Selector '{name}': indices={idx!r} must be integers in [0, {w - 1}] (width={w})")
        self.indices = tuple(int(i) for i in idx)
        self.inputs, self.outputs = {"u": w}, {"y": len(idx)}
        super().__init__(name)

    def kernel_values(self, params):
        return {"indices": np.array(self.indices, dtype=float)}

    @classmethod
    def example(cls) -> Selector:
        return cls("sel", width=3, indices=(2, 0, 2))


@paramclass
class LinearSurfaceParams:
    c: np.ndarray = param(np.array([1.0]), unit="1/s^k", doc="coefficients c_0..c_(m-1) of e, e', ..., e^(m-1)",
                          shape=("m",))


@njit(cache=True, error_model="numpy")
def linear_surface_output(t, u, p, y):
    m = p.c.shape[0]
    half = u.shape[0] // 2 if u.shape[0] == 2 * (m + 1) else 0  # with a reference: u = (x, r)
    acc = 0.0
    for i in range(m):
        acc += p.c[i] * (u[i] - u[half + i] if half else u[i])
    y[0] = acc + (u[m] - u[half + m] if half else u[m])


class LinearSurface(StaticBlock):
    """Linear sliding variable ``sigma = e^(m) + c_(m-1) e^(m-1) + … + c_0 e`` (``sigma = c e + e'`` for m = 1).

    Ports: in ``e`` = (e, e', ..., e^(m)) (width m + 1); or, with
    ``reference=True``, in ``x`` and ``r`` (both width m + 1: a signal and its
    derivatives, the reference and its derivatives) with ``e = x - r``; out
    ``sigma`` (width 1). Sliding on sigma = 0 gives the error dynamics with
    characteristic polynomial ``s^m + c_(m-1) s^(m-1) + ... + c_0`` (Hurwitz
    for c > 0 when m <= 2).

    Examples
    --------
    >>> s = LinearSurface("s", LinearSurfaceParams(c=np.array([10.0])))
    >>> y = np.zeros(1); s.output(0.0, np.array([0.5, -2.0]), s.kernel_params(), y); y   # 10 * 0.5 - 2
    array([3.])
    >>> LinearSurface("s", reference=True).inputs
    {'x': 2, 'r': 2}
    """

    Params = LinearSurfaceParams
    output = staticmethod(linear_surface_output)

    def __init__(self, name: str, params: LinearSurfaceParams | None = None, *, reference: bool = False) -> None:
        m = (params or self.Params()).c.shape[0]
        self.inputs = {"x": m + 1, "r": m + 1} if reference else {"e": m + 1}
        self.outputs = {"sigma": 1}
        super().__init__(name, params)

    @classmethod
    def example(cls) -> LinearSurface:
        return cls("surface", LinearSurfaceParams(c=np.array([6.0, 5.0])), reference=True)
