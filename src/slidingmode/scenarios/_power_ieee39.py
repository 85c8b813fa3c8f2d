"""The IEEE 39-bus (New England) scenarios: instances of the network-generic builder (issue 21, part 3).

- ``ieee39-fault``: the one-axis 10-machine system, bolted three-phase fault at bus 16 at t = 1 s cleared
  after 0.1 s by opening line 16-17; decentralized HOSM excitation (the chapter's RED n = 2 + QC r = 3 per
  machine, α = 5, L = 500, Ts = 1 ms) beside the tuned AVR + PSS and the open loop (E_fd = E_fd*);
- ``ieee39-classical``: the classical model through the same fault at t = 0 (open loop), cross-checked against
  an independent integration of the swing equations (SciPy's DOP853 on :func:`slidingmode.power.electrical_power`).

Both start from the case's own power-flow equilibrium. The bands marked "[ref] of this implementation" are the
project's own reference values (measured here; no published trace of this variant of the case exists); the
others follow from the physics (synchronism, the QC law's E_fd bound, the exciter ceiling, energy balance).
docs: models/multimachine#ieee39.
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode.engine import Grid
from slidingmode.power import electrical_power
from slidingmode.results import SimResult
from slidingmode.scenarios._common import reference_run
from slidingmode.scenarios._power import (
    BASELINE_CASES,
    CLEAR_EVENT,
    FAULT_EVENT,
    PLANT,
    _band,
    _classical_energy_residual,
    _deltas,
    _law_checks,
    _sep_deg,
    _synchronism,
    field_voltage,
    network_builder,
    power_spec,
    with_reference_note,
)
from slidingmode.scenarios._power_figures import draw_network
from slidingmode.scenarios._power_tuning import EXCITER_CEILING
from slidingmode.scenarios._registry import Check

__all__ = ["build_ieee39_fault", "build_ieee39_classical", "IEEE39_FAULT", "IEEE39_CLASSICAL"]

_FAULT = dict(case="ieee39", fault_bus=16, trip_line="16-17", equilibrium="power-flow")

build_ieee39_fault = network_builder("build_ieee39_fault",
    """The one-axis IEEE 39-bus system through a fault at bus 16 cleared by opening 16-17 (t = 1 s, 0.1 s).

    :func:`~slidingmode.scenarios._power.build_network_fault` with ``case="ieee39"``, the power-flow
    equilibrium and the chapter's HOSM gains (α = 5 pu, L = 500 rad/s³, Ts = 1 ms, one loop per machine).
    """, **_FAULT, clear_after=0.1)

build_ieee39_classical = network_builder("build_ieee39_classical",
    """The classical IEEE 39-bus model through the fault at bus 16 (t = 0, 0.1 s), opening 16-17 (open loop).

    :func:`~slidingmode.scenarios._power.build_network_fault` with ``model="classical"``.
    """, **_FAULT, model="classical", controller="open-loop", t_fault=0.0, clear_after=0.1)

_BASE = dict(t_fault=1.0, clear_after=0.1, fault_bus=16, trip_line="16-17", trip_mode="full", fault_r=0.0,
             fault_x=0.0, equilibrium="power-flow", exciter_lag=0.0, case="ieee39", model="one-axis")
_NOTE = "[ref] of this implementation (ieee39-fault, measured at dt = 1e-4 s)"


def _first_swing(res: SimResult, until: float) -> tuple[float, float]:
    """(max separation [deg], its time [s]) from the fault to ``until``."""
    t, sep = res.time, _sep_deg(res)
    k = (t >= float(res.scenario.params["t_fault"])) & (t <= until)
    j = int(np.argmax(np.where(k, sep, -np.inf)))
    return float(sep[j]), float(t[j])


def _fault_checks(res: SimResult) -> list[Check]:
    sp = res.scenario.params
    t, T = res.time, res.time[-1]
    ctrl = sp["controller"]
    out = _law_checks(res, tau3_from=None)
    sep = _sep_deg(res)
    sep0 = float(sep[0])
    limits = sp.get("efd_limits")
    ours = reference_run(res, **_BASE) and {
        "hosm": reference_run(res, alpha=5.0, L=500.0, Ts=1e-3, discretization="euler", noise=0.0, efd_limits=None),
        "avr-pss": limits is not None and tuple(float(v) for v in limits) == EXCITER_CEILING,
        "open-loop": True}[ctrl]
    if ctrl == "avr-pss" and limits is not None:
        lo, hi = (float(v) for v in limits)
        efd = field_voltage(res)
        out += [Check("E_fd within the exciter ceiling: min", float(efd.min()), lo=lo - 1e-9, unit="pu",
                      note=f"the ceiling block's E_min = {lo:g} (Kundur Example 13.2)"),
                Check("E_fd within the exciter ceiling: max", float(efd.max()), hi=hi + 1e-9, unit="pu",
                      note=f"the ceiling block's E_max = {hi:g}")]
    if ctrl in ("hosm", "avr-pss") and T >= 2.0:
        out.append(_synchronism(res))
    if not ours:
        return out
    if ctrl in ("hosm", "avr-pss") and T >= 2.0:  # the first swing peaks at 1.52 s (AVR + PSS), 1.60 s (HOSM)
        peak, when = _first_swing(res, 2.0)
        ref = {"avr-pss": (76.25, 1.521), "hosm": (80.05, 1.604)}[ctrl]
        out += [_band("first-swing max separation", peak, ref[0], 0.5, "deg", f"{_NOTE}: {ref[0]:g}°"),
                _band("time of the first-swing maximum", when, ref[1], 0.02, "s", f"{_NOTE}: t ≈ {ref[1]:g} s")]
    if ctrl == "open-loop" and T >= 2.5:
        slip = np.flatnonzero(sep > 180.0)
        out.append(_band("open loop: pole slip (separation > 180°) at", t[slip[0]] if slip.size else math.inf,
                         2.27, 0.05, "s", f"{_NOTE}: G-group separates in the first swing, t ≈ 2.27 s"))
    if T >= 8.0:
        last = t >= T - 2.0
        if ctrl == "avr-pss":
            out += [Check("AVR+PSS damping: separation's peak-to-peak over the last 2 s", float(np.ptp(sep[last])),
                          hi=1.0, unit="deg", note=f"{_NOTE}: 0.11° at 8 s, 0.01° at 10 s (first swing +44°): "
                                                   "the stabilizer damps every swing mode"),
                    _band("AVR+PSS: post-fault separation (last 2 s mean)", float(sep[last].mean()), 39.70, 0.1,
                          "deg", f"{_NOTE}: ≈ 39.7°, the post-fault equilibrium (prefault {sep0:.2f}°)")]
        if ctrl == "hosm":
            e = np.abs(_deltas(res) - _deltas(res)[:, :1])[:, last].max()
            out += [_band("HOSM: separation held at the prefault value (last 2 s mean)", float(sep[last].mean()),
                          sep0, 1.0, "deg", f"σ_i = δ_i − δ_i* → 0 holds the prefault angles: {sep0:.2f}° "
                                            "(measured 31.5° at 10 s)"),
                    Check("HOSM: last 2 s max |δ_i − δ_i*|", float(e), hi=0.12, unit="rad",
                          note=f"{_NOTE}: 0.094 rad at 10 s, 0.076 at 15 s: the chapter's α = 5 converges slowly "
                               "on ten machines (E_fd at its bounds E_fd* ± α for most of the first seconds)"),
                    Check("HOSM: residual swing, separation's peak-to-peak over the last 2 s",
                          float(np.ptp(sep[last])), hi=12.5, unit="deg",
                          note=f"{_NOTE}: 12.0° at 8 s, 10.3° at 10 s, 8.7° at 15 s: decaying, slowly")]
    return out


def _swing_reference(res: SimResult) -> np.ndarray:
    """The classical swing equations integrated by SciPy (DOP853, rtol 1e-12) on the run's three networks.

    An implementation independent of the engine and the plant's kernel: P_e from
    :func:`slidingmode.power.electrical_power` (complex currents I = Y E e^{jδ}), one ``solve_ivp`` per
    network stage, sampled at the run's record times. Returns (n, t) rotor angles [rad].
    """
    from scipy.integrate import solve_ivp

    p = res.params[0]
    H, D, Pm, E = (np.asarray(p[f"{PLANT}.{f}"], dtype=float) for f in ("H", "D", "P_m", "E"))
    ws = float(p[f"{PLANT}.omega_s"])
    nets = [np.asarray(p[f"{PLANT}.G"]) + 1j * np.asarray(p[f"{PLANT}.B"])]
    times = [0.0]
    for ev in (FAULT_EVENT, CLEAR_EVENT):
        nets.append(np.asarray(p[f"{ev}.set.{PLANT}.G"]) + 1j * np.asarray(p[f"{ev}.set.{PLANT}.B"]))
        times.append(float(p[f"{ev}.at"]))
    n = H.size
    d0 = np.array([res[f"{PLANT}.x.delta{i + 1}"][0] for i in range(n)])
    w0 = np.array([res[f"{PLANT}.x.omega{i + 1}"][0] for i in range(n)])
    z = np.concatenate([d0, w0])
    t = res.time
    bounds = [*times, float(t[-1])]
    out = np.empty((n, t.size))
    for k, Y in enumerate(nets):
        a, b = bounds[k], bounds[k + 1]
        if b <= a:
            continue

        def f(_t, z, Y=Y):
            w = z[n:] - ws
            return np.concatenate([w, ws / (2 * H) * (Pm - D * w - electrical_power(Y, z[:n], E))])

        at = t[(t >= a - 1e-12) & (t <= b + 1e-12)] if k == len(nets) - 1 else t[(t >= a - 1e-12) & (t < b - 1e-12)]
        sol = solve_ivp(f, (a, b), z, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
        mask = np.isin(t, at)
        out[:, mask] = sol.sol(t[mask])[:n]
        z = sol.y[:, -1]
    return out


def _classical_checks(res: SimResult) -> list[Check]:
    sp = res.scenario.params
    T = res.time[-1]
    out = [_synchronism(res)]
    err = float(np.abs(_deltas(res) - _swing_reference(res)).max())
    out.append(Check("cross-check: max |δ − δ_SciPy|", err, hi=1e-7, unit="rad",
                     note="the engine (RK4, dt = 1e-4 s) against SciPy's DOP853 (rtol 1e-12) on the same three "
                          "networks, P_e from power.electrical_power: independent implementations agree"))
    if T >= float(sp["t_fault"]) + float(sp["clear_after"]) + 0.5 and np.all(
            np.asarray(res.params[0][f"{PLANT}.D"]) == 0):
        out.append(Check("post-fault energy balance (range)", _classical_energy_residual(res), hi=1e-6, unit="pu",
                         note="D = 0: kinetic + potential energy + transfer-conductance work is constant between "
                              "events (RK4; Simpson's rule on the 1 ms record)"))
    if reference_run(res, t_fault=0.0, clear_after=0.1, fault_bus=16, trip_line="16-17", trip_mode="full", fault_r=0.0,
                     fault_x=0.0, case="ieee39") and T >= 1.0:
        peak, when = _first_swing(res, 1.0)
        note = "[ref] of this implementation, the SciPy cross-check agreeing to 1e-10 rad"
        out += [_band("first-swing max separation", peak, 117.555, 0.01, "deg", f"{note}: 117.555°"),
                _band("time of the first-swing maximum", when, 0.758, 0.002, "s", f"{note}: t ≈ 0.758 s")]
    return out

#: the compiled loop against the NumPy reference: bang-bang E_fd moves the control trace by one ulp at a switch,
#: the plant state stays within these bounds (as wscc9-fault's)
_PLANT_ATOL = {f"{PLANT}.x.{v}{i}": a for v, a in (("delta", 1e-6), ("omega", 1e-4), ("Eq", 1e-5))
               for i in range(1, 11)}

IEEE39_FAULT = power_spec(
    id="ieee39-fault@v1",
    title="IEEE 39-bus one-axis, decentralized QC r=3 + RED n=2 excitation, fault at bus 16 cleared by 16-17",
    figure="beyond the chapter",
    equations=("18.17", "18.19", "18.20"),
    build=build_ieee39_fault,
    cases={"hosm": {}, **BASELINE_CASES},
    draw=draw_network,
    checks=with_reference_note(_fault_checks),
    quick_grid=Grid(dt=1e-4, T=2.5),
    reference_atol=_PLANT_ATOL,
)

IEEE39_CLASSICAL = power_spec(
    id="ieee39-classical@v1",
    title="IEEE 39-bus classical model, fault at bus 16 at t = 0 cleared after 0.1 s by 16-17 (open loop)",
    figure="cross-check",
    equations=("18.17",),
    build=build_ieee39_classical,
    cases={"open-loop": {}},
    draw=draw_network,
    checks=with_reference_note(_classical_checks),
    grid=Grid(dt=1e-4, T=4.0),
    quick_grid=Grid(dt=1e-4, T=1.0),
)
