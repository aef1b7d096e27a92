"""Scenario files: YAML schema, loading, validation and the bundled scenarios.

``load_scenario(path)`` -> ``Scenario``; errors are ``ScenarioError`` with a one-line
message ``<file>: <field.path>: expected ..., got ...``. The dataclasses are in
``model``, the format in ``load`` (module docstring) and docs/scenario_format.md, its
readers in ``load`` (file, top level), ``world_section``, ``flows_section``, the field
checks and ScenarioError in ``checks``, the bounds in ``limits``, the shipped
scenarios in ``bundled``.
"""
from ped_sim_ros.scenario.bundled import bundled, list_bundled
from ped_sim_ros.scenario.checks import ScenarioError
from ped_sim_ros.scenario.load import load_scenario, parse_yaml, scenario_from_dict
from ped_sim_ros.scenario.model import Flow, Scenario, World, summary

__all__ = ["Flow", "Scenario", "ScenarioError", "World", "bundled", "list_bundled",
           "load_scenario", "parse_yaml", "scenario_from_dict", "summary"]
