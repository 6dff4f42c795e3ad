"""A shipped robot's kinematics and collision geometry, for the commands and benchmarks of cforce.

:mod:`cforce` works for any Pinocchio ``Model`` and ``GeometryModel``; the
``cforce map`` command and the benchmarks need a concrete one, the arm shipped
in ``models/<name>/``. This reads the same files as
:func:`safe_brachistochrone.arm.load_arm` (which :mod:`cforce` may not import):
the URDF, and the ``[collision] capsule_links`` table of ``actuators.toml``
whose cylinders become capsules of the same radius and length (URDF has no
capsule, REFERENCE.md "Tools and their quirks").
"""

from __future__ import annotations

import tomllib

import coal
import pinocchio as pin

from cforce.errors import ModelError
from cforce.resources import models_dir


def load_robot(name: str = "softarm") -> tuple[pin.Model, pin.GeometryModel]:
    """``(model, collision_model)`` of the robot ``models/<name>/<name>.urdf``.

    Raises:
        ModelError: no such robot (the message lists the shipped ones), or a
            file that cannot be read, or a capsule link without a cylinder.
    """
    root = models_dir()
    folder = root / name
    urdf = folder / f"{name}.urdf"
    if not urdf.is_file():
        shipped = sorted(p.name for p in root.iterdir() if (p / f"{p.name}.urdf").is_file())
        raise ModelError(f"no robot named {name!r} in models/; shipped: {', '.join(shipped)}")
    try:
        model = pin.buildModelFromUrdf(str(urdf))
        geometry = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION)
    except (ValueError, RuntimeError) as exc:
        raise ModelError(f"{urdf}: cannot parse URDF: {exc}") from exc
    side = folder / "actuators.toml"
    links: list[str] = []
    if side.is_file():
        try:
            with side.open("rb") as fh:
                links = list(tomllib.load(fh).get("collision", {}).get("capsule_links", []))
        except tomllib.TOMLDecodeError as exc:
            raise ModelError(f"{side}: not valid TOML: {exc}") from exc
    for link in links:
        if not model.existFrame(link):
            raise ModelError(f"{side} [collision] capsule_links: no link named {link!r}")
        frame = model.getFrameId(link)
        cylinders = [
            obj
            for obj in geometry.geometryObjects
            if obj.parentFrame == frame and isinstance(obj.geometry, coal.Cylinder)
        ]
        if not cylinders:
            raise ModelError(f"{side} [collision] capsule_links: link {link!r} has no cylinder")
        for obj in cylinders:
            obj.geometry = coal.Capsule(obj.geometry.radius, 2.0 * obj.geometry.halfLength)
    return model, geometry
