"""The launch file and the parameter file (issue 11, "Launch and parameters").

``ros2 launch`` cannot be installed here, so launch/ped_sim.launch.py is loaded with
the few ``launch`` / ``launch_ros`` names it uses replaced by stand-ins that record
what it asks for; then the nodes are started with exactly those arguments, written as
``--ros-args`` the way launch_ros passes them (``-r __node:=``, ``-r __ns:=``,
``--params-file``, one ``-p`` per entry of a parameter dict), through their installed
console scripts. config/ped_sim.params.yaml is compared with what a running
``sim_node`` declares, and used with ``--params-file`` for real.
"""
from __future__ import annotations

import ast
import importlib.util
import os
import shutil
import signal
import sys
import types
from importlib.metadata import entry_points
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from rcl_interfaces.srv import GetParameters, ListParameters  # noqa: E402
from rclpy.parameter import parameter_value_to_python  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from node_process import NodeProcess, discovery_range_seen  # noqa: E402
from test_ros_nodes import Client, tsec  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / "launch" / "ped_sim.launch.py"
PARAMS_FILE = ROOT / "config" / "ped_sim.params.yaml"
ARGUMENTS = {"scenario", "namespace", "use_sim_time", "real_time_factor", "params_file"}


# --------------------------------------------------------------------------- stand-ins
class LaunchConfiguration:
    def __init__(self, name):
        self.name = name


class ParameterValue:
    def __init__(self, value, value_type=None):
        self.value, self.value_type = value, value_type


class Recorded:
    """An action: its constructor's keyword arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class DeclareLaunchArgument(Recorded):
    @property
    def name(self):
        return self.args[0]


def load_launch_file():
    """The LaunchDescription's entities: declared arguments and Nodes (recorded)."""
    def module(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        return m

    stubs = {
        "launch": module("launch", LaunchDescription=lambda entities: list(entities)),
        "launch.actions": module("launch.actions", DeclareLaunchArgument=DeclareLaunchArgument),
        "launch.substitutions": module("launch.substitutions",
                                       LaunchConfiguration=LaunchConfiguration),
        "launch_ros": module("launch_ros"),
        "launch_ros.actions": module("launch_ros.actions",
                                     Node=type("Node", (Recorded,), {})),
        "launch_ros.parameter_descriptions": module("launch_ros.parameter_descriptions",
                                                    ParameterValue=ParameterValue),
        "ament_index_python": module("ament_index_python"),
        # the share directory of an install holds config/ as the source tree does
        "ament_index_python.packages": module(
            "ament_index_python.packages",
            get_package_share_directory=lambda package: str(ROOT)),
    }
    saved = {k: sys.modules.get(k) for k in stubs}
    sys.modules.update(stubs)
    try:
        spec = importlib.util.spec_from_file_location("ped_sim_launch", LAUNCH_FILE)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        entities = mod.generate_launch_description()
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v
    declared = {e.name: e.kwargs for e in entities if isinstance(e, DeclareLaunchArgument)}
    nodes = [e for e in entities if type(e).__name__ == "Node"]
    return declared, nodes


def resolve(value, launch_args: dict):
    """A launch substitution (or a ParameterValue) with the given launch arguments,
    as the string / typed value launch_ros hands the node."""
    if isinstance(value, LaunchConfiguration):
        return launch_args[value.name]
    if isinstance(value, ParameterValue):
        text = resolve(value.value, launch_args)
        if value.value_type is bool:
            assert text.lower() in ("true", "false"), text
            return text.lower() == "true"
        return value.value_type(text) if value.value_type else text
    return value


def ros_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def command(node, launch_args: dict) -> list[str]:
    """The command line launch_ros runs for ``node``: its executable, then
    ``--ros-args`` with the node's name, namespace and parameters."""
    kw = node.kwargs
    exe = shutil.which(kw["executable"], path=os.path.dirname(sys.executable))
    assert exe, f"{kw['executable']} is not installed next to {sys.executable}"
    cmd = [exe, "--ros-args", "-r", f"__node:={kw['name']}"]
    ns = resolve(kw.get("namespace", ""), launch_args)
    if ns:
        cmd += ["-r", f"__ns:={ns if ns.startswith('/') else '/' + ns}"]
    for entry in kw.get("parameters", []):
        if isinstance(entry, dict):
            for k, v in entry.items():
                cmd += ["-p", f"{k}:={ros_value(resolve(v, launch_args))}"]
        else:
            cmd += ["--params-file", resolve(entry, launch_args)]
    return cmd


def console_scripts_of_setup_py() -> dict:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for n in ast.walk(tree):
        if isinstance(n, ast.keyword) and n.arg == "entry_points":
            scripts = ast.literal_eval(n.value)["console_scripts"]
            return dict(s.replace(" ", "").split("=", 1) for s in scripts)
    raise AssertionError("setup.py has no entry_points")


# --------------------------------------------------------------------------- the files
def test_launch_file_declares_its_arguments_and_names_installed_entry_points():
    declared, nodes = load_launch_file()
    assert set(declared) == ARGUMENTS
    assert all(kw.get("description") for kw in declared.values())
    assert {n.kwargs["executable"] for n in nodes} == {"sim_node", "scenario_node"}
    scripts = console_scripts_of_setup_py()
    installed = {e.name: e.value for e in entry_points(group="console_scripts")}
    for n in nodes:
        exe = n.kwargs["executable"]
        assert n.kwargs["package"] == "ped_sim_ros"
        assert exe in scripts and installed.get(exe) == scripts[exe], exe
    # the defaults point at files an install has
    assert Path(declared["scenario"]["default_value"]).is_file()
    assert Path(declared["params_file"]["default_value"]) == PARAMS_FILE


def test_setup_installs_the_launch_file_and_the_parameter_file():
    """setup.py's data_files (what colcon and pip install under share/ped_sim_ros)."""
    captured = {}
    import setuptools
    real = setuptools.setup
    setuptools.setup = lambda **kw: captured.update(kw)
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)   # setup.py globs relative to its directory, as pip runs it
        exec(compile((ROOT / "setup.py").read_text(), "setup.py", "exec"), {})
    finally:
        setuptools.setup = real
        os.chdir(cwd)
    files = {d: f for d, f in captured["data_files"]}
    assert "launch/ped_sim.launch.py" in files["share/ped_sim_ros/launch"]
    assert "config/ped_sim.params.yaml" in files["share/ped_sim_ros/config"]


def test_parameter_file_is_what_the_node_declares_now():
    """Regenerating the file gives the file: every parameter, default and comment is
    the running code's (python -m ped_sim_ros.ros.params_file config/...)."""
    from ped_sim_ros.ros import params_file
    assert params_file.render(params_file.sim_node_rows()) == PARAMS_FILE.read_text()


PARAMS_FILE_PROBE = r"""
import os, sys
import rclpy

def probe(*a, **k):               # stands in for rcl: reports, initialises nothing
    print("RANGE", os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"), flush=True)
    raise SystemExit(0)
rclpy.init = probe
from ped_sim_ros.ros import params_file
params_file.main([])
"""


@pytest.mark.parametrize("env, expected", [(None, "LOCALHOST"), ("OFF", "OFF")])
def test_parameter_file_generator_keeps_discovery_on_this_machine(env, expected):
    """`python -m ped_sim_ros.ros.params_file` starts a simulation node to read its
    declarations: like every entry point it takes ROS_AUTOMATIC_DISCOVERY_RANGE from the
    environment, LOCALHOST when unset (it once started the node with DDS's default, the
    subnet). The probe replaces rclpy.init, so nothing is discovered or sent."""
    out = discovery_range_seen(PARAMS_FILE_PROBE, env, timeout=120)
    assert f"RANGE {expected}" in out, out


# --------------------------------------------------------------------------- real nodes
class Started(NodeProcess):
    def interrupt(self) -> int:
        return self.signal(signal.SIGINT, 20.0)[0]      # what ros2 launch sends at Ctrl-C


def parameters(c: Client, node: str) -> dict:
    """{name: value} of every parameter of ``node``, over its parameter services."""
    req = ListParameters.Request()
    names = list(c.call(ListParameters, f"{node}/list_parameters", req).result.names)
    req = GetParameters.Request(names=names)
    values = c.call(GetParameters, f"{node}/get_parameters", req).values
    return {n: parameter_value_to_python(v) for n, v in zip(names, values)}


def same(a, b) -> bool:
    """Equal with the same type (a double default written as 1 would be an integer)."""
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


@pytest.fixture(scope="module")
def client():
    c = Client()
    yield c
    c.close()


def test_parameter_file_lists_exactly_the_declared_set_with_the_defaults(client, tmp_path):
    node = Started([sys.executable, "-m", "ped_sim_ros.ros.sim_node", "--ros-args",
                    "-r", "__ns:=/declared", "-p", "clock_topic:=/declared/clock"],
                   tmp_path / "sim.log")
    try:
        node.wait_log("ped_sim ready")
        live = parameters(client, "/declared/ped_sim")
    finally:
        assert node.interrupt() == 0
    live["clock_topic"] = "/clock"        # (moved above, so as not to meet other tests)
    in_file = yaml.safe_load(PARAMS_FILE.read_text())["/**/ped_sim"]["ros__parameters"]
    assert set(in_file) == set(live)
    wrong = {k: (in_file[k], live[k]) for k in live if not same(in_file[k], live[k])}
    assert not wrong


def test_params_file_for_real(client, tmp_path):
    """The shipped file with two values changed, as a user edits it: the node comes up
    with them (and with every other default the file lists)."""
    text = PARAMS_FILE.read_text()
    assert "    publish_rate: 20.0\n" in text and "    world.bounds: [0.0, 0.0, 50.0, 50.0]\n" in text
    text = text.replace("    publish_rate: 20.0\n", "    publish_rate: 7.5\n")
    text = text.replace("    world.bounds: [0.0, 0.0, 50.0, 50.0]\n",
                        "    world.bounds: [0.0, 0.0, 30.0, 12.0]\n")
    text = text.replace('    clock_topic: "/clock"\n', '    clock_topic: "/edited/clock"\n')
    edited = tmp_path / "edited.params.yaml"
    edited.write_text(text)
    node = Started([sys.executable, "-m", "ped_sim_ros.ros.sim_node", "--ros-args",
                    "-r", "__ns:=/edited", "--params-file", str(edited)], tmp_path / "sim.log")
    try:
        node.wait_log("ped_sim ready: frame 'map', 7.5 Hz")
        live = parameters(client, "/edited/ped_sim")
    finally:
        assert node.interrupt() == 0
    assert live["publish_rate"] == 7.5 and live["world.bounds"] == [0.0, 0.0, 30.0, 12.0]
    assert live["world.walls"] == [] and live["real_time_factor"] == 1.0
    assert "world [0.0, 0.0, 30.0, 12.0]" in node.log()


LAUNCHED = """
name: launched
duration: 1000
world:
  bounds: [0, 0, 20, 10]
  walls: [[[0, 0], [20, 0]], [[0, 10], [20, 10]]]
flows:
  - name: east
    source: {rect: [0.5, 1, 3, 9]}
    goals: [{rect: [17, 1, 19.5, 9]}, {rect: [0.5, 1, 3, 9]}]
    on_arrival: loop
    initial: 5
"""


def test_the_launch_files_nodes_come_up_with_its_arguments(client, tmp_path):
    """Both nodes with the launch file's arguments as a Nav2 bringup would pass them:
    a namespace, use_sim_time true, a real-time factor, the default parameter file."""
    scenario = tmp_path / "launched.yaml"
    scenario.write_text(LAUNCHED)
    declared, nodes = load_launch_file()
    launch_args = {k: v["default_value"] for k, v in declared.items()}
    launch_args.update(scenario=str(scenario), namespace="launched", use_sim_time="true",
                       real_time_factor="2.0")
    cmds = {n.kwargs["executable"]: command(n, launch_args) for n in nodes}
    assert "--params-file" in cmds["sim_node"]
    client.subscribe(Clock, "/clock")
    client.subscribe(PointCloud2, "/launched/pedestrians_cloud")
    started = [Started(cmds[e], tmp_path / f"{e}.log") for e in ("sim_node", "scenario_node")]
    try:
        started[1].wait_log("running: 5 walkers placed")
        k = client.count("/launched/pedestrians_cloud")
        client.wait(lambda: any(m.width == 5 for m in client.since(
            "/launched/pedestrians_cloud", k)), what="the scenario's 5 walkers")
        # /clock is absolute (no /launched/clock) and advances with use_sim_time true
        k = client.count("/clock")
        client.wait(lambda: client.count("/clock") > k + 40, what="40 /clock messages")
        ticks = [tsec(m.clock) for m in client.since("/clock", k)]
        assert ticks[-1] > ticks[0] and client.node.count_publishers("/launched/clock") == 0
        live = parameters(client, "/launched/ped_sim")
        assert live["use_sim_time"] is True and live["real_time_factor"] == 2.0
        assert parameters(client, "/launched/scenario")["use_sim_time"] is True
    finally:
        rcs = [s.interrupt() for s in reversed(started)]
    assert rcs == [0, 0], [s.log() for s in started]
