"""Monte Carlo check of recommended gains: a batch of closed loops started across the box."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from slidingmode.blocks import OutputFeedback
from slidingmode.design._bounds import Bounds, Recommendation
from slidingmode.diagram import Diagram, DiagramParams
from slidingmode.engine import Grid, SimConfig, simulate
from slidingmode.results import SimResult
from slidingmode.scenarios import ScenarioSpec, get_scenario

__all__ = ["Verification", "verify"]

_MAX_SAMPLES = 4000  # recorded samples per run (the decimation follows)


@dataclasses.dataclass(frozen=True, eq=False)
class Verification:
    """Outcome of :func:`verify`.

    Attributes
    ----------
    converged : ndarray of bool, shape (n,)
        Run i finished (status ``"ok"``) with ``|σ| <= tol`` over the final window (every checked loop).
    fraction : float
        Fraction of converged runs.
    worst_sigma : float
        ``max |σ|`` over the final window, worst run (``inf`` if a run diverged).
    worst_x0 : Mapping
        The sampled initial values of that run.
    final_sigma : ndarray, shape (n,)
        Per run, ``max |σ|`` over the final window.
    x0 : Mapping
        ``{state key: ndarray (n,)}``: the sampled initial states.
    tol, window : float
        The convergence criterion: ``|σ| <= tol`` for ``t >= (1 - window) T``.
    sigma : tuple of str
        The signals that are the checked σ's (``block.port`` or ``block.port[i]``).
    controllers : tuple of str
        The checked output-feedback loops.
    result : SimResult
        The batch (σ and the controller output, decimated).
    gains : Mapping
        Diagram parameters that were set (``{"exc.ctrl.alpha": ..., ...}``).
    """

    converged: np.ndarray
    fraction: float
    worst_sigma: float
    worst_x0: Mapping
    final_sigma: np.ndarray
    x0: Mapping
    tol: float
    window: float
    sigma: tuple
    controllers: tuple
    result: SimResult
    gains: Mapping

    def __repr__(self) -> str:
        return (f"Verification({int(np.sum(self.converged))}/{self.converged.size} converged, "
                f"worst |σ| = {self.worst_sigma:.3g} (tol {self.tol:g}))")


def _target(target: Any, case: str | None, build_params: Mapping | None, grid: Grid | None, quick: bool):
    """(Diagram, x0, Grid, SimConfig integrator) from a scenario, a (Diagram, x0) pair or a Diagram."""
    if isinstance(target, (str, ScenarioSpec)):
        spec = get_scenario(target) if isinstance(target, str) else target
        case = next(iter(spec.cases)) if case is None else case
        diagram, x0 = spec.build(**spec.case_params(case, build_params))
        return diagram, dict(x0), grid or (spec.quick_grid if quick else spec.grid), spec.config.integrator
    if build_params:
        raise ValueError("verify: build_params apply to a scenario only")
    if isinstance(target, tuple) and len(target) == 2 and isinstance(target[0], Diagram):
        diagram, x0 = target
    elif isinstance(target, Diagram):
        diagram, x0 = target, {}
    else:
        raise TypeError(f"verify: target must be a scenario (name or ScenarioSpec), a Diagram or (Diagram, x0); "
                        f"got {type(target).__name__}")
    if grid is None:
        raise ValueError("verify: grid= is required for a diagram")
    return diagram, dict(x0 or {}), grid, "rk4"


def _loops(diagram: Diagram) -> list[str]:
    found = sorted(p for p, s in diagram.subsystems.items() if isinstance(s, OutputFeedback))
    if not found:
        raise ValueError("verify: the diagram has no output-feedback subsystem (slidingmode.blocks.output_feedback)")
    return found


def _width(diagram: Diagram, ref) -> int:
    return diagram.blocks[ref.block].outputs[ref.port]


def _gains_by_path(gains: Any, loops: list[str], checked: list[str]) -> dict[str, Any]:
    """``{loop path: Recommendation}``: one for the checked loop, or a mapping by path."""
    if gains is None:
        return {}
    if isinstance(gains, Mapping):
        unknown = sorted(set(gains) - set(loops))
        if unknown:
            raise KeyError(f"verify: gains for {unknown}, which are not output-feedback loops; loops: {loops}")
        for path, rec in gains.items():
            _check_gains(rec, f"gains[{path!r}]")
        return dict(gains)
    _check_gains(gains, "gains")
    if len(checked) != 1:
        raise ValueError(f"verify: one set of gains for {len(loops)} loops {loops}: pass controller=<path> or "
                         "gains={path: recommendation}")
    return {checked[0]: gains}


def _check_gains(rec: Any, what: str) -> None:
    """A :class:`Recommendation` (what :func:`recommend` returns), or the error naming what was given."""
    if not isinstance(rec, Recommendation):
        hint = " (a Bounds holds the box's constants, not gains: pass recommend(bounds))" if isinstance(rec, Bounds) \
            else ""
        raise TypeError(f"verify: {what} must be a Recommendation from recommend(...), got "
                        f"{type(rec).__name__} {rec!r:.60}{hint}")


def _controller(diagram: Diagram, path: str) -> str:
    found = _loops(diagram)
    if path not in found:
        raise ValueError(f"verify: controller={path!r} is not an output-feedback subsystem; found {found}")
    return path


def _state_keys(diagram: Diagram, box: Mapping) -> dict[str, tuple[str, int, float, float]]:
    """box key -> (block path, state index, lo, hi); a bare state name must be unique in the diagram."""
    owners: dict[str, list[str]] = {}
    for path, blk in diagram.blocks.items():
        for s in getattr(blk, "states", ()) or ():
            owners.setdefault(s, []).append(path)
    out = {}
    for key, rng in box.items():
        if not isinstance(key, str):
            key = getattr(key, "name", str(key))
        if ".x." in key:
            path, state = key.rsplit(".x.", 1)
        else:
            paths = owners.get(key, [])
            if len(paths) != 1:
                raise KeyError(f"verify: box state {key!r} is owned by {paths or 'no block'}; use 'block.x.state'")
            path, state = paths[0], key
        blk = diagram.blocks.get(path)
        if blk is None or state not in (blk.states or ()):
            raise KeyError(f"verify: box key {key!r}: no state {state!r} in block {path!r}")
        try:
            lo, hi = (float(v) for v in rng)
        except (TypeError, ValueError):
            raise ValueError(f"verify: box {key!r}={rng!r} must be a pair (lo, hi)") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"verify: box {key!r}=({lo}, {hi}) must be finite with lo <= hi")
        out[f"{path}.x.{state}"] = (path, blk.states.index(state), lo, hi)
    return out


def _component(v: np.ndarray, i: int) -> np.ndarray:
    """Component i of a recorded batch signal: (B, n_t) for width 1, (B, n_t, width) otherwise."""
    v = np.asarray(v)
    return v if v.ndim == 2 else v[..., i]


def verify(target: Any, box: Mapping[str, Sequence[float]], *, gains: Any = None, n: int = 64, seed: int = 0,
           grid: Grid | None = None, tol: float = 1e-3, window: float = 0.25, controller: str | None = None,
           case: str | None = None, build_params: Mapping | None = None, params: DiagramParams | None = None,
           quick: bool = False) -> Verification:
    """Run a batch of ``n`` closed loops from initial states drawn uniformly in the box.

    The output-feedback loops (differentiator + QC controller, eqs. 18.15-18.16) get the
    recommended ``alpha``, ``L``, ``beta``, ``lam`` and ``direction``; every differentiator starts
    at ``z = (σ(0), 0, ...)`` for each drawn state. A run converges when it finishes and
    ``|σ| <= tol`` over the final ``window`` fraction of the horizon, for every checked loop.

    Parameters
    ----------
    target : str, ScenarioSpec, Diagram or (Diagram, x0)
        A scenario (built with its defaults, the first case unless ``case``) or a closed loop
        with :class:`~slidingmode.blocks.OutputFeedback` subsystems.
    box : mapping
        ``{state: (lo, hi)}``: ``"block.x.state"`` keys, or bare state names that one block owns.
        Other states start from the target's ``x0`` (or the blocks' initial states).
    gains : Recommendation or mapping, optional
        From :func:`recommend`, for the checked loop; or ``{loop path: Recommendation}`` (default:
        the diagram's own gains).
    n : int
        Runs in the batch.
    seed : int
        Seed of the draw.
    grid : Grid, optional
        Default: the scenario's grid (``quick_grid`` with ``quick=True``); required for a diagram.
    tol, window : float
        Convergence: ``|σ| <= tol`` for ``t >= (1 - window) T`` (0 < window <= 1).
    controller : str, optional
        Path of the one loop to check (default: every loop).
    case, build_params : optional
        Scenario case and build overrides.
    params : DiagramParams, optional
        Diagram parameters to start from (default the diagram's).
    quick : bool
        Use the scenario's quick grid.

    Returns
    -------
    Verification
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"verify: n={n!r} must be an integer >= 1")
    if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
        raise ValueError(f"verify: tol={tol!r} must be a finite number > 0")
    if not (isinstance(window, (int, float)) and 0.0 < window <= 1.0):
        raise ValueError(f"verify: window={window!r} must be in (0, 1]")
    diagram, x0, grid, integrator = _target(target, case, build_params, grid, quick)
    loops = _loops(diagram)
    checked = loops if controller is None else [_controller(diagram, controller)]
    P = diagram.params if params is None else params
    setting: dict[str, Any] = {}
    for path, rec in _gains_by_path(gains, loops, checked).items():
        for attr, key in (("alpha", "ctrl.alpha"), ("direction", "ctrl.direction"), ("beta", "ctrl.beta"),
                          ("L", "diff.L"), ("lam", "diff.lam")):
            v = getattr(rec, attr, None)
            if v is not None and not (isinstance(v, tuple) and not v):
                setting[f"{path}.{key}"] = np.asarray(v, dtype=float) if isinstance(v, tuple) else float(v)
    if setting:
        P = P.with_values(setting)
    keys = _state_keys(diagram, box)
    rng = np.random.default_rng(seed)
    draws = {k: lo + (hi - lo) * rng.random(n) for k, (_, _, lo, hi) in keys.items()}
    runs_x0 = {k: v for k, v in x0.items()}
    for blk in {p for p, _, _, _ in keys.values()}:
        block = diagram.blocks[blk]
        if blk in x0:
            base = np.asarray(x0[blk], dtype=float)
        else:
            base = np.asarray(block.initial_state(block.params), dtype=float)
        for k in [k for k in runs_x0 if k.startswith(f"{blk}.x.")]:
            base = base.copy()
            base[..., block.states.index(k[len(blk) + 3:])] = runs_x0.pop(k)
        X = np.array(np.broadcast_to(base, (n,) + base.shape[-1:]))
        for k, (p, i, _, _) in keys.items():
            if p == blk:
                X[:, i] = draws[k]
        runs_x0[blk] = X
    refs = {q: diagram.connections[(f"{q}.diff", "f")] for q in loops}
    for q in loops:
        runs_x0.pop(f"{q}.diff", None)
    # σ and u of every output-feedback loop, in both calls: one compiled loop per diagram, whichever is checked
    record: list[str] = []
    for q in loops:
        record += [nm for nm in (f"{refs[q].block}.{refs[q].port}", f"{q}.u") if nm not in record]
    first = simulate(diagram, runs_x0, grid=Grid(dt=grid.dt, T=grid.dt), params=P,
                     config=SimConfig(integrator=integrator, record=record))
    for q in loops:  # every differentiator starts at z = (σ(0), 0, ...)
        s0 = _component(first[f"{refs[q].block}.{refs[q].port}"], refs[q].start)[:, 0]
        runs_x0.update(diagram.subsystems[q].x0(s0, within=q.rsplit(".", 1)[0] if "." in q else None))
    steps = int(round(grid.T / grid.dt))
    dec = max(1, steps // _MAX_SAMPLES)
    res = simulate(diagram, runs_x0, grid=grid, params=P,
                   config=SimConfig(integrator=integrator, record=record, decimation=dec))
    late = res.time >= (1.0 - window) * res.time[-1] - 1e-12
    final = np.zeros(n)
    for q in checked:
        s_q = _component(res[f"{refs[q].block}.{refs[q].port}"], refs[q].start)
        final = np.maximum(final, np.max(np.abs(s_q[:, late]), axis=1))
    ok = np.asarray(res.status == "ok").reshape(n)
    final = np.where(ok & np.isfinite(final), final, np.inf)
    converged = ok & (final <= tol)
    worst = int(np.argmax(final))
    sigma = tuple(f"{refs[q].block}.{refs[q].port}" + (f"[{refs[q].start}]" if refs[q].width < _width(diagram, refs[q])
                                                         else "") for q in checked)
    return Verification(converged=converged, fraction=float(np.mean(converged)), worst_sigma=float(final[worst]),
                        worst_x0=MappingProxyType({k: float(v[worst]) for k, v in draws.items()}),
                        final_sigma=final, x0=MappingProxyType(draws), tol=float(tol), window=float(window),
                        sigma=sigma, controllers=tuple(checked), result=res, gains=MappingProxyType(setting))
