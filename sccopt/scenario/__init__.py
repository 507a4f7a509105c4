"""Problem files and scenarios: validate a TOML problem, build it once, run it."""

from sccopt.scenario.problem import ProblemSpec, load_problem, parse_problem
from sccopt.scenario.runner import Scenario, build_scenario, run_scenario

__all__ = ["ProblemSpec", "Scenario", "build_scenario", "load_problem", "parse_problem", "run_scenario"]
