"""The cluster (centre-of-gravity) C-force (paper, Sections III-A and III-B).

Per frame (:meth:`COGCForce.observe`):

1. *Clusters*: connected components of the occupied cells in N dimensions
   (:func:`scipy.ndimage.label`; by default cells touching by a face, edge or
   corner are neighbours).
2. *Centres of gravity* ``B_i``: the mean of the cluster's cell centres (rad).
3. *Matching*: each cluster of the new frame is paired with a cluster of the
   previous frame by a minimum-total-distance assignment of the centres
   (:func:`scipy.optimize.linear_sum_assignment`); pairs farther apart than
   ``max_match_distance`` are not matched. An unmatched cluster starts a new
   track at rest.
4. *Velocity* ``V_i = Delta B_i / Delta t`` (paper, Section III-A), **gated
   against sensor jitter**. A static obstacle seen through a noisy sensor has
   a centre that only jitters (paper, Fig. 4-A). A track's velocity counts only
   when the last ``consistent_frames`` displacements each exceed the deadband
   ``jitter * min(cell_size)`` *and* successive displacements agree in
   direction (cosine at least ``min_cosine``); otherwise ``V_i = 0``. The
   deadband removes the sub-cell flicker of a static cluster's centre; the
   consistency requirement removes the rarer large random jumps, whose
   directions do not repeat. The price: a real motion is seen
   ``consistent_frames - 1`` frames late, and one slower than
   ``jitter * min(cell_size) / Delta t`` is not seen at all (it is then slow
   enough for the static term).

Per call (:meth:`COGCForce.force`), for the clusters having a cell within
``radius`` of ``q`` (the paper's local simplification), with
``I_i = (q - B_i)/||q - B_i||``:

.. math::

    |V_{REL,i}| = \\langle V_i, \\vec I_i \\rangle - \\langle \\dot q, \\vec I_i \\rangle
    \\quad (\\text{Eqs. 3 and 4}),\\qquad
    F_R = F_{RS} + K \\sum_i |V_{REL,i}| \\vec I_i .

The paper's ``|V_{REL,i}|`` is the signed projection of Eq. 4 (a "module"
times a cosine). With ``approach_only`` (default) a negative value (cluster and
arm separating) adds nothing instead of pulling ``q`` toward the cluster; set
``relative=False`` to drop the ``qdot`` term (Section III-A alone).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.optimize import linear_sum_assignment

from cforce.errors import InvalidInputError
from cforce.forces.base import CForce, Magnitude, check_gain
from cforce.grid import CGrid


@dataclass
class ClusterTrack:
    """One cluster followed over frames.

    Attributes:
        id: track number, unique over the object's life.
        cog: current centre of gravity ``B`` (rad), shape ``(N,)``.
        size: number of cells in the current frame.
        displacements: the recent ``Delta B`` (rad), newest last.
        intervals: the matching ``Delta t`` (s).
        velocity: the gated ``V = Delta B / Delta t`` (rad/s), zero while gated.
    """

    id: int
    cog: NDArray[np.float64]
    size: int
    displacements: list[NDArray[np.float64]] = field(default_factory=list)
    intervals: list[float] = field(default_factory=list)
    velocity: NDArray[np.float64] | None = None


def cluster_centroids(
    occupied: NDArray[np.bool_], grid: CGrid, structure: NDArray[np.bool_]
) -> tuple[NDArray[np.int32], NDArray[np.float64], NDArray[np.intp]]:
    """Label the clusters of ``occupied`` and compute their centres of gravity.

    Returns:
        ``(labels, cogs, sizes)``: the label array (shape ``grid.shape``, 0 for
        free cells, clusters numbered from 1), the centres ``(n, N)`` (rad) and
        the cell counts ``(n,)`` of clusters ``1..n``.
    """
    labels, n = ndimage.label(occupied, structure=structure)
    flat = np.flatnonzero(labels)
    lab = labels.reshape(-1)[flat]
    sizes = np.bincount(lab, minlength=n + 1)[1:]
    idx = np.unravel_index(flat, grid.shape)
    cogs = np.empty((n, grid.ndim))
    for k in range(grid.ndim):
        coord = grid.lower[k] + (idx[k] + 0.5) * grid.cell_size[k]
        cogs[:, k] = np.bincount(lab, weights=coord, minlength=n + 1)[1:]
    if n:
        cogs /= sizes[:, None]
    return labels, cogs, sizes


class COGCForce(CForce):
    """``F_R = F_RS + K sum_i |V_REL,i| I_i`` over the clusters near ``q``.

    Args:
        grid, K_S, radius, magnitude, min_distance: as for
            :class:`cforce.forces.base.CForce`.
        K: gain of the cluster-velocity term (force per rad/s); ``>= 0``.
        jitter: deadband on ``|Delta B|``, in units of the smallest cell edge
            (default 0.5).
        consistent_frames: how many successive displacements must pass the
            gate (default 2; 1 keeps only the deadband).
        min_cosine: least cosine between successive displacements (default 0.5).
        max_match_distance: largest centre displacement (rad) matched between
            two frames; default 8 cell diagonals.
        connectivity: neighbour rule of :func:`scipy.ndimage.generate_binary_structure`,
            1 (faces) to N (faces, edges and corners; default).
        relative: include the arm's ``qdot`` as in Eq. 4 (default ``True``).
        approach_only: drop negative closing speeds (default ``True``).
    """

    def __init__(
        self,
        grid: CGrid,
        *,
        K_S: float,
        K: float,
        radius: float,
        magnitude: Magnitude | None = None,
        min_distance: float | None = None,
        jitter: float = 0.5,
        consistent_frames: int = 2,
        min_cosine: float = 0.5,
        max_match_distance: float | None = None,
        connectivity: int | None = None,
        relative: bool = True,
        approach_only: bool = True,
    ) -> None:
        super().__init__(
            grid, K_S=K_S, radius=radius, magnitude=magnitude, min_distance=min_distance
        )
        self.K = check_gain("K", K)
        self.deadband = check_gain("jitter", jitter) * float(np.min(grid.cell_size))
        if int(consistent_frames) != consistent_frames or consistent_frames < 1:
            raise InvalidInputError(
                f"consistent_frames must be a positive integer, got {consistent_frames!r}"
            )
        self.consistent_frames = int(consistent_frames)
        if not -1.0 <= float(min_cosine) <= 1.0:
            raise InvalidInputError(f"min_cosine must lie in [-1, 1], got {min_cosine!r}")
        self.min_cosine = float(min_cosine)
        diag = float(np.linalg.norm(grid.cell_size))
        self.max_match_distance = check_gain(
            "max_match_distance", 8 * diag if max_match_distance is None else max_match_distance
        )
        conn = grid.ndim if connectivity is None else connectivity
        if int(conn) != conn or not 1 <= conn <= grid.ndim:
            raise InvalidInputError(
                f"connectivity must be an integer in 1..{grid.ndim}, got {connectivity!r}"
            )
        self._structure = ndimage.generate_binary_structure(grid.ndim, int(conn))
        self.relative = bool(relative)
        self.approach_only = bool(approach_only)
        self.tracks: list[ClusterTrack] = []
        self._next_id = 0
        self._labels: NDArray[np.int32] | None = None
        self._cog = np.zeros((1, grid.ndim))
        self._vel = np.zeros((1, grid.ndim))

    # ----------------------------------------------------------------- frames
    def _on_frame(self, occupied: NDArray[np.bool_], frame: NDArray[np.bool_], t: float) -> None:
        labels, cogs, sizes = cluster_centroids(occupied, self.grid, self._structure)
        dt = None if self._t is None else t - self._t
        old = self.tracks
        new: list[ClusterTrack | None] = [None] * len(cogs)
        if old and len(cogs) and dt is not None:
            prev = np.array([tr.cog for tr in old])
            cost = np.linalg.norm(cogs[:, None, :] - prev[None, :, :], axis=2)
            rows, cols = linear_sum_assignment(cost)
            for r, c in zip(rows, cols, strict=True):
                if cost[r, c] <= self.max_match_distance:
                    tr = old[c]
                    disp = cogs[r] - tr.cog
                    tr.displacements = (tr.displacements + [disp])[-self.consistent_frames :]
                    tr.intervals = (tr.intervals + [dt])[-self.consistent_frames :]
                    tr.cog, tr.size = cogs[r], int(sizes[r])
                    tr.velocity = self._gated_velocity(tr)
                    new[r] = tr
        for r, tr in enumerate(new):
            if tr is None:
                new[r] = ClusterTrack(
                    self._next_id, cogs[r], int(sizes[r]), velocity=np.zeros(self.grid.ndim)
                )
                self._next_id += 1
        self.tracks = new  # type: ignore[assignment]
        self._labels = self.pad(labels, np.int32)
        self._labels.setflags(write=False)
        self._cog = np.vstack([np.zeros((1, self.grid.ndim)), cogs])
        self._vel = np.vstack(
            [np.zeros((1, self.grid.ndim))] + [tr.velocity[None, :] for tr in self.tracks]
        )

    def _gated_velocity(self, tr: ClusterTrack) -> NDArray[np.float64]:
        """``Delta B / Delta t`` of the newest displacement, or zero unless it passes the gate."""
        zero = np.zeros(self.grid.ndim)
        if len(tr.displacements) < self.consistent_frames:
            return zero
        norms = [float(np.linalg.norm(d)) for d in tr.displacements]
        if min(norms) <= self.deadband:
            return zero
        for a, b, na, nb in zip(
            tr.displacements, tr.displacements[1:], norms, norms[1:], strict=False
        ):
            if float(a @ b) < self.min_cosine * na * nb:
                return zero
        return tr.displacements[-1] / tr.intervals[-1]

    # ----------------------------------------------------------------- forces
    @property
    def cluster_velocities(self) -> NDArray[np.float64]:
        """The gated velocities ``V_i`` (rad/s) of the current clusters, shape ``(n, N)``."""
        return self._vel[1:].copy()

    @property
    def cluster_cogs(self) -> NDArray[np.float64]:
        """The centres of gravity ``B_i`` (rad) of the current clusters, shape ``(n, N)``."""
        return self._cog[1:].copy()

    def velocity_term(
        self, q: NDArray[np.float64], qdot: NDArray[np.float64], labels: NDArray[np.int32]
    ) -> NDArray[np.float64]:
        """``K sum_i |V_REL,i| I_i`` (Eqs. 3 and 4) over the clusters numbered in ``labels``."""
        lo, hi = labels.min(), labels.max()
        if lo == hi:  # one cluster near q, the common case: scalar arithmetic
            d = q - self._cog[lo]
            n = float(np.sqrt(d @ d))
            if n == 0.0:
                return np.zeros_like(q)
            I = d / n
            speed = float(self._vel[lo] @ I)
            if self.relative:
                speed -= float(qdot @ I)
            if self.approach_only and speed < 0.0:
                return np.zeros_like(q)
            return (self.K * speed) * I
        labs = np.unique(labels)
        diff = q - self._cog[labs]
        norm = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        ok = norm > 0
        I = diff[ok] / norm[ok, None]
        speed = np.einsum("ij,ij->i", self._vel[labs][ok], I)
        if self.relative:
            speed = speed - I @ qdot
        if self.approach_only:
            speed = np.maximum(speed, 0.0)
        return self.K * (speed @ I)

    def _force(self, q: NDArray[np.float64], qdot: NDArray[np.float64]) -> NDArray[np.float64]:
        nb = self.neighbours(q, self._labels)
        f = self.static_term(nb)
        if nb.dist.size == 0 or self.K == 0:
            return f
        return f + self.velocity_term(q, qdot, nb.values)
