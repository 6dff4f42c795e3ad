"""
Table I in simulation, and the laws against the optimum
=======================================================

The paper's Table I (Section VI-A): the arm steps its base yaw under the
Arimoto controller in free space, and lifts its shoulder into a force sensor
it then clamps, with five stiffness laws. The simulation reproduces the
paper's pattern (as ratios to MAX), not its numbers (see
:mod:`safe_brachistochrone.experiments.table_i` for the
task, the gains and why). Then every law drives one joint as fast as its
stiffness allows beside its own safe brachistochrone (its stiffness range,
the same simulator and clock), also when the vision fails
(:mod:`safe_brachistochrone.experiments.compare`).

The same figures come from ``safe-brachistochrone table1 --plot DIR`` and
``safe-brachistochrone compare --plot DIR``.
"""

import os
from pathlib import Path

from safe_brachistochrone.experiments import CompareScenario, Table1Setup, compare_laws, table1
from safe_brachistochrone.experiments.table_i import COLUMNS, PAPER_TABLE_I, pattern_sentences
from safe_brachistochrone.plotting.compare import plot_comparison
from safe_brachistochrone.plotting.table1 import plot_table1

quick = os.environ.get("SAFE_COEXISTENCE_QUICK") == "1"
small = {"free_duration": 1.0, "clamp_window": 0.5, "physics_dt": 1e-3}
setup = Table1Setup(**small) if quick else Table1Setup()
result = table1(setup)
figures = result.to_json()
print(f"{'':18s}" + "".join(f"{c:>9s}" for c in COLUMNS))
for key in ("overshoot_pct", "mean_error_rad", "peak_force_N", "impulse_3s_Ns"):
    print(f"{key:18s}" + "".join(f"{figures[key][c]:9.2f}" for c in COLUMNS))
    print(f"{'  paper':18s}" + "".join(f"{PAPER_TABLE_I[key][c]:9.2f}" for c in COLUMNS))
plot_table1(result, Path("."))

# %%
# The pattern as ratios to MAX beside the paper's, and each claim with its margin.
for key in ("peak_force_N", "impulse_3s_Ns"):
    ratio, paper = figures["ratio_to_MAX"][key], figures["paper_ratio_to_MAX"][key]
    print(f"{key + ' / MAX':18s}" + "".join(f"{ratio[c]:9.3f}" for c in COLUMNS))
    print(f"{'  paper':18s}" + "".join(f"{paper[c]:9.3f}" for c in COLUMNS))
for sentence in pattern_sentences(figures):
    print(sentence)

# Against its own optimum: ``T / T*`` and the largest injury ratio of each law.
scenario = CompareScenario(N=40, physics_dt=1e-3) if quick else CompareScenario()
# (quick: two laws, whose own optimum they share, and fewer intervals)
only = ("V-VST", "blended") if quick else None
comparison = compare_laws(scenario, gamma_sweep=not quick, only=only, mpc=not quick)
print(f"T*({comparison.ideal.label}) = {comparison.T_opt_ideal:.3f} s")
for name, run in comparison.runs.items():
    print(f"{name:24s} T/T* = {run.T_ratio:5.2f}   max injury ratio = {run.max_injury_ratio:4.2f}")
plot_comparison(comparison, Path("."))
