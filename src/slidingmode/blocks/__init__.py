"""Blocks: a kernel plus a parameter dataclass, a state layout and named ports.

See :mod:`slidingmode.blocks._base` for the kernel contract a new block must meet.
"""

from slidingmode.blocks._base import Block, ContinuousBlock, DiscreteBlock, NoParams, StaticBlock
from slidingmode.blocks._controllers import (
    FirstOrderSMC,
    FirstOrderSMCParams,
    NestedTwoSliding,
    NestedTwoSlidingParams,
    QuasiContinuous,
    QuasiContinuousParams,
    SuperTwistingController,
    SuperTwistingControllerParams,
    Twisting,
    TwistingParams,
)
from slidingmode.blocks._delay import Delay, DelayParams
from slidingmode.blocks._differentiators import (
    Levant,
    LevantParams,
    SuperTwistingDifferentiator,
    SuperTwistingDifferentiatorParams,
)
from slidingmode.blocks._function import FunctionPlant
from slidingmode.blocks._impedance import (
    MasterImpedance,
    MasterImpedanceParams,
    SlaveImpedanceSMC,
    SlaveImpedanceSMCParams,
    SlavePD,
    SlavePDParams,
)
from slidingmode.blocks._integrator import Integrator
from slidingmode.blocks._noise import Noise, NoiseParams
from slidingmode.blocks._observers import (
    StepByStepObserver,
    StepByStepObserverParams,
    SuperTwistingObserver,
    SuperTwistingObserverParams,
)
from slidingmode.blocks._output_feedback import OutputFeedback, output_feedback
from slidingmode.blocks._pid import PID, PIDParams
from slidingmode.blocks._sources import (
    Constant,
    ConstantParams,
    FunctionSource,
    Sine,
    SineParams,
    Square,
    Step,
    StepParams,
)
from slidingmode.blocks._static import (
    Demux,
    Gain,
    GainParams,
    LinearSurface,
    LinearSurfaceParams,
    Mux,
    Quantizer,
    QuantizerParams,
    Saturation,
    SaturationParams,
    Selector,
    Sum,
)
from slidingmode.blocks._teleop import TELEOP_BACKWARD, TELEOP_ECHO, TELEOP_FORWARD, Channel, channel

__all__ = [
    "Block", "ContinuousBlock", "DiscreteBlock", "StaticBlock", "NoParams",
    "Constant", "ConstantParams", "Step", "StepParams", "Sine", "Square", "SineParams", "FunctionSource",
    "Gain", "GainParams", "Sum", "Mux", "Saturation", "SaturationParams", "Quantizer", "QuantizerParams",
    "Noise", "NoiseParams", "Delay", "DelayParams", "Integrator",
    "Levant", "LevantParams", "SuperTwistingDifferentiator", "SuperTwistingDifferentiatorParams",
    "QuasiContinuous", "QuasiContinuousParams", "SuperTwistingController", "SuperTwistingControllerParams",
    "Twisting", "TwistingParams", "NestedTwoSliding", "NestedTwoSlidingParams", "FirstOrderSMC",
    "FirstOrderSMCParams",
    "OutputFeedback", "output_feedback",
    "PID", "PIDParams",
    "SuperTwistingObserver", "SuperTwistingObserverParams", "StepByStepObserver", "StepByStepObserverParams",
    "Demux", "Selector", "LinearSurface", "LinearSurfaceParams", "FunctionPlant",
]
__all__ += ["MasterImpedance", "MasterImpedanceParams", "SlaveImpedanceSMC", "SlaveImpedanceSMCParams", "SlavePD",
            "SlavePDParams", "Channel", "channel", "TELEOP_FORWARD", "TELEOP_BACKWARD", "TELEOP_ECHO"]
