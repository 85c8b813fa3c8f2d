"""Design tools on the plants' own equations (extra ``design``: SymPy).

:func:`symbolic_model` turns a plant's compiled kernels into SymPy expressions
f(t, x, u, p) and h(t, x, u, p) by running the *same* Python source on symbols,
so the equations are written once: the engine compiles them, the design tools
differentiate them.

From a model ``x' = f(x) + g(x) u`` and a sliding variable σ (eq. 18.6):
:func:`relative_degree` and :func:`sliding_dynamics` give r, σ..σ^(r-1) and
``σ^(r) = h + m u`` (eq. 18.7); :func:`from_plant` does the same for a library
plant. :func:`bounds` estimates C, K_m, K_M of eq. (18.8) over a box (with the
points where they occur), :func:`recommend` turns them into alpha and L
(18.8-18.9, 18.20) and :func:`verify` runs a Monte Carlo batch of the closed loop.
"""

from slidingmode.design._bounds import Bounds, Recommendation, bounds, recommend
from slidingmode.design._dynamics import (
    DesignWarning,
    SlidingDynamics,
    SlidingFunctions,
    from_plant,
    lie_derivative,
    relative_degree,
    sliding_dynamics,
)
from slidingmode.design._symbolic import SymbolicModel, symbolic_model
from slidingmode.design._verify import Verification, verify

__all__ = ["SymbolicModel", "symbolic_model", "DesignWarning", "lie_derivative", "relative_degree",
           "SlidingDynamics", "SlidingFunctions", "sliding_dynamics", "from_plant", "Bounds", "bounds",
           "Recommendation", "recommend", "Verification", "verify"]
