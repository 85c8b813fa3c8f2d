"""Registered scenarios reproducing the chapter's figures (``slidingmode list``).

A scenario is a figure: a :class:`ScenarioSpec` holds the cases the figure
compares, its figure function and its checks; :func:`run_scenario` runs the
cases with validated overrides and returns a :class:`ScenarioResult`.
"""

from slidingmode.scenarios._figures import Panel, compare_cases
from slidingmode.scenarios._power import (
    build_network_fault,
    build_smib_cl,
    build_smib_fault,
    build_wscc9_classical,
    build_wscc9_fault,
    build_wscc9_fault_noise,
    network_builder,
)
from slidingmode.scenarios._power_ieee39 import build_ieee39_classical, build_ieee39_fault
from slidingmode.scenarios._registry import (
    Check,
    PreparedScenario,
    ScenarioResult,
    ScenarioSpec,
    Skip,
    build_defaults,
    case_checks,
    evaluate_checks,
    get_scenario,
    horizon,
    list_scenarios,
    prepare_scenario,
    register,
    run_scenario,
    split_overrides,
)
from slidingmode.scenarios._smib3 import build_smib3_cl
from slidingmode.scenarios._teleop import build_teleop, master_side, slave_side, teleop_metrics
from slidingmode.scenarios._teleop_sweeps import build_delay_sweep, build_mass_sweep, delay_sweep, mass_sweep
from slidingmode.scenarios._tras import (
    build_tras,
    build_tras_inteco,
    build_tras_inteco_r3,
    build_tras_seed,
    tras_metrics,
)
from slidingmode.scenarios._warmup import WarmEntry, default_workers, warmup

__all__ = ["ScenarioSpec", "ScenarioResult", "Check", "Skip", "horizon", "evaluate_checks",
           "register", "get_scenario", "list_scenarios", "run_scenario",
           "prepare_scenario", "PreparedScenario", "split_overrides", "case_checks", "build_defaults", "Panel",
           "compare_cases", "build_smib3_cl", "warmup", "WarmEntry", "default_workers"]
__all__ += ["build_smib_cl", "build_smib_fault", "build_wscc9_fault", "build_wscc9_fault_noise",
            "build_wscc9_classical", "build_network_fault", "network_builder", "build_ieee39_fault",
            "build_ieee39_classical"]
__all__ += ["build_teleop", "master_side", "slave_side", "teleop_metrics"]
__all__ += ["build_delay_sweep", "build_mass_sweep", "delay_sweep", "mass_sweep"]
__all__ += ["build_tras", "build_tras_seed", "build_tras_inteco", "build_tras_inteco_r3", "tras_metrics"]
