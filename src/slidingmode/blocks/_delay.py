"""Constant transport delay of whole samples: a ring buffer in engine-owned state, its length a parameter.

The buffer's size is structural (``max_delay``); the delay itself is a
parameter (``DelayParams.delay``), handed to the kernels as the whole number of
samples ``p.samples``. A sweep over the delay is therefore one batch with one
compiled loop: ``params.with_values({"link.delay": [0.1, 0.5, 1.0]})``.
"""

from __future__ import annotations

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import DiscreteBlock
from slidingmode.params import param, paramclass

__all__ = ["Delay", "DelayParams"]


@paramclass
class DelayParams:
    """Parameters of :class:`Delay`.

    Examples
    --------
    >>> DelayParams(delay=0.5).initial
    0.0
    """

    delay: float = param(0.0, unit="s", ge=0,
                         doc="transport delay: a whole number of sample periods, at most the block's max_delay")
    initial: float = param(0.0, unit="signal unit", doc="output before the first sample arrives")


# The state is the ring buffer (``size`` slots of ``w`` values) and, last, the slot the next sample is
# written to. After the update at instant k that slot is (k + 1) mod size, and slot (k - j) mod size holds
# u_(k-j) for 0 <= j < size.

@njit(cache=True, error_model="numpy")
def delay_output(x, p, y):
    """``y_k = u_(k-n)``, ``n = p.samples`` (1 <= n <= size), read before u_k is stored."""
    w = y.shape[0]
    size = (x.shape[0] - 1) // w
    j = int(x[x.shape[0] - 1]) - int(p.samples)
    if j < 0:
        j += size
    for q in range(w):
        y[q] = x[j * w + q]


@njit(cache=True, error_model="numpy")
def delay_update(x, u, p, tau):
    """Store u_k in the ring buffer and advance the write slot."""
    w = u.shape[0]
    size = (x.shape[0] - 1) // w
    i = int(x[x.shape[0] - 1])
    for q in range(w):
        x[i * w + q] = u[q]
    i += 1
    if i == size:
        i = 0
    x[x.shape[0] - 1] = float(i)


@njit(cache=True, error_model="numpy")
def delay_through_update(x, u, p, tau, y):
    """Feedthrough form: store u_k, then ``y_k = u_(k-n)`` with 0 <= n < size (n = 0 passes u_k through)."""
    w = u.shape[0]
    size = (x.shape[0] - 1) // w
    i = int(x[x.shape[0] - 1])
    for q in range(w):
        x[i * w + q] = u[q]
    j = i - int(p.samples)
    if j < 0:
        j += size
    for q in range(w):
        y[q] = x[j * w + q]
    i += 1
    if i == size:
        i = 0
    x[x.shape[0] - 1] = float(i)


class Delay(DiscreteBlock):
    """Transport delay of ``n = delay / sample_period`` whole samples: ``y_k = u_(k-n)`` (``initial`` for k < n).

    Ports: in ``u``; out ``y`` (both of width ``width``, the unit of ``u``).
    Sampled at its sample instants, the output held between them. The ring
    buffer ``buf<i>`` and its write slot ``index`` are the block's states (no
    hidden memory; not recorded by default). The buffer holds ``max_delay / sample_period``
    samples of every input component: that is the block's structure. The delay
    is a parameter, so a delay sweep is one batch with one compiled loop, and
    an :class:`~slidingmode.Event` may switch it during a run.

    Parameters
    ----------
    name : str
        Block name.
    params : DelayParams, optional
        ``delay`` [s] and ``initial``. Default: ``DelayParams(delay=delay)``, or
        ``max_delay`` if ``delay`` is not given either.
    sample_period : float
        Sample period [s]; every delay is a whole number of it.
    delay : float, optional
        Shorthand for ``params=DelayParams(delay=delay)`` [s] (not with ``params``).
    max_delay : float, optional
        The longest delay any run may use [s] (structural: it sizes the buffer).
        Default: the delay the block is built with.
    width : int
        Number of signal components delayed together.
    allow_zero : bool
        ``False`` (default): delays of at least one sample, and the block has no
        feedthrough (its output at t_k does not read u_k), so it breaks algebraic
        loops, e.g. the two channels of a teleoperator. ``True``: a delay of 0
        samples is allowed too and passes the current sample through
        (``y_k = u_k``, held until the next instant); the block then has
        feedthrough and no longer breaks algebraic loops. Both give the same
        ``y_k = u_(k-n)`` for n >= 1.

    Notes
    -----
    The kernels read ``p.samples`` = ``round(delay / sample_period)``, validated
    to be whole, >= 1 (0 with ``allow_zero``) and <= ``max_delay /
    sample_period`` for every run and every event.

    Examples
    --------
    >>> d = Delay("link", delay=0.5, sample_period=1e-3)
    >>> d.max_samples, d.samples(), len(d.states)
    (500, 500, 501)
    >>> sweep = Delay("link", sample_period=1e-3, max_delay=1.5, allow_zero=True)
    >>> sweep.samples(DelayParams(delay=0.0)), sweep.feedthrough
    (0, True)
    >>> Delay("link", delay=0.0105, sample_period=1e-3)
    Traceback (most recent call last):
    ...
    ValueError: Delay 'link': delay=0.0105 s is not a whole number of sample periods 0.001 s
    >>> sweep.check_params(DelayParams(delay=2.0))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: Delay 'link': delay=2.0 s (2000 samples) exceeds max_delay=1.5 s (1500 samples), the buffer's ...
    """

    Params = DelayParams
    kernels = {None: delay_update}
    output_kernel = staticmethod(delay_output)
    feedthrough = False
    record_states = False
    fixed_states = ("index",)  # the ring buffer's position: x0 may fill the buffer, never move it

    def __init__(self, name: str, params: DelayParams | None = None, *, sample_period: float,
                 delay: float | None = None, max_delay: float | None = None, width: int = 1,
                 allow_zero: bool = False) -> None:
        if isinstance(width, bool) or not isinstance(width, (int, np.integer)) or width < 1:
            raise ValueError(f"Delay '{name}': width={width!r} must be an integer >= 1")
        if not isinstance(allow_zero, bool):
            raise TypeError(f"Delay '{name}': allow_zero={allow_zero!r} must be True or False")
        if params is not None and delay is not None:
            raise TypeError(f"Delay '{name}': give the delay either as delay= or in params (DelayParams.delay), "
                            "not both")
        if params is None:
            if delay is None and max_delay is None:
                raise TypeError(f"Delay '{name}': give delay= [s] (or max_delay= [s], the longest delay of a sweep)")
            params = DelayParams(delay=max_delay if delay is None else delay)
        if not isinstance(params, DelayParams):
            raise TypeError(f"Delay '{name}': params must be a DelayParams, got {type(params).__name__}")
        self.name = name  # for the messages of _whole before Block.__init__ sets it
        self.sample_period = self._checked_period(name, sample_period)
        self.allow_zero = allow_zero
        what = "max_delay"
        if max_delay is None:
            max_delay, what = params.delay, "delay"
        elif isinstance(max_delay, bool) or not isinstance(max_delay, (int, float, np.integer, np.floating)):
            raise TypeError(f"Delay '{name}': max_delay must be a number [s], got {max_delay!r}")
        self.max_delay = float(max_delay)
        self.max_samples = self._whole(self.max_delay, what)
        self.width = int(width)
        if allow_zero:  # y_k = u_(k-n) for 0 <= n <= max_samples: the buffer keeps u_k as well
            self.feedthrough = True
            self.kernels = {None: delay_through_update}
            self.output_kernel = None
            size = self.max_samples + 1
        else:
            size = self.max_samples
        self.inputs, self.outputs = {"u": self.width}, {"y": self.width}
        self.states = tuple(f"buf{i}" for i in range(size * self.width)) + ("index",)
        super().__init__(name, params, sample_period=sample_period)

    def _whole(self, seconds: float, what: str) -> int:
        """``seconds`` as a whole number of sample periods, at least 1 (0 with ``allow_zero``)."""
        ts = self.sample_period
        n = round(seconds / ts)
        if abs(n * ts - seconds) > 1e-9 * max(seconds, ts):
            raise ValueError(f"Delay '{self.name}': {what}={seconds!r} s is not a whole number of sample "
                             f"periods {ts!r} s")
        if n < 1 and not self.allow_zero:
            raise ValueError(f"Delay '{self.name}': {what}={seconds!r} s is 0 samples; this Delay has no "
                             "feedthrough and delays by at least one sample period "
                             f"({ts!r} s); build it with allow_zero=True for delays from 0 (y_k = u_k)")
        return int(n)

    def samples(self, params: DelayParams | None = None) -> int:
        """The delay of ``params`` (default: the block's own) in whole samples, validated against the buffer."""
        params = self.params if params is None else params
        d = float(params.delay)
        n = self._whole(d, "delay")
        if n > self.max_samples:
            raise ValueError(f"Delay '{self.name}': delay={d!r} s ({n} samples) exceeds max_delay="
                             f"{self.max_delay!r} s ({self.max_samples} samples), the buffer's length; build the "
                             "block with a larger max_delay")
        return n

    def check_params(self, params: DelayParams) -> None:
        self.samples(params)

    def kernel_values(self, params: DelayParams) -> dict[str, float]:
        """``{"samples": n}``: the delay in whole samples (``initial`` only fills the buffer at t = 0)."""
        return {"samples": float(self.samples(params))}

    def initial_state(self, params: DelayParams) -> np.ndarray:
        x = np.full(len(self.states), float(params.initial))
        x[-1] = 0.0
        return x

    def label(self) -> str:
        return f"Delay(max_delay={self.max_delay:g} s{', from 0' if self.allow_zero else ''})"

    @classmethod
    def example(cls) -> Delay:
        return cls("delay", DelayParams(delay=3e-3, initial=0.5), sample_period=1e-3, max_delay=5e-3, width=2)
