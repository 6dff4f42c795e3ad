"""The C-obstacle benchmark runs (quick) and its correctness figures hold."""

from __future__ import annotations

from cforce.benchmarks import cobstacle

KEYS = {
    "c_obstacle_ms",
    "naive_ms",
    "coal_octree_ms",
    "speedup_vs_coal_octree",
    "speedup_vs_naive",
    "atlas_build_s",
    "atlas_bytes",
    "local_query_ms",
    "agreement_with_exact",
}


def test_quick_benchmark_reports_every_figure() -> None:
    figures = cobstacle.run(quick=True)
    assert KEYS <= set(figures)
    assert figures["naive_agrees"] is True
    assert figures["agreement_with_exact"] == 1.0
    assert figures["exact_misses_outside_band"] == 0 == figures["exact_false_alarms_outside_band"]
    assert figures["atlas_bytes"] == figures["atlas_bytes_per_cell"] * figures["n_cells"]
    assert 0.0 < figures["occupied_fraction"] < 1.0
    for key in ("c_obstacle_ms", "naive_ms", "coal_octree_ms", "local_query_ms"):
        assert figures[key] > 0.0
