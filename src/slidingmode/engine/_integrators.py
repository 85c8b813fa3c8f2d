"""Butcher tableaux of the fixed-step explicit integrators.

One table per method; the engine generates the stage loop from the table
(one table per method). A new method needs only its table here.

References: Butcher, *Numerical Methods for Ordinary Differential Equations*,
3rd ed., 2016 (classical RK4, Heun's second-order method, explicit Euler).
"""

from __future__ import annotations

import dataclasses

__all__ = ["Tableau", "TABLEAUX"]


@dataclasses.dataclass(frozen=True)
class Tableau:
    """Explicit Runge–Kutta tableau: strictly lower-triangular ``a``, weights ``b``, nodes ``c``."""

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]

    @property
    def stages(self) -> int:
        return len(self.b)


TABLEAUX = {
    "euler": Tableau("euler", 1, ((),), (1.0,), (0.0,)),
    "heun": Tableau("heun", 2, ((), (1.0,)), (0.5, 0.5), (0.0, 1.0)),
    "rk4": Tableau("rk4", 4, ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
                   (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0), (0.0, 0.5, 0.5, 1.0)),
}
