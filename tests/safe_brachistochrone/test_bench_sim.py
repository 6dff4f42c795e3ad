"""The simulator benchmark's figures (a very short run: the timing itself is not asserted)."""

from __future__ import annotations

from safe_brachistochrone.benchmarks import sim


def test_bench_sim_reports_every_case_against_its_baseline():
    out = sim.run(duration=0.8)
    assert out["simulated_s"] == 0.8 and out["goal_rtf"] == 5.0
    for case in ("mckibben_free", "mckibben_sensor", "vsa_free", "vsa_sensor"):
        figures = out[case]
        assert figures["rtf"] > 0 and figures["baseline_rtf"] > 0 and figures["speedup"] > 0
        assert figures["max_q_difference_rad"] < 1e-9  # the fast path is the same model
        assert isinstance(figures["meets_goal"], bool)
    assert out["mckibben_sensor"]["peak_force_N"] > 10.0  # the sensor is hit at about 0.5 s
