"""The arm as data: load a robot of ``models/`` into Pinocchio, Coal and actuator tables."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from cforce.resources import models_dir
from cforce.robot import available_robots, check_geometry, make_capsules, read_urdf
from safe_brachistochrone.errors import InvalidInputError, ModelError
from safe_brachistochrone.hardware.mckibben import McKibbenPair
from safe_brachistochrone.hardware.vsa import VSAJoint

ACTUATOR_FILE = "actuators.toml"
ACTUATOR_FORMAT = 1


@dataclass(frozen=True, eq=False)
class Arm:
    """A robot arm: its kinematics and dynamics, collision geometry and actuators.

    Attributes:
        name: the model's folder name in ``models/``.
        model: the Pinocchio model (joint placements, axes, inertias, limits).
        collision_model: Pinocchio ``GeometryModel`` whose objects hold Coal shapes.
        actuators: one :class:`McKibbenPair` per joint, in joint order.
        levels: the paper's stiffness levels as fractions of 100 %
            (``max``, ``min``, ``cf_vst_b_floor``).
        urdf_path: the URDF the model was read from.
    """

    name: str
    model: pin.Model
    collision_model: pin.GeometryModel
    actuators: tuple[McKibbenPair, ...]
    levels: dict[str, float]
    urdf_path: Path

    @property
    def joint_names(self) -> list[str]:
        """Names of the actuated joints, in configuration order."""
        return list(self.model.names)[1:]

    @property
    def nq(self) -> int:
        """Number of joints."""
        return int(self.model.nq)

    @property
    def sigma_max(self) -> np.ndarray:
        """Stiffness of each joint at 100 %, N m/rad."""
        return np.array([a.sigma_max for a in self.actuators])

    @property
    def sigma_min(self) -> np.ndarray:
        """Softest usable stiffness of each joint, N m/rad."""
        return np.array([a.sigma_min for a in self.actuators])

    @property
    def torque_per_stiffness(self) -> np.ndarray:
        """Torque capacity per unit stiffness of each joint (rad)."""
        return np.array([a.torque_per_stiffness for a in self.actuators])

    @property
    def rotor_inertia(self) -> np.ndarray:
        """Reflected actuator inertia of each joint, kg m^2."""
        return np.array([a.rotor_inertia for a in self.actuators])

    @property
    def damping(self) -> np.ndarray:
        """Viscous damping of each joint, N m s/rad."""
        return np.array([a.damping for a in self.actuators])

    def vsa_joint(self, j: int, q=None, *, ideal: bool = False) -> VSAJoint:
        """Joint ``j`` of the arm as a one-joint :class:`VSAJoint`, the others held at ``q``.

        The link inertia is ``M(q)[j, j]`` (Pinocchio's CRBA; ``q`` defaults to zeros),
        the rotor inertia, stiffness range and damping those of the joint's McKibben
        pair, the stiffness rate bounded by ``(sigma_max - sigma_min) / tau_p`` with the
        muscles' pressure time constant ``tau_p``, and the torque bounded by the pair's
        capacity ``c sigma`` (``ideal=True``: by ``c sigma_max`` at any stiffness, the
        ideal actuator).

        Raises:
            InvalidInputError: ``j`` is not a joint index, or ``q`` is not ``nq`` finite angles.
        """
        if isinstance(j, bool) or not isinstance(j, int | np.integer) or not 0 <= j < self.nq:
            raise InvalidInputError(f"joint index must be in [0, {self.nq}), got {j!r}")
        q = np.zeros(self.nq) if q is None else np.asarray(q, dtype=float)
        if q.shape != (self.nq,) or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"q must be {self.nq} finite angles (rad), got {q!r}")
        inertia = float(pin.crba(self.model, self.model.createData(), q)[j, j])
        act = self.actuators[int(j)]
        rate = (act.sigma_max - act.sigma_min) / act.pressure_time_constant
        return act.to_vsa_joint(inertia, sigma_rate_max=rate, coupled=not ideal)


def available_arms() -> list[str]:
    """Names of the arms shipped in ``models/`` (folders holding ``<name>.urdf``)."""
    return available_robots()


def load_arm(name: str = "softarm") -> Arm:
    """Load a shipped arm by name (default: the 3-dof SoftArm-like arm).

    Raises:
        ModelError: the name is unknown (the message lists the available arms),
            or a file is missing, unreadable or holds out-of-range parameters
            (the message names the file and the problem).
    """
    available = available_arms()
    if name not in available:
        raise ModelError(f"no arm named {name!r} in models/; available: {', '.join(available)}")
    folder = models_dir() / name
    return load_arm_from_files(folder / f"{name}.urdf", folder / ACTUATOR_FILE, name=name)


def load_arm_from_files(urdf_path: Path | str, actuator_path: Path | str, name: str = "") -> Arm:
    """Load a user's own arm from a URDF file and a McKibben actuator file (TOML).

    The URDF gives the kinematics, inertias, joint limits and collision shapes;
    it cannot hold the variable-stiffness actuators, which the actuator file
    gives (the format of the shipped ``models/softarm/actuators.toml``; a
    complete example for a two-joint arm is on the docs page "Your own robot",
    section "Your own actuators"):

    * ``format = 1``;
    * one ``[joints.NAME]`` table for each joint of the URDF, named as the
      joint, with the twelve keys of
      :class:`~safe_brachistochrone.hardware.mckibben.McKibbenPair` (SI units):
      ``pulley_radius`` (m), ``muscle_rest_length`` (m), ``muscle_radius`` (m),
      ``braid_angle_deg`` (deg), ``rest_contraction``, ``max_contraction``,
      ``muscle_pressure_max`` (Pa), ``total_pressure_max`` (Pa),
      ``total_pressure_min`` (Pa), ``pressure_time_constant`` (s),
      ``rotor_inertia`` (kg m^2), ``damping`` (N m s/rad);
    * optionally ``[collision] capsule_links = [...]``: links whose URDF
      cylinders become capsules of the same radius and length;
    * optionally ``[levels]`` ``max``, ``min``, ``cf_vst_b_floor``: the
      paper's stiffness levels as fractions of the largest total pressure
      (default 1.0, 0.68, 0.30), none below a joint's softest setting.

    Args:
        urdf_path: the URDF file; every moving joint's link needs collision
            geometry (``package://`` mesh paths are not resolved: no package
            folder is searched).
        actuator_path: the actuator file.
        name: the arm's name (default: the URDF file's stem).

    Raises:
        ModelError: a file is missing or unreadable, a joint has no table, a
            table misses a key or has an unknown one, or a value is out of its
            range (the message names the file, the joint and the key).
    """
    urdf_path = Path(urdf_path)
    actuator_path = Path(actuator_path)
    model, collision_model = read_urdf(urdf_path)
    table = _read_toml(actuator_path)
    actuators, levels, capsule_links = _parse_actuators(table, model, actuator_path)
    make_capsules(model, collision_model, capsule_links, actuator_path)
    check_geometry(model, collision_model, urdf_path)
    return Arm(
        name=name or urdf_path.stem,
        model=model,
        collision_model=collision_model,
        actuators=actuators,
        levels=levels,
        urdf_path=urdf_path,
    )


def _read_toml(path: Path) -> dict:
    if not path.is_file():
        raise ModelError(f"{path}: actuator file not found")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{path}: not valid TOML: {exc}") from exc


def _parse_actuators(
    table: dict, model: pin.Model, path: Path
) -> tuple[tuple[McKibbenPair, ...], dict[str, float], list[str]]:
    if table.get("format") != ACTUATOR_FORMAT:
        raise ModelError(
            f"{path}: expected 'format = {ACTUATOR_FORMAT}', got {table.get('format')!r}"
        )
    joints = table.get("joints")
    if not isinstance(joints, dict):
        raise ModelError(f"{path}: missing [joints.<name>] tables")
    names = list(model.names)[1:]
    missing = [n for n in names if n not in joints]
    extra = [n for n in joints if n not in names]
    if missing or extra:
        raise ModelError(
            f"{path}: actuator tables must match the URDF joints {names}; "
            f"missing {missing}, not in the URDF {extra}"
        )
    actuators = tuple(
        McKibbenPair.from_mapping(joints[n], where=f"{path} [joints.{n}]") for n in names
    )
    levels = dict(table.get("levels", {"max": 1.0, "min": 0.68, "cf_vst_b_floor": 0.30}))
    for key, value in levels.items():
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value <= 1:
            raise ModelError(f"{path} [levels] {key} must be a fraction in (0, 1], got {value!r}")
    order = ["cf_vst_b_floor", "min", "max"]
    if sorted(levels) != sorted(order):
        raise ModelError(
            f"{path} [levels] must hold exactly {order}, got {sorted(levels)}", path=path
        )
    for lower, upper in zip(order, order[1:], strict=False):
        if levels[lower] > levels[upper]:
            raise ModelError(
                f"{path} [levels] need {' <= '.join(order)}, got {lower} = {levels[lower]} > "
                f"{upper} = {levels[upper]}",
                name=f"levels.{lower}",
                path=path,
            )
    for a, n in zip(actuators, names, strict=True):
        floor = a.total_pressure_min / a.total_pressure_max
        low = min(levels.values())
        if low < floor - 1e-12:
            raise ModelError(
                f"{path}: level {low} is below joint {n}'s softest setting {floor:.3f} "
                "(total_pressure_min / total_pressure_max)"
            )
    capsule_links = list(table.get("collision", {}).get("capsule_links", []))
    return actuators, levels, capsule_links
