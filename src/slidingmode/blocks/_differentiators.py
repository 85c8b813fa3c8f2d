"""Differentiator blocks: Levant's arbitrary-order RED and the super-twisting differentiator.

Both are discrete blocks with feedthrough: at each sample instant the engine
calls ``block.update(x, u, p, tau, y)`` with ``u[0] = f(t_k)``; the output ``z``
is the new state (z_0..z_n). Explicit discretizations label it t_(k+1), the
implicit one t_k (docs: models/conventions).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slidingmode.algorithms._levant import (
    default_lam,
    explicit_kernel,
    nonrecursive_coefficients,
    recursive_coefficients,
    red_implicit,
    red_nonrecursive_euler,
    red_recursive_euler,
    red_recursive_taylor,
)
from slidingmode.blocks._base import DiscreteBlock
from slidingmode.params import param, paramclass

__all__ = ["Levant", "LevantParams", "SuperTwistingDifferentiator",
           "SuperTwistingDifferentiatorParams"]


@paramclass
class LevantParams:
    """Parameters of :class:`Levant`.

    ``lam`` must have ``order + 1`` entries (checked by the block); its default
    here is the n = 2 set, and :class:`Levant` uses
    :func:`~slidingmode.algorithms.default_lam` for its order when no
    parameters are given.

    Examples
    --------
    >>> LevantParams(L=200.0).lam.tolist()
    [2.0, 1.5, 1.1]
    """

    L: float = param(1.0, unit="[f]/s^(n+1)", doc="bound on |f^(n+1)| (Lipschitz constant of f^(n))",
                     gt=0)
    lam: np.ndarray = param(default_lam(2), unit="-", ndim=1, gt=0,
                            doc="recursive gains: lam[0] on the z_0 term, lam[n] on the sign term")


@paramclass
class SuperTwistingDifferentiatorParams:
    """Parameters of :class:`SuperTwistingDifferentiator` (absolute gains).

    Defaults are Levant's standard pair for L = 1: ``k_sqrt = 1.5 sqrt(L)``,
    ``k_sign = 1.1 L``.

    Examples
    --------
    >>> p = SuperTwistingDifferentiatorParams.from_lipschitz(4.0)
    >>> p.k_sqrt, round(p.k_sign, 6)
    (3.0, 4.4)
    """

    k_sqrt: float = param(1.5, unit="[f]^(1/2)/s", doc="gain on ⌈z_0 - f⌋^(1/2)", gt=0)
    k_sign: float = param(1.1, unit="[f]/s^2", doc="gain on sign(z_0 - f)", gt=0)

    @classmethod
    def from_lipschitz(cls, L: float, lam: Any = (1.5, 1.1)) -> SuperTwistingDifferentiatorParams:
        """Absolute gains from |f''| <= L: ``k_sqrt = lam[0] sqrt(L)``, ``k_sign = lam[1] L``."""
        L = float(L)
        if not (np.isfinite(L) and L > 0):
            raise ValueError(f"{cls.__name__}.from_lipschitz: L={L!r} [[f]/s^2] must be > 0 and finite")
        lam = np.asarray(lam, dtype=float)
        if lam.shape != (2,):
            raise ValueError(f"{cls.__name__}.from_lipschitz: lam must have 2 entries "
                             f"(k_sqrt, k_sign factors), got shape {lam.shape}")
        return cls(k_sqrt=float(lam[0] * np.sqrt(L)), k_sign=float(lam[1] * L))


FORMS = ("recursive", "nonrecursive")


class Levant(DiscreteBlock):
    """Levant's arbitrary-order robust exact differentiator (RED) as a sampled block.

    Input ``f`` (width 1); output ``z`` (width n + 1) = (z_0, ..., z_n) ≈
    (f, f', ..., f^(n)); states ``z0..zn``.

    Parameters
    ----------
    name : str
        Block name.
    order : int
        Differentiator order n >= 1 (structural; n = 1 is the STD).
    params : LevantParams, optional
        ``L`` and ``lam`` (``order + 1`` gains). Default ``L = 1`` and
        :func:`~slidingmode.algorithms.default_lam` ``(order)``.
    sample_period : float
        Sample period tau [s].
    discretization : {"taylor", "euler", "implicit"}
        docs: models/discretizations. ``taylor`` (Livne & Levant 2014) attains Levant's
        accuracy; ``euler`` is the chapter's; ``implicit`` is chattering-free.
    form : {"recursive", "nonrecursive"}
        Eq. (18.16) or the non-recursive form (same right-hand side).

    Notes
    -----
    Recursive form (chapter eq. (18.16) with n = r - 1, (18.20) for n = 2;
    Levant 2003):

    .. math::

        \\dot z_0 = v_0 = -\\lambda_0 L^{1/(n+1)} \\lceil z_0 - f\\rfloor^{n/(n+1)} + z_1,\\quad
        \\dot z_j = v_j = -\\lambda_j L^{1/(n+1-j)} \\lceil z_j - v_{j-1}\\rfloor^{(n-j)/(n+1-j)}
        + z_{j+1},\\quad \\dot z_n = -\\lambda_n L\\,\\mathrm{sign}(z_n - v_{n-1}).

    The engine obtains the kernel from ``block.update`` (the base-class
    property reads ``block.kernels``, which the constructor sets to the table of
    the chosen ``form``, with the explicit kernels compiled for its order by
    :func:`~slidingmode.algorithms._levant.explicit_kernel`; the class attribute
    is the generic recursive table). The kernels read one named value, ``p.k``:
    the absolute coefficients ``lam[j] L^(1/(n+1-j))`` (recursive explicit
    kernels) or ``lam_to_k(lam)[j] L^((j+1)/(n+1))`` (non-recursive and implicit),
    computed from ``L`` and ``lam`` by :meth:`kernel_values`.

    Examples
    --------
    >>> diff = Levant("diff", 2, LevantParams(L=200.0), sample_period=1e-3)
    >>> diff.outputs, diff.states, diff.discretization
    ({'z': 3}, ('z0', 'z1', 'z2'), 'taylor')
    >>> x, y = np.zeros(3), np.zeros(3)
    >>> diff.update(x, np.array([1.0]), diff.kernel_params(), diff.sample_period, y)
    >>> np.round(y, 4).tolist()
    [0.0117, 0.0725, 0.22]
    """

    Params = LevantParams
    #: the generic kernels (any order); each instance uses the ones compiled for its order
    kernels = {"taylor": red_recursive_taylor, "euler": red_recursive_euler, "implicit": red_implicit}
    predicting = frozenset({"euler", "taylor"})
    feedthrough = True

    def __init__(self, name: str, order: int, params: LevantParams | None = None, *,
                 sample_period: float, discretization: str = "taylor",
                 form: str = "recursive") -> None:
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
            raise ValueError(f"Levant '{name}': order={order!r} must be an integer >= 1")
        if form not in FORMS:
            raise ValueError(f"Levant '{name}': form={form!r}; expected one of {sorted(FORMS)}")
        self.order = int(order)
        self.form = form
        n = self.order
        rec = form == "recursive"
        # instance table (DiscreteBlock.update reads it): the explicit kernels compiled for this order
        self.kernels = {"taylor": explicit_kernel(n, rec, True), "euler": explicit_kernel(n, rec, False),
                        "implicit": red_implicit}
        self.inputs = {"f": 1}
        self.outputs = {"z": n + 1}
        self.states = tuple(f"z{i}" for i in range(n + 1))
        if params is None:
            params = LevantParams(lam=default_lam(n))
        super().__init__(name, params, sample_period=sample_period, discretization=discretization)

    def check_params(self, params: LevantParams) -> None:
        lam = np.asarray(params.lam)
        if lam.shape[-1:] != (self.order + 1,):
            raise ValueError(f"Levant '{self.name}': lam has {lam.shape[-1] if lam.ndim else 0} "
                             f"entries; order={self.order} needs order + 1 = {self.order + 1} "
                             "(lam[0] on the z_0 term, lam[n] on the sign term)")

    def kernel_values(self, params: LevantParams) -> dict[str, np.ndarray]:
        """``{"k": absolute coefficients}``, one per equation, for the block's form and discretization."""
        if self.form == "recursive" and self.discretization != "implicit":
            return {"k": recursive_coefficients(params.lam, params.L)}
        return {"k": nonrecursive_coefficients(params.lam, params.L)}

    def label(self) -> str:
        return f"Levant(order={self.order}, {self.form}, {self.discretization})"

    @classmethod
    def example(cls) -> Levant:
        """A ready order-2 differentiator (chapter gains, L = 200, tau = 1 ms)."""
        return cls("diff", 2, LevantParams(L=200.0), sample_period=1e-3)


class SuperTwistingDifferentiator(DiscreteBlock):
    """Super-twisting differentiator (STD, chapter eq. (18.23)) with absolute gains.

    ``z0' = -k_sqrt ⌈z_0 - f⌋^(1/2) + z_1``, ``z1' = -k_sign sign(z_0 - f)``.
    Input ``f``, output ``z`` (width 2), states ``z0``, ``z1``. Discretizations
    ``euler`` (equal to Levant's Taylor scheme for n = 1) and ``implicit``
    (closed form, Acary & Brogliato; docs: models/discretizations#implicit-std), the kernels of
    :class:`Levant` with order 1 (``p.k = (k_sqrt, k_sign)``, see :meth:`kernel_values`).

    Examples
    --------
    >>> std = SuperTwistingDifferentiator.from_lipschitz("std", 100.0, sample_period=1e-2,
    ...                                                  discretization="implicit")
    >>> round(std.params.k_sqrt, 9), round(std.params.k_sign, 9)
    (15.0, 110.0)
    >>> x, y = np.zeros(2), np.zeros(2)
    >>> std.update(x, np.array([1.0]), std.kernel_params(), std.sample_period, y)
    >>> np.round(y, 4).tolist()
    [0.1493, 1.1]
    """

    Params = SuperTwistingDifferentiatorParams
    kernels = {"euler": red_nonrecursive_euler, "implicit": red_implicit}
    predicting = frozenset({"euler"})
    feedthrough = True

    def __init__(self, name: str, params: SuperTwistingDifferentiatorParams | None = None, *,
                 sample_period: float, discretization: str = "euler") -> None:
        self.inputs = {"f": 1}
        self.outputs = {"z": 2}
        self.states = ("z0", "z1")
        super().__init__(name, params, sample_period=sample_period, discretization=discretization)

    def kernel_values(self, params: SuperTwistingDifferentiatorParams) -> dict[str, np.ndarray]:
        """``{"k": (k_sqrt, k_sign)}``: the order-1 coefficients the Levant kernels read as ``p.k``."""
        return {"k": np.array([params.k_sqrt, params.k_sign], dtype=float)}

    @classmethod
    def from_lipschitz(cls, name: str, L: float, lam: Any = (1.5, 1.1), *, sample_period: float,
                       discretization: str = "euler") -> SuperTwistingDifferentiator:
        """Block with ``k_sqrt = lam[0] sqrt(L)``, ``k_sign = lam[1] L`` for |f''| <= L."""
        return cls(name, SuperTwistingDifferentiatorParams.from_lipschitz(L, lam),
                   sample_period=sample_period, discretization=discretization)

    def label(self) -> str:
        return f"SuperTwistingDifferentiator({self.discretization})"

    @classmethod
    def example(cls) -> SuperTwistingDifferentiator:
        """A ready STD for |f''| <= 1 sampled at 1 ms."""
        return cls.from_lipschitz("std", 1.0, sample_period=1e-3)
