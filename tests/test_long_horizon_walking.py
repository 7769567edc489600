"""Walking and pushing commands of the long-horizon program (``policies/long_horizon/walking.py``):
pure functions of positions, headings and the layout, no simulation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from envs.long_horizon_scene import BOX_GOAL_XY, DOCK_TORSO_POS, LongHorizonLayout
from envs.long_horizon_task import push_start
from policies.long_horizon.program import ProgramError


def test_velocity_command_walks_toward_the_waypoint_within_the_trained_ranges() -> None:
    from policies.long_horizon.walking import WalkConfig, velocity_command

    cfg = WalkConfig()
    # Facing +y, the waypoint 0.5 m ahead: full cruise speed forward (capped at 0.2 m/s), no turn.
    np.testing.assert_allclose(velocity_command(np.zeros(2), math.pi / 2, np.array([0.0, 0.5]), None, cfg),
                               [0.2, 0.0, 0.0], atol=1e-12)  # fmt: skip
    # 5 cm ahead: proportional, 2 /s x 0.05 m.
    np.testing.assert_allclose(velocity_command(np.zeros(2), 0.0, np.array([0.05, 0.0]), None, cfg),
                               [0.1, 0.0, 0.0], atol=1e-12)  # fmt: skip
    # Straight to the left (+y while facing +x): 90 deg off, beyond turn_in_place (60 deg): turn
    # left at 0.5 rad/s on the spot.
    np.testing.assert_allclose(velocity_command(np.zeros(2), 0.0, np.array([0.0, 0.5]), None, cfg),
                               [0.0, 0.0, 0.5], atol=1e-12)  # fmt: skip
    # Diagonal ahead-left, 45 deg off: the direction is kept when the sideways bound binds
    # (vy 0.1 -> vx 0.1), the speed scaled by 1 - 45/60 while turning toward it.
    v = velocity_command(np.zeros(2), 0.0, np.array([0.3, 0.3]), None, cfg)
    assert v[0] == pytest.approx(0.025) and v[1] == pytest.approx(0.025) and v[2] == pytest.approx(0.5)
    # 30 deg off to the right: half speed, turning right.
    v = velocity_command(np.zeros(2), math.radians(30), np.array([0.5, 0.0]), None, cfg)
    assert np.hypot(v[0], v[1]) == pytest.approx(0.1) and v[2] == pytest.approx(-0.5)
    # Behind: turn on the spot, no backward walk while facing the direction of travel.
    np.testing.assert_allclose(velocity_command(np.zeros(2), 0.0, np.array([-0.5, 0.0]), None, cfg)[:2],
                               [0.0, 0.0], atol=1e-12)  # fmt: skip
    # Backward at most 0.1 m/s: near the last waypoint, facing the final heading.
    cfg_near = dataclasses.replace(cfg, face_radius=1.0)
    assert velocity_command(np.zeros(2), 0.0, np.array([-0.5, 0.0]), 0.0, cfg_near)[0] == pytest.approx(-0.1)
    # At the last waypoint: stop, turn to the final heading (0.2 rad off: 2 /s x 0.2), then stop
    # turning once within 8 deg.
    np.testing.assert_allclose(velocity_command(np.zeros(2), 0.0, np.array([0.01, 0.0]), 0.2, cfg),
                               [0.0, 0.0, 0.4], atol=1e-12)  # fmt: skip
    assert not velocity_command(np.zeros(2), 0.0, np.array([0.01, 0.0]), 0.05, cfg).any()
    with pytest.raises(ProgramError, match=r"WalkConfig: vx: expected \(backward < 0 < forward\) m/s"):
        WalkConfig(vx=(0.0, 0.2))


def test_the_route_keeps_clear_of_the_obstacle_and_the_box_on_every_layout() -> None:
    from policies.long_horizon.walking import navigation_route

    rng = np.random.default_rng(0)
    for _ in range(200):
        layout = LongHorizonLayout.sample(rng)
        route, final_heading = navigation_route(layout)
        start, yaw = push_start(np.array(layout.box_xy))
        assert np.allclose(route[-1], start) and final_heading == yaw
        path = np.vstack([DOCK_TORSO_POS[:2], route])
        s = np.linspace(0, 1, 50)[:, None]
        points = np.concatenate([a + s * (b - a) for a, b in zip(path[:-1], path[1:], strict=True)])
        obstacle = np.linalg.norm(points - np.array(layout.obstacle_xy), axis=1).min()
        box = np.linalg.norm(points - np.array(layout.box_xy), axis=1).min()
        # From the props' centres: corner radius (7.1 cm, 12.7 cm) + 5 cm for the robot's half width.
        assert obstacle > 0.071 + 0.05 and box > 0.127 + 0.05, (layout, obstacle, box)


def test_push_command_walks_into_the_box_along_the_goal_line_and_stops_at_the_goal() -> None:
    from policies.long_horizon.walking import PushConfig, WalkConfig, push_command

    walk, push, goal = WalkConfig(), PushConfig(), np.array(BOX_GOAL_XY)
    box = goal + np.array([0.5, 0.0])
    behind = box + np.array([0.18, 0.0])  # the push start, facing the goal (-x)
    # On the line, facing the goal: straight ahead at the push speed (the aim is 12 cm into the box).
    ahead = push_command(behind, math.pi, box, goal, walk, push)
    np.testing.assert_allclose(ahead, [0.1, 0.0, 0.0], atol=1e-9)
    # Facing 0.1 rad off: turned back toward the goal at the yaw gain (2 /s).
    assert push_command(behind, math.pi - 0.1, box, goal, walk, push)[2] == pytest.approx(0.2)
    # The box has drifted to +y of the robot's line: step sideways toward it (+y is the robot's right
    # when facing -x, so vy < 0) while still walking forward.
    v = push_command(behind, math.pi, box + np.array([0.0, 0.05]), goal, walk, push)
    assert v[0] > 0.05 and v[1] < -0.01
    # The box inside the done radius: stop.
    assert not push_command(behind, math.pi, goal + np.array([0.03, 0.0]), goal, walk, push).any()


def test_push_step_stops_inside_the_goal_or_when_passing_it_and_realigns_off_the_line() -> None:
    from policies.long_horizon.walking import PushConfig, push_step

    push, goal = PushConfig(), np.array(BOX_GOAL_XY)
    box = goal + np.array([0.5, 0.0])
    behind = box + np.array([0.18, 0.0])  # on the line from the goal through the box
    assert push_step(behind, box, goal, math.inf, push) == "push"
    # 5 cm to the side of that line (more than realign = 4 cm): walk back onto it first.
    assert push_step(behind + np.array([0.0, 0.05]), box, goal, math.inf, push) == "realign"
    assert push_step(behind + np.array([0.0, 0.03]), box, goal, math.inf, push) == "push"
    # Within done_radius (8 cm) of the goal: stop.
    near = goal + np.array([0.07, 0.0])
    assert push_step(near + np.array([0.18, 0.0]), near, goal, math.inf, push) == "stop"
    # Within stop_inside (9 cm), 6 mm past its closest approach (8.0 cm; overshoot 5 mm): passing it.
    passing = goal + np.array([0.0, 0.086])
    assert push_step(passing + np.array([0.0, 0.18]), passing, goal, 0.080, push) == "stop"
    assert push_step(passing + np.array([0.0, 0.18]), passing, goal, 0.084, push) == "push"
