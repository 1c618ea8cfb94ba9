"""People who notice the robot: the reaction clock, attention, line of sight, making way, routes and standing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mof_env.maps import StaticMap
from mof_env.social import GIVE_WAY_DISTANCE, ROBOT_BERTH, SocialCrowd, SocialCrowdSpec

ROOM = StaticMap.rectangle(-6.0, -6.0, 6.0, 6.0)
DT = 0.05


def _walkers(routes, attentive, **settings) -> SocialCrowdSpec:
    routes = tuple(tuple((float(x), float(y)) for x, y in route) for route in routes)
    return SocialCrowdSpec(
        starts=tuple(r[0] for r in routes), goals=tuple(r[-1] for r in routes), routes=routes,
        speeds=(1.2,) * len(routes), pauses=(0.0,) * len(routes), attentive=tuple(attentive),
        facing=(0.0,) * len(routes),
        **({"time_horizon": 2.0, "time_horizon_obst": 0.5} | settings),   # the office's
    )


def _closest_approach(crowd: SocialCrowd, robot=(0.0, 0.0), steps: int = 120) -> float:
    """Smallest centre distance from person 0 to a robot standing at ``robot`` over ``steps`` steps."""
    closest = math.inf
    for _ in range(steps):
        crowd.step(robot, (0.0, 0.0))
        closest = min(closest, math.dist(crowd.positions[0], robot))
    return closest


def test_an_attentive_person_walks_around_a_standing_robot_and_an_inattentive_one_into_it():
    route = [(-3.0, 0.0), (3.0, 0.0)]
    attentive = _walkers([route], [True]).simulation(DT, ROOM, 0.25)
    blind = _walkers([route], [False]).simulation(DT, ROOM, 0.25)
    # torso 0.25 + robot 0.25 and the berth people give a robot, less ORCA's few centimetres of slack
    assert _closest_approach(attentive) > 0.5 + ROBOT_BERTH - 0.05
    assert _closest_approach(blind) < 0.1
    assert blind.positions[0, 0] > 1.0                                      # it walked on, straight through


def test_a_person_reacts_only_after_the_reaction_time():
    spec = _walkers([[(-3.0, 0.0), (3.0, 0.0)]], [True], reaction_time=0.5, attention_distance=10.0)
    crowd = spec.simulation(DT, ROOM, 0.25)
    crowd.step((0.0, 0.0), (0.0, 0.0))
    assert crowd.noticed_at[0] == 0.0 and not crowd.aware[0]               # seen at once, not yet reacting
    for _ in range(9):
        crowd.step((0.0, 0.0), (0.0, 0.0))
    assert not crowd.aware[0]                                               # 0.45 s later
    crowd.step((0.0, 0.0), (0.0, 0.0))
    assert crowd.aware[0]                                                   # 0.5 s


def test_attention_needs_the_robot_near_in_view_and_not_behind_a_wall():
    wall = StaticMap(np.array([[[-1.0, -2.0], [-1.0, 2.0]]]), (), name="wall")
    near = dict(attention_distance=2.0)
    for robot, walls, seen in [((1.5, 0.0), ROOM, True),          # ahead, within 2 m
                               ((3.0, 0.0), ROOM, False),         # ahead, too far
                               ((-1.5, 0.0), ROOM, False),        # behind: outside a 200 degree view
                               ((1.5, 0.0), wall, True),
                               ((-2.0, 0.5), wall, False)]:       # hidden by the wall (and behind)
        spec = _walkers([[(0.0, 0.0)]], [True], **near)
        crowd = spec.simulation(DT, walls, 0.25)
        crowd.step(robot, (0.0, 0.0))
        assert np.isfinite(crowd.noticed_at[0]) == seen, robot
    hidden = StaticMap(np.array([[[1.0, -2.0], [1.0, 2.0]]]), (), name="wall")
    crowd = _walkers([[(0.0, 0.0)]], [True], **near).simulation(DT, hidden, 0.25)
    crowd.step((1.5, 0.0), (0.0, 0.0))
    assert np.isinf(crowd.noticed_at[0])                                    # in view, in range, behind a wall


def test_a_person_forgets_the_robot_once_it_is_well_away():
    crowd = _walkers([[(0.0, 0.0)]], [True], attention_distance=2.0).simulation(DT, ROOM, 0.25)
    crowd.step((1.0, 0.0), (0.0, 0.0))
    assert np.isfinite(crowd.noticed_at[0])
    crowd.step((3.5, 0.0), (0.0, 0.0))
    assert np.isinf(crowd.noticed_at[0])


def test_a_standing_person_steps_aside_for_the_robot_and_returns_to_their_spot():
    crowd = _walkers([[(0.0, 0.0)]], [True], reaction_time=0.0).simulation(DT, ROOM, 0.25)
    robot = np.array([2.0, 0.05])
    closest = math.inf
    for _ in range(100):                                   # the robot drives through the spot at 0.5 m/s
        crowd.step(tuple(robot), (-0.5, 0.0))
        robot = robot + np.array([-0.5, 0.0]) * DT
        closest = min(closest, math.dist(crowd.positions[0], robot))
    assert closest > 0.5                                                    # made way: no contact
    for _ in range(200):
        crowd.step((-5.0, 5.0), (0.0, 0.0))
    assert math.dist(crowd.positions[0], (0.0, 0.0)) < 0.05                 # back at their spot


def test_walkers_follow_their_route_back_and_forth():
    crowd = _walkers([[(-4.0, -4.0), (-4.0, 4.0), (4.0, 4.0)]], [False]).simulation(DT, ROOM, 0.25)
    visited, speeds = [], []
    for _ in range(300):                                   # 16 m of route each way at 1.2 m/s: 13.3 s
        crowd.step((5.0, -5.0), (0.0, 0.0))
        visited.append(crowd.positions[0].copy())
        speeds.append(float(np.hypot(*crowd.velocities[0])))
    visited = np.array(visited)
    for corner in [(-4.0, 4.0), (4.0, 4.0)]:
        assert np.hypot(*(visited - corner).T).min() < 0.45
    turned = int(np.argmin(np.hypot(*(visited - (4.0, 4.0)).T)))
    assert visited[-1, 0] < 4.0 - 1.0 and visited[-1, 1] > 3.5              # on its way back along the top
    assert np.median(speeds[:turned]) == pytest.approx(1.2, abs=0.02)       # full speed past the corner


def test_the_same_spec_steps_the_same_bit_for_bit():
    spec = _walkers([[(-3.0, 0.2), (3.0, 0.2)], [(3.0, 0.0), (-3.0, 0.0)], [(0.0, 2.0)]], [True, False, True])
    runs = []
    for _ in range(2):
        crowd = spec.simulation(DT, ROOM, 0.25)
        for k in range(80):
            crowd.step((0.0, -0.5 + 0.01 * k), (0.0, 0.2))
        runs.append(crowd.positions.copy())
    assert np.array_equal(runs[0], runs[1])


def test_blind_to_robot_follows_attention_and_bad_specs_name_the_field():
    assert _walkers([[(0.0, 0.0)], [(1.0, 1.0)]], [False, False]).blind_to_robot
    mixed = _walkers([[(0.0, 0.0)], [(1.0, 1.0)]], [False, True])
    assert not mixed.blind_to_robot and [mixed.reacts(0), mixed.reacts(1)] == [False, True]
    with pytest.raises(ValueError, match="crowd.attentive must have one entry per person"):
        SocialCrowdSpec(starts=((0.0, 0.0),), goals=((0.0, 0.0),), routes=(((0.0, 0.0),),), speeds=(1.0,),
                        pauses=(0.0,), attentive=(), facing=(0.0,))
    with pytest.raises(ValueError, match=r"crowd.routes\[0\] must start at starts\[0\]"):
        SocialCrowdSpec(starts=((0.0, 0.0),), goals=((0.0, 0.0),), routes=(((1.0, 0.0),),), speeds=(1.0,),
                        pauses=(0.0,), attentive=(True,), facing=(0.0,))
    with pytest.raises(ValueError, match="crowd.reaction_time"):
        _walkers([[(0.0, 0.0)]], [True], reaction_time=-1.0)
    with pytest.raises(ValueError, match=r"crowd.speeds\[0\]"):
        SocialCrowdSpec(starts=((0.0, 0.0),), goals=((0.0, 0.0),), routes=(((0.0, 0.0),),), speeds=(0.0,),
                        pauses=(0.0,), attentive=(True,), facing=(0.0,))


def test_a_walker_stays_at_the_end_of_their_route_for_their_pause():
    route = ((-2.0, 0.0), (2.0, 0.0))
    spec = SocialCrowdSpec(starts=(route[0],), goals=(route[-1],), routes=(route,), speeds=(1.0,), pauses=(3.0,),
                           attentive=(False,), facing=(0.0,), time_horizon=2.0, time_horizon_obst=0.5)
    crowd = spec.simulation(DT, ROOM, 0.25)
    xs = []
    for _ in range(200):                                   # 4 m at 1 m/s, a 3 s pause, then back
        crowd.step((5.0, 5.0), (0.0, 0.0))
        xs.append(float(crowd.positions[0, 0]))
    xs = np.array(xs)
    arrived = int(np.argmax(xs > 1.6))                     # within reach of the end
    assert np.ptp(xs[arrived + 20:arrived + 60]) < 0.45   # stays at the end (slowing onto it), 1 s to 3 s later
    assert xs[-1] < 1.0                                    # and walks back after the pause


def test_a_person_held_up_by_the_robot_in_a_corridor_backs_away_to_let_it_pass():
    # reproducer: people waited face to face with a robot in a doorway, 0.8 m away, and the robot, pushed against
    # the door frame by their repulsion, waited for them until the episode timed out
    corridor = StaticMap(np.array([[[-5.0, 0.6], [5.0, 0.6]], [[-5.0, -0.6], [5.0, -0.6]]]), (), name="corridor")
    spec = _walkers([[(0.2, 0.0), (4.0, 0.0)]], [True], reaction_time=0.0)
    crowd = spec.simulation(DT, corridor, 0.25)
    robot = (1.0, 0.0)                      # 0.8 m ahead; too wide a berth to pass in a 1.2 m corridor
    track = []
    for _ in range(100):
        crowd.step(robot, (0.0, 0.0))
        track.append(math.dist(crowd.positions[0], robot))
    assert min(track) > 0.75                                               # never touches the robot
    assert min(track[-40:]) > GIVE_WAY_DISTANCE - 0.4                      # backed away, and stays back
