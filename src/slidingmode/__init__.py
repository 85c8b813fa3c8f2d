"""slidingmode: sliding-mode control and observation of electromechanical systems.

The front door re-exports the pieces most users need; the layers are
``algorithms`` (pure kernels) → ``blocks`` → ``diagram`` → ``engine``
(fills ``SimResult``) → ``scenarios`` → ``analysis``/``plotting`` → ``cli``.
"""

from slidingmode._differentiate import Derivatives, differentiate
from slidingmode._version import __version__
from slidingmode.blocks._contract import KernelError
from slidingmode.blocks._function import FunctionPlant
from slidingmode.diagram import Diagram, DiagramParams, Event, Subsystem
from slidingmode.engine import Grid, SimConfig, check_block, simulate
from slidingmode.results import SimResult

__all__ = ["__version__", "Diagram", "DiagramParams", "Event", "Subsystem", "Grid", "SimConfig", "simulate",
           "SimResult", "differentiate", "Derivatives", "check_block", "KernelError", "FunctionPlant"]
