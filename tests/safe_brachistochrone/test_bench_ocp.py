"""The OCP benchmark in its quick form: every figure is there and the solves agree.

Speeds are not asserted here (shared machines); `safe-brachistochrone bench ocp`
prints them with their baselines.
"""

import math

from safe_brachistochrone.benchmarks import ocp


def test_quick_benchmark_reports_agreeing_solves():
    out = ocp.run(quick=True)
    for key in ("cold_s", "cold_plain_s", "warm_s", "warm_speedup_vs_cold"):
        assert math.isfinite(out[key]) and out[key] > 0
    for label in ("", "_near", "_perturbed"):
        assert out[f"resolve{label}_sqp_success"]
        assert out[f"resolve{label}_T_rel_diff_sqp_vs_ipopt"] < 1e-4
        assert out[f"resolve{label}_speedup_vs_cold_resolve"] > 0
    # On the previous optimum its rest passes sqpmethod's convergence test as it is.
    assert out["resolve_sqp_iterations"] == 0
    assert "arm_solve_s" not in out  # the arm is left out of the quick run
    # The current formulation against the plain one, same problems in the same run: the
    # same T (both to IPOPT's tol 1e-9; 1e-4 relative is the brief's bar, measured 5e-8).
    assert out["issue_variable_N50_success"] and out["issue_variable_N50_T_rel_diff"] < 1e-4
    assert out["formulation_successes"] == out["formulation_solves"] == 2
    assert out["formulation_T_rel_diff_max"] < 1e-4
    assert out["formulation_median_speedup_vs_plain"] > 0
    # The new certificate against the previous one, same problems in the same run, every
    # solve a success, each figure a cold solve's CPU time. At variable stiffness the same T
    # (the same IPOPT solves; 1e-6 as in test_certificate_lp.py). At fixed stiffness the grid
    # certificate can only find faster motions (T_ratio <= 1 up to that 1e-6): on the issue's
    # joint at N = 50 the previous one certified the local minimum 3.76252 s, the grid finds
    # 3.51088 s (test_grid_certificate.py), so the ratio is below 1 there.
    for kind in ("fixed", "variable"):
        assert out[f"speed_issue_{kind}_N50_success"]
        assert out[f"speed_issue_{kind}_N50_cpu_s"] > 0
    assert out["speed_issue_variable_N50_T_rel_diff"] <= 1e-6
    assert out["speed_issue_fixed_N50_T_ratio"] < 0.99
    assert out["speed_family_N50_successes"] == out["speed_family_N50_solves"] == 2
    assert out["speed_family_N50_T_ratio_max"] <= 1 + 1e-6
    assert out["speed_solves"] == 4 and 0 <= out["speed_within_goal"] <= 4
    assert out["speed_worst_cpu_s"] >= out["speed_family_N50_worst_cpu_s"]
    # The family (at N <= 50 in the quick run): the guarded solve succeeds on all four.
    assert out["family_problems"] == out["family_successes"] == 4
    assert 0 < out["family_median_s"] <= out["family_worst_s"]
    # MPC-VST's horizon: the warm SQP re-solve off its plan reaches the cold solve's T
    # (both to 1e-6; held to 1e-4 as the re-solves above, measured below 1e-5).
    for label in ("near", "perturbed"):
        assert out[f"mpc_{label}_resolve_success"]
        assert out[f"mpc_{label}_T_rel_diff_vs_cold"] < 1e-4
        assert out[f"mpc_{label}_warm_speedup_vs_cold"] > 0
