"""``SimResult``: the plain, typed container the engine fills.

It imports only NumPy and the name resolver :mod:`slidingmode._paths` (xarray
lazily, for the optional ``io`` extra), so every
layer above the engine can read results without running anything.

Signals are keyed ``"block.port"`` (outputs) and ``"block.x.state"`` (states),
``block`` being the block's path (``"g2.exc.ctrl.u"``); a subsystem output port
(``"g2.exc.u"``) reads the leaf output it selects, when that was recorded.
A signal of width 1 has shape ``(*batch, n_t)``; a wider one
``(*batch, n_t, width)``. ``batch`` is ``()`` for a single run and ``(B,)``
for a batch.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._paths import split_path
from slidingmode._plain import json_default, plain

__all__ = ["SimResult", "RunParams", "ScenarioInfo", "STATUS_MESSAGES"]

#: Fixed table of run statuses (code -> meaning).
STATUS_MESSAGES = {
    0: "ok",
    1: "diverged",
    2: "out_of_bounds",  # a value left the range SimConfig(bounds=...) declares
}


class RunParams(Sequence):
    """Per-run parameter records of a batch: values shared by every run plus batched columns.

    Behaves as a sequence of dicts (``params[i]["block.field"]``) without
    holding one dict per run, so a batch of 10^5 runs records its parameters
    in the arrays it was given.

    Examples
    --------
    >>> rp = RunParams({"g.k": 1.0, "x.a": 2.0}, {"g.k": np.array([1.0, 3.0])}, 2)
    >>> len(rp), rp[1]
    (2, {'g.k': 3.0, 'x.a': 2.0})
    >>> RunParams.concat([rp, rp.select([0])])[2]["g.k"]
    1.0
    """

    def __init__(self, base: Mapping[str, Any], columns: Mapping[str, np.ndarray] | None, n: int) -> None:
        self.base = dict(base)
        self.columns = {k: np.asarray(v) for k, v in (columns or {}).items()}
        self.n = int(n)
        for k, v in self.columns.items():
            if len(v) != self.n:
                raise ValueError(f"RunParams: column {k!r} has {len(v)} rows, expected {self.n}")

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return self.select(np.arange(self.n)[i])
        if not -self.n <= i < self.n:
            raise IndexError(f"RunParams: run {i} out of range for {self.n} runs")
        out = dict(self.base)
        out.update({k: plain(v[i]) for k, v in self.columns.items()})
        return out

    def select(self, index) -> RunParams:
        """The records of runs ``index`` (integer indices or a boolean mask)."""
        idx = np.arange(self.n)[index]
        return RunParams(self.base, {k: v[idx] for k, v in self.columns.items()}, len(idx))

    @staticmethod
    def concat(parts: Sequence[Sequence[dict]]) -> RunParams:
        """The records of several batches, one after the other (columns where the values differ)."""
        parts = [p if isinstance(p, RunParams) else RunParams({}, _columns(list(p)), len(p)) for p in parts]
        keys = list(dict.fromkeys(k for p in parts for k in (*p.base, *p.columns)))
        base, columns = {}, {}
        for k in keys:
            if all(k in p.base for p in parts) and all(_same(p.base[k], parts[0].base[k]) for p in parts):
                base[k] = parts[0].base[k]
                continue
            rows = []
            for p in parts:
                if k in p.columns:
                    rows.append(p.columns[k])
                elif k in p.base:
                    rows.append(np.broadcast_to(np.asarray(p.base[k]), (p.n, *np.shape(p.base[k]))))
                else:
                    raise ValueError(f"RunParams.concat: parameter {k!r} is missing from some of the batches")
            columns[k] = np.concatenate(rows)
        return RunParams(base, columns, sum(p.n for p in parts))

    def to_list(self) -> list[dict]:
        return [self[i] for i in range(self.n)]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or len(other) != len(self):
            return NotImplemented
        return all(a == b for a, b in zip(self, other))

    def __repr__(self) -> str:
        return f"RunParams({self.n} runs, {len(self.base)} shared, batched: {sorted(self.columns)})"


def _same(a: Any, b: Any) -> bool:
    return np.shape(a) == np.shape(b) and bool(np.all(np.asarray(a) == np.asarray(b)))


def _columns(records: list[dict]) -> dict[str, np.ndarray]:
    return {k: np.array([r[k] for r in records]) for k in (records[0] if records else {})}


@dataclasses.dataclass(frozen=True)
class ScenarioInfo:
    """Which scenario case a result is: what :func:`~slidingmode.scenarios.run_scenario` records on it.

    Stored in the result's ``meta`` under the keys of :data:`META_KEYS` (so result files keep it as JSON);
    read through :attr:`SimResult.scenario`.

    Examples
    --------
    >>> info = ScenarioInfo("smib3-cl@v1", "hosm", {"Ts": 1e-3}, {}, {"plant.delta": 0.744})
    >>> ScenarioInfo.from_meta(info.to_meta()) == info
    True
    """

    id: str                     # the scenario's versioned id, e.g. "smib3-cl@v1"
    case: str                   # the case that ran
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)     # its full build parameters
    overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)  # diagram parameters set by path
    references: Mapping[str, Any] = dataclasses.field(default_factory=dict)  # reference values drawn beside

    #: (attribute, meta key) of each field
    META_KEYS = (("id", "scenario"), ("case", "scenario_case"), ("params", "scenario_params"),
                 ("overrides", "scenario_overrides"), ("references", "references"))

    def to_meta(self) -> dict[str, Any]:
        """The ``meta`` entries that hold it."""
        return {key: getattr(self, name) for name, key in self.META_KEYS}

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any]) -> ScenarioInfo | None:
        """The scenario of a result's ``meta`` (``None``: not a scenario run)."""
        if "scenario" not in meta:
            return None
        return cls(**{name: meta[key] for name, key in cls.META_KEYS if key in meta})


@dataclasses.dataclass(frozen=True, eq=False)
class SimResult:
    """Time, named signals, per-run status and metadata of one simulation.

    Attributes
    ----------
    time : ndarray, shape (n_t,)
        Recorded times in s (``k * dt`` for every recorded step).
    signals : dict of str to ndarray
        Recorded signals, see the module docstring for keys and shapes.
    status : ndarray of str, shape (*batch,)
        ``"ok"``, ``"diverged"`` or ``"out_of_bounds"`` per run (:data:`STATUS_MESSAGES`).
    messages : ndarray of str, shape (*batch,)
        Human-readable status: where and when a run diverged.
    params : RunParams (a sequence of dict)
        Per run, the parameter field values used: ``{"block.field": value}`` at t = 0,
        ``{"event.at": time}`` and ``{"event.set.block.field": value}`` for the events.
    meta : dict
        Engine step, duration, integrator, sample periods, discretizations and
        law variants of the discrete blocks, seeds, backend and versions;
        ``meta["units"]`` maps signal names to the units their blocks declare.
    """

    time: np.ndarray
    signals: Mapping[str, np.ndarray]
    status: np.ndarray
    messages: np.ndarray
    params: list
    meta: dict

    def __getitem__(self, key: str) -> np.ndarray:
        if key in self.signals:
            return self.signals[key]
        alias = self._alias(key)
        if alias is None:
            raise KeyError(f"no recorded signal {key!r}; recorded: {sorted(self.signals)}")
        name, start, stop = alias
        if name not in self.signals:
            raise KeyError(f"subsystem port {key!r} is {name}[{start}:{stop}], which was not recorded; "
                           f"recorded: {sorted(self.signals)}")
        v = self.signals[name]
        if v.ndim == len(self.batch_shape) + 1:  # a width-1 signal
            return v
        return v[..., start] if stop - start == 1 else v[..., start:stop]

    def _alias(self, key: str) -> tuple[str, int, int] | None:
        """A subsystem output port ``key`` as (recorded leaf output, start, stop), from ``meta["aliases"]``."""
        ref = self.meta.get("aliases", {}).get(key)
        if ref is None:
            return None
        name, sel = ref[:-1].split("[")
        start, stop = sel.split(":")
        return name, int(start), int(stop)

    def label_time(self, key: str) -> np.ndarray:
        """The times the values of signal ``key`` estimate (docs: models/conventions).

        ``time`` plus the owning block's label offset: an explicit
        differentiator or observer output read at t_k is its prediction for
        t_(k+1) = t_k + τ; everything else is labelled t_k. Compare estimates
        with true derivatives at these times.
        """
        self[key]  # noqa: B018 - raises KeyError naming the recorded signals
        alias = self._alias(key) if key not in self.signals else None
        name = alias[0] if alias else key
        owner = split_path(name, self.meta.get("blocks", {}))
        return self.time + self.meta.get("label_offsets", {}).get(owner[0] if owner else name, 0.0)

    def __repr__(self) -> str:
        runs = f"{self.batch_shape[0]} runs" if self.batch_shape else "1 run"
        ok = int(np.sum(self.status == "ok"))
        names = ", ".join(list(self.signals)[:6]) + (", ..." if len(self.signals) > 6 else "")
        return (f"SimResult({runs}, {ok} ok, {self.time.size} samples over {self.time[-1]:g} s, "
                f"signals: {names})")

    @property
    def scenario(self) -> ScenarioInfo | None:
        """The scenario case this result is (``None`` for a plain :func:`~slidingmode.simulate`)."""
        return ScenarioInfo.from_meta(self.meta)

    def __contains__(self, key: str) -> bool:
        alias = self._alias(key) if key not in self.signals else None
        return key in self.signals or (alias is not None and alias[0] in self.signals)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.status.shape)

    @property
    def ok(self) -> bool:
        """True when every run finished with status ``"ok"``."""
        return bool(np.all(self.status == "ok"))

    def run(self, i: int) -> SimResult:
        """Run ``i`` of a batch as an unbatched result."""
        if not self.batch_shape:
            raise IndexError("SimResult.run: this result is not a batch")
        B = self.batch_shape[0]
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"SimResult.run: i={i!r} must be an integer run index in 0..{B - 1} "
                            "(select(...) takes several runs)")
        if not -B <= i < B:
            raise IndexError(f"SimResult.run: run {i} out of range for a batch of {B} runs (0..{B - 1})")
        return SimResult(self.time, {k: v[i] for k, v in self.signals.items()}, self.status[i],
                         self.messages[i], _as_runparams(self.params).select([i]),
                         {**self.meta, "seeds": [self.meta["seeds"][i]]})

    def select(self, index) -> SimResult:
        """The runs ``index`` (integer indices, a slice or a boolean mask) of a batch, still a batch."""
        if not self.batch_shape:
            raise IndexError("SimResult.select: this result is not a batch")
        idx = np.arange(self.batch_shape[0])[index]
        idx = np.atleast_1d(idx)
        seeds = np.asarray(self.meta["seeds"])[idx].tolist()
        return SimResult(self.time, {k: v[idx] for k, v in self.signals.items()}, self.status[idx],
                         self.messages[idx], _as_runparams(self.params).select(idx), {**self.meta, "seeds": seeds})

    @staticmethod
    def concat(results: Sequence[SimResult]) -> SimResult:
        """Join results of the same diagram and grid along the run axis (a sweep run in chunks).

        Single runs count as batches of one. The time grids, the recorded
        signals and the engine settings must agree; the error names what differs.

        Examples
        --------
        >>> r = SimResult(np.arange(3.0), {"x.y": np.zeros((2, 3))}, np.array(["ok", "ok"]),
        ...               np.array(["ok", "ok"]), [{"g.k": 1.0}, {"g.k": 2.0}], {"dt": 1.0, "seeds": [0, 0]})
        >>> both = SimResult.concat([r, r.select([1])])
        >>> both.batch_shape, [p["g.k"] for p in both.params]
        ((3,), [1.0, 2.0, 2.0])
        """
        results = list(results)
        if not results:
            raise ValueError("SimResult.concat: no results given")
        first = results[0]
        for j, r in enumerate(results[1:], 1):
            if r.time.shape != first.time.shape or not np.array_equal(r.time, first.time):
                raise ValueError(f"SimResult.concat: result {j} has a different time grid")
            if list(r.signals) != list(first.signals):
                raise ValueError(f"SimResult.concat: result {j} records {sorted(r.signals)}, result 0 records "
                                 f"{sorted(first.signals)}")
            for key in ("dt", "T", "decimation", "integrator", "backend", "sample_periods", "discretizations",
                        "laws"):
                if r.meta.get(key) != first.meta.get(key):
                    raise ValueError(f"SimResult.concat: result {j} has meta[{key!r}]={r.meta.get(key)!r}, "
                                     f"result 0 has {first.meta.get(key)!r}")

        def runs(r: SimResult, v: np.ndarray) -> np.ndarray:
            return v if r.batch_shape else v[None]

        signals = {k: np.concatenate([runs(r, r.signals[k]) for r in results]) for k in first.signals}
        status = np.concatenate([runs(r, np.asarray(r.status)) for r in results])
        messages = np.concatenate([runs(r, np.asarray(r.messages)) for r in results])
        params = RunParams.concat([_as_runparams(r.params) for r in results])
        seeds = [s for r in results for s in r.meta.get("seeds", [])]
        return SimResult(first.time, signals, status, messages, params, {**first.meta, "seeds": seeds})

    # -- files -----------------------------------------------------------------
    def to_npz(self, path: str | Path) -> Path:
        """Write every array and the metadata (JSON) to an ``.npz`` file; returns the path written.

        NumPy appends ``.npz`` to a name without it; the returned path is the file that exists.
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        arrays = {f"signal:{k}": v for k, v in self.signals.items()}
        np.savez_compressed(path, time=self.time, status=self.status, messages=self.messages,
                            params=np.array(json.dumps(list(self.params), default=json_default)),
                            meta=np.array(json.dumps(self.meta, default=json_default)), **arrays)
        return path

    @classmethod
    def from_npz(cls, path: str | Path) -> SimResult:
        """Read a result written by :meth:`to_npz`."""
        with np.load(path, allow_pickle=False) as f:
            signals = {k[7:]: f[k] for k in f.files if k.startswith("signal:")}
            return cls(f["time"], signals, f["status"], f["messages"],
                       json.loads(str(f["params"])), json.loads(str(f["meta"])))

    def to_csv(self, path: str | Path) -> Path:
        """Write a single run as CSV: one column per signal component, first column time."""
        if self.batch_shape:
            raise ValueError("SimResult.to_csv: write one run at a time (use result.run(i))")
        path = Path(path)
        cols, names = [self.time], ["time"]
        for k, v in self.signals.items():
            if v.ndim == 1:
                cols.append(v)
                names.append(k)
            else:
                for j in range(v.shape[-1]):
                    cols.append(v[:, j])
                    names.append(f"{k}[{j}]")
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            w.writerows(np.column_stack(cols).tolist())
        return path

    def to_xarray(self) -> Any:
        """Convert to an ``xarray.Dataset`` (needs the ``io`` extra); each signal whose unit the blocks declare
        carries it as its ``units`` attribute (time in s), and signals whose blocks name their components' axis
        (``meta["dims"]``: the machines of a network) share that dimension, numbered from 1."""
        try:
            import xarray as xr
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ImportError("SimResult.to_xarray needs xarray: pip install 'slidingmode[io]'") from err
        bdims = ("run",) if self.batch_shape else ()
        units = self.meta.get("units", {})
        named = self.meta.get("dims", {})
        data, sizes = {}, {}
        for k, v in self.signals.items():
            comp = ()
            if v.ndim > len(bdims) + 1:
                dim = named.get(k)
                if dim is None or sizes.setdefault(dim, v.shape[-1]) != v.shape[-1]:
                    dim = f"{k}.component"  # no named axis, or one of another length: its own axis
                comp = (dim,)
            data[k] = (bdims + ("time",) + comp, v, {"units": units[k]} if k in units else {})
        data["status"] = (bdims, self.status.astype(str))
        attrs = {"meta": json.dumps(self.meta, default=json_default),
                 "params": json.dumps(list(self.params), default=json_default)}
        coords = {"time": xr.Variable(("time",), self.time, {"units": "s"})}
        coords.update({dim: np.arange(1, n + 1) for dim, n in sizes.items()})  # machine 1..n
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def to_netcdf(self, path: str | Path) -> Path:
        """Write a NetCDF (version 3, SciPy backend) file through :meth:`to_xarray` (needs the ``io`` extra)."""
        path = Path(path)
        ds = self.to_xarray()
        ds.to_netcdf(path, engine="scipy")
        return path


def _as_runparams(params: Sequence[dict]) -> RunParams:
    return params if isinstance(params, RunParams) else RunParams({}, _columns(list(params)), len(params))
