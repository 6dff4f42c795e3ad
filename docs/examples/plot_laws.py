"""
Stiffness laws: Table I and the laws against the optimum
========================================================

The real-time stiffness laws of Section IV map the joint speed and the
repulsive C-force to a stiffness:

* MAX (100 %) and MIN (68 %);
* V-VST, ``P_t = K1 / |qdot|``;
* CF-VST, ``P_t = K2 / |F_R|`` (variant a: 68-100 %, b: 30-100 %);
* the blended law ``P_t = (K1 - gamma |F_R|) / |qdot|``.

First the laws themselves, then the paper's Table I simulated on the shipped
arm: a free step and a clamped collision with a force sensor. Last, every law
beside the safe brachistochrone on one joint, with the vision working and
failing.
"""

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from safe_brachistochrone import (
    BlendedVST,
    CForceVST,
    CompareScenario,
    MaxStiffness,
    MinStiffness,
    Table1Setup,
    VelocityVST,
    compare_laws,
    load_arm,
    table1,
)
from safe_brachistochrone.compare import plot_comparison
from safe_brachistochrone.table_i import plot_table1

quick = bool(os.environ.get("SAFE_COEXISTENCE_QUICK"))
arm = load_arm()

# %%
# The laws on the base yaw: stiffness against speed with no obstacle seen, and
# against the C-force at a fixed speed. V-VST keeps ``sigma |qdot| = K_sigma``
# (6 N m/s here) between its saturations; CF-VST softens only when the vision
# reports a risk. The blended law is V-VST whose allowance shrinks with
# ``|F_R|``.
K_sigma = 6.0
spp = np.array([a.stiffness_per_pressure for a in arm.actuators])
K1 = K_sigma / spp
K2 = 0.5 * arm.sigma_max / spp  # CF-VST leaves 100 % once |F_R| > 0.5 N m
laws = {
    "MAX": MaxStiffness(arm),
    "MIN": MinStiffness(arm),
    "V-VST": VelocityVST(K1, actuators=arm),
    "CF-VSTa": CForceVST.variant_a(K2, actuators=arm),
    "CF-VSTb": CForceVST.variant_b(K2, actuators=arm),
    "blended": BlendedVST(K1, gamma=0.1 * K1, actuators=arm),
}
speed = np.linspace(0.0, 3.0, 301)
force = np.linspace(0.0, 8.0, 301)
zeros = np.zeros((speed.size, arm.nq))
fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 3.6))
styles = ("-", "-", "--", "-.", ":", (0, (5, 1, 1, 1)))  # overlapping curves stay visible
for (name, law), style in zip(laws.items(), styles, strict=True):
    qdot = zeros.copy()
    qdot[:, 0] = speed
    ax0.plot(speed, law.fraction(qdot)[:, 0] * 100, ls=style, lw=2, label=name)
    F_R = zeros.copy()
    F_R[:, 0] = force
    ax1.plot(force, law.fraction(np.full_like(F_R, 1.2), F_R)[:, 0] * 100, ls=style, lw=2, label=name)
ax0.set_xlabel("base yaw speed (rad/s), F_R = 0")
ax1.set_xlabel("|F_R| on the base yaw (N m), at 1.2 rad/s")
for ax in (ax0, ax1):
    ax.set_ylabel("stiffness (% of 100 %)")
ax0.legend(fontsize=7)
fig.tight_layout()
fig.savefig("laws.png", dpi=100)

# %%
# Table I in simulation, beside the paper's numbers from the real arm. The
# numbers cannot match, since the arm's masses had to be chosen. The pattern
# should: MIN overshoots most; V-VST clamps as hard as MAX; CF-VSTb has the
# lowest peak force and impulse.
setup = Table1Setup(free_duration=2.0, clamp_window=1.0) if quick else Table1Setup()
result = table1(setup)
table = result.to_json()
rows = (
    ("overshoot_pct", "Overshoot %"),
    ("mean_error_rad", "Mean error (rad)"),
    ("peak_force_N", "Peak force (N)"),
    ("impulse_3s_Ns", f"Impulse {setup.clamp_window:g} s (N s)"),
)
print(f"{'':18s}" + "".join(f"{c:>18s}" for c in table["columns"]))
for key, label in rows:
    cells = (f"{table[key][c]:8.2f} ({table['paper'][key][c]:6.2f})" for c in table["columns"])
    print(f"{label:18s}" + "".join(f"{cell:>18s}" for cell in cells))
print("(simulated, the paper's in brackets; the paper's impulse is over 3 s)")
for path in plot_table1(result, "."):
    print("saved", path)

# %%
# Every law against the safe brachistochrone on one joint under
# ``sigma |qdot| <= K``, a person seen just past the goal. ``T / T*`` is the
# price of a closed-form law. The largest ``sigma |qdot| / K`` must stay at or
# below 1, and does so for every law while the vision works. With the vision
# failed, CF-VST stays stiff at speed and breaks the bound; the blended law
# falls back to V-VST and keeps it.
scenario = CompareScenario(N=40, duration=2.5, physics_dt=5e-4) if quick else CompareScenario()
comparison = compare_laws(scenario, gamma_sweep=not quick)
print(f"T* = {comparison.T_opt:.3f} s")
for name, figures in comparison.to_json()["laws"].items():
    print(f"{name:22s} T/T* = {figures['T_ratio']:5.2f}   max sigma|qdot|/K = {figures['max_injury_ratio']:5.2f}")
for path in plot_comparison(comparison, "."):
    print("saved", path)
