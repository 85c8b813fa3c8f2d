"""Teleoperation sweeps as batches: ``teleop-delay`` (T in [0, 1.5] s) and ``teleop-mass`` (slave mass uncertainty).

Each case is ONE engine batch over one compiled loop: the channel's delays are parameters of its
Delay lines (``"channel.m2s.delay"``, ``"channel.s2m.delay"``, buffers sized for
:data:`~slidingmode.scenarios._teleop.MAX_DELAY`), the slave's true mass a parameter of its plant
(``"slave.plant.M"``; the controller keeps its model M_s = 7 kg). The figure of ``teleop-delay`` is
the tracking error vs delay of the 2-SMC scheme and of the PD baseline (issue 10).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from slidingmode.diagram import Diagram
from slidingmode.engine import Grid, SimConfig, simulate
from slidingmode.results import SimResult
from slidingmode.scenarios._registry import Check, family, horizon
from slidingmode.scenarios._teleop import (
    BOUNDS,
    MAX_DELAY,
    REFERENCE_ATOL,
    U_S,
    X_D,
    X_M,
    X_S,
    build_teleop,
    run_values,
    teleop_metrics,
)

__all__ = ["DELAYS", "SLAVE_MASSES", "SWEEP_CONFIG", "build_delay_sweep", "build_mass_sweep", "delay_sweep",
           "mass_sweep", "TELEOP_DELAY", "TELEOP_MASS"]

DELAYS = tuple(float(v) for v in np.round(np.linspace(0.0, MAX_DELAY, 64), 3))
"""64 delays from 0 to 1.5 s, whole milliseconds (so x_m(t − T) is a shift of the 1 ms recording)."""
SLAVE_MASSES = tuple(float(v) for v in np.round(7.0 * np.linspace(0.5, 2.0, 16), 4))
"""16 true slave masses from half to twice the controller's model M_s = 7 kg."""

SWEEP_CONFIG = SimConfig(record=(X_D, X_M, X_S, U_S), decimation=10)
"""What a sweep records: positions and u_s every 1 ms (x_m^d is x_m shifted by T; teleop_metrics)."""
SWEEP_AFTER = 2.0 + MAX_DELAY
"""Sweep metrics start 2 s after the latest first arrival, the same window for every run."""


def _values(name: str, values: Sequence[float], lo: float, hi: float, unit: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)) or np.any(v < lo) or np.any(v > hi):
        raise ValueError(f"{name}={values!r} [{unit}] must be a non-empty sequence of numbers in [{lo:g}, {hi:g}]")
    return v


def build_delay_sweep(*, delays: Sequence[float] = DELAYS, controller: str = "smc", environment: str = "free",
                      K_g: float = 500.0, Ts: float = 1e-4) -> tuple[Diagram, dict]:
    """:func:`~slidingmode.scenarios.build_teleop` with ``T1 = T2 = T`` batched over ``delays`` [s].

    The returned diagram's parameters carry the batch axis (``diagram.params``), so simulating it
    runs every delay in one batch. Other parameters as ``build_teleop``'s defaults.

    Examples
    --------
    >>> d, _ = build_delay_sweep(delays=(0.0, 0.1, 1.5))
    >>> d.params.batch_size, d.params["channel.s2m.delay"].tolist()
    (3, [0.0, 0.1, 1.5])
    """
    T = _values("delays", delays, 0.0, MAX_DELAY, "s")
    d, x0 = build_teleop(T=float(T[0]), controller=controller, environment=environment, K_g=K_g, Ts=Ts)
    d.params = d.params.with_values({"channel.m2s.delay": T, "channel.s2m.delay": T})
    return d, x0


def build_mass_sweep(*, masses: Sequence[float] = SLAVE_MASSES, controller: str = "smc",
                     environment: str = "free", T: float = 0.5, Ts: float = 1e-4) -> tuple[Diagram, dict]:
    """:func:`~slidingmode.scenarios.build_teleop` with the slave plant's true mass batched over ``masses`` [kg].

    The controller's model keeps M_s = 7 kg: each run is a mass uncertainty of ``M/7 − 1``.

    Examples
    --------
    >>> d, _ = build_mass_sweep(masses=(5.6, 8.4))
    >>> d.params["slave.plant.M"].tolist(), d.params["slave.ctrl.M_s"]
    ([5.6, 8.4], 7.0)
    """
    M = _values("masses", masses, 1e-3, 1e3, "kg")
    d, x0 = build_teleop(T=T, controller=controller, environment=environment, Ts=Ts)
    d.params = d.params.with_values({"slave.plant.M": M})
    return d, x0


def delay_sweep(delays: Sequence[float] = DELAYS, *, grid: Grid = Grid(dt=1e-4, T=30.0),
                config: SimConfig = SWEEP_CONFIG, **build) -> SimResult:
    """Simulate :func:`build_delay_sweep` as one batch (``build``: its other keyword arguments).

    Examples
    --------
    >>> res = delay_sweep((0.1, 0.4), grid=Grid(dt=1e-4, T=0.5))
    >>> res.batch_shape, [p["channel.m2s.delay"] for p in res.params]
    ((2,), [0.1, 0.4])
    """
    d, x0 = build_delay_sweep(delays=delays, **build)
    return simulate(d, x0, grid=grid, config=config)


def mass_sweep(masses: Sequence[float] = SLAVE_MASSES, *, grid: Grid = Grid(dt=1e-4, T=30.0),
               config: SimConfig = SWEEP_CONFIG, **build) -> SimResult:
    """Simulate :func:`build_mass_sweep` as one batch (``build``: its other keyword arguments)."""
    d, x0 = build_mass_sweep(masses=masses, **build)
    return simulate(d, x0, grid=grid, config=config)


# --------------------------------------------------------------------------- checks and figures
def _delay_checks(res: SimResult) -> list[Check]:
    """Claims over the whole delay sweep: the 2-SMC error does not depend on T; the PD lags at every T."""
    if not res.batch_shape:
        return []
    if res.time[-1] < 29.0:
        return [horizon(res, "the delay sweep's RMS claims (over T of x_s − K_p x_m^d, u_s)", 29.0)]
    m, ctrl = teleop_metrics(res, after=SWEEP_AFTER), res.scenario.params["controller"]
    rms = 1e3 * np.asarray(m["slave_rms"])
    if ctrl == "pd":
        return [Check("min over T of x_s − K_p x_m^d RMS", rms.min(), lo=15.0, unit="mm",
                      note="the PD slave lags the delayed master at every delay ([ref] 20.4 mm at T = 0.5 s)")]
    return [Check("max over T of x_s − K_p x_m^d RMS", rms.max(), hi=0.9, unit="mm",
                  note="docs: models/scenarios: 0.67 mm at T = 0.1, 0.5, 1.0 s, delay-independent"),
            Check("min over T of x_s − K_p x_m^d RMS", rms.min(), lo=0.45, unit="mm", note="same band"),
            Check("spread over T (max/min RMS)", rms.max() / rms.min(), hi=1.6, unit="-",
                  note="delay independence: within the chattering's own spread"),
            Check("max over T of u_s RMS", float(np.max(m["u_s_rms"])), lo=7.5, hi=10.0, unit="N",
                  note="[ref] 8.9 N at every delay")]


def _mass_checks(res: SimResult) -> list[Check]:
    """Claims over the mass sweep: robust to ±20 % (docs: models/scenarios variant), stable from half to twice M_s."""
    if not res.batch_shape:
        return []
    if res.time[-1] < 29.0:
        return [horizon(res, "the mass sweep's robustness claims", 29.0)]
    m = teleop_metrics(res, after=SWEEP_AFTER)
    rms = 1e3 * np.asarray(m["slave_rms"])
    ratio = run_values(res, "slave.plant.M") / run_values(res, "slave.ctrl.M_s")
    near = np.abs(ratio - 1.0) <= 0.2 + 1e-9
    out = [Check("runs that finished (of the sweep)", float(np.mean(res.status == "ok")), lo=1.0, unit="-",
                 note="no run diverges from half to twice the model's mass")]
    if near.any():
        out.append(Check("max x_s − K_p x_m^d RMS within ±20 % of M_s", rms[near].max(), hi=0.9, unit="mm",
                         note="[ref] 0.70 mm with the plant 20 % above the model"))
    out.append(Check("max x_s − K_p x_m^d RMS over the sweep", rms.max(), hi=3.0, unit="mm",
                     note="the 2-SMC absorbs the mismatch (M_s Ω̇ = −K_g Ω + (M − M_s)·ẍ_s)"))
    return out


def _draw_sweep(results, spec, *, key: str, xlabel: str, scale: float):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.0))
    first = next(iter(results.values()))
    after = SWEEP_AFTER if first.time[-1] > SWEEP_AFTER + 1.0 else 0.0  # a quick run: its whole horizon
    positive = False
    for i, (case, res) in enumerate(results.items()):
        x = run_values(res, key) * scale
        m = teleop_metrics(res, after=after)
        rms, peak = 1e3 * np.asarray(m["slave_rms"]), 1e3 * np.asarray(m["slave_max"])
        positive |= bool(np.any(rms > 0) or np.any(peak > 0))
        axes[0].plot(x, rms, "o-", ms=3, color=f"C{i}", label=f"{case}: RMS")
        axes[0].plot(x, peak, "--", lw=0.8, color=f"C{i}", label=f"{case}: max")
        axes[1].plot(x, m["u_s_rms"], "o-", ms=3, color=f"C{i}", label=case)
    if positive:  # errors span decades; a quick run's slave has not moved yet (all zero): a linear axis
        axes[0].set_yscale("log")
    axes[0].set_ylabel("x_s − K_p x_m^d [mm]", fontsize=9)
    axes[1].set_ylabel("u_s RMS [N]", fontsize=9)
    axes[1].set_xlabel(xlabel)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(f"{spec.id}: errors over t >= {after:g} s of "
                 f"{first.time[-1]:g} s runs, one batch per case", fontsize=10)
    fig.tight_layout()
    return fig


def _draw_delay(results, spec):
    return _draw_sweep(results, spec, key="channel.m2s.delay", xlabel="delay T1 = T2 = T [s]", scale=1.0)


def _draw_mass(results, spec):
    first = next(iter(results.values()))
    model = float(first.params[0]["slave.ctrl.M_s"])
    return _draw_sweep(results, spec, key="slave.plant.M", xlabel=f"true slave mass / model M_s = {model:g} kg",
                       scale=1.0 / model)


# CI runs the quick grid of every case through the NumPy reference too (≈ 0.26 ms per run and step): 20 ms
# keep a 64-run batch at a few seconds; the sweeps' claims need the full 30 s
_QUICK = Grid(dt=1e-4, T=0.02)

#: registers a teleoperation sweep: 30 s (quick 20 ms), one batch per case; tolerances as teleop-free's
#: (chattering loops) and its bounds
sweep_spec = family(grid=Grid(dt=1e-4, T=30.0), quick_grid=_QUICK, config=SWEEP_CONFIG, reference_atol=REFERENCE_ATOL,
                    bounds=BOUNDS)

TELEOP_DELAY = sweep_spec(
    id="teleop-delay@v1",
    title="tracking error vs channel delay T in [0, 1.5] s: 2-SMC impedance slave and PD baseline (batches)",
    figure="delay sweep",
    equations=("18.27", "18.36"),
    build=build_delay_sweep,
    cases={"smc": {}, "pd": {"controller": "pd"}},
    draw=_draw_delay,
    checks=_delay_checks,
)

TELEOP_MASS = sweep_spec(
    id="teleop-mass@v1",
    title="slave mass uncertainty: true mass from 0.5 to 2 times the controller's model (one batch)",
    figure="mass sweep",
    equations=("18.26", "18.36"),
    build=build_mass_sweep,
    cases={"smc": {}},
    draw=_draw_mass,
    checks=_mass_checks,
)
