"""Diagrams: blocks wired by named signals, parameter events, addressable parameters.

A :class:`Diagram` checks its wiring on construction: unknown blocks or ports,
width mismatches, unconnected inputs, duplicate names and algebraic loops
(cycles through blocks whose output depends on their input at the same
instant) raise ``ValueError`` naming the signals involved.

Signals are named ``"block.port"``; a source may select components with
``"block.port[i]"`` or ``"block.port[a:b]"``. A diagram takes
:class:`~slidingmode.subsystem.Subsystem` objects beside blocks and flattens
them: an inner block is named by its dotted path (``"g2.exc.diff"``), and so
are its parameters (``"g2.exc.diff.L"``), signals (``"g2.exc.ctrl.u"``),
states (``"g2.exc.diff.x.z0"``) and subsystem ports (``"g2.exc.sigma"``).
Names are resolved at the longest known path (:mod:`slidingmode._paths`),
never at their first dot.

Examples
--------
>>> from slidingmode.blocks import Constant, ConstantParams, Gain, GainParams
>>> d = Diagram([Constant("c", ConstantParams(value=[2.0])), Gain("g", GainParams(k=3.0))],
...             connect={"g.u": "c.y"})
>>> d.params["g.k"]
3.0
>>> Diagram([Gain("g")], connect={})
Traceback (most recent call last):
...
ValueError: Diagram: input 'g.u' is not connected
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from slidingmode._paths import SignalRef, split_path
from slidingmode.blocks._base import Block
from slidingmode.params import check_value, fields_of
from slidingmode.subsystem import Network, Subsystem, flattened

__all__ = ["Diagram", "block_signals", "Event", "DiagramParams", "BatchView", "Setting", "SignalRef", "Subsystem"]


def block_signals(path: str, block: Block) -> tuple[dict[str, int], list[str]]:
    """The names a result holds for one block at ``path``: its outputs ``{"<path>.<port>": width}`` in port
    order and its states ``["<path>.x.<state>", ...]`` (the one naming rule of the diagram and the engine).

    Examples
    --------
    >>> from slidingmode.blocks import Integrator
    >>> block_signals("plant.x1", Integrator("x1"))
    ({'plant.x1.y': 1}, ['plant.x1.x.x0'])
    """
    return {f"{path}.{port}": w for port, w in block.outputs.items()}, [f"{path}.x.{st}" for st in block.states]


@dataclasses.dataclass(frozen=True)
class Event:
    """Switch block parameters at time ``at`` (a fault, its clearing, a gain change).

    Parameters
    ----------
    name : str
        Event name; its time is addressable as ``"<name>.at"`` in
        :meth:`DiagramParams.with_values` (e.g. a sweep over clearing times).
    at : float or array_like
        Event time in s (an integer multiple of the engine step); an array of
        length B gives one time per batch run.
    set : mapping
        ``{"block.field": value}``: the values the fields take from ``at`` on
        (``block`` by its path inside subsystems, ``"g2.exc.ctrl.alpha"``).
        A value may carry a leading batch axis.

    Notes
    -----
    At the step whose time equals ``at`` the new parameters apply before any
    block is evaluated, so algebraic quantities (currents) jump and states do
    not. Events at the same time apply in declaration order.
    """

    name: str
    at: Any
    set: Mapping[str, Any]

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not re.match(r"^[A-Za-z_]\w*$", self.name):
            raise ValueError(f"Event: name={self.name!r} must be an identifier")
        at = np.asarray(self.at, dtype=float)
        if at.ndim > 1 or not np.all(np.isfinite(at)) or np.any(at < 0):
            raise ValueError(f"Event '{self.name}': at={self.at!r} [s] must be a finite time >= 0 "
                             "(or a 1-D array of them, one per batch run)")
        if not self.set:
            raise ValueError(f"Event '{self.name}': set must name at least one 'block.field'")
        object.__setattr__(self, "set", dict(self.set))


@dataclasses.dataclass(frozen=True)
class Setting:
    """One value set over a block's own: ``key`` is ``"block.field"``, ``value`` maybe batched (leading run axis)."""

    key: str
    block: str
    field: str
    value: Any
    meta: Mapping[str, Any]

    @property
    def batched(self) -> bool:
        """The value has one entry per run (a leading axis over the field's own dimensions)."""
        return np.ndim(self.value) == self.meta["ndim"] + 1


@dataclasses.dataclass(frozen=True)
class BatchView:
    """What a batch of runs is made of (:meth:`DiagramParams.batch_view`), for the engine and other readers.

    Attributes
    ----------
    base : mapping
        Block path -> the block's parameter object (unbatched, no setting applied).
    settings : tuple of Setting
        Block fields set over the base (fixed or batched); event times are in ``event_times``.
    event_times : mapping
        Event name -> its time ``at`` [s] (a float or one per run).
    event_sets : mapping
        Event name -> the settings the event applies at its time.
    """

    base: Mapping[str, Any]
    settings: tuple[Setting, ...]
    event_times: Mapping[str, Any]
    event_sets: Mapping[str, tuple[Setting, ...]]


class DiagramParams:
    """Parameters of every block of a diagram, addressable by ``"block.field"``.

    ``block`` is the block's path (``"g2.exc.diff.L"`` for a block inside
    subsystems). Values may carry a leading batch axis of length B (one value
    per run); all batched values of one simulation must share B. Instances
    are immutable: :meth:`with_values` returns a new object.
    """

    def __init__(self, base: Mapping[str, Any], event_times: Mapping[str, Any],
                 overrides: Mapping[str, Any] | None = None,
                 event_sets: Mapping[str, Mapping[str, Any]] | None = None, *,
                 groups: Mapping[str, list[str]] | None = None, origin: object = None) -> None:
        self._base = dict(base)
        #: the diagram these parameters were made for (shared by with_values; simulate compares it)
        self._origin = object() if origin is None else origin
        self._event_times = dict(event_times)
        self._over: dict[str, Any] = dict(overrides or {})
        self._sets = {e: dict(v) for e, v in (event_sets or {}).items()}  # checked values, maybe batched
        self._groups = dict(groups or {})  # subsystem path -> its members' names (for messages)

    # -- access ----------------------------------------------------------------
    def split(self, key: str) -> tuple[str, str]:
        """The block path (or event name) and the field of parameter ``key``.

        Cut at the longest known block path, never at the first dot.

        Examples
        --------
        >>> from slidingmode.blocks import Gain
        >>> Diagram([Gain("g")], connect={"g.u": "g.y"}, check=False).params.split("g.k")
        ('g', 'k')
        """
        if not isinstance(key, str) or "." not in key:
            raise KeyError(f"parameter name {key!r} must be 'block.field'")
        hit = split_path(key, self._base) or split_path(key, self._event_times)
        if hit is not None and hit[1]:
            if hit[0] in self._event_times and hit[1] != "at":
                raise KeyError(f"event {hit[0]!r} has one parameter, 'at' (its time), not {hit[1]!r}; the values "
                               f"it sets are '{hit[0]}.set.<block>.<field>'")
            return hit
        owner = key.rsplit(".", 1)[0]
        if owner in self._groups:
            raise KeyError(f"parameter {key!r}: {owner!r} is a subsystem, not a block; its members are "
                           f"{self._groups[owner]} (address a parameter as '{owner}.<block>.<field>')")
        g = split_path(owner, self._groups)
        where = (f"subsystem {g[0]!r} holds {self._groups[g[0]]}" if g else
                 f"blocks are {sorted(self._base)}")
        raise KeyError(f"unknown block {owner!r} in parameter {key!r}; {where}")

    def field_meta(self, key: str) -> tuple[str, str, dict]:
        """``(block path or event, field, metadata)`` of parameter ``key`` (unit, ndim, bounds, ...).

        >>> from slidingmode.blocks import Gain
        >>> Diagram([Gain("g")], connect={"g.u": "g.y"}, check=False).params.field_meta("g.k")[2]["ndim"]
        0
        """
        return self._meta(key)

    def batch_view(self) -> BatchView:
        """The base parameter objects, the settings over them, the event times and the events' settings.

        >>> from slidingmode.blocks import Gain
        >>> v = Diagram([Gain("g")], connect={"g.u": "g.y"}, check=False).params.with_values({"g.k": [1.0, 2.0]})
        >>> [(s.key, s.batched) for s in v.batch_view().settings]
        [('g.k', True)]
        """
        def setting(key: str, value: Any) -> Setting:
            bname, fname, meta = self._meta(key)
            return Setting(key, bname, fname, value, MappingProxyType(meta))

        times = dict(self._event_times)
        settings = []
        for key, value in self._over.items():
            bname, fname, _ = self._meta(key)
            if bname in self._event_times and fname == "at":
                times[bname] = value
            else:
                settings.append(setting(key, value))
        sets = {e: tuple(setting(k, v) for k, v in values.items()) for e, values in self._sets.items()}
        return BatchView(MappingProxyType(dict(self._base)), tuple(settings), MappingProxyType(times),
                         MappingProxyType(sets))

    def _meta(self, key: str) -> tuple[str, str, dict]:
        bname, fname = self.split(key)
        if bname in self._event_times:
            return bname, fname, {"unit": "s", "ndim": 0, "finite": True, "bounds": {"ge": 0.0}}
        fmap = {f.name: f for f in fields_of(type(self._base[bname]))}
        if fname not in fmap:
            raise KeyError(f"block {bname!r} ({type(self._base[bname]).__name__}) has no parameter "
                           f"{fname!r}; its parameters are {sorted(fmap)}")
        return bname, fname, dict(fmap[fname].metadata)

    def __getitem__(self, key: str) -> Any:
        bname, fname, _ = self._meta(key)
        if key in self._over:
            return self._over[key]
        if fname == "at" and bname in self._event_times:
            return self._event_times[bname]
        return getattr(self._base[bname], fname)

    def block(self, name: str) -> Any:
        """The (unbatched) parameter object of block ``name``."""
        return self._base[name]

    def keys(self) -> list[str]:
        out = [f"{b}.{f.name}" for b, p in self._base.items() for f in fields_of(type(p))]
        return out + [f"{e}.at" for e in self._event_times]

    @property
    def batch_size(self) -> int | None:
        """Common leading-axis length of the batched values, or None."""
        sizes = {k: self._batch_len(k) for k in list(self._over) + [f"{e}.at" for e in self._event_times]}
        for e, values in self._sets.items():
            for key, v in values.items():
                batched = np.ndim(v) == self._meta(key)[2]["ndim"] + 1
                sizes[f"Event '{e}'.set[{key!r}]"] = len(v) if batched else None
        sizes = {k: n for k, n in sizes.items() if n is not None}
        if not sizes:
            return None
        if len(set(sizes.values())) > 1:
            raise ValueError("batched parameters have different lengths: " +
                             ", ".join(f"{k} has {n}" for k, n in sizes.items()))
        return next(iter(sizes.values()))

    def _batch_len(self, key: str) -> int | None:
        _, _, meta = self._meta(key)
        v = np.asarray(self[key])
        return len(v) if v.ndim == meta["ndim"] + 1 else None

    # -- derivation -------------------------------------------------------------
    def with_values(self, values: Mapping[str, Any]) -> DiagramParams:
        """New parameters with ``{"block.field": value}`` replaced (value may be batched).

        ``"event.at"`` moves an event; ``"event.set.block.field"`` replaces a value the event already
        sets (as :class:`SimResult` records it), e.g. one faulted network per batch run.

        Examples
        --------
        >>> from slidingmode.blocks import Gain
        >>> P = Diagram([Gain("g")], connect={"g.u": "g.y"}, check=False).params
        >>> P.with_values({"g.k": [1.0, 2.0, 3.0]}).batch_size
        3
        >>> d = Diagram([Gain("g")], connect={"g.u": "g.y"}, events=[Event("e", at=1.0, set={"g.k": 2.0})],
        ...             check=False)
        >>> d.params.with_values({"e.set.g.k": [3.0, 4.0]}).batch_size
        2
        """
        over = dict(self._over)
        sets = {e: dict(v) for e, v in self._sets.items()}
        for key, value in values.items():
            ev = self._event_set_key(key)
            if ev is not None:
                target = key[len(ev) + len(".set."):]
                bname, fname, meta = self._meta(target)
                owner = f"Event '{ev}': {type(self._base[bname]).__name__}"
                try:
                    batched = np.ndim(value) == meta["ndim"] + 1
                    sets[ev][target] = check_value(owner, fname, meta, value, batched=batched)
                except (ValueError, TypeError) as err:
                    raise type(err)(f"{err} (parameter {key!r})") from None
                continue
            bname, fname, meta = self._meta(key)
            batched = np.ndim(value) == meta["ndim"] + 1
            owner = type(self._base[bname]).__name__ if bname in self._base else f"Event {bname}"
            try:
                over[key] = check_value(owner, fname, meta, value, batched=batched)
                if not batched and bname in self._base:
                    # cross-field checks of the parameter class run on the unbatched value
                    dataclasses.replace(self._base[bname], **{fname: over[key]})
            except (ValueError, TypeError) as err:
                raise type(err)(f"{err} (parameter {key!r})") from None
        new = DiagramParams(self._base, self._event_times, over, sets, groups=self._groups, origin=self._origin)
        new.batch_size  # noqa: B018 - raises on inconsistent batch lengths
        return new

    def _event_set_key(self, key: str) -> str | None:
        """The event of an ``"event.set.block.field"`` key (None for other keys); raises for a value it
        does not set."""
        if not isinstance(key, str):
            return None
        for ev in self._event_times:
            if key.startswith(f"{ev}.set."):
                target = key[len(ev) + len(".set."):]
                if target not in self._sets.get(ev, {}):
                    raise KeyError(f"event {ev!r} sets {sorted(self._sets.get(ev, {}))}, not {target!r}: "
                                   f"with_values replaces what an event sets, it adds nothing (parameter {key!r})")
                return ev
        return None

    def run(self, i: int | None) -> tuple[dict[str, Any], dict[str, float], dict[str, dict[str, Any]]]:
        """Block parameter objects, event times and event values of batch run ``i`` (None: unbatched)."""
        per_block: dict[str, dict[str, Any]] = {}
        times = {}
        for e, t in self._event_times.items():
            times[e] = float(np.asarray(t).ravel()[i] if np.ndim(t) == 1 else t)
        for key, v in self._over.items():
            bname, fname, meta = self._meta(key)
            vi = v[i] if np.ndim(v) == meta["ndim"] + 1 else v
            if bname in self._event_times and fname == "at":
                times[bname] = float(vi)
            else:
                per_block.setdefault(bname, {})[fname] = vi
        blocks = {b: (dataclasses.replace(p, **per_block[b]) if b in per_block else p)
                  for b, p in self._base.items()}
        sets = {e: {k: (v[i] if np.ndim(v) == self._meta(k)[2]["ndim"] + 1 else v) for k, v in values.items()}
                for e, values in self._sets.items()}
        return blocks, times, sets

    def __repr__(self) -> str:
        return f"DiagramParams({len(self.keys())} parameters, batch_size={self.batch_size})"

    def check_fits(self, diagram: Diagram) -> None:
        """Raise unless these parameters have the blocks and events of ``diagram`` (made for it, or for a twin).

        Examples
        --------
        >>> from slidingmode.blocks import Gain
        >>> a = Diagram([Gain("g")], connect={"g.u": "g.y"}, check=False)
        >>> b = Diagram([Gain("h")], connect={"h.u": "h.y"}, check=False)
        >>> a.params.with_values({"g.k": 2.0}).check_fits(a)
        >>> try:
        ...     b.params.check_fits(a)
        ... except ValueError as err:
        ...     print(str(err).split(";")[0])
        params were made for another diagram: blocks ['h'] (this diagram has ['g'])
        """
        if self._origin is diagram.params._origin:
            return
        mine = {k: type(v) for k, v in self._base.items()}
        theirs = {k: type(b.params) for k, b in diagram.blocks.items()}
        events, their_events = sorted(self._event_times), sorted(diagram.params._event_times)
        if mine != theirs or events != their_events:
            differ = sorted(k for k in mine.keys() | theirs.keys() if mine.get(k) is not theirs.get(k))
            what = (f"blocks {sorted(mine)} (this diagram has {sorted(theirs)})" if mine.keys() != theirs.keys()
                    else f"parameter classes differ for {differ}" if differ
                    else f"events {events} (this diagram has {their_events})")
            raise ValueError(f"params were made for another diagram: {what}; use diagram.params or "
                             "diagram.params.with_values({...})")


class Diagram:
    """Blocks wired by named signals, with optional parameter events.

    Parameters
    ----------
    blocks : iterable of Block or Subsystem
        Blocks and subsystems with unique names; subsystems are flattened
        (inner blocks named by their dotted paths, see :attr:`blocks`).
    connect : mapping
        ``{"dest_block.input_port": "src_block.output_port[sel]"}``; every input
        of every block must be wired exactly once (here, or inside its
        subsystem). A dest may be a subsystem input port (``"exc.sigma"``: it
        feeds every inner input the port lists), a source a subsystem output
        port (``"exc.u"``) or any inner output (``"exc.diff.z[0]"``).
    events : iterable of Event
        Parameter switches at given times.
    check : bool
        Validate the wiring (default). ``False`` is only for building parameter
        sets of partial diagrams; such a diagram cannot be simulated.
    """

    def __init__(self, blocks: Iterable[Block | Subsystem], connect: Mapping[str, str], *,
                 events: Iterable[Event] = (), check: bool = True) -> None:
        net = Network(blocks, connect, where="Diagram")
        self._net = net
        #: every leaf block by path; blocks inside subsystems are copies named by their path
        self.blocks: dict[str, Block] = {p: flattened(b, p) for p, b in net.blocks.items()}
        #: every subsystem (nested ones included) by path
        self.subsystems: dict[str, Subsystem] = {g: sub for g, (sub, _) in net.groups.items()}
        #: subsystem output ports by path, each resolved to the leaf output it selects
        self.aliases: dict[str, SignalRef] = {f"{g}.{port}": ref for g, (_, ports) in net.groups.items()
                                              for port, ref in ports.outputs.items()}
        self.events: tuple[Event, ...] = tuple(events)
        self.connections: dict[tuple[str, str], SignalRef] = dict(net.connections)
        self.checked = check
        names = set()
        for ev in self.events:
            if not isinstance(ev, Event):
                raise TypeError(f"Diagram: events must be Event objects, got {ev!r}")
            if ev.name in net.members or ev.name in names:
                raise ValueError(f"Diagram: event name {ev.name!r} collides with a block or event name")
            names.add(ev.name)
        groups = {g: sorted(sub._net.members) for g, sub in self.subsystems.items()}
        params = DiagramParams({n: b.params for n, b in self.blocks.items()}, {e.name: e.at for e in self.events},
                               groups=groups)
        sets: dict[str, dict[str, Any]] = {}
        for ev in self.events:
            for key, value in ev.set.items():
                try:
                    bname, fname, meta = params._meta(key)
                except KeyError as err:
                    raise ValueError(f"Diagram: event {ev.name!r} sets {key!r}: {err.args[0]}") from None
                if bname in params._event_times:
                    raise ValueError(f"Diagram: event {ev.name!r} cannot set another event's time {key!r}")
                owner = f"Event '{ev.name}': {type(self.blocks[bname].params).__name__}"
                try:
                    sets.setdefault(ev.name, {})[key] = check_value(owner, fname, meta, value,
                                                                    batched=np.ndim(value) == meta["ndim"] + 1)
                except (ValueError, TypeError) as err:
                    raise type(err)(f"{err} (parameter {key!r})") from None
        self.params = DiagramParams(params._base, params._event_times, None, sets, groups=groups)
        self.params.batch_size  # noqa: B018 - raises on inconsistent batch lengths
        if check:
            self._check_connected()
            self.order = self._topological_order()

    def source(self, text: str) -> SignalRef:
        """The leaf output that ``text`` names: ``"block.port[sel]"`` or a subsystem port ``"g2.exc.u"``.

        Examples
        --------
        >>> from slidingmode.blocks import output_feedback
        >>> from slidingmode.plants import IntegratorChain
        >>> of = output_feedback("exc", 2, alpha=4.0, L=10.0, sample_period=1e-3)
        >>> d = Diagram([IntegratorChain("m", 2), of], connect={"exc.sigma": "m.y[0]", "m.u": "exc.u"})
        >>> str(d.source("exc.u")), str(d.source("exc.diff.z[1]"))
        ('exc.ctrl.u[0:1]', 'exc.diff.z[1:2]')
        """
        return self._net.source(text)

    def signal_names(self) -> list[str]:
        """Every name a result of this diagram can hold: ``"<path>.<output>"``, ``"<path>.x.<state>"`` and
        subsystem output ports (``"exc.u"``).

        >>> from slidingmode.blocks import Gain, Integrator
        >>> Diagram([Integrator("x"), Gain("k")], connect={"k.u": "x.y", "x.u": "k.y"}).signal_names()
        ['x.y', 'k.y', 'x.x.x0']
        """
        signals = [block_signals(path, block) for path, block in self.blocks.items()]
        return [n for outputs, _ in signals for n in outputs] + [n for _, states in signals for n in states] + list(
            self.aliases)

    def signal_units(self) -> dict[str, str]:
        """Units of the diagram's signals that the blocks declare (:attr:`Block.units <slidingmode.blocks.Block>`).

        Keys are the names results use: ``"<block path>.<output>"``,
        ``"<block path>.x.<state>"`` and subsystem output ports
        (``"g2.exc.u"``) that select a leaf output with a unit. Signals
        without a declared unit (a gain's output, whose unit depends on what
        is wired) are absent.

        Examples
        --------
        >>> from slidingmode.blocks import Constant, ConstantParams
        >>> from slidingmode.plants import SMIB3
        >>> gen = Subsystem("g1", [SMIB3("m")], connect={}, inputs={"Efd": "m.Efd"}, outputs={"angle": "m.delta"})
        >>> d = Diagram([gen, Constant("efd", ConstantParams(value=[2.0]))], connect={"g1.Efd": "efd.y"})
        >>> units = d.signal_units()
        >>> units["g1.m.delta"], units["g1.m.x.omega"], units["g1.angle"], "efd.y" in units
        ('rad', 'rad/s', 'rad', False)
        """
        out: dict[str, str] = {}
        for path, block in self.blocks.items():
            for key, unit in block.units.items():
                if key in block.outputs or key.startswith("x."):
                    out[f"{path}.{key}"] = unit
        for alias, ref in self.aliases.items():
            unit = out.get(f"{ref.block}.{ref.port}")
            if unit is not None:
                out[alias] = unit
        return out

    def signal_dims(self) -> dict[str, str]:
        """Named component axes of the diagram's outputs (:attr:`Block.dims <slidingmode.blocks.Block>`), by the
        names results use (subsystem output ports included when they select a whole port).

        >>> from slidingmode.plants import Classical
        >>> Diagram([Classical("g")], connect={}).signal_dims()["g.delta"]
        'machine'
        """
        out = {f"{path}.{port}": dim for path, block in self.blocks.items() for port, dim in block.dims.items()}
        for alias, ref in self.aliases.items():
            full = f"{ref.block}.{ref.port}"
            if full in out and ref.start == 0 and ref.stop == self.blocks[ref.block].outputs[ref.port]:
                out[alias] = out[full]
        return out

    def _check_connected(self) -> None:
        for t in self._net.unfed():
            via = self._net.feeding(t)
            if via is not None:
                raise ValueError(f"Diagram: input {via!r} is not connected (it feeds '{t[0]}.{t[1]}')")
            raise ValueError(f"Diagram: input '{t[0]}.{t[1]}' is not connected")

    def _topological_order(self) -> list[str]:
        """Evaluation order; a cycle through feedthrough blocks is an algebraic loop."""
        deps: dict[str, list[tuple[str, str]]] = {n: [] for n in self.blocks}
        for (dblock, dport), src in self.connections.items():
            if self.blocks[dblock].feedthrough:
                deps[dblock].append((src.block, f"{dblock}.{dport} <- {src.block}.{src.port}"))
        order: list[str] = []
        state: dict[str, int] = {}
        stack_path: list[tuple[str, str]] = []

        def visit(n: str) -> None:
            if state.get(n) == 2:
                return
            if state.get(n) == 1:
                i = next(i for i, (b, _) in enumerate(stack_path) if b == n)
                loop = [lab for _, lab in stack_path[i + 1:]]
                raise ValueError("Diagram: algebraic loop through feedthrough blocks: " + ", ".join(loop) +
                                 " (break it with a Delay or a discrete block without feedthrough)")
            state[n] = 1
            for src, lab in deps[n]:
                stack_path.append((src, lab))
                visit(src)
                stack_path.pop()
            state[n] = 2
            order.append(n)

        for n in self.blocks:
            stack_path = [(n, "")]
            visit(n)
        return order

    def __repr__(self) -> str:
        return f"Diagram({list(self.blocks)}, {len(self.connections)} connections, {len(self.events)} events)"
