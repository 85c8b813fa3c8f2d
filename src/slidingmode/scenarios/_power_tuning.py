"""Tuning of the AVR + PSS baseline at an operating point, by the linearized model (phase compensation).

The baseline a power engineer would put beside the chapter's sliding-mode
excitation: a static exciter (IEEE ST1A structure, K_A = 200, T_R = 0.02 s)
with a speed-input stabilizer (PSS1A structure: washout T_w = 1.4 s, two
identical lead-lag stages with the lag T_2 = T_4 = 0.05 s) per machine
(:class:`~slidingmode.plants.AVRPSS`), tuned by the classical method
[lit: Larsen & Swann, "Applying power system stabilizers", IEEE Trans. PAS-100(6), 1981, Parts I–III;
Kundur, *Power System Stability and Control*, 1994, §12.5 and Example 12.4]:

1. Linearize machine(s) + AVR (no PSS) at the equilibrium (central differences
   of the blocks' own kernels) and find the electromechanical modes (complex
   eigenvalues whose participation factors lie mostly in the rotor angles and
   speeds). Machine i is compensated at the frequency ω_i of the mode its
   speed participates in most.
2. GEP_i(jω) = ΔT_e,i / ΔV_s,i with every rotor angle and speed held fixed
   (the exciter and field loop only). The lead-lags supply the phase lead
   −∠GEP_i(jω_i) − ∠washout(jω_i), split equally: T_1 = T_3 =
   tan(φ/2 + atan(ω_i T_2)) / ω_i (full compensation, so the stabilizer's
   torque is a pure damping torque at ω_i).
3. Gains K_s,i = K·H_i / |GEP_i(jω_i)| (equal damping per unit inertia), the
   scalar K the smallest on a logarithmic grid (10⁻² … 10^2.5, 91 points)
   that brings every oscillatory mode of the full linearized loop to a
   damping ratio ≥ 0.25, else the K of the largest minimum damping ratio.

Exciter ceiling (a :class:`~slidingmode.plants.FieldCeiling` after the AVR):
E_fd ∈ [−6.4, 7.0] pu [lit: Kundur 1994, Example 13.2 thyristor exciter].
The result records the modes before and after, for the report.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from slidingmode.blocks import ContinuousBlock
from slidingmode.plants import AVRPSS, AVRPSSParams

__all__ = ["PSSTuning", "tune_avr_pss", "EXCITER_CEILING", "K_A", "T_R", "T_W", "T_LAG", "TARGET_DAMPING"]

K_A, T_R = 200.0, 0.02  # exciter gain and transducer time constant [lit: Kundur Example 12.4]
T_W, T_LAG = 1.4, 0.05  # washout [lit: Kundur Example 13.2] and the lead-lags' lag time constant [assumed]
TARGET_DAMPING = 0.25  # damping ratio sought on every oscillatory mode [assumed; common practice 0.1-0.3]
#: |λ| [1/s] below which a mode is the network's rotational invariance, not a stability question: without an
#: infinite bus a common shift of every rotor angle (and, with uniform damping, of every speed) is an
#: equilibrium too, a double zero eigenvalue that the finite-difference Jacobian splits into ±O(√ε) ≈ ±3e-6
#: (its sign depends on the LAPACK build); any real mode this slow is irrelevant over a 20 s horizon anyway
ZERO_MODE = 1e-4
EXCITER_CEILING = (-6.4, 7.0)  # pu [lit: Kundur Example 13.2]
K_GRID = np.logspace(-2.0, 2.5, 91)


def _jacobian(f: Callable[[np.ndarray], np.ndarray], z: np.ndarray, h: float = 1e-6) -> np.ndarray:
    z = np.asarray(z, dtype=float)
    cols = []
    for k in range(z.size):
        e = np.zeros_like(z)
        e[k] = h * max(1.0, abs(z[k]))
        cols.append((f(z + e) - f(z - e)) / (2.0 * e[k]))
    return np.array(cols).T


def _slices(block: ContinuousBlock) -> dict[str, slice]:
    out, at = {}, 0
    for k, w in block.outputs.items():
        out[k] = slice(at, at + w)
        at += w
    return out


def _loop(plant: ContinuousBlock, params: AVRPSSParams, xp: np.ndarray):
    """The plant + AVR/PSS loop as f(z) with its equilibrium z0 (no ceiling: inactive at the equilibrium)."""
    n = params.K_A.size
    avr = AVRPSS("avr", params)
    pp, pa = plant.kernel_params(), avr.kernel_params()
    so, ny, npl = _slices(plant), sum(plant.outputs.values()), len(plant.states)

    def f(z: np.ndarray) -> np.ndarray:
        y = np.zeros(ny)
        plant.output(0.0, z[:npl], np.zeros(n), pp, y)
        ua = np.concatenate([y[so["Vt"]], y[so["omega"]]])
        ya = np.zeros(2 * n)
        avr.output(0.0, z[npl:], ua, pa, ya)
        dxp, dxa = np.zeros(npl), np.zeros(4 * n)
        plant.deriv(0.0, z[:npl], ya[:n], pp, dxp)
        avr.deriv(0.0, z[npl:], ua, pa, dxa)
        return np.concatenate([dxp, dxa])

    return f, np.concatenate([xp, avr.initial_state(params)])


def _gep(plant: ContinuousBlock, params: AVRPSSParams, xp: np.ndarray, power: str):
    """GEP(s): V_s -> T_e (matrix over machines) with every rotor angle and speed fixed, as a function of s."""
    n = params.K_A.size
    pp, so, ny, npl = plant.kernel_params(), _slices(plant), sum(plant.outputs.values()), len(plant.states)
    mech = [k for k, s in enumerate(plant.states) if s.startswith(("delta", "omega"))]
    ele = [k for k in range(npl) if k not in mech]
    P = params

    def full(ze: np.ndarray, v: np.ndarray):
        x = xp.copy()
        x[ele] = ze[:len(ele)]
        vm = ze[len(ele):]
        y = np.zeros(ny)
        plant.output(0.0, x, np.zeros(n), pp, y)
        dx = np.zeros(npl)
        plant.deriv(0.0, x, P.E_fd0 + P.K_A * (P.V_ref - vm + v), pp, dx)
        return np.concatenate([dx[ele], (y[so["Vt"]] - vm) / P.T_R]), y[so[power]]

    ze0, v0 = np.concatenate([xp[ele], P.V_ref]), np.zeros(n)
    A = _jacobian(lambda z: full(z, v0)[0], ze0)
    B = _jacobian(lambda v: full(ze0, v)[0], v0)
    C = _jacobian(lambda z: full(z, v0)[1], ze0)
    D = _jacobian(lambda v: full(ze0, v)[1], v0)
    return lambda s: C @ np.linalg.solve(s * np.eye(ze0.size) - A, B) + D


def _electromechanical(lam: np.ndarray, V: np.ndarray, states: tuple[str, ...]) -> list[tuple[complex, np.ndarray]]:
    """(eigenvalue, participation of each machine's δ and ω) of the modes mostly in the mechanical states."""
    W = np.linalg.inv(V)
    P = np.abs(V * W.T)
    P = P / P.sum(axis=0)
    deltas = [k for k, s in enumerate(states) if s.startswith("delta")]
    omegas = [k for k, s in enumerate(states) if s.startswith("omega")]
    out = []
    for k, mode in enumerate(lam):
        if mode.imag > 1.0 and P[deltas + omegas, k].sum() > 0.3:
            out.append((complex(mode), P[deltas, k] + P[omegas, k]))
    return out


def _damping(lam: np.ndarray) -> float:
    osc = lam[np.abs(lam.imag) > 1.0]
    return float(np.min(-osc.real / np.abs(osc))) if osc.size else 1.0


@dataclasses.dataclass(frozen=True, eq=False)
class PSSTuning:
    """The tuned AVR/PSS and what the linearized model says about it.

    Attributes
    ----------
    params : AVRPSSParams
    frequencies : ndarray
        ω_i [rad/s] each machine's stabilizer compensates at.
    gep : ndarray of complex
        GEP_i(jω_i) [pu torque / pu voltage].
    modes_avr, modes_pss : ndarray of complex
        Oscillatory eigenvalues (imag > 1 rad/s) with the AVR alone and with AVR + PSS.
    damping_avr, damping_pss : float
        Smallest damping ratio among them.
    """

    params: AVRPSSParams
    frequencies: np.ndarray
    gep: np.ndarray
    modes_avr: np.ndarray
    modes_pss: np.ndarray
    damping_avr: float
    damping_pss: float


def tune_avr_pss(plant: ContinuousBlock, x: np.ndarray, efd: np.ndarray, *, power: str = "Te",
                 omega_s: float, H: np.ndarray) -> PSSTuning:
    """Tune one AVR + PSS per machine of ``plant`` at its equilibrium ``(x, E_fd*)`` (module docstring).

    Parameters
    ----------
    plant : ContinuousBlock
        :class:`~slidingmode.plants.SMIB6` or :class:`~slidingmode.plants.MultiMachine` (outputs ``Vt``,
        ``omega`` and the electrical torque/power ``power``).
    x, efd : ndarray
        The equilibrium state and field voltages.
    power : str
        The output holding T_e (``"Te"``) or P_e (``"Pe"``).
    omega_s : float
        Synchronous speed [rad/s].
    H : ndarray
        Inertia constants [s] (the gain weighting).
    """
    efd = np.atleast_1d(np.asarray(efd, dtype=float))
    n = efd.size
    y = np.zeros(sum(plant.outputs.values()))
    plant.output(0.0, x, efd, plant.kernel_params(), y)
    vt = y[_slices(plant)["Vt"]]
    full = lambda v: np.full(n, float(v))  # noqa: E731
    base = AVRPSSParams(omega_s=omega_s, K_A=full(K_A), T_R=full(T_R), V_ref=vt, E_fd0=efd, K_s=full(0.0),
                        T_w=full(T_W), T_1=full(T_LAG), T_2=full(T_LAG), T_3=full(T_LAG), T_4=full(T_LAG))
    f, z0 = _loop(plant, base, x)
    lam, V = np.linalg.eig(_jacobian(f, z0))
    states = tuple(plant.states) + ("avr",) * (4 * n)
    em = _electromechanical(lam, V, states)
    if not em:
        raise RuntimeError("tune_avr_pss: no electromechanical mode found in the linearized plant + AVR")
    G = _gep(plant, base, x, power)
    w = np.array([max(em, key=lambda m: m[1][i])[0].imag for i in range(n)])
    g = np.array([G(1j * w[i])[i, i] for i in range(n)])
    wash = np.angle(1j * w * T_W / (1.0 + 1j * w * T_W))
    phi = -np.angle(g) - wash
    if np.any(phi / 2 + np.arctan(w * T_LAG) >= np.pi / 2):
        raise RuntimeError(f"tune_avr_pss: phase lead {np.degrees(phi)} deg cannot be given by two stages")
    T1 = np.tan(phi / 2 + np.arctan(w * T_LAG)) / w
    best = None
    for K in K_GRID:
        P = dataclasses.replace(base, K_s=K * np.asarray(H, dtype=float) / np.abs(g), T_1=T1, T_3=T1)
        fk, zk = _loop(plant, P, x)
        lk = np.linalg.eigvals(_jacobian(fk, zk))
        if np.max(lk.real[np.abs(lk) > ZERO_MODE]) > 1e-9:
            continue
        zeta = _damping(lk)
        if best is None or zeta > best[1]:
            best = (P, zeta, lk)
        if zeta >= TARGET_DAMPING:
            best = (P, zeta, lk)
            break
    if best is None:
        raise RuntimeError("tune_avr_pss: no stabilizer gain on the grid gives a stable linearized loop")
    P, zeta, lk = best
    osc = lambda v: np.sort_complex(v[v.imag > 1.0])  # noqa: E731
    return PSSTuning(P, w, g, osc(lam), osc(lk), _damping(lam), zeta)
