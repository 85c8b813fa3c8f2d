"""Single machine infinite bus, one-axis (3rd order) model: the design model (docs: models/smib#third-order).

docs: models/smib#third-order (eqs. 18.3–18.5, corrected). State ``(δ, ω, E'_q)``, input
``E_fd``; Thevenin network ``V_th∠θ_th`` behind ``R_th + jX_th``. The network
quantities are parameters, so a fault is an :class:`~slidingmode.Event` that
switches ``V_th``, ``X_th`` (docs: models/smib#fault).
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import ContinuousBlock
from slidingmode.params import check_order, param, paramclass

__all__ = ["SMIB3", "SMIB3Params", "smib3_equilibrium"]


@paramclass
class SMIB3Params:
    """Parameters of the one-axis SMIB model (chapter values, docs: models/smib)."""

    omega_s: float = param(377.0, unit="rad/s", doc="synchronous electrical speed", gt=0)
    H: float = param(3.542, unit="s", doc="inertia constant", gt=0)
    D: float = param(0.0, unit="pu/(rad/s)", doc="damping on ω − ω_s", ge=0)
    T_M: float = param(0.6, unit="pu", doc="mechanical torque", ge=0)
    T_do: float = param(6.66, unit="s", doc="d-axis transient open-circuit time constant T'_do", gt=0)
    X_d: float = param(1.7572, unit="pu", doc="d-axis synchronous reactance", gt=0)
    X_q: float = param(1.5845, unit="pu", doc="q-axis synchronous reactance", gt=0)
    X_dp: float = param(0.4245, unit="pu", doc="d-axis transient reactance X'_d", gt=0)
    R_s: float = param(0.0, unit="pu", doc="stator resistance", ge=0)
    V_th: float = param(1.0, unit="pu", doc="Thevenin (infinite-bus) voltage magnitude", ge=0)
    theta_th: float = param(0.0, unit="rad", doc="Thevenin voltage angle")
    R_th: float = param(0.0, unit="pu", doc="Thevenin resistance", ge=0)
    X_th: float = param(0.65, unit="pu", doc="Thevenin reactance X_ep (docs: models/smib#parameters, corrected)", gt=0)

    def _check(self) -> None:
        check_order("SMIB3Params", self, ("X_dp", "X_d"), "pu")


@njit(cache=True, error_model="numpy", inline="always")
def _currents(delta, eq, p):
    """Stator currents (I_d, I_q) from the 2x2 algebraic network equations (eq. 18.5, corrected)."""
    r, x = p.R_s + p.R_th, p.X_th
    s = p.V_th * math.sin(delta - p.theta_th)
    c = p.V_th * math.cos(delta - p.theta_th)
    det = r * r + (p.X_q + x) * (p.X_dp + x)
    b2 = eq - c
    i_d = (-r * s + (p.X_q + x) * b2) / det
    i_q = (r * b2 + (p.X_dp + x) * s) / det
    return i_d, i_q


@njit(cache=True, error_model="numpy")
def smib3_deriv(t, x, u, p, dx):
    """Eqs. (18.3)-(18.4): swing equation and the E'_q flux decay."""
    delta, omega, eq = x[0], x[1], x[2]
    i_d, i_q = _currents(delta, eq, p)
    te = eq * i_q + (p.X_q - p.X_dp) * i_d * i_q
    dx[0] = omega - p.omega_s
    dx[1] = p.omega_s / (2.0 * p.H) * (p.T_M - p.D * (omega - p.omega_s) - te)
    dx[2] = (u[0] - eq - (p.X_d - p.X_dp) * i_d) / p.T_do


@njit(cache=True, error_model="numpy")
def smib3_output(t, x, u, p, y):
    """Outputs (δ, ω, T_e, V_t); V_t from the terminal voltage V_th + (R_th + jX_th) I."""
    i_d, i_q = _currents(x[0], x[2], p)
    vd = p.V_th * math.sin(x[0] - p.theta_th) + p.R_th * i_d - p.X_th * i_q
    vq = p.V_th * math.cos(x[0] - p.theta_th) + p.R_th * i_q + p.X_th * i_d
    y[0] = x[0]
    y[1] = x[1]
    y[2] = x[2] * i_q + (p.X_q - p.X_dp) * i_d * i_q
    y[3] = math.sqrt(vd * vd + vq * vq)


class SMIB3(ContinuousBlock):
    """One-axis SMIB plant (3rd order), docs: models/smib#third-order.

    Ports: input ``Efd`` [pu]; outputs ``delta`` [rad], ``omega`` [rad/s],
    ``Te`` [pu], ``Vt`` [pu]. States ``delta``, ``omega``, ``Eq`` (E'_q).

    Parameters
    ----------
    name : str
    params : SMIB3Params
    saliency : bool
        False applies the chapter's simplification X_q = X'_d.

    Notes
    -----
    .. math::
        \\dot\\delta = \\omega - \\omega_s,\\quad
        \\dot\\omega = \\frac{\\omega_s}{2H}(T_M - D(\\omega-\\omega_s) - T_e),\\quad
        T'_{do}\\dot E'_q = E_{fd} - E'_q - (X_d - X'_d) I_d

    with :math:`T_e = E'_q I_q + (X_q - X'_d) I_d I_q` and :math:`I_d, I_q`
    from the linear network equations of eq. (18.5) as corrected.

    Examples
    --------
    >>> x, efd = smib3_equilibrium(SMIB3Params(), delta=0.744)
    >>> round(float(x[2]), 4), round(efd, 4)
    (1.3339, 2.0758)
    """

    Params = SMIB3Params
    units = {"Efd": "pu", "delta": "rad", "omega": "rad/s", "Te": "pu", "Vt": "pu",
             "x.delta": "rad", "x.omega": "rad/s", "x.Eq": "pu"}
    deriv = staticmethod(smib3_deriv)
    output = staticmethod(smib3_output)

    def __init__(self, name: str, params: SMIB3Params | None = None, *, saliency: bool = True) -> None:
        self.saliency = bool(saliency)
        self.inputs = {"Efd": 1}
        self.outputs = {"delta": 1, "omega": 1, "Te": 1, "Vt": 1}
        self.states = ("delta", "omega", "Eq")
        super().__init__(name, params)

    def kernel_values(self, params: SMIB3Params) -> dict:
        values = super().kernel_values(params)
        if not self.saliency:
            values["X_q"] = params.X_dp
        return values

    def initial_state(self, params: SMIB3Params) -> np.ndarray:
        return smib3_equilibrium(params, delta=0.744, saliency=self.saliency)[0]

    @classmethod
    def example(cls) -> SMIB3:
        return cls("smib")


def smib3_equilibrium(params: SMIB3Params, *, delta: float, saliency: bool = True) -> tuple[np.ndarray, float]:
    """Equilibrium state ``(δ*, ω_s, E'_q*)`` and field voltage ``E_fd*`` for a rotor angle ``δ*``.

    Solves ``T_e(δ*, E'_q) = T_M - 0`` (quadratic in E'_q, the root on the
    physical branch) and ``E_fd* = E'_q + (X_d - X'_d) I_d``.
    """
    p = SMIB3(name="tmp", params=params, saliency=saliency).kernel_params(params)
    # I_d = a_d E + c_d, I_q = a_q E + c_q (both linear in E'_q)
    i_d0, i_q0 = _currents.py_func(delta, 0.0, p)
    i_d1, i_q1 = _currents.py_func(delta, 1.0, p)
    a_d, c_d, a_q, c_q = i_d1 - i_d0, i_d0, i_q1 - i_q0, i_q0
    k = p.X_q - p.X_dp
    # Te(E) = E (a_q E + c_q) + k (a_d E + c_d)(a_q E + c_q) - T_M = 0
    coeffs = [a_q + k * a_d * a_q, c_q + k * (a_d * c_q + c_d * a_q), k * c_d * c_q - params.T_M]
    roots = np.roots(coeffs)
    real = sorted(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
    if not real:
        raise ValueError(f"smib3_equilibrium: no positive E'_q gives T_e = T_M={params.T_M} at delta={delta}")
    eq = real[0]
    i_d, _ = _currents.py_func(delta, eq, p)
    efd = eq + (params.X_d - params.X_dp) * i_d
    return np.array([delta, params.omega_s, eq]), float(efd)
