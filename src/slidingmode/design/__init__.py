"""Design tools on the plants' own equations (extra ``design``: SymPy).

:func:`symbolic_model` turns a plant's compiled kernels into SymPy expressions
f(t, x, u, p) and h(t, x, u, p) by running the *same* Python source on symbols,
so the equations are written once: the engine compiles them, the design tools
(relative degree, Lie derivatives, bounds) differentiate them.
"""

from slidingmode.design._symbolic import SymbolicModel, symbolic_model

__all__ = ["SymbolicModel", "symbolic_model"]
