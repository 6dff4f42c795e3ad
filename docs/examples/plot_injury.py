"""
Injury against stiffness: HIC, peak force and ISO/TS 15066
==========================================================

An elastic robot hits a free body part: rotor ``m_r`` --spring ``sigma``--
link ``m_l`` --cover ``K_cov``-- body ``m_b``. A soft transmission decouples the
rotor from the impact, so the body meets only the link's mass; a stiff one
makes it meet both. The chain is linear until contact is lost, so
``HIC(sigma, v) = h(sigma) v^2.5`` and ``F(sigma, v) = g(sigma) v`` exactly:
one table at 1 m/s serves every speed. Turned around, each injury bound is a
speed limit ``v_max(sigma)``: the ``f(sigma, v) <= K_sigma`` of the paper's
Eq. 1 that the safe brachistochrone keeps at every instant.
"""

import os

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure

from safe_brachistochrone import load_arm
from safe_brachistochrone.injury import (
    BODY_REGIONS,
    hic_rigid,
    impact,
    injury_table,
    iso15066_max_speed,
    peak_force_rigid,
)
from safe_brachistochrone.injury.safety import HICSafety, ISO15066Safety, LinearSafety

quick = bool(os.environ.get("SAFE_COEXISTENCE_QUICK"))

# %%
# One impact at 1 m/s on a 4 kg head behind a 25 kN/m cover, with a 2 kg rotor
# and a 1 kg link joined by a 20 kN/m spring.
rotor, link, head, K_cov = 2.0, 1.0, 4.0, 25e3
hit = impact(sigma=2e4, v=1.0, rotor_mass=rotor, link_mass=link, body_mass=head, K_cov=K_cov)
print(f"HIC {hit.hic:.3f} over {hit.hic_window_s[0] * 1e3:.1f}-{hit.hic_window_s[1] * 1e3:.1f} ms, "
      f"peak force {hit.peak_force:.1f} N, impulse {hit.impulse:.2f} N s, {hit.contacts} contact phase(s)")

# %%
# ``h(sigma)`` and ``g(sigma)`` beside the two rigid limits: the link alone
# (sigma -> 0) and link plus rotor (sigma -> infinity), both in closed form.
sigmas = np.geomspace(1e2, 1e6, 12 if quick else 40)
table = injury_table(sigmas, rotor_mass=rotor, link_mass=link, body_mass=head, K_cov=K_cov)
limits = {
    "link alone": (hic_rigid(link, head, K_cov, 1.0), peak_force_rigid(link, head, K_cov, 1.0)),
    "rotor + link": (hic_rigid(rotor + link, head, K_cov, 1.0), peak_force_rigid(rotor + link, head, K_cov, 1.0)),
}
for name, (h, g) in limits.items():
    print(f"rigid, {name}: HIC {h:.3f}, peak force {g:.1f} N at 1 m/s")

# %%
# The curves are not monotone. With a very soft spring the body meets the link
# alone, once. With a stiffer one the rotor, still moving at the impact speed
# when the body has bounced off, later drives the link into the body a second
# time. The second contact is what sets the HIC at 10-100 N/m.
for sigma in (1.0, 10.0, 100.0, 1e4, 1e6):
    r = impact(sigma, 1.0, rotor, link, head, K_cov)
    print(f"sigma = {sigma:9.0f} N/m: HIC {r.hic:.3f} in the window from {r.hic_window_s[0]:.3f} s, "
          f"{r.contacts} contact phase(s)")

fig = Figure(figsize=(13, 3.5))
axes = fig.subplots(1, 3)
axes[0].plot(hit.t * 1e3, hit.force)
axes[0].set_xlabel("time (ms)")
axes[0].set_ylabel("contact force (N)")
axes[0].set_title("one impact, sigma = 20 kN/m, 1 m/s")
axes[1].semilogx(table.sigma, table.h, "o-", ms=3)
axes[2].semilogx(table.sigma, table.g, "o-", ms=3)
for ax, k in ((axes[1], 0), (axes[2], 1)):
    for (name, values), style in zip(limits.items(), ("--", ":"), strict=True):
        ax.axhline(values[k], color="k", ls=style, lw=0.8, label=f"rigid, {name}")
    ax.set_xlabel("transmission stiffness (N/m)")
    ax.legend(fontsize=7)
axes[1].set_ylabel("HIC at 1 m/s")
axes[2].set_ylabel("peak force at 1 m/s (N)")
fig.tight_layout()
fig.savefig("injury_tables.png", dpi=100)

# %%
# ISO/TS 15066: the largest relative speed of a rigid 4 kg effective robot
# mass against each body region (transient contact: twice the quasi-static force).
for name in BODY_REGIONS:
    print(f"{name:10s} v_max = {iso15066_max_speed(name, robot_mass=4.0):.3f} m/s")

# %%
# The speed limits of the shipped arm's base yaw (impact point 0.5 m from the
# axis): HIC of a head at most 0.1, the ISO hand limit, and the paper's linear
# rule ``sigma |qdot| <= K``. Each is what the safe brachistochrone enforces.
# On this arm the spring seen at the impact point is very soft
# (``sigma / lever^2`` = 2.4-24 N/m) and the rotor very light
# (``J_r / lever^2`` = 8 g). Whatever the stiffness, the body meets the link
# alone: the HIC and ISO bounds are flat, and only the paper's linear rule
# ties speed to stiffness.
arm = load_arm()
inertia = pin.crba(arm.model, arm.model.createData(), np.zeros(arm.nq))
joint = arm.actuators[0].to_vsa_joint(link_inertia=float(inertia[0, 0]))
s = np.geomspace(joint.sigma_min, joint.sigma_max, 50)
n_table = 10 if quick else 25
bounds = {
    "HIC <= 0.1 (head)": HICSafety(HIC_max=0.1, n_table=n_table).for_joint(joint),
    "ISO/TS 15066 hand": ISO15066Safety("hand", n_table=n_table).for_joint(joint),
    "sigma |qdot| <= 6 N m/s": LinearSafety(6.0).for_joint(joint),
}
fig = Figure(figsize=(5.5, 3.8))
ax = fig.add_subplot()
for name, limit in bounds.items():
    ax.loglog(s, limit.v_max(s), label=f"{name} (fit error {limit.fit_error:.1e})")
ax.set_xlabel("joint stiffness (N m/rad)")
ax.set_ylabel("largest safe joint speed (rad/s)")
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig("injury_speed_limits.png", dpi=100)
