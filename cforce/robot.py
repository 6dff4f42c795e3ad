"""A shipped robot's kinematics and collision geometry, for the commands and benchmarks of cforce.

:mod:`cforce` works for any Pinocchio ``Model`` and ``GeometryModel``; the
``cforce map`` command and the benchmarks need a concrete one, the arm shipped
in ``models/<name>/``. This reads the same files as
:func:`safe_brachistochrone.hardware.arm.load_arm` (which :mod:`cforce` may not import):
the URDF, and the ``[collision] capsule_links`` table of ``actuators.toml``
whose cylinders become capsules of the same radius and length (the URDF link
specification has no capsule, and the ``urdfdom`` parser of the ``pin`` wheel
drops a ``<capsule>`` element: docs, "Sources", "Tools and their quirks").
"""

from __future__ import annotations

import tomllib
from pathlib import Path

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
        ModelError: the file is missing, cannot be parsed, or has no moving joint.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: URDF file not found", path=path)
    try:
        model = pin.buildModelFromUrdf(str(path))
        geometry = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION)
    except (ValueError, RuntimeError) as exc:
        raise ModelError(f"{path}: cannot parse URDF: {exc}", path=path) from exc
    if model.nq == 0:
        raise ModelError(f"{path}: the URDF has no moving joint", path=path)
    return model, geometry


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
