"""A shipped robot's kinematics and collision geometry, for the commands and benchmarks of cforce.

:mod:`cforce` works for any Pinocchio ``Model`` and ``GeometryModel``; the
``cforce map`` command and the benchmarks need a concrete one, the arm shipped
in ``models/<name>/``. This reads the same files as
:func:`safe_brachistochrone.hardware.arm.load_arm` (which :mod:`cforce` may not import):
the URDF, and the ``[collision] capsule_links`` table of ``actuators.toml``
whose cylinders become capsules of the same radius and length (URDF has no
capsule, REFERENCE.md "Tools and their quirks").
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from xml.etree import ElementTree

import coal
import pinocchio as pin

from cforce.errors import ModelError
from cforce.resources import models_dir


def available_robots() -> list[str]:
    """Names of the robots shipped in ``models/`` (folders holding ``<name>.urdf``)."""
    root = models_dir()
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.urdf").is_file())


def load_robot(name: str = "softarm") -> tuple[pin.Model, pin.GeometryModel]:
    """``(model, collision_model)`` of the robot ``models/<name>/<name>.urdf``.

    Raises:
        ModelError: no such robot (the message lists the shipped ones), or a
            file that cannot be read, or a capsule link without a cylinder.
    """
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


def read_urdf(path: Path) -> tuple[pin.Model, pin.GeometryModel]:
    """The kinematic model and the collision geometry of a URDF file.

    Raises:
        ModelError: the file is missing, cannot be parsed, has no moving joint, or
            holds a value out of its physical range (:func:`check_urdf_values`).
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: URDF file not found", path=path)
    check_urdf_values(path)
    try:
        model = pin.buildModelFromUrdf(str(path))
        geometry = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION)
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

    URDF has no capsule (REFERENCE.md, "Tools and their quirks"), so a side
    table (``where``, named in errors) lists the links whose cylinders are capsules.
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
