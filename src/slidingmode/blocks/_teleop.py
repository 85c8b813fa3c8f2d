"""A communication channel of named signals with constant delays each way (eq. (18.27),
docs: models/teleoperation#channel).

Two :class:`~slidingmode.blocks.Delay` lines in a :class:`~slidingmode.subsystem.Subsystem`: the
master → slave line delays its messages by ``T1``, the slave → master line by ``T2``. Every
signal is a named port: an input ``f`` at the sending end arrives as the output ``f_d``. An
*echoed* backward signal is re-sent by the master as it receives it, so the slave also gets
``f_dd = f(t − T2 − T1)`` without knowing either delay (the chapter's ``f_e^dd``).
"""

from __future__ import annotations

from collections.abc import Sequence

from slidingmode.blocks._delay import Delay
from slidingmode.blocks._static import Mux
from slidingmode.subsystem import Subsystem

__all__ = ["Channel", "channel", "TELEOP_FORWARD", "TELEOP_BACKWARD", "TELEOP_ECHO"]

TELEOP_FORWARD = ("x_m", "v_m", "a_m", "f_h")
"""Master → slave messages of the chapter's scheme: position, observed velocity and acceleration, operator force."""
TELEOP_BACKWARD = ("f_e",)
"""Slave → master messages: the measured environment force."""
TELEOP_ECHO = ("f_e",)
"""Backward messages the master echoes to the slave (``f_e^dd = f_e(t − T1 − T2)``)."""

_MEMBERS = ("m2s", "s2m", "m2s_tx", "s2m_tx")


class Channel(Subsystem):
    """Delay lines carrying named signals; build it with :func:`channel`.

    Inner blocks: ``m2s`` (the master → slave :class:`~slidingmode.blocks.Delay`, width = forward +
    echoed signals), ``s2m`` (slave → master), and the :class:`~slidingmode.blocks.Mux` ``m2s_tx``,
    ``s2m_tx`` that pack a direction's signals into one message when it has several.

    Attributes
    ----------
    forward, backward, echo : tuple of str
        Signal names of each direction and the backward names echoed forward.
    T1, T2 : float
        Delays master → slave and slave → master [s] as built (parameters ``"<name>.m2s.delay"``,
        ``"<name>.s2m.delay"`` of a diagram: a sweep over them is one batch).
    max_delay : float
        The longest delay either line holds [s] (structural: it sizes the buffers).
    """

    def __init__(self, name: str, *, forward: tuple[str, ...], backward: tuple[str, ...], echo: tuple[str, ...],
                 T1: float, T2: float, sample_period: float, max_delay: float, allow_zero: bool) -> None:
        self.forward, self.backward, self.echo = forward, backward, echo
        self.T1, self.T2, self.max_delay = float(T1), float(T2), float(max_delay)
        members, connect, inputs, outputs = [], {}, {}, {}
        for line, delay, sent in (("m2s", T1, forward + echo), ("s2m", T2, backward)):
            members.append(Delay(line, delay=delay, max_delay=max_delay, allow_zero=allow_zero,
                                 sample_period=sample_period, width=len(sent)))
            if len(sent) > 1:
                members.append(Mux(f"{line}_tx", widths=(1,) * len(sent)))
                connect[f"{line}.u"] = f"{line}_tx.y"
                ends = [f"{line}_tx.u{i}" for i in range(len(sent))]
            else:
                ends = [f"{line}.u"]
            for i, sig in enumerate(sent):
                outputs[f"{sig}_dd" if i >= len(forward) and line == "m2s" else f"{sig}_d"] = f"{line}.y[{i}]"
            for i, sig in enumerate(forward if line == "m2s" else backward):
                inputs[sig] = ends[i]
            for k, sig in enumerate(echo if line == "m2s" else ()):
                connect[ends[len(forward) + k]] = f"s2m.y[{backward.index(sig)}]"  # the master re-sends it
        super().__init__(name, members, connect, inputs=inputs, outputs=outputs)

    def __repr__(self) -> str:
        return (f"Channel({self.name!r}, forward={list(self.forward)}, backward={list(self.backward)}, "
                f"echo={list(self.echo)}, T1={self.T1:g} s, T2={self.T2:g} s, max_delay={self.max_delay:g} s)")


def _names(what: str, names: Sequence[str], name: str) -> tuple[str, ...]:
    if isinstance(names, str):
        raise TypeError(f"channel '{name}': {what} must be a sequence of signal names, not a single string")
    out = tuple(names)
    for s in out:
        if not isinstance(s, str) or not s.isidentifier() or s in _MEMBERS:
            raise ValueError(f"channel '{name}': {what} signal {s!r} must be an identifier other than "
                             f"{list(_MEMBERS)}")
    if len(set(out)) != len(out):
        raise ValueError(f"channel '{name}': {what} names a signal twice: {list(out)}")
    return out


def channel(name: str = "channel", *, T1: float, T2: float | None = None, sample_period: float,
            max_delay: float | None = None, allow_zero: bool = False, forward: Sequence[str] = TELEOP_FORWARD,
            backward: Sequence[str] = TELEOP_BACKWARD, echo: Sequence[str] = TELEOP_ECHO) -> Channel:
    """The bilateral channel of eq. (18.27): named signals, constant delays ``T1`` (m → s) and ``T2`` (s → m).

    Parameters
    ----------
    name : str
        Subsystem name (the prefix of its blocks' paths, ``"<name>.m2s"``).
    T1, T2 : float
        Delays master → slave and slave → master [s], each a whole number of sample periods
        (>= 1 unless ``allow_zero``); ``T2`` defaults to ``T1``. A signal is 0 until its first
        sample arrives. They are parameters: ``"<name>.m2s.delay"`` and ``"<name>.s2m.delay"``.
    sample_period : float
        Sample period of both lines [s] (messages are pushed at every sample, docs: models/conventions#sampled-data).
    max_delay : float, optional
        The longest delay of any run [s], structural (it sizes both buffers; default: the larger of
        ``T1`` and ``T2``). A sweep over delays up to ``max_delay`` is one batch with one compiled loop.
    allow_zero : bool
        Allow delays of 0 (the lines then pass the current sample through, which makes them
        feedthrough blocks, see :class:`~slidingmode.blocks.Delay`); the teleoperator's loops are
        still broken by the plants.
    forward, backward : sequence of str
        Signal names sent by the master and by the slave. Input port ``f`` arrives as output
        port ``f_d``, delayed by its direction's delay.
    echo : sequence of str
        Backward signals the master sends back as it receives them: output ``f_dd`` at the
        slave end, ``f(t − T2 − T1)``.

    Returns
    -------
    Channel
        A :class:`~slidingmode.subsystem.Subsystem`: wire ``"<name>.x_m"`` at the master,
        read ``"<name>.x_m_d"`` at the slave, and so on.

    Raises
    ------
    ValueError
        A delay that is not a whole number of sample periods or exceeds ``max_delay`` (the Delay
        block's messages), a repeated or reserved signal name, an echo that is not a backward signal.

    Examples
    --------
    >>> ch = channel(T1=0.5, sample_period=1e-4, max_delay=1.5)
    >>> list(ch.inputs), list(ch.outputs)
    (['x_m', 'v_m', 'a_m', 'f_h', 'f_e'], ['x_m_d', 'v_m_d', 'a_m_d', 'f_h_d', 'f_e_dd', 'f_e_d'])
    >>> ch.T1, ch.T2, ch.max_delay, ch.block("m2s").max_samples
    (0.5, 0.5, 1.5, 15000)
    """
    fwd, bwd, ech = _names("forward", forward, name), _names("backward", backward, name), _names("echo", echo, name)
    if not fwd and not ech or not bwd:
        raise ValueError(f"channel '{name}': each direction must carry at least one signal "
                         f"(forward={list(fwd)}, echo={list(ech)}, backward={list(bwd)})")
    for s in ech:
        if s not in bwd:
            raise ValueError(f"channel '{name}': echo signal {s!r} is not a backward signal {list(bwd)}")
    ports = [*fwd, *bwd, *(f"{s}_d" for s in fwd + bwd), *(f"{s}_dd" for s in ech)]
    clash = sorted({s for s in ports if ports.count(s) > 1})
    if clash:
        raise ValueError(f"channel '{name}': port names {clash} would stand for two signals "
                         f"(forward={list(fwd)}, backward={list(bwd)}, echo={list(ech)})")
    T2 = T1 if T2 is None else T2
    return Channel(name, forward=fwd, backward=bwd, echo=ech, T1=T1, T2=T2, sample_period=sample_period,
                   max_delay=max(T1, T2) if max_delay is None else max_delay, allow_zero=allow_zero)
