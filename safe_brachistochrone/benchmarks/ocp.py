"""Safe brachistochrone solve times: one joint N = 200 cold, warm SQP re-solve, the arm N = 100.

Each figure is printed beside a plain formulation measured in the same run
(no expansion of the MX graph to SX, and a cold IPOPT start instead of the
warm SQP), and their ratio. Goals: cold one-joint solve <= 0.3 s,
warm re-solve >= 10 times faster than cold, the arm <= 10 s.
``cold_s``, ``cold_plain_s``, ``warm_s``, ``warm_speedup_vs_cold`` and
``warm_T_rel_diff_vs_ipopt`` repeat the one-joint figures under short names: the
warm re-solve off the plan (the perturbed state below) against a cold IPOPT re-solve
from that state, and its T against IPOPT's; ``warm_on_plan_*`` the re-solve from node
N / 10 of the cold solution itself (0 SQP steps: the rest of the plan is optimal).
``mpc_*``: MPC-VST's own horizon (its settings: N = 20), its warm SQP re-solve (at most the
controller's two steps) one period into its plan from a state 0.01 % (``near``) and
1 % (``perturbed``) slower, against a cold IPOPT solve from that state, in CPU ms (one
core) and wall ms, with their ratio, beside a fixed reference computation
(``mpc_reference_ms``) of the same run.
The ``resolve_perturbed_*`` figures repeat the re-solve from node N / 10 with link and
rotor 1 % slower than planned, off the previous optimum (1 % is a stated size, not yet
derived from the closed loop's measurement and model errors), and the
``resolve_near_*`` ones from 0.01 % slower (within ``SafeBrachistochrone.ON_PATH``,
so the previous multipliers are kept), each beside a cold IPOPT re-solve from the
same state; ``arm_resolve_*`` the arm's
warm re-solve from node 10 of its solution, beside IPOPT warm-started there.
``family_*``: a family of seeded one-joint problems nobody tuned (:func:`family_problems`:
fixed and variable stiffness, ideal and McKibben-coupled, long motions over many
oscillation periods, N from 25 to 400; the quick run caps N at 50), each solved from
nothing (the build included) with the guarded solve and with the plain one (one IPOPT run
from the guess): median and worst time, successes, and how often the plain solve stopped
more than 1 % above the guarded one (a local minimum).
``issue_*`` and ``formulation_*``: the cold solve (build included, CPU seconds of this
process, :func:`time.process_time`) of the current formulation (one copy of ``T`` per
interval, the variable-stiffness guard's third solve only when needed) beside the plain,
previous one (a single ``T``, three solves always) in the same run, as ratios
``plain / current``, with the largest relative difference of their ``T``: ``issue_*`` the
issue's joint (0.05, 0.05 kg m^2, 10 N m, ``sigma_max`` 200 N m/rad, ``K`` 60 N m/s, 1 rad)
at fixed (200) and variable stiffness (5-200 N m/rad) and ``N`` = 50, 200, 400;
``formulation_*`` the first problems of :func:`family_problems` solved at each of those
``N``: median and worst; ``arm_cold_cpu_s`` and ``arm_plain_formulation_cpu_s`` the arm's
(below) built and solved cold in both formulations.
``speed_*``: the one-joint cold solve (a new problem each time, its solver built and
nothing cached, so every figure is a first build plus its solve; CPU seconds of this
process) on the new path (the fixed-stiffness certificate's linear program of
:mod:`~safe_brachistochrone.ocp.feasibility` asked on the grid of times of
:mod:`~safe_brachistochrone.ocp.certificate`; at fixed stiffness IPOPT's adaptive barrier
never falling back to monotone mode) beside the previous path, the reference
(``reference_path``), on the same problems in the same run: the issue's joint at fixed
and variable stiffness (``speed_issue_*``) and the first problems of
:func:`family_problems` (``speed_family_*``: median and worst) at ``N`` = 50, 200, 400,
with the ratios ``reference / new``, the largest relative difference of ``T`` and the
largest ratio ``T_new / T_reference`` (``T_ratio``: below 1 where the previous certificate
let a local minimum through, as on the issue's fixed joint at ``N = 50``; never above it,
since the grid only adds faster motions), and how many solves met the goal of 1 s
(``speed_within_goal``).
All other times are wall-clock seconds (keys ending in ``_s``).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from cforce.benchmarks.kit import median_time
from safe_brachistochrone.control.mpc import MPCProblem
from safe_brachistochrone.experiments.mpc_vst import MPCSettings, reference_ms
from safe_brachistochrone.hardware.arm import load_arm
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import ISO15066Safety, LinearSafety
from safe_brachistochrone.ocp import JointState, SafeBrachistochrone, Solver

SQP, IPOPT = Solver.SQPMETHOD, Solver.IPOPT


def _slower(state: JointState, eps: float) -> JointState:
    """``state`` with link and rotor speeds ``1 - eps`` times as fast."""
    return replace(state, qdot=(1 - eps) * state.qdot, theta_dot=(1 - eps) * state.theta_dot)


def _joint(quick: bool) -> dict:
    """The one joint: cold solve, plain baseline, and the warm re-solves (module docstring)."""
    out: dict = {}
    joint = VSAJoint(
        link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=5.0, sigma_max=200.0
    )
    N = 50 if quick else 200
    repeat = 1 if quick else 3
    problem = SafeBrachistochrone(joint, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=N)
    sol = problem.solve()  # builds the solver once
    cold_s = median_time(lambda: problem.solve(), repeat=repeat)
    plain_s = median_time(lambda: problem.solve(expand=False), repeat=repeat)
    out["joint_N"] = N
    out["joint_T_s"] = sol.T
    out["joint_cold_s"] = cold_s
    out["joint_cold_plain_no_expand_s"] = plain_s
    out["joint_cold_speedup_vs_plain"] = plain_s / cold_s
    # The warm re-solve from node N / 10 of the cold solution (on the previous optimum,
    # where the rest of it is a KKT point of the re-solve on its own grid), and from the
    # same state with link and rotor 0.01 % slower (near it: its multipliers kept) and
    # 1 % slower (off it: the SQP must move, from zero multipliers).
    on_path = sol.state_at(N // 10)
    states = (
        ("", on_path),
        ("_near", _slower(on_path, 1e-4)),
        ("_perturbed", _slower(on_path, 1e-2)),
    )
    for label, state in states:
        problem.resolve(state, warm_start=sol, solver=SQP)  # builds the solver once
        warm_s = median_time(
            lambda s=state: problem.resolve(s, warm_start=sol, solver=SQP), repeat=repeat
        )
        cold_state_s = median_time(
            lambda s=state: problem.resolve(s, warm_start=None, solver=IPOPT), repeat=repeat
        )
        by_ipopt = problem.resolve(state, warm_start=sol, solver=IPOPT)
        by_sqp = problem.resolve(state, warm_start=sol, solver=SQP)
        out[f"resolve{label}_warm_sqp_s"] = warm_s
        out[f"resolve{label}_sqp_iterations"] = by_sqp.iterations
        out[f"resolve{label}_sqp_success"] = by_sqp.success
        out[f"resolve{label}_cold_ipopt_s"] = cold_state_s
        out[f"resolve{label}_speedup_vs_cold_resolve"] = cold_state_s / warm_s
        out[f"resolve{label}_speedup_vs_cold_solve"] = cold_s / warm_s
        out[f"resolve{label}_T_rel_diff_sqp_vs_ipopt"] = abs(by_sqp.T - by_ipopt.T) / by_ipopt.T
    out["resolve_cold_plain_ipopt_s"] = median_time(
        lambda: problem.resolve(on_path, warm_start=None, solver=IPOPT, expand=False),
        repeat=repeat,
    )
    out["resolve_speedup_vs_cold_plain"] = (
        out["resolve_cold_plain_ipopt_s"] / out["resolve_warm_sqp_s"]
    )
    # Short names: cold IPOPT solve, its plain (unexpanded) baseline, and the warm SQP
    # re-solve from the perturbed state (off the plan, as a controller measures it)
    # against a cold IPOPT re-solve from that state; the on-plan figure as warm_on_plan_*.
    out["cold_s"] = cold_s
    out["cold_plain_s"] = plain_s
    out["warm_s"] = out["resolve_perturbed_warm_sqp_s"]
    out["warm_speedup_vs_cold"] = out["resolve_perturbed_speedup_vs_cold_resolve"]
    out["warm_on_plan_s"] = out["resolve_warm_sqp_s"]
    out["warm_on_plan_speedup_vs_cold_solve"] = cold_s / out["resolve_warm_sqp_s"]
    out["warm_T_rel_diff_vs_ipopt"] = out["resolve_perturbed_T_rel_diff_sqp_vs_ipopt"]
    return out


def _mpc(quick: bool) -> dict:
    """MPC-VST's horizon (:class:`~safe_brachistochrone.control.mpc.MPCProblem`) with the
    controller's :class:`~safe_brachistochrone.experiments.mpc_vst.MPCSettings`, on the
    comparison's joint and bound: the warm re-solve one period (20 ms) into its plan, with
    link and rotor 0.01 % (near) and 1 % slower (perturbed), beside a cold IPOPT solve from
    the same state; CPU (one core) and wall ms."""
    joint = load_arm().vsa_joint(0)
    st = MPCSettings()
    problem = MPCProblem(joint, 1.2, st.N, st.substeps, st.period, sqp_iterations=st.sqp_iterations)
    plan = problem.solve(np.zeros(4), joint.sigma_max, 0.0, 6.0)
    nodes = np.linspace(0.0, plan.T, plan.N + 1)
    t0, sigma = 0.02, plan.controls_at(0.02)[1]
    on_plan = np.array([np.interp(t0, nodes, row) for row in plan.x])
    out: dict = {"mpc_N": problem.N, "mpc_sqp_iterations": problem.sqp_iterations}
    for label, eps in (("near", 1e-4), ("perturbed", 1e-2)):
        x = on_plan * [1.0, 1.0 - eps, 1.0, 1.0 - eps]
        runs: dict = {"warm": [], "cold": []}
        for _ in range(2 if quick else 9):
            runs["warm"].append(problem.solve(x, sigma, t0, 6.0, warm=plan))
            runs["cold"].append(problem.solve(x, sigma, t0, 6.0))
        out[f"mpc_{label}_resolve_success"] = all(r.success for r in runs["warm"])
        for kind, sols in runs.items():
            out[f"mpc_{label}_{kind}_cpu_ms"] = float(np.median([1e3 * r.cpu_time_s for r in sols]))
            out[f"mpc_{label}_{kind}_wall_ms"] = float(
                np.median([1e3 * r.solve_time_s for r in sols])
            )
        cold, warm = out[f"mpc_{label}_cold_cpu_ms"], out[f"mpc_{label}_warm_cpu_ms"]
        out[f"mpc_{label}_warm_speedup_vs_cold"] = cold / warm
        out[f"mpc_{label}_T_rel_diff_vs_cold"] = abs(runs["warm"][0].T - runs["cold"][0].T) / (
            runs["cold"][0].T
        )
    out["mpc_warm_speedup_vs_cold"] = out["mpc_perturbed_warm_speedup_vs_cold"]
    out["mpc_reference_ms"] = reference_ms()
    out["mpc_perturbed_warm_vs_reference"] = (
        out["mpc_perturbed_warm_cpu_ms"] / (out["mpc_reference_ms"])
    )
    return out


def _arm() -> dict:
    """The arm at N = 100: cold solve, plain baseline, warm re-solve from node 10."""
    out: dict = {}
    arm = load_arm()
    q0, qf = np.array([0.0, 0.2, 0.5]), np.array([1.0, -0.3, 1.2])
    make = lambda: SafeBrachistochrone.for_arm(  # noqa: E731
        arm, ISO15066Safety("chest"), q0, qf, N=100
    )
    start = time.process_time()
    arm_problem = make()
    arm_sol = arm_problem.solve()
    out["arm_cold_cpu_s"] = time.process_time() - start
    plain_s, plain_sol = _cold_cpu(make, True)
    out["arm_plain_formulation_cpu_s"] = plain_s
    out["arm_speedup_vs_plain_formulation"] = plain_s / out["arm_cold_cpu_s"]
    out["arm_T_rel_diff_vs_plain_formulation"] = abs(arm_sol.T / plain_sol.T - 1.0)
    out["arm_N"] = 100
    out["arm_T_s"] = arm_sol.T
    out["arm_success"] = arm_sol.success
    out["arm_status"] = arm_sol.status
    out["arm_iterations"] = arm_sol.iterations
    out["arm_solve_s"] = arm_sol.solve_time_s
    plain_arm = arm_problem.solve(expand=False)
    out["arm_plain_no_expand_s"] = plain_arm.solve_time_s
    out["arm_speedup_vs_plain"] = plain_arm.solve_time_s / arm_sol.solve_time_s
    # The arm's warm re-solve from node 10 (the SQP solver built by the first call).
    arm_state = arm_sol.state_at(10)
    arm_problem.resolve(arm_state, warm_start=arm_sol, solver=SQP)
    arm_warm_s = median_time(
        lambda: arm_problem.resolve(arm_state, warm_start=arm_sol, solver=SQP), repeat=3
    )
    arm_warm = arm_problem.resolve(arm_state, warm_start=arm_sol, solver=SQP)
    arm_ipopt = arm_problem.resolve(arm_state, warm_start=arm_sol, solver=IPOPT)
    out["arm_resolve_warm_sqp_s"] = arm_warm_s  # the whole call, as warm_s
    out["arm_resolve_sqp_iterations"] = arm_warm.iterations
    out["arm_resolve_warm_ipopt_s"] = arm_ipopt.solve_time_s
    out["arm_resolve_speedup_vs_cold_solve"] = arm_sol.solve_time_s / arm_warm_s
    out["arm_resolve_T_rel_diff_sqp_vs_ipopt"] = abs(arm_warm.T - arm_ipopt.T) / arm_ipopt.T
    return out


def family_problems(seed: int, count: int) -> list[tuple[VSAJoint, float, float, int]]:
    """``count`` seeded one-joint problems ``(joint, K_sigma (N m/s), dq (rad), N)``.

    Link and rotor inertia 0.01-0.2 kg m^2, torque 2-20 N m, ``sigma_max`` 20-2000 N m/rad,
    half of them at fixed stiffness and the rest over a range down to 10 % of it, a third
    McKibben-coupled (``c`` from ``torque_max / sigma_max``), motions 0.2-2 rad, ``K`` such
    that the speed limit at ``sigma_max`` is 0.3-3 rad/s, and ``N`` 25-400.
    """
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        sigma_max = float(10 ** rng.uniform(np.log10(20), np.log10(2000)))
        torque = float(rng.uniform(2, 20))
        fixed = i % 2 == 0
        joint = VSAJoint(
            link_inertia=float(rng.uniform(0.01, 0.2)),
            rotor_inertia=float(rng.uniform(0.01, 0.2)),
            torque_max=torque,
            sigma_min=sigma_max if fixed else float(rng.uniform(0.1, 1.0)) * sigma_max,
            sigma_max=sigma_max,
            torque_per_stiffness=torque / sigma_max if i % 3 == 1 else None,
        )
        K = float(rng.uniform(0.3, 3.0)) * sigma_max
        out.append((joint, K, float(rng.uniform(0.2, 2.0)), int(rng.integers(25, 401))))
    return out


#: The quick run's family: its problems at ``N`` at most this (the full run keeps theirs).
QUICK_FAMILY_N = 50


def _family(quick: bool) -> dict:
    """The guarded and the plain solve over :func:`family_problems` (module docstring).

    ``quick``: the first four problems at ``N`` at most :data:`QUICK_FAMILY_N` (at their own
    ``N``, 222-365, the first one's linear-programme certificate alone takes about 30 s).
    """
    guarded_s, plain_s, successes, local = [], [], 0, 0
    problems = family_problems(2026, 4 if quick else 12)
    if quick:
        problems = [(j, K, dq, min(N, QUICK_FAMILY_N)) for j, K, dq, N in problems]
    for joint, K, dq, N in problems:
        times = {}
        for guard in (True, False):
            start = time.perf_counter()
            sol = SafeBrachistochrone(joint, LinearSafety(K_sigma=K), 0.0, dq, N=N).solve(
                guard=guard
            )
            times[guard] = (time.perf_counter() - start, sol)
        guarded_s.append(times[True][0])
        plain_s.append(times[False][0])
        successes += times[True][1].success
        if times[True][1].success and times[False][1].T > 1.01 * times[True][1].T:
            local += 1
    return {
        "family_problems": len(problems),
        "family_successes": successes,
        "family_median_s": float(np.median(guarded_s)),
        "family_worst_s": float(np.max(guarded_s)),
        "family_plain_median_s": float(np.median(plain_s)),
        "family_plain_worst_s": float(np.max(plain_s)),
        "family_plain_local_minima": local,
    }


def plain_formulation(problem: SafeBrachistochrone) -> SafeBrachistochrone:
    """``problem`` set to the previous formulation: one ``T``, the guard's three solves."""
    problem.set_time_lifting(False)
    problem.plain_guard = True
    return problem


def _cold_cpu(make, plain: bool):
    """``(CPU s, solution)`` of building ``make()`` and its cold solve, current or plain."""
    start = time.process_time()
    problem = make()
    sol = (plain_formulation(problem) if plain else problem).solve()
    return time.process_time() - start, sol


def _pair(make) -> tuple[float, float, float, bool]:
    """``(current CPU s, plain CPU s, |T / T_plain - 1|, both succeeded)`` of ``make``."""
    (new_s, new), (old_s, old) = _cold_cpu(make, False), _cold_cpu(make, True)
    return new_s, old_s, abs(new.T / old.T - 1.0), bool(new.success and old.success)


def _formulations(quick: bool) -> dict:
    """The issue's joint and the family at several ``N``, current and plain (docstring)."""
    out: dict = {}
    cases = (("variable", 5.0),) if quick else (("fixed", 200.0), ("variable", 5.0))
    grid = (50,) if quick else (50, 200, 400)
    for kind, sigma_min in cases:
        joint = VSAJoint(0.05, 0.05, 10.0, sigma_min, 200.0)
        for N in grid:
            make = lambda j=joint, n=N: SafeBrachistochrone(  # noqa: E731
                j, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=n
            )
            new_s, old_s, diff, ok = _pair(make)
            key = f"issue_{kind}_N{N}"
            out |= {f"{key}_cpu_s": new_s, f"{key}_plain_cpu_s": old_s}
            out |= {f"{key}_speedup_vs_plain": old_s / new_s, f"{key}_T_rel_diff": diff}
            out[f"{key}_success"] = ok
    rows = []
    for joint, K, dq, _ in family_problems(2026, 2 if quick else 6):
        for N in (25,) if quick else grid:
            rows.append(
                _pair(
                    lambda j=joint, k=K, d=dq, n=N: SafeBrachistochrone(
                        j, LinearSafety(K_sigma=k), 0.0, d, N=n
                    )
                )  # fmt: skip
            )
    new, old, diff, ok = (np.array(c) for c in zip(*rows, strict=True))
    out |= {
        "formulation_solves": len(rows),
        "formulation_successes": int(ok.sum()),
        "formulation_median_cpu_s": float(np.median(new)),
        "formulation_worst_cpu_s": float(np.max(new)),
        "formulation_plain_median_cpu_s": float(np.median(old)),
        "formulation_plain_worst_cpu_s": float(np.max(old)),
        "formulation_median_speedup_vs_plain": float(np.median(old) / np.median(new)),
        "formulation_worst_speedup_vs_plain": float(np.max(old) / np.max(new)),
        "formulation_T_rel_diff_max": float(np.max(diff[ok])) if ok.any() else math.nan,
    }
    return out


SPEED_GOAL_S = 1.0
"""The issue's goal for a one-joint cold solve at any ``N <= 400``, CPU s of one core."""


def _cold_cpu_lp(make, reference: bool):
    """``(CPU s, solution)`` of building ``make()`` and its cold solve on the new path or
    the reference one."""
    start = time.process_time()
    problem = make()
    problem.reference_path = reference
    sol = problem.solve()
    return time.process_time() - start, sol


def _speed(quick: bool) -> dict:
    """The ``speed_*`` figures of the module docstring."""
    out: dict = {}
    cases = [
        ("issue_fixed", VSAJoint(0.05, 0.05, 10.0, 200.0, 200.0), 60.0, 1.0),
        ("issue_variable", VSAJoint(0.05, 0.05, 10.0, 5.0, 200.0), 60.0, 1.0),
    ]
    family = [(None, j, K, dq) for j, K, dq, _ in family_problems(2026, 2 if quick else 6)]
    all_new = []
    for N in (50,) if quick else (50, 200, 400):
        rows = []
        for label, joint, K, dq in cases + family:
            make = lambda j=joint, k=K, d=dq, n=N: SafeBrachistochrone(  # noqa: E731
                j, LinearSafety(K_sigma=k), 0.0, d, N=n
            )
            (new_s, new), (ref_s, ref) = _cold_cpu_lp(make, False), _cold_cpu_lp(make, True)
            ratio = new.T / ref.T
            row = (new_s, ref_s, abs(ratio - 1.0), bool(new.success and ref.success), ratio)
            all_new.append(new_s)
            if label is None:
                rows.append(row)
                continue
            key = f"speed_{label}_N{N}"
            out |= {f"{key}_cpu_s": new_s, f"{key}_reference_cpu_s": ref_s}
            out |= {f"{key}_speedup_vs_reference": ref_s / new_s, f"{key}_T_rel_diff": row[2]}
            out[f"{key}_success"], out[f"{key}_T_ratio"] = row[3], ratio
        new, ref, diff, ok, ratio = (np.array(c) for c in zip(*rows, strict=True))
        key = f"speed_family_N{N}"
        out |= {
            f"{key}_solves": len(rows),
            f"{key}_successes": int(ok.sum()),
            f"{key}_median_cpu_s": float(np.median(new)),
            f"{key}_worst_cpu_s": float(np.max(new)),
            f"{key}_reference_median_cpu_s": float(np.median(ref)),
            f"{key}_reference_worst_cpu_s": float(np.max(ref)),
            f"{key}_worst_speedup_vs_reference": float(np.max(ref) / np.max(new)),
            f"{key}_T_rel_diff_max": float(np.max(diff[ok])) if ok.any() else math.nan,
            f"{key}_T_ratio_max": float(np.max(ratio[ok])) if ok.any() else math.nan,
        }
    out["speed_goal_s"] = SPEED_GOAL_S
    out["speed_solves"] = len(all_new)
    out["speed_within_goal"] = int(np.sum(np.array(all_new) <= SPEED_GOAL_S))
    out["speed_worst_cpu_s"] = float(np.max(all_new))
    return out


def run(quick: bool = False) -> dict:
    """The figures of the module docstring (the arm left out when ``quick``)."""
    out = _joint(quick) | _formulations(quick) | _speed(quick) | _family(quick) | _mpc(quick)
    if not quick:
        out |= _arm()
    return out
