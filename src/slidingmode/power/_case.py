"""Network data: a MATPOWER-format case plus a machine table (docs: models/multimachine#wscc9).

The network is held in the field's lingua franca, the MATPOWER case format
(version 2: ``bus``, ``branch`` and ``gen`` arrays with MATPOWER's columns, as
PYPOWER and pandapower read them, powers in MW/Mvar, impedances in per unit on
``baseMVA``). The dynamic data MATPOWER does not carry sit in a
:class:`MachineTable`, one row per in-service generator in ``gen`` order, on
the system base.

Built-in cases, shipped with the package as ``slidingmode/data/<name>.json``
(MATPOWER arrays plus a ``machines`` table and the ``sources`` of every item):

- ``"wscc9"``: Anderson & Fouad's WSCC 3-machine 9-bus system in their
  numbering (docs: models/multimachine#wscc9);
- ``"ieee39"``: the IEEE 39-bus (New England) 10-machine system **as the
  open-source simulator ANDES 2.0.0 bundles it** (``ieee39_full.xlsx``), kept
  as it is: 12 off-nominal transformer taps, shunts of 100 and 200 Mvar at
  buses 4 and 5, 10 machines at buses 30..39 (bus 39 the slack). Its loads,
  shunts, the 6-31 transformer and the 25-26 charging differ from MATPOWER's
  ``case39``, and its machine data are ANDES's (on the machine ratings,
  converted to 100 MVA); the file's ``sources`` list every difference.

and any case PYPOWER bundles (``"case14"``, ``"case39"``, ...), the latter with
typical machine data (:meth:`MachineTable.typical`).

The machine data follow one schema, :data:`MACHINE_FIELDS` (name, unit, doc,
bound): the case files, :class:`MachineTable` and the multi-machine plants'
parameters read the same list.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any, NamedTuple

import numpy as np

from slidingmode.params import check_order

__all__ = ["MachineTable", "PowerCase", "load_case", "case_from_ppc", "TYPICAL_MACHINE", "MACHINE_FIELDS",
           "MachineField", "SHIPPED_CASES", "case_from_json"]

# MATPOWER column indices (caseformat; the same as pypower.idx_bus / idx_brch / idx_gen)
BUS_I, BUS_TYPE, PD, QD, GS, BS, VM, VA, BASE_KV = 0, 1, 2, 3, 4, 5, 7, 8, 9
F_BUS, T_BUS, BR_R, BR_X, BR_B, TAP, SHIFT, BR_STATUS = 0, 1, 2, 3, 4, 8, 9, 10
GEN_BUS, PG, QG, VG, MBASE, GEN_STATUS, PMAX = 0, 1, 2, 5, 6, 7, 8
REF, PV, PQ, ISOLATED = 3, 2, 1, 4

class MachineField(NamedTuple):
    """One field of the machine schema: per machine, on the system base."""

    name: str
    unit: str
    doc: str
    lower: float
    strict: bool  # True: value > lower; False: value >= lower

    @property
    def bound(self) -> dict[str, float]:
        """The bound as :func:`slidingmode.params.param` takes it (``{"gt": 0.0}`` or ``{"ge": 0.0}``)."""
        return {"gt" if self.strict else "ge": self.lower}


#: The machine schema, read by the case files' ``machines`` tables, :class:`MachineTable` and the multi-machine
#: plants' parameter classes (``slidingmode.plants.MultiMachineParams``, ``ClassicalParams``): one list, one unit
#: and one doc per field. All on the system base (``PowerCase.base_MVA``).
MACHINE_FIELDS = (
    MachineField("H", "s", "inertia constant", 0.0, True),
    MachineField("D", "pu/(rad/s)", "damping on ω − ω_s", 0.0, False),
    MachineField("X_d", "pu", "d-axis synchronous reactance", 0.0, True),
    MachineField("X_dp", "pu", "d-axis transient reactance X'_d", 0.0, True),
    MachineField("X_q", "pu", "q-axis synchronous reactance", 0.0, True),
    MachineField("X_qp", "pu", "q-axis transient reactance X'_q", 0.0, True),
    MachineField("T_do", "s", "d-axis transient open-circuit time constant T'_do", 0.0, True),
    MachineField("T_qo", "s", "q-axis transient open-circuit time constant T'_qo (0: no q-axis transient)", 0.0,
                 False),
    MachineField("X_ls", "pu", "stator leakage reactance", 0.0, False),
)
_FIELD = {f.name: f for f in MACHINE_FIELDS}

#: Typical machine data on the machine's own base [lit: Kundur, *Power System Stability and Control*, 1994,
#: Table 4.2 (thermal units, round rotor) for the reactances and time constants; H = 5 s, D = 0]
TYPICAL_MACHINE = {"H": 5.0, "D": 0.0, "X_d": 1.8, "X_dp": 0.3, "X_q": 1.7, "X_qp": 0.55, "T_do": 8.0,
                   "T_qo": 0.4, "X_ls": 0.15}


@dataclasses.dataclass(frozen=True, eq=False)
class MachineTable:
    """Dynamic data of the generators, one entry per in-service generator, on the system base.

    One field per entry of :data:`MACHINE_FIELDS` (the Attributes below are written from it).

    Attributes
    ----------
{fields}    names : tuple of str
        Machine names, for reports.

    Examples
    --------
    >>> m = MachineTable.typical([247.5, 192.0], base_MVA=100.0)
    >>> m.n, m.H.round(3).tolist(), m.X_dp.round(4).tolist()
    (2, [12.375, 9.6], [0.1212, 0.1562])
    >>> MachineTable(H=[1.0], D=[0.0], X_d=[0.1], X_dp=[0.2], X_q=[0.1], X_qp=[0.1], T_do=[5.0], T_qo=[0.0],
    ...              X_ls=[0.0])
    Traceback (most recent call last):
    ...
    ValueError: MachineTable.X_dp[0]=0.2 [pu] must be < X_d[0]=0.1 [pu]
    """

    H: np.ndarray
    D: np.ndarray
    X_d: np.ndarray
    X_dp: np.ndarray
    X_q: np.ndarray
    X_qp: np.ndarray
    T_do: np.ndarray
    T_qo: np.ndarray
    X_ls: np.ndarray
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = None
        for name, unit, _, lo, strict in MACHINE_FIELDS:
            try:
                a = np.array(getattr(self, name), dtype=float).ravel()
            except (TypeError, ValueError):
                raise TypeError(f"MachineTable.{name}: expected numbers [{unit}], "
                                f"got {getattr(self, name)!r}") from None
            if n is None:
                n = a.size
                if n == 0:
                    raise ValueError("MachineTable: no machines (H is empty)")
            if a.size != n:
                raise ValueError(f"MachineTable.{name}: {a.size} entries; every field needs one per machine "
                                 f"({n} from H)")
            bad = ~np.isfinite(a) | ((a <= lo) if strict else (a < lo))
            if np.any(bad):
                k = int(np.flatnonzero(bad)[0])
                raise ValueError(f"MachineTable.{name}[{k}]={float(a[k])!r} [{unit}] must be {'>' if strict else '>='} "
                                 f"{lo:g} and finite")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        check_order("MachineTable", self, ("X_dp", "X_d"), "pu")
        names = tuple(str(s) for s in self.names) or tuple(f"G{i + 1}" for i in range(n))
        if len(names) != n:
            raise ValueError(f"MachineTable.names: {len(names)} names for {n} machines")
        object.__setattr__(self, "names", names)

    @property
    def n(self) -> int:
        """Number of machines."""
        return int(self.H.size)

    @classmethod
    def typical(cls, ratings_MVA: Sequence[float], *, base_MVA: float = 100.0,
                values: Mapping[str, float] | None = None) -> MachineTable:
        """Typical data (:data:`TYPICAL_MACHINE`, or ``values``) on each machine's rating, converted to the system base.

        H scales with S_n / S_base, reactances with S_base / S_n.
        """
        s = np.asarray(ratings_MVA, dtype=float)
        if s.ndim != 1 or not np.all(np.isfinite(s) & (s > 0)):
            raise ValueError(f"MachineTable.typical: ratings_MVA={ratings_MVA!r} [MVA] must be finite numbers > 0")
        v = {**TYPICAL_MACHINE, **dict(values or {})}
        unknown = sorted(set(v) - set(_FIELD))
        if unknown:
            raise KeyError(f"MachineTable.typical: unknown fields {unknown}; known: {list(_FIELD)}")
        k = s / float(base_MVA)
        out = {name: np.full(s.size, float(v[name])) for name in _FIELD}
        out["H"] = out["H"] * k
        for name in ("X_d", "X_dp", "X_q", "X_qp", "X_ls"):
            out[name] = out[name] / k
        return cls(**out)

    def to_dict(self) -> dict[str, Any]:
        """The table as plain lists (JSON-ready)."""
        return {**{name: getattr(self, name).tolist() for name in _FIELD}, "names": list(self.names)}


def _schema_doc(indent: str = "    ") -> str:
    """The Attributes entries of :data:`MACHINE_FIELDS` in numpydoc form."""
    rows = []
    for f in MACHINE_FIELDS:
        rel = ">" if f.strict else ">="
        rows.append(f"{indent}{f.name} : ndarray, shape (n,)\n{indent}    {f.doc} [{f.unit}], "
                    f"{rel} {f.lower:g}.")
    return "\n".join(rows) + "\n"


if [f.name for f in dataclasses.fields(MachineTable)] != [*_FIELD, "names"]:  # pragma: no cover - a schema edit
    raise TypeError("MachineTable's fields must be MACHINE_FIELDS, in order, then names")
if MachineTable.__doc__:  # None under python -OO
    MachineTable.__doc__ = MachineTable.__doc__.replace("{fields}", _schema_doc())


def _array(value: Any, name: str, min_cols: int) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim != 2 or a.shape[1] < min_cols or a.shape[0] == 0:
        raise ValueError(f"PowerCase.{name}: expected a MATPOWER {name} array with >= {min_cols} columns, "
                         f"got shape {a.shape}")
    if not np.all(np.isfinite(a[:, :min_cols])):
        raise ValueError(f"PowerCase.{name}: non-finite entries")
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class PowerCase:
    """A MATPOWER-format network with a machine table.

    Attributes
    ----------
    name : str
    base_MVA : float
        System base [MVA].
    f_Hz : float
        Nominal frequency [Hz]; ω_s = 2π f.
    bus, branch, gen : ndarray
        MATPOWER arrays (external bus numbers; powers in MW/Mvar, impedances in pu).
    machines : MachineTable
        One row per in-service generator (``gen[:, GEN_STATUS] > 0``), in ``gen`` order.
    source : str
        Where the data come from.
    """

    name: str
    base_MVA: float
    f_Hz: float
    bus: np.ndarray
    branch: np.ndarray
    gen: np.ndarray
    machines: MachineTable
    source: str = ""

    def __post_init__(self) -> None:
        for f, lo in (("base_MVA", 0.0), ("f_Hz", 0.0)):
            v = float(getattr(self, f))
            if not (math.isfinite(v) and v > lo):
                raise ValueError(f"PowerCase.{f}={v!r} must be > 0 and finite")
            object.__setattr__(self, f, v)
        object.__setattr__(self, "bus", _array(self.bus, "bus", 13))
        object.__setattr__(self, "branch", _array(self.branch, "branch", 11))
        object.__setattr__(self, "gen", _array(self.gen, "gen", 10))
        numbers = self.bus[:, BUS_I]
        if len(set(numbers.tolist())) != numbers.size:
            raise ValueError(f"PowerCase {self.name!r}: bus numbers are not unique")
        if np.any(self.bus[:, BUS_TYPE] == ISOLATED):
            raise ValueError(f"PowerCase {self.name!r}: isolated buses (type 4) are not supported; remove them")
        known = set(numbers.tolist())
        for arr, cols, what in ((self.branch, (F_BUS, T_BUS), "branch"), (self.gen, (GEN_BUS,), "gen")):
            for c in cols:
                bad = [b for b in arr[:, c].tolist() if b not in known]
                if bad:
                    raise ValueError(f"PowerCase {self.name!r}: {what} refers to unknown bus {bad[0]:g}")
        if not isinstance(self.machines, MachineTable):
            raise TypeError(f"PowerCase.machines must be a MachineTable, got {type(self.machines).__name__}")
        if self.machines.n != self.gen_rows.size:
            raise ValueError(f"PowerCase {self.name!r}: the machine table has {self.machines.n} rows, the case "
                             f"{self.gen_rows.size} in-service generators")
        slack = self.bus[self.bus[:, BUS_TYPE] == REF, BUS_I]
        if slack.size < 1:
            raise ValueError(f"PowerCase {self.name!r}: no reference (slack) bus, type 3")
        if slack.size > 1:  # the power flow would take the second as PV and rescale its dispatch silently
            raise ValueError(f"PowerCase {self.name!r}: {slack.size} reference (slack) buses, "
                             f"{', '.join(f'{b:g}' for b in slack)}; a connected network has one (type 3), "
                             "the others are PV buses (type 2)")

    # -- structure ---------------------------------------------------------------
    @property
    def omega_s(self) -> float:
        """Synchronous electrical speed 2π f [rad/s]."""
        return 2.0 * math.pi * self.f_Hz

    @property
    def n_bus(self) -> int:
        return int(self.bus.shape[0])

    @property
    def gen_rows(self) -> np.ndarray:
        """Rows of ``gen`` that are in service (one machine each, in order)."""
        return np.flatnonzero(self.gen[:, GEN_STATUS] > 0)

    @property
    def n_machines(self) -> int:
        return int(self.gen_rows.size)

    @property
    def bus_range(self) -> str:
        """The bus numbers in words, for messages: ``"1..9"`` when consecutive, else the list.

        >>> load_case("ieee39").bus_range
        '1..39'
        """
        nums = sorted(int(b) if float(b).is_integer() else float(b) for b in self.bus[:, BUS_I])
        if all(isinstance(b, int) for b in nums) and nums == list(range(nums[0], nums[0] + len(nums))):
            return f"{nums[0]}..{nums[-1]}"
        return ", ".join(f"{b:g}" for b in nums)

    def bus_position(self, number: float) -> int:
        """Row of bus ``number`` (external numbering) in :attr:`bus`.

        >>> load_case("wscc9").bus_position(7)
        6
        """
        hits = np.flatnonzero(self.bus[:, BUS_I] == float(number))
        if hits.size == 0:
            raise ValueError(f"PowerCase {self.name!r}: no bus {number!r}; buses are "
                             f"{self.bus[:, BUS_I].astype(int).tolist()}")
        return int(hits[0])

    def machine_buses(self) -> np.ndarray:
        """Row in :attr:`bus` of each machine's terminal bus."""
        return np.array([self.bus_position(b) for b in self.gen[self.gen_rows, GEN_BUS]], dtype=int)

    def branch_position(self, line: Any) -> int:
        """Row of an in-service branch in :attr:`branch`.

        ``line`` is a row index (int), a ``(from_bus, to_bus)`` pair in either
        direction, or a string ``"5-7"``; a pair that matches parallel
        branches names the first in-service one.

        >>> load_case("wscc9").branch_position("7-5"), load_case("wscc9").branch_position((5, 7))
        (5, 5)
        """
        if isinstance(line, (int, np.integer)) and not isinstance(line, bool):
            k = int(line)
            if not 0 <= k < self.branch.shape[0]:
                raise ValueError(f"PowerCase {self.name!r}: branch row {k} out of range 0..{self.branch.shape[0] - 1}")
            return k
        pair = _pair(line)
        f, t = self.branch[:, F_BUS], self.branch[:, T_BUS]
        on = self.branch[:, BR_STATUS] > 0
        hits = np.flatnonzero(on & (((f == pair[0]) & (t == pair[1])) | ((f == pair[1]) & (t == pair[0]))))
        if hits.size == 0:
            lines = [f"{a:g}-{b:g}" for a, b in self.branch[on][:, [F_BUS, T_BUS]]]
            raise ValueError(f"PowerCase {self.name!r}: no in-service branch {pair[0]:g}-{pair[1]:g}; "
                             f"branches are {lines}")
        return int(hits[0])

    def islands(self, trip: Any = ()) -> list[list[float]]:
        """Bus numbers of each connected part of the network with the branches ``trip`` out of service.

        ``trip`` holds branch rows or lines as :meth:`branch_position` takes them. One list means the
        network stays connected.

        >>> load_case("wscc9").islands(["5-7"])    # the ring survives one line
        [[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]]
        >>> load_case("wscc9").islands(["1-4"])    # generator 1's step-up transformer: bus 1 alone
        [[1.0], [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]]
        """
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        rows = {self.branch_position(t) for t in trip}
        keep = [k for k in np.flatnonzero(self.branch[:, BR_STATUS] > 0) if int(k) not in rows]
        ends = [(self.bus_position(self.branch[k, F_BUS]), self.bus_position(self.branch[k, T_BUS])) for k in keep]
        n = self.bus.shape[0]
        graph = coo_matrix((np.ones(len(ends)), ([a for a, _ in ends], [b for _, b in ends])), shape=(n, n))
        _, label = connected_components(graph, directed=False)
        parts = [sorted(float(v) for v in self.bus[label == c, BUS_I]) for c in np.unique(label)]
        return sorted(parts, key=lambda p: p[0])

    def ppc(self) -> dict[str, Any]:
        """The case as a PYPOWER/MATPOWER dict (fresh writable copies)."""
        return {"version": "2", "baseMVA": self.base_MVA, "bus": np.array(self.bus), "branch": np.array(self.branch),
                "gen": np.array(self.gen)}

    def with_machines(self, machines: MachineTable) -> PowerCase:
        """The same network with another machine table."""
        return dataclasses.replace(self, machines=machines)

    def __repr__(self) -> str:
        return (f"PowerCase({self.name!r}, {self.n_bus} buses, {self.branch.shape[0]} branches, "
                f"{self.n_machines} machines, {self.base_MVA:g} MVA, {self.f_Hz:g} Hz)")


def _pair(line: Any) -> tuple[float, float]:
    if isinstance(line, str):
        parts = line.replace(" ", "").split("-")
        try:
            a, b = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"line={line!r} must look like '5-7' (from and to bus numbers)") from None
        return a, b
    try:
        a, b = line
        return float(a), float(b)
    except (TypeError, ValueError):
        raise ValueError(f"line={line!r} must be a branch row (int), a (from_bus, to_bus) pair or '5-7'") from None


def case_from_ppc(ppc: Mapping[str, Any], *, name: str = "case", machines: MachineTable | None = None,
                  f_Hz: float = 60.0, source: str = "") -> PowerCase:
    """A :class:`PowerCase` from a MATPOWER/PYPOWER case dict.

    Without ``machines``, every in-service generator gets :meth:`MachineTable.typical`
    data on the rating ``max(MBASE, PMAX)`` MVA.
    """
    gen = np.asarray(ppc["gen"], dtype=float)
    base = float(ppc["baseMVA"])
    if machines is None:
        rows = gen[gen[:, GEN_STATUS] > 0]
        ratings = np.maximum(np.where(rows[:, MBASE] > 0, rows[:, MBASE], base), rows[:, PMAX])
        machines = MachineTable.typical(ratings, base_MVA=base)
        source = source or (f"{name}: network from PYPOWER; machines: typical data (Kundur Table 4.2) on "
                            "max(MBASE, PMAX)")
    return PowerCase(name, base, f_Hz, ppc["bus"], ppc["branch"], gen, machines, source)


#: The cases shipped as package data, ``slidingmode/data/<name>.json`` (module docstring)
SHIPPED_CASES = ("wscc9", "ieee39")

#: Keys of a case file's ``machines`` table that are not per-machine data
_TABLE_META = ("names", "base")


def case_from_json(text: str, *, origin: str = "case file") -> PowerCase:
    """A :class:`PowerCase` from the package's JSON case format (``slidingmode/data/*.json``).

    The format: ``name``, ``baseMVA``, ``f_Hz``, MATPOWER ``bus``/``branch``/``gen`` arrays, ``sources``
    (where each item comes from) and ``machines``, one list per :data:`MACHINE_FIELDS` entry, one value per
    in-service generator in ``gen`` order, on the system base (``"base"`` says so), plus ``names``. Further
    per-machine lists are allowed only when ``sources`` documents them (an entry of the same name starting
    with ``"extra field"``); they are not read. Any number of buses, branches (taps, phase shifts) and
    machines.
    """
    try:
        d = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{origin}: not valid JSON ({err})") from None
    missing = [k for k in ("name", "baseMVA", "f_Hz", "bus", "branch", "gen", "machines") if k not in d]
    if missing:
        raise ValueError(f"{origin}: missing keys {missing}")
    if str(d.get("version", "2")) != "2":
        raise ValueError(f"{origin}: version={d['version']!r}; only the MATPOWER case format version '2' is read")
    m, sources = d["machines"], d.get("sources", {})
    base = str(m.get("base", "system"))
    if not base.startswith("system"):
        raise ValueError(f"{origin}: machines.base={base!r}; the machine table must be on the system base "
                         f"({d['baseMVA']:g} MVA), 'system (...)'")
    absent = [f for f in _FIELD if f not in m]
    if absent:
        raise ValueError(f"{origin}: machines lacks the fields {absent} (MACHINE_FIELDS: {list(_FIELD)})")
    extra = [k for k in m if k not in _FIELD and k not in _TABLE_META]
    undocumented = [k for k in extra if not str(sources.get(k, "")).startswith("extra field")]
    if undocumented:
        raise ValueError(f"{origin}: unknown machine fields {undocumented}; known: {list(_FIELD)} (an extra "
                         "field needs a sources entry starting with 'extra field')")
    names = tuple(m["names"]) if "names" in m else ()
    machines = MachineTable(**{k: m[k] for k in _FIELD}, names=names)
    src = "; ".join(f"{k}: {v}" for k, v in sources.items())
    if d.get("description"):
        src = f"{d['description']} Sources: {src}" if src else d["description"]
    return PowerCase(d["name"], d["baseMVA"], d["f_Hz"], d["bus"], d["branch"], d["gen"], machines, src)


def _shipped(name: str) -> PowerCase:
    path = f"data/{name}.json"
    return case_from_json(resources.files("slidingmode").joinpath(path).read_text(), origin=f"slidingmode/{path}")


def load_case(name: str) -> PowerCase:
    """A built-in case: one shipped with the package (:data:`SHIPPED_CASES`) or a PYPOWER case name.

    Shipped: ``"wscc9"`` (Anderson & Fouad's WSCC 3-machine 9-bus system) and ``"ieee39"`` (the IEEE 39-bus
    New England 10-machine system as ANDES 2.0.0 bundles it, kept as it is: its loads, shunts and two branches
    differ from MATPOWER's ``case39``, and ``PowerCase.source`` lists the differences). From PYPOWER
    (``"case14"``, ``"case39"``, ...): the network with typical machine data (:meth:`MachineTable.typical`).

    Examples
    --------
    >>> load_case("wscc9")
    PowerCase('wscc9', 9 buses, 9 branches, 3 machines, 100 MVA, 60 Hz)
    >>> load_case("ieee39")
    PowerCase('ieee39', 39 buses, 46 branches, 10 machines, 100 MVA, 60 Hz)
    >>> load_case("case39").n_machines
    10
    """
    if not isinstance(name, str):
        raise TypeError(f"load_case: name must be a string, got {name!r}")
    if name in SHIPPED_CASES:
        return _shipped(name)
    import importlib

    pypower_cases = ("case4gs", "case6ww", "case9", "case9Q", "case14", "case24_ieee_rts", "case30", "case30Q",
                     "case39", "case57", "case118", "case300")
    if name not in pypower_cases:
        raise ValueError(f"load_case: unknown case {name!r}; shipped: {list(SHIPPED_CASES)}, from PYPOWER: "
                         f"{list(pypower_cases)}")
    mod = importlib.import_module(f"pypower.{name}")
    return case_from_ppc(getattr(mod, name)(), name=name)
