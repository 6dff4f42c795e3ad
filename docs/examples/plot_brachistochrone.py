"""
The safe brachistochrone of one joint: stiff and slow, fast and soft
====================================================================

The minimum-time rest-to-rest motion of one variable-stiffness joint whose
stiffness ``sigma`` and speed ``qdot`` keep the injury of an unforeseen impact
below a bound at every instant (Eq. 1 of the paper, ``f(sigma, v) <= K_sigma``;
Tonietti, Schiavi and Bicchi, ICRA 2005). With the paper's linear measure
``f(sigma, v) = sigma v``, wherever the bound is active the stiffness is
``K / |qdot|``: soft while fast, stiff while slow ("stiff and slow, fast and
soft", Bicchi and Tonietti). A looser bound buys a shorter motion, down to the
time of a rigid joint at full torque.

The joint is the base yaw of the shipped arm: its McKibben pair as the
optimiser's rotor-spring-link joint, with the arm's inertia about the yaw axis.
CasADi and IPOPT solve the problem.
"""

import os

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure

from safe_brachistochrone import load_arm
from safe_brachistochrone.injury.safety import LinearSafety
from safe_brachistochrone.ocp import SafeBrachistochrone

quick = bool(os.environ.get("SAFE_COEXISTENCE_QUICK"))
N = 30 if quick else 100
arm = load_arm()
inertia = pin.crba(arm.model, arm.model.createData(), np.zeros(arm.nq))
joint = arm.actuators[0].to_vsa_joint(link_inertia=float(inertia[0, 0]))
print(joint)

# %%
# Profiles under three injury bounds ``sigma |qdot| <= K`` (N m/s), from 0 to
# 1.2 rad.
q0, qf = 0.0, 1.2
bounds = (2.0, 6.0, 20.0)
solutions = {}
for K in bounds:
    sol = SafeBrachistochrone(joint, LinearSafety(K), q0=q0, qf=qf, N=N).solve()
    solutions[K] = sol
    ratio = np.max(sol.sigma * np.abs(sol.qdot)) / K
    print(
        f"K = {K:5.1f} N m/s: T* = {sol.T:.3f} s, sigma from {sol.sigma.min():.2f} to "
        f"{sol.sigma.max():.2f} N m/rad, top speed {np.abs(sol.qdot).max():.2f} rad/s, "
        f"max sigma|qdot|/K = {ratio:.3f}, solver: {sol.status}, re-check: {sol.violations}"
    )

# %%
# Under the tight bound (2 N m/s) the bound is active over nearly the whole
# motion: stiff at the start and the end, soft in the fast middle. Under the
# looser bounds it is active only around the top speed (right panel). Near the
# ends, where the joint is slow, the stiffness is free. The optimiser then
# takes a soft spring: the light rotor runs ahead and winds the spring up, which
# is faster than a stiff start. (Among profiles of equal time, the light
# regularisation of the transcription picks the stiffest.)
fig = Figure(figsize=(12, 3.4))
axes = fig.subplots(1, 3)
for K, sol in solutions.items():
    s = sol.t / sol.T
    axes[0].plot(s, sol.qdot, label=f"K = {K:g} N m/s")
    axes[1].plot(s, sol.sigma)
    axes[2].plot(s, sol.sigma * np.abs(sol.qdot) / K)
axes[1].axhline(joint.sigma_max, color="k", lw=0.5, ls="--")
axes[1].axhline(joint.sigma_min, color="k", lw=0.5, ls="--")
axes[0].set_ylabel("speed (rad/s)")
axes[1].set_ylabel("stiffness (N m/rad)")
axes[2].set_ylabel(r"$\sigma |\dot q| / K$")
for ax in axes:
    ax.set_xlabel("t / T*")
axes[0].legend(fontsize=8)
fig.tight_layout()
fig.savefig("brachistochrone_profiles.png", dpi=100)

# %%
# The trade-off: the optimal time against the allowed injury. The rigid
# bang-bang time ``2 sqrt(|qf - q0| (J_l + J_r) / u_max)`` bounds it from
# below; the speed allowed at the softest stiffness, ``K / sigma_min``, gives
# a second bound ``|qf - q0| sigma_min / K``.
Ks = np.geomspace(1.0, 40.0, 5 if quick else 12)
T_opt = np.array(
    [SafeBrachistochrone(joint, LinearSafety(K), q0=q0, qf=qf, N=N).solve().T for K in Ks]
)
T_rigid = 2.0 * np.sqrt(abs(qf - q0) * joint.total_inertia / joint.torque_max)
T_speed = abs(qf - q0) * joint.sigma_min / Ks
print("K (N m/s):", np.round(Ks, 2))
print("T* (s):   ", np.round(T_opt, 3))
print("T* / largest lower bound:", np.round(T_opt / np.maximum(T_rigid, T_speed), 4))

fig = Figure(figsize=(5, 3.6))
ax = fig.add_subplot()
ax.loglog(Ks, T_opt, "o-", label="safe brachistochrone T*")
ax.axhline(T_rigid, color="k", ls="--", lw=0.8, label="rigid joint at full torque")
ax.loglog(Ks, T_speed, "k:", lw=0.8, label=r"$|q_f - q_0|\, \sigma_{min} / K$")
ax.set_xlabel("injury bound K (N m/s)")
ax.set_ylabel("motion time (s)")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig("brachistochrone_tradeoff.png", dpi=100)
