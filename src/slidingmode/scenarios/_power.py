"""Power-system scenarios of section 18.2: SMIB and multi-machine networks, faults, excitation control.

docs: models/smib, models/multimachine, models/scenarios.

- ``smib-cl`` (Fig. 18.2): 6th-order SMIB, output-feedback QC r = 3 + RED n = 2 on δ, from δ* + 0.2 rad;
- ``smib-fault`` (Fig. 18.3): the same from the equilibrium through the three-phase fault of docs: models/smib#fault;
- ``wscc9-fault`` (Fig. 18.5): the one-axis WSCC system, one output-feedback excitation loop per
  machine (decentralized), bolted fault at bus 7 cleared by tripping line 5-7;
- ``wscc9-fault-noise``: the same with uniform noise on every measured rotor angle;
- ``wscc9-classical``: the classical model through A&F's fault (open-loop cross-check).

Every case records the rotor angles as ``"plant.delta"`` (one column per machine in the data's order,
rad). The multi-machine figures draw angles and speeds against the build parameter ``angle_reference``
(``"coi"``, the centre of inertia, by default; ``"G<k>"`` or ``"absolute"``); the checks name their own
reference (δ2 − δ1, or the reference-free separation max δ − min δ). The fault scenarios take
``t_fault`` and ``clear_after`` (fault duration, s); their events are named ``"fault"`` and ``"clear"``
(what :func:`slidingmode.analysis.critical_clearing_time` moves).
Cases beside the chapter's HOSM loop: ``open-loop`` (E_fd = E_fd*) and ``avr-pss`` (static exciter +
PSS tuned at the operating point, :mod:`slidingmode.scenarios._power_tuning`).

Checks: the general laws (E_fd within E_fd* ± α, settling, the τ³ law of r = 3) for every parameter
set; the [ref] numbers of docs: models/scenarios only where the run's parameters are the ones they were produced with.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from slidingmode.blocks import Constant, ConstantParams, Mux, Noise, NoiseParams, Sum, output_feedback
from slidingmode.diagram import Diagram, Event
from slidingmode.engine import Grid, SimConfig
from slidingmode.metrics import settling_time
from slidingmode.plants import (
    AVRPSS,
    SMIB6,
    WSCC9_EP1,
    ExciterLag,
    ExciterLagParams,
    FieldCeiling,
    FieldCeilingParams,
    SMIB6Params,
    classical_model,
    one_axis_model,
    smib6_equilibrium,
)
from slidingmode.power import (
    SHIPPED_CASES,
    angle_references,
    fault_sequence,
    load_case,
    power_flow,
    reduced_admittance,
    relative_angles,
    rotor_angle_separation,
    smib_thevenin,
)
from slidingmode.results import SimResult
from slidingmode.scenarios._common import check_choice, check_number, matches, near, reference_run, variant
from slidingmode.scenarios._figures import Panel, compare_cases
from slidingmode.scenarios._power_figures import event_times, mark_events
from slidingmode.scenarios._power_tuning import EXCITER_CEILING, tune_avr_pss
from slidingmode.scenarios._registry import Check, Skip, family
from slidingmode.scenarios._smib3 import machine_bounds

__all__ = ["build_smib_cl", "build_smib_fault", "build_network_fault", "build_wscc9_fault", "build_wscc9_fault_noise",
           "build_wscc9_classical", "SMIB_CL", "SMIB_FAULT", "WSCC9_FAULT", "WSCC9_FAULT_NOISE", "WSCC9_CLASSICAL",
           "CONTROLLERS", "FAULT_EVENT", "CLEAR_EVENT", "DELTA_SIGNAL", "exc_name", "field_voltage", "network_builder"]

CONTROLLERS = ("hosm", "open-loop", "avr-pss")
PLANT = "plant"
FAULT_EVENT, CLEAR_EVENT = "fault", "clear"
DELTA_SIGNAL = "plant.delta"
LAM, BETA = (2.0, 1.5, 1.1), (1.0, 2.0)  # RED n = 2 and QC r = 3 gains [ch] (docs: models/scenarios)
SMIB_DELTA = 0.744  # rad, the chapter's operating point
SETTLE_TOL = 0.01  # rad: |δ − δ*| that counts as settled (docs: models/scenarios)
TAU3_MU = 5e4  # rad/s³: last-2-s |δ − δ*| <= μ Ts³ + floor (measured μ ≈ 2.5e4 at 1 ms, 2.7e4 at 0.1 ms)
TAU3_FLOOR = 1e-7  # rad: what RK4 at h = 1e-4 s and round-off leave below the τ³ law


# -- building blocks -----------------------------------------------------------------------------------------------

@functools.lru_cache(maxsize=1)
def _tuned_smib():
    """The AVR + PSS tuned at the chapter's SMIB operating point (the plant's defaults, δ* = 0.744)."""
    plant = SMIB6(PLANT, SMIB6Params())
    x, efd = smib6_equilibrium(plant.params, delta=SMIB_DELTA)
    return tune_avr_pss(plant, x, np.array([efd]), power="Te", omega_s=plant.params.omega_s,
                        H=np.array([plant.params.H]))


def exc_name(n: int, i: int) -> str:
    """The excitation subsystem of machine i (0-based) of n: ``"exc"`` for a single machine, else ``"exc<i+1>"``."""
    return "exc" if n == 1 else f"exc{i + 1}"


def _excitation(plant, x: np.ndarray, efd: np.ndarray, delta_star: np.ndarray, *, controller: str, Ts: float,
                alpha: float, L: float, discretization: str, noise: float, efd_limits, exciter_lag: float,
                tuning=None) -> tuple[list, dict, dict]:
    """The excitation side of a loop: blocks, wires and initial states for n machines.

    ``hosm``: per machine i one output-feedback subsystem :func:`exc_name` (RED n = 2 + QC r = 3 on
    σ_i = δ_i − δ_i*, eqs. 18.19–18.20), E_fd,i = E_fd,i* + α Ψ_2,i (direction −1), stacked by the
    Mux ``cmd``; ``open-loop``: ``cmd`` is the constant E_fd*; ``avr-pss``: the tuned ``avr``.
    Then an optional exciter lag ``lag`` and ceiling ``field``; the last one drives ``plant.Efd``.
    """
    n = efd.size
    blocks, connect, x0 = [plant], {}, {PLANT: x}
    if controller == "open-loop":
        blocks.append(Constant("cmd", ConstantParams(value=efd)))
        src = "cmd.y"
    elif controller == "hosm":
        blocks += [Constant("ref", ConstantParams(value=delta_star)), Sum("sigma", signs="+-", width=n),
                   Mux("cmd", widths=(1,) * n)]
        connect["sigma.u1"] = "ref.y"
        if noise > 0:
            blocks.append(Noise("meas", NoiseParams(amplitude=noise), sample_period=Ts, width=n))
            connect |= {"meas.u": f"{PLANT}.delta", "sigma.u0": "meas.y"}
        else:
            connect["sigma.u0"] = f"{PLANT}.delta"
        for i in range(n):  # decentralized: one differentiator + controller per machine, local σ_i only
            exc = output_feedback(exc_name(n, i), 3, alpha=alpha, L=L, sample_period=Ts, direction=-1.0,
                                  u_ff=float(efd[i]), lam=LAM, beta=BETA, discretization=discretization)
            blocks.append(exc)
            connect |= {f"{exc.name}.sigma": f"sigma.y[{i}]", f"cmd.u{i}": f"{exc.name}.u"}
            x0 |= exc.x0(float(x[i] - delta_star[i]))
        src = "cmd.y"
    else:
        avr = AVRPSS("avr", tuning.params)
        blocks.append(avr)
        connect |= {"avr.Vt": f"{PLANT}.Vt", "avr.omega": f"{PLANT}.omega"}
        x0["avr"] = avr.initial_state(tuning.params)
        src = "avr.Efd"
    if exciter_lag > 0:
        blocks.append(ExciterLag("lag", ExciterLagParams(T_E=np.full(n, exciter_lag)), x_eq=efd))
        connect["lag.u"] = src
        src = "lag.Efd"
    if efd_limits is not None:
        lo, hi = _limits(efd_limits)
        blocks.append(FieldCeiling("field", FieldCeilingParams(E_min=np.full(n, lo), E_max=np.full(n, hi))))
        connect["field.u"] = src
        src = "field.Efd"
    connect[f"{PLANT}.Efd"] = src
    return blocks, connect, x0


def _limits(efd_limits) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in efd_limits)
    except (TypeError, ValueError):
        raise ValueError(f"efd_limits={efd_limits!r} must be None or a pair (E_min, E_max) [pu]") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"efd_limits={efd_limits!r} [pu] must be finite with E_min < E_max")
    return lo, hi


def _check_common(name: str, *, Ts, alpha, L, discretization, controller, noise=0.0, exciter_lag=0.0) -> None:
    check_choice(name, "controller", controller, CONTROLLERS)
    check_number(name, "Ts", Ts, lo=0.0, strict=True, unit="s")
    check_number(name, "alpha", alpha, lo=0.0, strict=True, unit="pu")
    check_number(name, "L", L, lo=0.0, strict=True, unit="rad/s³")
    check_number(name, "noise", noise, lo=0.0, unit="rad")
    check_number(name, "exciter_lag", exciter_lag, lo=0.0, unit="s")
    if discretization not in ("euler", "taylor", "implicit"):
        raise ValueError(f"{name}: discretization={discretization!r} must be 'euler', 'taylor' or 'implicit'")


def _fault_times(name: str, t_fault, clear_after) -> tuple[float, float]:
    t_f = check_number(name, "t_fault", t_fault, lo=0.0, unit="s")
    d = check_number(name, "clear_after", clear_after, lo=0.0, unit="s")
    return t_f, t_f + d


# -- SMIB ----------------------------------------------------------------------------------------------------------

def _smib(*, Ts, alpha, L, discretization, controller, kick, efd_limits, exciter_lag, events_of=None):
    plant = SMIB6(PLANT, SMIB6Params())
    x, efd = smib6_equilibrium(plant.params, delta=SMIB_DELTA)
    x0 = x.copy()
    x0[0] += kick
    tuning = _tuned_smib() if controller == "avr-pss" else None
    blocks, connect, init = _excitation(plant, x0, np.array([efd]), np.array([SMIB_DELTA]), controller=controller,
                                        Ts=Ts, alpha=alpha, L=L, discretization=discretization, noise=0.0,
                                        efd_limits=efd_limits, exciter_lag=exciter_lag, tuning=tuning)
    return Diagram(blocks, connect=connect, events=events_of() if events_of else ()), init


def build_smib_cl(*, Ts: float = 1e-3, alpha: float = 20.0, L: float = 200.0, discretization: str = "euler",
                  controller: str = "hosm", kick: float = 0.2, efd_limits: tuple | None = None,
                  exciter_lag: float = 0.0) -> tuple[Diagram, dict]:
    """Fig. 18.2: the 6th-order SMIB (eqs. 18.1–18.2) from δ* + ``kick`` under the chosen excitation.

    Parameters
    ----------
    Ts : float
        Sample period of the differentiator and the controller [s].
    alpha : float
        QC magnitude [pu]: E_fd within E_fd* ± alpha (docs: models/scenarios: 20).
    L : float
        Differentiator bound [rad/s³] (200 [ch]).
    discretization : str
        The differentiator's scheme (``"euler"``, the chapter's).
    controller : {"hosm", "open-loop", "avr-pss"}
    kick : float
        δ(0) − δ* [rad] from the equilibrium (0.2 [assumed]).
    efd_limits : (float, float), optional
        A field-voltage ceiling block (E_min, E_max) [pu] (the chapter has none).
    exciter_lag : float
        Exciter time constant T_E [s] (0: none; docs: models/limitations#item-2).
    """
    _check_common("build_smib_cl", Ts=Ts, alpha=alpha, L=L, discretization=discretization, controller=controller,
                  exciter_lag=exciter_lag)
    check_number("build_smib_cl", "kick", kick, unit="rad")
    return _smib(Ts=Ts, alpha=alpha, L=L, discretization=discretization, controller=controller,
                 kick=kick, efd_limits=efd_limits, exciter_lag=exciter_lag)


def build_smib_fault(*, Ts: float = 1e-3, alpha: float = 20.0, L: float = 200.0, discretization: str = "euler",
                     controller: str = "hosm", t_fault: float = 1.0, clear_after: float = 0.1,
                     fault_at: float = 0.0, fault_r: float = 0.0, fault_x: float = 0.0, trip: str = "line2",
                     efd_limits: tuple | None = None, exciter_lag: float = 0.0) -> tuple[Diagram, dict]:
    """Fig. 18.3: the SMIB from its equilibrium through the three-phase fault of docs: models/smib#fault.

    The parameters of :func:`build_smib_cl`, and:

    Parameters
    ----------
    t_fault : float
        Fault instant [s] (1.0 [assumed]).
    clear_after : float
        Fault duration [s] until ``trip`` is tripped (0.1 [assumed]).
    fault_at : float
        Fault position along line 2 from the HV bus, in [0, 1) (0: the sending end).
    fault_r, fault_x : float
        Fault impedance R_f + jX_f [pu] (0: bolted).
    trip : {"line2", "line1"}
        The line the breakers open at clearing.

    Each stage's Thevenin equivalent comes from :func:`slidingmode.power.smib_thevenin` (nodal reduction);
    the events ``fault`` and ``clear`` switch the plant's ``V_th``, ``theta_th``, ``R_th``, ``X_th``.
    """
    name = "build_smib_fault"
    _check_common(name, Ts=Ts, alpha=alpha, L=L, discretization=discretization, controller=controller,
                  exciter_lag=exciter_lag)
    t_f, t_c = _fault_times(name, t_fault, clear_after)
    zf = complex(check_number(name, "fault_r", fault_r, lo=0.0, unit="pu"),
                 check_number(name, "fault_x", fault_x, unit="pu"))
    stages = {s: smib_thevenin(s, fault_at=fault_at, fault_impedance=zf, trip=trip).as_params()
              for s in ("fault", "postfault")}

    def events():
        return [Event(FAULT_EVENT, at=t_f, set={f"{PLANT}.{k}": v for k, v in stages["fault"].items()}),
                Event(CLEAR_EVENT, at=t_c, set={f"{PLANT}.{k}": v for k, v in stages["postfault"].items()})]

    return _smib(Ts=Ts, alpha=alpha, L=L, discretization=discretization, controller=controller, kick=0.0,
                 efd_limits=efd_limits, exciter_lag=exciter_lag, events_of=events)


# -- multi-machine networks: one builder, the case a parameter ----------------------------------------------------

MACHINE_MODELS = ("one-axis", "classical")
EQUILIBRIA = ("power-flow", "chapter")


@functools.lru_cache(maxsize=32)
def _network_sequence(case_name: str, fault_bus: int, trip_line: str, trip_mode: str, fault_r: float,
                      fault_x: float):
    """The case and its prefault/fault/postfault reduced networks (cached: the CCT search rebuilds often)."""
    case = load_case(case_name)
    trip = None if trip_line == "none" else trip_line
    return case, fault_sequence(case, fault_bus=fault_bus, trip_line=trip, trip_mode=trip_mode,
                                fault_impedance=complex(fault_r, fault_x))


@functools.lru_cache(maxsize=8)
def _tuned_network(case_name: str, equilibrium: str):
    """The AVR + PSS tuned at the case's operating point (the prefault network: the same for every fault)."""
    case = load_case(case_name)
    pf = power_flow(case)
    plant, x, efd = _one_axis_plant(case, reduced_admittance(pf), pf, equilibrium)
    return tune_avr_pss(plant, x, efd, power="Pe", omega_s=plant.params.omega_s, H=plant.params.H)


def _one_axis_plant(case, prefault, pf, equilibrium: str):
    if equilibrium == "chapter":
        return one_axis_model(case, prefault, delta=WSCC9_EP1["delta"], Eq=WSCC9_EP1["Eq"])
    return one_axis_model(case, prefault, pf=pf)


def _network_events(seq, t_f: float, t_c: float) -> list[Event]:
    return [Event(FAULT_EVENT, at=t_f, set={f"{PLANT}.G": seq.fault.real, f"{PLANT}.B": seq.fault.imag}),
            Event(CLEAR_EVENT, at=t_c, set={f"{PLANT}.G": seq.postfault.real, f"{PLANT}.B": seq.postfault.imag})]


def _check_angle_reference(name: str, reference, n: int) -> None:
    if not isinstance(reference, str) or reference not in angle_references(n):
        raise ValueError(f"{name}: angle_reference={reference!r} must be one of {list(angle_references(n))} "
                         "(the figure's rotor angles: centre of inertia, a machine, or the synchronous frame)")


def _network_args(name: str, case_name, fault_bus, trip_line, trip_mode, fault_r, fault_x):
    if not isinstance(case_name, str) or case_name not in SHIPPED_CASES:
        raise ValueError(f"{name}: case={case_name!r} must be one of the shipped cases {list(SHIPPED_CASES)}")
    if not isinstance(fault_bus, int) or isinstance(fault_bus, bool):
        case = load_case(case_name)
        raise ValueError(f"{name}: fault_bus={fault_bus!r} must be a bus number (int) of case {case.name!r}, "
                         f"{case.bus_range}")
    if not isinstance(trip_line, str):
        raise ValueError(f"{name}: trip_line={trip_line!r} must be a string like '5-7' or 'none'")
    return (case_name, fault_bus, trip_line, trip_mode, check_number(name, "fault_r", fault_r, lo=0.0, unit="pu"),
            check_number(name, "fault_x", fault_x, unit="pu"))


def _build_network_fault(*, case: str = "wscc9", model: str = "one-axis", controller: str = "hosm",
                        Ts: float = 1e-3, alpha: float = 5.0, L: float = 500.0, discretization: str = "euler",
                        t_fault: float = 1.0, clear_after: float = 0.083, fault_bus: int = 7,
                        trip_line: str = "5-7", trip_mode: str = "full", fault_r: float = 0.0, fault_x: float = 0.0,
                        noise: float = 0.0, equilibrium: str = "power-flow", efd_limits: tuple | None = None,
                        exciter_lag: float = 0.0, angle_reference: str = "coi",
                        _name: str = "build_network_fault") -> tuple[Diagram, dict]:
    """A multi-machine network through a three-phase fault cleared by a line trip, under a chosen excitation.

    The one builder behind ``wscc9-fault``, ``wscc9-fault-noise``, ``wscc9-classical``, ``ieee39-fault`` and
    ``ieee39-classical``: every network-specific choice is a parameter.

    Parameters
    ----------
    case : str
        A shipped case (:data:`slidingmode.power.SHIPPED_CASES`: ``"wscc9"``, ``"ieee39"``).
    model : {"one-axis", "classical"}
        Eq. (18.17) per machine (flux decay, E_fd an input) or the classical model (constant E' behind X'_d,
        no excitation input: only ``controller="open-loop"``).
    controller : {"hosm", "open-loop", "avr-pss"}
        Per machine: the decentralized output-feedback loop (RED n = 2 + QC r = 3 on σ_i = δ_i − δ_i*),
        constant E_fd = E_fd*, or the static exciter + PSS tuned at the case's operating point.
    Ts, alpha, L, discretization, efd_limits, exciter_lag
        As :func:`build_smib_cl` (the HOSM loop's sample period [s], magnitude [pu], differentiator bound
        [rad/s³] and scheme; an exciter ceiling (E_min, E_max) [pu]; exciter time constant [s]).
    t_fault, clear_after : float
        Fault instant and duration [s].
    fault_bus : int
        Faulted bus (the case's numbering).
    trip_line : str
        Line tripped at clearing (``"5-7"``); ``"none"`` clears without a trip. A trip that islands the
        network is refused here, naming the parts (:func:`slidingmode.power.fault_sequence`).
    trip_mode : {"full", "AF"}
        What the trip removes: the series branch and both charging halves, or the series branch only.
    fault_r, fault_x : float
        Fault impedance [pu] (0: bolted).
    noise : float
        Bound of i.i.d. uniform noise on each measured δ_i [rad], sampled every Ts (HOSM only; 0: none).
    equilibrium : {"power-flow", "chapter"}
        The case's power-flow equilibrium, or (``wscc9`` one-axis only) the chapter's rounded EP1 with P_m and
        E_fd* made exact for it.
    angle_reference : str
        What the figure draws the rotor angles against (:func:`slidingmode.power.relative_angles`):
        ``"coi"`` (centre of inertia), ``"G1"`` .. ``"G<n>"`` or ``"absolute"``. Only the figure reads it.

    The reduced networks of the three stages come from :func:`slidingmode.power.fault_sequence`; the events
    ``fault`` and ``clear`` switch ``plant.G`` and ``plant.B`` (what
    :func:`slidingmode.analysis.critical_clearing_time` and :func:`slidingmode.analysis.screen` move).
    docs: models/multimachine#ieee39.
    """
    name = _name
    if model not in MACHINE_MODELS:
        raise ValueError(f"{name}: model={model!r} must be one of {list(MACHINE_MODELS)}")
    if equilibrium not in EQUILIBRIA:
        raise ValueError(f"{name}: equilibrium={equilibrium!r} must be 'chapter' or 'power-flow'")
    _check_common(name, Ts=Ts, alpha=alpha, L=L, discretization=discretization, controller=controller, noise=noise,
                  exciter_lag=exciter_lag)
    if model == "classical" and (controller != "open-loop" or equilibrium != "power-flow"):
        raise ValueError(f"{name}: model='classical' has no excitation input: it takes controller='open-loop' and "
                         f"equilibrium='power-flow' only, got controller={controller!r}, "
                         f"equilibrium={equilibrium!r}")
    if equilibrium == "chapter" and case != "wscc9":
        raise ValueError(f"{name}: equilibrium='chapter' is the WSCC 9-bus chapter's EP1; case {case!r} takes "
                         "equilibrium='power-flow'")
    t_f, t_c = _fault_times(name, t_fault, clear_after)
    try:
        net, seq = _network_sequence(*_network_args(name, case, fault_bus, trip_line, trip_mode, fault_r, fault_x))
    except ValueError as err:
        msg = str(err)
        raise ValueError(msg if msg.startswith(name) else f"{name}: {msg}") from None
    _check_angle_reference(name, angle_reference, net.n_machines)
    events = _network_events(seq, t_f, t_c)
    if model == "classical":
        plant, x = classical_model(net, seq.prefault, pf=seq.pf)
        return Diagram([plant], connect={}, events=events), {PLANT: x}
    plant, x, efd = _one_axis_plant(net, seq.prefault, seq.pf, equilibrium)
    tuning = _tuned_network(case, equilibrium) if controller == "avr-pss" else None
    blocks, connect, x0 = _excitation(plant, x, efd, x[:plant.n], controller=controller, Ts=Ts, alpha=alpha, L=L,
                                      discretization=discretization, noise=noise, efd_limits=efd_limits,
                                      exciter_lag=exciter_lag, tuning=tuning)
    return Diagram(blocks, connect=connect, events=events), x0


def network_builder(name: str, doc: str, **defaults):
    """:func:`build_network_fault` under ``name`` with a network's defaults (its errors name ``name``).

    The signature states the defaults a direct call uses (the registry reads a builder's defaults from it).

    Examples
    --------
    >>> build = network_builder("build_ieee39_weak", "The 39-bus network, fault at bus 4.", case="ieee39",
    ...                         fault_bus=4, trip_line="4-5")
    >>> import inspect
    >>> p = inspect.signature(build).parameters
    >>> build.__name__, p["case"].default, p["fault_bus"].default, p["trip_line"].default
    ('build_ieee39_weak', 'ieee39', 4, '4-5')
    """
    return variant(_build_network_fault, name, doc, _name=name, **defaults)


build_network_fault = network_builder("build_network_fault", _build_network_fault.__doc__)

build_wscc9_fault = network_builder("build_wscc9_fault",
    """Fig. 18.5: the one-axis WSCC 9-bus system (eq. 18.17) through a fault, decentralized excitation control.

    :func:`build_network_fault` with ``case="wscc9"`` and the chapter's choices (docs: models/scenarios): Ts = 1 ms,
    α = 5 pu [assumed], L = 500 [ch]; bolted fault at bus 7 (A&F numbering) at t = 1 s, cleared after 0.083 s
    (A&F's 5-cycle case [assumed timing]) by tripping line 5-7 (``trip_mode="full"``,
    docs: models/multimachine#reduction);
    ``equilibrium="chapter"``: the chapter's rounded EP1 (P_m and E_fd* made exact for it), ``"power-flow"``
    the power flow's full precision. ``angle_reference`` (default ``"coi"``) is read by the figure only; the
    checks name their own reference (δ2 − δ1; the separation max δ − min δ needs none).
    """, case="wscc9", equilibrium="chapter")

build_wscc9_fault_noise = network_builder("build_wscc9_fault_noise",
    """``wscc9-fault`` with uniform noise ±1e-3 rad on every measured δ_i (docs: models/scenarios).

    The parameters of :func:`build_wscc9_fault` (:func:`build_network_fault`), with ``noise = 1e-3``.
    """, case="wscc9", equilibrium="chapter", noise=1e-3)

build_wscc9_classical = network_builder("build_wscc9_classical",
    """The classical WSCC 9-bus model at the power flow's equilibrium through A&F's fault (no control).

    :func:`build_network_fault` with ``model="classical"`` (docs: models/scenarios: fault at bus 7 at t = 0 cleared
    after 0.083 s by tripping 5-7, ``full``).
    """, case="wscc9", model="classical", controller="open-loop", t_fault=0.0)

# -- metrics -------------------------------------------------------------------------------------------------------

def _deltas(res: SimResult) -> np.ndarray:
    """(n, t) rotor angles."""
    d = res[DELTA_SIGNAL]
    return d[None, :] if d.ndim == 1 else d.T


def _delta_star(res: SimResult) -> np.ndarray:
    d0 = _deltas(res)[:, 0]
    return d0 - float(res.scenario.params.get("kick", 0.0))


def _settling(t: np.ndarray, e: np.ndarray, tol: float = SETTLE_TOL) -> np.ndarray:
    """The time from which |e| <= tol holds to the end, shape (*batch,): :func:`~slidingmode.metrics.settling_time`
    with inf instead of NaN where it does not hold at the end (a check's lower bound, "settles slower", passes)."""
    ts = settling_time(t, e, band=tol)
    return np.where(np.isnan(ts), math.inf, ts)


def field_voltage(res: SimResult) -> np.ndarray:
    """The field voltage applied to the plant, (t,) or (t, n): the source of ``plant.Efd``."""
    src = res.meta["connections"][f"{PLANT}.Efd"].split("[")[0]
    return res[src]


def _efd_star(res: SimResult) -> np.ndarray:
    p = res.params[0]
    sp = res.scenario.params
    if sp["controller"] == "hosm":
        n = _deltas(res).shape[0]
        return np.array([float(p[f"{exc_name(n, i)}.ctrl.u_ff"]) for i in range(n)])
    if sp["controller"] == "open-loop":
        return np.atleast_1d(np.asarray(p["cmd.value"], dtype=float))
    return np.atleast_1d(np.asarray(p["avr.E_fd0"], dtype=float))


def _sep_deg(res: SimResult) -> np.ndarray:
    """Rotor-angle separation over time [deg]: the CCT's criterion (``power.rotor_angle_separation``)."""
    return np.degrees(rotor_angle_separation(_deltas(res).T))


def _synchronism(res: SimResult) -> Check:
    """Largest rotor-angle separation < 180° over the run, whatever the parameters (the CCT's criterion).

    When it is exceeded the note names the machines and the time, so a run that loses a machine says so.
    """
    sep = _sep_deg(res)
    d = _deltas(res)
    note = "synchronism: every machine within 180° of every other (the CCT criterion; max δ − min δ, no reference)"
    over = np.flatnonzero(sep >= 180.0)
    if over.size:
        k = int(over[0])
        lead, lag = int(np.argmax(d[:, k])), int(np.argmin(d[:, k]))
        note += f"; lost at t = {res.time[k]:.4g} s: machine {lead + 1} leads machine {lag + 1} by 180°"
    return Check("max rotor-angle separation", float(np.max(sep)), hi=180.0, unit="deg", note=note)


def _columns(v: np.ndarray) -> np.ndarray:
    """A signal as (t, n) columns, also for one machine."""
    return v[:, None] if v.ndim == 1 else v


def with_reference_note(checks):
    """``checks`` and, for a run with block parameters set by path, the :class:`Skip` that says why its
    reference values (the bands measured for the registered parameters) are left out."""
    @functools.wraps(checks)
    def wrapped(res: SimResult) -> list:
        out = list(checks(res))
        over = res.scenario.overrides
        if over:
            out.append(Skip("reference values ([ref] bands)", "they hold for the registered parameters; this run "
                            "sets " + ", ".join(f"{k}={v}" for k, v in over.items())))
        return out

    return wrapped


# -- checks --------------------------------------------------------------------------------------------------------

def _law_checks(res: SimResult, *, tau3_from: float | None) -> list[Check]:
    """Claims that follow from the parameters: E_fd bounds of the QC law, the τ³ law of r = 3."""
    sp = res.scenario.params
    out = []
    if sp["controller"] == "hosm" and sp.get("efd_limits") is None and not sp.get("exciter_lag"):
        alpha = float(sp["alpha"])
        dev = np.abs(_columns(field_voltage(res)) - _efd_star(res))
        out.append(Check("max |E_fd − E_fd*|", float(dev.max()), hi=alpha + 1e-9, unit="pu",
                         note=f"QC r = 3: |Ψ_2| <= 1, so E_fd within E_fd* ± alpha = {alpha:g}"))
    t, T = res.time, res.time[-1]
    if (tau3_from is not None and sp["controller"] == "hosm" and T >= tau3_from + 2.0
            and sp["discretization"] in ("euler", "taylor") and not sp.get("noise")):
        Ts = float(sp["Ts"])
        e = np.abs(_deltas(res) - _delta_star(res)[:, None])[:, t >= T - 2.0].max()
        out.append(Check("last 2 s max |δ − δ*|", float(e), hi=TAU3_MU * Ts**3 + TAU3_FLOOR, unit="rad",
                         note=f"τ³ law of r = 3 (Levant 2005): μ Ts³ + floor, μ = {TAU3_MU:g}, Ts = {Ts:g} s"))
    return out


def _band(name: str, value: float, ref: float, tol: float, unit: str, note: str) -> Check:
    return Check(name, float(value), lo=ref - tol, hi=ref + tol, unit=unit, note=note)


def _smib_cl_checks(res: SimResult) -> list[Check]:
    sp = res.scenario.params
    t, T = res.time, res.time[-1]
    d = _deltas(res)[0]
    e = np.abs(d - _delta_star(res)[0])
    out = _law_checks(res, tau3_from=2.0)
    ts = float(_settling(t, e))
    if sp["controller"] == "hosm" and T >= 3.0:
        out.append(Check(f"settling time |δ − δ*| < {SETTLE_TOL:g} rad", ts, hi=2.0 if T >= 4 else math.inf,
                         unit="s", note="finite-time convergence of the r = 3 sliding mode"))
    ref = reference_run(res, controller="hosm", alpha=20.0, L=200.0, kick=0.2, discretization="euler", efd_limits=None,
                        exciter_lag=0.0)
    if ref and near(sp["Ts"], 1e-3) and T >= 2.0:
        k = int(np.argmin(d))
        out += [_band("undershoot min δ", d[k], 0.7225, 0.003, "rad",
                      "docs: models/scenarios#smib-cl [ref]: 0.7225 rad"),
                _band("time of the undershoot", t[k], 0.70, 0.05, "s",
                      "docs: models/scenarios#smib-cl [ref]: t ≈ 0.70 s"),
                _band("settling time (reference)", ts, 1.0, 0.15, "s",
                      "docs: models/scenarios#smib-cl [ref]: |δ − δ*| < 0.01 rad after ≈ 1.0 s")]
        efd = field_voltage(res)
        out.append(Check("E_fd reaches both E_fd* ± 20", float(np.ptp(efd)), lo=2 * 20.0 - 1e-6, hi=2 * 20.0 + 1e-9,
                         unit="pu", note="docs: models/scenarios: E_fd bang-bang between E_fd* ± 20"))
    if sp["controller"] == "open-loop" and T >= 4.0:
        out.append(Check("open loop settles slower: settling time", ts, lo=3.0, unit="s",
                         note="[ref] 7.1 s: only the dampers and the flux decay damp the kick (HOSM ≈ 1.0 s)"))
    if sp["controller"] == "avr-pss" and T >= 4.0:
        out.append(Check("AVR+PSS settling time", ts, hi=6.0, unit="s",
                         note="[ref] of this implementation: the tuned stabilizer damps the swing (ζ ≈ 0.26)"))
    return out


def _smib_postfault_equilibrium(sp: dict) -> tuple[np.ndarray, float]:
    """The equilibrium at δ* on the post-fault network: what the controller must hold after clearing."""
    zf = complex(float(sp["fault_r"]), float(sp["fault_x"]))
    th = smib_thevenin("postfault", fault_at=sp["fault_at"], fault_impedance=zf, trip=sp["trip"])
    return smib6_equilibrium(SMIB6Params(**th.as_params()), delta=SMIB_DELTA)


def _smib_fault_checks(res: SimResult) -> list[Check]:
    sp = res.scenario.params
    t, T = res.time, res.time[-1]
    d = _deltas(res)[0]
    e = np.abs(d - SMIB_DELTA)
    out = _law_checks(res, tau3_from=float(sp["t_fault"]) + float(sp["clear_after"]) + 2.0)
    base = dict(t_fault=1.0, clear_after=0.1, fault_at=0.0, fault_r=0.0, fault_x=0.0, trip="line2",
                efd_limits=None, exciter_lag=0.0)
    after = t >= float(sp["t_fault"])
    if reference_run(res, controller="hosm", alpha=20.0, L=200.0, discretization="euler", **base) and T >= 4.0:
        k = int(np.argmax(d))
        back = t > t[k]
        kb = int(np.argmin(np.where(back, d, np.inf)))
        Ts = float(sp["Ts"])
        note = "docs: models/scenarios#smib-fault [ref]"
        if near(Ts, 1e-3) or near(Ts, 1e-4):
            out += [_band("first swing max δ", d[k], 1.153, 0.01, "rad", f"{note}: 1.153 rad"),
                    _band("time of the first swing", t[k], 1.23, 0.03, "s", f"{note}: t ≈ 1.23 s"),
                    _band("back-swing min δ", d[kb], 0.176, 0.01, "rad", f"{note}: 0.176 rad"),
                    _band("time of the back-swing", t[kb], 1.61, 0.03, "s", f"{note}: t ≈ 1.61 s"),
                    _band("settling time (reference)", _settling(t, e), 3.4, 0.25, "s",
                          f"{note}: |δ − δ*| < 0.01 rad after ≈ 3.4 s"),
                    _band("max |ω − ω_s|", np.abs(res[f"{PLANT}.omega"] - 377.0).max(), 4.1, 0.15, "rad/s",
                          f"{note}: ≈ 4.1 rad/s")]
            if T >= 6.0:
                x_post, efd_post = _smib_postfault_equilibrium(sp)
                if near(Ts, 1e-3) and near(res.meta["decimation"] * res.meta["dt"], Ts):  # one record per hold period
                    out.append(_band("post-fault mean E_fd (last 2 s)", field_voltage(res)[t >= T - 2.0].mean(),
                                     efd_post, 0.03, "pu", f"{note}: ≈ 2.32, the post-fault equilibrium's "
                                     f"E_fd* = {efd_post:.4f} that holds δ* on the weaker network (prefault 2.08)"))
                out.append(_band("post-fault E'_q (end)", res[f"{PLANT}.x.Eqp"][-1], x_post[2], 0.01, "pu",
                                 f"{note}: ≈ 1.53, the post-fault equilibrium's E'_q* = {x_post[2]:.4f} "
                                 "(prefault 1.33)"))
        elif near(Ts, 1e-2) and T >= 6.0:
            out.append(Check("Ts = 10 ms: last 2 s max |δ − δ*|", e[t >= T - 2.0].max(), lo=2e-3, hi=5e-2,
                             unit="rad", note=f"{note}: settles only to ≈ 1e-2 rad at Ts = 10 ms"))
    if reference_run(res, controller="open-loop", **base) and T >= 2.0:
        out.append(_band("open loop: first swing max δ", d[after].max(), 1.40, 0.02, "rad",
                         "docs: models/scenarios#smib-fault [ref]: 1.40 rad"))
        if T >= 10.0:
            late = t >= 5.0
            out += [_band("open loop: min δ over 5-10 s", d[late].min(), 0.733, 0.01, "rad",
                          "docs: models/scenarios [ref]: lightly damped oscillation between 0.73 and 1.05 rad"),
                    _band("open loop: max δ over 5-10 s", d[late].max(), 1.047, 0.01, "rad",
                          "docs: models/scenarios [ref]: lightly damped oscillation between 0.73 and 1.05 rad")]
    if sp["controller"] == "avr-pss" and T >= 6.0:
        out.append(Check("AVR+PSS: stable (max δ)", d.max(), hi=math.pi, unit="rad",
                         note="[ref] of this implementation: first swing survives, the stabilizer damps it"))
    return out


def _wscc9_fault_checks(res: SimResult) -> list[Check]:
    sp = res.scenario.params
    t, T = res.time, res.time[-1]
    d = _deltas(res)
    ds = _delta_star(res)
    e = np.abs(d - ds[:, None])
    d21 = np.degrees(d[1] - d[0])
    t_c = float(sp["t_fault"]) + float(sp["clear_after"])
    out = _law_checks(res, tau3_from=None)
    base = dict(t_fault=1.0, clear_after=0.083, fault_bus=7, trip_line="5-7", trip_mode="full", fault_r=0.0,
                fault_x=0.0, equilibrium="chapter", efd_limits=None, exciter_lag=0.0, discretization="euler",
                L=500.0)
    note = "docs: models/scenarios#wscc9-fault [ref]"
    hosm_ref = reference_run(res, controller="hosm", **base)
    if hosm_ref and not sp["noise"] and T >= 1.5:  # the first swing peaks at 1.37 s
        k = int(np.argmax(d21))
        if matches(sp, alpha=5.0, Ts=1e-3):
            out += [_band("peak δ2 − δ1", d21[k], 69.6, 0.5, "deg", f"{note}: 69.6°"),
                    _band("time of the peak δ2 − δ1", t[k], 1.37, 0.03, "s", f"{note}: t ≈ 1.37 s")]
            if T >= 8.0:  # the E_fd range and the settling are properties of the whole run
                efd = field_voltage(res)
                out += [_band("min E_fd", efd.min(), -3.9, 0.15, "pu", f"{note}: E_fd within [−3.9, 6.3]"),
                        _band("max E_fd", efd.max(), 6.3, 0.15, "pu", f"{note}: E_fd within [−3.9, 6.3]")]
                ts = _settling(t, e)
                out += [Check("first settling time |δ_i − δ_i*| < 0.01", float(ts.min()), lo=3.2, unit="s",
                              note=f"{note}: settled after 3.5-5.1 s"),
                        Check("last settling time |δ_i − δ_i*| < 0.01", float(ts.max()), hi=5.4, unit="s",
                              note=f"{note}: settled after 3.5-5.1 s")]
                last = e[:, t >= T - 2.0].max(axis=1)
                for i, hi in enumerate((1.5e-2, 3e-4, 2e-4)):
                    out.append(Check(f"last 2 s max |δ{i + 1} − δ{i + 1}*|", last[i], hi=hi, unit="rad",
                                     note=f"{note}: (7e-3, 1.2e-4, 6e-5) at Ts = 1 ms"))
                for i, v in enumerate((0.86, 1.37, 1.18)):
                    out.append(_band(f"post-fault E'_q{i + 1} (end)", res[f"{PLANT}.x.Eq{i + 1}"][-1], v, 0.05, "pu",
                                     f"{note}: ≈ (0.86, 1.37, 1.18), the values that hold δ* post-fault"))
        if matches(sp, alpha=5.0, Ts=1e-4) and T >= 8.0:
            out.append(Check("Ts = 0.1 ms: last 2 s max |δ_i − δ_i*|", e[:, t >= T - 2.0].max(), hi=2e-5, unit="rad",
                             note=f"{note}: <= 2e-5 at Ts = 0.1 ms"))
        if matches(sp, alpha=10.0, Ts=1e-3):
            out.append(_band("alpha 10: peak δ2 − δ1", d21[k], 56.0, 1.0, "deg", f"{note}: alpha 10, 56°"))
            if T >= 5.0:
                out.append(Check("alpha 10: last settling time", float(_settling(t, e).max()), hi=3.6,
                                 unit="s", note=f"{note}: alpha 10 settled by 3.4 s"))
        if matches(sp, alpha=2.0, Ts=1e-3) and T >= 10.0:
            out.append(Check("alpha 2: last 2 s max |δ_i − δ_i*|", e[:, t >= T - 2.0].max(), lo=SETTLE_TOL,
                             unit="rad", note=f"{note}: alpha 2 not settled in 10 s"))
    if hosm_ref and matches(sp, noise=1e-3, alpha=5.0, Ts=1e-3) and T >= 2.0:
        nn = "docs: models/scenarios#wscc9-fault-noise"
        out.append(Check("noise: peak δ2 − δ1", d21.max(), lo=65.0, hi=78.0, unit="deg",
                         note=f"{nn} [ref]: ≈ 74° (one noise realization; 67.5-73.6° over seeds 0-15 here)"))
        if T >= 8.0:
            out.append(Check("noise: last 2 s max |δ_i − δ_i*|", e[:, t >= T - 2.0].max(), hi=0.05, unit="rad",
                             note=f"{nn}: <= 0.035 rad for its realization; 0.017-0.047 over seeds 0-15 here "
                                  "(the noise law of docs: models/differentiators#accuracy, ≈ 35-50 ε)"))
    open_base = {k: v for k, v in base.items() if k not in ("discretization", "L")}
    if reference_run(res, controller="open-loop", **open_base):
        if T >= 1.2:
            kc = int(np.searchsorted(t, t_c - 1e-9))
            out.append(_band("open loop: E'_q2 at clearing", res[f"{PLANT}.x.Eq2"][kc], 0.994, 0.003, "pu",
                             f"{note}: E'_q2 falls from 1.050 to 0.994 during the 83 ms fault"))
        if T >= 3.1:
            out += [_band("open loop: δ2 − δ1 at t = 1.5 s", d21[np.searchsorted(t, 1.5 - 1e-9)], 103.0, 2.0, "deg",
                          f"{note}: ≈ 103° (t ≈ 1.5 s)"),
                    _band("open loop: δ2 − δ1 at t = 3 s", d21[np.searchsorted(t, 3.0 - 1e-9)], 109.0, 2.0, "deg",
                          f"{note}: ≈ 109° (t ≈ 3 s)")]
        if T >= 6.0:
            slip = np.flatnonzero(_sep_deg(res) > 180.0)
            out.append(_band("open loop: pole slip (separation > 180°) at", t[slip[0]] if slip.size else math.inf,
                             4.5, 0.5, "s", f"{note}: loses synchronism, slips a pole near t ≈ 4.5 s"))
    if sp["controller"] == "avr-pss" and T >= 6.0:
        out.append(Check("AVR+PSS: max rotor-angle separation", _sep_deg(res).max(), hi=180.0, unit="deg",
                         note="[ref] of this implementation: the tuned AVR+PSS keeps synchronism"))
    return out


def _classical_energy_residual(res: SimResult) -> float:
    """Post-fault energy balance of the undamped classical model: KE + PE + conductance work, its range [pu·s]."""
    from scipy.integrate import cumulative_simpson

    sp = res.scenario.params
    p = res.params[0]
    t = res.time
    t_c = float(sp["t_fault"]) + float(sp["clear_after"])
    k = t >= t_c - 1e-12
    H, Pm, E = (np.asarray(p[f"{PLANT}.{f}"], dtype=float) for f in ("H", "P_m", "E"))
    G = np.asarray(p[f"{CLEAR_EVENT}.set.{PLANT}.G"], dtype=float)
    B = np.asarray(p[f"{CLEAR_EVENT}.set.{PLANT}.B"], dtype=float)
    ws = float(p[f"{PLANT}.omega_s"])
    n = H.size
    d = np.array([res[f"{PLANT}.x.delta{i + 1}"][k] for i in range(n)])
    w = np.array([res[f"{PLANT}.x.omega{i + 1}"][k] for i in range(n)]) - ws
    V = 0.5 * np.sum((2 * H / ws)[:, None] * w**2, axis=0) - np.sum((Pm - E**2 * np.diag(G))[:, None] * d, axis=0)
    for i in range(n):
        for j in range(i + 1, n):
            V -= E[i] * E[j] * B[i, j] * np.cos(d[i] - d[j])
            f = E[i] * E[j] * G[i, j] * np.cos(d[i] - d[j]) * (w[i] + w[j])
            V += cumulative_simpson(f, x=t[k], initial=0.0)
    return float(np.ptp(V))


def _classical_checks(res: SimResult) -> list[Check]:
    sp = res.scenario.params
    T = res.time[-1]
    d = _deltas(res)
    out = []
    if T >= 1.0 and reference_run(res, t_fault=0.0, clear_after=0.083, fault_bus=7, trip_line="5-7", trip_mode="full",
                                  fault_r=0.0, fault_x=0.0):
        note = "docs: models/scenarios#wscc9-classical [verified]; ANDES GENCLS 85.527°, 60.735°"
        out.append(_band("peak δ2 − δ1", np.degrees(d[1] - d[0]).max(), 85.53, 0.05, "deg", f"{note}: 85.53°"))
        if T >= 4.0:  # δ3 − δ1 peaks in a later swing: the 4 s horizon of the reference values
            out.append(_band("peak δ3 − δ1", np.degrees(d[2] - d[0]).max(), 60.73, 0.05, "deg", f"{note}: 60.73°"))
    out.append(_synchronism(res))
    if T >= float(sp["t_fault"]) + float(sp["clear_after"]) + 0.5:
        if np.all(np.asarray(res.params[0][f"{PLANT}.D"]) == 0):
            out.append(Check("post-fault energy balance (range)", _classical_energy_residual(res), hi=1e-6,
                             unit="pu", note="D = 0: kinetic + potential energy + transfer-conductance work is "
                                             "constant between events (RK4; Simpson's rule on the 1 ms record)"))
    return out


# -- figures -------------------------------------------------------------------------------------------------------

def _labels(results):
    labels, styles = {}, {}
    for case, res in results.items():
        sp = res.scenario.params
        if sp.get("model") == "classical":
            labels[case], styles[case] = f"{case} (classical model, constant E')", {"color": "0.45", "lw": 0.9}
        elif sp.get("controller") == "open-loop":
            labels[case], styles[case] = f"{case} (E_fd = E_fd*)", {"color": "0.45", "lw": 0.9}
        elif sp.get("controller") == "avr-pss":
            labels[case], styles[case] = f"{case} (static exciter + PSS, tuned)", {"color": "tab:purple", "lw": 0.9}
        elif "Ts" in sp:
            labels[case] = f"{case} (Ts = {sp['Ts'] * 1e3:g} ms, α = {sp['alpha']:g})"
    return labels, styles


def _draw_smib(results, spec):
    first = next(iter(results.values()))
    ws = float(first.params[0][f"{PLANT}.omega_s"])
    labels, styles = _labels(results)
    panels = [Panel("δ [rad]", lambda r: r[DELTA_SIGNAL], reference=lambda r: SMIB_DELTA),
              Panel("ω − ω_s [rad/s]", lambda r: r[f"{PLANT}.omega"] - ws),
              Panel("E'_q [pu]", lambda r: r[f"{PLANT}.x.Eqp"]),
              Panel("E_fd [pu]", field_voltage),
              Panel("|δ − δ*| [rad]", lambda r: np.abs(r[DELTA_SIGNAL] - SMIB_DELTA), log=True)]
    return compare_cases(results, panels, labels=labels, styles=styles,
                         title=f"{first.scenario.id}: {spec.title} (cf. Fig. {spec.figure})")


def _angle_reference(results) -> str:
    """The cases' common ``angle_reference`` (scenario parameter; ``"absolute"`` for builders without one)."""
    refs = {res.scenario.params.get("angle_reference", "absolute") for res in results.values()}
    if len(refs) > 1:
        raise ValueError(f"the cases of one figure need one angle_reference; got {sorted(refs)}")
    return refs.pop()


def _relative_label(sym: str, ref: str) -> str:
    """``δ_i − δ_COI``, ``f_i − f_2`` or, against the synchronous frame, ``δ_i`` and ``f_i − f_0``."""
    if ref == "absolute":
        return "δ_i" if sym == "δ" else f"{sym}_i − {sym}_{'s' if sym == 'ω' else '0'}"
    return f"{sym}_i − {sym}_{'COI' if ref == 'coi' else ref[1:]}"


def _relative(res: SimResult, what: str) -> np.ndarray:
    """(n, t) rotor angles [rad] or speeds [rad/s] against the run's ``angle_reference``.

    Speeds follow the angles (ω_i − ω_ref is the rate of δ_i − δ_ref); ``"absolute"`` draws ω_i − ω_s.
    """
    ref = res.scenario.params.get("angle_reference", "absolute")
    n = _deltas(res).shape[0]
    p = res.params[0]
    v = _deltas(res) if what == "delta" else np.array([res[f"{PLANT}.x.omega{i + 1}"] for i in range(n)])
    if ref == "absolute" and what == "omega":
        return v - float(p[f"{PLANT}.omega_s"])
    return relative_angles(v.T, ref, H=np.atleast_1d(np.asarray(p[f"{PLANT}.H"], dtype=float))).T


def _draw_multi(results, spec):
    """Rows δ_i and ω_i (against the cases' ``angle_reference``), E'_q,i, E_fd,i; one column per machine."""
    import matplotlib.pyplot as plt

    first = next(iter(results.values()))
    n = _deltas(first).shape[0]
    classical = f"{PLANT}.x.Eq1" not in first
    ref = _angle_reference(results)
    rows = [(f"{_relative_label('δ', ref)} [rad]", lambda r, i: _relative(r, "delta")[i]),
            (f"{_relative_label('f', ref)} [Hz]", lambda r, i: _relative(r, "omega")[i] / (2 * math.pi))]
    if not classical:
        rows += [("E'_q,i [pu]", lambda r, i: r[f"{PLANT}.x.Eq{i + 1}"]),
                 ("E_fd,i [pu]", lambda r, i: _columns(field_voltage(r))[:, i])]
    labels, styles = _labels(results)
    fig, axes = plt.subplots(len(rows), n, sharex=True, figsize=(4.0 * n, 2.1 * len(rows) + 1.0), squeeze=False)
    handles = {}
    for r_i, (label, fn) in enumerate(rows):
        for i in range(n):
            ax = axes[r_i, i]
            for k, (case, res) in enumerate(results.items()):
                style = {"lw": 0.8, "zorder": 3 - 0.1 * k, **styles.get(case, {})}
                (line,) = ax.plot(res.time, fn(res, i), label=labels.get(case, case), **style)
                handles.setdefault(case, line)
            bounded = [fn(res, i) for res in results.values() if _sep_deg(res).max() < 180.0]
            if r_i < 2 and bounded and len(bounded) < len(results):  # a case that loses synchronism runs away:
                lo = min(float(np.min(v)) for v in bounded)  # keep the axes on the cases that do not
                hi = max(float(np.max(v)) for v in bounded)
                pad = 0.1 * (hi - lo) + 1e-9
                ax.set_ylim(lo - pad, hi + pad)
            mark_events(ax, event_times(first), label=r_i == 0)  # fault and clearing instants
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_ylabel(label, fontsize=9)
            if r_i == 0:
                ax.set_title(f"G{i + 1}", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    fig.suptitle(f"{first.scenario.id}: {spec.title} (cf. Fig. {spec.figure})", fontsize=10)
    fig.legend(list(handles.values()), [labels.get(c, c) for c in handles], loc="upper center", fontsize=8,
               ncol=min(len(handles), 3), frameon=False, bbox_to_anchor=(0.5, 0.965))
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    return fig


# -- registry ------------------------------------------------------------------------------------------------------

_CONFIG = SimConfig(integrator="rk4", record=None, decimation=10)  # every signal (the cases differ in blocks), 1 ms
_PLANT_ATOL_SMIB = {f"{PLANT}.x.delta": 1e-6, f"{PLANT}.x.omega": 1e-4, f"{PLANT}.x.Eqp": 1e-5}
_PLANT_ATOL_MULTI = {f"{PLANT}.x.{v}{i}": a for v, a in (("delta", 1e-6), ("omega", 1e-4), ("Eq", 1e-5))
                     for i in (1, 2, 3)}

#: registers a power scenario: the family's grids (10 s, quick 1.5 s at 0.1 ms), engine settings and machine
#: bounds unless given
_POWER = dict(grid=Grid(dt=1e-4, T=10.0), quick_grid=Grid(dt=1e-4, T=1.5), config=_CONFIG,
              bounds=machine_bounds(PLANT))
power_spec = family(**_POWER)

#: the baselines every fault scenario runs beside its HOSM case: no exciter control, and the IEEE AC4A
#: regulator with the tuned stabilizer inside the exciter's ceiling
BASELINE_CASES = {"open-loop": {"controller": "open-loop"},
                  "avr-pss": {"controller": "avr-pss", "efd_limits": EXCITER_CEILING}}

#: registers a 6th-order SMIB scenario: the chapter's SMIB equations and figure; the plant state as the
#: reference (bang-bang E_fd: one ulp at a switch moves the control trace; the state stays within these bounds)
smib_spec = family(**_POWER, equations=("18.1", "18.2", "18.15", "18.16", "18.18"), draw=_draw_smib,
                   reference_atol=_PLANT_ATOL_SMIB, references=lambda res: {DELTA_SIGNAL: SMIB_DELTA})

#: registers a WSCC 9-bus fault scenario (the chapter's Fig. 18.5 and its noise claim)
wscc9_spec = family(**_POWER, equations=("18.17", "18.19", "18.20"), draw=_draw_multi,
                    checks=with_reference_note(_wscc9_fault_checks), reference_atol=_PLANT_ATOL_MULTI)

SMIB_CL = smib_spec(
    id="smib-cl@v1",
    title="6th-order SMIB, output-feedback QC r=3 + RED n=2 on the rotor angle",
    figure="18.2",
    build=build_smib_cl,
    cases={"hosm": {}, "hosm-fast": {"Ts": 1e-4}, **BASELINE_CASES},
    checks=with_reference_note(_smib_cl_checks),
)

SMIB_FAULT = smib_spec(
    id="smib-fault@v1",
    title="6th-order SMIB through a three-phase fault cleared by tripping line 2",
    figure="18.3",
    build=build_smib_fault,
    cases={"hosm": {}, "hosm-fast": {"Ts": 1e-4}, "hosm-slow": {"Ts": 1e-2}, **BASELINE_CASES},
    checks=with_reference_note(_smib_fault_checks),
)

WSCC9_FAULT = wscc9_spec(
    id="wscc9-fault@v1",
    title="WSCC 9-bus one-axis, decentralized QC r=3 + RED n=2 excitation, fault at bus 7 cleared by 5-7",
    figure="18.5",
    build=build_wscc9_fault,
    cases={"hosm": {}, "hosm-fast": {"Ts": 1e-4}, "hosm-a10": {"alpha": 10.0}, "hosm-a2": {"alpha": 2.0},
           **BASELINE_CASES},
)

WSCC9_FAULT_NOISE = wscc9_spec(
    id="wscc9-fault-noise@v1",
    title="wscc9-fault with uniform noise ±1e-3 rad on every measured rotor angle",
    figure="18.5 (noise claim)",
    build=build_wscc9_fault_noise,
    cases={"hosm": {}, **BASELINE_CASES},
)

WSCC9_CLASSICAL = power_spec(
    id="wscc9-classical@v1",
    title="WSCC 9-bus classical model, fault at bus 7 at t = 0 cleared after 83 ms by 5-7 (open loop)",
    figure="cross-check",
    equations=("18.17",),
    build=build_wscc9_classical,
    cases={"open-loop": {}},
    draw=_draw_multi,
    checks=with_reference_note(_classical_checks),
    grid=Grid(dt=1e-4, T=4.0),
    quick_grid=Grid(dt=1e-4, T=1.0),
)
