"""The time-to-collision governor: rollouts, first contacts and the choice of command, on hand-made geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowfield import (
    ControllerConfig, FlowFieldConfig, FlowFieldPlanner, HolonomicController, StaticMap, UnicycleController,
)
from flowfield.governor import (
    STEP_ASIDE_TIME, Obstacles, choose, first_contact, holonomic_candidates, holonomic_paths, sample_times,
    unicycle_candidates, unicycle_paths,
)


def _open_map() -> StaticMap:
    walls = np.array([[[0, 0], [20, 0]], [[20, 0], [20, 20]], [[20, 20], [0, 20]], [[0, 20], [0, 0]]], float)
    return StaticMap.from_geometry(walls, bounds=(-0.2, -0.2, 20.2, 20.2), resolution=0.05)


def _obstacles(positions, velocities, radii, static_map=None) -> Obstacles:
    return Obstacles(np.array(positions, float).reshape(-1, 2), np.array(velocities, float).reshape(-1, 2),
                     np.array(radii, float), static_map or _open_map(), 0.25)


def test_sample_times_end_at_the_horizon():
    np.testing.assert_allclose(sample_times(1.0, 0.25), [0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(sample_times(0.3, 0.1), [0.1, 0.2, 0.3])


def test_unicycle_paths_follow_lines_and_arcs():
    times = sample_times(math.pi, math.pi / 200)
    commands = np.array([[1.0, 0.0], [1.0, 1.0]])
    paths = unicycle_paths(0.0, 0.0, math.pi / 2, 1.0, commands, times, acceleration=1e6)
    np.testing.assert_allclose([paths.x[0, -1], paths.y[0, -1]], [0.0, math.pi], atol=1e-9)     # straight up
    # turning left at 1 rad/s and 1 m/s: a circle of radius 1 about (-1, 0); half a turn ends at (-2, 0)
    np.testing.assert_allclose(np.hypot(paths.x[1] + 1.0, paths.y[1]), 1.0, atol=1e-3)
    np.testing.assert_allclose([paths.x[1, -1], paths.y[1, -1]], [-2.0, 0.0], atol=1e-3)


def test_paths_reach_the_commanded_speed_at_the_acceleration_limit():
    times = sample_times(2.0, 0.01)
    uni = unicycle_paths(0.0, 0.0, 0.0, 0.0, np.array([[1.0, 0.0]]), times, acceleration=1.0)
    # 1 s to reach 1 m/s (0.5 m), then 1 m more
    np.testing.assert_allclose([uni.x[0, -1], uni.y[0, -1]], [1.5, 0.0], atol=0.02)
    holo = holonomic_paths(0.0, 0.0, np.array([0.0, 1.0]), np.array([[1.0, 0.0]]), times, acceleration=1.0)
    # the velocity turns from +y to +x over sqrt(2) s, on a straight line in velocity space
    assert holo.y[0, -1] > 0.3 and holo.x[0, -1] > 1.0


def test_first_contact_of_an_oncoming_object():
    times = sample_times(3.0, 0.1)
    here = np.array([10.0, 10.0])
    standing = holonomic_paths(10.0, 10.0, np.zeros(2), np.zeros((1, 2)), times, 1e6)
    # closing at 1 m/s from 3 m; contact below 0.3 + 0.25 + 0.05 = 0.6 m, i.e. after 2.4 s
    contact = first_contact(here, standing, times, _obstacles([[13.0, 10.0]], [[-1.0, 0.0]], [0.3]), 0.05)
    assert 2.4 < contact[0] <= 2.5 + 1e-9
    passing = first_contact(here, standing, times, _obstacles([[13.0, 11.0]], [[-1.0, 0.0]], [0.3]), 0.05)
    assert math.isinf(passing[0])                                          # 1 m to the side: clear


def test_an_object_already_touching_counts_only_if_it_comes_closer():
    times = sample_times(2.0, 0.1)
    commands = np.array([[-1.0, 0.0], [1.0, 0.0]])                         # away from it, towards it
    paths = holonomic_paths(10.0, 10.0, np.zeros(2), commands, times, 1e6)
    contact = first_contact(np.array([10.0, 10.0]), paths, times,
                            _obstacles([[10.5, 10.0]], [[0.0, 0.0]], [0.3]), 0.05)
    assert math.isinf(contact[0])
    assert contact[1] == pytest.approx(0.1)


def test_the_map_counts_as_a_contact_only_soon_and_then_as_the_soonest():
    static_map = _open_map()
    times = sample_times(3.0, 0.1)
    commands = np.array([[1.0, 0.0], [0.1, 0.0], [0.0, 0.0]])
    paths = holonomic_paths(19.0, 10.0, np.zeros(2), commands, times, 1e6)  # 1 m before the east wall
    contact = first_contact(np.array([19.0, 10.0]), paths, times, _obstacles([], [], [], static_map), 0.05)
    assert contact[0] == 0.0                                  # edge at the wall after 0.75 m: a last resort
    assert math.isinf(contact[1])                                            # it would take 7.5 s
    # reproducer: backing away from a person, the robot picked the path that met a corridor wall at 0.9 s over
    # standing, which met the person at 0.8 s, and hit the wall; now the path into the wall comes last
    person = _obstacles([[17.2, 10.0]], [[2.0, 0.0]], [0.3], static_map)
    contact = first_contact(np.array([19.0, 10.0]), paths, times, person, 0.05)
    assert contact[0] == 0.0 < contact[2] < math.inf
    assert choose(commands, contact, np.array([1.0, 1.0])) != 0


def test_choose_keeps_a_clear_command_else_the_nearest_clear_else_the_latest():
    candidates = np.array([[1.0, 0.0], [0.5, 0.0], [0.0, 0.0], [1.0, 1.0]])
    scale = np.array([1.0, 1.0])
    assert choose(candidates, np.array([math.inf, 1.0, 1.0, 1.0]), scale) == 0
    assert choose(candidates, np.array([1.0, 2.0, math.inf, math.inf]), scale) == 2    # both 1 away: the first
    assert choose(candidates, np.array([1.0, math.inf, math.inf, 2.0]), scale) == 1
    assert choose(candidates, np.array([1.0, 2.0, 3.0, 2.5]), scale) == 2
    # the previous choice breaks a tie between alternatives equally far from the field's command
    tie = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    assert choose(tie, np.array([1.0, math.inf, math.inf]), scale, previous=(0.0, -1.0)) == 2


def test_candidate_sets_start_with_the_field_command_slowed_down():
    uni = unicycle_candidates((0.8, 0.3), 1.0, 2.0).commands
    np.testing.assert_allclose(uni[:5], [[0.8, 0.3], [0.6, 0.3], [0.4, 0.3], [0.2, 0.3], [0.0, 0.3]])
    assert uni[:, 0].min() == 0.0 and uni[:, 0].max() == 1.0 and np.abs(uni[:, 1]).max() == 2.0
    holo = holonomic_candidates((0.0, 0.8), 1.0)
    np.testing.assert_allclose(holo.commands[:5], [[0.0, 0.8], [0.0, 0.6], [0.0, 0.4], [0.0, 0.2], [0.0, 0.0]])
    np.testing.assert_allclose(np.hypot(*holo.commands[5:].T).max(), 1.0)
    assert np.isinf(holo.holds).all()


def test_unicycle_candidates_back_off_turn_in_place_and_step_aside():
    candidates = unicycle_candidates((0.8, 0.0), 1.0, 2.0, v_reverse=0.4)
    v, w = candidates.commands.T
    assert v.min() == -0.4                                                   # backing off
    assert ((v == 0.0) & (np.abs(w) == 2.0)).sum() >= 2                      # turning in place, both ways
    aside = np.isfinite(candidates.holds)
    assert aside.sum() >= 4 and (candidates.holds[aside] == STEP_ASIDE_TIME).all()
    assert set(np.sign(w[aside])) == {-1.0, 1.0}                             # to either side
    assert unicycle_candidates((0.8, 0.0), 1.0, 2.0).commands[:, 0].min() == 0.0   # no reverse: never backs


def test_a_held_then_stopped_path_stops_after_its_hold():
    times = sample_times(3.0, 0.01)
    commands = np.array([[0.5, 1.0], [0.5, 1.0]])
    paths = unicycle_paths(0.0, 0.0, 0.0, 0.5, commands, times, acceleration=1.0, holds=np.array([1.0, math.inf]))
    # held 1 s (a 1 rad arc of radius 0.5), then braking from 0.5 m/s at 1 m/s^2: 0.125 m more, straight
    arc_end = np.array([0.5 * math.sin(1.0), 0.5 * (1.0 - math.cos(1.0))])
    stop = arc_end + 0.125 * np.array([math.cos(1.0), math.sin(1.0)])
    np.testing.assert_allclose([paths.x[0, -1], paths.y[0, -1]], stop, atol=0.01)
    np.testing.assert_allclose([paths.x[0, -1], paths.y[0, -1]], [paths.x[0, -50], paths.y[0, -50]], atol=1e-12)
    assert np.hypot(paths.x[1, -1], paths.y[1, -1]) < 1.1                  # held: still circling (radius 0.5)


def test_a_stopped_unicycle_backs_off_from_a_person_walking_into_it():
    # the field says stand (at a wall it must not cross); a person walks straight at the robot from 2 m ahead
    planner = FlowFieldPlanner(_open_map(), 0.25, FlowFieldConfig(),
                               UnicycleController(ControllerConfig(v_max=1.0, w_max=1.5, reverse_speed=0.4)))
    planner.set_goal((10.0, 10.0), (16.0, 10.0))
    person = (np.array([[12.0, 10.0]]), np.array([[-0.8, 0.0]]))
    times = sample_times(3.0, 0.1)
    standing = first_contact(np.array([10.0, 10.0]),
                             unicycle_paths(10.0, 10.0, 0.0, 0.0, np.zeros((1, 2)), times, 2.0), times,
                             _obstacles(*person, [0.3]), 0.12)
    assert standing[0] < 2.0                                                 # standing still, it is hit
    v, w = planner.command((10.0, 10.0, 0.0), (0.0, 0.0), *person)
    governed = first_contact(np.array([10.0, 10.0]),
                             unicycle_paths(10.0, 10.0, 0.0, 0.0, np.array([[v, w]]), times, 2.0), times,
                             _obstacles(*person, [0.3]), 0.12)
    assert governed[0] > standing[0]                                         # it gets out of the way, or later
    assert v < 0.0 or abs(w) > 0.0


def test_planner_replaces_a_command_that_runs_into_a_crossing_object():
    def planner(config: FlowFieldConfig) -> FlowFieldPlanner:
        p = FlowFieldPlanner(_open_map(), 0.25, config, HolonomicController(ControllerConfig(v_max=1.0)))
        p.set_goal((10.0, 5.0), (10.0, 15.0))
        return p

    def gap_over(command, positions, velocities, seconds=3.0) -> float:
        """Smallest edge gap (m) over ``seconds`` if the robot held ``command`` and the object its velocity."""
        t = np.linspace(0.0, seconds, 301)[:, None]
        robot = np.array([10.0, 5.0]) + np.array(command) * t
        return float((np.hypot(*(positions + velocities * t - robot).T) - 0.3 - 0.25).min())

    # an object 3 m to the left of the robot's way, 1.5 m ahead, crossing at 1.5 m/s: both arrive in ~2 s
    crossing = (np.array([[7.0, 6.5]]), np.array([[1.5, 0.0]]))
    free = planner(FlowFieldConfig(governor_horizon=0.0)).command((10.0, 5.0, 0.0), (0.0, 1.0), *crossing)
    governed = planner(FlowFieldConfig()).command((10.0, 5.0, 0.0), (0.0, 1.0), *crossing)
    assert gap_over(free, *crossing) < 0.0                  # the field's command meets the object
    assert gap_over(governed, *crossing) > 0.12             # the governor's stays clear by its margin
    far = (np.array([[7.0, 12.0]]), np.array([[1.5, 0.0]]))
    assert planner(FlowFieldConfig()).command((10.0, 5.0, 0.0), (0.0, 1.0), *far) == \
        planner(FlowFieldConfig(governor_horizon=0.0)).command((10.0, 5.0, 0.0), (0.0, 1.0), *far)


def test_a_unicycle_with_the_field_just_past_sideways_turns_instead_of_standing():
    # reproducer: in a doorway the field pointed 90.4 degrees from the heading, the path ahead; backing at
    # -cos(error) of the speed was ~0 m/s with no turn, and the robot stood there until the time ran out
    controller = UnicycleController(ControllerConfig(v_max=1.0, w_max=2.0, reverse_speed=0.4))
    yaw = 0.826
    field = (-0.836, 0.77)                                                   # 137.4 degrees
    v, w = controller.command(field, (0.005, 0.748), yaw, clearance=0.3, goal_distance=1.0)
    assert abs(w) > 1.0 and v == 0.0                                         # turns towards the field
    v, w = controller.command((-1.0, 0.0), (1.0, 0.0), 0.0, clearance=0.3, goal_distance=1.0)
    assert v < -0.3 and w == 0.0                                             # straight behind: backs away
