"""Cases shared by the stiffness-law tests: the laws that are maps ``(qdot, F_R) -> sigma``,
and one motion of the arm for the MPC-VST tests."""

from __future__ import annotations

import numpy as np

from safe_brachistochrone.control.laws import Law

#: The laws that are maps (every law but MPC-VST).
MAPS = (Law.MAX, Law.MIN, Law.V_VST, Law.CF_VST_A, Law.CF_VST_B, Law.BLENDED)
#: One motion of the MPC tests: the base yaw from -0.9 to 0.9 rad, the others at their goal;
#: the injury bound's K per joint, N m/s.
Q0, GOAL, K = np.array([-0.9, -0.3, 0.9]), np.array([0.9, -0.3, 0.9]), [5.0, 8.0, 5.0]
