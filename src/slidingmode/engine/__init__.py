"""The fixed-step engine: plan a diagram, compile one fused loop, fill a ``SimResult``."""

from slidingmode.engine._cache import cache_dir, set_cache
from slidingmode.engine._check import check_block
from slidingmode.engine._cloop import CLoop, CompilerError, generate_c
from slidingmode.engine._codegen import CompiledLoop, generate_source
from slidingmode.engine._grid import Grid, SimConfig
from slidingmode.engine._integrators import TABLEAUX, Tableau
from slidingmode.engine._plan import Plan, make_plan
from slidingmode.engine._simulate import (
    BACKENDS,
    Prepared,
    compile_loop,
    loop_of,
    prepare,
    simulate,
)

__all__ = ["Grid", "SimConfig", "simulate", "BACKENDS", "TABLEAUX", "Tableau", "Plan", "make_plan",
           "generate_source", "cache_dir", "set_cache", "check_block", "prepare", "Prepared", "compile_loop", "loop_of",
           "CompiledLoop", "CLoop", "CompilerError", "generate_c"]
