"""Subsystems: blocks wired inside a named box with input and output ports.

A :class:`Subsystem` is taken by a :class:`~slidingmode.diagram.Diagram`, or
by another subsystem, like a block: its ports are wired as ``"name.port"``.
The diagram flattens it: every inner block becomes a block of the diagram
named by its dotted path (``"g2.exc.diff"``), so its parameters, signals,
states and initial state are addressed as ``"g2.exc.diff.L"``,
``"g2.exc.ctrl.u"``, ``"g2.exc.diff.x.z0"`` (see :mod:`slidingmode._paths`).
A subsystem output port is another name of the inner source it selects
(``"g2.exc.u"`` is ``"g2.exc.ctrl.u"``); connecting a subsystem input port
connects every inner input it feeds.

Every input of every leaf block is wired exactly once, at any level: inside
its subsystem, through an input port, or from a parent by its path (an inner
input or a nested port left open, ``"g2.exc.sigma"``); wiring one twice is an
error naming both wires, and the diagram reports an input left open by the
outermost port that feeds it. Inner outputs may be read from anywhere (to
record or probe them).

Examples
--------
Decentralized control of three plants, one differentiator + controller pair each
(the chapter's eqs. 18.19-18.20 per machine):

>>> from slidingmode.blocks import output_feedback
>>> from slidingmode.diagram import Diagram
>>> from slidingmode.plants import IntegratorChain
>>> items, wires = [], {}
>>> for i in range(3):
...     items += [IntegratorChain(f"m{i}", 2), output_feedback(f"exc{i}", 2, alpha=4.0, L=10.0, sample_period=1e-3)]
...     wires |= {f"exc{i}.sigma": f"m{i}.y[0]", f"m{i}.u": f"exc{i}.u"}
>>> d = Diagram(items, connect=wires)
>>> d.params["exc2.diff.L"], sorted(d.blocks)[:3]
(10.0, ['exc0.ctrl', 'exc0.diff', 'exc1.ctrl'])
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterable, Mapping, Sequence

from slidingmode._paths import SignalRef, split_path, split_selection
from slidingmode.blocks._base import Block

__all__ = ["Subsystem", "Network"]

Target = tuple[str, str]  # (block path, input port)


@dataclasses.dataclass(frozen=True)
class _Ports:
    """A subsystem's ports, resolved to its leaf blocks (paths relative to the network that holds them)."""

    inputs: dict[str, tuple[Target, ...]]
    widths: dict[str, int]
    outputs: dict[str, SignalRef]

    def under(self, prefix: str) -> _Ports:
        return _Ports({p: tuple((f"{prefix}.{b}", q) for b, q in ts) for p, ts in self.inputs.items()},
                      dict(self.widths), {p: r.under(prefix) for p, r in self.outputs.items()})


class _Either:
    """``in`` over two mappings (block paths and subsystem paths) for :func:`split_path`."""

    def __init__(self, a: Mapping, b: Mapping) -> None:
        self.a, self.b = a, b

    def __contains__(self, key: object) -> bool:
        return key in self.a or key in self.b


def member_list(items: Iterable[Block | Subsystem], where: str) -> tuple:
    """``items`` as a tuple, refusing a single block or subsystem given where a list is expected."""
    if isinstance(items, (Block, Subsystem, str)) or not isinstance(items, Iterable):
        one = f"a single {type(items).__name__} {getattr(items, 'name', items)!r}"
        raise TypeError(f"{where}: blocks must be a list of blocks and subsystems, got {one}; "
                        f"pass a list: [{getattr(items, 'name', 'block')}, ...]")
    return tuple(items)


class Network:
    """Blocks and subsystems flattened to leaf paths, with their wiring resolved.

    The common core of :class:`Subsystem` and :class:`~slidingmode.diagram.Diagram`
    (not a user-facing class). Paths are relative to the network.

    Attributes
    ----------
    members : dict
        The direct members by name (blocks and subsystems).
    blocks : dict of str to Block
        Every leaf block by path (the objects as given; a diagram copies them).
    groups : dict of str to (Subsystem, _Ports)
        Every subsystem, nested ones included, by path.
    connections : dict of (str, str) to SignalRef
        ``(block path, input port) -> source``.
    """

    def __init__(self, items: Iterable[Block | Subsystem], connect: Mapping[str, str], *, where: str) -> None:
        items = member_list(items, where)
        self.where = where
        self.members: dict[str, Block | Subsystem] = {}
        self.blocks: dict[str, Block] = {}
        self.groups: dict[str, tuple[Subsystem, _Ports]] = {}
        self.connections: dict[Target, SignalRef] = {}
        self._by: dict[Target, str] = {}  # the wire (as written) that connected each input, for messages
        for item in items:
            if isinstance(item, Block):
                self._member(item.name, item, [f"{item.name}.{p}" for p in item.outputs])
                self.blocks[item.name] = item
            elif isinstance(item, Subsystem):
                self._member(item.name, item, [f"{item.name}.{p}" for p in item.outputs])
                self._absorb(item)
            else:
                raise TypeError(f"{where}: {item!r} is not a Block or a Subsystem")
        self._owners = _Either(self.blocks, self.groups)
        if not isinstance(connect, Mapping):
            raise TypeError(f"{where}: connect must be a mapping {{'block.input': 'block.output'}}, "
                            f"got {type(connect).__name__}")
        for dest, src in connect.items():
            targets, width = self.targets(dest, what="input")
            s = self.source(src, what=f"source of {dest!r}")
            if s.width != width:
                raise ValueError(f"{where}: width mismatch: input {dest!r} has width {width}, "
                                 f"source {src!r} has width {s.width}")
            for t in targets:
                self._wire(t, s, dest)

    # -- building ------------------------------------------------------------------
    def _member(self, name: str, item: Block | Subsystem, outputs: list[str]) -> None:
        if name in self.members:
            raise ValueError(f"{self.where}: duplicate block name {name!r}: its outputs {outputs} "
                             "would be produced twice")
        self.members[name] = item

    def _absorb(self, sub: Subsystem) -> None:
        p, net = sub.name, sub._net
        self.blocks.update({f"{p}.{rel}": b for rel, b in net.blocks.items()})
        self.groups[p] = (sub, sub._ports.under(p))
        self.groups.update({f"{p}.{g}": (s, ports.under(p)) for g, (s, ports) in net.groups.items()})
        for (d, port), ref in net.connections.items():
            self.connections[(f"{p}.{d}", port)] = ref.under(p)
            self._by[(f"{p}.{d}", port)] = f"{p}.{net._by[(d, port)]}"

    def _wire(self, t: Target, s: SignalRef, dest: str) -> None:
        if t in self.connections:
            raise ValueError(f"{self.where}: input '{t[0]}.{t[1]}' is connected twice: by "
                             f"{self._by[t]!r} and by {dest!r}")
        self.connections[t] = s
        self._by[t] = dest

    # -- resolving names -----------------------------------------------------------
    def owner(self, name: str, text: str, what: str) -> tuple[str, str]:
        """``name`` -> (block or subsystem path, rest) by the longest known prefix; else a ValueError."""
        hit = split_path(name, self._owners)
        if hit is None or not hit[1] or "." in hit[1]:  # a port is one identifier after its owner's path
            cand = name if hit is not None and not hit[1] else name.rsplit(".", 1)[0]
            raise ValueError(f"{self.where}: {what} {text!r} names unknown block {cand!r}; " + self.holding(cand))
        return hit

    def holding(self, path: str) -> str:
        """What the nearest enclosing subsystem of ``path`` holds (for messages)."""
        hit = split_path(path, self.groups)
        g = hit[0] if hit and hit[1] else None
        if g is None:
            return f"blocks are {sorted(self.members)}"
        return f"subsystem {g!r} holds {sorted(self.groups[g][0]._net.members)}"

    def _ref(self, text: str, what: str) -> tuple[str, str, int, tuple[int | None, int | None] | None]:
        if not isinstance(text, str):
            raise TypeError(f"{self.where}: {what} must be a string 'block.port', got {text!r}")
        parsed = split_selection(text)
        if parsed is None:
            raise ValueError(f"{self.where}: {what} {text!r} is not of the form 'block.port', "
                             "'block.port[i]' or 'block.port[a:b]'")
        name, idx, sl = parsed
        owner, port = self.owner(name, text, what)
        return owner, port, idx, sl

    def source(self, text: str, *, what: str = "source") -> SignalRef:
        """Resolve an output, a subsystem output port, either with a selection, to a leaf block's output."""
        owner, port, idx, sl = self._ref(text, what)
        if owner in self.blocks:
            outs = self.blocks[owner].outputs
            if port not in outs:
                raise ValueError(f"{self.where}: {what} {text!r}: block {owner!r} has no output {port!r}; "
                                 f"its outputs are {list(outs)}")
            ref = SignalRef(owner, port, 0, outs[port])
        else:
            outs = self.groups[owner][1].outputs
            if port not in outs:
                raise ValueError(f"{self.where}: {what} {text!r}: subsystem {owner!r} has no output port "
                                 f"{port!r}; its output ports are {list(outs)}")
            ref = outs[port]
        w = ref.width
        if idx is not None:
            if not -w <= idx < w:
                raise ValueError(f"{self.where}: {what} {text!r}: index {idx} out of range for width {w}")
            return ref.select(idx % w, idx % w + 1)
        if sl is not None:
            start, stop = sl[0] or 0, w if sl[1] is None else sl[1]
            if not 0 <= start < stop <= w:
                raise ValueError(f"{self.where}: {what} {text!r}: slice {start}:{stop} out of range for width {w}")
            return ref.select(start, stop)
        return ref

    def targets(self, text: str, *, what: str = "input") -> tuple[tuple[Target, ...], int]:
        """Resolve an input or a subsystem input port to the leaf inputs it feeds, and its width."""
        owner, port, idx, sl = self._ref(text, what)
        if idx is not None or sl is not None:
            raise ValueError(f"{self.where}: {what} {text!r} must name a whole port (no selection)")
        if owner in self.blocks:
            ins = self.blocks[owner].inputs
            if port not in ins:
                raise ValueError(f"{self.where}: {what} {text!r}: block {owner!r} has no input {port!r}; "
                                 f"its inputs are {list(ins)}")
            return ((owner, port),), ins[port]
        ports = self.groups[owner][1]
        if port not in ports.inputs:
            raise ValueError(f"{self.where}: {what} {text!r}: subsystem {owner!r} has no input port {port!r}; "
                             f"its input ports are {list(ports.inputs)}")
        return ports.inputs[port], ports.widths[port]

    def feeding(self, t: Target) -> str | None:
        """The outermost subsystem input port that feeds leaf input ``t`` (for messages), or None."""
        for g in sorted(self.groups, key=lambda g: g.count(".")):
            for port, ts in self.groups[g][1].inputs.items():
                if t in ts:
                    return f"{g}.{port}"
        return None

    def unfed(self) -> list[Target]:
        """Leaf inputs not connected, in member order."""
        return [(p, port) for p, b in self.blocks.items() for port in b.inputs if (p, port) not in self.connections]


class Subsystem:
    """Blocks wired inside a named box, with input and output ports.

    Parameters
    ----------
    name : str
        An identifier; the prefix of every inner path (``"<name>.<block>"``).
    blocks : iterable of Block or Subsystem
        Members with distinct names (nested subsystems allowed).
    connect : mapping
        Inner wires ``{"dest.input": "src.output[sel]"}`` as in a
        :class:`~slidingmode.diagram.Diagram`; a dest or source may be a
        nested subsystem's port (``"exc.sigma"``, ``"exc.u"``).
    inputs : mapping, optional
        ``{port: inner input}`` or ``{port: [inner inputs]}`` (fan-out: the
        port feeds all of them, which must share one width, the port's).
    outputs : mapping, optional
        ``{port: inner source}``, a source with an optional selection
        (``"ctrl.u"``, ``"diff.z[0]"``); its width is the port's.

    Attributes
    ----------
    inputs, outputs : dict of str to int
        Port widths, as on a block.
    input_map, output_map : dict
        The ports as given (fan-out lists normalized to lists).

    Raises
    ------
    ValueError
        Unknown members or ports, width mismatches, an inner input fed twice,
        a port named like a member. An inner input left open is not an error
        here: the parent may wire it by its path; the diagram checks that
        every input is wired.

    Examples
    --------
    >>> from slidingmode.blocks import Gain, GainParams, Integrator
    >>> lag = Subsystem("lag", [Gain("k", GainParams(k=-2.0)), Integrator("x")],
    ...                 connect={"x.u": "k.y"}, inputs={"e": "k.u"}, outputs={"y": "x.y"})
    >>> lag.inputs, lag.outputs, lag.paths
    ({'e': 1}, {'y': 1}, ['k', 'x'])
    """

    def __init__(self, name: str, blocks: Iterable[Block | Subsystem], connect: Mapping[str, str], *,
                 inputs: Mapping[str, str | Sequence[str]] | None = None,
                 outputs: Mapping[str, str] | None = None) -> None:
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"Subsystem: name={name!r} must be an identifier "
                             "(letters, digits, underscore; not starting with a digit)")
        self.name = name
        where = f"Subsystem '{name}'"
        self.blocks = member_list(blocks, where)
        self.connect = dict(connect)
        net = Network(self.blocks, self.connect, where=where)
        in_map: dict[str, tuple[Target, ...]] = {}
        widths: dict[str, int] = {}
        claimed: dict[Target, str] = {}
        self.input_map: dict[str, list[str]] = {}
        for port, dests in dict(inputs or {}).items():
            self._check_port(port, net, where)
            dests = [dests] if isinstance(dests, str) else list(dests)
            if not dests:
                raise ValueError(f"{where}: input port {port!r} feeds nothing; give one inner input or a list")
            feeds: list[Target] = []
            for d in dests:
                ts, w = net.targets(d, what=f"input port {port!r} feeds")
                if port in widths and w != widths[port]:
                    raise ValueError(f"{where}: input port {port!r} feeds inputs of different widths: "
                                     f"{dests[0]!r} has {widths[port]}, {d!r} has {w}")
                widths[port] = w
                for t in ts:
                    if t in net.connections or t in claimed:
                        by = net._by.get(t) or f"input port {claimed[t]!r}"
                        raise ValueError(f"{where}: input '{t[0]}.{t[1]}' is fed twice: by {by!r} and by "
                                         f"input port {port!r}")
                    claimed[t] = port
                feeds += ts
            in_map[port] = tuple(feeds)
            self.input_map[port] = dests
        out_map: dict[str, SignalRef] = {}
        self.output_map: dict[str, str] = {}
        for port, src in dict(outputs or {}).items():
            self._check_port(port, net, where)
            out_map[port] = net.source(src, what=f"output port {port!r}")
            self.output_map[port] = src
        self._net = net
        self._ports = _Ports(in_map, widths, out_map)
        self.inputs: dict[str, int] = dict(widths)
        self.outputs: dict[str, int] = {p: r.width for p, r in out_map.items()}

    @staticmethod
    def _check_port(port: str, net: Network, where: str) -> None:
        if not isinstance(port, str) or not port.isidentifier():
            raise ValueError(f"{where}: port name {port!r} must be an identifier")
        if port in net.members:
            raise ValueError(f"{where}: port name {port!r} is also the name of a member; "
                             f"'{port}' must name one thing")

    @property
    def paths(self) -> list[str]:
        """Paths of every leaf block, relative to this subsystem (``"exc.diff"`` for a nested one)."""
        return list(self._net.blocks)

    def block(self, path: str) -> Block:
        """The inner block at relative ``path`` (the object as given, with its own short name)."""
        try:
            return self._net.blocks[path]
        except KeyError:
            raise KeyError(f"Subsystem '{self.name}': no block {path!r}; blocks are {self.paths}") from None

    def renamed(self, name: str) -> Subsystem:
        """The same subsystem under another name (a diagram builds independent blocks for each use)."""
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"Subsystem.renamed: name={name!r} must be an identifier")
        new = copy.copy(self)
        new.name = name
        return new

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.name!r}, {list(self._net.members)}, inputs={self.inputs}, "
                f"outputs={self.outputs})")


def flattened(block: Block, path: str) -> Block:
    """``block`` named by its path in a diagram: a shallow copy with ``name = path`` (the original is untouched)."""
    if block.name == path:
        return block
    new = copy.copy(block)
    new.name = path
    return new
