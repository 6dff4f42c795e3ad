"""What a 3-D replay shows, as plain arrays: :class:`Replay`, saved and loaded as ``.npz``.

A :class:`Replay` is the record of one motion, independent of what produced it
(a closed-loop run, a Table I collision, a safe-brachistochrone solution; see
:mod:`safe_brachistochrone.viewer.sources`): the arm's configuration and
stiffness at every frame, the person's capsules, static boxes, the depth
points the camera observed and the occupied C-obstacle cells near the arm.
:func:`safe_brachistochrone.viewer.html.replay_html` turns it into a
self-contained HTML page.

Frames are evenly spaced at ``fps`` frames per second of simulated time, so
the page plays in real time. The file format is NumPy's ``.npz`` (no pickle):
one array per field, the title as a 0-d string array.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from safe_brachistochrone.errors import InvalidInputError

#: Frames per second of simulated time of a replay (the camera rate of the closed loop).
DEFAULT_FPS = 30.0


def _empty(*shape: int) -> np.ndarray:
    return np.zeros(shape, dtype=float)


@dataclass(frozen=True, eq=False)
class Replay:
    """One motion to replay in 3-D (SI units; angles in rad).

    Attributes:
        title: one line shown above the scene.
        arm_name: the arm of :func:`safe_brachistochrone.hardware.arm.load_arm`.
        fps: frames per second of simulated time.
        q: configuration at each frame, ``(n, nq)``, rad.
        sigma: joint stiffness at each frame, ``(n, nq)``, N m/rad (``(0, nq)``: none).
        sigma_range: the colour scale's ends per joint, ``(2, nq)``, N m/rad
            (row 0 drawn blue, soft; row 1 red, stiff).
        capsule_radius, capsule_half_length: the person's capsules, ``(m,)``, m.
        capsule_pose: each capsule's world placement at each frame, ``(n, m, 4, 4)``
            (the capsule's axis is its local z).
        box_size: static boxes' edges, ``(b, 3)``, m; ``box_pose``: their placements ``(b, 4, 4)``.
        point_times: capture times of the depth frames, ``(k,)``, s.
        point_counts: points per depth frame, ``(k,)``; ``points``: all of them, ``(P, 3)``, m.
        cell_times: times of the C-obstacle snapshots, ``(s,)``, s.
        cell_counts: cells per snapshot, ``(s,)``; ``cells``: their centres in C-space,
            ``(C, nq)``, rad.
        grid_lower, grid_upper: the C-space box the cells are drawn in (the inset), rad.
    """

    title: str
    arm_name: str
    fps: float
    q: np.ndarray
    sigma: np.ndarray
    sigma_range: np.ndarray
    capsule_radius: np.ndarray = field(default_factory=lambda: _empty(0))
    capsule_half_length: np.ndarray = field(default_factory=lambda: _empty(0))
    capsule_pose: np.ndarray = field(default_factory=lambda: _empty(0, 0, 4, 4))
    box_size: np.ndarray = field(default_factory=lambda: _empty(0, 3))
    box_pose: np.ndarray = field(default_factory=lambda: _empty(0, 4, 4))
    point_times: np.ndarray = field(default_factory=lambda: _empty(0))
    point_counts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    points: np.ndarray = field(default_factory=lambda: _empty(0, 3))
    cell_times: np.ndarray = field(default_factory=lambda: _empty(0))
    cell_counts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    cells: np.ndarray = field(default_factory=lambda: _empty(0, 0))
    grid_lower: np.ndarray = field(default_factory=lambda: _empty(0))
    grid_upper: np.ndarray = field(default_factory=lambda: _empty(0))

    def __post_init__(self) -> None:
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InvalidInputError(f"fps must be positive, got {self.fps!r}", name="fps",
                                    value=self.fps)  # fmt: skip
        q = np.asarray(self.q, dtype=float)
        if q.ndim != 2 or q.shape[0] < 1:
            raise InvalidInputError(
                f"q must be (frames, joints) with at least one frame, got shape {q.shape}",
                name="q", value=q.shape,
            )  # fmt: skip
        n = q.shape[0]
        rows = {"sigma": (np.shape(self.sigma)[0], (0, n))}
        if np.size(self.capsule_radius):
            rows["capsule_pose"] = (np.shape(self.capsule_pose)[0], (n,))
        for name, (got, allowed) in rows.items():
            if got not in allowed:
                raise InvalidInputError(
                    f"{name} must have one row per frame ({n}), got {got}", name=name, value=got
                )
        for counts, data, name in (
            (self.point_counts, self.points, "points"),
            (self.cell_counts, self.cells, "cells"),
        ):
            if int(np.sum(counts)) != len(data):
                raise InvalidInputError(
                    f"{name}: the counts add up to {int(np.sum(counts))}, not {len(data)}",
                    name=name, value=len(data),
                )  # fmt: skip

    @property
    def n_frames(self) -> int:
        return int(self.q.shape[0])

    @property
    def duration(self) -> float:
        """Simulated time from the first frame to the last, s."""
        return (self.n_frames - 1) / self.fps

    def frame_of(self, t: float) -> int:
        """The frame shown at simulated time ``t`` (s), clipped to the replay."""
        return int(np.clip(round(t * self.fps), 0, self.n_frames - 1))

    def point_frames(self) -> list[np.ndarray]:
        """The depth points of each depth frame, ``(count, 3)`` each, m."""
        return np.split(self.points, np.cumsum(self.point_counts)[:-1]) if self.point_counts.size \
            else []  # fmt: skip

    def cell_frames(self) -> list[np.ndarray]:
        """The C-obstacle cells of each snapshot, ``(count, nq)`` each, rad."""
        return np.split(self.cells, np.cumsum(self.cell_counts)[:-1]) if self.cell_counts.size \
            else []  # fmt: skip

    def save(self, path: str | os.PathLike) -> Path:
        """Write the replay to ``path`` (``.npz``, no pickle); return the path."""
        path = Path(path)
        arrays = {f.name: np.asarray(getattr(self, f.name)) for f in fields(self)}
        with path.open("wb") as stream:
            np.savez_compressed(stream, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Replay:
        """Read a replay written by :meth:`save`.

        Raises:
            InvalidInputError: ``path`` is not such a file (the message names it).
        """
        try:
            with np.load(path, allow_pickle=False) as npz:
                data = {name: npz[name] for name in npz.files}
        except (ValueError, OSError) as exc:
            raise InvalidInputError(f"{path}: not a replay file ({exc})", name="path",
                                    value=str(path)) from None  # fmt: skip
        missing = [f.name for f in fields(cls) if f.name not in data]
        if missing:
            raise InvalidInputError(f"{path}: not a replay file (no {', '.join(missing)})",
                                    name="path", value=str(path))  # fmt: skip
        data["title"], data["arm_name"] = str(data["title"]), str(data["arm_name"])
        data["fps"] = float(data["fps"])
        return cls(**{f.name: data[f.name] for f in fields(cls)})
