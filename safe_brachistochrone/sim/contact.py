"""Penalty contact between the arm's collision geometry and bodies in the workspace (Coal).

A :class:`ContactBody` is a Coal shape at a world placement (fixed, or a
function of time for a moving body such as a person's hand). For every moving
collision object of the arm, Coal's signed distance ``d`` (negative when the
shapes overlap) and its witness points give the penetration depth
``delta = -d``, the normal ``n`` (from the arm towards the body) and the
contact point ``p`` on the arm. The body pushes back with the penalty force

.. math:: F_n = \\max\\!\\big(0,\\; k\\,\\delta + c\\,\\dot\\delta\\big), \\qquad
          \\mathbf F = -F_n\\,\\mathbf n, \\qquad
          \\dot\\delta = \\mathbf n \\cdot (\\mathbf v_p - \\mathbf v_{body}),

(stiffness ``k`` in N/m, damping ``c`` in N s/m; the ``max`` keeps the body
from pulling), applied to the arm as the generalized force
``tau_c = J_p(q)^T F`` with ``J_p`` the linear Jacobian of the point ``p``
attached to the object's joint: a Kelvin-Voigt (spring and damper) penalty
contact, a plain model of a stiff force sensor behind a thin pad.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from safe_brachistochrone.errors import InvalidInputError

Placement = pin.SE3 | Callable[[float], pin.SE3]

#: Taken off every bounding-sphere lower bound of a distance, m: far above the
#: round-off of a centre distance (1e-16 m), far below any distance that matters.
BOUND_SLACK = 1e-12


def bounding_radius(shape) -> float:
    """Radius of a sphere about the shape's local origin that contains it, m."""
    if isinstance(shape, coal.Capsule):
        return float(shape.radius + shape.halfLength)
    if isinstance(shape, coal.Cylinder):
        return float(np.hypot(shape.radius, shape.halfLength))
    if isinstance(shape, coal.Sphere):
        return float(shape.radius)
    if isinstance(shape, coal.Box):
        return float(np.linalg.norm(shape.halfSide))
    shape.computeLocalAABB()
    return float(shape.aabb_radius)


@dataclass(frozen=True, eq=False)
class ContactBody:
    """A body the arm can touch.

    Attributes:
        shape: a Coal collision geometry (``coal.Box``, ``coal.Sphere``, ...),
            expressed in the body frame.
        placement: the body frame in the world frame, a ``pin.SE3`` or a
            callable ``t -> pin.SE3`` (t in s) for a moving body.
        stiffness: penalty stiffness ``k``, N/m.
        damping: penalty damping ``c``, N s/m.
        name: label used in the trajectory's contact columns.
    """

    shape: coal.CollisionGeometry
    placement: Placement
    stiffness: float = 5e4
    damping: float = 50.0
    name: str = "body"

    def __post_init__(self) -> None:
        if not isinstance(self.shape, coal.CollisionGeometry):
            raise InvalidInputError(f"ContactBody.shape must be a Coal shape, got {self.shape!r}")
        if not (isinstance(self.placement, pin.SE3) or callable(self.placement)):
            raise InvalidInputError(
                "ContactBody.placement must be a pin.SE3 or a callable t -> SE3, "
                f"got {self.placement!r}"
            )
        for name in ("stiffness", "damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InvalidInputError(f"ContactBody.{name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise InvalidInputError(
                    f"ContactBody.{name} must be finite and >= 0, got {value!r}"
                )
        if self.stiffness == 0:
            raise InvalidInputError("ContactBody.stiffness must be positive (N/m)")

    @property
    def moving(self) -> bool:
        """True when the placement is a function of time."""
        return not isinstance(self.placement, pin.SE3)

    def placement_at(self, t: float) -> pin.SE3:
        """The body frame in the world frame at time ``t`` (s)."""
        if isinstance(self.placement, pin.SE3):
            return self.placement
        placement = self.placement(t)
        if not isinstance(placement, pin.SE3):
            raise InvalidInputError(
                f"{self.name}: placement({t}) returned {placement!r}, not a pin.SE3"
            )
        return placement


def ForceSensor(
    position: Sequence[float],
    size: Sequence[float] = (0.08, 0.08, 0.08),
    stiffness: float = 5e4,
    damping: float = 50.0,
    name: str = "force_sensor",
    rotation: np.ndarray | None = None,
) -> ContactBody:
    """A stiff, fixed force sensor: a box of ``size`` (m) centred at ``position`` (m, world).

    The default stiffness of 5e4 N/m (within the 2e4-1e5 N/m of a force plate
    behind a thin pad) with 50 N s/m of damping (about a fifth of critical for
    a 0.3 kg effective link mass) makes the arm bounce a few millimetres deep.
    """
    size = np.asarray(size, dtype=float)
    if size.shape != (3,) or np.any(size <= 0) or not np.all(np.isfinite(size)):
        raise InvalidInputError(
            f"ForceSensor size must be three positive lengths in m, got {size.tolist()}"
        )
    position = np.asarray(position, dtype=float)
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise InvalidInputError(
            f"ForceSensor position must be a finite 3-vector in m, got {position.tolist()}"
        )
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    return ContactBody(
        shape=coal.Box(*size),
        placement=pin.SE3(rot, position),
        stiffness=stiffness,
        damping=damping,
        name=name,
    )


class ContactSet:
    """The contact forces of a set of bodies on an arm (used by the simulator).

    Args:
        model: the arm's Pinocchio model.
        collision_model: its geometry; objects fixed to the world are skipped.
        bodies: the :class:`ContactBody` objects.
        velocity_step: time step for the finite-difference velocity of a moving body, s.
    """

    def __init__(
        self,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        bodies: Sequence[ContactBody],
        velocity_step: float = 1e-4,
    ) -> None:
        names = [b.name for b in bodies]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"contact bodies need distinct names, got {names}")
        for b in bodies:
            if not isinstance(b, ContactBody):
                raise InvalidInputError(f"contacts must be ContactBody objects, got {b!r}")
        self.model = model
        self.collision_model = collision_model
        self.bodies = tuple(bodies)
        self.data = model.createData()
        self.geom_data = collision_model.createData()
        self.objects = [
            (gid, obj.geometry, int(obj.parentJoint))
            for gid, obj in enumerate(collision_model.geometryObjects)
            if obj.parentJoint > 0
        ]
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()
        self._h = velocity_step
        #: :meth:`nearby`'s margin, m (the simulator sets its ``contact_margin``).
        self.broad_margin = 0.0
        #: :meth:`nearby` from every pair's distance, no pruning, no memory (the reference).
        self.exhaustive = False
        self._object_radii_list = [bounding_radius(shape) for _, shape, _ in self.objects]
        self._body_radii_list = [bounding_radius(b.shape) for b in self.bodies]
        self._last_key: tuple | None = None
        self._last_nearby: tuple[float, list[bool]] = (math.inf, [])

    def __len__(self) -> int:
        return len(self.bodies)

    def min_distance(self, q: np.ndarray, t: float) -> float:
        """Smallest signed distance (m) between the arm and any body at ``q``, time ``t``."""
        return min(self.pair_distances(q, t), default=math.inf)

    def pair_distances(self, q: np.ndarray, t: float) -> list[float]:
        """Signed distance (m) of every (body, arm object) pair, body-major, at ``q`` and ``t``."""
        if not self.bodies:
            return []
        pin.updateGeometryPlacements(self.model, self.data, self.collision_model, self.geom_data, q)
        res, req = self._result, self._request
        out = []
        for body in self.bodies:
            placement = body.placement_at(t)
            for gid, shape, _ in self.objects:
                res.clear()
                out.append(
                    coal.distance(shape, self.geom_data.oMg[gid], body.shape, placement, req, res)
                )
        return out

    def nearby(self, q: np.ndarray, t: float) -> tuple[float, list[bool]]:
        """``(min(pair_distances(q, t)), [d <= broad_margin per pair])``, Coal asked only as needed.

        Each pair's bounding spheres (:func:`bounding_radius`) give a lower bound
        of its distance; the pairs are visited by increasing bound and Coal is
        called only while the bound is within ``broad_margin`` (m) or below the
        smallest distance found, so both answers are exact. The last answer is
        remembered: asked again at the same ``t`` (s) and ``q`` (rad, bit for bit),
        as the closed loop's ground truth and the simulator's broad phase do at
        each control tick, nothing is computed.
        """
        if not self.bodies:
            return math.inf, []
        if self.exhaustive:
            pairs = self.pair_distances(q, t)
            return min(pairs), [d <= self.broad_margin for d in pairs]
        key = (t, np.asarray(q, dtype=float).tobytes(), self.broad_margin)
        if key != self._last_key:
            self._last_nearby = self._nearby(q, t)
            self._last_key = key
        best, flags = self._last_nearby
        return best, list(flags)

    def _nearby(self, q: np.ndarray, t: float) -> tuple[float, list[bool]]:
        """:meth:`nearby` computed (no memory); the bounds in Python floats (nine pairs)."""
        pin.updateGeometryPlacements(self.model, self.data, self.collision_model, self.geom_data, q)
        placements = [body.placement_at(t) for body in self.bodies]
        arm = [self.geom_data.oMg[gid] for gid, _, _ in self.objects]
        centres_a = [p.translation.tolist() for p in arm]
        radii_a = self._object_radii_list
        # Lower bounds, each made smaller by BOUND_SLACK so that round-off cannot raise one
        # above its pair's true distance.
        bound = [
            math.dist(cb, ca) - rb - ra - BOUND_SLACK
            for cb, rb in zip(
                [p.translation.tolist() for p in placements], self._body_radii_list, strict=True
            )
            for ca, ra in zip(centres_a, radii_a, strict=True)
        ]
        n_objects = len(self.objects)
        flags = [False] * len(bound)
        best, margin = math.inf, self.broad_margin
        res, req = self._result, self._request
        for k in sorted(range(len(bound)), key=bound.__getitem__):
            if bound[k] > margin and bound[k] >= best:
                break  # every pair left is farther than the margin and than the best
            b, o = divmod(k, n_objects)
            res.clear()
            d = coal.distance(
                self.objects[o][1], arm[o], self.bodies[b].shape, placements[b], req, res
            )
            flags[k] = d <= margin
            best = min(best, d)
        return best, flags

    def forces(
        self,
        q: np.ndarray,
        v: np.ndarray,
        t: float,
        tau_out: np.ndarray,
        force_out: np.ndarray,
        active: list[bool] | None = None,
    ) -> None:
        """Add the generalized contact force to ``tau_out`` (N m); store each body's force.

        Args:
            q, v: joint positions (rad) and velocities (rad/s).
            t: time, s (for moving bodies).
            tau_out: ``(nv,)`` array the generalized force is added to.
            force_out: ``(n_bodies, 3)`` array overwritten with the force of each
                body on the arm, world frame, N.
            active: per (body, object) pair in :meth:`pair_distances` order,
                whether to query it (default all): the caller's broad phase.
        """
        force_out[:] = 0.0
        model, data = self.model, self.data
        # One forward kinematics pass serves the Jacobians and the geometry placements.
        pin.computeJointJacobians(model, data, q)
        pin.updateGeometryPlacements(model, data, self.collision_model, self.geom_data)
        res, req = self._result, self._request
        k = -1
        for b, body in enumerate(self.bodies):
            placement = body.placement_at(t)
            for gid, shape, joint in self.objects:
                k += 1
                if active is not None and not active[k]:
                    continue
                res.clear()
                d = coal.distance(shape, self.geom_data.oMg[gid], body.shape, placement, req, res)
                if d >= 0.0:
                    continue
                n = res.normal
                p = res.getNearestPoint1()
                jac = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
                r = p - data.oMi[joint].translation
                # Point velocity v_p = v_o + w x r; J_p^T F = J_lin^T F + J_ang^T (r x F).
                vo = jac[:3] @ v
                w = jac[3:] @ v
                v_point = vo + _cross(w, r)
                if body.moving:
                    v_point = v_point - self._body_point_velocity(body, t, placement, p)
                fn = body.stiffness * (-d) + body.damping * float(n @ v_point)
                if fn <= 0.0:
                    continue
                force = -fn * n
                force_out[b] += force
                tau_out += jac[:3].T @ force + jac[3:].T @ _cross(r, force)

    def _body_point_velocity(
        self, body: ContactBody, t: float, placement: pin.SE3, p: np.ndarray
    ) -> np.ndarray:
        """Velocity (m/s) of the body's material point now at ``p``: central difference in time."""
        local = placement.actInv(p)
        h = self._h
        ahead = body.placement_at(t + h).act(local)
        behind = body.placement_at(t - h).act(local)
        return (ahead - behind) / (2 * h)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors (numpy's cross costs ten times more on one pair)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))
