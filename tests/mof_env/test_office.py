"""The reacting-people office: its floor plan (a ROS map), its layouts, its people's routes, and its limits."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest

from mof_env.maps import load_map
from mof_env.obstacles import TORSO_RADIUS
from mof_env.office import (
    CORRIDOR, DOORS, DOOR_WIDTH, FLOOR_PLAN, MAX_PEOPLE, ROOMS, OfficePeople, OfficePeopleParams,
    largest_robot_radius, office_floor_plan, room_interior,
)
from mof_env.social import SocialCrowdSpec

ROBOT_RADIUS = 0.25


def _layout(seed: int = 0, robot_radius: float = ROBOT_RADIUS, **params):
    return OfficePeople().layout(OfficePeopleParams(**params), np.random.default_rng(seed), robot_radius, 61.0)


def _room_of(point) -> str | None:
    for name, (x0, y0, x1, y1) in ROOMS.items():
        if x0 <= point[0] <= x1 and y0 <= point[1] <= y1:
            return name
    return None


def test_the_floor_plan_is_a_ros_map_whose_doors_are_open_and_walls_closed():
    with resources.as_file(resources.files("mof_env") / "floor_plans" / FLOOR_PLAN) as path:
        assert path.with_suffix(".pgm").is_file()
        assert load_map(path).name == "office"                    # the map_server YAML, read as any map file
    plan = office_floor_plan()
    assert len(plan.polygons) > 20                                # walls and furniture from the occupancy image
    for room, xs in DOORS.items():
        side = 1.0 if room.startswith("north") else -1.0
        for x in xs:
            in_door = np.array([[x, side * 1.125]])
            assert plan.clearance(in_door)[0] == pytest.approx(DOOR_WIDTH / 2, abs=0.03), (room, x)
            beside = np.array([[x + side * (DOOR_WIDTH / 2 + 0.3), side * 1.125]])
            assert plan.clearance(beside)[0] == 0.0, (room, x)    # the corridor wall next to the door
    x0, y0, x1, y1 = CORRIDOR
    middle = np.column_stack([np.linspace(x0 + 1.0, x1 - 1.6, 200), np.zeros(200)])
    assert plan.clearance(middle).min() > 0.9                     # the corridor is clear along its middle


def test_a_layout_goes_from_one_room_to_another_among_walkers_and_groups():
    layout = _layout(3, n_walkers=6, n_groups=2, group_size=(2, 3))
    start, goal = layout.robot_pose[:2], layout.goal
    assert _room_of(start) != _room_of(goal) and None not in (_room_of(start), _room_of(goal))
    crowd = layout.crowd
    assert isinstance(crowd, SocialCrowdSpec)
    walkers = [r for r in crowd.routes if len(r) > 1]
    standing = [r[0] for r in crowd.routes if len(r) == 1]
    assert len(walkers) == 6 and 4 <= len(standing) <= 6
    plan = office_floor_plan()
    for route in walkers:
        points = np.array(route)
        # along the route, every 5 cm: never through a wall or furniture (it goes through the doors)
        line = np.concatenate([np.linspace(a, b, max(2, int(math.dist(a, b) / 0.05)))
                               for a, b in zip(points, points[1:])])
        assert plan.clearance(line).min() >= TORSO_RADIUS, route
        assert _room_of(route[0]) is not None and _room_of(route[-1]) is not None
    for spot in standing:
        assert plan.clearance(np.array([spot]))[0] >= TORSO_RADIUS
        for room, xs in DOORS.items():
            assert all(math.dist(spot, (x, math.copysign(1.125, spot[1]))) > DOOR_WIDTH / 2 for x in xs)
    assert all(crowd.attentive) and not crowd.blind_to_robot


def test_the_share_of_inattentive_people_and_the_blind_stress_variant():
    half = _layout(1, n_walkers=6, n_groups=0, inattentive_share=0.5).crowd
    assert sum(half.attentive) == 3
    blind = _layout(1, n_walkers=6, n_groups=1, inattentive_share=1.0).crowd
    assert not any(blind.attentive) and blind.blind_to_robot
    settings = _layout(1, reaction_time=1.5, attention_distance=2.5).crowd
    assert (settings.reaction_time, settings.attention_distance) == (1.5, 2.5)


def test_the_same_seed_gives_the_same_layout():
    assert _layout(11) == _layout(11)
    assert _layout(11) != _layout(12)


def test_people_walk_their_routes_through_the_doors_without_sticking():
    layout = _layout(5, n_walkers=6, n_groups=2, pause=0.0)
    crowd = layout.crowd.simulation(0.05, layout.static_map, ROBOT_RADIUS)
    walked = np.zeros(len(layout.crowd))
    for _ in range(600):                                          # 30 s, the robot out of everyone's way
        before = crowd.positions.copy()
        crowd.step((11.0, 6.5), (0.0, 0.0))
        walked += np.hypot(*(crowd.positions - before).T)
        assert layout.static_map.clearance(crowd.positions).min() > TORSO_RADIUS - 0.05
    moving = np.array([len(r) > 1 for r in layout.crowd.routes])
    assert walked[moving].min() > 15.0                            # over half their speed on average
    assert walked[~moving].max() < 0.5                            # the groups stay where they stand


@pytest.mark.parametrize("radius", [0.6, 1.0])
def test_a_robot_wider_than_the_doors_is_refused_naming_the_limit(radius):
    with pytest.raises(ValueError, match=rf"robot.radius must be at most {largest_robot_radius():g} m"):
        _layout(0, robot_radius=radius)
    assert _layout(0, robot_radius=largest_robot_radius()).crowd is not None


def test_more_people_than_the_office_holds_are_refused_naming_the_limit():
    with pytest.raises(ValueError, match=rf"more than the office holds: at most {MAX_PEOPLE}"):
        OfficePeopleParams(n_walkers=MAX_PEOPLE - 5, n_groups=2, group_size=(3, 3))
    OfficePeopleParams(n_walkers=MAX_PEOPLE - 6, n_groups=2, group_size=(3, 3))   # exactly full


@pytest.mark.parametrize("params, message", [
    ({"inattentive_share": 1.5}, "scenario_params.inattentive_share"),
    ({"reaction_time": -0.1}, "scenario_params.reaction_time"),
    ({"attention_distance": 0.0}, "scenario_params.attention_distance"),
    ({"group_size": (3, 2)}, r"scenario_params.group_size\[1\]"),
    ({"group_size": 3}, "scenario_params.group_size must be"),
    ({"speed": (0.0, 1.0)}, r"scenario_params.speed\[0\]"),
    ({"n_walkers": -1}, "scenario_params.n_walkers"),
])
def test_bad_settings_name_the_field(params, message):
    with pytest.raises((ValueError, TypeError), match=message):
        OfficePeopleParams(**params)


def test_an_empty_office_has_no_crowd():
    layout = _layout(2, n_walkers=0, n_groups=0)
    assert layout.crowd is None and _room_of(layout.robot_pose) != _room_of(layout.goal)
    x0, y0, x1, y1 = room_interior(_room_of(layout.goal))
    assert x0 <= layout.goal[0] <= x1 and y0 <= layout.goal[1] <= y1
