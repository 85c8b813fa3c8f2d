"""Plants: continuous blocks of the chapter's electromechanical systems."""

from slidingmode.plants._chain import IntegratorChain
from slidingmode.plants._smib3 import SMIB3, SMIB3Params, smib3_equilibrium

__all__ = ["IntegratorChain", "SMIB3", "SMIB3Params", "smib3_equilibrium"]
