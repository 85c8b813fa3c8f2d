"""``SimResult``: the plain, typed container the engine fills.

It imports only NumPy (xarray lazily, for the optional ``io`` extra), so every
layer above the engine can read results without running anything.

Signals are keyed ``"block.port"`` (outputs) and ``"block.x.state"`` (states).
A signal of width 1 has shape ``(*batch, n_t)``; a wider one
``(*batch, n_t, width)``. ``batch`` is ``()`` for a single run and ``(B,)``
for a batch.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SimResult", "STATUS_MESSAGES"]

#: Fixed table of run statuses (code -> meaning).
STATUS_MESSAGES = {
    0: "ok",
    1: "diverged",
}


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
        ``"ok"`` or ``"diverged"`` per run.
    messages : ndarray of str, shape (*batch,)
        Human-readable status: where and when a run diverged.
    params : list of dict
        Per run, the parameter field values used: ``{"block.field": value}`` at t = 0,
        ``{"event.at": time}`` and ``{"event.set.block.field": value}`` for the events.
    meta : dict
        Engine step, duration, integrator, sample periods, discretizations,
        seeds, backend and versions.
    """

    time: np.ndarray
    signals: Mapping[str, np.ndarray]
    status: np.ndarray
    messages: np.ndarray
    params: list
    meta: dict

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self.signals[key]
        except KeyError:
            raise KeyError(f"no recorded signal {key!r}; recorded: {sorted(self.signals)}") from None

    def label_time(self, key: str) -> np.ndarray:
        """The times the values of signal ``key`` estimate (MODELS.md §1).

        ``time`` plus the owning block's label offset: an explicit
        differentiator or observer output read at t_k is its prediction for
        t_(k+1) = t_k + τ; everything else is labelled t_k. Compare estimates
        with true derivatives at these times.
        """
        self[key]  # noqa: B018 - raises KeyError naming the recorded signals
        return self.time + self.meta.get("label_offsets", {}).get(key.split(".")[0], 0.0)

    def __repr__(self) -> str:
        runs = f"{self.batch_shape[0]} runs" if self.batch_shape else "1 run"
        ok = int(np.sum(self.status == "ok"))
        names = ", ".join(list(self.signals)[:6]) + (", ..." if len(self.signals) > 6 else "")
        return (f"SimResult({runs}, {ok} ok, {self.time.size} samples over {self.time[-1]:g} s, "
                f"signals: {names})")

    def __contains__(self, key: str) -> bool:
        return key in self.signals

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
        return SimResult(self.time, {k: v[i] for k, v in self.signals.items()}, self.status[i],
                         self.messages[i], [self.params[i]],
                         {**self.meta, "seeds": [self.meta["seeds"][i]]})

    # -- files -----------------------------------------------------------------
    def to_npz(self, path: str | Path) -> Path:
        """Write every array and the metadata (JSON) to an ``.npz`` file."""
        path = Path(path)
        arrays = {f"signal:{k}": v for k, v in self.signals.items()}
        np.savez_compressed(path, time=self.time, status=self.status, messages=self.messages,
                            params=np.array(json.dumps(self.params, default=_jsonable)),
                            meta=np.array(json.dumps(self.meta, default=_jsonable)), **arrays)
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
        """Convert to an ``xarray.Dataset`` (needs the ``io`` extra)."""
        try:
            import xarray as xr
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ImportError("SimResult.to_xarray needs xarray: pip install 'slidingmode[io]'") from err
        bdims = ("run",) if self.batch_shape else ()
        data = {}
        for k, v in self.signals.items():
            dims = bdims + ("time",) + ((f"{k}.component",) if v.ndim > len(bdims) + 1 else ())
            data[k] = (dims, v)
        data["status"] = (bdims, self.status.astype(str))
        attrs = {"meta": json.dumps(self.meta, default=_jsonable),
                 "params": json.dumps(self.params, default=_jsonable)}
        return xr.Dataset(data, coords={"time": self.time}, attrs=attrs)

    def to_netcdf(self, path: str | Path) -> Path:
        """Write a NetCDF (version 3, SciPy backend) file through :meth:`to_xarray` (needs the ``io`` extra)."""
        path = Path(path)
        ds = self.to_xarray()
        ds.to_netcdf(path, engine="scipy")
        return path


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
