"""``safe-brachistochrone simulate``: a point-to-point motion of the arm with elastic joints."""

from __future__ import annotations

import argparse

import numpy as np

from cforce.cli.kit import add_subcommand, figure_file, print_json
from safe_brachistochrone.control.free_motion import DEFAULT_TARGET, point_to_point
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.arm import available_arms, load_arm
from safe_brachistochrone.plotting.trajectory import plot_trajectory
from safe_brachistochrone.sim.trajectory import Trajectory


def _angles(text: str) -> np.ndarray:
    try:
        values = np.array([float(x) for x in text.replace(",", " ").split()])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected angles in rad such as '0.6,-0.5,0.9', got {text!r}"
        ) from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"expected finite angles in rad, got {text!r}")
    return values


def _positive(text: str) -> float:
    value = float(text)
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _fraction(text: str) -> float:
    value = float(text)
    if not 0 < value <= 1:
        raise argparse.ArgumentTypeError(f"expected a stiffness fraction in (0, 1], got {text!r}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "simulate",
        "simulate a point-to-point motion (Arimoto control, elastic joints) and summarise it",
        "  safe-brachistochrone simulate\n"
        "  safe-brachistochrone simulate --joint-model vsa --duration 2 "
        "--target 0.3,-0.2,0.5 --json\n"
        "  safe-brachistochrone simulate --stiffness 0.68 --plot motion.png\n",
        run,
    )
    parser.add_argument("--name", default="softarm", help=f"arm ({', '.join(available_arms())})")
    parser.add_argument(
        "--joint-model",
        choices=("mckibben", "vsa"),
        default="mckibben",
        help="antagonistic McKibben pairs (default) or rotor-spring-link joints",
    )
    parser.add_argument(
        "--duration", type=_positive, default=3.0, help="simulated time, s (default 3)"
    )
    parser.add_argument(
        "--target",
        type=_angles,
        default=None,
        help="target angles from q = 0, rad, comma separated "
        f"(default {','.join(map(str, DEFAULT_TARGET))})",
    )
    parser.add_argument(
        "--stiffness",
        type=_fraction,
        default=1.0,
        help="commanded stiffness as a fraction of 100 %% (paper: 1.0 MAX, 0.68 MIN; default 1.0)",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument(
        "--plot",
        metavar="FILE",
        default=None,
        help="save a plot of q, torque, stiffness",
        type=figure_file,
    )


def summary(traj: Trajectory, target: np.ndarray, joint_names: list[str]) -> dict:
    """The run's figures as a JSON-ready dictionary."""
    return {
        "joint_model": traj.joint_model,
        "joints": joint_names,
        "duration_s": traj.duration,
        "target_rad": target,
        "final_q_rad": traj.q[-1],
        "final_error_rad": traj.final_error(target),
        "max_final_error_rad": float(traj.final_error(target).max()),
        "overshoot_pct": traj.overshoot(target),
        "max_abs_torque_Nm": np.abs(traj.tau).max(axis=0),
        "final_stiffness_Nm_per_rad": traj.sigma[-1],
        "saturated_ticks": traj.saturated.sum(axis=0),
        "real_time_factor": traj.real_time_factor,
        "wall_time_s": traj.wall_time_s,
    }


def run(args: argparse.Namespace) -> None:
    arm = load_arm(args.name)
    if args.target is not None and args.target.size != arm.nq:
        raise InvalidInputError(f"--target needs {arm.nq} angles, got {args.target.size}")
    traj, target = point_to_point(
        arm,
        args.target,
        args.duration,
        args.joint_model,
        sigma=args.stiffness * arm.sigma_max,
    )
    info = summary(traj, target, arm.joint_names)
    if args.plot:
        plot_trajectory(traj, target, arm.joint_names, args.plot)
        info["plot"] = args.plot
    if args.json:
        print_json(info)
        return
    print(
        f"{arm.name}: {info['joint_model']} joints at {args.stiffness:.0%} stiffness, "
        f"{info['duration_s']:.2f} s simulated at {info['real_time_factor']:.1f}x real time"
    )
    for j, name in enumerate(info["joints"]):
        print(
            f"  {name:15s} target {target[j]:+.3f} rad  "
            f"final error {info['final_error_rad'][j]:.2e} rad  "
            f"overshoot {info['overshoot_pct'][j]:5.1f} %  "
            f"max |torque| {info['max_abs_torque_Nm'][j]:5.2f} N m  "
            f"saturated {info['saturated_ticks'][j]} ticks"
        )
    if args.plot:
        print(f"  plot saved to {args.plot}")
