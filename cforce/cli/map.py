"""``cforce map``: the depth image and the C-obstacle of a scene, as files and pictures."""

from __future__ import annotations

import argparse

from cforce.cli.kit import add_quiet, add_subcommand, output_folder, print_json
from cforce.errors import ModelError
from cforce.mapping import map_scene
from cforce.robot import example_robot_data, load_robot
from cforce.scene.scene_file import load_scene


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "map",
        "render a scene's depth image and compute its C-obstacle (Eq. 2); "
        "write both as npz and pictures",
        "  cforce map --scene default --out out/default\n"
        "  cforce map --scene two_cameras --out out/two --fuse --json\n"
        "  cforce map --scene default --out out/noisy --sensor --seed 3 --invalid free\n"
        "  cforce map --scene my.toml --out out/mine --eps 0.05 --grid 16 16 16 --agreement\n"
        "  cforce map --robot ur5_robot.urdf --joints shoulder_pan_joint shoulder_lift_joint "
        "elbow_joint --grid 16 16 16 --out out/ur5\n",
        run,
    )
    _add_scene_arguments(parser)
    _add_sensing_arguments(parser)


def _add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    """The scene, output, margin, instant and grid options of ``cforce map``."""
    parser.add_argument(
        "--scene", default="default", help="shipped scene name or TOML path (default: default)"
    )
    parser.add_argument(
        "--out", required=True, type=output_folder, help="output folder (created if missing)"
    )
    parser.add_argument(
        "--eps", type=float, default=None, help="safety margin of Eq. 2, m (default: the scene's)"
    )
    parser.add_argument(
        "--time",
        type=float,
        default=None,
        help="instant to pose moving obstacles, s (default: the scene's)",
    )
    parser.add_argument(
        "--grid", type=int, nargs="+", metavar="N", help="cells per joint (default: the scene's)"
    )


def _add_sensing_arguments(parser: argparse.ArgumentParser) -> None:
    """The camera, sensor, robot, check, cache and output-format options of ``cforce map``."""
    parser.add_argument(
        "--camera", type=int, default=0, help="camera number of the scene (default: 0)"
    )
    parser.add_argument(
        "--fuse",
        action="store_true",
        help="fuse all the scene's cameras (a cell is free if any camera proves it)",
    )
    parser.add_argument(
        "--invalid",
        choices=["occupied", "free"],
        default="occupied",
        help="NaN/0 pixels (default: occupied)",
    )
    parser.add_argument(
        "--sensor",
        action="store_true",
        help="pass the image through the scene's [sensor] model (noise, quantisation, NaN "
        "dropouts), or a typical ToF sensor if the scene has none",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of --sensor (default: 0)")
    parser.add_argument(
        "--robot",
        default="softarm",
        help="shipped robot in models/, or the path of a URDF file (default: softarm)",
    )
    parser.add_argument(
        "--joints",
        nargs="+",
        metavar="JOINT",
        help="joints spanning the C-space; the others are locked at the neutral "
        "configuration (default: all)",
    )
    parser.add_argument(
        "--package-dir",
        action="append",
        metavar="DIR",
        help="folder where package:// meshes of a URDF are found (repeatable; default: "
        "example-robot-data's, when installed)",
    )
    parser.add_argument(
        "--agreement",
        action="store_true",
        help="also compare with Coal's exact C-obstacle (eps = 0)",
    )
    parser.add_argument(
        "--cache-dir",
        default=None,
        help="atlas cache folder (default: $CFORCE_CACHE_DIR or ~/.cache/safe-coexistence)",
    )
    parser.add_argument("--json", action="store_true", help="print a machine-readable JSON summary")
    add_quiet(parser)


def _package_dirs(args: argparse.Namespace) -> list[str] | None:
    """The ``--package-dir`` folders, else example-robot-data's for a URDF path when installed."""
    if args.package_dir:
        return list(args.package_dir)
    if str(args.robot).endswith(".urdf"):
        try:
            return [str(example_robot_data())]
        except ModelError:
            return None
    return None


def run(args: argparse.Namespace) -> None:
    """Map the scene, then print the summary (or its JSON)."""
    scene = load_scene(args.scene)
    model, geometry = load_robot(
        args.robot, package_dirs=_package_dirs(args), free_joints=args.joints
    )
    summary = map_scene(
        scene,
        model,
        geometry,
        args.out,
        eps=args.eps,
        t=args.time,
        grid_shape=args.grid,
        cameras=range(len(scene.cameras)) if args.fuse else [args.camera],
        invalid=args.invalid,
        sensor=args.sensor,
        seed=args.seed,
        agreement=args.agreement,
        cache_dir=args.cache_dir,
        progress=not args.quiet,
    )
    summary = {"scene": summary["scene"], "robot": args.robot, **summary}
    eps, cams, n_cells = summary["eps_m"], summary["cameras"], summary["n_cells"]
    if args.json:
        print_json(summary)
        return
    print(
        f"{scene.name}: {summary['occupied_cells']} of {n_cells} cells in the C-obstacle "
        f"({100 * summary['occupied_fraction']:.1f} %), eps = {eps:g} m, camera(s) {cams}"
    )
    if args.agreement:
        reports = summary["agreement"]
        for r in reports if isinstance(reports, list) else [reports]:
            print(
                f"  exact check: {100 * r['agreement_outside_band']:.2f} % agree outside the band "
                f"({100 * r['band_fraction']:.1f} % of the cells in it)"
            )
    for p in summary["written"]:
        print(f"  wrote {p}")
