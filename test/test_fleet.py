"""The robots' vocabulary (core/fleet.py), the scenario's robots: section and the
parameters the scenario node sends: defaults, round trips, one-line refusals."""
import math

import numpy as np
import pytest

from ped_sim_ros.core import fleet
from ped_sim_ros.scenario import ScenarioError, scenario_from_dict

BASE = {"world": {"bounds": [0, 0, 20, 4], "walls": [[[0, 0], [20, 0]], [[0, 4], [20, 4]]]},
        "flows": [{"source": {"rect": [17, 1, 19, 3]}, "goals": [{"rect": [1, 1, 2, 3]}],
                   "rate": 0.5}]}


def test_defaults_and_round_trip():
    r = fleet.parse_robot({"name": "r1", "start": [1, 2, 0.5]})
    assert (r.odom_frame, r.base_frame, r.sensors.frame) == ("r1/odom", "r1/base_link",
                                                             "r1/base_scan")
    assert r.spec.model == "diff_drive" and r.spec.radius == 0.3 and r.goal is None
    assert r.sensors.laser.n_beams == 720 and r.sensors.people.occlusion
    assert r.cmd_vel == "auto" and r.start == (1.0, 2.0, 0.5)
    again = fleet.parse_robot(fleet.as_dict(r))
    assert again == r
    off = fleet.parse_robot({"name": "r2", "start": [0, 0, 0], "model": "holonomic",
                             "goal": [5, 1], "sensors": {"scan": False, "people": {
                                 "range_max": 4.0}}})
    assert off.sensors.laser is None and off.sensors.people.range_max == 4.0
    assert fleet.parse_robot(fleet.as_dict(off)) == off


@pytest.mark.parametrize("item, field", [
    ({"start": [0, 0, 0]}, "robots[0].name"),
    ({"name": "r1"}, "robots[0].start"),
    ({"name": "r1", "start": [0, 0]}, "robots[0].start"),
    ({"name": "r1", "start": [0, math.nan, 0]}, "robots[0].start"),
    ({"name": "r 1", "start": [0, 0, 0]}, "robots[0].name"),
    ({"name": "r1", "start": [0, 0, 0], "max_speed": -1}, "robots[0].max_speed"),
    ({"name": "r1", "start": [0, 0, 0], "model": "tank"}, "robots[0].model"),
    ({"name": "r1", "start": [0, 0, 0], "cmd_vel": "joy"}, "robots[0].cmd_vel"),
    ({"name": "r1", "start": [0, 0, 0], "goal_radius": 0}, "robots[0].goal_radius"),
    ({"name": "r1", "start": [0, 0, 0], "spead": 1}, "robots[0].spead"),
    ({"name": "r1", "start": [0, 0, 0], "base_frame": "r1/odom"}, "robots[0].base_frame"),
    ({"name": "r1", "start": [0, 0, 0], "sensors": {"mount": [0, 0]}},
     "robots[0].sensors.mount"),
    ({"name": "r1", "start": [0, 0, 0], "sensors": {"scan": {"range_max": -1}}},
     "robots[0].sensors.scan.range_max"),
    ({"name": "r1", "start": [0, 0, 0], "sensors": {"people": {"fov_min": 9}}},
     "robots[0].sensors.people.fov_min"),
    ({"name": "r1", "start": [0, 0, 0], "sensors": {"scan": {"beams": 9}}},
     "robots[0].sensors.scan.beams"),
])
def test_bad_robots_are_one_line_naming_the_field(item, field):
    with pytest.raises(ValueError) as e:
        fleet.parse_robots([item])
    msg = str(e.value)
    assert msg.startswith(field + ":") and "expected" in msg and "\n" not in msg, msg


def test_names_unique_and_bounded():
    r = {"name": "r1", "start": [0, 0, 0]}
    with pytest.raises(ValueError, match=r"robots\[1\].name: expected a unique name"):
        fleet.parse_robots([r, r])
    with pytest.raises(ValueError, match="at most 64 robots"):
        fleet.parse_robots([{"name": f"r{i}", "start": [0, 0, 0]} for i in range(65)])


def test_external_robots_are_named_by_their_topic():
    assert fleet.external_name("tb3/odom") == "tb3"
    assert fleet.external_name("/a/b/pose") == "a/b"
    assert fleet.external_name("odom") == "odom"
    name, s = fleet.parse_external_sensors({"robot": "tb3", "mount": [0.1, 0, 0],
                                            "scan": False})
    assert name == "tb3" and s.frame == "tb3/base_scan" and s.laser is None
    with pytest.raises(ValueError, match=r"robot_sensors.robot: expected"):
        fleet.parse_external_sensors({"frame": "x"})


def test_every_is_once_per_period_of_sim_time():
    e = fleet.Every(10.0)
    ticks = [k for k in range(200) if e.due(k * 0.05, 0.05)]    # 10 Hz at 20 steps/s
    assert ticks == list(range(0, 200, 2))
    e = fleet.Every(30.0)                                       # faster than the steps
    assert all(e.due(k * 0.05, 0.05) for k in range(20))


def test_sensor_noise_is_seeded_per_robot_and_sensor():
    a = fleet.sensor_rng(3, "r1", 0).normal(size=4)
    assert np.array_equal(a, fleet.sensor_rng(3, "r1", 0).normal(size=4))
    for other in (fleet.sensor_rng(4, "r1", 0), fleet.sensor_rng(3, "r2", 0),
                  fleet.sensor_rng(3, "r1", 1)):
        assert not np.array_equal(a, other.normal(size=4))


def test_scenario_robots_section():
    sc = scenario_from_dict({**BASE, "robots": [{"name": "r1", "start": [1.5, 2, 0],
                                                 "goal": [18, 2]}]})
    (r,) = sc.robots
    assert r.name == "r1" and r.goal == (18.0, 2.0)
    assert "robot r1: diff_drive" in sc.summary()
    assert scenario_from_dict(BASE).robots == []
    for robots, where in (([{"name": "r1", "start": [1.5, 0.1, 0]}], "robots[0].start"),
                          ([{"name": "r1", "start": [30, 2, 0]}], "robots[0].start"),
                          ([{"name": "r1", "start": [1, 2, 0], "radius": 0}],
                           "robots[0].radius"),
                          ({"name": "r1"}, "robots")):
        with pytest.raises(ScenarioError) as e:
            scenario_from_dict({**BASE, "robots": robots}, source="s.yaml")
        assert str(e.value).startswith(f"s.yaml: {where}"), str(e.value)


def test_scenario_node_sends_the_robots_as_parameters():
    pytest.importorskip("rclpy")
    import json
    from ped_sim_ros.ros.scenario_node import scenario_parameters
    sc = scenario_from_dict({**BASE, "robots": [{"name": "r1", "start": [1.5, 2, 0]}],
                             "ros": {"robot_sensors": [{"robot": "tb3", "scan": False}],
                                     "walker_body_radius": 0.25}})
    params = {p.name: p.value for p in scenario_parameters(sc)}
    (text,) = params["robots"]
    assert fleet.parse_robot(json.loads(text)) == sc.robots[0]
    assert [json.loads(t) for t in params["robot_sensors"]] == [{"robot": "tb3",
                                                                 "scan": False}]
    assert params["walker_body_radius"] == 0.25
    assert "robots" not in {p.name for p in scenario_parameters(scenario_from_dict(BASE))}
