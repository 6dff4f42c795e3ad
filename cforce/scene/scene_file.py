"""Scene files: cameras, obstacles (primitives and human arms), the C-space grid, ``eps``.

A scene is a TOML file (shipped ones in ``models/scenes/``, found with
:func:`cforce.resources.scene_path`)::

    name = "default"
    description = "..."
    time = 1.0                  # default instant (s) at which moving obstacles are posed
    eps = 0.02                  # safety margin of Eq. 2 (m)

    [camera]                    # or [[camera]] several times: one table per camera
    width = 160                 # see PinholeCamera.from_table for every key
    ...

    [grid]
    shape = [32, 32, 32]        # cells per joint
    # lower = [...]; upper = [...]   optional; default: the model's joint limits

    [[obstacle]]                # any number
    type = "box"                # sphere (radius), capsule / cylinder (radius, length =
    size = [0.2, 0.2, 0.1]      #   full axis length, along local z), box (size = full edges)
    position = [0.4, -0.4, 0.05]
    # rpy = [r, p, y]  or  axis = [x, y, z] (local z)  or  rotation = [[...], [...], [...]]

    [[human]]                   # any number; height (m) sets Winter's segment lengths
    height = 1.75
    [human.reach]               # or [human.pose] (shoulder, angles) or [human.waypoints]
    start = [0.85, 0.35, 0.45]  #   (shoulder, times, poses)
    target = [0.5, 0.15, 0.40]
    speed = 0.3
    t_start = 0.0
    shoulder = [1.15, 0.45, 0.55]

    [sensor]                    # optional: DepthSensor keyword arguments
    noise_a = 0.002

Every error names the file and the bad key.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from cforce.checks import MAX_ELEMENTS
from cforce.configuration import grid_limits
from cforce.errors import CForceError, InvalidInputError, ModelError
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import ObstacleLike, Primitive, as_primitives, render_depth
from cforce.grid import CGrid
from cforce.resources import scene_path
from cforce.scene.human import ArmDimensions, HumanArm
from cforce.scene.sensor import DepthSensor

_TOP_KEYS = {"name", "description", "time", "eps", "camera", "grid", "obstacle", "human", "sensor"}


@dataclass(frozen=True, eq=False)
class Scene:
    """A loaded scene: what the cameras see and the grid the C-obstacle lives on.

    Attributes:
        name, description: from the file.
        cameras: one or more cameras (the first is :attr:`camera`).
        obstacles: ``(shape, world_T_shape)`` pairs and :class:`HumanArm` objects.
        grid_shape: cells per joint.
        grid_lower, grid_upper: grid box, or ``None`` for the model's joint limits.
        eps: safety margin of Eq. 2 (m).
        time: default instant (s) at which moving obstacles are posed.
        sensor: a :class:`DepthSensor` if the file has a ``[sensor]`` table.
        path: the file it came from.
    """

    name: str
    description: str
    cameras: tuple[PinholeCamera, ...]
    obstacles: tuple[ObstacleLike, ...]
    grid_shape: tuple[int, ...]
    grid_lower: NDArray[np.float64] | None
    grid_upper: NDArray[np.float64] | None
    eps: float
    time: float
    sensor: DepthSensor | None
    path: Path | None

    @property
    def camera(self) -> PinholeCamera:
        """The first camera."""
        return self.cameras[0]

    def grid(self, model: pin.Model | None = None) -> CGrid:
        """The C-space grid: the file's box, or the joint limits of ``model``
        (:func:`cforce.configuration.grid_limits`: ``[-pi, pi]`` on an unbounded joint)."""
        if self.grid_lower is not None and self.grid_upper is not None:
            return CGrid(self.grid_lower, self.grid_upper, self.grid_shape)
        if model is None:
            raise InvalidInputError(
                f"scene {self.name!r} takes its grid box from the robot's joint limits: "
                "pass the model"
            )
        return CGrid(*grid_limits(model), self.grid_shape)

    def primitives(self, t: float | None = None) -> list[Primitive]:
        """All obstacle primitives at time ``t`` (s; default :attr:`time`)."""
        return as_primitives(self.obstacles, self.time if t is None else t)

    def render(self, camera: int = 0, t: float | None = None) -> NDArray[np.float64]:
        """Clean depth image of camera number ``camera`` at time ``t`` (default :attr:`time`)."""
        return render_depth(self.cameras[camera], self.obstacles, self.time if t is None else t)


def load_scene(path_or_name: str | Path) -> Scene:
    """Load a scene TOML by path, or a shipped scene by name (``"default"``).

    Raises :class:`ModelError` naming the file and the bad key.
    """
    p = Path(path_or_name)
    if not p.is_file():
        if p.suffix == ".toml" and (p.parent != Path(".") or p.is_absolute()):
            raise ModelError(f"scene file {p} not found", path=p)
        p = scene_path(str(path_or_name))
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{p}: malformed TOML: {exc}", path=p) from exc
    try:
        return _scene_from_data(data, p)
    except ModelError:
        raise
    except (CForceError, TypeError, ValueError, KeyError) as exc:
        raise ModelError(f"{p}: {exc}", path=p) from exc


def _grid_shape(shape: Any, src: str) -> list[int]:
    """The ``[grid] shape`` of a scene file: positive integers, at most ``MAX_ELEMENTS`` cells."""
    if not (
        isinstance(shape, list)
        and shape
        and all(isinstance(s, int) and not isinstance(s, bool) and s > 0 for s in shape)
    ):
        raise ModelError(f"{src}: [grid] shape must be a list of positive integers, got {shape!r}")
    if math.prod(shape) > MAX_ELEMENTS:
        raise ModelError(
            f"{src}: [grid] shape {shape} has {math.prod(shape):.3g} cells, more than the limit "
            f"{MAX_ELEMENTS:g} (cforce.checks.MAX_ELEMENTS)"
        )
    return shape


def _scene_from_data(data: Mapping[str, Any], path: Path) -> Scene:
    src = str(path)
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ModelError(
            f"{src}: unknown top-level key(s) {unknown}; accepted: {sorted(_TOP_KEYS)}"
        )
    if "camera" not in data:
        raise ModelError(f"{src}: no [camera] table")
    cam_tables = data["camera"] if isinstance(data["camera"], list) else [data["camera"]]
    cameras = tuple(
        PinholeCamera.from_table(t, source=f"{src} camera[{k}]") for k, t in enumerate(cam_tables)
    )
    grid = _table(data, "grid", src)
    bad = sorted(set(grid) - {"shape", "lower", "upper"})
    if bad:
        raise ModelError(f"{src}: unknown [grid] key(s) {bad}; accepted: shape, lower, upper")
    if "shape" not in grid:
        raise ModelError(f"{src}: [grid] needs 'shape'")
    shape = _grid_shape(grid["shape"], src)
    if ("lower" in grid) != ("upper" in grid):
        raise ModelError(f"{src}: [grid] needs both 'lower' and 'upper', or neither")
    lower = upper = None
    if "lower" in grid:
        try:
            CGrid(grid["lower"], grid["upper"], shape)
        except InvalidInputError as exc:
            raise ModelError(f"{src}: [grid]: {exc}") from exc
        lower = np.array(grid["lower"], dtype=float)
        upper = np.array(grid["upper"], dtype=float)
    obstacles: list[ObstacleLike] = []
    for k, t in enumerate(_array(data, "obstacle", src)):
        obstacles.append(_primitive(t, f"{src} obstacle[{k}]"))
    for k, t in enumerate(_array(data, "human", src)):
        obstacles.append(_human(t, f"{src} human[{k}]"))
    sensor = None
    if "sensor" in data:
        try:
            sensor = DepthSensor(**_table(data, "sensor", src))
        except TypeError as exc:
            raise ModelError(f"{src} [sensor]: {exc}") from exc
        except InvalidInputError as exc:
            raise ModelError(f"{src} [sensor]: {exc}") from exc
    eps = _number(data.get("eps", 0.0), "eps", src, minimum=0.0)
    time = _number(data.get("time", 0.0), "time", src)
    return Scene(
        name=str(data.get("name", path.stem)),
        description=str(data.get("description", "")),
        cameras=cameras,
        obstacles=tuple(obstacles),
        grid_shape=tuple(shape),
        grid_lower=lower,
        grid_upper=upper,
        eps=eps,
        time=time,
        sensor=sensor,
        path=path,
    )


_SHAPE_KEYS = {
    "sphere": {"radius"},
    "capsule": {"radius", "length"},
    "cylinder": {"radius", "length"},
    "box": {"size"},
}
_PLACEMENT_KEYS = {"position", "rpy", "axis", "rotation"}


def _primitive(t: Mapping[str, Any], where: str) -> Primitive:
    if not isinstance(t, Mapping):
        raise ModelError(f"{where}: must be a table")
    kind = t.get("type")
    if kind not in _SHAPE_KEYS:
        raise ModelError(f"{where}: 'type' must be one of {sorted(_SHAPE_KEYS)}, got {kind!r}")
    need = _SHAPE_KEYS[kind]
    extra = sorted(set(t) - need - _PLACEMENT_KEYS - {"type"})
    if extra:
        raise ModelError(
            f"{where}: unknown key(s) {extra} for a {kind}; accepted: "
            f"{sorted(need | _PLACEMENT_KEYS | {'type'})}"
        )
    missing = sorted(need - set(t) | ({"position"} - set(t)))
    if missing:
        raise ModelError(f"{where}: {kind} needs key(s) {missing}")
    if kind == "box":
        size = _vector(t["size"], "size", where)
        if np.any(size <= 0):
            raise ModelError(f"{where}: box 'size' must be positive, got {size.tolist()}")
        shape: coal.ShapeBase = coal.Box(*size)
    else:
        r = _number(t["radius"], "radius", where, minimum=0.0, strict=True)
        if kind == "sphere":
            shape = coal.Sphere(r)
        else:
            length = _number(t["length"], "length", where, minimum=0.0, strict=True)
            shape = coal.Capsule(r, length) if kind == "capsule" else coal.Cylinder(r, length)
    return shape, _placement(t, where)


def _placement(t: Mapping[str, Any], where: str) -> pin.SE3:
    pos = _vector(t["position"], "position", where)
    given = [k for k in ("rpy", "axis", "rotation") if k in t]
    if len(given) > 1:
        raise ModelError(f"{where}: give at most one of 'rpy', 'axis', 'rotation'; got {given}")
    R = np.eye(3)
    if "rpy" in t:
        R = pin.rpy.rpyToMatrix(*_vector(t["rpy"], "rpy", where))
    elif "axis" in t:
        z = _vector(t["axis"], "axis", where)
        if np.linalg.norm(z) == 0:
            raise ModelError(f"{where}: 'axis' must be non-zero")
        R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).matrix()
    elif "rotation" in t:
        R = np.asarray(t["rotation"], dtype=float)
        if (
            R.shape != (3, 3)
            or not np.allclose(R.T @ R, np.eye(3), atol=1e-9)
            or np.linalg.det(R) < 0
        ):
            raise ModelError(
                f"{where}: 'rotation' must be a 3 x 3 rotation matrix, got {t['rotation']!r}"
            )
    return pin.SE3(R, pos)


_MOTIONS = {
    "pose": ({"shoulder"}, {"angles"}),
    "reach": ({"start", "target", "speed"}, {"t_start", "shoulder", "elbow_down"}),
    "waypoints": ({"shoulder", "times", "poses"}, set()),
}


def _human(t: Mapping[str, Any], where: str) -> HumanArm:
    if not isinstance(t, Mapping):
        raise ModelError(f"{where}: must be a table")
    dim_keys = {"height", "r_upper_arm", "r_forearm", "r_hand"}
    extra = sorted(set(t) - dim_keys - set(_MOTIONS))
    if extra:
        raise ModelError(
            f"{where}: unknown key(s) {extra}; accepted: {sorted(dim_keys | set(_MOTIONS))}"
        )
    motions = [m for m in _MOTIONS if m in t]
    if len(motions) != 1:
        raise ModelError(
            f"{where}: needs exactly one of [pose], [reach], [waypoints]; got {motions}"
        )
    dims = ArmDimensions.from_height(_number(t.get("height", 1.75), "height", where))
    radii = {
        k: _number(t[k], k, where, minimum=0.0, strict=True)
        for k in dim_keys - {"height"}
        if k in t
    }
    if radii:
        dims = ArmDimensions(
            dims.upper_arm,
            dims.forearm,
            dims.hand,
            **{
                "r_upper_arm": dims.r_upper_arm,
                "r_forearm": dims.r_forearm,
                "r_hand": dims.r_hand,
                **radii,
            },
        )
    m = motions[0]
    sub = t[m]
    need, optional = _MOTIONS[m]
    bad = sorted(set(sub) - need - optional)
    missing = sorted(need - set(sub))
    if bad or missing:
        raise ModelError(
            f"{where} [{m}]: "
            + (f"unknown key(s) {bad}; " if bad else "")
            + (f"missing key(s) {missing}; " if missing else "")
            + f"accepted: {sorted(need | optional)}"
        )
    try:
        if m == "pose":
            return HumanArm.posed(sub["shoulder"], sub.get("angles", (0, 0, 0, 0, 0)), dims)
        if m == "waypoints":
            return HumanArm.from_waypoints(sub["shoulder"], sub["times"], sub["poses"], dims)
        return HumanArm.reaching(
            sub["start"],
            sub["target"],
            sub["speed"],
            sub.get("t_start", 0.0),
            shoulder=sub.get("shoulder"),
            dims=dims,
            elbow_down=sub.get("elbow_down", (0.0, 0.0, -1.0)),
        )
    except InvalidInputError as exc:
        raise ModelError(f"{where} [{m}]: {exc}") from exc


def _table(data: Mapping[str, Any], key: str, src: str) -> Mapping[str, Any]:
    if key not in data:
        raise ModelError(f"{src}: no [{key}] table")
    if not isinstance(data[key], Mapping):
        raise ModelError(f"{src}: '{key}' must be a table, got {type(data[key]).__name__}")
    return data[key]


def _array(data: Mapping[str, Any], key: str, src: str) -> list[Any]:
    v = data.get(key, [])
    if isinstance(v, Mapping):
        raise ModelError(f"{src}: write [[{key}]] (an array of tables), not [{key}]")
    return list(v)


def _vector(v: Any, name: str, where: str) -> NDArray[np.float64]:
    try:
        a = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.size != 3 or not np.all(np.isfinite(a)):
        raise ModelError(f"{where}: '{name}' must be three finite numbers, got {v!r}")
    return a


def _number(
    v: Any, name: str, where: str, minimum: float | None = None, strict: bool = False
) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
        raise ModelError(f"{where}: '{name}' must be a finite number, got {v!r}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        raise ModelError(
            f"{where}: '{name}' must be {'>' if strict else '>='} {minimum}, got {v!r}"
        )
    return float(v)


__all__ = ["Scene", "load_scene"]
