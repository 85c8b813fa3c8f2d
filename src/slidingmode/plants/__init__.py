"""Plants: continuous blocks of the chapter's electromechanical systems."""

from slidingmode.plants._chain import IntegratorChain
from slidingmode.plants._excitation import (
    AVRPSS,
    AVRPSSParams,
    ExciterLag,
    ExciterLagParams,
    FieldCeiling,
    FieldCeilingParams,
)
from slidingmode.plants._multimachine import (
    WSCC9_EP1,
    Classical,
    ClassicalParams,
    MultiMachine,
    MultiMachineParams,
    classical_model,
    one_axis_model,
)
from slidingmode.plants._smib3 import SMIB3, SMIB3Params, smib3_equilibrium
from slidingmode.plants._smib6 import CHAPTER_STATE, SMIB6, SMIB6Params, smib6_equilibrium
from slidingmode.plants._teleop import (
    ENVIRONMENTS,
    FORCES,
    Environment,
    EnvironmentParams,
    HumanOperator,
    HumanOperatorParams,
    MassDamper,
    MassDamperParams,
    MassDamperSemiImplicit,
)
from slidingmode.plants._tras import (
    TRAS,
    TRAS_CURVES,
    TRAS_SETS,
    TRASParams,
    TRASSemiImplicit,
    tras_hover,
    tras_params,
    tras_rest_pitch,
    tras_rk4_stability_limit,
)

__all__ = ["IntegratorChain", "SMIB3", "SMIB3Params", "smib3_equilibrium"]
__all__ += ["SMIB6", "SMIB6Params", "smib6_equilibrium", "CHAPTER_STATE", "MultiMachine", "MultiMachineParams",
            "Classical", "ClassicalParams", "one_axis_model", "classical_model", "WSCC9_EP1", "FieldCeiling",
            "FieldCeilingParams", "ExciterLag", "ExciterLagParams", "AVRPSS", "AVRPSSParams"]
__all__ += ["TRAS", "TRASParams", "TRASSemiImplicit", "TRAS_CURVES", "TRAS_SETS", "tras_params", "tras_hover",
            "tras_rest_pitch", "tras_rk4_stability_limit"]
__all__ += ["MassDamper", "MassDamperParams", "MassDamperSemiImplicit", "HumanOperator", "HumanOperatorParams",
            "Environment", "EnvironmentParams", "FORCES", "ENVIRONMENTS"]
