"""
Stiffness laws and the safety filter
====================================

The real-time stiffness laws of Section IV map the joint speed ``qdot`` and
the repulsive C-force ``F_R`` to a stiffness per joint, through the McKibben
pair's pressure-to-stiffness map. The safety filter (an exact closed form) then picks the
torque and stiffness closest to what the controller and the law ask for,
under the injury bound at the measured speed, the stiffness-dependent torque
capacity and the stiffness range.
"""

import numpy as np
from matplotlib.figure import Figure

from safe_brachistochrone import (
    BlendedVST,
    CForceVST,
    MaxStiffness,
    MinStiffness,
    SafetyFilter,
    VelocityVST,
    load_arm,
)

arm = load_arm()
K_sigma = 6.0  # N m/s: the linear injury bound sigma |qdot| <= K_sigma
vvst = VelocityVST.from_injury_bound(arm, K_sigma=K_sigma)
kp = np.array([a.stiffness_per_pressure for a in arm.actuators])
K2 = 0.5 * arm.sigma_max / kp  # CF-VST softens beyond |F_R| = 0.5 N m
laws = {
    "MAX": MaxStiffness(arm),
    "MIN": MinStiffness(arm),
    "V-VST": vvst,
    "CF-VSTb": CForceVST.variant_b(arm, K2=K2),
    "blended": BlendedVST(K1=vvst.K1, gamma=vvst.K1 / 10.0, actuators=arm),
}

# %%
# The base yaw's stiffness against the speed (no C-force) and against the C-force (at rest).
speed = np.linspace(0.0, 4.0, 200)
force = np.linspace(0.0, 10.0, 200)
fig = Figure(figsize=(9, 3.5))
ax1, ax2 = fig.subplots(1, 2)
for name, law in laws.items():
    ax1.plot(speed, law.stiffness(np.outer(speed, [1, 0, 0]))[:, 0], label=name)
    at_half = law.stiffness(np.full((200, 3), 0.5), np.outer(force, [1, 0, 0]))
    ax2.plot(force, at_half[:, 0], label=name)
ax1.set_xlabel("|qdot| (rad/s)")
ax1.set_ylabel("base yaw stiffness (N m/rad)")
ax2.set_xlabel("|F_R| (N m), at 0.5 rad/s")
ax1.legend(fontsize=7)
fig.tight_layout()
fig.savefig("stiffness_laws.png", dpi=100)

# %%
# The safety filter along a fast sinusoidal motion: V-VST asks for the
# stiffness, the controller for more torque than the joint can give.
filt = SafetyFilter.from_arm(arm, K_sigma=K_sigma, lo=0.3)
t = np.arange(0.0, 2.0, 1e-3)
qdot = np.outer(3.0 * np.sin(2 * np.pi * t), [1.0, 0.5, 0.5])
tau_C = np.outer(16.0 * np.cos(2 * np.pi * t), [1.0, 1.0, 1.0])
out = [filt.filter(tau_C[k], np.zeros(3), vvst.stiffness(qdot[k]), qdot[k]) for k in range(len(t))]
sigma = np.array([r.sigma for r in out])
tau = np.array([r.tau for r in out])
print("fallbacks:", sum(r.fallback for r in out))
print("mean OSQP iterations:", np.mean([r.iterations for r in out]))
ratio = [r.sigma * np.abs(qd) / K_sigma for r, qd in zip(out, qdot, strict=True)]
worst = max(float(np.max(x[r.bound_met])) for x, r in zip(ratio, out, strict=True))
print(f"largest sigma |qdot| / K where the bound can be met: {worst:.12f}")
fig = Figure(figsize=(7, 5))
ax1, ax2 = fig.subplots(2, 1, sharex=True)
ax1.plot(t, tau_C[:, 0], "k--", label="controller")
ax1.plot(t, tau[:, 0], label="filtered")
ax1.plot(t, arm.torque_per_stiffness[0] * sigma[:, 0], ":", label="capacity c sigma")
ax1.set_ylabel("yaw torque (N m)")
ax1.legend(fontsize=7)
ax2.plot(t, sigma[:, 0] * np.abs(qdot[:, 0]) / K_sigma)
ax2.axhline(1.0, color="r", lw=0.8)
ax2.set_ylabel("sigma |qdot| / K")
ax2.set_xlabel("time (s)")
fig.tight_layout()
fig.savefig("safety_filter.png", dpi=100)
