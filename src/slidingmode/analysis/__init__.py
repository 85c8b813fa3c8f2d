"""Analysis: metrics on sampled signals and simulation results (plain arrays in, arrays out).

Every metric accepts ``(t, x)`` arrays with time on the last axis, or ``(result, "block.port")``.
"""

from slidingmode.analysis._cct import CCTResult, critical_clearing_time
from slidingmode.analysis._metrics import (
    LogLogFit,
    control_effort,
    high_frequency_amplitude,
    loglog_fit,
    max_error,
    reaching_time,
    rms_error,
    settling_time,
    theory_ratio,
    total_variation,
)
from slidingmode.analysis._screen import Contingency, ScreenError, contingencies_of, screen, screening_figure

__all__ = [
    "total_variation", "high_frequency_amplitude", "rms_error", "max_error", "settling_time",
    "reaching_time", "control_effort", "theory_ratio", "loglog_fit", "LogLogFit",
]
__all__ += ["critical_clearing_time", "CCTResult"]
__all__ += ["screen", "screening_figure", "contingencies_of", "Contingency", "ScreenError"]
