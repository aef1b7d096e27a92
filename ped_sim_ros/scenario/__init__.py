"""Scenario files: YAML schema, loading, validation and the bundled scenarios.

``load_scenario(path)`` -> ``Scenario``; errors are ``ScenarioError`` with a one-line
message ``<file>: <field.path>: expected ..., got ...``. Format: ``schema`` module
docstring and docs/scenario_format.md.
"""
from ped_sim_ros.scenario.schema import (
    Flow, Scenario, ScenarioError, World, bundled, list_bundled, load_scenario,
    parse_yaml, scenario_from_dict, summary,
)

__all__ = ["Flow", "Scenario", "ScenarioError", "World", "bundled", "list_bundled",
           "load_scenario", "parse_yaml", "scenario_from_dict", "summary"]
