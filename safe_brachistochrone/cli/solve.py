"""``safe-brachistochrone solve``: the safe brachistochrone of one VSA joint."""

from __future__ import annotations

import argparse
import math
import tomllib
from dataclasses import asdict, fields
from pathlib import Path

from cforce.cli.kit import CommandFailed, add_subcommand, figure_file, print_json
from safe_brachistochrone.errors import InfeasibleProblem, InvalidInputError
from safe_brachistochrone.hardware.arm import load_arm
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.iso15066 import BODY_REGIONS
from safe_brachistochrone.injury.safety import HICSafety, ISO15066Safety, LinearSafety, Safety
from safe_brachistochrone.ocp import SafeBrachistochrone
from safe_brachistochrone.plotting.solution import plot_solution

DEFAULT_JOINT = {
    "link_inertia": 0.05,
    "rotor_inertia": 0.05,
    "torque_max": 10.0,
    "sigma_min": 5.0,
    "sigma_max": 200.0,
}
JOINT_KEYS = tuple(f.name for f in fields(VSAJoint))


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "solve",
        "solve the safe brachistochrone of one VSA joint: minimum time under an injury bound",
        "  safe-brachistochrone solve --safety linear:K=60 --json\n"
        "  safe-brachistochrone solve --safety hic:0.05,lever=0.1 --joint rotor_inertia=0.1\n"
        "  safe-brachistochrone solve --safety iso15066:chest --N 200 --plot sb.png\n"
        "  safe-brachistochrone solve --config problem.toml --json\n"
        "  safe-brachistochrone solve --arm-joint 1 --safety linear:K=6 --qf 1.2 --rtol 0.01\n",
        run,
    )
    parser.add_argument(
        "--safety",
        help="linear:K=VALUE | hic:HIC_MAX[,key=value...] | "
        "iso15066:REGION[,transient=false,lever=...] (default linear:K=60)",
    )
    parser.add_argument(
        "--joint",
        help=f"joint parameters key=value,... ({', '.join(JOINT_KEYS)}); "
        "defaults: " + ", ".join(f"{k}={v}" for k, v in DEFAULT_JOINT.items()),
    )
    parser.add_argument(
        "--arm-joint",
        type=int,
        metavar="J",
        help="solve for joint J of the shipped arm (its McKibben pair, torque |u| <= c sigma "
        "and stiffness-rate bound; the other joints at zero) instead of --joint",
    )
    parser.add_argument(
        "--ideal",
        action="store_true",
        help="with --arm-joint: the ideal actuator (torque bound independent of stiffness)",
    )
    parser.add_argument(
        "--rtol",
        type=float,
        help="refine N (doubling) until the estimated discretisation error of T is below "
        "RTOL of T (default: solve on N only)",
    )
    parser.add_argument(
        "--config", help="TOML file with [joint], [problem] (q0, qf, N) and safety = '...'"
    )
    parser.add_argument("--q0", type=float, help="start angle, rad (default 0)")
    parser.add_argument("--qf", type=float, help="target angle, rad (default 1)")
    parser.add_argument("--N", type=int, help="number of intervals (default 100)")
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument(
        "--plot",
        metavar="FILE",
        help="save speed, stiffness and torque plots to FILE",
        type=figure_file,
    )


def _number(key: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InvalidInputError(f"{key}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidInputError(f"{key}={text!r} must be finite")
    return value


def parse_pairs(text: str, what: str, allowed: tuple[str, ...]) -> dict[str, float | str]:
    """``a=1,b=2`` -> ``{"a": 1.0, "b": 2.0}``; unknown keys or values raise naming them."""
    out: dict[str, float | str] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep:
            raise InvalidInputError(f"{what}: {item!r} is not key=value")
        if key not in allowed:
            raise InvalidInputError(f"{what}: unknown key {key!r}; accepted: {', '.join(allowed)}")
        value = value.strip()
        out[key] = value.lower() if key in ("transient",) else _number(key, value)
    return out


def parse_safety(spec: str) -> Safety:
    """``linear:K=60``, ``linear:60``, ``hic:0.02[,lever=...,body_mass=...,K_cov=...]``,
    ``iso15066:chest[,transient=false,lever=...]``."""
    kind, _, rest = spec.partition(":")
    kind = kind.strip().lower()
    head, _, tail = rest.partition(",")
    if kind == "linear":
        if "=" in head:
            pairs = parse_pairs(rest, "linear safety", ("K",))
            if "K" not in pairs:
                raise InvalidInputError("linear safety needs K, e.g. linear:K=60")
            return LinearSafety(K_sigma=pairs["K"])
        return LinearSafety(K_sigma=_number("K", head))
    if kind == "hic":
        if not head:
            raise InvalidInputError("hic safety needs HIC_MAX, e.g. hic:0.02")
        pairs = parse_pairs(tail, "hic safety", ("lever", "body_mass", "K_cov"))
        return HICSafety(_number("HIC_MAX", head), **pairs)
    if kind == "iso15066":
        region = head.strip()
        if region not in BODY_REGIONS:
            raise InvalidInputError(
                f"unknown body region {region!r}; known: {', '.join(BODY_REGIONS)}"
            )
        pairs = parse_pairs(tail, "iso15066 safety", ("lever", "transient"))
        transient = pairs.pop("transient", "true")
        if transient not in ("true", "false"):
            raise InvalidInputError(f"transient={transient!r} must be true or false")
        return ISO15066Safety(region, transient=transient == "true", **pairs)
    raise InvalidInputError(
        f"unknown safety {spec!r}; accepted: linear:K=VALUE, hic:HIC_MAX, iso15066:REGION"
    )


def build(args: argparse.Namespace):
    """The joint, safety and problem settings from the config file and the options."""
    config: dict = {}
    if args.config:
        path = Path(args.config)
        if not path.is_file():
            raise InvalidInputError(f"{path}: config file not found", name="config", value=path)
        try:
            config = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise InvalidInputError(f"{path}: not valid TOML: {exc}") from None
    for table in ("joint", "problem"):
        if not isinstance(config.get(table, {}), dict):
            raise InvalidInputError(
                f"{args.config}: {table} must be a table ([{table}] with key = value lines), "
                f"got {config[table]!r}",
                name=table,
                value=config[table],
            )
    joint_kw = dict(DEFAULT_JOINT)
    for key, value in config.get("joint", {}).items():
        if key not in JOINT_KEYS:
            raise InvalidInputError(
                f"[joint] unknown key {key!r}; accepted: {', '.join(JOINT_KEYS)}"
            )
        joint_kw[key] = value
    if args.joint:
        joint_kw.update(parse_pairs(args.joint, "--joint", JOINT_KEYS))
    problem = {"q0": 0.0, "qf": 1.0, "N": 100} | config.get("problem", {})
    for key in ("q0", "qf", "N"):
        if getattr(args, key) is not None:
            problem[key] = getattr(args, key)
    spec = args.safety or config.get("safety") or "linear:K=60"
    if args.arm_joint is not None:
        if args.joint or config.get("joint"):
            raise InvalidInputError(
                "--arm-joint replaces the joint: give it without --joint/[joint]"
            )
        joint = load_arm().vsa_joint(args.arm_joint, ideal=args.ideal)
    else:
        if args.ideal:
            raise InvalidInputError("--ideal needs --arm-joint")
        joint = VSAJoint(**joint_kw)
    return joint, parse_safety(str(spec)), problem


def run(args: argparse.Namespace) -> None:
    """Solve the problem of ``args`` and print the result (JSON with ``--json``)."""
    joint, safety, problem = build(args)
    try:
        ocp = SafeBrachistochrone(
            joint, safety, float(problem["q0"]), float(problem["qf"]), int(problem["N"])
        )
        sol = ocp.solve() if args.rtol is None else ocp.refine(rtol=args.rtol)
    except InfeasibleProblem as exc:
        raise CommandFailed(f"infeasible: {exc}") from None
    if args.plot:
        plot_solution(sol, args.plot)
    if args.json:
        out = {
            k: getattr(sol, k)
            for k in (
                "T",
                "success",
                "status",
                "iterations",
                "solve_time_s",
                "max_violation",
                "violations",
                "failure",
                "guard",
                "T_error_s",
                "N",
                "t",
                "sigma",
                "qdot",
                "q",
                "u",
            )
        }
        out["safety"] = safety.describe()
        out["joint"] = asdict(joint)
        print_json(out)
    else:
        print(
            f"T = {sol.T:.6f} s  ({sol.status}, {sol.iterations} iterations, "
            f"{sol.solve_time_s:.3f} s)"
        )
        print(
            "  re-checked violations: "
            + ", ".join(f"{k} {v:.2e}" for k, v in sol.violations.items())
        )
        print(
            f"  stiffness {min(sol.sigma):.3g}-{max(sol.sigma):.3g} N m/rad, "
            f"peak speed {max(abs(sol.qdot)):.4g} rad/s"
        )
        if sol.T_error_s is not None:
            print(f"  discretisation error of T: about {sol.T_error_s:.3g} s (N = {sol.N})")
        if sol.guard:
            print(f"  local-minimum guard: {sol.guard}")
    if not sol.success:
        raise CommandFailed(f"the solve did not succeed: {sol.failure}")
