"""`smib3-cl`: Fig. 18.2's output-feedback loop on the one-axis SMIB design model (docs: models/smib#third-order,
docs: models/scenarios).

Cases (the comparisons of the figure): ``hosm`` the chapter's loop (QC r = 3 +
RED n = 2, Euler at Ts = 1 ms), ``hosm-fast`` the same at Ts = 0.1 ms (the τ³
accuracy law of r = 3: about 10³ smaller residual) and ``open-loop`` (E_fd held
at E_fd*: the undamped swing the controller removes).
"""

from __future__ import annotations

import numpy as np

from slidingmode.blocks import Constant, ConstantParams, Sum, output_feedback
from slidingmode.diagram import Diagram
from slidingmode.engine import Grid, SimConfig
from slidingmode.plants import SMIB3, SMIB3Params, smib3_equilibrium
from slidingmode.results import SimResult
from slidingmode.scenarios._figures import Panel, compare_cases
from slidingmode.scenarios._registry import Check, ScenarioSpec, Skip, horizon, register

__all__ = ["build_smib3_cl", "SMIB3_CL"]

DELTA_STAR = 0.744  # rad, the chapter's operating point
KICK = 0.2  # rad, initial rotor-angle offset [assumed, docs: models/scenarios#smib-cl]
CONTROLLERS = ("hosm", "open-loop")

# signal and block names the checks and the figure read (one place to follow a renaming)
EXC = "exc"
CTRL = f"{EXC}.ctrl"  # the controller inside the output-feedback subsystem
DIFF = f"{EXC}.diff"  # its differentiator
EFD_OPEN = "efd"  # the constant field voltage of the open loop

SETTLE_TOL = 0.01  # rad, |δ − δ*| that counts as settled (docs: models/scenarios#smib-cl)
SETTLE_BY = 1.5  # s, the loop is settled from here on [ref: ≈ 1.0 s at alpha 20, L 200; ≈ 1.3 s at alpha 10]
TAU3_MU = 3e4  # rad/s³: last-2-s |δ − δ*| <= μ Ts³ (measured μ ≈ 1.7e4 for Ts = 0.1 … 2 ms; test_scenarios)
TAU3_FLOOR = 1e-7  # rad: what the plant's RK4 step (h = 1e-4 s) and round-off leave below the τ³ law


def build_smib3_cl(*, Ts: float = 1e-3, alpha: float = 20.0, L: float = 200.0, discretization: str = "euler",
                   controller: str = "hosm", kick: float = KICK) -> tuple[Diagram, dict]:
    """SMIB3 + RED n = 2 on σ = δ − δ* + QC r = 3 (eqs. 18.15, 18.16, 18.18), E_fd = E_fd* + α Ψ_2.

    Parameters
    ----------
    Ts : float
        Sample period of the differentiator and the controller [s].
    alpha : float
        Controller magnitude [pu]: E_fd within E_fd* ± alpha.
    L : float
        Differentiator bound [rad/s³].
    discretization : str
        The differentiator's scheme (``"euler"``, the chapter's; ``"taylor"``; ``"implicit"``).
    controller : str
        ``"hosm"`` (the loop above) or ``"open-loop"`` (E_fd = E_fd*, no differentiator or controller).
    kick : float
        Initial rotor-angle offset δ(0) − δ* [rad] from the equilibrium.

    Returns
    -------
    (Diagram, dict)
        The closed loop and its initial states (the differentiator starts at z = (σ(0), 0, 0)).
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"build_smib3_cl: controller={controller!r} must be one of {list(CONTROLLERS)}")
    if not isinstance(kick, (int, float)) or isinstance(kick, bool) or not np.isfinite(kick):
        raise ValueError(f"build_smib3_cl: kick={kick!r} [rad] must be a finite number")
    plant = SMIB3("plant", SMIB3Params())
    x_eq, efd = smib3_equilibrium(plant.params, delta=DELTA_STAR)
    x0 = x_eq.copy()
    x0[0] += kick
    if controller == "open-loop":
        blocks = [plant, Constant(EFD_OPEN, ConstantParams(value=[efd]))]
        return Diagram(blocks, connect={"plant.Efd": f"{EFD_OPEN}.y"}), {"plant": x0}
    exc = output_feedback(EXC, 3, alpha=alpha, L=L, sample_period=Ts, direction=-1.0, u_ff=efd,
                          lam=(2.0, 1.5, 1.1), beta=(1.0, 2.0), discretization=discretization)
    blocks = [plant, Constant("ref", ConstantParams(value=[DELTA_STAR])), Sum("sigma", signs="+-"), exc]
    connect = {"sigma.u0": "plant.delta", "sigma.u1": "ref.y", f"{EXC}.sigma": "sigma.y", "plant.Efd": f"{EXC}.u"}
    return Diagram(blocks, connect=connect), {"plant": x0, **exc.x0(kick)}


def _scalar(v) -> float:
    return float(np.ravel(v)[0])


def _delta_star(res: SimResult) -> float:
    p = res.params[0]
    return _scalar(p["ref.value"]) if "ref.value" in p else DELTA_STAR


def _efd(res: SimResult) -> np.ndarray:
    if f"{CTRL}.u" in res:
        return res[f"{CTRL}.u"]
    return np.full(res.time.shape, _scalar(res.params[0][f"{EFD_OPEN}.value"]))


def _checks(res: SimResult) -> list[Check]:
    """Claims of docs: models/scenarios#smib-cl on the one-axis model; every band from the recorded parameters."""
    t, T = res.time, res.time[-1]
    e = np.abs(res["plant.delta"] - _delta_star(res))
    if res.scenario.params["controller"] == "open-loop":
        name = "open loop keeps swinging: last 2 s max |δ − δ*|"
        return [horizon(res, name, 4.0) or Check(name, np.max(e[t >= T - 2.0]), lo=SETTLE_TOL, unit="rad",
                                                 note="above the settling tolerance: without control the kick is "
                                                      "not damped")]
    alpha = _scalar(res.params[0][f"{CTRL}.alpha"])
    Ts = res.meta["sample_periods"][CTRL]
    out = [Check("peak-to-peak E_fd", np.ptp(res[f"{CTRL}.u"]), hi=2.0 * alpha + 1e-9, unit="pu",
                 note=f"bang-bang within E_fd* ± alpha: 2 alpha = {2 * alpha:g}")]
    name = f"max |δ − δ*| for t >= {SETTLE_BY:g} s"
    out.append(horizon(res, name, SETTLE_BY + 0.25) or Check(
        name, np.max(e[t >= SETTLE_BY]), hi=SETTLE_TOL, unit="rad",
        note="settled: finite-time convergence of the r = 3 sliding mode"))
    name = "last 2 s max |δ − δ*|"
    if res.meta["discretizations"][DIFF] not in ("euler", "taylor"):
        out.append(Skip(name, f"the τ³ law is for the explicit differentiators; this run's is "
                              f"{res.meta['discretizations'][DIFF]!r}"))
    else:
        out.append(horizon(res, name, 4.0) or Check(
            name, np.max(e[t >= T - 2.0]), hi=TAU3_MU * Ts**3 + TAU3_FLOOR, unit="rad",
            note=f"τ³ law of r = 3: μ Ts³ + floor with μ = {TAU3_MU:g}, Ts = {Ts:g} s"))
    return out


def _draw(results, spec):
    """δ, ω − ω_s, E'_q, E_fd and |δ − δ*| (log) of every case in the same axes (Fig. 18.2's panels)."""
    first = next(iter(results.values()))
    omega_s = _scalar(first.params[0]["plant.omega_s"])
    labels, styles = {}, {}
    for case, res in results.items():
        sp = res.scenario.params
        if sp["controller"] == "open-loop":
            labels[case] = f"{case} (E_fd = E_fd*)"
            styles[case] = {"color": "0.45", "lw": 0.9}
        else:
            # the values the run used (a dotted-path override such as exc.ctrl.alpha=8 changes them, not sp)
            alpha, Ts = _scalar(res.params[0][f"{CTRL}.alpha"]), res.meta["sample_periods"][CTRL]
            labels[case] = f"{case} (Ts = {Ts * 1e3:g} ms, α = {alpha:g}, {res.meta['discretizations'][DIFF]})"
    panels = [
        Panel("δ [rad]", lambda r: r["plant.delta"], reference=_delta_star),
        Panel("ω − ω_s [rad/s]", lambda r: r["plant.omega"] - omega_s),
        Panel("E'_q [pu]", lambda r: r["plant.x.Eq"]),
        Panel("E_fd [pu]", _efd),
        Panel("|δ − δ*| [rad]", lambda r: np.abs(r["plant.delta"] - _delta_star(r)), log=True),
    ]
    return compare_cases(results, panels, labels=labels, styles=styles,
                         title=f"{first.scenario.id}: {spec.title} (cf. Fig. {spec.figure})")


def machine_bounds(plant: str, omega_s: float = 377.0) -> dict[str, tuple[float, float]]:
    """The range a synchronous machine's outputs stay in, as :attr:`ScenarioSpec.bounds`.

    Rotor speeds in (0, 3 ω_s) and angles within ±10⁴ rad (≈ 1600 pole
    slips): a run past them is outside any model here (a wrong-sign
    controller drives δ to 10⁵ rad with every value finite). They are loose on
    purpose: a machine that loses synchronism without a governor accelerates
    at about ω_s P_m / (2H) ≈ 50 rad/s² (the 9-bus open loop after its pole
    slip) and is judged by the scenario's checks, not stopped, for the first
    ≈ 15 s of its runaway.
    """
    return {f"{plant}.omega": (0.0, 3.0 * omega_s), f"{plant}.delta": (-1e4, 1e4)}


SMIB3_CL = register(ScenarioSpec(
    id="smib3-cl@v1",
    title="one-axis SMIB, output-feedback QC r=3 + RED n=2 on the rotor angle",
    figure="18.2*",
    equations=("18.3", "18.4", "18.5", "18.15", "18.16", "18.18"),
    build=build_smib3_cl,
    cases={"hosm": {}, "hosm-fast": {"Ts": 1e-4}, "open-loop": {"controller": "open-loop"}},
    draw=_draw,
    checks=_checks,
    grid=Grid(dt=1e-4, T=10.0),
    quick_grid=Grid(dt=1e-4, T=2.0),
    config=SimConfig(integrator="rk4", record=None, decimation=10),  # every signal: the cases differ in blocks
    # bang-bang E_fd: one ulp at a switch moves the control trace; the plant state stays within these bounds
    reference_atol={"plant.x.delta": 1e-7, "plant.x.omega": 1e-5, "plant.x.Eq": 1e-5},
    bounds=machine_bounds("plant"),
    references=lambda res: {"plant.delta": _delta_star(res)},
))
