"""
Re-solving from the current state: the principle of optimality at work
======================================================================

A controller that follows a minimum-time profile re-plans from the state it
measures. :meth:`~safe_brachistochrone.ocp.SafeBrachistochrone.resolve` does it
warm-started from the previous solution, with CasADi's ``sqpmethod`` and OSQP
as its QP solver. It keeps the nodes of the previous solution that are still
ahead, so from a state on that solution the rest of it is already optimal
(Bellman's principle of optimality): with the shifted multipliers it passes the
SQP's convergence test before any step. From a state off the plan (here the
link and the rotor 2 % slower than planned) the SQP has to move it, in a few
steps. IPOPT from the same states is the reference.
"""

import os
from dataclasses import replace

from matplotlib.figure import Figure

from safe_brachistochrone import LinearSafety, SafeBrachistochrone, VSAJoint
from safe_brachistochrone.ocp import Solver

quick = bool(os.environ.get("SAFE_COEXISTENCE_QUICK"))
N = 40 if quick else 100
joint = VSAJoint(
    link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=5.0, sigma_max=200.0
)
problem = SafeBrachistochrone(joint, LinearSafety(K_sigma=60.0), q0=0.0, qf=1.0, N=N)
plan = problem.solve()
print(f"plan: T* = {plan.T:.4f} s in {plan.iterations} IPOPT iterations")

# %%
# The state a quarter of the way along the plan, as measured, and the same
# state with the link and the rotor 2 % slower.
k = N // 4
on_plan = plan.state_at(k)
slower = replace(on_plan, qdot=0.98 * on_plan.qdot, theta_dot=0.98 * on_plan.theta_dot)
results = {}
for label, state in (("on the plan", on_plan), ("2 % slower", slower)):
    by_sqp = problem.resolve(state, warm_start=plan, solver=Solver.SQPMETHOD)
    by_ipopt = problem.resolve(state, warm_start=plan, solver=Solver.IPOPT)
    results[label] = (state.t, by_sqp)
    print(
        f"{label:12s}: T = {by_sqp.T:.5f} s ({by_sqp.iterations} SQP steps, "
        f"{1e3 * by_sqp.solve_time_s:.1f} ms), IPOPT {by_ipopt.T:.5f} s "
        f"({1e3 * by_ipopt.solve_time_s:.0f} ms), relative difference "
        f"{abs(by_sqp.T - by_ipopt.T) / by_ipopt.T:.1e}; rest of the plan "
        f"{plan.T - state.t:.5f} s; {by_sqp.N} intervals"
    )

# %%
# On the plan the re-solve is the rest of the plan. The slower start takes a
# little longer, and the stiffness again follows ``K / |qdot|`` wherever the
# bound is active.
fig = Figure(figsize=(10, 3.6))
ax_v, ax_s = fig.subplots(1, 2, sharex=True)
ax_v.plot(plan.t, plan.qdot, "k-", lw=3, alpha=0.3, label="plan")
ax_s.plot(plan.t, plan.sigma, "k-", lw=3, alpha=0.3)
for (label, (t0, sol)), style in zip(results.items(), ("C0--", "C3-"), strict=True):
    ax_v.plot(t0 + sol.t, sol.qdot, style, label=f"re-solved {label}")
    ax_s.plot(t0 + sol.t, sol.sigma, style)
ax_v.set(xlabel="t (s)", ylabel="link speed (rad/s)")
ax_s.set(xlabel="t (s)", ylabel="stiffness (N m/rad)")
ax_v.legend(fontsize=8)
fig.tight_layout()
fig.savefig("resolve.png", dpi=110)
