"""Contingency screening: the critical clearing time of every line fault of a network, in batched rounds.

A contingency is a bolted three-phase fault at one end of a line, cleared by opening that line. Its critical
clearing time (CCT) is found by bisection on the fault duration, as
:func:`~slidingmode.analysis.critical_clearing_time` decides stability (unstable: the largest rotor-angle
separation max_i δ_i − min_i δ_i exceeds ``limit_deg`` within ``horizon`` seconds of the fault, or the run
diverges; durations on the scenario's grid; stability assumed monotone in the duration). What screening adds:
every contingency of a bisection round is one run of ONE engine batch (the faulted and post-fault networks
and the clearing instant are batched parameters of one compiled diagram, ``"fault.set.plant.G"``, ...,
``"clear.at"``), so a round costs one batched call for the whole network, locally or split over the workers
of a Dask cluster (``client=``). Contingencies whose trip islands the network are listed, not bisected.

Each round's verdicts are written to the store (``store=``, one JSON file per round, renamed into place) as
soon as they are known, so an interrupted screening resumes where it stopped (``resume=True``) and a worker
lost mid-round only has its batch rerun (the runs are deterministic).

The result is an ``xarray.Dataset`` over ``contingency`` (and ``control`` when several are screened): the CCT,
the bracket, the unstable machine group, the runs; :func:`screening_figure` draws the CCT per line with the
controls side by side. docs: models/multimachine#ieee39.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode._store import existing_store
from slidingmode.engine import Grid, SimConfig, simulate
from slidingmode.power import SHIPPED_CASES, PowerCase, fault_sequence, load_case, power_flow
from slidingmode.power._case import BR_STATUS, F_BUS, T_BUS
from slidingmode.scenarios import ScenarioSpec, get_scenario

__all__ = ["screen", "screening_figure", "describe_screening", "screening_scenario", "Contingency", "contingencies_of",
           "ScreenError", "SCREEN_FORMAT"]

SCREEN_FORMAT = "slidingmode-screen/1"
FAULT, CLEAR = "fault", "clear"
PLANT = "plant"
NETWORK_KEYS = ("case", "fault_bus", "trip_line", "t_fault", "clear_after")


class ScreenError(ValueError):
    """A screening set up wrongly (unknown contingency, a store of another screening)."""


@dataclasses.dataclass(frozen=True)
class Contingency:
    """A bolted three-phase fault at bus ``bus``, cleared by opening branch ``row`` (``line``, ``"16-17"``)."""

    line: str
    row: int
    bus: int

    @property
    def name(self) -> str:
        """``"16-17@16"``: the line and the faulted end."""
        return f"{self.line}@{self.bus}"


def _line(case: PowerCase, k: int) -> str:
    return f"{case.branch[k, F_BUS]:g}-{case.branch[k, T_BUS]:g}"


def contingencies_of(case: PowerCase, which: str | Sequence[Any] = "lines") -> list[Contingency]:
    """The contingencies of ``case``: ``"lines"`` (every in-service branch, a fault at each end) or a list.

    List items: ``"16-17@16"`` (line and faulted end), ``"16-17"`` (both ends), ``(bus, line)`` pairs or
    branch rows (both ends).

    >>> [c.name for c in contingencies_of(load_case("wscc9"), ["5-7@7", "4-5"])]
    ['5-7@7', '4-5@4', '4-5@5']
    """
    on = np.flatnonzero(case.branch[:, BR_STATUS] > 0)
    if isinstance(which, str):
        if which != "lines":
            raise ScreenError(f"screen: contingencies={which!r} must be 'lines' or a list of contingencies "
                              "('16-17@16', '16-17', (bus, line) or a branch row)")
        items: list[Any] = [int(k) for k in on]
    else:
        items = list(which)
        if not items:
            raise ScreenError("screen: contingencies=[] names no contingency")
    out: list[Contingency] = []
    for item in items:
        bus = None
        if isinstance(item, str) and "@" in item:
            line, _, b = item.partition("@")
            try:
                bus = int(float(b))
            except ValueError:
                raise ScreenError(f"screen: contingency {item!r}: the faulted end {b!r} is no bus number") from None
            item = line
        elif isinstance(item, tuple) and len(item) == 2 and not isinstance(item[0], str):
            bus, item = int(item[0]), item[1]
        try:
            k = case.branch_position(item)
        except ValueError as err:
            raise ScreenError(f"screen: contingency {item!r}: {err}") from None
        ends = [int(case.branch[k, F_BUS]), int(case.branch[k, T_BUS])]
        if bus is not None and bus not in ends:
            raise ScreenError(f"screen: contingency {item!r}@{bus}: bus {bus} is no end of line {_line(case, k)} "
                              f"(its ends are {ends[0]} and {ends[1]})")
        for b in ends if bus is None else [bus]:
            c = Contingency(_line(case, k), k, b)
            if c not in out:
                out.append(c)
    return out


# -- the scenario a screening runs ----------------------------------------------------------------------------

@functools.lru_cache(maxsize=8)
def _case_spec(case_name: str) -> ScenarioSpec:
    """An (unregistered) network scenario of a shipped case: the generic builder, its cases the controls."""
    from slidingmode.scenarios import network_builder
    from slidingmode.scenarios._power_tuning import EXCITER_CEILING

    build = network_builder(f"build_{case_name}_screen", f"The one-axis {case_name} network for screening.",
                      case=case_name, equilibrium="power-flow")
    return ScenarioSpec(id=f"{case_name}-screen@v1", title=f"{case_name} contingency screening", figure="-",
                        equations=("18.17",), build=build,
                        cases={"open-loop": {"controller": "open-loop"}, "hosm": {},
                               "avr-pss": {"controller": "avr-pss", "efd_limits": EXCITER_CEILING},
                               "classical": {"model": "classical", "controller": "open-loop"}},
                        draw=lambda r: None, checks=lambda r: [], grid=Grid(dt=1e-4, T=5.0),
                        quick_grid=Grid(dt=1e-4, T=1.0))


def screening_scenario(source: str | ScenarioSpec) -> ScenarioSpec:
    """The scenario a screening of ``source`` runs: a registered network fault scenario by id, or the one-axis
    network of a shipped case (its controls: open-loop, hosm, avr-pss, classical)."""
    if isinstance(source, ScenarioSpec):
        return source
    if not isinstance(source, str):
        raise TypeError(f"screen: scenario_or_case={source!r} must be a scenario id (a network fault scenario, "
                        f"'ieee39-fault') or a shipped case name {list(SHIPPED_CASES)}")
    if source in SHIPPED_CASES:
        return _case_spec(source)
    return get_scenario(source)


@functools.lru_cache(maxsize=16)
def _base(source: str, control: str, params_json: str):
    """The scenario's diagram for one control, once per process: ``(spec, build params, diagram, x0)``."""
    spec = screening_scenario(source)
    bp = spec.case_params(control, json.loads(params_json))
    diagram, x0 = spec.build(**{**bp, "clear_after": 0.0})
    return spec, bp, diagram, x0


@dataclasses.dataclass(frozen=True)
class BatchTask:
    """One engine batch of a round (what a Dask task carries): the runs' networks, clearing steps and grid."""

    source: str
    control: str
    params_json: str
    dt: float
    n_steps: int
    t_fault: float
    steps: np.ndarray  # (B,) fault durations in grid steps
    fault: np.ndarray  # (B, n, n) complex
    post: np.ndarray  # (B, n, n) complex
    limit: float = math.pi  # rad
    threads: int | None = None


def run_batch(task: BatchTask) -> dict[str, np.ndarray]:
    """Simulate one batch: per run the largest separation after the fault [rad], ok, and the leading group."""
    _, _, diagram, x0 = _base(task.source, task.control, task.params_json)
    n = diagram.blocks[PLANT].n
    signals = [f"{PLANT}.x.delta{i + 1}" for i in range(n)]  # states: no output kernel runs just to record them
    dt = task.dt
    dec = max(1, round(1e-3 / dt))
    config = SimConfig(integrator="rk4", record=signals, decimation=dec, threads=task.threads)
    at = np.round(task.t_fault / dt) * dt + task.steps * dt
    P = diagram.params.with_values({
        f"{FAULT}.set.{PLANT}.G": task.fault.real, f"{FAULT}.set.{PLANT}.B": task.fault.imag,
        f"{CLEAR}.set.{PLANT}.G": task.post.real, f"{CLEAR}.set.{PLANT}.B": task.post.imag, f"{CLEAR}.at": at})
    res = simulate(diagram, x0, grid=Grid(dt=dt, T=task.n_steps * dt), params=P, config=config)
    d = np.stack([np.asarray(res[k]).reshape(len(task.steps), -1) for k in signals], axis=-1)  # (B, t, n)
    after = res.time >= task.t_fault - 1e-12
    d = d[:, after]
    sep = d.max(axis=-1) - d.min(axis=-1)
    ok = np.asarray(res.status).reshape(-1) == "ok"
    peak = np.where(np.isfinite(sep), sep, np.inf).max(axis=1)
    groups = [_leading_group(d[i], sep[i], task.limit) for i in range(len(peak))]
    return {"sep": peak, "ok": ok, "group": np.array(groups)}


def _leading_group(d: np.ndarray, sep: np.ndarray, limit: float = math.pi) -> str:
    """The machines that separate: at the first sample over ``limit``, those above the widest angle gap."""
    over = np.flatnonzero(~(sep <= limit))
    if over.size == 0:
        return ""
    x = d[over[0]]
    if not np.all(np.isfinite(x)):
        return "diverged"
    order = np.argsort(x)
    gap = int(np.argmax(np.diff(x[order])))
    return ",".join(f"G{i + 1}" for i in sorted(order[gap + 1:].tolist()))


# -- the store ----------------------------------------------------------------------------------------------------

class _Store:
    """``index.json`` (the screening's fingerprint) and ``rounds/<control>.<stage>-NNNN.json`` (each round's
    verdicts; stage ``fine`` or ``coarse``: one file name never matches another stage's pattern)."""

    def __init__(self, path: str | Path | None, fingerprint: dict, resume: bool) -> None:
        self.path = None if path is None else Path(path)
        self.fp = fingerprint
        if self.path is None:
            return
        index = self.path / "index.json"
        if existing_store(self.path, fmt=SCREEN_FORMAT, plan=fingerprint, resume=resume, what="screening",
                          error=ScreenError, resume_hint="--resume (resume=True)"):
            return
        (self.path / "rounds").mkdir(parents=True, exist_ok=True)
        self._atomic(index, {"format": SCREEN_FORMAT, "plan": fingerprint,
                             "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")})

    @staticmethod
    def _atomic(path: Path, obj: Any) -> None:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(obj, indent=1))
        os.replace(tmp, path)

    def rounds(self, control: str) -> list[list[dict]]:
        if self.path is None:
            return []
        files = sorted((self.path / "rounds").glob(f"{control}-*.json"))
        return [json.loads(f.read_text()) for f in files]

    def write_round(self, control: str, k: int, verdicts: list[dict]) -> None:
        if self.path is not None:
            self._atomic(self.path / "rounds" / f"{control}-{k:04d}.json", verdicts)


# -- the search ---------------------------------------------------------------------------------------------------

def _check_positive(name: str, v: Any) -> float:
    """A finite number > 0, else a ScreenError naming the parameter."""
    if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
        raise ScreenError(f"screen: {name}={v!r} must be a finite number > 0")
    return float(v)


def _workers(client) -> int:
    """The Dask client's workers (1 for a client that does not say)."""
    try:
        return max(1, len(client.scheduler_info()["workers"]))
    except Exception:  # noqa: BLE001 - an unusual client: one batch
        return 1


def _run_round(tasks: list[BatchTask], client) -> list[dict[str, np.ndarray]]:
    """Run a round's batches, here or as the client's futures (released once gathered)."""
    if client is None:
        return [run_batch(t) for t in tasks]
    futures = [client.submit(run_batch, t, pure=False) for t in tasks]
    out = client.gather(futures)
    for f in futures:
        f.release()
    return out


_Tried = dict[int, dict[int, tuple[bool, float, str]]]  # per contingency, per duration step: (stable, sep, group)


class _Search:
    """One stage's bisection on the grid ``h``: the durations simulated, those assumed, the scans made."""

    def __init__(self, stage: str, h: float, tol_h: float, *, active: list[int], lo: float, hi: float,
                 per_round: int, scan_k: int, past: list[list[dict]],
                 guess: dict[int, tuple[int | None, int | None]] | None) -> None:
        """The search's state at its start: the store's rounds ``past`` replayed, the ``guess`` assumed."""
        # guess: per contingency a bracket (in steps of h) taken as provisional; scan_k: at convergence, probe
        # CCT − h·2^k, k < scan_k, and search on below any unstable one
        self.stage, self.h, self.tol_h, self.active = stage, h, tol_h, active
        self.per_round, self.scan_k = per_round, scan_k
        self.tried: _Tried = {i: {} for i in active}
        for rnd in past:  # resume: replay what the store holds
            for v in rnd:
                self.tried[int(v["c"])][int(v["step"])] = (bool(v["stable"]), float(v["sep"]), str(v["group"]))
        # provisional verdicts from the coarse stage (verified before they count)
        self.assumed: dict[int, dict[int, bool]] = {i: {} for i in active}
        for i, (a, b) in (guess or {}).items():
            if a is not None:
                self.assumed[i][a] = True
            if b is not None:
                self.assumed[i][b] = False
        self.scanned: dict[int, int] = {}  # per contingency the CCT (in steps) scanned below
        self.lo_s, self.hi_s = round(lo / h), round(hi / h)
        self.k_round = len(past)  # the next round's number in the store
        self.first = self.on_grid(np.linspace(self.lo_s, self.hi_s, max(2, per_round)) * h)

    def on_grid(self, v) -> np.ndarray:
        """Durations [s] in steps: critical_clearing_time's rounding of durations onto the grid, exactly."""
        return np.unique(np.round(np.asarray(v, dtype=float) / self.h).astype(np.int64))

    def verdicts(self, i: int) -> dict[int, bool]:
        """Contingency ``i``'s verdicts per step: the simulated ones over the assumed ones."""
        return {**{s: v for s, v in self.assumed[i].items() if s not in self.tried[i]},
                **{s: v[0] for s, v in self.tried[i].items()}}

    def bracket(self, i: int) -> tuple[int | None, int | None]:
        """The shortest unstable step and the longest stable one below it (None: none such)."""
        t = self.verdicts(i)
        uns = [s for s, st in t.items() if not st]
        u = min(uns) if uns else None
        sts = [s for s, st in t.items() if st and (u is None or s < u)]
        return (max(sts) if sts else None), u

    def wanted(self, i: int) -> list[int]:
        """The steps contingency ``i`` needs simulated next (none: its search is done)."""
        if not self.verdicts(i):
            return [int(s) for s in self.first]
        s_, u = self.bracket(i)
        tried = self.tried[i]
        if s_ is None or u is None:  # a provisional end proved wrong: the search interval's end decides
            need = [e for e in ((self.lo_s,) if s_ is None else ()) + ((self.hi_s,) if u is None else ())
                    if e not in tried]
            unverified = [e for e in (s_, u) if e is not None and e not in tried]
            return need + unverified
        if (u - s_) * self.h <= self.tol_h * (1 + 1e-9) or u - s_ <= 1:
            return self._converged(i, s_, u)
        inner = self.on_grid((s_ + (u - s_) * np.arange(1, self.per_round + 1) / (self.per_round + 1)) * self.h)
        return [int(s) for s in inner if s_ < s < u and int(s) not in tried]

    def _converged(self, i: int, s_: int, u: int) -> list[int]:
        """At convergence: the bracket's ends not yet simulated, else (once per CCT found) the scan below it."""
        ends = [e for e in (s_, u) if e not in self.tried[i]]  # the answer's ends are simulated, not assumed
        if ends or not self.scan_k or self.scanned.get(i) == s_:
            return ends
        self.scanned[i] = s_  # one scan below each CCT found (a scan that moves it scans again below)
        pts = s_ - 2 ** np.arange(self.scan_k)  # denser near the CCT, where windows of instability sit
        pts = np.unique(np.maximum(pts, self.lo_s + 1))
        return [int(p) for p in pts if self.lo_s < p < s_ and int(p) not in self.tried[i]]

    def todo(self) -> list[tuple[int, int]]:
        """The next round's (contingency, step) pairs, contingency by contingency."""
        return [(i, s) for i in self.active for s in self.wanted(i)]


@dataclasses.dataclass
class _Runner:
    """One control's rounds: the networks per contingency, where the batches run, the store, the counts."""

    source: str
    control: str
    params_json: str
    t_fault: float
    horizon: float
    limit: float  # rad
    nets: dict[int, Any]  # per active contingency its fault_sequence
    threads: int | None
    client: Any
    store: _Store
    progress: Any
    rounds: int = 0
    wall: float = 0.0
    runs_now: int = 0

    def past(self, stage: str) -> list[list[dict]]:
        """The store's rounds of a stage (``".coarse"``, ``".fine"``) of this control."""
        return self.store.rounds(f"{self.control}{stage}")

    def run(self, search: _Search) -> _Search:
        """Run the search's rounds until no contingency wants another duration; the search, done."""
        while todo := search.todo():
            self.run_round(search, todo)
        return search

    def run_round(self, search: _Search, todo: list[tuple[int, int]]) -> None:
        """Simulate one round's (contingency, step) pairs as batches; record the verdicts, write the round."""
        t0 = time.perf_counter()
        n_batches = 1 if self.client is None else min(len(todo), _workers(self.client))
        parts = np.array_split(np.arange(len(todo)), n_batches)
        n_steps = math.ceil((self.t_fault + self.horizon) / search.h - 1e-9)
        tasks = [self.task(search.h, n_steps, [todo[j] for j in part]) for part in parts]
        outs = _run_round(tasks, self.client)
        found = []
        for part, out in zip(parts, outs):
            for j, sep, ok, grp in zip(part.tolist(), out["sep"].tolist(), out["ok"].tolist(),
                                       out["group"].tolist()):
                i, s = todo[j]
                stable = bool(ok and math.isfinite(sep) and sep <= self.limit)
                search.tried[i][s] = (stable, float(sep), "" if stable else str(grp))
                found.append({"c": i, "step": s, "stable": stable, "group": "" if stable else str(grp),
                              "sep": float(sep) if math.isfinite(sep) else 1e300})
        self.store.write_round(f"{self.control}{search.stage}", search.k_round, found)
        search.k_round += 1
        self.rounds += 1
        self.runs_now += len(todo)
        self.wall += time.perf_counter() - t0
        if self.progress is not None:
            label = self.control + ("" if search.stage == ".fine" else search.stage.replace(".", " "))
            self.progress(label, self.rounds, len(todo))

    def task(self, h: float, n_steps: int, rows: list[tuple[int, int]]) -> BatchTask:
        """The batch of the (contingency, step) pairs ``rows`` on the grid ``h``."""
        return BatchTask(self.source, self.control, self.params_json, h, n_steps, self.t_fault,
                         np.array([s for _, s in rows], dtype=np.int64),
                         np.array([self.nets[i].fault for i, _ in rows]),
                         np.array([self.nets[i].postfault for i, _ in rows]), self.limit, self.threads)


def _coarse_ratio(coarse_dt: float, dt: float, t_f: float, spec_id: str) -> int:
    """``coarse_dt`` in grid steps, checked: an integer >= 2, and the fault instant on the coarse grid."""
    ratio = coarse_dt / dt
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 2:
        raise ScreenError(f"screen: coarse_dt={coarse_dt!r} s must be an integer multiple >= 2 of the grid step "
                          f"dt={dt!r} s of {spec_id}")
    if abs(t_f / coarse_dt - round(t_f / coarse_dt)) > 1e-9:
        raise ScreenError(f"screen: coarse_dt={coarse_dt!r} s must divide the fault instant t_fault={t_f!r} s")
    return round(ratio)


def _screen_control(source: str, control: str, params: dict, conts: list[Contingency], case: PowerCase, *,
                    tol: float, horizon: float, lo: float, hi: float, limit: float, per_round: int, client,
                    store: _Store, threads: int | None, progress, coarse_dt: float | None,
                    scan: int) -> dict[str, Any]:
    """One control's screening: the coarse stage (``coarse_dt``), the fine one from its brackets, the result."""
    params_json = json.dumps(params, sort_keys=True)
    spec, bp, _, _ = _base(source, control, params_json)
    dt = spec.grid.dt
    if tol < dt * (1 - 1e-9):
        raise ScreenError(f"screen: tol={tol!r} s is below the grid step dt={dt!r} s of {spec.id} (clearing "
                          "instants lie on the grid)")
    t_f = float(bp["t_fault"])
    pf = power_flow(case)
    islands = {i: case.islands([c.row]) for i, c in enumerate(conts)}
    active = [i for i, parts in islands.items() if len(parts) == 1]
    nets = {i: fault_sequence(pf, fault_bus=conts[i].bus, trip_line=conts[i].row, trip_mode=bp["trip_mode"])
            for i in active}
    runner = _Runner(source, control, params_json, t_f, horizon, limit, nets, threads, client, store, progress)
    common = {"active": active, "lo": lo, "hi": hi, "per_round": per_round}
    guess, coarse_tried, m = None, {}, 1
    if coarse_dt is not None:
        m = _coarse_ratio(coarse_dt, dt, t_f, spec.id)
        coarse = runner.run(_Search(".coarse", coarse_dt, coarse_dt, scan_k=scan, past=runner.past(".coarse"),
                                    guess=None, **common))
        coarse_tried = coarse.tried
        guess = {i: tuple(None if e is None else e * m for e in coarse.bracket(i)) for i in active}
    fine = runner.run(_Search(".fine", dt, tol, scan_k=0 if coarse_dt is not None else scan,
                              past=runner.past(".fine"), guess=guess, **common))
    return {**_per_contingency(fine, coarse_tried, m, islands, dt), "rounds": runner.rounds, "wall_s": runner.wall,
            "runs_now": runner.runs_now, "dt": dt, "spec": spec.id, "t_fault": t_f}


def _islands_status(parts: list) -> str:
    """``"islands: {1} cut off"``: the parts a trip cuts off from the main one."""
    cut = sorted(parts, key=len)[:-1]
    return "islands: " + " | ".join("{" + ", ".join(f"{b:g}" for b in p) + "}" for p in cut) + " cut off"


def _per_contingency(fine: _Search, coarse_tried: _Tried, m: int, islands: dict[int, list],
                     dt: float) -> dict[str, np.ndarray]:
    """The per-contingency arrays from the fine stage's verdicts (the coarse ones for the non-monotone note)."""
    n = len(islands)
    cct, lo_b, hi_b = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    group, status, runs = np.full(n, "", dtype=object), np.full(n, "", dtype=object), np.zeros(n, dtype=int)
    sep_at = np.full(n, np.nan)
    for i in range(n):
        if i not in fine.tried:
            status[i] = _islands_status(islands[i])
            continue
        tried = fine.tried[i]
        s_, u = fine.bracket(i)
        runs[i] = len(tried)
        lo_b[i] = s_ * dt if s_ is not None else np.nan
        hi_b[i] = u * dt if u is not None else np.inf
        cct[i] = lo_b[i]
        if u is not None:
            group[i] = tried[u][2]
        if s_ is not None:
            sep_at[i] = math.degrees(tried[s_][1])
        status[i] = ("unstable at lo" if s_ is None else "stable at hi" if u is None else "ok")
        above = [s for s, (st, _, _) in tried.items() if st and u is not None and s > u]
        above += [s * m for s, (st, _, _) in coarse_tried.get(i, {}).items()  # beyond the coarse grid's own error
                  if st and u is not None and s * m > u + m]
        if above:  # a stable duration above an unstable one: the region is not an interval (a later swing)
            status[i] += f" (non-monotone: stable again at {max(above) * dt:.4g} s)"
    return {"cct": cct, "stable_max": lo_b, "unstable_min": hi_b, "group": group, "status": status, "runs": runs,
            "sep_deg": sep_at}


def screen(scenario_or_case: str | ScenarioSpec, contingencies: str | Sequence[Any] = "lines", *,
           control: str | Sequence[str] | None = None, tol: float = 1e-4, horizon: float = 5.0, lo: float = 0.0,
           hi: float = 1.0, limit_deg: float = 180.0, params: dict[str, Any] | None = None, per_round: int = 1,
           client=None, store: str | Path | None = None, resume: bool = False, threads: int | None = None,
           coarse_dt: float | None = None, scan: int = 0, progress=None):
    """Critical clearing time of every contingency of a network, all contingencies of a round in one batch.

    Parameters
    ----------
    scenario_or_case : str or ScenarioSpec
        A network fault scenario (``"ieee39-fault"``, ``"ieee39-classical"``, ``"wscc9-fault"``, ...; one built
        on :func:`~slidingmode.scenarios.build_network_fault`) or a shipped case name (``"ieee39"``: the
        one-axis model at its power-flow equilibrium, controls ``"open-loop"``, ``"hosm"``, ``"avr-pss"``,
        ``"classical"``).
    contingencies : "lines" or list
        ``"lines"``: a fault at each end of every in-service line (:func:`contingencies_of`).
    control : str or sequence of str, optional
        The scenario case(s) to screen (default: its first); several add a ``control`` dimension.
    tol : float
        Bracket width to reach [s]; at least the scenario's grid step.
    horizon : float
        Seconds after the fault within which instability must show [s].
    lo, hi : float
        The fault durations searched [s], ``0 <= lo < hi <= horizon``.
    limit_deg : float
        Rotor-angle separation [deg] that counts as loss of synchronism.
    params : dict, optional
        Build-parameter overrides (not the fault's place: the contingencies set it).
    per_round : int
        Durations per contingency per round (1: bisection, the fewest runs; more: fewer rounds). The
        durations probed are those :func:`critical_clearing_time` probes with the same ``per_round``
        (``linspace(lo, hi, max(2, per_round))``, then ``per_round`` equally spaced inside the bracket), so the
        two agree also where stability is not monotone in the duration (a later swing can make a duration
        unstable below a stable one: the status then says "non-monotone").
    client : dask.distributed.Client, optional
        Split each round's batch over the cluster's workers (one batch per worker).
    store : path, optional
        A folder to keep each round's verdicts in (resumable with ``resume=True``).
    threads : int, optional
        Numba threads per batch.
    coarse_dt : float, optional
        First bracket every CCT on this coarser grid (an integer multiple of the scenario's step; the fault
        instant on it), then bisect on the scenario's grid from there. The coarse verdicts only guide: the
        bracket's two ends are always simulated on the scenario's grid (a coarse end found wrong sends the
        search back to ``lo`` or ``hi``). Fewer fine runs (about log2(coarse_dt / tol) + 1 per contingency
        instead of log2((hi − lo) / tol) + 2); where stability is not monotone the two searches may find
        different boundaries, as two ``per_round`` do.
    scan : int
        Once a contingency's bisection converges, probe the ``scan`` durations CCT − h·2^k, k = 0 .. scan − 1
        (h the grid step; the coarse grid with ``coarse_dt``; above ``lo``) and, should one be unstable, search
        on below it (and scan again below the new CCT). An instability window below the bisection's boundary
        (stability not monotone in the duration: a later swing) is then found when it is wider than the
        scan's spacing there, which grows away from the CCT. 0: no scan, the probes of
        :func:`critical_clearing_time`.
    progress : callable, optional
        ``progress(control, round, runs)`` after each round.

    Returns
    -------
    xarray.Dataset
        Over ``contingency`` (names ``"16-17@16"``): ``cct``, ``stable_max`` and ``unstable_min`` (the bracket)
        [s], ``group`` (the machines that separate at the shortest unstable duration), ``status`` (``ok``,
        ``islands: ...`` (not bisected), ``unstable at lo``, ``stable at hi``), ``runs``, ``sep_deg`` (largest
        separation of the longest stable duration), ``line``, ``fault_bus``; attributes: criterion, rounds,
        wall time.

    Examples
    --------
    >>> ds = screen("wscc9-classical", ["5-7@7"], tol=1e-3)
    >>> 0.15 < float(ds["cct"][0]) < 0.17, float(ds["unstable_min"][0] - ds["stable_max"][0]) <= 1e-3 + 1e-12
    (True, True)
    """
    t_start = time.perf_counter()
    spec = screening_scenario(scenario_or_case)
    defaults = spec.defaults
    missing = [k for k in NETWORK_KEYS if k not in defaults]
    if missing:
        raise ScreenError(f"screen: scenario {spec.id} is no network fault scenario (its build takes no "
                          f"{missing}); screen a scenario built on build_network_fault or a case "
                          f"{list(SHIPPED_CASES)}")
    source = scenario_or_case if isinstance(scenario_or_case, str) else spec.id
    controls = [next(iter(spec.cases))] if control is None else [control] if isinstance(control, str) else list(control)
    for c in controls:
        if c not in spec.cases:
            raise ScreenError(f"screen: control={c!r} is no case of {spec.id}; its cases are {list(spec.cases)}")
    params = dict(params or {})
    clash = sorted(set(params) & {"fault_bus", "trip_line", "clear_after", "case"})
    if clash:
        raise ScreenError(f"screen: params {clash} are set by the contingencies; leave them out")
    tol, horizon, limit = (_check_positive(k, v) for k, v in (("tol", tol), ("horizon", horizon),
                                                              ("limit_deg", limit_deg)))
    if not (isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and 0.0 <= lo < hi <= horizon):
        raise ScreenError(f"screen: need 0 <= lo < hi <= horizon, got lo={lo!r}, hi={hi!r}, horizon={horizon!r} [s]")
    if not isinstance(per_round, int) or isinstance(per_round, bool) or per_round < 1:
        raise ScreenError(f"screen: per_round={per_round!r} must be an integer >= 1")
    if not isinstance(scan, int) or isinstance(scan, bool) or scan < 0:
        raise ScreenError(f"screen: scan={scan!r} must be an integer >= 0 (durations probed below each CCT)")
    case = load_case(spec.case_params(controls[0], params)["case"])
    conts = contingencies_of(case, contingencies)
    fp = {"scenario": spec.id, "controls": controls, "contingencies": [c.name for c in conts], "tol": tol,
          "horizon": horizon, "lo": float(lo), "hi": float(hi), "limit_deg": limit, "per_round": per_round,
          "coarse_dt": coarse_dt, "scan": scan,
          "params": json.loads(json.dumps(params, sort_keys=True, default=str))}
    st = _Store(store, fp, resume)
    per = [_screen_control(source, c, params, conts, case, tol=tol, horizon=horizon, lo=lo, hi=hi,
                           limit=math.radians(limit), per_round=per_round, client=client, store=st, threads=threads,
                           progress=progress, coarse_dt=coarse_dt, scan=scan) for c in controls]
    ds = _dataset(per, controls, conts, control is not None and not isinstance(control, str), fp)
    ds.attrs.update(criterion=f"unstable: max rotor-angle separation > {limit:g}° within {horizon:g} s after the "
                              f"fault (or a diverged run); durations on the grid dt = {per[0]['dt']:g} s",
                    wall_s=time.perf_counter() - t_start, fingerprint=hashlib.sha256(
                        json.dumps(fp, sort_keys=True).encode()).hexdigest()[:16])
    if st.path is not None:
        tmp = st.path / f".result.nc.{os.getpid()}.tmp"
        ds.to_netcdf(tmp, engine="scipy")
        os.replace(tmp, st.path / "result.nc")
    return ds


def _dataset(per: list[dict], controls: list[str], conts: list[Contingency], stacked: bool, fp: dict):
    try:
        import xarray as xr
    except ImportError:
        raise ImportError("screening results are xarray Datasets: pip install 'slidingmode[io]'") from None
    names = [c.name for c in conts]
    keys = ("cct", "stable_max", "unstable_min", "group", "status", "runs", "sep_deg")
    units = {"cct": "s", "stable_max": "s", "unstable_min": "s", "sep_deg": "deg"}
    docs = {"cct": "critical clearing time: the longest fault duration found stable",
            "stable_max": "bracket: longest stable duration", "unstable_min": "bracket: shortest unstable duration",
            "group": "machines that separate (above the widest angle gap) at the shortest unstable duration",
            "status": "ok | islands: <parts> (not bisected) | unstable at lo | stable at hi [ (non-monotone: ...)]",
            "runs": "simulations of this contingency", "sep_deg": "largest separation at the longest stable duration"}

    def var(k, v):
        v = np.asarray(v, dtype=str) if k in ("group", "status") else np.asarray(v)
        return v, {"units": units.get(k, ""), "long_name": docs[k]}

    coords = {"contingency": names, "line": ("contingency", [c.line for c in conts]),
              "fault_bus": ("contingency", np.array([c.bus for c in conts]))}
    if stacked:
        data = {}
        for k in keys:
            v, a = var(k, np.stack([np.asarray(p[k]) for p in per]))
            data[k] = (("control", "contingency"), v, a)
        coords["control"] = controls
        ds = xr.Dataset(data, coords=coords)
        ds["rounds"] = ("control", np.array([p["rounds"] for p in per]))
        ds["search_wall_s"] = ("control", np.array([p["wall_s"] for p in per]))
    else:
        p = per[0]
        ds = xr.Dataset({k: (("contingency",), *var(k, p[k])) for k in keys}, coords=coords)
        ds.attrs.update(control=controls[0], rounds=p["rounds"], search_wall_s=p["wall_s"])
    ds.attrs.update(scenario=per[0]["spec"], dt=per[0]["dt"], t_fault=per[0]["t_fault"], tol=fp["tol"],
                    horizon=fp["horizon"], runs_now=int(sum(p["runs_now"] for p in per)))
    return ds


def describe_screening(ds) -> str:
    """The screening as a text table: per contingency the CCT [ms] (per control), the bracket and the group."""
    controls = list(ds["control"].values) if "control" in ds.dims else [ds.attrs.get("control", "")]
    cct = np.atleast_2d(ds["cct"].values)
    hi = np.atleast_2d(ds["unstable_min"].values)
    grp = np.atleast_2d(ds["group"].values)
    status = np.atleast_2d(ds["status"].values)
    head = f"{'contingency':<14}" + "".join(f"{str(c) + ' CCT [ms]':>20}" for c in controls) + "  separating group"
    lines = [f"{ds.attrs.get('scenario', '')}: {ds.attrs.get('criterion', '')}", head]
    for j, name in enumerate(ds["contingency"].values):
        if str(status[0, j]).startswith("islands"):
            lines.append(f"{name:<14}" + "".join(f"{'island':>20}" for _ in controls) + f"  {status[0, j]}")
            continue
        cells = []
        for k in range(len(controls)):
            if not np.isfinite(cct[k, j]):
                cells.append(f"{'< lo':>20}")
            elif np.isinf(hi[k, j]):
                cells.append(f"{'>= ' + format(1e3 * cct[k, j], '.1f'):>20}")
            else:
                cells.append(f"{1e3 * cct[k, j]:>11.1f} ({1e3 * (hi[k, j] - cct[k, j]):.1f})".rjust(20))
        lines.append(f"{name:<14}" + "".join(cells) + f"  {' / '.join(str(g) for g in grp[:, j])}")
    return "\n".join(lines)


def screening_figure(ds, *, title: str | None = None):
    """CCT per contingency, the controls side by side (bars; islanding contingencies marked, not drawn)."""
    import matplotlib.pyplot as plt

    controls = list(ds["control"].values) if "control" in ds.dims else [ds.attrs.get("control", "")]
    cct = np.atleast_2d(ds["cct"].values)
    hi = np.atleast_2d(ds["unstable_min"].values)
    status = np.atleast_2d(ds["status"].values)
    names = list(ds["contingency"].values)
    n = len(names)
    fig, ax = plt.subplots(figsize=(min(18.0, max(7.0, 0.16 * n * len(controls) + 2.0)), 4.6))
    width = 0.8 / len(controls)
    colours = {"open-loop": "0.5", "classical": "0.35", "hosm": "tab:blue", "avr-pss": "tab:purple"}
    x = np.arange(n)
    for k, c in enumerate(controls):
        v = np.where(np.isfinite(cct[k]), cct[k], 0.0)
        ax.bar(x + (k - (len(controls) - 1) / 2) * width, v * 1e3, width, label=str(c), color=colours.get(str(c)))
        above = np.isinf(hi[k]) & np.isfinite(cct[k])
        if above.any():
            ax.plot(x[above] + (k - (len(controls) - 1) / 2) * width, v[above] * 1e3, "^", color="k", ms=4)
    isl = np.array([str(s).startswith("islands") for s in status[0]])
    for j in np.flatnonzero(isl):
        ax.text(x[j], 2.0, "island", rotation=90, ha="center", va="bottom", fontsize=6, color="tab:red")
    ax.set_xticks(x, names, rotation=90, fontsize=6)
    ax.set_ylabel("critical clearing time [ms]")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, frameon=False, ncol=len(controls))
    ax.set_xlim(-0.7, n - 0.3)
    ax.set_title(title or f"{ds.attrs.get('scenario', '')}: CCT per contingency LINE@BUS (bolted fault at BUS, "
                          f"LINE opened; ▲ stable up to the search's hi)\n{ds.attrs.get('criterion', '')}", fontsize=8)
    fig.tight_layout()
    return fig
