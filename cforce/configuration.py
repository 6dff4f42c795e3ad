"""Grid coordinates and Pinocchio configurations: one grid axis per joint angle.

A C-space grid (:class:`cforce.grid.CGrid`) has one axis per degree of freedom
(``model.nv``), in joint-angle (rad) or travel (m) coordinates. Pinocchio's
configuration vector has ``model.nq`` entries: the same coordinates for
revolute and prismatic joints, but ``(cos theta, sin theta)`` for an unbounded
revolute joint (a URDF ``continuous`` joint, ``JointModelRUBX`` and the like),
which has no position limits. :func:`grid_configuration` maps grid
coordinates to a configuration (``pinocchio.integrate`` from the neutral
configuration, exact for these joints), and :func:`grid_limits` gives each axis
its range: the joint limits, or ``[-pi, pi]`` for an unbounded joint.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cforce.errors import InvalidInputError, ModelError

_UNBOUNDED = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnbounded")


def is_unbounded(joint: pin.JointModel) -> bool:
    """Whether ``joint`` is an unbounded revolute joint (configuration ``(cos, sin)``)."""
    return joint.shortname().startswith(_UNBOUNDED) and joint.nq == 2 and joint.nv == 1


def check_joints(model: pin.Model) -> None:
    """Every joint must have one grid axis: ``nq == nv`` or an unbounded revolute joint.

    Raises:
        ModelError: naming the first other joint (a free flyer, a spherical joint...).
    """
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq != joint.nv and not is_unbounded(joint):
            raise ModelError(
                f"joint {model.names[j]!r} ({joint.shortname()}, nq={joint.nq}, nv={joint.nv}) "
                "has no grid coordinate: the grid takes revolute, unbounded revolute and "
                "prismatic joints",
                name=model.names[j],
            )


def grid_limits(model: pin.Model) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(lower, upper)`` of each grid axis (``model.nv`` values, rad or m).

    The joint limits, and ``[-pi, pi]`` for an unbounded revolute joint.
    """
    check_joints(model)
    lower = np.empty(model.nv)
    upper = np.empty(model.nv)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        iv = joint.idx_v
        if is_unbounded(joint):
            lower[iv], upper[iv] = -np.pi, np.pi
        else:
            lower[iv : iv + joint.nv] = model.lowerPositionLimit[
                joint.idx_q : joint.idx_q + joint.nq
            ]
            upper[iv : iv + joint.nv] = model.upperPositionLimit[
                joint.idx_q : joint.idx_q + joint.nq
            ]
    return lower, upper


def grid_configuration(model: pin.Model, coordinates: ArrayLike) -> NDArray[np.float64]:
    """The configuration (``model.nq`` values) at grid coordinates (``model.nv`` values).

    For a model with ``nq == nv`` the coordinates themselves.

    Raises:
        InvalidInputError: not ``model.nv`` finite values.
    """
    x = np.asarray(coordinates, dtype=float).reshape(-1)
    if x.size != model.nv or not np.all(np.isfinite(x)):
        raise InvalidInputError(
            f"grid coordinates must hold nv = {model.nv} finite values, got {x.tolist()}",
            name="coordinates",
            value=x,
        )
    if model.nq == model.nv:
        return x
    return np.asarray(pin.integrate(model, pin.neutral(model), x))


def axis_name(model: pin.Model, k: int) -> str:
    """The name of the joint that grid axis ``k`` belongs to."""
    for j in range(1, model.njoints):
        if model.idx_vs[j] <= k < model.idx_vs[j] + model.nvs[j]:
            return model.names[j]
    return "?"


__all__ = ["axis_name", "check_joints", "grid_configuration", "grid_limits", "is_unbounded"]
