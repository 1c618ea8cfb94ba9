"""The terms of the flow field, each vectorised over query points ``(N, 2)`` in ``map``.

Attraction to and along the path (F_att), Khatib-style repulsion from the
map and from lidar returns, the dipole force of moving objects, and this
project's additions: a speed-independent core around each object (swept
along its short-term path), a sideways push that breaks head-on symmetry,
and a map repulsion that never pushes back along the path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from flowfield.config import FlowFieldConfig
from flowfield.global_path import PathQuery
from flowfield.static_map import FloatArray

_BRUTE_FORCE_PAIRS = 200_000
"""Above this many point pairs the nearest lidar return is found with a k-d tree."""


@dataclass(frozen=True)
class FieldTerms:
    """Every term of the field at ``N`` points, ``(N, 2)`` each, their sum, and the clearance ``(N,)``."""

    attraction: FloatArray
    map_repulsion: FloatArray
    lidar_repulsion: FloatArray
    dipole: FloatArray
    core: FloatArray
    tangential: FloatArray
    clearance: FloatArray
    """Smallest gap between the robot's edge and the map, a lidar return or an object's edge (m)."""

    @property
    def total(self) -> FloatArray:
        return (self.attraction + self.map_repulsion + self.lidar_repulsion
                + self.dipole + self.core + self.tangential)


def attraction(points: FloatArray, query: PathQuery, goal: FloatArray) -> FloatArray:
    """F_att = (1 - exp(-k1 d)) v_perp + k2 exp(-k1 d) n with k1 = 0.01 + tanh(1/d_goal), k2 = tanh(d_goal).

    Beyond the path's end the nearest path point is the goal itself, and
    ``v_perp`` points straight back to it.
    """
    d_goal = np.hypot(goal[0] - points[:, 0], goal[1] - points[:, 1])
    k1 = 0.01 + np.tanh(1.0 / np.maximum(d_goal, 1e-9))
    k2 = np.tanh(d_goal)
    to_path = query.nearest - points
    n = query.tangent
    along = np.where(query.at_end, 0.0, to_path[:, 0] * n[:, 0] + to_path[:, 1] * n[:, 1])
    perp_hat = _unit(to_path - along[:, None] * n)
    decay = np.exp(-k1 * query.distance)
    return (1.0 - decay)[:, None] * perp_hat + (k2 * decay)[:, None] * n


def khatib_repulsion(clearance: FloatArray, away: FloatArray, config: FlowFieldConfig) -> FloatArray:
    """Force ``-dU/d rho`` of ``U = G (1/rho - 1/rho_max)^2``, ``rho = clearance/s + 1``, along unit ``away``.

    ``s`` is chosen so the force vanishes at ``static_influence``; it is
    scaled so that ``static_gain`` is the force at contact.
    """
    rho_max = config.static_rho_max
    scale = config.static_influence / (rho_max - 1.0)
    rho = np.minimum(np.maximum(clearance, 0.0) / scale + 1.0, rho_max)
    magnitude = config.static_gain * (1.0 / rho - 1.0 / rho_max) / (1.0 - 1.0 / rho_max) / (rho * rho)
    return magnitude[:, None] * away


def nearest_points(points: FloatArray, cloud: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Nearest cloud point ``(N, 2)`` to each query point and its distance ``(N,)`` (inf for an empty cloud)."""
    if len(cloud) == 0:
        return np.full_like(points, np.nan), np.full(len(points), np.inf)
    if len(points) * len(cloud) <= _BRUTE_FORCE_PAIRS:
        dx = cloud[None, :, 0] - points[:, None, 0]
        dy = cloud[None, :, 1] - points[:, None, 1]
        dist2 = dx * dx + dy * dy
        k = np.argmin(dist2, axis=1)
        return cloud[k], np.sqrt(dist2[np.arange(len(points)), k])
    distance, k = cKDTree(cloud).query(points)
    return cloud[k], distance


def repulsion_from(points: FloatArray, sources: FloatArray, distance: FloatArray,
                   robot_radius: float, config: FlowFieldConfig) -> tuple[FloatArray, FloatArray]:
    """Khatib repulsion away from the nearest obstacle points ``sources`` at ``distance``; and the clearance."""
    clearance = distance - robot_radius
    return khatib_repulsion(clearance, _unit(points - sources), config), clearance


def keep_progress(force: FloatArray, query: PathQuery, config: FlowFieldConfig) -> FloatArray:
    """Remove the part of a map repulsion that pushes back along the path, fading out away from it.

    The path already keeps the robot's radius from the map, so near it the
    map need only push sideways; the backward push is what makes the local
    minimum in front of an obstacle near the goal.
    """
    n = query.tangent
    back = np.minimum(force[:, 0] * n[:, 0] + force[:, 1] * n[:, 1], 0.0)
    trust = np.minimum(np.maximum(1.0 - query.distance / config.path_trust_distance, 0.0), 1.0)
    return force - (trust * back)[:, None] * query.tangent


@dataclass(frozen=True)
class PairGeometry:
    """Offsets from each point to each object, shared by the object terms: ``(K, N)`` each.

    Objects run along the first axis so that sums over objects add whole
    rows, several times faster than reducing a short last axis.
    """

    rx: FloatArray
    ry: FloatArray
    dist2: FloatArray
    inv_dist: FloatArray

    @classmethod
    def of(cls, points: FloatArray, positions: FloatArray) -> PairGeometry:
        rx = positions[:, 0, None] - points[:, 0]
        ry = positions[:, 1, None] - points[:, 1]
        dist2 = np.maximum(rx * rx + ry * ry, 1e-18)
        return cls(rx, ry, dist2, 1.0 / np.sqrt(dist2))


def dipole_raw(points: FloatArray, robot_moments: FloatArray, positions: FloatArray, moments: FloatArray,
               config: FlowFieldConfig, pairs: PairGeometry | None = None,
               weights: FloatArray | None = None) -> FloatArray:
    """Sum over objects of the repulsive dipole-dipole force on a robot at each point, before shaping.

    ``F = rho/|r|^(4 gamma) [(Mj.r)Mk + (Mk.r)Mj + (Mj.Mk) r - 5 (Mj.r)(Mk.r) r]`` with ``r`` the unit
    vector from robot to object. Published form: flipped when it points towards the object; smooth
    form: its towards-the-object part reflected (continuous) and the distance softened. ``weights``
    ``(K, N)`` scale each pair (:func:`meeting_weights`).
    """
    g = pairs or PairGeometry.of(points, positions)
    ux, uy = g.rx * g.inv_dist, g.ry * g.inv_dist
    kx, ky = robot_moments[:, 0], robot_moments[:, 1]
    jx, jy = moments[:, 0, None], moments[:, 1, None]
    jr = jx * ux + jy * uy
    kr = kx * ux + ky * uy
    jk = moments @ robot_moments.T
    dist2 = g.dist2 + config.dipole_softening**2 if config.smooth_dipole else g.dist2
    # gamma = 1 is the physical case, and two products cost far less than a float power
    if config.dipole_gamma == 1.0:
        coef = config.dipole_rho / (dist2 * dist2)
    else:
        coef = config.dipole_rho * dist2 ** (-2.0 * config.dipole_gamma)
    if weights is not None:
        coef = coef * weights
    jrkr = jr * kr
    # F.r = coef (jk - 3 jr kr): the radial part, known without forming F
    towards = coef * (jk - 3.0 * jrkr)
    radial = coef * (jk - 5.0 * jrkr)
    if config.smooth_dipole:
        radial -= 2.0 * np.maximum(towards, 0.0)
    else:
        coef = np.where(towards > 0.0, -coef, coef)
        radial = np.where(towards > 0.0, -radial, radial)
    a_sum = (coef * jr).sum(axis=0)
    along_mj = moments.T @ (coef * kr)      # sum over objects of (coef kr) Mj, (2, N)
    fx = kx * a_sum + along_mj[0] + (radial * ux).sum(axis=0)
    fy = ky * a_sum + along_mj[1] + (radial * uy).sum(axis=0)
    return _rows(fx, fy)


def shape_dipole(raw: FloatArray, config: FlowFieldConfig) -> FloatArray:
    """Published: ignore below ``dipole_threshold``, else normalise to ``dipole_gain``; smooth: tanh saturation."""
    magnitude = np.hypot(raw[:, 0], raw[:, 1])
    direction = raw / np.maximum(magnitude, 1e-12)[:, None]
    if config.smooth_dipole:
        size = config.dipole_gain * np.tanh(magnitude / config.dipole_saturation)
    else:
        size = np.where(magnitude >= config.dipole_threshold, config.dipole_gain, 0.0)
    return size[:, None] * direction


def meeting_weights(pairs: PairGeometry, robot_velocities: FloatArray, velocities: FloatArray, robot_radius: float,
                    config: FlowFieldConfig, radii: FloatArray | None = None) -> FloatArray:
    """How much each object ``(K, N)`` matters to a robot at each point moving at ``robot_velocities`` ``(N, 2)``.

    Both move at constant velocity for ``ttc_horizon`` s. With ``t`` the time of
    their closest approach within it and ``gap`` the edge-to-edge gap then, the
    weight is ``(1 - gap / ttc_margin) (1 - t / ttc_horizon)``, clipped to [0, 1]:
    1 for an object in contact, 0 for one the robot would pass wider than
    ``ttc_margin`` or only later, and for one moving away unless it is that close now.
    """
    horizon = config.ttc_horizon
    ux = velocities[:, 0, None] - robot_velocities[:, 0]
    uy = velocities[:, 1, None] - robot_velocities[:, 1]
    closing = -(pairs.rx * ux + pairs.ry * uy)
    t = np.minimum(np.maximum(closing / np.maximum(ux * ux + uy * uy, 1e-12), 0.0), horizon)
    ax, ay = pairs.rx + t * ux, pairs.ry + t * uy
    gap = np.sqrt(ax * ax + ay * ay) - object_radii(radii, config)[:, None] - robot_radius
    meets = 1.0 - np.minimum(np.maximum(gap / config.ttc_margin, 0.0), 1.0)
    return meets * (1.0 - t / horizon)


def object_core(points: FloatArray, positions: FloatArray, velocities: FloatArray, robot_radius: float,
                config: FlowFieldConfig, pairs: PairGeometry | None = None,
                radii: FloatArray | None = None, weights: FloatArray | None = None,
                robot_velocities: FloatArray | None = None) -> FloatArray:
    """Speed-independent push ``core_gain (1 - c/core_influence)^2`` away from each object, summed ``(N, 2)``.

    ``c`` is the gap between the robot's edge and the edge of the object swept
    along its path for ``core_horizon`` seconds, so a robot is pushed out of a
    mover's way as well as away from a stopped object. ``radii`` ``(K,)``
    default to ``config.object_radius``; ``weights`` ``(K, N)`` scale each pair (:func:`meeting_weights`).
    With ``robot_velocities`` ``(N, 2)`` the sweep follows the object's velocity relative to the robot's: the
    way it comes at a robot moving so, and the core pushes the robot off the course that would meet it rather
    than off the object's own track (which a robot moving alongside a crosser would follow for a long way).
    """
    g = pairs or PairGeometry.of(points, positions)
    sx, sy = velocities[:, 0, None] * config.core_horizon, velocities[:, 1, None] * config.core_horizon
    if robot_velocities is not None:
        sx = sx - robot_velocities[:, 0] * config.core_horizon
        sy = sy - robot_velocities[:, 1] * config.core_horizon
    inv_sweep2 = 1.0 / np.maximum(sx * sx + sy * sy, 1e-12)
    # robot minus the nearest point of the swept segment; g.rx, g.ry point the other way
    t = np.minimum(np.maximum(-(g.rx * sx + g.ry * sy) * inv_sweep2, 0.0), 1.0)
    ax, ay = -g.rx - t * sx, -g.ry - t * sy
    dist = np.maximum(np.sqrt(ax * ax + ay * ay), 1e-9)
    reach = object_radii(radii, config)[:, None] + robot_radius
    closeness = 1.0 - np.minimum(np.maximum((dist - reach) / config.core_influence, 0.0), 1.0)
    scale = config.core_gain * closeness * closeness / dist
    if weights is not None:
        scale = scale * weights
    return _rows((scale * ax).sum(axis=0), (scale * ay).sum(axis=0))


def object_clearance(pairs: PairGeometry, robot_radius: float, config: FlowFieldConfig,
                     radii: FloatArray | None = None, weights: FloatArray | None = None) -> FloatArray:
    """Smallest gap between the robot's edge and an object's edge at its present position ``(N,)``;
    with ``weights`` ``(K, N)``, among the objects of positive weight only (inf when none)."""
    gaps = np.sqrt(pairs.dist2) - object_radii(radii, config)[:, None] - robot_radius
    if weights is not None:
        gaps = np.where(weights > 0.0, gaps, np.inf)
    return gaps.min(axis=0)


def object_radii(radii: FloatArray | None, config: FlowFieldConfig) -> FloatArray:
    """Per-object radii ``(K,)``: as given, else ``config.object_radius`` for all (a 1-element array broadcasts)."""
    return np.array([config.object_radius]) if radii is None else radii


def tangential(points: FloatArray, att: FloatArray, dynamic: FloatArray, robot_velocities: FloatArray,
               positions: FloatArray, velocities: FloatArray, config: FlowFieldConfig,
               pairs: PairGeometry | None = None) -> FloatArray:
    """Sideways push proportional to the part of the dynamic repulsion that opposes the attraction.

    Head-on, repulsion and attraction are collinear and nothing else picks a
    side; this picks ``pass_side``. An object crossing sideways (relative speed
    above ``pass_behind_speed``) is passed behind instead: the side it comes
    from. Objects are weighted by inverse squared distance.
    """
    if config.pass_side == "none":
        return np.zeros_like(att)
    forward = _unit(att)
    left_x, left_y = -forward[:, 1], forward[:, 0]
    opposing = np.maximum(-(dynamic[:, 0] * forward[:, 0] + dynamic[:, 1] * forward[:, 1]), 0.0)
    side = np.full(len(att), 1.0 if config.pass_side == "left" else -1.0)
    if len(positions):
        weight = 1.0 / (pairs or PairGeometry.of(points, positions)).dist2
        # the weighted mean object velocity relative to the robot, along the robot's left
        mean_v = (velocities.T @ weight) / weight.sum(axis=0) - robot_velocities.T
        lateral = mean_v[0] * left_x + mean_v[1] * left_y
        side = np.minimum(np.maximum(side - lateral / config.pass_behind_speed, -1.0), 1.0)
    push = config.tangential_gain * opposing * side
    return _rows(push * left_x, push * left_y)


def _rows(x: FloatArray, y: FloatArray) -> FloatArray:
    """Columns ``x`` and ``y`` ``(N,)`` as rows ``(N, 2)`` (cheaper than ``np.column_stack`` for tiny N)."""
    out = np.empty((len(x), 2))
    out[:, 0] = x
    out[:, 1] = y
    return out


def _unit(v: FloatArray) -> FloatArray:
    """Rows scaled to unit length; zero rows stay zero."""
    return v / np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-12)[:, None]
