"""Reproduce the paper on the shipped defaults: one report with its figures and numbers.

:func:`reproduce` runs, in order, the parts of Schiavi, Flacco and Bicchi
(ICRA 2009) that this package implements, each through the library's public
functions, and writes ``report.md`` (figures as PNG beside it) and
``results.json`` into one folder:

1. the depth-map C-obstacle of the default scene and its agreement with Coal's
   exact reference (the paper's Figs. 2 and 3);
2. the 2-D C-space simulations, static and moving obstacle (Figs. 7 and 8),
   and the obstacle-speed threshold of the static C-force;
3. the safe brachistochrone: the optimal stiffness and speed profile of one
   joint, and the trade-off of the minimum time against the injury bound;
4. Table I in simulation beside the paper's numbers (Figs. 9 and 10);
5. every stiffness law against the optimum;
6. the closed loop with a person reaching in (Figs. 11 and 12) and a small
   randomized campaign.

``quick=True`` shrinks every part (grids, horizons, sweeps, campaign size) so
the whole report takes a minute or two; the full run is sized for about ten
minutes on two cores from a cold atlas cache.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cforce.cli.kit import to_jsonable
from cforce.mapping import map_scene
from cforce.plotting.sim2d import plot_runs, plot_sweep
from cforce.progress import Progress
from cforce.scene.scene_file import load_scene
from cforce.sim2d.simulation import compare
from cforce.sim2d.sweep import speed_threshold_sweep
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.closed_loop_section import section_closed_loop
from safe_brachistochrone.experiments.compare import compare_laws
from safe_brachistochrone.experiments.report import (
    Section,
    provenance,
    render_report,
    run_parts,
)
from safe_brachistochrone.experiments.report import markdown_table as _table
from safe_brachistochrone.experiments.table_i import PAPER_TABLE_I, pattern_sentences, table1
from safe_brachistochrone.experiments.tradeoff import tradeoff_curve
from safe_brachistochrone.hardware.arm import load_arm
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import LinearSafety
from safe_brachistochrone.ocp.problem import SafeBrachistochrone
from safe_brachistochrone.plotting.compare import plot_comparison
from safe_brachistochrone.plotting.solution import plot_solution
from safe_brachistochrone.plotting.table1 import plot_table1
from safe_brachistochrone.plotting.tradeoff import plot_tradeoff


@dataclass(frozen=True)
class Settings:
    """Sizes of every part; :meth:`quick` is the small version used by the tests."""

    grid_shape: tuple[int, int, int] = (32, 32, 32)
    sweep_speeds: tuple[float, ...] | None = None  # None: the sweep's own defaults
    sweep_delta_ts: tuple[float, ...] | None = None
    ocp_N: int = 100
    tradeoff_bounds: tuple[float, ...] = (2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0)
    arm_N: int = 100
    table1_columns: tuple[str, ...] = ("MAX", "MIN", "V-VST", "CF-VSTa", "CF-VSTb")
    campaign_n: int = 12
    closed_loop_quick: bool = False
    compare_mpc: bool = True

    @classmethod
    def quick(cls) -> Settings:
        return cls(
            grid_shape=(12, 12, 12),
            sweep_speeds=(0.4, 0.8, 1.2, 1.6, 2.0),
            sweep_delta_ts=(0.1, 0.3),
            ocp_N=40,
            tradeoff_bounds=(3.0, 6.0, 12.0),
            arm_N=30,
            campaign_n=4,
            closed_loop_quick=True,
            compare_mpc=False,
        )


def section_cobstacle(
    out: Path, settings: Settings, cache_dir: str | None, progress: bool
) -> Section:
    """The default scene's depth image, its C-obstacle (Eq. 2) and the exact agreement."""
    sec = Section("cobstacle", "The C-obstacle from a depth image (Section II, Figs. 2 and 3)")
    arm = load_arm()
    scene = load_scene("default")
    cam = scene.camera
    summary = map_scene(
        scene, arm.model, arm.collision_model, out, grid_shape=settings.grid_shape,
        agreement=True, cache_dir=cache_dir, progress=progress,
    )  # fmt: skip
    sec.figures += [Path(p) for p in summary["written"] if p.endswith(".png")]
    sec.results = summary | {"camera": [cam.width, cam.height]}
    a = summary["agreement"]
    sec.text += [
        f"Grid {tuple(summary['grid_shape'])} over the joint limits, a {cam.width} x "
        f"{cam.height} camera, eps = {summary['eps_m']:g} m: "
        f"{100 * summary['occupied_fraction']:.1f} % of the cells are in the C-obstacle "
        f"(atlas of {summary['atlas_bytes'][0] / 1e6:.1f} MB).",
        "",
        "Against Coal's exact signed distances to the obstacles' shadow volumes (eps = 0): "
        f"agreement {100 * a['agreement_outside_band']:.2f} % on the "
        f"{100 * (1 - a['band_fraction']):.1f} % of cells outside the two-pixel band "
        f"({a['misses_outside_band']} misses, {a['false_alarms_outside_band']} false alarms "
        "there).",
    ]
    return sec


def section_sim2d(out: Path, settings: Settings, progress: bool) -> Section:
    """Figs. 7 and 8: every C-force in the static and the moving scenario, and the sweep."""
    sec = Section("sim2d", "C-forces in a 2-D C-space (Section V, Figs. 7 and 8)")
    rows = []
    for scenario in ("static", "moving"):
        runs = compare(scenario)
        sec.figures.append(plot_runs(list(runs.values()), out / f"sim2d_{scenario}.png"))
        sec.results[scenario] = {m: r.metrics() for m, r in runs.items()}
        for m, r in runs.items():
            mt = r.metrics()
            rows.append(
                [
                    scenario,
                    m,
                    mt["collided"],
                    mt["reached"],
                    mt["time_to_target"],
                    mt["min_clearance"],
                    mt["smoothness"],
                    mt["direction_changes"],
                ]
            )
    sweep = speed_threshold_sweep(
        speeds=settings.sweep_speeds, delta_ts=settings.sweep_delta_ts, progress=progress
    )
    sec.figures.append(plot_sweep(sweep, out / "sim2d_sweep.png"))
    sec.results["sweep"] = sweep.to_dict()
    sec.text += _table(
        [
            "scenario",
            "method",
            "collided",
            "reached",
            "time to target (s)",
            "min clearance (rad)",
            "squared jerk",
            "direction changes",
        ],
        rows,
    )
    sec.text += [
        "",
        "The paper: with a static obstacle every method reaches the target (Fig. 7); with a "
        "moving one the static C-force collides while MD and PD avoid it, PD arriving sooner "
        "and MD moving more smoothly (Fig. 8).",
    ]
    return sec


def _one_joint() -> VSAJoint:
    """The README's library joint (light link and rotor, wide stiffness range), rate-bounded."""
    # With a bound on the stiffness rate: without one the exact optimum "catapults" (winds the
    # spring up soft, then stiffens it at once, which adds energy in this model) and starts
    # soft; with it the profile is the paper's "stiff and slow, fast and soft".
    return VSAJoint(
        link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=5.0, sigma_max=200.0,
        sigma_rate_max=1000.0,
    )  # fmt: skip


def _joint_results(sol, rigid: float, peak: int, K: float) -> dict[str, Any]:
    """The one-joint optimum's figures for ``results.json``."""
    return {
        "K": K, "T": sol.T, "success": sol.success, "status": sol.status,
        "iterations": sol.iterations, "solve_time_s": sol.solve_time_s,
        "max_violation": sol.max_violation, "violations": sol.violations,
        "rigid_bang_bang_T": rigid, "sigma_start": float(sol.sigma[0]),
        "sigma_at_speed_peak": float(sol.sigma[peak]), "qdot_peak": float(sol.qdot[peak]),
    }  # fmt: skip


def _resolve_results(sol, state, by_sqp, by_ipopt) -> dict[str, Any]:
    """The warm re-solves' figures for ``results.json``."""
    return {
        "t0": state.t, "T_rest_of_plan": sol.T - state.t,
        "sqp": {"T": by_sqp.T, "success": by_sqp.success, "iterations": by_sqp.iterations,
                "solve_time_s": by_sqp.solve_time_s},
        "ipopt": {"T": by_ipopt.T, "success": by_ipopt.success,
                  "iterations": by_ipopt.iterations, "solve_time_s": by_ipopt.solve_time_s},
    }  # fmt: skip


def _brachistochrone_text(
    settings: Settings, K: float, sol, rigid: float, peak: int, state, by_sqp, by_ipopt
) -> list[str]:
    """The report's paragraphs on the one-joint optimum and its warm re-solves."""
    return [
        "One joint (J_l = J_r = 0.05 kg m^2, |u| <= 10 N m, sigma in [5, 200] N m/rad, "
        "|d sigma/dt| <= 1000 N m/(rad s)), "
        f"0 to 1 rad under sigma |qdot| <= {K:g} N m/s, N = {settings.ocp_N}: "
        f"T* = {sol.T:.4f} s (rigid bang-bang bound {rigid:.4f} s), IPOPT status "
        f"{sol.status}, largest re-checked violation {sol.max_violation:.2g}. Stiffness "
        f"{sol.sigma[0]:.1f} N m/rad at rest and {sol.sigma[peak]:.1f} N m/rad at the speed "
        f"peak ({abs(sol.qdot[peak]):.2f} rad/s).",
        "",
        f"Re-solved from t = {state.t:.4f} s on this optimum (warm-started from it, on its "
        f"remaining grid): sqpmethod with OSQP T = {by_sqp.T:.6f} s ({by_sqp.iterations} SQP "
        f"steps, {1e3 * by_sqp.solve_time_s:.1f} ms), IPOPT T = {by_ipopt.T:.6f} s "
        f"({by_ipopt.iterations} iterations, {1e3 * by_ipopt.solve_time_s:.0f} ms); the rest "
        f"of the optimum takes {sol.T - state.t:.6f} s (the principle of optimality).",
        "",
    ]


def _arm_part(settings: Settings) -> tuple[dict[str, Any], str]:
    """The whole arm's safe brachistochrone: its figures and its report paragraph."""
    arm = load_arm()
    q0 = np.zeros(arm.nq)
    qf = np.array([0.6, -0.4, 0.8])
    arm_problem = SafeBrachistochrone.for_arm(
        arm, LinearSafety(K_sigma=6.0), q0, qf, N=settings.arm_N
    )
    arm_sol = arm_problem.solve()
    results = {
        "q0": q0, "qf": qf, "K": 6.0, "N": settings.arm_N, "T": arm_sol.T,
        "success": arm_sol.success, "status": arm_sol.status,
        "solve_time_s": arm_sol.solve_time_s, "max_violation": arm_sol.max_violation,
    }  # fmt: skip
    text = (
        f"The arm (three elastic joints, link dynamics from CasadiDynamics), q = 0 to "
        f"{qf.tolist()} rad under the linear rule K = 6 N m/s per joint, N = {settings.arm_N}: "
        f"T* = {arm_sol.T:.4f} s in {arm_sol.solve_time_s:.2f} s of solver time "
        f"(status {arm_sol.status})."
    )
    return results, text


def section_brachistochrone(out: Path, settings: Settings, executor, progress: bool) -> Section:
    """The safe brachistochrone of one joint, its trade-off curve, and the whole arm."""
    sec = Section("brachistochrone", "The safe brachistochrone: stiff and slow, fast and soft")
    joint = _one_joint()
    K = 60.0
    problem = SafeBrachistochrone(joint, LinearSafety(K_sigma=K), q0=0.0, qf=1.0, N=settings.ocp_N)
    sol = problem.solve()
    # The warm re-solve from a quarter of the way (the principle of optimality: the rest
    # of the optimum is optimal), by the SQP with OSQP and by IPOPT.
    state = sol.state_at(settings.ocp_N // 4)
    by_sqp = problem.resolve(state, warm_start=sol, solver="sqpmethod")
    by_ipopt = problem.resolve(state, warm_start=sol, solver="ipopt")
    path = out / "brachistochrone_profile.png"
    plot_solution(sol, path)
    sec.figures.append(path)
    rigid = 2.0 * np.sqrt(1.0 * joint.total_inertia / joint.torque_max)
    peak = int(np.argmax(np.abs(sol.qdot)))
    points = tradeoff_curve(
        joint, lambda k: LinearSafety(K_sigma=k), settings.tradeoff_bounds, executor=executor,
        N=settings.ocp_N, progress=progress,
    )  # fmt: skip
    path = out / "brachistochrone_tradeoff.png"
    plot_tradeoff(points, str(path), xlabel="K of the linear rule sigma |qdot| <= K (N m/s)")
    sec.figures.append(path)
    arm_results, arm_text = _arm_part(settings)
    sec.results = {
        "joint": _joint_results(sol, rigid, peak, K),
        "resolve": _resolve_results(sol, state, by_sqp, by_ipopt),
        "tradeoff": [p.__dict__ for p in points],
        "arm": arm_results,
    }
    sec.text += _brachistochrone_text(settings, K, sol, rigid, peak, state, by_sqp, by_ipopt)
    sec.text += _table(
        ["K (N m/s)", "T* (s)", "success", "stiffness at the speed peak (N m/rad)"],
        [[p.bound, p.T, p.success, p.sigma_peak_speed] for p in points],
    )
    sec.text += ["", arm_text]
    return sec


def section_table1(out: Path, settings: Settings, progress: bool) -> Section:
    """Table I beside the paper's numbers, with Figs. 9 and 10."""
    sec = Section(
        "table1", "Table I: the stiffness laws in impact and clamping tests (Section VI-A)"
    )
    result = table1(columns=settings.table1_columns, progress=progress)
    sec.figures += [Path(p) for p in plot_table1(result, out)]
    data = result.to_json(with_paper=False)
    sec.results = data
    rows = []
    for metric, label in (
        ("overshoot_pct", "overshoot (%)"),
        ("mean_error_rad", "mean error (rad)"),
        ("peak_force_N", "peak force (N)"),
        ("impulse_3s_Ns", "impulse 3 s (N s)"),
    ):
        for who, source in (("simulated", data), ("paper", PAPER_TABLE_I)):
            rows.append(
                [f"{label}, {who}"] + [source[metric].get(c) for c in settings.table1_columns]
            )
    sec.text += _table(["", *settings.table1_columns], rows)
    sec.text += [
        "",
        "The paper's laws as they are, without the safety filter that the closed loop "
        "puts between law and actuators (`safe-brachistochrone table1 --filter` is that "
        "ablation: every column then keeps V-VST's bound and the columns converge). "
        "A simulation does not match the real arm's numbers; it should match the pattern. "
        "Each claim of it, judged on the simulated figures (margins are relative):",
        "",
    ]
    sec.text += [f"- {sentence}" for sentence in pattern_sentences(data)]
    return sec


def section_compare(out: Path, settings: Settings, progress: bool) -> Section:
    """Every law against the safe brachistochrone's optimum."""
    sec = Section("compare", "The stiffness laws against the optimum (Section IV)")
    comparison = compare_laws(progress=progress, mpc=settings.compare_mpc)
    sec.figures += [Path(p) for p in plot_comparison(comparison, out)]
    data = comparison.to_json()
    sec.results = data
    keys = ("T", "T_opt_problem", "T_opt", "T_ratio", "T_ratio_ideal", "max_injury_ratio")
    rows = [[name, *(v[k] for k in keys)] for name, v in data["laws"].items()]
    sec.text += [
        f"Each law against its own optimum (settling times through one simulator); "
        f"T*({data['T_opt_ideal_problem']}) = {data['T_opt_ideal']:.4g} s.",
        "",
    ]
    heads = ["T (s)", "own optimum", "T* (s)", "T / T*", "T / T*(ideal)", "max injury ratio"]
    sec.text += _table(["law", *heads], rows)
    return sec


def reproduce(
    out: str | Path,
    quick: bool = False,
    progress: bool = False,
    cache_dir: str | None = None,
    only: list[str] | None = None,
    executor=None,
    resume: bool = False,
) -> dict[str, Any]:
    """Run every part, write ``out/report.md`` and ``out/results.json``; return the results.

    Each part is saved to ``out/parts/KEY.json`` as it finishes; a part that
    raises is listed in ``failures`` (with its error) and the others run; a
    keyboard interrupt stops the run and the report holds the finished parts
    (``interrupted``); ``resume=True`` reuses the saved parts of the same
    settings (:func:`safe_brachistochrone.experiments.report.run_parts`).

    Args:
        out: folder for the report, its figures and the JSON (created if missing).
        quick: small sizes (about a minute or two) instead of the full run.
        progress: report progress on standard error (:mod:`cforce.progress`): each
            part's time as it ends, and the bars or lines of the long parts.
        cache_dir: atlas cache folder (default: ``$CFORCE_CACHE_DIR`` or
            ``~/.cache/safe-coexistence``); cached atlases are reused.
        only: run only these sections (keys of :data:`SECTIONS`).
        executor: a :class:`concurrent.futures.Executor` for the sweeps (default:
            a process pool created where needed).
        resume: reuse the parts saved in ``out/parts`` by an earlier run.
    """
    out = Path(out)
    settings = Settings.quick() if quick else Settings()
    runners: dict[str, Callable[[], Section]] = {
        "cobstacle": lambda: section_cobstacle(out, settings, cache_dir, progress),
        "sim2d": lambda: section_sim2d(out, settings, progress),
        "brachistochrone": lambda: section_brachistochrone(out, settings, executor, progress),
        "table1": lambda: section_table1(out, settings, progress),
        "compare": lambda: section_compare(out, settings, progress),
        "closed_loop": lambda: section_closed_loop(out, settings, executor, progress),
    }
    keys = list(runners) if only is None else only
    unknown = [k for k in keys if k not in runners]
    if unknown:
        raise InvalidInputError(f"unknown sections {unknown}; available: {', '.join(runners)}")
    out.mkdir(parents=True, exist_ok=True)
    with Progress(len(keys), "reproduce", "part", enabled=progress) as bar:
        parts = run_parts(runners, keys, out, quick, resume, bar)
    sections = parts.sections
    prov = provenance()
    results = {
        "quick": quick,
        "provenance": prov,
        "failures": parts.failures,
        "interrupted": parts.interrupted,
        "sections": {
            s.key: {"title": s.title, "seconds": s.seconds, **s.results} for s in sections
        },
        "figures": {s.key: [p.name for p in s.figures] for s in sections},
    }
    (out / "results.json").write_text(json.dumps(to_jsonable(results), indent=2, allow_nan=False))
    (out / "report.md").write_text(render_report(sections, quick, prov))
    return results


SECTIONS = ("cobstacle", "sim2d", "brachistochrone", "table1", "compare", "closed_loop")
