"""Replays of the package's results: a closed-loop run, a Table I collision, an optimum.

Each function turns a result into a :class:`~safe_brachistochrone.viewer.replay.Replay`,
resampled to evenly spaced frames (the nearest logged sample at each frame).
The depth points are rendered again from the run's camera at each depth frame,
noise-free (the sensor's noise and faults are random and not logged): the
pixels where the person (or obstacle) is nearer than the arm, as the
self-filter keeps them, back-projected to the world.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from cforce.geometry.render import render_depth
from cforce.scene.scene_file import load_scene
from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.table_i import (
    ColumnRun,
    Table1Setup,
    sensor_body,
    sensor_c_obstacle,
)
from safe_brachistochrone.hardware.arm import Arm, load_arm
from safe_brachistochrone.viewer.replay import DEFAULT_FPS, Replay

#: Depth frames and C-obstacle snapshots kept per second of a replay.
SNAPSHOT_RATE = 10.0
#: Most depth points drawn per depth frame (evenly thinned beyond).
MAX_POINTS = 800
#: Occupied cells within this C-space distance of the configuration are drawn, rad.
NEAR_CELLS = 0.9


def resample(t: np.ndarray, fps: float) -> np.ndarray:
    """Indices into the sorted times ``t`` (s) of the samples nearest to frames at ``fps``."""
    t = np.asarray(t, dtype=float)
    frames = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1) / fps
    idx = np.clip(np.searchsorted(t, frames), 1, max(t.size - 1, 1))
    nearer_left = np.abs(frames - t[idx - 1]) <= np.abs(t[np.minimum(idx, t.size - 1)] - frames)
    return np.where(nearer_left, idx - 1, idx).clip(0, t.size - 1)


def _snapshot_frames(n_frames: int, fps: float) -> np.ndarray:
    """Frames at which depth and C-obstacle snapshots are taken (:data:`SNAPSHOT_RATE`)."""
    return np.arange(0, n_frames, max(1, int(round(fps / SNAPSHOT_RATE))))


class _ArmShapes:
    """The arm's collision shapes with their world placements at a configuration."""

    def __init__(self, arm: Arm) -> None:
        self.arm, self.data = arm, arm.model.createData()
        self.gdata = pin.GeometryData(arm.collision_model)

    def __call__(self, q: np.ndarray) -> list:
        pin.forwardKinematics(self.arm.model, self.data, q)
        pin.updateGeometryPlacements(self.arm.model, self.data, self.arm.collision_model,
                                     self.gdata)  # fmt: skip
        return [
            (o.geometry, pin.SE3(self.gdata.oMg[i]))
            for i, o in enumerate(self.arm.collision_model.geometryObjects)
        ]


def observed_points(cam, others: list, arm_shapes: list, max_points: int = MAX_POINTS):
    """World points (m) that ``cam`` sees of ``others`` in front of the arm, thinned."""
    seen = render_depth(cam, others + arm_shapes)
    arm_only = render_depth(cam, arm_shapes)
    keep = np.isfinite(seen) & (seen > 0) & (seen < arm_only)
    points_cam = cam.rays()[keep] * seen[keep][:, None]
    points = points_cam @ cam.pose.rotation.T + cam.pose.translation
    return points[:: max(1, int(np.ceil(len(points) / max_points)))]


def _capsules(primitives_at, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radii, half-lengths (m) and placements ``(n, m, 4, 4)`` of capsules posed at ``times``."""
    first = primitives_at(float(times[0]))
    radius = np.array([float(s.radius) for s, _ in first])
    half = np.array([float(s.halfLength) for s, _ in first])
    poses = np.array([[M.homogeneous for _, M in primitives_at(float(t))] for t in times])
    return radius, half, poses


def _near_cells(grid, occupied: np.ndarray, q: np.ndarray, near: float | None) -> np.ndarray:
    """Centres (rad) of the occupied cells within ``near`` rad of ``q`` (all if ``None``)."""
    centres = grid.lower + (np.argwhere(occupied) + 0.5) * grid.cell_size
    if near is None:
        return centres
    return centres[np.linalg.norm(centres - q, axis=1) <= near]


def _sigma_range(arm: Arm) -> np.ndarray:
    return np.vstack([arm.sigma_min, arm.sigma_max])


def _flat(chunks: list[np.ndarray], width: int) -> tuple[np.ndarray, np.ndarray]:
    counts = np.array([len(c) for c in chunks], dtype=int)
    data = np.concatenate(chunks) if chunks else np.zeros((0, width))
    return counts, data.reshape(-1, width)


def closed_loop_replay(
    result, config: ClosedLoopConfig | None = None, fps: float = DEFAULT_FPS,
    near: float | None = NEAR_CELLS,
) -> Replay:  # fmt: skip
    """The replay of a :class:`~safe_brachistochrone.closed_loop.result.ClosedLoopResult`.

    Args:
        result: the run.
        config: the set-up it ran with (default :class:`ClosedLoopConfig`): its arm and camera.
        fps: frames per second of simulated time.
        near: draw the occupied cells within this distance (rad) of the configuration
            at each snapshot; ``None`` draws them all.
    """
    config = ClosedLoopConfig() if config is None else config
    arm = load_arm(config.task.arm)
    idx = resample(result.t, fps)
    times = result.t[idx]
    human = result.intrusion.human()
    radius, half, poses = _capsules(human.primitives, times)
    cam, shapes = config.perception.camera(), _ArmShapes(arm)
    picks = _snapshot_frames(idx.size, fps)
    clouds = [observed_points(cam, human.primitives(float(times[k])), shapes(result.q[idx[k]]))
              for k in picks]  # fmt: skip
    cells = []
    for k in picks:
        occupied = result.occupied_at(float(times[k]))
        cells.append(np.zeros((0, arm.nq)) if occupied is None
                     else _near_cells(result.grid, occupied, result.q[idx[k]], near))  # fmt: skip
    point_counts, points = _flat(clouds, 3)
    cell_counts, cell_data = _flat(cells, arm.nq)
    grid = result.grid
    return Replay(
        title=f"closed loop: {result.method} C-force, {result.law} law, hand at "
        f"{result.intrusion.speed:g} m/s: {result.outcome}",
        arm_name=arm.name, fps=fps, q=result.q[idx], sigma=result.sigma[idx],
        sigma_range=_sigma_range(arm), capsule_radius=radius, capsule_half_length=half,
        capsule_pose=poses, point_times=(times[picks] - times[0]), point_counts=point_counts,
        points=points, cell_times=(times[picks] - times[0]), cell_counts=cell_counts,
        cells=cell_data,
        grid_lower=grid.lower if grid is not None else np.zeros(0),
        grid_upper=grid.upper if grid is not None else np.zeros(0),
    )  # fmt: skip


def table1_replay(column: ColumnRun, setup: Table1Setup | None = None,
                  fps: float = DEFAULT_FPS, arm: Arm | None = None) -> Replay:  # fmt: skip
    """The replay of one Table I column's clamped collision (the arm against the force sensor).

    The sensor is a grey box; its depth points are those the default scene's
    camera sees of it; the C-space inset shows its whole C-obstacle (the one
    the column's C-force used, from Coal's exact distances).
    """
    setup = Table1Setup() if setup is None else setup
    arm = load_arm() if arm is None else arm
    run = column.clamped
    idx = resample(run.t, fps)
    _, (box, pose) = sensor_body(setup)
    cam = load_scene("default").camera
    shapes = _ArmShapes(arm)
    picks = _snapshot_frames(idx.size, fps)
    clouds = [observed_points(cam, [(box, pose)], shapes(run.q[idx[k]])) for k in picks]
    point_counts, points = _flat(clouds, 3)
    occupied, grid = sensor_c_obstacle(arm.name, setup)
    cells = _near_cells(grid, occupied, run.q[0], None)
    return Replay(
        title=f"Table I, {column.name}: the clamped collision (peak force "
        f"{column.peak_force_N:.0f} N at t = {column.impact_time:.2f} s)",
        arm_name=arm.name, fps=fps, q=run.q[idx], sigma=run.sigma[idx],
        sigma_range=_sigma_range(arm), box_size=np.array([2.0 * box.halfSide]),
        box_pose=np.array([pose.homogeneous]), point_times=(run.t[idx][picks] - run.t[0]),
        point_counts=point_counts, points=points, cell_times=np.zeros(1),
        cell_counts=np.array([len(cells)]), cells=cells, grid_lower=grid.lower,
        grid_upper=grid.upper,
    )  # fmt: skip


def solution_replay(solution, arm: Arm | None = None, fps: float = 4 * DEFAULT_FPS) -> Replay:
    """The replay of a safe-brachistochrone :class:`~safe_brachistochrone.ocp.solution.Solution`
    of the whole arm (:meth:`SafeBrachistochrone.for_arm`): its motion and its stiffness."""
    arm = load_arm() if arm is None else arm
    q = np.atleast_2d(solution.q).T
    if q.shape[1] != arm.nq:
        raise InvalidInputError(
            f"the solution moves {q.shape[1]} joint(s), the arm {arm.name!r} has {arm.nq}",
            name="solution", value=q.shape[1],
        )  # fmt: skip
    idx = resample(solution.t, fps)
    return Replay(
        title=f"safe brachistochrone: T* = {solution.T:.3f} s ({solution.status})",
        arm_name=arm.name, fps=fps, q=q[idx], sigma=np.atleast_2d(solution.sigma).T[idx],
        sigma_range=_sigma_range(arm), grid_lower=arm.model.lowerPositionLimit.copy(),
        grid_upper=arm.model.upperPositionLimit.copy(),
    )  # fmt: skip
