"""Twin-rotor helicopter, Inteco TRAS (2-DOF): the plant of the chapter's §18.3, docs: models/twin-rotor.

Eq. (18.22) is the Inteco "Two Rotor Aero-dynamical System" model (User's Manual §3.2, eqs. 5–8) with
the chapter's typos fixed (docs: models/twin-rotor#model): pitch θ and azimuth ψ of a beam carrying a main (vertical
thrust) and a tail (horizontal thrust) rotor, each rotor a first-order lag through its static rpm curve.

State ``(θ, Ω_v, ψ, Ω_h, ū_v, ū_h)``; inputs ``uv`` (main rotor) and ``uh`` (tail rotor), normalised
PWM in [−1, 1] (±24 V on the rig). The PWM saturation is *not* inside the plant: a
:class:`~slidingmode.blocks.Saturation` block in front of it makes it visible in the diagram
(every effect is a block, never a clip inside a plant).
The rotor states ū stay in [−1, 1] by themselves when the inputs do (dū/dt = K(u − ū)/H′(ū) points
inwards at ±1, H′ > 0 there), so the model's "ū clipped to [−1, 1]" (docs: models/twin-rotor#model) is an invariant
here, not a clip;
the rpm curves are only fitted on [−1, 1], so feeding |u| > 1 extrapolates them.

Two integrations of the same equations (one text, :func:`_tras_terms`):

- :class:`TRAS`, a continuous block integrated by the engine's Runge–Kutta method. Measured
  (``tests/test_tras.py``, ``tras_rk4_stability_limit``): classical RK4 at h = 1e-4 s is stable with the
  ``seed`` set's damping wherever the beam flies in the chapter's scenarios. The stiffest mode is the
  azimuth damping λ = (f_h + a2|ω_h|)/J_h(θ) ≤ 6.9e3 1/s at θ = 0 (hλ = 0.69 against RK4's real-axis limit
  2.785); J_h(θ) shrinks towards ±π/2, and hλ passes 2.785 for |θ| > 1.169 rad at full tail speed.
- :class:`TRASSemiImplicit`, a discrete block that steps itself at its sample period h, semi-implicit in
  the damping (docs: models/scenarios#tras-seed): the integration the reference values were made with, unconditionally
  stable
  in the damping (the seed set with physical pairing winds the beam through ±π/2). Kernels stay pure: the
  step is a map ``x_(k+1) = step(x_k, u_k, p, h)`` with u held over the step
  (no hidden state: everything that evolves is state the engine carries).

Static curves [lit data: Inteco ``tras_char.mat``, degree-5 least-squares refits, docs: models/twin-rotor#curves]:
``ω = H(ū)`` [rpm] and the thrust ``F(ω)`` [N], polynomials with the highest power first.
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import ContinuousBlock, DiscreteBlock
from slidingmode.params import param, paramclass

__all__ = ["TRAS", "TRASParams", "TRASSemiImplicit", "TRAS_CURVES", "TRAS_SETS", "tras_params", "tras_hover",
           "tras_rest_pitch", "tras_rk4_stability_limit", "RK4_REAL_LIMIT"]

RPM_TO_RAD_S = 2.0 * math.pi / 60.0

#: Static curves of the Inteco TRAS [lit data: ``tras_char.mat`` of RolandBistrischi/Twin-Rotor-System, 81 points
#: each; degree-5 least-squares refits, highest power first; docs: models/twin-rotor#curves]. ``H_v``, ``H_h``: ū -> ω
#: [rpm]
#: (fit RMS 80 and 41 rpm, monotone on [−1, 1]); ``F_v``, ``F_h``: ω [rpm] -> thrust [N] (RMS 0.010 and
#: 0.009 N on |ω| <= 3950 and 7500 rpm). The fits do not pass through 0: H(0) ≈ −8.4 / −9.2 rpm,
#: F_v(0) = −0.0142 N, F_h(0) = +0.0091 N (within the fit RMS; see :func:`tras_rest_pitch`).
TRAS_CURVES = {
    "H_v": (3465.52, -30.6694, -6260.52, 24.1734, 6792.28, -8.3674),
    "H_h": (2171.01, -173.47, -4470.67, 303.133, 9838.91, -9.20385),
    "F_v": (-7.30692e-19, -3.79285e-16, 2.40674e-11, 1.86943e-08, 2.89121e-05, -0.0142021),
    "F_h": (-2.561e-20, 4.09653e-17, 3.16711e-12, -7.34253e-09, 2.12932e-05, 0.00913551),
}

_CURVE_DOC = "polynomial coefficients, highest power first (docs: models/twin-rotor#curves)"


@paramclass
class TRASParams:
    """Parameters of the TRAS model, eq. (18.22) as corrected (docs: models/twin-rotor#model); default: the ``inteco``
    set.

    The named sets are :func:`tras_params` ``("inteco" | "seed" | "inteco-manual")``. ``c_theta`` and ``m_J``
    are the two structural differences between the Inteco model and the chapter's printed one, as weights
    (0 or 1; values in between interpolate) so that one kernel serves both without branching.

    Examples
    --------
    >>> TRASParams().J_v, tras_params("seed").f_h
    (0.030058, 90.0)
    >>> TRASParams(D=-0.01)
    Traceback (most recent call last):
    ...
    ValueError: TRASParams.D=-0.01 [kg m^2] must be >= 0
    """

    J_v: float = param(0.030058, unit="kg m^2", doc="moment of inertia about the pitch axis", gt=0)
    l_m: float = param(0.202, unit="m", doc="arm of the main rotor", gt=0)
    l_t: float = param(0.216, unit="m", doc="arm of the tail rotor", gt=0)
    gAB: float = param(-0.050058, unit="N m", doc="gravity torque coefficient g(A − B) on cos θ")
    gC: float = param(0.093601, unit="N m", doc="gravity torque coefficient g C on sin θ", ge=0)
    H_c: float = param(0.021248, unit="kg m^2", doc="centrifugal coefficient of −H_c Ω_h² sin θ cos θ", ge=0)
    D: float = param(0.0009096, unit="kg m^2", doc="azimuth inertia coefficient of sin² θ", ge=0)
    E: float = param(0.0247, unit="kg m^2", doc="azimuth inertia coefficient of cos² θ", ge=0)
    F: float = param(0.0021, unit="kg m^2", doc="constant azimuth inertia", ge=0)
    f_v: float = param(0.012710, unit="N m s/rad", doc="viscous friction on the pitch rate", ge=0)
    f_h: float = param(0.0058900, unit="N m s/rad", doc="viscous friction on the azimuth rate", ge=0)
    a1: float = param(0.0, unit="N m s^2/rad^2", doc="propeller damping a1|ω_v| on Ω_v (|ω_v| in rad/s)", ge=0)
    a2: float = param(0.0, unit="N m s^2/rad^2", doc="propeller damping a2|ω_h| on Ω_h (|ω_h| in rad/s)", ge=0)
    k_hv: float = param(0.0041750, unit="N m", doc="cross torque on the pitch per unit u_h")
    k_vh: float = param(0.017820, unit="N m", doc="cross torque on the azimuth per unit u_v")
    K_v: float = param(6100.0, unit="rpm/s", doc="main rotor gain K = 1/I of dū_v/dt = K(u_v − ū_v)/H_v′(ū_v)", gt=0)
    K_h: float = param(37000.0, unit="rpm/s", doc="tail rotor gain of dū_h/dt = K(u_h − ū_h)/H_h′(ū_h)", gt=0)
    c_theta: float = param(1.0, unit="-", doc="weight of cos θ on k_vh u_v: 1 Inteco (× cos θ), 0 seed (× 1)",
                           ge=0, le=1)
    m_J: float = param(1.0, unit="-", doc="weight of the dJ_h/dt Ω_h term: 1 Inteco (kept), 0 seed (dropped)",
                       ge=0, le=1)
    H_v: np.ndarray = param(TRAS_CURVES["H_v"], unit="rpm", doc="main rpm curve ω_v = H_v(ū_v), " + _CURVE_DOC,
                            shape=(6,))
    H_h: np.ndarray = param(TRAS_CURVES["H_h"], unit="rpm", doc="tail rpm curve ω_h = H_h(ū_h), " + _CURVE_DOC,
                            shape=(6,))
    F_v: np.ndarray = param(TRAS_CURVES["F_v"], unit="N", doc="main thrust F_v(ω_v), ω in rpm, " + _CURVE_DOC,
                            shape=(6,))
    F_h: np.ndarray = param(TRAS_CURVES["F_h"], unit="N", doc="tail thrust F_h(ω_h), ω in rpm, " + _CURVE_DOC,
                            shape=(6,))

    def _check(self) -> None:
        if not (self.E + self.F > 0 and self.D + self.F > 0):
            raise ValueError(f"TRASParams: J_h(θ) = D sin²θ + E cos²θ + F must be > 0 for every θ: "
                             f"D + F = {self.D + self.F!r} and E + F = {self.E + self.F!r} [kg m^2] must be > 0")
        grid = np.linspace(-1.0, 1.0, 401)
        for name in ("H_v", "H_h"):
            slope = np.polyval(np.polyder(np.asarray(getattr(self, name))), grid)
            if not np.all(slope > 0):
                raise ValueError(f"TRASParams.{name}: the rpm curve must be increasing on [−1, 1] "
                                 f"(H′ = {slope.min():.4g} rpm at ū = {grid[np.argmin(slope)]:.3g}); its "
                                 "derivative divides the rotor equation dū/dt = K(u − ū)/H′(ū)")


def _set(**kw) -> dict:
    return kw


#: The named parameter sets of docs: models/twin-rotor#parameters (field -> value; the curves are :data:`TRAS_CURVES` in
#: all).
TRAS_SETS = {
    # [lit: Inteco TRAS_2dof_model.mdl]; D, E from E − D = 0.023790, D + F = 0.0030096 with F = 0.0021
    "inteco": _set(),
    # the chapter's values [ch], signs fixed (docs: models/twin-rotor#parameters): g(A−B) = 9.8 (1.0671 − 1.4678), gC =
    # 9.8·0.0044,
    # H_c = A + B + C (dimensionally wrong, as printed), k_hv = +18, k_vh = +20 (no cos θ), no dJ_h/dt term;
    # rotor gains and curves are Inteco's [assumed]
    "seed": _set(J_v=0.02421, gAB=9.8 * (1.0671 - 1.4678), gC=9.8 * 0.0044, H_c=1.0671 + 1.4678 + 0.0044,
                 D=0.0006225, E=0.0224, F=0.0021, f_v=45.0, f_h=90.0, a1=0.1, a2=0.1, k_hv=18.0, k_vh=20.0,
                 c_theta=0.0, m_J=0.0),
    # the Inteco manual's physical sums (docs: models/twin-rotor#parameters, optional set)
    "inteco-manual": _set(J_v=0.0307, gAB=-0.0536, gC=0.1088, H_c=0.02876, D=0.0013, E=0.0279, F=0.0021),
}


def tras_params(name: str = "inteco", **changes) -> TRASParams:
    """The named parameter set ``name`` of docs: models/twin-rotor#parameters, with optional field ``changes``.

    Parameters
    ----------
    name : {"inteco", "seed", "inteco-manual"}
        ``inteco``: identified values of the rig (default); ``seed``: the chapter's values with the signs
        fixed; ``inteco-manual``: the manual's physical sums.
    **changes
        Field values replacing the set's (e.g. ``K_v=1e6`` removes the main rotor lag).

    Examples
    --------
    >>> p = tras_params("seed")
    >>> round(p.gAB, 4), p.k_hv, p.c_theta, p.m_J
    (-3.9269, 18.0, 0.0, 0.0)
    >>> tras_params("inteco", K_v=1e6).K_v
    1000000.0
    >>> tras_params("nope")
    Traceback (most recent call last):
    ...
    ValueError: tras_params: name='nope'; expected one of ['inteco', 'inteco-manual', 'seed']
    """
    if name not in TRAS_SETS:
        raise ValueError(f"tras_params: name={name!r}; expected one of {sorted(TRAS_SETS)}")
    return TRASParams(**{**TRAS_SETS[name], **changes})


# --------------------------------------------------------------------------- the equations, written once
@njit(cache=True, error_model="numpy", inline="always")
def _poly(c, x):
    """Horner evaluation of the polynomial ``c`` (highest power first) at ``x``."""
    acc = 0.0 * x
    for i in range(c.shape[0]):
        acc = acc * x + c[i]
    return acc


@njit(cache=True, error_model="numpy", inline="always")
def _dpoly(c, x):
    """Derivative of the polynomial ``c`` (highest power first) at ``x``."""
    n = c.shape[0] - 1
    acc = 0.0 * x
    for i in range(n):
        acc = acc * x + (n - i) * c[i]
    return acc


@njit(cache=True, error_model="numpy", inline="always")
def _tras_terms(x, uv, uh, p):
    """Every term of eq. (18.22) at state ``x`` and held inputs ``uv``, ``uh`` (docs: models/twin-rotor#model).

    Returns ``(tv, bv, J_h, th, bh, duv, duh, wv, wh)``: the pitch torque without its damping ``tv`` and the
    damping coefficient ``bv`` (J_v dΩ_v/dt = tv − bv Ω_v), the azimuth inertia ``J_h``, torque ``th`` and
    damping ``bh`` (J_h dΩ_h/dt = th − bh Ω_h), the rotor derivatives dū/dt and the rotor speeds [rpm].
    """
    theta, om_v, om_h, ubv, ubh = x[0], x[1], x[3], x[4], x[5]
    s = math.sin(theta)
    c = math.cos(theta)
    wv = _poly(p.H_v, ubv)
    wh = _poly(p.H_h, ubh)
    tv = (p.l_m * _poly(p.F_v, wv) + p.gAB * c - p.gC * s - p.H_c * om_h * om_h * s * c + p.k_hv * uh)
    bv = p.f_v + p.a1 * abs(wv) * RPM_TO_RAD_S
    J_h = p.D * s * s + p.E * c * c + p.F
    th = (p.l_t * _poly(p.F_h, wh) * c + p.k_vh * uv * (1.0 - p.c_theta + p.c_theta * c)
          - p.m_J * 2.0 * (p.D - p.E) * s * c * om_v * om_h)
    bh = p.f_h + p.a2 * abs(wh) * RPM_TO_RAD_S
    duv = p.K_v * (uv - ubv) / _dpoly(p.H_v, ubv)
    duh = p.K_h * (uh - ubh) / _dpoly(p.H_h, ubh)
    return tv, bv, J_h, th, bh, duv, duh, wv, wh


@njit(cache=True, error_model="numpy")
def tras_deriv(t, x, u, p, dx):
    """Eq. (18.22), corrected (docs: models/twin-rotor#model): dx/dt of (θ, Ω_v, ψ, Ω_h, ū_v, ū_h);
    ``u = (u_v, u_h)``."""
    tv, bv, J_h, th, bh, duv, duh, wv, wh = _tras_terms(x, u[0], u[1], p)
    dx[0] = x[1]
    dx[1] = (tv - bv * x[1]) / p.J_v
    dx[2] = x[3]
    dx[3] = (th - bh * x[3]) / J_h
    dx[4] = duv
    dx[5] = duh


@njit(cache=True, error_model="numpy")
def tras_output(t, x, u, p, y):
    """Outputs ``(θ, ψ, ω_v, ω_h)``: the measured angles [rad] and the rotor speeds [rpm]."""
    y[0] = x[0]
    y[1] = x[2]
    y[2] = _poly(p.H_v, x[4])
    y[3] = _poly(p.H_h, x[5])


@njit(cache=True, error_model="numpy")
def tras_semi_implicit_output(x, p, y):
    """Outputs of the discrete twin: the same as :func:`tras_output`, from the state alone."""
    y[0] = x[0]
    y[1] = x[2]
    y[2] = _poly(p.H_v, x[4])
    y[3] = _poly(p.H_h, x[5])


@njit(cache=True, error_model="numpy")
def tras_semi_implicit_update(x, u, p, tau):
    """One step of length ``tau`` semi-implicit in the damping (docs: models/scenarios#tras-seed), u held.

    Every term is evaluated at the old state; then ``Ω⁺ = (Ω + τ·rhs/J)/(1 + τ·b/J)`` for both rates
    (the damping ``b Ω`` taken at Ω⁺), the angles advance with the new rates (``θ⁺ = θ + τ Ω_v⁺``) and
    each rotor lag is implicit in its own state, ``ū⁺ = (ū + τ k u)/(1 + τ k)`` with ``k = K/H′(ū)``
    (a convex combination: ū stays in [−1, 1] when u does).
    """
    tv, bv, J_h, th, bh, duv, duh, wv, wh = _tras_terms(x, u[0], u[1], p)
    kv = p.K_v / _dpoly(p.H_v, x[4])
    kh = p.K_h / _dpoly(p.H_h, x[5])
    om_v = (x[1] + tau * tv / p.J_v) / (1.0 + tau * bv / p.J_v)
    om_h = (x[3] + tau * th / J_h) / (1.0 + tau * bh / J_h)
    x[0] = x[0] + tau * om_v
    x[1] = om_v
    x[2] = x[2] + tau * om_h
    x[3] = om_h
    x[4] = (x[4] + tau * kv * u[0]) / (1.0 + tau * kv)
    x[5] = (x[5] + tau * kh * u[1]) / (1.0 + tau * kh)


_STATES = ("theta", "Omega_v", "psi", "Omega_h", "ubar_v", "ubar_h")
_INPUTS = {"uv": 1, "uh": 1}
_OUTPUTS = {"theta": 1, "psi": 1, "omega_v": 1, "omega_h": 1}
_UNITS = {"uv": "-", "uh": "-", "theta": "rad", "psi": "rad", "omega_v": "rpm", "omega_h": "rpm", "x.theta": "rad",
          "x.Omega_v": "rad/s", "x.psi": "rad", "x.Omega_h": "rad/s", "x.ubar_v": "-", "x.ubar_h": "-"}


class TRAS(ContinuousBlock):
    """Inteco two-rotor aero-dynamical system, eq. (18.22) as corrected in docs: models/twin-rotor#model.

    Ports: inputs ``uv`` (main rotor), ``uh`` (tail rotor), normalised PWM [−1, 1] (put a
    :class:`~slidingmode.blocks.Saturation` in front); outputs ``theta`` [rad] (pitch), ``psi`` [rad]
    (azimuth), ``omega_v``, ``omega_h`` [rpm] (rotor speeds). States ``theta`` [rad], ``Omega_v``
    [rad/s], ``psi`` [rad], ``Omega_h`` [rad/s], ``ubar_v``, ``ubar_h`` [-] (rotor equivalent-control
    states, ω = H(ū)).

    Parameters
    ----------
    name : str
    params : TRASParams, optional
        Default: the ``inteco`` set; :func:`tras_params` gives the others.

    Notes
    -----
    .. math::

        \\dot{\\bar u}_v = K_v \\frac{u_v - \\bar u_v}{H_v'(\\bar u_v)},\\quad \\omega_v = H_v(\\bar u_v),
        \\qquad J_v \\dot\\Omega_v = l_m F_v(\\omega_v) + g(A-B)\\cos\\theta - gC\\sin\\theta
        - H_c \\Omega_h^2 \\sin\\theta\\cos\\theta - (f_v + a_1|\\omega_v|)\\Omega_v + k_{hv} u_h

        J_h(\\theta)\\dot\\Omega_h = l_t F_h(\\omega_h)\\cos\\theta - (f_h + a_2|\\omega_h|)\\Omega_h
        + k_{vh} u_v c_\\theta - m_J\\,2(D - E)\\sin\\theta\\cos\\theta\\,\\Omega_v\\Omega_h,\\qquad
        J_h = D\\sin^2\\theta + E\\cos^2\\theta + F

    with :math:`c_\\theta = 1 - w + w\\cos\\theta` (``w = c_theta``), |ω| in rad/s in the damping terms,
    ω in rpm in the curves. The kernels have no branch on the state (the symbolic trace of
    :func:`slidingmode.design.symbolic_model` reproduces them).

    Examples
    --------
    >>> plant = TRAS("heli")
    >>> plant.inputs, plant.outputs["theta"], plant.states[:2]
    ({'uv': 1, 'uh': 1}, 1, ('theta', 'Omega_v'))
    >>> dx = np.zeros(6)
    >>> tras_deriv(0.0, np.zeros(6), np.zeros(2), plant.kernel_params(), dx)
    >>> round(float(dx[1]), 4)   # at θ = 0, rotors off: g(A − B)/J_v plus the fit's F_v(H_v(0)) offset
    -1.7624
    """

    Params = TRASParams
    units = _UNITS
    deriv = staticmethod(tras_deriv)
    output = staticmethod(tras_output)

    def __init__(self, name: str, params: TRASParams | None = None) -> None:
        self.inputs, self.outputs, self.states = dict(_INPUTS), dict(_OUTPUTS), _STATES
        super().__init__(name, params)

    @classmethod
    def example(cls) -> TRAS:
        return cls("tras")


class TRASSemiImplicit(DiscreteBlock):
    """The TRAS stepped semi-implicitly in the damping at its sample period (docs: models/scenarios#tras-seed).

    The same equations, ports, states and parameters as :class:`TRAS` (one text, :func:`_tras_terms`): inputs
    ``uv``, ``uh`` [-]; outputs ``theta``, ``psi`` [rad], ``omega_v``, ``omega_h`` [rpm]; states ``theta``,
    ``Omega_v``, ``psi``, ``Omega_h``, ``ubar_v``, ``ubar_h``. But a
    discrete block: at each sample instant t_k its outputs are read from x_k, and after the engine's pass it
    takes one step of length ``sample_period`` with the inputs of t_k held
    (:func:`tras_semi_implicit_update`). Set ``sample_period`` to the plant step h (the grid's ``dt`` for a
    plant stepping at every engine step). First order in h; unconditionally stable in the damping, which
    the explicit Runge–Kutta methods are only for h·(f_h + a2|ω_h|)/J_h(θ) below their limit
    (:func:`tras_rk4_stability_limit`).

    Examples
    --------
    >>> plant = TRASSemiImplicit("heli", tras_params("seed"), sample_period=1e-4)
    >>> plant.feedthrough, plant.discretization, plant.states == TRAS("h").states
    (False, 'semi_implicit', True)
    """

    Params = TRASParams
    units = _UNITS
    kernels = {"semi_implicit": tras_semi_implicit_update}
    output_kernel = staticmethod(tras_semi_implicit_output)
    feedthrough = False

    def __init__(self, name: str, params: TRASParams | None = None, *, sample_period: float,
                 discretization: str = "semi_implicit") -> None:
        self.inputs, self.outputs, self.states = dict(_INPUTS), dict(_OUTPUTS), _STATES
        super().__init__(name, params, sample_period=sample_period, discretization=discretization)

    @classmethod
    def example(cls) -> TRASSemiImplicit:
        return cls("tras_si", tras_params("seed"), sample_period=1e-4)


# --------------------------------------------------------------------------- operating points and numbers
def _bisect(fn, lo: float, hi: float, what: str) -> float:
    flo, fhi = fn(lo), fn(hi)
    if flo * fhi > 0:
        raise ValueError(f"{what}: no solution in [{lo}, {hi}] (the values at the ends have the same sign)")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        fm = fn(mid)
        if fm == 0.0 or hi - lo < 1e-15:
            return mid
        if (fm > 0) == (fhi > 0):
            hi, fhi = mid, fm
        else:
            lo, flo = mid, fm
    return 0.5 * (lo + hi)


def tras_hover(params: TRASParams | None = None, *, theta: float = 0.0) -> tuple[float, float, float]:
    """Main-rotor input that holds the pitch at ``theta`` at rest (Ω = 0, u_h = 0): ``(u_v, ω_v, F_v)``.

    Solves ``l_m F_v(H_v(u_v)) + g(A−B) cos θ − gC sin θ = 0`` on [−1, 1] (the static balance of the pitch
    row of eq. 18.22; ū_v = u_v at rest). The check of docs: models/twin-rotor#curves: Inteco hover at θ = 0 needs
    F_v = 0.248 N, ω_v ≈ 1890 rpm, u_v ≈ 0.29 (the degree-5 refit gives 0.304).

    Returns
    -------
    (u_v [-], ω_v [rpm], F_v [N])

    Examples
    --------
    >>> u, w, f = tras_hover()
    >>> round(u, 3), round(w), round(f, 4)
    (0.304, 1892, 0.2478)
    """
    p = TRASParams() if params is None else params
    need = -(p.gAB * math.cos(theta) - p.gC * math.sin(theta))

    def thrust(u: float) -> float:
        return p.l_m * float(np.polyval(p.F_v, np.polyval(p.H_v, u))) - need

    u = _bisect(thrust, -1.0, 1.0, f"tras_hover: theta={theta!r} [rad]")
    w = float(np.polyval(p.H_v, u))
    return u, w, float(np.polyval(p.F_v, w))


def tras_rest_pitch(params: TRASParams | None = None) -> float:
    """Pitch at rest with both inputs 0 (ū = 0, Ω = 0): the root of the pitch torque in (−π/2, π/2).

    ``l_m F_v(H_v(0)) + g(A−B) cos θ − gC sin θ = 0``. With curves through the origin this is
    ``atan2(g(A−B), gC)`` (Inteco: −0.491 rad, the beam hangs tail down); the refits' offset
    F_v(H_v(0)) = −0.0145 N moves it to −0.519 rad. The azimuth is at rest only if the tail curve passes through
    the origin too: the refit leaves l_t F_h(H_h(0)) ≈ 1.9e-3 N m, a drift Ω_h = l_t F_h cos θ / f_h.

    Examples
    --------
    >>> round(tras_rest_pitch(), 3), round(tras_rest_pitch(tras_params(F_v=np.zeros(6), H_v=[0, 0, 0, 0, 1, 0])), 3)
    (-0.519, -0.491)
    """
    p = TRASParams() if params is None else params
    f0 = p.l_m * float(np.polyval(p.F_v, np.polyval(p.H_v, 0.0)))

    def torque(theta: float) -> float:
        return f0 + p.gAB * math.cos(theta) - p.gC * math.sin(theta)

    return _bisect(torque, -0.5 * math.pi + 1e-12, 0.5 * math.pi - 1e-12, "tras_rest_pitch")


#: Where the classical RK4 stability region meets the negative real axis: |h λ| < 2.785293563405282.
RK4_REAL_LIMIT = 2.785293563405282


def tras_rk4_stability_limit(params: TRASParams, *, h: float, omega_h: float = 7500.0) -> float:
    """Largest |θ| [rad] at which RK4 with step ``h`` is stable in the azimuth damping (else π/2).

    The stiffest decoupled mode of eq. (18.22) with large damping is ``λ = −(f_h + a2|ω_h|)/J_h(θ)``; RK4
    is stable for ``h|λ| < 2.785`` (:data:`RK4_REAL_LIMIT`). ``J_h`` decreases from E + F at θ = 0 to
    D + F at ±π/2, so the limit is an angle. The pitch damping (f_v + a1|ω_v|)/J_v does not depend on θ and
    is returned as a ``ValueError`` if it alone is unstable.

    Examples
    --------
    >>> round(tras_rk4_stability_limit(tras_params("seed"), h=1e-4), 3)
    1.169
    >>> tras_rk4_stability_limit(tras_params("inteco"), h=1e-4) == math.pi / 2
    True
    """
    p = params
    w = abs(omega_h) * RPM_TO_RAD_S
    bh = p.f_h + p.a2 * w
    bv = p.f_v + p.a1 * 3950.0 * RPM_TO_RAD_S
    if h * bv / p.J_v >= RK4_REAL_LIMIT:
        raise ValueError(f"tras_rk4_stability_limit: h={h!r} [s] is unstable in the pitch damping "
                         f"(h (f_v + a1|ω_v|)/J_v = {h * bv / p.J_v:.3g} >= {RK4_REAL_LIMIT:.4g})")
    need = h * bh / RK4_REAL_LIMIT  # J_h must exceed this
    if p.D + p.F >= need:
        return 0.5 * math.pi
    if p.E + p.F <= need:
        return 0.0
    # D sin² + E cos² + F = need  ->  cos² θ = (need − D − F)/(E − D)
    return math.acos(math.sqrt((need - p.D - p.F) / (p.E - p.D)))
