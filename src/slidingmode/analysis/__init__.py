"""Analysis: metrics on sampled signals and simulation results (plain arrays in, arrays out).

Every metric accepts ``(t, x)`` arrays with time on the last axis, or ``(result, "block.port")``.
The metrics are defined in :mod:`slidingmode.metrics` (the foundation, so that scenarios use them
too) and re-exported here under the same names.
"""

from slidingmode.analysis._cct import CCTResult, critical_clearing_time
from slidingmode.analysis._screen import (
    Contingency,
    ScreenError,
    contingencies_of,
    describe_screening,
    screen,
    screening_figure,
    screening_scenario,
)
from slidingmode.metrics import (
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

__all__ = [
    "total_variation", "high_frequency_amplitude", "rms_error", "max_error", "settling_time",
    "reaching_time", "control_effort", "theory_ratio", "loglog_fit", "LogLogFit",
]
__all__ += ["critical_clearing_time", "CCTResult"]
__all__ += ["screen", "screening_figure", "screening_scenario", "describe_screening", "contingencies_of", "Contingency",
            "ScreenError"]
