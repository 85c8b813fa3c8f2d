"""Static (memoryless) blocks: gain, sum, saturation, quantizer.

They make actuator and sensor effects visible in the diagram (STYLE P4): a
saturation is a block between controller and plant, never a clip in a plant.
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import StaticBlock
from slidingmode.params import param, paramclass

__all__ = ["Gain", "Sum", "Mux", "Saturation", "Quantizer"]


def _check_width(cls_name: str, name: str, width: int) -> int:
    if not isinstance(width, int) or isinstance(width, bool) or width < 1:
        raise ValueError(f"{cls_name} '{name}': width={width!r} must be an integer >= 1")
    return width


@paramclass
class GainParams:
    k: float = param(1.0, unit="-", doc="gain multiplying every component")


@njit(cache=True, error_model="numpy")
def gain_output(t, u, p, y):
    for j in range(y.shape[0]):
        y[j] = p.k * u[j]


class Gain(StaticBlock):
    """``y = k u`` element-wise.

    Examples
    --------
    >>> Gain("g", GainParams(k=2.0), width=3).outputs
    {'y': 3}
    """

    Params = GainParams
    output = staticmethod(gain_output)

    def __init__(self, name: str, params: GainParams | None = None, *, width: int = 1) -> None:
        w = _check_width("Gain", name, width)
        self.inputs, self.outputs = {"u": w}, {"y": w}
        super().__init__(name, params)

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

    Inputs are ``u0``, ``u1``, … in sign order, each of the same width. The kernel reads
    the signs as the array ``p.signs`` (:meth:`kernel_values`).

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


class Saturation(StaticBlock):
    """``y = max(-limit, min(limit, u))`` element-wise.

    Examples
    --------
    >>> Saturation("amp", SaturationParams(limit=-2.0))
    Traceback (most recent call last):
    ...
    ValueError: SaturationParams.limit=-2.0 [input unit] must be > 0
    """

    Params = SaturationParams
    output = staticmethod(saturation_output)

    def __init__(self, name: str, params: SaturationParams | None = None, *, width: int = 1) -> None:
        w = _check_width("Saturation", name, width)
        self.inputs, self.outputs = {"u": w}, {"y": w}
        super().__init__(name, params)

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


class Quantizer(StaticBlock):
    """Uniform quantizer ``y = q ⌊u/q + 1/2⌋`` (round half up), e.g. an encoder.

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

    def __init__(self, name: str, params: QuantizerParams | None = None, *, width: int = 1) -> None:
        w = _check_width("Quantizer", name, width)
        self.inputs, self.outputs = {"u": w}, {"y": w}
        super().__init__(name, params)

    @classmethod
    def example(cls) -> Quantizer:
        return cls("enc", QuantizerParams(resolution=0.01))


@njit(cache=True, error_model="numpy")
def mux_output(t, u, p, y):
    for j in range(y.shape[0]):
        y[j] = u[j]


class Mux(StaticBlock):
    """Stack several inputs into one vector: inputs ``u0``, ``u1``, … of the given widths, output ``y``.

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
