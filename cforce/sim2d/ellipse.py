"""A moving elliptic C-obstacle in a 2-D C-space (the obstacle of the paper's Section V).

The ellipse has semi-axes ``axes`` (rad) and orientation ``angle`` (rad, of its
first axis from the C-space's first axis). Its centre moves along
piecewise-linear ``waypoints`` at ``speed`` and/or with a constant
``velocity``; it turns at ``angular_velocity``. ``t_ref`` (s) is the time at
which the centre is at ``center`` and the angle at ``angle``, so a faster
obstacle meets the same place at the same time (what the speed sweep of
:mod:`cforce.sim2d.sweep` needs).

The exact distance from a point to the ellipse (:meth:`EllipseObstacle.signed_distance`)
uses the bisection of D. Eberly, "Distance from a Point to an Ellipse, an
Ellipsoid, or a Hyperellipsoid" (Geometric Tools, 2013): the closest point
solves a monotone scalar equation in the Lagrange multiplier.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.errors import InvalidInputError
from cforce.grid import CGrid


def _vec(name: str, value: ArrayLike, n: int = 2) -> NDArray[np.float64]:
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.size != n or not np.all(np.isfinite(v)):
        raise InvalidInputError(f"{name} must be {n} finite numbers, got {value!r}")
    return v


@dataclass(frozen=True)
class EllipseObstacle:
    """An elliptic C-obstacle, static or moving.

    Args:
        center: centre (rad) at time ``t_ref``.
        axes: the two semi-axes (rad), positive.
        angle: orientation (rad) at ``t_ref``.
        velocity: constant drift of the centre (rad/s).
        angular_velocity: turning rate (rad/s).
        waypoints: points (rad) the centre visits after ``center``, in order,
            at ``speed``; it holds at the last one. Shape ``(k, 2)``, may be empty.
        speed: speed along the waypoints (rad/s).
        t_ref: time (s) at which the pose is ``center``, ``angle`` (the
            waypoint path starts then; before, the centre holds at ``center``
            apart from the drift).
    """

    center: NDArray[np.float64]
    axes: NDArray[np.float64]
    angle: float = 0.0
    velocity: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    angular_velocity: float = 0.0
    waypoints: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    speed: float = 0.0
    t_ref: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "center", _vec("center", self.center))
        set_(self, "axes", _vec("axes", self.axes))
        if np.any(self.axes <= 0):
            raise InvalidInputError(f"ellipse axes must be positive, got {self.axes.tolist()}")
        set_(self, "velocity", _vec("velocity", self.velocity))
        wp = np.asarray(self.waypoints, dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(wp)):
            raise InvalidInputError(f"waypoints must be finite, got {self.waypoints!r}")
        set_(self, "waypoints", wp)
        for name in ("angle", "angular_velocity", "speed", "t_ref"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise InvalidInputError(f"{name} must be finite, got {v}")
            set_(self, name, v)
        if self.speed < 0:
            raise InvalidInputError(f"speed must be non-negative, got {self.speed}")
        if len(wp) and self.speed == 0:
            raise InvalidInputError("waypoints need a positive speed (rad/s)")

    @property
    def moving(self) -> bool:
        """Whether the pose changes with time."""
        return bool(np.any(self.velocity != 0) or self.angular_velocity != 0 or len(self.waypoints))

    def pose(self, t: float) -> tuple[NDArray[np.float64], float]:
        """Centre (rad) and angle (rad) at time ``t`` (s)."""
        tau = t - self.t_ref
        c = self.center + self.velocity * tau
        if len(self.waypoints) and tau > 0:
            path = np.vstack([self.center, self.waypoints])
            seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
            s = min(self.speed * tau, float(seg.sum()))
            cum = np.concatenate([[0.0], np.cumsum(seg)])
            k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
            frac = 0.0 if seg[k] == 0 else (s - cum[k]) / seg[k]
            c = c + (path[k] + frac * (path[k + 1] - path[k]) - self.center)
        return c, self.angle + self.angular_velocity * tau

    def _local(self, points: NDArray[np.float64], t: float) -> NDArray[np.float64]:
        c, a = self.pose(t)
        ca, sa = np.cos(a), np.sin(a)
        d = np.atleast_2d(points) - c
        return np.stack([ca * d[:, 0] + sa * d[:, 1], -sa * d[:, 0] + ca * d[:, 1]], axis=1)

    def contains(self, points: ArrayLike, t: float) -> NDArray[np.bool_]:
        """Whether each point (rows of ``points``, rad) lies in the closed ellipse at ``t``."""
        local = self._local(np.asarray(points, dtype=float), t)
        return np.sum((local / self.axes) ** 2, axis=1) <= 1.0

    def rasterise(self, grid: CGrid, t: float, inflate: float = 0.0) -> NDArray[np.bool_]:
        """The frame at ``t``: cells whose centre is in the ellipse grown by ``inflate`` (rad)."""
        if grid.ndim != 2:
            raise InvalidInputError(
                f"the ellipse lives in a 2-D C-space, the grid has {grid.ndim} dimensions"
            )
        local = self._local(grid.centers, t)
        inside = np.sum((local / (self.axes + inflate)) ** 2, axis=1) <= 1.0
        return inside.reshape(grid.shape)

    def signed_distance(self, points: ArrayLike, t: float | ArrayLike) -> NDArray[np.float64]:
        """Euclidean distance (rad) of each point to the ellipse's boundary, negative inside.

        ``t`` is one time or one per point (the ellipse's pose at each).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        times = np.broadcast_to(np.asarray(t, dtype=float), (len(pts),))
        local = np.empty_like(pts)
        for ut in np.unique(times):
            sel = times == ut
            local[sel] = self._local(pts[sel], float(ut))
        return ellipse_signed_distance(local, self.axes)


def ellipse_signed_distance(
    local: NDArray[np.float64], axes: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Signed distance of points given in the ellipse's own frame to an axis-aligned ellipse.

    Eberly's method (see the module docstring): by symmetry work in the first
    quadrant with the major axis first; the closest point is
    ``(r0 z0 / (s + r0), z1 / (s + 1))`` scaled, where ``s`` is the root of
    ``(r0 z0 / (s + r0))^2 + (z1 / (s + 1))^2 = 1`` with ``r0 = (e0/e1)^2``,
    bracketed in ``[z1 - 1, |(r0 z0, z1)| - 1]`` and found by at most 200 bisection
    steps (enough to reach double precision from any bracket here), stopping
    once no bracket can shrink further (the midpoint equals an end).
    """
    p = np.abs(np.atleast_2d(local))
    swap = axes[0] < axes[1]
    e0, e1 = (axes[1], axes[0]) if swap else (axes[0], axes[1])
    x, y = (p[:, 1], p[:, 0]) if swap else (p[:, 0], p[:, 1])
    z0, z1 = x / e0, y / e1
    g = z0**2 + z1**2 - 1.0
    r0 = (e0 / e1) ** 2
    n0 = r0 * z0
    lo = z1 - 1.0
    hi = np.where(g < 0, 0.0, np.hypot(n0, z1) - 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):  # s = -1 on the major axis: handled below
        for _ in range(200):
            s = 0.5 * (lo + hi)
            if np.all((s == lo) | (s == hi)):  # no bracket can shrink: steps move s <= 1 ulp
                break
            f = (n0 / (s + r0)) ** 2 + (z1 / (s + 1.0)) ** 2 - 1.0
            lo = np.where(f > 0, s, lo)
            hi = np.where(f > 0, hi, s)
    s = 0.5 * (lo + hi)
    with np.errstate(invalid="ignore", divide="ignore"):
        x0 = r0 * x / (s + r0)
        y0 = y / (s + 1.0)
    dist = np.hypot(x - x0, y - y0)
    # On the minor axis (x = 0, y small inside) the bracket degenerates; the
    # nearest boundary point is then (0, e1) or, from the major axis (y = 0),
    # Eberly's closed form.
    on_major = y == 0
    if np.any(on_major):
        numer, denom = e0 * x[on_major], e0**2 - e1**2
        xde = np.where(numer < denom, numer / denom if denom > 0 else 0.0, 1.0)
        x0m = e0 * xde
        y0m = e1 * np.sqrt(np.maximum(1.0 - xde**2, 0.0))
        dist[on_major] = np.hypot(x0m - x[on_major], y0m)
    on_minor = (x == 0) & ~on_major
    dist[on_minor] = np.abs(y[on_minor] - e1)
    return np.where(g < 0, -dist, dist)
