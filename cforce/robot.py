"""A robot's kinematics and collision geometry: a shipped arm, or any URDF with a chosen C-space.

:mod:`cforce` works for any Pinocchio ``Model`` and ``GeometryModel``. For a
shipped arm (``models/<name>/``) this reads the same files as
:func:`safe_brachistochrone.hardware.arm.load_arm` (which :mod:`cforce` may not import):
the URDF, and the ``[collision] capsule_links`` table of ``actuators.toml``
whose cylinders become capsules of the same radius and length (the URDF link
specification has no capsule, and the ``urdfdom`` parser of the ``pin`` wheel
drops a ``<capsule>`` element: docs, "Sources", "Tools and their quirks").

For a user's robot, :func:`load_robot` takes the path of its URDF (meshes
found through ``package_dirs``) and the joints that span the C-space; the other
joints are locked at ``q_locked`` with Pinocchio's ``buildReducedModel``, which
welds their links (and collision geometry) to their parents. Every free
revolute or prismatic joint must have a range (``lower < upper``, both finite;
some descriptions ship ``[0, 0]``): ``limits`` supplies it. A URDF
``continuous`` joint needs none: its grid axis is the angle over ``[-pi, pi]``
(:func:`cforce.configuration.grid_limits`).
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from xml.etree import ElementTree

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from cforce.errors import InvalidInputError, ModelError
from cforce.resources import models_dir


def example_robot_data() -> Path:
    """The ``share`` folder of the example-robot-data package (pass it as ``package_dirs``).

    Its robots are ``example-robot-data/robots/<name>_description/urdf/*.urdf``
    under it (for instance ``ur_description/urdf/ur5_robot.urdf``).

    Raises:
        ModelError: the package is not installed (``pip install "safe-coexistence[robots]"``).
    """
    try:
        share = Path(str(metadata.distribution("example-robot-data").locate_file("cmeel.prefix")))
    except metadata.PackageNotFoundError as exc:
        raise ModelError(
            'example-robot-data is not installed: pip install "safe-coexistence[robots]"',
            name="example-robot-data",
        ) from exc
    share = share / "share"
    if not (share / "example-robot-data" / "robots").is_dir():
        raise ModelError(f"example-robot-data: no robots folder under {share}", path=share)
    return share


def available_robots() -> list[str]:
    """Names of the robots shipped in ``models/`` (folders holding ``<name>.urdf``)."""
    root = models_dir()
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.urdf").is_file())


def load_robot(
    name: str | os.PathLike = "softarm",
    *,
    package_dirs: Sequence[str | os.PathLike] | None = None,
    free_joints: Sequence[str] | None = None,
    q_locked: ArrayLike | Mapping[str, float] | None = None,
    limits: Mapping[str, tuple[float, float]] | None = None,
) -> tuple[pin.Model, pin.GeometryModel]:
    """``(model, collision_model)`` of a shipped robot or of a URDF file, over chosen joints.

    Args:
        name: a shipped robot (``models/<name>/<name>.urdf``), or the path of a
            URDF file (any path ending in ``.urdf``, or an existing file).
        package_dirs: folders where ``package://`` mesh paths of the URDF are
            looked up (for example-robot-data: its ``share`` folder).
        free_joints: names of the joints that span the C-space, in any order
            (the model keeps the URDF's order); default all. The others are locked.
        q_locked: the configuration the locked joints keep: a full
            configuration of the URDF's model (``nq`` values, rad or m) or a
            mapping ``{joint name: value}`` (others at the neutral configuration).
            Default: the neutral configuration.
        limits: ``{joint name: (lower, upper)}`` (rad or m) replacing the
            URDF's range of those joints.

    Raises:
        ModelError: no such robot (the message lists the shipped ones), a file
            that cannot be read, a capsule link without a cylinder, an unknown
            joint name, or a free joint without a range (named).
        InvalidInputError: a ``q_locked`` of the wrong size, or a bad ``limits`` entry.
    """
    if str(name).endswith(".urdf") or Path(name).is_file():
        model, geometry = read_urdf(Path(name), package_dirs)
        model, geometry = reduce_model(set_limits(model, limits), geometry, free_joints, q_locked)
        check_limits(model)
        return model, geometry
    model, geometry = _load_shipped(str(name))
    if free_joints is not None or q_locked is not None or limits is not None:
        model = set_limits(model, limits)
        model, geometry = reduce_model(model, geometry, free_joints, q_locked)
    return model, geometry


def _load_shipped(name: str) -> tuple[pin.Model, pin.GeometryModel]:
    """The shipped robot ``models/<name>/`` with its capsules, checked."""
    shipped = available_robots()
    if name not in shipped:
        raise ModelError(
            f"no robot named {name!r} in models/; shipped: {', '.join(shipped)}", name=name
        )
    folder = models_dir() / name
    model, geometry = read_urdf(folder / f"{name}.urdf")
    side = folder / "actuators.toml"
    links: list[str] = []
    if side.is_file():
        try:
            with side.open("rb") as fh:
                links = list(tomllib.load(fh).get("collision", {}).get("capsule_links", []))
        except tomllib.TOMLDecodeError as exc:
            raise ModelError(f"{side}: not valid TOML: {exc}", name=name, path=side) from exc
    make_capsules(model, geometry, links, side)
    check_geometry(model, geometry, folder / f"{name}.urdf")
    return model, geometry


def read_urdf(
    path: Path, package_dirs: Sequence[str | os.PathLike] | None = None
) -> tuple[pin.Model, pin.GeometryModel]:
    """The kinematic model and the collision geometry of a URDF file.

    ``package_dirs``: folders searched for ``package://`` mesh paths.

    Raises:
        ModelError: the file is missing, cannot be parsed, has no moving joint, or
            holds a value out of its physical range (:func:`check_urdf_values`).
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: URDF file not found", path=path)
    check_urdf_values(path)
    dirs = [str(d) for d in package_dirs] if package_dirs is not None else []
    try:
        model = pin.buildModelFromUrdf(str(path))
        geometry = pin.buildGeomFromUrdf(
            model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs
        )
    except (ValueError, RuntimeError) as exc:
        raise ModelError(f"{path}: cannot parse URDF: {exc}", path=path) from exc
    if model.nq == 0:
        raise ModelError(f"{path}: the URDF has no moving joint", path=path)
    return model, geometry


# (element, attribute, lower bound, bound inclusive, unit): the URDF values with a physical range
_URDF_RANGES = (
    ("mass", "value", 0.0, True, "kg"),
    ("cylinder", "radius", 0.0, False, "m"),
    ("cylinder", "length", 0.0, False, "m"),
    ("capsule", "radius", 0.0, False, "m"),
    ("capsule", "length", 0.0, False, "m"),
    ("sphere", "radius", 0.0, False, "m"),
    ("box", "size", 0.0, False, "m"),
    ("inertia", "ixx", 0.0, True, "kg m^2"),
    ("inertia", "iyy", 0.0, True, "kg m^2"),
    ("inertia", "izz", 0.0, True, "kg m^2"),
)


def _numbers(text: str, where: str, path: Path) -> list[float]:
    try:
        return [float(x) for x in text.split()]
    except ValueError:
        raise ModelError(f"{path}: {where} = {text!r} is not a number", path=path) from None


def check_urdf_values(path: Path) -> None:
    """Refuse a URDF whose numbers are out of their physical range, naming the element.

    URDF parsers take a negative mass or radius, a joint's ``lower > upper`` and
    a zero axis without complaint, and a NaN mass makes the link vanish (its
    geometry with it), so these are checked on the XML first: masses and the
    inertia's diagonal finite and ``>= 0``, inertia entries finite, shape sizes
    finite and ``> 0``, joint limits finite-or-infinite with ``lower <= upper``,
    joint axes finite and non-zero.
    """
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as exc:
        raise ModelError(f"{path}: cannot parse URDF: {exc}", path=path) from exc
    for owner in [*root.iter("link"), *root.iter("joint")]:
        label = f"{owner.tag} {owner.get('name')!r}"
        for tag, attr, low, inclusive, unit in _URDF_RANGES:
            for el in owner.iter(tag):
                if el.get(attr) is None:
                    continue
                for x in _numbers(el.get(attr), f"{label} <{tag} {attr}>", path):
                    if not math.isfinite(x) or x < low or (x == low and not inclusive):
                        sign = ">= 0" if inclusive else "> 0"
                        raise ModelError(
                            f"{path}: {label} <{tag} {attr}> = {el.get(attr)} must be finite "
                            f"and {sign} ({unit})",
                            name=str(owner.get("name")),
                            path=path,
                        )
        for el in owner.iter("inertia"):
            for attr in ("ixy", "ixz", "iyz"):
                values = _numbers(el.get(attr, "0"), f"{label} <inertia {attr}>", path)
                if not all(math.isfinite(v) for v in values):
                    raise ModelError(
                        f"{path}: {label} <inertia {attr}> must be finite",
                        path=path,
                        name=str(owner.get("name")),
                    )
    for joint in root.iter("joint"):
        _check_joint(joint, path)


def _check_joint(joint, path: Path) -> None:
    """A joint's limits ``lower <= upper`` (no NaN) and a finite, non-zero axis."""
    label = f"joint {joint.get('name')!r}"
    limit = joint.find("limit")
    if limit is not None and joint.get("type") in ("revolute", "prismatic"):
        lower = _numbers(limit.get("lower", "0"), f"{label} <limit lower>", path)[0]
        upper = _numbers(limit.get("upper", "0"), f"{label} <limit upper>", path)[0]
        if not lower <= upper:  # also NaN
            raise ModelError(
                f"{path}: {label} has <limit lower={lower:g} upper={upper:g}>: need lower <= upper",
                name=joint.get("name"),
                path=path,
            )
    axis = joint.find("axis")
    if axis is not None and joint.get("type") not in ("fixed", "floating"):
        xyz = _numbers(axis.get("xyz", "1 0 0"), f"{label} <axis xyz>", path)
        if len(xyz) != 3 or not all(math.isfinite(v) for v in xyz) or not any(xyz):
            raise ModelError(
                f"{path}: {label} <axis xyz={axis.get('xyz')!r}> must be 3 finite numbers, "
                "not all zero",
                name=joint.get("name"),
                path=path,
            )


def make_capsules(
    model: pin.Model, geometry: pin.GeometryModel, links: list[str], where: Path
) -> None:
    """Replace the cylinders of ``links`` by capsules of the same radius and length.

    The URDF link specification has no capsule (docs, "Sources", "Tools and their
    quirks"), so a side table (``where``, named in errors) lists the links whose
    cylinders are capsules.
    """
    for link in links:
        if not model.existFrame(link):
            raise ModelError(
                f"{where} [collision] capsule_links: no link named {link!r}", name=link, path=where
            )
        frame = model.getFrameId(link)
        cylinders = [
            obj
            for obj in geometry.geometryObjects
            if obj.parentFrame == frame and isinstance(obj.geometry, coal.Cylinder)
        ]
        if not cylinders:
            raise ModelError(
                f"{where} [collision] capsule_links: link {link!r} has no cylinder",
                name=link,
                path=where,
            )
        for obj in cylinders:
            obj.geometry = coal.Capsule(obj.geometry.radius, 2.0 * obj.geometry.halfLength)


def check_geometry(model: pin.Model, geometry: pin.GeometryModel, where: Path) -> None:
    """Every moving joint must carry collision geometry (URDF parsers drop some silently)."""
    carried = {obj.parentJoint for obj in geometry.geometryObjects}
    bare = [model.names[j] for j in range(1, model.njoints) if j not in carried]
    if bare:
        raise ModelError(
            f"{where}: the links moved by joints {bare} have no collision geometry "
            "(a <capsule> in URDF is dropped by the parser: use a cylinder)",
            name=", ".join(bare),
            path=where,
        )


def joint_id(model: pin.Model, name: str) -> int:
    """The index of joint ``name`` in ``model``; :class:`ModelError` listing the joints if none."""
    if not model.existJointName(name):
        joints = [model.names[j] for j in range(1, model.njoints)]
        raise ModelError(f"no joint named {name!r}; the model has {joints}", name=name)
    return int(model.getJointId(name))


def set_limits(model: pin.Model, limits: Mapping[str, tuple[float, float]] | None) -> pin.Model:
    """``model`` with the ranges of ``limits`` (``{joint: (lower, upper)}``, rad or m) set.

    Returns a copy when ``limits`` is given; a one-coordinate joint takes a pair.
    """
    if not limits:
        return model
    model = pin.Model(model)
    lower = np.array(model.lowerPositionLimit)
    upper = np.array(model.upperPositionLimit)
    for name, pair in limits.items():
        j = joint_id(model, name)
        try:
            lo, hi = (float(x) for x in pair)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"limits[{name!r}] must be a (lower, upper) pair, got {pair!r}",
                name=name,
                value=pair,
            ) from exc
        if model.nqs[j] != 1 or not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InvalidInputError(
                f"limits[{name!r}] = {pair!r}: needs finite lower < upper on a joint "
                f"of one coordinate (this one has nq = {model.nqs[j]})",
                name=name,
                value=pair,
            )
        lower[model.idx_qs[j]], upper[model.idx_qs[j]] = lo, hi
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    return model


def check_limits(model: pin.Model, joints: Sequence[int] | None = None) -> None:
    """Every one-coordinate joint of ``joints`` (default all) must have finite ``lower < upper``.

    Raises:
        ModelError: naming the joint and its range, and how to give one.
    """
    for j in range(1, model.njoints) if joints is None else joints:
        if model.nqs[j] != 1:
            continue
        lo = float(model.lowerPositionLimit[model.idx_qs[j]])
        hi = float(model.upperPositionLimit[model.idx_qs[j]])
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ModelError(
                f"joint {model.names[j]!r} has the range [{lo}, {hi}]: a C-space grid needs "
                f"finite lower < upper; pass limits={{{model.names[j]!r}: (lower, upper)}}",
                name=model.names[j],
            )


def reduce_model(
    model: pin.Model,
    geometry: pin.GeometryModel,
    free_joints: Sequence[str] | None,
    q_locked: ArrayLike | Mapping[str, float] | None,
) -> tuple[pin.Model, pin.GeometryModel]:
    """``(model, geometry)`` over ``free_joints`` only, the other joints locked at ``q_locked``.

    See :func:`load_robot` for the arguments. With every joint free the model is returned as is.
    """
    q_ref = locked_configuration(model, q_locked)
    if free_joints is None:
        free = set(range(1, model.njoints))
    else:
        free = {joint_id(model, str(n)) for n in free_joints}
        if not free:
            raise ModelError("free_joints is empty: give at least one joint", name="free_joints")
    locked = [j for j in range(1, model.njoints) if j not in free]
    if not locked:
        return model, geometry
    reduced, reduced_geometry = pin.buildReducedModel(model, geometry, locked, q_ref)
    return reduced, reduced_geometry


def locked_configuration(
    model: pin.Model, q_locked: ArrayLike | Mapping[str, float] | None
) -> np.ndarray:
    """The full configuration (``model.nq`` values) of ``q_locked``; neutral where not given."""
    q = np.array(pin.neutral(model))
    if q_locked is None:
        return q
    if isinstance(q_locked, Mapping):
        for name, value in q_locked.items():
            j = joint_id(model, name)
            if model.nqs[j] != 1:
                raise InvalidInputError(
                    f"q_locked[{name!r}]: give joints of nq = {model.nqs[j]} as a full "
                    "configuration vector",
                    name=name,
                    value=value,
                )
            q[model.idx_qs[j]] = float(value)
        return q
    values = np.asarray(q_locked, dtype=float).reshape(-1)
    if values.size != model.nq or not np.all(np.isfinite(values)):
        raise InvalidInputError(
            f"q_locked must hold the model's nq = {model.nq} finite values, got {values.tolist()}",
            name="q_locked",
            value=values,
        )
    return values
