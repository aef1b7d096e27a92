"""Built-in robot kinematics (core/robot.py) and the walker/footprint guard
(core/contacts.py): limits, exact integration, command timeout, walls, contacts."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ped_sim_ros.core import Simulation, SocialForceParams
from ped_sim_ros.core.contacts import footprint_overlaps, guard_footprints
from ped_sim_ros.core.robot import Robot, RobotSpec, robots_arrays

DT = 0.05


def seg_dist(p, segs):
    """Distance from point p to each segment (numpy, independent of the kernels)."""
    a, b = segs[:, :2], segs[:, 2:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab),
                                                              1e-300), 0, 1)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def crosses(p, q, segs):
    """Does the move p -> q cross any segment (proper or touching)?"""
    out = False
    for x0, y0, x1, y1 in segs:
        r, s = q - p, np.array([x1 - x0, y1 - y0])
        den = r[0] * s[1] - r[1] * s[0]
        if den == 0:
            continue
        w = np.array([x0, y0]) - p
        t = (w[0] * s[1] - w[1] * s[0]) / den
        u = (w[0] * r[1] - w[1] * r[0]) / den
        out |= (0 <= t <= 1) and (0 <= u <= 1)
    return out


# ------------------------------------------------------------------ kinematics
def test_diff_drive_respects_velocity_and_acceleration_limits():
    sp = RobotSpec(name="r", max_speed=0.8, max_angular_speed=1.2, max_accel=1.0,
                   max_angular_accel=2.0, cmd_timeout=100.0)
    r = Robot(sp)
    v, w = [], []
    for k in range(60):
        r.command(5.0 if k < 40 else -5.0, 3.0, 10.0)    # linear.y is ignored (diff drive)
        r.step(DT)
        v.append(r.vx)
        w.append(r.wz)
        assert r.vy == 0.0
    v, w = np.array(v), np.array(w)
    assert np.all(np.abs(v) <= 0.8 + 1e-12) and np.all(np.abs(w) <= 1.2 + 1e-12)
    assert np.max(np.abs(np.diff(v))) <= 1.0 * DT + 1e-12
    assert np.max(np.abs(np.diff(w))) <= 2.0 * DT + 1e-12
    assert v[0] == pytest.approx(1.0 * DT) and v[39] == pytest.approx(0.8)
    assert w[-1] == pytest.approx(1.2)
    assert v[-1] < 0             # reversing after the command changed sign


def test_diff_drive_moves_on_the_exact_arc():
    """Constant (v, omega): a circle of radius v/omega about (0, v/omega), back at the
    start after 2 pi/omega; every pose on the circle to 1e-9 (closed-form steps)."""
    # limits large enough that the first step already has the commanded (v, omega)
    sp = RobotSpec(name="r", max_speed=1.0, max_angular_speed=1.0, max_accel=100.0,
                   max_angular_accel=100.0, cmd_timeout=1e3)
    r = Robot(sp, 0.0, 0.0, 0.0)
    v, w = 0.6, 0.5
    r.command(v, 0.0, w)
    steps = int(round(2 * math.pi / w / DT))
    for _ in range(steps):
        r.step(DT)
        assert math.hypot(r.x, r.y - v / w) == pytest.approx(v / w, abs=1e-9)
    t = steps * DT
    assert r.x == pytest.approx((v / w) * math.sin(w * t), abs=1e-9)
    assert r.y == pytest.approx((v / w) * (1 - math.cos(w * t)), abs=1e-9)


def test_holonomic_moves_sideways_and_caps_the_speed_norm():
    sp = RobotSpec(name="h", model="holonomic", max_speed=1.0, max_accel=100.0,
                   cmd_timeout=100.0)
    r = Robot(sp, 0.0, 0.0, math.pi / 2)       # facing +y
    for _ in range(20):
        r.command(0.0, 3.0, 0.0)                # "left" in the body frame is -x in the world
        r.step(DT)
    assert math.hypot(r.vx, r.vy) == pytest.approx(1.0)
    assert r.velocity_world == pytest.approx((-1.0, 0.0))
    assert r.x == pytest.approx(-1.0 * 20 * DT) and r.y == pytest.approx(0.0, abs=1e-12)


def test_command_timeout_stops_the_robot():
    """Commands stop counting after cmd_timeout: the target becomes zero and the robot
    brakes at max_accel (v / a_max seconds), as ros2_control's diff_drive_controller."""
    sp = RobotSpec(name="r", max_speed=1.0, max_accel=2.0, cmd_timeout=0.5)
    r = Robot(sp)
    assert r.timed_out                    # no command yet: nothing moves
    r.step(DT)
    assert r.vx == 0.0
    r.command(1.0)
    for _ in range(10):                   # 0.5 s: still within the timeout
        r.step(DT)
    assert r.vx == pytest.approx(1.0) and not r.timed_out
    speeds = []
    for _ in range(20):
        r.step(DT)
        speeds.append(r.vx)
    assert r.timed_out
    # the command is 0.5 s old in the first of these steps (still valid: the timeout is
    # "longer than"), then the robot brakes: 1.0 m/s at 2 m/s^2 takes 0.5 s = 10 steps
    assert speeds[0] == pytest.approx(1.0) and speeds[1] == pytest.approx(0.9)
    stop = next(i for i, v in enumerate(speeds) if abs(v) < 1e-9)
    assert stop == 10 and speeds[-1] == 0.0
    r.command(0.5)                        # a new command starts it again
    r.step(DT)
    assert r.vx == pytest.approx(0.1)


# ------------------------------------------------------------------ walls
def test_robot_stops_at_a_wall_and_can_leave_it():
    wall = np.array([[5.0, -5.0, 5.0, 5.0]])
    sp = RobotSpec(name="r", radius=0.3, max_speed=0.5, cmd_timeout=1e3)
    r = Robot(sp, 0.0, 0.0, 0.0)
    for _ in range(400):
        r.command(0.5)
        r.step(DT, wall)
    assert 4.7 - 1e-3 < r.x < 4.7          # at the wall, footprint clear of it
    assert r.wall_stops > 0 and r.vx == 0.0   # a stop zeroes the linear velocity
    yaw0 = r.yaw
    r.command(0.0, 0.0, 1.0)               # turning in place at a wall is allowed
    r.step(DT, wall)
    assert r.yaw > yaw0
    for _ in range(80):                    # and so is driving away
        r.command(-0.5)
        r.step(DT, wall)
    assert r.x < 3.0


def test_a_wall_that_appears_on_the_robot_lets_it_out_but_not_further_in():
    sp = RobotSpec(name="r", radius=0.3, max_speed=0.5, cmd_timeout=1e3)
    r = Robot(sp, 0.0, 0.0, 0.0)
    wall = np.array([[0.2, -2.0, 0.2, 2.0]])       # 0.2 m ahead: inside the footprint
    r.command(0.5)
    for _ in range(10):
        r.step(DT, wall)
    assert r.x <= 0.0 + 1e-12
    r.command(-0.5)
    for _ in range(20):
        r.step(DT, wall)
    assert r.x < -0.2


def test_place_refuses_a_pose_on_a_wall():
    r = Robot(RobotSpec(name="r", radius=0.3))
    with pytest.raises(ValueError, match=r"robot r: pose: .*on a wall"):
        r.place(0.0, 0.0, 0.0, np.array([[0.25, -1, 0.25, 1]]))
    r.place(0.0, 0.0, 0.0, np.array([[0.35, -1, 0.35, 1]]))


def wall_world(data):
    """Random walls in a 10 m box (plus the box), a clear start, a command sequence."""
    k = data.draw(st.integers(1, 8))
    rng = np.random.default_rng(data.draw(st.integers(0, 2 ** 31)))
    segs = np.column_stack([rng.uniform(0, 10, (k, 2)), np.zeros((k, 2))])
    segs[:, 2:] = segs[:, :2] + rng.uniform(-4, 4, (k, 2))
    box = np.array([[0, 0, 10, 0], [10, 0, 10, 10], [10, 10, 0, 10], [0, 10, 0, 0]], float)
    segs = np.vstack([segs, box])
    return segs, rng


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data(), st.sampled_from(["diff_drive", "holonomic"]),
       st.floats(0.1, 0.8), st.floats(0.2, 2.0))
def test_robot_never_crosses_or_touches_a_wall(data, model, radius, vmax):
    """Random walls, random start, random commands (often straight into walls), 300
    steps: the footprint's clearance from every segment stays above its radius at every
    step and the centre never crosses a segment (checked with independent numpy)."""
    segs, rng = wall_world(data)
    sp = RobotSpec(name="r", model=model, radius=radius, max_speed=vmax, max_accel=5.0,
                   max_angular_accel=10.0, cmd_timeout=1e3)
    for _ in range(200):
        p = rng.uniform(0.5, 9.5, 2)
        if seg_dist(p, segs).min() > radius + 0.01:
            break
    else:
        return
    r = Robot(sp, p[0], p[1], rng.uniform(-math.pi, math.pi))
    for k in range(300):
        if k % 20 == 0:
            cmd = (rng.uniform(-1.5, 1.5) * vmax, rng.uniform(-1.5, 1.5) * vmax,
                   rng.uniform(-3, 3))
        r.command(*cmd)
        before = np.array([r.x, r.y])
        r.step(DT, segs)
        after = np.array([r.x, r.y])
        assert seg_dist(after, segs).min() > radius
        assert not crosses(before, after, segs)


def test_bad_robot_specs_and_commands_are_refused():
    with pytest.raises(ValueError, match=r"robot r: model"):
        RobotSpec(name="r", model="tank")
    with pytest.raises(ValueError, match=r"robot r: max_speed"):
        RobotSpec(name="r", max_speed=-1.0)
    with pytest.raises(ValueError, match=r"robot.name"):
        RobotSpec(name="bad name!")
    with pytest.raises(ValueError, match=r"unknown field"):
        RobotSpec.from_dict({"name": "r", "wheel_base": 0.3})
    r = Robot(RobotSpec(name="r"))
    with pytest.raises(ValueError, match=r"robot r: cmd_vel.linear.x"):
        r.command(float("nan"))
    with pytest.raises(ValueError, match=r"robot r: dt"):
        r.step(0.0)
    pos, vel, rad = robots_arrays([r, Robot(RobotSpec(name="s", radius=0.5), 1.0, 2.0)])
    assert pos.tolist() == [[0.0, 0.0], [1.0, 2.0]] and rad.tolist() == [0.3, 0.5]


# ------------------------------------------------------------------ contacts guard
def guard(old, new, vel, rob, rad, body=0.2, period=0.0):
    pos = np.array(new, float)
    v = np.array(vel, float)
    k = guard_footprints(np.array(old, float), pos, v, len(pos), np.array(rob, float),
                         np.array(rad, float), body, period)
    return k, pos, v


def test_guard_cancels_a_step_into_the_footprint_and_removes_the_inward_velocity():
    # robot at the origin, R = 0.3: contact below 0.5 m centre distance
    k, pos, v = guard([[0.6, 0.0]], [[0.45, 0.0]], [[-3.0, 1.0]], [[0, 0]], [0.3])
    assert k == 1 and pos.tolist() == [[0.6, 0.0]] and v.tolist() == [[0.0, 1.0]]
    # a step that stays outside is untouched
    k, pos, _ = guard([[0.6, 0.0]], [[0.55, 0.1]], [[-1.0, 2.0]], [[0, 0]], [0.3])
    assert k == 0 and pos.tolist() == [[0.55, 0.1]]
    # a long step that would jump across the footprint is cancelled (no tunnelling)
    k, pos, _ = guard([[0.6, 0.0]], [[-0.6, 0.0]], [[-24.0, 0.0]], [[0, 0]], [0.3])
    assert k == 1 and pos.tolist() == [[0.6, 0.0]]
    # a walker already inside (the robot drove into it) may leave, not go deeper
    k, pos, _ = guard([[0.4, 0.0]], [[0.45, 0.0]], [[1.0, 0.0]], [[0, 0]], [0.3])
    assert k == 0 and pos.tolist() == [[0.45, 0.0]]
    k, pos, _ = guard([[0.4, 0.0]], [[0.35, 0.0]], [[-1.0, 0.0]], [[0, 0]], [0.3])
    assert k == 1 and pos.tolist() == [[0.4, 0.0]]
    # periodic x of length 20: a robot at x = 0.1 is 0.4 m from a walker at x = 19.7
    k, pos, _ = guard([[19.4, 0.0]], [[19.7, 0.0]], [[6.0, 0.0]], [[0.1, 0]], [0.3],
                      period=20.0)
    assert k == 1 and pos.tolist() == [[19.4, 0.0]]


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2 ** 31))
def test_guard_leaves_no_walker_stepping_into_a_footprint(seed):
    rng = np.random.default_rng(seed)
    n, m = 200, 3
    rob = rng.uniform(0, 5, (m, 2))
    rad = rng.uniform(0.1, 0.6, m)
    old = rng.uniform(-1, 6, (n, 2))
    new = old + rng.normal(0, 0.2, (n, 2))
    k, pos, _ = guard(old, new, np.zeros((n, 2)), rob, rad)
    for i in range(n):
        moved = not np.array_equal(pos[i], old[i])
        for r in range(m):
            lim = rad[r] + 0.2
            d_old = np.linalg.norm(old[i] - rob[r])
            seg = pos[i] - old[i]
            t = np.clip((rob[r] - old[i]) @ seg / max(seg @ seg, 1e-300), 0, 1)
            d_min = np.linalg.norm(old[i] + t * seg - rob[r])
            if moved:
                assert d_min >= min(lim, d_old) - 1e-12
    assert k == sum(not np.array_equal(pos[i], new[i]) for i in range(n))


def test_walkers_never_enter_a_standing_robots_footprint_by_their_own_step():
    """A bidirectional flow through a corridor with a robot standing in the middle, its
    repulsion switched off (V0_robot = 0, the worst case: walkers aim straight
    through it). With the guard Simulation.step runs after each step, no walker's body
    ever overlaps the footprint; without it (footprint_guard off), they walk through."""
    def run(use_guard):
        p = SocialForceParams()
        sim = Simulation((0, 0, 20, 4), walls=[[[0, 0], [20, 0]], [[0, 4], [20, 4]]],
                         periodic_x=True, params=p, seed=3, parallel=False)
        e, w = sim.add_destination(direction=(1, 0)), sim.add_destination(direction=(-1, 0))
        re, rw = sim.add_route([e]), sim.add_route([w])
        rng = np.random.default_rng(3)
        xy = np.column_stack([rng.uniform(0, 20, 40), rng.uniform(0.4, 3.6, 40)])
        xy = xy[np.hypot(xy[:, 0] - 10, xy[:, 1] - 2) > 1.0]
        half = len(xy) // 2
        sim.add_walkers(xy[:half], re, 0)
        sim.add_walkers(xy[half:], rw, 1)
        sim.set_robots([[10.0, 2.0]], [[0.0, 0.0]], [0.4])
        sim.robot_V0 = 0.0
        sim.footprint_guard = use_guard
        assert sim.body_radius == 0.2                 # the default body (issue 13)
        worst = math.inf
        for _ in range(600):
            sim.step()
            d = np.hypot(sim.state.pos[:, 0] - 10.0, sim.state.pos[:, 1] - 2.0)
            worst = min(worst, d.min())
        return worst, sim.footprint_steps
    worst, cancelled = run(True)
    assert worst >= 0.4 + 0.2 and cancelled > 0
    assert len(footprint_overlaps((10.0, 2.0), 0.4, np.array([[10.55, 2.0]]))) == 1
    worst_free, _ = run(False)
    assert worst_free < 0.4 + 0.2          # the control: without the guard they enter
