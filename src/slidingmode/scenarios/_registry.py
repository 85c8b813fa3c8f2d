"""Registered scenarios: versioned specs that reproduce the chapter's figures."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from slidingmode.diagram import Diagram
from slidingmode.engine import Grid, SimConfig, simulate
from slidingmode.results import SimResult

__all__ = ["ScenarioSpec", "register", "get_scenario", "list_scenarios", "run_scenario"]


@dataclasses.dataclass(frozen=True)
class ScenarioSpec:
    """A named, versioned simulation that reproduces a figure of the chapter.

    Attributes
    ----------
    id : str
        ``"name@vN"``; changed numerics get a new version beside the old one.
    title, figure : str
        What it shows and which figure (e.g. ``"18.2"``) it reproduces.
    equations : tuple of str
        The chapter's equations it exercises (``"18.15"``, ...).
    build : callable
        ``build(**params) -> (Diagram, x0)``.
    params : dict
        The scenario's parameters (keyword arguments of ``build``), recorded in
        the result's metadata.
    grid, quick_grid : Grid
        Full and quick (CI) grids.
    config : SimConfig
        Integrator, recording and decimation.
    plot : tuple of str
        Signals drawn by ``slidingmode run``.
    checks : callable
        ``checks(result) -> dict[str, bool]``: the claims the scenario makes.
    seed : int
        Noise seed.
    reference_atol : dict of str to float
        For chattering loops, where one ulp at a sign switch moves the trace:
        the signals compared between the compiled and the reference backend and
        the absolute bound each must stay within (the documented bound). Empty:
        every recorded signal must agree to 1e-10 relative.
    """

    id: str
    title: str
    figure: str
    equations: tuple[str, ...]
    build: Callable[[], tuple[Diagram, dict[str, Any]]]
    grid: Grid
    quick_grid: Grid
    plot: tuple[str, ...]
    checks: Callable[[SimResult], dict[str, bool]]
    config: SimConfig = SimConfig()
    seed: int = 0
    params: dict = dataclasses.field(default_factory=dict)
    reference_atol: dict = dataclasses.field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.id.split("@")[0]


_REGISTRY: dict[str, ScenarioSpec] = {}


def register(spec: ScenarioSpec) -> ScenarioSpec:
    """Add ``spec`` to the registry (ids are unique)."""
    if "@v" not in spec.id:
        raise ValueError(f"ScenarioSpec: id={spec.id!r} must look like 'name@v1'")
    if spec.id in _REGISTRY:
        raise ValueError(f"scenario {spec.id!r} is already registered")
    _REGISTRY[spec.id] = spec
    return spec


def list_scenarios() -> list[ScenarioSpec]:
    """Every registered scenario, sorted by id."""
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def get_scenario(name: str) -> ScenarioSpec:
    """Look up ``"name@vN"`` or ``"name"`` (the latest version)."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    versions = [s for s in _REGISTRY.values() if s.name == name]
    if not versions:
        raise KeyError(f"unknown scenario {name!r}; known: {sorted(_REGISTRY)}")
    return max(versions, key=lambda s: int(s.id.split("@v")[1]))


def run_scenario(spec: ScenarioSpec, *, quick: bool = False, backend: str = "numba") -> SimResult:
    """Build and simulate ``spec`` on its full or quick grid."""
    diagram, x0 = spec.build(**spec.params)
    grid = spec.quick_grid if quick else spec.grid
    res = simulate(diagram, x0, grid=grid, config=spec.config, seed=spec.seed, backend=backend)
    res.meta["scenario"] = spec.id
    res.meta["scenario_params"] = dict(spec.params)
    return res
