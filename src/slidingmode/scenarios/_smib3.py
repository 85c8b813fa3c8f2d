"""`smib3-cl`: Fig. 18.2's output-feedback loop on the one-axis SMIB design model (MODELS.md §3.2, §4)."""

from __future__ import annotations

import numpy as np

from slidingmode.blocks import Constant, ConstantParams, Sum, output_feedback
from slidingmode.diagram import Diagram
from slidingmode.engine import Grid, SimConfig
from slidingmode.plants import SMIB3, SMIB3Params, smib3_equilibrium
from slidingmode.results import SimResult
from slidingmode.scenarios._registry import ScenarioSpec, register

DELTA_STAR = 0.744  # rad, the chapter's operating point
KICK = 0.2  # rad, initial rotor-angle offset [assumed, MODELS.md §4 smib-cl]


def build_smib3_cl(*, Ts: float = 1e-3, alpha: float = 20.0, L: float = 200.0,
                   discretization: str = "euler") -> tuple[Diagram, dict]:
    """SMIB3 + RED n = 2 on σ = δ − δ* + QC r = 3 (eqs. 18.15, 18.16, 18.18), E_fd = E_fd* + α Ψ_2."""
    plant = SMIB3("plant", SMIB3Params())
    x_eq, efd = smib3_equilibrium(plant.params, delta=DELTA_STAR)
    exc = output_feedback("exc", 3, alpha=alpha, L=L, sample_period=Ts, direction=-1.0, u_ff=efd,
                          lam=(2.0, 1.5, 1.1), beta=(1.0, 2.0), discretization=discretization)
    blocks = [plant, Constant("ref", ConstantParams(value=[DELTA_STAR])), Sum("sigma", signs="+-"), exc]
    connect = {"sigma.u0": "plant.delta", "sigma.u1": "ref.y", "exc.sigma": "sigma.y", "plant.Efd": "exc.u"}
    x0 = x_eq.copy()
    x0[0] += KICK
    return Diagram(blocks, connect=connect), {"plant": x0, **exc.x0(KICK)}


def _checks(res: SimResult) -> dict[str, bool]:
    t, e = res.time, np.abs(res["plant.delta"] - DELTA_STAR)
    return {
        "settles within 0.01 rad by t = 1.5 s": bool(np.all(e[t >= 1.5] < 0.01)),
        "last 2 s within 1e-3 rad": bool(np.all(e[t >= t[-1] - 2.0] < 1e-3)),
        "bang-bang field voltage within E_fd* +/- alpha": bool(np.ptp(res["exc.ctrl.u"]) <= 40.0 + 1e-9),
    }


SMIB3_CL = register(ScenarioSpec(
    id="smib3-cl@v1",
    title="one-axis SMIB, output-feedback QC r=3 + RED n=2 on the rotor angle",
    figure="18.2*",
    equations=("18.3", "18.4", "18.5", "18.15", "18.16", "18.18"),
    build=build_smib3_cl,
    params={"Ts": 1e-3, "alpha": 20.0, "L": 200.0, "discretization": "euler"},
    grid=Grid(dt=1e-4, T=10.0),
    quick_grid=Grid(dt=1e-4, T=2.0),
    config=SimConfig(integrator="rk4", record=["plant", "exc.ctrl.u", "exc.diff.z"], decimation=10),
    plot=("plant.delta", "plant.omega", "plant.x.Eq", "exc.ctrl.u"),
    checks=_checks,
    # bang-bang E_fd: one ulp at a switch moves the control trace; the plant state stays within these bounds
    reference_atol={"plant.x.delta": 1e-7, "plant.x.omega": 1e-5, "plant.x.Eq": 1e-5},
))
