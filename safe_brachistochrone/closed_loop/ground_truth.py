"""Coal's exact distance between the arm and the person: the closed loop's ground truth.

The depth-map C-obstacle is what the robot believes; this is what is true.
:class:`TrueDistance` returns the smallest signed distance (m, negative when
penetrating) between any collision shape of the arm at ``q`` and any
primitive of the person, with ``coal.distance``. Pairs are visited in the
order of a bounding-sphere lower bound and skipped once the bound exceeds the
best exact distance found, so the minimum is exact while most pairs cost one
subtraction (:meth:`TrueDistance.exhaustive` computes every pair, for tests).

In the closed loop the simulator's contact model finds the smallest distance
between the arm's moving objects and the contact bodies at each control tick
anyway (its broad phase, :meth:`~safe_brachistochrone.sim.contact.ContactSet.nearby`,
pruned by bounding spheres as here). :meth:`TrueDistance.at_tick` takes that
minimum (remembered by the contact set for the simulator) and adds the pairs of
the arm's fixed objects (its base), so the same minimum costs the tick no extra
Coal call on the moving links.
"""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin

from safe_brachistochrone.sim.contact import BOUND_SLACK, bounding_radius


def _transform(placement: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(placement.rotation, placement.translation)


class TrueDistance:
    """Signed distance between an arm (Pinocchio model + collision model) and obstacles.

    Args:
        model: Pinocchio model of the arm.
        collision_model: its geometry (Coal shapes).
    """

    def __init__(self, model: pin.Model, collision_model: pin.GeometryModel) -> None:
        self.model = model
        self.collision_model = collision_model
        self._data = model.createData()
        self._gdata = pin.GeometryData(collision_model)
        self._shapes = [o.geometry for o in collision_model.geometryObjects]
        self._radii = np.array([bounding_radius(s) for s in self._shapes])
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()
        self.pair_calls = 0
        self._obstacle_radii: dict[int, tuple] = {}
        # The objects fixed to the world (parentJoint 0) and their world placements.
        self._fixed = [
            (i, pin.SE3(o.placement), o.placement.translation.tolist())
            for i, o in enumerate(collision_model.geometryObjects)
            if o.parentJoint == 0
        ]
        self._radii_list = self._radii.tolist()

    def _arm(self, q: np.ndarray) -> list[pin.SE3]:
        pin.forwardKinematics(self.model, self._data, np.asarray(q, dtype=float))
        pin.updateGeometryPlacements(self.model, self._data, self.collision_model, self._gdata)
        return [self._gdata.oMg[i] for i in range(len(self._shapes))]

    def _radius(self, shape) -> float:
        """:func:`bounding_radius` of an obstacle's shape, memoised by the shape object."""
        key = id(shape)
        hit = self._obstacle_radii.get(key)
        if hit is None or hit[0] is not shape:
            hit = self._obstacle_radii[key] = (shape, bounding_radius(shape))
        return hit[1]

    def _pair(self, a, Ta, b, Tb) -> float:
        """Coal's signed distance (m) of two shapes at placements (``pin.SE3``, ``Transform3s``)."""
        self._result.clear()
        self.pair_calls += 1
        return float(coal.distance(a, Ta, b, Tb, self._request, self._result))

    def __call__(self, q: np.ndarray, primitives) -> tuple[float, int, int]:
        """``(distance m, arm object index, obstacle index)`` of the closest pair at ``q``.

        ``primitives``: ``(coal shape, world SE3)`` pairs of the obstacles.
        """
        arm = self._arm(q)
        if not primitives:
            return np.inf, -1, -1
        centres_a = np.array([p.translation for p in arm])
        centres_b = np.array([T.translation for _, T in primitives])
        radii_b = np.array([self._radius(s) for s, _ in primitives])
        gap = np.linalg.norm(centres_a[:, None, :] - centres_b[None, :, :], axis=2)
        bound = gap - self._radii[:, None] - radii_b[None, :]
        order = np.argsort(bound, axis=None)
        best, best_i, best_j = np.inf, -1, -1
        for flat in order:
            i, j = divmod(int(flat), len(primitives))
            if bound[i, j] >= best:
                break
            d = self._pair(self._shapes[i], arm[i], primitives[j][0], primitives[j][1])
            if d < best:
                best, best_i, best_j = d, i, j
        return best, best_i, best_j

    def at_tick(self, contacts, q: np.ndarray, t: float, primitives) -> float:
        """The same minimum (m) as ``self(q, primitives)[0]``, from ``contacts``' pair distances.

        ``contacts`` is the simulator's :class:`~safe_brachistochrone.sim.contact.ContactSet`
        whose bodies are ``primitives`` at time ``t`` (s), in order, on an arm with the
        same collision model; its distances cover the moving objects, the fixed ones
        (``parentJoint == 0``) are computed here, pruned by the bounding spheres.
        """
        best = contacts.nearby(q, t)[0]
        for i, Ta, centre in self._fixed:
            for shape, Tb in primitives:
                gap = math.dist(centre, Tb.translation.tolist())
                if gap - self._radii_list[i] - self._radius(shape) - BOUND_SLACK >= best:
                    continue  # the bounding spheres are farther apart than the best distance
                best = min(best, self._pair(self._shapes[i], Ta, shape, Tb))
        return best

    def exhaustive(self, q: np.ndarray, primitives) -> float:
        """The same minimum from every pair (the obvious, slow reference)."""
        arm = self._arm(q)
        return min(
            (
                self._pair(a, _transform(Ta), b, _transform(Tb))
                for a, Ta in zip(self._shapes, arm, strict=True)
                for b, Tb in primitives
            ),
            default=np.inf,
        )
