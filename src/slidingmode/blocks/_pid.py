"""Sampled PID controller: the linear baseline beside the sliding-mode laws.

A discrete block with feedthrough: at its sample instant t_k it reads the error ``e`` and writes

.. math::

    u_k = u_{ff} + k_p e_k + I_k + d_k,\\qquad
    d_k = \\frac{t_f d_{k-1} + k_d (e_k - e_{k-1})}{t_f + \\tau},\\qquad
    I_{k+1} = \\mathrm{clip}(I_k + \\tau k_i e_k, \\pm I_{max})

(forward-Euler integral, clamped: anti-windup by clamping the integral *state*; filtered backward
difference, ``t_f = 0`` the plain difference (e_k − e_(k−1))/τ). This is the shape of the Inteco rig's
"PID Controller" blocks (P + I/s + D s, the integral term saturated at ±S; ``TRAS_PID_Cross.mdl`` of
RolandBistrischi/Twin-Rotor-System), with two documented differences: the integral state itself is
clamped (the rig's block saturates only the integrator's output, so its state winds up), and the derivative
is the sampled difference with an optional first-order filter (the rig's "true derivative" at 10 ms is the
same difference).
"""

from __future__ import annotations

from slidingmode._jit import njit
from slidingmode.blocks._base import DiscreteBlock
from slidingmode.params import param, paramclass

__all__ = ["PID", "PIDParams", "pid_update"]


@paramclass
class PIDParams:
    """Parameters of :class:`PID`.

    Examples
    --------
    >>> PIDParams(kp=2.0).i_limit
    1.0
    >>> PIDParams(tf=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: PIDParams.tf=-1.0 [s] must be >= 0
    """

    kp: float = param(1.0, unit="[u]/[e]", doc="proportional gain")
    ki: float = param(0.0, unit="[u]/([e] s)", doc="integral gain")
    kd: float = param(0.0, unit="[u] s/[e]", doc="derivative gain")
    tf: float = param(0.0, unit="s", doc="derivative filter time constant (0: plain backward difference)", ge=0)
    i_limit: float = param(1.0, unit="[u]", doc="clamp on the integral term |I| <= i_limit", gt=0)
    u_ff: float = param(0.0, unit="[u]", doc="constant feed-forward (a hover bias)")


@njit(cache=True, error_model="numpy")
def pid_update(x, u, p, tau, y):
    """One sample: ``y = u_ff + kp e + I + d``; then ``I += tau ki e`` (clamped), ``e_prev = e``, ``d`` kept."""
    e = u[0]
    d = (p.tf * x[2] + p.kd * (e - x[1])) / (p.tf + tau)
    y[0] = p.u_ff + p.kp * e + x[0] + d
    i_new = x[0] + tau * p.ki * e
    x[0] = min(p.i_limit, max(-p.i_limit, i_new))
    x[1] = e
    x[2] = d


class PID(DiscreteBlock):
    """Sampled PID with a clamped integral and a filtered difference (module docstring for the equations).

    Input ``e`` (width 1, the error, reference minus measurement for a positive-gain loop); output ``u``;
    states ``I`` (the integral term, in units of u), ``e_prev`` (the last error sample) and ``d`` (the
    derivative term). Start ``e_prev`` at e(0) to avoid a derivative kick at the first sample
    (``x0={"<path>.x.e_prev": e0}``). Kernel parameters ``p.kp``, ``p.ki``, ``p.kd``, ``p.tf``,
    ``p.i_limit``, ``p.u_ff``.

    Examples
    --------
    >>> import numpy as np
    >>> pid = PID("pid", PIDParams(kp=2.0, ki=10.0, kd=0.1), sample_period=0.01)
    >>> x, y = np.array([0.0, 0.5, 0.0]), np.zeros(1)
    >>> pid.update(x, np.array([1.0]), pid.kernel_params(), 0.01, y)
    >>> round(float(y[0]), 6), np.round(x, 6).tolist()   # 2·1 + 0 + 0.1·(1 − 0.5)/0.01
    (7.0, [0.1, 1.0, 5.0])
    """

    Params = PIDParams
    kernels = {"euler": pid_update}
    feedthrough = True

    def __init__(self, name: str, params: PIDParams | None = None, *, sample_period: float,
                 discretization: str | None = None) -> None:
        self.inputs, self.outputs, self.states = {"e": 1}, {"u": 1}, ("I", "e_prev", "d")
        super().__init__(name, params, sample_period=sample_period, discretization=discretization)

    @classmethod
    def example(cls) -> PID:
        return cls("pid", PIDParams(kp=2.0, ki=1.0, kd=0.1, tf=0.02), sample_period=1e-3)
