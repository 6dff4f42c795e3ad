"""
The shipped arm
===============

Load the 3-dof SoftArm-like arm, look at its joints, stiffness range and
torque capacity, and draw it at a few configurations.
"""

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure

from safe_brachistochrone import load_arm

arm = load_arm()
print(arm.joint_names)
print("sigma at 100 % (N m/rad):", np.round(arm.sigma_max, 2))
print("torque capacity at 100 % (N m):", np.round(arm.sigma_max * arm.torque_per_stiffness, 1))

# %%
# Forward kinematics with Pinocchio: the elbow and the tool frame in a side view.
model = arm.model
data = model.createData()
tool = model.getFrameId("tool")
fig = Figure(figsize=(5, 4))
ax = fig.add_subplot()
for q in ([0.0, 0.0, 0.0], [0.0, -0.6, 1.0], [0.0, 0.5, -0.8]):
    pin.framesForwardKinematics(model, data, np.array(q))
    points = [data.oMi[j].translation for j in range(1, model.njoints)] + [data.oMf[tool].translation]
    xz = np.array([[p[0], p[2]] for p in points])
    ax.plot(xz[:, 0], xz[:, 1], "o-", label=f"q = {q}")
ax.set_xlabel("x (m)")
ax.set_ylabel("z (m)")
ax.set_aspect("equal")
ax.legend(fontsize=7)
fig.savefig("arm_side_view.png", dpi=100)
