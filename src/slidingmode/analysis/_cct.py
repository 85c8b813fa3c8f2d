"""Critical clearing time of a fault scenario, searched in parallel batches (beyond the chapter).

The scenario's ``build`` takes ``t_fault`` and ``clear_after`` and its diagram has
the events ``"fault"`` and ``"clear"`` (the power scenarios of
:mod:`slidingmode.scenarios._power`). One compiled diagram is simulated for a
whole bracket of fault durations at a time (the clearing event's time is a
batched parameter), so a round costs about one run per core; the bracket
shrinks by the number of durations per round + 1 each round.

Criterion: a run is **unstable** when the largest rotor-angle separation
between any two machines, max_t (max_i δ_i − min_i δ_i), exceeds
``limit_deg`` within ``horizon`` seconds after the fault (for one machine, the
separation from the infinite bus, |δ|), or when it diverges. Stability is
assumed monotone in the duration (a run found unstable bounds the search from
above); the answer is the longest duration found stable below the shortest
one found unstable, both on the simulation grid.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numba
import numpy as np

from slidingmode.blocks import ContinuousBlock
from slidingmode.engine import Grid, SimConfig, simulate
from slidingmode.power import rotor_angle_separation
from slidingmode.scenarios import ScenarioSpec, get_scenario

__all__ = ["CCTResult", "critical_clearing_time"]

FAULT, CLEAR = "fault", "clear"


@dataclasses.dataclass(frozen=True, eq=False)
class CCTResult:
    """The outcome of :func:`critical_clearing_time`.

    Attributes
    ----------
    cct : float
        The longest fault duration found stable [s] (NaN if even ``lo`` is unstable).
    bracket : (float, float)
        (longest stable, shortest unstable) duration found [s]; ``inf`` above if ``hi`` is stable.
    runs : int
        Simulations run.
    rounds : int
        Batches run (one compiled call each).
    wall_s : float
        Wall time of the search [s] (compilation included if it happened).
    scenario, case : str
    durations : ndarray
        Every duration simulated, in the order run [s].
    stable : ndarray of bool
        Its verdict.
    separation_deg : ndarray
        Its largest rotor-angle separation within the horizon [deg].
    criterion : str
    """

    cct: float
    bracket: tuple[float, float]
    runs: int
    rounds: int
    wall_s: float
    scenario: str
    case: str
    durations: np.ndarray
    stable: np.ndarray
    separation_deg: np.ndarray
    criterion: str

    def __repr__(self) -> str:
        return (f"CCTResult({self.scenario} {self.case}: cct = {self.cct:.6g} s, bracket {self.bracket}, "
                f"{self.runs} runs in {self.rounds} rounds, {self.wall_s:.3g} s)")


def _angle_signal(diagram) -> str:
    hits = [f"{path}.delta" for path, b in diagram.blocks.items()
            if isinstance(b, ContinuousBlock) and "delta" in b.outputs]
    if len(hits) != 1:
        raise ValueError(f"critical_clearing_time: the diagram needs exactly one plant with a 'delta' output "
                         f"(the rotor angles), found {hits}")
    return hits[0]


def critical_clearing_time(scenario: str | ScenarioSpec, *, case: str | None = None, lo: float = 0.0,
                           hi: float = 1.0, tol: float = 1e-4, horizon: float = 5.0, limit_deg: float = 180.0,
                           params: dict[str, Any] | None = None, per_round: int | None = None,
                           threads: int | None = None) -> CCTResult:
    """Critical clearing time of a fault scenario: the longest fault duration that keeps synchronism.

    Parameters
    ----------
    scenario : str or ScenarioSpec
        A fault scenario (``"wscc9-classical"``, ``"wscc9-fault"``, ``"smib-fault"``, ...).
    case : str, optional
        The case (controller) to use (default: the scenario's first case).
    lo, hi : float
        The search interval of fault durations [s].
    tol : float
        Bracket width to reach [s]; at least the scenario grid's step (clearing instants lie on the grid).
    horizon : float
        Seconds after the fault within which instability must show.
    limit_deg : float
        Rotor-angle separation [deg] that counts as loss of synchronism (module docstring).
    params : dict, optional
        Build-parameter overrides of the case (e.g. ``{"alpha": 10.0}``).
    per_round : int, optional
        Durations simulated per round (default 2 × the threads Numba uses).
    threads : int, optional
        Threads per batch (default: all Numba threads).

    Returns
    -------
    CCTResult

    Examples
    --------
    >>> r = critical_clearing_time("wscc9-classical", tol=1e-3)
    >>> r.bracket[1] - r.bracket[0] <= 1e-3 + 1e-12, 0.15 < r.cct < 0.25
    (True, True)
    """
    t_start = time.perf_counter()
    spec = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(spec, ScenarioSpec):
        raise TypeError(f"critical_clearing_time: scenario={scenario!r} must be a scenario id or a ScenarioSpec")
    case = next(iter(spec.cases)) if case is None else case
    defaults = spec.defaults
    for k in ("t_fault", "clear_after"):
        if k not in defaults:
            raise ValueError(f"critical_clearing_time: scenario {spec.id} has no build parameter {k!r} (a fault "
                             f"scenario takes t_fault and clear_after); it takes {sorted(defaults)}")
    dt = spec.grid.dt
    for name, v in (("tol", tol), ("horizon", horizon), ("limit_deg", limit_deg)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"critical_clearing_time: {name}={v!r} must be a finite number > 0")
    if tol < dt * (1 - 1e-9):
        raise ValueError(f"critical_clearing_time: tol={tol!r} s is below the grid step dt={dt!r} s of {spec.id} "
                         "(clearing instants lie on the grid)")
    if not (0.0 <= lo < hi <= horizon):
        raise ValueError(f"critical_clearing_time: need 0 <= lo < hi <= horizon, got lo={lo!r}, hi={hi!r}, "
                         f"horizon={horizon!r} [s]")
    k = per_round if per_round is not None else 2 * min(threads or numba.config.NUMBA_NUM_THREADS,
                                                        numba.config.NUMBA_NUM_THREADS)
    if not isinstance(k, int) or k < 2:
        raise ValueError(f"critical_clearing_time: per_round={per_round!r} must be an integer >= 2")
    bp = spec.case_params(case, params)
    diagram, x0 = spec.build(**{**bp, "clear_after": 0.0})
    events = {e.name for e in diagram.events}
    if not {FAULT, CLEAR} <= events:
        raise ValueError(f"critical_clearing_time: scenario {spec.id} must name its events {FAULT!r} and {CLEAR!r}, "
                         f"has {sorted(events)}")
    signal = _angle_signal(diagram)
    t_f = float(bp["t_fault"])
    n_steps = math.ceil((t_f + horizon) / dt - 1e-9)
    grid = Grid(dt=dt, T=n_steps * dt)
    dec = max(1, round(1e-3 / dt))  # angles at 1 ms are enough for the criterion
    config = SimConfig(integrator=spec.config.integrator, record=[signal], decimation=dec, threads=threads)
    on_grid = lambda d: np.unique(np.round(np.asarray(d, dtype=float) / dt).astype(np.int64))  # noqa: E731
    limit = math.radians(limit_deg)
    tried: dict[int, tuple[bool, float]] = {}
    order: list[int] = []
    rounds = 0

    def run(steps: np.ndarray) -> None:
        nonlocal rounds
        steps = np.array([s for s in steps.tolist() if s not in tried], dtype=np.int64)
        if steps.size == 0:
            return
        rounds += 1
        at = np.round(t_f / dt) * dt + steps * dt
        P = diagram.params.with_values({f"{CLEAR}.at": at})
        res = simulate(diagram, x0, grid=grid, params=P, config=config, seed=spec.seed)
        after = res.time >= t_f - 1e-12
        d = np.asarray(res[signal])
        d = d[..., None] if d.ndim == 2 else d  # (B, t, n)
        sep = rotor_angle_separation(d)[:, after].max(axis=1)
        ok = np.asarray(res.status).reshape(-1) == "ok"
        for s, sp_, good in zip(steps.tolist(), sep.tolist(), ok.tolist()):
            tried[s] = (bool(good and np.isfinite(sp_) and sp_ <= limit), float(sp_))
            order.append(s)

    lo_s, hi_s = int(round(lo / dt)), int(round(hi / dt))
    run(on_grid(np.linspace(lo_s, hi_s, k) * dt))
    while True:
        unstable = [s for s, (st, _) in tried.items() if not st]
        u = min(unstable) if unstable else None
        stable = [s for s, (st, _) in tried.items() if st and (u is None or s < u)]
        s_ = max(stable) if stable else None
        if u is None or s_ is None or (u - s_) * dt <= tol * (1 + 1e-9) or u - s_ <= 1:
            break
        inner = on_grid((s_ + (u - s_) * np.arange(1, k + 1) / (k + 1)) * dt)
        run(inner[(inner > s_) & (inner < u)])
    bracket = (s_ * dt if s_ is not None else math.nan, u * dt if u is not None else math.inf)
    criterion = (f"unstable: max rotor-angle separation > {limit_deg:g}° within {horizon:g} s after the fault "
                 f"(or a diverged run); durations on the grid dt = {dt:g} s")
    return CCTResult(bracket[0], bracket, len(order), rounds, time.perf_counter() - t_start, spec.id, case,
                     np.array(order, dtype=float) * dt, np.array([tried[s][0] for s in order]),
                     np.degrees([tried[s][1] for s in order]), criterion)
