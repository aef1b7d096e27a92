"""config/ped_sim.params.yaml: a complete parameter file for ``sim_node``, written from
the parameters a live simulation node declares (every one, at its default, with its
description, range and read-only flag as a comment).

    python -m ped_sim_ros.ros.params_file config/ped_sim.params.yaml

The node key is ``/**/ped_sim``: it reaches a node named ``ped_sim`` in any namespace
and no other node, so the file can be handed to a whole process (``ped-sim run
--ros-args --params-file``) or to one node of a launch file. Values are written as rcl
reads them: doubles always with a decimal point (``1.0``: an integer for a double
parameter is refused at start), strings double-quoted, arrays in flow style.

test/test_launch.py checks that the shipped file lists exactly what ``sim_node``
declares, with the same defaults; regenerate it when a parameter changes.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor

#: The file's node key (rcl wildcards: any namespace, the node ``ped_sim``).
NODE_KEY = "/**/ped_sim"
HEADER = """\
# Every parameter of sim_node (node ped_sim) at its default, generated from the node's
# declarations: python -m ped_sim_ros.ros.params_file config/ped_sim.params.yaml
# Use: sim_node --ros-args --params-file config/ped_sim.params.yaml
#      ped-sim run SCENARIO --ros-args --params-file FILE
#      ros2 launch ped_sim_ros ped_sim.launch.py params_file:=FILE
# Doubles must keep their decimal point (1.0, not 1). A scenario's ros: section and
# the scenario node's world/model settings are applied after start-up and win.
"""


def value_text(v) -> str:
    """A parameter value as rcl's YAML parser reads it back with the same type."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"a parameter default must be finite, got {v}")
        s = repr(v)
        mantissa, _, exponent = s.partition("e")
        if "." not in mantissa:
            mantissa += ".0"
        return mantissa + ("e" + exponent if exponent else "")
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value_text(x) for x in v) + "]"
    raise TypeError(f"no YAML form for a parameter value of type {type(v).__name__}")


#: What rclpy's own parameters mean here (their descriptors say little or nothing).
BUILTIN = {
    "use_sim_time": "rclpy's: the node's ROS clock follows /clock (true in a Nav2 stack); "
                    "the simulation steps and publishes the same either way: it is the "
                    "source of /clock",
    "start_type_description_service": "rclpy's: serve ~/get_type_description",
}


def comment(name: str, d: ParameterDescriptor) -> str:
    """The descriptor of a parameter as one comment line."""
    text = BUILTIN.get(name) or d.description
    parts = [" ".join(text.split())] if text else []
    for r in list(d.floating_point_range) + list(d.integer_range):
        parts.append(f"range {value_text(r.from_value)} .. {value_text(r.to_value)}")
    if d.read_only:
        parts.append("read-only (start-up only)")
    return "# " + "; ".join(parts) if parts else "#"


def render(rows) -> str:
    """The file for ``rows``: (name, value, descriptor) in declaration order."""
    lines = [HEADER, f"{NODE_KEY}:", "  ros__parameters:"]
    group = None
    for name, value, descriptor in rows:
        prefix = name.split(".")[0] if "." in name else ""
        if prefix != group:
            group = prefix
            lines.append("")
            lines.append(f"    # ---- {prefix}.*" if prefix else "    # ---- the node's own")
        lines.append(f"    {comment(name, descriptor)}")
        lines.append(f"    {name}: {value_text(value)}")
    return "\n".join(lines) + "\n"


def declared(node) -> list[tuple[str, object, ParameterDescriptor]]:
    """(name, value, descriptor) of every parameter ``node`` declares, in declaration
    order (rclpy keeps it)."""
    names = list(node.list_parameters([], 0).names)   # (rclpy keeps declaration order)
    values = [p.value for p in node.get_parameters(names)]
    return list(zip(names, values, node.describe_parameters(names)))


def sim_node_rows():
    """The declarations of a fresh simulation node (own rclpy context, no arguments;
    DDS discovery on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise,
    as every entry point of the package)."""
    import rclpy

    from .context import init
    from .sim_node import SimNode
    ctx = init(args=[], private=True, loopback=True)
    try:
        node = SimNode(context=ctx, use_global_arguments=False)
        try:
            return declared(node)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = render(sim_node_rows())
    if argv:
        Path(argv[0]).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
