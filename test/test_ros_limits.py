"""The simulation node's bounds on requests, in process (handlers called directly, as in
test_ros_services.py): one spawn request's walkers, a world that fails late in its
build (nothing changes), the memory a parameter change implies, marker lifetimes."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ped_sim_ros.scenario import limits
from ped_sim_ros.core.spawning import SpawnSpec
from ped_sim_ros.ros import services as sv
from ped_sim_ros.ros.services import RequestError

rclpy = pytest.importorskip("rclpy")
from nav_msgs.srv import SetMap  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from ped_sim_ros.ros import publishing  # noqa: E402


@pytest.fixture()
def node():
    """A SimNode in a private context, never spun, with trails (a grid to rebuild)."""
    from ped_sim_ros.ros.sim_node import SimNode
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    n = SimNode(context=ctx, use_global_arguments=False, parameter_overrides=[
        Parameter("start_paused", value=True),
        Parameter("world.bounds", value=[0.0, 0.0, 20.0, 10.0]),
        Parameter("world.walls", value=["0,0 20,0", "0,10 20,10"]),
        Parameter("trail.enabled", value=True)])
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def test_one_request_places_at_most_max_spawn_per_request():
    counts = sv.RequestCounts(10**6)
    assert counts.limit == limits.MAX_SPAWN_PER_REQUEST
    assert sv.RequestCounts(500).limit == 500
    counts.take(SpawnSpec(label="a", count=150_000))
    with pytest.raises(RequestError, match="more than 200000 .*150000 asked for"):
        counts.take(SpawnSpec(label="b", count=60_000))
    counts.take(SpawnSpec(label="c", count=50_000))            # exactly the bound


def test_a_world_that_fails_late_changes_nothing(node, monkeypatch):
    """The map's message is the last thing built: running out of memory there leaves
    bounds, borders, trail grid, parameters and the map as they were."""
    before = (node.world, node.sim.bounds, node.sim.borders, node.trail, node._map,
              node.get_parameter("world.bounds").value)
    req = SetMap.Request()
    req.map.header.frame_id = "map"
    req.map.info.width, req.map.info.height, req.map.info.resolution = 60, 40, 0.5
    req.map.info.origin.orientation.w = 1.0
    req.map.data = bytes(60 * 40)

    def exhausted(grid, ns):
        raise MemoryError
    monkeypatch.setattr(node.out, "map_bytes", exhausted)
    assert node._on_set_map(req, SetMap.Response()).success is False
    after = (node.world, node.sim.bounds, node.sim.borders, node.trail, node._map,
             node.get_parameter("world.bounds").value)
    assert all(a is b or a == b for a, b in zip(before, after))
    assert node.trail in (None, *[getattr(h, "__self__", None) for h in node.sim.post_step])
    monkeypatch.undo()
    assert node._on_set_map(req, SetMap.Response()).success             # now it fits
    assert node.sim.bounds == (0.0, 0.0, 30.0, 20.0) and node.trail.bounds == node.sim.bounds
    assert list(node.get_parameter("world.bounds").value) == [0.0, 0.0, 30.0, 20.0]


def test_parameter_changes_within_the_memory_budget(node):
    """A world whose map raster the budget cannot hold (1e8 m^2 at 0.1 m: 1e10 cells)
    is refused naming the budget (the trail grid has a bound of its own); at a coarse
    map resolution the same world is taken."""
    r = node.set_parameters([Parameter("world.bounds", value=[0.0, 0.0, 1e4, 1e4])])[0]
    assert not r.successful and "5e7 cells" in r.reason, r.reason        # trails
    assert node.set_parameters([Parameter("trail.enabled", value=False)])[0].successful
    r = node.set_parameters([Parameter("world.bounds", value=[0.0, 0.0, 1e4, 1e4])])[0]
    assert not r.successful and "memory budget" in r.reason, r.reason
    assert node.sim.bounds == (0.0, 0.0, 20.0, 10.0)
    r = node.set_parameters_atomically([Parameter("world.bounds", value=[0.0, 0.0, 1e4, 1e4]),
                                        Parameter("world.walls", Parameter.Type.STRING_ARRAY, []),
                                        Parameter("map_resolution", value=10.0)])
    assert r.successful, r.reason               # the same world, coarse and trail-less
    assert node.sim.bounds == (0.0, 0.0, 1e4, 1e4)
    r = node.set_parameters([Parameter("world.bounds", value=[0.0, 0.0, 2e4, 1e4])])[0]
    assert not r.successful and "expected an area of at most 100000000 m^2" in r.reason


def test_spawn_reply_and_walkers_in_ascending_id(node):
    node.reset()
    req = SetParameters.Request()
    req.parameters = [Parameter("a", value=json.dumps(
        {"source": {"rect": [1, 1, 5, 9]}, "count": 20, "goal": [18, 5]})).to_parameter_msg()]
    ids = sv.ids_from_reason(node._on_spawn(req, SetParameters.Response()).results[0].reason)
    assert len(ids) == 20
    node.sim.remove_walkers(ids[2:4])           # the last rows move into the gaps
    assert list(node.sim.state.id) != sorted(node.sim.state.id)
    got = node.engine.snapshot()
    assert list(got[0]) == sorted(set(ids) - set(ids[2:4]))
    rows = node.sim.state.rows_of(got[0])
    assert np.array_equal(got[1], node.sim.state.pos[rows])


def test_marker_lifetime_in_wall_periods():
    assert publishing.marker_lifetime(20.0, 1.0) == pytest.approx(0.25)
    assert publishing.marker_lifetime(2.0, 1.0) == pytest.approx(2.5)      # 5 periods
    assert publishing.marker_lifetime(20.0, 0.1) == pytest.approx(2.5)     # slow motion
    assert publishing.marker_lifetime(20.0, 1.0, 0.5) == pytest.approx(0.5)  # behind
    assert publishing.marker_lifetime(20.0, 0.0, math.nan) == pytest.approx(0.25)
    assert publishing.marker_lifetime(0.1, 1e-6) == publishing.MARKER_LIFETIME_MAX_S
