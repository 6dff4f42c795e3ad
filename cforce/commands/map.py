"""``cforce map``: the depth image and the C-obstacle of a scene, as files and pictures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from cforce.clikit import add_subcommand, print_json
from cforce.errors import InvalidInputError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "map",
        "render a scene's depth image and compute its C-obstacle (Eq. 2); "
        "write both as npz and pictures",
        "  cforce map --scene default --out out/default\n"
        "  cforce map --scene two_cameras --out out/two --fuse --json\n"
        "  cforce map --scene default --out out/noisy --sensor --seed 3 --invalid free\n"
        "  cforce map --scene my.toml --out out/mine --eps 0.05 --grid 16 16 16 --agreement\n",
        run,
    )
    parser.add_argument(
        "--scene", default="default", help="shipped scene name or TOML path (default: default)"
    )
    parser.add_argument("--out", required=True, help="output folder (created if missing)")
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
        "--robot", default="softarm", help="shipped robot in models/ (default: softarm)"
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


def run(args: argparse.Namespace) -> None:
    from cforce.atlas import ManipulatorDepthAtlas
    from cforce.cobstacle import c_obstacle, check_eps, depth_clearance
    from cforce.cobstacle_plot import plot_c_obstacle_3d, plot_c_obstacle_slices, plot_depth
    from cforce.fusion import fused_c_obstacle
    from cforce.grid import CGrid
    from cforce.robot import load_robot
    from cforce.scene import load_scene
    from cforce.sensor import DepthSensor

    scene = load_scene(args.scene)
    model, geometry = load_robot(args.robot)
    eps = check_eps(scene.eps if args.eps is None else args.eps)
    t = scene.time if args.time is None else float(args.time)
    grid = scene.grid(model)
    if args.grid:
        if len(args.grid) != model.nq:
            raise InvalidInputError(
                f"--grid takes {model.nq} numbers (one per joint), got {args.grid}"
            )
        grid = CGrid(grid.lower, grid.upper, args.grid)
    if args.fuse:
        cams = list(range(len(scene.cameras)))
    else:
        if not 0 <= args.camera < len(scene.cameras):
            raise InvalidInputError(
                f"--camera {args.camera}: the scene has {len(scene.cameras)} camera(s)"
            )
        cams = [args.camera]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = not args.json and sys.stderr.isatty()

    views, written = [], []
    for k in cams:
        cam = scene.cameras[k]
        atlas = ManipulatorDepthAtlas.build(
            model, geometry, cam, grid, progress=progress, cache_dir=args.cache_dir
        )
        depth = scene.render(camera=k, t=t)
        if args.sensor:
            sensor = scene.sensor or DepthSensor.typical_tof()
            sensor.reset(args.seed + k)
            depth = sensor.measure(depth)
        stem = "depth" if len(cams) == 1 else f"depth_{k}"
        np.savez(
            out / f"{stem}.npz",
            depth=depth,
            intrinsics=np.array([cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy]),
            world_T_camera=cam.pose.homogeneous,
        )
        plot_depth(depth, out / f"{stem}.png", title=f"{scene.name}: camera {k}, t = {t:g} s")
        written += [out / f"{stem}.npz", out / f"{stem}.png"]
        views.append((atlas, depth, cam))

    pairs = [(a, d) for a, d, _ in views]
    occupied = (
        fused_c_obstacle(pairs, eps, args.invalid)
        if len(views) > 1
        else c_obstacle(*pairs[0], eps, args.invalid)
    )
    clearance = depth_clearance(*pairs[0], args.invalid) if len(views) == 1 else None
    names = list(model.names)[1:]
    arrays = {
        "occupied": occupied,
        "grid_lower": grid.lower,
        "grid_upper": grid.upper,
        "grid_shape": np.array(grid.shape),
        "eps": np.array(eps),
        "joint_names": np.array(names),
        "cameras": np.array(cams),
    }
    if clearance is not None:
        arrays["clearance"] = clearance
    np.savez(out / "c_obstacle.npz", **arrays)
    written.append(out / "c_obstacle.npz")
    label = f"{scene.name}, eps = {eps:g} m" + (", fused" if len(views) > 1 else "")
    if grid.ndim == 3:
        written.append(
            plot_c_obstacle_3d(
                occupied, grid, out / "c_obstacle_3d.png", names, title=f"C-obstacle ({label})"
            )
        )
        written.append(
            plot_c_obstacle_slices(
                occupied, grid, out / "c_obstacle_slices.png", names, title=f"C-obstacle ({label})"
            )
        )

    summary = {
        "scene": scene.name,
        "robot": args.robot,
        "cameras": cams,
        "time_s": t,
        "eps_m": eps,
        "invalid": args.invalid,
        "grid_shape": list(grid.shape),
        "n_cells": grid.n_cells,
        "occupied_cells": int(occupied.sum()),
        "occupied_fraction": float(occupied.mean()),
        "pixels_seen": [int(np.isfinite(d).sum()) for _, d, _ in views],
        "pixels_invalid": [int((np.isnan(d) | (d == 0)).sum()) for _, d, _ in views],
        "sensor": bool(args.sensor),
        "atlas_bytes": [a.nbytes for a, _, _ in views],
        "written": [str(p) for p in written],
    }
    if args.agreement:
        from cforce.exact import exact_c_obstacle
        from cforce.validation import compare_with_exact

        reports = []
        for atlas, depth, cam in views:
            _, distance = exact_c_obstacle(
                model,
                geometry,
                cam,
                scene.obstacles,
                grid,
                eps=0.0,
                shadow=True,
                return_distance=True,
                t=t,
            )
            reports.append(
                compare_with_exact(
                    atlas, cam, c_obstacle(atlas, depth, 0.0, args.invalid), distance
                ).as_dict()
            )
        summary["agreement"] = reports if len(reports) > 1 else reports[0]
    if args.json:
        print_json(summary)
        return
    print(
        f"{scene.name}: {summary['occupied_cells']} of {grid.n_cells} cells in the C-obstacle "
        f"({100 * summary['occupied_fraction']:.1f} %), eps = {eps:g} m, camera(s) {cams}"
    )
    if args.agreement:
        for r in reports:
            print(
                f"  exact check: {100 * r['agreement_outside_band']:.2f} % agree outside the band "
                f"({100 * r['band_fraction']:.1f} % of the cells in it)"
            )
    for p in written:
        print(f"  wrote {p}")
