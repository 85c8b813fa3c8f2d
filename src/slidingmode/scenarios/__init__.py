"""Registered scenarios reproducing the chapter's figures (``slidingmode list``)."""

from slidingmode.scenarios._registry import ScenarioSpec, get_scenario, list_scenarios, register, run_scenario
from slidingmode.scenarios._smib3 import build_smib3_cl

__all__ = ["ScenarioSpec", "register", "get_scenario", "list_scenarios", "run_scenario", "build_smib3_cl"]
