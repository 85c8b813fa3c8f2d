"""Impedance control laws of bilateral teleoperation (eqs. (18.30)-(18.36) as corrected in docs: models/teleoperation).

Master impedance control (18.30), giving ``M̄_m ẍ_m + C̄_m ẋ_m + K̄_m x_m = f_h − K_f f_e^d`` (18.31)::

    u_m = −f_h + C_m v̂_m + (M_m/M̄_m)(f_h − K_f f_e^d − C̄_m v̂_m − K̄_m x_m)

Slave second-order sliding-mode impedance control (18.32)-(18.36), with the tracking errors
``x̃ = x_s − K_p x_m^d``, ``x̃̇ = v̂_s − K_p v̂_m^d``, ``x̃̈ = â_s − K_p â_m^d``::

    I_e = M̄_s x̃̈ + C̄_s x̃̇ + K̄_s x̃ + f_e                                           (18.33)
    Ω   = x̃̇ + (C̄_s/M̄_s) x̃ + S1/M̄_s + (K_i/M̄_s) S3                                 (18.35)
    u_s = −(M_s/M̄_s)(C̄_s x̃̇ + K̄_s x̃ + f_e + K_i S2) + M_s K_p a_ff + f_e + C_s v̂_s − K_g Ω   (18.36)
    a_ff = (f_h^d − K_f f_e^dd − C̄_m v̂_m^d − K̄_m x_m^d)/M̄_m    (the delayed 18.31; variant law: â_m^d)
    then  S1 += τ(K̄_s x̃ + f_e),  S3 += τ S2,  S2 += τ sign(I_e)

(``S1 = ∫(K̄_s x̃ + f_e)``, ``S2 = ∫sign I_e``, ``S3 = ∫S2``.) Inserting the slave plant and the delayed
18.31 gives ``M_s Ω̇ = −K_g Ω``; on ``Ω ≡ 0``, ``I_e = −K_i S2`` with ``Ṡ2 = sign I_e``, so ``I_e → 0`` in
finite time and the target impedance ``M̄_s x̃̈ + C̄_s x̃̇ + K̄_s x̃ = −f_e`` (18.32) holds.

Baseline (docs: models/teleoperation#pd): the delayed-position PD slave
``u_s = k_p (K_p x_m^d − x_s) + k_d (K_p v̂_m^d − v̂_s) + C_s v̂_s``.

Kernel layouts (engine contract ``update(x, u, p, tau, y)``, no state for the master and the PD):

=========================  ======================================================  =================
kernel                     ``u``                                                   ``y``
=========================  ======================================================  =================
``master_impedance_update`` ``(x_m, v̂_m, f_h, f_e^d)``                              ``(u_m,)``
``slave_impedance_update``  ``(x_s, v̂_s, â_s, f_e, x_m^d, v̂_m^d, â_m^d, f_h^d,     ``(u_s, I_e, Ω)``
                            f_e^dd)``, state ``x = (S1, S2, S3)``
``slave_pd_update``         ``(x_s, v̂_s, x_m^d, v̂_m^d)``                            ``(u_s,)``
=========================  ======================================================  =================
"""

from __future__ import annotations

from slidingmode._jit import njit
from slidingmode.algorithms._util import sgn

__all__ = ["master_impedance_update", "slave_impedance_update", "slave_impedance_acc_update", "slave_pd_update"]


@njit(cache=True, error_model="numpy")
def master_impedance_update(x, u, p, tau, y):
    """Engine kernel: master impedance control, eq. (18.30).

    Examples
    --------
    At rest with ``f_h = 3``, ``f_e^d = 1``: ``u_m = -f_h + (M_m/M̄_m)(f_h - K_f f_e^d) = -3 + 2 (3 - 1)``.

    >>> import numpy as np
    >>> from slidingmode.algorithms import kernel_params
    >>> p = kernel_params(M_m=2.0, C_m=1.0, Mbar_m=1.0, Cbar_m=0.0, Kbar_m=0.0, K_f=1.0)
    >>> y = np.zeros(1)
    >>> master_impedance_update(np.zeros(0), np.array([0.0, 0.0, 3.0, 1.0]), p, 1e-4, y); float(y[0])
    1.0
    """
    xm, vm, fh, fed = u[0], u[1], u[2], u[3]
    y[0] = -fh + p.C_m * vm + (p.M_m / p.Mbar_m) * (fh - p.K_f * fed - p.Cbar_m * vm - p.Kbar_m * xm)


@njit(cache=True, error_model="numpy", inline="always")
def _slave_impedance(x, u, p, tau, y, acc_ff):
    """Eqs. (18.33)-(18.36) with the delayed master acceleration from 18.31 or (``acc_ff``) from â_m^d."""
    xs, vs, a_s, fe = u[0], u[1], u[2], u[3]
    xmd, vmd, amd, fhd, fedd = u[4], u[5], u[6], u[7], u[8]
    s1, s2, s3 = x[0], x[1], x[2]
    xt = xs - p.K_p * xmd
    xtd = vs - p.K_p * vmd
    xtdd = a_s - p.K_p * amd
    ie = p.Mbar_s * xtdd + p.Cbar_s * xtd + p.Kbar_s * xt + fe
    om = xtd + (p.Cbar_s / p.Mbar_s) * xt + s1 / p.Mbar_s + (p.K_i / p.Mbar_s) * s3
    if acc_ff:
        aff = amd
    else:
        aff = (fhd - p.K_f * fedd - p.Cbar_m * vmd - p.Kbar_m * xmd) / p.Mbar_m
    y[0] = (-(p.M_s / p.Mbar_s) * (p.Cbar_s * xtd + p.Kbar_s * xt + fe + p.K_i * s2)
            + p.M_s * p.K_p * aff + fe + p.C_s * vs - p.K_g * om)
    y[1] = ie
    y[2] = om
    x[0] = s1 + tau * (p.Kbar_s * xt + fe)
    x[2] = s3 + tau * s2
    x[1] = s2 + tau * sgn(ie)


@njit(cache=True, error_model="numpy")
def slave_impedance_update(x, u, p, tau, y):
    """Engine kernel: slave second-order sliding-mode impedance control, eqs. (18.33)-(18.36) corrected.

    The delayed master acceleration is the delayed 18.31,
    ``(f_h^d − K_f f_e^dd − C̄_m v̂_m^d − K̄_m x_m^d)/M̄_m`` (docs: models/teleoperation).

    Examples
    --------
    On the target (every error zero, no force) the law, ``I_e`` and ``Ω`` are zero and the state stays at 0:

    >>> import numpy as np
    >>> from slidingmode.algorithms import kernel_params
    >>> p = kernel_params(M_s=7.0, C_s=0.9, Mbar_s=0.3, Cbar_s=0.5, Kbar_s=15.0, K_p=1.0, K_g=500.0, K_i=0.1,
    ...                   Mbar_m=2.0, Cbar_m=0.0, Kbar_m=0.0, K_f=1.0)
    >>> x, y = np.zeros(3), np.zeros(3)
    >>> slave_impedance_update(x, np.zeros(9), p, 1e-4, y)
    >>> y.tolist(), x.tolist()
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    With the master accelerating, ``f_h^d = 1`` gives the delayed 18.31 ``a_ff = f_h^d/M̄_m = 0.5``, so
    ``u_s = M_s K_p a_ff = 3.5``; an acceleration â_m^d = 0.5 not yet followed gives ``I_e = -M̄_s K_p â_m^d``.
    :func:`slave_impedance_acc_update`, whose feed-forward is â_m^d itself, agrees:

    >>> u = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 0.0])
    >>> y1, y2 = np.zeros(3), np.zeros(3)
    >>> slave_impedance_update(np.zeros(3), u, p, 1e-4, y1)
    >>> slave_impedance_acc_update(np.zeros(3), u, p, 1e-4, y2)
    >>> np.round(y1, 12).tolist(), bool(np.allclose(y1, y2))
    ([3.5, -0.15, 0.0], True)
    """
    _slave_impedance(x, u, p, tau, y, False)


@njit(cache=True, error_model="numpy")
def slave_impedance_acc_update(x, u, p, tau, y):
    """Engine kernel: as :func:`slave_impedance_update` with the variant feed-forward ``M_s K_p â_m^d``.

    The two agree when â_m^d equals the delayed 18.31 (the example of :func:`slave_impedance_update`).
    """
    _slave_impedance(x, u, p, tau, y, True)


@njit(cache=True, error_model="numpy")
def slave_pd_update(x, u, p, tau, y):
    """Engine kernel: the delayed-position PD slave of docs: models/teleoperation#pd (the baseline of ``teleop-pd``).

    Examples
    --------
    The slave at ``x_s = 0`` moving at 1 m/s, the delayed master at 0.01 m and at rest:
    ``u_s = 200·0.01 + 40·(0 − 1) + 0.9·1``.

    >>> import numpy as np
    >>> from slidingmode.algorithms import kernel_params
    >>> p, y = kernel_params(k_p=200.0, k_d=40.0, K_p=1.0, C_s=0.9), np.zeros(1)
    >>> slave_pd_update(np.zeros(0), np.array([0.0, 1.0, 0.01, 0.0]), p, 1e-4, y); round(float(y[0]), 12)
    -37.1
    """
    xs, vs, xmd, vmd = u[0], u[1], u[2], u[3]
    y[0] = p.k_p * (p.K_p * xmd - xs) + p.k_d * (p.K_p * vmd - vs) + p.C_s * vs
