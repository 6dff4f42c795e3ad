"""The hardware of Sec. IV: the variable stiffness actuator and the antagonistic McKibben pair.

The variable-stiffness joint of the safe brachistochrone, rotor, spring and
link (:mod:`~safe_brachistochrone.hardware.vsa`); the SoftArm's antagonistic
pair of McKibben muscles that realises it, its torque and stiffness as
functions of the two pressures (:mod:`~safe_brachistochrone.hardware.mckibben`)
and their inverse (:mod:`~safe_brachistochrone.hardware.pressure_inverse`);
the arm that carries three such joints, loaded from ``models/``
(:mod:`~safe_brachistochrone.hardware.arm`), and its rigid-body dynamics as
CasADi functions (:mod:`~safe_brachistochrone.hardware.dynamics`).
"""

from safe_brachistochrone.hardware.arm import (
    ACTUATOR_FILE,
    ACTUATOR_FORMAT,
    Arm,
    available_arms,
    load_arm,
    load_arm_from_files,
)
from safe_brachistochrone.hardware.dynamics import CasadiDynamics
from safe_brachistochrone.hardware.mckibben import McKibbenBank, McKibbenPair
from safe_brachistochrone.hardware.pressure_inverse import PressureSolution
from safe_brachistochrone.hardware.vsa import VSAJoint

__all__ = [
    "ACTUATOR_FILE",
    "ACTUATOR_FORMAT",
    "Arm",
    "CasadiDynamics",
    "McKibbenBank",
    "McKibbenPair",
    "PressureSolution",
    "VSAJoint",
    "available_arms",
    "load_arm",
    "load_arm_from_files",
]
