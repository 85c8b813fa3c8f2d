"""Bilateral teleoperation under constant delay: ``teleop-free``, ``teleop-wall``, ``teleop-pd``
(docs: models/teleoperation#operator, docs: models/scenarios#teleop-free).

The scheme of Fig. 18.9 as three subsystems between the operator and the environment::

    human ── master side ── channel (T1 →, ← T2) ── slave side ── environment
             plant (18.25)   named messages,          plant (18.26)
             observer (18.38) f_e echoed by the master observer (18.38)
             impedance (18.30)                        2-SMC impedance (18.36) or PD

Every block runs at the chapter's dt = 1e-4 s; the plants are stepped by semi-implicit Euler at
their sample period (docs: models/scenarios#teleop-free), or integrated by the engine
(``plant="continuous"``). Metrics are taken after 2 s. The checks' bands are the expected values of
docs: models/scenarios#teleop-free with their tolerance, computed from the parameters the result records.
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode.blocks import (
    MasterImpedance,
    MasterImpedanceParams,
    Noise,
    NoiseParams,
    SlaveImpedanceSMC,
    SlaveImpedanceSMCParams,
    SlavePD,
    StepByStepObserver,
    StepByStepObserverParams,
    channel,
)
from slidingmode.diagram import Diagram
from slidingmode.engine import Grid, SimConfig
from slidingmode.metrics import max_error, rms_error
from slidingmode.plants import (
    Environment,
    EnvironmentParams,
    HumanOperator,
    MassDamper,
    MassDamperParams,
    MassDamperSemiImplicit,
)
from slidingmode.results import SimResult
from slidingmode.scenarios._common import check_choice, check_number, near, row_near
from slidingmode.scenarios._registry import Check, ScenarioSpec, register
from slidingmode.subsystem import Subsystem

__all__ = ["build_teleop", "master_side", "slave_side", "teleop_metrics", "impedance_residual", "run_values",
           "TELEOP_FREE", "TELEOP_WALL", "TELEOP_PD", "CONTROLLERS", "PLANTS", "METRICS_AFTER", "MAX_DELAY",
           "REFERENCE_ATOL"]

CONTROLLERS = ("smc", "pd")
PLANTS = ("semi_implicit", "continuous")
METRICS_AFTER = 2.0  # s, metrics skip the start-up (observers converging, first message arriving)
MAX_DELAY = 1.5  # s, the channel's buffer: the delay sweep's range (docs: models/scenarios)

# chapter parameters [ch] (docs: models/teleoperation#parameters)
MASTER = MassDamperParams(M=1.9, C=0.9)
SLAVE = MassDamperParams(M=7.0, C=0.9)

# signals the metrics, checks and figures read (one place to follow a renaming)
X_D, F_H = "human.x_d", "human.f"
X_M, V_M, V_M_HAT, U_M = "master.plant.pos", "master.plant.vel", "master.obs.v", "master.ctrl.u"
X_S, V_S, V_S_HAT, U_S = "slave.plant.pos", "slave.plant.vel", "slave.obs.v", "slave.ctrl.u"
X_M_D, F_E = "channel.x_m_d", "env.f"
RECORD = (X_D, F_H, X_M, V_M, V_M_HAT, U_M, X_S, V_S, V_S_HAT, U_S, X_M_D, F_E)


# --------------------------------------------------------------------------- the two sides
def _plant(owner: str, force: str, params: MassDamperParams, plant: str, h: float):
    if check_choice(owner, "plant", plant, PLANTS) == "continuous":
        return MassDamper("plant", params, force=force)
    return MassDamperSemiImplicit("plant", params, sample_period=h, force=force)


def _measured(owner: str, members: list, connect: dict, Ts: float, noise: float) -> str:
    """The measured position: the plant's, or through an encoder-noise block ``enc`` (uniform ±noise)."""
    noise = check_number(owner, "position_noise", noise, lo=0.0, unit="m")
    if noise == 0:
        return "plant.pos"
    members.append(Noise("enc", NoiseParams(amplitude=noise), sample_period=Ts))
    connect["enc.u"] = "plant.pos"
    return "enc.y"


def master_side(name: str = "master", *, Ts: float = 1e-4, h: float = 1e-4, plant: str = "semi_implicit",
                plant_params: MassDamperParams = MASTER, control: MasterImpedanceParams | None = None,
                observer: StepByStepObserverParams | None = None, switching: str = "fixed",
                position_noise: float = 0.0) -> Subsystem:
    """The master station: plant (18.25), step-by-step observer (18.38) and impedance control (18.30).

    Input ports ``f_h`` (the operator's force, to the plant and, measured, to the controller) and
    ``f_e_d`` (the environment force received from the slave). Output ports ``pos``, ``vel`` (the
    true state, for the operator's hand), ``x`` (the measured position), ``v_hat``, ``a_hat``
    (the observer's estimates) and ``u``. Inner blocks ``plant``, ``obs``, ``ctrl`` (and ``enc``
    with position noise).

    Examples
    --------
    >>> m = master_side()
    >>> m.paths, list(m.inputs), list(m.outputs)
    (['plant', 'obs', 'ctrl'], ['f_h', 'f_e_d'], ['pos', 'vel', 'x', 'v_hat', 'a_hat', 'u'])
    """
    members = [_plant("master_side", "applied", plant_params, plant, h)]
    connect: dict[str, str] = {}
    x = _measured("master_side", members, connect, Ts, position_noise)
    members += [StepByStepObserver("obs", observer, sample_period=Ts, switching=switching),
                MasterImpedance("ctrl", control, sample_period=Ts)]
    connect |= {"obs.y": x, "ctrl.x": x, "ctrl.v": "obs.v", "plant.u": "ctrl.u"}
    return Subsystem(name, members, connect, inputs={"f_h": ["plant.f", "ctrl.f_h"], "f_e_d": "ctrl.f_e_d"},
                     outputs={"pos": "plant.pos", "vel": "plant.vel", "x": x, "v_hat": "obs.v", "a_hat": "obs.a",
                              "u": "ctrl.u"})


def slave_side(name: str = "slave", *, Ts: float = 1e-4, h: float = 1e-4, plant: str = "semi_implicit",
               plant_params: MassDamperParams = SLAVE, controller: str = "smc",
               control: SlaveImpedanceSMCParams | None = None, law: str = "model",
               observer: StepByStepObserverParams | None = None, switching: str = "fixed",
               position_noise: float = 0.0) -> Subsystem:
    """The slave station: plant (18.26), step-by-step observer (18.38), 2-SMC impedance control (18.36) or PD.

    Input ports ``f_e`` (the environment force, to the plant and, measured, to the controller) and
    the channel's ``x_m_d``, ``v_m_d`` (and, for ``"smc"``, ``a_m_d``, ``f_h_d``, ``f_e_dd``).
    Output ports as :func:`master_side`. ``control`` and ``law`` (``"model"`` or ``"acceleration"``
    feed-forward) are the 2-SMC's; the PD baseline uses the default :class:`~slidingmode.blocks.SlavePDParams`.

    Examples
    --------
    >>> list(slave_side().inputs)
    ['f_e', 'x_m_d', 'v_m_d', 'a_m_d', 'f_h_d', 'f_e_dd']
    >>> list(slave_side(controller="pd").inputs)
    ['f_e', 'x_m_d', 'v_m_d']
    """
    check_choice("slave_side", "controller", controller, CONTROLLERS)
    members = [_plant("slave_side", "reaction", plant_params, plant, h)]
    connect: dict[str, str] = {}
    x = _measured("slave_side", members, connect, Ts, position_noise)
    members.append(StepByStepObserver("obs", observer, sample_period=Ts, switching=switching))
    connect |= {"obs.y": x, "ctrl.x": x, "ctrl.v": "obs.v", "plant.u": "ctrl.u"}
    inputs: dict[str, str | list[str]] = {"f_e": "plant.f", "x_m_d": "ctrl.x_m_d", "v_m_d": "ctrl.v_m_d"}
    if controller == "smc":
        members.append(SlaveImpedanceSMC("ctrl", control, sample_period=Ts, law=law))
        connect["ctrl.a"] = "obs.a"
        inputs |= {"f_e": ["plant.f", "ctrl.f_e"], "a_m_d": "ctrl.a_m_d", "f_h_d": "ctrl.f_h_d",
                   "f_e_dd": "ctrl.f_e_dd"}
    else:
        members.append(SlavePD("ctrl", sample_period=Ts))
    return Subsystem(name, members, connect, inputs=inputs,
                     outputs={"pos": "plant.pos", "vel": "plant.vel", "x": x, "v_hat": "obs.v", "a_hat": "obs.a",
                              "u": "ctrl.u"})


# --------------------------------------------------------------------------- the whole loop
def build_teleop(*, T: float = 0.5, T2: float | None = None, controller: str = "smc", environment: str = "free",
                 K_g: float = 500.0, Cbar_s: float = 0.5, slave_mass: float = 7.0, K_e: float = 1000.0,
                 B_e: float = 5.0, Ts: float = 1e-4, h: float = 1e-4, plant: str = "semi_implicit",
                 feedforward: str = "model", switching: str = "fixed", position_noise: float = 0.0,
                 max_delay: float = MAX_DELAY) -> tuple[Diagram, dict]:
    """The teleoperator of docs: models/teleoperation with the chapter's parameters (Figs. 18.9-18.11).

    Parameters
    ----------
    T, T2 : float
        Channel delays master → slave and slave → master [s] (``T2`` defaults to ``T``); whole
        multiples of ``Ts`` in ``[0, max_delay]``. In the diagram they are the parameters
        ``"channel.m2s.delay"`` and ``"channel.s2m.delay"``: a delay sweep is one batch.
    controller : {"smc", "pd"}
        The slave law: 2-SMC impedance control (18.36) or the delayed-position PD baseline.
    environment : {"free", "wall"}
        Free space or the unilateral wall at x_w = 0.3 m (``K_e``, ``B_e``).
    K_g, Cbar_s : float
        The slave law's gain on Ω [N·s/m] and target damping C̄_s [N·s/m] (chapter: 500, 0.5).
    slave_mass : float
        The slave plant's true mass [kg]; the controller's model keeps M_s = 7 kg (a mass
        uncertainty when they differ).
    K_e, B_e : float
        Wall stiffness [N/m] and damping [N·s/m] (stiff variant 1e4, 20).
    Ts : float
        Sample period of the observers, controllers and channel [s].
    h : float
        Plant step of the semi-implicit plants [s] (ignored with ``plant="continuous"``).
    plant : {"semi_implicit", "continuous"}
        Plants stepped by semi-implicit Euler at ``h`` (docs: models/scenarios#teleop-free), or integrated by the
        engine.
    feedforward : {"model", "acceleration"}
        The slave's delayed master acceleration (the law variant of
        :class:`~slidingmode.blocks.SlaveImpedanceSMC`): from the delayed 18.31, or the observer's â_m^d.
    switching : {"fixed", "auto"}
        The observers' flags: the chapter's E1 = 1, E2 = 0, or automatic with ε = 1e-3.
    position_noise : float
        Bound of uniform noise on both measured positions [m] (0: none).
    max_delay : float
        The longest delay the channel holds [s] (structural: the buffers' length; the default, the
        sweep range of docs: models/scenarios, lets every run of the family share one compiled loop).

    Returns
    -------
    (Diagram, dict)
        The closed loop (blocks ``human``, ``master.*``, ``channel.*``, ``slave.*``, ``env``) and its
        initial states (every state 0, docs: models/scenarios: the empty ``{}``).

    Examples
    --------
    >>> d, x0 = build_teleop()
    >>> sorted(d.subsystems), x0
    (['channel', 'master', 'slave'], {})
    """
    check_choice("build_teleop", "environment", environment, ("free", "wall"))
    check_choice("build_teleop", "plant", plant, PLANTS)
    check_number("build_teleop", "position_noise", position_noise, lo=0.0, unit="m")
    check_number("build_teleop", "slave_mass", slave_mass, lo=0.0, strict=True, unit="kg")
    master = master_side(Ts=Ts, h=h, plant=plant, switching=switching, position_noise=position_noise)
    slave = slave_side(Ts=Ts, h=h, plant=plant, plant_params=MassDamperParams(M=slave_mass, C=SLAVE.C),
                       controller=controller, control=SlaveImpedanceSMCParams(K_g=K_g, Cbar_s=Cbar_s),
                       law=feedforward, switching=switching, position_noise=position_noise)
    link = channel(T1=T, T2=T2, sample_period=Ts, max_delay=max_delay, allow_zero=True)
    env = Environment("env", EnvironmentParams(K_e=K_e, B_e=B_e), model=environment)
    connect = {"human.pos": "master.pos", "human.vel": "master.vel",
               "master.f_h": "human.f", "master.f_e_d": "channel.f_e_d",
               "channel.x_m": "master.x", "channel.v_m": "master.v_hat", "channel.a_m": "master.a_hat",
               "channel.f_h": "human.f", "channel.f_e": "env.f",
               "env.pos": "slave.pos", "env.vel": "slave.vel"}
    connect |= {f"slave.{port}": ("env.f" if port == "f_e" else f"channel.{port}") for port in slave.inputs}
    return Diagram([HumanOperator("human"), master, link, slave, env], connect=connect), {}


# --------------------------------------------------------------------------- metrics
def run_values(res: SimResult, key: str) -> np.ndarray:
    """The recorded value of parameter ``key`` in every run: a float, or an array of shape ``batch_shape``."""
    vals = np.array([float(np.ravel(p[key])[0]) for p in res.params])
    return vals.reshape(res.batch_shape) if res.batch_shape else vals[0]


def _delay_steps(res: SimResult) -> np.ndarray | None:
    """The master → slave delay T1 in recorded samples per run (None if it is not a whole number of them)."""
    step = res.meta["dt"] * res.meta["decimation"]
    T = run_values(res, "channel.m2s.delay")
    n = np.rint(np.asarray(T) / step)
    return n.astype(int) if np.all(np.abs(n * step - T) < 1e-9) else None


def _shift(v: np.ndarray, n) -> np.ndarray:
    """``v(t − n)`` along the last axis (0 before the first value arrives), ``n`` per run."""
    out = np.zeros_like(v)
    for idx in np.ndindex(v.shape[:-1]):
        k = min(int(np.asarray(n)[idx] if np.ndim(n) else n), v.shape[-1])
        out[idx][k:] = v[idx][:v.shape[-1] - k]
    return out


def impedance_residual(res: SimResult, *, window: float = 1e-3) -> np.ndarray:
    """Residual of the slave target impedance (18.32) from true signals, averaged over ``window`` [s].

    ``r = M̄_s (ẍ_s − K_p ẍ_m(t−T1)) + C̄_s (ẋ_s − K_p ẋ_m(t−T1)) + K̄_s (x_s − K_p x_m(t−T1)) + f_e``,
    the accelerations from the plants' equations with the recorded inputs (exact per step of the
    semi-implicit plants), and every term averaged over ``window`` (the per-step value is
    dominated by the u_s chattering the plant filters; ``window = dt`` gives it unfiltered).
    Needs a recording at every step and a delay of whole recorded samples.
    """
    n = _delay_steps(res)
    if n is None or res.meta["decimation"] != 1:
        raise ValueError("impedance_residual: needs every step recorded and a delay of whole steps")
    p = {k: run_values(res, k) for k in ("slave.ctrl.Mbar_s", "slave.ctrl.Cbar_s", "slave.ctrl.Kbar_s",
                                     "slave.ctrl.K_p", "slave.plant.M", "slave.plant.C", "master.plant.M",
                                     "master.plant.C")}
    e = lambda a: np.expand_dims(a, -1) if np.ndim(a) else a  # noqa: E731 - one value per run
    a_s = (res[U_S] - res[F_E] - e(p["slave.plant.C"]) * res[V_S]) / e(p["slave.plant.M"])
    a_m = (res[U_M] + res[F_H] - e(p["master.plant.C"]) * res[V_M]) / e(p["master.plant.M"])
    kp = e(p["slave.ctrl.K_p"])
    r = (e(p["slave.ctrl.Mbar_s"]) * (a_s - kp * _shift(a_m, n)) + e(p["slave.ctrl.Cbar_s"]) * (
        res[V_S] - kp * _shift(res[V_M], n)) + e(p["slave.ctrl.Kbar_s"]) * (res[X_S] - kp * _shift(res[X_M], n))
         + res[F_E])
    w = max(1, int(round(window / res.meta["dt"])))
    if w > 1:
        c = np.cumsum(np.concatenate([np.zeros(r.shape[:-1] + (1,)), r], axis=-1), axis=-1)
        r = (c[..., w:] - c[..., :-w]) / w
        r = np.concatenate([r, np.repeat(r[..., -1:], w - 1, axis=-1)], axis=-1)
    return r


def teleop_metrics(res: SimResult, *, after: float = METRICS_AFTER) -> dict[str, np.ndarray]:
    """The teleoperation metrics of docs: models/scenarios#teleop-free for a result (floats, or arrays over a batch),
    after ``after`` s.

    Keys (SI units; a metric whose signals were not recorded is left out): ``master_rms``,
    ``master_max`` (x_m − x_d), ``slave_rms``, ``slave_max`` (x_s − K_p x_m^d), ``undelayed_rms``
    (x_s − x_m), ``pure_delay_rms`` (x_m − x_m^d), ``u_s_rms``, ``du_s_mean`` (mean |Δu_s| per
    controller sample, from a recording at least that fine), ``f_e_max``, ``residual_rms``
    (:func:`impedance_residual`, 1 ms mean), ``residual_step_rms`` (per step). x_m^d is the
    channel's output where it was recorded, else the recorded master position shifted by the delay
    T1 (the same values: the channel delays exactly, and the position it sends is the measured one,
    noise-free unless ``position_noise``).
    """
    k = res.time >= after - 1e-12
    t = res.time[k]
    out: dict[str, np.ndarray] = {}

    def rms(v: np.ndarray) -> np.ndarray:  # the samples after ``after``, each weighted alike
        return rms_error(t, v, rule="samples")

    def have(*names: str) -> bool:
        return all(n in res for n in names)

    xmd = None
    if X_M_D in res:
        xmd = res[X_M_D]
    elif X_M in res and _delay_steps(res) is not None:
        xmd = _shift(res[X_M], _delay_steps(res))
    if have(X_M, X_D):
        e = (res[X_M] - res[X_D])[..., k]
        out["master_rms"], out["master_max"] = rms(e), max_error(t, e)
    if X_S in res and xmd is not None:
        kp = run_values(res, "slave.ctrl.K_p")
        e = (res[X_S] - (np.expand_dims(kp, -1) if np.ndim(kp) else kp) * xmd)[..., k]
        out["slave_rms"], out["slave_max"] = rms(e), max_error(t, e)
    if have(X_S, X_M):
        out["undelayed_rms"] = rms((res[X_S] - res[X_M])[..., k])
    if X_M in res and xmd is not None:
        out["pure_delay_rms"] = rms((res[X_M] - xmd)[..., k])
    if have(U_S):
        u = res[U_S][..., k]
        step = res.meta["dt"] * res.meta["decimation"]
        every = max(1, int(round(res.meta["sample_periods"]["slave.ctrl"] / step)))  # one value per sample
        out["u_s_rms"] = rms(u)
        out["du_s_mean"] = np.mean(np.abs(np.diff(u[..., ::every], axis=-1)), axis=-1)
    if have(F_E):
        out["f_e_max"] = np.max(res[F_E][..., k], axis=-1)
    if have(U_S, U_M, F_H, F_E, V_S, V_M, X_S, X_M) and "slave.ctrl.Mbar_s" in res.params[0]:
        try:
            out["residual_rms"] = rms(impedance_residual(res)[..., k])
            out["residual_step_rms"] = rms(impedance_residual(res, window=res.meta["dt"])[..., k])
        except ValueError:
            pass
    return {key: (float(v) if np.ndim(v) == 0 else v) for key, v in out.items()}


# --------------------------------------------------------------------------- checks
# s: the [ref] values of docs: models/scenarios are over 30 s runs; shorter runs get the generic checks
FULL_HORIZON = 29.0


def _mm(v: float) -> float:
    return 1e3 * v


def _checks(res: SimResult) -> list[Check]:
    """The teleoperation claims of docs: models/scenarios#teleop-free that apply to this case; bands from the recorded
    parameters."""
    if res.batch_shape:
        return []  # a sweep: its own figure and metrics (teleop_metrics over the batch)
    sp = (res.scenario.params if res.scenario else {})
    m = teleop_metrics(res)
    ctrl, env = sp.get("controller", "smc"), sp.get("environment", "free")
    full = res.time[-1] >= FULL_HORIZON
    chapter = (near(res.meta["sample_periods"]["slave.obs"], 1e-4) and sp.get("position_noise", 0.0) == 0.0
               and near(sp.get("slave_mass", 7.0), 7.0) and sp.get("feedforward", "model") == "model")
    out = []
    if ctrl == "smc":
        kg, cbar = float(run_values(res, "slave.ctrl.K_g")), float(run_values(res, "slave.ctrl.Cbar_s"))
        quantum = kg * float(run_values(res, "slave.obs.alpha1")) * res.meta["sample_periods"]["slave.obs"]
        if sp.get("feedforward", "model") == "model":
            out.append(Check("mean |Δu_s| per sample", m["du_s_mean"], lo=0.5 * quantum, hi=2.0 * quantum,
                             unit="N", note=f"chattering: the observers' velocity quantum α1·Ts amplified by K_g, "
                                            f"[0.5, 2]·{quantum:g} N [ref 9.2 N at K_g = 500; measured 4.9-5.0 N]"))
    if env == "free" and ctrl == "smc":
        out.append(Check("slave vs undelayed master / pure delay (RMS ratio)",
                         m["undelayed_rms"] / m["pure_delay_rms"], lo=0.95, hi=1.05, unit="-",
                         note="x_s − x_m is the pure delay x_m^d − x_m: the slave follows the delayed master"))
        if chapter and near(cbar, 0.5):
            out.append(Check("x_s − K_p x_m^d RMS", _mm(m["slave_rms"]), lo=0.45 if full else 0.0,
                             hi=0.9 if full else 2.0,
                             unit="mm", note="[ref] 0.67 mm (K_g = 500), 0.59 (50), 0.69 (150); chattering "
                                             "spreads the value by ±10 % for 1e-12 changes"))
            out.append(Check("max |x_s − K_p x_m^d|", _mm(m["slave_max"]), hi=2.2, unit="mm",
                             note="[ref] 1.55 mm (K_g = 500), 1.53 (50), 1.58 (150)"))
        if chapter and near(cbar, 0.1) and full:
            out.append(Check("x_s − K_p x_m^d RMS", _mm(m["slave_rms"]), lo=0.9, hi=1.4, unit="mm",
                             note="[ref] 1.14 mm with C̄_s = 0.1"))
        band = row_near({500.0: (7.5, 10.0), 150.0: (4.0, 5.5), 50.0: (3.5, 4.8)}, kg)
        if chapter and full and band is not None:
            out.append(Check("u_s RMS", m["u_s_rms"], lo=band[0], hi=band[1], unit="N",
                             note="[ref] 8.9 N (K_g = 500), 4.8 (150), 4.1 (50); with true states 4.0"))
    if env == "free" and ctrl == "pd":
        out.append(Check("x_s − K_p x_m^d RMS", _mm(m["slave_rms"]), lo=18.0 if full else 5.0,
                         hi=23.0 if full else math.inf, unit="mm",
                         note="[ref] 20.4 mm: the PD slave lags the delayed master, 30× the 2-SMC"))
        if full:
            out.append(Check("max |x_s − K_p x_m^d|", _mm(m["slave_max"]), lo=26.0, hi=32.0, unit="mm",
                             note="[ref] 28.7 mm"))
    if full and (env == "free" or ctrl == "smc"):
        lo, hi, ref = (5.5, 7.0, 6.2) if env == "free" else (5.0, 6.5, 5.6)
        out.append(Check("x_m − x_d RMS", _mm(m["master_rms"]), lo=lo, hi=hi, unit="mm",
                         note=f"[ref] {ref} mm, set by the assumed operator (K_h = 200 N/m, B_h = 20 N·s/m)"))
    if env == "wall" and full:
        ke = float(run_values(res, "env.K_e"))
        if ctrl == "smc":
            band = row_near({1000.0: (7.0, 8.8, 7.9), 1e4: (22.0, 27.0, 24.4)}, ke)
            if band is not None:
                out.append(Check("max f_e", m["f_e_max"], lo=band[0], hi=band[1], unit="N",
                                 note=f"[ref] {band[2]} N at K_e = {ke:g} N/m: the slave complies through its "
                                      "target impedance"))
            out += [Check("max |x_s − K_p x_m^d|", m["slave_max"], lo=0.18, hi=0.23, unit="m",
                          note="[ref] 0.20 m: the slave stops at the wall, the master goes on (by design)"),
                    Check("x_s − K_p x_m^d RMS", m["slave_rms"], lo=0.07, hi=0.09, unit="m", note="[ref] 0.079 m"),
                    Check("18.32 residual RMS (1 ms mean) / max f_e", m["residual_rms"] / m["f_e_max"], hi=0.03,
                          unit="-", note="the target impedance holds to 3 % of the contact force [ref 0.068 N "
                                         "of 7.9 N; 0.45 of 24.4 N stiff]")]
        elif near(ke, 1000.0):
            out += [Check("max f_e", m["f_e_max"], lo=42.0, hi=51.0, unit="N",
                          note="[ref] 46.6 N: the PD slave pushes into the wall"),
                    Check("x_m − x_d RMS", _mm(m["master_rms"]), lo=60.0, hi=76.0, unit="mm",
                          note="[ref] 68 mm: the reflected force pushes the operator off x_d")]
    return out


# --------------------------------------------------------------------------- figures
def _draw(results, spec):
    """Fig. 18.10 (positions) and 18.11 (velocities) of the first case; errors and u_s of every case."""
    import matplotlib.pyplot as plt

    first_case, first = next(iter(results.items()))
    t = first.time
    contact = any(np.any(r[F_E] != 0) for r in results.values())
    fig, axes = plt.subplots(5 if contact else 4, 1, sharex=True, figsize=(8.5, 11.0 if contact else 9.2))
    ax = axes[0]
    ax.plot(t, first[X_D], color="0.3", ls="--", lw=0.8, label="x_d (intended)")
    ax.plot(t, first[X_M], color="C0", lw=1.0, label="x_m (master)")
    ax.plot(t, first[X_S], color="C3", lw=2.2, alpha=0.45, label="x_s (slave)")
    ax.plot(t, first[X_M_D], color="k", lw=0.7, ls=":", label="x_m(t − T1) (received)")
    ax.set_ylabel("position [m]", fontsize=9)
    ax.set_title(f"Fig. 18.10 ({first_case})", fontsize=9)
    ax = axes[1]
    ax.plot(t, first[V_M_HAT], color="C9", lw=0.4, alpha=0.6, label="v̂_m (observer)")
    ax.plot(t, first[V_S_HAT], color="C1", lw=0.4, alpha=0.6, label="v̂_s (observer)")
    ax.plot(t, first[V_M], color="C0", lw=1.0, label="ẋ_m (true)")
    ax.plot(t, first[V_S], color="C3", lw=1.0, label="ẋ_s (true)")
    ax.set_ylabel("velocity [m/s]", fontsize=9)
    ax.set_title(f"Fig. 18.11 ({first_case})", fontsize=9)
    for case, res in results.items():
        kp = run_values(res, "slave.ctrl.K_p")
        axes[2].plot(res.time, 1e3 * (res[X_S] - kp * res[X_M_D]), lw=0.7, label=case)
        axes[3].plot(res.time, res[U_S], lw=0.4, alpha=0.8, label=case)
        if contact:
            axes[4].plot(res.time, res[F_E], lw=0.8, label=case)
    axes[2].set_ylabel("x_s − K_p x_m^d [mm]", fontsize=9)
    axes[3].set_ylabel("u_s [N]", fontsize=9)
    if contact:
        axes[4].set_ylabel("f_e [N]", fontsize=9)
    axes[-1].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    delay = (first.scenario.params if first.scenario else {}).get("T", "?")
    fig.suptitle(f"{spec.id}: bilateral teleoperation, T = {delay} s", fontsize=10)  # the run's delay
    fig.tight_layout()
    return fig


_CONFIG = SimConfig(record=RECORD, decimation=1)  # every step: u_s per step for the chattering metric
_GRID, _QUICK = Grid(dt=1e-4, T=30.0), Grid(dt=1e-4, T=2.5)  # quick: 0.5 s of metrics after the start-up
# The observers' sign terms switch at every step, so one ulp anywhere moves the chattering; the positions of
# any two runs stay within what the tracking bands allow: |Δx_m| <= 1 mm (twice the quick-horizon master error
# with margin), |Δx_s| <= |Δx_m^d| + 2 · 2.2 mm (twice the slave band). In practice both backends agree bitwise.
REFERENCE_ATOL = {X_M: 1e-3, X_S: 5e-3}
#: both arms stay within ±10 m (20 times the operator's 0.5 m stroke): a run past that is a runaway
BOUNDS = {X_M: (-10.0, 10.0), X_S: (-10.0, 10.0)}

def _spec(id: str, title: str, figure: str, equations: tuple[str, ...], cases: dict) -> ScenarioSpec:
    """A teleoperation scenario: cases of :func:`build_teleop`, the same figure, checks, grids and recording."""
    return register(ScenarioSpec(id=id, title=title, figure=figure, equations=equations, build=build_teleop,
                                 cases=cases, draw=_draw, checks=_checks, grid=_GRID, quick_grid=_QUICK,
                                 config=_CONFIG, reference_atol=REFERENCE_ATOL, bounds=BOUNDS))


TELEOP_FREE = _spec(
    "teleop-free@v1",
    "bilateral teleoperation in free space: master impedance + slave 2-SMC impedance, delay T = 0.5 s",
    "18.10, 18.11", ("18.25", "18.26", "18.27", "18.30", "18.31", "18.33", "18.35", "18.36", "18.38"),
    {"smc": {}, "smc-Kg50": {"K_g": 50.0}})
TELEOP_WALL = _spec(
    "teleop-wall@v1",
    "bilateral teleoperation against a unilateral wall at 0.3 m: the slave realises its target impedance",
    "contact", ("18.32", "18.33", "18.36"),
    {"smc": {"environment": "wall"}, "smc-stiff": {"environment": "wall", "K_e": 1e4, "B_e": 20.0}})
TELEOP_PD = _spec(
    "teleop-pd@v1", "baseline: the delayed-position PD slave in free space and against the wall", "baseline",
    ("18.30",), {"pd-free": {"controller": "pd"}, "pd-wall": {"controller": "pd", "environment": "wall"}})
