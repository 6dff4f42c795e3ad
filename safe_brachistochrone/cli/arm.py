"""``safe-brachistochrone arm``: describe a shipped arm (joints, limits, actuators)."""

from __future__ import annotations

import argparse

import numpy as np

from cforce.cli.kit import add_subcommand, print_json
from safe_brachistochrone.hardware.arm import available_arms, load_arm


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "arm",
        "describe a shipped arm: joints, limits, masses, stiffness range and torque capacity",
        "  safe-brachistochrone arm\n  safe-brachistochrone arm --name softarm --json\n",
        run,
    )
    parser.add_argument(
        "--name", default="softarm", help=f"arm name ({', '.join(available_arms())})"
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")


def summary(name: str) -> dict:
    """The arm's description as a JSON-ready dictionary."""
    arm = load_arm(name)
    m = arm.model
    return {
        "name": arm.name,
        "joints": arm.joint_names,
        "lower_rad": m.lowerPositionLimit,
        "upper_rad": m.upperPositionLimit,
        "link_masses_kg": [m.inertias[j].mass for j in range(1, m.njoints)],
        "sigma_max_Nm_per_rad": arm.sigma_max,
        "sigma_min_Nm_per_rad": arm.sigma_min,
        "torque_capacity_at_100pct_Nm": arm.sigma_max * arm.torque_per_stiffness,
        "levels": arm.levels,
        "collision": [
            {"name": o.name, "shape": type(o.geometry).__name__}
            for o in arm.collision_model.geometryObjects
        ],
    }


def run(args: argparse.Namespace) -> None:
    info = summary(args.name)
    if args.json:
        print_json(info)
        return
    print(f"arm {info['name']}: joints {', '.join(info['joints'])}")
    for k, j in enumerate(info["joints"]):
        print(
            f"  {j:15s} [{info['lower_rad'][k]:+.2f}, {info['upper_rad'][k]:+.2f}] rad  "
            f"sigma {info['sigma_min_Nm_per_rad'][k]:.2f}-"
            f"{info['sigma_max_Nm_per_rad'][k]:.2f} N m/rad  "
            f"torque <= {info['torque_capacity_at_100pct_Nm'][k]:.1f} N m"
        )
    print(f"  link masses {np.round(info['link_masses_kg'], 3).tolist()} kg")
