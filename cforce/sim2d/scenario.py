"""A task of the 2-D C-space simulator (paper, Section V), and its TOML file.

Everything the paper calls user-customised (start, target, mobility, the
ellipse's axes, pose and motion, ``Delta t``, gains) is a field of
:class:`Scenario`, loaded from TOML by :func:`load_scenario` (a shipped name
or a path); see ``models/scenes/sim2d/*.toml`` for the format. Angles are in
rad, times in s.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cforce import checks
from cforce.errors import InvalidInputError, ModelError
from cforce.forces import CForce
from cforce.forces.method import METHODS, Method
from cforce.grid import CGrid
from cforce.resources import models_dir
from cforce.sim2d.ellipse import EllipseObstacle
from cforce.sim2d.ranges import check_ranges

MAX_STEPS = 10**7
"""Most control steps of one run (``time_limit / dt``): a few hours of simulation; the
shipped scenarios take 4000."""

_TABLES = {
    "name",
    "description",
    "task",
    "mobility",
    "controller",
    "grid",
    "obstacle",
    "sensing",
    "cforce",
    "neighbourhood",
}
_OBSTACLE_KEYS = {
    "center", "axes", "angle", "velocity", "angular_velocity", "waypoints", "speed", "t_ref"
}  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    """A point-to-point task with an elliptic C-obstacle (all fields user-customised).

    Attributes:
        name: label of the scenario.
        start, target: configurations (rad).
        tolerance: reach tolerance (rad).
        time_limit: longest simulated time (s).
        dt: control period (s); ``time_limit / dt`` at most :data:`MAX_STEPS`.
        max_speed: the point's speed limit (rad/s).
        max_acceleration: the point's acceleration limit (rad/s^2).
        kp: attractor gain (1/s): ``v_ref = sat(kp (target - q), max_speed)``.
        kd: velocity-tracking gain (1/s): ``tau_C = kd (v_ref - qdot)``.
        grid: the C-space grid the frames are rasterised on.
        obstacle: the C-obstacle.
        delta_t: time (s) between two frames told to the C-force.
        inflate: growth (rad) of the ellipse when rasterised (0: cells whose
            centre is inside).
        flip_probability: sensor noise: each cell on the obstacle's boundary
            flips with this probability in every frame.
        seed: seed of the noise.
        K_S: gain of the static term (rad/s^2 per unit of ``1/d``).
        radius: cut-off radius of the C-forces (rad).
        K: gain of each method's velocity term, by method name; a method without
            one cannot be run (:meth:`make_force`).
        options: further keyword arguments of each method's constructor.
        reversal_speed: hysteresis of ``direction_changes`` (rad/s); default
            5 % of ``max_speed``.
        neighbourhood: the declared neighbourhood of the scenario, ``name ->
            (low, high)`` for parameters of
            :data:`cforce.sim2d.ranges.PARAMETERS` (the TOML table
            ``[neighbourhood]``); checked by :func:`~cforce.sim2d.ranges.check_ranges`.
    """

    name: str
    start: NDArray[np.float64]
    target: NDArray[np.float64]
    grid: CGrid
    obstacle: EllipseObstacle
    tolerance: float = 0.02
    time_limit: float = 20.0
    dt: float = 0.005
    max_speed: float = 1.0
    max_acceleration: float = 5.0
    kp: float = 2.0
    kd: float = 5.0
    delta_t: float = 0.1
    inflate: float = 0.0
    flip_probability: float = 0.0
    seed: int = 0
    K_S: float = 0.01
    radius: float = 0.5
    K: dict[str, float] = field(default_factory=dict)
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    reversal_speed: float | None = None
    neighbourhood: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("start", "target"):
            v = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if v.size != 2 or not np.all(np.isfinite(v)):
                raise InvalidInputError(
                    f"{name} must be 2 finite numbers (rad), got {getattr(self, name)!r}"
                )
            set_(self, name, v)
        if self.grid.ndim != 2:
            raise InvalidInputError(
                f"the simulator needs a 2-D grid, got {self.grid.ndim} dimensions"
            )
        positive = (
            "tolerance",
            "time_limit",
            "dt",
            "max_speed",
            "max_acceleration",
            "kp",
            "kd",
            "delta_t",
            "radius",
        )
        for name in positive:
            set_(self, name, checks.positive(name, getattr(self, name)))
        for name in ("inflate", "K_S", "flip_probability"):
            set_(self, name, checks.nonnegative(name, getattr(self, name)))
        if self.flip_probability > 1:
            raise InvalidInputError(
                f"flip_probability must lie in [0, 1], got {self.flip_probability}",
                name="flip_probability",
                value=self.flip_probability,
            )
        if self.reversal_speed is not None:
            set_(self, "reversal_speed", checks.nonnegative("reversal_speed", self.reversal_speed))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise InvalidInputError(
                f"seed must be an integer, got {self.seed!r}", name="seed", value=self.seed
            )
        checks.at_most(
            "time_limit / dt",
            self.time_limit / self.dt,
            MAX_STEPS,
            f"control steps: time_limit = {self.time_limit} s, dt = {self.dt} s; "
            "see cforce.sim2d.scenario.MAX_STEPS",
        )
        if self.delta_t < self.dt:
            raise InvalidInputError(
                f"delta_t ({self.delta_t} s) must be at least the control period dt ({self.dt} s)"
            )
        unknown = set(self.K) - set(METHODS)
        if unknown:
            raise InvalidInputError(
                f"K names unknown methods {sorted(unknown)}; methods: {', '.join(METHODS)}"
            )
        set_(self, "K", {m: checks.nonnegative(f"[cforce.{m}] K", k) for m, k in self.K.items()})
        set_(self, "neighbourhood", check_ranges(self.neighbourhood))

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def with_obstacle_speed(self, speed: float) -> Scenario:
        """A copy whose obstacle moves at ``speed`` (rad/s), same line, same pose at ``t_ref``."""
        ob = self.obstacle
        v = np.linalg.norm(ob.velocity)
        if v == 0 and ob.speed == 0:
            raise InvalidInputError(
                f"scenario {self.name!r} has a static obstacle: its speed cannot be scaled"
            )
        vel = ob.velocity * (speed / v) if v > 0 else ob.velocity
        wp_speed = speed if ob.speed > 0 else 0.0
        return self.replace(obstacle=dataclasses.replace(ob, velocity=vel, speed=wp_speed))

    def make_force(self, method: Method | str) -> CForce:
        """The C-force ``method`` (static, cog, md or pd) with this scenario's gains.

        Raises:
            InvalidInputError: the method needs a gain ``K`` the scenario does not
                give (its ``[cforce.<method>]`` table has no ``K``): a missing gain is
                not a gain of zero.
        """
        method = Method.parse(method)
        kwargs: dict[str, Any] = {"K_S": self.K_S, "radius": self.radius}
        if method is not Method.STATIC:
            if method.value not in self.K:
                raise InvalidInputError(
                    f"scenario {self.name!r} gives no gain for method {method.value!r}: add "
                    f"[cforce.{method.value}] with K = ... (K = 0 for none); gains given for "
                    f"{sorted(self.K) or 'no method'}",
                    name=f"cforce.{method.value}",
                )
            kwargs["K"] = self.K[method.value]
        kwargs.update(self.options.get(method.value, {}))
        return method.force_class(self.grid, **kwargs)


def load_scenario(source: str | Path) -> Scenario:
    """A scenario by shipped name (``static``, ``moving``) or from a TOML file path."""
    path = scenario_path(source)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"scenario file {path} is not valid TOML: {exc}") from exc
    return scenario_from_dict(data, default_name=path.stem)


def scenario_path(source: str | Path) -> Path:
    """Path of a scenario: a shipped name resolves under ``models_dir()/scenes/sim2d``."""
    folder = models_dir() / "scenes" / "sim2d"
    text = str(source)
    if "/" not in text and not text.endswith(".toml"):
        candidate = folder / f"{text}.toml"
        if candidate.is_file():
            return candidate
        shipped = ", ".join(sorted(p.stem for p in folder.glob("*.toml")))
        raise ModelError(
            f"no shipped scenario named {text!r}; shipped: {shipped}, or give a TOML path"
        )
    path = Path(text)
    if not path.is_file():
        raise ModelError(f"scenario file {path} does not exist", name="scenario", path=path)
    return path


def _table(
    data: dict[str, Any], name: str, keys: set[str], required: set[str] = frozenset()
) -> dict[str, Any]:
    """The TOML table ``name`` of ``data``, checked against its known and required keys."""
    t = dict(data.get(name, {}))
    bad = set(t) - keys
    if bad:
        raise ModelError(f"[{name}] has unknown key(s) {sorted(bad)}; known: {sorted(keys)}")
    missing = required - set(t)
    if missing:
        raise ModelError(f"[{name}] lacks the key(s) {sorted(missing)}")
    return t


def _cforce_table(
    data: dict[str, Any],
) -> tuple[dict[str, Any], dict[str, float], dict[str, dict[str, Any]]]:
    """The ``[cforce]`` table split into its own keys, each method's ``K`` and its options."""
    cf = dict(data.get("cforce", {}))
    K: dict[str, float] = {}
    options: dict[str, dict[str, Any]] = {}
    for method in METHODS:
        sub = cf.pop(method, None)
        if sub is None:
            continue
        if not isinstance(sub, dict):
            raise ModelError(f"[cforce.{method}] must be a table, got {sub!r}")
        sub = dict(sub)
        if "K" in sub:
            K[method] = sub.pop("K")
        options[method] = sub
    bad = set(cf) - {"K_S", "radius"}
    if bad:
        raise ModelError(
            f"[cforce] has unknown key(s) {sorted(bad)}; "
            f"known: K_S, radius, and tables {list(METHODS)}"
        )
    return cf, K, options


def scenario_from_dict(data: dict[str, Any], default_name: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from the TOML tables ``task``, ``mobility``, ``controller``,
    ``grid``, ``obstacle``, ``sensing`` and ``cforce`` (see the shipped files)."""
    unknown = set(data) - _TABLES
    if unknown:
        raise ModelError(f"unknown scenario table(s) {sorted(unknown)}; known: {sorted(_TABLES)}")
    task = _table(
        data, "task", {"start", "target", "tolerance", "time_limit", "dt"}, {"start", "target"}
    )
    mob = _table(data, "mobility", {"max_speed", "max_acceleration"})
    ctl = _table(data, "controller", {"kp", "kd", "reversal_speed"})
    g = _table(data, "grid", {"lower", "upper", "shape"}, {"lower", "upper", "shape"})
    ob = _table(data, "obstacle", _OBSTACLE_KEYS, {"center", "axes"})
    sen = _table(data, "sensing", {"delta_t", "inflate", "flip_probability", "seed"})
    cf, K, options = _cforce_table(data)
    return Scenario(
        neighbourhood=dict(data.get("neighbourhood", {})),
        name=str(data.get("name", default_name)),
        grid=CGrid(g["lower"], g["upper"], g["shape"]),
        obstacle=EllipseObstacle(**ob),
        K=K,
        options=options,
        **task,
        **mob,
        **ctl,
        **sen,
        **cf,
    )
