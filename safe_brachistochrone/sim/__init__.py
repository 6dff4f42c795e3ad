"""The arm simulator: the elastic variable-stiffness joints of Sec. IV under a 1 kHz controller.

The arm's rigid-body dynamics (Pinocchio) driven through its elastic joints,
McKibben pairs with pressure dynamics or rotor-spring-link VSA joints
(:mod:`~safe_brachistochrone.sim.elastic_joints`), touching bodies by penalty
contact (:mod:`~safe_brachistochrone.sim.contact`), as in the experiments of
Sec. VI; a run is a :class:`~safe_brachistochrone.sim.trajectory.Trajectory`
(:mod:`~safe_brachistochrone.sim.simulator`).
"""

from safe_brachistochrone.sim.contact import ContactBody, ContactSet, ForceSensor
from safe_brachistochrone.sim.elastic_joints import JointModel, McKibbenJoints, VSAJoints
from safe_brachistochrone.sim.pair_scalars import PairScalars
from safe_brachistochrone.sim.simulator import ArmSimulator, Command, Controller
from safe_brachistochrone.sim.trajectory import Trajectory

__all__ = [
    "ArmSimulator",
    "Command",
    "ContactBody",
    "ContactSet",
    "Controller",
    "ForceSensor",
    "JointModel",
    "McKibbenJoints",
    "PairScalars",
    "Trajectory",
    "VSAJoints",
]
