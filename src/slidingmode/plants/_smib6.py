"""Single machine infinite bus, two-axis model with one damper per axis (6th order), docs: models/smib#sixth-order.

Eqs. (18.1)–(18.2) as corrected: Sauer–Pai's sub-transient model with stator
and network transients neglected. State ``(δ, ω, E'_q, E'_d, ψ_1d, ψ_2q)``,
input ``E_fd`` (T_M constant). The stator/network equations are linear in the
currents and are solved in closed form (a 2×2 Cramer solve) at every
evaluation. The Thevenin network ``V_th∠θ_th`` behind ``R_th + jX_th`` is a
set of parameters, so a fault and its clearing are
:class:`~slidingmode.Event` s switching them (:func:`slidingmode.power.smib_thevenin`).
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import ContinuousBlock
from slidingmode.params import check_order, fields_of, param, param_like, paramclass
from slidingmode.plants._smib3 import SMIB3Params, smib3_equilibrium

__all__ = ["SMIB6", "SMIB6Params", "smib6_equilibrium", "CHAPTER_STATE"]

#: The chapter's printed initial state (δ, ω, E'_q, E'_d, ψ_1d, ψ_2q) [ch]; an equilibrium only to its rounding
#: (dω/dt = −0.34 rad/s² there, docs: models/smib#initialisation), so the library solves :func:`smib6_equilibrium`
#: instead.
CHAPTER_STATE = (0.744, 377.0, 1.34, 0.165, 1.109, -0.48)


@paramclass
class SMIB6Params:
    """Parameters of the 6th-order SMIB model (chapter values, docs: models/smib#parameters; X_ep = 0.65, X_ls = 0
    [fix])."""

    omega_s: float = param_like(SMIB3Params, "omega_s")
    H: float = param_like(SMIB3Params, "H")
    D: float = param_like(SMIB3Params, "D")
    T_M: float = param_like(SMIB3Params, "T_M")
    T_do: float = param_like(SMIB3Params, "T_do")
    T_qo: float = param(0.44, unit="s", doc="q-axis transient open-circuit time constant T'_qo", gt=0)
    T_dopp: float = param(0.03, unit="s", doc="d-axis sub-transient open-circuit time constant T''_do", gt=0)
    T_qopp: float = param(0.05, unit="s", doc="q-axis sub-transient open-circuit time constant T''_qo", gt=0)
    X_d: float = param_like(SMIB3Params, "X_d")
    X_q: float = param_like(SMIB3Params, "X_q")
    X_dp: float = param_like(SMIB3Params, "X_dp")
    X_qp: float = param(1.04, unit="pu", doc="q-axis transient reactance X'_q", gt=0)
    X_dpp: float = param(0.25, unit="pu", doc="d-axis sub-transient reactance X''_d", gt=0)
    X_qpp: float = param(0.25, unit="pu", doc="q-axis sub-transient reactance X''_q", gt=0)
    X_ls: float = param(0.0, unit="pu", doc="stator leakage reactance (docs: models/smib#parameters: 0, corrected)",
                        ge=0)
    R_s: float = param_like(SMIB3Params, "R_s")
    V_th: float = param_like(SMIB3Params, "V_th", doc="Thevenin (infinite-bus) voltage magnitude V_s")
    theta_th: float = param_like(SMIB3Params, "theta_th", doc="Thevenin voltage angle θ_vs")
    R_th: float = param_like(SMIB3Params, "R_th", doc="Thevenin resistance R_e")
    X_th: float = param_like(SMIB3Params, "X_th")

    def _check(self) -> None:
        rule = "X_ls < X''_d <= X'_d < X_d and X_ls < X''_q <= X'_q <= X_q"
        check_order("SMIB6Params", self, ("X_ls", "X_dpp", "X_dp", "X_d"), "pu", strict=(True, False, True), rule=rule)
        check_order("SMIB6Params", self, ("X_ls", "X_qpp", "X_qp", "X_q"), "pu", strict=(True, False, False), rule=rule)


@njit(cache=True, error_model="numpy", inline="always")
def _flux_shares(p):
    """(k_d1, k_d2, k_q1, k_q2): the shares of E'_q, ψ_1d (d-axis) and E'_d, ψ_2q (q-axis) in the sub-transient EMF."""
    kd1 = (p.X_dpp - p.X_ls) / (p.X_dp - p.X_ls)
    kd2 = (p.X_dp - p.X_dpp) / (p.X_dp - p.X_ls)
    kq1 = (p.X_qpp - p.X_ls) / (p.X_qp - p.X_ls)
    kq2 = (p.X_qp - p.X_qpp) / (p.X_qp - p.X_ls)
    return kd1, kd2, kq1, kq2


@njit(cache=True, error_model="numpy", inline="always")
def _smib6_currents(delta, eqp, edp, psi1d, psi2q, p):
    """(I_d, I_q) from the two stator/network equations of (18.2), corrected (docs: models/smib#sixth-order): a 2×2
    solve.

    R I_d − (X''_q + X) I_q = k_q1 E'_d − k_q2 ψ_2q − V_th sin(δ − θ_th)
    (X''_d + X) I_d + R I_q = k_d1 E'_q + k_d2 ψ_1d − V_th cos(δ − θ_th)
    """
    kd1, kd2, kq1, kq2 = _flux_shares(p)
    r = p.R_s + p.R_th
    a = p.X_qpp + p.X_th
    c = p.X_dpp + p.X_th
    b1 = kq1 * edp - kq2 * psi2q - p.V_th * math.sin(delta - p.theta_th)
    b2 = kd1 * eqp + kd2 * psi1d - p.V_th * math.cos(delta - p.theta_th)
    det = r * r + a * c
    i_d = (r * b1 + a * b2) / det
    i_q = (r * b2 - c * b1) / det
    return i_d, i_q


@njit(cache=True, error_model="numpy", inline="always")
def _smib6_torque(eqp, edp, psi1d, psi2q, i_d, i_q, p):
    """T_e of (18.2), corrected.

    k_d1 E'_q I_q + k_d2 ψ_1d I_q + k_q1 E'_d I_d − k_q2 ψ_2q I_d + (X''_q − X''_d) I_d I_q
    """
    kd1, kd2, kq1, kq2 = _flux_shares(p)
    return (kd1 * eqp * i_q + kd2 * psi1d * i_q + kq1 * edp * i_d - kq2 * psi2q * i_d
            + (p.X_qpp - p.X_dpp) * i_d * i_q)


@njit(cache=True, error_model="numpy")
def smib6_deriv(t, x, u, p, dx):
    """Eq. (18.1), corrected (docs: models/smib#sixth-order)."""
    delta, omega, eqp, edp, psi1d, psi2q = x[0], x[1], x[2], x[3], x[4], x[5]
    i_d, i_q = _smib6_currents(delta, eqp, edp, psi1d, psi2q, p)
    te = _smib6_torque(eqp, edp, psi1d, psi2q, i_d, i_q, p)
    xd1 = p.X_dp - p.X_ls
    xq1 = p.X_qp - p.X_ls
    dx[0] = omega - p.omega_s
    dx[1] = p.omega_s / (2.0 * p.H) * (p.T_M - te - p.D * (omega - p.omega_s))
    dx[2] = (-eqp - (p.X_d - p.X_dp) * (i_d - (p.X_dp - p.X_dpp) / (xd1 * xd1) * (psi1d + xd1 * i_d - eqp))
             + u[0]) / p.T_do
    dx[3] = (-edp + (p.X_q - p.X_qp) * (i_q - (p.X_qp - p.X_qpp) / (xq1 * xq1) * (psi2q + xq1 * i_q + edp))) / p.T_qo
    dx[4] = (-psi1d + eqp - xd1 * i_d) / p.T_dopp
    dx[5] = (-psi2q - edp - xq1 * i_q) / p.T_qopp


@njit(cache=True, error_model="numpy")
def smib6_output(t, x, u, p, y):
    """Outputs (δ, ω, T_e, V_t); V_d, V_q of the terminal behind the Thevenin network
    (docs: models/smib#sixth-order)."""
    delta, eqp, edp, psi1d, psi2q = x[0], x[2], x[3], x[4], x[5]
    i_d, i_q = _smib6_currents(delta, eqp, edp, psi1d, psi2q, p)
    vd = p.V_th * math.sin(delta - p.theta_th) + p.R_th * i_d - p.X_th * i_q
    vq = p.V_th * math.cos(delta - p.theta_th) + p.R_th * i_q + p.X_th * i_d
    y[0] = delta
    y[1] = x[1]
    y[2] = _smib6_torque(eqp, edp, psi1d, psi2q, i_d, i_q, p)
    y[3] = math.sqrt(vd * vd + vq * vq)


class SMIB6(ContinuousBlock):
    """Two-axis SMIB plant with dampers (6th order), docs: models/smib#sixth-order, eqs. (18.1)–(18.2) corrected.

    Ports: input ``Efd`` [pu]; outputs ``delta`` [rad], ``omega`` [rad/s]
    (absolute), ``Te`` [pu], ``Vt`` [pu]. States ``delta``, ``omega``,
    ``Eqp`` (E'_q), ``Edp`` (E'_d), ``psi1d``, ``psi2q``.

    Notes
    -----
    With :math:`k_{d1} = (X''_d - X_{ls})/(X'_d - X_{ls})`, :math:`k_{d2} = 1 - k_{d1}` (and the q-axis alike):

    .. math::
        \\dot\\delta = \\omega - \\omega_s,\\qquad
        \\dot\\omega = \\frac{\\omega_s}{2H}\\bigl(T_M - T_e - D(\\omega-\\omega_s)\\bigr),

        T_e = k_{d1}E'_qI_q + k_{d2}\\psi_{1d}I_q + k_{q1}E'_dI_d - k_{q2}\\psi_{2q}I_d + (X''_q - X''_d)I_dI_q,

        T'_{do}\\dot E'_q = -E'_q - (X_d - X'_d)\\Bigl[I_d - \\frac{X'_d - X''_d}{(X'_d - X_{ls})^2}
            \\bigl(\\psi_{1d} + (X'_d - X_{ls})I_d - E'_q\\bigr)\\Bigr] + E_{fd},

        T'_{qo}\\dot E'_d = -E'_d + (X_q - X'_q)\\Bigl[I_q - \\frac{X'_q - X''_q}{(X'_q - X_{ls})^2}
            \\bigl(\\psi_{2q} + (X'_q - X_{ls})I_q + E'_d\\bigr)\\Bigr],

        T''_{do}\\dot\\psi_{1d} = -\\psi_{1d} + E'_q - (X'_d - X_{ls})I_d,\\qquad
        T''_{qo}\\dot\\psi_{2q} = -\\psi_{2q} - E'_d - (X'_q - X_{ls})I_q,

    and :math:`I_d, I_q` from the two linear stator/network equations of (18.2), solved at every evaluation
    (the matrix :math:`[[R, -(X''_q + X)], [X''_d + X, R]]` is nonsingular also when :math:`V_{th} = 0`).

    Examples
    --------
    >>> x, efd = smib6_equilibrium(SMIB6Params(), delta=0.744)
    >>> x.round(4).tolist(), round(efd, 4)
    ([0.744, 377.0, 1.3339, 0.165, 1.0976, -0.4802], 2.0758)
    """

    Params = SMIB6Params
    units = {"Efd": "pu", "delta": "rad", "omega": "rad/s", "Te": "pu", "Vt": "pu", "x.delta": "rad",
             "x.omega": "rad/s", "x.Eqp": "pu", "x.Edp": "pu", "x.psi1d": "pu", "x.psi2q": "pu"}
    deriv = staticmethod(smib6_deriv)
    output = staticmethod(smib6_output)

    def __init__(self, name: str, params: SMIB6Params | None = None) -> None:
        self.inputs = {"Efd": 1}
        self.outputs = {"delta": 1, "omega": 1, "Te": 1, "Vt": 1}
        self.states = ("delta", "omega", "Eqp", "Edp", "psi1d", "psi2q")
        super().__init__(name, params)

    def initial_state(self, params: SMIB6Params) -> np.ndarray:
        return smib6_equilibrium(params, delta=CHAPTER_STATE[0])[0]

    @classmethod
    def example(cls) -> SMIB6:
        return cls("smib6")


def smib6_equilibrium(params: SMIB6Params, *, delta: float, tol: float = 1e-12,
                      max_iter: int = 50) -> tuple[np.ndarray, float]:
    """Equilibrium state and field voltage ``E_fd*`` of :class:`SMIB6` for the rotor angle ``δ*``.

    Newton's method on the five equations dω/dt = 0, dE'_q/dt = dE'_d/dt =
    dψ_1d/dt = dψ_2q/dt = 0 for (E'_q, E'_d, ψ_1d, ψ_2q, E_fd), from the
    one-axis equilibrium (:func:`~slidingmode.plants.smib3_equilibrium`),
    to ``tol`` on the scaled residual (docs: models/smib#initialisation: never trust printed values).

    Returns
    -------
    (ndarray, float)
        ``(δ*, ω_s, E'_q, E'_d, ψ_1d, ψ_2q)`` and ``E_fd*``.

    Raises
    ------
    RuntimeError
        If Newton's method does not converge (no equilibrium near the one-axis one).
    """
    p = SMIB6("tmp", params).kernel_params(params)
    # every field of SMIB3Params (the one-axis machine and the infinite bus) is a field of SMIB6Params
    s3 = SMIB3Params(**{f.name: getattr(params, f.name) for f in fields_of(SMIB3Params)})
    x3, efd3 = smib3_equilibrium(s3, delta=delta)
    deriv = smib6_deriv.py_func
    scale = np.array([2.0 * params.H / params.omega_s, params.T_do, params.T_qo, params.T_dopp, params.T_qopp])

    def residual(z: np.ndarray) -> np.ndarray:
        x = np.array([delta, params.omega_s, z[0], z[1], z[2], z[3]])
        dx = np.zeros(6)
        deriv(0.0, x, np.array([z[4]]), p, dx)
        return dx[1:] * scale

    # start: the one-axis state with the damper fluxes at their steady values for E'_d = 0
    i_d, i_q = _smib6_currents.py_func(delta, x3[2], 0.0, x3[2], 0.0, p)
    z = np.array([x3[2], (params.X_q - params.X_qp) * i_q, x3[2] - (params.X_dp - params.X_ls) * i_d,
                  -(params.X_qp - params.X_ls) * i_q, efd3])
    for _ in range(max_iter):
        f = residual(z)
        if np.max(np.abs(f)) < tol:
            break
        J = np.empty((5, 5))
        for k in range(5):
            h = 1e-7 * max(1.0, abs(z[k]))
            zp, zm = z.copy(), z.copy()
            zp[k] += h
            zm[k] -= h
            J[:, k] = (residual(zp) - residual(zm)) / (2.0 * h)
        z = z - np.linalg.solve(J, f)
    else:
        raise RuntimeError(f"smib6_equilibrium: Newton's method did not converge at delta={delta} "
                           f"(residual {np.max(np.abs(residual(z))):.3g})")
    return np.array([delta, params.omega_s, z[0], z[1], z[2], z[3]]), float(z[4])
